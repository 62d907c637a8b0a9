//! The operator's side of the datagram, whatever carries it: the key, the sequence numbering
//! and who signs (the UDP sender and the fleet's Zenoh client share it).

use super::datagram::{DATAGRAM_LEN, Envelope, LeaseRequest, OperatorCommand, OperatorIntent};
use super::key::LinkKey;
use super::udp::unix_time_us;

/// Signs operator datagrams with a key, numbering them.
#[derive(Debug, Clone)]
pub struct OperatorSigner {
    key: LinkKey,
    seq: u64,
    operator: u16,
}

impl OperatorSigner {
    /// A signer with `key` for `operator` (0: anonymous, version 1 datagrams; otherwise
    /// version 2 datagrams naming it).
    pub fn new(key: LinkKey, operator: u16) -> Self {
        Self {
            key,
            seq: 0,
            operator,
        }
    }

    /// The operator this signer names.
    pub fn operator(&self) -> u16 {
        self.operator
    }

    /// Sign as `operator` from now on.
    pub fn set_operator(&mut self, operator: u16) {
        self.operator = operator;
    }

    /// The next signed datagram of `intent` asking `lease`, and its sequence number.
    ///
    /// The sequence number is the current UNIX time in µs (or one above the previous one when
    /// signed within the same µs), so a client restarted within the receiver's replay horizon
    /// continues above the numbers already accepted, jumping by the length of its pause (within
    /// `operator.seq_window`); after a longer pause the receiver resynchronises on it.
    pub fn sign(
        &mut self,
        intent: &OperatorIntent,
        lease: LeaseRequest,
    ) -> (u64, [u8; DATAGRAM_LEN]) {
        let now_us = unix_time_us();
        self.seq = self.seq.saturating_add(1).max(now_us);
        let cmd = OperatorCommand {
            seq: self.seq,
            timestamp_us: now_us,
            intent: *intent,
        };
        let envelope = Envelope {
            operator: self.operator,
            lease,
        };
        (self.seq, self.key.seal_as(&cmd, envelope))
    }
}
