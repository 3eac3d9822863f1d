//! rasn, a second independent UPER implementation, gives the same bytes for every CAM.

#[path = "reference/rasn_cam.rs"]
mod rasn_cam;

use coop_codecs::{Codec, Uper};
use coop_core::message::Message;
use proptest::prelude::*;

mod common;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn rasn_encodes_every_cam_to_the_same_bytes_and_decodes_ours(cam in common::cam()) {
        let reference = rasn_cam::from_coop(&cam);
        let bytes = Uper.encode(&Message::Cam(cam));
        prop_assert_eq!(&rasn::uper::encode(&reference).expect("rasn encodes"), &bytes);
        prop_assert_eq!(rasn::uper::decode::<rasn_cam::Cam>(&bytes).expect("rasn decodes"), reference);
    }
}
