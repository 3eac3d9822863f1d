//! Reading keys chunk by chunk.

use crate::codes::StationType;

use super::*;

/// A station type in a key: its name when it has one, else its code (as its `Display`).
pub(super) fn parse_station_type(chunk: &str) -> Option<StationType> {
    StationType::from_name(chunk).or_else(|| chunk.parse().ok().map(StationType::from_code))
}

/// The chunks of a key after its site.
pub(super) struct ChunkParser<'a> {
    pub(super) key: &'a str,
    pub(super) chunks: Chunks<'a>,
}

/// The `/`-separated chunks of a key, as `split('/')` gives them: a byte search, which
/// costs a fraction of the general pattern search on keys this short (every message a
/// station is handed has its key parsed).
pub(super) struct Chunks<'a>(pub(super) Option<&'a str>);

impl<'a> Iterator for Chunks<'a> {
    type Item = &'a str;

    fn next(&mut self) -> Option<&'a str> {
        let rest = self.0?;
        match rest.bytes().position(|b| b == b'/') {
            Some(at) => {
                self.0 = Some(&rest[at + 1..]);
                Some(&rest[..at])
            }
            None => {
                self.0 = None;
                Some(rest)
            }
        }
    }
}

impl<'a> ChunkParser<'a> {
    pub(super) fn next(&mut self) -> Option<&'a str> {
        self.chunks.next()
    }

    /// The next chunk as a decimal number, without sign or leading zeros, so that every
    /// number has exactly one key.
    pub(super) fn number<N: TryFrom<u64>, T>(
        &mut self,
        what: &'static str,
        make: impl FnOnce(N) -> T,
    ) -> Result<T, KeyError> {
        let chunk = self.chunks.next().unwrap_or_default();
        match canonical_decimal(chunk).and_then(|n| N::try_from(n).ok()) {
            Some(n) => Ok(make(n)),
            None => Err(KeyError::BadNumber {
                key: self.key.to_owned(),
                chunk: chunk.to_owned(),
                what,
            }),
        }
    }
}

impl ChunkParser<'_> {
    /// The next three chunks as a tile: its size, then x and y (signed, written the one
    /// way: no `+`, no `-0`, no leading zero).
    pub(super) fn tile(&mut self) -> Result<Tile, KeyError> {
        let size = self.number("tile size", |size: u16| size)?;
        if !(1..=Tiling::MAX_SIZE).contains(&size) {
            return Err(KeyError::BadTileSize(u32::from(size)));
        }
        let mut coordinate = || {
            let chunk = self.chunks.next().unwrap_or_default();
            let value = match chunk.strip_prefix('-') {
                Some(digits) => canonical_decimal(digits)
                    .filter(|&n| n != 0)
                    .and_then(|n| i64::try_from(n).ok())
                    .map(|n| -n),
                None => canonical_decimal(chunk).and_then(|n| i64::try_from(n).ok()),
            };
            value
                .and_then(|n| i32::try_from(n).ok())
                .ok_or_else(|| KeyError::BadNumber {
                    key: self.key.to_owned(),
                    chunk: chunk.to_owned(),
                    what: "tile coordinate",
                })
        };
        let x = coordinate()?;
        let y = coordinate()?;
        Ok(Tile { size, x, y })
    }
}

/// `chunk` as a number if it is written the one way: digits only, no leading zero.
pub(super) fn canonical_decimal(chunk: &str) -> Option<u64> {
    let bytes = chunk.as_bytes();
    if bytes.is_empty() || (bytes[0] == b'0' && bytes.len() > 1) {
        return None;
    }
    bytes.iter().try_fold(0u64, |n, &b| {
        let digit = b.checked_sub(b'0').filter(|d| *d <= 9)?;
        n.checked_mul(10)?.checked_add(u64::from(digit))
    })
}
