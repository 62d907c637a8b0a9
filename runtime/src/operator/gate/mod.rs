//! The receiver's checks on every datagram, each drop counted by its reason.
//!
//! Order, and why:
//! 1. length and header: a few byte compares, no state; random junk ends here;
//! 2. HMAC-SHA256 tag, compared in constant time: two SHA-256 blocks (the key's pads are hashed
//!    once, see [`LinkKey`]), a few hundred nanoseconds, less than the kernel spends delivering
//!    the datagram, so checking it for every datagram costs a flood nothing it cannot already
//!    cost; from here on only datagrams signed with the key remain;
//! 3. content (reserved bits, finite numbers);
//! 4. sequence number: above the last accepted one (replays of captured datagrams end here,
//!    whatever address they come from) and at most `seq_window` above it (one signed datagram
//!    cannot lock the link); see `sequence` for the resynchronisation after a silence;
//! 5. timestamp within the window around the receiver's clock;
//! 6. the control lease (`lease`): while one operator holds it, another's command is
//!    refused (its e-stop is acted on, as an e-stop only);
//! 7. per-source rate limit ([`SourceLimits`]): a token of the source address's own bucket.
//!
//! The sequence is per operator (`operators`): a version 1 datagram is the anonymous
//! operator 0, a version 2 datagram names its operator. The gate is transport-agnostic: the UDP
//! receiver and the fleet's Zenoh subscriber call the same gate (through one
//! [`OperatorInlet`](super::OperatorInlet)), a source being an address or a fleet operator id.
//!
//! The rate limit comes last so that only a datagram that would be acted on spends a token:
//! junk, forgeries and replays (even replays sent from the operator's own, spoofed, address)
//! never touch the operator's budget, and a flood from any number of senders without the key
//! cannot starve it. The limit then bounds what a key holder can do (a runaway client changes
//! the command at most `rate_hz` times a second per address), and per source so one such
//! client does not spend another's budget. A rate-limited datagram does not advance the
//! sequence.
//!
//! Only a datagram passing all seven is returned; nothing else is ever acted on. The gate does
//! no I/O and allocates nothing.

mod lease;
mod operators;
mod sequence;

use core::fmt;
use core::sync::atomic::{AtomicU64, Ordering};

use super::datagram::{
    BODY_LEN, Commands, DATAGRAM_LEN, Envelope, LeaseRequest, MalformedError, OperatorCommand,
    OperatorIntent, check_header, decode_body_as,
};
use super::key::LinkKey;
use super::sources::{SourceId, SourceLimits};
use lease::{Lease, LeaseVerdict};
pub use operators::OPERATOR_SLOTS;
use operators::OperatorSequences;
use sequence::{Refusal, Verdict};

/// The default control lease timeout, s (the built-in deadman timeout).
pub const DEFAULT_LEASE_TIMEOUT_S: f64 = 0.5;

/// The default `[operator] seq_window`: the largest forward jump of the sequence number from one
/// accepted datagram to the next. The teleop client numbers its datagrams by its clock in µs, so
/// this is one second of that clock: above the default replay horizon (`max_age_ms +
/// max_future_ms` = 700 ms), past which the sequence resynchronises anyway.
pub const DEFAULT_SEQ_WINDOW: u64 = 1_000_000;

/// The receiver's limits (from the `[operator]` config section).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateSettings {
    /// Authenticated datagrams per second accepted from one source address, on average.
    pub rate_hz: f64,
    /// Authenticated datagrams accepted at once from one source address.
    pub burst: u32,
    /// Oldest accepted timestamp, µs before the receiver's clock.
    pub max_age_us: u64,
    /// Newest accepted timestamp, µs after the receiver's clock.
    pub max_future_us: u64,
    /// Largest accepted jump of the sequence number above the last accepted one.
    pub seq_window: u64,
}

/// Why a datagram was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// Authentic and new, but its source is over its rate limit.
    RateLimited,
    /// Wrong size or content.
    Malformed(MalformedError),
    /// The HMAC tag does not match: wrong key or altered bytes.
    Forged,
    /// The sequence number is not above the last accepted one.
    Replayed {
        /// The datagram's sequence number.
        seq: u64,
        /// The last accepted sequence number.
        last: u64,
    },
    /// The sequence number is more than the window above the last accepted one.
    SequenceJump {
        /// The datagram's sequence number.
        seq: u64,
        /// The last accepted sequence number.
        last: u64,
        /// The configured window.
        window: u64,
    },
    /// The timestamp is outside the window.
    Stale {
        /// Receiver clock minus the datagram's timestamp, µs (negative: from the future).
        age_us: i64,
    },
    /// Another operator holds the control lease (and this is no e-stop).
    LeaseHeld {
        /// The datagram's operator.
        operator: u16,
        /// The lease holder.
        holder: u16,
    },
}

impl fmt::Display for DropReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DropReason::RateLimited => f.write_str("over its source's rate limit"),
            DropReason::Malformed(e) => write!(f, "malformed: {e}"),
            DropReason::Forged => f.write_str("forged: HMAC tag mismatch"),
            DropReason::Replayed { seq, last } => {
                write!(f, "replayed: seq {seq} not above the last accepted {last}")
            }
            DropReason::SequenceJump { seq, last, window } => write!(
                f,
                "sequence jump: seq {seq} is {} above the last accepted {last}, more than \
                 operator.seq_window = {window}",
                seq.saturating_sub(*last)
            ),
            DropReason::Stale { age_us } => write!(f, "stale: timestamp {age_us} us old"),
            DropReason::LeaseHeld { operator, holder } => write!(
                f,
                "refused: operator {operator} does not hold the control lease (operator {holder} does)"
            ),
        }
    }
}

/// How many datagrams were accepted and dropped, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct LinkCounts {
    /// Accepted datagrams.
    pub accepted: u64,
    /// Accepted datagrams that restarted the sequence after the replay horizon (a client
    /// restart; included in `accepted`).
    pub resynced: u64,
    /// Dropped by their source's rate limit (authentic and new).
    pub rate_limited: u64,
    /// Dropped for size or content.
    pub malformed: u64,
    /// Dropped for a bad HMAC tag.
    pub forged: u64,
    /// Dropped for a sequence number not increasing.
    pub replayed: u64,
    /// Dropped for a sequence number more than the window above the last accepted one.
    pub seq_jump: u64,
    /// Dropped for a timestamp outside the window.
    pub stale: u64,
    /// Dropped by the kernel before the receiver saw them (the socket's receive buffer was
    /// full), as the kernel reported it with the newest datagram received (`SO_RXQ_OVFL`).
    pub kernel_dropped: u64,
    /// Refused: another operator held the control lease.
    pub lease_refused: u64,
}

impl LinkCounts {
    /// All dropped datagrams, the kernel's drops included.
    pub fn dropped(&self) -> u64 {
        self.rate_limited
            + self.malformed
            + self.forged
            + self.replayed
            + self.seq_jump
            + self.stale
            + self.kernel_dropped
            + self.lease_refused
    }
}

/// The link's counts, shared between the thread that checks datagrams and its readers
/// (atomics: no lock).
#[derive(Debug, Default)]
pub struct SharedLinkCounts([AtomicU64; 10]);

impl SharedLinkCounts {
    /// Store `c`.
    pub fn store(&self, c: &LinkCounts) {
        let values = [
            c.accepted,
            c.resynced,
            c.rate_limited,
            c.malformed,
            c.forged,
            c.replayed,
            c.seq_jump,
            c.stale,
            c.kernel_dropped,
            c.lease_refused,
        ];
        for (slot, v) in self.0.iter().zip(values) {
            slot.store(v, Ordering::Relaxed);
        }
    }

    /// The counts stored last.
    pub fn load(&self) -> LinkCounts {
        let [a, y, r, m, f, p, j, s, k, l] = &self.0;
        LinkCounts {
            accepted: a.load(Ordering::Relaxed),
            resynced: y.load(Ordering::Relaxed),
            rate_limited: r.load(Ordering::Relaxed),
            malformed: m.load(Ordering::Relaxed),
            forged: f.load(Ordering::Relaxed),
            replayed: p.load(Ordering::Relaxed),
            seq_jump: j.load(Ordering::Relaxed),
            stale: s.load(Ordering::Relaxed),
            kernel_dropped: k.load(Ordering::Relaxed),
            lease_refused: l.load(Ordering::Relaxed),
        }
    }
}

/// The receiver's state: key, sequences, lease, per-source rate limits, counts.
#[derive(Debug, Clone)]
pub struct OperatorGate {
    key: LinkKey,
    fleet_key: Option<LinkKey>,
    settings: GateSettings,
    sequences: OperatorSequences,
    lease: Lease,
    sources: SourceLimits,
    counts: LinkCounts,
    last_intent: OperatorIntent,
}

impl OperatorGate {
    /// A gate that has accepted nothing yet (each source's bucket starts full when the source
    /// is first seen).
    pub fn new(key: LinkKey, settings: GateSettings) -> Self {
        Self {
            key,
            fleet_key: None,
            settings,
            sequences: OperatorSequences::default(),
            lease: Lease::new(DEFAULT_LEASE_TIMEOUT_S),
            sources: SourceLimits::new(settings.rate_hz, settings.burst),
            counts: LinkCounts::default(),
            last_intent: OperatorIntent::default(),
        }
    }

    /// The gate with the control lease expiring `timeout_s` after its holder's last datagram
    /// (the machine's deadman timeout).
    pub fn with_lease_timeout_s(mut self, timeout_s: f64) -> Self {
        self.lease = Lease::new(timeout_s);
        self
    }

    /// The gate verifying datagrams of the fleet's Zenoh session ([`SourceId::Fleet`]) with
    /// `key` (the key derived for this machine, see [`LinkKey::derive`]); without one every
    /// fleet datagram is forged.
    pub fn with_fleet_key(mut self, key: LinkKey) -> Self {
        self.fleet_key = Some(key);
        self
    }

    /// Set the fleet key (see [`Self::with_fleet_key`]).
    pub fn set_fleet_key(&mut self, key: LinkKey) {
        self.fleet_key = Some(key);
    }

    /// The operator holding the control lease at `now_s` (the monotonic clock of
    /// [`Self::check`]), `None` when it is free.
    pub fn lease_holder(&self, now_s: f64) -> Option<u16> {
        self.lease.holder(now_s)
    }

    /// Leases that expired so far because their holder fell silent.
    pub fn leases_expired(&self) -> u64 {
        self.lease.expired()
    }

    /// The counts so far.
    pub fn counts(&self) -> LinkCounts {
        self.counts
    }

    /// The per-source rate limits (how many sources are tracked, evictions).
    pub fn sources(&self) -> &SourceLimits {
        &self.sources
    }

    /// Record the kernel's count of datagrams it dropped for this socket so far.
    pub fn note_kernel_drops(&mut self, total: u64) {
        self.counts.kernel_dropped = self.counts.kernel_dropped.max(total);
    }

    /// Check one datagram from `source` received at `now_s` (monotonic, for the rate limit)
    /// and `now_unix_us` (wall clock, for the timestamp window). Counts the outcome.
    ///
    /// A non-holder's e-stop comes back as an e-stop only: no motion, no reset, no enable, the
    /// lift target of the last accepted command.
    pub fn check(
        &mut self,
        datagram: &[u8],
        source: impl Into<SourceId>,
        now_s: f64,
        now_unix_us: u64,
    ) -> Result<OperatorCommand, DropReason> {
        let result = self.check_uncounted(datagram, source.into(), now_s, now_unix_us);
        let c = &mut self.counts;
        let result = result.map(|(cmd, envelope, verdict, lease)| {
            let mut sequence = self.sequences.get(envelope.operator);
            sequence.accept(cmd.seq, cmd.timestamp_us, verdict);
            self.sequences.put(envelope.operator, sequence, now_s);
            if verdict == Verdict::Resync {
                c.resynced = c.resynced.saturating_add(1);
            }
            match lease {
                LeaseVerdict::Command => {
                    self.lease.accept(envelope.operator, envelope.lease, now_s);
                    self.last_intent = cmd.intent;
                    cmd
                }
                LeaseVerdict::EstopOnly => OperatorCommand {
                    intent: OperatorIntent {
                        vx_m_s: 0.0,
                        vy_m_s: 0.0,
                        w_rad_s: 0.0,
                        lift_target_mm: self.last_intent.lift_target_mm,
                        commands: Commands {
                            estop: true,
                            reset: false,
                            enable: false,
                        },
                    },
                    ..cmd
                },
            }
        });
        let slot = match result {
            Ok(_) => &mut c.accepted,
            Err(DropReason::RateLimited) => &mut c.rate_limited,
            Err(DropReason::Malformed(_)) => &mut c.malformed,
            Err(DropReason::Forged) => &mut c.forged,
            Err(DropReason::Replayed { .. }) => &mut c.replayed,
            Err(DropReason::SequenceJump { .. }) => &mut c.seq_jump,
            Err(DropReason::Stale { .. }) => &mut c.stale,
            Err(DropReason::LeaseHeld { .. }) => &mut c.lease_refused,
        };
        *slot = slot.saturating_add(1);
        result
    }

    fn check_uncounted(
        &mut self,
        datagram: &[u8],
        source: SourceId,
        now_s: f64,
        now_unix_us: u64,
    ) -> Result<(OperatorCommand, Envelope, Verdict, LeaseVerdict), DropReason> {
        check_header(datagram).map_err(DropReason::Malformed)?;
        let (Some(body), Some(tag)) = (
            datagram.get(..BODY_LEN),
            datagram.get(BODY_LEN..DATAGRAM_LEN),
        ) else {
            return Err(DropReason::Malformed(MalformedError::Length(
                datagram.len(),
            )));
        };
        let mut body_bytes = [0u8; BODY_LEN];
        body_bytes.copy_from_slice(body);
        let key = match source {
            SourceId::Fleet(_) => self.fleet_key.as_ref(),
            SourceId::Ip(_) => Some(&self.key),
        };
        if !key.is_some_and(|k| k.verify(&body_bytes, tag)) {
            return Err(DropReason::Forged);
        }
        let (cmd, envelope) = decode_body_as(&body_bytes).map_err(DropReason::Malformed)?;
        let s = &self.settings;
        let verdict = self
            .sequences
            .get(envelope.operator)
            .check(
                cmd.seq,
                cmd.timestamp_us,
                now_unix_us,
                s.seq_window,
                s.max_age_us,
            )
            .map_err(|refusal| match refusal {
                Refusal::Replayed { last } => DropReason::Replayed { seq: cmd.seq, last },
                Refusal::Jump { last } => DropReason::SequenceJump {
                    seq: cmd.seq,
                    last,
                    window: s.seq_window,
                },
            })?;
        let age_us = i128::from(now_unix_us) - i128::from(cmd.timestamp_us);
        if age_us > i128::from(s.max_age_us) || -age_us > i128::from(s.max_future_us) {
            let age_us =
                i64::try_from(age_us).unwrap_or(if age_us > 0 { i64::MAX } else { i64::MIN });
            return Err(DropReason::Stale { age_us });
        }
        let operator = envelope.operator;
        let lease = self
            .lease
            .judge(operator, cmd.intent.commands.estop, now_s)
            .map_err(|holder| DropReason::LeaseHeld { operator, holder })?;
        if !self.sources.try_take(source, now_s) {
            return Err(DropReason::RateLimited);
        }
        Ok((cmd, envelope, verdict, lease))
    }

    /// The newest sequence number accepted of any operator.
    pub fn last_seq(&self) -> Option<u64> {
        self.sequences.last()
    }
}

#[cfg(test)]
mod tests;
