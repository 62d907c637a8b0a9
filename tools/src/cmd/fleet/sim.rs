//! `drivebus fleet sim --machines N`: N complete simulated forklifts on this host, each its own
//! `drivebus run` process (its own plant, runner, operator link and Zenoh session), joined to
//! the fleet through `--zenoh-connect` (by default through a router this command opens on
//! `--listen`).

use std::io::Write;
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use clap::Args;
use drivebus_runtime::forklift::BUILTIN_CONFIG_TOML;
use drivebus_runtime::forklift::runner::install_sigint;

use crate::cmd::output::{emit, note};
use crate::error::ToolError;

/// The most machines one host runs.
pub const MAX_MACHINES: u32 = 1000;

/// Arguments of `drivebus fleet sim`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  drivebus fleet sim --machines 20 --listen tcp/127.0.0.1:7447 --loop-hz 250\n  \
drivebus fleet watch --zenoh tcp/127.0.0.1:7447"
)]
pub struct SimArgs {
    /// How many machines.
    #[arg(long, default_value_t = 3)]
    pub machines: u32,
    /// Open a fleet router on this endpoint and join the machines through it.
    #[arg(
        long,
        default_value = "tcp/127.0.0.1:7447",
        conflicts_with = "zenoh_connect"
    )]
    pub listen: String,
    /// Join the machines through this endpoint instead (a router running elsewhere).
    #[arg(long = "zenoh-connect", value_name = "ENDPOINT")]
    pub zenoh_connect: Option<String>,
    /// The fleet's name.
    #[arg(long, default_value = "default")]
    pub fleet: String,
    /// The machines' ids are PREFIX-001, PREFIX-002, ...
    #[arg(long, default_value = "sim")]
    pub prefix: String,
    /// The machines' loop rate, Hz (wheel and lift loops; the built-in machine runs 500 and
    /// 1000: many machines on a few cores need less).
    #[arg(long, default_value_t = 1000.0)]
    pub loop_hz: f64,
    /// The machines' plant physics period, ms (`drivebus run --plant-tick-ms`).
    #[arg(long, default_value_t = 4.0)]
    pub plant_tick_ms: f64,
    /// Run each machine's CAN bus monitor too (its status then measures the bus load; it
    /// polls every millisecond, about a third of a machine's CPU).
    #[arg(long)]
    pub bus_monitor: bool,
    /// Milliseconds between two machines' starts (their bring-up, not all at once).
    #[arg(long, default_value_t = 50)]
    pub start_interval_ms: u64,
    /// Fleet status documents per second per machine.
    #[arg(long, default_value_t = 10.0)]
    pub fleet_status_hz: f64,
    /// Seconds to run (until Ctrl-C by default).
    #[arg(long)]
    pub duration: Option<f64>,
}

/// The simulated machines' config: the built-in machine at `loop_hz`, its liveness limits
/// widened (N machines share the host's cores: a stall of a few hundred ms must not stop one).
fn sim_config(loop_hz: f64) -> String {
    let text = BUILTIN_CONFIG_TOML.replacen(
        "\n[operator]\n",
        "\n[operator]\ndeadman_timeout_ms = 2000\n",
        1,
    );
    format!(
        "{text}\n[rates]\nwheel_loop_hz = {loop_hz:?}\nlift_loop_hz = {loop_hz:?}\n\
         [safety]\nstale_heartbeat_periods = 20\narm_timeout_ms = 5000\noverrun_fault_ms = 0\n\
         amplifier_alarm_bound_ms = 5000\n[mrj4.link]\nreply_start_timeout_ms = 1500\n"
    )
}

/// Make the machine `cmd` starts end with this process: the kernel sends it SIGKILL when the
/// thread that spawned it ends (PR_SET_PDEATHSIG), so a `fleet sim` killed outright (SIGKILL,
/// a crash) leaves no machine running. A parent already gone when the child gets here (the
/// death signal is set only after the fork) ends the child before it runs anything.
fn end_with_parent(cmd: &mut Command) {
    let parent = nix::unistd::getpid();
    // SAFETY: the closure runs in the forked child before exec and calls only prctl(2) and
    // getppid(2), which are async-signal-safe; it allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
            nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGKILL)
                .map_err(std::io::Error::from)?;
            if nix::unistd::getppid() != parent {
                // Not exec'd: the child ends (an error without allocation).
                return Err(nix::errno::Errno::ESRCH.into());
            }
            Ok(())
        });
    }
}

/// The children, killed when dropped (and by the kernel when this process dies:
/// [`end_with_parent`]).
struct Machines(Vec<Child>);

impl Drop for Machines {
    fn drop(&mut self) {
        for c in &mut self.0 {
            // SIGINT first would be politer; the machines are simulated.
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Run `drivebus fleet sim`.
pub fn run(args: &SimArgs) -> Result<(), ToolError> {
    if !(1..=MAX_MACHINES).contains(&args.machines) {
        return Err(ToolError::Usage(format!(
            "--machines must be 1..={MAX_MACHINES}, got {}",
            args.machines
        )));
    }
    if !(args.loop_hz.is_finite() && (250.0..=1000.0).contains(&args.loop_hz)) {
        return Err(ToolError::Usage(format!(
            "--loop-hz must be within 250 ..= 1000 (the lift loop's filters need it), got {}",
            args.loop_hz
        )));
    }
    drivebus_runtime::fleet::check_name("fleet", &args.fleet)
        .map_err(|e| ToolError::Usage(e.to_string()))?;
    drivebus_runtime::fleet::check_name("machine", &format!("{}-001", args.prefix))
        .map_err(|e| ToolError::Usage(format!("--prefix: {e}")))?;
    let (endpoint, _router) = match &args.zenoh_connect {
        Some(e) => (e.clone(), None),
        None => (
            args.listen.clone(),
            Some(super::router::open(
                std::slice::from_ref(&args.listen),
                &[],
            )?),
        ),
    };
    let dir = std::env::temp_dir().join(format!("drivebus-fleet-sim-{}", std::process::id()));
    let io = |what: String| move |source| ToolError::Io { what, source };
    std::fs::create_dir_all(&dir).map_err(io(format!("creating {}", dir.display())))?;
    let config = dir.join("sim.toml");
    std::fs::write(&config, sim_config(args.loop_hz))
        .map_err(io(format!("writing {}", config.display())))?;
    let exe = std::env::current_exe().map_err(io("finding the drivebus binary".into()))?;
    let mut machines = Machines(Vec::new());
    let mut out = String::new();
    for i in 1..=args.machines {
        let id = format!("{}-{i:03}", args.prefix);
        let mut cmd = Command::new(&exe);
        cmd.arg("run")
            .arg("--sim-config")
            .arg(&config)
            .args(["--mission", "none", "--duration"])
            .arg(format!(
                "{}",
                (args.duration.unwrap_or(86_400.0) + 30.0).clamp(1.0, 86_400.0)
            ))
            .args(["--status-hz", "1", "--fleet", &args.fleet, "--machine", &id])
            .args(["--zenoh-connect", &endpoint])
            .arg("--plant-tick-ms")
            .arg(format!("{}", args.plant_tick_ms))
            .arg("--fleet-status-hz")
            .arg(format!("{}", args.fleet_status_hz))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        if !args.bus_monitor {
            cmd.arg("--no-bus-monitor");
        }
        end_with_parent(&mut cmd);
        if i > 1 {
            // Pacing the starts (a bring-up each), not synchronisation.
            std::thread::sleep(Duration::from_millis(args.start_interval_ms));
        }
        let child = cmd.spawn().map_err(io(format!("starting machine {id}")))?;
        out.push_str(&format!("machine {id} pid {}\n", child.id()));
        machines.0.push(child);
    }
    out.push_str(&format!(
        "fleet {}: {} machine(s) joining through {endpoint}\n",
        args.fleet, args.machines
    ));
    emit(&out)?;
    let _ = std::io::stdout().flush();
    let stop = Arc::new(AtomicBool::new(false));
    if let Err(e) = install_sigint(Arc::clone(&stop)) {
        note!("drivebus: warning: Ctrl-C handler not installed ({e})");
    }
    let end = args
        .duration
        .map(|d| Instant::now() + Duration::from_secs_f64(d.clamp(0.0, 86_400.0)));
    let mut ended = vec![false; machines.0.len()];
    while !stop.load(Ordering::Relaxed) && end.is_none_or(|e| Instant::now() < e) {
        for (i, c) in machines.0.iter_mut().enumerate() {
            if let Ok(Some(status)) = c.try_wait()
                && !std::mem::replace(&mut ended[i], true)
            {
                note!(
                    "fleet sim: machine {}-{:03} ended: {status}",
                    args.prefix,
                    i + 1
                );
            }
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    drop(machines);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
