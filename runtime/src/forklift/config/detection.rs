//! The detection bounds a config promises, and the checks that keep each one true: the rates
//! and timeouts that realise a detection must fit within its bound, so a config whose status
//! poll cannot see an amplifier alarm in time (or whose encoders report too slowly for the
//! wheel loop it runs) is refused at load, naming both sides.
//!
//! | fault | bound | realised by |
//! | --- | --- | --- |
//! | silent axis | `stale_heartbeat_periods` x `heartbeat_rate_ms` <= 5000 ms | heartbeat watch, every cycle |
//! | amplifier alarm | `safety.amplifier_alarm_bound_ms` | status poll + poll round + worker tick + one cycle |
//! | stale wheel feedback (torque buses) | `safety.wheel_feedback_stale_ms` | >= 1.5 heartbeat periods, 3 encoder periods + one cycle |
//! | stale lift encoder | `safety.lift_encoder_stale_ms` | >= 3 lift periods + one cycle |
//! | operator link loss | `operator.deadman_timeout_ms` | deadman, every cycle |

use std::time::Duration;

use drivebus_drivers::serial::LineFraming;
use drivebus_protocol::mrj4::frame::{COMMAND_MIN_LEN, RESPONSE_MIN_LEN};
use drivebus_protocol::mrj4::{Request, StatusItem};

use super::ForkliftConfig;
use super::problem::{Bound, ConfigProblem, within_given};
use super::readable::{approx, readable};
use super::sections::{CanBus, SetpointKind};
use crate::forklift::machine::rates::cycle_division;

/// The longest any loss of contact or control (a silent axis, a silent operator, stale
/// feedback, an axis out of closed loop, a frozen process) may go undetected, ms: 5 s, 3.5 m at
/// the platform's 0.69 m/s operating speed.
pub const MAX_LOSS_DETECTION_MS: u32 = 5000;

/// How often the RS-422 worker looks for a due status poll (and the cycle's servo and reset
/// requests): a poll is at most this late, and polls come at most this often.
pub const RS422_WORKER_TICK: Duration = Duration::from_millis(10);

/// An amplifier starts its reply less than 800 µs after the request when the response delay is
/// off (docs/mrj4.md §1 \[C\]).
const REPLY_LATENCY_MAX_US: u64 = 800;

/// Feedback may cost the wheel loop at most this much phase at its fastest feedback filter.
const FEEDBACK_PHASE_LAG_DEG: f64 = 30.0;

/// Stale means missing this many consecutive updates (two lost frames or reads are not a fault).
const STALE_UPDATES: f64 = 3.0;

/// The wheel feedback watch sees that an axis still talks from a heartbeat more than half a
/// period after its last estimate: at most 1.5 heartbeat periods after it
/// (`crate::safety::wheel_feedback`).
const HEARTBEAT_EVIDENCE_PERIODS: f64 = 1.5;

/// The platform's maximum speed, m/s (paper Table 1; `limits.max_speed_m_s` is at most this).
pub const PLATFORM_MAX_SPEED_M_S: f64 = 2.5;

/// The detection bounds a loaded config promises, each checked at load against the rates that
/// realise it. A bound is the time from the fault to the stop leaving the machine's cycle: a
/// detection that runs once per cycle must fire once the fault is `bound - cycle_s` old.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectionBounds {
    /// One machine cycle (the faster loop's period), s.
    pub cycle_s: f64,
    /// An amplifier alarm causes its emergency stop within this, s
    /// (`safety.amplifier_alarm_bound_ms`).
    pub amplifier_alarm_s: f64,
    /// The worst case the status poll realises for an amplifier alarm, s: one poll period, one
    /// poll round on the line, the RS-422 worker's tick and one cycle (at most
    /// `amplifier_alarm_s`; assumes the line answers: a silent station is its own fault).
    pub amplifier_alarm_worst_s: f64,
    /// Encoder estimates absent or frozen (no new frame) while the heartbeats arrive stop the
    /// machine within this, s (`safety.wheel_feedback_stale_ms`; watched on buses with
    /// `setpoint = "torque"`, where the machine closes the wheel loops on those estimates).
    pub wheel_feedback_stale_s: f64,
    /// A lift encoder that stops reading, or stops changing while its carrier is commanded,
    /// stops the machine within this, s (`safety.lift_encoder_stale_ms`).
    pub lift_encoder_stale_s: f64,
    /// A silent axis (no heartbeat) stops the machine after this, s: the slowest bus's
    /// heartbeat period times `safety.stale_heartbeat_periods`.
    pub silent_node_s: f64,
    /// A silent operator link makes a controlled stop after this, s
    /// (`operator.deadman_timeout_ms`).
    pub operator_link_loss_s: f64,
}

/// The highest status poll rate the RS-422 worker keeps, Hz.
pub fn max_status_poll_hz() -> f64 {
    1.0 / RS422_WORKER_TICK.as_secs_f64()
}

fn cycle_s(c: &ForkliftConfig) -> f64 {
    let r = &c.rates;
    cycle_division(r.wheel_loop_hz, r.lift_loop_hz)
        .map_or(1.0 / r.wheel_loop_hz.max(r.lift_loop_hz), |d| {
            1.0 / d.cycle_hz
        })
}

/// The line time of one status poll round, s: per station an alarm read (`02`/`00`), a ready
/// read (`12`/`80`) and a read of the cumulative feedback pulses (`01`/`80`, compared with the
/// lift encoder, docs/safety.md §3.1), each a request and its reply on the wire at
/// `serial.baud`, the reply's latency and the configured turnaround guard.
pub fn poll_round_s(c: &ForkliftConfig) -> f64 {
    let framing = LineFraming::mrj4(c.serial.baud);
    let link = &c.mrj4.link;
    let latency_us = if link.response_delay_enabled {
        link.response_delay_min_us
    } else {
        REPLY_LATENCY_MAX_US
    };
    let overhead = Duration::from_micros(latency_us.saturating_add(link.turnaround_guard_us));
    let read = |request: Request| {
        let chars = COMMAND_MIN_LEN + RESPONSE_MIN_LEN + request.reply_kind().data_len();
        framing.wire_time(chars).saturating_add(overhead)
    };
    let per_station = read(Request::CurrentAlarm)
        .saturating_add(read(Request::OutputDevices))
        .saturating_add(read(Request::StatusValue(
            StatusItem::CumulativeFeedbackPulses,
        )));
    per_station.as_secs_f64() * c.serial.stations.len() as f64
}

/// The bounds of a checked config.
pub fn bounds(c: &ForkliftConfig) -> DetectionBounds {
    let s = &c.safety;
    let cycle = cycle_s(c);
    let slowest_heartbeat_ms = c.can.iter().map(|b| b.heartbeat_rate_ms).max().unwrap_or(0);
    DetectionBounds {
        cycle_s: cycle,
        amplifier_alarm_s: f64::from(s.amplifier_alarm_bound_ms) / 1e3,
        amplifier_alarm_worst_s: 1.0 / c.rates.status_poll_hz
            + poll_round_s(c)
            + RS422_WORKER_TICK.as_secs_f64()
            + cycle,
        wheel_feedback_stale_s: f64::from(s.wheel_feedback_stale_ms) / 1e3,
        lift_encoder_stale_s: f64::from(s.lift_encoder_stale_ms) / 1e3,
        silent_node_s: f64::from(slowest_heartbeat_ms) * f64::from(s.stale_heartbeat_periods) / 1e3,
        operator_link_loss_s: f64::from(c.operator.deadman_timeout_ms) / 1e3,
    }
}

/// Every promised bound against what realises it (run after the per-key range checks).
pub fn check(c: &ForkliftConfig) -> Result<(), ConfigProblem> {
    check_silent_node(c)?;
    check_amplifier_alarm(c)?;
    check_torque_feedback(c)?;
    check_wheel_feedback_stale(c)?;
    check_lift_encoder_stale(c)
}

fn ms(seconds: f64) -> String {
    format!("{} ms", approx(seconds * 1e3))
}

fn check_silent_node(c: &ForkliftConfig) -> Result<(), ConfigProblem> {
    let periods = f64::from(c.safety.stale_heartbeat_periods);
    let max_ms = f64::from(MAX_LOSS_DETECTION_MS) / periods;
    for (i, bus) in c.can.iter().enumerate() {
        within_given(
            format!("can[{i}].heartbeat_rate_ms"),
            f64::from(bus.heartbeat_rate_ms),
            Bound::closed(1.0, max_ms, "ms"),
            format!(
                "a silent axis stops the machine after safety.stale_heartbeat_periods = {} \
                 heartbeat periods, which must stay within {MAX_LOSS_DETECTION_MS} ms",
                readable(periods)
            ),
            &["safety.stale_heartbeat_periods"],
        )?;
    }
    Ok(())
}

fn check_amplifier_alarm(c: &ForkliftConfig) -> Result<(), ConfigProblem> {
    let round = poll_round_s(c);
    let tick = RS422_WORKER_TICK.as_secs_f64();
    let cycle = cycle_s(c);
    let fixed = round + tick + cycle;
    let bound_ms = f64::from(c.safety.amplifier_alarm_bound_ms);
    let bound = bound_ms / 1e3;
    // A poll comes at most once per worker tick, and a round must fit in its period.
    let shortest_period = tick.max(round);
    let terms = format!(
        "one poll round ({} stations x 3 reads at serial.baud = {}: {}) + the RS-422 worker's \
         tick ({}) + one cycle ({})",
        c.serial.stations.len(),
        c.serial.baud,
        ms(round),
        ms(tick),
        ms(cycle)
    );
    let least = shortest_period + fixed;
    if bound < least {
        return Err(ConfigProblem::OutOfRange {
            key: "safety.amplifier_alarm_bound_ms".into(),
            value: bound_ms,
            bound: Bound::closed((least * 1e3).ceil(), f64::from(MAX_LOSS_DETECTION_MS), "ms"),
            reason: format!(
                "no status poll rate keeps this bound: the fastest poll period ({}) + {terms} = \
                 {}; fix: raise the bound or serial.baud",
                ms(shortest_period),
                ms(least)
            ),
            related: vec!["rates.status_poll_hz".into(), "serial.baud".into()],
        });
    }
    within_given(
        "rates.status_poll_hz",
        c.rates.status_poll_hz,
        Bound::closed(1.0 / (bound - fixed), 1.0 / shortest_period, "Hz"),
        format!(
            "an amplifier alarm is seen at the next poll: one poll period + {terms} must stay \
             within safety.amplifier_alarm_bound_ms = {}, and a poll round must fit in a period",
            readable(bound_ms)
        ),
        &["safety.amplifier_alarm_bound_ms", "serial.baud"],
    )
}

/// The oldest wheel feedback the torque loop may act on, s: a delay `d` costs `360 f d` degrees
/// of phase at frequency `f`; at the loop's fastest feedback filter it may cost
/// [`FEEDBACK_PHASE_LAG_DEG`].
fn max_feedback_age_s(c: &ForkliftConfig) -> (f64, f64) {
    let g = &c.gains.wheel;
    let fastest_hz = g.feedback_hz.max(g.dob_hz);
    (FEEDBACK_PHASE_LAG_DEG / (360.0 * fastest_hz), fastest_hz)
}

fn check_torque_feedback(c: &ForkliftConfig) -> Result<(), ConfigProblem> {
    let wheel_s = 1.0 / c.rates.wheel_loop_hz;
    let (max_age, fastest_hz) = max_feedback_age_s(c);
    let max_period_ms = (max_age - wheel_s) * 1e3;
    for (i, bus) in c.can.iter().enumerate() {
        if bus.setpoint != SetpointKind::Torque {
            continue;
        }
        within_given(
            format!("can[{i}].encoder_rate_ms"),
            f64::from(bus.encoder_rate_ms),
            Bound::closed(1.0, max_period_ms, "ms"),
            format!(
                "setpoint = \"torque\" runs the velocity loop here on the drives' encoder \
                 estimates (without them it integrates toward its torque limit): an estimate is \
                 up to one encoder period + one wheel cycle (rates.wheel_loop_hz = {}: {}) old, \
                 which may cost at most {} degrees of phase at the loop's fastest feedback \
                 filter (gains.wheel.feedback_hz / dob_hz: {} Hz), i.e. {}",
                readable(c.rates.wheel_loop_hz),
                ms(wheel_s),
                readable(FEEDBACK_PHASE_LAG_DEG),
                readable(fastest_hz),
                ms(max_age)
            ),
            &[
                &format!("can[{i}].setpoint"),
                "rates.wheel_loop_hz",
                "gains.wheel.feedback_hz",
                "gains.wheel.dob_hz",
            ],
        )?;
    }
    Ok(())
}

fn check_wheel_feedback_stale(c: &ForkliftConfig) -> Result<(), ConfigProblem> {
    let torque: Vec<(usize, &CanBus)> = c
        .can
        .iter()
        .enumerate()
        .filter(|(_, b)| b.setpoint == SetpointKind::Torque)
        .collect();
    // Watched on torque buses only: with velocity setpoints the ODrive closes its loop on its
    // own encoder and reports that encoder's faults in its heartbeat.
    let Some(&(slowest, _)) = torque.iter().max_by_key(|(_, b)| b.encoder_rate_ms) else {
        return Ok(());
    };
    let cycle = cycle_s(c);
    // The watch's evidence that an axis still talks is a heartbeat more than half a heartbeat
    // period after its last estimate: it can fire 1.5 periods of the slowest bus after it.
    let (beat_bus, heartbeat_ms) = c
        .can
        .iter()
        .map(|b| b.heartbeat_rate_ms)
        .enumerate()
        .max_by_key(|(_, ms)| *ms)
        .unwrap_or((0, 0));
    let encoder_ms = torque
        .iter()
        .map(|(_, b)| b.encoder_rate_ms)
        .max()
        .unwrap_or(0);
    let evidence_ms = HEARTBEAT_EVIDENCE_PERIODS * f64::from(heartbeat_ms);
    let missed_ms = STALE_UPDATES * f64::from(encoder_ms);
    let lo_ms = evidence_ms.max(missed_ms) + cycle * 1e3;
    let g = &c.gains.wheel;
    // On the nominal plant at the torque limit (damping neglected) the rim accelerates at
    // R tau / J: the loop without feedback must be stopped before it reaches the platform's
    // maximum speed.
    let rim_m_s2 = c.geometry.wheel_radius_m * g.command_limit_nm / g.nominal_inertia;
    let runaway_ms = PLATFORM_MAX_SPEED_M_S / rim_m_s2 * 1e3;
    let bound = Bound::closed(
        lo_ms,
        runaway_ms.min(f64::from(MAX_LOSS_DETECTION_MS)),
        "ms",
    );
    let fix = if bound.is_empty() {
        "; no value fits: raise the heartbeat rate (can[].heartbeat_rate_ms) or lower \
         gains.wheel.command_limit_nm"
    } else {
        ""
    };
    within_given(
        "safety.wheel_feedback_stale_ms",
        f64::from(c.safety.wheel_feedback_stale_ms),
        bound,
        format!(
            "the watch names missing estimates once a heartbeat shows the axis still talks, up \
             to {} heartbeat periods (can[{beat_bus}].heartbeat_rate_ms = {heartbeat_ms}) after the last \
             estimate, and {} lost estimates (can[{slowest}].encoder_rate_ms = {encoder_ms}) are \
             not a fault, plus one cycle ({}); at most the time the torque loop without feedback \
             at gains.wheel.command_limit_nm = {} needs to run a free wheel (R tau / J = {} \
             m/s^2 at the rim) to the platform's {} m/s: {}{fix}",
            readable(HEARTBEAT_EVIDENCE_PERIODS),
            readable(STALE_UPDATES),
            ms(cycle),
            readable(g.command_limit_nm),
            approx(rim_m_s2),
            readable(PLATFORM_MAX_SPEED_M_S),
            ms(runaway_ms / 1e3)
        ),
        &[
            &format!("can[{beat_bus}].heartbeat_rate_ms"),
            &format!("can[{slowest}].encoder_rate_ms"),
            "gains.wheel.command_limit_nm",
        ],
    )
}

fn check_lift_encoder_stale(c: &ForkliftConfig) -> Result<(), ConfigProblem> {
    let cycle = cycle_s(c);
    let lift_s = 1.0 / c.rates.lift_loop_hz;
    let lo_ms = (STALE_UPDATES * lift_s + cycle) * 1e3;
    let unobserved_ms = c.safety.sync_error_limit_mm / c.limits.lift_speed_mm_s * 1e3;
    let bound = Bound::closed(
        lo_ms,
        unobserved_ms.min(f64::from(MAX_LOSS_DETECTION_MS)),
        "ms",
    );
    let fix = if bound.is_empty() {
        "; no value fits: raise rates.lift_loop_hz or safety.sync_error_limit_mm, or lower \
         limits.lift_speed_mm_s"
    } else {
        ""
    };
    within_given(
        "safety.lift_encoder_stale_ms",
        f64::from(c.safety.lift_encoder_stale_ms),
        bound,
        format!(
            "at least {} missed lift cycles (rates.lift_loop_hz = {}) + one cycle must pass \
             before the encoder is stale, and a carrier at limits.lift_speed_mm_s = {} may move \
             unobserved at most safety.sync_error_limit_mm = {} in that time ({}){fix}",
            readable(STALE_UPDATES),
            readable(c.rates.lift_loop_hz),
            readable(c.limits.lift_speed_mm_s),
            readable(c.safety.sync_error_limit_mm),
            ms(unobserved_ms / 1e3)
        ),
        &[
            "rates.lift_loop_hz",
            "limits.lift_speed_mm_s",
            "safety.sync_error_limit_mm",
        ],
    )
}
