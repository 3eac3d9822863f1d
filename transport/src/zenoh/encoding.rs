//! Content types as Zenoh encodings, and back.

use std::borrow::Cow;
use std::sync::Mutex;

use coop_core::keys::DEFAULT_CONTENT_TYPE;
use zenoh::bytes::Encoding;

/// The Zenoh encoding that a sample of `content_type` travels with. coop's wire default
/// ([`DEFAULT_CONTENT_TYPE`], UPER) travels as Zenoh's default encoding, which takes no
/// bytes on the wire; any other content type as its text, which Zenoh keeps whole (a custom
/// encoding id, the text as its schema), so that other bindings read the same text back.
pub fn encoding_of(content_type: &str) -> Encoding {
    if content_type == DEFAULT_CONTENT_TYPE {
        Encoding::default()
    } else {
        Encoding::from(content_type)
    }
}

/// The content type of a sample that arrived with `encoding`: the inverse of
/// [`encoding_of`], so Zenoh's default encoding reads as [`DEFAULT_CONTENT_TYPE`].
pub fn content_type_of(encoding: &Encoding) -> Cow<'static, str> {
    if *encoding == Encoding::default() {
        Cow::Borrowed(DEFAULT_CONTENT_TYPE)
    } else {
        Cow::from(encoding)
    }
}

/// The text of a sample's named encoding, remembered for the next sample: a subscriber sees
/// the same few encodings over and over, and Zenoh builds the text anew each time. Lent to
/// the handler under the lock, so that nothing is counted or copied per sample; a sample
/// that finds it lent (another thread delivering, or a handler whose publication comes back
/// to it) builds its own text. The wire default needs no text built.
#[derive(Default)]
pub(super) struct EncodingText(Mutex<Option<(Encoding, String)>>);

impl EncodingText {
    pub(super) fn with<R>(&self, encoding: &Encoding, use_text: impl FnOnce(&str) -> R) -> R {
        if *encoding == Encoding::default() {
            return use_text(DEFAULT_CONTENT_TYPE);
        }
        let Ok(mut last) = self.0.try_lock() else {
            return use_text(&content_type_of(encoding));
        };
        match &*last {
            Some((seen, text)) if seen == encoding => use_text(text),
            _ => {
                let text = content_type_of(encoding).into_owned();
                use_text(&last.insert((encoding.clone(), text)).1)
            }
        }
    }
}
