//! `cargo xtask`: test orchestration for drivebus.
//!
//! `cargo xtask test` first sets up what the suites need ([`setup`]: as root with apt it installs
//! the missing packages itself, saying so in one line; elsewhere it names the command, and under
//! `CI=true` fails), then runs, in order: `cargo fmt --all --check`, `cargo clippy --locked
//! --workspace --all-targets -- -D warnings`, `cargo doc --locked --no-deps --workspace` with
//! `RUSTDOCFLAGS=-D warnings`, `cargo test --locked --workspace` (the vcan tests are `#[ignore]`d
//! there), every example of the library crates on its mocks ([`examples`]), then the vcan suite
//! natively when the host kernel has vcan, else in a QEMU TCG guest booted from a Debian kernel (cached
//! in `target/vcan-guest/`, never installed on the host). It ends with how many vcan tests ran, passed
//! and failed, and where, and a closing line `vcan: N passed, M failed`. Under `CI=true` a vcan suite
//! that could not run is a failure; elsewhere it is skipped with one line saying why and what to
//! install. `DRIVEBUS_VCAN=native|guest` forces where it runs.
//!
//! `cargo xtask examples` runs only the examples step; `cargo xtask vcan` runs only the vcan suite; `cargo xtask bench-vcan` runs the `can_roundtrip` bench
//! in the guest. `cargo xtask guest-script FILE` boots the same guest and runs FILE (as root, in the host root);
//! it is how the committed candump fixture was recorded.
//!
//! `cargo xtask soak [--seconds 60] [--senders N] [--sources N] [--flood-cpus LIST|all] [--fifo-priority P]` floods the simulated machine's
//! operator link on loopback while an operator drives it, and prints what the operator kept
//! (see [`soak`]).

mod examples;
mod guest;
mod process;
mod setup;
mod soak;
mod vcan;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Duration;

use thiserror::Error;

/// Everything xtask can fail with.
#[derive(Debug, Error)]
pub enum XtaskError {
    /// An I/O operation failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// A command ran too long and was killed.
    #[error("{what} did not finish within {secs} s and was stopped")]
    Timeout {
        /// The command.
        what: String,
        /// The limit in seconds.
        secs: u64,
    },
    /// A command exited unsuccessfully.
    #[error("{what} failed ({status})")]
    Failed {
        /// The command.
        what: String,
        /// Its exit status.
        status: String,
    },
    /// The environment is missing something, with what to do.
    #[error("{0}")]
    Setup(String),
}

impl XtaskError {
    fn io(what: String, source: std::io::Error) -> Self {
        XtaskError::Io { what, source }
    }
}

/// One cargo step of `cargo xtask test`: its arguments and extra environment.
type CargoStep<'a> = (&'a [&'a str], &'a [(&'a str, &'a str)]);

/// A long limit for the cargo steps (a cold build on a 2-core machine).
const CARGO_LIMIT: Duration = Duration::from_secs(2400);

fn workspace_root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.ancestors()
        .nth(2)
        .map(Path::to_path_buf)
        .unwrap_or_else(|| here.to_path_buf())
}

fn target_dir(root: &Path) -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) => {
            let d = PathBuf::from(d);
            if d.is_absolute() { d } else { root.join(d) }
        }
        None => root.join("target"),
    }
}

fn cargo_step(cargo: &str, root: &Path, args: &[&str]) -> Result<(), XtaskError> {
    cargo_step_env(cargo, root, args, &[])
}

fn cargo_step_env(
    cargo: &str,
    root: &Path,
    args: &[&str],
    env: &[(&str, &str)],
) -> Result<(), XtaskError> {
    let vars: Vec<String> = env.iter().map(|(k, v)| format!("{k}={v} ")).collect();
    let what = format!("{}cargo {}", vars.concat(), args.join(" "));
    eprintln!("xtask: {what}");
    process::run(
        Command::new(cargo)
            .args(args)
            .envs(env.iter().copied())
            .current_dir(root),
        CARGO_LIMIT,
        &what,
    )
}

/// Where the vcan suite will run: in the guest unless forced native or the host has vcan.
fn vcan_in_guest() -> bool {
    match std::env::var("DRIVEBUS_VCAN").ok().as_deref() {
        Some("native") => false,
        Some("guest") => true,
        _ => !vcan::native_available(),
    }
}

/// The examples step: each example's outcome and time; failures are recorded.
fn examples_step(cargo: &str, root: &Path, target: &Path, failures: &mut Vec<String>) {
    let start = std::time::Instant::now();
    match examples::run_all(cargo, root, target) {
        Ok(runs) => {
            for r in &runs {
                match &r.result {
                    Ok(()) => println!(
                        "  example {:<22} ok ({:.1} s)",
                        r.name,
                        r.took.as_secs_f64()
                    ),
                    Err(e) => {
                        println!("  example {:<22} FAILED: {e}", r.name);
                        failures.push(format!("example {}", r.name));
                    }
                }
            }
            println!(
                "examples: {} ran in {:.1} s",
                runs.len(),
                start.elapsed().as_secs_f64()
            );
        }
        Err(e) => {
            eprintln!("xtask: FAILED: {e}");
            failures.push("examples (build)".to_owned());
        }
    }
}

/// The vcan suite step: run it, print per-binary results and where it ran; failures are recorded.
fn vcan_step(
    cargo: &str,
    root: &Path,
    target: &Path,
    ci: bool,
    failures: &mut Vec<String>,
) -> (usize, usize) {
    let forced = std::env::var("DRIVEBUS_VCAN").ok();
    match vcan::run_suite(cargo, root, target, forced.as_deref()) {
        Ok(vcan::Outcome::Ran { location, results }) => {
            let passed: usize = results.iter().map(|r| r.passed).sum();
            let failed: usize = results.iter().map(|r| r.failed).sum();
            println!(
                "vcan suite ({location}): {} tests ran in {} binaries",
                passed + failed,
                results.len()
            );
            for r in &results {
                let code = r
                    .exit_code
                    .map_or_else(|| "no exit code".to_owned(), |c| format!("exit {c}"));
                println!(
                    "  {:<24} {} passed, {} failed ({code})",
                    r.name, r.passed, r.failed
                );
                if r.failed > 0 {
                    for l in r
                        .output
                        .lines()
                        .rev()
                        .take(40)
                        .collect::<Vec<_>>()
                        .iter()
                        .rev()
                    {
                        println!("    | {l}");
                    }
                }
            }
            if failed > 0 {
                failures.push(format!("vcan suite ({location})"));
            }
            (passed, failed)
        }
        Ok(vcan::Outcome::Skipped(why)) => {
            if ci {
                println!("vcan suite could not run under CI=true (a failure, not a skip): {why}");
                failures.push("vcan suite (could not run)".to_owned());
            } else {
                println!("vcan suite skipped: {why}");
            }
            (0, 0)
        }
        Err(XtaskError::Setup(why)) if !ci => {
            println!("vcan suite skipped: {why}");
            (0, 0)
        }
        Err(e) => {
            println!("vcan suite could not run: {e}");
            failures.push("vcan suite (error)".to_owned());
            (0, 0)
        }
    }
}

fn test(ci: bool) -> ExitCode {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let root = workspace_root();
    let target = target_dir(&root);
    let mut failures: Vec<String> = Vec::new();
    let guest = vcan_in_guest();
    let kernel_cached = guest::Guest::new(target.join("vcan-guest"))
        .cached_kernel()
        .is_some();
    if let Err(e) = setup::ensure(ci, guest, kernel_cached) {
        // Under CI=true a missing package fails before anything runs.
        eprintln!("xtask: FAILED: {e}");
        println!("xtask: failed steps: setup");
        return ExitCode::FAILURE;
    }
    let steps: [CargoStep; 4] = [
        (&["fmt", "--all", "--check"], &[]),
        (
            &[
                "clippy",
                "--locked",
                "--workspace",
                "--all-targets",
                "--",
                "-D",
                "warnings",
            ],
            &[],
        ),
        (
            &["doc", "--locked", "--no-deps", "--workspace"],
            &[("RUSTDOCFLAGS", "-D warnings")],
        ),
        (&["test", "--locked", "--workspace"], &[]),
    ];
    for (step, env) in steps {
        if let Err(e) = cargo_step_env(&cargo, &root, step, env) {
            eprintln!("xtask: FAILED: {e}");
            failures.push(format!("cargo {}", step.join(" ")));
        }
    }
    examples_step(&cargo, &root, &target, &mut failures);

    let (passed, failed) = vcan_step(&cargo, &root, &target, ci, &mut failures);
    if !failures.is_empty() {
        println!("xtask: failed steps: {}", failures.join(", "));
    }
    println!("vcan: {passed} passed, {failed} failed");
    if failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let ci = std::env::var("CI").is_ok_and(|v| v == "true" || v == "1");
    match args.first().map(String::as_str) {
        Some("test") => test(ci),
        Some("vcan") => {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
            let root = workspace_root();
            let mut failures = Vec::new();
            let (passed, failed) = vcan_step(&cargo, &root, &target_dir(&root), ci, &mut failures);
            println!("vcan: {passed} passed, {failed} failed");
            if failures.is_empty() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Some("examples") => {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
            let root = workspace_root();
            let mut failures = Vec::new();
            examples_step(&cargo, &root, &target_dir(&root), &mut failures);
            if failures.is_empty() {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Some("bench-vcan") => {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
            let root = workspace_root();
            match vcan::bench_in_guest(&cargo, &root, &target_dir(&root)) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("xtask: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Some("guest-script") => {
            let Some(script) = args.get(1) else {
                eprintln!("usage: cargo xtask guest-script FILE");
                return ExitCode::from(2);
            };
            let root = workspace_root();
            match vcan::run_in_guest(&target_dir(&root), Path::new(script)) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("xtask: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Some("soak") => {
            let soak_args = match soak::SoakArgs::parse(&args[1..]) {
                Ok(a) => a,
                Err(e) => {
                    eprintln!("xtask soak: {e}");
                    eprintln!(
                        "usage: cargo xtask soak [--seconds 60] [--senders N] [--sources N] [--flood-cpus LIST|all] [--fifo-priority P]"
                    );
                    return ExitCode::from(2);
                }
            };
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
            let root = workspace_root();
            match soak::run(&cargo, &root, &target_dir(&root), &soak_args) {
                Ok(true) => ExitCode::SUCCESS,
                Ok(false) => ExitCode::FAILURE,
                Err(e) => {
                    eprintln!("xtask soak: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        _ => {
            eprintln!(
                "usage: cargo xtask test | examples | vcan | bench-vcan | guest-script FILE | soak [--seconds 60]"
            );
            ExitCode::from(2)
        }
    }
}
