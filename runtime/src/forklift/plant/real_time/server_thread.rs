//! A plant server thread: its own current-thread tokio runtime, a start-up report of what it
//! serves (its pseudo-terminals' paths), and a stop that joins it. The RS-422 line and the
//! ODrive ASCII boards each run on one.

use std::future::Future;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

use tokio::sync::oneshot;

use crate::forklift::plant::PlantError;

/// How long start-up waits for a server thread to report its pseudo-terminals.
const READY_WAIT: Duration = Duration::from_secs(5);

/// Where a server reports, once, what it serves or why it cannot.
pub(crate) type Ready<T> = mpsc::Sender<Result<T, String>>;

/// A running server thread.
#[derive(Debug)]
pub(crate) struct ServerThread {
    shutdown: Option<oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl ServerThread {
    /// Start thread `name` serving `what` with `serve` on its own runtime and wait for its report.
    pub(crate) fn start<T, F, Fut>(
        name: &str,
        what: &'static str,
        serve: F,
    ) -> Result<(Self, T), PlantError>
    where
        T: Send + 'static,
        F: FnOnce(Ready<T>, oneshot::Receiver<()>) -> Fut + Send + 'static,
        Fut: Future<Output = ()>,
    {
        let (ready_tx, ready_rx) = mpsc::channel::<Result<T, String>>();
        let (shutdown_tx, shutdown_rx) = oneshot::channel::<()>();
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                match tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                {
                    Ok(rt) => rt.block_on(serve(ready_tx, shutdown_rx)),
                    Err(e) => {
                        let _ = ready_tx.send(Err(format!("tokio runtime for the {what}: {e}")));
                    }
                }
            })
            .map_err(|source| PlantError::Thread { what, source })?;
        let served = match ready_rx.recv_timeout(READY_WAIT) {
            Ok(Ok(served)) => served,
            Ok(Err(reason)) => return Err(PlantError::Line(reason)),
            Err(_) => {
                return Err(PlantError::Line(format!(
                    "the {what} thread did not report its pseudo-terminals within {} s",
                    READY_WAIT.as_secs()
                )));
            }
        };
        let server = Self {
            shutdown: Some(shutdown_tx),
            thread: Some(thread),
        };
        Ok((server, served))
    }

    /// Stop serving and join the thread; returns whether the thread panicked.
    pub(crate) fn stop(&mut self) -> bool {
        if let Some(tx) = self.shutdown.take() {
            // The receiver is gone only when the server already ended.
            let _ = tx.send(());
        }
        self.thread.take().is_some_and(|t| t.join().is_err())
    }
}
