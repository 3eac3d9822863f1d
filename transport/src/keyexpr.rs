//! Zenoh's key-expression rules, for the backends that route by themselves (the memory bus):
//! chunks separated by `/`; `*` is exactly one chunk, `**` any number of chunks (none
//! included), `$*` any part of one chunk. A key is a key expression without wildcards.
//! Zenoh's verbatim chunks (`@...`) are not used by coop and are treated as plain chunks.

use crate::TransportError;

/// Checks a key expression: non-empty chunks, no `#` or `?`, `*` only as `*`, `**` or `$*`.
pub fn validate_expr(expr: &str) -> Result<(), TransportError> {
    let refuse = |reason: &str| TransportError::KeyExpr {
        key: expr.to_owned(),
        reason: reason.to_owned(),
    };
    if expr.is_empty() {
        return Err(refuse("empty"));
    }
    if expr.contains(['#', '?']) {
        return Err(refuse("'#' and '?' are reserved"));
    }
    for chunk in expr.split('/') {
        if chunk.is_empty() {
            return Err(refuse("empty chunk"));
        }
        if chunk == "*" || chunk == "**" {
            continue;
        }
        // Outside the two whole-chunk wildcards, '*' may only follow '$', and '$' only precede '*'.
        let bytes = chunk.as_bytes();
        for (i, &b) in bytes.iter().enumerate() {
            let ok = match b {
                b'*' => i > 0 && bytes[i - 1] == b'$',
                b'$' => bytes.get(i + 1) == Some(&b'*'),
                _ => true,
            };
            if !ok {
                return Err(refuse("'*' must be a whole chunk, '**' or '$*'"));
            }
        }
        if chunk.contains("$*$*") {
            return Err(refuse("'$*$*' is not canonical"));
        }
    }
    Ok(())
}

/// Checks a key: a key expression without wildcards.
pub fn validate_key(key: &str) -> Result<(), TransportError> {
    validate_expr(key)?;
    if key.contains(['*', '$']) {
        return Err(TransportError::KeyExpr {
            key: key.to_owned(),
            reason: "a key to publish on has no wildcard".to_owned(),
        });
    }
    Ok(())
}

/// Whether the key expression `expr` includes the key `key` (both already validated).
pub fn includes(expr: &str, key: &str) -> bool {
    let expr: Vec<&str> = expr.split('/').collect();
    let key: Vec<&str> = key.split('/').collect();
    chunks_match(&expr, &key)
}

fn chunks_match(expr: &[&str], key: &[&str]) -> bool {
    match expr.split_first() {
        None => key.is_empty(),
        Some((&"**", rest)) => (0..=key.len()).any(|skip| chunks_match(rest, &key[skip..])),
        Some((first, rest)) => match key.split_first() {
            Some((chunk, key_rest)) => chunk_matches(first, chunk) && chunks_match(rest, key_rest),
            None => false,
        },
    }
}

/// One chunk against one pattern chunk: `*`, literal text, or text with `$*` wildcards.
fn chunk_matches(pattern: &str, chunk: &str) -> bool {
    if pattern == "*" {
        return true;
    }
    let mut parts = pattern.split("$*");
    let first = parts.next().unwrap_or_default();
    let Some(mut rest) = chunk.strip_prefix(first) else {
        return false;
    };
    let parts: Vec<&str> = parts.collect();
    let Some((last, middle)) = parts.split_last() else {
        return rest.is_empty(); // no `$*`: an exact match
    };
    for part in middle {
        match rest.find(part) {
            Some(at) => rest = &rest[at + part.len()..],
            None => return false,
        }
    }
    rest.ends_with(last)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards_match_as_zenoh_defines_them() {
        let cases = [
            ("a/b/c", "a/b/c", true),
            ("a/b/c", "a/b", false),
            ("a/*/c", "a/b/c", true),
            ("a/*/c", "a/c", false),
            ("a/*", "a/b/c", false),
            ("a/**", "a", true),
            ("a/**", "a/b/c", true),
            ("a/**/c", "a/c", true),
            ("a/**/c", "a/b/x/c", true),
            ("a/**/c", "a/b/x/d", false),
            ("**", "a/b", true),
            ("**/c", "a/b/c", true),
            ("a/b$*", "a/bcd", true),
            ("a/b$*", "a/b", true),
            ("a/b$*d", "a/bcd", true),
            ("a/b$*d", "a/bce", false),
            ("a/$*x$*", "a/yxy", true),
            ("a/$*x$*", "a/yyy", false),
            (
                "coop/v1/s/station/*/denm/*",
                "coop/v1/s/station/7/denm/3",
                true,
            ),
            (
                "coop/v1/s/station/*/denm/*",
                "coop/v1/s/station/7/cam",
                false,
            ),
        ];
        for (expr, key, expected) in cases {
            validate_expr(expr).expect(expr);
            validate_key(key).expect(key);
            assert_eq!(includes(expr, key), expected, "{expr} includes {key}");
        }
    }

    #[test]
    fn malformed_expressions_are_refused() {
        for bad in [
            "", "a//b", "/a", "a/", "a/b*", "a/*b", "a/$b", "a#", "a?b", "a/$*$*",
        ] {
            assert!(validate_expr(bad).is_err(), "{bad:?}");
        }
        assert!(validate_key("a/*").is_err());
        assert!(validate_key("a/b$*").is_err());
    }
}
