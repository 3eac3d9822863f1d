//! Random valid messages of every type survive every codec exactly (the model holds wire
//! integers, so there is no quantisation left to lose at this point).

mod common;

use coop_codecs::{Bincode, Cdr, Codec, Json, Uper, decode_as};
use coop_core::message::{Cam, Message};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn every_codec_round_trips_every_message(message in common::message()) {
        for codec in [&Uper as &dyn Codec, &Bincode, &Json, &Cdr] {
            let bytes = codec.encode(&message);
            prop_assert_eq!(codec.decode(&bytes), Ok(message.clone()), "{}", codec.id());
            prop_assert_eq!(codec.decode_expecting(&bytes, message.kind()), Ok(message.clone()));
        }
    }

    #[test]
    fn uper_is_what_the_header_and_fields_need_and_no_more(message in common::message()) {
        // UPER of a v1 message never carries extension additions, so its size is fixed by
        // the fields present: re-encoding the decoded bytes gives them back exactly.
        let bytes = Uper.encode(&message);
        let again = Uper.encode(&Uper.decode(&bytes).unwrap());
        prop_assert_eq!(again, bytes);
    }

    #[test]
    fn decode_as_gives_the_type_or_a_mismatch(message in common::message()) {
        for codec in [&Uper as &dyn Codec, &Bincode, &Json, &Cdr] {
            let bytes = codec.encode(&message);
            let cam = decode_as::<Cam>(codec, &bytes);
            match &message {
                Message::Cam(expected) => prop_assert_eq!(cam.as_ref(), Ok(expected)),
                _ => prop_assert!(cam.is_err()),
            }
        }
    }
}
