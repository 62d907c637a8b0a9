//! The machine's identification mode (`drivebus ident wheel|lift`): an [`IdentSession`] given to
//! [`Machine::start_ident`] takes over the wheel or lift outputs from the controllers inside
//! the ordinary cycle, so the excitation goes through the real drivers and every safety check
//! of the cycle still runs; each loop cycle logs its samples into the session's pre-allocated
//! [`Recorder`] (synchronously, at the loop rate, without allocation).
//!
//! The session's course:
//!
//! 1. **waiting**: until the stop machine is running (the operator enabled), the wheel axes
//!    are in closed loop (wheel) or both amplifiers are ready (lift);
//! 2. **positioning** (lift only): the lift loop brings both carriers to the plan's offset at
//!    the configured speed and holds them there until both are within
//!    [`POSITION_TOLERANCE_MM`] of it for [`SETTLE_S`]; the mean command over that time is the
//!    holding bias added to the excitation;
//! 3. **exciting**: the excitation's commands go out instead of the controllers' (the wheel
//!    torques; the lift command volts), the outputs (wheel speeds in rad/s, motor angles in
//!    rad) are logged every loop cycle until the excitation is done;
//! 4. **finished**: the record goes to the session's receiver ([`IdentEnd::Completed`]), the
//!    controllers take over again from rest (the lift holds where it is) and the finished
//!    flag is set (a real-time runner stops on it).
//!
//! Any stop of the stop machine after the waiting phase (operator stop or emergency stop, a
//! fault, an alarm) aborts the session: the stop machine has already made the axes and
//! amplifiers safe, the partial record is discarded and [`IdentEnd::Aborted`] says why.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

use drivebus_drivers::can::CanBus;
use drivebus_drivers::mrj4::io::{AnalogOut, EncoderIn};
use thiserror::Error;

use super::{Machine, WHEELS, WheelCommand};
use crate::forklift::config::SetpointKind;
use crate::ident::{
    ChannelSample, Excitation, ExcitationRun, IdentPlan, MAX_CHANNELS, Phase, PlantKind,
    RecordError, Recorder,
};
use crate::safety::{SafetyOutputs, StopRecord, StopState};

/// How close to the offset both carriers must be before the lift's excitation starts, mm.
pub const POSITION_TOLERANCE_MM: f64 = 0.5;

/// How long both carriers must stay at the offset before the excitation starts, s.
pub const SETTLE_S: f64 = 1.0;

/// The positioning's allowance beyond the travel at the speed limit, s.
pub const POSITION_SLACK_S: f64 = 10.0;

/// How an identification session ended.
#[derive(Debug)]
pub enum IdentEnd {
    /// The excitation ran to its end: the full record.
    Completed(Recorder),
    /// The session was aborted; its partial record was discarded.
    Aborted(IdentAbort),
}

/// Why and when a session was aborted.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentAbort {
    /// When, s on the drivers' clock.
    pub at_s: f64,
    /// The logged cycles that were discarded.
    pub discarded_cycles: usize,
    /// What ended it.
    pub reason: AbortReason,
}

/// What ended a session early.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AbortReason {
    /// The stop machine left running.
    #[error("the machine stopped ({})", match .record {
        Some(r) => r.to_string(),
        None => format!("state {}", .state.name()),
    })]
    Stopped {
        /// The stop machine's state then.
        state: StopState,
        /// The stop's record, if the stop machine keeps one.
        record: Option<StopRecord>,
    },
    /// The carriers did not settle at the offset in time.
    #[error(
        "the carriers did not settle within {tolerance_mm} mm of the offset {offset_mm} mm within {within_s:.1} s (at {master_mm:.2} and {slave_mm:.2} mm)"
    )]
    NotPositioned {
        /// The offset, mm.
        offset_mm: f64,
        /// The tolerance, mm.
        tolerance_mm: f64,
        /// The time allowed, s.
        within_s: f64,
        /// The master carrier's position then, mm.
        master_mm: f64,
        /// The slave carrier's position then, mm.
        slave_mm: f64,
    },
    /// A sample could not be logged.
    #[error("the record refused a sample: {0}")]
    Record(RecordError),
}

/// Why a session cannot be given to this machine.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IdentStartError {
    /// The wheel model maps a torque command to the wheel speed; with velocity setpoints the
    /// ODrives close the loop and there is no torque command to excite.
    #[error(
        "wheel identification needs torque setpoints (the model maps a torque command to the wheel speed); the config's [[can]] setpoint is \"velocity\" (fix: setpoint = \"torque\" for the identification)"
    )]
    VelocitySetpoints,
    /// The plan was made for another loop rate.
    #[error(
        "the plan's loop period {plan_s} s is not the machine's {kind} loop period {machine_s} s"
    )]
    Period {
        /// Wheel or lift.
        kind: &'static str,
        /// The plan's period, s.
        plan_s: f64,
        /// The machine's period, s.
        machine_s: f64,
    },
    /// A session is already running.
    #[error("an identification session is already running")]
    Busy,
}

/// Where a session is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    Waiting,
    Positioning {
        started_s: f64,
        deadline_s: f64,
        settled_since_s: Option<f64>,
        bias_sum_v: [f64; 2],
        bias_n: u32,
    },
    Exciting {
        run: ExcitationRun,
        t0_s: f64,
        /// The machine's count of the session's loop cycles when the excitation started.
        first_cycle: u64,
    },
    Finished {
        hold_mm: f64,
    },
}

/// One identification run inside the machine's cycle (see the module docs).
#[derive(Debug)]
pub struct IdentSession {
    kind: PlantKind,
    excitation: Excitation,
    period_s: f64,
    offset_mm: Option<f64>,
    recorder: Option<Recorder>,
    step: Step,
    end: SyncSender<IdentEnd>,
    finished: Arc<AtomicBool>,
    hold_mm: Option<f64>,
}

/// The receiving half of a session: how it ended.
#[derive(Debug)]
pub struct IdentReceiver(Receiver<IdentEnd>);

impl IdentReceiver {
    /// The session's end, once it came.
    pub fn try_take(&self) -> Option<IdentEnd> {
        self.0.try_recv().ok()
    }
}

impl IdentSession {
    /// A session running `plan`, its record allocated now; `finished` is set when it ends
    /// (completed or aborted).
    pub fn new(plan: &IdentPlan, finished: Arc<AtomicBool>) -> (Self, IdentReceiver) {
        let (end, rx) = sync_channel(1);
        let session = Self {
            kind: plan.kind(),
            excitation: *plan.excitation(),
            period_s: plan.period_s(),
            offset_mm: plan.offset_mm(),
            recorder: Some(plan.recorder()),
            step: Step::Waiting,
            end,
            finished,
            hold_mm: None,
        };
        (session, IdentReceiver(rx))
    }

    /// Wheel or lift.
    pub fn kind(&self) -> PlantKind {
        self.kind
    }

    /// Whether the session has ended.
    pub fn is_finished(&self) -> bool {
        matches!(self.step, Step::Finished { .. })
    }

    /// End the session with `end`: hand it over, set the finished flag, hold the lift at
    /// `hold_mm`. Allocation-free (the queue has room for the one end).
    fn finish(&mut self, end: IdentEnd, hold_mm: f64) {
        self.step = Step::Finished { hold_mm };
        // The receiver may be gone (the caller gave up): nothing else to tell.
        let _ = self.end.try_send(end);
        self.finished.store(true, Ordering::Release);
    }

    fn abort(&mut self, at_s: f64, reason: AbortReason, hold_mm: f64) {
        let discarded_cycles = self.recorder.as_ref().map_or(0, Recorder::len);
        if let Some(r) = self.recorder.as_mut() {
            r.clear();
        }
        let abort = IdentAbort {
            at_s,
            discarded_cycles,
            reason,
        };
        self.finish(IdentEnd::Aborted(abort), hold_mm);
    }

    /// Log one loop cycle; a refused sample aborts.
    fn log(&mut self, at_s: f64, t_s: f64, samples: &[ChannelSample], hold_mm: f64) -> bool {
        let pushed = match self.recorder.as_mut() {
            Some(r) => r.push(t_s, samples),
            None => Ok(()),
        };
        match pushed {
            Ok(()) => true,
            Err(e) => {
                self.abort(at_s, AbortReason::Record(e), hold_mm);
                false
            }
        }
    }

    /// The excitation is done at the loop cycle the machine counts as `cycle` (not logged):
    /// the record, with the loop cycles that ran since the excitation started, is handed over.
    fn complete(&mut self, hold_mm: f64, cycle: u64) {
        let mut record = self.recorder.take().unwrap_or_else(|| Recorder::new(0, 0));
        if let Step::Exciting { first_cycle, .. } = self.step {
            let ran = cycle.saturating_sub(first_cycle);
            record.set_loop_cycles(usize::try_from(ran).unwrap_or(usize::MAX));
        }
        self.finish(IdentEnd::Completed(record), hold_mm);
    }
}

impl<B: CanBus, A: AnalogOut, E: EncoderIn> Machine<B, A, E> {
    /// Give the machine an identification session (see [`IdentSession`]): from the next cycle
    /// on it drives the excitation when the machine runs. Refused for a plan of another loop
    /// rate, wheel identification with velocity setpoints, or while a session runs.
    pub fn start_ident(&mut self, session: IdentSession) -> Result<(), IdentStartError> {
        if self.ident.as_ref().is_some_and(|s| !s.is_finished()) {
            return Err(IdentStartError::Busy);
        }
        let (kind, machine_s) = match session.kind {
            PlantKind::Wheel => {
                if self.params.setpoint == SetpointKind::Velocity {
                    return Err(IdentStartError::VelocitySetpoints);
                }
                ("wheel", self.params.wheel.period_s)
            }
            PlantKind::Lift => ("lift", self.params.lift.period_s),
        };
        if (session.period_s - machine_s).abs() > 1e-9 * machine_s {
            return Err(IdentStartError::Period {
                kind,
                plan_s: session.period_s,
                machine_s,
            });
        }
        self.ident = Some(session);
        Ok(())
    }

    /// The identification session, if one was given.
    pub fn ident(&self) -> Option<&IdentSession> {
        self.ident.as_ref()
    }

    fn mean_lift_mm(&self) -> f64 {
        0.5 * (self.lift_mm[0] + self.lift_mm[1])
    }

    /// After safety: a session past waiting aborts on any stop; a lift session (or a wheel
    /// session, to hold the lift) sets the lift target.
    pub(super) fn ident_after_safety(&mut self, now_s: f64, out: &SafetyOutputs) {
        let mean_mm = self.mean_lift_mm();
        let record = self.safety.record();
        let Some(s) = self.ident.as_mut() else {
            return;
        };
        let active = matches!(s.step, Step::Positioning { .. } | Step::Exciting { .. });
        let exciting_lift = s.kind == PlantKind::Lift && matches!(s.step, Step::Exciting { .. });
        if active && out.state != StopState::Running {
            let reason = AbortReason::Stopped {
                state: out.state,
                record,
            };
            s.abort(now_s, reason, mean_mm);
            if exciting_lift {
                // The lift loop takes over (holding or servo off) from rest where it is.
                let rad = self.lift_rad;
                self.lift.settle_at(rad);
                self.lift_ref = super::LiftRamp::at(mean_mm);
                self.hold_mm = None;
            }
        }
        let Some(s) = self.ident.as_mut() else {
            return;
        };
        let target_mm = match s.step {
            Step::Finished { hold_mm } => hold_mm,
            _ => match (s.kind, s.offset_mm) {
                (PlantKind::Lift, Some(offset_mm)) => offset_mm,
                _ => *s.hold_mm.get_or_insert(mean_mm),
            },
        };
        self.lift_target_mm = target_mm;
    }

    /// The wheel command of a wheel session on a wheel cycle with every axis armed (None: the
    /// wheel loop's), logging the cycle.
    pub(super) fn ident_wheels(
        &mut self,
        now_s: f64,
        running: bool,
        speeds_rad_s: &[f64; WHEELS],
    ) -> Option<WheelCommand> {
        let mean_mm = self.mean_lift_mm();
        // This wheel cycle's number: the account counts it at the end of the cycle.
        let cycle = self.counts.wheel_cycles;
        let s = self.ident.as_mut().filter(|s| s.kind == PlantKind::Wheel)?;
        if !running {
            return None;
        }
        if s.step == Step::Waiting {
            // A wheel run needs no positioning: it starts on the first armed wheel cycle.
            let run = s.excitation.start(speeds_rad_s, &[0.0; WHEELS]).ok()?;
            s.step = Step::Exciting {
                run,
                t0_s: now_s,
                first_cycle: cycle,
            };
        }
        let Step::Exciting { run, t0_s, .. } = s.step else {
            return None;
        };
        let t_s = now_s - t0_s;
        let mut out = [ChannelSample::default(); WHEELS];
        let phase = run.step(t_s, speeds_rad_s, &mut out).ok()?;
        if phase == Phase::Done {
            s.complete(mean_mm, cycle);
            // The wheel loops take over from rest.
            self.wheels = self.wheels_at_rest;
            return None;
        }
        if !s.log(now_s, t_s, &out, mean_mm) {
            return None;
        }
        Some(WheelCommand::TorqueNm(out.map(|c| c.command)))
    }

    /// The lift command volts of a lift session on a lift cycle with the amplifiers ready, given
    /// the lift loop's `loop_v` for this cycle (None: the lift loop's own), logging the cycle.
    /// `loop_v` is None when the lift loop was not run (exciting).
    pub(super) fn ident_lift(
        &mut self,
        now_s: f64,
        running: bool,
        loop_v: Option<[f64; 2]>,
    ) -> Option<[f64; 2]> {
        let (mm, rad, mean_mm) = (self.lift_mm, self.lift_rad, self.mean_lift_mm());
        let speed_mm_s = self.params.limits.lift_speed_mm_s;
        let s = self.ident.as_mut().filter(|s| s.kind == PlantKind::Lift)?;
        let offset_mm = s.offset_mm?;
        if !running {
            return None;
        }
        match s.step {
            Step::Waiting => {
                let travel_s = (mean_mm - offset_mm).abs() / speed_mm_s.max(1e-9);
                s.step = Step::Positioning {
                    started_s: now_s,
                    deadline_s: now_s + travel_s + POSITION_SLACK_S,
                    settled_since_s: None,
                    bias_sum_v: [0.0; 2],
                    bias_n: 0,
                };
                None
            }
            Step::Positioning {
                started_s,
                deadline_s,
                settled_since_s,
                bias_sum_v,
                bias_n,
            } => {
                let v = loop_v?;
                let at = mm
                    .iter()
                    .all(|x| (x - offset_mm).abs() <= POSITION_TOLERANCE_MM);
                if !at {
                    if now_s > deadline_s {
                        let reason = AbortReason::NotPositioned {
                            offset_mm,
                            tolerance_mm: POSITION_TOLERANCE_MM,
                            within_s: deadline_s - started_s,
                            master_mm: mm[0],
                            slave_mm: mm[1],
                        };
                        s.abort(now_s, reason, mean_mm);
                        return None;
                    }
                    s.step = Step::Positioning {
                        started_s,
                        deadline_s,
                        settled_since_s: None,
                        bias_sum_v: [0.0; 2],
                        bias_n: 0,
                    };
                    return None;
                }
                let since_s = settled_since_s.unwrap_or(now_s);
                let sum = [bias_sum_v[0] + v[0], bias_sum_v[1] + v[1]];
                let n = bias_n + 1;
                if now_s - since_s < SETTLE_S {
                    s.step = Step::Positioning {
                        started_s,
                        deadline_s,
                        settled_since_s: Some(since_s),
                        bias_sum_v: sum,
                        bias_n: n,
                    };
                    return None;
                }
                let bias = sum.map(|x| x / f64::from(n));
                let run = s.excitation.start(&rad, &bias).ok()?;
                s.step = Step::Exciting {
                    run,
                    t0_s: now_s,
                    first_cycle: self.counts.lift_cycles,
                };
                self.excite_lift(now_s, rad, mean_mm)
            }
            Step::Exciting { .. } => self.excite_lift(now_s, rad, mean_mm),
            Step::Finished { .. } => None,
        }
    }

    fn excite_lift(&mut self, now_s: f64, rad: [f64; 2], mean_mm: f64) -> Option<[f64; 2]> {
        // This lift cycle's number: the account counts it at the end of the cycle.
        let cycle = self.counts.lift_cycles;
        let s = self.ident.as_mut()?;
        let Step::Exciting { run, t0_s, .. } = s.step else {
            return None;
        };
        let t_s = now_s - t0_s;
        let mut out = [ChannelSample::default(); 2];
        let phase = run.step(t_s, &rad, &mut out).ok()?;
        if phase == Phase::Done {
            s.complete(mean_mm, cycle);
            // The lift loop takes over from rest where the carriers are.
            self.lift.settle_at(rad);
            self.lift_ref = super::LiftRamp::at(mean_mm);
            self.hold_mm = None;
            return None;
        }
        if !s.log(now_s, t_s, &out, mean_mm) {
            self.lift.settle_at(rad);
            self.lift_ref = super::LiftRamp::at(mean_mm);
            return None;
        }
        Some([out[0].command, out[1].command])
    }

    /// Whether a lift session is exciting (the lift loop is not run meanwhile).
    pub(super) fn ident_lift_exciting(&self) -> bool {
        self.ident
            .as_ref()
            .is_some_and(|s| s.kind == PlantKind::Lift && matches!(s.step, Step::Exciting { .. }))
    }
}

const _: () = assert!(WHEELS <= MAX_CHANNELS);
