//! Step 1 of the cycle: drain the inputs without blocking. Every CAN frame that arrived
//! updates the axis mirrors (and the heartbeat watch); the lift encoders are read (and their
//! watch fed); the newest operator command is taken from the mailbox, clamped to the limits.

use std::f64::consts::TAU;

use drivebus_drivers::can::CanBus;
use drivebus_drivers::mrj4::io::{AnalogOut, EncoderIn};
use drivebus_protocol::odrive::can::AxisState;

use super::{Machine, WHEELS};
use crate::control::kinematics::BodyVelocity;
use crate::forklift::config::Limits;
use crate::operator::OperatorIntent;
use crate::safety::OperatorFlags;

/// What the cycle drained from its inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Inputs {
    /// Measured wheel speeds, rad/s (FL, FR, RL, RR); 0 until an estimate came.
    pub(super) speeds_rad_s: [f64; WHEELS],
    /// Per wheel: whether its axis' last heartbeat said CLOSED_LOOP_CONTROL.
    pub(super) armed: [bool; WHEELS],
    /// The first axis whose last heartbeat carries an error: `(node, error word)`.
    pub(super) axis_error: Option<(u8, u32)>,
    /// A new operator command this cycle.
    pub(super) command: Option<NewCommand>,
}

impl Inputs {
    /// Whether every axis is in closed loop.
    pub(super) fn all_armed(&self) -> bool {
        self.armed.iter().all(|a| *a)
    }
}

/// A new operator command: its sequence number and the edges of its reset and enable keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct NewCommand {
    /// The datagram's sequence number.
    pub(super) seq: u64,
    /// The reset key went down with it.
    pub(super) reset_edge: bool,
    /// The enable key went down with it.
    pub(super) enable_edge: bool,
}

/// `x`, or 0 when it is not finite.
pub(super) fn finite_or_zero(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

/// The operator's body velocity and lift target within the limits (`None`: no usable lift
/// target); non-finite values become 0.
fn sanitize(intent: &OperatorIntent, limits: &Limits) -> (BodyVelocity, Option<f64>) {
    let body = limits.clamp_body(intent);
    let body = BodyVelocity {
        vx_m_s: finite_or_zero(body.vx_m_s),
        vy_m_s: finite_or_zero(body.vy_m_s),
        yaw_rate_rad_s: finite_or_zero(body.yaw_rate_rad_s),
    };
    let lift = intent
        .lift_target_mm
        .is_finite()
        .then(|| limits.clamp_lift_mm(intent.lift_target_mm));
    (body, lift)
}

impl<B: CanBus, A: AnalogOut, E: EncoderIn> Machine<B, A, E> {
    /// Drain the bus, read the lift encoders and take the newest operator command.
    pub(super) fn drain_inputs(&mut self, now_s: f64) -> Inputs {
        if self.od.poll().is_err() {
            self.counts.rx_errors += 1;
        }
        let (speeds_rad_s, armed, axis_error) = self.read_axes();
        self.read_lift(now_s);
        Inputs {
            speeds_rad_s,
            armed,
            axis_error,
            command: self.take_command(),
        }
    }

    /// The axis mirrors: new heartbeats to the stop machine's watch, speeds, arming, errors.
    fn read_axes(&mut self) -> ([f64; WHEELS], [bool; WHEELS], Option<(u8, u32)>) {
        let mut speeds = [0.0; WHEELS];
        let mut armed = [false; WHEELS];
        let mut axis_error = None;
        for (((node, seen), speed), armed) in self
            .nodes
            .iter()
            .zip(self.hb_seq.iter_mut())
            .zip(speeds.iter_mut())
            .zip(armed.iter_mut())
        {
            let mirror = self.od.mirror(*node);
            if let Some(hb) = mirror.heartbeat {
                if hb.seq > *seen {
                    *seen = hb.seq;
                    self.safety.heartbeat(node.get(), hb.at.as_secs_f64());
                }
                if hb.value.has_error() && axis_error.is_none() {
                    axis_error = Some((node.get(), hb.value.axis_error.bits()));
                }
                *armed = hb.value.axis_state == AxisState::ClosedLoopControl;
            }
            if let Some(est) = mirror.encoder_estimates {
                *speed = finite_or_zero(f64::from(est.value.vel_estimate_turns_s) * TAU);
            }
        }
        (speeds, armed, axis_error)
    }

    /// Both lift encoders: positions (the last good one kept on a failed read) and their
    /// watches, against the lift reference's speed of the last lift cycle and against the
    /// amplifiers' newest feedback pulses.
    fn read_lift(&mut self, now_s: f64) {
        let reference_mm_s = self.lift_ref.speed_mm_s();
        for (i, ((enc, mm), rad)) in self
            .encoders
            .iter_mut()
            .zip(self.lift_mm.iter_mut())
            .zip(self.lift_rad.iter_mut())
            .enumerate()
        {
            let counts = match enc.read_position() {
                Ok(p) => {
                    *mm = p.carrier_mm;
                    *rad = p.motor_rad;
                    Some(p.counts)
                }
                Err(_) => {
                    self.counts.lift_io_errors += 1;
                    None
                }
            };
            self.lift_watch.observe(i, now_s, counts, reference_mm_s);
            let sample = self.alarms.as_ref().and_then(|a| a.feedback(i, now_s));
            self.lift_feedback.observe(i, now_s, *mm, sample);
        }
    }

    /// The newest operator command, if one came since the last cycle: flags, edges, the body
    /// velocity request and the lift target.
    fn take_command(&mut self) -> Option<NewCommand> {
        let cmd = self.mailbox.newer_than(self.op_seq)?;
        self.op_seq = cmd.seq;
        self.counts.operator_commands += 1;
        let flags: OperatorFlags = cmd.intent.commands.into();
        let edges = NewCommand {
            seq: cmd.seq,
            reset_edge: flags.reset && !self.flags.reset,
            enable_edge: flags.enable && !self.flags.enable,
        };
        self.flags = flags;
        let (body, lift) = sanitize(&cmd.intent, &self.params.limits);
        self.requested = body;
        if let Some(mm) = lift {
            self.lift_target_mm = mm;
        }
        Some(edges)
    }
}
