//! The UDP side of the operator link: a receiver thread feeding an [`OperatorInlet`] (its gate
//! and [`Mailbox`]), and the sender.
//!
//! The receiver runs beside the cycle on its own thread, taking datagrams in batches
//! ([`batch`]: `recvmmsg`, a short receive queue, the kernel's drop count) with a short read
//! timeout so it notices shutdown; the cycle only ever reads the mailbox, which never blocks.

pub mod batch;

use std::net::{IpAddr, Ipv4Addr, SocketAddr, ToSocketAddrs, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use thiserror::Error;

use super::datagram::{LeaseRequest, OperatorCommand, OperatorIntent};
use super::gate::{LinkCounts, OperatorGate};
use super::inlet::OperatorInlet;
use super::key::LinkKey;
use super::mailbox::Mailbox;
use super::signer::OperatorSigner;
use super::sources::SourceId;
use batch::BatchReceiver;

/// How often the receiver thread wakes to check for shutdown.
const POLL_INTERVAL: Duration = Duration::from_millis(50);

/// Failures of the operator link's sockets.
#[derive(Debug, Error)]
pub enum LinkError {
    /// The receiver could not bind its address.
    #[error("operator link: cannot bind {addr}: {source}")]
    Bind {
        /// The address.
        addr: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The target could not be resolved or connected.
    #[error("operator link: cannot reach {target}: {source}")]
    Connect {
        /// The target as given.
        target: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A datagram could not be sent.
    #[error("operator link: send to {target} failed: {source}")]
    Send {
        /// The target.
        target: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The receiver thread could not be started.
    #[error("operator link: cannot start the receiver thread: {0}")]
    Thread(std::io::Error),
}

/// The wall clock as UNIX time in microseconds (0 if the clock is before 1970).
pub fn unix_time_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_micros()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

/// The operator link receiver: a thread checking datagrams and publishing the newest valid one.
#[derive(Debug)]
pub struct OperatorReceiver {
    local_addr: SocketAddr,
    inlet: Arc<OperatorInlet>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl OperatorReceiver {
    /// Bind `bind` (e.g. `0.0.0.0:7700`, port 0 for any) and start the receiver thread, with a
    /// mailbox of its own.
    pub fn spawn(bind: &str, gate: OperatorGate) -> Result<Self, LinkError> {
        Self::spawn_into(bind, OperatorInlet::new(gate))
    }

    /// Bind `bind` and start the receiver thread feeding `inlet` (shared with the machine's
    /// other transports).
    pub fn spawn_into(bind: &str, inlet: Arc<OperatorInlet>) -> Result<Self, LinkError> {
        let bind_err = |source| LinkError::Bind {
            addr: bind.to_string(),
            source,
        };
        let socket = UdpSocket::bind(bind).map_err(bind_err)?;
        socket
            .set_read_timeout(Some(POLL_INTERVAL))
            .map_err(bind_err)?;
        let local_addr = socket.local_addr().map_err(bind_err)?;
        let setup = batch::configure(&socket);
        // The kernel reports twice the size asked for (its bookkeeping): less is a cap.
        if setup.receive_buffer_bytes < batch::RECEIVE_BUFFER_BYTES {
            tracing::warn!(
                granted_bytes = setup.receive_buffer_bytes,
                wanted_bytes = batch::RECEIVE_BUFFER_BYTES,
                "operator link {local_addr}: receive buffer capped by net.core.rmem_max \
                 (fix: sysctl -w net.core.rmem_max={})",
                batch::RECEIVE_BUFFER_BYTES
            );
        }
        if !setup.drops_reported {
            tracing::warn!(
                "operator link {local_addr}: the kernel does not report its drops (SO_RXQ_OVFL)"
            );
        }
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (inlet, stop) = (Arc::clone(&inlet), Arc::clone(&stop));
            std::thread::Builder::new()
                .name("operator-link".into())
                .spawn(move || receive_loop(&socket, &inlet, &stop))
                .map_err(LinkError::Thread)?
        };
        Ok(Self {
            local_addr,
            inlet,
            stop,
            thread: Some(thread),
        })
    }

    /// The bound address (the real port when bound to port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// The mailbox the cycle reads the newest valid command from.
    pub fn mailbox(&self) -> Arc<Mailbox> {
        self.inlet.mailbox()
    }

    /// The inlet this receiver feeds (its gate and mailbox).
    pub fn inlet(&self) -> Arc<OperatorInlet> {
        Arc::clone(&self.inlet)
    }

    /// The newest valid command (shorthand for `mailbox().latest()`).
    pub fn latest(&self) -> Option<OperatorCommand> {
        self.inlet.mailbox().latest()
    }

    /// Accepted and dropped datagrams so far (of every transport into its inlet).
    pub fn counts(&self) -> LinkCounts {
        self.inlet.counts()
    }
}

impl Drop for OperatorReceiver {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            // The thread wakes within POLL_INTERVAL; a panic in it has nothing left to report.
            let _ = t.join();
        }
    }
}

fn receive_loop(socket: &UdpSocket, inlet: &OperatorInlet, stop: &AtomicBool) {
    let mut batch = BatchReceiver::new();
    let mut next_kernel_drop_log = 1u64;
    while !stop.load(Ordering::Relaxed) {
        // The clocks are read once per batch (all of it arrived within microseconds, far
        // below the timestamp window and the rate limit's resolution).
        let mut clock: Option<(f64, u64)> = None;
        let received = batch.receive(socket, |datagram, source| {
            let (now_s, now_unix_us) =
                *clock.get_or_insert_with(|| (inlet.now_s(), unix_time_us()));
            // A datagram without an IP source cannot come from a UDP/IP socket; it is still
            // checked (and so counted), charged to one placeholder source.
            let source = source.unwrap_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED));
            // Drops are counted and logged by the inlet.
            let _ = inlet.deliver(datagram, SourceId::Ip(source), now_s, now_unix_us);
        });
        if received.is_err() {
            continue; // timeout (shutdown check) or a transient error
        }
        inlet.note_kernel_drops(batch.kernel_drops());
        let c = inlet.counts();
        // Sparsely, as the gate's drops: each time the count passes the next power of two.
        if c.kernel_dropped >= next_kernel_drop_log {
            next_kernel_drop_log = c.kernel_dropped.saturating_add(1).next_power_of_two();
            tracing::warn!(
                kernel_dropped = c.kernel_dropped,
                "operator link: the kernel dropped datagrams (receive buffer full)"
            );
        }
    }
}

/// The operator's side: signs and sends datagrams to the machine.
#[derive(Debug)]
pub struct OperatorSender {
    socket: UdpSocket,
    target: String,
    signer: OperatorSigner,
}

impl OperatorSender {
    /// A sender to `target` (`HOST:PORT`), anonymous (version 1 datagrams).
    pub fn connect(target: &str, key: LinkKey) -> Result<Self, LinkError> {
        let connect_err = |source| LinkError::Connect {
            target: target.to_string(),
            source,
        };
        let addr = target
            .to_socket_addrs()
            .map_err(connect_err)?
            .next()
            .ok_or_else(|| {
                connect_err(std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "no address found",
                ))
            })?;
        let local = if addr.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        };
        let socket = UdpSocket::bind(local).map_err(connect_err)?;
        socket.connect(addr).map_err(connect_err)?;
        Ok(Self {
            socket,
            target: target.to_string(),
            signer: OperatorSigner::new(key, 0),
        })
    }

    /// Sign as operator `operator` from now on (version 2 datagrams; 0: anonymous).
    pub fn set_operator(&mut self, operator: u16) {
        self.signer.set_operator(operator);
    }

    /// Sign and send one datagram; returns its sequence number (see [`OperatorSigner::sign`]).
    pub fn send(&mut self, intent: &OperatorIntent) -> Result<u64, LinkError> {
        self.send_with(intent, LeaseRequest::None)
    }

    /// Sign and send one datagram asking `lease` of the control lease.
    pub fn send_with(
        &mut self,
        intent: &OperatorIntent,
        lease: LeaseRequest,
    ) -> Result<u64, LinkError> {
        let (seq, datagram) = self.signer.sign(intent, lease);
        self.send_raw(&datagram)?;
        Ok(seq)
    }

    /// Send raw bytes (tests and diagnostics: forged, replayed or malformed datagrams).
    pub fn send_raw(&self, bytes: &[u8]) -> Result<(), LinkError> {
        self.socket
            .send(bytes)
            .map(|_| ())
            .map_err(|source| LinkError::Send {
                target: self.target.clone(),
                source,
            })
    }

    /// The error pending on the socket, taken (e.g. `ConnectionRefused` when the target answered
    /// the last datagram with ICMP port unreachable, which the next send would report).
    pub fn take_error(&self) -> Option<std::io::Error> {
        self.socket.take_error().unwrap_or_else(Some)
    }
}
