//! The topic of each sample's key, parsed once per key.

use std::sync::Mutex;

use coop_core::keys::Topic;

use super::{ReceiveError, parse_key};

/// The most keys a [`KeyCache`] holds before it starts over: a site-wide subscriber's
/// CAM keys of a thousand robots, each under its station and under the tile it is in.
pub const MAX_CACHED_KEYS: usize = 2048;

/// The topics of the keys a subscription with wildcards has seen, kept for the next samples:
/// a subscriber to the tiles round a robot hears the same few dozen stations in turn, and
/// finding a key among them costs a fraction of parsing it. Keys are hashed with foldhash,
/// not SipHash, for speed; it is seeded per table too, so that no list of keys collides in
/// every process (it is no defence against a peer that times its own look-ups, and the
/// cache's size bounds what colliding keys can cost). At [`MAX_CACHED_KEYS`] the cache is
/// emptied and fills again (keys of tiles left behind go with it). Shared by the threads
/// that deliver to the subscription; one that finds it in use parses on its own rather
/// than wait.
#[derive(Debug, Default)]
pub struct KeyCache(Mutex<foldhash::HashMap<Box<str>, Topic>>);

impl KeyCache {
    /// [`parse_key`], remembering the keys that parsed; `first_seen` is told each key the
    /// cache takes in.
    ///
    /// # Errors
    /// Those of [`parse_key`]; a key that fails is not remembered.
    #[inline]
    pub fn topic(&self, key: &str, first_seen: impl FnOnce(&str)) -> Result<Topic, ReceiveError> {
        let Ok(mut known) = self.0.try_lock() else {
            return parse_key(key);
        };
        if let Some(topic) = known.get(key) {
            return Ok(*topic);
        }
        let topic = parse_key(key)?;
        if known.len() >= MAX_CACHED_KEYS {
            known.clear();
        }
        known.insert(Box::from(key), topic);
        drop(known);
        first_seen(key);
        Ok(topic)
    }

    /// Holds `topic` for `key`, as nothing but the cache itself could.
    #[cfg(test)]
    pub(crate) fn hold(&self, key: &str, topic: Topic) {
        self.0
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .insert(Box::from(key), topic);
    }

    /// How many keys it holds.
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.0
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .len()
    }
}

/// How a subscription learns the topic of each sample's key.
#[derive(Debug)]
pub(crate) enum SampleKeys {
    /// A subscription to one key (its key expression has no wildcard), which is the only
    /// key a transport hands it ([`Transport::subscribe`] delivers the keys its expression
    /// includes): the topic is parsed once, when subscribing. The message is still checked
    /// against it, as every sample's is.
    One {
        /// The key subscribed to.
        key: String,
        /// Its topic.
        topic: Topic,
    },
    /// A subscription with wildcards.
    Many(KeyCache),
}

impl SampleKeys {
    /// The way for a subscription to `key_expr`.
    pub(crate) fn of_subscription(key_expr: &str) -> Self {
        match parse_key(key_expr) {
            Ok(topic) if !key_expr.contains('*') => Self::One {
                key: key_expr.to_owned(),
                topic,
            },
            _ => Self::Many(KeyCache::default()),
        }
    }

    /// The topic of a sample's `key`; `first_seen` as [`KeyCache::topic`] says.
    #[inline]
    pub(crate) fn topic(
        &self,
        key: &str,
        first_seen: impl FnOnce(&str),
    ) -> Result<Topic, ReceiveError> {
        match self {
            Self::One {
                key: subscribed,
                topic,
            } => {
                debug_assert_eq!(key, subscribed, "a transport delivered another key");
                Ok(*topic)
            }
            Self::Many(cache) => cache.topic(key, first_seen),
        }
    }
}
