//! The worst-case load of a CAN bus from the configured setpoint and cyclic message rates.
//!
//! Classic CAN, standard (11-bit) identifiers, every frame counted at its worst-case stuffed
//! length `55 + 10 n` bits for `n` data bytes: 47 fixed bits + 8 n data bits + at most one
//! stuff bit per 4 bits of the 34 + 8 n stuffable bits. This is can-utils canbusload's
//! worst case (`canframelen.c`: `47 + 8n + (34 + 8n - 1) / 4`, equal to `55 + 10 n` for
//! n = 0, 4, 8). An 8-byte frame costs 135 bits.
//!
//! Per axis, per second: one setpoint per wheel cycle, the encoder estimates (feedback) at the
//! drive's `encoder_rate_ms`, the heartbeat at `heartbeat_rate_ms`, and any other cyclic frames.
//! Setpoints are counted as 8-byte frames (Set_Input_Vel is 8; Set_Input_Torque is 4 or 8 by
//! tooling, docs/odrive.md §1/§3: the worst case is 8).
//!
//! Worked numbers (four axes, 1 Mbit/s, heartbeat 100 ms):
//! - 1 kHz setpoints + 1 kHz feedback: 4 x 1000 x 135 + 4 x 1000 x 135 + 4 x 10 x 135
//!   = 540 000 + 540 000 + 5 400 = 1 085 400 bit/s = 108.5 %: refused (above 70 %, above 100 %).
//! - 500 Hz setpoints + 500 Hz feedback: 270 000 + 270 000 + 5 400 = 545 400 bit/s = 54.5 %: fits.

use super::{LinkBudgetError, LinkLoad, LoadLine, Medium, per_s};
use crate::forklift::config::CanBus;

/// Worst-case bits on the wire of a classic standard-id frame with `data_bytes` data bytes.
pub const fn worst_case_frame_bits(data_bytes: u8) -> u32 {
    55 + 10 * data_bytes as u32
}

/// Worst-case bits of a classic extended-id (29-bit) frame: `80 + 10 n` (canframelen.h CFL_WORSTCASE).
pub const fn worst_case_extended_frame_bits(data_bytes: u8) -> u32 {
    80 + 10 * data_bytes as u32
}

/// Data bytes counted for a setpoint, feedback or heartbeat frame (docs/odrive.md §2: DLC 8).
const CYCLIC_DLC: u8 = 8;

/// The worst-case load of `bus` (`can[index]`) with setpoints at `setpoint_hz`.
pub fn bus_load(index: usize, bus: &CanBus, setpoint_hz: f64, limit_pct: f64) -> LinkLoad {
    let axes = bus.nodes.len();
    let bits = worst_case_frame_bits(CYCLIC_DLC) as usize;
    let line = |what, rate_hz| LoadLine {
        what,
        unit: "bit",
        axes,
        rate_hz,
        sent: bits,
        received: 0,
        queries: 0,
    };
    let mut lines = vec![
        line("setpoints", setpoint_hz),
        line("encoder feedback", per_s(bus.encoder_rate_ms)),
        line("heartbeats", per_s(bus.heartbeat_rate_ms)),
    ];
    if bus.other_cyclic_hz > 0.0 {
        lines.push(line("other cyclic", bus.other_cyclic_hz));
    }
    lines.retain(|l| l.rate_hz > 0.0);
    LinkLoad {
        index,
        name: bus.interface.clone(),
        medium: Medium::Can {
            bitrate: bus.bitrate,
        },
        wheel_loop_hz: setpoint_hz,
        lines,
        cycle_cost: None,
        limit_pct,
    }
}

/// [`bus_load`], refused with the arithmetic when above `limit_pct`.
pub fn check_bus(
    index: usize,
    bus: &CanBus,
    setpoint_hz: f64,
    limit_pct: f64,
) -> Result<LinkLoad, LinkBudgetError> {
    bus_load(index, bus, setpoint_hz, limit_pct).checked()
}

#[cfg(test)]
mod tests {
    use super::super::four_axes as bus;
    use super::*;

    fn four_axes(encoder_rate_ms: u32) -> CanBus {
        bus("can0", encoder_rate_ms)
    }

    #[test]
    fn frame_lengths_match_canbusload_worst_case() {
        // canframelen.c CFL_WORSTCASE for SFF: 47 + 8n + (34 + 8n - 1) / 4
        for n in [0u8, 4, 8] {
            let n32 = u32::from(n);
            assert_eq!(worst_case_frame_bits(n), 47 + 8 * n32 + (33 + 8 * n32) / 4);
        }
        assert_eq!(worst_case_frame_bits(8), 135);
        assert_eq!(worst_case_frame_bits(0), 55);
    }

    /// 4 x 1000 x 135 (setpoints) + 4 x 1000 x 135 (feedback) + 4 x 10 x 135 (heartbeats)
    /// = 1 085 400 bit/s = 108.54 % of 1 Mbit/s: refused at 70 %.
    #[test]
    fn four_axes_at_1khz_with_feedback_do_not_fit_on_1_mbit() {
        let err = check_bus(0, &four_axes(1), 1000.0, 70.0).unwrap_err();
        assert_eq!(err.load.units_per_s(), 1_085_400.0);
        assert!((err.load.load_pct() - 108.54).abs() < 1e-9);
        let text = err.to_string();
        assert!(
            text.contains("setpoints 4 x 1000 Hz x 135 bit = 540000 bit/s"),
            "{text}"
        );
        assert!(
            text.contains("heartbeats 4 x 10 Hz x 135 bit = 5400 bit/s"),
            "{text}"
        );
        assert!(
            text.contains("total 1085400 bit/s = 108.5 % (limit 70 %)"),
            "{text}"
        );
        // it does not fit even with no margin at all
        assert!(check_bus(0, &four_axes(1), 1000.0, 100.0).is_err());
    }

    /// 4 x 500 x 135 + 4 x 500 x 135 + 4 x 10 x 135 = 545 400 bit/s = 54.54 %: fits under 70 %.
    #[test]
    fn four_axes_at_500hz_with_feedback_fit() {
        let load = check_bus(0, &four_axes(2), 500.0, 70.0).unwrap();
        assert_eq!(load.units_per_s(), 545_400.0);
        assert!((load.load_pct() - 54.54).abs() < 1e-9);
        assert_eq!(load.lines.len(), 3);
    }

    #[test]
    fn disabled_feedback_is_not_counted() {
        let load = bus_load(0, &four_axes(0), 500.0, 70.0);
        assert_eq!(load.units_per_s(), 270_000.0 + 5_400.0);
        assert!(load.lines.iter().all(|l| l.what != "encoder feedback"));
    }
}
