//! The forklift application, one folder per part of the architecture (docs/architecture.md):
//!
//! - [`config`]: the machine's TOML config, checked at load (with the [`link_budget`] of every
//!   CAN bus and every ODrive ASCII port);
//! - [`bringup`]: the devices a config names, brought to where a machine can run on them; it
//!   returns the only value a machine can be built from;
//! - [`machine`]: one control cycle of the whole machine (where a frame becomes a value for
//!   the controllers, and where a cycle starts and ends);
//! - [`slow_side`]: the RS-422 work beside the cycle (servo, alarms, ready), the same on both
//!   clocks;
//! - [`plant`]: the built-in machine's mock devices, on simulated time or on real time;
//!   [`hardware`]: a real machine's devices;
//! - [`runner`]: the one runner that brings a machine up, runs it on a clock and reports.

pub mod bringup;
pub mod config;
pub mod hardware;
pub mod link_budget;
pub mod machine;
pub mod plant;
pub mod runner;
pub mod slow_side;

pub use config::{ConfigError, ConfigProblem, ForkliftConfig};
pub use link_budget::{LinkBudgetError, LinkLoad, LoadLine, worst_case_frame_bits};
pub use plant::{BUILTIN_CONFIG_TOML, builtin_config};
