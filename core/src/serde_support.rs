//! Serde forms shared by the model's newtypes.
//!
//! Human-readable formats (JSON) see SI units and names: `"x": 12.345`, `"station_type":
//! "iav"`. Binary formats (bincode) see the wire integers, so they carry exactly what UPER
//! carries. Every value is range-checked as it is deserialized.

use core::fmt;

use serde::de::{self, Deserialize, Deserializer, Visitor};
use serde::{Serialize, Serializer};

use crate::RangeError;

pub(crate) fn serialize_scaled<R: Serialize, S: Serializer>(
    raw: R,
    si: f64,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    if serializer.is_human_readable() {
        serializer.serialize_f64(si)
    } else {
        raw.serialize(serializer)
    }
}

pub(crate) fn deserialize_scaled<'de, R, T, D>(
    deserializer: D,
    from_raw: impl FnOnce(R) -> Result<T, RangeError>,
    from_si: impl FnOnce(f64) -> Result<T, RangeError>,
) -> Result<T, D::Error>
where
    R: Deserialize<'de>,
    D: Deserializer<'de>,
{
    if deserializer.is_human_readable() {
        // f64's visitor also takes JSON integers.
        let value = f64::deserialize(deserializer)?;
        from_si(value).map_err(de::Error::custom)
    } else {
        let raw = R::deserialize(deserializer)?;
        from_raw(raw).map_err(de::Error::custom)
    }
}

pub(crate) fn serialize_code<S: Serializer>(
    code: u8,
    name: Option<&'static str>,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    match name {
        Some(name) if serializer.is_human_readable() => serializer.serialize_str(name),
        _ => serializer.serialize_u8(code),
    }
}

pub(crate) fn deserialize_code<'de, D: Deserializer<'de>>(
    deserializer: D,
    list: &'static str,
    code_of_name: impl Fn(&str) -> Option<u8>,
) -> Result<u8, D::Error> {
    if !deserializer.is_human_readable() {
        return u8::deserialize(deserializer);
    }
    struct CodeVisitor<F> {
        list: &'static str,
        code_of_name: F,
    }
    impl<F: Fn(&str) -> Option<u8>> Visitor<'_> for CodeVisitor<F> {
        type Value = u8;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "a {} name or a code 0..=255", self.list)
        }

        fn visit_str<E: de::Error>(self, name: &str) -> Result<u8, E> {
            (self.code_of_name)(name)
                .ok_or_else(|| E::custom(format!("unknown {} name {name:?}", self.list)))
        }

        fn visit_u64<E: de::Error>(self, code: u64) -> Result<u8, E> {
            u8::try_from(code)
                .map_err(|_| E::custom(format!("{} code {code} is outside 0..=255", self.list)))
        }

        fn visit_i64<E: de::Error>(self, code: i64) -> Result<u8, E> {
            u8::try_from(code)
                .map_err(|_| E::custom(format!("{} code {code} is outside 0..=255", self.list)))
        }
    }
    deserializer.deserialize_any(CodeVisitor { list, code_of_name })
}

/// Writes an optional field: left out of human-readable formats when absent (JSON shows
/// no `"z": null`), always present in binary ones, which have no field names to go by.
pub(crate) fn serialize_optional<S, T>(
    fields: &mut S,
    key: &'static str,
    value: &Option<T>,
    human_readable: bool,
) -> Result<(), S::Error>
where
    S: serde::ser::SerializeStruct,
    T: Serialize,
{
    if human_readable && value.is_none() {
        fields.skip_field(key)
    } else {
        fields.serialize_field(key, value)
    }
}

/// `Serialize` for a struct with optional fields, in the form of [`serialize_optional`]:
/// `serialize_with_optionals!(Type { required, ... ; optional, ... })`.
macro_rules! serialize_with_optionals {
    ($ty:ident { $($field:ident),* ; $($optional:ident),* }) => {
        impl serde::Serialize for $ty {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                use serde::ser::SerializeStruct;
                let human_readable = serializer.is_human_readable();
                let count = [$(stringify!($field),)* $(stringify!($optional),)*].len();
                let mut fields = serializer.serialize_struct(stringify!($ty), count)?;
                $( fields.serialize_field(stringify!($field), &self.$field)?; )*
                $( $crate::serde_support::serialize_optional(
                    &mut fields, stringify!($optional), &self.$optional, human_readable)?; )*
                fields.end()
            }
        }
    };
}

pub(crate) use serialize_with_optionals;
