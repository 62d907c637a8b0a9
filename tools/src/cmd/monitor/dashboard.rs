//! What the live view shows, whatever feeds it: rows of things on the bus (an ODrive node, or
//! the running machine's parts) with their state, errors and frame rate, one summary line (the
//! bus load), and time series of a few signals of which one is plotted.

use std::collections::VecDeque;

/// Points kept per trace (older ones are dropped): a minute at 100 Hz.
pub const TRACE_POINTS: usize = 6000;

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Row {
    /// What it is (`node 0`, `FL`).
    pub name: String,
    /// Its state (`CLOSED_LOOP_CONTROL`, `running`).
    pub state: String,
    /// Its errors (`none`, the error word).
    pub errors: String,
    /// Frames (or statuses) per second from it.
    pub rate_hz: f64,
    /// Whether the row shows a fault (drawn highlighted).
    pub fault: bool,
}

/// The signal kinds one can plot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SignalKind {
    /// Velocity estimates.
    Velocity,
    /// Motor currents.
    Current,
    /// Positions.
    Position,
}

impl SignalKind {
    /// Every kind, in the order of the keys.
    pub const ALL: [SignalKind; 3] = [
        SignalKind::Velocity,
        SignalKind::Current,
        SignalKind::Position,
    ];

    /// The kind's name.
    pub const fn name(self) -> &'static str {
        match self {
            SignalKind::Velocity => "velocity",
            SignalKind::Current => "current",
            SignalKind::Position => "position",
        }
    }

    /// The key that chooses it.
    pub const fn key(self) -> char {
        match self {
            SignalKind::Velocity => 'v',
            SignalKind::Current => 'c',
            SignalKind::Position => 'p',
        }
    }
}

/// One trace of a signal: a label and its latest points `(s, value)`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Legend label.
    pub label: String,
    /// The points, oldest first.
    pub points: VecDeque<(f64, f64)>,
}

/// A signal: its unit and traces.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// Which one.
    pub kind: SignalKind,
    /// Its unit (`rev/s`, `A`).
    pub unit: String,
    /// Its traces.
    pub traces: Vec<Trace>,
}

/// Everything the live view draws.
#[derive(Debug, Clone, PartialEq)]
pub struct Dashboard {
    /// The title line.
    pub title: String,
    /// The summary line (bus load, frame rate, errors).
    pub summary: String,
    /// The table's header of the name column (`node`, `part`).
    pub name_header: String,
    /// The table.
    pub rows: Vec<Row>,
    /// The signals (one per kind at most).
    pub signals: Vec<Signal>,
    /// The signal plotted.
    pub chosen: SignalKind,
    /// Seconds of history plotted.
    pub window_s: f64,
    /// The latest time seen, s.
    pub now_s: f64,
}

impl Dashboard {
    /// An empty dashboard titled `title`, plotting `chosen`, with a signal of each `(kind, unit)`.
    pub fn new(title: impl Into<String>, chosen: SignalKind, units: &[(SignalKind, &str)]) -> Self {
        Self {
            title: title.into(),
            summary: String::new(),
            name_header: "node".into(),
            rows: Vec::new(),
            signals: units
                .iter()
                .map(|(kind, unit)| Signal {
                    kind: *kind,
                    unit: (*unit).to_owned(),
                    traces: Vec::new(),
                })
                .collect(),
            chosen,
            window_s: 10.0,
            now_s: 0.0,
        }
    }

    /// Add the point `(at_s, value)` to trace `label` of signal `kind` (made on first use).
    pub fn push(&mut self, kind: SignalKind, label: &str, at_s: f64, value: f64) {
        self.now_s = self.now_s.max(at_s);
        let Some(signal) = self.signals.iter_mut().find(|s| s.kind == kind) else {
            return;
        };
        let trace = match signal.traces.iter().position(|t| t.label == label) {
            Some(i) => &mut signal.traces[i],
            None => {
                signal.traces.push(Trace {
                    label: label.to_owned(),
                    points: VecDeque::new(),
                });
                signal.traces.sort_by(|a, b| a.label.cmp(&b.label));
                let i = signal
                    .traces
                    .iter()
                    .position(|t| t.label == label)
                    .unwrap_or(0);
                &mut signal.traces[i]
            }
        };
        if trace.points.len() >= TRACE_POINTS {
            trace.points.pop_front();
        }
        trace.points.push_back((at_s, value));
    }

    /// The signal plotted, if the feed has it.
    pub fn chosen_signal(&self) -> Option<&Signal> {
        self.signals.iter().find(|s| s.kind == self.chosen)
    }

    /// Handle a key: `true` when it asks to quit (q, Esc, Ctrl-C); a signal's key chooses it,
    /// Tab the next one.
    pub fn key(&mut self, key: crossterm::event::KeyEvent) -> bool {
        use crossterm::event::{KeyCode, KeyModifiers};
        match key.code {
            KeyCode::Char('q') | KeyCode::Esc => return true,
            KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => return true,
            KeyCode::Tab => {
                let kinds: Vec<SignalKind> = self.signals.iter().map(|s| s.kind).collect();
                if let Some(i) = kinds.iter().position(|k| *k == self.chosen) {
                    self.chosen = kinds[(i + 1) % kinds.len()];
                }
            }
            KeyCode::Char(c) => {
                if let Some(kind) = SignalKind::ALL.iter().find(|k| k.key() == c)
                    && self.signals.iter().any(|s| s.kind == *kind)
                {
                    self.chosen = *kind;
                }
            }
            _ => {}
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

    #[test]
    fn traces_are_bounded_and_keys_choose_the_signal() {
        let mut d = Dashboard::new(
            "t",
            SignalKind::Velocity,
            &[
                (SignalKind::Velocity, "rev/s"),
                (SignalKind::Position, "rev"),
            ],
        );
        for i in 0..(TRACE_POINTS + 10) {
            d.push(SignalKind::Velocity, "node 1", i as f64, 1.0);
        }
        d.push(SignalKind::Velocity, "node 0", 0.0, 2.0);
        let v = d.chosen_signal().expect("velocity");
        assert_eq!(v.traces[0].label, "node 0");
        assert_eq!(v.traces[1].points.len(), TRACE_POINTS);
        assert_eq!(v.traces[1].points.front(), Some(&(10.0, 1.0)));
        let key = |c| KeyEvent::new(c, KeyModifiers::NONE);
        assert!(!d.key(key(KeyCode::Char('p'))));
        assert_eq!(d.chosen, SignalKind::Position);
        // No current in this feed: the key is ignored.
        assert!(!d.key(key(KeyCode::Char('c'))));
        assert_eq!(d.chosen, SignalKind::Position);
        assert!(!d.key(key(KeyCode::Tab)));
        assert_eq!(d.chosen, SignalKind::Velocity);
        assert!(d.key(key(KeyCode::Char('q'))));
        assert!(d.key(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)));
    }
}
