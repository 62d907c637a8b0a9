//! Encode and decode do not allocate: a counting global allocator sees no allocation while a
//! mixed stream of frames is decoded and setpoints are encoded (issue 2, "no allocation").

use drivebus_protocol::CanFrame;
use drivebus_protocol::odrive::can::{
    AxisState, Cmd, Codec, Dialect, Message, NodeId, RequestStyle,
};

#[global_allocator]
static ALLOCATOR: drivebus_alloc_count::CountingAllocator = drivebus_alloc_count::CountingAllocator;

/// Run `f` and return how many allocations it made on this thread.
fn count_allocs(f: impl FnOnce()) -> u64 {
    drivebus_alloc_count::measure(f).allocations
}

#[test]
fn the_counter_sees_allocations() {
    let n = count_allocs(|| {
        let v: Vec<u8> = Vec::with_capacity(16);
        std::hint::black_box(v);
    });
    assert_eq!(n, 1);
}

#[test]
fn encode_and_decode_do_not_allocate() {
    let frames: Vec<CanFrame> = vec![
        CanFrame::new_standard(0x001, &[0, 0, 0, 0, 8, 0, 1, 0]).unwrap(),
        CanFrame::new_standard(0x009, &[0, 0, 0x80, 0x3f, 0, 0, 0, 0x40]).unwrap(),
        CanFrame::new_standard(0x02D, &[0, 0, 0x20, 0x40, 0, 0, 0, 0]).unwrap(),
        CanFrame::new_standard(0x00C, &[0, 0, 0x80, 0x3f, 0xf4, 0x01, 0x9c, 0xff]).unwrap(),
        CanFrame::new_standard(0x003, &[1, 0, 0, 0, 2, 0, 0, 0]).unwrap(),
        CanFrame::new_standard(0x7E6, &[5, 0x78, 0x56, 0x34, 0x12, 0x5f, 0x3a]).unwrap(),
        CanFrame::new_standard(0x005, &[0, 0x23, 0x01, 0, 0, 0, 0x80, 0x3f]).unwrap(),
        CanFrame::new_standard_remote(0x009, 0).unwrap(),
        // Bad input too: errors must not allocate either.
        CanFrame::new_standard(0x009, &[0; 3]).unwrap(),
        CanFrame::new_standard(0x01E, &[0; 8]).unwrap(),
        drivebus_protocol::frame::new_extended(0x1234, &[0; 8]).unwrap(),
    ];
    let setpoints = [
        Message::SetInputVel {
            vel_turns_s: 2.5,
            torque_ff_nm: 0.1,
        },
        Message::SetInputPos {
            pos_turns: 1.0,
            vel_ff_turns_s: 0.5,
            torque_ff_nm: -0.1,
        },
        Message::SetInputTorque { torque_nm: 0.3 },
        Message::SetAxisState {
            requested_state: AxisState::ClosedLoopControl,
        },
        Message::SetInputVel {
            vel_turns_s: f32::NAN,
            torque_ff_nm: 0.0,
        },
    ];
    let node = NodeId::new(3).unwrap();
    for dialect in [Dialect::V05, Dialect::V06] {
        let codec = Codec::new(dialect);
        let mut ok = 0usize;
        let n = count_allocs(|| {
            for _ in 0..100 {
                for f in &frames {
                    if let Ok(d) = codec.decode(std::hint::black_box(f)) {
                        ok += 1;
                        d.message.for_each_field(&mut |field| {
                            std::hint::black_box(field);
                        });
                    }
                }
                for m in &setpoints {
                    if codec.encode(node, std::hint::black_box(m)).is_ok() {
                        ok += 1;
                    }
                }
                if codec
                    .encode_request(node, Cmd::GetEncoderEstimates, RequestStyle::Remote)
                    .is_ok()
                {
                    ok += 1;
                }
            }
        });
        assert_eq!(n, 0, "{dialect}: {n} allocations in encode/decode");
        assert!(ok > 500, "{dialect}: only {ok} successful operations");
    }
}
