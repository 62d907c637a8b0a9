//! `drivebus dump --iface vcan0[,FILTER]... [--dialect auto|0.5|0.6] [--json] [--log FILE]`: live
//! ODrive CAN Simple decode.
//!
//! Opens a socket on the bus (SocketCAN, or socketcand with `socketcand://HOST:PORT/CHANNEL`; the
//! log then names the channel as its interface) and prints every frame as `drivebus decode` does (same
//! text and JSON formats); `--log FILE` also writes a `candump -L` log of what was received (all
//! of it: the log is not filtered and does not wait for the dialect). Filters follow the interface
//! as candump takes them (`can0,123:7FF,400~700`, `cmd::filter`). With `--dialect auto` (the
//! default) nothing is printed until a frame tells the dialect (`cmd::dialect`); a dump that
//! ends first is refused, asking for `--dialect`.
//! `--count N` stops after N frames and `--seconds S` after S seconds without traffic, for scripts.
//! "listening on IFACE" goes to stderr once the socket is open. Output is written per batch (the
//! frames already pending when one arrives, at most [`MAX_BATCH`]): prompt when the bus is quiet,
//! one write per batch instead of one per line when it is busy.

use std::path::PathBuf;

use clap::Args;
use drivebus_drivers::can::candump::{LogFrame, LogRecord, LogTimestamp, LogWriter};
use drivebus_drivers::can::{BusEvent, CanBus, Received};
use drivebus_protocol::odrive::can::Codec;

use crate::cmd::args::positive_duration;
use crate::cmd::decode::LineBlock;
use crate::cmd::dialect::{DialectChoice, DialectGate};
use crate::cmd::iface;
use crate::cmd::output::{Stdout, note};
use crate::error::ToolError;

/// The most frames written out together.
pub const MAX_BATCH: u64 = 256;

/// Arguments of `drivebus dump`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus dump --iface can0 --log session.log\n  drivebus dump --iface can0,001~01F --dialect 0.5   (all but heartbeats)"
)]
pub struct DumpArgs {
    /// CAN bus to listen on (can0, vcan0 or socketcand://HOST:PORT/CHANNEL), then candump
    /// filters: `can0,123:7FF,400~700,#FFFFFFFF,j`.
    #[arg(long, value_name = "IF[,FILTER]...")]
    pub iface: String,
    /// ODrive firmware dialect: auto (decided from the traffic), 0.5 (v3.x) or 0.6 (Pro/S1/Micro).
    #[arg(long, default_value = "auto", value_name = "auto|0.5|0.6")]
    pub dialect: DialectChoice,
    /// One JSON object per line (docs/json/dump.md: as `drivebus decode --json`).
    #[arg(long)]
    pub json: bool,
    /// Also write what is received to this candump -L log file.
    #[arg(long = "log", value_name = "FILE")]
    pub log_file: Option<PathBuf>,
    /// Stop after this many frames.
    #[arg(long)]
    pub count: Option<u64>,
    /// Stop after this many seconds without a frame.
    #[arg(long)]
    pub seconds: Option<f64>,
}

/// The log record of one received item.
fn record_of(item: Received, iface: &str) -> LogRecord {
    let frame = match item.event {
        BusEvent::Frame(frame) => LogFrame::Classic {
            frame,
            len8_dlc: item.len8_dlc,
        },
        BusEvent::Error(frame) => LogFrame::Error { frame, len: 8 },
    };
    LogRecord {
        timestamp: LogTimestamp::from_system_time(
            item.timestamp.unwrap_or_else(std::time::SystemTime::now),
        ),
        iface: iface.to_owned(),
        frame,
        direction: None,
    }
}

/// Run `drivebus dump`.
pub fn run(args: DumpArgs) -> Result<(), ToolError> {
    let idle = args
        .seconds
        .map(|s| positive_duration("--seconds", s))
        .transpose()?;
    let (bus_text, filter) = iface::parse_filtered(&args.iface)?;
    let mut bus = iface::open(bus_text)?;
    let log_iface = bus.interface().to_owned();
    let mut log = match &args.log_file {
        Some(p) => {
            let f = std::fs::File::create(p).map_err(|source| ToolError::Io {
                what: format!("creating {}", p.display()),
                source,
            })?;
            Some((p, LogWriter::new(std::io::BufWriter::new(f))))
        }
        None => None,
    };
    let rt = crate::cmd::runtime()?;
    note!("drivebus dump: listening on {bus_text}");
    if args.dialect == DialectChoice::Auto {
        note!(
            "drivebus dump: waiting for a frame that tells the ODrive dialect (--dialect 0.5|0.6 skips this)"
        );
    }
    let mut out = Stdout::stdout();
    let mut block = LineBlock::new();
    let as_json = args.json;
    let mut gate = DialectGate::new("drivebus dump", args.dialect);
    let mut seen = 0u64;
    let mut batch = Vec::with_capacity(MAX_BATCH as usize);
    rt.block_on(async {
        while args.count.is_none_or(|n| seen < n) {
            // Wait for one item, then take whatever else is already pending: one batch, one
            // write of the log and of stdout (prompt when live, cheap when the bus is busy).
            let first = match idle {
                Some(d) => match tokio::time::timeout(d, bus.recv()).await {
                    Ok(r) => r,
                    Err(_) => break,
                },
                None => bus.recv().await,
            }?;
            batch.clear();
            batch.push(first);
            let room = args.count.map_or(u64::MAX, |n| n - seen);
            while (batch.len() as u64) < room.min(MAX_BATCH) {
                match bus.try_recv()? {
                    Some(item) => batch.push(item),
                    None => break,
                }
            }
            for item in batch.drain(..) {
                let pass = filter.event(&item.event);
                let record = record_of(item, &log_iface);
                if let Some((path, w)) = log.as_mut() {
                    w.write(&record).map_err(|source| ToolError::Io {
                        what: format!("writing {}", path.display()),
                        source,
                    })?;
                }
                if let LogFrame::Classic { frame, .. } = &record.frame {
                    gate.observe(frame);
                }
                if pass {
                    gate.push(record, &mut |c: &Codec, r: LogRecord| {
                        block.record(&mut out, &r, c, as_json)
                    })?;
                    seen += 1;
                }
            }
            if let Some((path, w)) = log.as_mut() {
                w.flush().map_err(|source| ToolError::Io {
                    what: format!("writing {}", path.display()),
                    source,
                })?;
            }
            block.hand_over(&mut out)?;
            out.flush()?;
        }
        Ok::<(), ToolError>(())
    })?;
    gate.finish(&mut |c: &Codec, r: LogRecord| block.record(&mut out, &r, c, as_json))?;
    block.hand_over(&mut out)?;
    out.flush()
}
