//! Dialect detection on frames of both dialects built by the codec (as the DBC conformance test
//! builds them: from messages, not from hand-written bytes), and on committed logs: the run's own
//! `can.log` (0.5) and the two bring-up golden logs (0.5 and 0.6).

use std::path::PathBuf;

use drivebus_protocol::CanFrame;
use drivebus_protocol::frame::new_extended;
use drivebus_protocol::odrive::can::{
    AxisError05, AxisState, ClueKind, Codec, Dialect, DialectDetector, Message, NodeId,
    ODriveError06, ProcedureResult, Verdict,
};

fn node(n: u8) -> NodeId {
    NodeId::new(n).expect("node id")
}

fn encode(dialect: Dialect, n: u8, m: Message) -> CanFrame {
    Codec::new(dialect).encode(node(n), &m).expect("encodes")
}

fn heartbeat05(state: AxisState, trajectory_done: bool, controller_error_flag: bool) -> Message {
    Message::Heartbeat05 {
        axis_error: AxisError05::empty(),
        axis_state: state,
        motor_error_flag: false,
        encoder_error_flag: false,
        controller_error_flag,
        trajectory_done,
    }
}

fn heartbeat06(
    state: AxisState,
    procedure_result: ProcedureResult,
    trajectory_done: bool,
) -> Message {
    Message::Heartbeat06 {
        axis_error: ODriveError06::empty(),
        axis_state: state,
        procedure_result,
        trajectory_done,
    }
}

fn decided(frames: &[CanFrame]) -> Verdict {
    let mut d = DialectDetector::new();
    for f in frames {
        d.observe(f);
    }
    d.verdict()
}

fn dialect_of(v: Verdict) -> Option<Dialect> {
    match v {
        Verdict::Decided { dialect, .. } => Some(dialect),
        _ => None,
    }
}

#[test]
fn frames_only_one_dialect_sends_decide_it() {
    let v05 = Dialect::V05;
    let v06 = Dialect::V06;
    let estimates = Message::GetEncoderEstimates {
        pos_estimate_turns: 1.5,
        vel_estimate_turns_s: 2.0,
    };
    // 0.5: a heartbeat with trajectory done (byte 7 bit 7), or the controller-error flag.
    for m in [
        heartbeat05(AxisState::ClosedLoopControl, true, false),
        heartbeat05(AxisState::Idle, false, true),
        Message::GetEncoderCount {
            shadow_count: -5,
            count_in_cpr: 8187,
        },
    ] {
        let f = encode(v05, 1, m);
        let v = decided(&[encode(v05, 1, estimates), f]);
        assert_eq!(dialect_of(v), Some(v05), "{v}");
    }
    // 0.6: a Get_Version reply, an Address reply, a procedure result, closed loop + trajectory done.
    for m in [
        Message::GetVersion {
            protocol_version: 2,
            hw_version_major: 4,
            hw_version_minor: 4,
            hw_version_variant: 58,
            fw_version_major: 0,
            fw_version_minor: 6,
            fw_version_revision: 11,
            fw_version_unreleased: 0,
        },
        Message::Address {
            node_id: node(3),
            serial_number: 0x3A5F_1234_5678,
            connection_id: Some(0),
        },
        heartbeat06(AxisState::Idle, ProcedureResult::Disarmed, false),
        heartbeat06(AxisState::ClosedLoopControl, ProcedureResult::Success, true),
    ] {
        let f = encode(v06, 3, m);
        let v = decided(&[encode(v06, 3, estimates), f]);
        assert_eq!(dialect_of(v), Some(v06), "{v}");
    }
}

#[test]
fn frames_both_dialects_send_leave_it_open() {
    let frames = [
        encode(Dialect::V05, 0, heartbeat05(AxisState::Idle, false, false)),
        encode(
            Dialect::V06,
            0,
            heartbeat06(AxisState::Idle, ProcedureResult::Success, false),
        ),
        encode(
            Dialect::V06,
            0,
            heartbeat06(AxisState::Idle, ProcedureResult::Busy, true),
        ),
        encode(
            Dialect::V05,
            0,
            Message::SetInputVel {
                vel_turns_s: 1.0,
                torque_ff_nm: 0.0,
            },
        ),
        // The host's requests say what the host assumes, not what the drives are.
        CanFrame::new_standard_remote(0x7E6, 0).expect("valid"),
        CanFrame::new_standard_remote(0x000, 0).expect("valid"),
        new_extended(0x0000_0021, &[0, 0, 0, 0, 8, 0, 0, 0x80]).expect("valid"),
    ];
    let v = decided(&frames);
    assert_eq!(v, Verdict::Undecided { frames: 7 });
    assert!(v.to_string().contains("none of 7 frame(s)"), "{v}");
}

#[test]
fn a_mixed_bus_names_both_first_clues() {
    let v = decided(&[
        encode(
            Dialect::V05,
            0,
            heartbeat05(AxisState::ClosedLoopControl, true, false),
        ),
        encode(
            Dialect::V06,
            5,
            heartbeat06(AxisState::Idle, ProcedureResult::Cancelled, false),
        ),
    ]);
    let Verdict::Mixed {
        v05: (1, (1, c5)),
        v06: (1, (2, c6)),
    } = v
    else {
        panic!("mixed: {v}");
    };
    assert_eq!((c5.node, c6.node), (0, 5));
    assert_eq!(c6.kind, ClueKind::HeartbeatProcedureResult { byte5: 2 });
}

/// The classic frames of a candump -L log (a test's small parser; the real one is in the drivers).
fn log_frames(name: &str) -> Vec<CanFrame> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .filter_map(|line| {
            let frame = line.split_whitespace().nth(2)?;
            let (id, data) = frame.split_once('#')?;
            let raw = u32::from_str_radix(id, 16).ok()?;
            if data.starts_with('R') {
                return u16::try_from(raw)
                    .ok()
                    .and_then(|id| CanFrame::new_standard_remote(id, 0));
            }
            let bytes: Vec<u8> = (0..data.len() / 2)
                .map(|i| u8::from_str_radix(&data[2 * i..2 * i + 2], 16))
                .collect::<Result<_, _>>()
                .ok()?;
            if id.len() == 8 {
                new_extended(raw, &bytes)
            } else {
                CanFrame::new_standard(u16::try_from(raw).ok()?, &bytes)
            }
        })
        .collect()
}

#[test]
fn the_runs_own_log_and_the_golden_logs_decide_their_dialects() {
    for (name, dialect) in [
        ("run_v05_can.log", Dialect::V05),
        ("odrive_v05_bringup.log", Dialect::V05),
        ("odrive_v06_bringup.log", Dialect::V06),
    ] {
        let frames = log_frames(name);
        assert!(frames.len() > 100, "{name}: {} frames", frames.len());
        let mut d = DialectDetector::new();
        for f in &frames {
            d.observe(f);
        }
        let v = d.verdict();
        let Verdict::Decided {
            dialect: got,
            clues,
            first: (at, _),
        } = v
        else {
            panic!("{name}: {v}");
        };
        assert_eq!(got, dialect, "{name}: {v}");
        // Decided early (within the first heartbeats) and by many frames, none against it.
        assert!(at <= 10 && clues >= 4, "{name}: {v}");
        assert_eq!(d.against(dialect), None, "{name}");
    }
}
