//! Fleet and machine names, and the key expressions built from them (docs/fleet.md).
//!
//! A name is one key expression chunk, restricted further to what reads well in a terminal and
//! a log: 1 to 64 ASCII letters, digits, `-`, `_` or `.` (Zenoh's own chunk rules forbid `/`,
//! `*`, `$`, `?`, `#` and the empty chunk; these are a subset of what it accepts).

use thiserror::Error;

/// The longest name, characters.
pub const MAX_NAME_LEN: usize = 64;

/// The root of every key of the fleet.
pub const ROOT: &str = "drivebus";

/// Why a fleet or machine name was refused.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum NameError {
    /// Empty or longer than [`MAX_NAME_LEN`].
    #[error("{what} {name:?}: must be 1 to {MAX_NAME_LEN} characters, got {len}")]
    Length {
        /// `fleet` or `machine`.
        what: &'static str,
        /// The name as given.
        name: String,
        /// Its length.
        len: usize,
    },
    /// A character outside `[A-Za-z0-9_.-]`.
    #[error(
        "{what} {name:?}: character {index} ({ch:?}) is not a letter, digit, '-', '_' or '.' \
         (a fleet or machine name is one Zenoh key expression chunk: no '/', '*', '$', '?', '#')"
    )]
    Character {
        /// `fleet` or `machine`.
        what: &'static str,
        /// The name as given.
        name: String,
        /// The offending character's position (0-based).
        index: usize,
        /// The character.
        ch: char,
    },
}

/// Check `name` as a `what` (`fleet` or `machine`) name.
pub fn check_name(what: &'static str, name: &str) -> Result<(), NameError> {
    let len = name.chars().count();
    if len == 0 || len > MAX_NAME_LEN {
        return Err(NameError::Length {
            what,
            name: name.to_owned(),
            len,
        });
    }
    if let Some((index, ch)) = name
        .chars()
        .enumerate()
        .find(|(_, c)| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')))
    {
        return Err(NameError::Character {
            what,
            name: name.to_owned(),
            index,
            ch,
        });
    }
    Ok(())
}

/// The keys of one machine of one fleet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MachineKeys {
    fleet: String,
    machine: String,
}

impl MachineKeys {
    /// The keys of `machine` in `fleet`, both names checked.
    pub fn new(fleet: &str, machine: &str) -> Result<Self, NameError> {
        check_name("fleet", fleet)?;
        check_name("machine", machine)?;
        Ok(Self {
            fleet: fleet.to_owned(),
            machine: machine.to_owned(),
        })
    }

    /// The fleet's name.
    pub fn fleet(&self) -> &str {
        &self.fleet
    }

    /// The machine's name.
    pub fn machine(&self) -> &str {
        &self.machine
    }

    /// `drivebus/{fleet}/{machine}`: the liveliness token (presence).
    pub fn presence(&self) -> String {
        format!("{ROOT}/{}/{}", self.fleet, self.machine)
    }

    /// `.../status`: the status document, at the status rate.
    pub fn status(&self) -> String {
        format!("{}/status", self.presence())
    }

    /// `.../events`: every safety and run event.
    pub fn events(&self) -> String {
        format!("{}/events", self.presence())
    }

    /// `.../info`: the queryable with the software, config and bring-up.
    pub fn info(&self) -> String {
        format!("{}/info", self.presence())
    }

    /// `.../vda5050/state`: the status as a VDA 5050 `state` document.
    pub fn vda5050_state(&self) -> String {
        format!("{}/vda5050/state", self.presence())
    }

    /// `.../operator`: the operator datagrams.
    pub fn operator(&self) -> String {
        format!("{}/operator", self.presence())
    }

    /// The context the machine's command key is derived for
    /// ([`LinkKey::derive`](crate::operator::LinkKey::derive)).
    pub fn key_context(&self) -> String {
        format!("drivebus fleet command key {}", self.presence())
    }
}

/// `drivebus/{fleet}/*`: every machine's presence in `fleet` (checked).
pub fn fleet_presence(fleet: &str) -> Result<String, NameError> {
    check_name("fleet", fleet)?;
    Ok(format!("{ROOT}/{fleet}/*"))
}

/// `drivebus/{fleet}/*/status`: every machine's status in `fleet` (checked).
pub fn fleet_status(fleet: &str) -> Result<String, NameError> {
    check_name("fleet", fleet)?;
    Ok(format!("{ROOT}/{fleet}/*/status"))
}

/// The machine name of a key `drivebus/{fleet}/{machine}[/...]`, if it is one of `fleet`.
pub fn machine_of<'k>(fleet: &str, key: &'k str) -> Option<&'k str> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let rest = rest.strip_prefix(fleet)?.strip_prefix('/')?;
    rest.split('/').next().filter(|m| !m.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_one_plain_chunk() {
        assert!(check_name("fleet", "default").is_ok());
        assert!(check_name("machine", "fork-7_a.b").is_ok());
        for bad in ["", "a/b", "*", "a$b", "a?", "#", "a b", "é"] {
            assert!(check_name("machine", bad).is_err(), "{bad:?}");
        }
        let long = "x".repeat(MAX_NAME_LEN + 1);
        assert!(matches!(
            check_name("fleet", &long),
            Err(NameError::Length { len: 65, .. })
        ));
        let e = check_name("machine", "a/b").unwrap_err().to_string();
        assert!(e.contains("machine \"a/b\": character 1 ('/')"), "{e}");
    }

    #[test]
    fn keys_and_machine_of() {
        let k = MachineKeys::new("default", "m1").unwrap();
        assert_eq!(k.presence(), "drivebus/default/m1");
        assert_eq!(k.status(), "drivebus/default/m1/status");
        assert_eq!(k.vda5050_state(), "drivebus/default/m1/vda5050/state");
        assert_eq!(machine_of("default", &k.status()), Some("m1"));
        assert_eq!(machine_of("other", &k.status()), None);
        assert_eq!(fleet_presence("default").unwrap(), "drivebus/default/*");
    }
}
