//! A plant board answering the ODrive ASCII protocol on a byte stream, the same on both clocks:
//! every command line it receives is answered by the mock's ASCII handler on the plant's board
//! (the one the plant steps and the chassis couples), through the board's [`AsciiFaults`]; a
//! board silenced on its CAN side answers nothing either. On simulated time each reply waits
//! the line's modelled time on the runtime's clock ([`LineTime`]); on a pseudo-terminal the
//! host's own timing is the line's.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use drivebus_drivers::can::CanBus;
use drivebus_drivers::sim::odrive::{AsciiFaults, AsciiMock, MockOdrive};
use drivebus_protocol::odrive::ascii::{LineEvent, LineSplitter, SplitterOptions};
use drivebus_protocol::odrive::can::Dialect;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};

use crate::forklift::link_budget::Medium;

/// Where the boards an ASCII line answers for are (shared with what steps them).
pub(crate) trait BoardSlot<S: CanBus>: Send + Sync + 'static {
    /// The boards, locked.
    fn boards(&self) -> MutexGuard<'_, Vec<MockOdrive<S>>>;
}

impl<S: CanBus + Send + 'static> BoardSlot<S> for Mutex<Vec<MockOdrive<S>>> {
    fn boards(&self) -> MutexGuard<'_, Vec<MockOdrive<S>>> {
        self.lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// The modelled time of an exchange on a port (the link budget's arithmetic): every byte since
/// the last answer, both ways, and a turnaround per answered query. The paused clock moves in
/// whole 1 ms ticks, so each delay is the model's time rounded to whole milliseconds with the
/// rounding carried to the next exchange: over a run the line takes the model's time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LineTime {
    /// The port's medium.
    pub(crate) medium: Medium,
    /// Modelled time not yet slept (the rounding carried forward), s.
    pub(crate) owed_s: f64,
}

impl LineTime {
    /// A line of `medium`, nothing owed.
    pub(crate) fn new(medium: Medium) -> Self {
        Self {
            medium,
            owed_s: 0.0,
        }
    }

    /// The delay before the answer of an exchange of `bytes` (both ways) and one query.
    fn delay(&mut self, bytes: usize) -> Duration {
        self.owed_s += bytes as f64 * self.medium.unit_time_s() + self.medium.turnaround_s();
        let ms = (self.owed_s * 1e3).round().max(0.0);
        self.owed_s -= ms * 1e-3;
        Duration::from_millis(ms as u64)
    }
}

/// Answer board `board`'s command lines on `io` until it closes; `line_time`, when given,
/// delays each reply by the modelled time of the exchange.
pub(crate) async fn board_line<S, T, I>(
    slot: Arc<T>,
    faults: Arc<Mutex<Vec<AsciiFaults>>>,
    board: usize,
    dialect: Dialect,
    mut line_time: Option<LineTime>,
    mut io: I,
) where
    S: CanBus,
    T: BoardSlot<S> + ?Sized,
    I: AsyncRead + AsyncWrite + Unpin,
{
    let mut splitter = LineSplitter::new(match dialect {
        Dialect::V05 => SplitterOptions::DEVICE_V05,
        Dialect::V06 => SplitterOptions::DEVICE_V06,
    });
    let mut buf = [0u8; 512];
    // Bytes received since the last reply (what the line carried before the answer).
    let mut received = 0usize;
    loop {
        let n = match io.read(&mut buf).await {
            Ok(0) | Err(_) => return,
            Ok(n) => n,
        };
        received += n;
        let mut input: &[u8] = buf.get(..n).unwrap_or_default();
        let mut out = Vec::new();
        while let Some(ev) = splitter.next_event(&mut input) {
            let LineEvent::Line(line) = ev else { continue };
            let f = lock(&faults).get(board).copied().unwrap_or_default();
            if let Some(bytes) = answer(&*slot, board, f, line) {
                out.extend_from_slice(&bytes);
            }
        }
        if out.is_empty() {
            continue;
        }
        let mut delay = lock(&faults)
            .get(board)
            .map(|f| f.reply_delay)
            .unwrap_or_default();
        if let Some(t) = line_time.as_mut() {
            delay += t.delay(received + out.len());
        }
        received = 0;
        if !delay.is_zero() {
            tokio::time::sleep(delay).await;
        }
        if io.write_all(&out).await.is_err() {
            return;
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The bytes board `board` answers `line` with, through `faults` (and its CAN-side silence).
fn answer<S: CanBus, T: BoardSlot<S> + ?Sized>(
    slot: &T,
    board: usize,
    faults: AsciiFaults,
    line: &[u8],
) -> Option<Vec<u8>> {
    let mut boards = slot.boards();
    if board >= boards.len() {
        return None;
    }
    // The mock's ASCII handler owns the board it answers for: the board leaves its place for
    // the line and comes back to it (no allocation: the vector keeps its capacity).
    let mut mock = AsciiMock::on_board(boards.remove(board));
    let silent = mock.board().faults().silent;
    let reply = mock.handle_line(line);
    boards.insert(board, mock.into_board());
    AsciiFaults {
        silent: faults.silent || silent,
        ..faults
    }
    .reply_bytes(&reply)
}
