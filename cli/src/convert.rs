//! `coop encode` and `coop decode`: JSON lines to encoded bytes and back, for scripts and
//! other languages.

use std::io::{BufRead, Write};

use clap::Args;
use coop::codec::{Codec, CodecId, Json};

use super::{CliError, codec_of, hex};

#[derive(Debug, Args)]
pub(super) struct ConvertArgs {
    /// The wire codec: uper, bincode, json or cdr.
    #[arg(long, default_value = "uper")]
    codec: CodecId,
    /// One message as raw bytes instead of hex lines (`encode` writes them, `decode` reads them).
    #[arg(long)]
    raw: bool,
}

/// JSON messages in, encoded messages out.
pub(super) fn encode(
    args: &ConvertArgs,
    mut input: impl BufRead,
    mut output: impl Write,
) -> Result<(), CliError> {
    let codec = codec_of(args.codec)?;
    if args.raw {
        // One message, which may span lines (pretty-printed JSON).
        let mut text = Vec::new();
        input.read_to_end(&mut text)?;
        let message = Json.decode(&text).map_err(|error| CliError::Input {
            line: 1,
            reason: error.to_string(),
        })?;
        output.write_all(&codec.encode(&message))?;
        return Ok(output.flush()?);
    }
    for_each_line(input, |line, text| {
        let message = Json
            .decode(text.as_bytes())
            .map_err(|error| CliError::Input {
                line,
                reason: error.to_string(),
            })?;
        writeln!(output, "{}", hex::encode(&codec.encode(&message)))?;
        Ok(())
    })?;
    Ok(output.flush()?)
}

/// Encoded messages in, JSON messages out.
pub(super) fn decode(
    args: &ConvertArgs,
    mut input: impl BufRead,
    mut output: impl Write,
) -> Result<(), CliError> {
    let codec = codec_of(args.codec)?;
    let mut write_json = |line: usize, bytes: &[u8]| -> Result<(), CliError> {
        let message = codec.decode(bytes).map_err(|error| CliError::Input {
            line,
            reason: error.to_string(),
        })?;
        output.write_all(&Json.encode(&message))?;
        output.write_all(b"\n")?;
        Ok(())
    };
    if args.raw {
        let mut bytes = Vec::new();
        input.read_to_end(&mut bytes)?;
        write_json(1, &bytes)?;
    } else {
        for_each_line(input, |line, text| {
            let bytes = hex::decode(text).map_err(|reason| CliError::Input { line, reason })?;
            write_json(line, &bytes)
        })?;
    }
    Ok(output.flush()?)
}

/// Calls `each` with the number (from 1) and the trimmed text of every non-blank line.
fn for_each_line(
    input: impl BufRead,
    mut each: impl FnMut(usize, &str) -> Result<(), CliError>,
) -> Result<(), CliError> {
    for (index, line) in input.lines().enumerate() {
        let line = line.map_err(|error| match error.kind() {
            std::io::ErrorKind::InvalidData => CliError::Input {
                line: index + 1,
                reason: "not UTF-8 text".into(),
            },
            _ => CliError::Io(error),
        })?;
        let text = line.trim();
        if !text.is_empty() {
            each(index + 1, text)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `coop encode` (or `decode`) on `input`: what it wrote, and how it ended.
    fn run(decoding: bool, codec: CodecId, input: &str) -> (String, Result<(), CliError>) {
        let args = ConvertArgs { codec, raw: false };
        let mut output = Vec::new();
        let result = if decoding {
            decode(&args, input.as_bytes(), &mut output)
        } else {
            encode(&args, input.as_bytes(), &mut output)
        };
        (String::from_utf8(output).unwrap(), result)
    }

    const CAM: &str = r#"{"type":"cam","station_id":7,"generation_time":1234,"station_type":"iav","current_position":{"x":12.345,"y":-6.789}}"#;
    const CAM_UPER: &str = "01010000000701348044c635ca61efec";

    #[test]
    fn encodes_each_line_and_decodes_it_back() {
        let (hex_lines, result) = run(false, CodecId::Uper, &format!("{CAM}\n\n{CAM}\n"));
        result.unwrap();
        assert_eq!(hex_lines, format!("{CAM_UPER}\n").repeat(2));
        let (json, result) = run(true, CodecId::Uper, &hex_lines);
        result.unwrap();
        assert_eq!(json, format!("{CAM}\n{CAM}\n"));
    }

    #[test]
    fn stops_at_a_bad_line_naming_it_and_the_field_after_writing_the_good_ones() {
        let bad = CAM.replace("12.345", "20000");
        let (written, result) = run(false, CodecId::Bincode, &format!("{CAM}\n{bad}\n{CAM}\n"));
        assert_eq!(written.lines().count(), 1);
        let message = result.unwrap_err().to_string();
        assert!(
            message.starts_with("line 2: json: cam.current_position.x"),
            "{message}"
        );

        let (written, result) = run(true, CodecId::Uper, &format!("{CAM_UPER}\n0101ff\n"));
        assert_eq!(written.lines().count(), 1);
        let message = result.unwrap_err().to_string();
        assert!(
            message.starts_with("line 2: uper: input ends inside header.station_id"),
            "{message}"
        );

        let (_, result) = run(true, CodecId::Uper, "0g\n");
        assert!(
            result
                .unwrap_err()
                .to_string()
                .starts_with("line 1: not hex")
        );
    }
}
