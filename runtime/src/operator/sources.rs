//! Per-source rate limits: one token bucket per source address, in a table of fixed capacity.
//!
//! The gate asks this table only about datagrams that already passed every other check (signed
//! with the key, well-formed, new, fresh), so nobody without the key can insert an entry, spend a
//! token or evict anyone. The table never grows: it holds [`SOURCE_SLOTS`] sources; a new source
//! when it is full takes the slot of the source seen least recently (LRU eviction), with a full
//! bucket. The operator's own slot can therefore only be evicted by authenticated traffic from
//! [`SOURCE_SLOTS`] other addresses more recent than its last datagram, i.e. by key holders; the
//! evicted source starts again with a full bucket when it comes back.
//!
//! A source is an IP address, not an address and port: a client that restarts (new port) keeps
//! its budget, and a key holder cannot multiply its budget by opening more sockets.

use std::net::IpAddr;

use super::rate_limit::TokenBucket;

/// Where authenticated traffic comes from, as the rate limit sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SourceId {
    /// A UDP datagram's source address.
    Ip(IpAddr),
    /// A command over the fleet's Zenoh session, by the operator id it names (Zenoh hands a
    /// subscriber no sender address; a key holder can name other ids, as it can send from
    /// other addresses over UDP).
    Fleet(u16),
}

impl From<IpAddr> for SourceId {
    fn from(ip: IpAddr) -> Self {
        SourceId::Ip(ip)
    }
}

/// How many sources the table tracks at once (a fixed 32-entry array, about 2 KiB).
pub const SOURCE_SLOTS: usize = 32;

/// One tracked source.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Slot {
    source: SourceId,
    bucket: TokenBucket,
    last_seen_s: f64,
}

/// The per-source token buckets of authenticated traffic.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceLimits {
    rate_hz: f64,
    burst: u32,
    slots: [Option<Slot>; SOURCE_SLOTS],
    evictions: u64,
}

impl SourceLimits {
    /// An empty table; each source gets `rate_hz` datagrams per second, `burst` at once.
    pub fn new(rate_hz: f64, burst: u32) -> Self {
        Self {
            rate_hz,
            burst,
            slots: [None; SOURCE_SLOTS],
            evictions: 0,
        }
    }

    /// Take one token of `source` at `now_s` (monotonic seconds); false when its bucket is
    /// empty. A source not in the table gets a slot (a free one, else the least recently seen).
    pub fn try_take(&mut self, source: impl Into<SourceId>, now_s: f64) -> bool {
        let source = source.into();
        let index = match self.find(source) {
            Some(i) => i,
            None => self.admit(source, now_s),
        };
        let Some(slot) = self.slots.get_mut(index).and_then(Option::as_mut) else {
            return false; // unreachable: find/admit return a filled slot
        };
        slot.last_seen_s = slot.last_seen_s.max(now_s);
        slot.bucket.try_take(now_s)
    }

    /// Sources tracked now (at most [`SOURCE_SLOTS`]).
    pub fn len(&self) -> usize {
        self.slots.iter().flatten().count()
    }

    /// Whether no source is tracked.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether `source` has a slot.
    pub fn tracks(&self, source: impl Into<SourceId>) -> bool {
        self.find(source.into()).is_some()
    }

    /// Sources evicted so far to make room for a new one.
    pub fn evictions(&self) -> u64 {
        self.evictions
    }

    fn find(&self, source: SourceId) -> Option<usize> {
        self.slots
            .iter()
            .position(|s| s.is_some_and(|s| s.source == source))
    }

    /// Put `source` in a free slot, or in the least recently seen one's; returns the index.
    fn admit(&mut self, source: SourceId, now_s: f64) -> usize {
        let free = self.slots.iter().position(Option::is_none);
        let index = free.unwrap_or_else(|| {
            self.evictions = self.evictions.saturating_add(1);
            self.slots
                .iter()
                .enumerate()
                .min_by(|(_, a), (_, b)| {
                    let seen = |s: &Option<Slot>| s.map_or(f64::NEG_INFINITY, |s| s.last_seen_s);
                    seen(a).total_cmp(&seen(b))
                })
                .map_or(0, |(i, _)| i)
        });
        if let Some(slot) = self.slots.get_mut(index) {
            *slot = Some(Slot {
                source,
                bucket: TokenBucket::new(self.rate_hz, self.burst, now_s),
                last_seen_s: now_s,
            });
        }
        index
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::{Ipv4Addr, Ipv6Addr};

    fn v4(last: u8) -> IpAddr {
        IpAddr::V4(Ipv4Addr::new(10, 0, 0, last))
    }

    #[test]
    fn each_source_has_its_own_bucket() {
        let mut t = SourceLimits::new(10.0, 3);
        let a: usize = (0..10).filter(|_| t.try_take(v4(1), 0.0)).count();
        assert_eq!(a, 3, "source 1: its burst");
        let b: usize = (0..10).filter(|_| t.try_take(v4(2), 0.0)).count();
        assert_eq!(b, 3, "source 2 is not charged for source 1");
        assert!(!t.try_take(v4(1), 0.05), "half a token earned");
        assert!(t.try_take(v4(1), 0.1), "one token after 0.1 s at 10/s");
        assert_eq!(t.len(), 2);
    }

    #[test]
    fn the_table_never_grows_past_its_capacity_and_evicts_the_least_recently_seen() {
        let mut t = SourceLimits::new(1000.0, 5);
        let operator = IpAddr::V6(Ipv6Addr::LOCALHOST);
        assert!(t.try_take(operator, 0.0));
        for i in 0..10_000u32 {
            let [_, _, hi, lo] = i.to_be_bytes();
            let now_s = f64::from(i) * 1e-3;
            let source = IpAddr::V4(Ipv4Addr::new(10, 1, hi, lo));
            assert!(
                t.try_take(source, now_s),
                "a new source starts with a full bucket"
            );
            assert!(t.len() <= SOURCE_SLOTS);
            // the operator keeps sending every 8th step and so is never the least recent
            if i % 8 == 0 {
                assert!(t.try_take(operator, now_s), "operator at step {i}");
            }
        }
        assert_eq!(t.len(), SOURCE_SLOTS);
        assert!(
            t.tracks(operator),
            "a source seen recently is never evicted"
        );
        assert_eq!(t.evictions(), 10_000 + 1 - SOURCE_SLOTS as u64);
    }

    #[test]
    fn an_evicted_source_comes_back_with_a_full_bucket() {
        let mut t = SourceLimits::new(1.0, 2);
        assert!(t.try_take(v4(0), 0.0));
        assert!(t.try_take(v4(0), 0.0));
        assert!(!t.try_take(v4(0), 0.0), "source 0 spent its burst");
        for i in 1..=SOURCE_SLOTS as u8 {
            assert!(t.try_take(v4(i), 1e-3 * f64::from(i)));
        }
        assert!(
            !t.tracks(v4(0)),
            "the least recently seen source was evicted"
        );
        assert!(t.tracks(v4(1)));
        assert!(t.try_take(v4(0), 0.1), "back with a full bucket");
        assert!(!t.tracks(v4(1)), "now source 1 was the least recent");
    }
}
