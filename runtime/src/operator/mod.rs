//! The operator link: authenticated datagrams from the remote operator, over UDP or the fleet's
//! Zenoh session (issue 7 §3, issue 16).
//!
//! - [`datagram`]: the fixed 72-byte binary layout (body velocity, lift target, commands, sequence
//!   number, timestamp, HMAC-SHA256 tag).
//! - [`key`]: the pre-shared key, from the config (hex) or a key file (a regular file, mode 0600,
//!   64 hex digits, not all zero).
//! - [`gate`]: the receiver's checks in order (size and header, HMAC, content, sequence, age,
//!   per-source rate); every dropped datagram is counted by its [`DropReason`], none is ever
//!   acted on.
//! - [`rate_limit`]: the token bucket; [`sources`]: one bucket per source address of
//!   authenticated traffic, in a fixed-capacity table.
//! - [`mailbox`]: the single-slot, lock-free hand-over of the newest valid command to the cycle.
//! - [`inlet`]: one gate and one mailbox shared by every transport (UDP, the fleet's Zenoh
//!   session, the in-process link of simulated time).
//! - [`signer`]: the sender's numbering and signing, whatever carries the datagram.
//! - [`udp`]: the receiver thread (batched receive, kernel drops counted) and the sender used by
//!   `drivebus teleop`.
//!
//! The control lease (docs/safety.md): a version 2 datagram names its operator; one named
//! operator at a time may take the lease, and then only its commands, and anyone's e-stop,
//! are acted on.
//!
//! Security model: integrity and authenticity come from the HMAC over the whole datagram with
//! a 32-byte pre-shared key; replay is stopped by the strictly increasing sequence number (per
//! receiver run) and, across receiver restarts and silences longer than the timestamp window,
//! by the timestamp window; the link is not encrypted (the commands are not secret). Nothing
//! without the key can spend the operator's rate budget: the rate limit applies to
//! authenticated, new datagrams only, per source address.

pub mod datagram;
pub mod gate;
pub mod inlet;
pub mod key;
pub mod mailbox;
pub mod rate_limit;
pub mod signer;
pub mod sources;
pub mod udp;

pub use datagram::{
    Commands, DATAGRAM_LEN, Envelope, LeaseRequest, OperatorCommand, OperatorIntent,
};
pub use gate::{
    DEFAULT_LEASE_TIMEOUT_S, DEFAULT_SEQ_WINDOW, DropReason, GateSettings, LinkCounts,
    OPERATOR_SLOTS, OperatorGate, SharedLinkCounts,
};
pub use inlet::OperatorInlet;
pub use key::{KEY_LEN, KeyError, LinkKey};
pub use mailbox::Mailbox;
pub use rate_limit::TokenBucket;
pub use signer::OperatorSigner;
pub use sources::{SOURCE_SLOTS, SourceId, SourceLimits};
pub use udp::{LinkError, OperatorReceiver, OperatorSender, unix_time_us};
