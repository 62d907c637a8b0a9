//! What the test suites need from the host, found before they run: the programs of the vcan
//! suite (natively `ip` and `candump`; in the QEMU guest also `qemu-system-x86_64`, a static
//! busybox, `cpio`), and python-can, the client `tools/tests/cli_socketcand.rs` joins
//! `drivebus bus serve` with.
//!
//! As root on a host with apt, what is missing is installed (`apt-get`, then `pip` for
//! python-can), said in one line, every command bounded; elsewhere the exact command is named,
//! and under `CI=true` that is a failure before any test runs.

use std::process::{Command, Stdio};
use std::time::Duration;

use crate::XtaskError;
use crate::guest::missing_programs;
use crate::process::{on_path, output, run};

/// Limit of `apt-get update` (a hung mirror must not eat the CI time limit).
const APT_UPDATE_LIMIT: Duration = Duration::from_secs(600);
/// Limit of one `apt-get install` or `pip install`.
const INSTALL_LIMIT: Duration = Duration::from_secs(900);
/// Limit of a `python3 -c "import ..."` probe.
const PROBE_LIMIT: Duration = Duration::from_secs(30);

/// The Python package of the python-can peer and the module it is imported as.
const PYTHON_CAN: (&str, &str) = ("python-can", "can");

/// The Debian/Ubuntu package that brings a program the suites need (the names of
/// [`missing_programs`]).
pub fn apt_package(program: &str) -> Option<&'static str> {
    Some(match program {
        "qemu-system-x86_64" => "qemu-system-x86",
        "busybox (static)" => "busybox-static",
        "cpio" => "cpio",
        "gzip" => "gzip",
        "ip" => "iproute2",
        "candump" => "can-utils",
        "dpkg" => "dpkg",
        "apt-get" | "apt-cache" => "apt",
        "python3" => "python3",
        "pip" => "python3-pip",
        _ => return None,
    })
}

/// What the host has, asked by name (a fake in the tests).
pub trait Probe {
    /// Whether a program is on `PATH` (the names of [`missing_programs`]).
    fn has_program(&self, name: &str) -> bool;
    /// Whether the test interpreter imports this Python module.
    fn has_python_module(&self, module: &str) -> bool;
    /// Whether the test interpreter has pip.
    fn has_pip(&self) -> bool;
}

/// What is missing, as packages.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Missing {
    /// Programs not found, by the name the suites use.
    pub programs: Vec<String>,
    /// Debian packages to install (the programs' packages, python3-pip when pip is needed).
    pub apt: Vec<&'static str>,
    /// Python packages to install with pip.
    pub pip: Vec<&'static str>,
}

impl Missing {
    /// Nothing is missing.
    pub fn is_empty(&self) -> bool {
        self.programs.is_empty() && self.pip.is_empty()
    }

    /// Everything missing, named for a person: `candump (can-utils), python-can`.
    pub fn describe(&self) -> String {
        let mut parts: Vec<String> = self
            .programs
            .iter()
            .map(|p| match apt_package(p) {
                Some(pkg) if pkg != p => format!("{p} ({pkg})"),
                _ => p.clone(),
            })
            .collect();
        parts.extend(self.pip.iter().map(|p| (*p).to_owned()));
        parts.join(", ")
    }
}

/// What the suites need that `probe` does not find. `guest`: the vcan suite will run in the
/// QEMU guest (else natively); `kernel_cached`: the guest's kernel is already unpacked.
pub fn find_missing(probe: &dyn Probe, python: &str, guest: bool, kernel_cached: bool) -> Missing {
    let have = |p: &str| probe.has_program(p);
    let mut programs: Vec<String> = if guest {
        missing_programs(kernel_cached, &have)
            .into_iter()
            .map(str::to_owned)
            .collect()
    } else {
        ["ip", "candump"]
            .into_iter()
            .filter(|p| !have(p))
            .map(str::to_owned)
            .collect()
    };
    let mut pip = Vec::new();
    if !probe.has_python_module(PYTHON_CAN.1) {
        pip.push(PYTHON_CAN.0);
        if !probe.has_program(python) {
            programs.push("python3".to_owned());
        }
        if !probe.has_pip() {
            programs.push("pip".to_owned());
        }
    }
    let mut apt: Vec<&'static str> = Vec::new();
    for package in programs.iter().filter_map(|p| apt_package(p)) {
        if !apt.contains(&package) {
            apt.push(package);
        }
    }
    Missing { programs, apt, pip }
}

/// The host's side of the decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Host {
    /// Running as root.
    pub root: bool,
    /// `apt-get` is on `PATH`.
    pub apt: bool,
    /// `CI=true`.
    pub ci: bool,
}

/// One command of an install, with its limit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Step {
    /// Program and arguments.
    pub argv: Vec<String>,
    /// Extra environment.
    pub env: Vec<(&'static str, &'static str)>,
    /// Wall-clock limit.
    pub limit: Duration,
}

impl Step {
    fn new(argv: &[&str], limit: Duration) -> Self {
        Self {
            argv: argv.iter().map(|s| (*s).to_owned()).collect(),
            env: Vec::new(),
            limit,
        }
    }

    /// The command as a person would type it.
    pub fn text(&self) -> String {
        let env: Vec<String> = self.env.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let mut words = env;
        words.extend(self.argv.iter().cloned());
        words.join(" ")
    }
}

/// What to do about what is missing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    /// Everything is there.
    Nothing,
    /// Root with apt: run these steps.
    Install(Vec<Step>),
    /// Say what to run (`fail`: under CI=true, a failure).
    Advise {
        /// The exact command line to run.
        command: String,
        /// Whether this is a failure (CI=true).
        fail: bool,
    },
}

/// The steps that install `missing` on a Debian/Ubuntu host.
pub fn install_steps(missing: &Missing, python: &str) -> Vec<Step> {
    let mut steps = Vec::new();
    if !missing.apt.is_empty() {
        steps.push(Step::new(&["apt-get", "update"], APT_UPDATE_LIMIT));
        let mut argv = vec!["apt-get", "install", "-y", "--no-install-recommends"];
        argv.extend(missing.apt.iter().copied());
        let mut install = Step::new(&argv, INSTALL_LIMIT);
        install.env.push(("DEBIAN_FRONTEND", "noninteractive"));
        steps.push(install);
    }
    if !missing.pip.is_empty() {
        let mut argv = vec![python, "-m", "pip", "install", "--quiet"];
        argv.extend(missing.pip.iter().copied());
        steps.push(Step::new(&argv, INSTALL_LIMIT));
    }
    steps
}

/// Decide: install as root with apt, else name the command (a failure under CI=true).
pub fn plan(missing: &Missing, host: Host, python: &str) -> Action {
    if missing.is_empty() {
        return Action::Nothing;
    }
    let steps = install_steps(missing, python);
    if host.root && host.apt {
        return Action::Install(steps);
    }
    // apt needs root; pip installs for the user that runs the tests.
    let sudo = if host.root { "" } else { "sudo " };
    let command = steps
        .iter()
        .map(|s| match s.argv.first().map(String::as_str) {
            Some("apt-get") => format!("{sudo}{}", s.text()),
            _ => s.text(),
        })
        .collect::<Vec<_>>()
        .join(" && ");
    Action::Advise {
        command,
        fail: host.ci,
    }
}

/// The real host.
struct System<'a> {
    python: &'a str,
}

impl Probe for System<'_> {
    fn has_program(&self, name: &str) -> bool {
        on_path(name)
    }

    fn has_python_module(&self, module: &str) -> bool {
        on_path(self.python)
            && output(
                Command::new(self.python)
                    .args(["-c", &format!("import {module}")])
                    .stderr(Stdio::null()),
                PROBE_LIMIT,
                "python import probe",
            )
            .is_ok()
    }

    fn has_pip(&self) -> bool {
        on_path(self.python)
            && output(
                Command::new(self.python)
                    .args(["-m", "pip", "--version"])
                    .stderr(Stdio::null()),
                PROBE_LIMIT,
                "pip probe",
            )
            .is_ok()
    }
}

fn running_as_root() -> bool {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() == 0 }
}

/// Find what the suites need, install it as root with apt, else name it; `Err` under CI=true
/// when something is missing and could not be installed.
pub fn ensure(ci: bool, guest: bool, kernel_cached: bool) -> Result<(), XtaskError> {
    let python = std::env::var("DRIVEBUS_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let system = System { python: &python };
    let missing = find_missing(&system, &python, guest, kernel_cached);
    let host = Host {
        root: running_as_root(),
        apt: on_path("apt-get"),
        ci,
    };
    match plan(&missing, host, &python) {
        Action::Nothing => Ok(()),
        Action::Install(steps) => {
            let commands: Vec<String> = steps.iter().map(Step::text).collect();
            eprintln!(
                "xtask: installing what the test suites need ({}): {}",
                missing.describe(),
                commands.join(" && ")
            );
            for step in &steps {
                let (program, args) = step.argv.split_first().ok_or_else(|| {
                    XtaskError::Setup("an install step without a command".to_owned())
                })?;
                let mut cmd = Command::new(program);
                cmd.args(args).envs(step.env.iter().copied());
                run_install(&mut cmd, step, &missing)?;
            }
            let still = find_missing(&system, &python, guest, kernel_cached);
            if still.is_empty() {
                Ok(())
            } else {
                Err(XtaskError::Setup(format!(
                    "still missing after the install: {}",
                    still.describe()
                )))
            }
        }
        Action::Advise { command, fail } => {
            let line = format!(
                "the test suites need {}, not installed here; install with: {command}",
                missing.describe()
            );
            if fail {
                Err(XtaskError::Setup(line))
            } else {
                eprintln!("xtask: {line} (the suites that need them skip)");
                Ok(())
            }
        }
    }
}

/// Run one install step; a pip refused by an externally managed Python (PEP 668, Debian's
/// python3) is retried with `--break-system-packages`.
fn run_install(cmd: &mut Command, step: &Step, missing: &Missing) -> Result<(), XtaskError> {
    let what = step.text();
    match run(cmd, step.limit, &what) {
        Ok(()) => Ok(()),
        Err(XtaskError::Failed { .. }) if step.argv.iter().any(|a| a == "pip") => {
            let mut retry = step.argv.clone();
            retry.push("--break-system-packages".to_owned());
            let (program, args) = retry.split_first().ok_or_else(|| {
                XtaskError::Setup(format!("cannot install {}", missing.describe()))
            })?;
            run(
                Command::new(program).args(args),
                step.limit,
                &format!("{what} --break-system-packages"),
            )
        }
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A host with exactly these programs, modules and pip.
    struct Fake {
        programs: Vec<&'static str>,
        modules: Vec<&'static str>,
        pip: bool,
    }

    impl Probe for Fake {
        fn has_program(&self, name: &str) -> bool {
            self.programs.contains(&name)
        }
        fn has_python_module(&self, module: &str) -> bool {
            self.modules.contains(&module)
        }
        fn has_pip(&self) -> bool {
            self.pip
        }
    }

    fn host_with(programs: &[&'static str], modules: &[&'static str], pip: bool) -> Fake {
        Fake {
            programs: programs.to_vec(),
            modules: modules.to_vec(),
            pip,
        }
    }

    const ROOT_APT: Host = Host {
        root: true,
        apt: true,
        ci: true,
    };

    #[test]
    fn a_complete_native_host_needs_nothing() {
        let fake = host_with(&["ip", "candump", "python3"], &["can"], true);
        let m = find_missing(&fake, "python3", false, false);
        assert!(m.is_empty(), "{m:?}");
        assert_eq!(plan(&m, ROOT_APT, "python3"), Action::Nothing);
    }

    #[test]
    fn native_without_can_utils_and_python_can_installs_both_as_root() {
        let fake = host_with(&["ip", "python3"], &[], true);
        let m = find_missing(&fake, "python3", false, false);
        assert_eq!(m.programs, vec!["candump"]);
        assert_eq!(m.apt, vec!["can-utils"]);
        assert_eq!(m.pip, vec!["python-can"]);
        assert_eq!(m.describe(), "candump (can-utils), python-can");
        let Action::Install(steps) = plan(&m, ROOT_APT, "python3") else {
            panic!("root with apt installs");
        };
        let texts: Vec<String> = steps.iter().map(Step::text).collect();
        assert_eq!(
            texts,
            vec![
                "apt-get update",
                "DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends can-utils",
                "python3 -m pip install --quiet python-can",
            ]
        );
        assert_eq!(steps[0].limit, APT_UPDATE_LIMIT);
        assert!(steps.iter().all(|s| s.limit <= INSTALL_LIMIT));
    }

    #[test]
    fn the_guest_adds_qemu_busybox_cpio_and_apt_for_an_uncached_kernel() {
        // busybox is looked for as a file, not through the probe: only what the probe decides
        // is asserted here.
        let fake = host_with(&["gzip", "ip", "candump", "python3"], &["can"], true);
        let m = find_missing(&fake, "python3", true, false);
        for (program, package) in [
            ("qemu-system-x86_64", "qemu-system-x86"),
            ("cpio", "cpio"),
            ("apt-get", "apt"),
            ("dpkg", "dpkg"),
        ] {
            assert!(
                m.programs.iter().any(|p| p == program),
                "{program} in {m:?}"
            );
            assert!(m.apt.contains(&package), "{package} in {m:?}");
        }
        // A cached kernel needs no apt tools in the guest.
        let m = find_missing(&fake, "python3", true, true);
        assert!(
            !m.programs.iter().any(|p| p == "apt-get" || p == "dpkg"),
            "{m:?}"
        );
        // Natively none of the guest's programs are needed.
        assert!(find_missing(&fake, "python3", false, false).is_empty());
    }

    #[test]
    fn python_can_without_pip_brings_python3_pip_from_apt() {
        let fake = host_with(&["ip", "candump", "python3"], &[], false);
        let m = find_missing(&fake, "python3", false, false);
        assert_eq!(m.apt, vec!["python3-pip"]);
        let Action::Install(steps) = plan(&m, ROOT_APT, "python3") else {
            panic!("root with apt installs");
        };
        assert!(
            steps[1]
                .text()
                .ends_with("install -y --no-install-recommends python3-pip")
        );
        assert_eq!(steps[2].text(), "python3 -m pip install --quiet python-can");
    }

    #[test]
    fn without_root_the_exact_command_is_named_and_ci_fails() {
        let fake = host_with(&["ip", "python3"], &[], true);
        let m = find_missing(&fake, "python3", false, false);
        let user = Host {
            root: false,
            apt: true,
            ci: false,
        };
        let expected = "sudo apt-get update && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends can-utils && python3 -m pip install --quiet python-can";
        assert_eq!(
            plan(&m, user, "python3"),
            Action::Advise {
                command: expected.to_owned(),
                fail: false
            }
        );
        let ci = Host { ci: true, ..user };
        assert_eq!(
            plan(&m, ci, "python3"),
            Action::Advise {
                command: expected.to_owned(),
                fail: true
            }
        );
    }

    #[test]
    fn root_without_apt_names_the_command_without_sudo() {
        let fake = host_with(&["ip", "candump", "/usr/bin/python3.12"], &[], true);
        let m = find_missing(&fake, "/usr/bin/python3.12", false, false);
        let host = Host {
            root: true,
            apt: false,
            ci: true,
        };
        assert_eq!(
            plan(&m, host, "/usr/bin/python3.12"),
            Action::Advise {
                command: "/usr/bin/python3.12 -m pip install --quiet python-can".to_owned(),
                fail: true
            }
        );
    }

    #[test]
    fn every_program_the_guest_names_has_a_package() {
        let none = |_: &str| false;
        for p in missing_programs(false, &none) {
            assert!(apt_package(p).is_some(), "{p} has no package");
        }
    }
}
