//! The junk flood: sender threads, each sending batches of datagrams (`sendmmsg`, 64 per system
//! call) as fast as the machine lets it, rotating over sockets bound to distinct loopback
//! addresses (127.0.0.2, 127.0.0.3, ... and one on the operator's own 127.0.0.1).
//!
//! Three kinds of junk, one kind per batch in turn, all of the datagram's length:
//! - random bytes;
//! - well-formed datagrams, fresh timestamps, signed with a wrong key;
//! - replays of the operator's own recent datagrams (captured as it sends them).

use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use drivebus_runtime::operator::{
    DATAGRAM_LEN, LinkKey, OperatorCommand, OperatorIntent, unix_time_us,
};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::XtaskError;

/// Datagrams per `sendmmsg` call.
const BATCH: usize = 64;
/// Pre-built junk datagrams of each generated kind, per thread.
const POOL: usize = 4096;
/// Core numbers `--flood-cpus` accepts are below this (the size of the kernel's `cpu_set_t`).
pub const MAX_CPUS: usize = libc::CPU_SETSIZE as usize;
/// How many of the operator's recent datagrams are kept for replay.
pub const REPLAY_RING: usize = 16;

/// The kinds of junk, in the order batches cycle through them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Junk {
    /// Random bytes.
    Random,
    /// Signed with a wrong key.
    WrongKey,
    /// The operator's own datagrams again.
    Replay,
}

impl Junk {
    const ALL: [Junk; 3] = [Junk::Random, Junk::WrongKey, Junk::Replay];

    /// Its name in the soak's output.
    pub fn name(self) -> &'static str {
        match self {
            Junk::Random => "random bytes",
            Junk::WrongKey => "wrong-key signed",
            Junk::Replay => "replays",
        }
    }
}

/// The operator's recent datagrams, shared with the flood for replays.
#[derive(Debug, Default)]
pub struct ReplayRing(Mutex<Vec<[u8; DATAGRAM_LEN]>>);

impl ReplayRing {
    /// Keep `d` (the newest [`REPLAY_RING`] are kept).
    pub fn push(&self, d: [u8; DATAGRAM_LEN]) {
        if let Ok(mut ring) = self.0.lock() {
            if ring.len() == REPLAY_RING {
                ring.remove(0);
            }
            ring.push(d);
        }
    }

    fn snapshot(&self) -> Vec<[u8; DATAGRAM_LEN]> {
        self.0.lock().map(|r| r.clone()).unwrap_or_default()
    }
}

/// Junk sent so far, by kind, and failed sends.
#[derive(Debug, Default)]
pub struct FloodCounts {
    sent: [AtomicU64; 3],
    errors: AtomicU64,
}

impl FloodCounts {
    /// Datagrams of `kind` sent.
    pub fn sent(&self, kind: Junk) -> u64 {
        self.sent[kind as usize].load(Ordering::Relaxed)
    }

    /// All junk sent.
    pub fn total(&self) -> u64 {
        Junk::ALL.iter().map(|&k| self.sent(k)).sum()
    }

    /// `sendmmsg` calls that failed.
    pub fn errors(&self) -> u64 {
        self.errors.load(Ordering::Relaxed)
    }
}

/// The running flood.
pub struct Flood {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    started: Instant,
    counts: Arc<FloodCounts>,
}

impl Flood {
    /// Start `senders` threads flooding `target` from `sources` loopback addresses (127.0.0.2
    /// upwards, plus one socket on 127.0.0.1, the operator's address), pinned to `cpus` (any
    /// core when empty).
    pub fn start(
        target: SocketAddr,
        senders: usize,
        sources: u16,
        cpus: &[usize],
        replays: Arc<ReplayRing>,
    ) -> Result<Self, XtaskError> {
        let mut sockets: Vec<UdpSocket> = Vec::new();
        let addrs = std::iter::once(Ipv4Addr::LOCALHOST).chain(
            (0..u32::from(sources))
                .map(|i| Ipv4Addr::from(u32::from(Ipv4Addr::new(127, 0, 0, 2)) + i)),
        );
        for ip in addrs {
            let socket = UdpSocket::bind((ip, 0))
                .and_then(|s| s.connect(target).map(|()| s))
                .map_err(|e| XtaskError::io(format!("flood socket on {ip}"), e))?;
            sockets.push(socket);
        }
        let stop = Arc::new(AtomicBool::new(false));
        let counts = Arc::new(FloodCounts::default());
        let senders = senders.max(1);
        let mut per_thread: Vec<Vec<UdpSocket>> = (0..senders).map(|_| Vec::new()).collect();
        for (i, s) in sockets.into_iter().enumerate() {
            per_thread[i % senders].push(s);
        }
        let mut threads = Vec::new();
        for (n, own) in per_thread.into_iter().enumerate() {
            let (thread_stop, counts, replays) =
                (Arc::clone(&stop), Arc::clone(&counts), Arc::clone(&replays));
            let (pinned_tx, pinned_rx) = std::sync::mpsc::channel();
            let thread_cpus = cpus.to_vec();
            let thread = std::thread::Builder::new()
                .name(format!("soak-flood-{n}"))
                .spawn(move || {
                    let pinned = pin_to(&thread_cpus);
                    let ok = pinned.is_ok();
                    let _ = pinned_tx.send(pinned);
                    if ok {
                        send_loop(&own, n as u64, &thread_stop, &counts, &replays);
                    }
                })
                .map_err(|e| XtaskError::io("starting a flood thread".into(), e))?;
            threads.push(thread);
            match pinned_rx.recv() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => {
                    stop.store(true, Ordering::Relaxed);
                    return Err(XtaskError::io(
                        format!("pinning a flood thread to cores {cpus:?}"),
                        e,
                    ));
                }
                Err(_) => {
                    return Err(XtaskError::Setup(
                        "a flood thread ended before it started".into(),
                    ));
                }
            }
        }
        Ok(Self {
            stop,
            threads,
            started: Instant::now(),
            counts,
        })
    }

    /// Stop every sender; returns how long the flood ran and its final counts.
    pub fn stop(self) -> (Duration, Arc<FloodCounts>) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads {
            let _ = t.join();
        }
        (self.started.elapsed(), self.counts)
    }
}

/// The pool of random and of wrong-key datagrams of one thread.
fn pools(seed: u64) -> (Vec<[u8; DATAGRAM_LEN]>, Vec<[u8; DATAGRAM_LEN]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let random = (0..POOL)
        .map(|_| {
            let mut d = [0u8; DATAGRAM_LEN];
            rng.fill_bytes(&mut d);
            d
        })
        .collect();
    let mut wrong = [0u8; 32];
    rng.fill_bytes(&mut wrong);
    wrong[0] |= 1; // never all zero
    let wrong_key = LinkKey::from_bytes(wrong).unwrap_or_else(|_| unreachable!("non-zero"));
    let now_us = unix_time_us();
    let signed = (0..POOL as u64)
        .map(|i| {
            wrong_key.seal(&OperatorCommand {
                seq: now_us + i,
                timestamp_us: now_us,
                intent: OperatorIntent {
                    vx_m_s: 1.0,
                    ..OperatorIntent::default()
                },
            })
        })
        .collect();
    (random, signed)
}

/// Pin the calling thread to `cpus` (nothing to do when empty).
fn pin_to(cpus: &[usize]) -> std::io::Result<()> {
    if cpus.is_empty() {
        return Ok(());
    }
    // SAFETY: an all-zero cpu_set_t is the empty set; CPU_SET is given indices below
    // CPU_SETSIZE (checked by the option's parser and here); sched_setaffinity(0, ..) applies to
    // the calling thread and only reads the set.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &cpu in cpus.iter().filter(|&&c| c < MAX_CPUS) {
            libc::CPU_SET(cpu, &mut set);
        }
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// The flood threads' nice value (the lowest priority).
const FLOOD_NICE: libc::c_int = 19;

fn send_loop(
    sockets: &[UdpSocket],
    seed: u64,
    stop: &AtomicBool,
    counts: &FloodCounts,
    replays: &ReplayRing,
) {
    // The attacker is not the machine: at the lowest priority its own CPU (and the kernel's
    // delivery of loopback traffic, done in the sender's context) does not come out of the
    // machine's share of this host, while it still sends as fast as the host lets it.
    // SAFETY: setpriority on this thread (who 0 with PRIO_PROCESS is the calling thread on
    // Linux); no memory is passed.
    let _ = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, FLOOD_NICE) };
    let (random, signed) = pools(seed);
    let mut replay_pool: Vec<[u8; DATAGRAM_LEN]>;
    let mut batch = 0usize;
    let mut at = 0usize;
    while !stop.load(Ordering::Relaxed) {
        let kind = Junk::ALL[batch % Junk::ALL.len()];
        let Some(socket) = sockets.get(batch % sockets.len().max(1)) else {
            return;
        };
        batch = batch.wrapping_add(1);
        let pool: &[[u8; DATAGRAM_LEN]] = match kind {
            Junk::Random => &random,
            Junk::WrongKey => &signed,
            Junk::Replay => {
                replay_pool = replays.snapshot();
                &replay_pool
            }
        };
        if pool.is_empty() {
            continue; // no operator datagram to replay yet
        }
        let datagrams: [&[u8; DATAGRAM_LEN]; BATCH] =
            std::array::from_fn(|i| &pool[(at + i) % pool.len()]);
        at = at.wrapping_add(BATCH);
        match send_batch(socket, &datagrams) {
            Ok(n) => {
                counts.sent[kind as usize].fetch_add(n as u64, Ordering::Relaxed);
            }
            Err(_) => {
                counts.errors.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

/// Send `datagrams` on the connected `socket` with one `sendmmsg` call; how many were sent.
fn send_batch(
    socket: &UdpSocket,
    datagrams: &[&[u8; DATAGRAM_LEN]; BATCH],
) -> std::io::Result<usize> {
    let mut iovs: [libc::iovec; BATCH] = std::array::from_fn(|i| libc::iovec {
        iov_base: datagrams[i].as_ptr().cast_mut().cast(),
        iov_len: DATAGRAM_LEN,
    });
    // SAFETY: an all-zero mmsghdr is a valid empty header (no name, no control data).
    let mut msgs: [libc::mmsghdr; BATCH] = unsafe { std::mem::zeroed() };
    for (msg, iov) in msgs.iter_mut().zip(iovs.iter_mut()) {
        msg.msg_hdr.msg_iov = iov;
        msg.msg_hdr.msg_iovlen = 1;
    }
    // SAFETY: msgs and the iovecs they point to live across the call; each iovec points to a
    // datagram of DATAGRAM_LEN bytes that the kernel only reads; the socket is connected, so no
    // address is needed.
    let n = unsafe { libc::sendmmsg(socket.as_raw_fd(), msgs.as_mut_ptr(), BATCH as u32, 0) };
    usize::try_from(n).map_err(|_| std::io::Error::last_os_error())
}
