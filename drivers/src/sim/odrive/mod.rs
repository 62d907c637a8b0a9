//! A mock ODrive (firmware 0.5 or 0.6) on any [`crate::can::CanBus`], with motor physics and
//! fault injection.
//!
//! * [`MockOdrive`] is one board: one or more axes, each a [`MockAxis`] with the firmware's
//!   axis state machine (IDLE, calibrations taking simulated time, CLOSED_LOOP_CONTROL refused
//!   when uncalibrated or in error), latched errors until Clear_Errors, the CAN watchdog,
//!   velocity and current limits, the firmware's position and velocity loops (torque passed
//!   through in torque mode) driving [`crate::sim::physics::WheelMotor`] (docs/control.md §3.2 J, B), and an
//!   encoder PLL on the quantised count.
//! * Time is simulated: [`MockOdrive::step_to`] / [`MockOdrive::advance`] run fixed internal
//!   steps ([`DEFAULT_STEP`], 125 µs) independent of message timing; host frames are handled
//!   at the step they arrive in. [`realtime::spawn`] runs a board on real time on tokio (CLI, vcan).
//! * Faults ([`FaultAction`]): drop a seeded fraction of frames, delay them, go silent, stop
//!   heartbeats only, reboot, raise an error ([`InjectedError`]); at once or scheduled.

pub mod ascii;
pub mod axis;
pub mod board;
pub mod config;
pub mod faults;
pub mod properties;
pub mod realtime;

pub use ascii::{AsciiFaults, AsciiMock, NullBus};
pub use axis::MockAxis;
pub use board::{MockCounters, MockOdrive};
pub use config::{DEFAULT_STEP, MockAxisConfig, MockConfig};
pub use faults::{FaultAction, InjectedError, TxFaults};
pub use properties::PropertyTree;
