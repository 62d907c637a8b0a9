//! The plant's wheel boards over the ODrive ASCII protocol (a config with `[ascii]`): one thread
//! with its own tokio runtime serving each mock board on the device end of its own
//! pseudo-terminal ([`board_line`]: the mock's ASCII handler on the plant's board, the one the
//! physics thread steps and the chassis couples, through that board's [`AsciiFaults`]). A
//! board silenced with [`super::RealTimePlant::silence_node`] answers nothing over ASCII either.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};

use drivebus_drivers::serial::pty_pair;
use drivebus_drivers::sim::odrive::{AsciiFaults, MockOdrive};
use drivebus_protocol::odrive::can::Dialect;
use tokio::sync::oneshot;

use super::PlantSocket;
use super::physics::{Shared, lock};
use super::server_thread::{Ready, ServerThread};
use crate::forklift::plant::PlantError;
use crate::forklift::plant::ascii_line::{BoardSlot, board_line};

/// The running ASCII server of the plant's boards.
#[derive(Debug)]
pub(crate) struct AsciiServer {
    /// The terminal end of each board's pseudo-terminal, board by board.
    pub(crate) paths: Vec<PathBuf>,
    /// Each board's ASCII faults.
    pub(crate) faults: Arc<Mutex<Vec<AsciiFaults>>>,
    server: ServerThread,
}

impl AsciiServer {
    /// Start serving `boards` boards of `shared`, each on its own pseudo-terminal.
    pub(crate) fn start(shared: Arc<Shared>, boards: usize) -> Result<Self, PlantError> {
        let faults = Arc::new(Mutex::new(vec![AsciiFaults::default(); boards]));
        let served = Arc::clone(&faults);
        let (server, paths) = ServerThread::start(
            "plant-odrive-ascii",
            "ODrive ASCII",
            move |ready, shutdown| async move {
                serve(&shared, &served, boards, &ready, shutdown).await
            },
        )?;
        Ok(Self {
            paths,
            faults,
            server,
        })
    }

    /// Stop serving and join the thread; returns whether the thread panicked.
    pub(crate) fn stop(&mut self) -> bool {
        self.server.stop()
    }
}

async fn serve(
    shared: &Arc<Shared>,
    faults: &Arc<Mutex<Vec<AsciiFaults>>>,
    boards: usize,
    ready: &Ready<Vec<PathBuf>>,
    shutdown: oneshot::Receiver<()>,
) {
    let mut paths = Vec::with_capacity(boards);
    let mut holds = Vec::with_capacity(boards);
    let mut tasks = tokio::task::JoinSet::new();
    for board in 0..boards {
        let pair = match pty_pair() {
            Ok(pair) => pair,
            Err(e) => {
                let _ = ready.send(Err(e.to_string()));
                return;
            }
        };
        paths.push(pair.path);
        // The terminal end stays open, unread, so the device end never sees a hang-up
        // while the runner has not opened the path yet.
        holds.push(pair.host_end);
        let (shared, faults) = (Arc::clone(shared), Arc::clone(faults));
        // The plant's boards are ODrive v3.6 with firmware 0.5; the pty is the line.
        tasks.spawn(board_line(
            shared,
            faults,
            board,
            Dialect::V05,
            None,
            pair.device_end,
        ));
    }
    if ready.send(Ok(paths)).is_err() {
        return;
    }
    let _ = shutdown.await;
    tasks.abort_all();
}

impl BoardSlot<PlantSocket> for Shared {
    fn boards(&self) -> MutexGuard<'_, Vec<MockOdrive<PlantSocket>>> {
        lock(&self.boards)
    }
}
