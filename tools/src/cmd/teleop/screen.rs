//! The on-screen state of the teleop client, rendered as plain lines (a pure function).

use super::keymap::BINDINGS;
use super::state::TeleopState;

/// The screen's lines for `state` sending to `target`.
pub fn render(state: &TeleopState, target: &str) -> Vec<String> {
    let mode = if state.estop {
        "E-STOP (press Enter to reset + enable)".to_string()
    } else if state.reset_left > 0 {
        "sending reset + enable".to_string()
    } else {
        "driving".to_string()
    };
    let link = match &state.last_error {
        _ if state.unreachable() => format!(
            "UNREACHABLE: nothing listens on {target} ({} datagrams refused so far)",
            state.refused
        ),
        Some(e) => format!("SEND FAILED: {e}"),
        None => format!("ok, {} datagrams, last seq {}", state.sent, state.last_seq),
    };
    let machine = state
        .machine_status
        .clone()
        .map(|m| format!("machine: {m}"));
    let mut lines = vec![
        format!("drivebus teleop -> {target}"),
        format!("state : {mode}"),
        format!(
            "body  : vx {:+.2} m/s  vy {:+.2} m/s  w {:+.2} rad/s",
            state.vx_m_s, state.vy_m_s, state.w_rad_s
        ),
        format!("lift  : target {:.1} mm", state.lift_mm),
        format!("link  : {link}"),
        format!("keys  : {BINDINGS}"),
    ];
    lines.extend(machine);
    lines
}

/// One line summarising the state (script mode, logs).
pub fn status_line(state: &TeleopState) -> String {
    format!(
        "seq {} vx {:+.2} vy {:+.2} w {:+.2} lift {:.1} estop {} reset {}",
        state.last_seq,
        state.vx_m_s,
        state.vy_m_s,
        state.w_rad_s,
        state.lift_mm,
        state.estop,
        state.reset_left > 0
    )
}

#[cfg(test)]
mod tests {
    use super::super::keymap::Action;
    use super::super::state::{Steps, TeleopState};
    use super::*;

    fn state() -> TeleopState {
        TeleopState::new(
            Steps {
                speed_m_s: 0.05,
                yaw_rad_s: 0.1,
                lift_mm: 5.0,
                max_speed_m_s: 0.69,
                max_yaw_rad_s: 1.0,
                lift_max_mm: 100.0,
            },
            20.0,
        )
    }

    #[test]
    fn shows_velocity_lift_and_link() {
        let mut s = state();
        s.apply(Action::Forward);
        s.apply(Action::SwayRight);
        s.sent = 12;
        s.last_seq = 99;
        let lines = render(&s, "10.0.0.2:7700");
        assert_eq!(lines[0], "drivebus teleop -> 10.0.0.2:7700");
        assert_eq!(lines[1], "state : driving");
        assert_eq!(
            lines[2],
            "body  : vx +0.05 m/s  vy -0.05 m/s  w +0.00 rad/s"
        );
        assert_eq!(lines[3], "lift  : target 20.0 mm");
        assert_eq!(lines[4], "link  : ok, 12 datagrams, last seq 99");
        assert!(lines[5].contains("Space E-STOP"));
    }

    #[test]
    fn shows_estop_and_send_errors() {
        let mut s = state();
        s.apply(Action::Estop);
        s.last_error = Some("network unreachable".into());
        let lines = render(&s, "h:1");
        assert!(lines[1].contains("E-STOP"));
        assert_eq!(lines[4], "link  : SEND FAILED: network unreachable");
        s.apply(Action::ResetEnable);
        assert_eq!(render(&s, "h:1")[1], "state : sending reset + enable");
        assert_eq!(
            status_line(&s),
            "seq 0 vx +0.00 vy +0.00 w +0.00 lift 20.0 estop false reset true"
        );
    }

    #[test]
    fn shows_an_unreachable_target_while_its_refusals_go_on() {
        let mut s = state();
        s.refused = 3;
        s.sent_since_refusal = 1;
        assert_eq!(
            render(&s, "127.0.0.1:9")[4],
            "link  : UNREACHABLE: nothing listens on 127.0.0.1:9 (3 datagrams refused so far)"
        );
        // Two sends without a refusal: the machine is up now.
        s.sent_since_refusal = 2;
        s.sent = 7;
        s.last_seq = 5;
        assert_eq!(render(&s, "h:1")[4], "link  : ok, 7 datagrams, last seq 5");
    }
}
