//! `drivebus fleet ls`: the machines present, each with its state, lease holder and the age of
//! its last status.

use std::collections::BTreeMap;
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

use clap::Args;
use drivebus_runtime::fleet::{FleetStatus, StatusSample};
use drivebus_runtime::operator::unix_time_us;

use super::ConnectArgs;
use crate::cmd::output::emit;
use crate::error::ToolError;

/// Arguments of `drivebus fleet ls`.
#[derive(Debug, Args)]
#[command(after_help = "Example:\n  drivebus fleet ls --zenoh tcp/192.168.1.10:7447")]
pub struct LsArgs {
    /// The fleet.
    #[command(flatten)]
    pub connect: ConnectArgs,
    /// Print JSON (one document, `"schema": 1`).
    #[arg(long)]
    pub json: bool,
    /// How long to wait for each machine's first status, ms.
    #[arg(long, default_value_t = 1500)]
    pub wait_ms: u64,
}

/// Statuses by machine, and a condition variable signalled on each.
pub type Latest = Arc<(Mutex<BTreeMap<String, FleetStatus>>, Condvar)>;

/// Wait until every one of `machines` has a status in `latest`, or `timeout`.
pub fn wait_for_all(latest: &Latest, machines: &[String], timeout: Duration) {
    let deadline = Instant::now() + timeout;
    let (lock, cv) = &**latest;
    let mut map = lock.lock().unwrap_or_else(PoisonError::into_inner);
    while !machines.iter().all(|m| map.contains_key(m)) {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return;
        }
        map = cv
            .wait_timeout(map, left)
            .unwrap_or_else(PoisonError::into_inner)
            .0;
    }
}

/// Run `drivebus fleet ls`.
pub fn run(args: &LsArgs) -> Result<(), ToolError> {
    let client = args.connect.open()?;
    let latest: Latest = Arc::default();
    let _sub = {
        let latest = Arc::clone(&latest);
        client
            .watch_status(None, move |sample| {
                if let StatusSample::Status(s) = sample {
                    let (lock, cv) = &*latest;
                    lock.lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .insert(s.machine.clone(), *s);
                    cv.notify_all();
                }
            })
            .map_err(super::tool_error)?
    };
    let machines = client.machines().map_err(super::tool_error)?;
    wait_for_all(&latest, &machines, Duration::from_millis(args.wait_ms));
    let map = latest
        .0
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .clone();
    let now_us = unix_time_us();
    let rows: Vec<serde_json::Value> = machines
        .iter()
        .map(|m| {
            let s = map.get(m);
            serde_json::json!({
                "machine": m,
                "safety": s.map(|s| s.safety.clone()),
                "stop_reason": s.and_then(|s| s.stop_reason.clone()),
                "operator": s.and_then(|s| s.operator),
                "status_age_s": s.map(|s| now_us.saturating_sub(s.sent_unix_us) as f64 / 1e6),
            })
        })
        .collect();
    if args.json {
        let doc = serde_json::json!({ "schema": 1, "fleet": client.fleet(), "machines": rows });
        return emit(&format!("{doc}\n"));
    }
    let mut t = format!(
        "fleet {}: {} machine(s)\n{:<20} {:<10} {:<18} {:>8} {:>10}\n",
        client.fleet(),
        machines.len(),
        "MACHINE",
        "SAFETY",
        "STOP",
        "LEASE",
        "STATUS AGE"
    );
    for (m, r) in machines.iter().zip(&rows) {
        let text = |v: &serde_json::Value| v.as_str().unwrap_or("-").to_owned();
        t.push_str(&format!(
            "{:<20} {:<10} {:<18} {:>8} {:>10}\n",
            m,
            text(&r["safety"]),
            text(&r["stop_reason"]),
            r["operator"]
                .as_u64()
                .map_or("-".to_owned(), |o| o.to_string()),
            r["status_age_s"]
                .as_f64()
                .map_or("no status".to_owned(), |a| format!("{a:.2} s")),
        ));
    }
    emit(&t)
}
