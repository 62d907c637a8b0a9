//! The plant's wheel boards over the ODrive ASCII protocol (a config with `[ascii]`): one thread
//! with its own tokio runtime serving each mock board on the device end of its own
//! pseudo-terminal, answering every command line with the mock's ASCII handler on the plant's
//! board (the one the physics thread steps and the chassis couples), through that board's
//! [`AsciiFaults`]. A board silenced with [`super::RealTimePlant::silence_node`] answers
//! nothing over ASCII either.

use std::path::PathBuf;
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use drivebus_drivers::serial::pty_pair;
use drivebus_drivers::sim::odrive::{AsciiFaults, AsciiMock};
use drivebus_protocol::odrive::ascii::{LineEvent, LineSplitter, SplitterOptions};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::oneshot;

use super::physics::{Shared, lock};
use super::serial::READY_WAIT;
use crate::forklift::plant::PlantError;

/// The running ASCII server of the plant's boards.
#[derive(Debug)]
pub(crate) struct AsciiServer {
    /// The terminal end of each board's pseudo-terminal, board by board.
    pub(crate) paths: Vec<PathBuf>,
    /// Each board's ASCII faults.
    pub(crate) faults: Arc<Mutex<Vec<AsciiFaults>>>,
    shutdown: Option<oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl AsciiServer {
    /// Start serving `boards` boards of `shared`, each on its own pseudo-terminal.
    pub(crate) fn start(shared: Arc<Shared>, boards: usize) -> Result<Self, PlantError> {
        let (ready_tx, ready_rx) = mpsc::channel::<Result<Vec<PathBuf>, String>>();
        let (shutdown_tx, shutdown_rx) = oneshot::channel::<()>();
        let faults = Arc::new(Mutex::new(vec![AsciiFaults::default(); boards]));
        let served = Arc::clone(&faults);
        let thread = std::thread::Builder::new()
            .name("plant-odrive-ascii".into())
            .spawn(move || serve(&shared, &served, boards, &ready_tx, shutdown_rx))
            .map_err(|source| PlantError::Thread {
                what: "ODrive ASCII",
                source,
            })?;
        let paths = match ready_rx.recv_timeout(READY_WAIT) {
            Ok(Ok(paths)) => paths,
            Ok(Err(reason)) => return Err(PlantError::Line(reason)),
            Err(_) => {
                return Err(PlantError::Line(format!(
                    "the ODrive ASCII thread did not report its pseudo-terminals within {} s",
                    READY_WAIT.as_secs()
                )));
            }
        };
        Ok(Self {
            paths,
            faults,
            shutdown: Some(shutdown_tx),
            thread: Some(thread),
        })
    }

    /// Stop serving and join the thread; returns whether the thread panicked.
    pub(crate) fn stop(&mut self) -> bool {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        self.thread.take().is_some_and(|t| t.join().is_err())
    }
}

fn serve(
    shared: &Arc<Shared>,
    faults: &Arc<Mutex<Vec<AsciiFaults>>>,
    boards: usize,
    ready: &mpsc::Sender<Result<Vec<PathBuf>, String>>,
    shutdown: oneshot::Receiver<()>,
) {
    let rt = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            let _ = ready.send(Err(format!(
                "tokio runtime for the ODrive ASCII ports: {e}"
            )));
            return;
        }
    };
    rt.block_on(async {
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
            tasks.spawn(board_line(shared, faults, board, pair.device_end));
        }
        if ready.send(Ok(paths)).is_err() {
            return;
        }
        let _ = shutdown.await;
        tasks.abort_all();
    });
}

/// Answer board `board`'s command lines on `io` until it closes.
async fn board_line(
    shared: Arc<Shared>,
    faults: Arc<Mutex<Vec<AsciiFaults>>>,
    board: usize,
    mut io: drivebus_drivers::serial::SerialStream,
) {
    // The plant's boards are ODrive v3.6 with firmware 0.5.
    let mut splitter = LineSplitter::new(SplitterOptions::DEVICE_V05);
    let mut buf = [0u8; 512];
    loop {
        let n = match io.read(&mut buf).await {
            Ok(0) | Err(_) => return,
            Ok(n) => n,
        };
        let mut input: &[u8] = buf.get(..n).unwrap_or_default();
        let mut out = Vec::new();
        while let Some(ev) = splitter.next_event(&mut input) {
            let LineEvent::Line(line) = ev else { continue };
            let f = lock(&faults).get(board).copied().unwrap_or_default();
            if let Some(bytes) = answer(&shared, board, f, line) {
                out.extend_from_slice(&bytes);
            }
        }
        if out.is_empty() {
            continue;
        }
        let delay = lock(&faults)
            .get(board)
            .map(|f| f.reply_delay)
            .unwrap_or_default();
        if !delay.is_zero() {
            tokio::time::sleep(delay).await;
        }
        if io.write_all(&out).await.is_err() {
            return;
        }
    }
}

/// The bytes board `board` answers `line` with, through `faults` (and its CAN-side silence).
fn answer(shared: &Shared, board: usize, faults: AsciiFaults, line: &[u8]) -> Option<Vec<u8>> {
    let mut boards = lock(&shared.boards);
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
