//! The driver against embedded-hal-mock: the exact bytes on the bus, PEC bytes included.
//!
//! The address, the codes and the PEC are defined again here, not taken from the crate: the
//! PEC comes from the independent `crc` crate's `CRC_8_SMBUS`, so a wrong constant or a wrong
//! CRC in the crate cannot pass its own test.

use std::cell::Cell;
use std::rc::Rc;

use embedded_hal::i2c::ErrorKind;
use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
use hull_controller::driver::{Error, HullController};
use hull_controller::wire::response::{BatteryStatus, BatteryType, FixType};
use hull_controller::wire::{Axis, LightMode, Percent, Status};

const ADDR: u8 = 0x08;

const TRACKS_MOVE: u8 = 0x20;
const TRACKS_TURN: u8 = 0x21;
const TURRET_ROTATE: u8 = 0x10;
const TURRET_ELEVATE: u8 = 0x11;
const LASER: u8 = 0x30;
const IR: u8 = 0x31;
const FIRE: u8 = 0x32;
const FRONT: u8 = 0x40;
const REAR: u8 = 0x41;
const ESTOP: u8 = 0xFF;
const GET_BATTERY: u8 = 0xE0;
const GET_POSITION: u8 = 0xE1;
const GET_CANNON: u8 = 0xE2;
const GET_GPS: u8 = 0xE3;
const GET_ALL: u8 = 0xEF;
const GET_STATUS: u8 = 0xF0;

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
        ("fire 128", |d| d.fire(128), [FIRE, 128]),
        ("fire 255", |d| d.fire(255), [FIRE, 255]),
        ("fire 0", |d| d.fire(0), [FIRE, 0]),
        ("front off", |d| d.front_lights(LightMode::Off), [FRONT, 0]),
        ("front on", |d| d.front_lights(LightMode::On), [FRONT, 1]),
        (
            "front blink",
            |d| d.front_lights(LightMode::Blink),
            [FRONT, 2],
        ),
        ("rear on", |d| d.rear_lights(LightMode::On), [REAR, 1]),
        ("rear blink", |d| d.rear_lights(LightMode::Blink), [REAR, 2]),
        ("estop", |d| d.emergency_stop(), [ESTOP, 0]),
        ("resume", |d| d.resume(), [ESTOP, 1]),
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
    let mut d = HullController::new(Mock::new(&[Transaction::write(0x08, vec![FRONT, 1])]));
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
        Transaction::write(ADDR, vec![ESTOP, 0]),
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
        Transaction::write(ADDR, vec![FIRE, 10]),
        Transaction::write(ADDR, vec![FIRE, 20]),
        Transaction::write(ADDR, vec![FIRE, 30]),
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
        Mock::new(&[Transaction::write(0x09, with_pec(0x09, &[REAR, 2]))]),
        0x09,
    );
    d.enable_pec(true);
    let mut d = d.with_spacing(t.clock());
    assert!(d.pec_enabled());
    assert_eq!(d.address(), 0x09);
    d.rear_lights(LightMode::Blink).unwrap();
    d.destroy().done();
}
