//! The runner on simulated time: deterministic and as fast as the host allows.
//!
//! Before each cycle at simulated time `t` the runner moves the whole world to `t`, in one
//! thread: the [`SimTimePlant`] steps to `t`; the slow side, spawned on a current-thread
//! tokio runtime started with paused time, runs up to `t` (`block_on(sleep_until(t))`: tokio
//! runs every ready task and advances its clock only when all of them wait, never past `t`);
//! the bus monitor drains; the mission's operator datagram, when one is due, is signed and
//! passed through the [`OperatorGate`](crate::operator::OperatorGate) in-process
//! ([`InProcessLink`]). Then the cycle task runs the machine's cycle at `t`; after it the
//! monitor drains the frames the cycle sent and the status side takes the events and the
//! status. The cycles are on the grid `start + n / cycle_hz` from the end of bring-up.
//!
//! The stepping API serves the test rigs: [`Runner::step`], [`Runner::run_for`],
//! [`Runner::run_observed`] (with the plant for fault injection after every cycle),
//! [`Runner::run_until`] (a predicate within a bounded simulated time), and
//! [`Runner::send_operator`] / [`Runner::operator_datagram`] for what an operator sends.

use std::sync::Arc;
use std::sync::mpsc::TryRecvError;
use std::time::Duration;

use drivebus_drivers::can::{CanBus, VirtualBus, VirtualSocket};
use drivebus_drivers::mrj4::io::simulated::{SimAnalogOut, SimEncoderIn};
use drivebus_drivers::mrj4::io::{AnalogOut, EncoderIn};
use drivebus_drivers::odrive::WheelBus;
use drivebus_drivers::odrive::ascii_link::AsciiWheelBus;
use tokio::runtime::Runtime;
use tokio::task::JoinHandle;

use super::monitor::BusMonitor;
use super::operator::{InProcessLink, OPERATOR_PERIOD_S, OperatorScript};
use super::report::{MonitorFigures, RtFigures};
use super::{Composition, Devices, Ending, RunClock, RunError, RunOptions, RunReport, Runner};
use crate::forklift::bringup::{BringupClock, StationBringup, StationError};
use crate::forklift::config::ForkliftConfig;
use crate::forklift::hardware::ascii::{link_settings, port_specs};
use crate::forklift::link_budget::{Medium, port_medium};
use crate::forklift::machine::CycleSnapshot;
use crate::forklift::plant::simulated_time::ascii::SimAsciiBoards;
use crate::forklift::plant::{CanMedium, SimFaults, SimTimePlant};
use crate::forklift::slow_side::{
    BRINGUP_SLACK, SlowSideEnd, SlowSideSetup, StopSignal, driver::report_channel, slow_side,
};
use crate::operator::{DropReason, LinkCounts, OperatorIntent};
use crate::safety::{SafetyEvent, StopRecord, StopState};
use crate::schedule::TaskSummary;

/// Simulated-time step of the plant while bring-up (or the shutdown) waits for the drives.
const PUMP: Duration = Duration::from_millis(1);

/// How long the shutdown waits, in simulated time, for the slow side's servo off.
const SLOW_SIDE_END_WAIT: Duration = Duration::from_secs(10);

/// The simulated machine of the built-in plant on the in-process virtual bus, run on
/// simulated time: what most test rigs use.
pub type SimRunner<M = VirtualBus> =
    Runner<SimTime<M>, <M as CanMedium>::Socket, SimAnalogOut, SimEncoderIn>;

/// The simulated machine on simulated time with its wheels as the config has them
/// ([`WheelBus`]: on the virtual CAN bus, or with `[ascii]` over the ODrive ASCII protocol on
/// in-memory lines): what `drivebus run --sim-time` runs.
pub type SimWheelsRunner = Runner<
    SimTime<VirtualBus, WheelBus<VirtualSocket>>,
    WheelBus<VirtualSocket>,
    SimAnalogOut,
    SimEncoderIn,
>;

/// Where the cycles are: the grid from the end of bring-up.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Stepping {
    start: Duration,
    period_ns: u64,
    cycles: u64,
    next_op_s: f64,
    /// Simulated time lost to freezes of the whole process ([`Runner::frozen_step`]).
    frozen: Duration,
}

impl Stepping {
    /// The drivers' time of cycle `n` of the grid.
    fn at(&self, n: u64) -> Duration {
        self.start + self.frozen + Duration::from_nanos(n.saturating_mul(self.period_ns))
    }
}

/// The simulated clock's side of a run: the plant, the slow side's paused runtime (which also
/// runs the wheels' ODrive ASCII lines, if any), the monitor, the in-process operator link.
/// `B` is the machine's wheel bus (the plant's sockets, or a [`WheelBus`] over them).
pub struct SimTime<M: CanMedium, B: CanBus = <M as CanMedium>::Socket> {
    plant: SimTimePlant<M>,
    rt: Runtime,
    origin: tokio::time::Instant,
    stop: Arc<StopSignal>,
    slow_side: Option<JoinHandle<SlowSideEnd>>,
    monitor: Option<BusMonitor<B>>,
    ascii: Option<SimAsciiBoards<M::Socket>>,
    monitor_at_start: (u64, u64),
    link: InProcessLink,
    script: Option<OperatorScript>,
    stepping: Stepping,
}

impl<M: CanMedium, B: CanBus> std::fmt::Debug for SimTime<M, B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimTime")
            .field("now", &self.plant.now())
            .field("stepping", &self.stepping)
            .finish_non_exhaustive()
    }
}

impl<M: CanMedium, B: CanBus> SimTime<M, B> {
    /// The plant.
    pub fn plant(&self) -> &SimTimePlant<M> {
        &self.plant
    }

    /// The plant, for fault injection.
    pub fn plant_mut(&mut self) -> &mut SimTimePlant<M> {
        &mut self.plant
    }

    /// The bus monitor (its counts and record so far), when the devices gave it a socket.
    pub fn monitor(&self) -> Option<&BusMonitor<B>> {
        self.monitor.as_ref()
    }

    /// The wheels' ODrive ASCII lines, when the wheels are over `[ascii]` (for fault injection).
    pub fn ascii(&self) -> Option<&SimAsciiBoards<M::Socket>> {
        self.ascii.as_ref()
    }

    /// Move the world to simulated time `t`: the plant, the slow side (and the wheels' ASCII
    /// lines), the monitor.
    fn advance_to(&mut self, t: Duration) {
        self.plant.step_to(t);
        let deadline = self.origin + self.plant.now();
        self.run_tasks(async move { tokio::time::sleep_until(deadline).await });
    }

    /// Let the paused runtime run `f` to its end, the plant's boards lent to their ASCII lines
    /// meanwhile; then the monitor drains.
    fn run_tasks<T>(&mut self, f: impl std::future::Future<Output = T>) -> T {
        if let Some(a) = &self.ascii {
            a.swap(self.plant.boards_vec_mut());
        }
        let out = self.rt.block_on(f);
        if let Some(a) = &self.ascii {
            a.swap(self.plant.boards_vec_mut());
        }
        if let Some(m) = self.monitor.as_mut() {
            m.drain(self.plant.now());
        }
        out
    }
}

impl<M: CanMedium, B: CanBus> BringupClock for SimTime<M, B> {
    fn pump(&mut self) {
        self.advance_to(self.plant.now() + PUMP);
    }

    fn start_slow_side(
        &mut self,
        setup: SlowSideSetup,
    ) -> Result<Vec<StationBringup>, StationError> {
        let bound = setup.line.settings.startup_wait() + BRINGUP_SLACK;
        let (tx, rx) = report_channel();
        let handle = self.rt.spawn(slow_side(setup, tx, Arc::clone(&self.stop)));
        self.slow_side = Some(handle);
        let until = self.plant.now() + bound;
        loop {
            match rx.try_recv() {
                Ok(report) => return report,
                Err(TryRecvError::Disconnected) => {
                    return Err(StationError::Worker(
                        "the slow side ended without a report".into(),
                    ));
                }
                Err(TryRecvError::Empty) if self.plant.now() >= until => {
                    return Err(StationError::Worker(format!(
                        "the amplifiers' bring-up did not finish within {bound:?} of simulated time"
                    )));
                }
                Err(TryRecvError::Empty) => self.pump(),
            }
        }
    }
}

impl<M: CanMedium, B: CanBus> RunClock for SimTime<M, B> {
    const NAME: &'static str = "simulated time";

    fn link_counts(&self) -> LinkCounts {
        self.link.counts()
    }

    fn operator_addr(&self) -> String {
        "in-process".to_owned()
    }
}

impl SimRunner<VirtualBus> {
    /// The built-in plant for `config` with `faults` on a new virtual bus, brought up on
    /// simulated time.
    pub fn simulated(
        config: &ForkliftConfig,
        faults: SimFaults,
        options: RunOptions,
    ) -> Result<Self, RunError> {
        let (plant, devices) = SimTimePlant::new(config, faults)?;
        let devices = Devices::from_plant(devices, config);
        Self::bring_up(config, plant, devices, options)
    }
}

impl SimWheelsRunner {
    /// The built-in plant for `config` with `faults` on a new virtual bus, its wheels as the
    /// config has them: on the bus, or with `[ascii]` each board answering the ODrive ASCII
    /// protocol on an in-memory line (the USB or UART time of each exchange on the paused
    /// clock) to the same link as on hardware ([`AsciiWheelBus::spawn_tasks`]); brought up on
    /// simulated time.
    pub fn simulated_wheels(
        config: &ForkliftConfig,
        faults: SimFaults,
        options: RunOptions,
    ) -> Result<Self, RunError> {
        let (plant, devices) = SimTimePlant::new(config, faults)?;
        let rt = paused_runtime()?;
        let (link, ascii) = match (link_settings(config), &config.ascii) {
            (Some(settings), Some(table)) => {
                let media: Vec<Medium> = table.ports.iter().map(port_medium).collect();
                let (boards, lines) = SimAsciiBoards::start(rt.handle(), settings.dialect, &media);
                let ports = port_specs(config, None).into_iter().zip(lines).collect();
                let name = config.can.first().map_or("ascii", |b| b.interface.as_str());
                let bus = AsciiWheelBus::spawn_tasks(name, rt.handle(), ports, settings)?;
                (Some(bus), Some(boards))
            }
            _ => (None, None),
        };
        let devices = Devices::with_wheels(devices, config, link);
        Self::bring_up_on(config, plant, devices, options, rt, ascii)
    }
}

/// A current-thread runtime started with paused time.
fn paused_runtime() -> Result<Runtime, RunError> {
    tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .start_paused(true)
        .build()
        .map_err(RunError::Runtime)
}

impl<M: CanMedium, B: CanBus, A: AnalogOut, E: EncoderIn> Runner<SimTime<M, B>, B, A, E> {
    /// Bring up `devices` (the drivers over `plant`'s devices, possibly wrapped) for `config`
    /// on simulated time.
    pub fn bring_up(
        config: &ForkliftConfig,
        plant: SimTimePlant<M>,
        devices: Devices<B, A, E>,
        options: RunOptions,
    ) -> Result<Self, RunError> {
        Self::bring_up_on(config, plant, devices, options, paused_runtime()?, None)
    }

    /// [`Self::bring_up`] on `rt` (paused, with the tasks of `devices` spawned on it), the
    /// boards' ASCII lines `ascii` served on it.
    fn bring_up_on(
        config: &ForkliftConfig,
        plant: SimTimePlant<M>,
        mut devices: Devices<B, A, E>,
        options: RunOptions,
        rt: Runtime,
        ascii: Option<SimAsciiBoards<M::Socket>>,
    ) -> Result<Self, RunError> {
        // Tokio's paused clock at the plant's time zero.
        let origin = rt.block_on(async { tokio::time::Instant::now() });
        let link = InProcessLink::new(config.link_key()?, config.gate_settings());
        let monitor = devices
            .monitor
            .take()
            .map(|socket| BusMonitor::new(socket, options.record_frames));
        let composition = Composition {
            mailbox: link.mailbox(),
            link: {
                let counts = link.shared_counts();
                Box::new(move || counts.load())
            },
            bus: monitor.as_ref().map(BusMonitor::counts),
        };
        let clock = SimTime {
            plant,
            rt,
            origin,
            stop: Arc::new(StopSignal::default()),
            slow_side: None,
            monitor,
            ascii,
            monitor_at_start: (0, 0),
            link,
            script: None,
            stepping: Stepping {
                start: Duration::ZERO,
                period_ns: 0,
                cycles: 0,
                next_op_s: 0.0,
                frozen: Duration::ZERO,
            },
        };
        let mut runner = Self::compose(config, devices, clock, composition, options)?;
        let hz = runner
            .task
            .machine
            .params()
            .cycle_hz
            .round()
            .clamp(1.0, 100_000.0) as u64;
        let c = &mut runner.clock;
        c.stepping.period_ns = 1_000_000_000 / hz;
        c.stepping.start = c.plant.now();
        // The run's own traffic: the monitor also heard bring-up.
        c.monitor_at_start = super::bus_now(c.monitor.as_ref().map(BusMonitor::counts).as_ref());
        c.script = runner.options.mission.take();
        Ok(runner)
    }

    /// The plant.
    pub fn plant(&self) -> &SimTimePlant<M> {
        &self.clock.plant
    }

    /// The plant, for fault injection.
    pub fn plant_mut(&mut self) -> &mut SimTimePlant<M> {
        &mut self.clock.plant
    }

    /// The wheels' ODrive ASCII lines when the wheels are over `[ascii]`, for fault injection.
    pub fn ascii_lines(&self) -> Option<&SimAsciiBoards<M::Socket>> {
        self.clock.ascii()
    }

    /// Simulated time when the run (after bring-up) started.
    pub fn start(&self) -> Duration {
        self.clock.stepping.start
    }

    /// Simulated time now (the drivers' clock), s.
    pub fn now_s(&self) -> f64 {
        self.clock.plant.now().as_secs_f64()
    }

    /// The run time of the next cycle, s since [`Self::start`].
    pub fn next_cycle_s(&self) -> f64 {
        let s = &self.clock.stepping;
        (s.at(s.cycles) - s.start).as_secs_f64()
    }

    /// The mission's operator, if any, is replaced by `script` from the next cycle on.
    pub fn set_mission(&mut self, script: Option<OperatorScript>) {
        self.clock.script = script;
    }

    /// Sign `intent` and pass it through the operator gate now.
    pub fn send_operator(&mut self, intent: &OperatorIntent) -> Result<(), DropReason> {
        let now_s = self.now_s();
        self.clock.link.send(intent, now_s)
    }

    /// Pass raw bytes through the operator gate now (a forged, replayed or malformed datagram).
    pub fn operator_datagram(&mut self, bytes: &[u8]) -> Result<(), DropReason> {
        let now_s = self.now_s();
        self.clock.link.datagram(bytes, now_s)
    }

    /// One cycle at the next grid time: world, operator, machine, account.
    pub fn step(&mut self) -> CycleSnapshot {
        self.step_wrapped(|cycle| cycle())
    }

    /// [`Self::step`] with the cycle task's call (the machine's cycle and its account) run by
    /// `wrap` (an allocation counter in a test).
    pub fn step_wrapped(
        &mut self,
        wrap: impl FnOnce(&mut dyn FnMut() -> CycleSnapshot) -> CycleSnapshot,
    ) -> CycleSnapshot {
        let s = self.clock.stepping;
        let now = s.at(s.cycles);
        let t_s = (now - s.start).as_secs_f64();
        self.clock.advance_to(now);
        if t_s >= self.clock.stepping.next_op_s {
            self.clock.stepping.next_op_s += OPERATOR_PERIOD_S;
            if let Some(intent) = self.clock.script.as_mut().and_then(|script| script(t_s)) {
                // A drop is counted by the gate and reported; the machine never sees it.
                let _ = self.send_operator(&intent);
            }
        }
        let now_s = now.as_secs_f64();
        let task = &mut self.task;
        let snap = wrap(&mut || task.run_cycle(now_s, 0, s.period_ns));
        self.clock.stepping.cycles += 1;
        // After the machine's cycle, outside it: what the cycle sent, and the status side.
        if let Some(m) = self.clock.monitor.as_mut() {
            m.drain(now);
        }
        if let Some(status) = self.status.as_mut() {
            status.pump();
        }
        snap
    }

    /// A freeze of the whole process for `freeze` (every thread stopped, as by SIGSTOP): nothing
    /// runs, then the next cycle of the grid runs `freeze` late, before the plant, the slow
    /// side and the operator have caught up (as after SIGCONT when the cycle thread runs
    /// first): the drivers' clock jumps, no frame arrived meanwhile. `scheduled` says whether
    /// the schedule's account of the lateness reaches the machine (the real-time cycle's tick)
    /// or only the gap since the previous cycle does. The next [`Self::step`] catches the world
    /// up.
    pub fn frozen_step(&mut self, freeze: Duration, scheduled: bool) -> CycleSnapshot {
        self.clock.stepping.frozen += freeze;
        let s = self.clock.stepping;
        let now = s.at(s.cycles);
        self.clock.plant.clock().set(now);
        let late_ns = if scheduled {
            u64::try_from(freeze.as_nanos()).unwrap_or(u64::MAX)
        } else {
            0
        };
        let snap = self.task.run_cycle(now.as_secs_f64(), late_ns, s.period_ns);
        self.clock.stepping.cycles += 1;
        if let Some(status) = self.status.as_mut() {
            status.pump();
        }
        snap
    }

    /// Cycle for `duration_s` of simulated time.
    pub fn run_for(&mut self, duration_s: f64) {
        self.run_observed(duration_s, |_, _, _| true);
    }

    /// Cycle for `duration_s` of simulated time, calling `observer` after every cycle with
    /// the plant (to inject faults), the run time of the cycle (s since [`Self::start`]) and
    /// its snapshot; it returns whether to go on.
    pub fn run_observed(
        &mut self,
        duration_s: f64,
        mut observer: impl FnMut(&mut SimTimePlant<M>, f64, &CycleSnapshot) -> bool,
    ) {
        let s = self.clock.stepping;
        let duration_ns = (duration_s.max(0.0) * 1e9) as u64;
        let end = s.cycles + duration_ns.div_ceil(s.period_ns.max(1));
        while self.clock.stepping.cycles < end {
            let t_s = self.next_cycle_s();
            let snap = self.step();
            if !observer(&mut self.clock.plant, t_s, &snap) {
                return;
            }
        }
    }

    /// Cycle until `done` holds for a snapshot, for at most `within_s` of simulated time.
    pub fn run_until(
        &mut self,
        what: &str,
        within_s: f64,
        mut done: impl FnMut(&CycleSnapshot) -> bool,
    ) -> Result<CycleSnapshot, NotWithin> {
        let end_s = self.next_cycle_s() + within_s;
        while self.next_cycle_s() < end_s {
            let snap = self.step();
            if done(&snap) {
                return Ok(snap);
            }
        }
        Err(NotWithin {
            what: what.to_owned(),
            within_s,
            state: self.machine().safety().state(),
        })
    }

    /// Cycle until a stop is entered, for at most `within_s` of simulated time; its record.
    pub fn run_until_stopped(
        &mut self,
        what: &str,
        within_s: f64,
    ) -> Result<StopRecord, NotWithin> {
        let snap = self.run_until(what, within_s, |s| {
            matches!(s.event, Some(SafetyEvent::Stopped(_)))
        })?;
        match snap.event {
            Some(SafetyEvent::Stopped(r)) => Ok(r),
            _ => Err(NotWithin {
                what: what.to_owned(),
                within_s,
                state: self.machine().safety().state(),
            }),
        }
    }

    /// Run for the options' duration (30 s when none was given), then shut down and report.
    pub fn run(mut self) -> RunReport {
        let d = self.options.duration.map_or(30.0, |d| d.as_secs_f64());
        self.run_for(d);
        self.finish()
    }

    /// Shut down (axes to IDLE, amplifiers servo off) and report.
    pub fn finish(self) -> RunReport {
        let Runner {
            mut clock,
            mut task,
            status,
            common,
            mut options,
        } = self;
        let started_at_s = clock.stepping.start.as_secs_f64();
        let ended_at_s = task.machine.last().at_s.max(started_at_s);
        let cycles = clock.stepping.cycles;
        let bus = clock.monitor.as_ref().map(BusMonitor::counts);
        let at_end = super::bus_now(bus.as_ref());
        let mut shutdown = super::idle_axes(&mut task, &mut clock, &common);
        task.close();
        clock.stop.request();
        if let Some(handle) = clock.slow_side.take() {
            let until = clock.plant.now() + SLOW_SIDE_END_WAIT;
            while !handle.is_finished() && clock.plant.now() < until {
                clock.pump();
            }
            handle.abort();
            let end = clock.run_tasks(handle).unwrap_or_default();
            shutdown.servo_off = end
                .servo_off
                .into_iter()
                .filter_map(|(station, off)| off.then_some(station))
                .collect();
        }
        let outcome = status.map(|s| s.finish()).unwrap_or_default();
        let ending = Ending {
            real_time: RtFigures::default(),
            timing: TaskSummary {
                name: "machine cycle",
                cycles,
                overruns: 0,
                skipped: 0,
                lateness: Default::default(),
                compute: Default::default(),
            },
            span_s: (started_at_s, ended_at_s),
            link: clock.link_counts(),
            operator_addr: clock.operator_addr(),
            monitor: MonitorFigures {
                counts: bus,
                at_start: clock.monitor_at_start,
                at_end,
                record: clock.monitor.take().and_then(BusMonitor::finish),
            },
            status: outcome,
            shutdown,
        };
        let labels = std::mem::take(&mut options.labels);
        super::report(SimTime::<M, B>::NAME, &mut task, &common, labels, ending)
    }
}

/// A simulated-time wait that ran out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{what}: not within {within_s} s of simulated time (state {state:?})")]
pub struct NotWithin {
    /// What was awaited.
    pub what: String,
    /// The simulated time allowed, s.
    pub within_s: f64,
    /// The stop state at the end.
    pub state: StopState,
}

#[cfg(test)]
mod tests {
    use std::sync::Mutex;

    use super::*;

    /// What the simulated clock relies on: on a current-thread runtime started paused,
    /// `block_on(sleep_until(t))` runs the spawned tasks' work due up to `t` and advances the
    /// clock only to `t`, in whole timer ticks (1 ms).
    #[test]
    fn a_paused_runtime_runs_the_tasks_up_to_the_time_asked_and_never_past_it() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_time()
            .start_paused(true)
            .build()
            .expect("runtime");
        let origin = rt.block_on(async { tokio::time::Instant::now() });
        let seen = Arc::new(Mutex::new(Vec::new()));
        let log = Arc::clone(&seen);
        drop(rt.spawn(async move {
            loop {
                let now = tokio::time::Instant::now();
                log.lock().expect("log").push((now - origin).as_millis());
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        }));
        let run_to = |ms: u64| {
            rt.block_on(async move {
                tokio::time::sleep_until(origin + Duration::from_millis(ms)).await;
                tokio::time::Instant::now() - origin
            })
        };
        assert_eq!(run_to(35), Duration::from_millis(35));
        assert_eq!(*seen.lock().expect("log"), [0, 10, 20, 30]);
        assert_eq!(run_to(36), Duration::from_millis(36));
        assert_eq!(
            seen.lock().expect("log").len(),
            4,
            "nothing due before 40 ms"
        );
        assert_eq!(run_to(41), Duration::from_millis(41));
        assert_eq!(*seen.lock().expect("log"), [0, 10, 20, 30, 40]);
    }
}
