//! The output of `drivebus odrive`: text lines, or with `--json` one JSON document carrying
//! `"schema": 1` (docs/json/odrive.md).

use drivebus_drivers::odrive::AsciiError;
use drivebus_drivers::odrive::config::ConfigError;
use serde_json::Value;

use crate::cmd::output::Stdout;
use crate::error::ToolError;

/// The schema number of every `drivebus odrive --json` document.
pub const SCHEMA: u64 = 1;

/// Text or JSON output of one command.
pub struct Report {
    json: bool,
}

impl Report {
    /// Output as `--json` asks.
    pub fn new(json: bool) -> Self {
        Self { json }
    }

    /// Print the command's result: `text` lines, or `doc` (an object; `schema` and `command`
    /// are added).
    pub fn done(
        &mut self,
        command: &str,
        text: &[String],
        mut doc: Value,
    ) -> Result<(), ToolError> {
        let mut out = Stdout::stdout();
        if self.json {
            if let Value::Object(m) = &mut doc {
                m.insert("schema".into(), Value::from(SCHEMA));
                m.insert("command".into(), Value::from(command));
                // Keep schema and command first for a reader's eye: serde_json sorts keys, so
                // they are found by name, not position.
            }
            out.line(format_args!("{doc}"))?;
        } else {
            for l in text {
                out.line(format_args!("{l}"))?;
            }
        }
        out.flush()
    }
}

/// An ASCII link failure: a silent, closed or unreachable port is I/O (exit 3), a refusal or a
/// bad command is not (exit 1).
pub fn ascii_error(e: AsciiError) -> ToolError {
    match e {
        AsciiError::Io(_) | AsciiError::Closed { .. } | AsciiError::Timeout { .. } => {
            ToolError::Device(e.to_string())
        }
        AsciiError::Build(_) => ToolError::Usage(e.to_string()),
        _ => ToolError::Failed(e.to_string()),
    }
}

/// A configuration failure: input refused before anything was written is bad usage (exit 2), a
/// silent device is I/O (exit 3), anything else (a mismatch, an interrupted restore that was
/// refused by the device) exit 1.
pub fn config_error(e: ConfigError) -> ToolError {
    match e {
        ConfigError::Can(e) => e.into(),
        ConfigError::Ascii(e) => ascii_error(e),
        e if e.is_bad_input() => ToolError::Usage(e.to_string()),
        e if e.is_io() => ToolError::Device(e.to_string()),
        e => ToolError::Failed(e.to_string()),
    }
}
