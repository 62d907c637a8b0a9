//! What can go wrong on the fleet's side.

use std::path::PathBuf;

use thiserror::Error;

use super::names::NameError;

/// Failures of the fleet link.
#[derive(Debug, Error)]
pub enum FleetError {
    /// A fleet or machine name is not one key expression chunk.
    #[error("fleet: {0}")]
    Name(#[from] NameError),
    /// The Zenoh config file could not be read or parsed.
    #[error("fleet: Zenoh config {path}: {reason}", path = path.display())]
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// Zenoh's message.
        reason: String,
    },
    /// An endpoint or setting was refused by Zenoh.
    #[error("fleet: Zenoh setting {key} = {value}: {reason}")]
    Setting {
        /// The config key.
        key: String,
        /// The value given.
        value: String,
        /// Zenoh's message.
        reason: String,
    },
    /// The session could not be opened (e.g. a listen endpoint taken).
    #[error("fleet: cannot open the Zenoh session: {0}")]
    Open(String),
    /// A publisher, subscriber, queryable or token could not be declared.
    #[error("fleet: cannot declare the {what} on {key}: {reason}")]
    Declare {
        /// What (`publisher`, `subscriber`, `queryable`, `liveliness token`).
        what: &'static str,
        /// The key expression.
        key: String,
        /// Zenoh's message.
        reason: String,
    },
    /// A put or a query failed.
    #[error("fleet: {what} on {key} failed: {reason}")]
    Io {
        /// What was done.
        what: &'static str,
        /// The key expression.
        key: String,
        /// Zenoh's message.
        reason: String,
    },
    /// Another machine of the same name is present in the fleet.
    #[error(
        "fleet: machine {machine:?} is already present in fleet {fleet:?} ({first}); \
         give this one another --machine"
    )]
    Duplicate {
        /// The fleet.
        fleet: String,
        /// The machine name.
        machine: String,
        /// What the first one says of itself (its info, or its Zenoh id).
        first: String,
    },
    /// The fleet key could not be derived (a key of all zero bytes came out).
    #[error("fleet: the command key derived for {0} is all zeros; use another operator key")]
    DerivedKey(String),
}
