//! Shows that the serial codecs do not allocate: MR-J4 frame encode/decode (complete frames,
//! typed requests/replies and the stream decoder) and ODrive ASCII build/split/parse run
//! under a counting global allocator with zero allocations on the measuring thread.

use std::hint::black_box;

use drivebus_protocol::mrj4::io::InputDevices;
use drivebus_protocol::mrj4::{
    CommandFrame, FrameDecoder, Mrj4Dialect, Request, ResponseFrame, Station, StationAddr,
    StatusItem,
};
use drivebus_protocol::odrive::ascii::{
    AsciiLine, BuildOptions, Command, LineEvent, LineSplitter, PropertyPath, PropertyValue, Reply,
    SplitterOptions, parse_command, parse_reply,
};

#[global_allocator]
static ALLOCATOR: drivebus_alloc_count::CountingAllocator = drivebus_alloc_count::CountingAllocator;

/// How many allocations `f` made on this thread.
fn allocations_in(f: impl FnOnce()) -> u64 {
    drivebus_alloc_count::measure(f).allocations
}

#[test]
fn serial_codecs_do_not_allocate() {
    // The counter itself works.
    assert!(allocations_in(|| drop(black_box(vec![1u8; 16]))) >= 1);

    // Inputs are prepared outside the measured sections.
    let d = Mrj4Dialect::MR_J4;
    let s0 = StationAddr::One(Station::ZERO);
    let speed_reply: &[u8] = b"\x020A0000000005DC\x03E0";
    let mut stream = Vec::new();
    for _ in 0..8 {
        stream.extend_from_slice(b"\x01001\x0281\x03FF");
        stream.extend_from_slice(b"noise");
        stream.extend_from_slice(speed_reply);
    }
    let path = PropertyPath::new("axis0.encoder.pos_estimate").unwrap();
    let replies: &[u8] =
        b"1.250000 -0.500000*14\r\n24.000000\r\nunknown command\r\nencoder set to 5\r\n";

    let mrj4 = allocations_in(|| {
        for item in StatusItem::ALL {
            let frame = Request::StatusValue(*item).to_frame(s0, &d).unwrap();
            let wire = frame.encode();
            let back = CommandFrame::decode(black_box(wire.as_bytes())).unwrap();
            black_box(Request::from_frame(&back, &d).unwrap());
        }
        let write = Request::SetInputDevices(InputDevices::SON | InputDevices::LSP);
        black_box(write.to_frame(StationAddr::Broadcast, &d).unwrap().encode());
        let reply = ResponseFrame::decode(black_box(speed_reply)).unwrap();
        black_box(
            Request::StatusValue(StatusItem::MotorSpeed)
                .decode_reply(&reply, &d)
                .unwrap(),
        );
        let mut decoder = FrameDecoder::new();
        for chunk in stream.chunks(7) {
            for ev in decoder.events(chunk) {
                black_box(ev);
            }
        }
    });
    assert_eq!(mrj4, 0, "MR-J4 encode/decode allocated");

    let ascii = allocations_in(|| {
        let mut line = AsciiLine::new();
        let cmds = [
            Command::Velocity {
                axis: 0,
                vel_turns_s: 2.5,
                torque_ff_nm: Some(-0.125),
            },
            Command::Position {
                axis: 1,
                pos_turns: 1.0e-3,
                vel_ff_turns_s: Some(3.0),
                torque_ff_nm: None,
            },
            Command::Read { path },
            Command::Write {
                path,
                value: PropertyValue::Float(12.75),
            },
            Command::SetLinearCount {
                axis: 0,
                count: -42,
            },
        ];
        for cmd in &cmds {
            cmd.write_line(&BuildOptions::V05, &mut line).unwrap();
            black_box(parse_command(line.as_bytes(), 2).unwrap());
        }
        Reply::Feedback {
            pos_turns: 1.5,
            vel_turns_s: -2.0,
        }
        .write_line(true, &mut line)
        .unwrap();
        black_box(&line);
        let mut splitter = LineSplitter::new(SplitterOptions::HOST);
        for chunk in replies.chunks(5) {
            let mut input = chunk;
            while let Some(ev) = splitter.next_event(&mut input) {
                if let LineEvent::Line(l) = ev {
                    black_box(parse_reply(l).unwrap());
                }
            }
        }
    });
    assert_eq!(ascii, 0, "ASCII build/split/parse allocated");
}
