//! Bit-level reading and writing, most significant bit first (X.691 unaligned).

use coop_core::{Bounded, RangeError};

pub(crate) use crate::error::{within, within_element};
use crate::{CodecId, DecodeError, DecodeErrorKind};

/// Bits needed for a constrained whole number in `min..=max` (X.691 §11.5.7, unaligned):
/// the bit length of `max - min`.
pub(crate) const fn range_bits(min: i64, max: i64) -> u32 {
    let span = (max as i128 - min as i128) as u128;
    128 - span.leading_zeros()
}

/// Appends bits to a byte vector, eight bytes at a time.
pub(crate) struct BitWriter<'a> {
    out: &'a mut Vec<u8>,
    /// Bits not yet written out, from the top; `used` of them, always fewer than 64.
    acc: u64,
    used: u32,
}

impl<'a> BitWriter<'a> {
    pub(crate) fn new(out: &'a mut Vec<u8>) -> Self {
        Self {
            out,
            acc: 0,
            used: 0,
        }
    }

    /// Writes the low `count` bits of `value`.
    #[inline(always)]
    pub(crate) fn bits(&mut self, value: u64, count: u32) {
        debug_assert!(
            count == 64 || value >> count == 0,
            "value wider than its field"
        );
        if count == 0 {
            return;
        }
        let free = 64 - self.used;
        if count < free {
            self.acc |= value << (free - count);
            self.used += count;
        } else {
            // The word is full: out with it, and keep what did not fit (fewer than 64).
            let rest = count - free;
            self.acc |= value >> rest;
            self.out.extend_from_slice(&self.acc.to_be_bytes());
            self.acc = if rest == 0 { 0 } else { value << (64 - rest) };
            self.used = rest;
        }
    }

    #[inline]
    pub(crate) fn bool(&mut self, value: bool) {
        self.bits(u64::from(value), 1);
    }

    /// A constrained whole number: the offset from the type's minimum, in minimal bits.
    #[inline(always)]
    pub(crate) fn bounded<T: Bounded>(&mut self, value: T) {
        let bits = const { bits_of::<T>() };
        // The model keeps value in MIN..=MAX, so the offset is non-negative and fits.
        self.bits((value.to_wire() - T::MIN) as u64, bits);
    }

    /// Writes out the bits left, the last byte padded with zero bits (X.691 §11.1).
    pub(crate) fn finish(self) {
        let bytes = self.used.div_ceil(8) as usize;
        self.out.extend_from_slice(&self.acc.to_be_bytes()[..bytes]);
    }
}

/// Reads bits from a byte slice.
pub(crate) struct BitReader<'a> {
    data: &'a [u8],
    /// The next bits, from the top; `ahead` of them are input (the bits below are the
    /// input's next ones, or zeros at its end).
    window: u64,
    ahead: u32,
    /// The first byte not yet in the window: `8 * next - ahead` bits have been read.
    next: usize,
}

impl<'a> BitReader<'a> {
    pub(crate) fn new(data: &'a [u8]) -> Self {
        Self {
            data,
            window: 0,
            ahead: 0,
            next: 0,
        }
    }

    /// The name of field `name` in errors: the components round it are added on the
    /// way out (see [`within`]).
    pub(crate) fn field(&self, name: &str) -> String {
        name.to_owned()
    }

    #[cold]
    pub(crate) fn error(&self, kind: DecodeErrorKind) -> DecodeError {
        DecodeError::new(CodecId::Uper, kind)
    }

    /// Bits read so far.
    #[inline(always)]
    pub(crate) fn position(&self) -> usize {
        self.next * 8 - self.ahead as usize
    }

    /// Reads `count` bits (at most 64) as an unsigned number.
    #[inline(always)]
    pub(crate) fn bits(&mut self, count: u32, name: &'static str) -> Result<u64, DecodeError> {
        // `count` is a constant at nearly every call, so this branch folds away.
        if count > 56 {
            return self.wide_bits(count, name);
        }
        self.narrow_bits(count, name)
    }

    #[inline(never)]
    fn wide_bits(&mut self, count: u32, name: &'static str) -> Result<u64, DecodeError> {
        let high = self.narrow_bits(count - 32, name)?;
        let low = self.narrow_bits(32, name)?;
        Ok(high << 32 | low)
    }

    /// [`bits`](Self::bits) of at most 56.
    #[inline(always)]
    fn narrow_bits(&mut self, count: u32, name: &'static str) -> Result<u64, DecodeError> {
        if count == 0 {
            return Ok(0);
        }
        // Reading checks the input's end only when the window runs short.
        if self.ahead < count {
            self.refill();
            if self.ahead < count {
                return Err(self.truncated(name));
            }
        }
        let value = self.window >> (64 - count);
        self.window <<= count;
        self.ahead -= count;
        Ok(value)
    }

    /// Tops the window up to at least 56 bits, or to the end of the input. Where eight
    /// bytes remain, one load: it may bring a part of the next byte too, the same bits
    /// that the next refill brings again (F. Giesen's branchless refill).
    #[inline(always)]
    fn refill(&mut self) {
        match self.data.get(self.next..self.next + 8) {
            Some(eight) => {
                let word = u64::from_be_bytes(eight.try_into().unwrap_or([0; 8]));
                self.window |= word >> self.ahead;
                self.next += (63 - self.ahead as usize) / 8;
                self.ahead |= 56;
            }
            None => self.refill_tail(),
        }
    }

    /// [`refill`](Self::refill) in the last seven bytes: the bytes left as the top of a
    /// word, zeros below, from one load of the input's last eight.
    #[inline(never)]
    fn refill_tail(&mut self) {
        let len = self.data.len();
        let left = len.saturating_sub(self.next);
        if left == 0 {
            return;
        }
        let word = match self.data.get(len.wrapping_sub(8)..) {
            Some(last) if len >= 8 => {
                u64::from_be_bytes(last.try_into().unwrap_or([0; 8])) << (8 * (8 - left))
            }
            _ => self.data[self.next..]
                .iter()
                .enumerate()
                .fold(0, |word, (i, &byte)| word | u64::from(byte) << (56 - 8 * i)),
        };
        let taken = left.min((63 - self.ahead as usize) / 8);
        self.window |= word >> self.ahead;
        self.next += taken;
        self.ahead += 8 * taken as u32;
    }

    /// Moves to bit `pos`, inside the input.
    fn seek(&mut self, pos: usize) {
        self.next = pos / 8;
        (self.window, self.ahead) = (0, 0);
        // Inside the input, so it cannot fail; the window is filled from there on.
        let _ = self.narrow_bits((pos % 8) as u32, "");
    }

    #[cold]
    #[inline(never)]
    fn truncated(&self, name: &'static str) -> DecodeError {
        self.error(DecodeErrorKind::Truncated {
            field: self.field(name),
            at_bit: self.position(),
        })
    }

    #[inline]
    pub(crate) fn bool(&mut self, name: &'static str) -> Result<bool, DecodeError> {
        Ok(self.bits(1, name)? == 1)
    }

    /// A constrained whole number of type `T`, range-checked.
    #[inline(always)]
    pub(crate) fn bounded<T: Bounded>(&mut self, name: &'static str) -> Result<T, DecodeError> {
        let bits = const { bits_of::<T>() };
        let at_bit = self.position();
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
        let at_bit = self.position();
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

    #[cold]
    #[inline(never)]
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
        let at_bit = self.position();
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
            let at_bit = self.position();
            let available = (self.data.len() * 8 - self.position()) / 8;
            if length > available {
                return Err(self.error(DecodeErrorKind::LengthBeyondInput {
                    field: self.field("extension"),
                    length,
                    available,
                    at_bit,
                }));
            }
            self.seek(self.position() + length * 8);
        }
        Ok(())
    }

    /// An unconstrained length determinant in octets (X.691 §11.9.3.6–8). Fragmented
    /// lengths (16 K and more) are refused: nothing in this module comes near them.
    fn open_type_length(&mut self) -> Result<usize, DecodeError> {
        let at_bit = self.position();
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
        let used = self.position().div_ceil(8);
        if used < self.data.len() {
            return Err(self.error(DecodeErrorKind::TrailingBytes {
                extra: self.data.len() - used,
            }));
        }
        let padding = (8 - self.position() % 8) % 8;
        let last = self.data.last().copied().unwrap_or(0);
        if padding > 0 && last & ((1u8 << padding) - 1) != 0 {
            return Err(self.error(DecodeErrorKind::NonZeroPadding));
        }
        Ok(())
    }
}

/// The most bytes a [`FixedReader`] or [`FixedWriter`] holds.
pub(crate) const FIXED_MAX_BYTES: usize = 32;

/// Bits needed for a constrained whole number of type `T` (see [`range_bits`]).
pub(crate) const fn bits_of<T: Bounded>() -> u32 {
    range_bits(T::MIN, T::MAX)
}

/// The bits of a message whose every field has a place known in advance (a shape with no
/// optional field left to the input, no list, no extension): at most
/// [`FIXED_MAX_BYTES`], held as four words. Each field is then two shifts of a word pair
/// at an offset that inlining turns into a constant: none of what [`BitReader`] does per
/// field to keep its window filled and check the input's end.
pub(crate) struct FixedReader {
    words: [u64; 4],
    /// Bits read so far.
    at: u32,
}

impl FixedReader {
    /// The reader of `data` if it is `len` bytes long (`len` at most [`FIXED_MAX_BYTES`]).
    #[inline(always)]
    pub(crate) fn new(data: &[u8], len: usize) -> Option<Self> {
        if data.len() != len || len > FIXED_MAX_BYTES {
            return None;
        }
        let mut padded = [0u8; FIXED_MAX_BYTES];
        padded[..len].copy_from_slice(data);
        let words = std::array::from_fn(|i| {
            let mut word = [0; 8];
            word.copy_from_slice(&padded[8 * i..8 * i + 8]);
            u64::from_be_bytes(word)
        });
        Some(Self { words, at: 0 })
    }

    /// The next `count` bits (1 to 64), zeros past the input's end.
    #[inline(always)]
    pub(crate) fn bits(&mut self, count: u32) -> u64 {
        debug_assert!((1..=64).contains(&count));
        let word = (self.at / 64) as usize;
        let high = u128::from(self.words.get(word).copied().unwrap_or(0)) << 64;
        let low = u128::from(self.words.get(word + 1).copied().unwrap_or(0));
        let value = ((high | low) << (self.at % 64)) >> (128 - count);
        self.at += count;
        value as u64
    }

    #[inline(always)]
    pub(crate) fn bool(&mut self) -> bool {
        self.bits(1) == 1
    }

    /// A constrained whole number of type `T`, or `None` where it is out of its range.
    #[inline(always)]
    pub(crate) fn bounded<T: Bounded>(&mut self) -> Option<T> {
        let offset = self.bits(const { bits_of::<T>() });
        T::from_wire(T::MIN.saturating_add(offset as i64)).ok()
    }

    /// Bits read so far.
    #[inline(always)]
    pub(crate) fn position(&self) -> u32 {
        self.at
    }
}

/// Writes a message of a shape whose every field has a place known in advance (see
/// [`FixedReader`]) into four words, then out in one copy.
pub(crate) struct FixedWriter {
    words: [u64; 4],
    /// Bits written so far.
    at: u32,
}

impl FixedWriter {
    #[inline(always)]
    pub(crate) fn new() -> Self {
        Self {
            words: [0; 4],
            at: 0,
        }
    }

    /// Writes the low `count` bits (1 to 64) of `value`.
    #[inline(always)]
    pub(crate) fn bits(&mut self, value: u64, count: u32) {
        debug_assert!((1..=64).contains(&count));
        debug_assert!(
            count == 64 || value >> count == 0,
            "value wider than its field"
        );
        debug_assert!(self.at + count <= 8 * FIXED_MAX_BYTES as u32);
        let word = (self.at / 64) as usize;
        let placed = u128::from(value) << (128 - self.at % 64 - count);
        if let Some(high) = self.words.get_mut(word) {
            *high |= (placed >> 64) as u64;
        }
        if let Some(low) = self.words.get_mut(word + 1) {
            *low |= placed as u64;
        }
        self.at += count;
    }

    #[inline(always)]
    pub(crate) fn bool(&mut self, value: bool) {
        self.bits(u64::from(value), 1);
    }

    #[inline(always)]
    pub(crate) fn bounded<T: Bounded>(&mut self, value: T) {
        // The model keeps value in MIN..=MAX, so the offset is non-negative and fits.
        self.bits((value.to_wire() - T::MIN) as u64, const { bits_of::<T>() });
    }

    /// Bits written so far.
    #[inline(always)]
    pub(crate) fn position(&self) -> u32 {
        self.at
    }

    /// Appends the bits written to `out`, the last byte padded with zero bits.
    #[inline(always)]
    pub(crate) fn finish(self, out: &mut Vec<u8>) {
        let mut bytes = [0u8; FIXED_MAX_BYTES];
        for (chunk, word) in bytes.chunks_exact_mut(8).zip(self.words) {
            chunk.copy_from_slice(&word.to_be_bytes());
        }
        out.extend_from_slice(&bytes[..self.at.div_ceil(8) as usize]);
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

    /// Bit `i` of `data`, most significant first: the definition the reader must match.
    fn bit(data: &[u8], i: usize) -> u64 {
        u64::from(data[i / 8] >> (7 - i % 8) & 1)
    }

    proptest::proptest! {
        /// Whatever the fields, the writer's bytes are their bits one after the other,
        /// padded with zeros to a whole byte, after what the vector already held.
        #[test]
        fn writes_the_bits_of_any_fields(
            fields in proptest::collection::vec((proptest::prelude::any::<u64>(), 0u32..=64), 0..40),
            before in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..3),
        ) {
            let fields: Vec<(u64, u32)> = fields
                .into_iter()
                .map(|(value, width)| (if width == 64 { value } else { value & ((1 << width) - 1) }, width))
                .collect();
            let mut out = before.clone();
            let mut writer = BitWriter::new(&mut out);
            for &(value, width) in &fields {
                writer.bits(value, width);
            }
            writer.finish();
            let mut expected_bits = Vec::new();
            for &(value, width) in &fields {
                expected_bits.extend((0..width).rev().map(|i| (value >> i) & 1 == 1));
            }
            let mut expected = before;
            for chunk in expected_bits.chunks(8) {
                expected.push(chunk.iter().enumerate().fold(0u8, |byte, (i, &bit)| byte | u8::from(bit) << (7 - i)));
            }
            proptest::prop_assert_eq!(out, expected);
        }

        /// Whatever the input's length (the tail of fewer than eight bytes included) and
        /// however it is cut into fields, the reader gives the input's bits, then refuses
        /// the field that runs past the end, at the bit where it starts.
        #[test]
        fn reads_the_input_bit_by_bit_in_any_cut(
            data in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..24),
            widths in proptest::collection::vec(0u32..=64, 1..40),
        ) {
            let mut reader = BitReader::new(&data);
            let mut at = 0;
            for width in widths {
                let read = reader.bits(width, "f");
                if at + width as usize > data.len() * 8 {
                    let error = read.unwrap_err();
                    proptest::prop_assert!(
                        matches!(error.kind(), DecodeErrorKind::Truncated { at_bit, .. } if *at_bit >= at),
                        "{error}"
                    );
                    break;
                }
                let expected = (at..at + width as usize).fold(0, |value, i| value << 1 | bit(&data, i));
                proptest::prop_assert_eq!(read.unwrap(), expected, "{} bits at {}", width, at);
                at += width as usize;
                proptest::prop_assert_eq!(reader.position(), at);
            }
        }
    }
}
