//! The simulated-time plant's wheel boards over the ODrive ASCII protocol (a config with
//! `[ascii]`): each board answers on an in-memory line (`tokio::io::duplex`) served by a task on
//! the runner's paused runtime (`plant/ascii_line.rs`, the same handler as on real time), each reply
//! after the line's modelled time on the paused clock (the link budget's arithmetic: every
//! byte's time and, over USB, 1 ms a query). The boards stay the plant's: the runner lends
//! them to the line tasks while it lets the runtime run ([`SimAsciiBoards::swap`]) and takes
//! them back before the plant steps again, so nothing is shared between two steps.

use std::sync::{Arc, Mutex};

use drivebus_drivers::can::CanBus;
use drivebus_drivers::sim::odrive::{AsciiFaults, MockOdrive};
use drivebus_protocol::odrive::can::Dialect;
use tokio::io::DuplexStream;

use crate::forklift::link_budget::Medium;
use crate::forklift::plant::ascii_line::{BoardSlot, LineTime, board_line};

/// Bytes buffered each way on an in-memory line (far more than one exchange).
const LINE_BUFFER: usize = 4096;

/// The boards' ASCII lines on simulated time.
#[derive(Debug)]
pub struct SimAsciiBoards<S: CanBus> {
    slot: Arc<Mutex<Vec<MockOdrive<S>>>>,
    faults: Arc<Mutex<Vec<AsciiFaults>>>,
}

impl<S: CanBus + Send + 'static> SimAsciiBoards<S> {
    /// Serve one line per entry of `media` (board by board, in the plant's order) on
    /// `runtime`, the boards speaking `dialect`; returns the host ends of the lines.
    pub fn start(
        runtime: &tokio::runtime::Handle,
        dialect: Dialect,
        media: &[Medium],
    ) -> (Self, Vec<DuplexStream>) {
        let slot = Arc::new(Mutex::new(Vec::with_capacity(media.len())));
        let faults = Arc::new(Mutex::new(vec![AsciiFaults::default(); media.len()]));
        let mut hosts = Vec::with_capacity(media.len());
        for (board, &medium) in media.iter().enumerate() {
            let (host, device) = tokio::io::duplex(LINE_BUFFER);
            hosts.push(host);
            drop(runtime.spawn(board_line(
                Arc::clone(&slot),
                Arc::clone(&faults),
                board,
                dialect,
                Some(LineTime::new(medium)),
                device,
            )));
        }
        (Self { slot, faults }, hosts)
    }

    /// Exchange `boards` (the plant's) with the lines' slot: once to lend them to the line
    /// tasks before the runtime runs, once more to take them back.
    pub fn swap(&self, boards: &mut Vec<MockOdrive<S>>) {
        std::mem::swap(&mut *self.slot.boards(), boards);
    }

    /// Set board `board`'s ASCII faults (garbled, silent, late replies); false for no such
    /// board.
    pub fn set_faults(&self, board: usize, faults: AsciiFaults) -> bool {
        let mut all = self
            .faults
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        all.get_mut(board).map(|f| *f = faults).is_some()
    }
}
