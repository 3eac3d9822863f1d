//! The signed envelope and the verifier on any bytes: parsing returns an envelope or a typed
//! error; an envelope it returns, sealed again from its header and payload, parses to the
//! same header and payload at the same length; and the verifier, which parses first and
//! checks the signature before anything else, returns a verdict, never a panic.

#![no_main]

use std::collections::BTreeMap;
use std::sync::LazyLock;

use coop_core::codes::StationType;
use coop_core::ids::StationId;
use coop_core::message::MessageKind;
use coop_core::units::Timestamp;
use coop_security::envelope::{Envelope, seal};
use coop_security::{Freshness, Member, Roster, SigningKey, Verifier};
use libfuzzer_sys::fuzz_target;

static KEY: LazyLock<SigningKey> = LazyLock::new(|| SigningKey::from_bytes(&[7; 32]));

/// Station 7 with the fuzz key: bytes naming it reach the signature check.
static ROSTER: LazyLock<Roster> = LazyLock::new(|| {
    let member = Member {
        station_type: StationType::Iav,
        key: KEY.verifying_key(),
    };
    Roster::new("fuzz", BTreeMap::from([(StationId(7), member)]))
});

fuzz_target!(|bytes: &[u8]| {
    if let Ok(envelope) = Envelope::parse(bytes) {
        let sealed = seal(&envelope.header, envelope.payload, &KEY);
        let again = Envelope::parse(&sealed).expect("a sealed envelope parses");
        assert_eq!(again.header, envelope.header);
        assert_eq!(again.payload, envelope.payload);
        assert_eq!(sealed.len(), bytes.len());
    }
    let started = Timestamp(0);
    let mut verifier = Verifier::new(ROSTER.clone(), Freshness::DEFAULT, started);
    let _ = verifier.verify(Timestamp(1_000), MessageKind::Cam, StationId(7), bytes);
});
