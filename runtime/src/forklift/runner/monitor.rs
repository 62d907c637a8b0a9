//! The bus monitor: its own socket of the machine's CAN bus (as `candump` would be), counting
//! every frame with its worst-case length on the wire for the bus load, and optionally
//! recording the frames for the run's candump log.
//!
//! One type, [`BusMonitor`], with a non-blocking [`BusMonitor::drain`] stamped with the time it
//! is given: on simulated time the runner drains it after every plant step and every cycle; on
//! real time [`MonitorThread`] drains it on its own thread about every millisecond (reading a
//! device, not synchronisation), stamping with the drivers' clock.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use drivebus_drivers::can::CanBus;
use drivebus_drivers::odrive::Clock;
use drivebus_protocol::CanFrame;
use embedded_can::Frame as _;

use crate::forklift::link_budget::{worst_case_extended_frame_bits, worst_case_frame_bits};

/// How long the monitor thread sleeps when its socket is empty.
const IDLE_POLL: Duration = Duration::from_millis(1);

/// Frames and worst-case bits the monitor has seen, readable from any thread.
#[derive(Debug, Default)]
pub struct BusCounts {
    frames: AtomicU64,
    bits: AtomicU64,
    error_frames: AtomicU64,
    receive_errors: AtomicU64,
}

impl BusCounts {
    /// Data and remote frames seen (every sender's, the driver's included).
    pub fn frames(&self) -> u64 {
        self.frames.load(Ordering::Relaxed)
    }

    /// Worst-case bits on the wire of those frames (55 + 10 n for a standard frame of n data
    /// bytes, 80 + 10 n extended: link_budget, as can-utils' canbusload counts).
    pub fn bits(&self) -> u64 {
        self.bits.load(Ordering::Relaxed)
    }

    /// Error frames seen.
    pub fn error_frames(&self) -> u64 {
        self.error_frames.load(Ordering::Relaxed)
    }

    /// Socket errors while receiving.
    pub fn receive_errors(&self) -> u64 {
        self.receive_errors.load(Ordering::Relaxed)
    }
}

/// Worst-case bits of one classic frame on the wire.
pub fn frame_bits(frame: &CanFrame) -> u64 {
    // A remote frame carries no data field (its DLC only names the length asked for).
    let n = u8::try_from(frame.payload().len()).unwrap_or(8);
    u64::from(if frame.is_extended() {
        worst_case_extended_frame_bits(n)
    } else {
        worst_case_frame_bits(n)
    })
}

/// What the monitor hands back when it stops.
#[derive(Debug, Default)]
pub struct MonitorRecord {
    /// The frames recorded, stamped on the drivers' clock.
    pub frames: Vec<(Duration, CanFrame)>,
    /// Frames not recorded because the record was full.
    pub dropped: u64,
}

/// The monitor on one socket.
#[derive(Debug)]
pub struct BusMonitor<S: CanBus> {
    socket: S,
    counts: Arc<BusCounts>,
    record: Option<MonitorRecord>,
}

impl<S: CanBus> BusMonitor<S> {
    /// A monitor on `socket`; with `record_frames`, keeping up to that many frames (reserved
    /// up front, so recording does not allocate while the run goes).
    pub fn new(socket: S, record_frames: Option<usize>) -> Self {
        Self {
            socket,
            counts: Arc::new(BusCounts::default()),
            record: record_frames.map(|n| MonitorRecord {
                frames: Vec::with_capacity(n),
                dropped: 0,
            }),
        }
    }

    /// The live counters.
    pub fn counts(&self) -> Arc<BusCounts> {
        Arc::clone(&self.counts)
    }

    /// The bus's interface name.
    pub fn interface(&self) -> &str {
        self.socket.interface()
    }

    /// Take every frame waiting on the socket now, stamped `now`; how many were taken.
    pub fn drain(&mut self, now: Duration) -> usize {
        let mut got = 0usize;
        loop {
            match self.socket.try_recv() {
                Ok(Some(item)) => {
                    got += 1;
                    let Some(frame) = item.frame() else {
                        self.counts.error_frames.fetch_add(1, Ordering::Relaxed);
                        continue;
                    };
                    self.counts.frames.fetch_add(1, Ordering::Relaxed);
                    self.counts
                        .bits
                        .fetch_add(frame_bits(frame), Ordering::Relaxed);
                    if let Some(r) = self.record.as_mut() {
                        if r.frames.len() < r.frames.capacity() {
                            r.frames.push((now, *frame));
                        } else {
                            r.dropped += 1;
                        }
                    }
                }
                Ok(None) => return got,
                Err(_) => {
                    self.counts.receive_errors.fetch_add(1, Ordering::Relaxed);
                    return got;
                }
            }
        }
    }

    /// The record so far (`None` when not recording).
    pub fn record(&self) -> Option<&MonitorRecord> {
        self.record.as_ref()
    }

    /// Stop and take the record (`None` when not recording).
    pub fn finish(self) -> Option<MonitorRecord> {
        self.record
    }
}

/// The monitor on its own thread (real time).
#[derive(Debug)]
pub struct MonitorThread {
    counts: Arc<BusCounts>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Option<MonitorRecord>>>,
}

impl MonitorThread {
    /// Drain `monitor` about every millisecond, stamping with `clock`, until finished.
    pub fn spawn<S: CanBus + Send + 'static>(
        mut monitor: BusMonitor<S>,
        clock: Arc<dyn Clock>,
    ) -> std::io::Result<Self> {
        let counts = monitor.counts();
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = Arc::clone(&stop);
            std::thread::Builder::new()
                .name("can-monitor".into())
                .spawn(move || {
                    while !stop.load(Ordering::Relaxed) {
                        if monitor.drain(clock.now()) == 0 {
                            std::thread::sleep(IDLE_POLL);
                        }
                    }
                    // What arrived up to the stop is part of the run.
                    monitor.drain(clock.now());
                    monitor.finish()
                })?
        };
        Ok(Self {
            counts,
            stop,
            thread: Some(thread),
        })
    }

    /// The live counters.
    pub fn counts(&self) -> Arc<BusCounts> {
        Arc::clone(&self.counts)
    }

    /// Stop the thread and take its record (`None` when not recording or the thread panicked).
    pub fn finish(mut self) -> Option<MonitorRecord> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().and_then(|t| t.join().ok()).flatten()
    }
}

impl Drop for MonitorThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivebus_drivers::can::VirtualBus;
    use drivebus_drivers::odrive::ManualClock;
    use std::time::Instant;

    #[test]
    fn counts_every_frame_with_worst_case_bits_and_records_up_to_capacity() {
        let bus = VirtualBus::new("vmon");
        let mut sender = bus.socket();
        let clock = ManualClock::new();
        let monitor = BusMonitor::new(bus.socket(), Some(2));
        let thread = MonitorThread::spawn(monitor, Arc::new(clock.clone())).unwrap();
        let counts = thread.counts();
        let four = CanFrame::new_standard(0x00E, &[1, 2, 3, 4]).unwrap();
        let eight = CanFrame::new_standard(0x009, &[0; 8]).unwrap();
        sender.try_send(&four).unwrap();
        clock.advance(Duration::from_millis(3));
        sender.try_send(&eight).unwrap();
        sender.try_send(&eight).unwrap();
        let deadline = Instant::now() + Duration::from_secs(10);
        while counts.frames() < 3 {
            assert!(
                Instant::now() < deadline,
                "monitor saw {} of 3 frames within 10 s",
                counts.frames()
            );
            std::thread::yield_now();
        }
        // 55 + 40 for the 4-byte frame, 2 x (55 + 80) for the 8-byte ones.
        assert_eq!(counts.bits(), 95 + 2 * 135);
        let record = thread.finish().expect("recording");
        assert_eq!(record.frames.len(), 2);
        assert_eq!(record.frames[0].1, four);
        assert_eq!(record.dropped, 1);
    }

    #[test]
    fn draining_inline_stamps_with_the_time_given() {
        let bus = VirtualBus::new("vmon2");
        let mut sender = bus.socket();
        let mut monitor = BusMonitor::new(bus.socket(), Some(10));
        let frame = CanFrame::new_standard(0x001, &[0; 8]).unwrap();
        sender.try_send(&frame).unwrap();
        assert_eq!(monitor.drain(Duration::from_millis(7)), 1);
        assert_eq!(monitor.drain(Duration::from_millis(8)), 0);
        let record = monitor.finish().expect("recording");
        assert_eq!(record.frames, vec![(Duration::from_millis(7), frame)]);
        assert_eq!(record.dropped, 0);
    }
}
