//! Everything the cycle needs from the config, in the cycle's units (seconds, mm, Hz).

use super::rates::cycle_division;
use super::{MachineError, WHEELS};
use crate::control::lift_loop::LiftLoopParams;
use crate::control::sync::{CouplingGains, SyncStrategy};
use crate::control::wheel_loop::WheelLoopParams;
use crate::forklift::config::{ForkliftConfig, Limits, SetpointKind};
use drivebus_drivers::mrj4::io::EncoderScaling;

use crate::safety::{LiftEncoderWatch, LiftFeedbackWatch, SafetySettings, WheelFeedbackWatch};

/// The share of `safety.sync_error_limit_mm` a lift encoder and its amplifier's feedback may
/// disagree by (see [`crate::safety::lift_feedback`]): a carrier whose encoder froze is
/// stopped before it can have drifted by the carriers' whole sync budget.
pub const LIFT_FEEDBACK_TOLERANCE_FRACTION: f64 = 0.5;

/// The lift reference speed, as a fraction of `limits.lift_speed_mm_s`, from which a lift
/// encoder whose count does not change is stale (see [`crate::safety::lift_encoder`]).
pub const LIFT_STALE_SPEED_FRACTION: f64 = 0.1;

/// Everything the cycle needs from the config.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineParams {
    /// Node ids by wheel (FL, FR, RL, RR).
    pub wheel_nodes: [u8; WHEELS],
    /// Which wheel command the machine produces: torque (N m, the machine closes the wheel
    /// velocity loops) or velocity (rad/s, the ODrives close them).
    pub setpoint: SetpointKind,
    /// Motion limits.
    pub limits: Limits,
    /// The stop state machine's settings.
    pub safety: SafetySettings,
    /// Wheel loop parameters (designed at the wheel loop rate).
    pub wheel: WheelLoopParams,
    /// Lift loop parameters (designed at the lift loop rate).
    pub lift: LiftLoopParams,
    /// The lift synchronisation strategy.
    pub strategy: SyncStrategy,
    /// Chassis wheel radius, m.
    pub wheel_radius_m: f64,
    /// Half wheelbase plus half track, m.
    pub half_sum_m: f64,
    /// The cycle rate, Hz: the faster of the wheel and lift loop rates. Inputs and safety run
    /// every cycle.
    pub cycle_hz: f64,
    /// The wheel loop and its CAN setpoints run every `wheel_every`-th cycle (the bus budget
    /// counts setpoints at the wheel loop rate).
    pub wheel_every: u32,
    /// The lift loop and its command outputs run every `lift_every`-th cycle.
    pub lift_every: u32,
    /// How long an axis may be out of CLOSED_LOOP_CONTROL while running (arming after enable
    /// included) before it is an emergency stop, s.
    pub arm_timeout_s: f64,
    /// The lift reference's acceleration limit, mm/s^2 (its speed limit is
    /// `limits.lift_speed_mm_s`).
    pub lift_accel_mm_s2: f64,
    /// The longest wait after a reset press for every axis to send a clean heartbeat (and the
    /// amplifiers to report no alarm) before the reset goes to the stop machine anyway, s.
    pub reset_wait_s: f64,
    /// A cycle that starts later than this past its deadline is an overrun fault (a controlled
    /// stop), s; `None` counts lateness only (config `safety.overrun_fault_ms`, 0 = off).
    pub overrun_fault_s: Option<f64>,
    /// An axis without a new encoder estimate for longer than this while its heartbeats
    /// arrive is an emergency stop, s; `None` with velocity setpoints (the ODrive closes its
    /// velocity loop on its own encoder and reports that encoder's faults in its heartbeat; the
    /// estimates only feed odometry and telemetry there). At least 1.5 heartbeat periods
    /// ([`crate::safety::wheel_feedback`]).
    pub wheel_feedback_stale_s: Option<f64>,
    /// A lift encoder failing to read, or with a still count while the lift reference moves at
    /// [`MachineParams::lift_stale_speed_mm_s`] or faster, for longer than this is an emergency
    /// stop, s.
    pub lift_encoder_stale_s: f64,
    /// The lift reference speed from which a still lift encoder count is stale, mm/s.
    pub lift_stale_speed_mm_s: f64,
    /// An amplifier whose newest status answer is older than this is an emergency stop, s:
    /// `safety.amplifier_alarm_bound_ms` less one cycle, so that a line that falls silent
    /// right after an answer stops the machine within the bound (the config check keeps the
    /// status poll period, a poll round and the worker's tick within it on a healthy line).
    pub amplifier_status_limit_s: f64,
}

impl MachineParams {
    /// The parameters for CAN bus `bus` of `config`: the cycle at the faster loop rate, the wheel
    /// loop designed at `rates.wheel_loop_hz`, the lift loop at `rates.lift_loop_hz`. The arm
    /// timeout is the stale-heartbeat limit (N heartbeat periods: a state not confirmed for as
    /// long as a heartbeat may be missing); the reset wait is that or three status polls,
    /// whichever is longer (the amplifiers' alarm reset is seen at the poll rate).
    pub fn from_config(config: &ForkliftConfig, bus: usize) -> Result<Self, MachineError> {
        let b = config.can.get(bus).ok_or(MachineError::Wheels { bus })?;
        let mut wheel_nodes = [None; WHEELS];
        for n in &b.nodes {
            let slot = &mut wheel_nodes[n.wheel.index()];
            if slot.replace(n.id).is_some() {
                return Err(MachineError::Wheels { bus });
            }
        }
        let mut nodes = [0u8; WHEELS];
        for (dst, src) in nodes.iter_mut().zip(wheel_nodes) {
            *dst = src.ok_or(MachineError::Wheels { bus })?;
        }
        let r = &config.rates;
        let division =
            cycle_division(r.wheel_loop_hz, r.lift_loop_hz).ok_or(MachineError::Rates {
                wheel_loop_hz: r.wheel_loop_hz,
                lift_loop_hz: r.lift_loop_hz,
            })?;
        let safety = config.safety_settings();
        let stale_limit_s = safety.heartbeat_period_s * f64::from(safety.stale_heartbeat_periods);
        let g = &config.gains.lift;
        let bounds = config.detection_bounds();
        let wheel_feedback_stale_s = bounds.wheel_feedback_stale_s;
        let lift_encoder_stale_s = bounds.lift_encoder_stale_s;
        Ok(Self {
            wheel_nodes: nodes,
            setpoint: b.setpoint,
            limits: config.limits,
            safety,
            wheel: config.wheel_loop_params(),
            lift: config.lift_loop_params(),
            strategy: SyncStrategy::CrossCoupled(CouplingGains::new(g.k1, g.k2)?),
            wheel_radius_m: config.geometry.wheel_radius_m,
            half_sum_m: config.geometry.half_sum_m(),
            cycle_hz: division.cycle_hz,
            wheel_every: division.wheel_every,
            lift_every: division.lift_every,
            arm_timeout_s: f64::from(config.safety.arm_timeout_ms) / 1e3,
            lift_accel_mm_s2: config.limits.lift_accel_mm_s2,
            reset_wait_s: stale_limit_s.max(3.0 / r.status_poll_hz),
            overrun_fault_s: (config.safety.overrun_fault_ms > 0)
                .then(|| f64::from(config.safety.overrun_fault_ms) / 1e3),
            wheel_feedback_stale_s: (b.setpoint == SetpointKind::Torque)
                .then_some(wheel_feedback_stale_s),
            lift_encoder_stale_s,
            lift_stale_speed_mm_s: LIFT_STALE_SPEED_FRACTION * config.limits.lift_speed_mm_s,
            amplifier_status_limit_s: bounds.amplifier_alarm_s - bounds.cycle_s,
        })
    }
}

impl MachineParams {
    /// Refuse parameters the cycle cannot run with: rates, dividers, timeouts and limits that
    /// are not positive finite numbers.
    pub fn check(&self) -> Result<(), MachineError> {
        let feedback_s = self.wheel_feedback_stale_s.unwrap_or(1.0);
        for (name, value) in [
            ("cycle_hz", self.cycle_hz),
            ("wheel_every", f64::from(self.wheel_every)),
            ("lift_every", f64::from(self.lift_every)),
            ("arm_timeout_s", self.arm_timeout_s),
            ("reset_wait_s", self.reset_wait_s),
            ("lift_accel_mm_s2", self.lift_accel_mm_s2),
            ("wheel_feedback_stale_s", feedback_s),
            ("lift_encoder_stale_s", self.lift_encoder_stale_s),
            ("lift_stale_speed_mm_s", self.lift_stale_speed_mm_s),
            ("amplifier_status_limit_s", self.amplifier_status_limit_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(MachineError::NotPositive { name, value });
            }
        }
        Ok(())
    }

    /// The wheel feedback watch these parameters ask for, started at `now_s`.
    pub fn wheel_feedback_watch(&self, now_s: f64) -> Option<WheelFeedbackWatch> {
        self.wheel_feedback_stale_s
            .map(|limit_s| WheelFeedbackWatch::new(limit_s, self.safety.heartbeat_period_s, now_s))
    }

    /// The lift encoder watch these parameters ask for, started at `now_s`.
    pub fn lift_encoder_watch(&self, now_s: f64) -> LiftEncoderWatch {
        LiftEncoderWatch::new(self.lift_encoder_stale_s, self.lift_stale_speed_mm_s, now_s)
    }

    /// The comparison of the lift encoders (with `scalings`, master then slave) with their
    /// amplifiers' feedback pulses: [`LIFT_FEEDBACK_TOLERANCE_FRACTION`] of the sync error
    /// limit, plus the lift speed limit times a sample's age.
    pub fn lift_feedback_watch(&self, scalings: [&EncoderScaling; 2]) -> LiftFeedbackWatch {
        let mm_per_pulse = scalings.map(|s| {
            let rad_per_pulse =
                std::f64::consts::TAU / f64::from(s.encoder_pulses_per_rev().max(1));
            s.carrier_mm_for_motor_rad(rad_per_pulse)
        });
        LiftFeedbackWatch::new(
            LIFT_FEEDBACK_TOLERANCE_FRACTION * self.safety.sync_error_limit_mm,
            self.limits.lift_speed_mm_s,
            mm_per_pulse,
        )
    }
}
