//! `drivebus decode [FILE|-] [--dialect auto|0.5|0.6] [--iface IF[,FILTER]...] [--json]`: a
//! candump log decoded as ODrive CAN Simple.
//!
//! Reads a `candump -L` log (a file, or stdin for `-` or no argument) and prints every frame decoded:
//! node, message and fields with units. A frame that is not CAN Simple (extended id, unused cmd id,
//! wrong length, CAN FD, error frame) is printed raw with the reason. A malformed line is reported with
//! its line number and the rest is still read; the command then exits with status 1.
//!
//! The dialect is decided from the log unless given (`cmd::dialect`: what decided it goes to
//! stderr; a log no frame of which tells is refused, asking for `--dialect`; a given dialect the
//! log contradicts is a warning naming the frame). `--iface` selects records as candump's
//! interface argument does (`cmd::filter`).
//!
//! Text output, one line per record: the record as its log line (the `candump -x` direction flag
//! `R`/`T` kept), two spaces, what it decodes to:
//!
//! ```text
//! (1797145043.383861) vcan0 069#0000C03F00000040  node 3 Get_Encoder_Estimates Pos_Estimate=1.5 rev Vel_Estimate=2 rev/s
//! (1797145043.255404) vcan0 061#0000000008000100 T  node 3 Heartbeat Axis_Error=0x0[] ...
//! (1797145044.419657) vcan0 1ABCDEF0#0102  raw: extended (29-bit) id 0x1ABCDEF0 is not a CAN Simple frame
//! ```
//!
//! JSON output (`--json`): one object per line, the fields in `docs/json/decode.md` (schema 1).

use std::fmt::Write as _;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;

use clap::Args;
use drivebus_drivers::can::candump::{
    Direction, LogFrame, LogLineError, LogReadError, LogReader, LogRecord, LogRecordRef,
};
use drivebus_protocol::odrive::can::{Codec, Field, FieldValue};
use embedded_can::Frame as _;
use serde_json::{Map, Value, json};

use crate::cmd::dialect::{DialectChoice, DialectGate};
use crate::cmd::filter::{self, CanFilter};
use crate::cmd::output::{Stdout, note};
use crate::error::ToolError;

/// Arguments of `drivebus decode`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus decode session.log\n  drivebus decode session.log --dialect 0.5 --iface can0,001~01F\n  candump -L can0 | drivebus decode - --json"
)]
pub struct DecodeArgs {
    /// candump -L log file; `-` or nothing reads stdin.
    pub file: Option<PathBuf>,
    /// ODrive firmware dialect: auto (decided from the traffic, saying why), 0.5 (v3.x) or 0.6
    /// (Pro/S1/Micro; checked against the traffic).
    #[arg(long, default_value = "auto", value_name = "auto|0.5|0.6")]
    pub dialect: DialectChoice,
    /// Only these records, as candump takes them: `IF[,ID:MASK|ID~MASK|#ERRMASK|j]...`
    /// (`any` or an empty IF: every interface of the log), e.g. `any,001~01F`.
    #[arg(long, value_name = "IF[,FILTER]...")]
    pub iface: Option<String>,
    /// One JSON object per line (docs/json/decode.md).
    #[arg(long)]
    pub json: bool,
}

/// The records `--iface IF[,FILTER]...` selects from a log.
struct Selection {
    iface: Option<String>,
    filter: CanFilter,
}

impl Selection {
    fn parse(value: Option<&str>) -> Result<Self, ToolError> {
        let Some(value) = value else {
            return Ok(Selection {
                iface: None,
                filter: CanFilter::default(),
            });
        };
        let (iface, filter) =
            filter::split(value).map_err(|e| ToolError::Usage(format!("--iface: {e}")))?;
        Ok(Selection {
            iface: (!iface.is_empty() && iface != "any").then(|| iface.to_owned()),
            filter,
        })
    }

    fn selects(&self, record: &LogRecordRef<'_>) -> bool {
        self.iface.as_ref().is_none_or(|i| i == record.iface)
            && self.filter.log_frame(&record.frame)
    }
}

/// Run `drivebus decode`.
pub fn run(args: DecodeArgs) -> Result<(), ToolError> {
    let selection = Selection::parse(args.iface.as_deref())?;
    let input: Box<dyn BufRead> = match &args.file {
        None => Box::new(BufReader::with_capacity(
            READ_BUFFER_BYTES,
            std::io::stdin(),
        )),
        Some(p) if p.as_os_str() == "-" => Box::new(BufReader::with_capacity(
            READ_BUFFER_BYTES,
            std::io::stdin(),
        )),
        Some(p) => {
            let f = std::fs::File::open(p).map_err(|source| ToolError::Io {
                what: format!("opening {}", p.display()),
                source,
            })?;
            Box::new(BufReader::with_capacity(READ_BUFFER_BYTES, f))
        }
    };
    // Buffered: one write per 64 KiB of lines (a line-buffered stdout costs a syscall per line).
    let mut out = Stdout::stdout();
    let mut block = LineBlock::new();
    let mut malformed = 0usize;
    let as_json = args.json;
    // Held back while the dialect is undecided: owned records (and the malformed lines of
    // `--json`); once it is known, each record is rendered where the reader parsed it.
    let ready = |block: &mut LineBlock,
                 out: &mut Stdout,
                 codec: &Codec,
                 item: Result<LogRecord, LogLineError>|
     -> Result<(), ToolError> {
        match item {
            Ok(record) => block.record(out, &record.borrowed(), codec, as_json),
            Err(e) => malformed_json(block, out, &e),
        }
    };
    let mut gate = DialectGate::new("drivebus decode", args.dialect);
    let mut reader = LogReader::new(input);
    while let Some(item) = reader.next_record() {
        match item {
            Ok(record) => {
                if let LogFrame::Classic { frame, .. } = &record.frame {
                    gate.observe(frame);
                }
                if selection.selects(&record) {
                    match gate.release(&mut |c, i| ready(&mut block, &mut out, c, i))? {
                        Some(codec) => block.record(&mut out, &record, &codec, as_json)?,
                        None => gate.hold(Ok(record.to_record()))?,
                    }
                }
            }
            Err(LogReadError::Line(e)) => {
                malformed += 1;
                if args.json {
                    gate.push(Err(e), &mut |c, i| ready(&mut block, &mut out, c, i))?;
                } else {
                    note!("drivebus decode: {e}");
                }
            }
            Err(LogReadError::Io(source)) => {
                return Err(ToolError::Io {
                    what: "reading the log".to_owned(),
                    source,
                });
            }
        }
    }
    gate.finish(&mut |c, i| ready(&mut block, &mut out, c, i))?;
    block.hand_over(&mut out)?;
    out.flush()?;
    if malformed > 0 {
        return Err(ToolError::Failed(format!(
            "{malformed} malformed line(s) in the log (the rest was decoded)"
        )));
    }
    Ok(())
}

/// The `--json` object of a malformed line.
fn malformed_json(
    block: &mut LineBlock,
    out: &mut Stdout,
    e: &LogLineError,
) -> Result<(), ToolError> {
    let obj = json!({"schema": SCHEMA, "kind": "malformed", "line": e.line, "error": e.error.to_string(), "text": e.text});
    block.line(out, format_args!("{obj}"))
}

/// Read buffer of the log.
const READ_BUFFER_BYTES: usize = 256 * 1024;

/// How long a [`LineBlock`] grows before it is handed to stdout.
pub const BLOCK_BYTES: usize = 60 * 1024;

/// Rendered lines gathered into one block, handed to stdout when it is [`BLOCK_BYTES`] long or
/// at [`LineBlock::hand_over`]: one copy per block instead of one formatted write per line.
pub struct LineBlock {
    text: String,
}

impl Default for LineBlock {
    fn default() -> Self {
        Self::new()
    }
}

impl LineBlock {
    /// An empty block.
    pub fn new() -> Self {
        Self {
            text: String::with_capacity(BLOCK_BYTES + 1024),
        }
    }

    fn next_line(&mut self, out: &mut Stdout) -> Result<(), ToolError> {
        if self.text.len() >= BLOCK_BYTES {
            self.hand_over(out)?;
        }
        if !self.text.is_empty() {
            self.text.push('\n');
        }
        Ok(())
    }

    /// Add one record as `drivebus decode` prints it.
    pub fn record(
        &mut self,
        out: &mut Stdout,
        record: &LogRecordRef<'_>,
        codec: &Codec,
        as_json: bool,
    ) -> Result<(), ToolError> {
        self.next_line(out)?;
        render_into(&mut self.text, record, codec, as_json);
        Ok(())
    }

    /// Add one line of text.
    pub fn line(
        &mut self,
        out: &mut Stdout,
        text: std::fmt::Arguments<'_>,
    ) -> Result<(), ToolError> {
        self.next_line(out)?;
        let _ = self.text.write_fmt(text);
        Ok(())
    }

    /// Hand what is gathered to stdout's buffer (then `flush` it to write it out now).
    pub fn hand_over(&mut self, out: &mut Stdout) -> Result<(), ToolError> {
        if !self.text.is_empty() {
            out.line(format_args!("{}", self.text))?;
            self.text.clear();
        }
        Ok(())
    }
}

/// The `schema` version of the decode and dump JSON objects (docs/json/decode.md).
pub const SCHEMA: u32 = 1;

fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 2);
    push_hex(&mut s, bytes);
    s
}

/// Append ` name=value unit` of one field to a text line.
fn push_field(line: &mut String, field: &Field) {
    line.push(' ');
    line.push_str(field.name);
    line.push('=');
    let mut int = itoa::Buffer::new();
    match field.value {
        FieldValue::F32(v) => {
            let _ = write!(line, "{v}");
        }
        FieldValue::U32(v) => line.push_str(int.format(v)),
        FieldValue::U64(v) => line.push_str(int.format(v)),
        FieldValue::I32(v) => line.push_str(int.format(v)),
        FieldValue::Bool(b) => line.push_str(if b { "true" } else { "false" }),
        FieldValue::Enum { raw, name: Some(n) } => {
            line.push_str(n);
            line.push('(');
            line.push_str(int.format(raw));
            line.push(')');
        }
        FieldValue::Enum { raw, name: None } => line.push_str(int.format(raw)),
        FieldValue::Flags { raw, .. } => {
            let _ = write!(line, "0x{raw:X}[");
            for (i, name) in field.value.flag_names().into_iter().flatten().enumerate() {
                if i > 0 {
                    line.push('|');
                }
                line.push_str(name);
            }
            line.push(']');
        }
        FieldValue::Bytes { .. } => {
            line.push_str("0x");
            push_hex(line, field.value.as_bytes());
        }
    }
    if !field.unit.is_empty() {
        line.push(' ');
        line.push_str(field.unit);
    }
}

/// Append bytes as upper-case hex.
fn push_hex(s: &mut String, bytes: &[u8]) {
    const DIGITS: &[u8; 16] = b"0123456789ABCDEF";
    for b in bytes {
        s.push(char::from(DIGITS[usize::from(b >> 4)]));
        s.push(char::from(DIGITS[usize::from(b & 0xF)]));
    }
}

/// An `f32` field value in JSON: a number, or the strings `"NaN"`, `"inf"`, `"-inf"` (JSON has no
/// number for them; `null` would hide which one the wire carried).
pub fn f32_json(v: f32) -> Value {
    if v.is_nan() {
        return json!("NaN");
    }
    if v.is_infinite() {
        return json!(if v > 0.0 { "inf" } else { "-inf" });
    }
    // Via the shortest f32 text so 0.1f32 is 0.1 in JSON, not 0.10000000149011612.
    format!("{v}")
        .parse::<f64>()
        .ok()
        .and_then(serde_json::Number::from_f64)
        .map_or(Value::Null, Value::Number)
}

fn field_json(field: &Field) -> Value {
    let mut m = Map::new();
    m.insert("name".into(), json!(field.name));
    let value = match field.value {
        FieldValue::F32(v) => f32_json(v),
        FieldValue::U32(v) => json!(v),
        FieldValue::U64(v) => json!(v),
        FieldValue::I32(v) => json!(v),
        FieldValue::Bool(b) => json!(b),
        FieldValue::Enum { raw, name } => {
            if let Some(n) = name {
                m.insert("label".into(), json!(n));
            }
            json!(raw)
        }
        FieldValue::Flags { raw, .. } => {
            let names: Vec<&str> = field.value.flag_names().into_iter().flatten().collect();
            m.insert("flags".into(), json!(names));
            json!(raw)
        }
        FieldValue::Bytes { .. } => json!(hex(field.value.as_bytes())),
    };
    m.insert("value".into(), value);
    m.insert("unit".into(), json!(field.unit));
    Value::Object(m)
}

/// What one record decodes to, before rendering.
enum Outcome {
    Message {
        node: u8,
        name: &'static str,
        request: bool,
        fields: Vec<Field>,
    },
    Raw(String),
    Error(Vec<String>),
}

fn classify(record: &LogRecordRef<'_>, codec: &Codec) -> Outcome {
    match &record.frame {
        LogFrame::Classic { frame, .. } => match codec.decode(frame) {
            Ok(d) => {
                let mut fields = Vec::new();
                d.message.for_each_field(&mut |f| fields.push(f));
                Outcome::Message {
                    node: d.node.get(),
                    name: d.message.name(),
                    request: d.message.is_request(),
                    fields,
                }
            }
            Err(e) => Outcome::Raw(e.to_string()),
        },
        LogFrame::Fd(_) => Outcome::Raw("CAN FD frame, CAN Simple uses classic frames".to_owned()),
        LogFrame::Error { frame, .. } => {
            let events: Vec<String> = frame.events().map(|e| e.to_string()).collect();
            Outcome::Error(events)
        }
    }
}

/// Render one record as a text line or a JSON object (docs/json/decode.md), appended to `line`
/// (the text form allocates nothing once `line` has grown).
pub fn render_into(line: &mut String, record: &LogRecordRef<'_>, codec: &Codec, as_json: bool) {
    if as_json {
        let _ = write!(
            line,
            "{}",
            render_json(record, codec, classify(record, codec))
        );
        return;
    }
    // The record as its log line, `candump -x` direction flag included, then what it is.
    record.push_to(line);
    line.push_str("  ");
    match &record.frame {
        LogFrame::Classic { frame, .. } => match codec.decode(frame) {
            Ok(d) => {
                line.push_str("node ");
                line.push_str(itoa::Buffer::new().format(d.node.get()));
                line.push(' ');
                line.push_str(d.message.name());
                if d.message.is_request() {
                    line.push_str(" (request)");
                }
                d.message.for_each_field(&mut |f| push_field(line, &f));
            }
            Err(e) => {
                let _ = write!(line, "raw: {e}");
            }
        },
        LogFrame::Fd(_) => line.push_str("raw: CAN FD frame, CAN Simple uses classic frames"),
        LogFrame::Error { frame, .. } => {
            line.push_str("error frame: ");
            let mut any = false;
            for e in frame.events() {
                if any {
                    line.push_str(", ");
                }
                any = true;
                let _ = write!(line, "{e}");
            }
            if !any {
                line.push_str("no known class");
            }
        }
    }
}

fn render_json(record: &LogRecordRef<'_>, codec: &Codec, outcome: Outcome) -> Value {
    let mut m = Map::new();
    let ts = record.timestamp.to_string();
    let (id, extended, remote, data) = match &record.frame {
        LogFrame::Classic { frame, .. } => (
            frame.raw_id(),
            frame.is_extended(),
            frame.is_remote_frame(),
            hex(frame.data()),
        ),
        LogFrame::Error { frame, len } => (
            frame.can_id(),
            true,
            false,
            hex(frame.data().get(..usize::from(*len)).unwrap_or(&[])),
        ),
        LogFrame::Fd(fd) => {
            let (raw, ext) = match fd.id() {
                embedded_can::Id::Standard(s) => (u32::from(s.as_raw()), false),
                embedded_can::Id::Extended(e) => (e.as_raw(), true),
            };
            (raw, ext, false, hex(fd.data()))
        }
    };
    let kind = match &outcome {
        Outcome::Message { .. } => "message",
        Outcome::Raw(_) => "raw",
        Outcome::Error(_) => "error_frame",
    };
    m.insert("schema".into(), json!(SCHEMA));
    m.insert("kind".into(), json!(kind));
    m.insert(
        "timestamp".into(),
        json!(ts.trim_start_matches('(').trim_end_matches(')')),
    );
    m.insert(
        "timestamp_s".into(),
        serde_json::Number::from_f64(record.timestamp.as_secs_f64())
            .map_or(Value::Null, Value::Number),
    );
    m.insert("iface".into(), json!(record.iface));
    m.insert("frame".into(), json!(record.frame.to_string()));
    m.insert("id".into(), json!(id));
    m.insert("extended".into(), json!(extended));
    m.insert("remote".into(), json!(remote));
    m.insert("data".into(), json!(data));
    if let Some(d) = record.direction {
        m.insert(
            "direction".into(),
            json!(if d == Direction::Received { "R" } else { "T" }),
        );
    }
    match outcome {
        Outcome::Message {
            node,
            name,
            request,
            fields,
        } => {
            m.insert("dialect".into(), json!(codec.dialect.as_str()));
            m.insert("node".into(), json!(node));
            m.insert("message".into(), json!(name));
            m.insert("request".into(), json!(request));
            m.insert(
                "fields".into(),
                Value::Array(fields.iter().map(field_json).collect()),
            );
        }
        Outcome::Raw(reason) => {
            m.insert("reason".into(), json!(reason));
        }
        Outcome::Error(events) => {
            m.insert("events".into(), json!(events));
        }
    }
    Value::Object(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivebus_drivers::can::candump::parse_line;
    use drivebus_protocol::odrive::can::Dialect;

    fn decode_line(line: &str, json: bool) -> String {
        let rec = parse_line(line).expect("valid line");
        let mut out = String::new();
        render_into(&mut out, &rec.borrowed(), &Codec::new(Dialect::V06), json);
        out
    }

    #[test]
    fn text_lines_are_rendered_without_allocating() {
        let lines = [
            "(1797145043.383861) vcan0 069#0000C03F00000040",
            "(1797145043.255404) vcan0 061#0000000008000100 T",
            "(1797145044.419657) vcan0 1ABCDEF0#0102",
            "(1797145044.419657) vcan0 20000044#0030000000000000",
        ];
        let codec = Codec::new(Dialect::V05);
        let mut out = String::with_capacity(4096);
        let records: Vec<_> = lines
            .iter()
            .map(|l| drivebus_drivers::can::candump::parse_line_ref(l).expect("valid"))
            .collect();
        let m = drivebus_alloc_count::measure(|| {
            for r in &records {
                render_into(&mut out, r, &codec, false);
                out.push('\n');
            }
        });
        assert_eq!(m.allocations, 0, "{out}");
        assert!(out.contains("node 3 Get_Encoder_Estimates"), "{out}");
        assert!(
            out.contains("0000000008000100 T  node 3 Heartbeat"),
            "{out}"
        );
    }

    #[test]
    fn encoder_estimates_decode_with_units() {
        let out = decode_line("(1797145043.383861)  vcan0 069#0000C03F00000040", false);
        assert!(out.contains("node 3 Get_Encoder_Estimates"), "{out}");
        assert!(out.contains("=1.5 rev"), "{out}");
        let v: Value = serde_json::from_str(&decode_line(
            "(1797145043.383861) vcan0 069#0000C03F00000040",
            true,
        ))
        .unwrap();
        assert_eq!(v["schema"], SCHEMA);
        assert_eq!(v["kind"], "message");
        assert_eq!(v["node"], 3);
        assert_eq!(v["message"], "Get_Encoder_Estimates");
        assert_eq!(v["fields"][0]["value"], 1.5);
        assert_eq!(v["fields"][1]["value"], 2.0);
        assert_eq!(v["timestamp"], "1797145043.383861");
    }

    #[test]
    fn non_can_simple_frames_are_raw_with_a_reason() {
        let out = decode_line("(1.000000) vcan0 1ABCDEF0#0102", false);
        assert!(out.contains("raw: extended"), "{out}");
        let v: Value = serde_json::from_str(&decode_line(
            "(1.000000) vcan0 20000044#0030000000000000",
            true,
        ))
        .unwrap();
        assert_eq!(v["kind"], "error_frame");
        assert!(
            v["events"]
                .as_array()
                .unwrap()
                .iter()
                .any(|e| e == "bus off")
        );
    }

    #[test]
    fn non_finite_floats_are_named_strings_in_json() {
        // Get_Encoder_Estimates: Pos_Estimate = NaN (0x7FC00000), Vel_Estimate = +inf (0x7F800000).
        let v: Value =
            serde_json::from_str(&decode_line("(1.000000) vcan0 069#0000C07F0000807F", true))
                .unwrap();
        assert_eq!(v["fields"][0]["value"], "NaN");
        assert_eq!(v["fields"][1]["value"], "inf");
        let v: Value =
            serde_json::from_str(&decode_line("(1.000000) vcan0 069#0000807F000080FF", true))
                .unwrap();
        assert_eq!(v["fields"][0]["value"], "inf");
        assert_eq!(v["fields"][1]["value"], "-inf");
        assert_eq!(f32_json(0.1), json!(0.1));
        assert_eq!(f32_json(-0.0), json!(-0.0));
        let text = decode_line("(1.000000) vcan0 069#0000C07F000080FF", false);
        assert!(text.contains("Pos_Estimate=NaN rev"), "{text}");
        assert!(text.contains("Vel_Estimate=-inf rev/s"), "{text}");
    }
}
