//! Stale lift encoders: an input that fails to read, or whose count stays still while the lift
//! reference moves, for longer than `lift_encoder_stale_s` is an emergency stop naming the
//! carrier; a still count while the lift holds is normal. An encoder whose count leaves its
//! amplifier's feedback pulses (frozen at a hold, then the carrier moves) is an emergency stop
//! too. And the sync error: two encoders that read but disagree beyond the limit.

use drivebus_drivers::mrj4::io::EncoderIn;

use super::rig::{EncoderMode, Rig, drive};
use crate::forklift::config::ForkliftConfig;
use crate::forklift::plant::Plant;
use crate::forklift::plant::builtin_config;
use crate::safety::{LiftEncoderFault, StopKind, StopReason, StopRecord, StopState};

#[test]
fn an_encoder_that_fails_to_read_is_an_emergency_stop_naming_the_carrier_even_at_rest() {
    let config = builtin_config().expect("config");
    let mut rig = Rig::new(&config);
    let limit_s = rig.machine().params().lift_encoder_stale_s;
    rig.run(1.0, |_| drive(0.0, 0.0));
    assert_eq!(rig.machine().safety().state(), StopState::Running);
    rig.encoders[0].set(EncoderMode::Failing);
    let fault_s = rig.t_s();
    rig.run(0.5, |_| drive(0.0, 0.0));
    let (at_s, record) = rig.first_stop().expect("a stop");
    assert_eq!(record.kind, StopKind::Emergency);
    let StopReason::LiftEncoderStale {
        carrier,
        fault,
        for_s,
        limit_s: l,
    } = record.reason
    else {
        panic!("not a stale lift encoder: {record}");
    };
    assert_eq!(
        (carrier, fault, l),
        (1, LiftEncoderFault::ReadFailing, limit_s)
    );
    // The last good read was the cycle before the fault; stopped in the first cycle past the
    // limit.
    assert!(for_s > limit_s && for_s <= limit_s + 0.0015, "{record}");
    assert!(at_s - fault_s <= limit_s + 0.0015, "{at_s} s");
    assert!(
        record
            .reason
            .to_string()
            .starts_with("lift carrier 1: encoder input failing to read for 0.10"),
        "{record}"
    );
    assert!(rig.machine().counts().lift_io_errors >= 100);
    assert_eq!(rig.machine().safety().state(), StopState::EmergencyStop);
}

#[test]
fn a_count_frozen_while_the_lift_moves_is_an_emergency_stop_naming_the_carrier() {
    let config = builtin_config().expect("config");
    let mut rig = Rig::new(&config);
    let limit_s = rig.machine().params().lift_encoder_stale_s;
    // The lift goes to 40 mm (about 3.5 s at 12 mm/s); at 1 s the slave's cable breaks.
    rig.run(1.0, |_| drive(0.0, 40.0));
    assert_eq!(rig.machine().safety().state(), StopState::Running);
    rig.encoders[1].set(EncoderMode::Frozen(None));
    let fault_s = rig.t_s();
    rig.run(0.5, |_| drive(0.0, 40.0));
    let (at_s, record) = rig.first_stop().expect("a stop");
    assert_eq!(record.kind, StopKind::Emergency);
    let StopReason::LiftEncoderStale {
        carrier: 2,
        fault: LiftEncoderFault::CountFrozen { speed_mm_s },
        for_s,
        ..
    } = record.reason
    else {
        panic!("not carrier 2 frozen: {record}");
    };
    assert!(speed_mm_s >= rig.machine().params().lift_stale_speed_mm_s);
    assert!(
        for_s > limit_s && at_s - fault_s <= limit_s + 0.0025,
        "{record}"
    );
    assert!(
        record
            .reason
            .to_string()
            .contains("lift carrier 2: encoder count unchanged"),
        "{record}"
    );
}

/// The slave's A/B encoder output freezes now (its amplifier's feedback goes on); the first
/// stop after `run_s` more towards `target_mm`, if any.
fn freeze_slave_encoder(
    rig: &mut Rig,
    config: &ForkliftConfig,
    target_mm: f32,
    run_s: f64,
) -> Option<(f64, StopRecord)> {
    let station = config
        .serial
        .stations
        .iter()
        .find(|s| s.carrier == 2)
        .expect("a slave station")
        .station;
    rig.sim_mut()
        .freeze_encoder_output(station, true)
        .expect("slave station");
    rig.run(run_s, move |_| drive(0.0, target_mm));
    rig.first_stop()
}

#[test]
fn an_encoder_frozen_at_a_hold_is_an_emergency_stop_once_its_carrier_moves_from_the_hold() {
    let config = builtin_config().expect("config");
    let mut rig = Rig::new(&config);
    rig.run(0.5, |_| drive(0.0, 0.0));
    assert_eq!(rig.first_stop(), None);
    let fault_s = rig.t_s();
    let (at_s, record) = freeze_slave_encoder(&mut rig, &config, 0.0, 3.0).expect("a stop");
    assert_eq!(record.kind, StopKind::Emergency);
    let StopReason::LiftEncoderMismatch {
        carrier: 2,
        encoder_mm,
        amplifier_mm,
        allowance_mm,
    } = record.reason
    else {
        panic!("not carrier 2's encoder against its amplifier: {record}");
    };
    // The count stood still while the amplifier saw its carrier leave the hold (the loops,
    // fed the frozen count, no longer correct it) by more than the allowance: half the sync
    // limit, and the speed limit times the sample's age (at most a poll period and a cycle).
    let tolerance_mm = 0.5 * config.safety.sync_error_limit_mm;
    let poll_s = 1.0 / config.rates.status_poll_hz;
    assert!(encoder_mm.abs() < 0.01, "{record}");
    assert!((amplifier_mm - encoder_mm).abs() > allowance_mm, "{record}");
    assert!(
        allowance_mm >= tolerance_mm
            && allowance_mm <= tolerance_mm + config.limits.lift_speed_mm_s * (poll_s + 0.002),
        "{record}"
    );
    // Detected at the first amplifier sample past the allowance: before the slave (its true
    // travel is the amplifier's) could have left the held master by the sync limit.
    assert!(at_s > fault_s, "{at_s} s");
    assert!(
        amplifier_mm.abs() < config.safety.sync_error_limit_mm,
        "{record}"
    );
    eprintln!(
        "frozen at a hold: {record}, {:.3} s after the freeze",
        at_s - fault_s
    );
    assert!(
        record
            .reason
            .to_string()
            .starts_with("lift carrier 2: encoder moved"),
        "{record}"
    );
    assert_eq!(record.reason.name(), "lift_encoder_mismatch");
    assert_eq!(rig.machine().safety().state(), StopState::EmergencyStop);
}

#[test]
fn an_encoder_frozen_while_the_lift_moves_is_an_emergency_stop_within_a_poll_period() {
    let config = builtin_config().expect("config");
    let mut rig = Rig::new(&config);
    rig.run(1.0, |_| drive(0.0, 40.0));
    assert_eq!(rig.first_stop(), None);
    let fault_s = rig.t_s();
    let (at_s, record) = freeze_slave_encoder(&mut rig, &config, 40.0, 1.0).expect("a stop");
    assert_eq!(record.kind, StopKind::Emergency);
    // Whichever watch sees it first: the count still while the reference moves (after the
    // stale limit), or the amplifier's feedback gone ahead of it (at the next sample past the
    // allowance).
    assert!(
        matches!(
            record.reason,
            StopReason::LiftEncoderMismatch { carrier: 2, .. }
                | StopReason::LiftEncoderStale {
                    carrier: 2,
                    fault: LiftEncoderFault::CountFrozen { .. },
                    ..
                }
        ),
        "{record}"
    );
    let limit_s = rig.machine().params().lift_encoder_stale_s;
    assert!(
        at_s - fault_s <= limit_s + 0.0025,
        "{record} after {}",
        at_s - fault_s
    );
}

#[test]
fn a_healthy_hold_over_a_long_run_and_a_full_stroke_are_no_stop() {
    let config = builtin_config().expect("config");
    let mut rig = Rig::new(&config);
    // A minute at the bottom, then up the stroke and a minute holding there.
    rig.run(60.0, |_| drive(0.0, 0.0));
    rig.run(10.0, |_| drive(0.0, 90.0));
    rig.run(60.0, |_| drive(0.0, 90.0));
    assert_eq!(rig.first_stop(), None);
    assert_eq!(rig.machine().safety().state(), StopState::Running);
}

#[test]
fn encoders_that_read_but_disagree_beyond_the_limit_are_a_sync_error() {
    let config = builtin_config().expect("config");
    let limit_mm = config.safety.sync_error_limit_mm;
    let mut rig = Rig::new(&config);
    rig.run(0.5, |_| drive(0.0, 0.0));
    // The slave's counter slips by 1.5 times the limit's worth of counts (a miscount).
    let scaling = *rig.sim_slave_scaling();
    let slip_rad = scaling.motor_rad_for_carrier_mm(1.5 * limit_mm);
    let slip_counts = scaling.counts_for_motor_rad(slip_rad).round() as i64;
    rig.encoders[1].set(EncoderMode::Offset(slip_counts));
    let fault_s = rig.t_s();
    rig.run(0.2, |_| drive(0.0, 0.0));
    let (at_s, record) = rig.first_stop().expect("a stop");
    assert_eq!(record.kind, StopKind::Emergency);
    let StopReason::SyncError {
        error_mm,
        limit_mm: l,
    } = record.reason
    else {
        panic!("not a sync error: {record}");
    };
    assert_eq!(l, limit_mm);
    assert!(error_mm > limit_mm, "{record}");
    // The next cycle after the slip.
    assert!(at_s - fault_s <= 0.0015, "{at_s}");
}

impl Rig {
    /// The slave carrier's encoder scaling.
    fn sim_slave_scaling(&self) -> &drivebus_drivers::mrj4::io::EncoderScaling {
        self.machine().lift_encoders()[1].scaling()
    }
}
