//! ODrive configuration by property path (docs/odrive.md §11): over ASCII for any firmware
//! ([`AsciiConfig`]), over CAN for 0.6 through endpoint access with the device's
//! [`EndpointTable`] ([`CanConfig`]); get, checked set, save, erase, [`Backup`] and restore
//! ([`ops`]) on either.

pub mod access;
pub mod backup;
pub mod endpoints;
pub mod error;
pub mod ops;

pub use access::{AsciiConfig, CanConfig, ConfigAccess};
pub use backup::Backup;
pub use endpoints::{Endpoint, EndpointTable};
pub use error::ConfigError;
pub use ops::{BackupOutcome, Got, Mismatch, RestoreReport, SetOutcome};
