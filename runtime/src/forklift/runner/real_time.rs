//! The runner on real time: the machine's cycle as the one task of a [`Schedule`] on the real
//! [`MonotonicClock`] at the machine's cycle rate, on its own thread with the asked
//! [`RtSettings`](crate::schedule::RtSettings), `now_s` read from the drivers' clock. Beside it,
//! each on its own thread: the operator link's UDP receiver (feeding the machine's mailbox;
//! bound before bring-up, so a wrong key or a taken port fails before anything moves), the
//! slow side, the bus monitor (started before bring-up, so it hears it) and the status side.
//! A mission operator, if any, is a real UDP client of the link. When the run ends (duration,
//! stop flag, Ctrl-C through [`install_sigint`](super::install_sigint)) the axes go to IDLE,
//! the amplifiers servo off, and the [`RunReport`] comes back.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use drivebus_drivers::can::CanBus;
use drivebus_drivers::mrj4::io::{AnalogOut, EncoderIn};

use super::monitor::{BusMonitor, MonitorThread};
use super::operator::{MissionOperator, OPERATOR_RATE_HZ};
use super::report::{MonitorFigures, RtFigures};
use super::status::{self, RunSink};
use super::{Composition, Devices, Ending, RunClock, RunError, RunOptions, RunReport, Runner};
use crate::forklift::bringup::{BringupClock, StationBringup, StationError};
use crate::forklift::config::ForkliftConfig;
use crate::forklift::slow_side::{SlowSideSetup, SlowSideThread};
use crate::operator::{LinkCounts, LinkKey, OperatorGate, OperatorInlet, OperatorReceiver};
use crate::schedule::{MonotonicClock, OverrunPolicy, Schedule, TaskSpec};

/// How long bring-up sleeps between polls of the bus while it waits for a drive (polling a
/// device on real time).
pub const BRINGUP_POLL: Duration = Duration::from_millis(1);

/// The real-time clock's side of a run: the threads beside the cycle.
#[derive(Debug)]
pub struct RealTime {
    receiver: Arc<OperatorReceiver>,
    key: LinkKey,
    monitor: Option<MonitorThread>,
    slow_side: Option<SlowSideThread>,
}

impl RealTime {
    /// Where the operator link listens (the real port when the config binds port 0).
    pub fn operator_socket(&self) -> SocketAddr {
        self.receiver.local_addr()
    }

    /// The operator link's gate and mailbox, for another transport (the fleet's Zenoh session).
    pub fn operator_inlet(&self) -> Arc<OperatorInlet> {
        self.receiver.inlet()
    }
}

impl BringupClock for RealTime {
    fn pump(&mut self) {
        std::thread::sleep(BRINGUP_POLL);
    }

    fn start_slow_side(
        &mut self,
        setup: SlowSideSetup,
    ) -> Result<Vec<StationBringup>, StationError> {
        let (side, stations) = SlowSideThread::spawn(setup)?;
        self.slow_side = Some(side);
        Ok(stations)
    }
}

impl RunClock for RealTime {
    const NAME: &'static str = "real time";

    fn link_counts(&self) -> LinkCounts {
        self.receiver.counts()
    }

    fn operator_addr(&self) -> String {
        self.receiver.local_addr().to_string()
    }
}

fn thread_err(what: &'static str) -> impl FnOnce(std::io::Error) -> RunError {
    move |source| RunError::Thread { what, source }
}

impl<B, A, E> Runner<RealTime, B, A, E>
where
    B: CanBus + Send + 'static,
    A: AnalogOut + 'static,
    E: EncoderIn + 'static,
{
    /// Bind the operator link, start the bus monitor, and bring up every device of `config`
    /// on `devices` on real time.
    pub fn bring_up(
        config: &ForkliftConfig,
        mut devices: Devices<B, A, E>,
        options: RunOptions,
    ) -> Result<Self, RunError> {
        // The operator link first: a wrong key or a taken port fails before anything moves.
        let key = config.link_key()?;
        let gate = OperatorGate::new(key.clone(), config.gate_settings())
            .with_lease_timeout_s(config.lease_timeout_s());
        let receiver = Arc::new(OperatorReceiver::spawn_into(
            &config.operator.bind,
            OperatorInlet::new(gate),
        )?);
        // The monitor hears bring-up too.
        let monitor = devices
            .monitor
            .take()
            .map(|s| {
                MonitorThread::spawn(
                    BusMonitor::new(s, options.record_frames),
                    Arc::clone(&devices.clock),
                )
            })
            .transpose()
            .map_err(thread_err("bus monitor"))?;
        let composition = Composition {
            mailbox: receiver.mailbox(),
            link: {
                let r = Arc::clone(&receiver);
                Box::new(move || r.counts())
            },
            bus: monitor.as_ref().map(MonitorThread::counts),
        };
        let clock = RealTime {
            receiver,
            key,
            monitor,
            slow_side: None,
        };
        Self::compose(config, devices, clock, composition, options)
    }

    /// Where the operator link listens.
    pub fn operator_socket(&self) -> SocketAddr {
        self.clock.operator_socket()
    }

    /// The operator link's gate and mailbox (for the fleet's Zenoh transport).
    pub fn operator_inlet(&self) -> Arc<OperatorInlet> {
        self.clock.operator_inlet()
    }

    /// Run the cycle until the duration is over or the stop flag is set; `sink` gets the
    /// status and the events on the status thread. Blocks; returns the run's report.
    pub fn run(self, sink: Box<dyn RunSink>) -> Result<RunReport, RunError> {
        let Runner {
            mut clock,
            task,
            status,
            common,
            mut options,
        } = self;
        let mut status = status.ok_or(RunError::Panicked("status"))?;
        status.set_sink(sink);
        let cycle_hz = task.machine.params().cycle_hz;
        let hz = cycle_hz.round().clamp(1.0, 100_000.0) as u32;
        let period_ns = 1_000_000_000 / u64::from(hz);
        let status_thread = status::spawn(status).map_err(thread_err("status"))?;
        let mission = options
            .mission
            .take()
            .map(|script| {
                MissionOperator::spawn(
                    clock.operator_socket(),
                    clock.key.clone(),
                    OPERATOR_RATE_HZ,
                    script,
                )
            })
            .transpose()?;
        let mut schedule = Schedule::<super::CycleTask<B, A, E>>::new(OverrunPolicy::Count);
        schedule.add(
            TaskSpec::at_hz("machine cycle", hz, period_ns / 2),
            |cx: &mut super::CycleTask<B, A, E>, tick| cx.step(tick),
        )?;
        let started_at_s = common.drivers_clock.now().as_secs_f64();
        // The run's own traffic: the monitor also heard bring-up.
        let bus = clock.monitor.as_ref().map(MonitorThread::counts);
        let at_start = super::bus_now(bus.as_ref());
        let duration_ns = options
            .duration
            .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
        let handle = schedule.spawn(
            MonotonicClock::with_spin_margin_ns(options.spin_margin_ns),
            task,
            options.rt,
            duration_ns,
            Arc::clone(&options.stop),
        )?;
        let spawned = handle.join().map_err(|_| RunError::Panicked("cycle"))?;
        let ended_at_s = common.drivers_clock.now().as_secs_f64();
        let at_end = super::bus_now(bus.as_ref());
        drop(mission);
        let mut task = spawned.ctx;
        // Leave the machine safe: the axes idle, then (slow side) the amplifiers servo off.
        let mut shutdown = super::idle_axes(&mut task, &mut clock, &common);
        task.close();
        if let Some(side) = clock.slow_side.take() {
            shutdown.servo_off = side
                .finish()
                .servo_off
                .into_iter()
                .filter_map(|(station, off)| off.then_some(station))
                .collect();
        }
        let record = clock.monitor.take().and_then(MonitorThread::finish);
        let outcome = status_thread
            .join()
            .map_err(|_| RunError::Panicked("status"))?;
        spawned.result?;
        let timing = spawned
            .schedule
            .summaries()
            .into_iter()
            .next()
            .ok_or(RunError::Panicked("cycle"))?;
        let ending = Ending {
            real_time: RtFigures::from_report(&spawned.rt_report, options.spin_margin_ns),
            timing,
            span_s: (started_at_s, ended_at_s),
            link: clock.link_counts(),
            operator_addr: clock.operator_addr(),
            monitor: MonitorFigures {
                counts: bus,
                at_start,
                at_end,
                record: record.filter(|_| options.record_frames.is_some()),
            },
            status: outcome,
            shutdown,
        };
        let labels = std::mem::take(&mut options.labels);
        Ok(super::report(
            RealTime::NAME,
            &mut task,
            &common,
            labels,
            ending,
        ))
    }
}
