//! The documents a machine publishes: its status (docs/json/fleet-status.md), its events, its
//! info, and the VDA 5050 `state` view of its status.

use serde::{Deserialize, Serialize};

use crate::forklift::runner::{RunEvent, RunStatus};
use crate::operator::LinkCounts;
use crate::safety::StopState;

/// The status document's schema version.
pub const STATUS_SCHEMA: u32 = 1;

/// The position a machine's odometry has reached since it started.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct OdometryDoc {
    /// x, m.
    pub x_m: f64,
    /// y, m.
    pub y_m: f64,
    /// Heading, degrees.
    pub heading_deg: f64,
}

/// The operator link's counts in the status (both transports, one gate).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct OperatorLinkDoc {
    /// Accepted commands.
    pub accepted: u64,
    /// Dropped: bad HMAC tag (wrong key, altered, or meant for another machine).
    pub forged: u64,
    /// Dropped: sequence not increasing.
    pub replayed: u64,
    /// Dropped: timestamp outside the window.
    pub stale: u64,
    /// Dropped: wrong size or content.
    pub malformed: u64,
    /// Dropped: over the source's rate limit.
    pub rate_limited: u64,
    /// Dropped: sequence number jumped more than the window.
    pub seq_jump: u64,
    /// Refused: another operator holds the control lease.
    pub lease_refused: u64,
}

impl From<LinkCounts> for OperatorLinkDoc {
    fn from(c: LinkCounts) -> Self {
        Self {
            accepted: c.accepted,
            forged: c.forged,
            replayed: c.replayed,
            stale: c.stale,
            malformed: c.malformed,
            rate_limited: c.rate_limited,
            seq_jump: c.seq_jump,
            lease_refused: c.lease_refused,
        }
    }
}

/// A machine's status on `drivebus/{fleet}/{machine}/status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetStatus {
    /// [`STATUS_SCHEMA`].
    pub schema: u32,
    /// The fleet.
    pub fleet: String,
    /// The machine.
    pub machine: String,
    /// The machine's cycle time, s.
    pub t_s: f64,
    /// The publisher's wall clock, UNIX µs (for the age of a status).
    pub sent_unix_us: u64,
    /// The stop state's name (`disabled`, `running`, `stopping`, `stopped`, ...).
    pub safety: String,
    /// The latched stop's reason, or null.
    pub stop_reason: Option<String>,
    /// Measured wheel speeds, rad/s (FL, FR, RL, RR).
    pub wheels_rad_s: [f64; 4],
    /// Carrier positions, mm (master, slave).
    pub lift_mm: [f64; 2],
    /// Master minus slave, mm.
    pub sync_error_mm: f64,
    /// The odometry's pose.
    pub odometry: OdometryDoc,
    /// CAN bus load, percent, or null when not measured.
    pub bus_load_pct: Option<f64>,
    /// Cycle start lateness, 99th percentile since the last status, µs.
    pub lateness_p99_us: f64,
    /// The control lease holder's operator id, or null.
    pub operator: Option<u16>,
    /// The operator link's counts.
    pub operator_link: OperatorLinkDoc,
    /// The newest accepted command's age when it reached the mailbox, µs (the machine's clock
    /// minus the datagram's timestamp), or null before the first.
    pub command_age_us: Option<f64>,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn zero_if_nan(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

impl FleetStatus {
    /// The status of `machine` in `fleet` from the run's status, the lease holder `operator`.
    pub fn from_run(
        fleet: &str,
        machine: &str,
        s: &RunStatus,
        operator: Option<u16>,
        command_age_us: Option<i64>,
        sent_unix_us: u64,
    ) -> Self {
        let c = &s.cycle;
        let pose = c.odometry.pose;
        Self {
            schema: STATUS_SCHEMA,
            fleet: fleet.to_owned(),
            machine: machine.to_owned(),
            t_s: zero_if_nan(c.at_s),
            sent_unix_us,
            safety: c.state.map_or("-", StopState::name).to_owned(),
            stop_reason: c.last_stop.map(|r| r.reason.name().to_owned()),
            wheels_rad_s: c.wheel_speed_rad_s.map(zero_if_nan),
            lift_mm: c.lift_mm.map(zero_if_nan),
            sync_error_mm: zero_if_nan(s.sync_error_mm()),
            odometry: OdometryDoc {
                x_m: zero_if_nan(pose.x_m),
                y_m: zero_if_nan(pose.y_m),
                heading_deg: zero_if_nan(pose.heading_rad.to_degrees()),
            },
            bus_load_pct: finite(s.bus_load_pct),
            lateness_p99_us: c.lateness_p99_ns as f64 / 1e3,
            operator,
            operator_link: s.link.into(),
            command_age_us: command_age_us.map(|a| a as f64),
        }
    }
}

/// An event on `drivebus/{fleet}/{machine}/events`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetEvent {
    /// [`STATUS_SCHEMA`].
    pub schema: u32,
    /// The machine.
    pub machine: String,
    /// When, s on the machine's cycle clock.
    pub t_s: f64,
    /// Where it came from (`safety`, `rs422`, `can`, `operator`, `fleet`).
    pub source: String,
    /// What happened, in words.
    pub text: String,
}

impl FleetEvent {
    /// The document of a run event of `machine`.
    pub fn from_run(machine: &str, e: &RunEvent) -> Self {
        Self {
            schema: STATUS_SCHEMA,
            machine: machine.to_owned(),
            t_s: zero_if_nan(e.at_s),
            source: e.kind.source().to_owned(),
            text: e.kind.to_string(),
        }
    }
}

/// The VDA 5050 (2.0) `state` fields that correspond to the status; what the standard needs
/// and the machine does not have (orders, nodes, edges, actions, battery) is empty or zero.
pub fn vda5050_state(s: &FleetStatus, header_id: u64) -> serde_json::Value {
    let estop = s.stop_reason.as_deref() == Some("estop_command");
    let errors: Vec<serde_json::Value> = s
        .stop_reason
        .iter()
        .map(|reason| {
            serde_json::json!({
                "errorType": reason,
                "errorLevel": if s.safety == "stopped" || s.safety == "estop" { "FATAL" } else { "WARNING" },
                "errorDescription": format!("the machine stopped: {reason}"),
                "errorReferences": [],
            })
        })
        .collect();
    serde_json::json!({
        "headerId": header_id,
        "timestamp": iso8601_utc(s.sent_unix_us),
        "version": "2.0.0",
        "manufacturer": "drivebus",
        "serialNumber": s.machine,
        "orderId": "",
        "orderUpdateId": 0,
        "lastNodeId": "",
        "lastNodeSequenceId": 0,
        "driving": s.wheels_rad_s.iter().any(|w| w.abs() > 0.05),
        "paused": false,
        "newBaseRequest": false,
        "operatingMode": "MANUAL",
        "nodeStates": [],
        "edgeStates": [],
        "actionStates": [],
        "agvPosition": {
            "x": s.odometry.x_m,
            "y": s.odometry.y_m,
            "theta": s.odometry.heading_deg.to_radians(),
            "mapId": "odometry",
            "positionInitialized": false,
        },
        "batteryState": { "batteryCharge": 0.0, "charging": false },
        "errors": errors,
        "information": [],
        "loads": [],
        "safetyState": {
            "eStop": if estop { "REMOTE" } else { "NONE" },
            "fieldViolation": false,
        },
    })
}

/// UNIX µs as `YYYY-MM-DDTHH:MM:SS.mmmZ` (the proleptic Gregorian calendar, UTC).
pub fn iso8601_utc(unix_us: u64) -> String {
    let secs = unix_us / 1_000_000;
    let ms = (unix_us % 1_000_000) / 1000;
    let days = i64::try_from(secs / 86_400).unwrap_or(0);
    let rem = secs % 86_400;
    // Howard Hinnant's days-to-civil.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{ms:03}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso8601_of_known_instants() {
        assert_eq!(iso8601_utc(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(iso8601_utc(951_782_400_123_000), "2000-02-29T00:00:00.123Z");
        assert_eq!(
            iso8601_utc(1_797_552_000_000_000),
            "2026-12-18T00:00:00.000Z"
        );
    }

    #[test]
    fn the_status_round_trips_and_the_vda_view_has_the_estop() {
        let mut run = RunStatus::default();
        run.cycle.state = Some(StopState::Running);
        run.bus_load_pct = f64::NAN;
        run.link.lease_refused = 3;
        let s = FleetStatus::from_run("default", "m1", &run, Some(7), Some(250), 1_000_000);
        let text = serde_json::to_string(&s).unwrap();
        assert!(text.contains("\"bus_load_pct\":null"), "{text}");
        let back: FleetStatus = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.operator_link.lease_refused, 3);
        let mut stopped = s.clone();
        stopped.stop_reason = Some("estop_command".into());
        let v = vda5050_state(&stopped, 5);
        assert_eq!(v["safetyState"]["eStop"], "REMOTE");
        assert_eq!(v["errors"][0]["errorType"], "estop_command");
        assert_eq!(vda5050_state(&s, 6)["safetyState"]["eStop"], "NONE");
    }
}
