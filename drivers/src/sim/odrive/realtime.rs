//! Running mock boards on real time on tokio (for `drivebus sim odrive` and the vcan suite).

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::task::JoinHandle;

use super::board::MockOdrive;
use crate::can::CanBus;

/// How often the real-time task advances the boards.
pub const TICK: Duration = Duration::from_millis(1);

/// Boards running on real time; lock one with [`RealtimeMock::with`] to script it.
#[derive(Debug)]
pub struct RealtimeMock<B: CanBus + Send + 'static> {
    boards: Arc<Mutex<Vec<MockOdrive<B>>>>,
    task: JoinHandle<()>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Start a tokio task that keeps every board at real time since the call (ticks of [`TICK`]).
pub fn spawn<B: CanBus + Send + 'static>(boards: Vec<MockOdrive<B>>) -> RealtimeMock<B> {
    let boards = Arc::new(Mutex::new(boards));
    let shared = Arc::clone(&boards);
    let task = tokio::spawn(async move {
        let origin = Instant::now();
        let offsets: Vec<Duration> = lock(&shared).iter().map(|b| b.now()).collect();
        let mut tick = tokio::time::interval(TICK);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        loop {
            tick.tick().await;
            let elapsed = origin.elapsed();
            let mut g = lock(&shared);
            for (b, off) in g.iter_mut().zip(offsets.iter()) {
                // A stalled task loses board time instead of integrating all of it with the
                // newest setpoint (`sim::catch_up`).
                b.catch_up_to(*off + elapsed, TICK);
            }
        }
    });
    RealtimeMock { boards, task }
}

impl<B: CanBus + Send + 'static> RealtimeMock<B> {
    /// Run `f` on board `i` (None if there is no such board).
    pub fn with<T>(&self, i: usize, f: impl FnOnce(&mut MockOdrive<B>) -> T) -> Option<T> {
        let mut g = lock(&self.boards);
        g.get_mut(i).map(f)
    }

    /// Stop the task.
    pub fn stop(self) {
        self.task.abort();
    }
}
