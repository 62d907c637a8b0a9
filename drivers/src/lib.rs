//! drivebus-drivers: I/O and typed device handles over the drivebus protocol codecs.
//!
//! Where the protocol crate turns frames into values and back, this crate owns the sockets,
//! ports and clocks, and gives one handle per device:
//!
//! - [`can`]: the [`CanBus`](can::CanBus) trait and its backends: SocketCAN, an in-process
//!   [`VirtualBus`](can::VirtualBus), a bus shared over socketcand, named on a command line
//!   as a [`CanIface`](can::CanIface); candump logs.
//! - [`odrive`]: ODrive axes over CAN Simple ([`OdriveBus`](odrive::OdriveBus), firmware 0.5
//!   and 0.6) and over the ASCII protocol ([`AsciiOdrive`](odrive::AsciiOdrive)); the wheels of a
//!   machine on either through one [`WheelBus`](odrive::WheelBus) under the same `OdriveBus`.
//! - [`mrj4`]: the MR-J4-_A RS-422 link master ([`Mrj4Link`](mrj4::Mrj4Link)), one
//!   [`Amplifier`](mrj4::Amplifier) handle per station, the lift's fast-loop I/O.
//! - [`serial`]: serial ports with their framing checked, pseudo-terminal pairs.
//! - `sim` (feature `sim`, on by default): mock ODrives and MR-J4s with motor physics and
//!   fault injection, on simulated time (your tests) or real time (on a pty, vcan, or the
//!   virtual bus).
//!
//! Runnable examples (`cargo run -p drivebus-drivers --example NAME`, each on the mocks, on
//! hardware with one environment variable): `odrive_can_axis`, `odrive_ascii_axis`,
//! `mrj4_status`, `mock_in_your_tests`.
//!
//! A mock ODrive and the driver on one virtual bus, on simulated time: closed loop, then a
//! velocity that the mock's motor follows within 3 s.
//!
//! ```
//! # #[cfg(feature = "sim")] {
//! use std::sync::Arc;
//! use std::time::Duration;
//!
//! use drivebus_drivers::can::VirtualBus;
//! use drivebus_drivers::odrive::{AxisConfig, ManualClock, OdriveBus};
//! use drivebus_drivers::sim::odrive::{MockAxisConfig, MockConfig, MockOdrive};
//! use drivebus_protocol::odrive::can::{AxisState, Dialect, NodeId};
//!
//! let node = NodeId::new(0)?;
//! let bus = VirtualBus::new("vdoc");
//! let clock = ManualClock::new();
//! let mut od = OdriveBus::new(bus.socket(), Dialect::V06, Arc::new(clock.clone()));
//! od.add_axis(node, AxisConfig::default())?;
//! let config = MockConfig::v06(node).map_axes(MockAxisConfig::calibrated);
//! let mut board = MockOdrive::new(bus.socket(), config).with_clock(clock);
//! // Waiting calls take a pump: here it moves the mock (and the shared clock) by 1 ms.
//! let mut pump = || board.advance(Duration::from_millis(1));
//! od.request_state(node, AxisState::ClosedLoopControl, Duration::from_secs(1), &mut pump)?;
//! od.axis(node)?.set_input_vel(2.0, 0.0)?;
//! for _ in 0..3000 {
//!     pump();
//!     od.poll()?;
//! }
//! let est = od.mirror(node).encoder_estimates.ok_or("no estimates")?;
//! assert!((est.value.vel_estimate_turns_s - 2.0).abs() < 0.05);
//! # }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod can;
pub mod mrj4;
pub mod odrive;
pub mod serial;
#[cfg(feature = "sim")]
pub mod sim;
