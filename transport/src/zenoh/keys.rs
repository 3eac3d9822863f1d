//! Keys that wildcard subscriptions deliver, declared so that Zenoh routes them faster.

use std::collections::HashSet;
use std::sync::{Mutex, OnceLock, mpsc};

use zenoh::Wait;

/// The most keys a session declares for its wildcard subscriptions (see [`WildcardKeys`]):
/// a site-wide subscriber's CAM and CPM keys of a thousand robots, with room for events.
/// Each costs Zenoh a few hundred bytes, and each later subscription is matched against
/// all of them once.
pub(super) const MAX_DECLARED_KEYS: usize = 4096;

/// Declares on a session the keys that its wildcard subscriptions deliver, as the receiver
/// names them ([`Transport::expect_key`](crate::Transport::expect_key)): a receiver does so
/// the first time it sees a key, from its own key cache, so nothing here runs per sample.
///
/// Zenoh 1.10 hands a sample whose key the receiving session has not declared to its
/// subscriptions by matching the key against every one of them, each time; once the key is
/// declared, the sample arrives under the key's id with its subscriptions found in advance
/// (docs/keys.md, "Subscribing: selections"). The declarations are made on a thread of
/// their own, not on Zenoh's reception thread, and stop at [`MAX_DECLARED_KEYS`]; later
/// keys take the slow path. None is undeclared before the session ends: a sample already
/// routed under a key's id when it goes would find the id unknown and be dropped.
/// Subscriptions declared later are matched against the declared keys by Zenoh itself.
pub struct WildcardKeys {
    session: zenoh::Session,
    /// Keys asked for already: several subscriptions, or a receiver whose cache started
    /// over, name a key again.
    asked: Mutex<HashSet<Box<str>>>,
    queue: OnceLock<mpsc::Sender<Box<str>>>,
}

impl WildcardKeys {
    /// Declares keys on `session` (a handle of it: the declaring thread holds the session
    /// until this is dropped).
    pub fn new(session: zenoh::Session) -> Self {
        Self {
            session,
            asked: Mutex::default(),
            queue: OnceLock::new(),
        }
    }

    /// Asks for `key` to be declared, unless it was asked before or the budget is spent.
    pub fn declare(&self, key: &str) {
        let mut asked = self
            .asked
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if asked.len() >= MAX_DECLARED_KEYS || asked.contains(key) {
            return;
        }
        asked.insert(Box::from(key));
        drop(asked);
        let _ = self.queue().send(Box::from(key));
    }

    /// The declaring thread's queue, started on first use. The thread ends, and its
    /// declarations with it, when the transport is dropped and the queue closes.
    fn queue(&self) -> &mpsc::Sender<Box<str>> {
        self.queue.get_or_init(|| {
            let (queue, keys) = mpsc::channel::<Box<str>>();
            let session = self.session.clone();
            let spawned = std::thread::Builder::new()
                .name("coop-declare-keys".to_owned())
                .spawn(move || {
                    let mut declared = Vec::new();
                    for key in keys {
                        match session.declare_keyexpr(String::from(key)).wait() {
                            Ok(key_expr) => declared.push(key_expr),
                            Err(error) => tracing::debug!(%error, "key not declared"),
                        }
                    }
                });
            if let Err(error) = spawned {
                tracing::warn!(%error, "no thread to declare keys: wildcard delivery stays slow");
            }
            queue
        })
    }

    /// How many keys were asked for.
    #[cfg(test)]
    pub(super) fn asked(&self) -> usize {
        self.asked
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .len()
    }
}
