//! The control room's side of the fleet: who is present, their info and status, and commands
//! to one machine (signed as on the UDP link, with the machine's derived key).

use std::time::Duration;

use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

use super::error::FleetError;
use super::machine::QUERY_TIMEOUT;
use super::names::{self, MachineKeys};
use super::session::{SessionSettings, wait_connected};
use super::status::FleetStatus;
use crate::operator::{DATAGRAM_LEN, LeaseRequest, LinkKey, OperatorIntent, OperatorSigner};

/// The info of `keys`' machine, `None` when nobody answers within [`QUERY_TIMEOUT`].
pub fn query_info(
    session: &Session,
    keys: &MachineKeys,
) -> Result<Option<serde_json::Value>, FleetError> {
    let replies = session
        .get(keys.info())
        .timeout(QUERY_TIMEOUT)
        .wait()
        .map_err(|e| FleetError::Io {
            what: "info query",
            key: keys.info(),
            reason: e.to_string(),
        })?;
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result()
            && let Ok(v) = serde_json::from_slice(&sample.payload().to_bytes())
        {
            return Ok(Some(v));
        }
    }
    Ok(None)
}

/// One status as a watcher receives it: a document, or what was wrong with the payload.
#[derive(Debug, Clone, PartialEq)]
pub enum StatusSample {
    /// A well-formed status.
    Status(Box<FleetStatus>),
    /// A payload on a status key that is no status document (counted, shown, never fatal).
    Malformed {
        /// The key it came on.
        key: String,
        /// Why it is not a status.
        reason: String,
    },
}

/// Decode a status payload received on `key` of `fleet`: malformed when it is no status JSON
/// or names another machine or fleet than its key.
pub fn decode_status(fleet: &str, key: &str, payload: &[u8]) -> StatusSample {
    let malformed = |reason: String| StatusSample::Malformed {
        key: key.to_owned(),
        reason,
    };
    match serde_json::from_slice::<FleetStatus>(payload) {
        Err(e) => malformed(format!(
            "not a status document ({} bytes): {e}",
            payload.len()
        )),
        Ok(s) if Some(s.machine.as_str()) != names::machine_of(fleet, key) || s.fleet != fleet => {
            malformed(format!(
                "names machine {:?} of fleet {:?}",
                s.machine, s.fleet
            ))
        }
        Ok(s) => StatusSample::Status(Box::new(s)),
    }
}

/// A control-room session on one fleet.
pub struct FleetClient {
    session: Session,
    fleet: String,
}

impl std::fmt::Debug for FleetClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FleetClient")
            .field("fleet", &self.fleet)
            .finish_non_exhaustive()
    }
}

impl FleetClient {
    /// Open a session on `fleet` and wait up to `link_wait` for a peer or router (a Zenoh
    /// client when `settings.mode` is [`SessionMode::Client`](super::SessionMode::Client)).
    pub fn open(
        fleet: &str,
        settings: &SessionSettings,
        link_wait: Duration,
    ) -> Result<Self, FleetError> {
        names::check_name("fleet", fleet)?;
        let session = settings.open()?;
        // A client that cannot reach anyone finds nothing: the queries below say so.
        let _ = wait_connected(&session, link_wait);
        Ok(Self {
            session,
            fleet: fleet.to_owned(),
        })
    }

    /// The fleet's name.
    pub fn fleet(&self) -> &str {
        &self.fleet
    }

    /// The session.
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The machines present (their liveliness tokens), sorted.
    pub fn machines(&self) -> Result<Vec<String>, FleetError> {
        let key = names::fleet_presence(&self.fleet)?;
        let replies = self
            .session
            .liveliness()
            .get(&key)
            .timeout(QUERY_TIMEOUT)
            .wait()
            .map_err(|e| FleetError::Io {
                what: "liveliness query",
                key: key.clone(),
                reason: e.to_string(),
            })?;
        let mut out = Vec::new();
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result()
                && let Some(m) = names::machine_of(&self.fleet, sample.key_expr().as_str())
            {
                out.push(m.to_owned());
            }
        }
        out.sort();
        out.dedup();
        Ok(out)
    }

    /// `machine`'s info, `None` when it does not answer.
    pub fn info(&self, machine: &str) -> Result<Option<serde_json::Value>, FleetError> {
        query_info(&self.session, &MachineKeys::new(&self.fleet, machine)?)
    }

    /// Call `on_sample` with every status of `machine` (every machine of the fleet when `None`),
    /// on Zenoh's thread, until the returned subscriber is dropped.
    pub fn watch_status(
        &self,
        machine: Option<&str>,
        on_sample: impl Fn(StatusSample) + Send + Sync + 'static,
    ) -> Result<super::Subscription, FleetError> {
        let key = match machine {
            Some(m) => MachineKeys::new(&self.fleet, m)?.status(),
            None => names::fleet_status(&self.fleet)?,
        };
        let fleet = self.fleet.clone();
        self.session
            .declare_subscriber(&key)
            .callback(move |sample| {
                let key = sample.key_expr().as_str().to_owned();
                on_sample(decode_status(&fleet, &key, &sample.payload().to_bytes()));
            })
            .wait()
            .map_err(|e| FleetError::Declare {
                what: "subscriber",
                key,
                reason: e.to_string(),
            })
    }

    /// Call `on_event` with every event text of the fleet's machines (JSON), until dropped.
    pub fn watch_events(
        &self,
        machine: Option<&str>,
        on_event: impl Fn(&str, &[u8]) + Send + Sync + 'static,
    ) -> Result<super::Subscription, FleetError> {
        let key = match machine {
            Some(m) => MachineKeys::new(&self.fleet, m)?.events(),
            None => format!("{}/*/events", names::ROOT.to_owned() + "/" + &self.fleet),
        };
        self.session
            .declare_subscriber(&key)
            .callback(move |sample| {
                on_event(sample.key_expr().as_str(), &sample.payload().to_bytes())
            })
            .wait()
            .map_err(|e| FleetError::Declare {
                what: "subscriber",
                key,
                reason: e.to_string(),
            })
    }

    /// A commander of `machine`, signing with the key derived from `key` for it, as `operator`.
    pub fn commander(
        &self,
        machine: &str,
        key: &LinkKey,
        operator: u16,
    ) -> Result<Commander, FleetError> {
        let keys = MachineKeys::new(&self.fleet, machine)?;
        let derived = key
            .derive(&keys.key_context())
            .ok_or_else(|| FleetError::DerivedKey(keys.presence()))?;
        let publisher = self
            .session
            .declare_publisher(keys.operator())
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(|e| FleetError::Declare {
                what: "publisher",
                key: keys.operator(),
                reason: e.to_string(),
            })?;
        Ok(Commander {
            keys,
            publisher,
            signer: OperatorSigner::new(derived, operator),
        })
    }
}

/// Sends one machine signed operator datagrams over the fleet.
pub struct Commander {
    keys: MachineKeys,
    publisher: Publisher<'static>,
    signer: OperatorSigner,
}

impl std::fmt::Debug for Commander {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Commander")
            .field("keys", &self.keys)
            .finish_non_exhaustive()
    }
}

impl Commander {
    /// Sign `intent` asking `lease` and publish it; its sequence number.
    pub fn send(
        &mut self,
        intent: &OperatorIntent,
        lease: LeaseRequest,
    ) -> Result<u64, FleetError> {
        let (seq, datagram) = self.signer.sign(intent, lease);
        self.send_raw(&datagram)?;
        Ok(seq)
    }

    /// The next signed datagram, not sent (a test replays or alters it).
    pub fn sign(&mut self, intent: &OperatorIntent, lease: LeaseRequest) -> [u8; DATAGRAM_LEN] {
        self.signer.sign(intent, lease).1
    }

    /// Publish raw bytes on the machine's operator key.
    pub fn send_raw(&self, bytes: &[u8]) -> Result<(), FleetError> {
        self.publisher
            .put(bytes.to_vec())
            .wait()
            .map_err(|e| FleetError::Io {
                what: "operator put",
                key: self.keys.operator(),
                reason: e.to_string(),
            })
    }

    /// The machine's keys.
    pub fn keys(&self) -> &MachineKeys {
        &self.keys
    }
}
