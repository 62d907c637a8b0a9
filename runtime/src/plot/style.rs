//! The one style of every plot: sizes, fonts, the palette and the markers.

use plotters::style::RGBColor;

/// Width of a figure, px.
pub(super) const WIDTH_PX: u32 = 820;
/// Height of one panel, px.
pub(super) const PANEL_PX: u32 = 300;
/// Height of a panel of named levels, px.
pub(super) const NAMED_PANEL_PX: u32 = 150;
/// Height of the title band, px.
pub(super) const TITLE_PX: u32 = 34;
/// Width of the y axis' label area, px (the same in every panel, so their x axes line up).
pub(super) const Y_LABEL_AREA_PX: u32 = 96;
/// The font family (written into the SVG; the viewer picks the face).
pub(super) const FONT: &str = "sans-serif";
/// Title, axis label and tick label sizes, px.
pub(super) const TITLE_SIZE: u32 = 17;
/// Axis label size, px.
pub(super) const LABEL_SIZE: u32 = 13;
/// Tick label size, px.
pub(super) const TICK_SIZE: u32 = 11;
/// Line width of a trace, px.
pub(super) const LINE_PX: u32 = 2;
/// Dash and gap of a setpoint's line, px.
pub(super) const DASH_PX: (u32, u32) = (7, 4);
/// Marker size, px.
pub(super) const MARKER_PX: u32 = 4;
/// Markers on one trace.
pub(super) const MARKERS: usize = 12;
/// Ticks asked for on an axis (plotters picks round ones, at most this many).
pub(super) const TICKS: usize = 8;

/// A colour-blind-safe palette (Okabe and Ito), trace `i` takes colour `i % 7`.
const PALETTE: [RGBColor; 7] = [
    RGBColor(0x00, 0x72, 0xB2),
    RGBColor(0xD5, 0x5E, 0x00),
    RGBColor(0x00, 0x9E, 0x73),
    RGBColor(0xCC, 0x79, 0xA7),
    RGBColor(0xE6, 0x9F, 0x00),
    RGBColor(0x56, 0xB4, 0xE9),
    RGBColor(0x00, 0x00, 0x00),
];

/// The colour of trace `i`.
pub(super) fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// The marker shapes, trace `i` takes shape `i % 4`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Marker {
    /// A circle.
    Circle,
    /// An upward triangle.
    Triangle,
    /// A diagonal cross.
    Cross,
    /// A square.
    Square,
}

/// The marker of trace `i`.
pub(super) fn marker(i: usize) -> Marker {
    [
        Marker::Circle,
        Marker::Triangle,
        Marker::Cross,
        Marker::Square,
    ][i % 4]
}
