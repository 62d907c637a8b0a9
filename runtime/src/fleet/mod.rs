//! The machine on a Zenoh session, and the control room's client (issue 16, docs/fleet.md).
//!
//! A machine joins its fleet as `drivebus/{fleet}/{machine}`: a liveliness token (its
//! presence), `.../status` (JSON at the status rate), `.../events` (reliable), `.../info` (a
//! queryable), `.../vda5050/state` (the status as a VDA 5050 `state` document) and
//! `.../operator`, where the same signed datagrams as on the UDP link go into the same gate
//! and mailbox ([`crate::operator::OperatorInlet`]), signed with a key derived from the
//! operator key for that machine ([`crate::operator::LinkKey::derive`]).
//!
//! - [`names`]: fleet and machine names (one key chunk each) and the keys;
//! - [`session`]: the Zenoh session (endpoints, multicast scouting off, the link's state);
//! - [`status`]: the documents;
//! - [`machine`]: the machine's side; [`sink`]: publishing the run's status and events from
//!   the status thread;
//! - [`client`]: presence, info, status and commands for the control room.

pub mod client;
pub mod error;
pub mod machine;
pub mod names;
pub mod session;
pub mod sink;
pub mod status;

pub use client::{Commander, FleetClient, StatusSample, decode_status};
pub use error::FleetError;
pub use machine::FleetMachine;
pub use names::{MachineKeys, NameError, check_name};
pub use session::{SessionMode, SessionSettings};
pub use sink::FleetSink;
pub use status::{FleetEvent, FleetStatus, STATUS_SCHEMA};

/// A Zenoh session (a router's, or a client's for queries beside the fleet API).
pub type Session = zenoh::Session;

/// A subscription of the fleet; dropping it ends it.
pub type Subscription = zenoh::pubsub::Subscriber<()>;
