//! The binary's error type: every failure becomes one clear line and an exit code.
//!
//! Exit codes (README "CLI reference"): 2 for bad usage, 3 for I/O (a file, port, socket or device
//! that cannot be opened, read or written, or a device that does not answer), 1 otherwise. A stdout
//! closed by its reader (`| head`) ends the command quietly with 0 ([`ToolError::StdoutClosed`]).
//! The `From` conversions below sort each library error into those classes variant by variant.

use std::io::ErrorKind;

use drivebus_drivers::can::BusError;
use drivebus_drivers::mrj4::AmplifierError;
use drivebus_drivers::mrj4::link::LinkError as Mrj4LinkError;
use drivebus_drivers::odrive::OdriveError;
use drivebus_drivers::serial::SerialError;
use drivebus_runtime::forklift::ConfigError;
use drivebus_runtime::operator::{KeyError, LinkError as OperatorLinkError};
use drivebus_runtime::plot::PlotError;
use thiserror::Error;

/// Everything a `drivebus` subcommand can fail with.
#[derive(Debug, Error)]
pub enum ToolError {
    /// Bad command-line input (exit code 2).
    #[error("{0}")]
    Usage(String),
    /// Reading or writing a file or stream failed (exit code 3).
    #[error("{what}: {source}")]
    Io {
        /// What was being read or written.
        what: String,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// An I/O failure reported by a library crate (a port, socket, device or file that cannot be
    /// opened, read or written, or a device that does not answer), already phrased (exit code 3).
    #[error("{0}")]
    Device(String),
    /// A failure reported by a library crate, already phrased for the user (exit code 1).
    #[error("{0}")]
    Failed(String),
    /// The reader of stdout went away (`| head`): the command stops quietly (exit code 0).
    #[error("stdout was closed by its reader")]
    StdoutClosed,
}

impl ToolError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            ToolError::Usage(_) => 2,
            ToolError::Io { .. } | ToolError::Device(_) => 3,
            ToolError::Failed(_) => 1,
            ToolError::StdoutClosed => 0,
        }
    }

    /// An error of the I/O class (3) when `io` holds, else of the general class (1).
    fn classed(io: bool, e: &impl std::fmt::Display) -> Self {
        if io {
            ToolError::Device(e.to_string())
        } else {
            ToolError::Failed(e.to_string())
        }
    }
}

impl From<PlotError> for ToolError {
    /// A plot that cannot be drawn is a failure of the command, not of its input.
    fn from(e: PlotError) -> Self {
        ToolError::Failed(e.to_string())
    }
}

impl From<BusError> for ToolError {
    /// Every bus failure is I/O except a missing tokio runtime (a bug of the caller).
    fn from(e: BusError) -> Self {
        Self::classed(!matches!(e, BusError::NoRuntime { .. }), &e)
    }
}

impl From<OdriveError> for ToolError {
    /// Bus failures and a node that does not answer are I/O; refusals and bad values are not.
    fn from(e: OdriveError) -> Self {
        match e {
            OdriveError::Bus(bus) => bus.into(),
            OdriveError::Timeout { .. } => Self::classed(true, &e),
            _ => Self::classed(false, &e),
        }
    }
}

impl From<SerialError> for ToolError {
    /// A port that cannot be opened or configured is I/O; an invalid framing is bad usage.
    fn from(e: SerialError) -> Self {
        match e {
            SerialError::InvalidFraming { .. } => ToolError::Usage(e.to_string()),
            _ => Self::classed(true, &e),
        }
    }
}

impl From<Mrj4LinkError> for ToolError {
    /// The port, a silent station and damaged replies are I/O; a refusal or an odd reply is not.
    fn from(e: Mrj4LinkError) -> Self {
        match e {
            Mrj4LinkError::Serial(serial) => serial.into(),
            Mrj4LinkError::Io { .. }
            | Mrj4LinkError::Closed { .. }
            | Mrj4LinkError::Timeout { .. }
            | Mrj4LinkError::Damaged { .. } => Self::classed(true, &e),
            _ => Self::classed(false, &e),
        }
    }
}

impl From<AmplifierError> for ToolError {
    /// Link failures as above; a parameter name or value the user typed wrong is bad usage.
    fn from(e: AmplifierError) -> Self {
        match e {
            AmplifierError::Link(link) => link.into(),
            AmplifierError::BadParamName { .. }
            | AmplifierError::BadParamValue { .. }
            | AmplifierError::ParamOutOfRange { .. } => ToolError::Usage(e.to_string()),
            _ => Self::classed(false, &e),
        }
    }
}

impl From<KeyError> for ToolError {
    /// A key file that cannot be read is I/O; a key that is refused is not.
    fn from(e: KeyError) -> Self {
        Self::classed(matches!(e, KeyError::Io { .. }), &e)
    }
}

impl From<OperatorLinkError> for ToolError {
    /// Socket failures are I/O, except a target that is not `HOST:PORT` at all (bad usage).
    fn from(e: OperatorLinkError) -> Self {
        match &e {
            OperatorLinkError::Connect { source, .. }
                if source.kind() == ErrorKind::InvalidInput =>
            {
                ToolError::Usage(e.to_string())
            }
            OperatorLinkError::Thread(_) => Self::classed(false, &e),
            _ => Self::classed(true, &e),
        }
    }
}

impl From<ConfigError> for ToolError {
    /// A config file that cannot be read is I/O; one that is refused is not.
    fn from(e: ConfigError) -> Self {
        Self::classed(matches!(e, ConfigError::Read { .. }), &e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn library_errors_land_in_the_documented_classes() {
        let missing = BusError::NoSuchInterface {
            iface: "can9".into(),
        };
        assert_eq!(ToolError::from(missing).exit_code(), 3);
        let no_rt = BusError::NoRuntime {
            iface: "can9".into(),
        };
        assert_eq!(ToolError::from(no_rt).exit_code(), 1);
        let timeout = OdriveError::Timeout {
            node: 3,
            what: "Get_Heartbeat",
            timeout: std::time::Duration::from_millis(100),
        };
        assert_eq!(ToolError::from(timeout).exit_code(), 3);
        let unknown = OdriveError::UnknownAxis { node: 3 };
        assert_eq!(ToolError::from(unknown).exit_code(), 1);
        let key_io = KeyError::Io {
            path: "/nonexistent.key".into(),
            source: std::io::Error::from(ErrorKind::NotFound),
        };
        assert_eq!(ToolError::from(key_io).exit_code(), 3);
        let bad_target = OperatorLinkError::Connect {
            target: "nowhere".into(),
            source: std::io::Error::from(ErrorKind::InvalidInput),
        };
        assert_eq!(ToolError::from(bad_target).exit_code(), 2);
        let refused = OperatorLinkError::Send {
            target: "127.0.0.1:9".into(),
            source: std::io::Error::from(ErrorKind::ConnectionRefused),
        };
        assert_eq!(ToolError::from(refused).exit_code(), 3);
        assert_eq!(ToolError::StdoutClosed.exit_code(), 0);
    }
}
