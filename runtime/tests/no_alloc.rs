//! No allocation in any `update`: a counting global allocator, armed only on this test's thread
//! around the calls under test.

use drivebus_runtime::control::kinematics::{BodyVelocity, MecanumKinematics, Pose};
use drivebus_runtime::control::lift_loop::LiftLoopParams;
use drivebus_runtime::control::lift_pair::LiftPair;
use drivebus_runtime::control::sync::{CouplingGains, SyncStrategy};
use drivebus_runtime::control::trajectory::{LiftLimits, LiftProfile, RectanglePath};
use drivebus_runtime::control::wheel_loop::{WheelController, WheelLoopParams};
use drivebus_runtime::ident::{ChannelSample, ExcitationSpec, IdentPlan};
use drivebus_runtime::schedule::{
    LogHistogram, OverrunPolicy, Schedule, SimClock, TaskControl, TaskSpec,
};
use drivebus_runtime::twin::{DrivePart, DriveTwinConfig, LiftPart, LiftTwinConfig};

#[global_allocator]
static ALLOCATOR: drivebus_alloc_count::CountingAllocator = drivebus_alloc_count::CountingAllocator;

/// How many allocations `f` made on this thread.
fn allocations_in(f: impl FnOnce()) -> u64 {
    drivebus_alloc_count::measure(f).allocations
}

#[test]
fn no_update_allocates() {
    // The counter itself works.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);

    let kin = MecanumKinematics::new(0.076, 0.75).unwrap();
    let mut wheels = WheelController::new(kin, &WheelLoopParams::paper(2e-3, 5.0)).unwrap();
    let gains = CouplingGains::new(1.0, 1.0).unwrap();
    let mut pairs = [
        SyncStrategy::Independent,
        SyncStrategy::MasterSlave,
        SyncStrategy::CrossCoupled(gains),
    ]
    .map(|s| LiftPair::new(&LiftLoopParams::paper(1e-3), s).unwrap());
    let profile = LiftProfile::experiment(&LiftLimits::default()).unwrap();
    let path = RectanglePath::experiment().unwrap();
    let mut hist = LogHistogram::new();
    let mut pose = Pose::default();
    let n = allocations_in(|| {
        for k in 0..5000 {
            let t = f64::from(k) * 1e-3;
            let sp = path.sample(t);
            let (cmd, _) = wheels.update(&sp.body, &[0.1, 0.2, 0.3, 0.4]);
            let body = kin.forward(&cmd);
            pose.integrate(&body, 1e-3);
            let target = profile.sample(t).position;
            for p in &mut pairs {
                std::hint::black_box(p.update(target, [target * 0.99, target * 0.98]));
            }
            hist.record(k as u64 * 37);
            std::hint::black_box(kin.inverse(&BodyVelocity {
                vx_m_s: 0.1,
                vy_m_s: 0.0,
                yaw_rate_rad_s: 0.1,
            }));
        }
    });
    assert_eq!(n, 0, "control updates allocated {n} times");

    // Twin parts' cycles (recording into reserved room) and a schedule cycle under the sim clock.
    let lift_cfg =
        LiftTwinConfig::experiment(SyncStrategy::CrossCoupled(gains), [60.0, 140.0], 3).unwrap();
    let mut lift = LiftPart::new(&lift_cfg, 2.0, true).unwrap();
    let mut drive = DrivePart::new(&DriveTwinConfig::experiment(3).unwrap(), 2.0, true).unwrap();
    let n = allocations_in(|| {
        for k in 0..2000 {
            for _ in 0..10 {
                lift.step_physics(1e-4);
                drive.step_physics(1e-4);
            }
            lift.control_cycle(f64::from(k) * 1e-3);
            if k % 2 == 0 {
                drive.control_cycle(f64::from(k) * 1e-3);
            }
        }
    });
    assert_eq!(n, 0, "twin cycles allocated {n} times");
    assert_eq!(lift.samples().len(), 2000);

    let mut schedule: Schedule<u64> = Schedule::new(OverrunPolicy::Count);
    schedule
        .add(TaskSpec::at_hz("a", 1000, 1000), |n, _| {
            *n += 1;
            TaskControl::Continue
        })
        .unwrap();
    schedule
        .add(TaskSpec::at_hz("b", 500, 1000), |n, _| {
            *n += 1;
            TaskControl::Continue
        })
        .unwrap();
    let mut clock = SimClock::new();
    let mut count = 0u64;
    let n = allocations_in(|| {
        schedule
            .run_for(&mut clock, &mut count, 1_000_000_000)
            .unwrap()
    });
    assert_eq!(n, 0, "schedule cycles allocated {n} times");
    assert_eq!(count, 1500);
}

#[test]
fn identification_cycle_side_does_not_allocate() {
    let config = drivebus_runtime::forklift::config::ForkliftConfig::from_toml(
        include_str!("../../tools/examples/forklift.toml"),
        std::path::Path::new("forklift.toml"),
    )
    .unwrap();
    let plan = IdentPlan::lift_from_config(&config, ExcitationSpec::paper_lift(), None).unwrap();
    let mut recorder = plan.recorder();
    let excitation = *plan.excitation();
    let mut out = [ChannelSample::default(); 2];
    let mut bad = [ChannelSample::default(); 3];
    let n = allocations_in(|| {
        let run = excitation.start(&[1.0, 1.1], &[0.4, 0.5]).unwrap();
        for k in 0..plan.cycles() {
            let t = k as f64 * 1e-3;
            let y = [1.0 + 1e-3 * t, 1.1];
            std::hint::black_box(run.step(t, &y, &mut out).unwrap());
            recorder.push(t, &out).unwrap();
            // Refusals allocate nothing either.
            assert!(run.step(t, &y, &mut bad).is_err());
            assert!(recorder.push(t, &out).is_err());
        }
        let mut t = 1e3;
        while recorder.push(t, &out).is_ok() {
            t += 1.0;
        }
        assert_eq!(recorder.len(), recorder.capacity()); // refused because full
        assert!(excitation.start(&[1.0], &[0.0]).is_err());
        recorder.clear();
    });
    assert_eq!(n, 0, "identification cycle side allocated {n} times");
}
