//! The machine on the fleet's Zenoh session: its presence (a liveliness token), its status,
//! events and VDA 5050 state (publishers), its info (a queryable) and its commands (a
//! subscriber feeding the machine's one [`OperatorInlet`]). Everything here runs on the status
//! thread or on Zenoh's own threads, never in the control cycle.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::{QueryTarget, Queryable};
use zenoh::{Session, Wait};

use super::error::FleetError;
use super::names::MachineKeys;
use super::session::{SessionSettings, connected, wait_connected};
use super::status::{FleetEvent, FleetStatus, vda5050_state};
use crate::operator::{DATAGRAM_LEN, LinkKey, OperatorInlet, SourceId};

/// How long a machine joining through a connect endpoint waits for the link before it looks
/// for a machine of its name (and, failing the link, runs locally).
pub const JOIN_WAIT: Duration = Duration::from_secs(3);

/// How long the presence and info queries wait for replies.
pub const QUERY_TIMEOUT: Duration = Duration::from_secs(2);

fn declare_err(what: &'static str, key: &str) -> impl FnOnce(zenoh::Error) -> FleetError {
    let key = key.to_owned();
    move |e| FleetError::Declare {
        what,
        key,
        reason: e.to_string(),
    }
}

/// A machine present in its fleet.
pub struct FleetMachine {
    session: Session,
    keys: MachineKeys,
    _token: LivelinessToken,
    status: Publisher<'static>,
    events: Publisher<'static>,
    vda: Publisher<'static>,
    _info: Queryable<()>,
    info_doc: Arc<Mutex<serde_json::Value>>,
    operator: Option<Subscriber<()>>,
    header_id: u64,
    /// Whether the machine holds its name on the fleet: it publishes and takes commands only
    /// then (checked when the link is up: at the join, else when the link comes up).
    on_fleet: Arc<AtomicBool>,
    /// When it took its name (µs since the Unix epoch), the rule between two machines of the
    /// same name that meet when a link comes up: the earlier keeps it.
    on_fleet_since_us: Option<u64>,
}

impl std::fmt::Debug for FleetMachine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FleetMachine")
            .field("keys", &self.keys)
            .field("zid", &self.session.zid())
            .finish_non_exhaustive()
    }
}

/// Who else answers to `keys`' presence, in words (its info when it answers, else its Zenoh
/// id), or `None` when nobody does.
fn present_already(session: &Session, keys: &MachineKeys) -> Result<Option<String>, FleetError> {
    let io = |e: zenoh::Error| FleetError::Io {
        what: "liveliness query",
        key: keys.presence(),
        reason: e.to_string(),
    };
    let replies = session
        .liveliness()
        .get(keys.presence())
        .timeout(QUERY_TIMEOUT)
        .wait()
        .map_err(io)?;
    let mut alive = false;
    while let Ok(reply) = replies.recv() {
        if reply.result().is_ok() {
            alive = true;
        }
    }
    if !alive {
        return Ok(None);
    }
    let info = super::client::query_info(session, keys).ok().flatten();
    Ok(Some(info.map_or_else(
        || "its info did not answer".to_owned(),
        |v| describe(&v),
    )))
}

/// A machine in words, from its info document.
fn describe(info: &serde_json::Value) -> String {
    format!(
        "pid {} on host {}, Zenoh id {}, started {}",
        info["pid"], info["host"], info["zenoh_id"], info["started"]
    )
}

impl FleetMachine {
    /// Join `fleet` as `machine`: open the session, and when a peer is reachable within
    /// [`JOIN_WAIT`], refuse if a machine of the same name is present; then declare the
    /// presence, the publishers and the info queryable. Without a reachable peer the machine
    /// joins anyway (it runs locally, Zenoh retries the endpoints in the background) but is
    /// not yet on the fleet: it publishes and takes commands once [`FleetMachine::claim`],
    /// when the link is up, finds no machine of its name there before it.
    pub fn join(
        fleet: &str,
        machine: &str,
        settings: &SessionSettings,
    ) -> Result<Self, FleetError> {
        let keys = MachineKeys::new(fleet, machine)?;
        let session = settings.open()?;
        let reachable = !settings.connect.is_empty() || settings.config_file.is_some();
        let checked = reachable && wait_connected(&session, JOIN_WAIT);
        if checked && let Some(first) = present_already(&session, &keys)? {
            return Err(FleetError::Duplicate {
                fleet: fleet.to_owned(),
                machine: machine.to_owned(),
                first,
            });
        }
        // A machine that found its link holds its name from now, and so does one that only
        // listens (the fleet comes to it; peers that do are checked by [`Self::claim`]). One
        // whose connect endpoints nobody answered yet could not ask: it claims its name when
        // the link comes up, and until then publishes nothing and takes no command.
        let since_us = (checked || !reachable).then(crate::operator::unix_time_us);
        let token = session
            .liveliness()
            .declare_token(keys.presence())
            .wait()
            .map_err(declare_err("liveliness token", &keys.presence()))?;
        let status = session
            .declare_publisher(keys.status())
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(declare_err("publisher", &keys.status()))?;
        let events = session
            .declare_publisher(keys.events())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(declare_err("publisher", &keys.events()))?;
        let vda = session
            .declare_publisher(keys.vda5050_state())
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(declare_err("publisher", &keys.vda5050_state()))?;
        let info_doc = Arc::new(Mutex::new(serde_json::json!({
            "schema": 1,
            "fleet": fleet,
            "machine": machine,
            "software": { "name": "drivebus", "version": env!("CARGO_PKG_VERSION") },
            "zenoh_id": session.zid().to_string(),
            "pid": std::process::id(),
            "host": host_name(),
            "started": super::status::iso8601_utc(crate::operator::unix_time_us()),
            "on_fleet_since_us": since_us,
        })));
        let info = {
            let doc = Arc::clone(&info_doc);
            let key = keys.info();
            session
                .declare_queryable(keys.info())
                .callback(move |query| {
                    let text = doc
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .to_string();
                    if let Err(e) = query.reply(key.as_str(), text).wait() {
                        tracing::warn!("fleet: info reply failed: {e}");
                    }
                })
                .wait()
                .map_err(declare_err("queryable", &keys.info()))?
        };
        Ok(Self {
            session,
            keys,
            _token: token,
            status,
            events,
            vda,
            _info: info,
            info_doc,
            operator: None,
            header_id: 0,
            on_fleet: Arc::new(AtomicBool::new(since_us.is_some())),
            on_fleet_since_us: since_us,
        })
    }

    /// Whether the machine holds its name on the fleet (publishes, takes commands).
    pub fn on_fleet(&self) -> bool {
        self.on_fleet.load(Ordering::Relaxed)
    }

    /// With the link up, ask the fleet who else answers to this machine's name; call it when
    /// the link comes up (a machine that joined without it, or a link back after a
    /// partition). `Ok(None)`: the name is this machine's (it now publishes and takes
    /// commands). `Ok(Some(first))`: another machine of the name keeps it (`first` says which:
    /// the one that took the name earlier, or, when neither had, the lower Zenoh id); this one
    /// must leave the fleet (drop it), and the other is never stopped or disturbed.
    pub fn claim(&mut self) -> Result<Option<String>, FleetError> {
        let own = self.session.zid().to_string();
        let replies = self
            .session
            .get(self.keys.info())
            .target(QueryTarget::All)
            .timeout(QUERY_TIMEOUT)
            .wait()
            .map_err(|e| FleetError::Io {
                what: "info query",
                key: self.keys.info(),
                reason: e.to_string(),
            })?;
        let mine = (self.on_fleet_since_us.unwrap_or(u64::MAX), own.clone());
        let mut first = None;
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else { continue };
            let Ok(v) = serde_json::from_slice::<serde_json::Value>(&sample.payload().to_bytes())
            else {
                continue;
            };
            let Some(zid) = v["zenoh_id"].as_str().filter(|z| *z != own) else {
                continue;
            };
            let theirs = (
                v["on_fleet_since_us"].as_u64().unwrap_or(u64::MAX),
                zid.to_owned(),
            );
            if theirs < mine && first.is_none() {
                first = Some(describe(&v));
            }
        }
        if first.is_none() && self.on_fleet_since_us.is_none() {
            let now_us = crate::operator::unix_time_us();
            self.on_fleet_since_us = Some(now_us);
            self.extend_info(serde_json::json!({ "on_fleet_since_us": now_us }));
            self.on_fleet.store(true, Ordering::Relaxed);
        }
        Ok(first)
    }

    /// The machine's keys.
    pub fn keys(&self) -> &MachineKeys {
        &self.keys
    }

    /// The session (for a test or a tool that queries beside the machine).
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Whether the fleet link is up now (a peer or a router connected).
    pub fn link_up(&self) -> bool {
        connected(&self.session)
    }

    /// Add `fields` (an object: config summary, bring-up, drives) to the info document.
    pub fn extend_info(&self, fields: serde_json::Value) {
        let mut doc = self.info_doc.lock().unwrap_or_else(PoisonError::into_inner);
        if let (Some(doc), serde_json::Value::Object(fields)) = (doc.as_object_mut(), fields) {
            doc.extend(fields);
        }
    }

    /// Take commands from `.../operator` into `inlet` (the gate and mailbox the UDP link feeds
    /// too), verified with the key derived from `key` for this machine: a datagram signed for
    /// another machine is forged here.
    pub fn attach_operator(
        &mut self,
        inlet: Arc<OperatorInlet>,
        key: &LinkKey,
    ) -> Result<(), FleetError> {
        let derived = key
            .derive(&self.keys.key_context())
            .ok_or_else(|| FleetError::DerivedKey(self.keys.presence()))?;
        inlet.set_fleet_key(derived);
        let on_fleet = Arc::clone(&self.on_fleet);
        let sub = self
            .session
            .declare_subscriber(self.keys.operator())
            .callback(move |sample| {
                if !on_fleet.load(Ordering::Relaxed) {
                    // Not this machine's name (yet): the commands are another's.
                    return;
                }
                let payload = sample.payload().to_bytes();
                // The rate limit's source: the operator id the datagram names (bytes 6..8),
                // read before the HMAC only to pick a bucket, which only authenticated
                // datagrams spend.
                let operator = match payload.get(6..8) {
                    Some(&[lo, hi]) if payload.len() == DATAGRAM_LEN => {
                        u16::from_le_bytes([lo, hi])
                    }
                    _ => 0,
                };
                // Counted (and logged sparsely) by the inlet.
                let _ = inlet.deliver_now(&payload, SourceId::Fleet(operator));
            })
            .wait()
            .map_err(declare_err("subscriber", &self.keys.operator()))?;
        self.operator = Some(sub);
        Ok(())
    }

    /// Publish `status` and its VDA 5050 view (best effort: a congested link drops them);
    /// nothing while the machine is not on the fleet.
    pub fn publish_status(&mut self, status: &FleetStatus) -> Result<(), FleetError> {
        if !self.on_fleet() {
            return Ok(());
        }
        let io = |what: &'static str, key: String| {
            move |e: zenoh::Error| FleetError::Io {
                what,
                key,
                reason: e.to_string(),
            }
        };
        let text = serde_json::to_string(status).unwrap_or_default();
        self.status
            .put(text)
            .wait()
            .map_err(io("status put", self.keys.status()))?;
        self.header_id = self.header_id.wrapping_add(1);
        let vda = vda5050_state(status, self.header_id).to_string();
        self.vda
            .put(vda)
            .wait()
            .map_err(io("VDA 5050 state put", self.keys.vda5050_state()))
    }

    /// Publish `event` (reliably: the publisher blocks rather than drops); nothing while the
    /// machine is not on the fleet.
    pub fn publish_event(&self, event: &FleetEvent) -> Result<(), FleetError> {
        if !self.on_fleet() {
            return Ok(());
        }
        let text = serde_json::to_string(event).unwrap_or_default();
        self.events.put(text).wait().map_err(|e| FleetError::Io {
            what: "event put",
            key: self.keys.events(),
            reason: e.to_string(),
        })
    }
}

/// This host's name (`/etc/hostname`, else `unknown`).
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|_| "unknown".to_owned())
}
