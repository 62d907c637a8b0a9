//! Drawing a [`Dashboard`] with ratatui: title and summary, the table of rows, the chosen
//! signal's plot, the keys; or, on a terminal too small for that, a message saying so.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{
    Axis, Block, Borders, Cell, Chart, Dataset, GraphType, Paragraph, Row, Table,
};

use super::dashboard::{Dashboard, SignalKind};

/// The smallest terminal the view fits in, columns.
pub const MIN_COLS: u16 = 60;
/// The smallest terminal the view fits in, lines.
pub const MIN_LINES: u16 = 16;

/// Trace colours (trace `i` takes colour `i % 6`).
const COLOURS: [Color; 6] = [
    Color::Cyan,
    Color::Yellow,
    Color::Green,
    Color::Magenta,
    Color::LightRed,
    Color::LightBlue,
];

/// The message of a terminal too small for the view.
pub fn too_small(area: Rect) -> String {
    format!(
        "terminal too small: {}x{}, the live view needs at least {MIN_COLS}x{MIN_LINES} (q quits)",
        area.width, area.height
    )
}

/// Draw `d` on the whole frame.
pub fn draw(frame: &mut Frame<'_>, d: &Dashboard) {
    let area = frame.area();
    if area.width < MIN_COLS || area.height < MIN_LINES {
        frame.render_widget(
            Paragraph::new(too_small(area)).wrap(ratatui::widgets::Wrap { trim: true }),
            area,
        );
        return;
    }
    // The table gets its rows (and borders and header), up to half the screen.
    let table_lines = (d.rows.len() as u16 + 3).clamp(4, area.height / 2);
    let [title, summary, table, plot, keys] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(1),
        Constraint::Length(table_lines),
        Constraint::Min(6),
        Constraint::Length(1),
    ])
    .areas(area);
    frame.render_widget(
        Paragraph::new(Line::from(Span::styled(
            d.title.as_str(),
            Style::default().add_modifier(Modifier::BOLD),
        ))),
        title,
    );
    frame.render_widget(Paragraph::new(d.summary.as_str()), summary);
    draw_table(frame, table, d);
    draw_plot(frame, plot, d);
    let choices: Vec<String> = d
        .signals
        .iter()
        .map(|s| format!("{} {}", s.kind.key(), s.kind.name()))
        .collect();
    frame.render_widget(
        Paragraph::new(format!("q quit  {}  Tab next", choices.join("  "))),
        keys,
    );
}

fn draw_table(frame: &mut Frame<'_>, area: Rect, d: &Dashboard) {
    let header = Row::new(vec![
        Cell::from(d.name_header.as_str()),
        Cell::from("state"),
        Cell::from("errors"),
        Cell::from("rate Hz"),
    ])
    .style(Style::default().add_modifier(Modifier::BOLD));
    let rows = d.rows.iter().map(|r| {
        let style = if r.fault {
            Style::default().fg(Color::Red)
        } else {
            Style::default()
        };
        Row::new(vec![
            Cell::from(r.name.as_str()),
            Cell::from(r.state.as_str()),
            Cell::from(r.errors.as_str()),
            Cell::from(format!("{:.0}", r.rate_hz)),
        ])
        .style(style)
    });
    let table = Table::new(
        rows,
        [
            Constraint::Length(10),
            Constraint::Length(26),
            Constraint::Fill(1),
            Constraint::Length(8),
        ],
    )
    .header(header)
    .block(Block::default().borders(Borders::ALL).title(" bus "));
    frame.render_widget(table, area);
}

fn draw_plot(frame: &mut Frame<'_>, area: Rect, d: &Dashboard) {
    let Some(signal) = d.chosen_signal() else {
        return;
    };
    let (t1, t0) = (d.now_s.max(d.window_s), (d.now_s - d.window_s).max(0.0));
    let points: Vec<Vec<(f64, f64)>> = signal
        .traces
        .iter()
        .map(|t| t.points.iter().copied().filter(|(x, _)| *x >= t0).collect())
        .collect();
    let (mut lo, mut hi) = points
        .iter()
        .flatten()
        .map(|(_, y)| *y)
        .filter(|y| y.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    if hi - lo < 1e-9 {
        (lo, hi) = (lo - 0.5, hi + 0.5);
    }
    let pad = (hi - lo) * 0.05;
    let (lo, hi) = (lo - pad, hi + pad);
    let datasets = signal
        .traces
        .iter()
        .zip(&points)
        .enumerate()
        .map(|(i, (t, p))| {
            Dataset::default()
                .name(t.label.as_str())
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::default().fg(COLOURS[i % COLOURS.len()]))
                .data(p)
        })
        .collect();
    let label = |v: f64| Span::raw(format!("{v:.2}"));
    let time = |v: f64| Span::raw(format!("{v:.1}"));
    let title = match signal.kind {
        SignalKind::Velocity => "velocity",
        SignalKind::Current => "current",
        SignalKind::Position => "position",
    };
    // The legend shows while it takes at most a third of the width and half the height.
    let chart = Chart::new(datasets)
        .hidden_legend_constraints((Constraint::Ratio(1, 3), Constraint::Ratio(1, 2)))
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(format!(" {title} ({}) ", signal.unit)),
        )
        .x_axis(Axis::default().title("time (s)").bounds([t0, t1]).labels([
            time(t0),
            time((t0 + t1) / 2.0),
            time(t1),
        ]))
        .y_axis(
            Axis::default()
                .title(signal.unit.as_str())
                .bounds([lo, hi])
                .labels([label(lo), label((lo + hi) / 2.0), label(hi)]),
        );
    frame.render_widget(chart, area);
}
