//! `drivebus mrj4 ...`: technician commands for MR-J4-_A amplifiers on an RS-422 line, the frame
//! explainer, and `drivebus sim mrj4` (the mock amplifier on a pseudo-terminal).
//!
//! ```text
//! drivebus mrj4 --port /dev/ttyUSB0 --station 1 status          every status display item
//! drivebus mrj4 --port /dev/ttyUSB0 --station 1 alarms          current alarm and the 16-entry history
//! drivebus mrj4 --port /dev/ttyUSB0 --station 1 params PA13 PC21   values, limits, symbols
//! drivebus mrj4 --port /dev/ttyUSB0 --station 1 set PA10 200 [--eeprom]
//! drivebus mrj4 --port /dev/ttyUSB0 --station 1 io              input/output devices and pins
//! drivebus mrj4 explain '01 30 30 31 02 38 31 03 46 46'          a captured frame, field by field
//! drivebus mrj4 explain '<SOH>001<STX>81<ETX>FF'
//! drivebus sim mrj4 --stations 0,1                              prints the pty path it serves
//! ```
//!
//! `--json` makes `status`, `alarms`, `params`, `set` and `io` print one JSON document instead of
//! the text (docs/json/mrj4.md); both come from the same reads.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use clap::{Args, Subcommand, ValueEnum};
use drivebus_drivers::mrj4::link::SerialLink;
use drivebus_drivers::mrj4::settings::{ControlMode, LinkSettings, Mrj4Settings};
use drivebus_drivers::mrj4::{Amplifier, ParamId};
use drivebus_drivers::serial::{LineFraming, pty_pair};
use drivebus_drivers::sim::mrj4::{MockLine, MockStation, MockStationConfig};
use drivebus_protocol::mrj4::checksum::checksum;
use drivebus_protocol::mrj4::command::code;
use drivebus_protocol::mrj4::frame::{EOT, ETX, SOH, STX};
use drivebus_protocol::mrj4::param::WriteMode;
use drivebus_protocol::mrj4::{
    CommandFrame, ErrorCode, Mrj4Dialect, Request, ResponseFrame, Station, StationAddr, StatusItem,
};

use crate::cmd::args::duration;
use crate::cmd::output::{emit, note};
use crate::error::ToolError;

/// Arguments of `drivebus mrj4`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus mrj4 --port /dev/ttyUSB0 --station 1 status\n  drivebus mrj4 explain '01 30 30 31 02 38 31 03 46 46'"
)]
pub struct Mrj4Args {
    /// Serial device of the RS-422 adapter (not needed for `explain`).
    #[arg(long, global = true)]
    pub port: Option<PathBuf>,
    /// Station number 0..=31 ([Pr. PC20]).
    #[arg(long, global = true, default_value_t = 0)]
    pub station: u8,
    /// Baud rate ([Pr. PC21]): 9600, 19200, 38400, 57600 or 115200.
    #[arg(long, global = true, default_value_t = 115_200)]
    pub baud: u32,
    /// Reply start timeout in ms (default: the settings' value, docs/mrj4.md §2.6: 300).
    #[arg(long, global = true)]
    pub timeout_ms: Option<u64>,
    /// Take the MR-J4 settings (the `[mrj4]` table: link timing, dialect, ...) from this forklift
    /// config instead of the defaults.
    #[arg(long, global = true)]
    pub config: Option<PathBuf>,
    /// One JSON document instead of the text (docs/json/mrj4.md; not for `explain`).
    #[arg(long, global = true)]
    pub json: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Mrj4Command,
}

/// The `schema` version of the `--json` documents (docs/json/mrj4.md).
pub const SCHEMA: u32 = 1;

/// What a reading command found: its text and its JSON document, built from the same reads.
struct Report {
    text: String,
    json: serde_json::Value,
}

/// The document of `command` on `station` with the command's own `fields`.
fn document(command: &str, station: u8, fields: serde_json::Value) -> serde_json::Value {
    let mut doc = serde_json::json!({"schema": SCHEMA, "command": command, "station": station});
    if let (Some(d), serde_json::Value::Object(f)) = (doc.as_object_mut(), fields) {
        d.extend(f);
    }
    doc
}

/// The `mrj4` subcommands.
#[derive(Debug, Subcommand)]
pub enum Mrj4Command {
    /// Read every status display item with its unit.
    Status,
    /// Read the current alarm and the alarm history.
    Alarms,
    /// Read parameters (value, limits, symbol); default: the ones the lift uses.
    Params {
        /// Parameter names such as PA13 PC21.
        names: Vec<String>,
    },
    /// Write a parameter (RAM unless --eeprom); the value is checked against its limits first.
    Set {
        /// Parameter name, e.g. PA10.
        param: String,
        /// Value in the parameter's display type: `0100` for a hex one, `55.5` for a decimal one.
        value: String,
        /// Write to EEP-ROM (kept over power cycles; about 100 000 writes endurance).
        #[arg(long)]
        eeprom: bool,
    },
    /// Read the input/output device and pin maps.
    Io,
    /// Decode a captured frame field by field (hex bytes, or text with `<SOH>` `<STX>` `<ETX>` `\xNN`).
    Explain {
        /// The frame.
        frame: String,
    },
}

/// Control mode of the mock stations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Position control (pulse train).
    Position,
    /// Speed control (analog VC).
    Speed,
    /// Torque control (analog TC).
    Torque,
}

/// Arguments of `drivebus sim mrj4`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus sim mrj4 --stations 0,1 --mode speed   (prints the pty path to give to --port)"
)]
pub struct SimMrj4Args {
    /// Station numbers on the line, e.g. 0,1.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub stations: Vec<u8>,
    /// Control mode of every station.
    #[arg(long, value_enum, default_value_t = ModeArg::Position)]
    pub mode: ModeArg,
    /// Load on each carrier, kg.
    #[arg(long, default_value_t = 0.0)]
    pub load_kg: f64,
    /// Baud rate the stations report in PC21 (a pty carries any).
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// A constant voltage on a station's analog command input (VC in speed mode, TC in torque
    /// mode), as STATION=VOLTS; repeatable. The status display shows it; the motor turns only once
    /// SON and ST1/ST2 are switched on over the link (`92`/`60`), as on the amplifier.
    #[arg(long = "analog-v", value_name = "STATION=VOLTS", value_parser = station_value)]
    pub analog_v: Vec<(u8, f64)>,
    /// A constant command pulse train on a station's PP/NP input (position mode), as
    /// STATION=PULSES_PER_S (signed); repeatable. Above the pulse limit it is refused.
    #[arg(long = "pulse-pps", value_name = "STATION=PPS", value_parser = station_value)]
    pub pulse_pps: Vec<(u8, f64)>,
    /// Servo-on without a host: `[Pr. PD01]` forces SON on (input auto-on), so a position-mode
    /// station follows --pulse-pps by itself.
    #[arg(long)]
    pub servo_on: bool,
    /// Print what is served as one JSON line instead of the path (docs/json/sim.md).
    #[arg(long)]
    pub json: bool,
}

/// Parse `STATION=VALUE` (e.g. `0=2.5`).
fn station_value(text: &str) -> Result<(u8, f64), String> {
    let (station, value) = text
        .split_once('=')
        .ok_or_else(|| format!("{text:?}: expected STATION=VALUE, e.g. 0=2.5"))?;
    let station: u8 = station
        .trim()
        .parse()
        .map_err(|_| format!("{text:?}: station {station:?} is not a number 0..=31"))?;
    let value: f64 = value
        .trim()
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .ok_or_else(|| format!("{text:?}: value {value:?} is not a finite number"))?;
    Ok((station, value))
}

/// The parameters `params` shows without names.
const DEFAULT_PARAMS: [&str; 13] = [
    "PA01", "PA05", "PA06", "PA07", "PA10", "PA13", "PC12", "PC13", "PC20", "PC21", "PC37", "PC38",
    "PC43",
];

/// Run `drivebus mrj4 ...`.
pub fn run(args: Mrj4Args) -> Result<(), ToolError> {
    if let Mrj4Command::Explain { frame } = &args.command {
        let bytes = parse_frame_text(frame).map_err(ToolError::Usage)?;
        let (text, problem) = explain(&bytes);
        emit(&text)?;
        return match problem {
            Some(p) => Err(ToolError::Failed(format!("the frame is not valid: {p}"))),
            None => Ok(()),
        };
    }
    let port = args
        .port
        .clone()
        .ok_or_else(|| ToolError::Usage("--port PATH is required".into()))?;
    let station = Station::new(args.station).map_err(|e| ToolError::Usage(e.to_string()))?;
    let framing = LineFraming::mrj4(args.baud);
    framing
        .validate_mrj4()
        .map_err(|e| ToolError::Usage(e.to_string()))?;
    let settings = match &args.config {
        Some(path) => drivebus_runtime::forklift::ForkliftConfig::load(path)?.mrj4,
        None => Mrj4Settings::default(),
    };
    let link_settings = LinkSettings {
        reply_start_timeout_ms: args
            .timeout_ms
            .unwrap_or(settings.link.reply_start_timeout_ms),
        ..settings.link.clone()
    };
    crate::cmd::runtime()?.block_on(async move {
        let link = SerialLink::open(&port, framing, link_settings, settings.dialect.to_dialect())?;
        let amp = Amplifier::new(Arc::new(link), station);
        let n = station.number();
        let report = match &args.command {
            Mrj4Command::Status => status_report(&amp, n).await?,
            Mrj4Command::Alarms => alarms_report(&amp, n).await?,
            Mrj4Command::Params { names } => params_report(&amp, n, names).await?,
            Mrj4Command::Set {
                param,
                value,
                eeprom,
            } => {
                let id: ParamId = param
                    .parse()
                    .map_err(|e| ToolError::Usage(format!("{e}")))?;
                let mode = if *eeprom {
                    WriteMode::Eeprom
                } else {
                    WriteMode::Ram
                };
                let after = amp.write_param_text(id, value, mode).await?;
                let memory = if *eeprom { "EEP-ROM" } else { "RAM" };
                Report {
                    text: format!("{id} = {} ({memory})\n", after.display()),
                    json: document(
                        "set",
                        n,
                        serde_json::json!({"param": id.to_string(), "value": after.display(), "memory": memory}),
                    ),
                }
            }
            Mrj4Command::Io => io_report(&amp, n).await?,
            Mrj4Command::Explain { .. } => Report {
                text: String::new(),
                json: serde_json::Value::Null,
            },
        };
        if args.json {
            emit(&format!("{}\n", report.json))
        } else {
            emit(&report.text)
        }
    })
}

async fn status_report(
    amp: &Amplifier<drivebus_drivers::serial::SerialStream>,
    station: u8,
) -> Result<Report, ToolError> {
    let mut out = String::new();
    let mut items = Vec::new();
    for item in StatusItem::ALL {
        let r = amp.status(*item).await?;
        let _ = writeln!(
            out,
            "{:<40} {:>14} {}",
            item.name(),
            r.value,
            r.unit.symbol()
        );
        items.push(serde_json::json!({
            "item": item.name(),
            "value": r.value,
            "unit": r.unit.symbol(),
            "raw": r.raw,
            "alarm_present": r.alarm_present,
        }));
    }
    Ok(Report {
        text: out,
        json: document("status", station, serde_json::json!({"items": items})),
    })
}

async fn alarms_report(
    amp: &Amplifier<drivebus_drivers::serial::SerialStream>,
    station: u8,
) -> Result<Report, ToolError> {
    let mut out = String::new();
    let current = amp.current_alarm().await?;
    match current {
        Some(a) => {
            let _ = writeln!(out, "current alarm: {a} {}", a.name().unwrap_or(""));
        }
        None => out.push_str("current alarm: none\n"),
    }
    let mut history = Vec::new();
    for e in amp.alarm_history().await? {
        match e.alarm {
            Some(a) => {
                let _ = writeln!(
                    out,
                    "history {:>2}: {a} {} at {} h",
                    e.index,
                    a.name().unwrap_or(""),
                    e.hours
                );
            }
            None => {
                let _ = writeln!(out, "history {:>2}: -", e.index);
            }
        }
        history.push(serde_json::json!({
            "index": e.index,
            "alarm": e.alarm.map(|a| a.to_string()),
            "name": e.alarm.and_then(|a| a.name()),
            "hours": e.hours,
        }));
    }
    let current = current.map(|a| serde_json::json!({"alarm": a.to_string(), "name": a.name()}));
    Ok(Report {
        text: out,
        json: document(
            "alarms",
            station,
            serde_json::json!({"current": current, "history": history}),
        ),
    })
}

async fn params_report(
    amp: &Amplifier<drivebus_drivers::serial::SerialStream>,
    station: u8,
    names: &[String],
) -> Result<Report, ToolError> {
    let list: Vec<String> = if names.is_empty() {
        DEFAULT_PARAMS.iter().map(|s| (*s).to_owned()).collect()
    } else {
        names.to_vec()
    };
    let mut out = String::new();
    let mut params = Vec::new();
    for name in &list {
        let id: ParamId = name.parse().map_err(|e| ToolError::Usage(format!("{e}")))?;
        let r = amp.read_param(id).await?;
        let symbol = amp.param_symbol(id).await?;
        let _ = writeln!(
            out,
            "{id} {symbol:<8} {:>12}  [{} ..= {}]",
            r.display(),
            r.lower_display(),
            r.upper_display()
        );
        params.push(serde_json::json!({
            "param": id.to_string(),
            "symbol": symbol.to_string(),
            "value": r.display(),
            "lower": r.lower_display(),
            "upper": r.upper_display(),
        }));
    }
    Ok(Report {
        text: out,
        json: document("params", station, serde_json::json!({"params": params})),
    })
}

/// One I/O word for the document: its bits and the names of the bits set.
fn io_word<F: bitflags::Flags<Bits = u32>>(word: &F) -> serde_json::Value {
    let names: Vec<&str> = word.iter_names().map(|(name, _)| name).collect();
    serde_json::json!({"bits": word.bits(), "set": names})
}

async fn io_report(
    amp: &Amplifier<drivebus_drivers::serial::SerialStream>,
    station: u8,
) -> Result<Report, ToolError> {
    let io = amp.io().await?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "input devices       {:08X}  {:?}",
        io.input_devices.bits(),
        io.input_devices
    );
    let _ = writeln!(
        out,
        "input pins          {:08X}  {:?}",
        io.input_pins.bits(),
        io.input_pins
    );
    let _ = writeln!(
        out,
        "comm input devices  {:08X}  {:?}",
        io.comm_input_devices.bits(),
        io.comm_input_devices
    );
    let _ = writeln!(
        out,
        "output devices      {:08X}  {:?}",
        io.output_devices.bits(),
        io.output_devices
    );
    let _ = writeln!(
        out,
        "output pins         {:08X}  {:?}",
        io.output_pins.bits(),
        io.output_pins
    );
    let json = document(
        "io",
        station,
        serde_json::json!({
            "input_devices": io_word(&io.input_devices),
            "input_pins": io_word(&io.input_pins),
            "comm_input_devices": io_word(&io.comm_input_devices),
            "output_devices": io_word(&io.output_devices),
            "output_pins": io_word(&io.output_pins),
        }),
    );
    Ok(Report { text: out, json })
}

/// Parse a frame given as hex bytes (`01 30 ...`, `013031...`) or as text with control-character
/// names (`<SOH>`, `<STX>`, `<ETX>`, `<EOT>`), `^A`..`^D` or `\xNN` escapes.
pub fn parse_frame_text(text: &str) -> Result<Vec<u8>, String> {
    let compact: String = text.chars().filter(|c| !c.is_whitespace()).collect();
    let looks_hex = !compact.is_empty()
        && compact.len().is_multiple_of(2)
        && compact.chars().all(|c| c.is_ascii_hexdigit())
        && matches!(compact.get(..2), Some("01" | "02" | "04"));
    if looks_hex {
        return (0..compact.len())
            .step_by(2)
            .map(|i| {
                compact
                    .get(i..i + 2)
                    .and_then(|h| u8::from_str_radix(h, 16).ok())
                    .ok_or_else(|| format!("bad hex at {i}"))
            })
            .collect();
    }
    let mut out = Vec::new();
    let mut rest = text.trim();
    while !rest.is_empty() {
        let names = [
            ("<SOH>", SOH),
            ("<STX>", STX),
            ("<ETX>", ETX),
            ("<EOT>", EOT),
            ("^A", SOH),
            ("^B", STX),
            ("^C", ETX),
            ("^D", EOT),
        ];
        if let Some((tag, byte)) = names.iter().find(|(tag, _)| {
            rest.len() >= tag.len()
                && rest
                    .get(..tag.len())
                    .is_some_and(|p| p.eq_ignore_ascii_case(tag))
        }) {
            out.push(*byte);
            rest = rest.get(tag.len()..).unwrap_or("");
            continue;
        }
        if let Some(hex) = rest.strip_prefix("\\x") {
            let b = hex
                .get(..2)
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("bad escape near {rest:?}"))?;
            out.push(b);
            rest = hex.get(2..).unwrap_or("");
            continue;
        }
        let mut chars = rest.chars();
        let c = chars.next().unwrap_or(' ');
        if !c.is_ascii() {
            return Err(format!("non-ASCII character {c:?} in the frame"));
        }
        out.push(c as u8);
        rest = chars.as_str();
    }
    if out.is_empty() {
        return Err("empty frame".into());
    }
    Ok(out)
}

fn show(byte: u8) -> String {
    match byte {
        SOH => "SOH".into(),
        STX => "STX".into(),
        ETX => "ETX".into(),
        EOT => "EOT".into(),
        0x20..=0x7E => format!("'{}'", byte as char),
        _ => format!("{byte:02X}h"),
    }
}

fn command_name(command: u8) -> &'static str {
    match command {
        code::TEST_MODE_READ => "test operation mode read",
        code::STATUS => "status display (name/unit or value)",
        code::MISC_READ => "current alarm / software version / absolute position",
        code::PARAM_GROUP_READ => "parameter group read",
        code::PARAM_SYMBOL => "parameter symbol",
        code::PARAM_WRITE_ENABLE => "parameter write enable",
        code::IO_READ => "I/O device and pin status",
        code::PARAM_VALUE => "parameter value",
        code::PARAM_UPPER => "parameter upper limit",
        code::PARAM_LOWER => "parameter lower limit",
        code::ALARM_HISTORY => "alarm history",
        code::CLEAR_STATUS => "clear status display item",
        code::ALARM_CLEAR => "alarm reset / history clear",
        code::PARAM_GROUP_SELECT => "select parameter group",
        code::TEST_MODE => "test operation mode",
        code::IO_DISABLE => "disable/enable external I/O",
        code::IO_WRITE => "input devices / forced output",
        code::PARAM_WRITE => "parameter write",
        code::TEST_SETTING => "test operation setting",
        _ => "not in the command table",
    }
}

fn field(out: &mut String, bytes: &[u8], name: &str, meaning: &str) {
    // Runs of printable characters as one quoted string, control bytes by name.
    let printable = bytes.len() > 1 && bytes.iter().all(|b| (0x20..=0x7E).contains(b));
    let shown = if printable {
        format!("\"{}\"", String::from_utf8_lossy(bytes))
    } else {
        bytes.iter().map(|b| show(*b)).collect::<Vec<_>>().join(" ")
    };
    let _ = writeln!(out, "  {shown:<20} {name:<11} {meaning}");
}

/// Explain a frame field by field (command, reply or EOT), and say what makes it invalid (the first problem found: a
/// checksum that does not match, a frame cut short, a byte out of place), `None` for a valid one.
pub fn explain(bytes: &[u8]) -> (String, Option<String>) {
    let mut problem = None;
    let out = explain_into(bytes, &mut problem);
    (out, problem)
}

fn explain_into(bytes: &[u8], problem: &mut Option<String>) -> String {
    let mut out = String::new();
    let hex: Vec<String> = bytes.iter().map(|b| format!("{b:02X}")).collect();
    let _ = writeln!(out, "frame ({} bytes): {}", bytes.len(), hex.join(" "));
    let dialect = Mrj4Dialect::MR_J4;
    match bytes.first() {
        Some(&EOT) => field(
            &mut out,
            &bytes[..1],
            "EOT",
            "master forces the slaves back to receive-neutral",
        ),
        Some(&SOH) => explain_command(&mut out, bytes, &dialect, problem),
        Some(&STX) => explain_reply(&mut out, bytes, problem),
        Some(&b) => {
            let _ = writeln!(
                out,
                "  starts with {}: not a frame (a command starts with SOH, a reply with STX)",
                show(b)
            );
            first_problem(
                problem,
                format!("it starts with {}, not SOH or STX", show(b)),
            );
        }
        None => {
            out.push_str("  empty\n");
            first_problem(problem, "it is empty".into());
        }
    }
    if bytes.first() == Some(&EOT) && bytes.len() > 1 {
        first_problem(problem, format!("{} bytes after EOT", bytes.len() - 1));
    }
    out
}

/// Keep the first problem found.
fn first_problem(slot: &mut Option<String>, problem: String) {
    if slot.is_none() {
        *slot = Some(problem);
    }
}

fn explain_checksum(out: &mut String, bytes: &[u8], problem: &mut Option<String>) {
    let Some(etx) = bytes.iter().rposition(|b| *b == ETX) else {
        out.push_str("  no ETX: the frame is cut short\n");
        first_problem(problem, "it has no ETX (cut short)".into());
        return;
    };
    if let Some(d) = bytes.get(etx..=etx) {
        field(out, d, "ETX", "end of text");
    }
    let computed = checksum(bytes.get(1..=etx).unwrap_or(&[]));
    match bytes.get(etx + 1..) {
        Some(cs) if cs.len() == 2 => {
            let received = std::str::from_utf8(cs)
                .ok()
                .and_then(|s| u8::from_str_radix(s, 16).ok());
            let verdict = match received {
                Some(r) if r == computed && cs.iter().all(|c| !c.is_ascii_lowercase()) => {
                    "ok".to_owned()
                }
                Some(r) if r == computed => "not two upper-case hex digits".to_owned(),
                Some(r) => format!("MISMATCH (received {r:02X})"),
                None => "not two upper-case hex digits".to_owned(),
            };
            if verdict != "ok" {
                first_problem(
                    problem,
                    format!("checksum {verdict}, computed {computed:02X}"),
                );
            }
            field(
                out,
                cs,
                "checksum",
                &format!("computed {computed:02X}: {verdict}"),
            );
        }
        Some(cs) => {
            let _ = writeln!(
                out,
                "  checksum: {} characters after ETX, need 2 (computed {computed:02X})",
                cs.len()
            );
            first_problem(
                problem,
                format!(
                    "checksum: {} characters after ETX, need 2 (computed {computed:02X})",
                    cs.len()
                ),
            );
        }
        None => {}
    }
}

fn explain_command(
    out: &mut String,
    bytes: &[u8],
    dialect: &Mrj4Dialect,
    problem: &mut Option<String>,
) {
    field(
        out,
        &bytes[..1],
        "SOH",
        "start of a command frame (master -> slave)",
    );
    if let Some(&s) = bytes.get(1) {
        let meaning = match StationAddr::from_char(s) {
            Ok(StationAddr::One(st)) => format!("station {}", st.number()),
            Ok(StationAddr::Broadcast) => {
                "broadcast: every station executes, station 0 answers".to_owned()
            }
            Err(e) => format!("invalid: {e}"),
        };
        field(out, &[s], "station", &meaning);
    }
    if let Some(c) = bytes.get(2..4) {
        let parsed = std::str::from_utf8(c)
            .ok()
            .and_then(|s| u8::from_str_radix(s, 16).ok());
        let meaning = parsed.map_or("not hex".to_owned(), |v| {
            format!("{v:02X}: {}", command_name(v))
        });
        field(out, c, "command", &meaning);
    }
    if let Some(&b) = bytes.get(4) {
        field(
            out,
            &[b],
            "STX",
            if b == STX {
                "start of text"
            } else {
                "expected STX here"
            },
        );
    }
    if let Some(d) = bytes.get(5..7) {
        field(out, d, "data No.", "");
    }
    let etx = bytes.iter().rposition(|b| *b == ETX).unwrap_or(bytes.len());
    if let Some(data) = bytes.get(7..etx).filter(|d| !d.is_empty()) {
        field(out, data, "data", &format!("{} characters", data.len()));
    }
    explain_checksum(out, bytes, problem);
    match CommandFrame::decode(bytes) {
        Ok(frame) => match Request::from_frame(&frame, dialect) {
            Ok(req) => {
                let _ = writeln!(
                    out,
                    "  request: {req:?} (reply carries {} data characters)",
                    req.reply_kind().data_len()
                );
            }
            Err(e) => {
                let _ = writeln!(
                    out,
                    "  request: not understood: {e} (an amplifier answers {:?})",
                    e.reply_status()
                );
            }
        },
        Err(e) => {
            let _ = writeln!(out, "  frame error: {e}");
            first_problem(problem, e.to_string());
        }
    }
}

fn explain_reply(out: &mut String, bytes: &[u8], problem: &mut Option<String>) {
    field(
        out,
        &bytes[..1],
        "STX",
        "start of a reply (slave -> master)",
    );
    if let Some(&s) = bytes.get(1) {
        let meaning = Station::from_char(s).map_or_else(
            |e| format!("invalid: {e}"),
            |st| format!("station {}", st.number()),
        );
        field(out, &[s], "station", &meaning);
    }
    if let Some(&c) = bytes.get(2) {
        let meaning = ErrorCode::from_byte(c).map_or_else(
            |e| format!("invalid: {e}"),
            |code| {
                format!(
                    "{:?}{}",
                    code.status,
                    if code.alarm_present {
                        ", alarm active (lower case)"
                    } else {
                        ", no alarm"
                    }
                )
            },
        );
        field(out, &[c], "error code", &meaning);
    }
    let etx = bytes.iter().rposition(|b| *b == ETX).unwrap_or(bytes.len());
    if let Some(data) = bytes.get(3..etx).filter(|d| !d.is_empty()) {
        field(out, data, "data", &reply_data_meaning(data));
    }
    explain_checksum(out, bytes, problem);
    if let Err(e) = ResponseFrame::decode(bytes) {
        let _ = writeln!(out, "  frame error: {e}");
        first_problem(problem, e.to_string());
    }
}

/// What a reply's data can be, by its length (the request decides; docs/mrj4.md §3.1).
fn reply_data_meaning(data: &[u8]) -> String {
    let text = std::str::from_utf8(data).unwrap_or("");
    let hex = |s: &str| u32::from_str_radix(s, 16).ok();
    match data.len() {
        4 => match (text.get(..2), text.get(2..).and_then(hex)) {
            (Some("00"), Some(0xFF)) => {
                "4 chars: alarm No. 00FF = no alarm (or a 4-digit value)".to_owned()
            }
            (Some("00"), Some(a)) => {
                format!("4 chars: alarm AL.{a:02X}, parameter group or mode code {a}")
            }
            _ => "4 chars".to_owned(),
        },
        8 => hex(text).map_or("8 chars".to_owned(), |v| {
            format!(
                "8 chars: 32-bit {v:08X} = {} (bit map, position or time)",
                v as i32
            )
        }),
        12 => {
            let (t, p, v) = (text.get(2..3), text.get(3..4), text.get(4..).and_then(hex));
            match (t, p, v) {
                (Some(t), Some(p), Some(v)) => format!(
                    "12 chars: status value: type {t} ({}), decimal point {p}, data {v:08X} = {}",
                    if t == "0" { "decimal" } else { "hex" },
                    v as i32
                ),
                _ => "12 chars".to_owned(),
            }
        }
        16 => format!("16 chars: text {text:?} (status name/unit, or software version)"),
        n => format!("{n} chars: not a valid data length (4, 8, 12 or 16)"),
    }
}

/// Run `drivebus sim mrj4`: serve mock stations on a pseudo-terminal and print its path.
pub fn run_sim(args: SimMrj4Args) -> Result<(), ToolError> {
    if args.stations.is_empty() {
        return Err(ToolError::Usage(
            "--stations needs at least one number".into(),
        ));
    }
    let mode = match args.mode {
        ModeArg::Position => ControlMode::Position,
        ModeArg::Speed => ControlMode::Speed,
        ModeArg::Torque => ControlMode::Torque,
    };
    for (n, _) in args.analog_v.iter().chain(&args.pulse_pps) {
        if !args.stations.contains(n) {
            return Err(ToolError::Usage(format!(
                "station {n} in --analog-v/--pulse-pps is not in --stations"
            )));
        }
    }
    let limit = args
        .duration_s
        .map(|s| duration("--duration-s", s))
        .transpose()?;
    let mut stations = Vec::new();
    // The command halves of the fast-loop lines stay alive while the mock serves.
    let mut fast_io = Vec::new();
    for n in &args.stations {
        let mut config = MockStationConfig::new(*n, mode);
        config.plant.load_kg = args.load_kg;
        config.baud = args.baud;
        config.settings.amplifier.pd01_forces_son = args.servo_on;
        let (st, mut io) = MockStation::new(config).map_err(|e| ToolError::Usage(e.to_string()))?;
        for (_, v) in args.analog_v.iter().filter(|(s, _)| s == n) {
            use drivebus_drivers::mrj4::io::AnalogOut as _;
            io.analog
                .set_volts(*v)
                .map_err(|e| ToolError::Usage(format!("--analog-v for station {n}: {e}")))?;
        }
        for (_, r) in args.pulse_pps.iter().filter(|(s, _)| s == n) {
            use drivebus_drivers::mrj4::io::PulseTrainOut as _;
            io.pulse
                .set_rate_pps(*r)
                .map_err(|e| ToolError::Usage(format!("--pulse-pps for station {n}: {e}")))?;
        }
        stations.push(st);
        fast_io.push(io);
    }
    crate::cmd::runtime()?.block_on(async move {
        let pair = pty_pair()?;
        let line = Arc::new(MockLine::new(stations));
        let list: Vec<String> = args.stations.iter().map(u8::to_string).collect();
        if args.json {
            let doc = serde_json::json!({
                "schema": crate::cmd::sim::SCHEMA,
                "document": "mrj4_mock",
                "path": pair.path.display().to_string(),
                "stations": args.stations,
                "mode": format!("{:?}", args.mode).to_lowercase(),
                "baud": args.baud,
            });
            emit(&format!("{doc}\n"))?;
        } else {
            emit(&format!("{}\n", pair.path.display()))?;
        }
        note!(
            "mock MR-J4 stations {} ({:?} mode) serving on {}",
            list.join(","),
            args.mode,
            pair.path.display()
        );
        // Keep the terminal end open so the line survives clients coming and going.
        let _host_end = pair.host_end;
        let server = line.spawn(pair.device_end);
        let _clock = line.spawn_clock(Duration::from_millis(1));
        let _fast_io = fast_io;
        match limit {
            Some(d) => {
                tokio::time::sleep(d).await;
                Ok(())
            }
            None => match server.await {
                Ok(Ok(())) => Ok(()),
                Ok(Err(e)) => Err(ToolError::Io {
                    what: "serving the mock line".into(),
                    source: e,
                }),
                Err(e) => Err(ToolError::Failed(format!("the mock line's task: {e}"))),
            },
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_hex_and_text_forms_alike() {
        let want = vec![0x01, 0x30, 0x30, 0x31, 0x02, 0x38, 0x31, 0x03, 0x46, 0x46];
        assert_eq!(
            parse_frame_text("01 30 30 31 02 38 31 03 46 46").expect("spaced hex"),
            want
        );
        assert_eq!(
            parse_frame_text("01303031023831034646").expect("compact hex"),
            want
        );
        assert_eq!(
            parse_frame_text("<SOH>001<STX>81<ETX>FF").expect("tags"),
            want
        );
        assert_eq!(
            parse_frame_text("\\x01001\\x0281\\x03FF").expect("escapes"),
            want
        );
        assert_eq!(parse_frame_text("^A001^B81^CFF").expect("carets"), want);
        assert!(parse_frame_text("").is_err());
        assert!(parse_frame_text("\\xZZ").is_err());
    }

    #[test]
    fn explains_a_command_field_by_field() {
        let text = explain(&parse_frame_text("01 30 30 31 02 38 31 03 46 46").expect("frame")).0;
        assert!(text.contains("station 0"), "{text}");
        assert!(text.contains("01: status display"), "{text}");
        assert!(text.contains("computed FF: ok"), "{text}");
        assert!(text.contains("StatusValue(MotorSpeed)"), "{text}");
    }

    #[test]
    fn explains_a_reply_and_flags_a_bad_checksum() {
        // docs/mrj4.md §2.4: speed reply 1500 r/min, checksum E0.
        let good = explain(
            &parse_frame_text("02 30 41 30 30 30 30 30 30 30 30 30 35 44 43 03 45 30")
                .expect("frame"),
        )
        .0;
        assert!(good.contains("Normal, no alarm"), "{good}");
        assert!(good.contains("= 1500"), "{good}");
        assert!(good.contains("computed E0: ok"), "{good}");
        let bad = explain(&parse_frame_text("<STX>0a<ETX>95").expect("frame")).0;
        assert!(bad.contains("alarm active"), "{bad}");
        assert!(bad.contains("MISMATCH"), "{bad}");
    }

    #[test]
    fn explains_unknown_data_numbers_with_the_amplifiers_answer() {
        let text = explain(&parse_frame_text("<SOH>001<STX>93<ETX>").expect("frame")).0;
        assert!(text.contains("checksum") || text.contains("ETX"), "{text}");
        let mut f = vec![0x01, b'0', b'0', b'1', 0x02, b'9', b'3', 0x03];
        let cs = drivebus_protocol::mrj4::checksum::checksum_chars(checksum(&f[1..]));
        f.extend_from_slice(&cs);
        let text = explain(&f).0;
        assert!(text.contains("DataNoError"), "{text}");
    }

    #[test]
    fn only_valid_frames_pass_the_check() {
        let check = |text: &str| explain(&parse_frame_text(text).expect("frame")).1;
        assert_eq!(check("01 30 30 31 02 38 31 03 46 46"), None);
        assert_eq!(
            check("02 30 41 30 30 30 30 30 30 30 30 30 35 44 43 03 45 30"),
            None
        );
        assert_eq!(check("<EOT>"), None);
        let bad = check("01 30 30 31 02 38 31 03 46 45").expect("checksum FE");
        assert!(bad.contains("MISMATCH (received FE)"), "{bad}");
        assert!(bad.contains("computed FF"), "{bad}");
        let lower = check("<SOH>001<STX>81<ETX>ff").expect("lower-case checksum");
        assert!(lower.contains("upper-case"), "{lower}");
        assert!(check("<SOH>001<STX>81").expect("cut").contains("no ETX"));
        assert!(check("<SOH>001<STX>81<ETX>F").is_some());
        assert!(
            check("A001")
                .expect("not a frame")
                .contains("not SOH or STX")
        );
    }
}
