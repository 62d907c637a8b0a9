//! `drivebus replay LOG --iface IF [--speed X] [--loop] [--dry-run]`: send a `candump -L` log back
//! onto a bus with its original timing.
//!
//! Frame `k` is sent at `start + (t_k - t_0) / speed`, where `t_k` is its log timestamp: every
//! deadline is absolute from the start of the pass, so sleep overshoot does not accumulate. A
//! timestamp earlier than the one before (a hand-merged log) is sent right after its predecessor,
//! in line order, and counted. With `--loop` pass `p` starts at `start + p * period`, the period
//! being the log's span plus its mean gap between frames (one second when the log has a single
//! instant), all divided by the speed.
//!
//! The log is streamed, never held in memory: a first pass checks it (malformed lines reported
//! with their number on stderr, interfaces mapped, span and period measured) before any interface
//! is opened, then each pass reads it again from the start while sending. So LOG must be a regular
//! file (a pipe cannot be read twice); memory stays bounded whatever its size.
//!
//! Interfaces (each IF a SocketCAN interface or `socketcand://HOST:PORT/CHANNEL`):
//! `--iface IF` sends everything on IF whatever interface the log names;
//! `--iface IF=LOGIF` (repeatable) sends the frames the log recorded on LOGIF onto IF, in
//! canplayer's order (`<write-if>=<log-if>`, e.g. `can0=vcan0`), and a log interface with no
//! mapping is refused before anything is sent. Error frames (reports of the recording controller)
//! and CAN FD frames (a classic socket cannot send them) are skipped and counted. A raw DLC 9..15
//! (`_E` suffix) is sent as recorded on SocketCAN (socketcand carries DLC 0..8, so there it goes
//! out as DLC 8). `--dry-run` does all of it, timing included, but opens no
//! interface and sends nothing.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufReader, Seek as _};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use clap::Args;
use drivebus_drivers::can::candump::{LogFrame, LogReadError, LogReader, LogRecord, LogTimestamp};
use drivebus_drivers::can::{BusError, IfaceBus};
use drivebus_protocol::CanFrame;
use thiserror::Error;

use crate::cmd::iface;
use crate::cmd::output::{emit, note};
use crate::error::ToolError;

/// Arguments of `drivebus replay`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus replay session.log --iface vcan0 --speed 2\n  drivebus replay two-buses.log --iface can0=vcan0 --iface can1=vcan10 --loop\n  drivebus replay big.log --iface can0 --speed 100 --dry-run"
)]
pub struct ReplayArgs {
    /// candump -L log file to send.
    pub log: PathBuf,
    /// Where to send: `IF` for every frame, or `IF=LOGIF` (canplayer's `<write-if>=<log-if>`)
    /// per interface of the log (repeatable).
    #[arg(long = "iface", required = true, value_name = "IF|IF=LOGIF")]
    pub ifaces: Vec<String>,
    /// Speed factor: 2 plays twice as fast, 0.5 at half speed.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Start again after the end, until interrupted.
    #[arg(long = "loop")]
    pub repeat: bool,
    /// Check the log and go through its timing, but open no interface and send nothing.
    #[arg(long)]
    pub dry_run: bool,
}

/// What is wrong with a replay request or log.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ReplayError {
    /// The speed factor is not a positive finite number.
    #[error("--speed {0}: must be a positive number")]
    BadSpeed(f64),
    /// A `--iface` value is neither `IF` nor `IF=LOGIF`.
    #[error(
        "--iface {0:?}: give IF, or IF=LOGIF to send the log's LOGIF frames on IF (canplayer's <write-if>=<log-if>)"
    )]
    BadMapping(String),
    /// Both a plain `--iface IF` and other `--iface` values were given.
    #[error(
        "--iface {0:?}: a plain IF sends everything, it cannot be combined with other --iface values"
    )]
    MixedMapping(String),
    /// The log names an interface that no `--iface IF=LOGIF` maps.
    #[error("the log has frames on {0}, which no --iface IF={0} maps")]
    Unmapped(String),
    /// The log, scaled by the speed, lasts longer than a timer can represent.
    #[error("the log's span divided by --speed {0} is too long to schedule")]
    SpanTooLong(f64),
}

/// Where the log's interfaces go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum IfaceMap {
    /// Every frame onto this interface.
    All(String),
    /// Log interface -> bus interface.
    Each(BTreeMap<String, String>),
}

impl IfaceMap {
    /// Parse the `--iface` values.
    pub fn parse(values: &[String]) -> Result<Self, ReplayError> {
        let mut each = BTreeMap::new();
        for v in values {
            match v.split_once('=') {
                // canplayer's order: <write-if>=<log-if>.
                Some((to, from)) if !from.is_empty() && !to.is_empty() && !from.contains('=') => {
                    each.insert(from.to_owned(), to.to_owned());
                }
                Some(_) => return Err(ReplayError::BadMapping(v.clone())),
                None if v.is_empty() => return Err(ReplayError::BadMapping(v.clone())),
                None if values.len() == 1 => return Ok(IfaceMap::All(v.clone())),
                None => return Err(ReplayError::MixedMapping(v.clone())),
            }
        }
        Ok(IfaceMap::Each(each))
    }

    /// The bus interface for frames logged on `log_iface`.
    pub fn target(&self, log_iface: &str) -> Result<&str, ReplayError> {
        match self {
            IfaceMap::All(to) => Ok(to),
            IfaceMap::Each(m) => m
                .get(log_iface)
                .map(String::as_str)
                .ok_or_else(|| ReplayError::Unmapped(log_iface.to_owned())),
        }
    }
}

/// One frame to send and when, relative to the start of a pass.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Step {
    /// Send time after the start of the pass (already divided by the speed).
    pub offset: Duration,
    /// The interface the log recorded it on.
    pub log_iface: String,
    /// The frame.
    pub frame: CanFrame,
    /// Raw DLC 9..15 of an 8-byte frame, when the log has one.
    pub len8_dlc: Option<u8>,
}

fn as_duration(t: &LogTimestamp) -> Duration {
    Duration::from_secs(t.secs).saturating_add(Duration::from_nanos(u64::from(t.nanos)))
}

/// The timing of a log, record by record (module doc): each classic frame's send offset, the
/// skipped records, and the `--loop` period of what was seen so far. Holds no record.
#[derive(Debug, Clone, PartialEq)]
pub struct Timeline {
    speed: f64,
    first: Option<Duration>,
    last_raw: Duration,
    /// Classic frames scheduled.
    pub frames: u64,
    /// Error frames skipped.
    pub error_frames: u64,
    /// CAN FD frames skipped.
    pub fd_frames: u64,
    /// Records whose timestamp is earlier than the one before (sent right after it).
    pub backwards: u64,
}

impl Timeline {
    /// An empty timeline played at `speed`.
    pub fn new(speed: f64) -> Result<Self, ReplayError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(ReplayError::BadSpeed(speed));
        }
        Ok(Self {
            speed,
            first: None,
            last_raw: Duration::ZERO,
            frames: 0,
            error_frames: 0,
            fd_frames: 0,
            backwards: 0,
        })
    }

    fn scale(&self, d: Duration) -> Result<Duration, ReplayError> {
        Duration::try_from_secs_f64(d.as_secs_f64() / self.speed)
            .map_err(|_| ReplayError::SpanTooLong(self.speed))
    }

    /// The next record: its step, or `None` when it is skipped (and counted).
    pub fn step(&mut self, record: LogRecord) -> Result<Option<Step>, ReplayError> {
        let (frame, len8_dlc) = match record.frame {
            LogFrame::Classic { frame, len8_dlc } => (frame, len8_dlc),
            LogFrame::Error { .. } => {
                self.error_frames += 1;
                return Ok(None);
            }
            LogFrame::Fd(_) => {
                self.fd_frames += 1;
                return Ok(None);
            }
        };
        let t = as_duration(&record.timestamp);
        let t0 = *self.first.get_or_insert(t);
        let mut raw = t.saturating_sub(t0);
        if raw < self.last_raw {
            self.backwards += 1;
            raw = self.last_raw;
        }
        self.last_raw = raw;
        self.frames += 1;
        Ok(Some(Step {
            offset: self.scale(raw)?,
            log_iface: record.iface,
            frame,
            len8_dlc,
        }))
    }

    /// The offset of the last frame (the span of one pass).
    pub fn span(&self) -> Result<Duration, ReplayError> {
        self.scale(self.last_raw)
    }

    /// Time from the start of one `--loop` pass to the next.
    pub fn period(&self) -> Result<Duration, ReplayError> {
        let gaps = u32::try_from(self.frames.saturating_sub(1)).unwrap_or(u32::MAX);
        let gap = if gaps > 0 && !self.last_raw.is_zero() {
            self.last_raw / gaps
        } else {
            Duration::from_secs(1)
        };
        self.scale(self.last_raw.saturating_add(gap))
    }
}

/// How long a full transmit queue may stay full before the replay gives up.
const TX_FULL_GIVE_UP: Duration = Duration::from_secs(1);
/// Pause between retries on a full transmit queue.
const TX_FULL_RETRY: Duration = Duration::from_micros(200);

fn send(bus: &mut IfaceBus, step: &Step) -> Result<(), ToolError> {
    let started = Instant::now();
    loop {
        match bus.try_send_with_len8_dlc(&step.frame, step.len8_dlc) {
            Ok(()) => return Ok(()),
            Err(BusError::TxQueueFull { .. }) if started.elapsed() < TX_FULL_GIVE_UP => {
                std::thread::sleep(TX_FULL_RETRY);
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// The log file, read from the start for each pass.
struct Log {
    path: PathBuf,
    file: File,
}

impl Log {
    fn open(path: &Path) -> Result<Self, ToolError> {
        let file = File::open(path).map_err(|source| ToolError::Io {
            what: format!("opening {}", path.display()),
            source,
        })?;
        let meta = file.metadata().map_err(|source| ToolError::Io {
            what: format!("reading {}", path.display()),
            source,
        })?;
        if !meta.is_file() {
            return Err(ToolError::Usage(format!(
                "{}: not a regular file; replay reads the log twice (check, then send), so save \
                 a pipe's output to a file first",
                path.display()
            )));
        }
        Ok(Self {
            path: path.to_owned(),
            file,
        })
    }

    /// The records from the start of the file.
    fn records(&mut self) -> Result<LogReader<BufReader<&File>>, ToolError> {
        self.file.rewind().map_err(|source| ToolError::Io {
            what: format!("rewinding {}", self.path.display()),
            source,
        })?;
        Ok(LogReader::new(BufReader::with_capacity(
            LOG_BUFFER_BYTES,
            &self.file,
        )))
    }

    fn read_error(&self, source: std::io::Error) -> ToolError {
        ToolError::Io {
            what: format!("reading {}", self.path.display()),
            source,
        }
    }
}

/// Read buffer of the log.
const LOG_BUFFER_BYTES: usize = 64 * 1024;

/// What the checking pass found.
struct Checked {
    timeline: Timeline,
    /// The interfaces to open.
    targets: BTreeSet<String>,
}

/// The checking pass: every line parsed, malformed ones reported, every interface mapped.
fn check(log: &mut Log, map: &IfaceMap, speed: f64) -> Result<Checked, ToolError> {
    let usage = |e: ReplayError| ToolError::Usage(e.to_string());
    let mut timeline = Timeline::new(speed).map_err(usage)?;
    let mut targets = BTreeSet::new();
    let path = log.path.display().to_string();
    for item in log.records()? {
        match item {
            Ok(record) => {
                if let Some(step) = timeline.step(record).map_err(usage)? {
                    let to = map.target(&step.log_iface).map_err(usage)?;
                    if !targets.contains(to) {
                        targets.insert(to.to_owned());
                    }
                }
            }
            Err(LogReadError::Line(e)) => note!("drivebus replay: skipped {path}: {e}"),
            Err(LogReadError::Io(e)) => return Err(log.read_error(e)),
        }
    }
    Ok(Checked { timeline, targets })
}

/// Where the frames go: the open interfaces, or nowhere (`--dry-run`).
enum Sink {
    Buses(BTreeMap<String, IfaceBus>),
    DryRun,
}

impl Sink {
    fn send(&mut self, to: &str, step: &Step) -> Result<(), ToolError> {
        match self {
            Sink::Buses(buses) => {
                let bus = buses.get_mut(to).ok_or_else(|| {
                    ToolError::Failed(format!(
                        "{to}: not opened (the log changed after it was checked)"
                    ))
                })?;
                send(bus, step)
            }
            Sink::DryRun => Ok(()),
        }
    }
}

/// What the passes did.
#[derive(Debug, Default)]
struct Played {
    sent: u64,
    passes: u32,
    max_late: Duration,
}

/// Send the log, pass after pass (`passes` of them, or until interrupted), on absolute deadlines.
fn play(
    log: &mut Log,
    map: &IfaceMap,
    sink: &mut Sink,
    speed: f64,
    period: Duration,
    passes: Option<u32>,
) -> Result<Played, ToolError> {
    let usage = |e: ReplayError| ToolError::Usage(e.to_string());
    let start = Instant::now();
    let mut played = Played::default();
    loop {
        let base = period
            .checked_mul(played.passes)
            .and_then(|d| start.checked_add(d))
            .ok_or_else(|| usage(ReplayError::SpanTooLong(speed)))?;
        let mut timeline = Timeline::new(speed).map_err(usage)?;
        for item in log.records()? {
            let record = match item {
                Ok(record) => record,
                // Reported by the checking pass.
                Err(LogReadError::Line(_)) => continue,
                Err(LogReadError::Io(e)) => return Err(log.read_error(e)),
            };
            let Some(step) = timeline.step(record).map_err(usage)? else {
                continue;
            };
            let to = map.target(&step.log_iface).map_err(usage)?;
            let deadline = base
                .checked_add(step.offset)
                .ok_or_else(|| usage(ReplayError::SpanTooLong(speed)))?;
            let now = Instant::now();
            if deadline > now {
                std::thread::sleep(deadline - now);
            }
            played.max_late = played
                .max_late
                .max(Instant::now().saturating_duration_since(deadline));
            sink.send(to, &step)?;
            played.sent += 1;
        }
        played.passes += 1;
        if passes.is_some_and(|n| played.passes >= n) {
            return Ok(played);
        }
    }
}

/// Run `drivebus replay`.
pub fn run(args: ReplayArgs) -> Result<(), ToolError> {
    let usage = |e: ReplayError| ToolError::Usage(e.to_string());
    let map = IfaceMap::parse(&args.ifaces).map_err(usage)?;
    Timeline::new(args.speed).map_err(usage)?;
    let mut log = Log::open(&args.log)?;
    let Checked { timeline, targets } = check(&mut log, &map, args.speed)?;
    if timeline.frames == 0 {
        return Err(ToolError::Failed(format!(
            "{}: no classic CAN frame to send ({} error frames, {} FD frames skipped)",
            args.log.display(),
            timeline.error_frames,
            timeline.fd_frames
        )));
    }
    let span = timeline.span().map_err(usage)?;
    let period = timeline.period().map_err(usage)?;
    // Open every target once, before sending anything.
    let mut sink = if args.dry_run {
        Sink::DryRun
    } else {
        // Every target checked before the first is opened.
        let specs = targets
            .iter()
            .map(|to| Ok((to.clone(), iface::parse(to)?)))
            .collect::<Result<Vec<_>, ToolError>>()?;
        let mut buses = BTreeMap::new();
        for (to, spec) in specs {
            buses.insert(to, spec.open()?);
        }
        Sink::Buses(buses)
    };
    emit(&format!(
        "drivebus replay: {} frames over {:.3} s onto {}{}; skipped {} error frames, {} CAN FD frames{}\n",
        timeline.frames,
        span.as_secs_f64(),
        targets.iter().cloned().collect::<Vec<_>>().join(","),
        if args.dry_run {
            " (dry run: nothing sent)"
        } else {
            ""
        },
        timeline.error_frames,
        timeline.fd_frames,
        if timeline.backwards > 0 {
            format!("; {} timestamps went backwards", timeline.backwards)
        } else {
            String::new()
        }
    ))?;
    let start = Instant::now();
    let passes = if args.repeat { None } else { Some(1) };
    let played = play(&mut log, &map, &mut sink, args.speed, period, passes)?;
    emit(&format!(
        "{} {} frames in {} pass(es) in {:.3} s; latest frame {} us after its deadline\n",
        if args.dry_run { "timed" } else { "sent" },
        played.sent,
        played.passes,
        start.elapsed().as_secs_f64(),
        played.max_late.as_micros()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivebus_drivers::can::candump::parse_line;
    use embedded_can::Frame as _;

    fn records(text: &str) -> Vec<LogRecord> {
        text.lines().map(|l| parse_line(l).unwrap()).collect()
    }

    /// What a pass over `records` sends, and the timeline after it.
    struct Schedule {
        steps: Vec<Step>,
        timeline: Timeline,
        period: Duration,
    }

    fn schedule(records: &[LogRecord], speed: f64) -> Result<Schedule, ReplayError> {
        let mut timeline = Timeline::new(speed)?;
        let mut steps = Vec::new();
        for r in records {
            steps.extend(timeline.step(r.clone())?);
        }
        let period = timeline.period()?;
        Ok(Schedule {
            steps,
            timeline,
            period,
        })
    }

    #[test]
    fn offsets_are_relative_to_the_first_frame_and_scaled_by_speed() {
        let log = records(
            "(1700000000.500000) vcan0 061#01\n\
             (1700000000.750000) vcan0 062#02\n\
             (1700000001.500000) vcan1 063#03\n",
        );
        let s = schedule(&log, 1.0).unwrap();
        let offsets: Vec<_> = s.steps.iter().map(|x| x.offset).collect();
        assert_eq!(
            offsets,
            [
                Duration::ZERO,
                Duration::from_millis(250),
                Duration::from_secs(1)
            ]
        );
        assert_eq!(s.steps[2].log_iface, "vcan1");
        assert_eq!(s.steps[1].frame.data(), &[2]);
        // span 1 s + mean gap 0.5 s
        assert_eq!(s.period, Duration::from_millis(1500));
        let fast = schedule(&log, 2.0).unwrap();
        assert_eq!(fast.steps[1].offset, Duration::from_millis(125));
        assert_eq!(fast.steps[2].offset, Duration::from_millis(500));
        assert_eq!(fast.period, Duration::from_millis(750));
    }

    #[test]
    fn error_and_fd_frames_are_skipped_and_counted_nanoseconds_kept() {
        let log = records(
            "(0000000010.000000001) vcan0 20000040#0000000000000000\n\
             (0000000010.000000002) vcan0 123##1AABB\n\
             (0000000010.000000003) vcan0 123#1122334455667788_E\n\
             (0000000010.000001003) vcan0 12345678#R\n",
        );
        let s = schedule(&log, 1.0).unwrap();
        assert_eq!((s.timeline.error_frames, s.timeline.fd_frames), (1, 1));
        assert_eq!(s.steps.len(), 2);
        assert_eq!(s.steps[0].offset, Duration::ZERO);
        assert_eq!(s.steps[0].len8_dlc, Some(14));
        assert_eq!(s.steps[1].offset, Duration::from_micros(1));
        assert!(s.steps[1].frame.is_remote_frame() && s.steps[1].frame.is_extended());
    }

    #[test]
    fn backwards_timestamps_keep_line_order_and_single_instants_loop_each_second() {
        let log = records("(5.000000) vcan0 001#\n(6.000000) vcan0 002#\n(5.500000) vcan0 003#\n");
        let s = schedule(&log, 1.0).unwrap();
        assert_eq!(s.timeline.backwards, 1);
        assert_eq!(s.steps[2].offset, Duration::from_secs(1));
        let one = schedule(&records("(5.000000) vcan0 001#"), 4.0).unwrap();
        assert_eq!(one.period, Duration::from_millis(250));
    }

    #[test]
    fn bad_speeds_are_refused() {
        let log = records("(5.000000) vcan0 001#\n(6.000000) vcan0 002#\n");
        for speed in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                schedule(&log, speed),
                Err(ReplayError::BadSpeed(_))
            ));
        }
        assert!(matches!(
            schedule(&log, 1e-300),
            Err(ReplayError::SpanTooLong(_))
        ));
    }

    #[test]
    fn interface_mapping() {
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        let all = IfaceMap::parse(&s(&["vcan0"])).unwrap();
        assert_eq!(all.target("vcan10"), Ok("vcan0"));
        let each = IfaceMap::parse(&s(&["can0=vcan0", "can1=vcan10"])).unwrap();
        assert_eq!(each.target("vcan10"), Ok("can1"));
        assert_eq!(each.target("vcan0"), Ok("can0"));
        assert_eq!(
            each.target("can5"),
            Err(ReplayError::Unmapped("can5".into()))
        );
        assert_eq!(
            IfaceMap::parse(&s(&["vcan0", "can1=vcan1"])),
            Err(ReplayError::MixedMapping("vcan0".into()))
        );
        for bad in ["=vcan0", "can0=", "a=b=c", ""] {
            assert_eq!(
                IfaceMap::parse(&s(&[bad])),
                Err(ReplayError::BadMapping(bad.into()))
            );
        }
    }

    /// A log of `copies` copies of a 2-interface block, in a scratch file.
    fn log_file(name: &str, copies: usize) -> PathBuf {
        use std::io::Write as _;
        let path =
            std::env::temp_dir().join(format!("drivebus-replay-{name}-{}.log", std::process::id()));
        let mut f = std::io::BufWriter::new(File::create(&path).unwrap());
        for k in 0..copies {
            // All at one instant per copy: a dry run at high speed never sleeps long.
            writeln!(f, "(1700000000.{:06}) vcan0 061#0000000008000100", k % 1000).unwrap();
            writeln!(f, "(1700000000.{:06}) vcan1 069#0000C03F00000040", k % 1000).unwrap();
            writeln!(f, "not a candump line").unwrap();
            writeln!(
                f,
                "(1700000000.{:06}) vcan0 20000040#0000000000000000",
                k % 1000
            )
            .unwrap();
        }
        f.flush().unwrap();
        path
    }

    fn map(values: &[&str]) -> IfaceMap {
        IfaceMap::parse(&values.iter().map(|v| v.to_string()).collect::<Vec<_>>()).unwrap()
    }

    #[test]
    fn the_log_is_streamed_in_bounded_memory_whatever_its_size() {
        // 30 000 copies: a 4.2 MB log. Before streaming, replay held every record (about 6x the
        // log in memory); now the peak is the read buffer, one line and one record.
        let path = log_file("memory", 30_000);
        let log_bytes = std::fs::metadata(&path).unwrap().len();
        let map = map(&["can0=vcan0", "can1=vcan1"]);
        let measured = drivebus_alloc_count::measure(|| {
            let mut log = Log::open(&path)?;
            let checked = check(&mut log, &map, 1e6)?;
            let period = checked
                .timeline
                .period()
                .map_err(|e| ToolError::Usage(e.to_string()))?;
            let played = play(&mut log, &map, &mut Sink::DryRun, 1e6, period, Some(1))?;
            Ok::<_, ToolError>((checked, played))
        });
        let _ = std::fs::remove_file(&path);
        let peak_bytes = measured.peak_bytes;
        let (checked, played) = measured.value.unwrap();
        assert_eq!(checked.timeline.frames, 60_000);
        assert_eq!(checked.timeline.error_frames, 30_000);
        assert_eq!(
            checked
                .targets
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
            ["can0", "can1"]
        );
        assert_eq!((played.sent, played.passes), (60_000, 1));
        assert!(log_bytes > 4_000_000, "{log_bytes}");
        assert!(
            peak_bytes < 256 * 1024,
            "peak heap {peak_bytes} bytes for a {log_bytes}-byte log"
        );
    }

    #[test]
    fn loop_passes_reread_the_file_from_the_start() {
        let path = log_file("loop", 10);
        let map = map(&["can0"]);
        let mut log = Log::open(&path).unwrap();
        let checked = check(&mut log, &map, 1e6).unwrap();
        let period = checked.timeline.period().unwrap();
        let played = play(&mut log, &map, &mut Sink::DryRun, 1e6, period, Some(3)).unwrap();
        let _ = std::fs::remove_file(&path);
        assert_eq!((played.sent, played.passes), (60, 3));
        assert_eq!(checked.targets.into_iter().collect::<Vec<_>>(), ["can0"]);
    }

    #[test]
    fn an_unmapped_interface_is_refused_by_the_check_and_a_pipe_is_not_a_log() {
        let path = log_file("unmapped", 2);
        let mut log = Log::open(&path).unwrap();
        let err = match check(&mut log, &map(&["can0=vcan0"]), 1.0) {
            Err(e) => e,
            Ok(_) => panic!("vcan1 is not mapped"),
        };
        let _ = std::fs::remove_file(&path);
        assert_eq!(err.exit_code(), 2);
        assert!(err.to_string().contains("vcan1"), "{err}");
        let err = match Log::open(Path::new("/dev/null")) {
            Err(e) => e,
            Ok(_) => panic!("/dev/null is not a regular file"),
        };
        assert!(err.to_string().contains("not a regular file"), "{err}");
    }
}
