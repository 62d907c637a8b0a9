//! `--dialect auto|0.5|0.6` of `decode`, `dump`, `scan`, `odrive` and `monitor`: the dialect
//! decided from the traffic (`drivebus_protocol::odrive::can::DialectDetector`, whose module doc
//! lists the clues), or given and checked against it.
//!
//! [`DialectGate`] (`gate`) holds the items of a log or a dump back until the traffic decides;
//! [`LiveDialect`] (`live`) decides on a live bus before a command talks to it (a watch socket,
//! the 0.6 Address query) and checks a given dialect against what the bus sends. Input that
//! ends undecided is refused, asking for `--dialect`: guessing gives plausible, wrong fields.

mod gate;
mod live;

use std::str::FromStr;

use drivebus_protocol::odrive::can::{Dialect, Verdict};

pub use gate::DialectGate;
pub use live::LiveDialect;

use crate::error::ToolError;

/// The `--dialect` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DialectChoice {
    /// Decide from the traffic.
    Auto,
    /// This dialect (checked against the traffic).
    Given(Dialect),
}

impl FromStr for DialectChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(DialectChoice::Auto);
        }
        s.parse::<Dialect>()
            .map(DialectChoice::Given)
            .map_err(|e| format!("{e} (or auto, to decide from the traffic)"))
    }
}

/// The error of input that ended before the traffic told the dialect.
pub fn undecided(verdict: &Verdict) -> ToolError {
    ToolError::Usage(format!(
        "cannot tell the ODrive dialect: {verdict}; give --dialect 0.5 or --dialect 0.6"
    ))
}
