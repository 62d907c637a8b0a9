//! The runner on simulated time with the wheels over ODrive ASCII
//! (`tools/examples/forklift-ascii.toml`): each mock board answers on an in-memory line with the
//! modelled USB time of each exchange, the same wheel link as on hardware talks to it. The
//! machine drives deterministically (two runs cycle for cycle the same); a board that goes
//! silent or garbles its replies is an emergency stop within the reply timeout.

use crate::forklift::config::ForkliftConfig;
use crate::forklift::machine::CycleSnapshot;
use crate::forklift::plant::SimFaults;
use crate::forklift::runner::{RunOptions, SimWheelsRunner, rectangle_drive};
use crate::safety::{SafetyEvent, StopKind, StopReason};
use drivebus_drivers::sim::odrive::AsciiFaults;

const EXAMPLE: &str = include_str!("../../../../../tools/examples/forklift-ascii.toml");

fn config() -> ForkliftConfig {
    ForkliftConfig::from_toml(EXAMPLE, std::path::Path::new("forklift-ascii.toml"))
        .expect("the ASCII example loads")
}

/// The ASCII machine on simulated time, driving the rectangle, enabled.
fn enabled_run() -> SimWheelsRunner {
    let options = RunOptions {
        mission: Some(Box::new(rectangle_drive)),
        ..RunOptions::default()
    };
    let mut run = SimWheelsRunner::simulated_wheels(&config(), SimFaults::default(), options)
        .expect("bring-up over ASCII on simulated time");
    run.run_until("the machine enabled", 2.0, |s| {
        s.event == Some(SafetyEvent::Enabled)
    })
    .expect("enabled");
    run
}

/// Every cycle's snapshot of `duration_s` of driving.
fn trace(run: &mut SimWheelsRunner, duration_s: f64) -> Vec<CycleSnapshot> {
    let mut seen = Vec::new();
    run.run_observed(duration_s, |_, _, snap| {
        seen.push(*snap);
        true
    });
    seen
}

#[test]
fn the_ascii_machine_drives_on_simulated_time_the_same_way_every_run() {
    let mut first = enabled_run();
    let a = trace(&mut first, 3.0);
    let mut second = enabled_run();
    let b = trace(&mut second, 3.0);
    assert_eq!(a.len(), 3000);
    assert!(a == b, "two runs on simulated time differ");
    let report = first.finish();
    assert!(report.odometry.path_m > 0.1, "{:?}", report.odometry);
    let boards = report.wheel_link.expect("the wheel link's figures");
    assert_eq!(boards.len(), 2);
    for b in &boards {
        assert_eq!(b.counts.errors(), 0, "{b:?}");
        // `f` every 5 ms: one round a 5 ms period for the 3.4 s run.
        assert!(b.counts.rounds > 600, "{b:?}");
        // Two `f` exchanges over USB, 1 ms a query and 62 bytes each (the link budget's
        // arithmetic, docs: README "Wheels over ODrive ASCII"): about 2.1 ms a round.
        assert!((b.round_mean_s - 2.1e-3).abs() < 0.1e-3, "{b:?}");
    }
    assert_eq!(report.shutdown.idle_confirmed, vec![0, 1, 2, 3]);
}

/// Break board `board`'s line with `faults` once the machine runs: the stop, and when after the
/// fault it came (s).
fn broken_line(board: usize, faults: AsciiFaults) -> (StopReason, f64) {
    let mut run = enabled_run();
    run.run_for(0.5);
    let at_s = run.now_s();
    assert!(
        run.ascii_lines()
            .expect("the wheels are over ASCII")
            .set_faults(board, faults),
        "board {board}"
    );
    let stop = run
        .run_until_stopped("a stop after the fault", 2.0)
        .expect("a stop");
    assert_eq!(stop.kind, StopKind::Emergency, "{stop}");
    (stop.reason, stop.at_s - at_s)
}

#[test]
fn a_silent_board_on_simulated_time_is_a_wheel_link_error_stop_within_the_reply_timeout() {
    let (reason, after_s) = broken_line(
        1,
        AsciiFaults {
            silent: true,
            ..AsciiFaults::default()
        },
    );
    assert!(
        matches!(reason, StopReason::WheelLinkError { node: 2 | 3, errors } if errors >= 1),
        "{reason}"
    );
    // The next `f` (5 ms) goes unanswered for ascii.reply_timeout_ms (20 ms), the cycle after
    // the count stops the machine (1 ms): within 26 ms, well before the heartbeat goes stale.
    assert!(after_s <= 0.026, "{after_s} s");
}

#[test]
fn garbled_replies_on_simulated_time_are_a_wheel_link_error_stop_at_once() {
    let (reason, after_s) = broken_line(
        0,
        AsciiFaults {
            garbled_replies: true,
            ..AsciiFaults::default()
        },
    );
    assert!(
        matches!(reason, StopReason::WheelLinkError { node: 0 | 1, .. }),
        "{reason}"
    );
    // The next `f` answer (within 5 ms, answered 1 ms later) is refused: the next cycle stops.
    assert!(after_s <= 0.008, "{after_s} s");
}
