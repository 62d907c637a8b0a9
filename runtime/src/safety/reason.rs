//! Why the machine stopped: a typed reason carrying the values that tripped it.

use core::fmt;

use drivebus_protocol::odrive::can::AxisState;

/// Whether a stop ramps the wheels down (controlled) or disarms everything at once (emergency).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopKind {
    /// Wheels ramp to zero within the configured deceleration, the lift holds position.
    Controlled,
    /// ODrive Estop to every axis, amplifier servo off (EM2 where wired).
    Emergency,
}

/// What a stale lift encoder did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LiftEncoderFault {
    /// Every read of the input failed.
    ReadFailing,
    /// The input read, but its count stayed the same while the lift reference moved.
    CountFrozen {
        /// The slowest reference speed over that time, mm/s (magnitude).
        speed_mm_s: f64,
    },
}

/// The cause of a stop, with the measured value and the limit it crossed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// An axis heartbeat is older than the configured number of heartbeat periods.
    HeartbeatStale {
        /// CAN node id of the axis.
        node: u8,
        /// Time since its last heartbeat, s.
        age_s: f64,
        /// The allowed age (N periods), s.
        limit_s: f64,
    },
    /// An axis reported a non-zero error word.
    AxisError {
        /// CAN node id of the axis.
        node: u8,
        /// The axis error word as reported (heartbeat or Get_Error).
        error_word: u32,
    },
    /// A wheel board's serial link (ODrive ASCII) garbled or dropped characters, left a query
    /// unanswered, answered with an error line or failed, while the machine ran: what reached
    /// the drives and what they reported can no longer be trusted.
    WheelLinkError {
        /// CAN node id of the board's first axis.
        node: u8,
        /// The board's link errors so far.
        errors: u64,
    },
    /// An axis was out of CLOSED_LOOP_CONTROL for longer than the arm timeout while running
    /// (idled by someone else, or it never came back after enable).
    AxisDisarmed {
        /// CAN node id of the axis.
        node: u8,
        /// The state its last heartbeat reported.
        state: AxisState,
        /// How long it has been out of closed loop while running, s.
        for_s: f64,
        /// The configured arm timeout, s.
        timeout_s: f64,
    },
    /// An amplifier reported an alarm.
    AmplifierAlarm {
        /// RS-422 station number of the amplifier.
        station: u8,
        /// The alarm number as read (e.g. 0x16 for AL.16).
        alarm_code: u16,
    },
    /// The two lift carriers are further apart than the sync error limit.
    SyncError {
        /// The measured sync error magnitude, mm.
        error_mm: f64,
        /// The configured limit, mm.
        limit_mm: f64,
    },
    /// A lift carrier's A/B count and its amplifier's own cumulative feedback pulses moved
    /// apart beyond the allowance: the encoder input no longer follows the motor (frozen,
    /// slipping or miscounting), also while the lift holds.
    LiftEncoderMismatch {
        /// The carrier (1 master, 2 slave).
        carrier: u8,
        /// What the A/B count moved since the reference sample, mm.
        encoder_mm: f64,
        /// What the amplifier's feedback moved since then, mm.
        amplifier_mm: f64,
        /// The allowance (the tolerance plus the lift speed limit times the sample's age), mm.
        allowance_mm: f64,
    },
    /// No valid operator datagram for longer than the deadman timeout.
    OperatorSilent {
        /// Time since the last valid operator command, s.
        age_s: f64,
        /// The deadman timeout, s.
        timeout_s: f64,
    },
    /// A control cycle started later than the overrun limit past its deadline (the schedule's
    /// account, or the gap since the previous cycle): a stall of the process, e.g. a freeze of
    /// every thread. Checked before every cause measured as an age (heartbeats, arming, wheel
    /// feedback, lift encoders), because the stall makes all of those look stale at once.
    OverrunFault {
        /// Index of the task in the schedule.
        task: u8,
        /// How late the cycle started, s.
        late_s: f64,
        /// The configured overrun limit, s.
        limit_s: f64,
    },
    /// An axis sent no encoder estimate for longer than the wheel feedback limit while its
    /// heartbeats still arrive (torque setpoints only: the velocity loop closed over a missing
    /// measurement integrates to its torque limit).
    WheelFeedbackStale {
        /// CAN node id of the axis.
        node: u8,
        /// Time since its newest encoder estimate (since the machine started if none), s.
        age_s: f64,
        /// Time since its newest heartbeat, s.
        heartbeat_age_s: f64,
        /// The configured limit, s.
        limit_s: f64,
    },
    /// A lift encoder input failed to read, or its count did not change while the lift
    /// reference moved, for longer than the lift encoder limit: the lift loop has lost its
    /// only measurement of that carrier (and the sync error can no longer be measured).
    LiftEncoderStale {
        /// The carrier (1 master, 2 slave).
        carrier: u8,
        /// What was seen.
        fault: LiftEncoderFault,
        /// How long it has lasted, s.
        for_s: f64,
        /// The configured limit, s.
        limit_s: f64,
    },
    /// An amplifier has not answered the status poll for longer than the amplifier alarm
    /// bound: its last reported alarm state can no longer be trusted (a silent RS-422 line, a
    /// station that stopped answering, or replies lost to garbage on the line).
    AmplifierSilent {
        /// RS-422 station number of the amplifier.
        station: u8,
        /// Time since its newest status answer (since the machine started if none), s.
        age_s: f64,
        /// The allowed age, s (`safety.amplifier_alarm_bound_ms` less one cycle).
        limit_s: f64,
    },
    /// The operator pressed e-stop.
    EstopCommand {
        /// Sequence number of the operator datagram carrying it.
        seq: u64,
    },
}

impl StopReason {
    /// How the machine stops for this cause.
    ///
    /// A silent operator link or an overrun leave the drives healthy, so the wheels can ramp
    /// down under control; a lost or faulted drive, a racked lift or an e-stop disarm at once.
    ///
    /// Stale wheel feedback is an emergency: the controlled stop's ramp runs through the same
    /// wheel loop that has lost its measurement. A stale lift encoder is an emergency too: the
    /// controlled stop holds the lift in position by that encoder, which can no longer tell
    /// where the carrier is, so the hold would wind up against a stale count; servo off (the
    /// amplifier's brake holds the load) is the only safe lift state, as for a sync error.
    pub const fn kind(&self) -> StopKind {
        match self {
            StopReason::OperatorSilent { .. } | StopReason::OverrunFault { .. } => {
                StopKind::Controlled
            }
            StopReason::HeartbeatStale { .. }
            | StopReason::AxisError { .. }
            | StopReason::WheelLinkError { .. }
            | StopReason::AxisDisarmed { .. }
            | StopReason::AmplifierAlarm { .. }
            | StopReason::AmplifierSilent { .. }
            | StopReason::SyncError { .. }
            | StopReason::LiftEncoderMismatch { .. }
            | StopReason::WheelFeedbackStale { .. }
            | StopReason::LiftEncoderStale { .. }
            | StopReason::EstopCommand { .. } => StopKind::Emergency,
        }
    }

    /// A short stable name for logs and reports (`heartbeat_stale`, ...).
    pub const fn name(&self) -> &'static str {
        match self {
            StopReason::HeartbeatStale { .. } => "heartbeat_stale",
            StopReason::AxisError { .. } => "axis_error",
            StopReason::WheelLinkError { .. } => "wheel_link_error",
            StopReason::AxisDisarmed { .. } => "axis_disarmed",
            StopReason::AmplifierAlarm { .. } => "amplifier_alarm",
            StopReason::AmplifierSilent { .. } => "amplifier_silent",
            StopReason::SyncError { .. } => "sync_error",
            StopReason::LiftEncoderMismatch { .. } => "lift_encoder_mismatch",
            StopReason::OperatorSilent { .. } => "operator_silent",
            StopReason::OverrunFault { .. } => "overrun_fault",
            StopReason::WheelFeedbackStale { .. } => "wheel_feedback_stale",
            StopReason::LiftEncoderStale { .. } => "lift_encoder_stale",
            StopReason::EstopCommand { .. } => "estop_command",
        }
    }
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            StopReason::HeartbeatStale {
                node,
                age_s,
                limit_s,
            } => write!(
                f,
                "axis node {node}: heartbeat stale for {age_s:.3} s (limit {limit_s:.3} s)"
            ),
            StopReason::AxisError { node, error_word } => {
                write!(f, "axis node {node}: error word 0x{error_word:08X}")
            }
            StopReason::WheelLinkError { node, errors } => write!(
                f,
                "axis node {node}: ODrive ASCII link error (a garbled, dropped or unanswered line; {errors} on its board so far)"
            ),
            StopReason::AxisDisarmed {
                node,
                state,
                for_s,
                timeout_s,
            } => write!(
                f,
                "axis node {node}: in {state}, not CLOSED_LOOP_CONTROL for {for_s:.3} s while running (arm timeout {timeout_s:.3} s)"
            ),
            StopReason::AmplifierAlarm {
                station,
                alarm_code,
            } => write!(f, "amplifier station {station}: alarm AL.{alarm_code:02X}"),
            StopReason::AmplifierSilent {
                station,
                age_s,
                limit_s,
            } => write!(
                f,
                "amplifier station {station}: no status answer for {age_s:.3} s, its alarm state is unknown (limit {limit_s:.3} s)"
            ),
            StopReason::SyncError { error_mm, limit_mm } => write!(
                f,
                "lift sync error {error_mm:.2} mm beyond the limit {limit_mm:.2} mm"
            ),
            StopReason::LiftEncoderMismatch {
                carrier,
                encoder_mm,
                amplifier_mm,
                allowance_mm,
            } => write!(
                f,
                "lift carrier {carrier}: encoder moved {encoder_mm:.3} mm while its amplifier's feedback moved {amplifier_mm:.3} mm (allowance {allowance_mm:.3} mm)"
            ),
            StopReason::OperatorSilent { age_s, timeout_s } => write!(
                f,
                "operator link silent for {age_s:.3} s (deadman timeout {timeout_s:.3} s)"
            ),
            StopReason::OverrunFault {
                task,
                late_s,
                limit_s,
            } => write!(
                f,
                "cycle overrun: started {} late (task {task}, limit {})",
                Seconds(late_s),
                Seconds(limit_s)
            ),
            StopReason::WheelFeedbackStale {
                node,
                age_s,
                heartbeat_age_s,
                limit_s,
            } => write!(
                f,
                "axis node {node}: no encoder estimate for {age_s:.3} s while its heartbeat arrives (last {heartbeat_age_s:.3} s ago; limit {limit_s:.3} s)"
            ),
            StopReason::LiftEncoderStale {
                carrier,
                fault: LiftEncoderFault::ReadFailing,
                for_s,
                limit_s,
            } => write!(
                f,
                "lift carrier {carrier}: encoder input failing to read for {for_s:.3} s (limit {limit_s:.3} s)"
            ),
            StopReason::LiftEncoderStale {
                carrier,
                fault: LiftEncoderFault::CountFrozen { speed_mm_s },
                for_s,
                limit_s,
            } => write!(
                f,
                "lift carrier {carrier}: encoder count unchanged for {for_s:.3} s while the lift reference moves at {speed_mm_s:.2} mm/s or more (limit {limit_s:.3} s)"
            ),
            StopReason::EstopCommand { seq } => {
                write!(f, "e-stop pressed by the operator (datagram seq {seq})")
            }
        }
    }
}

/// A duration in seconds printed readably: `1.503 s`, `80.0 ms`, `150 us`.
struct Seconds(f64);

impl fmt::Display for Seconds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.0;
        if !s.is_finite() {
            write!(f, "{s} s")
        } else if s.abs() >= 1.0 {
            write!(f, "{s:.3} s")
        } else if s.abs() >= 1e-3 {
            write!(f, "{:.1} ms", s * 1e3)
        } else {
            write!(f, "{:.0} us", s * 1e6)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_the_values() {
        let r = StopReason::HeartbeatStale {
            node: 3,
            age_s: 0.35,
            limit_s: 0.3,
        };
        assert_eq!(
            r.to_string(),
            "axis node 3: heartbeat stale for 0.350 s (limit 0.300 s)"
        );
        assert_eq!(r.kind(), StopKind::Emergency);
        assert_eq!(
            StopReason::OperatorSilent {
                age_s: 0.5,
                timeout_s: 0.25
            }
            .kind(),
            StopKind::Controlled
        );
        assert_eq!(
            StopReason::AmplifierAlarm {
                station: 1,
                alarm_code: 0x16
            }
            .to_string(),
            "amplifier station 1: alarm AL.16"
        );
        let d = StopReason::AxisDisarmed {
            node: 2,
            state: AxisState::Idle,
            for_s: 0.312,
            timeout_s: 0.3,
        };
        assert_eq!(
            d.to_string(),
            "axis node 2: in IDLE, not CLOSED_LOOP_CONTROL for 0.312 s while running (arm timeout 0.300 s)"
        );
        assert_eq!(d.kind(), StopKind::Emergency);
        assert_eq!(d.name(), "axis_disarmed");
    }

    #[test]
    fn the_new_stops_name_their_values_readably() {
        let o = StopReason::OverrunFault {
            task: 0,
            late_s: 1.503,
            limit_s: 0.05,
        };
        assert_eq!(
            o.to_string(),
            "cycle overrun: started 1.503 s late (task 0, limit 50.0 ms)"
        );
        assert_eq!(
            (o.kind(), o.name()),
            (StopKind::Controlled, "overrun_fault")
        );
        let short = StopReason::OverrunFault {
            task: 1,
            late_s: 150e-6,
            limit_s: 100e-6,
        };
        assert_eq!(
            short.to_string(),
            "cycle overrun: started 150 us late (task 1, limit 100 us)"
        );
        let w = StopReason::WheelFeedbackStale {
            node: 2,
            age_s: 0.2011,
            heartbeat_age_s: 0.0412,
            limit_s: 0.2,
        };
        assert_eq!(
            w.to_string(),
            "axis node 2: no encoder estimate for 0.201 s while its heartbeat arrives (last 0.041 s ago; limit 0.200 s)"
        );
        assert_eq!(
            (w.kind(), w.name()),
            (StopKind::Emergency, "wheel_feedback_stale")
        );
        let failing = StopReason::LiftEncoderStale {
            carrier: 1,
            fault: LiftEncoderFault::ReadFailing,
            for_s: 0.1005,
            limit_s: 0.1,
        };
        assert_eq!(
            failing.to_string(),
            "lift carrier 1: encoder input failing to read for 0.101 s (limit 0.100 s)"
        );
        let frozen = StopReason::LiftEncoderStale {
            carrier: 2,
            fault: LiftEncoderFault::CountFrozen { speed_mm_s: 5.0 },
            for_s: 0.101,
            limit_s: 0.1,
        };
        assert_eq!(
            frozen.to_string(),
            "lift carrier 2: encoder count unchanged for 0.101 s while the lift reference moves at 5.00 mm/s or more (limit 0.100 s)"
        );
        assert_eq!(
            (frozen.kind(), frozen.name()),
            (StopKind::Emergency, "lift_encoder_stale")
        );
        let silent = StopReason::AmplifierSilent {
            station: 1,
            age_s: 0.1504,
            limit_s: 0.149,
        };
        assert_eq!(
            silent.to_string(),
            "amplifier station 1: no status answer for 0.150 s, its alarm state is unknown (limit 0.149 s)"
        );
        assert_eq!(
            (silent.kind(), silent.name()),
            (StopKind::Emergency, "amplifier_silent")
        );
    }
}
