//! What carries the client's datagrams: the UDP operator link (`--target`), or the fleet's
//! Zenoh session (`--zenoh ... --machine ID`), where the client takes the machine's control
//! lease with every datagram, releases it when it quits, and shows the machine's status.

use std::sync::{Arc, Mutex, PoisonError};

use drivebus_runtime::fleet::{Commander, FleetClient, StatusSample, Subscription};
use drivebus_runtime::operator::{
    LeaseRequest, LinkError, LinkKey, OperatorIntent, OperatorSender,
};

use crate::cmd::fleet::{self, ConnectArgs, status_text};
use crate::error::ToolError;

/// Why a send failed.
#[derive(Debug)]
pub enum SendError {
    /// The UDP link's error.
    Udp(LinkError),
    /// The fleet's error, phrased.
    Fleet(String),
}

impl std::fmt::Display for SendError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SendError::Udp(e) => write!(f, "{e}"),
            SendError::Fleet(e) => f.write_str(e),
        }
    }
}

/// The client's transport.
pub enum Link {
    /// UDP to `--target`.
    Udp(Box<OperatorSender>),
    /// The fleet: a commander of one machine and the machine's last status.
    Fleet(Box<FleetLink>),
}

/// The fleet side of [`Link`].
pub struct FleetLink {
    /// Keeps the session open.
    _client: FleetClient,
    /// Signs and publishes.
    commander: Commander,
    /// The machine's last status, as a line.
    status: Arc<Mutex<Option<String>>>,
    /// The status subscription.
    _sub: Subscription,
}

impl Link {
    /// The UDP link to `target`, as `operator` (0: anonymous).
    pub fn udp(target: &str, key: LinkKey, operator: u16) -> Result<Self, ToolError> {
        let mut sender = OperatorSender::connect(target, key)?;
        sender.set_operator(operator);
        Ok(Link::Udp(Box::new(sender)))
    }

    /// The fleet link to `machine`, as `operator` (1..=65535).
    pub fn fleet(
        connect: &ConnectArgs,
        machine: &str,
        key: &LinkKey,
        operator: u16,
    ) -> Result<Self, ToolError> {
        if operator == 0 {
            return Err(ToolError::Usage(
                "teleop --zenoh: --operator must be 1..=65535 (the control lease names its holder)"
                    .into(),
            ));
        }
        let client = connect.open()?;
        let commander = client
            .commander(machine, key, operator)
            .map_err(fleet::tool_error)?;
        let status = Arc::new(Mutex::new(None));
        let sub = {
            let status = Arc::clone(&status);
            client
                .watch_status(Some(machine), move |sample| {
                    if let StatusSample::Status(s) = sample {
                        *status.lock().unwrap_or_else(PoisonError::into_inner) =
                            Some(status_text(&s));
                    }
                })
                .map_err(fleet::tool_error)?
        };
        Ok(Link::Fleet(Box::new(FleetLink {
            _client: client,
            commander,
            status,
            _sub: sub,
        })))
    }

    /// Sign and send `intent` (over the fleet: taking or renewing the lease); its sequence number.
    pub fn send(&mut self, intent: &OperatorIntent) -> Result<u64, SendError> {
        match self {
            Link::Udp(s) => s.send(intent).map_err(SendError::Udp),
            Link::Fleet(f) => f
                .commander
                .send(intent, LeaseRequest::Take)
                .map_err(|e| SendError::Fleet(e.to_string())),
        }
    }

    /// The last datagram: over the fleet, `intent` with the lease released.
    pub fn send_last(&mut self, intent: &OperatorIntent) -> Result<u64, SendError> {
        match self {
            Link::Udp(s) => s.send(intent).map_err(SendError::Udp),
            Link::Fleet(f) => f
                .commander
                .send(intent, LeaseRequest::Release)
                .map_err(|e| SendError::Fleet(e.to_string())),
        }
    }

    /// The UDP socket's pending refusal (nothing listens), if any.
    pub fn take_refusal(&self) -> bool {
        match self {
            Link::Udp(s) => s
                .take_error()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::ConnectionRefused),
            Link::Fleet(_) => false,
        }
    }

    /// The machine's last status line (fleet only).
    pub fn machine_status(&self) -> Option<String> {
        match self {
            Link::Udp(_) => None,
            Link::Fleet(f) => f
                .status
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .clone(),
        }
    }
}

/// Whether a send failed because the target refused it (ICMP port unreachable).
pub fn refused(e: &SendError) -> bool {
    matches!(e, SendError::Udp(LinkError::Send { source, .. }) if source.kind() == std::io::ErrorKind::ConnectionRefused)
}
