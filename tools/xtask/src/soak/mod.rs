//! `cargo xtask soak [--seconds 60] [--senders N] [--sources N] [--flood-cpus LIST|all]
//! [--fifo-priority P]`: the operator link under a flood.
//!
//! Builds the release `drivebus`, starts the simulated machine (`drivebus run --mission none
//! --json`), and while a legitimate operator signs and sends real commands at 20 Hz (enable held,
//! 0.1 m/s forward) floods the operator port for `--seconds` with junk as fast as `--senders`
//! threads can send it, from `--sources` loopback addresses (127.0.0.2 upwards, and the
//! operator's own 127.0.0.1): random bytes, wrong-key signed datagrams, replays of the operator's
//! datagrams. `--fifo-priority P` is passed on to `drivebus run` (the cycle thread on SCHED_FIFO,
//! as a machine would run it; needs the privilege). `--flood-cpus` pins the sender threads, and with
//! them the kernel's delivery of their loopback traffic (softirq work done on the sending core), to
//! those cores: by default the last core of a machine with more than one, as a machine confines its
//! network interrupts (IRQ affinity, RSS) to the cores its real-time work does not need; `all`
//! leaves them unpinned. Then it prints what the operator kept (commands accepted, from the run's report),
//! the junk sent and dropped by reason, the cycle's start lateness, and any stop. Loopback only.
//!
//! Timeline (from the moment the run prints the operator address, which is when its cycle
//! starts): the operator sends from 0 s; the flood runs from `WARMUP` for `--seconds`; the
//! operator stops `OPERATOR_STOP_EARLY` before the run's end (shorter than the deadman, so the
//! end of the run is not a stop), so every operator datagram was sent while the receiver ran.

mod flood;
mod run_output;

use std::io::{BufRead, BufReader, Read};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use drivebus_runtime::operator::{
    Commands, LinkKey, OperatorCommand, OperatorIntent, OperatorSender, unix_time_us,
};

use crate::XtaskError;
use flood::{Flood, Junk, ReplayRing};

/// The operator's send rate, Hz (the teleop client's).
const OPERATOR_RATE_HZ: f64 = 20.0;
/// The flood starts this long after the operator (the machine enabled and driving).
const WARMUP: Duration = Duration::from_secs(2);
/// The operator goes on alone this long after the flood.
const TAIL: Duration = Duration::from_secs(2);
/// The operator stops this long before the run's end (below the 250 ms deadman).
const OPERATOR_STOP_EARLY: Duration = Duration::from_millis(150);
/// The share of the operator's commands that must be kept (issue 13).
const KEPT_TARGET: f64 = 0.99;
/// How long bring-up may take before the address is printed.
const START_LIMIT: Duration = Duration::from_secs(60);

/// The soak's options.
#[derive(Debug, Clone, PartialEq)]
pub struct SoakArgs {
    /// Flood length, s.
    pub seconds: u64,
    /// Flood threads.
    pub senders: usize,
    /// Flood source addresses besides 127.0.0.1.
    pub sources: u16,
    /// `drivebus run --fifo-priority`.
    pub fifo_priority: Option<u8>,
    /// The cores the flood threads (and their loopback delivery) run on; empty: any core.
    pub flood_cpus: Vec<usize>,
}

impl SoakArgs {
    /// Parse `--seconds N --senders N --sources N` (all optional).
    pub fn parse(args: &[String]) -> Result<Self, String> {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mut out = Self {
            seconds: 60,
            senders: cores.max(2),
            sources: 64,
            fifo_priority: None,
            flood_cpus: if cores > 1 {
                vec![cores - 1]
            } else {
                Vec::new()
            },
        };
        let mut it = args.iter();
        while let Some(flag) = it.next() {
            let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
            let bad = |e: std::num::ParseIntError| format!("{flag} {value}: {e}");
            match flag.as_str() {
                "--seconds" => out.seconds = value.parse().map_err(bad)?,
                "--senders" => out.senders = value.parse().map_err(bad)?,
                "--sources" => out.sources = value.parse().map_err(bad)?,
                "--fifo-priority" => out.fifo_priority = Some(value.parse().map_err(bad)?),
                "--flood-cpus" => out.flood_cpus = parse_cpu_list(value)?,
                _ => return Err(format!("unknown option {flag}")),
            }
        }
        if !(1..=3600).contains(&out.seconds) {
            return Err(format!("--seconds {}: must be 1 ..= 3600", out.seconds));
        }
        if !(1..=64).contains(&out.senders) {
            return Err(format!("--senders {}: must be 1 ..= 64", out.senders));
        }
        if !(1..=60_000).contains(&out.sources) {
            return Err(format!("--sources {}: must be 1 ..= 60000", out.sources));
        }
        Ok(out)
    }
}

/// `all`, or a comma-separated list of core numbers and ranges (`1`, `0,2-3`), as `taskset -c`.
fn parse_cpu_list(text: &str) -> Result<Vec<usize>, String> {
    if text == "all" {
        return Ok(Vec::new());
    }
    let mut cpus = Vec::new();
    for part in text.split(',') {
        let bad = || {
            format!("--flood-cpus {text}: `{part}` is not a core number or range (e.g. 1 or 0-3)")
        };
        let (first, last) = match part.split_once('-') {
            Some((a, b)) => (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?),
            None => {
                let n: usize = part.parse().map_err(|_| bad())?;
                (n, n)
            }
        };
        if first > last || last >= flood::MAX_CPUS {
            return Err(bad());
        }
        cpus.extend(first..=last);
    }
    cpus.sort_unstable();
    cpus.dedup();
    Ok(cpus)
}

/// The 20 Hz operator: signs and sends, keeps its datagrams for the flood to replay.
struct Operator {
    stop: Arc<AtomicBool>,
    sent: Arc<AtomicU64>,
    errors: Arc<AtomicU64>,
    thread: std::thread::JoinHandle<()>,
}

impl Operator {
    fn start(
        target: SocketAddr,
        key: LinkKey,
        replays: Arc<ReplayRing>,
        until: Instant,
    ) -> Result<Self, XtaskError> {
        let sender = OperatorSender::connect(&target.to_string(), key.clone())
            .map_err(|e| XtaskError::Setup(e.to_string()))?;
        let stop = Arc::new(AtomicBool::new(false));
        let sent = Arc::new(AtomicU64::new(0));
        let errors = Arc::new(AtomicU64::new(0));
        let period = Duration::from_secs_f64(1.0 / OPERATOR_RATE_HZ);
        let thread = {
            let (stop, sent, errors) = (Arc::clone(&stop), Arc::clone(&sent), Arc::clone(&errors));
            std::thread::Builder::new()
                .name("soak-operator".into())
                .spawn(move || {
                    let intent = OperatorIntent {
                        vx_m_s: 0.1,
                        commands: Commands {
                            enable: true,
                            ..Commands::default()
                        },
                        ..OperatorIntent::default()
                    };
                    // The teleop client's numbering: its clock in µs, strictly increasing.
                    let mut seq = 0u64;
                    let mut next = Instant::now();
                    while !stop.load(Ordering::Relaxed) && next < until {
                        let now_us = unix_time_us();
                        seq = seq.saturating_add(1).max(now_us);
                        let d = key.seal(&OperatorCommand {
                            seq,
                            timestamp_us: now_us,
                            intent,
                        });
                        match sender.send_raw(&d) {
                            Ok(()) => sent.fetch_add(1, Ordering::Relaxed),
                            Err(_) => errors.fetch_add(1, Ordering::Relaxed),
                        };
                        replays.push(d);
                        next += period;
                        if let Some(wait) = next.checked_duration_since(Instant::now()) {
                            std::thread::sleep(wait);
                        }
                    }
                })
                .map_err(|e| XtaskError::io("starting the operator thread".into(), e))?
        };
        Ok(Self {
            stop,
            sent,
            errors,
            thread,
        })
    }

    /// Stop (if still sending); returns (sent, failed sends).
    fn finish(self) -> (u64, u64) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.thread.join();
        (
            self.sent.load(Ordering::Relaxed),
            self.errors.load(Ordering::Relaxed),
        )
    }
}

/// The started run: the child, its stdout (the JSON report) on a thread.
struct Run {
    child: Child,
    stdout: std::thread::JoinHandle<String>,
    endpoint: (SocketAddr, PathBuf),
    started: Instant,
}

/// Start `drivebus run` and wait (bounded) for the line with the operator address and key file;
/// stderr is echoed with a prefix.
fn start_run(bin: &Path, duration: Duration, fifo_priority: Option<u8>) -> Result<Run, XtaskError> {
    let mut cmd = Command::new(bin);
    cmd.args(["run", "--mission", "none", "--json", "--status-hz", "1"])
        .arg("--duration")
        .arg(format!("{}", duration.as_secs_f64()));
    if let Some(p) = fifo_priority {
        cmd.arg("--fifo-priority").arg(p.to_string());
    }
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| XtaskError::io(format!("starting {}", bin.display()), e))?;
    let mut out = child.stdout.take();
    let stdout = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(o) = out.as_mut() {
            let _ = o.read_to_string(&mut s);
        }
        s
    });
    let (tx, rx) = mpsc::channel();
    if let Some(err) = child.stderr.take() {
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                if let Some(endpoint) = run_output::operator_endpoint(&line) {
                    let _ = tx.send(endpoint);
                }
                eprintln!("  run | {line}");
            }
        });
    }
    match rx.recv_timeout(START_LIMIT) {
        Ok(endpoint) => Ok(Run {
            child,
            stdout,
            endpoint,
            started: Instant::now(),
        }),
        Err(_) => {
            let _ = child.kill();
            let _ = child.wait();
            Err(XtaskError::Setup(format!(
                "drivebus run printed no operator address within {} s (see its output above)",
                START_LIMIT.as_secs()
            )))
        }
    }
}

/// CPU time (user + system) of the run's thread named `name`, s, from `/proc` (None if absent).
fn thread_cpu_s(pid: u32, name: &str) -> Option<f64> {
    // SAFETY: sysconf has no preconditions.
    let ticks_per_s = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    let ticks_per_s = u32::try_from(ticks_per_s).ok().filter(|&t| t > 0)?;
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).ok()?;
    tasks.flatten().find_map(|task| {
        let comm = std::fs::read_to_string(task.path().join("comm")).ok()?;
        if comm.trim() != name {
            return None;
        }
        let stat = std::fs::read_to_string(task.path().join("stat")).ok()?;
        // Fields after "(comm)": state is the 3rd field of stat(5), utime the 14th, stime the 15th.
        let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
        let utime: u64 = fields.get(11)?.parse().ok()?;
        let stime: u64 = fields.get(12)?.parse().ok()?;
        Some((utime + stime) as f64 / f64::from(ticks_per_s))
    })
}

fn percent(part: u64, whole: u64) -> f64 {
    if whole == 0 {
        0.0
    } else {
        part as f64 / whole as f64 * 100.0
    }
}

/// Run the soak; Ok(true) when the operator kept at least 99 % and nothing stopped.
pub fn run(cargo: &str, root: &Path, target: &Path, args: &SoakArgs) -> Result<bool, XtaskError> {
    crate::cargo_step(
        cargo,
        root,
        &[
            "build",
            "--release",
            "--locked",
            "-p",
            "drivebus-tools",
            "--bin",
            "drivebus",
        ],
    )?;
    let bin = target.join("release").join("drivebus");
    let flood_for = Duration::from_secs(args.seconds);
    let duration = WARMUP + flood_for + TAIL;
    eprintln!(
        "xtask soak: drivebus run --mission none --duration {} --json{}",
        duration.as_secs_f64(),
        args.fifo_priority
            .map_or_else(String::new, |p| format!(" --fifo-priority {p}"))
    );
    let run = start_run(&bin, duration, args.fifo_priority)?;
    let (addr, key_file) = run.endpoint.clone();
    if !addr.ip().is_loopback() {
        return Err(XtaskError::Setup(format!(
            "the operator link listens on {addr}, not on loopback: the soak floods loopback only"
        )));
    }
    let key = LinkKey::load_file(&key_file).map_err(|e| XtaskError::Setup(e.to_string()))?;
    let replays = Arc::new(ReplayRing::default());
    let operator_until = run.started + duration - OPERATOR_STOP_EARLY;
    let operator = Operator::start(addr, key, Arc::clone(&replays), operator_until)?;
    std::thread::sleep(WARMUP);
    let pid = run.child.id();
    let receiver_cpu_before = thread_cpu_s(pid, "operator-link");
    let flood = Flood::start(addr, args.senders, args.sources, &args.flood_cpus, replays)?;
    std::thread::sleep(flood_for);
    let (flooded, counts) = flood.stop();
    let receiver_cpu_s = receiver_cpu_before
        .zip(thread_cpu_s(pid, "operator-link"))
        .map(|(before, after)| after - before);
    let junk: Vec<(Junk, u64)> = [Junk::Random, Junk::WrongKey, Junk::Replay]
        .into_iter()
        .map(|k| (k, counts.sent(k)))
        .collect();
    let junk_total = counts.total();
    let junk_errors = counts.errors();
    let Run {
        mut child, stdout, ..
    } = run;
    let status = crate::process::wait_bounded(&mut child, duration + START_LIMIT, "drivebus run")?;
    let (operator_sent, operator_errors) = operator.finish();
    let json = stdout.join().unwrap_or_default();
    if !status.success() {
        return Err(XtaskError::Failed {
            what: "drivebus run".into(),
            status: status.to_string(),
        });
    }
    let f = run_output::figures(&json).map_err(XtaskError::Setup)?;

    let kept = percent(f.accepted, operator_sent);
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!(
        "soak: {} s flood of the operator link {addr} from {} source addresses (127.0.0.1 and \
         127.0.0.2 upwards) by {} sender threads on {}, {cores} cores in all, operator at {OPERATOR_RATE_HZ} Hz",
        args.seconds,
        u32::from(args.sources) + 1,
        args.senders,
        if args.flood_cpus.is_empty() {
            "any core".to_owned()
        } else {
            format!(
                "core(s) {}",
                args.flood_cpus
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join(",")
            )
        }
    );
    println!(
        "operator: sent {operator_sent} (failed sends {operator_errors}), accepted {} ({kept:.2} %), \
         commands taken by the cycle {}",
        f.accepted, f.commands_taken
    );
    let rate = junk_total as f64 / flooded.as_secs_f64().max(1e-9);
    println!(
        "junk: sent {junk_total} in {:.1} s ({rate:.0} datagrams/s; failed sendmmsg calls {junk_errors}): {}",
        flooded.as_secs_f64(),
        junk.iter()
            .map(|(k, n)| format!("{} {n}", k.name()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let dropped: u64 = f.drops.iter().map(|(_, n)| n).sum();
    println!(
        "dropped by reason: {} (total {dropped}; sent - accepted - dropped = {})",
        f.drops
            .iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect::<Vec<_>>()
            .join(", "),
        i128::from(junk_total) + i128::from(operator_sent)
            - i128::from(f.accepted)
            - i128::from(dropped)
    );
    if let Some(cpu_s) = receiver_cpu_s {
        let kernel = f
            .drops
            .iter()
            .find(|(k, _)| k == "kernel_dropped")
            .map_or(0, |(_, n)| *n);
        let taken = (junk_total + operator_sent).saturating_sub(kernel);
        println!(
            "receiver thread: {cpu_s:.1} s of CPU during the {:.1} s flood ({:.0} % of one core), \
             {:.2} us per datagram taken from the socket ({taken})",
            flooded.as_secs_f64(),
            cpu_s / flooded.as_secs_f64().max(1e-9) * 100.0,
            cpu_s * 1e6 / taken.max(1) as f64
        );
    }
    let us = |ns: u64| ns as f64 / 1e3;
    let [p50, p99, p999, max] = f.lateness_ns;
    println!(
        "cycle: {} cycles, start lateness p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us; overruns {}",
        f.cycles,
        us(p50),
        us(p99),
        us(p999),
        us(max),
        f.overruns
    );
    if f.stops.is_empty() {
        println!("stops: none; final state {}", f.final_state);
    } else {
        println!(
            "stops: {}; final state {}",
            f.stops.join("; "),
            f.final_state
        );
    }
    let ok = f.accepted as f64 >= KEPT_TARGET * operator_sent as f64 && f.stops.is_empty();
    println!(
        "soak: {}: operator kept {kept:.2} % (target >= {:.0} %), {}",
        if ok { "PASS" } else { "FAIL" },
        KEPT_TARGET * 100.0,
        if f.stops.is_empty() {
            "no stop"
        } else {
            "stopped"
        }
    );
    Ok(ok)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(a: &[&str]) -> Vec<String> {
        a.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn options_parse_with_defaults_and_bounds() {
        let a = SoakArgs::parse(&[]).unwrap();
        assert_eq!((a.seconds, a.sources, a.fifo_priority), (60, 64, None));
        let a = SoakArgs::parse(&args(&[
            "--seconds",
            "5",
            "--senders",
            "3",
            "--fifo-priority",
            "80",
        ]))
        .unwrap();
        assert_eq!((a.seconds, a.senders, a.fifo_priority), (5, 3, Some(80)));
        let a = SoakArgs::parse(&args(&["--flood-cpus", "0,2-3,2"])).unwrap();
        assert_eq!(a.flood_cpus, [0, 2, 3]);
        let a = SoakArgs::parse(&args(&["--flood-cpus", "all"])).unwrap();
        assert!(a.flood_cpus.is_empty());
        for bad in [
            &["--seconds"][..],
            &["--seconds", "0"],
            &["--seconds", "x"],
            &["--senders", "0"],
            &["--flood", "1"],
            &["--flood-cpus", "x"],
            &["--flood-cpus", "3-1"],
            &["--flood-cpus", "1,"],
        ] {
            assert!(SoakArgs::parse(&args(bad)).is_err(), "{bad:?}");
        }
    }
}
