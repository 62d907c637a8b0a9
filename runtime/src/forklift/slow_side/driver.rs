//! The one loop that performs the policy's exchanges over the real link, and the slow side's
//! whole life around it: open the line, bring every station up
//! ([`bring_up_station`]), report that, then serve the [`Rs422Policy`] until stopped.
//!
//! The same `async` code runs on both clocks; only its executor differs:
//! - real time: [`SlowSideThread`], a thread with its own tokio current-thread runtime beside
//!   the cycle;
//! - simulated time: the runner spawns [`slow_side`] on a current-thread runtime started with
//!   paused time and runs it up to each cycle's time (`block_on(sleep_until(t))`: tokio runs
//!   every ready task and advances its clock only when all wait, never past `t`), so the
//!   exchanges happen exactly up to the cycle's time, deterministically.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::Duration;

use drivebus_drivers::mrj4::Amplifier;
use drivebus_drivers::mrj4::link::LinePort;
use drivebus_protocol::mrj4::{Station, StatusItem};
use tokio::sync::Notify;

use super::alarms::AmplifierAlarms;
use super::events::AmplifierEvent;
use super::line::{LineMedium, open_link};
use super::policy::{Exchange, Next, Outcome, PolicySettings, Rs422Counters, Rs422Policy};
use super::servo::LiftServo;
use crate::forklift::bringup::stations::{
    StationBringup, StationError, StationPlan, bring_up_station,
};
use crate::forklift::hardware::Rs422Line;

/// Extra time the stations' bring-up may take beyond the amplifiers' start-up wait (parameter
/// reads, and a few link timeouts of 3 x 300 ms).
pub const BRINGUP_SLACK: Duration = Duration::from_secs(30);

/// What the slow side reports once the stations were brought up (or why not).
pub type StationsReport = Result<Vec<StationBringup>, StationError>;

/// A stop request that wakes the slow side's loop at once (from any thread).
#[derive(Debug, Default)]
pub struct StopSignal {
    set: AtomicBool,
    notify: Notify,
}

impl StopSignal {
    /// Ask the slow side to stop (servo off, then end).
    pub fn request(&self) {
        self.set.store(true, Ordering::Release);
        self.notify.notify_one();
    }

    /// Whether a stop was asked for.
    pub fn is_set(&self) -> bool {
        self.set.load(Ordering::Acquire)
    }

    async fn wait(&self) {
        if !self.is_set() {
            self.notify.notified().await;
        }
    }
}

/// Everything the slow side needs.
pub struct SlowSideSetup {
    /// The line (port, framing, link settings, dialect, stations by carrier).
    pub line: Rs422Line,
    /// Where its bytes go.
    pub medium: LineMedium,
    /// What bring-up checks on every station.
    pub plan: StationPlan,
    /// The policy's settings.
    pub policy: PolicySettings,
    /// The servo hand-over with the cycle.
    pub servo: Arc<LiftServo>,
    /// The alarm hand-over with the cycle.
    pub alarms: Arc<AmplifierAlarms>,
    /// The counters (shared with whoever shows them).
    pub counts: Arc<Rs422Counters>,
    /// Where events go (the runner stamps and queues them; never blocks).
    pub emit: Box<dyn FnMut(AmplifierEvent) + Send>,
}

impl std::fmt::Debug for SlowSideSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SlowSideSetup")
            .field("line", &self.line)
            .field("medium", &self.medium)
            .field("policy", &self.policy)
            .finish_non_exhaustive()
    }
}

/// How the slow side ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SlowSideEnd {
    /// Per station (by number): whether its last acknowledged servo state is off.
    pub servo_off: Vec<(u8, bool)>,
}

/// Perform `exchange` over the amplifier handles.
async fn perform<P: LinePort>(amps: &[Amplifier<P>], exchange: Exchange) -> Outcome {
    let station = match exchange {
        Exchange::SetInputDevices { station, .. }
        | Exchange::ResetAlarm { station }
        | Exchange::CurrentAlarm { station }
        | Exchange::OutputDevices { station }
        | Exchange::FeedbackPulses { station } => station,
    };
    let Some(amp) = amps.iter().find(|a| a.station().number() == station) else {
        return Outcome::Failed(format!("station {station} is not on this line"));
    };
    let failed = |e: drivebus_drivers::mrj4::AmplifierError| Outcome::Failed(e.to_string());
    match exchange {
        Exchange::SetInputDevices { devices, .. } => amp
            .set_input_devices(devices)
            .await
            .map_or_else(failed, |()| Outcome::Done),
        Exchange::ResetAlarm { .. } => amp
            .reset_alarm()
            .await
            .map_or_else(failed, |()| Outcome::Done),
        Exchange::CurrentAlarm { .. } => amp
            .current_alarm()
            .await
            .map_or_else(failed, Outcome::Alarm),
        Exchange::OutputDevices { .. } => amp
            .output_devices()
            .await
            .map_or_else(failed, Outcome::Outputs),
        Exchange::FeedbackPulses { .. } => amp
            .status(StatusItem::CumulativeFeedbackPulses)
            .await
            .map_or_else(failed, |r| Outcome::Pulses(r.raw)),
    }
}

/// Serve `policy` over `amps` until it finishes (after `stop`), handing its events to `emit`.
pub async fn serve<P: LinePort>(
    amps: &[Amplifier<P>],
    policy: &mut Rs422Policy,
    stop: &StopSignal,
    emit: &mut (dyn FnMut(AmplifierEvent) + Send),
) {
    let origin = tokio::time::Instant::now();
    let mut outcome = None;
    loop {
        if stop.is_set() {
            policy.stop();
        }
        let next = policy.next(origin.elapsed(), outcome.take());
        while let Some(event) = policy.take_event() {
            emit(event);
        }
        match next {
            Next::Exchange(exchange) => outcome = Some(perform(amps, exchange).await),
            Next::WaitUntil(at) => {
                tokio::select! {
                    () = tokio::time::sleep_until(origin + at) => {}
                    () = stop.wait() => {}
                }
            }
            Next::Finished => return,
        }
    }
}

/// The slow side's whole life: open the line, bring up every station (reported on `report`),
/// then serve the policy until `stop`. Returns how it ended.
pub async fn slow_side(
    setup: SlowSideSetup,
    report: SyncSender<StationsReport>,
    stop: Arc<StopSignal>,
) -> SlowSideEnd {
    let SlowSideSetup {
        line,
        medium,
        plan,
        policy,
        servo,
        alarms,
        counts,
        mut emit,
    } = setup;
    let link = match open_link(&line, &medium) {
        Ok(l) => Arc::new(l),
        Err(e) => {
            let _ = report.try_send(Err(e));
            return SlowSideEnd::default();
        }
    };
    let mut amps = Vec::with_capacity(line.stations.len());
    for &n in &line.stations {
        match Station::new(n) {
            Ok(s) => amps.push(Amplifier::new(Arc::clone(&link), s)),
            Err(e) => {
                let _ = report.try_send(Err(StationError::Worker(format!("station {n}: {e}"))));
                return SlowSideEnd::default();
            }
        }
    }
    let bring_up = async {
        let mut found = Vec::with_capacity(amps.len());
        for (carrier, amp) in (1u8..).zip(&amps) {
            found.push(bring_up_station(amp, carrier, &plan).await?);
        }
        Ok(found)
    };
    let found = tokio::select! {
        found = bring_up => found,
        () = stop.wait() => return SlowSideEnd::default(),
    };
    let ok = found.is_ok();
    // The receiver is gone only when the runner gave up waiting; then nothing is served.
    if report.try_send(found).is_err() || !ok {
        return SlowSideEnd::default();
    }
    let mut policy = Rs422Policy::new(&policy, servo, alarms, counts);
    serve(&amps, &mut policy, &stop, &mut *emit).await;
    SlowSideEnd {
        servo_off: policy.servo_off(),
    }
}

/// The channel the stations' bring-up report comes back on.
pub fn report_channel() -> (SyncSender<StationsReport>, Receiver<StationsReport>) {
    sync_channel(1)
}

/// The slow side on real time: its own thread and tokio runtime.
#[derive(Debug)]
pub struct SlowSideThread {
    stop: Arc<StopSignal>,
    thread: Option<JoinHandle<SlowSideEnd>>,
}

impl SlowSideThread {
    /// Start the slow side on its own thread and wait (at most the stations' start-up wait
    /// plus [`BRINGUP_SLACK`]) for the stations' bring-up.
    pub fn spawn(setup: SlowSideSetup) -> Result<(Self, Vec<StationBringup>), StationError> {
        let stop = Arc::new(StopSignal::default());
        let wait = setup.line.settings.startup_wait() + BRINGUP_SLACK;
        let (tx, rx) = report_channel();
        let thread = {
            let stop = Arc::clone(&stop);
            std::thread::Builder::new()
                .name("rs422-slow-side".into())
                .spawn(move || {
                    let rt = match tokio::runtime::Builder::new_current_thread()
                        .enable_all()
                        .build()
                    {
                        Ok(rt) => rt,
                        Err(e) => {
                            let _ = tx.try_send(Err(StationError::Worker(format!(
                                "cannot start its tokio runtime: {e}"
                            ))));
                            return SlowSideEnd::default();
                        }
                    };
                    rt.block_on(slow_side(setup, tx, stop))
                })
                .map_err(|e| StationError::Worker(format!("cannot start the thread: {e}")))?
        };
        let side = Self {
            stop,
            thread: Some(thread),
        };
        match rx.recv_timeout(wait) {
            Ok(Ok(report)) => Ok((side, report)),
            Ok(Err(e)) => Err(e),
            Err(_) => Err(StationError::Worker(format!(
                "the amplifiers' bring-up did not finish within {wait:?}"
            ))),
        }
    }

    /// Stop the slow side (it switches the amplifiers servo off first) and wait for it.
    pub fn finish(mut self) -> SlowSideEnd {
        self.stop_and_join()
    }

    fn stop_and_join(&mut self) -> SlowSideEnd {
        self.stop.request();
        self.thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default()
    }
}

impl Drop for SlowSideThread {
    fn drop(&mut self) {
        self.stop_and_join();
    }
}
