//! JSON: one object per message, tagged with `"type"` (`"cam"`, `"denm"`, `"cpm"`, `"mcm"`,
//! `"ack_mcm"`), snake_case field names as in the model, quantities in SI units (metres,
//! radians, seconds, m/s) and code-list values by name (a code this version does not know
//! by its number). Unknown fields are refused, so a typo is an error, not a default.
//!
//! ```json
//! {"type":"cam","station_id":7,"generation_time":1234,"station_type":"iav",
//!  "current_position":{"x":12.345,"y":-6.789}}
//! ```

use coop_core::message::{AckMcm, Cam, Cpm, Denm, Mcm, Message, MessageKind};
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::codec::{check_expected, check_size};
use crate::error::field_path;
use crate::{Codec, CodecId, DecodeError, DecodeErrorKind};

/// The largest input accepted (a CPM with 128 objects is about 40 KiB of JSON).
const MAX_INPUT: usize = 1024 * 1024;

/// The JSON codec.
#[derive(Debug, Clone, Copy, Default)]
pub struct Json;

impl Json {
    /// The largest input the decoder accepts.
    pub const MAX_INPUT: usize = MAX_INPUT;
}

impl Codec for Json {
    fn id(&self) -> CodecId {
        CodecId::Json
    }

    fn encode_into(&self, message: &Message, out: &mut Vec<u8>) {
        // Writing to a Vec cannot fail, and the model holds only finite numbers.
        serde_json::to_writer(out, message).expect("JSON encoding of a coop message into a Vec");
    }

    fn decode_message(
        &self,
        bytes: &[u8],
        expected: Option<MessageKind>,
    ) -> Result<Message, DecodeError> {
        decode(bytes, expected)
    }
}

fn error(kind: DecodeErrorKind) -> DecodeError {
    DecodeError::new(CodecId::Json, kind)
}

fn invalid(field: &str, reason: impl Into<String>) -> DecodeError {
    error(DecodeErrorKind::Invalid {
        field: field.to_owned(),
        reason: reason.into(),
    })
}

fn decode(bytes: &[u8], expected: Option<MessageKind>) -> Result<Message, DecodeError> {
    check_size(CodecId::Json, bytes, MAX_INPUT)?;
    // Two steps, so that errors inside the message name their field: serde's tagged
    // enums buffer their content and lose the path.
    let value: Value = serde_json::from_slice(bytes).map_err(|cause| {
        error(DecodeErrorKind::Syntax {
            line: cause.line(),
            column: cause.column(),
            reason: cause.to_string(),
        })
    })?;
    let Value::Object(mut fields) = value else {
        return Err(invalid("message", "a message is a JSON object"));
    };
    let kind = match fields.remove("type") {
        Some(Value::String(name)) => MessageKind::from_name(&name)
            .ok_or_else(|| invalid("type", format!("unknown message type {name:?}")))?,
        Some(_) => return Err(invalid("type", "the type is a string")),
        None => return Err(invalid("type", "missing: a message names its \"type\"")),
    };
    check_expected(CodecId::Json, expected, kind)?;
    let body = Value::Object(fields);
    match kind {
        MessageKind::Cam => body_of::<Cam>(kind, body).map(Message::Cam),
        MessageKind::Denm => body_of::<Denm>(kind, body).map(Message::Denm),
        MessageKind::Cpm => body_of::<Cpm>(kind, body).map(Message::Cpm),
        MessageKind::Mcm => body_of::<Mcm>(kind, body).map(Message::Mcm),
        MessageKind::AckMcm => body_of::<AckMcm>(kind, body).map(Message::AckMcm),
    }
}

fn body_of<T: DeserializeOwned>(kind: MessageKind, body: Value) -> Result<T, DecodeError> {
    serde_path_to_error::deserialize(body).map_err(|cause| {
        let field = field_path(kind, &cause.path().to_string());
        invalid(&field, cause.into_inner().to_string())
    })
}
