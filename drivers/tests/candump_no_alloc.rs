//! Reading and writing a candump log allocates nothing per record: `LogReader::next_record`
//! parses each line where it lies in the reader's buffer (the interface name borrowed from it),
//! and `LogWriter::write_ref` reuses its line. A counting global allocator around a thousand
//! records, after one warm-up record.

use std::io::BufReader;

use drivebus_drivers::can::candump::{LogReader, LogWriter};

#[global_allocator]
static ALLOCATOR: drivebus_alloc_count::CountingAllocator = drivebus_alloc_count::CountingAllocator;

/// A log of `n` lines over two interfaces, with data, remote, error and FD frames, a direction
/// flag and padding.
fn log(n: usize) -> String {
    let kinds = [
        "vcan0 061#0000000008000100",
        "  can1 009#69B9343A566FB13D R",
        "vcan0 7FF#R",
        "vcan0 20000040#0000000000000000",
        "vcan0 123##1AABB",
        "can1 12345678#0102.03 T",
    ];
    (0..n)
        .map(|i| {
            format!(
                "(1700000000.{:06}) {}\n",
                i % 1_000_000,
                kinds[i % kinds.len()]
            )
        })
        .collect()
}

#[test]
fn next_record_and_write_ref_allocate_nothing_per_record() {
    let text = log(1001);
    // A buffer smaller than the log: lines are parsed in place across many fills (and a few
    // that span two fills are copied into the reader's own line, grown once).
    let mut reader = LogReader::new(BufReader::with_capacity(4096, text.as_bytes()));
    let mut writer = LogWriter::with_interfaces(std::io::sink(), &["vcan0", "can1"]);
    let first = reader
        .next_record()
        .expect("a record")
        .expect("a good line");
    writer.write_ref(&first).expect("write");
    let m = drivebus_alloc_count::measure(|| {
        let mut records = 0usize;
        while let Some(item) = reader.next_record() {
            let record = item.expect("a good line");
            writer.write_ref(&record).expect("write");
            records += 1;
        }
        records
    });
    assert_eq!(m.value, 1000);
    assert_eq!(
        m.allocations, 0,
        "{} allocations for 1000 records",
        m.allocations
    );
}
