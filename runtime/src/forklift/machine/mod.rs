//! One control cycle of the whole machine (docs/architecture.md "Where a cycle starts and ends"),
//! one method per step, each in its file: [`Machine::cycle`] is the sequence.
//!
//! - Step 1, drain the inputs without blocking (`inputs.rs`): CAN frames into the axis mirrors,
//!   the lift encoders, the newest operator command. The restart logic (`rearm.rs`) then
//!   decides what a reset or enable press means this cycle.
//! - Step 2, safety first (`safety_check.rs`): the [`StopMachine`] decides what the outputs may
//!   be.
//! - Steps 3 and 4, the controllers and their outputs, per actuator: the wheel controller and
//!   its CAN setpoints or Estop (`wheels.rs`, a [`WheelCommand`] in its unit); the lift servo,
//!   controller and command volts (`lift.rs`).
//! - Step 5, the account (`account.rs`): [`MachineCounts`] and the [`CycleSnapshot`].
//!
//! [`Machine::cycle`] allocates nothing, takes no lock of its own and never logs; it is meant
//! to be the body of a [`crate::schedule::Schedule`] task at [`MachineParams::cycle_hz`], the
//! faster of the wheel and lift loop rates ([`rates`]). Inputs and safety run every cycle; the
//! wheel loop and its CAN setpoints every [`MachineParams::wheel_every`]-th cycle, the lift loop
//! and its command volts every [`MachineParams::lift_every`]-th, each designed (Tustin) at its
//! own rate.
//!
//! A cycle that starts late (the schedule's account through [`Machine::note_lateness`], or a
//! gap since the previous cycle longer than one period) by more than
//! [`MachineParams::overrun_fault_s`] is an overrun fault, named with its length before any
//! age it made stale ([`StopMachine::cause`]).
//!
//! Restart after a stop: one operator reset press in Stopped or EmergencyStop sends Clear_Errors
//! to every axis (the Estop latched ESTOP_REQUESTED in them) and asks the amplifiers for an alarm
//! reset; the reset reaches the [`StopMachine`] once every axis has sent a clean heartbeat after
//! the clear and no amplifier alarm is reported, or after [`MachineParams::reset_wait_s`], when
//! the stop machine refuses it naming the cause still there. On enable every axis not in
//! CLOSED_LOOP_CONTROL gets Set_Axis_State(CLOSED_LOOP_CONTROL); until all are in closed loop
//! the setpoints are zero and the wheel controller holds. An axis out of closed loop for longer
//! than [`MachineParams::arm_timeout_s`] while running is an emergency stop
//! ([`StopReason::AxisDisarmed`](crate::safety::StopReason::AxisDisarmed)).
//!
//! A machine is built only from what bring-up returns ([`BroughtUp`]: armed axes, amplifiers
//! served by the slow side, read encoders). The lift amplifiers' servo goes through the slow
//! side's [`LiftServo`]: servo on while the lift follows or holds, off (EM2 per the setting) in
//! an emergency stop; until both amplifiers report ready the lift loop holds at the measured
//! positions with 0 V out. Their alarms come through its [`AmplifierAlarms`], stamped with
//! when each was read: a station with no fresh answer for
//! [`MachineParams::amplifier_status_limit_s`] is an emergency stop
//! ([`StopReason::AmplifierSilent`](crate::safety::StopReason::AmplifierSilent)), since its
//! last reported alarm state can no longer be trusted.

use std::sync::Arc;

use drivebus_drivers::can::CanBus;
use drivebus_drivers::mrj4::io::{AnalogOut, EncoderIn};
use drivebus_drivers::odrive::OdriveBus;
use drivebus_drivers::odrive::ascii_link::AsciiLinkHealth;
use drivebus_protocol::odrive::can::{AxisState, NodeId};
use thiserror::Error;

use super::bringup::BroughtUp;
use super::slow_side::{AmplifierAlarms, LiftServo};
use crate::control::error::ControlError;
use crate::control::kinematics::{BodyVelocity, GeometryError, MecanumKinematics};
use crate::control::lift_pair::LiftPair;
use crate::control::wheel_loop::WheelController;
use crate::operator::Mailbox;
use crate::safety::{
    LiftEncoderWatch, LiftFeedbackWatch, OperatorFlags, SafetyError, StopMachine, StopState,
    WheelFeedbackWatch,
};

mod account;
pub mod ident;
mod inputs;
mod lift;
pub mod lift_ramp;
mod params;
pub mod rates;
mod rearm;
mod safety_check;
mod wheels;

pub use account::{CycleSnapshot, MachineCounts};
pub use ident::{AbortReason, IdentAbort, IdentEnd, IdentReceiver, IdentSession, IdentStartError};
pub use lift_ramp::LiftRamp;
pub use params::{LIFT_FEEDBACK_TOLERANCE_FRACTION, LIFT_STALE_SPEED_FRACTION, MachineParams};
pub use rates::{CycleDivision, cycle_division};
pub use wheels::WheelCommand;

/// Wheels of the mecanum chassis (FL, FR, RL, RR).
pub const WHEELS: usize = 4;

/// Why a machine could not be built.
#[derive(Debug, Error)]
pub enum MachineError {
    /// The config's bus does not have one node per wheel.
    #[error("CAN bus {bus}: the machine needs exactly one node for each of FL, FR, RL, RR")]
    Wheels {
        /// The bus index.
        bus: usize,
    },
    /// A node id is not a CAN Simple node id.
    #[error("node id {0} is not a CAN Simple node id")]
    NodeId(u8),
    /// Geometry refused.
    #[error("geometry: {0}")]
    Geometry(#[from] GeometryError),
    /// Gains refused.
    #[error("controller: {0}")]
    Control(#[from] ControlError),
    /// Safety settings refused.
    #[error("safety: {0}")]
    Safety(#[from] SafetyError),
    /// The two loop rates do not divide (the cycle runs at the faster, the slower every k-th).
    #[error(
        "rates.wheel_loop_hz = {wheel_loop_hz} and rates.lift_loop_hz = {lift_loop_hz}: the faster must be a whole multiple of the slower"
    )]
    Rates {
        /// The wheel loop rate, Hz.
        wheel_loop_hz: f64,
        /// The lift loop rate, Hz.
        lift_loop_hz: f64,
    },
    /// A machine parameter that must be positive (and finite) is not.
    #[error("machine parameter {name} = {value} must be a positive finite number")]
    NotPositive {
        /// The parameter's name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

/// Which loops run in one cycle, and the stop state before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Tick {
    /// This cycle runs the wheel loop and sends its setpoints.
    wheel: bool,
    /// This cycle runs the lift loop and writes its command volts.
    lift: bool,
    /// The stop state before this cycle.
    before: StopState,
}

/// The whole machine's data path over its drivers.
#[derive(Debug)]
pub struct Machine<B: CanBus, A: AnalogOut, E: EncoderIn> {
    od: OdriveBus<B>,
    nodes: [NodeId; WHEELS],
    outputs: [A; 2],
    encoders: [E; 2],
    mailbox: Arc<Mailbox>,
    alarms: Option<Arc<AmplifierAlarms>>,
    servo: Option<Arc<LiftServo>>,
    safety: StopMachine,
    wheels: WheelController,
    wheels_at_rest: WheelController,
    lift: LiftPair,
    params: MachineParams,
    hb_seq: [u64; WHEELS],
    op_seq: u64,
    requested: BodyVelocity,
    lift_target_mm: f64,
    lift_ref: LiftRamp,
    hold_mm: Option<f64>,
    lift_mm: [f64; 2],
    lift_rad: [f64; 2],
    estop_sent: bool,
    last_lift_s: f64,
    lift_written_v: [f64; 2],
    wheel_command: WheelCommand,
    flags: OperatorFlags,
    enable_deferred: bool,
    pending_reset: Option<rearm::PendingReset>,
    arming: [rearm::ArmSlot; WHEELS],
    counts: MachineCounts,
    last: CycleSnapshot,
    overrun: Option<(u8, f64, f64)>,
    overrun_task: u8,
    prev_cycle_s: Option<f64>,
    feedback: Option<WheelFeedbackWatch>,
    lift_watch: LiftEncoderWatch,
    lift_feedback: LiftFeedbackWatch,
    started_s: f64,
    ident: Option<ident::IdentSession>,
    wheel_link: Option<Arc<AsciiLinkHealth>>,
    wheel_link_seen: [u64; WHEELS],
}

impl<B: CanBus, A: AnalogOut, E: EncoderIn> Machine<B, A, E> {
    /// The machine over what bring-up returned ([`super::bringup::bring_up`]), starting at
    /// the time bring-up ended; the lift holds where bring-up found the carriers until the
    /// operator sends a target. Its amplifiers' servo and alarms go through the slow side's
    /// hand-overs in `up`; the operator's commands come through `mailbox`.
    pub fn new(
        params: MachineParams,
        up: BroughtUp<B, A, E>,
        mailbox: Arc<Mailbox>,
    ) -> Result<Self, MachineError> {
        let parts = up.into_parts();
        let (od, outputs, encoders) = (parts.odrive, parts.lift_out, parts.lift_in);
        let (lift_start_rad, now_s) = (parts.lift_start_rad, parts.at_s);
        let mut nodes = [NodeId::BROADCAST; WHEELS];
        for (dst, &id) in nodes.iter_mut().zip(&params.wheel_nodes) {
            *dst = NodeId::new(id).map_err(|_| MachineError::NodeId(id))?;
        }
        params.check()?;
        let safety = StopMachine::new(params.safety, &params.wheel_nodes, now_s)?;
        let kin = MecanumKinematics::new(params.wheel_radius_m, params.half_sum_m)?;
        let wheels = WheelController::new(kin, &params.wheel)?;
        let mut lift = LiftPair::new(&params.lift, params.strategy)?;
        lift.settle_at(lift_start_rad);
        let scaling = *encoders[0].scaling();
        let lift_feedback =
            params.lift_feedback_watch([encoders[0].scaling(), encoders[1].scaling()]);
        let lift_mm = lift_start_rad.map(|r| scaling.carrier_mm_for_motor_rad(r));
        let start_mm = 0.5 * (lift_mm[0] + lift_mm[1]);
        Ok(Self {
            od,
            nodes,
            outputs,
            encoders,
            mailbox,
            alarms: Some(parts.alarms),
            servo: Some(parts.servo),
            safety,
            wheels,
            wheels_at_rest: wheels,
            lift,
            hb_seq: [0; WHEELS],
            op_seq: 0,
            requested: BodyVelocity::default(),
            lift_target_mm: start_mm,
            lift_ref: LiftRamp::at(start_mm),
            hold_mm: None,
            lift_mm,
            lift_rad: lift_start_rad,
            estop_sent: false,
            last_lift_s: now_s,
            lift_written_v: [0.0; 2],
            wheel_command: WheelCommand::zero(params.setpoint),
            flags: OperatorFlags::default(),
            enable_deferred: false,
            pending_reset: None,
            arming: [rearm::ArmSlot::default(); WHEELS],
            counts: MachineCounts::default(),
            last: CycleSnapshot::default(),
            overrun: None,
            overrun_task: 0,
            prev_cycle_s: None,
            feedback: params.wheel_feedback_watch(now_s),
            lift_watch: params.lift_encoder_watch(now_s),
            lift_feedback,
            started_s: now_s,
            ident: None,
            wheel_link: None,
            wheel_link_seen: [0; WHEELS],
            params,
        })
    }

    /// Watch the wheels' ODrive ASCII link counters (wheels over `[ascii]`): a new link error
    /// while the machine runs is an emergency stop
    /// ([`StopReason::WheelLinkError`](crate::safety::StopReason::WheelLinkError)); the errors
    /// counted before this call are not.
    pub fn watch_wheel_link(&mut self, health: Arc<AsciiLinkHealth>) {
        for (seen, (_, board)) in self.wheel_link_seen.iter_mut().zip(health.boards()) {
            *seen = board.errors();
        }
        self.wheel_link = Some(health);
    }

    /// The wheels' ODrive ASCII link counters, when the wheels run over ASCII.
    pub fn wheel_link(&self) -> Option<&Arc<AsciiLinkHealth>> {
        self.wheel_link.as_ref()
    }

    /// The servo hand-over with the slow side.
    pub fn lift_servo(&self) -> Option<&Arc<LiftServo>> {
        self.servo.as_ref()
    }

    /// The amplifiers' status hand-over with the slow side (their alarms and read times).
    pub fn amplifier_alarms(&self) -> Option<&Arc<AmplifierAlarms>> {
        self.alarms.as_ref()
    }

    /// Whether a reset press is waiting for the drives to come back clean.
    pub fn reset_pending(&self) -> bool {
        self.pending_reset.is_some()
    }

    /// Per wheel (FL, FR, RL, RR): whether its axis' last heartbeat said CLOSED_LOOP_CONTROL.
    pub fn axes_armed(&self) -> [bool; WHEELS] {
        self.nodes
            .map(|n| self.axis_state(n) == Some(AxisState::ClosedLoopControl))
    }

    fn axis_state(&self, node: NodeId) -> Option<AxisState> {
        self.od.mirror(node).axis_state()
    }

    /// The ODrive driver (mirrors, counters, events for the slow side).
    pub fn odrive(&self) -> &OdriveBus<B> {
        &self.od
    }

    /// The ODrive driver, mutable (take events from the slow side).
    pub fn odrive_mut(&mut self) -> &mut OdriveBus<B> {
        &mut self.od
    }

    /// The stop state machine.
    pub fn safety(&self) -> &StopMachine {
        &self.safety
    }

    /// The counters.
    pub fn counts(&self) -> MachineCounts {
        self.counts
    }

    /// The last cycle's snapshot.
    pub fn last(&self) -> &CycleSnapshot {
        &self.last
    }

    /// The machine's parameters.
    pub fn params(&self) -> &MachineParams {
        &self.params
    }

    /// The lift encoder inputs (master, slave), e.g. for their scaling.
    pub fn lift_encoders(&self) -> &[E; 2] {
        &self.encoders
    }

    /// The schedule's account of the coming cycle: task `task` started `late_s` past its
    /// deadline. Beyond [`MachineParams::overrun_fault_s`] the next cycle sees an overrun fault
    /// (a controlled stop, issue 7 §2); the worst one is kept until then.
    pub fn note_lateness(&mut self, task: u8, late_s: f64) {
        self.overrun_task = task;
        let Some(limit_s) = self.params.overrun_fault_s else {
            return;
        };
        if late_s > limit_s && self.overrun.is_none_or(|(_, worst, _)| late_s > worst) {
            self.overrun = Some((task, late_s, limit_s));
        }
    }

    /// One control cycle at `now_s` (seconds on the drivers' clock): the data path of
    /// docs/architecture.md, one step per call.
    pub fn cycle(&mut self, now_s: f64) -> CycleSnapshot {
        let tick = self.begin(now_s);
        // 1. Drain the inputs; what a reset or enable press means now.
        let inputs = self.drain_inputs(now_s);
        let restart = self.restart(now_s, tick.before, &inputs);
        // 2. Safety first.
        let out = self.check_safety(now_s, tick, &inputs, restart);
        self.ident_after_safety(now_s, &out);
        // 3 + 4. The wheel controller and its setpoints; the lift servo, controller and volts.
        self.drive_wheels(now_s, tick, &out, &inputs);
        let lift = self.drive_lift(now_s, tick, &out);
        // 5. Account.
        self.account(now_s, tick, &out, &inputs, lift)
    }

    /// Which loops this cycle runs; a start later than one period after the previous cycle's
    /// counts as lateness ([`Machine::note_lateness`]), so a stall anywhere (in the cycle, in
    /// the sleep, the whole process stopped) is seen even when the schedule has skipped past it.
    fn begin(&mut self, now_s: f64) -> Tick {
        let n = self.counts.cycles;
        if let Some(prev_s) = self.prev_cycle_s.replace(now_s) {
            let late_s = now_s - prev_s - 1.0 / self.params.cycle_hz;
            self.note_lateness(self.overrun_task, late_s);
        }
        Tick {
            wheel: n.is_multiple_of(u64::from(self.params.wheel_every.max(1))),
            lift: n.is_multiple_of(u64::from(self.params.lift_every.max(1))),
            before: self.safety.state(),
        }
    }
}

#[cfg(test)]
mod tests;
