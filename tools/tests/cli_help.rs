//! End to end: every `drivebus` command's `--help` ends with a runnable example.

mod cli_support;

use cli_support::run;

/// Every command and subcommand with its own arguments.
const COMMANDS: &[&[&str]] = &[
    &["run"],
    &["sim"],
    &["sim", "drive"],
    &["sim", "lift"],
    &["sim", "mrj4"],
    &["sim", "odrive"],
    &["decode"],
    &["dump"],
    &["mrj4"],
    &["teleop"],
    &["odrive"],
    &["scan"],
    &["bus-load"],
    &["replay"],
    &["bus"],
    &["bus", "serve"],
    &["monitor"],
];

#[test]
fn every_command_help_shows_an_example_of_itself() {
    for cmd in COMMANDS {
        let mut args = cmd.to_vec();
        args.push("--help");
        let out = run(&args);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{args:?}: {}", out.status);
        let example = text
            .split_once("\nExample:\n")
            .map(|(_, e)| e)
            .unwrap_or_else(|| panic!("drivebus {args:?} has no example:\n{text}"));
        // The first example line runs this very command.
        let first = example.lines().next().unwrap_or("").trim_start();
        let invocation = format!("drivebus {}", cmd.join(" "));
        assert!(
            first.starts_with(&invocation) || first.contains(&format!("| {invocation}")),
            "drivebus {args:?}: example {first:?} does not run `{invocation}`"
        );
    }
}

#[test]
fn the_top_level_help_lists_every_command() {
    let out = run(&["--help"]);
    let text = String::from_utf8_lossy(&out.stdout);
    for name in [
        "run", "sim", "decode", "dump", "mrj4", "teleop", "odrive", "scan", "bus-load", "replay",
        "bus", "monitor",
    ] {
        assert!(
            text.lines()
                .any(|l| l.trim_start().starts_with(&format!("{name} "))),
            "{name} missing from:\n{text}"
        );
    }
}
