//! The live view of a bus: every ODrive node heard (its heartbeat's state and error word, its
//! frame rate), the bus' frame rate and load, and the nodes' velocity, current and position
//! from their encoder estimate and Iq frames, decoded in the given firmware dialect.

use std::collections::BTreeMap;

use drivebus_drivers::can::BusEvent;
use drivebus_protocol::CanFrame;
use drivebus_protocol::odrive::can::{Codec, Dialect, Heartbeat, Message};

use super::dashboard::{Dashboard, Row, SignalKind};
use crate::cmd::bus_load::frame_bits;

/// What one node sent.
#[derive(Debug, Clone, Default)]
struct NodeStats {
    heartbeat: Option<Heartbeat>,
    frames: u64,
    frames_at_window: u64,
    rate_hz: f64,
}

/// The counts behind the live view of a bus (see the module docs).
#[derive(Debug)]
pub struct BusWatch {
    codec: Codec,
    bitrate_bps: u32,
    nodes: BTreeMap<u8, NodeStats>,
    frames: u64,
    error_frames: u64,
    undecoded: u64,
    window_start_s: f64,
    window_frames: u64,
    window_bits: u64,
    frame_rate_hz: f64,
    load_pct: f64,
}

impl BusWatch {
    /// A watch decoding `dialect` on a bus of `bitrate_bps`, starting at `now_s`.
    pub fn new(dialect: Dialect, bitrate_bps: u32, now_s: f64) -> Self {
        Self {
            codec: Codec::new(dialect),
            bitrate_bps,
            nodes: BTreeMap::new(),
            frames: 0,
            error_frames: 0,
            undecoded: 0,
            window_start_s: now_s,
            window_frames: 0,
            window_bits: 0,
            frame_rate_hz: 0.0,
            load_pct: 0.0,
        }
    }

    /// The node ids heard so far.
    pub fn nodes(&self) -> impl Iterator<Item = u8> + '_ {
        self.nodes.keys().copied()
    }

    /// Count one received item seen at `at_s`, and plot what it carries into `d`.
    pub fn add(&mut self, at_s: f64, event: &BusEvent, d: &mut Dashboard) {
        let frame: &CanFrame = match event {
            BusEvent::Frame(f) => f,
            BusEvent::Error(_) => {
                self.error_frames += 1;
                return;
            }
        };
        self.frames += 1;
        self.window_frames += 1;
        self.window_bits += u64::from(frame_bits(frame));
        let Ok(decoded) = self.codec.decode(frame) else {
            self.undecoded += 1;
            return;
        };
        let node = decoded.node.get();
        let stats = self.nodes.entry(node).or_default();
        stats.frames += 1;
        let label = format!("node {node}");
        if let Some(hb) = Heartbeat::from_message(&decoded.message) {
            stats.heartbeat = Some(hb);
        }
        match decoded.message {
            Message::GetEncoderEstimates {
                pos_estimate_turns,
                vel_estimate_turns_s,
            } => {
                d.push(
                    SignalKind::Velocity,
                    &label,
                    at_s,
                    f64::from(vel_estimate_turns_s),
                );
                d.push(
                    SignalKind::Position,
                    &label,
                    at_s,
                    f64::from(pos_estimate_turns),
                );
            }
            Message::GetIq { iq_measured_a, .. } => {
                d.push(SignalKind::Current, &label, at_s, f64::from(iq_measured_a));
            }
            _ => {}
        }
        d.now_s = d.now_s.max(at_s);
    }

    /// Close the rate window at `now_s` when a second has passed, then write the table and the
    /// summary into `d`.
    pub fn update(&mut self, now_s: f64, d: &mut Dashboard) {
        let span_s = now_s - self.window_start_s;
        if span_s >= 1.0 {
            self.frame_rate_hz = self.window_frames as f64 / span_s;
            self.load_pct =
                100.0 * self.window_bits as f64 / (f64::from(self.bitrate_bps) * span_s);
            for n in self.nodes.values_mut() {
                n.rate_hz = (n.frames - n.frames_at_window) as f64 / span_s;
                n.frames_at_window = n.frames;
            }
            self.window_start_s = now_s;
            self.window_frames = 0;
            self.window_bits = 0;
        }
        d.now_s = d.now_s.max(now_s);
        d.summary = format!(
            "{} nodes  {:.0} frames/s  load {:.1} % of {} kbit/s  error frames {}  not decoded {}",
            self.nodes.len(),
            self.frame_rate_hz,
            self.load_pct,
            self.bitrate_bps / 1000,
            self.error_frames,
            self.undecoded
        );
        d.rows = self
            .nodes
            .iter()
            .map(|(node, s)| Row {
                name: format!("node {node}"),
                state: s
                    .heartbeat
                    .map_or_else(|| "-".to_owned(), |h| h.axis_state.to_string()),
                errors: s.heartbeat.map_or_else(
                    || "-".to_owned(),
                    |h| {
                        if h.has_error() {
                            h.axis_error.to_string()
                        } else {
                            "none".to_owned()
                        }
                    },
                ),
                rate_hz: s.rate_hz,
                fault: s.heartbeat.is_some_and(|h| h.has_error()),
            })
            .collect();
    }
}
