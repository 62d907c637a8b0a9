//! A run's output on stderr: on a terminal, one status line redrawn in place (`\r`) at
//! the status rate, with each event printed above it; otherwise plain log lines, one status per
//! second and one line per event, each with its time.

use std::io::{IsTerminal, Write};

use drivebus_drivers::odrive::OdriveEvent;
use drivebus_runtime::forklift::runner::{RunEvent, RunEventKind, RunSink, RunStatus};

/// Prints the status and the events on stderr.
#[derive(Debug)]
pub struct StatusPrinter {
    terminal: bool,
    every: u64,
    seen: u64,
    drawn: bool,
}

impl StatusPrinter {
    /// A printer for `status_hz` statuses per second (a log line every second off a terminal).
    pub fn new(status_hz: f64) -> Self {
        Self {
            terminal: std::io::stderr().is_terminal(),
            every: status_hz.round().max(1.0) as u64,
            seen: 0,
            drawn: false,
        }
    }
}

impl RunSink for StatusPrinter {
    fn status(&mut self, status: &RunStatus) {
        let mut err = std::io::stderr().lock();
        if self.terminal {
            // Carriage return, the line, then clear to the end of the line.
            let _ = write!(err, "\r{}\x1b[K", status.line());
            let _ = err.flush();
            self.drawn = true;
        } else {
            if self.seen.is_multiple_of(self.every) {
                let _ = writeln!(err, "{}", status.line());
            }
            self.seen += 1;
        }
    }

    fn event(&mut self, event: &RunEvent) {
        // Other nodes on a shared bus are expected chatter: debug level (`--log-level debug`),
        // still counted in the report's `bus.driver`.
        if let RunEventKind::Drive(OdriveEvent::UnknownNode { .. }) = &event.kind {
            tracing::debug!("{event}");
            return;
        }
        let mut err = std::io::stderr().lock();
        if self.terminal && self.drawn {
            let _ = write!(err, "\r\x1b[K");
            self.drawn = false;
        }
        let _ = writeln!(err, "{event}");
    }
}

impl Drop for StatusPrinter {
    fn drop(&mut self) {
        if self.terminal && self.drawn {
            let _ = writeln!(std::io::stderr());
        }
    }
}
