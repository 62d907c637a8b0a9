//! `drivebus run --tui`: the live view of the running machine, fed from the run's status (the
//! status side calls it a few times a second, never the cycle): the machine, operator link and
//! RS-422 rows, the bus load, the wheel speeds (velocity) and lift positions (position); q stops
//! the run as Ctrl-C does (in order: axes idle, amplifiers servo off).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use drivebus_runtime::forklift::runner::{RunEvent, RunSink, RunStatus};
use drivebus_runtime::safety::StopState;

use super::dashboard::{Dashboard, Row, SignalKind};
use super::terminal::LiveTerminal;
use crate::error::ToolError;

/// The wheels in the machine's order.
const WHEELS: [&str; 4] = ["FL", "FR", "RL", "RR"];

/// The live view of a run (see the module docs).
pub struct RunView {
    view: Dashboard,
    terminal: LiveTerminal,
    stop: Arc<AtomicBool>,
    rates: Rates,
    last_event: String,
}

/// The counts of the previous status, for the operator link's and the RS-422 side's rates.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rates {
    previous: Option<(f64, u64, u64)>,
    operator_hz: f64,
    rs422_hz: f64,
}

impl Rates {
    /// Datagrams accepted and RS-422 polls per second since the previous status.
    fn update(&mut self, status: &RunStatus) {
        let now = (status.cycle.at_s, status.link.accepted, status.rs422.polls);
        if let Some((t, accepted, polls)) = self.previous {
            let dt_s = now.0 - t;
            if dt_s > 0.0 {
                self.operator_hz = now.1.saturating_sub(accepted) as f64 / dt_s;
                self.rs422_hz = now.2.saturating_sub(polls) as f64 / dt_s;
            }
        }
        self.previous = Some(now);
    }
}

impl RunView {
    /// Take over the terminal for the run titled `title`; a key q sets `stop`.
    pub fn open(title: &str, stop: Arc<AtomicBool>) -> Result<Self, ToolError> {
        let mut view = Dashboard::new(
            format!("drivebus run  {title}"),
            SignalKind::Velocity,
            &[
                (SignalKind::Velocity, "rad/s"),
                (SignalKind::Position, "mm"),
            ],
        );
        view.name_header = "part".into();
        Ok(Self {
            view,
            terminal: LiveTerminal::open()?,
            stop,
            rates: Rates::default(),
            last_event: "-".into(),
        })
    }
}

/// The rows and signals of `status` into `d`.
pub fn fill(d: &mut Dashboard, status: &RunStatus, rates: &mut Rates, last_event: &str) {
    rates.update(status);
    let c = &status.cycle;
    let state = c.state.map_or("-", StopState::name);
    d.summary = format!(
        "bus load {:.1} %  {} frames  late p99 {:.1} us  sync {:+.3} mm  last event: {last_event}",
        status.bus_load_pct,
        status.bus_frames,
        c.lateness_p99_ns as f64 / 1e3,
        status.sync_error_mm(),
    );
    d.rows = vec![
        Row {
            name: "machine".into(),
            state: state.into(),
            errors: format!("{}", status.errors()),
            rate_hz: status.cycle_hz,
            fault: matches!(c.state, Some(StopState::EmergencyStop)),
        },
        Row {
            name: "operator".into(),
            state: format!("{} accepted", status.link.accepted),
            errors: format!("{} dropped", status.link.dropped()),
            rate_hz: rates.operator_hz,
            fault: false,
        },
        Row {
            name: "RS-422".into(),
            state: format!(
                "{} polls {} servo writes",
                status.rs422.polls, status.rs422.servo_writes
            ),
            errors: format!("{}", status.rs422.errors),
            rate_hz: rates.rs422_hz,
            fault: status.rs422.errors > 0,
        },
    ];
    for (name, v) in WHEELS.iter().zip(c.wheel_speed_rad_s) {
        d.push(SignalKind::Velocity, name, c.at_s, v);
    }
    d.push(SignalKind::Position, "lift master", c.at_s, c.lift_mm[0]);
    d.push(SignalKind::Position, "lift slave", c.at_s, c.lift_mm[1]);
    d.push(
        SignalKind::Position,
        "lift reference",
        c.at_s,
        c.lift_reference_mm,
    );
}

impl RunSink for RunView {
    fn status(&mut self, status: &RunStatus) {
        fill(&mut self.view, status, &mut self.rates, &self.last_event);
        // A terminal that cannot be drawn on or read leaves the run running (the report has
        // everything); q and Ctrl-C stop it in order.
        let _ = self.terminal.draw(&self.view);
        if self.terminal.keys(&mut self.view).unwrap_or(false) {
            self.stop.store(true, Ordering::SeqCst);
        }
    }

    fn event(&mut self, event: &RunEvent) {
        self.last_event = event.to_string();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivebus_runtime::forklift::runner::CycleStatus;

    #[test]
    fn a_status_fills_the_rows_and_the_wheel_and_lift_traces() {
        let mut d = Dashboard::new(
            "t",
            SignalKind::Velocity,
            &[
                (SignalKind::Velocity, "rad/s"),
                (SignalKind::Position, "mm"),
            ],
        );
        let status = RunStatus {
            cycle: CycleStatus {
                at_s: 2.0,
                state: Some(StopState::Running),
                wheel_speed_rad_s: [1.0, 2.0, 3.0, 4.0],
                lift_mm: [10.0, 10.5],
                lift_reference_mm: 10.2,
                ..CycleStatus::default()
            },
            cycle_hz: 1000.0,
            ..RunStatus::default()
        };
        let mut rates = Rates::default();
        fill(&mut d, &status, &mut rates, "-");
        assert_eq!(d.rows[0].state, "running");
        assert_eq!(d.rows[0].rate_hz, 1000.0);
        // The operator's rate from the accepted datagrams between two statuses.
        let mut later = status;
        later.cycle.at_s = 2.5;
        later.link.accepted = status.link.accepted + 10;
        later.rs422.polls = status.rs422.polls + 25;
        fill(&mut d, &later, &mut rates, "-");
        assert_eq!(d.rows[1].rate_hz, 20.0);
        assert_eq!(d.rows[2].rate_hz, 50.0);
        assert_eq!(d.rows[2].state, "25 polls 0 servo writes");
        let v = d.chosen_signal().expect("velocity");
        let labels: Vec<&str> = v.traces.iter().map(|t| t.label.as_str()).collect();
        assert_eq!(labels, ["FL", "FR", "RL", "RR"]);
        assert_eq!(v.traces[3].points.front(), Some(&(2.0, 4.0)));
        assert_eq!(v.traces[3].points.back(), Some(&(2.5, 4.0)));
        assert!(d.summary.contains("sync -0.500 mm"), "{}", d.summary);
    }
}
