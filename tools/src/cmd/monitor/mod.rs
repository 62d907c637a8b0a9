//! `drivebus monitor --iface IF`: a live view of a CAN bus in the terminal (ratatui on
//! crossterm): the ODrive nodes heard with their state, errors and frame rates, the bus' frame
//! rate and load, and a live plot of the nodes' velocity, current or position (keys v, c, p;
//! q quits). `drivebus run --tui` shows the same view of the running machine ([`RunView`]).
//!
//! The parts: what is shown ([`dashboard`]), how it is drawn ([`ui`], which says so when the
//! terminal is too small), the terminal ([`terminal`]), the two feeds: a bus ([`bus_view`]) and
//! a run's status ([`run_view`]).

pub mod bus_view;
pub mod dashboard;
pub mod run_view;
pub mod terminal;
pub mod ui;

use std::time::Duration;

use clap::Args;
use drivebus_drivers::can::CanBus;
use drivebus_protocol::odrive::can::{Cmd, Codec, NodeId, RequestStyle};

pub use dashboard::{Dashboard, SignalKind};
pub use run_view::RunView;

use crate::cmd::bus_load::check_bitrate;
use crate::cmd::dialect::{DialectChoice, LiveDialect};
use crate::cmd::iface;
use crate::cmd::output::note;
use crate::error::ToolError;
use bus_view::BusWatch;
use terminal::LiveTerminal;

/// How often the view is redrawn and the keys are read.
const FRAME: Duration = Duration::from_millis(100);

/// Arguments of `drivebus monitor`.
#[derive(Debug, Args)]
#[command(
    after_help = "Keys: v velocity, c current, p position, Tab the next signal, q (or Esc) quits.\n\nExample:\n  drivebus monitor --iface can0 --dialect 0.5 --signal current"
)]
pub struct MonitorArgs {
    /// CAN bus to watch: can0, vcan0 or socketcand://HOST:PORT/CHANNEL.
    #[arg(long)]
    pub iface: String,
    /// Firmware dialect the frames are decoded in: auto (decided from the traffic before the
    /// view opens, within --window-ms), 0.5 or 0.6 (checked against the traffic).
    #[arg(long, default_value = "auto", value_name = "auto|0.5|0.6")]
    pub dialect: DialectChoice,
    /// How long `--dialect auto` listens for a frame that tells the dialect, ms.
    #[arg(long, default_value_t = 2000)]
    pub window_ms: u64,
    /// The signal plotted first (the keys change it).
    #[arg(long, value_enum, default_value_t = SignalKind::Velocity)]
    pub signal: SignalKind,
    /// Ask every node heard for its motor current (Get_Iq, an RTR frame) this often, Hz; 0
    /// only listens (the current plot then shows what the drives send by themselves).
    #[arg(long, default_value_t = 10.0)]
    pub request_hz: f64,
    /// Seconds of history plotted.
    #[arg(long, default_value_t = 10.0)]
    pub window_s: f64,
    /// Nominal bit rate of the bus, bit/s, for the load (a socket cannot tell it).
    #[arg(long = "bitrate", default_value_t = 1_000_000)]
    pub bitrate_bps: u32,
}

/// Run `drivebus monitor`.
pub fn run(args: MonitorArgs) -> Result<(), ToolError> {
    if !(args.request_hz.is_finite() && (0.0..=100.0).contains(&args.request_hz)) {
        return Err(ToolError::Usage(format!(
            "--request-hz {}: give 0 (listen only) up to 100",
            args.request_hz
        )));
    }
    if !(args.window_s.is_finite() && args.window_s > 0.0) {
        return Err(ToolError::Usage(format!(
            "--window-s {}: give a positive number of seconds",
            args.window_s
        )));
    }
    check_bitrate(args.bitrate_bps)?;
    let rt = crate::cmd::runtime()?;
    terminal::require_terminal()?;
    // Decided (or refused) on the normal screen, before the view takes the terminal.
    let (mut live, dialect) = rt.block_on(async {
        let mut live = LiveDialect::open("drivebus monitor", &args.iface)?;
        let (dialect, _) = live
            .decide(args.dialect, Duration::from_millis(args.window_ms))
            .await?;
        Ok::<_, ToolError>((live, dialect))
    })?;
    let mut bus = iface::open(&args.iface)?;
    let mut view = Dashboard::new(
        format!("drivebus monitor  {}  ODrive {dialect}", args.iface),
        args.signal,
        &[
            (SignalKind::Velocity, "rev/s"),
            (SignalKind::Current, "A"),
            (SignalKind::Position, "rev"),
        ],
    );
    view.window_s = args.window_s;
    let mut term = LiveTerminal::open()?;
    let codec = Codec::new(dialect);
    let mut warning = None;
    let shown = rt.block_on(async {
        let start = tokio::time::Instant::now();
        let mut watch = BusWatch::new(dialect, args.bitrate_bps, 0.0);
        let request_every =
            (args.request_hz > 0.0).then(|| Duration::from_secs_f64(1.0 / args.request_hz));
        let mut next_request = start;
        let mut next_frame = start;
        loop {
            // Everything the bus brings until the next frame of the view.
            while let Ok(item) = tokio::time::timeout_at(next_frame, bus.recv()).await {
                let item = item?;
                watch.add(start.elapsed().as_secs_f64(), &item.event, &mut view);
            }
            let now = tokio::time::Instant::now();
            next_frame = now + FRAME;
            if let Some(every) = request_every
                && now >= next_request
            {
                next_request = now + every;
                let nodes: Vec<u8> = watch.nodes().collect();
                for node in nodes.into_iter().filter_map(|n| NodeId::new(n).ok()) {
                    if let Ok(frame) = codec.encode_request(node, Cmd::GetIq, RequestStyle::Remote)
                    {
                        // A full send queue skips this request; the next one comes soon.
                        let _ = bus.try_send(&frame);
                    }
                }
            }
            watch.update(start.elapsed().as_secs_f64(), &mut view);
            if warning.is_none() {
                warning = live.contradicted("decoding as", dialect)?;
            }
            if let Some(w) = &warning {
                view.summary = format!("WARNING: {w}  |  {}", view.summary);
            }
            term.draw(&view)?;
            if term.keys(&mut view)? {
                return Ok(());
            }
        }
    });
    // On the normal screen again: the warning the view showed stays in the terminal.
    drop(term);
    if let Some(w) = warning {
        note!("drivebus monitor: warning: {w}");
    }
    shown
}
