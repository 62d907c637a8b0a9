//! The paper's lift experiment at full stroke on the simulated machine (the built-in mission,
//! `drivebus run` without flags): 10 -> 90 -> 10 mm at 12 mm/s with 60 + 140 kg together with
//! the rectangle drive, no alarm and no stop; the run report's lift figures against the twin's
//! for the same loads.

use super::*;
use crate::control::sync::{CouplingGains, SyncStrategy};
use crate::twin::{self, Mission, experiment};

/// The run: one full lift cycle and the rectangle.
const RUN_S: f64 = crate::forklift::runner::LIFT_CYCLE_S + 1.0;

#[test]
fn the_full_stroke_runs_without_a_stop_and_the_report_has_the_papers_figures() {
    let mut cfg = config();
    cfg.sim.load_kg = [60.0, 140.0];
    let mut run = run_on(&cfg, SimFaults::default(), Box::new(drive_and_lift)).expect("bring-up");
    // When the lift came ready (the amplifiers' servo-on over RS-422 after bring-up): the twin's
    // amplifiers come on then too.
    let mut ready_at_s = None;
    run.run_observed(RUN_S, |_, t, snap| {
        if snap.lift_ready && ready_at_s.is_none() {
            ready_at_s = Some(t);
        }
        true
    });
    let ready_at_s = ready_at_s.expect("the lift came ready");
    let report = run.finish();
    assert_eq!(report.final_state.safety, "running", "{:?}", report.events);
    let f = report.lift;
    // Every lift cycle after the first second of readiness counts.
    assert!(f.samples as f64 > (RUN_S - 2.0) * 1000.0, "{f:?}");
    for h in f.lift_max_mm {
        assert!((h - 90.0).abs() < 0.05, "{f:?}");
    }
    assert!(
        f.rms_tracking_mm.iter().all(|e| *e > 0.0 && *e < 0.1),
        "{f:?}"
    );
    assert!(f.rms_sync_mm > 0.0 && f.max_sync_mm < 0.1, "{f:?}");

    // The twin, same loads, proposed coupling with the tuned gains, same length.
    let gains = CouplingGains::new(experiment::TUNED_K1, experiment::TUNED_K2).expect("gains");
    let mission = Mission::Both {
        loads_kg: [60.0, 140.0],
        strategy: SyncStrategy::CrossCoupled(gains),
    };
    let twin = twin::run_mission_ready_at(&mission, RUN_S, cfg.sim.seed, ready_at_s)
        .expect("twin")
        .lift
        .expect("the twin lifted");
    println!(
        "lift figures, machine / twin: max {:?} / {:?} mm, RMS tracking {:?} / {:?} mm, RMS sync \
         {} / {} mm, max sync {} / {} mm",
        f.lift_max_mm,
        twin.lift_max_mm,
        f.rms_tracking_mm,
        twin.rms_tracking_mm,
        f.rms_sync_mm,
        twin.rms_sync_mm,
        f.max_sync_mm,
        twin.max_sync_mm
    );
    // The twin is the simulated machine's own plant, reference, feedback and cycle timing
    // (`LiftTwinConfig::of_machine`): every figure agrees within 10 % (measured: within 0.2 %).
    let within = |m: f64, t: f64| (m - t).abs() <= 0.1 * t.abs();
    for i in 0..2 {
        let (m, t) = (f.lift_max_mm[i], twin.lift_max_mm[i]);
        assert!(within(m, t), "lift_max_mm[{i}]: {m} vs twin {t}");
        let (m, t) = (f.rms_tracking_mm[i], twin.rms_tracking_mm[i]);
        assert!(within(m, t), "rms_tracking_mm[{i}]: {m} vs twin {t}");
    }
    let (m, t) = (f.rms_sync_mm, twin.rms_sync_mm);
    assert!(within(m, t), "rms_sync_mm: {m} vs twin {t}");
    let (m, t) = (f.max_sync_mm, twin.max_sync_mm);
    assert!(within(m, t), "max_sync_mm: {m} vs twin {t}");
}
