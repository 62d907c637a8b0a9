//! What configuration access can fail with.

use drivebus_protocol::odrive::ascii::BuildError;
use drivebus_protocol::odrive::can::Dialect;
use drivebus_protocol::odrive::config::ValueError;
use thiserror::Error;

use crate::odrive::ascii::AsciiError;
use crate::odrive::error::OdriveError;

/// Everything reading, writing, saving, backing up or restoring a configuration can fail with.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The device (ASCII) or the endpoint table (CAN) has no such property.
    #[error("{path}: no such property on the device ({why})")]
    NoSuchPath {
        /// The path asked for.
        path: String,
        /// Who said so.
        why: String,
    },
    /// The path names a function or an object, not a value.
    #[error("{path}: not a value property (type '{ty}' in the endpoint table)")]
    NotAValue {
        /// The path.
        path: String,
        /// The table's type text.
        ty: String,
    },
    /// A value refused for the property's type.
    #[error("{path}: {source}")]
    BadValue {
        /// The path.
        path: String,
        /// What is wrong with the value.
        source: ValueError,
    },
    /// A path with characters the ASCII protocol cannot carry.
    #[error("{path}: {source}")]
    BadPath {
        /// The path.
        path: String,
        /// What is wrong.
        source: BuildError,
    },
    /// The endpoint table could not be read as odrivetool's flat endpoints JSON.
    #[error("endpoint table {file}: {what}")]
    EndpointTable {
        /// The file.
        file: String,
        /// What is wrong.
        what: String,
    },
    /// The endpoint table belongs to another firmware or hardware version than the device's.
    #[error(
        "endpoint table {file} is for {what} {table}, the device reports {device}: use the flat_endpoints.json of the device's firmware"
    )]
    VersionMismatch {
        /// The file.
        file: String,
        /// `firmware` or `hardware`.
        what: &'static str,
        /// The table's version.
        table: String,
        /// The device's version.
        device: String,
    },
    /// A backup file that is not valid JSON or not a drivebus ODrive backup.
    #[error("backup {file}: {what}")]
    Backup {
        /// The file.
        file: String,
        /// What is wrong.
        what: String,
    },
    /// A backup taken from another device.
    #[error(
        "backup {file} was taken from the device with serial number {file_serial}, this device is {device_serial}; nothing written"
    )]
    OtherDevice {
        /// The file.
        file: String,
        /// Serial number in the file.
        file_serial: String,
        /// The device's serial number.
        device_serial: String,
    },
    /// A backup of the other firmware generation.
    #[error(
        "backup {file} is of firmware {file_dialect}, the device speaks {device}; nothing written"
    )]
    OtherDialect {
        /// The file.
        file: String,
        /// The file's dialect.
        file_dialect: String,
        /// The device's dialect.
        device: Dialect,
    },
    /// Configuration over CAN needs an endpoint table.
    #[error(
        "configuration over CAN needs the device's endpoint table (--endpoints flat_endpoints.json)"
    )]
    NeedsEndpointTable,
    /// The operation does not exist on this transport or dialect.
    #[error("{what} is not possible on firmware {dialect} over {transport}{hint}")]
    Unsupported {
        /// The operation.
        what: &'static str,
        /// The dialect.
        dialect: Dialect,
        /// `CAN` or `ASCII`.
        transport: &'static str,
        /// What to do instead (with a leading separator), or empty.
        hint: &'static str,
    },
    /// 0.5 does not save while a motor is armed (docs/odrive.md §7 `ss`).
    #[error(
        "axis{axis} is in state {state}: firmware 0.5 does not save while a motor is armed; set every axis to IDLE first"
    )]
    ArmedWhileSaving {
        /// The armed axis.
        axis: u8,
        /// Its state name.
        state: String,
    },
    /// A value read back differs from the one written.
    #[error("{path}: wrote {written}, read back {read}")]
    Mismatch {
        /// The path.
        path: String,
        /// Written.
        written: String,
        /// Read back.
        read: String,
    },
    /// A restore stopped midway: what was written before the failure.
    #[error(
        "restore interrupted at {at}: {source}; written and verified ({verified_count}): {verified}; written but not verified: {unverified}; not written ({left_count}): {left}"
    )]
    Interrupted {
        /// The path being handled when it failed.
        at: String,
        /// Number of values written and read back.
        verified_count: usize,
        /// Their paths, comma separated (`none` when empty).
        verified: String,
        /// The path sent but not read back (`none` when the write itself failed).
        unverified: String,
        /// Number of values not written.
        left_count: usize,
        /// Their paths, comma separated.
        left: String,
        /// The failure.
        source: Box<ConfigError>,
    },
    /// A failure of the ASCII link.
    #[error(transparent)]
    Ascii(#[from] AsciiError),
    /// A failure of the CAN driver.
    #[error(transparent)]
    Can(#[from] OdriveError),
}

impl ConfigError {
    /// Whether the failure is the link's or the device's silence (I/O) rather than a refusal.
    pub fn is_io(&self) -> bool {
        match self {
            ConfigError::Ascii(
                AsciiError::Io(_) | AsciiError::Closed { .. } | AsciiError::Timeout { .. },
            )
            | ConfigError::Can(OdriveError::Bus(_) | OdriveError::Timeout { .. }) => true,
            ConfigError::Interrupted { source, .. } => source.is_io(),
            _ => false,
        }
    }

    /// Whether the failure is input refused before anything was written (bad usage).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            ConfigError::NoSuchPath { .. }
                | ConfigError::NotAValue { .. }
                | ConfigError::BadValue { .. }
                | ConfigError::BadPath { .. }
                | ConfigError::EndpointTable { .. }
                | ConfigError::VersionMismatch { .. }
                | ConfigError::Backup { .. }
                | ConfigError::OtherDevice { .. }
                | ConfigError::OtherDialect { .. }
                | ConfigError::NeedsEndpointTable
                | ConfigError::Unsupported { .. }
        )
    }
}
