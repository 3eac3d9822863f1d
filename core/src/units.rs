//! Quantities of the messages, stored as the scaled integers the wire carries.
//!
//! Each type documents its resolution and range (the ASN.1 constraint of the same name in
//! `codecs/asn1/coop.asn`). Build them from SI units with the `from_*` constructors, which
//! round to the nearest step and refuse what the wire cannot carry; read them back in SI
//! units, or as wire integers with `raw()`.

use core::f64::consts::{PI, TAU};

use crate::macros::{scaled_quantity, whole_range_integer};
use crate::{Bounded, RangeError};

scaled_quantity! {
    /// One coordinate of a position in the site frame: millimetres, ±10 km.
    Coordinate(i32) in -10_000_000..=10_000_000 = "Coordinate",
    steps 1000.0, unit "m", from_si from_metres, to_si metres
}

impl Coordinate {
    /// The site's origin on this axis.
    pub const ZERO: Self = Self(0);
}

scaled_quantity! {
    /// Height in the site frame: millimetres, ±100 m.
    Altitude(i32) in -100_000..=100_000 = "Altitude",
    steps 1000.0, unit "m", from_si from_metres, to_si metres
}

scaled_quantity! {
    /// One component of an offset from the sender's position: millimetres, ±200 m.
    RelativeCoordinate(i32) in -200_000..=200_000 = "RelativeCoordinate",
    steps 1000.0, unit "m", from_si from_metres, to_si metres
}

scaled_quantity! {
    /// A distance: millimetres, 0 to 1 km.
    Distance(u32) in 0..=1_000_000 = "Distance",
    steps 1000.0, unit "m", from_si from_metres, to_si metres
}

scaled_quantity! {
    /// Signed speed along the heading: cm/s, ±20 m/s; negative when driving backwards.
    Speed(i16) in -2000..=2000 = "Speed",
    steps 100.0, unit "m/s", from_si from_metres_per_second, to_si metres_per_second
}

scaled_quantity! {
    /// Yaw rate: 0.1 °/s, ±360 °/s; positive counter-clockwise.
    YawRate(i16) in -3600..=3600 = "YawRate",
    steps 1800.0 / PI, unit "rad/s", from_si from_radians_per_second, to_si radians_per_second
}

scaled_quantity! {
    /// Acceleration: cm/s², ±20 m/s².
    Acceleration(i16) in -2000..=2000 = "Acceleration",
    steps 100.0, unit "m/s²", from_si from_metres_per_second_squared,
    to_si metres_per_second_squared
}

scaled_quantity! {
    /// How long a DENM event stays valid after its detection time: whole seconds, up to one
    /// day (as ETSI ValidityDuration).
    ValidityDuration(u32) in 0..=86_400 = "ValidityDuration",
    steps 1.0, unit "s", from_si from_seconds, to_si seconds
}

scaled_quantity! {
    /// Expected time from generation to arrival at the stop line: milliseconds, up to 65.535 s.
    Eta(u16) in 0..=65_535 = "Eta",
    steps 1000.0, unit "s", from_si from_seconds, to_si seconds
}

/// A direction in the site frame: 0.1°, counter-clockwise from the site x axis, 0..=3599.
///
/// Any finite angle in radians can be turned into a heading: it is wrapped into [0, 2π).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Heading(u16);

impl Heading {
    /// Smallest wire value.
    pub const MIN: u16 = 0;
    /// Largest wire value (359.9°).
    pub const MAX: u16 = 3599;
    const STEPS_PER_RADIAN: f64 = 1800.0 / PI;

    /// Builds the heading from its wire integer (tenths of a degree).
    ///
    /// # Errors
    /// [`RangeError::OutOfRange`] above 3599.
    pub fn new(raw: u16) -> Result<Self, RangeError> {
        <Self as Bounded>::from_wire(i64::from(raw))
    }

    /// The wire integer (tenths of a degree).
    pub const fn raw(self) -> u16 {
        self.0
    }

    /// Builds the heading from an angle in radians, wrapped into [0, 2π) and rounded to 0.1°.
    ///
    /// # Errors
    /// [`RangeError::OutOfRangeSi`] when the angle is not finite.
    pub fn from_radians(angle: f64) -> Result<Self, RangeError> {
        if !angle.is_finite() {
            return Err(RangeError::OutOfRangeSi {
                quantity: "Heading",
                value: angle,
                min: 0.0,
                max: TAU,
                unit: "rad",
            });
        }
        let steps = (angle.rem_euclid(TAU) * Self::STEPS_PER_RADIAN).round();
        // rem_euclid keeps steps in 0..=3600, and 3600 is 0 again.
        Ok(Self((steps as u16) % 3600))
    }

    /// The heading in radians, in [0, 2π).
    pub fn radians(self) -> f64 {
        f64::from(self.0) / Self::STEPS_PER_RADIAN
    }
}

impl From<Heading> for u16 {
    fn from(value: Heading) -> Self {
        value.0
    }
}

crate::macros::impl_bounded!(Heading(u16) in 0, 3599, "Heading", from Self);

#[cfg(feature = "serde")]
impl serde::Serialize for Heading {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        crate::serde_support::serialize_scaled(self.0, self.radians(), serializer)
    }
}

#[cfg(feature = "serde")]
impl<'de> serde::Deserialize<'de> for Heading {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        crate::serde_support::deserialize_scaled::<u16, Self, D>(
            deserializer,
            Self::new,
            Self::from_radians,
        )
    }
}

/// A point in time: milliseconds since the Unix epoch (the paper's uint64 `detection_time`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(transparent)
)]
pub struct Timestamp(pub u64);

impl Timestamp {
    /// The timestamp `millis` milliseconds after the epoch.
    pub const fn from_millis(millis: u64) -> Self {
        Self(millis)
    }

    /// The timestamp `since_epoch` after the epoch, to the millisecond below (saturating).
    pub fn from_duration(since_epoch: core::time::Duration) -> Self {
        Self(u64::try_from(since_epoch.as_millis()).unwrap_or(u64::MAX))
    }

    /// Milliseconds since the epoch.
    pub const fn millis(self) -> u64 {
        self.0
    }

    /// The time `duration` later, to the millisecond below (saturating).
    pub fn plus(self, duration: core::time::Duration) -> Self {
        let millis = u64::try_from(duration.as_millis()).unwrap_or(u64::MAX);
        Self(self.0.saturating_add(millis))
    }

    /// How long after `earlier` this is; zero if it is not after.
    pub const fn since(self, earlier: Timestamp) -> core::time::Duration {
        core::time::Duration::from_millis(self.0.saturating_sub(earlier.0))
    }
}

whole_range_integer! {
    /// When a message was generated: milliseconds modulo 65 536, as ETSI GenerationDeltaTime.
    /// Receivers compare it with their own clock to tell a fresh message from a stale one.
    GenerationTime(u16) = "GenerationTime"
}

impl GenerationTime {
    /// The generation time of a message generated at `time`.
    pub const fn from_timestamp(time: Timestamp) -> Self {
        // Truncation is the definition: the time modulo 65 536 ms.
        Self((time.0 % 65_536) as u16)
    }

    /// Whether this generation time comes after `earlier`, modulo 65 536 ms: within the
    /// half circle (32.8 s) ahead of it. Receivers use it to tell a late message from a new one.
    pub const fn is_after(self, earlier: GenerationTime) -> bool {
        let ahead = self.0.wrapping_sub(earlier.0);
        ahead != 0 && ahead < 0x8000
    }

    /// Milliseconds from `earlier` to this generation time, modulo 65 536 ms.
    pub const fn millis_after(self, earlier: GenerationTime) -> u16 {
        self.0.wrapping_sub(earlier.0)
    }
}

/// How much a DENM's information can be trusted: 0 unavailable, 1 lowest ..= 7 highest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct InformationQuality(u8);

impl InformationQuality {
    /// Quality not available.
    pub const UNAVAILABLE: Self = Self(0);
    /// The lowest quality.
    pub const LOWEST: Self = Self(1);
    /// The highest quality.
    pub const HIGHEST: Self = Self(7);

    /// Builds the quality from its code.
    ///
    /// # Errors
    /// [`RangeError::OutOfRange`] above 7.
    pub fn new(code: u8) -> Result<Self, RangeError> {
        <Self as Bounded>::from_wire(i64::from(code))
    }

    /// The code, 0..=7.
    pub const fn code(self) -> u8 {
        self.0
    }
}

impl From<InformationQuality> for u8 {
    fn from(value: InformationQuality) -> Self {
        value.0
    }
}

crate::macros::impl_bounded!(InformationQuality(u8) in 0, 7, "InformationQuality", from Self);

#[cfg(feature = "serde")]
impl serde::Serialize for InformationQuality {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_u8(self.0)
    }
}

#[cfg(feature = "serde")]
impl<'de> serde::Deserialize<'de> for InformationQuality {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let code = <u8 as serde::Deserialize>::deserialize(deserializer)?;
        Self::new(code).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metres_round_to_the_nearest_millimetre() {
        assert_eq!(Coordinate::from_metres(12.3456).unwrap().raw(), 12_346);
        assert_eq!(Coordinate::from_metres(-0.0004).unwrap().raw(), 0);
        assert_eq!(Coordinate::from_metres(12.345).unwrap().metres(), 12.345);
    }

    #[test]
    fn refuses_what_the_wire_cannot_carry() {
        assert!(Coordinate::from_metres(10_000.0).is_ok());
        assert!(matches!(
            Coordinate::from_metres(10_000.001),
            Err(RangeError::OutOfRangeSi {
                quantity: "Coordinate",
                ..
            })
        ));
        assert!(Coordinate::from_metres(f64::NAN).is_err());
        assert!(Speed::from_metres_per_second(f64::INFINITY).is_err());
        assert!(matches!(
            Distance::new(1_000_001),
            Err(RangeError::OutOfRange {
                value: 1_000_001,
                max: 1_000_000,
                ..
            })
        ));
        assert!(InformationQuality::new(8).is_err());
        assert!(Heading::new(3600).is_err());
    }

    #[test]
    fn headings_wrap_into_one_turn() {
        assert_eq!(Heading::from_radians(-PI / 2.0).unwrap().raw(), 2700);
        assert_eq!(Heading::from_radians(TAU).unwrap().raw(), 0);
        assert_eq!(Heading::from_radians(TAU - 1e-6).unwrap().raw(), 0);
        assert_eq!(Heading::from_radians(5.0 * PI).unwrap().raw(), 1800);
        assert!(Heading::from_radians(f64::NAN).is_err());
    }

    proptest::proptest! {
        #[test]
        fn quantisation_error_is_at_most_half_a_step(
            metres in -10_000.0..=10_000.0f64,
            speed in -20.0..=20.0f64,
            yaw_rate in -6.0..=6.0f64,
            seconds in 0.0..=65.5f64,
        ) {
            let half_mm = 0.000_5 + 1e-9;
            proptest::prop_assert!((Coordinate::from_metres(metres)?.metres() - metres).abs() <= half_mm);
            proptest::prop_assert!((Speed::from_metres_per_second(speed)?.metres_per_second() - speed).abs() <= 0.005 + 1e-9);
            let step = PI / 1800.0;
            proptest::prop_assert!(
                (YawRate::from_radians_per_second(yaw_rate)?.radians_per_second() - yaw_rate).abs() <= step / 2.0 + 1e-12
            );
            proptest::prop_assert!((Eta::from_seconds(seconds)?.seconds() - seconds).abs() <= 0.000_5 + 1e-9);
        }

        #[test]
        fn headings_are_within_half_a_tenth_of_a_degree_around_the_circle(angle in -100.0..100.0f64) {
            let back = Heading::from_radians(angle)?.radians();
            let difference = (back - angle).rem_euclid(TAU);
            let distance = difference.min(TAU - difference);
            proptest::prop_assert!(distance <= PI / 3600.0 + 1e-9, "{angle} came back as {back}");
        }
    }

    #[test]
    fn generation_time_is_the_time_modulo_65536_ms() {
        assert_eq!(
            GenerationTime::from_timestamp(Timestamp(65_536 * 3 + 17)),
            GenerationTime(17)
        );
    }
}
