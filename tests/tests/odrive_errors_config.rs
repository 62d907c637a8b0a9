//! The error dump and configuration access of the ODrive drivers against the mock boards:
//! over CAN on the in-process virtual bus (a real-time mock) and over ASCII on a pseudo-terminal;
//! the refusals the CLI tests do not reach (docs/odrive.md §5 "Error words of an axis", §11).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use drivebus_drivers::can::VirtualBus;
use drivebus_drivers::odrive::ascii::{AsciiOdrive, ODRIVE_FRAMING};
use drivebus_drivers::odrive::config::{
    AsciiConfig, CanConfig, ConfigAccess, ConfigError, EndpointTable, ops,
};
use drivebus_drivers::odrive::{AxisConfig, MonotonicClock, OdriveBus, read_errors_can};
use drivebus_drivers::serial::{SerialStream, open_port, pty_pair};
use drivebus_drivers::sim::odrive::{
    AsciiMock, FaultAction, InjectedError, MockAxisConfig, MockConfig, MockOdrive, realtime,
};
use drivebus_protocol::odrive::can::{AxisState, Dialect, NodeId};
use drivebus_protocol::odrive::config::ConfigValue;

const T: Duration = Duration::from_secs(2);

fn n(id: u8) -> NodeId {
    NodeId::new(id).unwrap()
}

fn names(r: &drivebus_drivers::odrive::ErrorReport, word: &str) -> Vec<&'static str> {
    r.readings
        .iter()
        .find(|x| x.source.name == word)
        .map(|x| x.names().collect())
        .unwrap_or_default()
}

#[tokio::test]
async fn every_error_word_over_can_in_both_dialects() {
    for dialect in [Dialect::V05, Dialect::V06] {
        let bus = VirtualBus::new("verr");
        let cfg = match dialect {
            Dialect::V05 => MockConfig::v05(n(0), n(1)),
            Dialect::V06 => MockConfig::v06(n(0)),
        };
        let mut mock = MockOdrive::new(bus.socket(), cfg.map_axes(MockAxisConfig::calibrated));
        mock.apply(FaultAction::RaiseError {
            node: n(0),
            error: InjectedError::MotorOverTemp,
        });
        let rt = realtime::spawn(vec![mock]);
        let mut od = OdriveBus::new(bus.socket(), dialect, Arc::new(MonotonicClock::new()));
        od.add_axis(n(0), AxisConfig::default()).unwrap();
        let r = read_errors_can(&mut od, n(0), T).await.unwrap();
        assert!(r.has_error(), "{dialect}: {r:?}");
        match dialect {
            Dialect::V05 => {
                assert_eq!(r.readings.len(), 5);
                assert_eq!(names(&r, "axis"), ["MOTOR_FAILED"]);
                assert_eq!(names(&r, "motor"), ["MOTOR_THERMISTOR_OVER_TEMP"]);
                assert!(names(&r, "encoder").is_empty());
            }
            Dialect::V06 => {
                assert_eq!(r.readings.len(), 3);
                assert!(
                    names(&r, "active_errors").contains(&"MOTOR_OVER_TEMP"),
                    "{r:?}"
                );
            }
        }
        rt.stop();
    }
}

const TABLE_06: &str = r#"{"fw_version": "0.6.11", "hw_version": "4.4.58", "endpoints": {
    "axis0.controller.config.vel_limit": {"id": 116, "type": "float"},
    "serial_number": {"id": 3, "type": "uint64"},
    "save_configuration": {"id": 4, "type": "function", "inputs": [], "outputs": []}}}"#;

#[tokio::test]
async fn can_configuration_refuses_what_it_cannot_do() {
    let bus = VirtualBus::new("vcfg");
    let mock = MockOdrive::new(bus.socket(), MockConfig::v06(n(0)));
    let endpoints = mock.endpoints_json();
    let rt = realtime::spawn(vec![mock]);
    let mut od = OdriveBus::new(bus.socket(), Dialect::V06, Arc::new(MonotonicClock::new()));
    od.add_axis(n(0), AxisConfig::default()).unwrap();
    assert!(matches!(
        CanConfig::open(&mut od, n(0), None, T).await,
        Err(ConfigError::NeedsEndpointTable)
    ));
    // The mock's own table works; this hand-written one names ids the mock does not have for
    // the non-value entries, which are refused before anything is sent.
    let own = EndpointTable::from_json("mock", &endpoints).unwrap();
    let vel_id = own.value("axis0.controller.config.vel_limit").unwrap().0;
    let t = EndpointTable::from_json("t", &TABLE_06.replace("116", &vel_id.to_string())).unwrap();
    let mut acc = CanConfig::open(&mut od, n(0), Some(t), T).await.unwrap();
    assert!(matches!(
        ops::get(&mut acc, "save_configuration").await,
        Err(ConfigError::NotAValue { .. })
    ));
    assert!(matches!(
        ops::get(&mut acc, "serial_number").await,
        Err(ConfigError::Unsupported { .. })
    ));
    let s = ops::set(&mut acc, "axis0.controller.config.vel_limit", "6.5")
        .await
        .unwrap();
    assert_eq!(s.after, ConfigValue::Float(6.5));
    assert_eq!(acc.serial_number().await.unwrap(), 0x3A5F_1234_5678);
    // Saved values survive a reboot (Reboot action 1), erase brings the default back.
    acc.save().await.unwrap();
    drop(acc);
    let vel = || {
        rt.with(0, |b| b.property("axis0.controller.config.vel_limit"))
            .flatten()
            .map(|(_, v)| v)
    };
    wait_for(|| vel() == Some(ConfigValue::Float(6.5)) && booted(&rt)).await;
    rt.with(0, |b| b.erase_configuration());
    wait_for(|| vel() == Some(ConfigValue::Float(10.0))).await;
    rt.stop();

    // 0.5 has no endpoint access over CAN.
    let bus = VirtualBus::new("vcfg5");
    let mut od = OdriveBus::new(bus.socket(), Dialect::V05, Arc::new(MonotonicClock::new()));
    od.add_axis(n(0), AxisConfig::default()).unwrap();
    let e = CanConfig::open(&mut od, n(0), None, T).await.unwrap_err();
    assert!(e.to_string().contains("use --serial"), "{e}");
}

fn booted<B: drivebus_drivers::can::CanBus + Send + 'static>(
    rt: &realtime::RealtimeMock<B>,
) -> bool {
    rt.with(0, |b| b.counters().reboots >= 1).unwrap_or(false)
}

/// Wait (bounded, 5 s of 10 ms polls) until `done` holds.
async fn wait_for(done: impl Fn() -> bool) {
    for _ in 0..500 {
        if done() {
            return;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!("condition not met within 5 s");
}

fn ascii_link(cfg: MockConfig) -> (AsciiOdrive<SerialStream>, Arc<Mutex<AsciiMock>>) {
    let dialect = cfg.dialect;
    let pair = pty_pair().unwrap();
    let mock = Arc::new(Mutex::new(AsciiMock::new(cfg)));
    drivebus_drivers::sim::odrive::ascii::serve(Arc::clone(&mock), pair.device_end);
    let opened = open_port(&pair.path, &ODRIVE_FRAMING).unwrap();
    drop(pair.host_end);
    let mut od = AsciiOdrive::new(opened.stream, dialect);
    od.set_reply_timeout(Duration::from_secs(1));
    (od, mock)
}

#[tokio::test]
async fn ascii_errors_of_0_6_and_saving_while_armed_on_0_5() {
    let (mut od, mock) = ascii_link(MockConfig::v06(n(0)));
    mock.lock()
        .unwrap()
        .board_mut()
        .raise_error(n(0), InjectedError::EncoderFailure);
    let r = od.read_errors(0).await.unwrap();
    assert!(r.has_error());
    assert!(
        names(&r, "active_errors").contains(&"MISSING_ESTIMATE"),
        "{r:?}"
    );
    assert_eq!(od.serial_number().await.unwrap(), 0x3A5F_1234_5678);
    let mut acc = AsciiConfig::new(&mut od);
    let g = ops::get(&mut acc, "axis0.config.can.node_id")
        .await
        .unwrap();
    assert_eq!(g.value, ConfigValue::Int(0));

    let (mut od, _mock) =
        ascii_link(MockConfig::v05(n(0), n(1)).map_axes(MockAxisConfig::calibrated));
    od.request_state(0, AxisState::ClosedLoopControl, T)
        .await
        .unwrap();
    let mut acc = AsciiConfig::new(&mut od);
    let e = acc.save().await.unwrap_err();
    assert!(
        matches!(e, ConfigError::ArmedWhileSaving { axis: 0, .. }),
        "{e}"
    );
    assert_eq!(acc.serial_number().await.unwrap(), 0x3A5F_1234_5678);
}
