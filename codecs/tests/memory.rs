//! Decoding hostile input allocates a bounded amount, whatever lengths the input claims:
//! a few KiB for UPER and bincode, and for JSON in proportion to the input (itself capped).
//! A counting allocator measures the peak of each decode; this binary holds one test so
//! that nothing else allocates meanwhile.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use coop_codecs::{Bincode, Cdr, Codec, Json, Uper};

struct Counting;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let now = CURRENT.fetch_add(layout.size(), Ordering::SeqCst) + layout.size();
        PEAK.fetch_max(now, Ordering::SeqCst);
        // SAFETY: the caller's layout contract is passed on as is.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        CURRENT.fetch_sub(layout.size(), Ordering::SeqCst);
        // SAFETY: ptr came from System.alloc with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Bytes allocated at the peak of `decode`, above what was allocated before it.
fn peak_of(codec: &dyn Codec, input: &[u8]) -> usize {
    let before = CURRENT.load(Ordering::SeqCst);
    PEAK.store(before, Ordering::SeqCst);
    let result = codec.decode(input);
    let peak = PEAK.load(Ordering::SeqCst) - before;
    drop(result);
    peak
}

fn vector_bytes(file: &str, name: &str, codec: &str) -> Vec<u8> {
    let v = common::vectors()
        .iter()
        .find(|v| v.file == file && v.name == name)
        .expect("vector");
    match codec {
        "uper" => v.uper.clone(),
        "bincode" => v.bincode.clone(),
        "cdr" => v.cdr.clone(),
        _ => v.json.clone(),
    }
}

#[test]
fn hostile_lengths_cannot_make_a_decoder_allocate() {
    common::vectors(); // parse them before measuring
    const SMALL: usize = 16 * 1024;

    // bincode: the object count of an empty CPM replaced by u64::MAX, then by 2^20.
    let mut huge = vector_bytes("cpm.json", "minimal_no_objects", "bincode");
    huge.pop();
    huge.push(0xfd);
    huge.extend_from_slice(&u64::MAX.to_le_bytes());
    let mut million = vector_bytes("cpm.json", "minimal_no_objects", "bincode");
    million.pop();
    million.push(0xfc);
    million.extend_from_slice(&(1u32 << 20).to_le_bytes());
    million.extend(std::iter::repeat_n(0u8, Bincode::MAX_INPUT - million.len()));
    for input in [&huge, &million] {
        assert!(Bincode.decode(input).is_err());
        let peak = peak_of(&Bincode, input);
        assert!(
            peak < SMALL,
            "bincode allocated {peak} bytes for a hostile length"
        );
    }

    // UPER: the largest valid CPM (128 objects) and the same with a count of 255.
    let full = vector_bytes("cpm.json", "128_objects_extremes", "uper");
    let peak = peak_of(&Uper, &full);
    assert!(peak < SMALL, "uper allocated {peak} bytes for 128 objects");
    let mut too_many = full.clone();
    // The count sits after header (48), ext (1), generation time (16), basic container
    // with z (1 + 8 + 1 + 25 + 25 + 18) and sensor information (17): bit 160.
    let at = 48 + 1 + 16 + 78 + 17;
    let (byte, shift) = (at / 8, at % 8);
    let count = u16::from_be_bytes([too_many[byte], too_many[byte + 1]]);
    assert_eq!(count >> (8 - shift) & 0xff, 128, "found the count");
    let count = count | (0xff << (8 - shift));
    [too_many[byte], too_many[byte + 1]] = count.to_be_bytes();
    assert!(Uper.decode(&too_many).is_err());
    let peak = peak_of(&Uper, &too_many);
    assert!(
        peak < SMALL,
        "uper allocated {peak} bytes for a count of 255"
    );

    // CDR: the object count of an empty CPM (its last four bytes) replaced by u32::MAX, and
    // the largest valid CPM.
    let mut huge = vector_bytes("cpm.json", "minimal_no_objects", "cdr");
    let at = huge.len() - 4;
    huge[at..].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(Cdr.decode(&huge).is_err());
    let full = vector_bytes("cpm.json", "128_objects_extremes", "cdr");
    for input in [&huge, &full] {
        let peak = peak_of(&Cdr, input);
        assert!(peak < SMALL, "cdr allocated {peak} bytes");
    }

    // JSON: allocation grows with the input, never with what it claims, and the input is
    // capped.
    let big = vector_bytes("cpm.json", "128_objects_extremes", "json");
    let peak = peak_of(&Json, &big);
    assert!(
        peak < 32 * big.len(),
        "json allocated {peak} bytes for {} of input",
        big.len()
    );
    // ... and the counter does see allocations: the JSON tree is larger than its text.
    assert!(
        peak > big.len(),
        "the allocation counter saw only {peak} bytes"
    );
    let deep = "[".repeat(100_000);
    assert!(
        Json.decode(deep.as_bytes()).is_err(),
        "nesting is limited, not followed"
    );
    let oversized = vec![b' '; Json::MAX_INPUT + 1];
    let peak = peak_of(&Json, &oversized);
    assert!(
        peak <= 128,
        "oversized input is refused before parsing, yet {peak} bytes went"
    );
}
