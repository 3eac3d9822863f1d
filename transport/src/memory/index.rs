//! Subscriptions by key expression, as a tree of chunks: finding the subscriptions that
//! include a key walks the key's chunks, whatever the number of subscriptions (a fleet of
//! robots, each listening to the tiles and intersections round it, has tens of thousands).

use std::collections::HashMap;

use crate::keyexpr::includes;

/// Values (subscriptions) filed under the key expressions they were declared with.
pub(super) struct Index<T> {
    root: Node<T>,
}

struct Node<T> {
    /// Children by a chunk without wildcards.
    literal: HashMap<Box<str>, Node<T>>,
    /// Children by a chunk with wildcards (`*`, `**`, `$*`): few, matched one by one.
    wild: Vec<(Box<str>, Node<T>)>,
    /// The values whose expression ends here.
    here: Vec<T>,
}

impl<T> Default for Node<T> {
    fn default() -> Self {
        Self {
            literal: HashMap::new(),
            wild: Vec::new(),
            here: Vec::new(),
        }
    }
}

impl<T> Default for Index<T> {
    fn default() -> Self {
        Self {
            root: Node::default(),
        }
    }
}

fn is_wild(chunk: &str) -> bool {
    chunk.contains('*')
}

impl<T: Copy + PartialEq> Index<T> {
    /// Files `value` under `expr` (a valid key expression).
    pub(super) fn insert(&mut self, expr: &str, value: T) {
        let mut node = &mut self.root;
        for chunk in expr.split('/') {
            node = if is_wild(chunk) {
                let at = match node.wild.iter().position(|(c, _)| &**c == chunk) {
                    Some(at) => at,
                    None => {
                        node.wild.push((chunk.into(), Node::default()));
                        node.wild.len() - 1
                    }
                };
                &mut node.wild[at].1
            } else {
                node.literal.entry(chunk.into()).or_default()
            };
        }
        node.here.push(value);
    }

    /// Takes `value` out from under `expr`; nodes left empty are kept (a later
    /// subscription to the same expression reuses them).
    pub(super) fn remove(&mut self, expr: &str, value: T) {
        let mut node = &mut self.root;
        for chunk in expr.split('/') {
            let next = if is_wild(chunk) {
                node.wild
                    .iter_mut()
                    .find(|(c, _)| &**c == chunk)
                    .map(|(_, n)| n)
            } else {
                node.literal.get_mut(chunk)
            };
            match next {
                Some(next) => node = next,
                None => return,
            }
        }
        node.here.retain(|v| *v != value);
    }

    /// Every value filed under an expression that includes `key` (a valid key), appended to
    /// `out`; a value reached by two ways through `**` comes twice.
    pub(super) fn matches(&self, key: &str, out: &mut Vec<T>) {
        // On the stack: every message published asks, and coop keys have ten chunks or
        // fewer.
        const ON_STACK: usize = 16;
        let mut stack = [""; ON_STACK];
        let mut count = 0;
        let mut more = Vec::new();
        for chunk in key.split('/') {
            match stack.get_mut(count) {
                Some(slot) => *slot = chunk,
                None => more.push(chunk),
            }
            count += 1;
        }
        if more.is_empty() {
            self.root.matches(&stack[..count], out);
        } else {
            let chunks: Vec<&str> = stack.iter().copied().chain(more).collect();
            self.root.matches(&chunks, out);
        }
    }
}

impl<T: Copy> Node<T> {
    fn matches(&self, key: &[&str], out: &mut Vec<T>) {
        let Some((first, rest)) = key.split_first() else {
            out.extend_from_slice(&self.here);
            // `**` also matches no chunk at all.
            for (chunk, child) in &self.wild {
                if &**chunk == "**" {
                    child.matches(key, out);
                }
            }
            return;
        };
        if let Some(child) = self.literal.get(*first) {
            child.matches(rest, out);
        }
        for (chunk, child) in &self.wild {
            match &**chunk {
                "**" => {
                    for skip in 0..=key.len() {
                        child.matches(&key[skip..], out);
                    }
                }
                pattern if includes(pattern, first) => child.matches(rest, out),
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the index finds for `key`, sorted and without repeats.
    fn found(index: &Index<u32>, key: &str) -> Vec<u32> {
        let mut out = Vec::new();
        index.matches(key, &mut out);
        out.sort_unstable();
        out.dedup();
        out
    }

    const EXPRS: [&str; 9] = [
        "coop/v1/site/station/7/cam",
        "coop/v1/site/station/*/cam",
        "coop/v1/site/**",
        "coop/v1/site/tile/10/0/-1/**",
        "coop/v1/site/tile/*/*/*/cam/7",
        "coop/v1/*/intersection/3/ack/*/*",
        "coop/**/cam",
        "coop/v1/site/st$*/7/**",
        "**",
    ];

    const KEYS: [&str; 6] = [
        "coop/v1/site/station/7/cam",
        "coop/v1/site/station/8/cpm",
        "coop/v1/site/tile/10/0/-1/cam/7",
        "coop/v1/site/tile/10/0/1/cpm/9",
        "coop/v1/other/intersection/3/ack/1/2",
        "coop",
    ];

    #[test]
    fn finds_exactly_what_the_key_expression_rules_include() {
        let mut index = Index::default();
        for (value, expr) in (0..).zip(EXPRS) {
            index.insert(expr, value);
        }
        for key in KEYS {
            let expected: Vec<u32> = (0..)
                .zip(EXPRS)
                .filter(|(_, expr)| includes(expr, key))
                .map(|(value, _)| value)
                .collect();
            assert_eq!(found(&index, key), expected, "{key}");
        }
    }

    #[test]
    fn a_key_of_many_chunks_is_matched_whole() {
        let mut index = Index::default();
        let long = (0..40).map(|n| n.to_string()).collect::<Vec<_>>().join("/");
        index.insert(&long, 1);
        index.insert("0/**/39", 2);
        index.insert("0/**/38", 3);
        assert_eq!(found(&index, &long), vec![1, 2]);
    }

    #[test]
    fn a_removed_value_is_found_no_more_and_others_stay() {
        let mut index = Index::default();
        index.insert("coop/v1/site/**", 1);
        index.insert("coop/v1/site/**", 2);
        index.insert("coop/v1/site/station/7/cam", 3);
        index.remove("coop/v1/site/**", 1);
        index.remove("coop/v1/site/not/there", 2);
        assert_eq!(found(&index, "coop/v1/site/station/7/cam"), vec![2, 3]);
        index.remove("coop/v1/site/station/7/cam", 3);
        assert_eq!(found(&index, "coop/v1/site/station/7/cam"), vec![2]);
    }
}
