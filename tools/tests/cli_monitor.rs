//! The live view through a terminal: `drivebus monitor` and `drivebus run --tui` run on a
//! pseudo-terminal this test holds the other side of; a vt100 parser keeps the screen the
//! program drew, the test checks what is on it (node ids, state names), resizes the terminal
//! below the view's minimum and back, presses keys and checks that q ends the program.
//! `monitor` watches a bus served by `drivebus bus serve` with `drivebus sim odrive` on it.
//! Every wait is bounded and fails showing the screen it waited on.

mod cli_support;

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsRawFd, OwnedFd};
use std::process::Stdio;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Instant;

use cli_support::{Killed, WAIT, bus_serve, drivebus, sim_odrive};
use nix::pty::{Winsize, openpty};

/// A program on a pseudo-terminal, and the screen it drew.
struct OnPty {
    child: Killed,
    keys: File,
    master: OwnedFd,
    output: mpsc::Receiver<Vec<u8>>,
    screen: vt100::Parser,
    ended: bool,
}

fn winsize(rows: u16, cols: u16) -> Winsize {
    Winsize {
        ws_row: rows,
        ws_col: cols,
        ws_xpixel: 0,
        ws_ypixel: 0,
    }
}

impl OnPty {
    /// `drivebus ARGS` on a new pseudo-terminal of `rows` x `cols`.
    fn spawn(args: &[&str], rows: u16, cols: u16) -> Self {
        let pty = openpty(Some(&winsize(rows, cols)), None).expect("openpty");
        let slave = |fd: &OwnedFd| Stdio::from(fd.try_clone().expect("dup the pty's slave"));
        let child = {
            let mut cmd = drivebus();
            cmd.args(args)
                .env("TERM", "xterm-256color")
                .stdin(slave(&pty.slave))
                .stdout(slave(&pty.slave))
                .stderr(slave(&pty.slave));
            cmd.spawn().expect("start drivebus on the pty")
            // `cmd` and `pty.slave` close here: the child holds the only slave ends, so the
            // master reads end when it exits.
        };
        drop(pty.slave);
        let mut reader = File::from(pty.master.try_clone().expect("dup the pty's master"));
        let (tx, output) = mpsc::channel();
        std::thread::spawn(move || {
            let mut buf = [0u8; 8192];
            // EIO once the child's side is closed.
            while let Ok(n @ 1..) = reader.read(&mut buf) {
                if tx.send(buf[..n].to_vec()).is_err() {
                    break;
                }
            }
        });
        Self {
            child: Killed(child),
            keys: File::from(pty.master.try_clone().expect("dup the pty's master")),
            master: pty.master,
            output,
            screen: vt100::Parser::new(rows, cols, 0),
            ended: false,
        }
    }

    fn contents(&self) -> String {
        self.screen.screen().contents()
    }

    /// Wait until the screen shows every one of `needles`, within [`WAIT`].
    fn wait_for(&mut self, needles: &[&str]) -> String {
        let deadline = Instant::now() + WAIT;
        loop {
            let text = self.contents();
            if needles.iter().all(|n| text.contains(n)) {
                return text;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            match self.output.recv_timeout(left) {
                Ok(bytes) => self.screen.process(&bytes),
                Err(RecvTimeoutError::Timeout) => panic!(
                    "{needles:?} not on the screen within {} s; the screen:\n{text}",
                    WAIT.as_secs()
                ),
                Err(RecvTimeoutError::Disconnected) => {
                    panic!("the program ended before the screen showed {needles:?}:\n{text}")
                }
            }
        }
    }

    /// Press `keys`.
    fn press(&mut self, keys: &str) {
        self.keys
            .write_all(keys.as_bytes())
            .expect("type on the pty");
    }

    /// Make the terminal `rows` x `cols` (the kernel tells the program; the screen follows).
    fn resize(&mut self, rows: u16, cols: u16) {
        let ws = winsize(rows, cols);
        // SAFETY: TIOCSWINSZ reads one `winsize` from the pointer, which lives across the call;
        // the descriptor is the pty's master, open for the life of `self`.
        let rc = unsafe { libc::ioctl(self.master.as_raw_fd(), libc::TIOCSWINSZ, &ws) };
        assert_eq!(rc, 0, "TIOCSWINSZ: {}", std::io::Error::last_os_error());
        self.screen.screen_mut().set_size(rows, cols);
    }

    /// Wait for the program to end within [`WAIT`] (its side of the pty closes), and return
    /// whether it succeeded, with the screen it left.
    fn wait_exit(&mut self) -> (bool, String) {
        let deadline = Instant::now() + WAIT;
        while !self.ended {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.output.recv_timeout(left) {
                Ok(bytes) => self.screen.process(&bytes),
                Err(RecvTimeoutError::Disconnected) => self.ended = true,
                Err(RecvTimeoutError::Timeout) => panic!(
                    "the program did not end within {} s; the screen:\n{}",
                    WAIT.as_secs(),
                    self.contents()
                ),
            }
        }
        let status = self.child.0.wait().expect("wait for drivebus");
        (status.success(), self.contents())
    }
}

#[test]
fn monitor_shows_the_nodes_of_a_served_bus_says_when_too_small_and_quits_on_q() {
    let (_serve, url, _serve_err) = bus_serve();
    let _sim = sim_odrive(&url, &["--nodes", "0,1", "--calibrated"]);
    let mut tty = OnPty::spawn(&["monitor", "--iface", &url], 30, 100);
    let screen = tty.wait_for(&["node 0", "node 1", "IDLE", "2 nodes", "velocity (rev/s)"]);
    assert!(screen.contains("drivebus monitor"), "{screen}");
    assert!(screen.contains("load "), "{screen}");
    // The keys choose the plotted signal: current (the monitor asks for Iq), then position.
    tty.press("c");
    tty.wait_for(&["current (A)"]);
    tty.press("p");
    tty.wait_for(&["position (rev)", "node 1"]);
    tty.resize(10, 40);
    tty.wait_for(&["terminal too small: 40x10", "at least 60x16"]);
    tty.resize(30, 100);
    tty.wait_for(&["node 0", "node 1", "IDLE"]);
    tty.press("q");
    let (ok, screen) = tty.wait_exit();
    assert!(ok, "monitor failed:\n{screen}");
}

#[test]
fn monitor_decides_the_dialect_from_the_traffic_and_shows_a_contradicted_one() {
    // 0.5 mock boards: decided by their heartbeats (byte 7 = 0x80), said in the title.
    let (_serve, url, _serve_err) = bus_serve();
    let _sim = sim_odrive(&url, &["--dialect", "0.5", "--nodes", "0"]);
    let mut tty = OnPty::spawn(&["monitor", "--iface", &url], 30, 100);
    let screen = tty.wait_for(&["ODrive 0.5", "node 0", "IDLE"]);
    assert!(!screen.contains("WARNING"), "{screen}");
    tty.press("q");
    let (ok, screen) = tty.wait_exit();
    assert!(ok, "monitor failed:\n{screen}");
    assert!(
        screen.contains("drivebus monitor: dialect 0.5, decided by frame"),
        "{screen}"
    );

    // 0.6 boards watched as 0.5: the view warns with the frame (their Address reply), and the
    // warning stays on the normal screen after q.
    let (_serve6, url6, _serve_err6) = bus_serve();
    let _sim6 = sim_odrive(&url6, &["--dialect", "0.6", "--nodes", "0"]);
    let mut tty = OnPty::spawn(&["monitor", "--iface", &url6, "--dialect", "0.5"], 30, 100);
    tty.wait_for(&["ODrive 0.5", "WARNING: decoding as 0.5 but frame"]);
    tty.press("q");
    let (ok, screen) = tty.wait_exit();
    assert!(ok, "monitor failed:\n{screen}");
    assert!(
        screen.contains("drivebus monitor: warning: decoding as 0.5 but frame"),
        "{screen}"
    );
}

#[test]
fn monitor_on_a_bus_nobody_serves_is_an_io_error_before_the_screen_changes() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port();
    let url = format!("socketcand://127.0.0.1:{port}/vcan0");
    let mut tty = OnPty::spawn(&["monitor", "--iface", &url], 30, 100);
    let screen = tty.wait_for(&["drivebus bus serve"]);
    let (ok, _) = tty.wait_exit();
    assert!(!ok, "{screen}");
    assert_eq!(
        tty.child.0.try_wait().ok().flatten().and_then(|s| s.code()),
        Some(3)
    );
}

#[test]
fn run_tui_shows_the_running_machine_and_q_stops_it_in_order() {
    let mut tty = OnPty::spawn(&["run", "--tui", "--duration", "120"], 30, 110);
    let screen = tty.wait_for(&["drivebus run", "machine", "running", "FL", "RR", "operator"]);
    assert!(screen.contains("velocity (rad/s)"), "{screen}");
    tty.press("p");
    tty.wait_for(&["position (mm)", "lift master"]);
    tty.press("q");
    let (ok, screen) = tty.wait_exit();
    assert!(ok, "run --tui failed:\n{screen}");
    // Back on the main screen: the report, with the shutdown the stop ran.
    assert!(screen.contains("shutdown: IDLE sent to 4 axes"), "{screen}");
}

#[test]
fn the_live_view_refuses_a_stdout_that_is_not_a_terminal_before_anything_runs() {
    for args in [
        &["monitor", "--iface", "socketcand://127.0.0.1:9/vcan0"][..],
        &["run", "--tui", "--duration", "1"][..],
    ] {
        let out = cli_support::run(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains("needs a terminal on stdout"),
            "{args:?}: {stderr}"
        );
        assert!(!stderr.contains("bring-up"), "{args:?}: {stderr}");
    }
}
