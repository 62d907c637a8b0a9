//! The client's state: the commanded body velocity, lift target and stop flags.

use drivebus_runtime::operator::{Commands, OperatorIntent};

use super::keymap::Action;

/// Datagrams that carry reset + enable after Enter (at 20 Hz: 250 ms, so one lost datagram
/// does not lose the command; the machine acts on the rising edge only).
pub const RESET_DATAGRAMS: u8 = 5;

/// Step sizes and limits of the client.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Steps {
    /// Speed change per key press, m/s.
    pub speed_m_s: f64,
    /// Yaw-rate change per key press, rad/s.
    pub yaw_rad_s: f64,
    /// Lift target change per key press, mm.
    pub lift_mm: f64,
    /// Largest speed sent, m/s (per axis).
    pub max_speed_m_s: f64,
    /// Largest yaw rate sent, rad/s.
    pub max_yaw_rad_s: f64,
    /// Highest lift target, mm (lowest is 0).
    pub lift_max_mm: f64,
}

/// Whether the client goes on after an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep sending.
    Continue,
    /// Leave.
    Quit,
}

/// What the operator currently commands.
#[derive(Debug, Clone, PartialEq)]
pub struct TeleopState {
    /// Step sizes and limits.
    pub steps: Steps,
    /// Surge, m/s.
    pub vx_m_s: f64,
    /// Sway, m/s.
    pub vy_m_s: f64,
    /// Yaw rate, rad/s.
    pub w_rad_s: f64,
    /// Lift target, mm.
    pub lift_mm: f64,
    /// E-stop pressed and not yet released by Enter.
    pub estop: bool,
    /// Datagrams left that carry reset + enable.
    pub reset_left: u8,
    /// Datagrams sent.
    pub sent: u64,
    /// The last sequence number sent.
    pub last_seq: u64,
    /// The last send error, if the last send failed.
    pub last_error: Option<String>,
    /// Datagrams the target refused (ICMP port unreachable: nothing listens on its port).
    pub refused: u64,
    /// Datagrams sent since the last refusal (a refusal shows up on the send after the one
    /// refused, so while nothing listens every other send fails).
    pub sent_since_refusal: u64,
    /// The machine's last status, as a line (over the fleet).
    pub machine_status: Option<String>,
}

fn step(v: f64, by: f64, limit: f64) -> f64 {
    // Round to the step grid so repeated presses land exactly on 0.
    let next = ((v + by) / by.abs()).round() * by.abs();
    next.clamp(-limit, limit)
}

impl TeleopState {
    /// Standing still, lift at `lift_mm`.
    pub fn new(steps: Steps, lift_mm: f64) -> Self {
        Self {
            steps,
            vx_m_s: 0.0,
            vy_m_s: 0.0,
            w_rad_s: 0.0,
            lift_mm: lift_mm.clamp(0.0, steps.lift_max_mm),
            estop: false,
            reset_left: 0,
            sent: 0,
            last_seq: 0,
            last_error: None,
            refused: 0,
            sent_since_refusal: 0,
            machine_status: None,
        }
    }

    /// Whether the target refused one of the last two datagrams.
    pub fn unreachable(&self) -> bool {
        self.refused > 0 && self.sent_since_refusal < 2
    }

    fn halt(&mut self) {
        self.vx_m_s = 0.0;
        self.vy_m_s = 0.0;
        self.w_rad_s = 0.0;
    }

    /// Apply one action. While e-stopped, motion keys do nothing.
    pub fn apply(&mut self, action: Action) -> Flow {
        let s = self.steps;
        let moving = !self.estop;
        match action {
            Action::Forward if moving => {
                self.vx_m_s = step(self.vx_m_s, s.speed_m_s, s.max_speed_m_s)
            }
            Action::Back if moving => {
                self.vx_m_s = step(self.vx_m_s, -s.speed_m_s, s.max_speed_m_s)
            }
            Action::SwayLeft if moving => {
                self.vy_m_s = step(self.vy_m_s, s.speed_m_s, s.max_speed_m_s)
            }
            Action::SwayRight if moving => {
                self.vy_m_s = step(self.vy_m_s, -s.speed_m_s, s.max_speed_m_s)
            }
            Action::TurnLeft if moving => {
                self.w_rad_s = step(self.w_rad_s, s.yaw_rad_s, s.max_yaw_rad_s)
            }
            Action::TurnRight if moving => {
                self.w_rad_s = step(self.w_rad_s, -s.yaw_rad_s, s.max_yaw_rad_s)
            }
            Action::LiftUp if moving => {
                self.lift_mm = (self.lift_mm + s.lift_mm).clamp(0.0, s.lift_max_mm)
            }
            Action::LiftDown if moving => {
                self.lift_mm = (self.lift_mm - s.lift_mm).clamp(0.0, s.lift_max_mm)
            }
            Action::Halt => self.halt(),
            Action::Estop => {
                self.estop = true;
                self.reset_left = 0;
                self.halt();
            }
            Action::ResetEnable => {
                self.estop = false;
                self.reset_left = RESET_DATAGRAMS;
                self.halt();
            }
            Action::Quit => {
                self.halt();
                return Flow::Quit;
            }
            _ => {}
        }
        Flow::Continue
    }

    /// The intent of the next datagram (uses up one reset + enable datagram).
    pub fn next_intent(&mut self) -> OperatorIntent {
        let pulse = self.reset_left > 0;
        self.reset_left = self.reset_left.saturating_sub(1);
        OperatorIntent {
            vx_m_s: self.vx_m_s as f32,
            vy_m_s: self.vy_m_s as f32,
            w_rad_s: self.w_rad_s as f32,
            lift_target_mm: self.lift_mm as f32,
            commands: Commands {
                estop: self.estop,
                reset: pulse,
                enable: pulse,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn steps() -> Steps {
        Steps {
            speed_m_s: 0.05,
            yaw_rad_s: 0.1,
            lift_mm: 5.0,
            max_speed_m_s: 0.69,
            max_yaw_rad_s: 1.0,
            lift_max_mm: 100.0,
        }
    }

    #[test]
    fn presses_step_and_clamp() {
        let mut s = TeleopState::new(steps(), 0.0);
        for _ in 0..3 {
            s.apply(Action::Forward);
        }
        assert!((s.vx_m_s - 0.15).abs() < 1e-12);
        for _ in 0..3 {
            s.apply(Action::Back);
        }
        assert_eq!(s.vx_m_s, 0.0, "back to exactly zero");
        for _ in 0..100 {
            s.apply(Action::SwayRight);
            s.apply(Action::TurnLeft);
            s.apply(Action::LiftUp);
        }
        assert_eq!(s.vy_m_s, -0.69);
        assert_eq!(s.w_rad_s, 1.0);
        assert_eq!(s.lift_mm, 100.0);
        s.apply(Action::Halt);
        assert_eq!((s.vx_m_s, s.vy_m_s, s.w_rad_s), (0.0, 0.0, 0.0));
        assert_eq!(s.lift_mm, 100.0, "halt keeps the lift target");
    }

    #[test]
    fn estop_latches_until_enter_and_blocks_motion() {
        let mut s = TeleopState::new(steps(), 10.0);
        s.apply(Action::Forward);
        s.apply(Action::Estop);
        assert_eq!(s.vx_m_s, 0.0);
        s.apply(Action::Forward);
        s.apply(Action::LiftUp);
        assert_eq!((s.vx_m_s, s.lift_mm), (0.0, 10.0));
        for _ in 0..10 {
            let i = s.next_intent();
            assert!(i.commands.estop && !i.commands.reset && !i.commands.enable);
        }
        s.apply(Action::ResetEnable);
        for n in 0..10 {
            let c = s.next_intent().commands;
            assert!(!c.estop);
            assert_eq!(
                c.reset && c.enable,
                n < usize::from(RESET_DATAGRAMS),
                "datagram {n}"
            );
        }
    }

    #[test]
    fn quit_halts() {
        let mut s = TeleopState::new(steps(), 0.0);
        s.apply(Action::Forward);
        assert_eq!(s.apply(Action::Quit), Flow::Quit);
        assert_eq!(s.next_intent().vx_m_s, 0.0);
    }
}
