//! Drawing a [`Figure`] with plotters' SVG backend.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters_backend::{BackendCoord, DrawingErrorKind};

use super::style::{self, Marker};
use super::{Axis, Figure, Panel, PlotError, Scale, TraceKind, ticks};

/// Points drawn of one trace at most (longer traces are evenly decimated).
pub const MAX_POINTS: usize = 2000;

/// The figure as SVG text.
pub(super) fn render(fig: &Figure) -> Result<String, PlotError> {
    let fail = |e: &dyn std::fmt::Display| PlotError::Draw {
        title: fig.title.clone(),
        reason: e.to_string(),
    };
    let heights: Vec<u32> = fig.panels.iter().map(panel_height).collect();
    let height = style::TITLE_PX + heights.iter().sum::<u32>().max(style::PANEL_PX);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (style::WIDTH_PX, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&e))?;
        let body = root
            .titled(&fig.title, (style::FONT, style::TITLE_SIZE))
            .map_err(|e| fail(&e))?;
        let mut rest = body;
        let last = fig.panels.len().saturating_sub(1);
        for (i, (panel, h)) in fig.panels.iter().zip(&heights).enumerate() {
            let (area, below) = if i == last {
                (rest.clone(), rest.clone())
            } else {
                rest.split_vertically(*h)
            };
            let x = x_range(fig, panel);
            match fig.x.scale {
                Scale::Log => draw_panel(&area, &fig.x, x.log_scale(), panel, i == last),
                _ => draw_panel(&area, &fig.x, x, panel, i == last),
            }
            .map_err(|e| fail(&e))?;
            rest = below;
        }
        root.present().map_err(|e| fail(&e))?;
    }
    Ok(out)
}

fn panel_height(panel: &Panel) -> u32 {
    match panel.y.scale {
        Scale::Named(_) => style::NAMED_PANEL_PX,
        _ => style::PANEL_PX,
    }
}

/// The finite points of a panel's traces.
fn finite(panel: &Panel) -> impl Iterator<Item = (f64, f64)> + '_ {
    panel
        .traces
        .iter()
        .flat_map(|t| t.points.iter().copied())
        .filter(|(x, y)| x.is_finite() && y.is_finite())
}

/// `lo..hi` of `values`, or `None` when there are none.
fn bounds(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// The x range every panel shares: the data's extent over all panels.
fn x_range(fig: &Figure, _panel: &Panel) -> Range<f64> {
    let positive = matches!(fig.x.scale, Scale::Log);
    let xs = fig
        .panels
        .iter()
        .flat_map(finite)
        .map(|(x, _)| x)
        .filter(|x| !positive || *x > 0.0);
    match bounds(xs) {
        // Whole decades, the start a hair below its decade so that its tick is drawn.
        Some((lo, hi)) if positive => {
            let lo_decade = 10f64.powf(lo.log10().floor());
            let hi_decade = 10f64.powf(hi.log10().ceil()).max(lo_decade * 10.0);
            lo_decade * (1.0 - 1e-9)..hi_decade
        }
        Some((lo, hi)) if hi - lo > 1e-12 => lo..hi,
        Some((lo, _)) => lo..lo + 1.0,
        None if positive => 1.0..10.0,
        None => 0.0..1.0,
    }
}

/// The y range of a panel: the data with 5 % room, the levels of a named axis with half a
/// level of room.
fn y_range(panel: &Panel) -> Range<f64> {
    if let Scale::Named(names) = &panel.y.scale {
        return -0.5..(names.len().max(1) as f64 - 0.5);
    }
    match bounds(finite(panel).map(|(_, y)| y)) {
        Some((lo, hi)) if hi - lo > 1e-12 => {
            let pad = (hi - lo) * 0.05;
            lo - pad..hi + pad
        }
        Some((v, _)) => {
            let pad = (v.abs() * 0.1).max(0.5);
            v - pad..v + pad
        }
        None => 0.0..1.0,
    }
}

/// The label of `v` on `axis` whose round ticks are `ticks`.
fn tick_label(axis: &Axis, decimals: usize, v: f64) -> String {
    match &axis.scale {
        Scale::Linear => ticks::fixed(v, decimals),
        Scale::Log => ticks::log_tick(v),
        Scale::Named(names) => ticks::named(v, names),
    }
}

/// Draw one panel on `area`: its mesh with round ticks, its traces, markers and legend; the x
/// axis' label and ticks only on the last panel.
fn draw_panel<X>(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    x_axis: &Axis,
    x: X,
    panel: &Panel,
    last: bool,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>>
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let y = y_range(panel);
    let x_log = matches!(x_axis.scale, Scale::Log);
    let y_ticks = match &panel.y.scale {
        Scale::Named(names) => names.len().max(1),
        _ => style::TICKS,
    };
    let mut chart = ChartBuilder::on(area)
        .margin_left(8)
        .margin_right(16)
        .margin_top(6)
        .x_label_area_size(if last { 44 } else { 8 })
        .y_label_area_size(style::Y_LABEL_AREA_PX)
        .build_cartesian_2d(x, y.clone())?;
    let x_span = {
        let r = chart.x_range();
        r.start..r.end
    };
    let x_keys: Vec<f64> = Ranged::key_points(chart.as_coord_spec().x_spec(), style::TICKS);
    let y_keys: Vec<f64> = Ranged::key_points(chart.as_coord_spec().y_spec(), y_ticks);
    let (x_dec, y_dec) = (ticks::decimals(&x_keys), ticks::decimals(&y_keys));
    let x_fmt = |v: &f64| tick_label(x_axis, x_dec, *v);
    let y_fmt = |v: &f64| tick_label(&panel.y, y_dec, *v);
    let x_label = x_axis.label();
    let y_label = panel.y.label();
    let mut mesh = chart.configure_mesh();
    mesh.x_labels(style::TICKS)
        .y_labels(y_ticks)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .y_desc(y_label.as_str())
        .label_style((style::FONT, style::TICK_SIZE))
        .axis_desc_style((style::FONT, style::LABEL_SIZE))
        .max_light_lines(0)
        .bold_line_style(RGBColor(0xE0, 0xE0, 0xE0));
    if last {
        mesh.x_desc(x_label.as_str());
    } else {
        mesh.x_label_formatter(&|_| String::new());
    }
    mesh.draw()?;

    let count = panel.traces.len().max(1);
    // Measurements first, setpoints over them: a dashed line shows what lies under its gaps.
    let order = panel
        .traces
        .iter()
        .enumerate()
        .filter(|(_, t)| t.kind == TraceKind::Measured)
        .chain(
            panel
                .traces
                .iter()
                .enumerate()
                .filter(|(_, t)| t.kind == TraceKind::Setpoint),
        );
    for (i, trace) in order {
        let colour = style::colour(i);
        let line = ShapeStyle::from(&colour).stroke_width(style::LINE_PX);
        let step = (trace.points.len() / MAX_POINTS).max(1);
        let points: Vec<(f64, f64)> = trace
            .points
            .iter()
            .step_by(step)
            .copied()
            .filter(|(px, py)| px.is_finite() && py.is_finite())
            .collect();
        match trace.kind {
            TraceKind::Measured => {
                chart.draw_series(LineSeries::new(points.iter().copied(), line))?;
            }
            TraceKind::Setpoint => {
                chart.draw_series(DashedLineSeries::new(
                    points.iter().copied(),
                    style::DASH_PX.0,
                    style::DASH_PX.1,
                    line,
                ))?;
            }
        }
        // Markers every `stride` points, trace `i` shifted by i/count of a stride, so traces
        // on top of one another each show their own.
        let stride = (points.len() / style::MARKERS).max(1);
        let offset = (stride * i / count).min(points.len().saturating_sub(1));
        let marks: Vec<(f64, f64)> = points
            .iter()
            .skip(offset)
            .step_by(stride)
            .copied()
            .collect();
        // The legend's line: a dash, gap and dash for a setpoint, one stroke otherwise.
        let (first, second) = match trace.kind {
            TraceKind::Setpoint => (((0, 0), (7, 0)), ((11, 0), (18, 0))),
            TraceKind::Measured => (((0, 0), (18, 0)), ((0, 0), (18, 0))),
        };
        let shape = style::marker(i);
        let anno = chart.draw_series(marks.iter().map(|p| Mark {
            at: *p,
            shape,
            style: line,
        }))?;
        anno.label(trace.label.as_str()).legend(move |at| {
            EmptyElement::at(at)
                + PathElement::new(vec![first.0, first.1], line)
                + PathElement::new(vec![second.0, second.1], line)
                + Mark {
                    at: (9, 0),
                    shape,
                    style: line,
                }
        });
    }
    if panel.traces.iter().any(|t| !t.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(legend_corner(panel, &x_span, x_log, &y))
            .label_font((style::FONT, style::TICK_SIZE))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(0xA0, 0xA0, 0xA0))
            .draw()?;
    }
    Ok(())
}

/// The corner of the plot with the fewest points, for the legend (it hides the least there).
fn legend_corner(
    panel: &Panel,
    x: &Range<f64>,
    x_log: bool,
    y: &Range<f64>,
) -> SeriesLabelPosition {
    let scale = |v: f64| {
        if x_log {
            v.max(f64::MIN_POSITIVE).log10()
        } else {
            v
        }
    };
    let (x0, x1) = (scale(x.start), scale(x.end));
    let mut counts = [0usize; 4];
    for (px, py) in finite(panel) {
        let fx = (scale(px) - x0) / (x1 - x0);
        let fy = (py - y.start) / (y.end - y.start);
        let right = fx > 0.6;
        let left = fx < 0.4;
        let top = fy > 0.6;
        let bottom = fy < 0.4;
        for (i, inside) in [top && right, top && left, bottom && right, bottom && left]
            .into_iter()
            .enumerate()
        {
            counts[i] += usize::from(inside);
        }
    }
    let corners = [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
    ];
    // The first of the emptiest, so an even spread keeps the legend upper right.
    let best = (0..4).min_by_key(|i| counts[*i]).unwrap_or(0);
    corners[best].clone()
}

/// One marker of a trace at `at`, in the trace's shape and style.
struct Mark<C> {
    at: C,
    shape: Marker,
    style: ShapeStyle,
}

impl<'a, C> PointCollection<'a, C> for &'a Mark<C> {
    type Point = &'a C;
    type IntoIter = std::iter::Once<&'a C>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<C, DB: DrawingBackend> Drawable<DB> for Mark<C> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut points: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let Some((x, y)) = points.next() else {
            return Ok(());
        };
        let r = style::MARKER_PX as i32;
        match self.shape {
            Marker::Circle => backend.draw_circle((x, y), style::MARKER_PX, &self.style, false),
            Marker::Triangle => backend.draw_path(
                [
                    (x, y - r - 1),
                    (x + r + 1, y + r),
                    (x - r - 1, y + r),
                    (x, y - r - 1),
                ],
                &self.style,
            ),
            Marker::Cross => {
                backend.draw_line((x - r, y - r), (x + r, y + r), &self.style)?;
                backend.draw_line((x - r, y + r), (x + r, y - r), &self.style)
            }
            Marker::Square => backend.draw_rect((x - r, y - r), (x + r, y + r), &self.style, false),
        }
    }
}
