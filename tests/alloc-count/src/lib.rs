//! Test support: measure what a closure allocates and logs on the calling thread.
//!
//! The hot paths of drivebus (codecs, the drivers' receive paths, the fast-loop I/O, the control
//! cycle) must not allocate or log (docs/architecture.md). A test binary installs
//! [`CountingAllocator`] as its global allocator and runs the code under test inside
//! [`measure`]; only the calling thread is measured, so other threads of the test (a mock
//! device, the test harness) do not disturb the figures.
//!
//! ```text
//! #[global_allocator]
//! static ALLOCATOR: drivebus_alloc_count::CountingAllocator = drivebus_alloc_count::CountingAllocator;
//!
//! let m = drivebus_alloc_count::measure(|| codec.decode(&frame));
//! assert_eq!(m.allocations, 0);
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use tracing::span::{Attributes, Id, Record};
use tracing::{Event, Metadata, Subscriber};

thread_local! {
    /// Measuring is on only on the calling thread, inside `measure`.
    static ACTIVE: Cell<bool> = const { Cell::new(false) };
    /// Allocation calls (alloc, alloc_zeroed, realloc) since the measurement started.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    /// Bytes allocated minus bytes freed since the measurement started.
    static LIVE_BYTES: Cell<isize> = const { Cell::new(0) };
    /// The highest `LIVE_BYTES` seen.
    static PEAK_BYTES: Cell<isize> = const { Cell::new(0) };
    /// Log events since the measurement started (with [`CountingLog`] as the subscriber).
    static LOG_EVENTS: Cell<u64> = const { Cell::new(0) };
}

fn active() -> bool {
    ACTIVE.try_with(Cell::get).unwrap_or(false)
}

/// Record one allocation call that changes the live heap by `delta_bytes`.
fn note(calls: u64, delta_bytes: isize) {
    if !active() {
        return;
    }
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + calls));
    let _ = LIVE_BYTES.try_with(|live| {
        let now = live.get().saturating_add(delta_bytes);
        live.set(now);
        let _ = PEAK_BYTES.try_with(|peak| peak.set(peak.get().max(now)));
    });
}

fn bytes(n: usize) -> isize {
    isize::try_from(n).unwrap_or(isize::MAX)
}

/// A global allocator that forwards to the system allocator and counts, on a thread inside
/// [`measure`], the allocation calls and the heap bytes held.
pub struct CountingAllocator;

// SAFETY: every call is forwarded unchanged to the system allocator; besides, only thread-local
// `Cell`s are updated (no allocation, no lock).
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(1, bytes(layout.size()));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(1, bytes(layout.size()));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(1, bytes(new_size) - bytes(layout.size()));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note(0, -bytes(layout.size()));
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// A log subscriber that counts the events logged on a thread inside [`measure`] (install it
/// with `tracing::subscriber::set_global_default` or `with_default`).
pub struct CountingLog;

impl Subscriber for CountingLog {
    fn enabled(&self, _: &Metadata<'_>) -> bool {
        true
    }
    fn new_span(&self, _: &Attributes<'_>) -> Id {
        Id::from_u64(1)
    }
    fn record(&self, _: &Id, _: &Record<'_>) {}
    fn record_follows_from(&self, _: &Id, _: &Id) {}
    fn event(&self, _: &Event<'_>) {
        if active() {
            let _ = LOG_EVENTS.try_with(|n| n.set(n.get() + 1));
        }
    }
    fn enter(&self, _: &Id) {}
    fn exit(&self, _: &Id) {}
}

/// What one measured closure did on its thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Measured<T> {
    /// The closure's result.
    pub value: T,
    /// Allocation calls (alloc, alloc_zeroed, realloc).
    pub allocations: u64,
    /// The most heap bytes it held at once (beyond what was held when it started).
    pub peak_bytes: usize,
    /// Log events (counted only with [`CountingLog`] as the subscriber).
    pub log_events: u64,
}

/// Run `f` on this thread with measuring on; returns its result and what it allocated and logged.
/// Needs [`CountingAllocator`] as the binary's global allocator (else the counts stay 0).
pub fn measure<T>(f: impl FnOnce() -> T) -> Measured<T> {
    ALLOCATIONS.with(|n| n.set(0));
    LIVE_BYTES.with(|n| n.set(0));
    PEAK_BYTES.with(|n| n.set(0));
    LOG_EVENTS.with(|n| n.set(0));
    ACTIVE.with(|a| a.set(true));
    let value = f();
    ACTIVE.with(|a| a.set(false));
    Measured {
        value,
        allocations: ALLOCATIONS.with(Cell::get),
        peak_bytes: usize::try_from(PEAK_BYTES.with(Cell::get)).unwrap_or(0),
        log_events: LOG_EVENTS.with(Cell::get),
    }
}

/// Run `f` with measuring on; returns its result and its allocation calls.
pub fn allocations<T>(f: impl FnOnce() -> T) -> (T, u64) {
    let m = measure(f);
    (m.value, m.allocations)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static ALLOCATOR: CountingAllocator = CountingAllocator;

    #[test]
    fn counts_allocations_and_peak_bytes_of_the_closure_only() {
        let before = [1u8; 64];
        let m = measure(|| {
            let a = vec![0u8; 1 << 20];
            drop(a);
            let b: Vec<u8> = Vec::with_capacity(1000);
            b.capacity()
        });
        assert_eq!(m.value, 1000);
        assert_eq!(m.allocations, 2);
        assert!(
            m.peak_bytes >= 1 << 20 && m.peak_bytes < (1 << 20) + 1000,
            "{}",
            m.peak_bytes
        );
        let (sum, n) = allocations(|| before.iter().map(|&x| u32::from(x)).sum::<u32>());
        assert_eq!((sum, n), (64, 0));
    }

    #[test]
    fn counts_log_events_with_the_counting_subscriber() {
        let m = tracing::subscriber::with_default(CountingLog, || {
            measure(|| {
                tracing::warn!("one");
                tracing::info!("two");
            })
        });
        assert_eq!(m.log_events, 2);
        tracing::subscriber::with_default(CountingLog, || tracing::warn!("not measured"));
    }
}
