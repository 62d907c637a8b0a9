//! End to end: `drivebus ident` on the simulated machine (simulated time) with `--sim-config`:
//! the JSON schema and the report files; an excitation over a configured limit refused before
//! anything is brought up, naming the limit, with exit 2.

mod cli_support;

use cli_support::{assert_one_error_line, run, scratch};

/// The built-in simulated machine's config in a scratch file for `--sim-config`.
fn sim_config(name: &str) -> String {
    let dir = scratch(name);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    let path = dir.join("sim.toml");
    std::fs::write(&path, drivebus_runtime::forklift::BUILTIN_CONFIG_TOML)
        .expect("write the sim config");
    path.to_string_lossy().into_owned()
}

#[test]
fn ident_lift_sim_config_json_is_the_schema_and_the_report_has_plots_and_the_snippet() {
    let config = sim_config("ident_lift_json");
    let report = scratch("ident_lift_json/report");
    let _ = std::fs::remove_dir_all(&report);
    let out = run(&[
        "ident",
        "lift",
        "--sim-config",
        &config,
        "--json",
        "--report",
        &report.to_string_lossy(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let json: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("one JSON document on stdout");
    let top = json.as_object().expect("an object");
    assert_eq!(top.len(), 3, "{json}");
    assert_eq!(json["schema"], 1);
    assert_eq!(json["kind"], "lift");
    let carriers = json["carriers"].as_array().expect("carriers");
    assert_eq!(carriers.len(), 2);
    for c in carriers {
        let c = c.as_object().expect("a carrier");
        let keys: Vec<&str> = c.keys().map(String::as_str).collect();
        assert_eq!(keys, ["b_n", "fit_pct", "j_n"], "exactly these keys");
        for key in ["j_n", "b_n"] {
            let v = c[key].as_f64().expect(key);
            assert!(v.is_finite() && v > 0.0, "{key} = {v}");
        }
    }
    // The session ran through the machine: bring-up, then the runner's shutdown.
    assert!(stderr.contains("bring-up: axis node 0"), "{stderr}");
    assert!(stderr.contains("servo off for 2 amplifiers"), "{stderr}");
    assert!(
        stderr.contains("run ") && stderr.contains("analysis "),
        "{stderr}"
    );
    for file in [
        "bode_lift_master.svg",
        "bode_lift_slave.svg",
        "ident.txt",
        "ident.json",
        "nominal.toml",
    ] {
        let path = report.join(file);
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!(!text.is_empty(), "{file} is empty");
    }
    let snippet = std::fs::read_to_string(report.join("nominal.toml")).expect("snippet");
    let value: toml::Value = toml::from_str(&snippet).expect("the snippet is TOML");
    let lift = &value["gains"]["lift"];
    assert!(
        lift["nominal_inertia"].as_float().is_some_and(|x| x > 0.0),
        "{snippet}"
    );
    assert!(
        lift["nominal_damping"].as_float().is_some_and(|x| x > 0.0),
        "{snippet}"
    );
    let svg = std::fs::read_to_string(report.join("bode_lift_master.svg")).expect("svg");
    for text in [
        "measured",
        "fitted P(s)",
        "frequency (Hz)",
        "magnitude (dB)",
        "phase (deg)",
    ] {
        assert!(svg.contains(text), "{text}: {svg}");
    }
}

#[test]
fn an_excitation_over_a_limit_is_refused_before_anything_moves() {
    let config = sim_config("ident_refused");
    // 10.5 V is over the built-in machine's gains.lift.command_limit_v = 10 V.
    let out = run(&[
        "ident",
        "lift",
        "--sim-config",
        &config,
        "--amplitude",
        "10.5",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert_one_error_line(
        &out,
        &[
            "refused before anything moves",
            "gains.lift.command_limit_v",
        ],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("bring-up"),
        "nothing was brought up: {stderr}"
    );
    // The wheels: 1.2 N m would spin them past limits.max_speed_m_s.
    let out = run(&["ident", "wheel", "--amplitude", "1.2", "--json"]);
    assert_eq!(out.status.code(), Some(2));
    assert_one_error_line(&out, &["wheel speed", "limits.max_speed_m_s"]);
    assert!(out.stdout.is_empty());
    // On hardware too: the config's limits are checked before any device is opened.
    let example = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/forklift.toml");
    let out = run(&["ident", "lift", "--config", example, "--amplitude", "20"]);
    assert_eq!(out.status.code(), Some(2));
    assert_one_error_line(&out, &["21.5", "gains.lift.command_limit_v = 10"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("CAN interface"),
        "no device opened: {stderr}"
    );
    // A lift-only setting for the wheels is bad usage.
    let out = run(&["ident", "wheel", "--offset-mm", "40"]);
    assert_eq!(out.status.code(), Some(2));
    assert_one_error_line(&out, &["--offset-mm"]);
}
