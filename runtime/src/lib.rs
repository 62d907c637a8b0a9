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
#![warn(missing_docs)]

pub mod control;
pub mod fleet;
pub mod forklift;
pub mod ident;
pub mod operator;
pub mod safety;
pub mod schedule;
pub mod twin;
