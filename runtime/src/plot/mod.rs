//! The one plotting module of every report (`drivebus run --report`, `drivebus sim`, the Bode
//! plots of `drivebus ident`): a [`Figure`] of one or more panels over a shared x axis, drawn as
//! SVG by the `plotters` crate in one style.
//!
//! The style: round ticks (1, 2 or 5 times a power of ten) labelled with as many decimals as
//! the tick step needs; every axis names its quantity and unit; a setpoint is dashed beside the
//! solid measurement; each trace has its own colour and marker shape, the markers of trace `i`
//! shifted by `i` so that traces lying on one another stay visible. Text is written as SVG
//! `<text>` elements, so drawing needs no font files.

mod style;
mod svg;
mod ticks;

pub use svg::MAX_POINTS;

use thiserror::Error;

/// What went wrong drawing a figure.
#[derive(Debug, Error)]
pub enum PlotError {
    /// The plotting backend refused to draw.
    #[error("plot {title:?}: cannot draw: {reason}")]
    Draw {
        /// The figure's title.
        title: String,
        /// What the backend said.
        reason: String,
    },
}

/// How a trace is drawn: a measurement solid, a setpoint (what was asked) dashed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TraceKind {
    /// A measured (or resulting) value: a solid line.
    Measured,
    /// A setpoint, reference or command: a dashed line.
    Setpoint,
}

/// One line of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// Legend label.
    pub label: String,
    /// Measured or setpoint.
    pub kind: TraceKind,
    /// (x, y) points; points that are not finite are left out.
    pub points: Vec<(f64, f64)>,
}

impl Trace {
    /// A measured trace.
    pub fn measured(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            kind: TraceKind::Measured,
            points,
        }
    }

    /// A setpoint trace.
    pub fn setpoint(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            kind: TraceKind::Setpoint,
            points,
        }
    }
}

/// How an axis maps its values.
#[derive(Debug, Clone, PartialEq)]
pub enum Scale {
    /// Linear, with round ticks.
    Linear,
    /// Logarithmic (values must be positive), ticks at 1, 2 and 5 times the decades.
    Log,
    /// Named levels: the value `i` is `names[i]` (a state over time).
    Named(Vec<String>),
}

/// One axis: what it shows, in which unit, on which scale.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The quantity (`time`, `wheel speed`).
    pub quantity: String,
    /// The unit (`s`, `rad/s`); empty for a named scale.
    pub unit: String,
    /// The scale.
    pub scale: Scale,
}

impl Axis {
    /// A linear axis of `quantity` in `unit`.
    pub fn linear(quantity: impl Into<String>, unit: impl Into<String>) -> Self {
        Self {
            quantity: quantity.into(),
            unit: unit.into(),
            scale: Scale::Linear,
        }
    }

    /// A logarithmic axis of `quantity` in `unit`.
    pub fn log(quantity: impl Into<String>, unit: impl Into<String>) -> Self {
        Self {
            quantity: quantity.into(),
            unit: unit.into(),
            scale: Scale::Log,
        }
    }

    /// An axis of named levels (`names[i]` at the value `i`).
    pub fn named(quantity: impl Into<String>, names: &[&str]) -> Self {
        Self {
            quantity: quantity.into(),
            unit: String::new(),
            scale: Scale::Named(names.iter().map(|n| (*n).to_owned()).collect()),
        }
    }

    /// The axis' label: `quantity (unit)`, or the quantity alone without a unit.
    pub fn label(&self) -> String {
        if self.unit.is_empty() {
            self.quantity.clone()
        } else {
            format!("{} ({})", self.quantity, self.unit)
        }
    }
}

/// One panel: a y axis and its traces.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// The y axis.
    pub y: Axis,
    /// The traces, drawn in order.
    pub traces: Vec<Trace>,
}

/// A figure: a title, the shared x axis and its panels stacked from the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The title.
    pub title: String,
    /// The x axis every panel shares.
    pub x: Axis,
    /// The panels, top to bottom.
    pub panels: Vec<Panel>,
}

impl Figure {
    /// A figure of one panel.
    pub fn single(title: impl Into<String>, x: Axis, y: Axis, traces: Vec<Trace>) -> Self {
        Self {
            title: title.into(),
            x,
            panels: vec![Panel { y, traces }],
        }
    }

    /// The figure as an SVG document.
    pub fn svg(&self) -> Result<String, PlotError> {
        svg::render(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The texts of an SVG's `<text>` elements.
    fn texts(svg: &str) -> Vec<&str> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| t.split_once('>').and_then(|(_, r)| r.split_once("</text>")))
            .map(|(t, _)| t.trim())
            .collect()
    }

    #[test]
    fn ticks_are_round_axes_carry_units_and_coinciding_traces_keep_their_markers() {
        // The run of the issue: samples from 0.041 s to 10.020 s.
        let points: Vec<(f64, f64)> = (0..=998)
            .map(|i| {
                let t = 0.041 + f64::from(i) * 0.01;
                (t, 2.0 * t)
            })
            .collect();
        let fig = Figure::single(
            "t",
            Axis::linear("time", "s"),
            Axis::linear("speed", "rad/s"),
            vec![
                Trace::setpoint("setpoint", points.clone()),
                Trace::measured("measured", points),
            ],
        );
        let svg = fig.svg().expect("svg");
        let labels = texts(&svg);
        for want in [
            "time (s)",
            "speed (rad/s)",
            "setpoint",
            "measured",
            "2",
            "4",
            "10",
        ] {
            assert!(labels.contains(&want), "{want}: {labels:?}");
        }
        // Every number shown is a whole multiple of its axis' step: no 0.041 or 5.030.
        for l in labels.iter().filter(|l| l.parse::<f64>().is_ok()) {
            assert!(!l.contains('.'), "unround tick {l}: {labels:?}");
        }
        // Both traces show their own markers although they lie on one another: the circles of
        // the first (setpoint) and the triangles of the second are at different places.
        let circles = svg.matches("<circle").count();
        // A triangle is a closed path of four points (the dashes and lines are other paths).
        let triangles = svg
            .split("<polyline")
            .skip(1)
            .filter_map(|p| p.split_once("points=\"").map(|(_, r)| r))
            .filter_map(|r| r.split_once('"').map(|(pts, _)| pts))
            .filter(|pts| {
                let v: Vec<&str> = pts.split_whitespace().collect();
                v.len() == 4 && v.first() == v.last()
            })
            .count();
        assert!(circles >= 12, "{circles} circles");
        assert!(triangles >= 12, "{triangles} triangle markers");
    }

    #[test]
    fn a_named_axis_labels_its_levels_and_a_log_axis_its_decades() {
        let fig = Figure {
            title: "states".into(),
            x: Axis::log("frequency", "Hz"),
            panels: vec![
                Panel {
                    y: Axis::linear("magnitude", "dB"),
                    traces: vec![Trace::measured("m", vec![(0.1, -3.0), (100.0, -40.0)])],
                },
                Panel {
                    y: Axis::named("safety", &["disabled", "running", "estop"]),
                    traces: vec![Trace::measured("state", vec![(0.1, 1.0), (100.0, 2.0)])],
                },
            ],
        };
        let svg = fig.svg().expect("svg");
        let labels = texts(&svg);
        for want in [
            "frequency (Hz)",
            "disabled",
            "running",
            "estop",
            "0.1",
            "1",
            "10",
            "100",
        ] {
            assert!(labels.contains(&want), "{want}: {labels:?}");
        }
    }
}
