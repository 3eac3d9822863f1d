//! A declared publisher that hands Zenoh the same payload buffer put after put.

use std::sync::{Arc, Mutex};

use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::pubsub::Publisher;
use zenoh_buffers::{ZBuf, ZSlice, ZSliceBuffer};

use super::backend_error;
use crate::TransportError;

/// A declared Zenoh publisher.
pub(super) struct ZenohPublisher {
    pub(super) publisher: Publisher<'static>,
    pub(super) key: String,
    pub(super) payload: PayloadSlot,
}

impl crate::Publisher for ZenohPublisher {
    fn put(&self, payload: &[u8]) -> Result<(), TransportError> {
        self.publisher
            .put(self.payload.zbytes(payload))
            .wait()
            .map_err(backend_error)
    }

    fn key(&self) -> &str {
        &self.key
    }
}

/// The longest payload whose buffer a publisher keeps between puts (see [`PayloadSlot`]):
/// far above every message and signed envelope of the typical shapes (tens of bytes, a
/// hundred more signed), so that a rare large one is not held for the publisher's life.
pub(super) const KEPT_PAYLOAD_MAX: usize = 4096;

/// A publisher's payload buffer, lent to Zenoh for a put and written over for the next put
/// once Zenoh has let it go. Zenoh 1.10 copies a put's payload into its batch before `put`
/// returns, so on a LAN the buffer is back every time and a put allocates nothing; a `Vec`,
/// or an array inside Zenoh's reference count, is a `malloc` and a `free` a put. Taking the
/// buffer back brought coop's publishing loop from above raw Zenoh's to level with it
/// (BENCHMARKS.md, "Typed traffic against raw Zenoh"). A buffer Zenoh still holds (a subscriber
/// of this session keeping the sample, a message waiting in fragments), or a slot another
/// thread is using, leaves the payload to a new buffer: one that someone may read is never
/// written.
#[derive(Default)]
pub(super) struct PayloadSlot(pub(super) Mutex<Arc<KeptPayload>>);

/// The bytes of a put, in the form Zenoh takes for a payload's buffer.
#[derive(Debug, Default)]
pub(super) struct KeptPayload(Vec<u8>);

impl ZSliceBuffer for KeptPayload {
    fn as_slice(&self) -> &[u8] {
        &self.0
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

impl PayloadSlot {
    /// `bytes` as a Zenoh payload, in the kept buffer where it is free.
    pub(super) fn zbytes(&self, bytes: &[u8]) -> ZBytes {
        if bytes.len() <= KEPT_PAYLOAD_MAX
            && let Ok(mut kept) = self.0.try_lock()
        {
            match Arc::get_mut(&mut kept) {
                Some(free) => {
                    free.0.clear();
                    free.0.extend_from_slice(bytes);
                }
                None => *kept = Arc::new(KeptPayload(bytes.to_vec())),
            }
            return ZBytes::from(ZBuf::from(ZSlice::from(Arc::clone(&kept))));
        }
        ZBytes::from(bytes.to_vec())
    }
}
