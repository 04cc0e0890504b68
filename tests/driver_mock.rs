//! The driver against embedded-hal-mock: the exact bytes on the bus, PEC bytes included.
//!
//! The address and the codes are defined again (in `tests/common`), the layouts and the PEC
//! here, not taken from the crate: the PEC comes from the independent `crc` crate's
//! `CRC_8_SMBUS`, so a wrong constant or a wrong CRC in the crate cannot pass its own test.

use std::cell::Cell;
use std::rc::Rc;

use embedded_hal::i2c::ErrorKind;
use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
use hull_controller::driver::{Error, HullController};
use hull_controller::wire::response::{BatteryStatus, BatteryType, FixType};
use hull_controller::wire::{Axis, LightMode, Percent, Status};

mod common;
use common::code::*;
use common::ADDR;

const SMBUS: crc::Crc<u8> = crc::Crc::<u8>::new(&crc::CRC_8_SMBUS);

fn crc8(bytes: &[u8]) -> u8 {
    SMBUS.checksum(bytes)
}

/// PEC of a write: CRC(addr<<1 | 0, bytes…).
fn write_pec(addr: u8, bytes: &[u8]) -> u8 {
    let mut all = vec![addr << 1];
    all.extend_from_slice(bytes);
    crc8(&all)
}

/// PEC of a combined write-then-read: CRC(addr<<1 | 0, code, addr<<1 | 1, response…).
fn read_pec(addr: u8, code: u8, response: &[u8]) -> u8 {
    let mut all = vec![addr << 1, code, (addr << 1) | 1];
    all.extend_from_slice(response);
    crc8(&all)
}

fn with_pec(addr: u8, bytes: &[u8]) -> Vec<u8> {
    let mut v = bytes.to_vec();
    v.push(write_pec(addr, bytes));
    v
}

fn response_with_pec(addr: u8, code: u8, response: &[u8]) -> Vec<u8> {
    let mut v = response.to_vec();
    v.push(read_pec(addr, code, response));
    v
}

fn pct(v: i8) -> Percent {
    Percent::new(v).unwrap()
}

type Driver = HullController<Mock>;
type Call = fn(&mut Driver) -> Result<(), Error<ErrorKind>>;

/// Every command, with the bytes it must write.
fn commands() -> Vec<(&'static str, Call, [u8; 2])> {
    vec![
        ("move +50", |d| d.tracks_move(pct(50)), [TRACKS_MOVE, 150]),
        ("move -100", |d| d.tracks_move(pct(-100)), [TRACKS_MOVE, 0]),
        (
            "move_percent 100",
            |d| d.tracks_move_percent(100),
            [TRACKS_MOVE, 200],
        ),
        ("turn -20", |d| d.tracks_turn(pct(-20)), [TRACKS_TURN, 80]),
        (
            "turn_percent 0",
            |d| d.tracks_turn_percent(0),
            [TRACKS_TURN, 100],
        ),
        (
            "rotate +1",
            |d| d.turret_rotate(pct(1)),
            [TURRET_ROTATE, 101],
        ),
        (
            "rotate_percent -99",
            |d| d.turret_rotate_percent(-99),
            [TURRET_ROTATE, 1],
        ),
        (
            "elevate +100",
            |d| d.turret_elevate(pct(100)),
            [TURRET_ELEVATE, 200],
        ),
        (
            "elevate_percent -50",
            |d| d.turret_elevate_percent(-50),
            [TURRET_ELEVATE, 50],
        ),
        (
            "set_speed turn",
            |d| d.set_speed(Axis::Turn, pct(7)),
            [TRACKS_TURN, 107],
        ),
        ("laser on", |d| d.laser(true), [LASER, 1]),
        ("laser off", |d| d.laser(false), [LASER, 0]),
        ("ir on", |d| d.ir(true), [IR, 1]),
        ("ir off", |d| d.ir(false), [IR, 0]),
        ("fire 128", |d| d.fire(128), [CANNON_FIRE, 128]),
        ("fire 255", |d| d.fire(255), [CANNON_FIRE, 255]),
        ("fire 0", |d| d.fire(0), [CANNON_FIRE, 0]),
        (
            "front off",
            |d| d.front_lights(LightMode::Off),
            [FRONT_LIGHTS, 0],
        ),
        (
            "front on",
            |d| d.front_lights(LightMode::On),
            [FRONT_LIGHTS, 1],
        ),
        (
            "front blink",
            |d| d.front_lights(LightMode::Blink),
            [FRONT_LIGHTS, 2],
        ),
        (
            "rear on",
            |d| d.rear_lights(LightMode::On),
            [REAR_LIGHTS, 1],
        ),
        (
            "rear blink",
            |d| d.rear_lights(LightMode::Blink),
            [REAR_LIGHTS, 2],
        ),
        ("estop", |d| d.emergency_stop(), [EMERGENCY_STOP, 0]),
        ("resume", |d| d.resume(), [EMERGENCY_STOP, 1]),
    ]
}

#[track_caller]
fn check_command(addr: u8, pec: bool, name: &str, call: Call, bytes: [u8; 2]) {
    let expected = if pec {
        with_pec(addr, &bytes)
    } else {
        bytes.to_vec()
    };
    let mut d =
        HullController::new_with_address(Mock::new(&[Transaction::write(addr, expected)]), addr);
    d.enable_pec(pec);
    assert_eq!(call(&mut d), Ok(()), "{name}");
    d.destroy().done();
}

#[test]
fn every_command_without_pec() {
    for (name, call, bytes) in commands() {
        check_command(ADDR, false, name, call, bytes);
    }
}

#[test]
fn every_command_with_pec() {
    for (name, call, bytes) in commands() {
        check_command(ADDR, true, name, call, bytes);
    }
}

#[test]
fn pec_covers_the_address_byte() {
    // Same bytes to 0x09: another PEC.
    assert_ne!(write_pec(0x08, &[0x20, 150]), write_pec(0x09, &[0x20, 150]));
    for (name, call, bytes) in commands() {
        check_command(0x09, true, name, call, bytes);
        check_command(0x77, false, name, call, bytes);
    }
}

#[test]
fn independent_crc_matches_the_spec_check_value() {
    assert_eq!(crc8(b"123456789"), 0xF4);
    // The spec's "move forward 50 %" write with PEC, by the catalogue entry.
    assert_eq!(
        with_pec(ADDR, &[0x20, 150]),
        vec![0x20, 150, crc8(&[0x10, 0x20, 150])]
    );
}

#[test]
fn new_uses_address_0x08() {
    let mut d = HullController::new(Mock::new(&[Transaction::write(
        0x08,
        vec![FRONT_LIGHTS, 1],
    )]));
    assert_eq!(d.address(), 0x08);
    assert!(!d.pec_enabled());
    d.front_lights(LightMode::On).unwrap();
    d.destroy().done();
}

const BATTERY: [u8; 5] = [0xB1, 0x04, 3, 1, 0];
const POSITION: [u8; 4] = [0xFE, 0xFF, 0x2C, 0x01];
const GPS: [u8; 8] = [0x20, 0x14, 0xF4, 0xFF, 35, 0, 2, 9];
const ALL: [u8; 16] = [
    0x21, 0x02, 0x01, 1, 3, 0, 0xFF, 0xFF, 0xCE, 50, 1, 0xFF, 1, 4, 3, 7,
];

/// Every query, its expected response and a check of the decoded value.
fn query_script(addr: u8, pec: bool) -> Vec<Transaction> {
    let t = |code: u8, resp: &[u8]| {
        let resp = if pec {
            response_with_pec(addr, code, resp)
        } else {
            resp.to_vec()
        };
        Transaction::write_read(addr, vec![code], resp)
    };
    vec![
        t(GET_BATTERY, &BATTERY),
        t(GET_POSITION, &POSITION),
        t(GET_CANNON, &[1]),
        t(GET_CANNON, &[0]),
        t(GET_GPS, &GPS),
        t(GET_ALL, &ALL),
        t(GET_STATUS, &[0xA9]),
    ]
}

fn run_queries(d: &mut Driver) {
    let b = d.battery().unwrap();
    assert_eq!(b.centivolts, 1201);
    assert_eq!(b.millivolts(), 12010);
    assert_eq!(b.kind, BatteryType::LiPo3S);
    assert!(b.relay);
    assert_eq!(b.status, BatteryStatus::Ok);

    let p = d.position().unwrap();
    assert_eq!((p.x, p.y), (-2, 300));

    assert!(d.cannon_ready().unwrap());
    assert!(!d.cannon_ready().unwrap());

    let g = d.gps().unwrap();
    assert_eq!((g.lat_centideg, g.lon_centideg, g.alt_m), (5152, -12, 35));
    assert_eq!(g.fix, FixType::Fix3D);
    assert_eq!(g.satellites, 9);

    let a = d.all_sensors().unwrap();
    assert_eq!(a.status, Status::CANNON_READY | Status::BATTERY_RELAY);
    assert_eq!(a.battery_centivolts, 0x0102);
    assert_eq!(a.battery_status, BatteryStatus::Low);
    assert_eq!((a.position.x, a.position.y), (3, -1));
    assert_eq!((a.left, a.right, a.rotate, a.elevate), (-50, 50, 1, -1));
    assert_eq!((a.fix, a.satellites), (FixType::Fix2D, 4));
    assert_eq!((a.last_error, a.sequence), (3, 7));

    let s = d.status().unwrap();
    assert_eq!(
        s,
        Status::EMERGENCY_STOP
            | Status::BATTERY_RELAY
            | Status::FRONT_LIGHT_ON
            | Status::CANNON_READY
    );
    assert_eq!(s.bits(), 0xA9);
}

#[test]
fn every_query_without_pec() {
    let mut d = HullController::new(Mock::new(&query_script(ADDR, false)));
    run_queries(&mut d);
    d.destroy().done();
}

#[test]
fn every_query_with_pec() {
    let mut d = HullController::new(Mock::new(&query_script(ADDR, true)));
    d.enable_pec(true);
    assert!(d.pec_enabled());
    run_queries(&mut d);
    d.destroy().done();
}

#[test]
fn every_query_with_pec_at_another_address() {
    let mut d = HullController::new_with_address(Mock::new(&query_script(0x2A, true)), 0x2A);
    d.enable_pec(true);
    run_queries(&mut d);
    d.destroy().done();
}

#[test]
fn bad_response_pec_is_an_error() {
    let good = read_pec(ADDR, GET_BATTERY, &BATTERY);
    let mut resp = BATTERY.to_vec();
    resp.push(good ^ 0x01);
    let mut d = HullController::new(Mock::new(&[Transaction::write_read(
        ADDR,
        vec![GET_BATTERY],
        resp,
    )]));
    d.enable_pec(true);
    assert_eq!(
        d.battery(),
        Err(Error::Pec {
            expected: good,
            received: good ^ 0x01
        })
    );
    d.destroy().done();
}

#[test]
fn corrupted_response_byte_fails_the_pec() {
    let good = read_pec(ADDR, GET_STATUS, &[0x21]);
    // The status byte flipped in transit; the PEC byte arrived intact.
    let mut d = HullController::new(Mock::new(&[Transaction::write_read(
        ADDR,
        vec![GET_STATUS],
        vec![0x23, good],
    )]));
    d.enable_pec(true);
    assert_eq!(
        d.status(),
        Err(Error::Pec {
            expected: read_pec(ADDR, GET_STATUS, &[0x23]),
            received: good
        })
    );
    d.destroy().done();
}

#[test]
fn response_pec_of_a_write_only_crc_is_rejected() {
    // A PEC computed without the read address byte (a common mistake) must not pass.
    let wrong = crc8(&[ADDR << 1, GET_CANNON, 1]);
    assert_ne!(wrong, read_pec(ADDR, GET_CANNON, &[1]));
    let mut d = HullController::new(Mock::new(&[Transaction::write_read(
        ADDR,
        vec![GET_CANNON],
        vec![1, wrong],
    )]));
    d.enable_pec(true);
    assert!(matches!(d.cannon_ready(), Err(Error::Pec { .. })));
    d.destroy().done();
}

#[test]
fn out_of_range_is_rejected_before_the_bus() {
    // No expectations: any bus call would fail `done()` or panic the mock.
    let mut d = HullController::new(Mock::new(&[]));
    for v in [101, 127, -101, -128] {
        assert_eq!(d.tracks_move_percent(v), Err(Error::InvalidInputData));
        assert_eq!(d.tracks_turn_percent(v), Err(Error::InvalidInputData));
        assert_eq!(d.turret_rotate_percent(v), Err(Error::InvalidInputData));
        assert_eq!(d.turret_elevate_percent(v), Err(Error::InvalidInputData));
        assert_eq!(
            d.set_speed_percent(Axis::Move, v),
            Err(Error::InvalidInputData)
        );
    }
    d.destroy().done();
}

#[test]
fn an_address_over_seven_bits_is_rejected_before_the_bus() {
    let mut d = HullController::new_with_address(Mock::new(&[]), 0x88);
    assert_eq!(d.laser(true), Err(Error::InvalidInputData));
    assert_eq!(d.status(), Err(Error::InvalidInputData));
    d.enable_pec(true);
    assert_eq!(d.battery(), Err(Error::InvalidInputData));
    d.destroy().done();
}

#[test]
fn bus_errors_are_passed_through() {
    let mut d = HullController::new(Mock::new(&[
        Transaction::write(ADDR, vec![LASER, 1]).with_error(ErrorKind::Other),
        Transaction::write_read(ADDR, vec![GET_STATUS], vec![0]).with_error(ErrorKind::Bus),
    ]));
    assert_eq!(d.laser(true), Err(Error::I2c(ErrorKind::Other)));
    assert_eq!(d.status(), Err(Error::I2c(ErrorKind::Bus)));
    d.destroy().done();
}

#[test]
fn errors_display_and_are_errors() {
    fn is_error<E: core::error::Error>(_: &E) {}
    let cases: [(Error<ErrorKind>, &str); 4] = [
        (Error::I2c(ErrorKind::Other), "I2C bus error"),
        (
            Error::Pec {
                expected: 0x12,
                received: 0x34,
            },
            "expected 0x12, received 0x34",
        ),
        (Error::InvalidInputData, "out of range"),
        (Error::TooSoon { wait_ms: 7 }, "7 ms"),
    ];
    for (e, text) in cases {
        is_error(&e);
        let shown = e.to_string();
        assert!(shown.contains(text), "{shown:?} lacks {text:?}");
    }
}

/// A test clock: shared milliseconds the test moves by hand.
#[derive(Clone, Default)]
struct TestClock(Rc<Cell<u32>>);

impl TestClock {
    fn set(&self, ms: u32) {
        self.0.set(ms);
    }
    fn clock(&self) -> impl FnMut() -> u32 {
        let c = self.0.clone();
        move || c.get()
    }
}

/// A `DelayNs` that records each call and moves the test clock by it.
struct TestDelay {
    clock: TestClock,
    calls: Vec<u32>,
}

impl embedded_hal::delay::DelayNs for TestDelay {
    fn delay_ns(&mut self, ns: u32) {
        self.calls.push(ns / 1_000_000);
        self.clock
            .set(self.clock.0.get().wrapping_add(ns / 1_000_000));
    }
    fn delay_ms(&mut self, ms: u32) {
        self.calls.push(ms);
        self.clock.set(self.clock.0.get().wrapping_add(ms));
    }
}

#[test]
fn spacing_refuses_a_call_within_20_ms_without_touching_the_bus() {
    let t = TestClock::default();
    t.set(1000);
    let mut d = HullController::new(Mock::new(&[
        Transaction::write(ADDR, vec![TRACKS_MOVE, 150]),
        Transaction::write_read(ADDR, vec![GET_STATUS], vec![0x01]),
        Transaction::write(ADDR, vec![EMERGENCY_STOP, 0]),
    ]))
    .with_spacing(t.clock());
    assert_eq!(d.ready_in_ms(), 0, "the first call goes at once");
    d.tracks_move(pct(50)).unwrap();
    t.set(1005);
    assert_eq!(d.ready_in_ms(), 15);
    assert_eq!(d.status(), Err(Error::TooSoon { wait_ms: 15 }));
    t.set(1019);
    assert_eq!(d.emergency_stop(), Err(Error::TooSoon { wait_ms: 1 }));
    t.set(1020);
    assert_eq!(d.status().unwrap(), Status::CANNON_READY);
    // Range checks come first: a bad argument is InvalidInputData, not TooSoon, and does not
    // count as a transaction.
    assert_eq!(d.tracks_move_percent(120), Err(Error::InvalidInputData));
    t.set(1045);
    d.emergency_stop().unwrap();
    let (d, _clock) = d.without_spacing();
    d.destroy().done();
}

#[test]
fn spacing_across_the_clock_wrap() {
    let t = TestClock::default();
    t.set(u32::MAX - 4);
    let mut d = HullController::new(Mock::new(&[
        Transaction::write(ADDR, vec![LASER, 1]),
        Transaction::write(ADDR, vec![LASER, 0]),
    ]))
    .with_spacing(t.clock());
    d.laser(true).unwrap();
    t.set(10); // 15 ms later, across the wrap
    assert_eq!(d.laser(false), Err(Error::TooSoon { wait_ms: 5 }));
    t.set(15); // 20 ms later
    d.laser(false).unwrap();
    d.destroy().done();
}

#[test]
fn wait_for_spacing_sleeps_once_for_exactly_the_time_left() {
    let t = TestClock::default();
    let mut delay = TestDelay {
        clock: t.clone(),
        calls: vec![],
    };
    let mut d = HullController::new(Mock::new(&[
        Transaction::write(ADDR, vec![CANNON_FIRE, 10]),
        Transaction::write(ADDR, vec![CANNON_FIRE, 20]),
        Transaction::write(ADDR, vec![CANNON_FIRE, 30]),
    ]))
    .with_spacing(t.clock());
    d.wait_for_spacing(&mut delay); // nothing sent yet: no wait
    d.fire(10).unwrap();
    t.set(3);
    d.wait_for_spacing(&mut delay);
    d.fire(20).unwrap();
    t.set(100);
    d.wait_for_spacing(&mut delay); // long enough ago: no wait
    d.fire(30).unwrap();
    assert_eq!(delay.calls, vec![17]);
    d.destroy().done();
}

#[test]
fn spacing_keeps_pec_and_address() {
    let t = TestClock::default();
    let mut d = HullController::new_with_address(
        Mock::new(&[Transaction::write(0x09, with_pec(0x09, &[REAR_LIGHTS, 2]))]),
        0x09,
    );
    d.enable_pec(true);
    let mut d = d.with_spacing(t.clock());
    assert!(d.pec_enabled());
    assert_eq!(d.address(), 0x09);
    d.rear_lights(LightMode::Blink).unwrap();
    d.destroy().done();
}

// ---- Extensions (docs/protocol.md §5–7) ----
//
// Layouts and capability bits written out again from the tables of docs/protocol.md §6, §8 (the codes: in
// `tests/common`).

/// Capability bits of 0xF2.
mod cap {
    pub const PEC: u16 = 1 << 0;
    pub const PARAMS_16: u16 = 1 << 1;
    pub const GPS_PRECISE: u16 = 1 << 2;
    pub const TELEMETRY: u16 = 1 << 3;
    pub const DIAGNOSTICS: u16 = 1 << 4;
    pub const COUNTERS: u16 = 1 << 5;
    pub const OPTIONS: u16 = 1 << 6;
    pub const LINK_LOSS: u16 = 1 << 7;
    pub const ARMING: u16 = 1 << 8;
    pub const ALL: u16 = 0x01FF;
}

use embedded_hal_mock::eh1::delay::NoopDelay;
use hull_controller::driver::{EXTENSION_READ_ATTEMPTS, EXTENSION_RETRY_US};
use hull_controller::wire::response::{Capabilities, TelemetryFields};
use hull_controller::wire::{CentiPercent, LinkTimeout};

fn caps(bits: u16) -> Capabilities {
    Capabilities::from_bits_retain(bits)
}

/// PEC of a plain read (no write before it in the transaction): CRC(addr<<1 | 1, response…).
fn plain_read_pec(addr: u8, response: &[u8]) -> u8 {
    let mut all = vec![(addr << 1) | 1];
    all.extend_from_slice(response);
    crc8(&all)
}

/// The codes with 16-bit data, whose writes always carry a PEC (docs/protocol.md §6).
const ALWAYS_PEC: [u8; 6] = [
    TRACKS_MOVE_16,
    TRACKS_TURN_16,
    TURRET_ROTATE_16,
    TURRET_ELEVATE_16,
    TELEMETRY_SELECT,
    OPT_LINK_TIMEOUT,
];

/// The bytes a command's write puts on the bus: with its PEC when PEC is on or its code
/// always carries one.
fn command_bytes(addr: u8, pec: bool, bytes: &[u8]) -> Vec<u8> {
    if pec || ALWAYS_PEC.contains(&bytes[0]) {
        with_pec(addr, bytes)
    } else {
        bytes.to_vec()
    }
}

/// The write of an extension query: `[code]`, or with PEC `[code, 0x00, pec]`.
fn ext_query_write(addr: u8, pec: bool, code: u8) -> Transaction {
    if pec {
        Transaction::write(addr, with_pec(addr, &[code, 0x00]))
    } else {
        Transaction::write(addr, vec![code])
    }
}

/// One plain read returning `response` (and, with PEC, its PEC byte).
fn ext_read(addr: u8, pec: bool, response: &[u8]) -> Transaction {
    let mut v = response.to_vec();
    if pec {
        v.push(plain_read_pec(addr, response));
    }
    Transaction::read(addr, v)
}

/// An extension query answered at the first read: write, STOP, read.
fn ext_query(addr: u8, pec: bool, code: u8, response: &[u8]) -> Vec<Transaction> {
    vec![
        ext_query_write(addr, pec, code),
        ext_read(addr, pec, response),
    ]
}

/// A `DelayNs` recording every call in ns.
#[derive(Default)]
struct NsDelay(Vec<u64>);

impl embedded_hal::delay::DelayNs for NsDelay {
    fn delay_ns(&mut self, ns: u32) {
        self.0.push(ns as u64);
    }
    fn delay_us(&mut self, us: u32) {
        self.0.push(us as u64 * 1000);
    }
    fn delay_ms(&mut self, ms: u32) {
        self.0.push(ms as u64 * 1_000_000);
    }
}

type ExtCall = fn(&mut Driver) -> Result<(), Error<ErrorKind>>;

/// Every extension command, with the bytes it must write.
fn ext_commands() -> Vec<(&'static str, ExtCall, Vec<u8>)> {
    vec![
        (
            "move16 +50.00",
            |d| d.set_speed16(Axis::Move, CentiPercent::new(5000).unwrap()),
            vec![TRACKS_MOVE_16, 0x88, 0x13],
        ),
        (
            "turn16 -100.00",
            |d| d.set_speed16(Axis::Turn, CentiPercent::new(-10000).unwrap()),
            vec![TRACKS_TURN_16, 0xF0, 0xD8],
        ),
        (
            "rotate16 +0.01",
            |d| d.set_speed16_centi(Axis::Rotate, 1),
            vec![TURRET_ROTATE_16, 0x01, 0x00],
        ),
        (
            "elevate16 -5.00",
            |d| d.set_speed16_centi(Axis::Elevate, -500),
            vec![TURRET_ELEVATE_16, 0x0C, 0xFE],
        ),
        ("arm", |d| d.arm(), vec![ARM, 1]),
        ("disarm", |d| d.disarm(), vec![ARM, 0]),
        (
            "select status+battery",
            |d| d.select_telemetry(TelemetryFields::STATUS | TelemetryFields::BATTERY_CV),
            vec![TELEMETRY_SELECT, 0x03, 0x00],
        ),
        (
            "select all",
            |d| d.select_telemetry(TelemetryFields::all()),
            vec![TELEMETRY_SELECT, 0xFF, 0x03],
        ),
        (
            "select uptime+cannon",
            |d| d.select_telemetry(TelemetryFields::UPTIME | TelemetryFields::CANNON),
            vec![TELEMETRY_SELECT, 0x00, 0x03],
        ),
        (
            "pec not required",
            |d| d.set_pec_required(false),
            vec![OPT_PEC_REQUIRED, 0],
        ),
        (
            "link timeout 500 ms",
            |d| d.set_link_timeout_ms(500),
            vec![OPT_LINK_TIMEOUT, 0xF4, 0x01],
        ),
        (
            "link timeout 60000 ms",
            |d| d.set_link_timeout(LinkTimeout::from_millis(60_000).unwrap()),
            vec![OPT_LINK_TIMEOUT, 0x60, 0xEA],
        ),
        (
            "link timeout off",
            |d| d.set_link_timeout(LinkTimeout::OFF),
            vec![OPT_LINK_TIMEOUT, 0, 0],
        ),
        (
            "arming required",
            |d| d.set_arming_required(true),
            vec![OPT_ARMING_REQUIRED, 1],
        ),
        (
            "arming not required",
            |d| d.set_arming_required(false),
            vec![OPT_ARMING_REQUIRED, 0],
        ),
    ]
}

#[track_caller]
fn check_ext_command(addr: u8, pec: bool, name: &str, call: ExtCall, bytes: &[u8]) {
    let expected = command_bytes(addr, pec, bytes);
    let mut d =
        HullController::new_with_address(Mock::new(&[Transaction::write(addr, expected)]), addr);
    d.enable_pec(pec);
    assert_eq!(call(&mut d), Ok(()), "{name}");
    assert_eq!(d.pec_enabled(), pec, "{name}");
    d.destroy().done();
}

#[test]
fn every_extension_command_without_and_with_pec() {
    for pec in [false, true] {
        for (name, call, bytes) in ext_commands() {
            check_ext_command(ADDR, pec, name, call, &bytes);
            check_ext_command(0x2A, pec, name, call, &bytes);
        }
    }
}

#[test]
fn extension_arguments_out_of_range_are_rejected_before_the_bus() {
    let mut d = HullController::new(Mock::new(&[]));
    for v in [10001, -10001, i16::MAX, i16::MIN] {
        assert_eq!(
            d.set_speed16_centi(Axis::Move, v),
            Err(Error::InvalidInputData)
        );
    }
    for ms in [1, 49, 60_001, u16::MAX] {
        assert_eq!(d.set_link_timeout_ms(ms), Err(Error::InvalidInputData));
    }
    d.destroy().done();
}

#[test]
fn pec_required_turns_the_drivers_pec_on_first() {
    let mut d = HullController::new(Mock::new(&[
        Transaction::write(ADDR, with_pec(ADDR, &[OPT_PEC_REQUIRED, 1])),
        Transaction::write(ADDR, with_pec(ADDR, &[LASER, 1])),
        Transaction::write(ADDR, with_pec(ADDR, &[OPT_PEC_REQUIRED, 0])),
        Transaction::write(ADDR, with_pec(ADDR, &[LASER, 0])),
    ]));
    assert!(!d.pec_enabled());
    d.set_pec_required(true).unwrap();
    assert!(d.pec_enabled());
    d.laser(true).unwrap();
    d.set_pec_required(false).unwrap();
    assert!(d.pec_enabled(), "turning the option off leaves the PEC on");
    d.laser(false).unwrap();
    d.destroy().done();
}

#[test]
fn pec_required_refused_by_the_spacing_leaves_the_pec_off() {
    let t = TestClock::default();
    let mut d = HullController::new(Mock::new(&[
        Transaction::write(ADDR, vec![LASER, 1]),
        Transaction::write(ADDR, with_pec(ADDR, &[OPT_PEC_REQUIRED, 1])),
    ]))
    .with_spacing(t.clock());
    d.laser(true).unwrap();
    assert_eq!(
        d.set_pec_required(true),
        Err(Error::TooSoon { wait_ms: 20 })
    );
    assert!(!d.pec_enabled(), "nothing sent: PEC as before");
    t.set(20);
    d.set_pec_required(true).unwrap();
    assert!(d.pec_enabled());
    d.destroy().done();
}

const VERSION_RESP: [u8; 9] = [GET_VERSION, b'H', b'C', 0, 1, 2, 1, 0xFF, 0x01];

fn gps_precise_resp() -> Vec<u8> {
    let mut v = vec![GET_GPS_PRECISE];
    v.extend_from_slice(&515_212_345i32.to_le_bytes());
    v.extend_from_slice(&(-1_234_567i32).to_le_bytes());
    v.extend_from_slice(&35_250i32.to_le_bytes());
    v.extend_from_slice(&[2, 9]);
    assert_eq!(v.len(), 15);
    v
}

/// 0xE5 with every field: status, cV, battery status, X, Y, left, right, rotate, elevate,
/// fix, sats, last error, uptime, cannon.
const TELEMETRY_ALL: [u8; 23] = [
    GET_TELEMETRY,
    0xFF,
    0x03,
    0x21,
    0xB1,
    0x04,
    1,
    0xFE,
    0xFF,
    0x2C,
    0x01,
    0xCE,
    50,
    1,
    0xFF,
    2,
    9,
    3,
    0x45,
    0x23,
    0x01,
    0x00,
    1,
];

/// 0xE5 with status and battery cV.
const TELEMETRY_2: [u8; 6] = [GET_TELEMETRY, 0x03, 0x00, 0x21, 0xB1, 0x04];

fn diagnostics_resp(text: &str) -> Vec<u8> {
    let mut v = vec![GET_DIAGNOSTICS];
    v.extend_from_slice(text.as_bytes());
    v.resize(32, 0);
    v
}

fn counters_resp() -> Vec<u8> {
    let mut v = vec![GET_COUNTERS];
    v.extend_from_slice(&1_500u32.to_le_bytes());
    for w in [40u16, 1, 2, 3, 4, 5, 6, 7, 8, 9] {
        v.extend_from_slice(&w.to_le_bytes());
    }
    v.extend_from_slice(&[3, 1]);
    assert_eq!(v.len(), 27);
    v
}

const OPTIONS_RESP: [u8; 7] = [GET_OPTIONS, 1, 0xF4, 0x01, 1, 0, 1];

/// Every extension query, answered at the first read.
fn ext_query_script(addr: u8, pec: bool) -> Vec<Transaction> {
    let mut s = Vec::new();
    s.extend(ext_query(addr, pec, GET_VERSION, &VERSION_RESP));
    s.extend(ext_query(addr, pec, GET_GPS_PRECISE, &gps_precise_resp()));
    // Fields unknown: the longest response is read.
    s.extend(ext_query(addr, pec, GET_TELEMETRY, &TELEMETRY_ALL));
    let select = [TELEMETRY_SELECT, 0x03, 0x00];
    s.push(Transaction::write(addr, command_bytes(addr, pec, &select)));
    // Fields known: just their bytes.
    s.extend(ext_query(addr, pec, GET_TELEMETRY, &TELEMETRY_2));
    s.extend(ext_query(
        addr,
        pec,
        GET_DIAGNOSTICS,
        &diagnostics_resp("HC0.1.2 S21 E0 B1201 U42"),
    ));
    s.extend(ext_query(addr, pec, GET_COUNTERS, &counters_resp()));
    s.extend(ext_query(addr, pec, GET_OPTIONS, &OPTIONS_RESP));
    s.push(ext_read(addr, pec, &OPTIONS_RESP));
    s
}

fn run_ext_queries(d: &mut Driver) {
    let delay = &mut NoopDelay;
    let v = d.probe(delay).unwrap().unwrap();
    assert_eq!((v.major, v.minor, v.patch, v.protocol), (0, 1, 2, 1));
    assert_eq!(v.capabilities, caps(cap::ALL));
    assert_eq!(d.capabilities(), Some(Capabilities::all()));

    let g = d.gps_precise(delay).unwrap();
    assert_eq!(
        (g.lat_e7, g.lon_e7, g.alt_mm),
        (515_212_345, -1_234_567, 35_250)
    );
    assert_eq!((g.fix, g.satellites), (FixType::Fix3D, 9));

    assert_eq!(d.telemetry_fields(), None);
    let t = d.telemetry(delay).unwrap();
    assert_eq!(t.fields, TelemetryFields::all());
    assert_eq!(t.status, Some(Status::CANNON_READY | Status::BATTERY_RELAY));
    assert_eq!(t.battery_centivolts, Some(1201));
    assert_eq!(t.battery_status, Some(BatteryStatus::Low));
    let p = t.position.unwrap();
    assert_eq!((p.x, p.y), (-2, 300));
    assert_eq!(t.tracks, Some([-50, 50]));
    assert_eq!(t.turret, Some([1, -1]));
    assert_eq!(t.gps_fix, Some((FixType::Fix3D, 9)));
    assert_eq!(t.last_error, Some(3));
    assert_eq!(t.uptime_ms, Some(0x0001_2345));
    assert_eq!(t.cannon_ready, Some(true));
    assert_eq!(d.telemetry_fields(), Some(TelemetryFields::all()));

    let two = TelemetryFields::STATUS | TelemetryFields::BATTERY_CV;
    d.select_telemetry(two).unwrap();
    assert_eq!(d.telemetry_fields(), Some(two));
    let t = d.telemetry(delay).unwrap();
    assert_eq!(t.fields, two);
    assert_eq!(t.status, Some(Status::CANNON_READY | Status::BATTERY_RELAY));
    assert_eq!(t.battery_centivolts, Some(1201));
    assert_eq!(
        (t.position, t.uptime_ms, t.cannon_ready),
        (None, None, None)
    );

    let text = d.diagnostics(delay).unwrap();
    assert_eq!(text.as_str(), "HC0.1.2 S21 E0 B1201 U42");

    let c = d.counters(delay).unwrap();
    assert_eq!(c.uptime_ms, 1500);
    assert_eq!(c.frames, 40);
    assert_eq!(c.rejected, [1, 2, 3, 4]);
    assert_eq!(
        (
            c.ignored_in_estop,
            c.fire_ignored,
            c.bus_timeouts,
            c.link_losses,
            c.refused
        ),
        (5, 6, 7, 8, 9)
    );
    assert_eq!((c.reset_cause, c.watchdog_resets), (3, 1));

    let o = d.options(delay).unwrap();
    assert!(o.pec_required && o.arming_required && o.link_lost && !o.armed);
    assert_eq!(o.link_timeout_ms, 500);
    assert_eq!(d.peek_options().unwrap(), o);
}

#[test]
fn every_extension_query_without_pec() {
    let mut d = HullController::new(Mock::new(&ext_query_script(ADDR, false)));
    run_ext_queries(&mut d);
    d.destroy().done();
}

#[test]
fn every_extension_query_with_pec() {
    let mut d = HullController::new(Mock::new(&ext_query_script(ADDR, true)));
    d.enable_pec(true);
    run_ext_queries(&mut d);
    d.destroy().done();
}

#[test]
fn every_extension_query_with_pec_at_another_address() {
    let mut d = HullController::new_with_address(Mock::new(&ext_query_script(0x2A, true)), 0x2A);
    d.enable_pec(true);
    run_ext_queries(&mut d);
    d.destroy().done();
}

#[test]
fn a_stale_extension_response_is_read_again_after_a_delay() {
    for pec in [false, true] {
        let stale = &OPTIONS_RESP; // the buffer still holds the previous query's answer
        let mut d = HullController::new(Mock::new(&[
            ext_query_write(ADDR, pec, GET_VERSION),
            ext_read(ADDR, pec, &[stale[0], 0, 0, 0, 0, 0, 0, 0, 0]),
            ext_read(
                ADDR,
                pec,
                &stale[..7]
                    .iter()
                    .chain(&[0, 0])
                    .copied()
                    .collect::<Vec<_>>(),
            ),
            ext_read(ADDR, pec, &VERSION_RESP),
        ]));
        d.enable_pec(pec);
        let mut delay = NsDelay::default();
        let v = d.version(&mut delay).unwrap().unwrap();
        assert_eq!(v.capabilities, Capabilities::all());
        assert_eq!(
            delay.0,
            vec![1_000_000, 1_000_000],
            "1 ms before each further read"
        );
        assert_eq!(d.capabilities(), None, "version() does not probe");
        d.destroy().done();
    }
    assert_eq!(EXTENSION_READ_ATTEMPTS, 3);
    assert_eq!(EXTENSION_RETRY_US, 1000);
}

#[test]
fn a_stale_response_with_a_wrong_pec_is_not_a_pec_error() {
    // Byte 0 decides first: a stale buffer's bytes are not checked against this query's PEC.
    let mut stale = OPTIONS_RESP.to_vec();
    stale.resize(27, 0);
    stale.push(0x55);
    let mut d = HullController::new(Mock::new(&[
        ext_query_write(ADDR, true, GET_COUNTERS),
        Transaction::read(ADDR, stale),
        ext_read(ADDR, true, &counters_resp()),
    ]));
    d.enable_pec(true);
    assert_eq!(d.counters(&mut NoopDelay).unwrap().frames, 40);
    d.destroy().done();
}

#[test]
fn no_matching_response_after_the_attempts_is_not_ready() {
    let mut script = vec![ext_query_write(ADDR, false, GET_COUNTERS)];
    for _ in 0..3 {
        script.push(ext_read(ADDR, false, &[GET_OPTIONS; 27]));
    }
    let mut d = HullController::new(Mock::new(&script));
    let mut delay = NsDelay::default();
    assert_eq!(d.counters(&mut delay), Err(Error::NotReady));
    assert_eq!(delay.0.len(), 2);
    d.destroy().done();
}

#[test]
fn a_bad_extension_response_pec_is_an_error() {
    let good = plain_read_pec(ADDR, &OPTIONS_RESP);
    let mut resp = OPTIONS_RESP.to_vec();
    resp.push(good ^ 0x40);
    let mut d = HullController::new(Mock::new(&[
        ext_query_write(ADDR, true, GET_OPTIONS),
        Transaction::read(ADDR, resp),
    ]));
    d.enable_pec(true);
    assert_eq!(
        d.options(&mut NoopDelay),
        Err(Error::Pec {
            expected: good,
            received: good ^ 0x40
        })
    );
    d.destroy().done();
}

#[test]
fn the_plain_read_pec_is_not_the_combined_one() {
    // A PEC over (addr<<1, code, addr<<1|1, response) is the combined transaction's; a plain
    // read's PEC covers only the read address byte and the response.
    let combined = read_pec(ADDR, GET_OPTIONS, &OPTIONS_RESP);
    assert_ne!(combined, plain_read_pec(ADDR, &OPTIONS_RESP));
    let mut resp = OPTIONS_RESP.to_vec();
    resp.push(combined);
    let mut d = HullController::new(Mock::new(&[
        ext_query_write(ADDR, true, GET_OPTIONS),
        Transaction::read(ADDR, resp),
    ]));
    d.enable_pec(true);
    assert!(matches!(d.options(&mut NoopDelay), Err(Error::Pec { .. })));
    d.destroy().done();
}

#[test]
fn telemetry_with_more_fields_than_read_is_unexpected_then_reads_the_maximum() {
    let mut d = HullController::new(Mock::new(&[
        Transaction::write(
            ADDR,
            command_bytes(ADDR, false, &[TELEMETRY_SELECT, 0x01, 0x00]),
        ),
        // The driver selected the status byte only (4 bytes); another master chose two fields.
        ext_query_write(ADDR, false, GET_TELEMETRY),
        Transaction::read(ADDR, TELEMETRY_2[..4].to_vec()),
        ext_query_write(ADDR, false, GET_TELEMETRY),
        Transaction::read(ADDR, {
            let mut v = TELEMETRY_2.to_vec();
            v.resize(23, 0);
            v
        }),
    ]));
    d.select_telemetry(TelemetryFields::STATUS).unwrap();
    assert_eq!(d.telemetry(&mut NoopDelay), Err(Error::UnexpectedResponse));
    assert_eq!(d.telemetry_fields(), None);
    let t = d.telemetry(&mut NoopDelay).unwrap();
    assert_eq!(t.battery_centivolts, Some(1201));
    assert_eq!(
        d.telemetry_fields(),
        Some(TelemetryFields::STATUS | TelemetryFields::BATTERY_CV)
    );
    d.destroy().done();
}

#[test]
fn telemetry_with_undefined_mask_bits_is_unexpected() {
    let mut d = HullController::new(Mock::new(&[
        ext_query_write(ADDR, false, GET_TELEMETRY),
        Transaction::read(ADDR, {
            let mut v = vec![GET_TELEMETRY, 0x00, 0x04];
            v.resize(23, 0);
            v
        }),
    ]));
    assert_eq!(d.telemetry(&mut NoopDelay), Err(Error::UnexpectedResponse));
    d.destroy().done();
}

#[test]
fn diagnostics_that_are_not_ascii_are_unexpected() {
    let mut resp = diagnostics_resp("HC0.1.0 S21");
    resp[3] = 0xC3;
    let mut d = HullController::new(Mock::new(&ext_query(ADDR, true, GET_DIAGNOSTICS, &resp)));
    d.enable_pec(true);
    assert_eq!(
        d.diagnostics(&mut NoopDelay),
        Err(Error::UnexpectedResponse)
    );
    d.destroy().done();
}

#[test]
fn diagnostics_of_31_characters_fill_the_string() {
    let text = "HC255.255.255 SFF E7 B65535 U42";
    assert_eq!(text.len(), 31);
    let mut d = HullController::new(Mock::new(&ext_query(
        ADDR,
        false,
        GET_DIAGNOSTICS,
        &diagnostics_resp(text),
    )));
    assert_eq!(d.diagnostics(&mut NoopDelay).unwrap().as_str(), text);
    d.destroy().done();
}

#[test]
fn peek_options_with_another_selection_is_not_ready() {
    let mut d = HullController::new(Mock::new(&[Transaction::read(
        ADDR,
        vec![0x21, 0, 0, 0, 0, 0, 0],
    )]));
    assert_eq!(d.peek_options(), Err(Error::NotReady));
    d.destroy().done();
}

/// A plain v1 controller: it ignores the unknown code 0xF2 (latching its error bit) and
/// keeps answering reads with its status byte, then zeros (PEC off).
fn v1_answer(status: u8, len: usize) -> Transaction {
    let mut v = vec![status];
    v.resize(len, 0);
    Transaction::read(ADDR, v)
}

#[test]
fn a_v1_controller_reports_no_version_and_probing_makes_extension_calls_unsupported() {
    let mut script = vec![ext_query_write(ADDR, false, GET_VERSION)];
    for _ in 0..3 {
        script.push(v1_answer(0x61, 9)); // cannon ready, relay, error latched
    }
    // Unprobed, an extension query just tries: write, three reads, NotReady.
    let mut unprobed = script.clone();
    unprobed[0] = ext_query_write(ADDR, false, GET_COUNTERS);
    for t in unprobed.iter_mut().skip(1) {
        *t = v1_answer(0x61, 27);
    }
    let mut d = HullController::new(Mock::new(&unprobed));
    assert_eq!(d.counters(&mut NoopDelay), Err(Error::NotReady));
    d.destroy().done();

    // v1 status 0xF2 (E-stop, error, relay, rear light, laser): the magic still fails.
    script.extend([
        ext_query_write(ADDR, false, GET_VERSION),
        v1_answer(0xF2, 9),
        v1_answer(0xF2, 9),
        v1_answer(0xF2, 9),
        Transaction::write_read(ADDR, vec![GET_STATUS], vec![0x21]),
        Transaction::write(ADDR, vec![TRACKS_MOVE, 150]),
        Transaction::write_read(ADDR, vec![GET_BATTERY], BATTERY.to_vec()),
    ]);
    let mut d = HullController::new(Mock::new(&script));
    let mut delay = NsDelay::default();
    assert_eq!(d.version(&mut delay), Ok(None));
    assert_eq!(d.capabilities(), None);
    assert_eq!(d.probe(&mut delay), Ok(None));
    assert_eq!(d.capabilities(), Some(Capabilities::empty()));
    assert_eq!(delay.0.len(), 4);

    // Every extension call: the typed error, nothing on the bus.
    let delay = &mut NoopDelay;
    let unsupported = |bits: u16| Err(Error::Unsupported(caps(bits)));
    assert_eq!(
        d.set_speed16_centi(Axis::Move, 100),
        unsupported(cap::PARAMS_16)
    );
    assert_eq!(d.arm(), unsupported(cap::ARMING));
    assert_eq!(d.disarm(), unsupported(cap::ARMING));
    assert_eq!(
        d.select_telemetry(TelemetryFields::STATUS),
        unsupported(cap::TELEMETRY)
    );
    assert_eq!(
        d.set_pec_required(true),
        unsupported(cap::OPTIONS | cap::PEC)
    );
    assert!(!d.pec_enabled(), "nothing sent, PEC untouched");
    assert_eq!(
        d.set_link_timeout_ms(500),
        unsupported(cap::OPTIONS | cap::LINK_LOSS)
    );
    assert_eq!(
        d.set_arming_required(true),
        unsupported(cap::OPTIONS | cap::ARMING)
    );
    assert_eq!(
        d.gps_precise(delay).map(|_| ()),
        unsupported(cap::GPS_PRECISE)
    );
    assert_eq!(d.telemetry(delay).map(|_| ()), unsupported(cap::TELEMETRY));
    assert_eq!(
        d.diagnostics(delay).map(|_| ()),
        unsupported(cap::DIAGNOSTICS)
    );
    assert_eq!(d.counters(delay).map(|_| ()), unsupported(cap::COUNTERS));
    assert_eq!(d.options(delay).map(|_| ()), unsupported(cap::OPTIONS));
    assert_eq!(d.peek_options().map(|_| ()), unsupported(cap::OPTIONS));

    // v1 calls work unchanged.
    assert_eq!(
        d.status().unwrap(),
        Status::CANNON_READY | Status::BATTERY_RELAY
    );
    d.tracks_move(pct(50)).unwrap();
    assert_eq!(d.battery().unwrap().centivolts, 1201);
    // PEC is an extension too: with it on, v1 calls are refused, and nothing is sent.
    d.enable_pec(true);
    assert_eq!(d.status().map(|_| ()), unsupported(cap::PEC));
    assert_eq!(d.tracks_move(pct(50)), unsupported(cap::PEC));
    assert_eq!(d.battery().map(|_| ()), unsupported(cap::PEC));
    d.enable_pec(false);
    d.destroy().done();
}

#[test]
fn a_partial_controller_gets_only_what_it_lacks_refused() {
    let partial = cap::PEC | cap::OPTIONS | cap::COUNTERS;
    let mut version = VERSION_RESP;
    version[7..9].copy_from_slice(&partial.to_le_bytes());
    let mut script = ext_query(ADDR, false, GET_VERSION, &version);
    script.extend(ext_query(ADDR, false, GET_OPTIONS, &OPTIONS_RESP));
    script.push(
        Transaction::write(ADDR, command_bytes(ADDR, false, &[OPT_LINK_TIMEOUT, 0, 0]))
            .with_error(ErrorKind::Other),
    );
    let mut d = HullController::new(Mock::new(&script));
    let v = d.probe(&mut NoopDelay).unwrap().unwrap();
    assert_eq!(v.capabilities, caps(partial));
    assert_eq!(d.arm(), Err(Error::Unsupported(caps(cap::ARMING))));
    assert_eq!(
        d.set_arming_required(true),
        Err(Error::Unsupported(caps(cap::ARMING)))
    );
    assert_eq!(
        d.set_link_timeout_ms(0),
        Err(Error::Unsupported(caps(cap::LINK_LOSS)))
    );
    assert!(d.options(&mut NoopDelay).is_ok());
    d.forget_capabilities();
    assert_eq!(d.capabilities(), None);
    // Unprobed again: it just tries (and the bus error comes through).
    assert_eq!(d.set_link_timeout_ms(0), Err(Error::I2c(ErrorKind::Other)));
    d.destroy().done();
}

#[test]
fn an_extension_query_is_paced_as_one_transaction() {
    let t = TestClock::default();
    t.set(100);
    let mut d = HullController::new(Mock::new(&[
        ext_query_write(ADDR, false, GET_OPTIONS),
        ext_read(ADDR, false, &VERSION_RESP[..7]),
        ext_read(ADDR, false, &OPTIONS_RESP),
        Transaction::write(ADDR, vec![ARM, 1]),
    ]))
    .with_spacing(t.clock());
    // The reads after the write are not refused by the spacing.
    assert!(d.options(&mut NoopDelay).is_ok());
    t.set(119);
    assert_eq!(d.arm(), Err(Error::TooSoon { wait_ms: 1 }));
    assert_eq!(
        d.version(&mut NoopDelay),
        Err(Error::TooSoon { wait_ms: 1 })
    );
    assert_eq!(d.peek_options(), Err(Error::TooSoon { wait_ms: 1 }));
    t.set(120);
    d.arm().unwrap();
    d.destroy().done();
}

#[test]
fn extension_bus_errors_are_passed_through() {
    let mut d = HullController::new(Mock::new(&[
        ext_query_write(ADDR, false, GET_VERSION).with_error(ErrorKind::Other),
        ext_query_write(ADDR, false, GET_VERSION),
        Transaction::read(ADDR, VERSION_RESP.to_vec()).with_error(ErrorKind::Bus),
    ]));
    assert_eq!(d.version(&mut NoopDelay), Err(Error::I2c(ErrorKind::Other)));
    assert_eq!(d.probe(&mut NoopDelay), Err(Error::I2c(ErrorKind::Bus)));
    assert_eq!(d.capabilities(), None, "an error leaves what was known");
    d.destroy().done();
}

#[test]
fn extension_errors_display() {
    let cases: [(Error<ErrorKind>, &str); 3] = [
        (Error::NotReady, "not ready"),
        (
            Error::Unsupported(Capabilities::ARMING | Capabilities::PEC),
            "0x0101",
        ),
        (Error::UnexpectedResponse, "does not fit"),
    ];
    for (e, text) in cases {
        let shown = e.to_string();
        assert!(shown.contains(text), "{shown:?} lacks {text:?}");
    }
}
