//! The examples step: every `examples/*.rs` of the library crates run against the mocks.
//!
//! `cargo test --workspace` has already built them (cargo builds examples with the tests), so
//! the step's `cargo build --workspace --examples` is only a freshness check; each binary then
//! runs with the hardware variables removed (so it takes its mocks), bounded, from the
//! workspace root, its output shown.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crate::XtaskError;
use crate::process::run;

/// The crates whose examples run, by folder.
pub const CRATES: &[&str] = &["drivers", "runtime"];

/// Variables that point an example at hardware; removed so that it runs on its mocks.
pub const HARDWARE_VARS: &[&str] = &[
    "DRIVEBUS_IFACE",
    "DRIVEBUS_PORT",
    "DRIVEBUS_HARDWARE",
    "DRIVEBUS_NODE",
    "DRIVEBUS_AXIS",
    "DRIVEBUS_DIALECT",
    "DRIVEBUS_STATION",
    "DRIVEBUS_BAUD",
];

/// The longest an example may run (they take a few seconds on the mocks).
const EXAMPLE_LIMIT: Duration = Duration::from_secs(120);

/// One example's outcome.
#[derive(Debug)]
pub struct ExampleRun {
    /// The example's name.
    pub name: String,
    /// Wall-clock time it took.
    pub took: Duration,
    /// `Err` with why it failed.
    pub result: Result<(), XtaskError>,
}

/// The example names of `crate_dir/examples/*.rs`, sorted.
pub fn example_names(crate_dir: &Path) -> Result<Vec<String>, XtaskError> {
    let dir = crate_dir.join("examples");
    let entries = std::fs::read_dir(&dir)
        .map_err(|e| XtaskError::io(format!("listing {}", dir.display()), e))?;
    let mut names: Vec<String> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .filter_map(|p| p.file_stem().and_then(|s| s.to_str()).map(str::to_owned))
        .collect();
    names.sort();
    Ok(names)
}

/// Build the examples (a no-op after `cargo test --workspace`) and run each one.
pub fn run_all(cargo: &str, root: &Path, target: &Path) -> Result<Vec<ExampleRun>, XtaskError> {
    crate::cargo_step(
        cargo,
        root,
        &["build", "--locked", "--workspace", "--examples"],
    )?;
    let mut runs = Vec::new();
    for dir in CRATES {
        for name in example_names(&root.join(dir))? {
            let binary: PathBuf = target.join("debug").join("examples").join(&name);
            let mut cmd = Command::new(&binary);
            cmd.current_dir(root);
            for var in HARDWARE_VARS {
                cmd.env_remove(var);
            }
            let start = Instant::now();
            eprintln!("xtask: example {name}");
            let result = run(&mut cmd, EXAMPLE_LIMIT, &format!("example {name}"));
            runs.push(ExampleRun {
                name,
                took: start.elapsed(),
                result,
            });
        }
    }
    Ok(runs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_examples_of_both_crates_are_found() {
        let root = crate::workspace_root();
        let drivers = example_names(&root.join("drivers")).expect("drivers/examples");
        for name in [
            "mock_in_your_tests",
            "mrj4_status",
            "odrive_ascii_axis",
            "odrive_can_axis",
        ] {
            assert!(drivers.iter().any(|n| n == name), "{name} in {drivers:?}");
        }
        let runtime = example_names(&root.join("runtime")).expect("runtime/examples");
        assert_eq!(runtime, vec!["machine_from_config"]);
    }
}
