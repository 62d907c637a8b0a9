//! [`LiveDialect`]: the dialect of a live bus, told before a command talks to it.
//!
//! A second socket on the bus (the watch) sends the 0.6 Address query (a remote frame to
//! 0x7E6, which 0.6 drives answer and 0.5 drives ignore unless one has node id 63) and feeds
//! every frame it hears to the detector: with `--dialect auto` the command waits until a frame
//! decides (a note says which and why) or refuses the bus when none did within its window,
//! asking for `--dialect`; a given dialect is used at once and checked against what the watch
//! heard meanwhile (a warning names the frame).

use std::time::Duration;

use drivebus_drivers::can::{BusEvent, CanBus, IfaceBus};
use drivebus_protocol::odrive::can::{
    Cmd, Codec, Dialect, DialectDetector, NodeId, RequestStyle, Verdict,
};

use super::{DialectChoice, undecided};
use crate::cmd::iface;
use crate::cmd::output::note;
use crate::error::ToolError;

/// The watch on a live bus and what its traffic said (module doc).
pub struct LiveDialect {
    tool: &'static str,
    watch: IfaceBus,
    detector: DialectDetector,
    warned: bool,
}

impl LiveDialect {
    /// Open the watch on `iface` for `tool` (the name its notes start with) and send the 0.6
    /// Address query.
    pub fn open(tool: &'static str, iface: &str) -> Result<Self, ToolError> {
        let mut watch = iface::open(iface)?;
        let query = Codec::new(Dialect::V06)
            .encode_request(NodeId::BROADCAST, Cmd::Address, RequestStyle::Remote)
            .map_err(|e| ToolError::Failed(format!("the Address query: {e}")))?;
        watch.try_send(&query)?;
        Ok(Self {
            tool,
            watch,
            detector: DialectDetector::new(),
            warned: false,
        })
    }

    /// The dialect to use and why: the given one, or (auto) the one the traffic decides within
    /// `window` (said on stderr); a bus that does not tell within it is refused (exit 2).
    pub async fn decide(
        &mut self,
        choice: DialectChoice,
        window: Duration,
    ) -> Result<(Dialect, String), ToolError> {
        if let DialectChoice::Given(d) = choice {
            return Ok((d, "given".to_owned()));
        }
        let end = tokio::time::Instant::now() + window;
        loop {
            if let Verdict::Decided { dialect, .. } = self.detector.verdict() {
                let why = self.detector.verdict().to_string();
                note!("{}: {why}", self.tool);
                return Ok((dialect, why));
            }
            match tokio::time::timeout_at(end, self.watch.recv()).await {
                Ok(item) => {
                    if let BusEvent::Frame(f) = &item?.event {
                        self.detector.observe(f);
                    }
                }
                Err(_) => return Err(undecided(&self.detector.verdict())),
            }
        }
    }

    /// Feed what the watch has heard since to the detector; the first time a frame contradicts
    /// `dialect`, a warning on stderr (`{tool}: warning: {doing} {dialect} but frame N ...`),
    /// also returned.
    pub fn check(&mut self, doing: &str, dialect: Dialect) -> Result<Option<String>, ToolError> {
        let w = self.contradicted(doing, dialect)?;
        if let Some(w) = &w {
            note!("{}: warning: {w}", self.tool);
        }
        Ok(w)
    }

    /// [`check`](Self::check) without the note (for a view that shows it itself).
    pub fn contradicted(
        &mut self,
        doing: &str,
        dialect: Dialect,
    ) -> Result<Option<String>, ToolError> {
        while let Some(item) = self.watch.try_recv()? {
            if let BusEvent::Frame(f) = &item.event {
                self.detector.observe(f);
            }
        }
        if self.warned {
            return Ok(None);
        }
        let Some((count, (at, clue))) = self.detector.against(dialect) else {
            return Ok(None);
        };
        self.warned = true;
        Ok(Some(contradiction(doing, dialect, count, at, &clue)))
    }
}

/// The warning of a given dialect the traffic contradicts.
pub fn contradiction(
    doing: &str,
    dialect: Dialect,
    count: u64,
    at: u64,
    clue: &impl std::fmt::Display,
) -> String {
    format!(
        "{doing} {dialect} but frame {at} is one only the other dialect sends: {clue} ({count} in all; check --dialect)"
    )
}
