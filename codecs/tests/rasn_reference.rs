//! rasn, a second independent UPER implementation, gives the same bytes for every message
//! of every type, and decodes ours to the same values.

#[path = "reference/rasn_messages.rs"]
mod rasn_messages;

use coop_codecs::{Codec, Uper};
use proptest::prelude::*;

mod common;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn rasn_encodes_every_message_to_the_same_bytes_and_decodes_ours(message in common::message()) {
        let reference = rasn_messages::from_coop(&message);
        let bytes = Uper.encode(&message);
        prop_assert_eq!(&reference.encode(), &bytes, "{:?}", message.kind());
        prop_assert_eq!(reference.decode_like(&bytes).expect("rasn decodes"), reference);
    }
}

/// The golden vectors too, whose bytes asn1tools gave.
#[test]
fn rasn_encodes_every_golden_vector_to_its_bytes() {
    for vector in common::vectors() {
        assert_eq!(
            rasn_messages::from_coop(&vector.message).encode(),
            vector.uper,
            "{}",
            vector.name
        );
    }
}
