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
