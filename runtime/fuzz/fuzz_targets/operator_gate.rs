//! Fuzz the operator link's receiver checks (`operator::OperatorGate::check`) with what anyone
//! on the network can send: arbitrary datagrams, and datagrams signed with the key so that the
//! fuzzer reaches every check after the HMAC (content, sequence, age, per-source rate).
//!
//! The input is a script: the gate's settings, then steps, each advancing the two clocks
//! (monotonic, and the wall clock, which may also jump either way) and offering one datagram
//! from one of four sources: arbitrary bytes, arbitrary bytes behind a valid header, a
//! well-formed datagram signed with the key (its sequence number and timestamp chosen near
//! or far from the link's), one such datagram with a fuzzer-chosen change but not re-signed,
//! an arbitrary body signed with the key, one signed with another key, or a replay of an earlier
//! datagram; or reporting a kernel drop count.
//!
//! Checks, besides "never panics":
//! - nothing unauthenticated is ever accepted: an accepted datagram is 72 bytes whose tag is the
//!   HMAC-SHA256 of its body under the key, computed here with `hmac` directly, and the command
//!   returned is what its body says; the same bytes are never accepted twice;
//! - every verdict is the one the documented order of checks gives (length and header, HMAC,
//!   content, sequence with its window, resynchronisation and closed earlier runs, timestamp
//!   window, rate), modelled
//!   here; the rate limit only ever refuses a source that had a token spent within the last
//!   refill period, and a source never gets more than its burst plus its rate;
//! - the counts add up: each check adds one to exactly the count of its verdict, resyncs are
//!   among the accepted, the kernel's count is the highest reported, `dropped()` is their sum.
#![no_main]

use std::collections::{HashMap, HashSet};
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};

use drivebus_runtime::operator::datagram::{BODY_LEN, MAGIC, VERSION};
use drivebus_runtime::operator::{
    Commands, DATAGRAM_LEN, DropReason, GateSettings, LinkCounts, LinkKey, OperatorCommand,
    OperatorGate, OperatorIntent,
};
use hmac::{Hmac, KeyInit, Mac};
use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use sha2::Sha256;

const KEY: [u8; 32] = [0x5A; 32];
const OTHER_KEY: [u8; 32] = [0x11; 32];
const SOURCES: [IpAddr; 4] = [
    IpAddr::V4(Ipv4Addr::new(192, 0, 2, 1)),
    IpAddr::V4(Ipv4Addr::new(192, 0, 2, 2)),
    IpAddr::V4(Ipv4Addr::new(10, 0, 0, 1)),
    IpAddr::V6(Ipv6Addr::LOCALHOST),
];

/// The tag of `body` under `key`, computed without the gate's key code.
fn tag(key: &[u8; 32], body: &[u8]) -> [u8; 32] {
    let mut mac = <Hmac<Sha256> as KeyInit>::new_from_slice(key).expect("any key length");
    mac.update(body);
    mac.finalize().into_bytes().into()
}

fn signed(key: &[u8; 32], body: &[u8; BODY_LEN]) -> Vec<u8> {
    let mut d = body.to_vec();
    d.extend_from_slice(&tag(key, body));
    d
}

/// The body's command as the datagram layout documents it, or why its content is malformed
/// (`None` for the header, `Some(Err)` for reserved bits or a non-finite number).
fn decode(body: &[u8]) -> Option<std::result::Result<OperatorCommand, ()>> {
    if body[0..4] != MAGIC || body[4] != VERSION {
        return None;
    }
    let commands = Commands::from_byte(body[5]);
    let f = |at: usize| f32::from_le_bytes(body[at..at + 4].try_into().expect("4 bytes"));
    let u = |at: usize| u64::from_le_bytes(body[at..at + 8].try_into().expect("8 bytes"));
    let floats = [f(24), f(28), f(32), f(36)];
    let (Some(commands), [0, 0], true) = (
        commands,
        [body[6], body[7]],
        floats.iter().all(|v| v.is_finite()),
    ) else {
        return Some(Err(()));
    };
    Some(Ok(OperatorCommand {
        seq: u(8),
        timestamp_us: u(16),
        intent: OperatorIntent {
            vx_m_s: floats[0],
            vy_m_s: floats[1],
            w_rad_s: floats[2],
            lift_target_mm: floats[3],
            commands,
        },
    }))
}

/// What the documented checks say about a datagram, short of the rate limit.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Verdict {
    Malformed,
    Forged,
    Replayed,
    Jump,
    Stale,
    /// Passes every check before the rate limit; `resync` when it restarts the sequence.
    Fresh {
        cmd: OperatorCommand,
        resync: bool,
    },
}

/// The link's state as the documentation describes it.
struct Model {
    settings: GateSettings,
    /// The last accepted sequence number and the newest accepted timestamp.
    last: Option<(u64, u64)>,
    /// The newest timestamp accepted before the latest resynchronisation.
    earlier_runs_until: Option<u64>,
    /// Per source: when a token was last spent, how many were, and when it was first asked.
    spent: HashMap<IpAddr, (f64, u64, f64)>,
    accepted: HashSet<Vec<u8>>,
    kernel: u64,
}

impl Model {
    fn verdict(&self, d: &[u8], now_us: u64) -> Verdict {
        if d.len() != DATAGRAM_LEN || d[0..4] != MAGIC || d[4] != VERSION {
            return Verdict::Malformed;
        }
        let (body, t) = d.split_at(BODY_LEN);
        if tag(&KEY, body) != t {
            return Verdict::Forged;
        }
        let Some(Ok(cmd)) = decode(body) else {
            return Verdict::Malformed;
        };
        let s = &self.settings;
        let mut resync = false;
        if let Some((last, newest)) = self.last {
            if self.earlier_runs_until.is_some_and(|t| cmd.timestamp_us <= t) {
                return Verdict::Replayed;
            }
            if now_us > newest.saturating_add(s.max_age_us) {
                if cmd.timestamp_us <= newest {
                    return Verdict::Replayed;
                }
                resync = true;
            } else if cmd.seq <= last {
                return Verdict::Replayed;
            } else if cmd.seq - last > s.seq_window {
                return Verdict::Jump;
            }
        }
        let age = i128::from(now_us) - i128::from(cmd.timestamp_us);
        if age > i128::from(s.max_age_us) || -age > i128::from(s.max_future_us) {
            return Verdict::Stale;
        }
        Verdict::Fresh { cmd, resync }
    }
}

/// The count a verdict adds to.
fn count_of(c: &LinkCounts, r: &std::result::Result<OperatorCommand, DropReason>) -> u64 {
    match r {
        Ok(_) => c.accepted,
        Err(DropReason::RateLimited) => c.rate_limited,
        Err(DropReason::Malformed(_)) => c.malformed,
        Err(DropReason::Forged) => c.forged,
        Err(DropReason::Replayed { .. }) => c.replayed,
        Err(DropReason::SequenceJump { .. }) => c.seq_jump,
        Err(DropReason::Stale { .. }) => c.stale,
        Err(DropReason::LeaseHeld { .. }) => c.lease_refused,
    }
}

fn total(c: &LinkCounts) -> u64 {
    c.accepted
        + c.rate_limited
        + c.malformed
        + c.forged
        + c.replayed
        + c.seq_jump
        + c.stale
        + c.lease_refused
}

fn settings(u: &mut Unstructured) -> Result<GateSettings> {
    Ok(GateSettings {
        rate_hz: f64::from(u.int_in_range(1..=2000u16)?) / 10.0,
        burst: u.int_in_range(1..=40)?,
        max_age_us: u.int_in_range(1..=5_000_000)?,
        max_future_us: u.int_in_range(0..=5_000_000)?,
        seq_window: if u.ratio(1, 8)? {
            u.int_in_range(1..=u64::MAX)?
        } else {
            u.int_in_range(1..=2_000_000)?
        },
    })
}

/// A well-formed command near the link's state (or anywhere).
fn command(
    u: &mut Unstructured,
    last_seq: u64,
    now_us: u64,
    window: u64,
) -> Result<OperatorCommand> {
    let seq = match u.int_in_range(0..=3u8)? {
        0 => last_seq.wrapping_add(u.int_in_range(1..=window.saturating_add(2).min(1 << 40))?),
        1 => last_seq.wrapping_sub(u.int_in_range(0..=4)?),
        2 => last_seq
            .wrapping_add(window)
            .wrapping_add(u.int_in_range(0..=2)?),
        _ => u.arbitrary()?,
    };
    let timestamp_us = if u.ratio(1, 16)? {
        u.arbitrary()?
    } else {
        let delta: i32 = u.arbitrary()?;
        now_us.wrapping_add_signed(i64::from(delta) / 256)
    };
    let float = |u: &mut Unstructured| -> Result<f32> {
        Ok(if u.ratio(1, 4)? {
            f32::from_bits(u.arbitrary()?)
        } else {
            f32::from(u.int_in_range(-100i8..=100)?) / 10.0
        })
    };
    let bits: u8 = u.int_in_range(0..=7)?;
    Ok(OperatorCommand {
        seq,
        timestamp_us,
        intent: OperatorIntent {
            vx_m_s: float(u)?,
            vy_m_s: float(u)?,
            w_rad_s: float(u)?,
            lift_target_mm: float(u)?,
            commands: Commands::from_byte(bits).expect("known bits"),
        },
    })
}

fn body_of(cmd: &OperatorCommand) -> [u8; BODY_LEN] {
    let mut b = [0u8; BODY_LEN];
    drivebus_runtime::operator::datagram::encode_body(cmd, &mut b);
    b
}

fn run(u: &mut Unstructured) -> Result<()> {
    let settings = settings(u)?;
    let key = LinkKey::from_bytes(KEY).expect("not all zero");
    let mut gate = OperatorGate::new(key.clone(), settings);
    let mut model = Model {
        settings,
        last: None,
        earlier_runs_until: None,
        spent: HashMap::new(),
        accepted: HashSet::new(),
        kernel: 0,
    };
    let mut now_s = 0.0f64;
    let mut now_us: u64 = 1_800_000_000_000_000;
    let mut history: Vec<Vec<u8>> = Vec::new();
    let steps = u.int_in_range(1..=64u8)?;
    for _ in 0..steps {
        now_s += f64::from(u.int_in_range(0..=u16::MAX)?) * 1e-5;
        now_us = match u.int_in_range(0..=15u8)? {
            0 => u.arbitrary()?,
            1 => now_us.wrapping_sub(u64::from(u.arbitrary::<u32>()?)),
            _ => now_us.wrapping_add(u64::from(u.int_in_range(0..=u16::MAX)?) * 20),
        };
        let source = *u.choose(&SOURCES)?;
        let last_seq = model.last.map_or(0, |(s, _)| s);
        let datagram: Vec<u8> = match u.int_in_range(0..=8u8)? {
            0 => {
                let n = u.int_in_range(0..=100usize)?;
                u.bytes(n)?.to_vec()
            }
            1 => {
                let mut d = MAGIC.to_vec();
                d.push(VERSION);
                d.extend_from_slice(u.bytes(DATAGRAM_LEN - 5)?);
                d
            }
            2 | 3 => {
                let cmd = command(u, last_seq, now_us, settings.seq_window)?;
                let d = key.seal(&cmd).to_vec();
                assert_eq!(
                    d,
                    signed(&KEY, &body_of(&cmd)),
                    "seal is the HMAC of the body"
                );
                d
            }
            4 => {
                // A signed datagram changed in one place, not re-signed.
                let cmd = command(u, last_seq, now_us, settings.seq_window)?;
                let mut d = key.seal(&cmd).to_vec();
                match u.int_in_range(0..=3u8)? {
                    0 => {
                        let at = u.choose_index(d.len())?;
                        d[at] ^= 1 << u.int_in_range(0..=7u8)?;
                    }
                    1 => {
                        let at = u.choose_index(d.len())?;
                        d[at] = u.arbitrary()?;
                    }
                    2 => d.truncate(u.choose_index(d.len())?),
                    _ => d.push(u.arbitrary()?),
                }
                d
            }
            5 => {
                // A key holder's arbitrary body: reaches the content checks.
                let mut body = [0u8; BODY_LEN];
                body[..4].copy_from_slice(&MAGIC);
                body[4] = VERSION;
                u.fill_buffer(&mut body[5..])?;
                signed(&KEY, &body)
            }
            6 => {
                let cmd = command(u, last_seq, now_us, settings.seq_window)?;
                signed(&OTHER_KEY, &body_of(&cmd))
            }
            7 if !history.is_empty() => history[u.choose_index(history.len())?].clone(),
            _ => {
                let total: u32 = u.arbitrary()?;
                gate.note_kernel_drops(u64::from(total));
                model.kernel = model.kernel.max(u64::from(total));
                assert_eq!(gate.counts().kernel_dropped, model.kernel);
                continue;
            }
        };
        let expected = model.verdict(&datagram, now_us);
        let before = gate.counts();
        let result = gate.check(&datagram, source, now_s, now_us);
        let after = gate.counts();

        // The counts add up.
        assert_eq!(total(&after), total(&before) + 1, "{before:?} -> {after:?}");
        assert_eq!(count_of(&after, &result), count_of(&before, &result) + 1);
        assert!(after.resynced <= after.accepted);
        assert_eq!(after.kernel_dropped, model.kernel);
        assert_eq!(
            after.dropped(),
            total(&after) - after.accepted + after.kernel_dropped
        );

        match (&result, expected) {
            (Ok(cmd), Verdict::Fresh { cmd: want, resync }) => {
                // Authenticated, independently of the gate's key code.
                assert_eq!(datagram.len(), DATAGRAM_LEN);
                assert_eq!(datagram[BODY_LEN..], tag(&KEY, &datagram[..BODY_LEN]));
                assert_eq!(*cmd, want);
                assert!(model.accepted.insert(datagram.clone()), "accepted twice");
                assert_eq!(after.resynced - before.resynced, u64::from(resync));
                assert_eq!(gate.last_seq(), Some(cmd.seq));
                let newest = match model.last {
                    Some((_, before)) if resync => {
                        model.earlier_runs_until = Some(before);
                        cmd.timestamp_us
                    }
                    Some((_, before)) => before.max(cmd.timestamp_us),
                    None => cmd.timestamp_us,
                };
                model.last = Some((cmd.seq, newest));
                let entry = model.spent.entry(source).or_insert((now_s, 0, now_s));
                entry.0 = now_s;
                entry.1 += 1;
                // Never more than the burst plus the rate since the source was first asked.
                let allowed = f64::from(settings.burst) + settings.rate_hz * (now_s - entry.2);
                assert!(
                    entry.1 as f64 <= allowed + 1e-6,
                    "{} accepted from {source}, allowed {allowed}",
                    entry.1
                );
            }
            (Err(DropReason::RateLimited), Verdict::Fresh { .. }) => {
                // Only a source that spent a token within the last refill period is refused.
                let entry = model.spent.entry(source).or_insert((now_s, 0, now_s));
                assert!(
                    entry.1 > 0 && now_s - entry.0 < 1.01 / settings.rate_hz,
                    "{source} refused a token: last spent at {} s, now {now_s} s",
                    entry.0
                );
            }
            (Err(DropReason::Malformed(_)), Verdict::Malformed)
            | (Err(DropReason::Forged), Verdict::Forged)
            | (Err(DropReason::Replayed { .. }), Verdict::Replayed)
            | (Err(DropReason::SequenceJump { .. }), Verdict::Jump)
            | (Err(DropReason::Stale { .. }), Verdict::Stale) => {}
            (got, want) => panic!("gate said {got:?}, the documented checks say {want:?}"),
        }
        // A dropped datagram never moves the sequence.
        assert_eq!(gate.last_seq(), model.last.map(|(s, _)| s));
        if history.len() < 16 {
            history.push(datagram);
        } else {
            let at = u.choose_index(history.len())?;
            history[at] = datagram;
        }
    }
    assert_eq!(gate.sources().evictions(), 0);
    Ok(())
}

fuzz_target!(|input: &[u8]| {
    let _ = run(&mut Unstructured::new(input));
});
