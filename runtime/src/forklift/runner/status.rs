//! The status side: takes the cycle's statuses and every event source's events off their
//! bounded queues, adds what other parts count (operator link, slow side, bus monitor), and
//! calls the [`RunSink`]. The same [`StatusSide`] runs on both clocks: on simulated time the
//! runner pumps it after every cycle; on real time its own thread does ([`spawn`]). It hands
//! back every event seen, merged by time.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError, TryRecvError};
use std::thread::JoinHandle;
use std::time::Duration;

use super::events::{EventSource, RunEvent, RunEventKind};
use super::monitor::BusCounts;
use crate::forklift::machine::MachineCounts;
use crate::forklift::slow_side::{Rs422Counters, Rs422Counts};
use crate::operator::LinkCounts;
use crate::safety::{StopRecord, StopState};

/// Statuses queued between the cycle and the status side.
pub const STATUS_QUEUE: usize = 8;

/// How long the status thread waits for a status before it looks at the events again.
const WAIT: Duration = Duration::from_millis(50);

/// What the cycle publishes a few times a second (copied, never borrowed).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleStatus {
    /// The cycle's time, s on the drivers' clock.
    pub at_s: f64,
    /// The stop state.
    pub state: Option<StopState>,
    /// The latched stop, if any.
    pub last_stop: Option<StopRecord>,
    /// Measured wheel speeds, rad/s (FL, FR, RL, RR).
    pub wheel_speed_rad_s: [f64; 4],
    /// Carrier positions, mm (master, slave).
    pub lift_mm: [f64; 2],
    /// The lift reference, mm.
    pub lift_reference_mm: f64,
    /// The machine's counters.
    pub counts: MachineCounts,
    /// Cycle start lateness since the last status, 99th percentile, ns.
    pub lateness_p99_ns: u64,
    /// Cycle start lateness since the last status, largest, ns.
    pub lateness_max_ns: u64,
    /// Cycles whose start was later than a whole period, over the run.
    pub late_cycles: u64,
    /// Events the cycle could not queue (the status side fell behind).
    pub events_dropped: u64,
    /// The odometry so far (path and pose).
    pub odometry: super::cycle_task::Odometry,
}

/// `x` with `decimals` decimals, or `-` when it is not a number (not measured yet).
fn finite_or_dash(x: f64, decimals: usize) -> String {
    if x.is_finite() {
        format!("{x:.decimals$}")
    } else {
        "-".to_owned()
    }
}

/// The run's status, a few times a second.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunStatus {
    /// What the cycle published last.
    pub cycle: CycleStatus,
    /// Cycles per second since the last status.
    pub cycle_hz: f64,
    /// Load of the machine's CAN bus since the last status, percent of the bit rate, from the
    /// frames seen with their worst-case stuffed length.
    pub bus_load_pct: f64,
    /// Frames seen on the bus over the run.
    pub bus_frames: u64,
    /// The operator link's counts.
    pub link: LinkCounts,
    /// The slow side's counts.
    pub rs422: Rs422Counts,
}

impl RunStatus {
    /// Master minus slave carrier position, mm.
    pub fn sync_error_mm(&self) -> f64 {
        self.cycle.lift_mm[0] - self.cycle.lift_mm[1]
    }

    /// Errors of every kind so far (bus, lift I/O, RS-422).
    pub fn errors(&self) -> u64 {
        let c = &self.cycle.counts;
        c.rx_errors + c.tx_errors + c.lift_io_errors + self.rs422.errors
    }

    /// The one-line status (no newline).
    pub fn line(&self) -> String {
        let c = &self.cycle;
        let w = c.wheel_speed_rad_s;
        format!(
            "{:9.3} s  {:>8} | {:>5} Hz late p99 {:6.1} us | bus {:>4} % | wheels {:+6.2} {:+6.2} {:+6.2} {:+6.2} rad/s | lift {:+7.3} {:+7.3} mm sync {:+6.3} mm | op {} ok {} drop | errors {}",
            c.at_s,
            c.state.map_or("-", StopState::name),
            finite_or_dash(self.cycle_hz, 0),
            c.lateness_p99_ns as f64 / 1e3,
            finite_or_dash(self.bus_load_pct, 1),
            w[0],
            w[1],
            w[2],
            w[3],
            c.lift_mm[0],
            c.lift_mm[1],
            self.sync_error_mm(),
            self.link.accepted,
            self.link.dropped(),
            self.errors(),
        )
    }
}

/// Where a run reports to while it runs (called by the status side, never by the cycle).
pub trait RunSink: Send {
    /// The status, at the configured status rate.
    fn status(&mut self, status: &RunStatus);
    /// An event, as soon as the status side sees it.
    fn event(&mut self, event: &RunEvent);
}

/// A sink that ignores everything (the report still has it all).
#[derive(Debug, Clone, Copy, Default)]
pub struct QuietSink;

impl RunSink for QuietSink {
    fn status(&mut self, _: &RunStatus) {}
    fn event(&mut self, _: &RunEvent) {}
}

/// What the status side reads.
pub struct StatusFeeds {
    /// The cycle's statuses.
    pub status: Receiver<CycleStatus>,
    /// The events of the cycle and the slow side.
    pub events: Receiver<RunEvent>,
    /// Other event sources, drained without waiting.
    pub extra: Vec<Box<dyn EventSource>>,
    /// The operator link's counts.
    pub link: Box<dyn Fn() -> LinkCounts + Send>,
    /// The slow side's counts.
    pub rs422: Arc<Rs422Counters>,
    /// The bus monitor's counts, when a monitor runs.
    pub bus: Option<Arc<BusCounts>>,
    /// The bus bit rate, bit/s.
    pub bitrate_bps: f64,
}

/// What the status side hands back.
#[derive(Debug, Default)]
pub struct StatusOutcome {
    /// Every event, in time order.
    pub events: Vec<RunEvent>,
    /// The last status.
    pub last: RunStatus,
    /// The highest bus load of one status interval, percent.
    pub peak_bus_load_pct: f64,
}

/// The status side (see the module docs).
pub struct StatusSide {
    feeds: StatusFeeds,
    sink: Box<dyn RunSink>,
    out: StatusOutcome,
    prev: Option<(f64, u64, u64)>,
    dropped_seen: u64,
    batch: Vec<RunEvent>,
}

impl StatusSide {
    /// A status side reading `feeds` and calling `sink`.
    pub fn new(feeds: StatusFeeds, sink: Box<dyn RunSink>) -> Self {
        Self {
            feeds,
            sink,
            out: StatusOutcome::default(),
            prev: None,
            dropped_seen: 0,
            batch: Vec::new(),
        }
    }

    /// Replace the sink.
    pub fn set_sink(&mut self, sink: Box<dyn RunSink>) {
        self.sink = sink;
    }

    /// Drain `source` too, with the run's own events, merged by time.
    pub fn add_source(&mut self, source: Box<dyn EventSource>) {
        self.feeds.extra.push(source);
    }

    /// Take every event waiting now, merged by time, to the sink.
    fn drain_events(&mut self) {
        while let Ok(e) = self.feeds.events.try_recv() {
            self.batch.push(e);
        }
        for source in &mut self.feeds.extra {
            source.drain_into(&mut self.batch);
        }
        self.emit_batch();
    }

    fn emit_batch(&mut self) {
        self.batch.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        for e in self.batch.drain(..) {
            self.sink.event(&e);
            self.out.events.push(e);
        }
    }

    /// Drain what is there now: the events first (so a status never runs ahead of the event
    /// that explains it), then every queued status. Returns `false` once the cycle's status
    /// queue is closed.
    pub fn pump(&mut self) -> bool {
        self.drain_events();
        loop {
            match self.feeds.status.try_recv() {
                Ok(c) => self.on_status(c),
                Err(TryRecvError::Empty) => return true,
                Err(TryRecvError::Disconnected) => return false,
            }
        }
    }

    fn on_status(&mut self, cycle: CycleStatus) {
        let link = (self.feeds.link)();
        let bus_bits = self.feeds.bus.as_ref().map_or(0, |b| b.bits());
        let bus_frames = self.feeds.bus.as_ref().map_or(0, |b| b.frames());
        let (cycle_hz, bus_load_pct) = match self.prev {
            Some((at_s, cycles, bits)) if cycle.at_s > at_s => {
                let dt = cycle.at_s - at_s;
                let load = if self.feeds.bus.is_some() && self.feeds.bitrate_bps > 0.0 {
                    bus_bits.saturating_sub(bits) as f64 / dt / self.feeds.bitrate_bps * 100.0
                } else {
                    f64::NAN
                };
                (cycle.counts.cycles.saturating_sub(cycles) as f64 / dt, load)
            }
            _ => (f64::NAN, f64::NAN),
        };
        self.prev = Some((cycle.at_s, cycle.counts.cycles, bus_bits));
        if bus_load_pct.is_finite() {
            self.out.peak_bus_load_pct = self.out.peak_bus_load_pct.max(bus_load_pct);
        }
        let status = RunStatus {
            cycle,
            cycle_hz,
            bus_load_pct,
            bus_frames,
            link,
            rs422: self.feeds.rs422.load(),
        };
        let dropped = link.dropped();
        if dropped > self.dropped_seen {
            let new = dropped - self.dropped_seen;
            self.dropped_seen = dropped;
            self.batch.push(RunEvent {
                at_s: cycle.at_s,
                kind: RunEventKind::OperatorDrops { new, counts: link },
            });
            self.emit_batch();
        }
        self.sink.status(&status);
        self.out.last = status;
    }

    /// After the cycle and the slow side have dropped their senders: take everything left
    /// (waiting for the slow side's last events), then hand back all events in time order.
    pub fn finish(mut self) -> StatusOutcome {
        while let Ok(c) = self.feeds.status.try_recv() {
            self.on_status(c);
        }
        while let Ok(e) = self.feeds.events.recv() {
            self.batch.push(e);
        }
        self.drain_events();
        // Merged by time across batches too (a source may deliver late).
        self.out.events.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        self.out
    }
}

/// Run `side` on its own thread (real time) until the cycle closes its status queue, then
/// finish it.
pub fn spawn(mut side: StatusSide) -> std::io::Result<JoinHandle<StatusOutcome>> {
    std::thread::Builder::new()
        .name("run-status".into())
        .spawn(move || {
            loop {
                let got = side.feeds.status.recv_timeout(WAIT);
                side.drain_events();
                match got {
                    Ok(c) => side.on_status(c),
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => break,
                }
            }
            side.finish()
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_status_line_shows_what_is_not_measured_yet_as_a_dash() {
        let mut s = RunStatus {
            cycle_hz: f64::NAN,
            bus_load_pct: f64::NAN,
            ..RunStatus::default()
        };
        s.cycle.at_s = 1.5;
        s.cycle.state = Some(StopState::Running);
        s.cycle.lift_mm = [1.25, 1.0];
        let line = s.line();
        assert!(line.contains("    - Hz"), "{line}");
        assert!(line.contains("bus    - %"), "{line}");
        assert!(line.contains("running"), "{line}");
        assert!(line.contains("sync +0.250 mm"), "{line}");
        s.cycle_hz = 999.6;
        s.bus_load_pct = 54.46;
        let line = s.line();
        assert!(line.contains(" 1000 Hz"), "{line}");
        assert!(line.contains("bus 54.5 %"), "{line}");
    }
}
