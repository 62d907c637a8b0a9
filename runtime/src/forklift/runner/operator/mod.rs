//! The operator's side of a run: the built-in missions (scripts of operator intents over the
//! run's time) and how their datagrams reach the machine's mailbox, always through an
//! [`OperatorGate`] so the HMAC check, the sequence and the counts are on the path:
//!
//! - real time: the UDP receiver ([`crate::operator::OperatorReceiver`]) and, for a mission, a
//!   real client signing datagrams and sending them over UDP ([`MissionOperator`]);
//! - simulated time: [`InProcessLink`], the same gate called in-process at simulated time with
//!   datagrams signed by the same key.

mod udp_client;

use std::net::{IpAddr, Ipv4Addr};
use std::sync::Arc;

pub use udp_client::MissionOperator;

use crate::operator::{
    Commands, DropReason, GateSettings, LinkCounts, LinkKey, Mailbox, OperatorCommand,
    OperatorGate, OperatorInlet, OperatorIntent, SharedLinkCounts, SourceId,
};

/// The teleop client's send rate, Hz (the missions send at it too).
pub const OPERATOR_RATE_HZ: f64 = 20.0;

/// The missions' send period, s.
pub const OPERATOR_PERIOD_S: f64 = 1.0 / OPERATOR_RATE_HZ;

/// What a scripted operator wants at `t_s` seconds into the run; `None` means it sends
/// nothing (a silent link).
pub type OperatorScript = Box<dyn FnMut(f64) -> Option<OperatorIntent> + Send>;

/// The rectangle drive: enable, then 2 s each forward, left, back, right at 0.3 m/s, the lift
/// held where bring-up found it (lift positions are relative to bring-up: the A/B encoder
/// inputs are incremental and no homing is done yet).
pub fn rectangle_drive(t_s: f64) -> Option<OperatorIntent> {
    let leg = (t_s / 2.0).floor();
    let (vx, vy) = match leg as i64 {
        0 => (0.3, 0.0),
        1 => (0.0, 0.3),
        2 => (-0.3, 0.0),
        3 => (0.0, -0.3),
        _ => (0.0, 0.0),
    };
    Some(OperatorIntent {
        vx_m_s: vx,
        vy_m_s: vy,
        w_rad_s: 0.0,
        lift_target_mm: 0.0,
        commands: Commands {
            estop: false,
            reset: false,
            enable: true,
        },
    })
}

/// The lift experiment's low target, mm (the twin's `LiftProfile::experiment` starts here).
pub const LIFT_LOW_MM: f32 = 10.0;

/// The lift experiment's high target, mm.
pub const LIFT_HIGH_MM: f32 = 90.0;

/// When in each lift cycle the operator asks for the high target, s.
const LIFT_UP_AT_S: f64 = 3.0;

/// When in each lift cycle the operator asks for the low target again, s: the 80 mm stroke
/// (6.9 s at 12 mm/s and 50 mm/s^2) and the twin's 4 s hold.
const LIFT_DOWN_AT_S: f64 = 14.0;

/// One lift cycle, s: the stroke down and the twin's 2 s hold.
pub const LIFT_CYCLE_S: f64 = 23.0;

/// The paper's lift experiment at full stroke, chassis still: enable, the lift to 10 mm, at 3 s
/// up to 90 mm, at 14 s down to 10 mm, again every 23 s. The machine's lift ramp moves between
/// the targets at the lift speed limit (the built-in machine's 12 mm/s, the twin's profile
/// speed) and its acceleration limit.
pub fn lift_cycle(t_s: f64) -> Option<OperatorIntent> {
    let in_cycle = t_s.rem_euclid(LIFT_CYCLE_S);
    let high = (LIFT_UP_AT_S..LIFT_DOWN_AT_S).contains(&in_cycle);
    rectangle_drive(t_s).map(|i| OperatorIntent {
        vx_m_s: 0.0,
        vy_m_s: 0.0,
        lift_target_mm: if high { LIFT_HIGH_MM } else { LIFT_LOW_MM },
        ..i
    })
}

/// The rectangle drive and the lift cycle at once.
pub fn drive_and_lift(t_s: f64) -> Option<OperatorIntent> {
    let lift = lift_cycle(t_s)?;
    rectangle_drive(t_s).map(|i| OperatorIntent {
        lift_target_mm: lift.lift_target_mm,
        ..i
    })
}

/// The operator link on simulated time: datagrams signed with the link key and checked by the
/// same [`OperatorGate`] the UDP receiver runs, in-process, at simulated time (the gate's
/// monotonic and wall clocks are both the simulated clock); what passes goes into the mailbox.
#[derive(Debug)]
pub struct InProcessLink {
    key: LinkKey,
    inlet: Arc<OperatorInlet>,
    seq: u64,
}

impl InProcessLink {
    /// A link with `key` and the gate's `settings`.
    pub fn new(key: LinkKey, settings: GateSettings) -> Self {
        Self {
            inlet: OperatorInlet::new(OperatorGate::new(key.clone(), settings)),
            key,
            seq: 0,
        }
    }

    /// The mailbox the machine reads.
    pub fn mailbox(&self) -> Arc<Mailbox> {
        self.inlet.mailbox()
    }

    /// The counts, shareable.
    pub fn shared_counts(&self) -> Arc<SharedLinkCounts> {
        self.inlet.shared_counts()
    }

    /// The gate's counts.
    pub fn counts(&self) -> LinkCounts {
        self.inlet.counts()
    }

    /// Sign `intent` with the next sequence number, stamped `now_s`, and pass it through the
    /// gate.
    pub fn send(&mut self, intent: &OperatorIntent, now_s: f64) -> Result<(), DropReason> {
        self.seq += 1;
        let cmd = OperatorCommand {
            seq: self.seq,
            timestamp_us: sim_us(now_s),
            intent: *intent,
        };
        let datagram = self.key.seal(&cmd);
        self.datagram(&datagram, now_s)
    }

    /// Pass raw bytes through the gate at `now_s` (a forged, replayed or malformed datagram,
    /// as a test sends it).
    pub fn datagram(&mut self, bytes: &[u8], now_s: f64) -> Result<(), DropReason> {
        self.inlet
            .deliver(bytes, SourceId::Ip(IN_PROCESS_SOURCE), now_s, sim_us(now_s))
            .map(|_| ())
    }
}

/// The source address the gate sees for the in-process link (its per-source rate limit).
const IN_PROCESS_SOURCE: IpAddr = IpAddr::V4(Ipv4Addr::LOCALHOST);

/// Simulated seconds as the timestamp microseconds of the in-process link.
fn sim_us(now_s: f64) -> u64 {
    (now_s.max(0.0) * 1e6) as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forklift::plant::builtin_config;

    #[test]
    fn the_in_process_link_checks_every_datagram_with_the_gate() {
        let config = builtin_config().expect("config");
        let key = config.link_key().expect("key");
        let mut link = InProcessLink::new(key, config.gate_settings());
        let intent = rectangle_drive(0.0).expect("intent");
        link.send(&intent, 0.01).expect("accepted");
        assert_eq!(link.mailbox().latest().map(|c| c.intent), Some(intent));
        let wrong = LinkKey::from_bytes([0x5A; crate::operator::KEY_LEN]).expect("key");
        let forged = wrong.seal(&OperatorCommand {
            seq: 99,
            timestamp_us: 20_000,
            intent,
        });
        assert_eq!(link.datagram(&forged, 0.02), Err(DropReason::Forged));
        let c = link.shared_counts().load();
        assert_eq!((c.accepted, c.forged), (1, 1));
        assert_eq!(c, link.counts());
    }
}
