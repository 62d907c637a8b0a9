//! `StopMachine::update` and the watches the cycle feeds it from allocate nothing: a counting
//! global allocator around many cycles, through every state (running, controlled stop, stopped,
//! reset, emergency stop) and every cause the cycle times (overrun, stale wheel feedback, stale
//! lift encoder).

use drivebus_runtime::control::kinematics::BodyVelocity;
use drivebus_runtime::safety::{
    LiftEncoderWatch, Observations, OperatorFlags, SafetySettings, StopMachine, StopReason,
    StopState, WheelFeedbackWatch,
};

#[global_allocator]
static ALLOCATOR: drivebus_alloc_count::CountingAllocator = drivebus_alloc_count::CountingAllocator;

#[test]
fn update_does_not_allocate() {
    let settings = SafetySettings {
        heartbeat_period_s: 0.1,
        stale_heartbeat_periods: 3,
        deadman_timeout_s: 0.25,
        sync_error_limit_mm: 5.0,
        deceleration_m_s2: 1.0,
        deceleration_rad_s2: 2.0,
        em2_wired: false,
    };
    let mut m = StopMachine::new(settings, &[0, 1, 2, 3], 0.0).unwrap();
    let request = BodyVelocity {
        vx_m_s: 0.3,
        vy_m_s: 0.1,
        yaw_rate_rad_s: 0.2,
    };
    let mut states_seen = [false; 5];
    let mut reasons_seen = [false; 6];
    // Estimates stop at 12.0 s while heartbeats go on; carrier 2's count freezes at 14.0 s
    // while the reference moves.
    let feedback = WheelFeedbackWatch::new(0.2, 0.1, 0.0);
    let mut lift = LiftEncoderWatch::new(0.1, 0.5, 0.0);
    let allocations = drivebus_alloc_count::measure(|| {
        for i in 0u64..9000 {
            let t_s = i as f64 * 0.002;
            for node in 0..4 {
                m.heartbeat(node, t_s);
            }
            // phases: enable, run, operator silent (controlled stop), reset+enable, axis error,
            // reset+enable then an overrun, reset+enable then stale feedback, reset+enable then a
            // stale lift encoder
            let phase = i / 1000;
            let base = phase * 1000;
            let flags = OperatorFlags {
                estop: false,
                reset: phase >= 3 && i == base,
                enable: i == 10 || (phase >= 3 && i == base + 10),
            };
            let estimate_at_s = if phase == 6 && i >= base + 500 {
                12.0
            } else {
                t_s
            };
            let heartbeat_at_s = t_s - (t_s % 0.1);
            let count = if phase == 7 && i >= base + 500 {
                7
            } else {
                i64::try_from(i).unwrap_or(0)
            };
            lift.observe(0, t_s, Some(i64::try_from(i).unwrap_or(0)), 5.0);
            lift.observe(1, t_s, Some(count), 5.0);
            let obs = Observations {
                axis_error: (phase == 4).then_some((2, 0x40)),
                operator: (phase != 2).then_some((i + 1, flags)),
                overrun: (phase == 5 && i == base + 500).then_some((0, 1.5, 0.05)),
                wheel_feedback_stale: feedback
                    .stale(t_s, Some(estimate_at_s), Some(heartbeat_at_s))
                    .map(|(age_s, hb_age_s)| (1, age_s, hb_age_s, feedback.limit_s())),
                lift_encoder_stale: lift
                    .stale(t_s)
                    .map(|(carrier, fault, for_s)| (carrier, fault, for_s, lift.limit_s())),
                amplifier_silent: (phase == 8 && i >= base + 500)
                    .then(|| (1, (i - base - 500) as f64 * 0.002 + 0.15, 0.149)),
                ..Observations::default()
            };
            let out = m.update(t_s, &obs, request);
            let idx = match out.state {
                StopState::Disabled => 0,
                StopState::Running => 1,
                StopState::ControlledStop => 2,
                StopState::Stopped => 3,
                StopState::EmergencyStop => 4,
            };
            states_seen[idx] = true;
            let seen = m.record().and_then(|r| match r.reason {
                StopReason::OperatorSilent { .. } => Some(0),
                StopReason::AxisError { .. } => Some(1),
                StopReason::OverrunFault { .. } => Some(2),
                StopReason::WheelFeedbackStale { .. } => Some(3),
                StopReason::LiftEncoderStale { .. } => Some(4),
                StopReason::AmplifierSilent { .. } => Some(5),
                _ => None,
            });
            if let Some(k) = seen {
                reasons_seen[k] = true;
            }
        }
    })
    .allocations;
    assert_eq!(allocations, 0, "update allocated {allocations} times");
    assert_eq!(states_seen, [true; 5], "every state was exercised");
    assert_eq!(reasons_seen, [true; 6], "every timed cause was exercised");
}
