//! The plant's RS-422 side: one thread with its own tokio runtime serving the mock line on the
//! device end of a pseudo-terminal; the runner opens the terminal end's path with
//! `Mrj4Link::open`, so framing, timeouts and the driver are the real ones.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use drivebus_drivers::serial::{PtyPair, pty_pair};
use drivebus_drivers::sim::mrj4::MockLine;
use tokio::sync::oneshot;

use super::physics::lock;
use super::server_thread::{Ready, ServerThread};
use crate::forklift::plant::PlantError;

/// The running line server.
#[derive(Debug)]
pub(crate) struct LineServer {
    pub(crate) path: PathBuf,
    server: ServerThread,
    /// Why the server ended before it was stopped, if it did.
    failure: Arc<Mutex<Option<String>>>,
}

impl LineServer {
    /// Start the thread, open the pty pair in it and serve `line` on its device end.
    pub(crate) fn start(line: Arc<MockLine>) -> Result<Self, PlantError> {
        let failure: Arc<Mutex<Option<String>>> = Arc::default();
        let failed = Arc::clone(&failure);
        let (server, path) = ServerThread::start(
            "plant-rs422",
            "RS-422 line",
            move |ready, shutdown| async move { serve(&line, &ready, shutdown, &failed).await },
        )?;
        Ok(Self {
            path,
            server,
            failure,
        })
    }

    /// Why the server ended on its own, if it did.
    pub(crate) fn failure(&self) -> Option<String> {
        lock(&self.failure).clone()
    }

    /// Stop serving and join the thread; returns whether the thread panicked.
    pub(crate) fn stop(&mut self) -> bool {
        self.server.stop()
    }
}

async fn serve(
    line: &Arc<MockLine>,
    ready: &Ready<PathBuf>,
    shutdown: oneshot::Receiver<()>,
    failure: &Mutex<Option<String>>,
) {
    let PtyPair {
        device_end,
        host_end,
        path,
    } = match pty_pair() {
        Ok(pair) => pair,
        Err(e) => {
            let _ = ready.send(Err(e.to_string()));
            return;
        }
    };
    if ready.send(Ok(path)).is_err() {
        return;
    }
    // The terminal end stays open here, unread, so the device end never sees a hang-up
    // while the runner has not opened the path yet or reopens it.
    let _hold = host_end;
    tokio::select! {
        result = line.serve(device_end) => {
            let reason = match result {
                Ok(()) => "the pseudo-terminal closed".to_owned(),
                Err(e) => format!("serving the line failed: {e}"),
            };
            tracing::warn!(%reason, "simulated plant: RS-422 line server ended");
            *lock(failure) = Some(reason);
        }
        _ = shutdown => {}
    }
}
