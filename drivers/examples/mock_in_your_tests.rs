//! Testing your own code against the mock devices, deterministically: a mock ODrive on an
//! in-process virtual bus, on simulated time that your test moves.
//!
//! ```sh
//! cargo test -p drivebus-drivers --example mock_in_your_tests     # the tests below
//! cargo run -p drivebus-drivers --example mock_in_your_tests      # the same scenarios, printed
//! ```
//!
//! The pattern: the driver and the mock share a [`ManualClock`]; the driver's waiting calls
//! take a `pump` closure that advances the mock (and so the clock) by a millisecond. No
//! sleeps, no wall clock: a test gives the same result on a loaded CI machine as on a laptop.
//! Faults (errors, silence, dropped or late frames) are injected in the mock at a given time.

use std::sync::Arc;
use std::time::Duration;

use drivebus_drivers::can::{CanBus, VirtualBus, VirtualSocket};
use drivebus_drivers::odrive::{AxisConfig, ManualClock, OdriveBus, OdriveError};
use drivebus_drivers::sim::odrive::{
    FaultAction, InjectedError, MockAxisConfig, MockConfig, MockOdrive,
};
use drivebus_protocol::odrive::can::{AxisErrorWord, AxisState, Dialect, NodeId};

// ---- Your code: what you want to test. -----------------------------------------------------

/// How a wheel run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WheelOutcome {
    /// All cycles ran; the last velocity estimate, turns/s.
    Ran {
        /// Last velocity estimate, turns/s.
        vel_turns_s: f32,
    },
    /// The axis reported an error: the wheel was stopped (Estop) at that cycle.
    Stopped {
        /// The cycle the error was seen in.
        cycle: u32,
        /// The axis error word of the heartbeat.
        error: AxisErrorWord,
    },
}

/// Bring `node` to closed loop, then run `cycles` cycles (each: send the setpoint, wait one
/// cycle with `wait`, drain the bus): an axis error stops the wheel at once.
pub fn run_wheel<B: CanBus>(
    od: &mut OdriveBus<B>,
    node: NodeId,
    vel_turns_s: f32,
    cycles: u32,
    wait: &mut dyn FnMut(),
) -> Result<WheelOutcome, OdriveError> {
    od.request_state(
        node,
        AxisState::ClosedLoopControl,
        Duration::from_secs(1),
        wait,
    )?;
    let mut vel = f32::NAN;
    for cycle in 0..cycles {
        od.axis(node)?.set_input_vel(vel_turns_s, 0.0)?;
        wait();
        od.poll()?;
        let mirror = od.mirror(node);
        if let Some(hb) = mirror.heartbeat
            && hb.value.has_error()
        {
            od.axis(node)?.estop()?;
            return Ok(WheelOutcome::Stopped {
                cycle,
                error: hb.value.axis_error,
            });
        }
        if let Some(est) = mirror.encoder_estimates {
            vel = est.value.vel_estimate_turns_s;
        }
    }
    Ok(WheelOutcome::Ran { vel_turns_s: vel })
}

// ---- The test rig: a mock board and a driver on one virtual bus, on simulated time. ---------

/// One cycle of the application, ms.
const CYCLE_MS: u64 = 10;

/// A driver and a mock ODrive (firmware 0.6, calibrated) on simulated time.
struct Rig {
    od: OdriveBus<VirtualSocket>,
    board: MockOdrive<VirtualSocket>,
    node: NodeId,
}

impl Rig {
    fn new() -> Result<Rig, Box<dyn std::error::Error>> {
        let node = NodeId::new(0)?;
        let bus = VirtualBus::new("vtest");
        let clock = ManualClock::new();
        let mut od = OdriveBus::new(bus.socket(), Dialect::V06, Arc::new(clock.clone()));
        od.add_axis(node, AxisConfig::default())?;
        let config = MockConfig::v06(node).map_axes(MockAxisConfig::calibrated);
        // The board moves the shared clock as it advances.
        let board = MockOdrive::new(bus.socket(), config).with_clock(clock);
        Ok(Rig { od, board, node })
    }

    /// Run your code with a wait that advances the board by one cycle, 1 ms at a time.
    fn run_wheel(&mut self, vel_turns_s: f32, cycles: u32) -> Result<WheelOutcome, OdriveError> {
        let Rig { od, board, node } = self;
        let mut wait = || {
            for _ in 0..CYCLE_MS {
                board.advance(Duration::from_millis(1));
            }
        };
        run_wheel(od, *node, vel_turns_s, cycles, &mut wait)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut rig = Rig::new()?;
    println!("2 s at 2 turns/s: {:?}", rig.run_wheel(2.0, 200)?);
    let mut rig = Rig::new()?;
    rig.board.schedule(
        Duration::from_millis(500),
        FaultAction::RaiseError {
            node: rig.node,
            error: InjectedError::EncoderFailure,
        },
    );
    println!("encoder failure at 0.5 s: {:?}", rig.run_wheel(2.0, 200)?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivebus_protocol::odrive::can::ODriveError06;

    #[test]
    fn the_wheel_tracks_its_setpoint() {
        let mut rig = Rig::new().expect("rig");
        let outcome = rig.run_wheel(2.0, 200).expect("run");
        let WheelOutcome::Ran { vel_turns_s } = outcome else {
            panic!("stopped: {outcome:?}");
        };
        assert!((vel_turns_s - 2.0).abs() < 0.05, "vel {vel_turns_s}");
        // The mock's own physics agree with what the driver read.
        let true_vel = rig.board.axis(rig.node).expect("axis").true_vel_turns_s();
        assert!((true_vel - 2.0).abs() < 0.05, "true vel {true_vel}");
    }

    #[test]
    fn an_encoder_failure_stops_the_wheel_within_one_heartbeat() {
        let mut rig = Rig::new().expect("rig");
        let at = Duration::from_millis(500);
        rig.board.schedule(
            at,
            FaultAction::RaiseError {
                node: rig.node,
                error: InjectedError::EncoderFailure,
            },
        );
        let outcome = rig.run_wheel(2.0, 200).expect("run");
        let WheelOutcome::Stopped { error, .. } = outcome else {
            panic!("not stopped: {outcome:?}");
        };
        assert_eq!(error, AxisErrorWord::V06(ODriveError06::MISSING_ESTIMATE));
        // Seen at the first heartbeat after the fault: within one heartbeat period (100 ms)
        // and one cycle of it, on simulated time.
        let seen = rig.board.now();
        let bound = at + AxisConfig::default().heartbeat_period + Duration::from_millis(CYCLE_MS);
        assert!(
            seen > at && seen <= bound,
            "seen at {seen:?}, fault at {at:?}"
        );
        // The Estop reached the board: the motor is not driven any more.
        rig.board.advance(Duration::from_millis(5));
        assert_ne!(
            rig.board.axis(rig.node).expect("axis").state(),
            AxisState::ClosedLoopControl
        );
    }
}
