//! `drivebus bus-load --iface IF [--seconds S] [--bitrate BPS]`: the load of a CAN bus from the
//! frames seen on it.
//!
//! Every received data or remote frame is counted at its worst-case stuffed length on the wire,
//! the estimate can-utils' `canbusload` uses by default (`canframelen.h`, `CFL_WORSTCASE`: at most
//! one stuff bit per four bits of the stuffable part, plus the 3-bit interframe space):
//!
//! - standard (11-bit) id, `n` data bytes: `(34 + 8n - 1) / 4 + 34 + 8n + 13` = **55 + 10 n** bits;
//! - extended (29-bit) id: `(54 + 8n - 1) / 4 + 54 + 8n + 13` = **80 + 10 n** bits.
//!
//! Both come from `drivebus_runtime::forklift::link_budget` (the same arithmetic as the run's
//! budget check). A remote frame has no data field on the wire, so it is counted with `n = 0`
//! (canbusload counts its DLC; ours is the bits actually sent). Error frames are reports of the
//! local controller, not traffic, so they are counted apart and add no load.
//!
//! Load of a one-second window = bits in the window / bit rate. The bit rate cannot be read from
//! a socket (vcan has none), so it is given with `--bitrate` (default 1 Mbit/s, the forklift's
//! bus). Windows are binned by the time a frame is read from the socket, from the start of the
//! measurement.
//!
//! `--iface can0,123:7FF,...` counts only the frames candump's filters pass (`cmd::filter`);
//! `--json` prints one document at the end instead of the lines (docs/json/bus-load.md).

use std::time::Duration;

use clap::Args;
use drivebus_drivers::can::{BusEvent, CanBus};
use drivebus_protocol::CanFrame;
use drivebus_runtime::forklift::link_budget::{
    worst_case_extended_frame_bits, worst_case_frame_bits,
};
use embedded_can::Frame as _;

use crate::cmd::iface;
use crate::cmd::output::Stdout;
use crate::error::ToolError;

/// Arguments of `drivebus bus-load`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus bus-load --iface can0 --seconds 10 --bitrate 1000000\n  drivebus bus-load --iface can0,000~7E0 --json   (all but node 0)"
)]
pub struct BusLoadArgs {
    /// CAN bus to listen on (can0, vcan0 or socketcand://HOST:PORT/CHANNEL), then candump
    /// filters: `can0,123:7FF,400~700`.
    #[arg(long, value_name = "IF[,FILTER]...")]
    pub iface: String,
    /// How many one-second windows to measure.
    #[arg(long, default_value_t = 10)]
    pub seconds: u32,
    /// Nominal bit rate of the bus, bit/s (a socket cannot tell it).
    #[arg(long = "bitrate", default_value_t = 1_000_000)]
    pub bitrate_bps: u32,
    /// One JSON document at the end (docs/json/bus-load.md).
    #[arg(long)]
    pub json: bool,
}

/// The `schema` version of the `--json` document (docs/json/bus-load.md).
pub const SCHEMA: u32 = 1;

/// The `--json` document of a measurement.
pub fn json_document(iface: &str, tally: &LoadTally, bitrate_bps: u32) -> serde_json::Value {
    let t = tally.total();
    let secs = tally.windows().len();
    let windows: Vec<serde_json::Value> = tally
        .windows()
        .iter()
        .enumerate()
        .map(|(i, w)| {
            serde_json::json!({
                "second": i + 1,
                "frames": w.frames,
                "bits": w.bits,
                "load_pct": w.load_pct(bitrate_bps, 1.0),
                "error_frames": w.error_frames,
            })
        })
        .collect();
    serde_json::json!({
        "schema": SCHEMA,
        "iface": iface,
        "bitrate_bps": bitrate_bps,
        "seconds": secs,
        "frame_bits": "worst case: 55 + 10 n (standard id), 80 + 10 n (extended id), n data bytes",
        "windows": windows,
        "total": {
            "frames": t.frames,
            "bits": t.bits,
            "frames_per_s": if secs > 0 { t.frames as f64 / secs as f64 } else { 0.0 },
            "average_load_pct": t.load_pct(bitrate_bps, secs as f64),
            "peak_load_pct": tally.peak_pct(bitrate_bps),
            "error_frames": t.error_frames,
        },
    })
}

/// `--bitrate` of `bus-load` and `monitor`: the load is bits over it, so 0 is refused.
pub fn check_bitrate(bitrate_bps: u32) -> Result<(), ToolError> {
    if bitrate_bps == 0 {
        return Err(ToolError::Usage(
            "--bitrate 0: give the bus bit rate in bit/s".into(),
        ));
    }
    Ok(())
}

/// Worst-case bits on the wire of one classic frame (module doc: 55 + 10 n or 80 + 10 n).
pub fn frame_bits(frame: &CanFrame) -> u32 {
    // Remote frames carry no data field (`data()` is empty for them).
    let n = u8::try_from(frame.data().len()).unwrap_or(u8::MAX);
    if frame.is_extended() {
        worst_case_extended_frame_bits(n)
    } else {
        worst_case_frame_bits(n)
    }
}

/// The count of one window (or of the whole measurement).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WindowCount {
    /// Data and remote frames seen.
    pub frames: u64,
    /// Their worst-case bits on the wire.
    pub bits: u64,
    /// Error frames seen (not counted as load).
    pub error_frames: u64,
}

impl WindowCount {
    /// Count one received item.
    pub fn add(&mut self, event: &BusEvent) {
        match event {
            BusEvent::Frame(f) => {
                self.frames += 1;
                self.bits += u64::from(frame_bits(f));
            }
            BusEvent::Error(_) => self.error_frames += 1,
        }
    }

    /// Load in percent of `bitrate_bps` over `window_s` seconds (0 for an empty or zero window).
    pub fn load_pct(&self, bitrate_bps: u32, window_s: f64) -> f64 {
        let capacity_bits = f64::from(bitrate_bps) * window_s;
        if capacity_bits > 0.0 {
            100.0 * self.bits as f64 / capacity_bits
        } else {
            0.0
        }
    }
}

/// The per-second windows of a measurement, filled from `(time since start, item)` pairs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadTally {
    windows: Vec<WindowCount>,
}

impl LoadTally {
    /// A tally of `seconds` one-second windows, all empty.
    pub fn new(seconds: u32) -> Self {
        Self {
            windows: vec![WindowCount::default(); seconds as usize],
        }
    }

    /// Count an item seen `at` after the start; items past the last window are ignored (false).
    pub fn add(&mut self, at: Duration, event: &BusEvent) -> bool {
        let index = usize::try_from(at.as_secs()).unwrap_or(usize::MAX);
        match self.windows.get_mut(index) {
            Some(w) => {
                w.add(event);
                true
            }
            None => false,
        }
    }

    /// The windows, second 0 first.
    pub fn windows(&self) -> &[WindowCount] {
        &self.windows
    }

    /// The sum over all windows.
    pub fn total(&self) -> WindowCount {
        self.windows
            .iter()
            .fold(WindowCount::default(), |a, w| WindowCount {
                frames: a.frames + w.frames,
                bits: a.bits + w.bits,
                error_frames: a.error_frames + w.error_frames,
            })
    }

    /// The highest one-second load, percent.
    pub fn peak_pct(&self, bitrate_bps: u32) -> f64 {
        self.windows
            .iter()
            .map(|w| w.load_pct(bitrate_bps, 1.0))
            .fold(0.0, f64::max)
    }
}

/// The line printed for window `index` (0-based; shown as the second it ends at).
pub fn window_line(index: usize, w: &WindowCount, bitrate_bps: u32) -> String {
    format!(
        "{:>4} s  {:>6} frames/s  {:>9} bit  load {:6.2} %  error frames {}",
        index + 1,
        w.frames,
        w.bits,
        w.load_pct(bitrate_bps, 1.0),
        w.error_frames
    )
}

/// The closing summary of a measurement.
pub fn total_line(tally: &LoadTally, bitrate_bps: u32) -> String {
    let t = tally.total();
    let secs = tally.windows().len();
    let frames_per_s = if secs > 0 {
        t.frames as f64 / secs as f64
    } else {
        0.0
    };
    format!(
        "total: {secs} s, {} frames ({frames_per_s:.1} frames/s), {} bit, average load {:.2} %, peak {:.2} %, error frames {}",
        t.frames,
        t.bits,
        t.load_pct(bitrate_bps, secs as f64),
        tally.peak_pct(bitrate_bps),
        t.error_frames
    )
}

/// Run `drivebus bus-load`.
pub fn run(args: BusLoadArgs) -> Result<(), ToolError> {
    if args.seconds == 0 {
        return Err(ToolError::Usage(
            "--seconds 0: measure at least one second".into(),
        ));
    }
    check_bitrate(args.bitrate_bps)?;
    let rt = crate::cmd::runtime()?;
    let (bus_text, filter) = iface::parse_filtered(&args.iface)?;
    let mut bus = iface::open(bus_text)?;
    let mut out = Stdout::stdout();
    if !args.json {
        out.line(format_args!(
            "drivebus bus-load: {} at {} bit/s for {} s; worst-case stuffed frame length 55 + 10 n bit (standard id), 80 + 10 n bit (extended id), n data bytes (can-utils canframelen.h CFL_WORSTCASE)",
            args.iface, args.bitrate_bps, args.seconds
        ))?;
        out.flush()?;
    }
    let mut tally = LoadTally::new(args.seconds);
    rt.block_on(async {
        let start = tokio::time::Instant::now();
        for second in 0..args.seconds {
            let end = start + Duration::from_secs(u64::from(second) + 1);
            while let Ok(item) = tokio::time::timeout_at(end, bus.recv()).await {
                let item = item?;
                if filter.event(&item.event) {
                    tally.add(start.elapsed(), &item.event);
                }
            }
            if args.json {
                continue;
            }
            if let Some(w) = tally.windows().get(second as usize) {
                out.line(format_args!(
                    "{}",
                    window_line(second as usize, w, args.bitrate_bps)
                ))?;
                out.flush()?;
            }
        }
        Ok::<(), ToolError>(())
    })?;
    if args.json {
        let doc = json_document(bus_text, &tally, args.bitrate_bps);
        out.line(format_args!("{doc}"))?;
    } else {
        out.line(format_args!("{}", total_line(&tally, args.bitrate_bps)))?;
    }
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivebus_drivers::can::ErrorFrame;
    use drivebus_protocol::frame::new_extended;

    fn std_frame(n: usize) -> CanFrame {
        CanFrame::new_standard(0x123, &[0xAA; 8][..n]).unwrap()
    }

    #[test]
    fn frame_bits_follow_canframelen_worst_case() {
        // canframelen.h: SFF (34 + 8n - 1) / 4 + 34 + 8n + 13, EFF (54 + 8n - 1) / 4 + 54 + 8n + 13
        for n in 0..=8usize {
            let n32 = n as u32;
            assert_eq!(frame_bits(&std_frame(n)), (33 + 8 * n32) / 4 + 47 + 8 * n32);
            let ext = new_extended(0x1ABC_DEF0, &[0x55; 8][..n]).unwrap();
            assert_eq!(frame_bits(&ext), (53 + 8 * n32) / 4 + 67 + 8 * n32);
        }
        assert_eq!(frame_bits(&std_frame(8)), 135);
        assert_eq!(frame_bits(&new_extended(1, &[0; 8]).unwrap()), 160);
        // A remote frame sends no data field, whatever its DLC.
        assert_eq!(
            frame_bits(&CanFrame::new_standard_remote(0x77, 8).unwrap()),
            55
        );
    }

    #[test]
    fn items_are_binned_by_second_and_errors_add_no_load() {
        let mut t = LoadTally::new(2);
        let f8 = BusEvent::Frame(std_frame(8));
        let f0 = BusEvent::Frame(std_frame(0));
        let err = BusEvent::Error(ErrorFrame::from_raw(0x2000_0040, &[0; 8]));
        assert!(t.add(Duration::from_millis(0), &f8));
        assert!(t.add(Duration::from_millis(999), &f0));
        assert!(t.add(Duration::from_millis(999), &err));
        assert!(t.add(Duration::from_millis(1000), &f8));
        assert!(!t.add(Duration::from_millis(2000), &f8));
        assert_eq!(
            t.windows(),
            &[
                WindowCount {
                    frames: 2,
                    bits: 135 + 55,
                    error_frames: 1
                },
                WindowCount {
                    frames: 1,
                    bits: 135,
                    error_frames: 0
                },
            ]
        );
        assert_eq!(
            t.total(),
            WindowCount {
                frames: 3,
                bits: 325,
                error_frames: 1
            }
        );
    }

    /// 1000 eight-byte standard frames in a second at 500 kbit/s: 135 000 / 500 000 = 27 %.
    #[test]
    fn load_is_bits_over_bitrate_times_window() {
        let mut t = LoadTally::new(2);
        let f8 = BusEvent::Frame(std_frame(8));
        for i in 0..1000u64 {
            t.add(Duration::from_micros(i * 1000), &f8);
        }
        let first = t.windows()[0];
        assert_eq!(first.bits, 135_000);
        assert!((first.load_pct(500_000, 1.0) - 27.0).abs() < 1e-12);
        assert_eq!(t.windows()[1].load_pct(500_000, 1.0), 0.0);
        assert!((t.peak_pct(500_000) - 27.0).abs() < 1e-12);
        let line = total_line(&t, 500_000);
        assert_eq!(
            line,
            "total: 2 s, 1000 frames (500.0 frames/s), 135000 bit, average load 13.50 %, peak 27.00 %, error frames 0"
        );
        assert_eq!(
            window_line(0, &first, 500_000),
            "   1 s    1000 frames/s     135000 bit  load  27.00 %  error frames 0"
        );
        assert_eq!(WindowCount::default().load_pct(0, 1.0), 0.0);
        let doc = json_document("vcan0", &t, 500_000);
        assert_eq!(doc["schema"], SCHEMA);
        assert_eq!(doc["windows"][0]["frames"], 1000);
        assert_eq!(doc["windows"][0]["load_pct"], 27.0);
        assert_eq!(doc["total"]["average_load_pct"], 13.5);
        assert_eq!(doc["total"]["peak_load_pct"], 27.0);
        assert_eq!(doc["windows"].as_array().map(Vec::len), Some(2));
    }
}
