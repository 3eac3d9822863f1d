//! Bit-level reading and writing, most significant bit first (X.691 unaligned).

use coop_core::{Bounded, RangeError};

use crate::{CodecId, DecodeError, DecodeErrorKind};

/// Bits needed for a constrained whole number in `min..=max` (X.691 §11.5.7, unaligned):
/// the bit length of `max - min`.
pub(crate) const fn range_bits(min: i64, max: i64) -> u32 {
    let span = (max as i128 - min as i128) as u128;
    128 - span.leading_zeros()
}

/// Appends bits to a byte vector.
pub(crate) struct BitWriter<'a> {
    out: &'a mut Vec<u8>,
    /// Bits not yet written out, in the low `pending` bits; always fewer than 8.
    acc: u64,
    pending: u32,
}

impl<'a> BitWriter<'a> {
    pub(crate) fn new(out: &'a mut Vec<u8>) -> Self {
        Self {
            out,
            acc: 0,
            pending: 0,
        }
    }

    /// Writes the low `count` bits of `value`.
    #[inline]
    pub(crate) fn bits(&mut self, value: u64, count: u32) {
        debug_assert!(
            count == 64 || value >> count == 0,
            "value wider than its field"
        );
        if count > 56 {
            self.bits(value >> 32, count - 32);
            self.bits(value & 0xffff_ffff, 32);
            return;
        }
        if count == 0 {
            return;
        }
        self.acc = (self.acc << count) | value;
        self.pending += count;
        while self.pending >= 8 {
            self.pending -= 8;
            // Truncation keeps the byte just completed.
            self.out.push((self.acc >> self.pending) as u8);
        }
        self.acc &= (1 << self.pending) - 1;
    }

    #[inline]
    pub(crate) fn bool(&mut self, value: bool) {
        self.bits(u64::from(value), 1);
    }

    /// A constrained whole number: the offset from the type's minimum, in minimal bits.
    #[inline]
    pub(crate) fn bounded<T: Bounded>(&mut self, value: T) {
        let bits = const { range_bits(T::MIN, T::MAX) };
        // The model keeps value in MIN..=MAX, so the offset is non-negative and fits.
        self.bits((value.to_wire() - T::MIN) as u64, bits);
    }

    /// Pads the last byte with zero bits (X.691 §11.1).
    pub(crate) fn finish(self) {
        if self.pending > 0 {
            // Truncation keeps the last partial byte, shifted to its top.
            self.out.push((self.acc << (8 - self.pending)) as u8);
        }
    }
}

/// Reads bits from a byte slice, keeping the path of the field being read for errors.
pub(crate) struct BitReader<'a> {
    data: &'a [u8],
    pos: usize,
    path: [&'static str; 4],
    depth: usize,
}

impl<'a> BitReader<'a> {
    pub(crate) fn new(data: &'a [u8]) -> Self {
        Self {
            data,
            pos: 0,
            path: [""; 4],
            depth: 0,
        }
    }

    /// Enters a component: errors until the matching [`leave`](Self::leave) name it.
    pub(crate) fn enter(&mut self, name: &'static str) {
        debug_assert!(
            self.depth < self.path.len(),
            "nesting deeper than the module"
        );
        if let Some(slot) = self.path.get_mut(self.depth) {
            *slot = name;
        }
        self.depth += 1;
    }

    pub(crate) fn leave(&mut self) {
        self.depth -= 1;
    }

    pub(crate) fn field(&self, name: &str) -> String {
        let mut path = String::new();
        for part in self.path.iter().take(self.depth) {
            path.push_str(part);
            path.push('.');
        }
        path.push_str(name);
        path
    }

    pub(crate) fn error(&self, kind: DecodeErrorKind) -> DecodeError {
        DecodeError::new(CodecId::Uper, kind)
    }

    pub(crate) fn position(&self) -> usize {
        self.pos
    }

    /// Reads `count` bits (at most 64) as an unsigned number.
    #[inline]
    pub(crate) fn bits(&mut self, count: u32, name: &'static str) -> Result<u64, DecodeError> {
        if count > 56 {
            let high = self.bits(count - 32, name)?;
            let low = self.bits(32, name)?;
            return Ok(high << 32 | low);
        }
        if count == 0 {
            return Ok(0);
        }
        let end = self.pos + count as usize;
        if end > self.data.len() * 8 {
            return Err(self.error(DecodeErrorKind::Truncated {
                field: self.field(name),
                at_bit: self.pos,
            }));
        }
        let first = self.pos / 8;
        let word = match self.data.get(first..first + 8) {
            // One unaligned load where eight bytes remain; copying a shorter tail is the
            // slow path of the last bytes only.
            Some(eight) => u64::from_be_bytes(eight.try_into().unwrap_or([0; 8])),
            None => {
                let mut word = [0u8; 8];
                let tail = &self.data[first..];
                word[..tail.len()].copy_from_slice(tail);
                u64::from_be_bytes(word)
            }
        };
        // count <= 56 and the offset in the first byte <= 7, so the bits sit in one word.
        let value = (word << (self.pos % 8)) >> (64 - count);
        self.pos = end;
        Ok(value)
    }

    #[inline]
    pub(crate) fn bool(&mut self, name: &'static str) -> Result<bool, DecodeError> {
        Ok(self.bits(1, name)? == 1)
    }

    /// A constrained whole number of type `T`, range-checked.
    #[inline]
    pub(crate) fn bounded<T: Bounded>(&mut self, name: &'static str) -> Result<T, DecodeError> {
        let bits = const { range_bits(T::MIN, T::MAX) };
        let at_bit = self.pos;
        let offset = self.bits(bits, name)?;
        // offset < 2^bits <= 2 * (MAX - MIN + 1), far inside i64 for every field of the module.
        let value = T::MIN.saturating_add(offset as i64);
        T::from_wire(value).map_err(|error| self.range_error(error, name, at_bit))
    }

    /// The index of a closed ENUMERATED with `count` root values.
    pub(crate) fn enumerated(
        &mut self,
        count: u64,
        name: &'static str,
    ) -> Result<u64, DecodeError> {
        let bits = 64 - (count - 1).leading_zeros();
        let at_bit = self.pos;
        let index = self.bits(bits, name)?;
        if index < count {
            Ok(index)
        } else {
            Err(self.error(DecodeErrorKind::UnknownEnumValue {
                field: self.field(name),
                value: index,
                at_bit,
            }))
        }
    }

    fn range_error(&self, error: RangeError, name: &'static str, at_bit: usize) -> DecodeError {
        let kind = match error {
            RangeError::OutOfRange {
                value, min, max, ..
            } => DecodeErrorKind::OutOfRange {
                field: self.field(name),
                value,
                min,
                max,
                at_bit,
            },
            other => DecodeErrorKind::Invalid {
                field: self.field(name),
                reason: other.to_string(),
            },
        };
        self.error(kind)
    }

    /// Skips the extension additions of a SEQUENCE whose extension bit was set (X.691
    /// §19.7–19.9): a count, a presence bitmap, then each addition as an open type. This
    /// version knows no additions, so it reads past them.
    pub(crate) fn skip_extension_additions(&mut self) -> Result<(), DecodeError> {
        let at_bit = self.pos;
        // Normally small length: 0 then (count - 1) in 6 bits; larger counts are refused.
        if self.bool("extension count")? {
            return Err(self.error(DecodeErrorKind::LengthTooLarge {
                field: self.field("extension count"),
                length: 65,
                max: 64,
                at_bit,
            }));
        }
        let count = self.bits(6, "extension count")? as u32 + 1;
        let present = self.bits(count, "extension presence")?;
        for _ in 0..present.count_ones() {
            let length = self.open_type_length()?;
            let at_bit = self.pos;
            let available = (self.data.len() * 8 - self.pos) / 8;
            if length > available {
                return Err(self.error(DecodeErrorKind::LengthBeyondInput {
                    field: self.field("extension"),
                    length,
                    available,
                    at_bit,
                }));
            }
            self.pos += length * 8;
        }
        Ok(())
    }

    /// An unconstrained length determinant in octets (X.691 §11.9.3.6–8). Fragmented
    /// lengths (16 K and more) are refused: nothing in this module comes near them.
    fn open_type_length(&mut self) -> Result<usize, DecodeError> {
        let at_bit = self.pos;
        if !self.bool("extension length")? {
            return Ok(self.bits(7, "extension length")? as usize);
        }
        if !self.bool("extension length")? {
            return Ok(self.bits(14, "extension length")? as usize);
        }
        let blocks = self.bits(6, "extension length")?;
        Err(self.error(DecodeErrorKind::LengthTooLarge {
            field: self.field("extension length"),
            length: blocks * 16_384,
            max: 16_383,
            at_bit,
        }))
    }

    /// Checks that the input ends here: only zero padding bits are left in the last byte.
    pub(crate) fn finish(&self) -> Result<(), DecodeError> {
        let used = self.pos.div_ceil(8);
        if used < self.data.len() {
            return Err(self.error(DecodeErrorKind::TrailingBytes {
                extra: self.data.len() - used,
            }));
        }
        let padding = (8 - self.pos % 8) % 8;
        let last = self.data.last().copied().unwrap_or(0);
        if padding > 0 && last & ((1u8 << padding) - 1) != 0 {
            return Err(self.error(DecodeErrorKind::NonZeroPadding));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_bits_is_the_bit_length_of_the_span() {
        assert_eq!(range_bits(0, 0), 0);
        assert_eq!(range_bits(0, 1), 1);
        assert_eq!(range_bits(0, 7), 3);
        assert_eq!(range_bits(0, 128), 8);
        assert_eq!(range_bits(0, 3599), 12);
        assert_eq!(range_bits(-10_000_000, 10_000_000), 25);
        assert_eq!(range_bits(0, i64::from(u32::MAX)), 32);
    }

    #[test]
    fn writes_and_reads_back_fields_across_byte_boundaries() {
        let fields: [(u64, u32); 7] = [
            (1, 1),
            (0x1ff, 9),
            (0, 3),
            (u64::MAX, 64),
            (5, 3),
            (0xabcdef, 24),
            (1, 57),
        ];
        let mut out = Vec::new();
        let mut writer = BitWriter::new(&mut out);
        for (value, bits) in fields {
            writer.bits(value, bits);
        }
        writer.finish();
        let total: u32 = fields.iter().map(|(_, bits)| bits).sum();
        assert_eq!(out.len(), total.div_ceil(8) as usize);
        let mut reader = BitReader::new(&out);
        for (value, bits) in fields {
            assert_eq!(reader.bits(bits, "f").unwrap(), value);
        }
        reader.finish().unwrap();
        assert!(reader.bits(8, "f").is_err());
    }

    #[test]
    fn refuses_nonzero_padding_and_trailing_bytes() {
        let mut reader = BitReader::new(&[0b1010_0001]);
        reader.bits(4, "f").unwrap();
        assert_eq!(
            *reader.finish().unwrap_err().kind(),
            DecodeErrorKind::NonZeroPadding
        );
        let mut reader = BitReader::new(&[0xff, 0]);
        reader.bits(8, "f").unwrap();
        assert_eq!(
            *reader.finish().unwrap_err().kind(),
            DecodeErrorKind::TrailingBytes { extra: 1 }
        );
    }
}
