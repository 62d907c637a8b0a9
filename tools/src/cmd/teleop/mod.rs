//! `drivebus teleop`: the operator's client, driving the forklift from the keyboard.
//!
//! It sends a signed datagram at a fixed rate (default 20 Hz) whether or not a key is pressed,
//! so the machine's deadman stays fed while the client runs. Keys change the commanded body
//! velocity and lift target in steps (terminals report presses, not releases).

mod keymap;
mod link;
mod screen;
mod script;
mod state;

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Args;
use drivebus_runtime::operator::LinkKey;

use crate::error::ToolError;

use keymap::{Key, action_for};
use link::{Link, refused};
use script::{ScriptStep, parse_script};
use state::{Flow, Steps, TeleopState};

/// Arguments of `drivebus teleop`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus teleop --target 192.168.1.50:7700 --key ~/.config/drivebus/operator.key\n  \
drivebus teleop --zenoh tcp/192.168.1.10:7447 --machine fork-1 --operator 7 --key operator.key\n\n\
Keys: W/Up A/Left S/Down D/Right move in steps, Z/C turn, X halt, R/F lift up/down,\n\
Space e-stop (latched), Enter reset + enable, Q quit."
)]
pub struct TeleopArgs {
    /// The machine's operator link, HOST:PORT (UDP).
    #[arg(long, required_unless_present = "machine", conflicts_with = "machine")]
    pub target: Option<String>,
    /// Over the fleet: the machine's id (with --zenoh ENDPOINT); the client takes the
    /// machine's control lease and shows its status.
    #[arg(long, requires = "zenoh_connect")]
    pub machine: Option<String>,
    /// The fleet's endpoint and name (with --machine).
    #[command(flatten)]
    pub fleet: crate::cmd::fleet::ConnectArgs,
    /// This operator's id, named in every datagram (version 2); 0 = anonymous (version 1,
    /// UDP only). Over the fleet the lease is held under this id.
    #[arg(long, default_value_t = 0)]
    pub operator: u16,
    /// The pre-shared key file (64 hex digits, mode 0600).
    #[arg(long)]
    pub key: PathBuf,
    /// Non-interactive: read key names from FILE (`-` = stdin), one per line (`wait N` sends N).
    #[arg(long)]
    pub script: Option<PathBuf>,
    /// Datagrams per second.
    #[arg(long, default_value_t = 20.0)]
    pub rate_hz: f64,
    /// Speed change per key press, m/s.
    #[arg(long, default_value_t = 0.05)]
    pub speed_step_m_s: f64,
    /// Yaw-rate change per key press, rad/s.
    #[arg(long, default_value_t = 0.1)]
    pub yaw_step_rad_s: f64,
    /// Lift target change per key press, mm.
    #[arg(long, default_value_t = 5.0)]
    pub lift_step_mm: f64,
    /// Largest speed sent, m/s (docs/control.md §2: 0.69 m/s operating limit).
    #[arg(long, default_value_t = 0.69)]
    pub max_speed_m_s: f64,
    /// Largest yaw rate sent, rad/s.
    #[arg(long, default_value_t = 1.0)]
    pub max_yaw_rate_rad_s: f64,
    /// Highest lift target, mm (HR200 stroke).
    #[arg(long, default_value_t = 100.0)]
    pub lift_max_mm: f64,
}

fn positive(name: &str, v: f64) -> Result<f64, ToolError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ToolError::Usage(format!(
            "--{name} {v}: must be a positive number"
        )))
    }
}

/// Run the client.
pub fn run(args: TeleopArgs) -> Result<(), ToolError> {
    let rate_hz = positive("rate-hz", args.rate_hz)?;
    let steps = Steps {
        speed_m_s: positive("speed-step-m-s", args.speed_step_m_s)?,
        yaw_rad_s: positive("yaw-step-rad-s", args.yaw_step_rad_s)?,
        lift_mm: positive("lift-step-mm", args.lift_step_mm)?,
        max_speed_m_s: positive("max-speed-m-s", args.max_speed_m_s)?,
        max_yaw_rad_s: positive("max-yaw-rate-rad-s", args.max_yaw_rate_rad_s)?,
        lift_max_mm: positive("lift-max-mm", args.lift_max_mm)?,
    };
    if !(MIN_RATE_HZ..=MAX_RATE_HZ).contains(&rate_hz) {
        return Err(ToolError::Usage(format!(
            "--rate-hz {rate_hz}: must be between {MIN_RATE_HZ} and {MAX_RATE_HZ}"
        )));
    }
    let key = LinkKey::load_file(&args.key)?;
    let (link, target) = match (&args.target, &args.machine) {
        (Some(target), _) => (Link::udp(target, key, args.operator)?, target.clone()),
        (None, Some(machine)) => {
            let operator = if args.operator == 0 { 1 } else { args.operator };
            let link = Link::fleet(&args.fleet, machine, &key, operator)?;
            (
                link,
                format!(
                    "{machine} over the fleet {} (operator {operator})",
                    args.fleet.fleet
                ),
            )
        }
        (None, None) => {
            return Err(ToolError::Usage(
                "give --target HOST:PORT or --zenoh ENDPOINT --machine ID".into(),
            ));
        }
    };
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let state = TeleopState::new(steps, 0.0);
    let mut client = Client {
        link,
        target,
        state,
        period,
        next: Instant::now(),
    };
    match &args.script {
        Some(path) => {
            let text = if path.as_os_str() == "-" {
                std::io::read_to_string(std::io::stdin())
            } else {
                std::fs::read_to_string(path)
            }
            .map_err(|source| ToolError::Io {
                what: format!("script {}", path.display()),
                source,
            })?;
            let script = parse_script(&text).map_err(|e| ToolError::Usage(e.to_string()))?;
            client.run_script(&script)
        }
        None => client.run_interactive(),
    }
}

/// The slowest and fastest send rates, Hz.
const MIN_RATE_HZ: f64 = 0.1;
/// See [`MIN_RATE_HZ`].
const MAX_RATE_HZ: f64 = 10_000.0;

/// The error of a target that refused datagrams: nothing listens on its UDP port.
fn unreachable(target: &str, refused: u64, sent: u64) -> ToolError {
    ToolError::Device(format!(
        "teleop: {target} is unreachable: it refused {refused} of the {sent} datagrams sent (ICMP \
         port unreachable: nothing listens on that UDP port); fix: start `drivebus run` there, or \
         give --target the address its operator link binds ([operator] bind)"
    ))
}

/// The sender, the state and the send clock.
struct Client {
    link: Link,
    target: String,
    state: TeleopState,
    period: Duration,
    next: Instant,
}

impl Client {
    /// Wait for the next send instant, then send the current intent.
    fn tick(&mut self) {
        let now = Instant::now();
        if self.next > now {
            std::thread::sleep(self.next - now);
        }
        self.next += self.period;
        self.send_now();
    }

    /// Send the current intent. A connected UDP socket reports an ICMP port unreachable of an
    /// earlier datagram as `ECONNREFUSED` on a later send: that is counted as a refusal.
    fn send_now(&mut self) {
        self.send_intent(false);
    }

    /// Send the current intent as the last datagram (over the fleet: releasing the lease).
    fn send_last(&mut self) {
        self.send_intent(true);
    }

    fn send_intent(&mut self, last: bool) {
        let intent = self.state.next_intent();
        let sent = if last {
            self.link.send_last(&intent)
        } else {
            self.link.send(&intent)
        };
        self.state.machine_status = self.link.machine_status();
        match sent {
            Ok(seq) => {
                self.state.sent += 1;
                self.state.sent_since_refusal += 1;
                self.state.last_seq = seq;
                self.state.last_error = None;
            }
            Err(e) => {
                if refused(&e) {
                    self.state.refused += 1;
                    self.state.sent_since_refusal = 0;
                }
                self.state.last_error = Some(e.to_string());
            }
        }
    }

    /// A refusal still pending on the socket (for the last datagram sent).
    fn note_pending_refusal(&mut self) {
        if self.link.take_refusal() {
            self.state.refused += 1;
            self.state.sent_since_refusal = 0;
        }
    }

    fn run_script(&mut self, script: &[ScriptStep]) -> Result<(), ToolError> {
        let mut out = std::io::stdout().lock();
        for step in script {
            match *step {
                ScriptStep::Press(key) => {
                    let flow = action_for(key).map_or(Flow::Continue, |a| self.state.apply(a));
                    if flow == Flow::Quit {
                        self.send_last();
                        break;
                    }
                    self.tick();
                }
                ScriptStep::Wait(n) => {
                    for _ in 0..n {
                        self.tick();
                        if self.state.refused > 0 {
                            break;
                        }
                    }
                }
            }
            // stdout closed (e.g. piped into `head`): keep driving, stop printing.
            let _ = writeln!(out, "{}", screen::status_line(&self.state));
            if self.state.refused > 0 {
                // Nothing listens there: driving on would only repeat it.
                break;
            }
        }
        self.note_pending_refusal();
        if self.state.refused > 0 {
            return Err(unreachable(
                &self.target,
                self.state.refused,
                self.state.sent,
            ));
        }
        match &self.state.last_error {
            Some(e) => Err(ToolError::Device(format!("teleop: last send failed: {e}"))),
            None => Ok(()),
        }
    }

    fn run_interactive(&mut self) -> Result<(), ToolError> {
        let target = self.target.clone();
        let result = self.drive_interactive(&target);
        self.note_pending_refusal();
        match result {
            // Refused until the end (a machine that came up later is not an error).
            Ok(()) if self.state.unreachable() => {
                Err(unreachable(&target, self.state.refused, self.state.sent))
            }
            other => other,
        }
    }

    fn drive_interactive(&mut self, target: &str) -> Result<(), ToolError> {
        use crossterm::event::{self, Event, KeyEventKind};
        let term_err = |source| ToolError::Io {
            what: "terminal (not a terminal? use --script FILE)".into(),
            source,
        };
        let _raw = RawMode::enter().map_err(term_err)?;
        let mut out = std::io::stdout();
        self.send_now();
        self.next = Instant::now() + self.period;
        draw(&mut out, &self.state, target).map_err(term_err)?;
        loop {
            let wait = self.next.saturating_duration_since(Instant::now());
            if event::poll(wait).map_err(term_err)? {
                if let Event::Key(k) = event::read().map_err(term_err)?
                    && k.kind != KeyEventKind::Release
                    && let Some(action) = from_crossterm(k).and_then(action_for)
                    && self.state.apply(action) == Flow::Quit
                {
                    self.send_last(); // a last datagram at standstill
                    return Ok(());
                }
                draw(&mut out, &self.state, target).map_err(term_err)?;
            }
            // Send on time even while keys keep arriving (auto-repeat).
            let now = Instant::now();
            if now >= self.next {
                self.next = (self.next + self.period).max(now);
                self.send_now();
                draw(&mut out, &self.state, target).map_err(term_err)?;
            }
        }
    }
}

/// The client's key from a crossterm key event.
fn from_crossterm(k: crossterm::event::KeyEvent) -> Option<Key> {
    use crossterm::event::{KeyCode, KeyModifiers};
    Some(match k.code {
        KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => Key::CtrlC,
        KeyCode::Up => Key::Up,
        KeyCode::Down => Key::Down,
        KeyCode::Left => Key::Left,
        KeyCode::Right => Key::Right,
        KeyCode::Enter => Key::Enter,
        KeyCode::Esc => Key::Esc,
        KeyCode::Char(' ') => Key::Space,
        KeyCode::Char(c) => Key::Char(c),
        _ => return None,
    })
}

fn draw(out: &mut std::io::Stdout, state: &TeleopState, target: &str) -> std::io::Result<()> {
    use crossterm::{cursor, execute, terminal};
    execute!(
        out,
        terminal::Clear(terminal::ClearType::All),
        cursor::MoveTo(0, 0)
    )?;
    // raw mode: lines need an explicit carriage return
    write!(out, "{}\r\n", screen::render(state, target).join("\r\n"))?;
    out.flush()
}

/// Raw terminal mode for as long as this lives.
struct RawMode;

impl RawMode {
    fn enter() -> std::io::Result<Self> {
        crossterm::terminal::enable_raw_mode()?;
        Ok(Self)
    }
}

impl Drop for RawMode {
    fn drop(&mut self) {
        // Best effort: the terminal is being handed back.
        let _ = crossterm::terminal::disable_raw_mode();
    }
}
