//! The Zenoh session of a machine or of a control-room client: endpoints, scouting off, open.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use zenoh::{Config, Session, Wait};

use super::error::FleetError;

/// How to reach the fleet.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SessionSettings {
    /// Endpoints to connect to (`tcp/HOST:PORT`): a router or another peer.
    pub connect: Vec<String>,
    /// Endpoints to listen on (`tcp/HOST:PORT`).
    pub listen: Vec<String>,
    /// A Zenoh config file (Zenoh's own JSON5 format); `connect` and `listen` are added to it.
    pub config_file: Option<PathBuf>,
    /// The Zenoh mode of the session (a config file's mode wins).
    pub mode: SessionMode,
}

/// What a session is in the Zenoh network.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum SessionMode {
    /// A peer (a machine): talks to the peers and routers it reaches.
    #[default]
    Peer,
    /// A client (a control-room tool): everything goes through the router or peer it connects
    /// to.
    Client,
    /// A router: routes between the machines and control rooms connected to it (the way to
    /// many machines, docs/fleet.md).
    Router,
}

impl SessionMode {
    /// Zenoh's name of the mode.
    pub fn name(self) -> &'static str {
        match self {
            SessionMode::Peer => "peer",
            SessionMode::Client => "client",
            SessionMode::Router => "router",
        }
    }
}

fn setting(config: &mut Config, key: &str, value: String) -> Result<(), FleetError> {
    config
        .insert_json5(key, &value)
        .map_err(|e| FleetError::Setting {
            key: key.to_owned(),
            value,
            reason: e.to_string(),
        })
}

fn endpoints_json(endpoints: &[String]) -> String {
    serde_json::to_string(endpoints).unwrap_or_else(|_| "[]".to_owned())
}

impl SessionSettings {
    /// Whether any way to reach the fleet was given.
    pub fn is_set(&self) -> bool {
        !self.connect.is_empty() || !self.listen.is_empty() || self.config_file.is_some()
    }

    /// The Zenoh config: the file's (or the default peer config with multicast scouting off,
    /// listening nowhere unless asked), with the endpoints given.
    pub fn zenoh_config(&self) -> Result<Config, FleetError> {
        let mut config = match &self.config_file {
            Some(path) => Config::from_file(path).map_err(|e| FleetError::ConfigFile {
                path: path.clone(),
                reason: e.to_string(),
            })?,
            None => {
                let mut c = Config::default();
                // Only what is asked: no multicast discovery, no listener on every interface.
                setting(&mut c, "scouting/multicast/enabled", "false".into())?;
                setting(&mut c, "listen/endpoints", "[]".into())?;
                setting(&mut c, "mode", format!("{:?}", self.mode.name()))?;
                c
            }
        };
        if !self.connect.is_empty() {
            setting(
                &mut config,
                "connect/endpoints",
                endpoints_json(&self.connect),
            )?;
        }
        if !self.listen.is_empty() {
            setting(
                &mut config,
                "listen/endpoints",
                endpoints_json(&self.listen),
            )?;
        }
        Ok(config)
    }

    /// Open the session. A connect endpoint nobody answers is retried by Zenoh in the
    /// background (peer mode); a listen endpoint that cannot be bound fails here.
    pub fn open(&self) -> Result<Session, FleetError> {
        let config = self.zenoh_config()?;
        zenoh::open(config)
            .wait()
            .map_err(|e| FleetError::Open(e.to_string()))
    }
}

/// Whether `session` has a peer or a router now (the fleet link is up).
pub fn connected(session: &Session) -> bool {
    let info = session.info();
    info.peers_zid().wait().next().is_some() || info.routers_zid().wait().next().is_some()
}

/// Wait up to `timeout` for `session` to have a peer or a router; whether it has one.
pub fn wait_connected(session: &Session, timeout: Duration) -> bool {
    let deadline = Instant::now() + timeout;
    loop {
        if connected(session) {
            return true;
        }
        if Instant::now() >= deadline {
            return false;
        }
        // Polling the session's transports: Zenoh has no stable connection event.
        std::thread::sleep(Duration::from_millis(10));
    }
}
