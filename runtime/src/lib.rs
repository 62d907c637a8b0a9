//! drivebus-runtime: the cyclic scheduler, the paper's controllers, safety and the forklift app.
//!
//! - [`schedule`]: fixed-period tasks on absolute deadlines with timing statistics, on the real
//!   monotonic clock or in simulated time.
//! - [`control`]: the paper's controllers as allocation-free discrete blocks (Tustin), mecanum
//!   kinematics, lift synchronisation, trajectories.
//! - [`twin`]: the deterministic digital twin; [`twin::run_mission`] is the one-call entry point.
//! - [`fleet`]: the machine on a Zenoh session (presence, status, events, info, commands, the
//!   control lease) and the control room's client.
//! - [`ident`]: system identification of the wheel and lift plants (chirp, Welch/H1 with
//!   coherence, least-squares fit of the paper's models).
//! - [`safety`] and [`operator`]: the safety state machine and the authenticated operator link.
//! - [`forklift`]: the application: its TOML config checked at load, bring-up, the machine's
//!   cycle, the slow RS-422 side, and the one [`Runner`](forklift::runner::Runner) that runs it
//!   on real time (hardware, or the mock plant) or on simulated time.
//!
//! Runnable example: `cargo run -p drivebus-runtime --example machine_from_config` (a config,
//! the simulated plant; on hardware with `DRIVEBUS_HARDWARE=1`).
//!
//! The built-in simulated machine brought up and run for half a second of simulated time,
//! an operator sending the rectangle drive:
//!
//! ```
//! use std::time::Duration;
//!
//! use drivebus_runtime::forklift::builtin_config;
//! use drivebus_runtime::forklift::plant::SimFaults;
//! use drivebus_runtime::forklift::runner::{RunOptions, SimRunner, rectangle_drive};
//! use drivebus_runtime::safety::StopState;
//!
//! let config = builtin_config()?;
//! let options = RunOptions {
//!     duration: Some(Duration::from_millis(500)),
//!     mission: Some(Box::new(rectangle_drive)),
//!     ..RunOptions::default()
//! };
//! // Bring-up: every axis to closed loop, every station checked, the lift I/O at 0 V.
//! let mut runner = SimRunner::simulated(&config, SimFaults::default(), options)?;
//! assert!(runner.bringup().ok);
//! runner.run_for(0.4);
//! let cycle = runner.step();
//! assert_eq!(cycle.state, Some(StopState::Running));
//! let report = runner.run(); // the rest of the duration, then the shutdown
//! assert!(report.counts.cycles >= 500);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod control;
pub mod fleet;
pub mod forklift;
pub mod ident;
pub mod operator;
pub mod plot;
pub mod safety;
pub mod schedule;
pub mod twin;
