//! The stop state machine: which outputs the cycle may write, and the restart rule.
//!
//! ```text
//!            enable (no cause)              cause (controlled)
//! Disabled ─────────────────▶ Running ───────────────────────▶ ControlledStop ──ramp done──▶ Stopped
//!    ▲                          │  cause (emergency)                │ emergency cause            │
//!    │ reset (no cause)         ▼                                   ▼                            │
//!    └──────────────────── EmergencyStop ◀──────────────────────────┴──── emergency cause ───────┘
//!    └──────────────────── Stopped (reset, no cause)
//! ```
//!
//! Restart is only by an operator command edge (reset, then enable; both may come in one
//! datagram) and is refused while any cause is still present. A caller that must prepare the
//! drives first (clear the Estop latched in them) holds the reset edge back and passes it with
//! [`Observations::reset_now`] when they are ready.

use core::fmt;

use drivebus_protocol::odrive::can::AxisState;
use thiserror::Error;

use super::lift_feedback::Mismatch;
use super::reason::{LiftEncoderFault, StopKind, StopReason};
use super::watchdog::{Deadman, HeartbeatWatch, MAX_AXES};
use crate::control::kinematics::BodyVelocity;

/// The safety settings of the machine (from the `[safety]` and `[operator]` config sections).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetySettings {
    /// The axes' heartbeat period, s (docs/odrive.md §4: 100 ms default).
    pub heartbeat_period_s: f64,
    /// A heartbeat older than this many periods stops the machine.
    pub stale_heartbeat_periods: u32,
    /// The operator link deadman timeout, s.
    pub deadman_timeout_s: f64,
    /// The allowed lift sync error magnitude, mm.
    pub sync_error_limit_mm: f64,
    /// Wheel ramp-down deceleration of a controlled stop, m/s^2 (surge and sway).
    pub deceleration_m_s2: f64,
    /// Yaw-rate ramp-down of a controlled stop, rad/s^2.
    pub deceleration_rad_s2: f64,
    /// Whether the amplifiers' EM2 (forced stop) input is wired to an output.
    pub em2_wired: bool,
}

/// Settings refused by [`StopMachine::new`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SafetyError {
    /// More axes than the watch holds.
    #[error("{count} axes configured, the heartbeat watch holds at most {max}")]
    TooManyAxes {
        /// Axes given.
        count: usize,
        /// The capacity, [`MAX_AXES`].
        max: usize,
    },
    /// A setting that must be a positive finite number is not.
    #[error("safety setting {name} = {value} must be a positive finite number")]
    NotPositive {
        /// The setting's name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

/// The machine's safety state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopState {
    /// Not enabled: drives idle, lift servo off; waits for an enable command.
    Disabled,
    /// Normal operation: setpoints follow the operator and the controllers.
    Running,
    /// Wheels ramping to zero at the configured deceleration, lift holding position.
    ControlledStop,
    /// Controlled stop finished and latched: wheels held at zero, lift holding.
    Stopped,
    /// Latched emergency stop: Estop to every axis, amplifier servo off.
    EmergencyStop,
}

impl StopState {
    /// Every state, in the order of the plots' safety panel.
    pub const ALL: [StopState; 5] = [
        StopState::Disabled,
        StopState::Running,
        StopState::ControlledStop,
        StopState::Stopped,
        StopState::EmergencyStop,
    ];

    /// A short name for status lines (`running`, `estop`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            StopState::Disabled => "disabled",
            StopState::Running => "running",
            StopState::ControlledStop => "stopping",
            StopState::Stopped => "stopped",
            StopState::EmergencyStop => "estop",
        }
    }
}

/// What the wheel axes get this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisAction {
    /// No setpoints: the axes stay idle.
    Idle,
    /// Send setpoints for [`SafetyOutputs::body_setpoint`] (zero when stopped).
    Drive,
    /// Send ODrive Estop (cmd 0x02, docs/odrive.md §2) to every axis; no setpoints. Send it on entry
    /// (the cycle with a `Stopped`/`Escalated` emergency event), not every cycle, to keep the bus
    /// free; never while a reset is clearing the Estop latched in the drives.
    Estop,
}

/// What the lift amplifiers get this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LiftAction {
    /// The lift controller's command is applied.
    Follow,
    /// Hold the current position (the lift loop's target frozen where the carriers are).
    HoldPosition,
    /// Servo off (SON low); with `em2` also assert the forced-stop input EM2.
    ServoOff {
        /// Assert EM2 (only when wired).
        em2: bool,
    },
}

/// The operator command flags of the newest valid datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OperatorFlags {
    /// E-stop held.
    pub estop: bool,
    /// Reset requested (acted on at its rising edge).
    pub reset: bool,
    /// Enable requested (acted on at its rising edge).
    pub enable: bool,
}

impl From<crate::operator::Commands> for OperatorFlags {
    fn from(c: crate::operator::Commands) -> Self {
        Self {
            estop: c.estop,
            reset: c.reset,
            enable: c.enable,
        }
    }
}

/// What the cycle observed since the last update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Observations {
    /// An axis with a non-zero error word: `(node, error word)`.
    pub axis_error: Option<(u8, u32)>,
    /// A wheel board's serial link (ODrive ASCII) with new link errors while the machine runs:
    /// `(first node of the board, link errors so far)`. The caller reports it only while the
    /// machine runs; stopped, the errors are only counted.
    pub wheel_link_error: Option<(u8, u64)>,
    /// An amplifier with an alarm: `(station, alarm code)`.
    pub amplifier_alarm: Option<(u8, u16)>,
    /// The lift sync error (carrier 1 - carrier 2), mm.
    pub sync_error_mm: f64,
    /// A lift encoder whose count and its amplifier's feedback pulses moved apart beyond the
    /// allowance. The caller compares them ([`crate::safety::LiftFeedbackWatch`]).
    pub lift_encoder_mismatch: Option<Mismatch>,
    /// A cycle that started later than the overrun limit: `(task index, lateness s, limit s)`.
    pub overrun: Option<(u8, f64, f64)>,
    /// A new valid operator command this cycle: `(sequence number, flags)`.
    pub operator: Option<(u64, OperatorFlags)>,
    /// An axis out of CLOSED_LOOP_CONTROL beyond the arm timeout while running:
    /// `(node, reported state, time out of closed loop s, arm timeout s)`. The caller times it
    /// and reports it only while the machine runs.
    pub axis_disarmed: Option<(u8, AxisState, f64, f64)>,
    /// An axis without a new encoder estimate beyond the wheel feedback limit while its
    /// heartbeats arrive: `(node, estimate age s, heartbeat age s, limit s)`. The caller times
    /// it (torque setpoints only).
    pub wheel_feedback_stale: Option<(u8, f64, f64, f64)>,
    /// A lift encoder failing to read, or frozen while the lift reference moves, beyond the
    /// lift encoder limit: `(carrier, what, for s, limit s)`. The caller times it.
    pub lift_encoder_stale: Option<(u8, LiftEncoderFault, f64, f64)>,
    /// An amplifier whose newest status answer is older than its limit:
    /// `(station, age s, limit s)`. The caller times it.
    pub amplifier_silent: Option<(u8, f64, f64)>,
    /// Act on a reset now, as on an operator reset edge. A caller that prepares the drives
    /// before a reset (clears their latched errors) masks the reset flag in `operator` and passes
    /// the held-back press here once the drives are ready.
    pub reset_now: bool,
}

/// A stop as it happened: what, how and when.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopRecord {
    /// The cause.
    pub reason: StopReason,
    /// Controlled or emergency.
    pub kind: StopKind,
    /// When it was entered, s on the cycle clock.
    pub at_s: f64,
}

impl fmt::Display for StopRecord {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.kind {
            StopKind::Controlled => "controlled stop",
            StopKind::Emergency => "emergency stop",
        };
        write!(f, "{kind} at {:.3} s: {}", self.at_s, self.reason)
    }
}

/// A state change or refusal worth logging.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SafetyEvent {
    /// A stop was entered from running.
    Stopped(StopRecord),
    /// A controlled stop was escalated to an emergency stop.
    Escalated(StopRecord),
    /// The controlled stop's ramp reached zero.
    StopComplete,
    /// A reset was refused: this cause is still present.
    ResetRefused(StopReason),
    /// An enable was refused: this cause is still present.
    EnableRefused(StopReason),
    /// The latch was cleared; the machine is disabled, waiting for enable.
    Reset,
    /// The machine was enabled and runs.
    Enabled,
}

impl fmt::Display for SafetyEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SafetyEvent::Stopped(r) => write!(f, "{r}"),
            SafetyEvent::Escalated(r) => write!(f, "escalated to {r}"),
            SafetyEvent::StopComplete => f.write_str("controlled stop complete, wheels at zero"),
            SafetyEvent::ResetRefused(c) => write!(f, "reset refused, cause still present: {c}"),
            SafetyEvent::EnableRefused(c) => write!(f, "enable refused, cause present: {c}"),
            SafetyEvent::Reset => f.write_str("stop reset, machine disabled"),
            SafetyEvent::Enabled => f.write_str("machine enabled"),
        }
    }
}

/// What the cycle may write this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyOutputs {
    /// The state after this update.
    pub state: StopState,
    /// The body velocity the wheel loop may follow (ramped in a controlled stop, else zero).
    pub body_setpoint: BodyVelocity,
    /// The wheel axes' action.
    pub axes: AxisAction,
    /// The lift amplifiers' action.
    pub lift: LiftAction,
    /// Something to log, if anything happened: one event per update, the oldest first; when
    /// one update raises several (a stop and its completion, a reset and an enable), the later
    /// ones come out in the following updates, in order.
    pub event: Option<SafetyEvent>,
}

/// The stop state machine with its watchdogs.
#[derive(Debug, Clone)]
pub struct StopMachine {
    settings: SafetySettings,
    state: StopState,
    record: Option<StopRecord>,
    heartbeats: HeartbeatWatch,
    deadman: Deadman,
    flags: OperatorFlags,
    last_seq: u64,
    setpoint: BodyVelocity,
    last_s: f64,
    events: events::EventQueue,
}

impl StopMachine {
    /// A disabled machine watching the axis `nodes`, its watchdogs started at `now_s`.
    pub fn new(settings: SafetySettings, nodes: &[u8], now_s: f64) -> Result<Self, SafetyError> {
        for (name, value) in [
            ("heartbeat_period_s", settings.heartbeat_period_s),
            ("deadman_timeout_s", settings.deadman_timeout_s),
            ("sync_error_limit_mm", settings.sync_error_limit_mm),
            ("deceleration_m_s2", settings.deceleration_m_s2),
            ("deceleration_rad_s2", settings.deceleration_rad_s2),
            (
                "stale_heartbeat_periods",
                f64::from(settings.stale_heartbeat_periods),
            ),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SafetyError::NotPositive { name, value });
            }
        }
        let heartbeats = HeartbeatWatch::new(
            nodes,
            settings.heartbeat_period_s,
            settings.stale_heartbeat_periods,
            now_s,
        )
        .ok_or(SafetyError::TooManyAxes {
            count: nodes.len(),
            max: MAX_AXES,
        })?;
        Ok(Self {
            settings,
            state: StopState::Disabled,
            record: None,
            heartbeats,
            deadman: Deadman::new(settings.deadman_timeout_s, now_s),
            flags: OperatorFlags::default(),
            last_seq: 0,
            setpoint: BodyVelocity::default(),
            last_s: now_s,
            events: events::EventQueue::default(),
        })
    }

    /// The current state.
    pub fn state(&self) -> StopState {
        self.state
    }

    /// The latched stop, if the machine is stopping or stopped.
    pub fn record(&self) -> Option<StopRecord> {
        self.record
    }

    /// The heartbeat watch (ages for status lines).
    pub fn heartbeats(&self) -> &HeartbeatWatch {
        &self.heartbeats
    }

    /// The operator deadman (age for status lines).
    pub fn deadman(&self) -> &Deadman {
        &self.deadman
    }

    /// Record a heartbeat of axis `node` at `now_s`; false when the node is not watched.
    pub fn heartbeat(&mut self, node: u8, now_s: f64) -> bool {
        self.heartbeats.heard(node, now_s)
    }

    /// The first cause present now. In this order: the operator's e-stop and the causes the
    /// drives report or the lift's measurements show (axis error, wheel link error, amplifier
    /// alarm, sync error, lift encoder against its amplifier's feedback),
    /// then an overrun, then the causes measured as ages (heartbeat, arming, wheel feedback,
    /// lift encoder, amplifier status), then the operator link's deadman.
    ///
    /// An overrun comes before every age because a stall of the process (all threads stopped,
    /// e.g. for 1.5 s) makes every age in that cycle at least as long as the stall: the record
    /// names the stall with its length, not the first heartbeat it made stale. It is a
    /// controlled stop; an emergency cause still present in the next cycle escalates it.
    pub fn cause(&self, now_s: f64, obs: &Observations) -> Option<StopReason> {
        if self.flags.estop {
            return Some(StopReason::EstopCommand { seq: self.last_seq });
        }
        if let Some((node, error_word)) = obs.axis_error {
            return Some(StopReason::AxisError { node, error_word });
        }
        if let Some((node, errors)) = obs.wheel_link_error {
            return Some(StopReason::WheelLinkError { node, errors });
        }
        if let Some((station, alarm_code)) = obs.amplifier_alarm {
            return Some(StopReason::AmplifierAlarm {
                station,
                alarm_code,
            });
        }
        let limit_mm = self.settings.sync_error_limit_mm;
        // NaN counts as beyond the limit: a sync error that cannot be measured is not safe.
        let within = obs.sync_error_mm.abs() <= limit_mm;
        if !within {
            return Some(StopReason::SyncError {
                error_mm: obs.sync_error_mm.abs(),
                limit_mm,
            });
        }
        if let Some(m) = obs.lift_encoder_mismatch {
            return Some(StopReason::LiftEncoderMismatch {
                carrier: m.carrier,
                encoder_mm: m.encoder_mm,
                amplifier_mm: m.amplifier_mm,
                allowance_mm: m.allowance_mm,
            });
        }
        if let Some((task, late_s, limit_s)) = obs.overrun {
            return Some(StopReason::OverrunFault {
                task,
                late_s,
                limit_s,
            });
        }
        self.age_cause(now_s, obs)
    }

    /// The causes measured as ages, then the deadman (see [`StopMachine::cause`]).
    fn age_cause(&self, now_s: f64, obs: &Observations) -> Option<StopReason> {
        if let Some((node, age_s)) = self.heartbeats.stalest(now_s) {
            return Some(StopReason::HeartbeatStale {
                node,
                age_s,
                limit_s: self.heartbeats.limit_s(),
            });
        }
        if let Some((node, state, for_s, timeout_s)) = obs.axis_disarmed {
            return Some(StopReason::AxisDisarmed {
                node,
                state,
                for_s,
                timeout_s,
            });
        }
        if let Some((node, age_s, heartbeat_age_s, limit_s)) = obs.wheel_feedback_stale {
            return Some(StopReason::WheelFeedbackStale {
                node,
                age_s,
                heartbeat_age_s,
                limit_s,
            });
        }
        if let Some((carrier, fault, for_s, limit_s)) = obs.lift_encoder_stale {
            return Some(StopReason::LiftEncoderStale {
                carrier,
                fault,
                for_s,
                limit_s,
            });
        }
        if let Some((station, age_s, limit_s)) = obs.amplifier_silent {
            return Some(StopReason::AmplifierSilent {
                station,
                age_s,
                limit_s,
            });
        }
        if let Some(age_s) = self.deadman.expired(now_s) {
            return Some(StopReason::OperatorSilent {
                age_s,
                timeout_s: self.deadman.timeout_s(),
            });
        }
        None
    }

    /// One cycle: take the observations and the operator's requested body velocity at `now_s`
    /// and decide the outputs. No allocation, no I/O.
    pub fn update(
        &mut self,
        now_s: f64,
        obs: &Observations,
        requested: BodyVelocity,
    ) -> SafetyOutputs {
        let dt_s = (now_s - self.last_s).max(0.0);
        self.last_s = self.last_s.max(now_s);
        let mut reset_edge = obs.reset_now;
        let mut enable_edge = false;
        if let Some((seq, flags)) = obs.operator {
            self.deadman.feed(now_s);
            reset_edge |= flags.reset && !self.flags.reset;
            enable_edge = flags.enable && !self.flags.enable;
            self.flags = flags;
            self.last_seq = seq;
        }
        let cause = self.cause(now_s, obs);
        let was = self.state;

        // 1. Causes move the machine towards a stop.
        if let Some(reason) = cause {
            let record = StopRecord {
                reason,
                kind: reason.kind(),
                at_s: now_s,
            };
            match (self.state, record.kind) {
                (StopState::Running, StopKind::Controlled) => {
                    self.state = StopState::ControlledStop;
                    self.record = Some(record);
                    self.events.push(SafetyEvent::Stopped(record));
                }
                (StopState::Running, StopKind::Emergency) => {
                    self.state = StopState::EmergencyStop;
                    self.record = Some(record);
                    self.events.push(SafetyEvent::Stopped(record));
                }
                (StopState::ControlledStop | StopState::Stopped, StopKind::Emergency) => {
                    self.state = StopState::EmergencyStop;
                    self.record = Some(record);
                    self.events.push(SafetyEvent::Escalated(record));
                }
                _ => {}
            }
        }

        // 2. The controlled stop's ramp. It starts from the setpoint at the stop: the update
        // that enters the stop does not ramp over the time before it (after a stall of the
        // process that time is the stall, and the wheels would be stopped in one step).
        if self.state == StopState::ControlledStop {
            let ramp_s = if was == StopState::ControlledStop {
                dt_s
            } else {
                0.0
            };
            self.setpoint = ramp_to_zero(self.setpoint, &self.settings, ramp_s);
            if self.setpoint == BodyVelocity::default() {
                self.state = StopState::Stopped;
                self.events.push(SafetyEvent::StopComplete);
            }
        }

        // 3. Operator commands: reset, then enable, each refused while a cause is present.
        if reset_edge && matches!(self.state, StopState::Stopped | StopState::EmergencyStop) {
            match cause {
                Some(c) => self.events.push(SafetyEvent::ResetRefused(c)),
                None => {
                    self.state = StopState::Disabled;
                    self.record = None;
                    self.events.push(SafetyEvent::Reset);
                }
            }
        }
        if enable_edge && self.state == StopState::Disabled {
            match cause {
                Some(c) => self.events.push(SafetyEvent::EnableRefused(c)),
                None => {
                    self.state = StopState::Running;
                    self.events.push(SafetyEvent::Enabled);
                }
            }
        }

        // 4. The outputs of the state.
        let (axes, lift) = match self.state {
            StopState::Disabled => {
                self.setpoint = BodyVelocity::default();
                (AxisAction::Idle, LiftAction::ServoOff { em2: false })
            }
            StopState::Running => {
                self.setpoint = requested;
                (AxisAction::Drive, LiftAction::Follow)
            }
            StopState::ControlledStop => (AxisAction::Drive, LiftAction::HoldPosition),
            StopState::Stopped => {
                self.setpoint = BodyVelocity::default();
                (AxisAction::Drive, LiftAction::HoldPosition)
            }
            StopState::EmergencyStop => {
                self.setpoint = BodyVelocity::default();
                (
                    AxisAction::Estop,
                    LiftAction::ServoOff {
                        em2: self.settings.em2_wired,
                    },
                )
            }
        };
        SafetyOutputs {
            event: self.events.pop(),
            state: self.state,
            body_setpoint: self.setpoint,
            axes,
            lift,
        }
    }

    /// Safety events lost because more were waiting than the queue holds (0 expected).
    pub fn events_dropped(&self) -> u64 {
        self.events.dropped()
    }
}

/// Move each component of `v` towards zero by the deceleration times `dt_s`, never past zero.
fn ramp_to_zero(v: BodyVelocity, s: &SafetySettings, dt_s: f64) -> BodyVelocity {
    fn step(x: f64, by: f64) -> f64 {
        if !x.is_finite() || x.abs() <= by {
            0.0
        } else {
            x - by.copysign(x)
        }
    }
    BodyVelocity {
        vx_m_s: step(v.vx_m_s, s.deceleration_m_s2 * dt_s),
        vy_m_s: step(v.vy_m_s, s.deceleration_m_s2 * dt_s),
        yaw_rate_rad_s: step(v.yaw_rate_rad_s, s.deceleration_rad_s2 * dt_s),
    }
}

mod events;

#[cfg(test)]
mod tests;
