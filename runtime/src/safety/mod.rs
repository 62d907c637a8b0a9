//! Safety: heartbeat and operator watchdogs and the stop state machine (issue 7 §2).
//!
//! Everything here is pure logic over times in seconds (the cycle's monotonic clock) and observed
//! values: no I/O and no allocation in [`StopMachine::update`]. The machine's [`SafetyOutputs`]
//! say what the cycle may write: setpoints, hold, ODrive Estop to every axis, amplifier servo off.
//!
//! # Stop reasons
//!
//! In the order [`StopMachine::cause`] checks them; the record reads
//! `<controlled|emergency> stop at <t> s: <reason>`.
//!
//! | [`StopReason`] | kind | detected | reason text |
//! |---|---|---|---|
//! | `EstopCommand` | emergency | the datagram's cycle | `e-stop pressed by the operator (datagram seq 42)` |
//! | `AxisError` | emergency | the heartbeat's cycle | `axis node 1: error word 0x00000100` |
//! | `WheelLinkError` | emergency | the cycle after the link thread counted it (ASCII wheels, while running) | `axis node 2: ODrive ASCII link error (a garbled, dropped or unanswered line; 1 on its board so far)` |
//! | `AmplifierAlarm` | emergency | one status poll + one cycle | `amplifier station 1: alarm AL.16` |
//! | `SyncError` | emergency | the cycle the carriers part | `lift sync error 2.31 mm beyond the limit 2.00 mm` |
//! | `LiftEncoderMismatch` | emergency | the cycle that sees the amplifier's feedback sample | `lift carrier 2: encoder moved 0.000 mm while its amplifier's feedback moved -1.100 mm (allowance 1.000 mm)` |
//! | `OverrunFault` | controlled | the late cycle | `cycle overrun: started 1.503 s late (task 0, limit 50.0 ms)` |
//! | `HeartbeatStale` | emergency | N heartbeat periods | `axis node 3: heartbeat stale for 0.301 s (limit 0.300 s)` |
//! | `AxisDisarmed` | emergency | the arm timeout | `axis node 2: in IDLE, not CLOSED_LOOP_CONTROL for 0.301 s while running (arm timeout 0.300 s)` |
//! | `WheelFeedbackStale` | emergency | the wheel feedback limit (torque setpoints) | `axis node 2: no encoder estimate for 0.201 s while its heartbeat arrives (last 0.041 s ago; limit 0.200 s)` |
//! | `LiftEncoderStale` | emergency | the lift encoder limit | `lift carrier 1: encoder input failing to read for 0.101 s (limit 0.100 s)`, `lift carrier 2: encoder count unchanged for 0.101 s while the lift reference moves at 5.00 mm/s or more (limit 0.100 s)` |
//! | `AmplifierSilent` | emergency | the amplifier alarm bound less one cycle | `amplifier station 1: no status answer for 0.150 s, its alarm state is unknown (limit 0.149 s)` |
//! | `OperatorSilent` | controlled | the deadman timeout | `operator link silent for 0.251 s (deadman timeout 0.250 s)` |
//!
//! An overrun comes before the causes measured as ages because a stall of the process makes
//! them all stale at once: a 1.5 s freeze is named as the overrun it was, then escalated to an
//! emergency stop only if an age is still beyond its limit in the next cycle. The watches the
//! cycle times for the stop machine are [`WheelFeedbackWatch`] and [`LiftEncoderWatch`]; it
//! compares the lift encoders with the amplifiers' feedback in [`LiftFeedbackWatch`].

pub mod lift_encoder;
pub mod lift_feedback;
pub mod reason;
pub mod stop;
pub mod watchdog;
pub mod wheel_feedback;

pub use lift_encoder::LiftEncoderWatch;
pub use lift_feedback::{FeedbackSample, LiftFeedbackWatch, Mismatch};
pub use reason::{LiftEncoderFault, StopKind, StopReason};
pub use stop::{
    AxisAction, LiftAction, Observations, OperatorFlags, SafetyError, SafetyEvent, SafetyOutputs,
    SafetySettings, StopMachine, StopRecord, StopState,
};
pub use watchdog::{Deadman, HeartbeatWatch, MAX_AXES};
pub use wheel_feedback::WheelFeedbackWatch;
