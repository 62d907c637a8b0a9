//! The fast-loop I/O calls that the control cycle makes every lift cycle allocate nothing and log
//! nothing, when they succeed and on every failure the cycle can meet (docs/architecture.md "The data path
//! of one control cycle"): a counting global allocator and a counting log subscriber around
//! `AnalogOut::set_volts` and `EncoderIn::read_position` on each real backend over a fake sysfs
//! tree in a temporary folder (IIO DAC, counter) and on the simulated lines, and around
//! `PulseTrainOut::set_rate_pps` on sysfs PWM and the simulated pulse line. Each call is made
//! once to warm up, then once counted.
//!
//! Failures covered: a DAC value file that went away, one that cannot be opened for writing (a
//! folder in its place), one whose write the device refuses (`/dev/full`), volts out of range, a
//! DAC code beyond the DAC, non-finite volts; a count file that went away, one that cannot be
//! read (a folder in its place), counts that do not parse (letters, a sign, empty, not UTF-8, too
//! long, a fraction), a count above the ceiling; pulse rates above the limit or non-finite, a PWM
//! attribute that went away. The simulated lines have no failure injection; their refusals are
//! covered.

use std::path::Path;

use drivebus_alloc_count::CountingLog;
use drivebus_drivers::mrj4::io::counter::{CounterConfig, CounterEncoder};
use drivebus_drivers::mrj4::io::iio_dac::{IioDac, IioDacConfig};
use drivebus_drivers::mrj4::io::pwm::{PwmPulseConfig, PwmPulseTrain, SecondLine};
use drivebus_drivers::mrj4::io::simulated::{analog_line, encoder_line, pulse_line};
use drivebus_drivers::mrj4::io::{
    AnalogOut, EncoderIn, EncoderScaling, FastIoError, PulseTrainOut, VoltRange, fake_sysfs,
};
use drivebus_drivers::mrj4::settings::{GearSettings, PulseForm};

#[global_allocator]
static ALLOCATOR: drivebus_alloc_count::CountingAllocator = drivebus_alloc_count::CountingAllocator;

/// Run `f` with counting on; returns its result, the allocations and the log events it made.
fn counted<T>(f: impl FnOnce() -> T) -> (T, u64, u64) {
    let m = drivebus_alloc_count::measure(f);
    (m.value, m.allocations, m.log_events)
}

/// Assert that one counted call allocated and logged nothing.
fn assert_quiet<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let (out, allocations, logs) = counted(f);
    assert_eq!(allocations, 0, "{what}: {allocations} allocations");
    assert_eq!(logs, 0, "{what}: {logs} log events");
    out
}

/// Make the call once to warm up, then once counted: it must allocate and log nothing.
fn quiet<T>(what: &str, mut f: impl FnMut() -> T) -> T {
    let _ = f();
    assert_quiet(what, f)
}

/// The OS error code of a `Sysfs` error (panics on any other error: a test failure).
fn os_error(err: &FastIoError) -> Option<i32> {
    match err {
        FastIoError::Sysfs { source, .. } => source.raw_os_error(),
        other => panic!("not a sysfs I/O error: {other}"),
    }
}

fn read_trimmed(path: &Path) -> String {
    std::fs::read_to_string(path)
        .expect("read attribute")
        .trim()
        .to_owned()
}

/// Replace the file at `path` by an empty folder (writing and reading it then fails).
fn folder_in_place_of(path: &Path) {
    std::fs::remove_file(path).expect("remove attribute");
    std::fs::create_dir(path).expect("folder in its place");
}

fn gear_scaling() -> EncoderScaling {
    EncoderScaling::from_settings(&GearSettings {
        cmx: 1,
        cdv: 1,
        ..GearSettings::default()
    })
    .expect("gear")
}

#[test]
fn the_counters_see_allocations_and_log_events() {
    let _log = tracing::subscriber::set_default(CountingLog);
    let (v, allocations, _) = counted(|| Vec::<u8>::with_capacity(16));
    assert!(allocations >= 1, "a Vec allocation is counted");
    drop(v);
    let err = FastIoError::Config("open-time errors may allocate".into());
    let (text, allocations, _) = counted(|| err.to_string());
    assert!(allocations >= 1, "formatting an error is counted: {text}");
    let ((), _, logs) = counted(|| tracing::warn!("counted"));
    assert_eq!(logs, 1, "a log event is counted");
}

#[test]
fn iio_dac_set_volts_allocates_nothing_on_success_or_failure() {
    let _log = tracing::subscriber::set_default(CountingLog);
    let root = tempfile::tempdir().expect("tempdir");
    fake_sysfs::dac_channel(root.path(), 0, 1, true).expect("fake DAC");
    let raw = fake_sysfs::dac_attr(root.path(), 0, 1, "raw");
    // 0..2.5 V at the pin behind a x8 stage offset by -10 V: -10..+10 V at the terminal.
    let mut config = IioDacConfig::new(0, 1, VoltRange::new(-10.0, 10.0).expect("range"));
    config.sysfs_root = root.path().to_owned();
    config.terminal_gain = 8.0;
    config.terminal_offset_v = -10.0;
    let mut dac = IioDac::open(&config).expect("open");

    for volts_v in [-10.0, -2.5, 0.0, 3.3, 9.99, -9.99] {
        let produced = quiet("set_volts in range", || dac.set_volts(volts_v)).expect("written");
        assert!(
            (produced - volts_v).abs() < 0.005,
            "{volts_v} V -> {produced} V"
        );
        let code = dac.code_for(volts_v);
        assert_eq!(read_trimmed(&raw), format!("{code}"), "{volts_v} V");
    }
    let before = read_trimmed(&raw);

    for volts_v in [10.5, -10.01, 1.0e300] {
        let err = quiet("volts out of range", || dac.set_volts(volts_v)).expect_err("refused");
        assert!(
            matches!(err, FastIoError::VoltsOutOfRange { volts_v: v, min_v, max_v, .. }
                if v == volts_v && min_v == -10.0 && max_v == 10.0),
            "{err}"
        );
        let msg = err.to_string();
        assert!(
            msg.contains("iio:device0/out_voltage1")
                && msg.contains(&format!("{volts_v}"))
                && msg.contains("-10 V ..= 10 V"),
            "{msg}"
        );
    }
    for value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let err = quiet("non-finite volts", || dac.set_volts(value)).expect_err("refused");
        assert!(matches!(err, FastIoError::NotFinite { .. }), "{err}");
        assert!(
            err.to_string().contains("iio:device0/out_voltage1"),
            "{err}"
        );
    }
    // +10 V needs code 4096, one past the 12-bit DAC.
    let err = quiet("code beyond the DAC", || dac.set_volts(10.0)).expect_err("refused");
    assert!(
        matches!(
            err,
            FastIoError::RawOutOfRange {
                raw: 4096,
                raw_min: 0,
                raw_max: 4095,
                ..
            }
        ),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("iio:device0/out_voltage1") && msg.contains("4096") && msg.contains("4095"),
        "{msg}"
    );
    assert_eq!(read_trimmed(&raw), before, "refused values are not written");

    std::fs::remove_file(&raw).expect("remove raw");
    let err = quiet("DAC value file gone", || dac.set_volts(1.0)).expect_err("gone");
    assert_eq!(os_error(&err), Some(libc::ENOENT), "{err}");
    assert!(err.to_string().contains("out_voltage1_raw"), "{err}");

    std::fs::write(&raw, "0\n").expect("restore raw");
    folder_in_place_of(&raw);
    let err = quiet("DAC value file not writable", || dac.set_volts(1.0)).expect_err("folder");
    assert_eq!(os_error(&err), Some(libc::EISDIR), "{err}");
    std::fs::remove_dir(&raw).expect("remove folder");

    // A write the device refuses: /dev/full opens but answers ENOSPC.
    std::os::unix::fs::symlink("/dev/full", &raw).expect("raw -> /dev/full");
    let err = quiet("DAC write refused", || dac.set_volts(1.0)).expect_err("ENOSPC");
    assert_eq!(os_error(&err), Some(libc::ENOSPC), "{err}");
    assert!(err.to_string().contains("out_voltage1_raw"), "{err}");
    std::fs::remove_file(&raw).expect("remove symlink");

    std::fs::write(&raw, "0\n").expect("restore raw");
    quiet("set_volts after recovery", || dac.set_volts(1.0)).expect("written again");
    assert_eq!(read_trimmed(&raw), format!("{}", dac.code_for(1.0)));
}

#[test]
fn counter_read_position_allocates_nothing_on_success_or_failure() {
    let _log = tracing::subscriber::set_default(CountingLog);
    let root = tempfile::tempdir().expect("tempdir");
    fake_sysfs::counter_count(root.path(), 0, 0, 100, Some(999)).expect("fake counter");
    let count = fake_sysfs::count_dir(root.path(), 0, 0).join("count");
    let mut config = CounterConfig::new(0, 0);
    config.sysfs_root = root.path().to_owned();
    let mut enc = CounterEncoder::open(&config, gear_scaling()).expect("open");
    let set = |value: &str| std::fs::write(&count, value).expect("write count");

    // Forward, forward across the ceiling (999 -> 0), back across zero.
    for (value, total) in [
        ("400\n", 300),
        ("800\n", 700),
        ("20\n", 920),
        ("980\n", 880),
    ] {
        set(value);
        let p = quiet("read_position", || enc.read_position()).expect("read");
        assert_eq!(p.counts, total, "after {value:?}");
    }

    std::fs::remove_file(&count).expect("remove count");
    let err = quiet("count file gone", || enc.read_position()).expect_err("gone");
    assert_eq!(os_error(&err), Some(libc::ENOENT), "{err}");
    assert!(err.to_string().contains("count0/count"), "{err}");

    std::fs::write(&count, "0\n").expect("restore count");
    folder_in_place_of(&count);
    let err = quiet("count file unreadable", || enc.read_position()).expect_err("folder");
    assert_eq!(os_error(&err), Some(libc::EISDIR), "{err}");
    std::fs::remove_dir(&count).expect("remove folder");

    let too_long = format!("{}\n", "1".repeat(80));
    let bad: [(&[u8], &str); 7] = [
        (b"abc\n", "abc"),
        (b"-5\n", "-5"),
        (b"\n", ""),
        (b"", ""),
        (b"12\xff\n", "12"),
        (too_long.as_bytes(), "1111"),
        (b"1.5\n", "1.5"),
    ];
    for (text, shown) in bad {
        std::fs::write(&count, text).expect("write count");
        let err = quiet("count does not parse", || enc.read_position()).expect_err("refused");
        assert!(
            matches!(&err, FastIoError::Parse { expected: "an unsigned integer", text: t, .. }
                if t.as_str().starts_with(shown)),
            "{err}"
        );
        let msg = err.to_string();
        assert!(msg.contains("count0/count") && msg.contains(shown), "{msg}");
    }

    set("1000\n");
    let err = quiet("count above the ceiling", || enc.read_position()).expect_err("refused");
    assert!(
        matches!(
            err,
            FastIoError::CountAboveCeiling {
                count: 1000,
                ceiling: 999,
                ..
            }
        ),
        "{err}"
    );

    // The failures left the position where it was: 980 -> 990 is +10.
    set("990\n");
    let p = quiet("read_position after recovery", || enc.read_position()).expect("read");
    assert_eq!(p.counts, 890);
}

#[test]
fn simulated_lines_allocate_nothing_on_success_or_refusal() {
    let _log = tracing::subscriber::set_default(CountingLog);
    let (mut out, terminal) =
        analog_line("lift0/VC", VoltRange::new(-10.0, 10.0).expect("range")).expect("line");
    for volts_v in [-3.5, 0.0, 10.0] {
        quiet("simulated set_volts", || out.set_volts(volts_v)).expect("written");
        assert_eq!(terminal.volts(), volts_v);
    }
    let err = quiet("simulated volts out of range", || out.set_volts(-10.5)).expect_err("refused");
    assert!(
        matches!(err, FastIoError::VoltsOutOfRange { .. }) && err.to_string().contains("lift0/VC"),
        "{err}"
    );
    let err = quiet("simulated non-finite volts", || out.set_volts(f64::NAN)).expect_err("refused");
    assert!(matches!(err, FastIoError::NotFinite { .. }), "{err}");
    assert_eq!(terminal.volts(), 10.0, "refused values are not written");

    let (source, mut input) = encoder_line(gear_scaling());
    for counts in [0, 4_194_304, -17] {
        source.set_counts(counts);
        let p = quiet("simulated read_position", || input.read_position()).expect("read");
        assert_eq!(p.counts, counts);
    }

    let (mut pulse, line) = pulse_line("lift0/PP", PulseForm::PulseSign, 200_000.0);
    for rate_pps in [10_000.0, -3_000.0, 0.0] {
        quiet("simulated set_rate_pps", || pulse.set_rate_pps(rate_pps)).expect("written");
        assert_eq!(line.rate_pps(), rate_pps);
    }
    let err = quiet("simulated rate too high", || pulse.set_rate_pps(200_001.0)).expect_err("no");
    assert!(
        matches!(err, FastIoError::RateTooHigh { .. }) && err.to_string().contains("lift0/PP"),
        "{err}"
    );
    let err = quiet("simulated non-finite rate", || {
        pulse.set_rate_pps(f64::INFINITY)
    });
    assert!(matches!(err, Err(FastIoError::NotFinite { .. })), "{err:?}");
}

fn pwm_config(root: &Path, form: PulseForm, second_line: SecondLine) -> PwmPulseConfig {
    PwmPulseConfig {
        sysfs_root: root.to_owned(),
        ..PwmPulseConfig::new(0, 0, second_line, form, 200_000.0)
    }
}

#[test]
fn sysfs_pwm_set_rate_pps_allocates_nothing_on_success_or_failure() {
    let _log = tracing::subscriber::set_default(CountingLog);
    let root = tempfile::tempdir().expect("tempdir");
    fake_sysfs::pwm_chip(root.path(), 0, &[0, 1]).expect("fake PWM chip");
    fake_sysfs::gpio(root.path(), 17).expect("fake GPIO");
    let pwm0 = fake_sysfs::pwm_chip_dir(root.path(), 0).join("pwm0");
    let pwm1 = fake_sysfs::pwm_chip_dir(root.path(), 0).join("pwm1");
    let sign = root.path().join("class/gpio/gpio17/value");

    // The backends write only what changes: each step differs from the one before, and the
    // whole sequence runs once to warm up before it runs counted.
    let steps = [10_000.0, -3_000.0, 50_000.0, 0.0, 1_000.0];
    let mut out = PwmPulseTrain::open(&pwm_config(
        root.path(),
        PulseForm::PulseSign,
        SecondLine::Gpio { number: 17 },
    ))
    .expect("open pulse + sign");
    for rate_pps in steps {
        out.set_rate_pps(rate_pps).expect("warm-up");
    }
    for rate_pps in steps {
        let got = assert_quiet("pulse + sign", || out.set_rate_pps(rate_pps)).expect("written");
        assert!((got - rate_pps).abs() < 0.01, "{rate_pps} -> {got}");
        let running = rate_pps != 0.0;
        assert_eq!(
            read_trimmed(&pwm0.join("enable")),
            if running { "1" } else { "0" }
        );
        if running {
            let period_ns = (1.0e9 / f64::abs(rate_pps)).round();
            assert_eq!(read_trimmed(&pwm0.join("period")), format!("{period_ns}"));
            assert_eq!(read_trimmed(&sign), if rate_pps > 0.0 { "1" } else { "0" });
        }
    }
    let err = quiet("rate too high", || out.set_rate_pps(-200_001.0)).expect_err("refused");
    assert!(
        matches!(err, FastIoError::RateTooHigh { max_pps, .. } if max_pps == 200_000.0)
            && err.to_string().contains("pwmchip0/pwm0"),
        "{err}"
    );
    let err = quiet("non-finite rate", || out.set_rate_pps(f64::NAN)).expect_err("refused");
    assert!(matches!(err, FastIoError::NotFinite { .. }), "{err}");
    std::fs::remove_file(pwm0.join("period")).expect("remove period");
    // 1 kpps is running: a new rate must write the period, which went away.
    let err = quiet("PWM period file gone", || out.set_rate_pps(2_000.0)).expect_err("gone");
    assert_eq!(os_error(&err), Some(libc::ENOENT), "{err}");
    assert!(err.to_string().contains("pwm0/period"), "{err}");
    drop(out);
    std::fs::write(pwm0.join("period"), "0\n").expect("restore period");

    let mut out = PwmPulseTrain::open(&pwm_config(
        root.path(),
        PulseForm::ForwardReverse,
        SecondLine::PwmChannel { channel: 1 },
    ))
    .expect("open forward/reverse");
    let steps = [50_000.0, -50_000.0, -20_000.0, 0.0];
    for rate_pps in steps {
        out.set_rate_pps(rate_pps).expect("warm-up");
    }
    for rate_pps in steps {
        assert_quiet("forward/reverse", || out.set_rate_pps(rate_pps)).expect("written");
        let (on, off) = if rate_pps > 0.0 {
            (&pwm0, &pwm1)
        } else {
            (&pwm1, &pwm0)
        };
        if rate_pps != 0.0 {
            assert_eq!(read_trimmed(&on.join("enable")), "1", "{rate_pps}");
        }
        assert_eq!(read_trimmed(&off.join("enable")), "0", "{rate_pps}");
    }
}
