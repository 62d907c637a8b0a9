//! The one way into the machine's mailbox: one [`OperatorGate`] and one [`Mailbox`] shared by
//! every transport of the operator link (the UDP receiver, the fleet's Zenoh subscriber, the
//! in-process link of simulated time). Each datagram is checked and, when it passes, published
//! under the same lock, so the counts, the sequences and the lease are one whatever the
//! transport. The lock is held by the transports' threads only, never by the cycle, which
//! reads the lock-free mailbox.

use std::sync::atomic::{AtomicI64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Instant;

use super::datagram::OperatorCommand;
use super::gate::{DropReason, LinkCounts, OperatorGate, SharedLinkCounts};
use super::mailbox::Mailbox;
use super::sources::SourceId;
use super::udp::unix_time_us;

#[derive(Debug)]
struct Inner {
    gate: OperatorGate,
    published_seq: u64,
    resynced: u64,
}

/// The gate and the mailbox of one machine, shared by its transports.
#[derive(Debug)]
pub struct OperatorInlet {
    inner: Mutex<Inner>,
    mailbox: Arc<Mailbox>,
    counts: Arc<SharedLinkCounts>,
    epoch: Instant,
    last_age_us: AtomicI64,
}

impl OperatorInlet {
    /// An inlet checking with `gate` (its monotonic clock starts now).
    pub fn new(gate: OperatorGate) -> Arc<Self> {
        Arc::new(Self {
            inner: Mutex::new(Inner {
                gate,
                published_seq: 0,
                resynced: 0,
            }),
            mailbox: Arc::new(Mailbox::new()),
            counts: Arc::new(SharedLinkCounts::default()),
            epoch: Instant::now(),
            last_age_us: AtomicI64::new(i64::MIN),
        })
    }

    /// Seconds since the inlet was made: the monotonic clock of [`Self::deliver_now`].
    pub fn now_s(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// Check `datagram` from `source` on the real clocks and publish it when it passes.
    pub fn deliver_now(
        &self,
        datagram: &[u8],
        source: SourceId,
    ) -> Result<OperatorCommand, DropReason> {
        self.deliver(datagram, source, self.now_s(), unix_time_us())
    }

    /// Check `datagram` from `source` at `now_s` (monotonic) and `now_unix_us` (wall clock);
    /// when it passes, publish it to the mailbox under a sequence number above every one
    /// published before (operators number their datagrams each on their own, the cycle takes
    /// a command when its number is new). Drops are logged sparsely.
    pub fn deliver(
        &self,
        datagram: &[u8],
        source: SourceId,
        now_s: f64,
        now_unix_us: u64,
    ) -> Result<OperatorCommand, DropReason> {
        let mut inner = self.inner.lock().unwrap_or_else(PoisonError::into_inner);
        let result = inner.gate.check(datagram, source, now_s, now_unix_us);
        let counts = inner.gate.counts();
        match &result {
            Ok(cmd) => {
                let seq = cmd.seq.max(inner.published_seq.saturating_add(1));
                inner.published_seq = seq;
                self.mailbox.publish(&OperatorCommand { seq, ..*cmd });
                let age_us = i128::from(now_unix_us) - i128::from(cmd.timestamp_us);
                let age_us = i64::try_from(age_us).unwrap_or(i64::MAX);
                self.last_age_us.store(age_us, Ordering::Relaxed);
                if counts.resynced != inner.resynced {
                    inner.resynced = counts.resynced;
                    tracing::info!(
                        seq = cmd.seq,
                        ?source,
                        "operator link: sequence restarted after a silence longer than \
                         operator.max_age_ms (a client restart)"
                    );
                }
            }
            Err(reason) => log_drop(reason, &counts),
        }
        self.counts.store(&counts);
        result
    }

    /// How old the newest accepted command was when it reached the mailbox, µs (this
    /// machine's wall clock minus the datagram's timestamp: publish to mailbox when the
    /// operator runs on the same clock); `None` before the first.
    pub fn last_command_age_us(&self) -> Option<i64> {
        Some(self.last_age_us.load(Ordering::Relaxed)).filter(|&a| a != i64::MIN)
    }

    /// Record the kernel's count of UDP datagrams it dropped so far.
    pub fn note_kernel_drops(&self, total: u64) {
        let mut inner = self.inner.lock().unwrap_or_else(PoisonError::into_inner);
        inner.gate.note_kernel_drops(total);
        self.counts.store(&inner.gate.counts());
    }

    /// The mailbox the cycle reads.
    pub fn mailbox(&self) -> Arc<Mailbox> {
        Arc::clone(&self.mailbox)
    }

    /// The counts, shareable without the lock.
    pub fn shared_counts(&self) -> Arc<SharedLinkCounts> {
        Arc::clone(&self.counts)
    }

    /// The counts so far.
    pub fn counts(&self) -> LinkCounts {
        self.counts.load()
    }

    /// The operator holding the control lease now (on the clock of [`Self::deliver_now`]).
    pub fn lease_holder(&self) -> Option<u16> {
        self.lease_holder_at(self.now_s())
    }

    /// The operator holding the control lease at `now_s`.
    pub fn lease_holder_at(&self, now_s: f64) -> Option<u16> {
        let inner = self.inner.lock().unwrap_or_else(PoisonError::into_inner);
        inner.gate.lease_holder(now_s)
    }

    /// Verify the fleet's datagrams with `key` from now on (see
    /// [`OperatorGate::with_fleet_key`]).
    pub fn set_fleet_key(&self, key: super::key::LinkKey) {
        let mut inner = self.inner.lock().unwrap_or_else(PoisonError::into_inner);
        inner.gate.set_fleet_key(key);
    }

    /// Leases that expired so far.
    pub fn leases_expired(&self) -> u64 {
        let inner = self.inner.lock().unwrap_or_else(PoisonError::into_inner);
        inner.gate.leases_expired()
    }
}

/// Log drops sparsely (the 1st, 2nd, 4th, 8th ... of the gate's drops) so a flood cannot flood
/// the log.
fn log_drop(reason: &DropReason, counts: &LinkCounts) {
    let dropped = counts.dropped() - counts.kernel_dropped;
    if dropped.is_power_of_two() {
        tracing::warn!(%reason, dropped, "operator datagram dropped");
    }
}
