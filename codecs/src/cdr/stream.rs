//! Plain CDR (XCDR1) in little-endian, as ROS 2 sends it: each primitive aligned to its own
//! size, counted from the end of the 4-byte encapsulation header; sequences as a `uint32`
//! count and their elements; fixed arrays as their elements alone.

use core::ops::RangeInclusive;

use coop_core::{Bounded, RangeError};

use crate::{CodecId, DecodeError, DecodeErrorKind};

/// The encapsulation header of little-endian plain CDR (`CDR_LE`), options zero.
pub(super) const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Writes CDR after an encapsulation header.
pub(super) struct CdrWriter<'a> {
    out: &'a mut Vec<u8>,
    /// Where the body starts: alignment counts from here.
    origin: usize,
}

impl<'a> CdrWriter<'a> {
    /// Writes the encapsulation header and starts the body.
    pub(super) fn new(out: &'a mut Vec<u8>) -> Self {
        out.extend_from_slice(&CDR_LE);
        let origin = out.len();
        Self { out, origin }
    }

    fn align(&mut self, size: usize) {
        let used = self.out.len() - self.origin;
        let padding = used.next_multiple_of(size) - used;
        self.out.resize(self.out.len() + padding, 0);
    }

    pub(super) fn u8(&mut self, value: u8) {
        self.out.push(value);
    }

    pub(super) fn bool(&mut self, value: bool) {
        self.out.push(u8::from(value));
    }

    pub(super) fn u16(&mut self, value: u16) {
        self.align(2);
        self.out.extend_from_slice(&value.to_le_bytes());
    }

    pub(super) fn u32(&mut self, value: u32) {
        self.align(4);
        self.out.extend_from_slice(&value.to_le_bytes());
    }

    pub(super) fn u64(&mut self, value: u64) {
        self.align(8);
        self.out.extend_from_slice(&value.to_le_bytes());
    }

    pub(super) fn f64(&mut self, value: f64) {
        self.align(8);
        self.out.extend_from_slice(&value.to_le_bytes());
    }

    /// The count that starts a sequence.
    pub(super) fn count(&mut self, count: usize) {
        // Every sequence of the messages is bounded far below u32::MAX (128 at most).
        self.u32(u32::try_from(count).expect("a coop sequence is short"));
    }
}

/// Reads the body of a CDR message (after its encapsulation header).
pub(super) struct CdrReader<'a> {
    body: &'a [u8],
    next: usize,
    /// Where the last field read starts (after its padding), for errors about its value.
    last: usize,
}

impl<'a> CdrReader<'a> {
    pub(super) fn new(body: &'a [u8]) -> Self {
        Self {
            body,
            next: 0,
            last: 0,
        }
    }

    /// Where the field at `offset` of the body starts, in bits from the start of the input.
    fn at_bit(offset: usize) -> usize {
        (CDR_LE.len() + offset) * 8
    }

    fn take<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], DecodeError> {
        // Padding up to N, which CDR leaves unspecified: its bytes are skipped unread.
        let start = self.next.next_multiple_of(N);
        match self.body.get(start..start + N) {
            Some(bytes) => {
                self.last = start;
                self.next = start + N;
                // get() gave exactly N bytes.
                Ok(bytes.try_into().expect("N bytes"))
            }
            None => Err(error(DecodeErrorKind::Truncated {
                field: field.to_owned(),
                at_bit: Self::at_bit(start),
            })),
        }
    }

    pub(super) fn u8(&mut self, field: &'static str) -> Result<u8, DecodeError> {
        self.take::<1>(field).map(|[byte]| byte)
    }

    pub(super) fn bool(&mut self, field: &'static str) -> Result<bool, DecodeError> {
        self.enumerated(field, 0..=1).map(|byte| byte == 1)
    }

    /// A `uint8` that holds one of a closed list of values.
    pub(super) fn enumerated(
        &mut self,
        field: &'static str,
        allowed: RangeInclusive<u8>,
    ) -> Result<u8, DecodeError> {
        let value = self.u8(field)?;
        let at_bit = Self::at_bit(self.last);
        if allowed.contains(&value) {
            Ok(value)
        } else {
            Err(error(DecodeErrorKind::UnknownEnumValue {
                field: field.to_owned(),
                value: u64::from(value),
                at_bit,
            }))
        }
    }

    pub(super) fn u16(&mut self, field: &'static str) -> Result<u16, DecodeError> {
        self.take(field).map(u16::from_le_bytes)
    }

    pub(super) fn u32(&mut self, field: &'static str) -> Result<u32, DecodeError> {
        self.take(field).map(u32::from_le_bytes)
    }

    pub(super) fn u64(&mut self, field: &'static str) -> Result<u64, DecodeError> {
        self.take(field).map(u64::from_le_bytes)
    }

    pub(super) fn f64(&mut self, field: &'static str) -> Result<f64, DecodeError> {
        self.take(field).map(f64::from_le_bytes)
    }

    /// The integer just read, `value`, as a field whose wire range is narrower than its CDR
    /// type.
    pub(super) fn in_range<T: Bounded>(
        &self,
        field: &'static str,
        value: impl Into<i64>,
    ) -> Result<T, DecodeError> {
        let value = value.into();
        T::from_wire(value).map_err(|_| {
            error(DecodeErrorKind::OutOfRange {
                field: field.to_owned(),
                value,
                min: T::MIN,
                max: T::MAX,
                at_bit: Self::at_bit(self.last),
            })
        })
    }

    /// A quantity sent in SI units: rounded to its wire step, refused if not finite or out of
    /// range.
    pub(super) fn si<T>(
        &mut self,
        field: &'static str,
        from_si: fn(f64) -> Result<T, RangeError>,
    ) -> Result<T, DecodeError> {
        let value = self.f64(field)?;
        from_si(value).map_err(|cause| {
            error(DecodeErrorKind::Invalid {
                field: field.to_owned(),
                reason: cause.to_string(),
            })
        })
    }

    /// The count of a sequence of `min..=max` items.
    pub(super) fn count(
        &mut self,
        field: &'static str,
        min: usize,
        max: usize,
    ) -> Result<usize, DecodeError> {
        let count = self.u32(field)?;
        let at_bit = Self::at_bit(self.last);
        let count = usize::try_from(count).unwrap_or(usize::MAX);
        if count > max {
            return Err(error(DecodeErrorKind::LengthTooLarge {
                field: field.to_owned(),
                length: count as u64,
                max: max as u64,
                at_bit,
            }));
        }
        if count < min {
            return Err(error(DecodeErrorKind::Invalid {
                field: field.to_owned(),
                reason: format!("{count} items, at least {min} expected"),
            }));
        }
        Ok(count)
    }

    /// The end of the message: up to three zero bytes may follow it (senders may pad the
    /// body to a multiple of four); anything else is refused.
    pub(super) fn finish(self) -> Result<(), DecodeError> {
        let rest = &self.body[self.next..];
        if rest.len() <= 3 && rest.iter().all(|&byte| byte == 0) {
            Ok(())
        } else {
            Err(error(DecodeErrorKind::TrailingBytes { extra: rest.len() }))
        }
    }
}

#[cold]
pub(super) fn error(kind: DecodeErrorKind) -> DecodeError {
    DecodeError::new(CodecId::Cdr, kind)
}
