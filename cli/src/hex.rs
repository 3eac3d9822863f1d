//! Lower-case hexadecimal, the line format of `coop encode` and `coop decode`.

use std::fmt::Write;

pub(super) fn encode(bytes: &[u8]) -> String {
    let mut text = String::with_capacity(bytes.len() * 2);
    for byte in bytes {
        // Writing to a String cannot fail.
        let _ = write!(text, "{byte:02x}");
    }
    text
}

pub(super) fn decode(text: &str) -> Result<Vec<u8>, String> {
    if !text.len().is_multiple_of(2) {
        return Err(format!("odd number of hex digits ({})", text.len()));
    }
    text.as_bytes()
        .chunks(2)
        .enumerate()
        .map(|(index, pair)| match pair {
            // Checked digit by digit: from_str_radix alone would take a leading '+'.
            [high, low] if high.is_ascii_hexdigit() && low.is_ascii_hexdigit() => {
                Ok(digit(*high) << 4 | digit(*low))
            }
            _ => Err(format!("not hex at character {}", index * 2 + 1)),
        })
        .collect()
}

/// The value of an ASCII hex digit (the caller checked that it is one).
fn digit(c: u8) -> u8 {
    match c {
        b'0'..=b'9' => c - b'0',
        b'a'..=b'f' => c - b'a' + 10,
        _ => c - b'A' + 10,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn round_trips_and_refuses_what_is_not_hex() {
        assert_eq!(super::encode(&[0x01, 0xab, 0xff]), "01abff");
        assert_eq!(super::decode("01abFF"), Ok(vec![0x01, 0xab, 0xff]));
        assert!(super::decode("abc").is_err());
        assert!(super::decode("zz").unwrap_err().contains("character 1"));
        assert!(super::decode("+1").is_err());
    }
}
