//! The control lease: one named operator controls the machine at a time (docs/safety.md).
//!
//! - Nobody holds it: every authenticated command is acted on (an anonymous version 1 client,
//!   `drivebus teleop` over UDP or a mission, drives a free machine as before the lease).
//! - An operator takes it with a signed request naming it (a version 2 datagram with the take
//!   bit) while it is free, expired or already its own; every command of its holder renews it.
//! - While it is held, the commands of every other operator are refused and counted, except
//!   an e-stop: an authenticated e-stop is always acted on, whoever sends it (as an e-stop only:
//!   no motion, no reset, no enable of the non-holder reaches the machine).
//! - Its holder releases it with the release bit; or it expires when the holder has sent
//!   nothing for the lease timeout, the deadman timeout: by then the deadman has already
//!   stopped the machine, and another operator may take it.

/// The lease holder and when it was last heard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Lease {
    holder: Option<(u16, f64)>,
    timeout_s: f64,
    expired: u64,
}

/// What the lease lets a datagram do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum LeaseVerdict {
    /// Acted on as it is.
    Command,
    /// Acted on as an e-stop only (a non-holder's e-stop).
    EstopOnly,
}

impl Lease {
    /// A free lease expiring `timeout_s` after its holder's last datagram.
    pub(super) fn new(timeout_s: f64) -> Self {
        Self {
            holder: None,
            timeout_s,
            expired: 0,
        }
    }

    /// The holder at `now_s` (monotonic), `None` when free or expired.
    pub(super) fn holder(&self, now_s: f64) -> Option<u16> {
        self.holder
            .filter(|(_, last_s)| now_s - last_s <= self.timeout_s)
            .map(|(op, _)| op)
    }

    /// Leases that expired so far (their holder fell silent).
    pub(super) fn expired(&self) -> u64 {
        self.expired
    }

    /// Judge a datagram of `operator` asking `request`, with the e-stop `estop`, at `now_s`;
    /// `Err(holder)` when another operator holds the lease. Does not change the lease.
    pub(super) fn judge(
        &mut self,
        operator: u16,
        estop: bool,
        now_s: f64,
    ) -> Result<LeaseVerdict, u16> {
        self.expire(now_s);
        match self.holder {
            Some((holder, _)) if holder != operator => {
                if estop {
                    Ok(LeaseVerdict::EstopOnly)
                } else {
                    Err(holder)
                }
            }
            _ => Ok(LeaseVerdict::Command),
        }
    }

    /// Record an accepted datagram of `operator` (judged [`LeaseVerdict::Command`]) asking
    /// `request`.
    pub(super) fn accept(&mut self, operator: u16, request: super::LeaseRequest, now_s: f64) {
        use super::LeaseRequest;
        let holds = self.holder.is_some_and(|(h, _)| h == operator);
        match request {
            LeaseRequest::Take if operator != 0 => self.holder = Some((operator, now_s)),
            LeaseRequest::Release if holds => self.holder = None,
            _ if holds => self.holder = Some((operator, now_s)),
            _ => {}
        }
    }

    fn expire(&mut self, now_s: f64) {
        if self.holder.is_some() && self.holder(now_s).is_none() {
            self.holder = None;
            self.expired = self.expired.saturating_add(1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::LeaseRequest;
    use super::*;

    #[test]
    fn take_renew_release_and_expire() {
        let mut l = Lease::new(0.5);
        assert_eq!(l.judge(7, false, 0.0), Ok(LeaseVerdict::Command));
        l.accept(7, LeaseRequest::Take, 0.0);
        assert_eq!(l.holder(0.1), Some(7));
        assert_eq!(l.judge(8, false, 0.1), Err(7), "held by 7");
        assert_eq!(l.judge(0, false, 0.1), Err(7), "the anonymous operator too");
        assert_eq!(l.judge(8, true, 0.1), Ok(LeaseVerdict::EstopOnly));
        l.accept(7, LeaseRequest::None, 0.4);
        assert_eq!(l.holder(0.85), Some(7), "renewed at 0.4");
        assert_eq!(l.holder(0.95), None, "expired");
        assert_eq!(l.judge(8, false, 0.95), Ok(LeaseVerdict::Command));
        assert_eq!(l.expired(), 1);
        l.accept(8, LeaseRequest::Take, 1.0);
        l.accept(7, LeaseRequest::Release, 1.0);
        assert_eq!(l.holder(1.0), Some(8), "only the holder releases");
        l.accept(8, LeaseRequest::Release, 1.1);
        assert_eq!(l.holder(1.1), None);
        l.accept(0, LeaseRequest::Take, 1.2);
        assert_eq!(l.holder(1.2), None, "the anonymous operator cannot take it");
    }
}
