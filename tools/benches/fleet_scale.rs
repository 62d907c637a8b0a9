//! The fleet at scale (issue 16, Measure): for N simulated machines (`drivebus fleet sim`, each
//! its own `drivebus run` process) joined through a Zenoh router on loopback, the status
//! documents delivered per second against those expected, the operator-command latency from
//! publish to the machine's mailbox (p50/p99, from the machines' own `command_age_us`), CPU and
//! memory per machine; then the latency of one machine's commands over Zenoh against UDP.
//!
//! `cargo bench -p drivebus-tools --bench fleet_scale [-- --sizes 1,20,100 --window-s 20
//! --loop-hz 250]` (or env `FLEET_SIZES`, `FLEET_WINDOW_S`, `FLEET_LOOP_HZ`; `--sizes none`
//! for the latency comparison alone). The machines are `drivebus fleet sim`'s: a 4 ms plant
//! tick and no bus monitor (what a machine costs, README). Every figure is printed with the
//! host's load average. Prints; asserts nothing about speed.

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use drivebus_runtime::fleet::{FleetClient, SessionMode, SessionSettings, StatusSample};
use drivebus_runtime::operator::{LeaseRequest, LinkKey, OperatorIntent, OperatorSender};

/// The built-in demo key (the simulated machines' `[operator] key`).
const DEMO_KEY: &str = "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f";

/// Commands per second sent to each machine while measuring.
const COMMAND_HZ: f64 = 5.0;

struct Killed(Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .arg("-INT")
            .arg(self.0.id().to_string())
            .status();
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline && matches!(self.0.try_wait(), Ok(None)) {
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("free port")
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// utime + stime of `pid`, s.
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = stat.rsplit_once(") ").map_or("", |(_, r)| r);
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    // SAFETY: sysconf has no memory-safety preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    ticks / if hz > 0 { hz as f64 } else { 100.0 }
}

/// Resident memory of `pid`, MiB.
fn rss_mib(pid: u32) -> f64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

/// The host's load averages (1, 5, 15 min), as /proc/loadavg says them.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".to_owned())
}

/// The value after `flag` on the command line (`cargo bench ... -- --sizes 1,20`), else
/// `default`.
fn arg_or<T: std::str::FromStr>(flag: &str, default: T) -> T {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[derive(Default)]
struct Seen {
    statuses: HashMap<String, u64>,
    accepted: HashMap<String, u64>,
    ages_us: Vec<f64>,
    /// The bytes of the status documents (as JSON again: the machines' own encoding).
    status_bytes: u64,
}

fn client(endpoint: &str) -> FleetClient {
    let settings = SessionSettings {
        connect: vec![endpoint.to_owned()],
        mode: SessionMode::Client,
        ..SessionSettings::default()
    };
    FleetClient::open("default", &settings, Duration::from_secs(10)).expect("client")
}

/// Record statuses and every new command age (once per increase of `accepted`).
fn watch(client: &FleetClient, seen: &Arc<Mutex<Seen>>) -> drivebus_runtime::fleet::Subscription {
    let seen = Arc::clone(seen);
    client
        .watch_status(None, move |s| {
            if let StatusSample::Status(s) = s {
                let mut seen = seen.lock().unwrap_or_else(PoisonError::into_inner);
                *seen.statuses.entry(s.machine.clone()).or_default() += 1;
                seen.status_bytes += serde_json::to_string(&*s).map_or(0, |t| t.len() as u64);
                let before = seen
                    .accepted
                    .insert(s.machine.clone(), s.operator_link.accepted);
                if before.is_some_and(|b| s.operator_link.accepted > b)
                    && let Some(age) = s.command_age_us
                {
                    seen.ages_us.push(age);
                }
            } else if let StatusSample::Malformed { key, reason } = s {
                eprintln!("fleet bench: a malformed status on {key}: {reason}");
            }
        })
        .expect("watch")
}

fn scale(n: u32, loop_hz: f64, window_s: f64) {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut sim = Command::new(env!("CARGO_BIN_EXE_drivebus"))
        .args([
            "fleet",
            "sim",
            "--machines",
            &n.to_string(),
            "--listen",
            &endpoint,
        ])
        .args(["--loop-hz", &loop_hz.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit()) // a machine that ends is reported there
        .spawn()
        .expect("fleet sim");
    let stdout = sim.stdout.take().expect("stdout");
    let sim = Killed(sim);
    let mut pids = Vec::new();
    for line in BufReader::new(stdout).lines().map_while(Result::ok) {
        if let Some(pid) = line
            .split(" pid ")
            .nth(1)
            .and_then(|p| p.trim().parse::<u32>().ok())
        {
            pids.push(pid);
        }
        if line.starts_with("fleet ") {
            break;
        }
    }
    assert_eq!(
        pids.len(),
        n as usize,
        "fleet sim started {} machines",
        pids.len()
    );
    let client = client(&endpoint);
    let seen = Arc::new(Mutex::new(Seen::default()));
    let _sub = watch(&client, &seen);
    // Every machine up (fleet sim starts one every 50 ms; each brings up its drives).
    let started = Instant::now();
    let deadline = started + Duration::from_secs(30 + u64::from(n) / 2);
    loop {
        let up = seen
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .statuses
            .len();
        if up == n as usize {
            break;
        }
        if Instant::now() >= deadline {
            let ls = Command::new(env!("CARGO_BIN_EXE_drivebus"))
                .args(["fleet", "ls", "--zenoh", &endpoint])
                .output();
            panic!(
                "only {up} of {n} machines published on {endpoint} within {:?} (load {}); fleet ls: {ls:?}",
                deadline - started,
                load_average()
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let up_s = started.elapsed().as_secs_f64();
    let key = LinkKey::from_hex(DEMO_KEY, "demo").expect("key");
    let mut commanders: Vec<_> = (1..=n)
        .map(|i| {
            client
                .commander(&format!("sim-{i:03}"), &key, 1)
                .expect("commander")
        })
        .collect();
    *seen.lock().unwrap_or_else(PoisonError::into_inner) = Seen::default();
    let load0 = load_average();
    let machines_cpu0: f64 = pids.iter().map(|&p| cpu_s(p)).sum();
    let router_cpu0 = cpu_s(sim.0.id());
    let t0 = Instant::now();
    let period = Duration::from_secs_f64(1.0 / COMMAND_HZ);
    let mut next = t0;
    while t0.elapsed().as_secs_f64() < window_s {
        for c in &mut commanders {
            let _ = c.send(&OperatorIntent::default(), LeaseRequest::None);
        }
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    let elapsed_s = t0.elapsed().as_secs_f64();
    let machines_cpu1: f64 = pids.iter().map(|&p| cpu_s(p)).sum();
    let router_cpu1 = cpu_s(sim.0.id());
    let rss: f64 = pids.iter().map(|&p| rss_mib(p)).sum();
    let mut seen = std::mem::take(&mut *seen.lock().unwrap_or_else(PoisonError::into_inner));
    let delivered: u64 = seen.statuses.values().sum();
    let expected = f64::from(n) * 10.0 * elapsed_s;
    println!(
        "fleet N={n:>3} (loop {loop_hz} Hz, all up {up_s:.1} s after the start, window {elapsed_s:.1} s, load average {load0} at its start, {} at its end): \
         status {:.0}/s delivered of {:.0}/s expected ({:.1} %), \
         command publish->mailbox p50 {:.0} us p99 {:.0} us ({} samples), CPU {:.2} % of a core per machine, \
         RSS {:.1} MiB per machine; the router (fleet sim) {:.1} % of a core; a status {:.0} bytes",
        load_average(),
        delivered as f64 / elapsed_s,
        expected / elapsed_s,
        delivered as f64 / expected * 100.0,
        quantile(&mut seen.ages_us, 0.5),
        quantile(&mut seen.ages_us, 0.99),
        seen.ages_us.len(),
        (machines_cpu1 - machines_cpu0) / elapsed_s / f64::from(n) * 100.0,
        rss / f64::from(n),
        (router_cpu1 - router_cpu0) / elapsed_s * 100.0,
        seen.status_bytes as f64 / delivered.max(1) as f64,
    );
}

/// One machine (the built-in simulated machine at its own rates) and its command ages over
/// Zenoh and over UDP, alternating windows.
fn zenoh_vs_udp(window_s: f64) {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut run = Command::new(env!("CARGO_BIN_EXE_drivebus"))
        .args([
            "run",
            "--mission",
            "none",
            "--duration",
            "600",
            "--machine",
            "lat",
        ])
        .args(["--zenoh-listen", &endpoint])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run");
    let stderr = run.stderr.take().expect("stderr");
    let _run = Killed(run);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    let target = loop {
        let l = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("run's drive-it line");
        if let Some(rest) = l.trim().strip_prefix("drive it: drivebus teleop --target ") {
            break rest.split(' ').next().unwrap_or_default().to_owned();
        }
    };
    std::thread::spawn(move || while rx.recv().is_ok() {});
    let client = client(&endpoint);
    let seen = Arc::new(Mutex::new(Seen::default()));
    let _sub = watch(&client, &seen);
    let key = LinkKey::from_hex(DEMO_KEY, "demo").expect("key");
    let mut zenoh = client.commander("lat", &key, 1).expect("commander");
    let mut udp = OperatorSender::connect(&target, key).expect("udp");
    let mut results = Vec::new();
    for (name, via_zenoh) in [
        ("zenoh", true),
        ("udp", false),
        ("zenoh", true),
        ("udp", false),
    ] {
        seen.lock()
            .unwrap_or_else(PoisonError::into_inner)
            .ages_us
            .clear();
        let t0 = Instant::now();
        while t0.elapsed().as_secs_f64() < window_s / 2.0 {
            if via_zenoh {
                let _ = zenoh.send(&OperatorIntent::default(), LeaseRequest::None);
            } else {
                let _ = udp.send(&OperatorIntent::default());
            }
            std::thread::sleep(Duration::from_secs_f64(1.0 / COMMAND_HZ));
        }
        let ages = std::mem::take(&mut seen.lock().unwrap_or_else(PoisonError::into_inner).ages_us);
        results.push((name, ages));
    }
    for name in ["zenoh", "udp"] {
        let mut all: Vec<f64> = results
            .iter()
            .filter(|(n, _)| *n == name)
            .flat_map(|(_, a)| a.iter().copied())
            .collect();
        println!(
            "one machine, command publish->mailbox over {name:>5}: p50 {:.0} us p99 {:.0} us ({} samples; load average {})",
            quantile(&mut all, 0.5),
            quantile(&mut all, 0.99),
            all.len(),
            load_average()
        );
    }
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` runs this with nothing to check.
    if std::env::args().any(|a| a == "--test" || a == "--list") {
        return;
    }
    let sizes: String = arg_or("--sizes", env_or("FLEET_SIZES", "1,20,100".to_owned()));
    let loop_hz: f64 = arg_or("--loop-hz", env_or("FLEET_LOOP_HZ", 250.0));
    let window_s: f64 = arg_or("--window-s", env_or("FLEET_WINDOW_S", 20.0));
    println!(
        "fleet_scale: machines as `drivebus fleet sim` runs them (each a `drivebus run` process: \
         its plant with a 4 ms physics tick, the runner at {loop_hz} Hz, its operator link and \
         Zenoh session, no bus monitor), one started every 50 ms; load average {} before",
        load_average()
    );
    for n in sizes
        .split(',')
        .filter_map(|s| s.trim().parse::<u32>().ok())
    {
        scale(n, loop_hz, window_s);
    }
    zenoh_vs_udp(window_s);
}
