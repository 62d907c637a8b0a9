//! Publishing a run on the fleet: a [`RunSink`] that hands every status and event to the
//! run's own sink (the status line) and publishes them, on the status thread.

use std::sync::Arc;

use super::machine::FleetMachine;
use super::status::{FleetEvent, FleetStatus};
use crate::forklift::runner::{RunEvent, RunSink, RunStatus};
use crate::operator::{OperatorInlet, unix_time_us};

/// The run's sink and the fleet's publishers.
pub struct FleetSink {
    inner: Box<dyn RunSink>,
    /// `None` once the machine left the fleet (another of its name was there first).
    machine: Option<FleetMachine>,
    inlet: Arc<OperatorInlet>,
    period_s: f64,
    last_at_s: Option<f64>,
    link_up: Option<bool>,
    failures: u64,
}

impl FleetSink {
    /// Publish `machine`'s status at `status_hz` (of the statuses the run delivers) and every
    /// event, the lease holder read from `inlet`; pass everything on to `inner` too.
    pub fn new(
        inner: Box<dyn RunSink>,
        machine: FleetMachine,
        inlet: Arc<OperatorInlet>,
        status_hz: f64,
    ) -> Self {
        Self {
            inner,
            machine: Some(machine),
            inlet,
            period_s: 1.0 / status_hz.max(0.01),
            last_at_s: None,
            link_up: None,
            failures: 0,
        }
    }

    fn failed(&mut self, e: &super::FleetError) {
        self.failures += 1;
        if self.failures.is_power_of_two() {
            tracing::warn!(failures = self.failures, "{e}");
        }
    }

    /// Follow the link: report a change, and when it comes up, claim the machine's name
    /// (leaving the fleet when another machine of the name was there first). Whether the
    /// machine is still on the fleet's session.
    fn note_link(&mut self, at_s: f64) -> bool {
        let Some(machine) = self.machine.as_mut() else {
            return false;
        };
        let up = machine.link_up();
        let came_up = up && self.link_up == Some(false);
        if up && (came_up || !machine.on_fleet()) {
            match machine.claim() {
                Ok(None) => {}
                Ok(Some(first)) => {
                    let e = super::FleetError::Duplicate {
                        fleet: machine.keys().fleet().to_owned(),
                        machine: machine.keys().machine().to_owned(),
                        first,
                    };
                    tracing::error!(
                        "{e}: the fleet link came up after this machine started; it leaves the \
                         fleet (no presence, status or commands over Zenoh) and runs locally"
                    );
                    // Dropping it undeclares everything and closes its session.
                    self.machine = None;
                    return false;
                }
                Err(e) => {
                    // Asked again with the next status.
                    self.failed(&e);
                    return true;
                }
            }
        }
        let Some(machine) = self.machine.as_ref() else {
            return false;
        };
        if self.link_up == Some(up) {
            return true;
        }
        let first = self.link_up.is_none();
        self.link_up = Some(up);
        if first && up {
            return true;
        }
        let text = if up {
            "fleet link up: a peer or router is connected".to_owned()
        } else {
            "fleet link down: no peer or router reachable; running locally, retrying".to_owned()
        };
        let event = FleetEvent {
            schema: super::STATUS_SCHEMA,
            machine: machine.keys().machine().to_owned(),
            t_s: at_s,
            source: "fleet".to_owned(),
            text,
        };
        if up {
            tracing::info!(at_s, "{}", event.text);
        } else {
            tracing::warn!(at_s, "{}", event.text);
        }
        if let Err(e) = machine.publish_event(&event) {
            self.failed(&e);
        }
        true
    }
}

impl RunSink for FleetSink {
    fn status(&mut self, status: &RunStatus) {
        self.inner.status(status);
        let at_s = status.cycle.at_s;
        // A little slack: statuses come on cycle counts, the period is in seconds.
        if self
            .last_at_s
            .is_some_and(|last| at_s - last < self.period_s * 0.9)
        {
            return;
        }
        self.last_at_s = Some(at_s);
        if !self.note_link(at_s) {
            return;
        }
        let Some(machine) = self.machine.as_mut() else {
            return;
        };
        let keys = machine.keys();
        let doc = FleetStatus::from_run(
            keys.fleet(),
            keys.machine(),
            status,
            self.inlet.lease_holder(),
            self.inlet.last_command_age_us(),
            unix_time_us(),
        );
        if let Err(e) = machine.publish_status(&doc) {
            self.failed(&e);
        }
    }

    fn event(&mut self, event: &RunEvent) {
        self.inner.event(event);
        let Some(machine) = self.machine.as_ref() else {
            return;
        };
        let doc = FleetEvent::from_run(machine.keys().machine(), event);
        if let Err(e) = machine.publish_event(&doc) {
            self.failed(&e);
        }
    }
}
