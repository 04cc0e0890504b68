//! Invariants of the whole controller, driven through [`Hull`] with the recording fake board
//! (`hull_sim::SimBoard`, its call log on):
//!
//! - the state machines to the millisecond, started just before the `u32` wrap: cannon pulse
//!   and cooldown, blink 500/500, the battery check every 2000 ms, the motor ramp (5 % per
//!   20 ms tick, so 0 → 100 % in 400 ms), the I2C timeout (35 ms), the watchdog supervisor,
//!   the voltage fault with its hysteresis;
//! - the E-stop: after `FF 00` every motor duty the board receives is 0 until a resume
//!   (`FF 01`) and a new motion command; nothing else restarts by itself; queries work;
//! - a rejected frame never stops later valid ones;
//! - and, as a property over random bus event sequences interleaved with time steps and
//!   ticks, that nothing panics and the E-stop invariant holds.
//!
//! Addresses and codes (in `tests/common`), status bits and error codes (here) are defined
//! again (spec §1, §3, §5; docs/protocol.md §4, §8) instead of imported, so a wrong constant in the
//! crate cannot pass its own test.
// The full protocol (default features); tests/v1_only.rs covers a build without `ext`.
#![cfg(feature = "ext")]

use crc::{Crc, CRC_8_SMBUS};
use hull_controller::hw::{Motor, Output};
use hull_controller::target::{BusEvent, Direction};
use hull_controller::wire::response::{BatteryStatus, FixType, Gps, Position};
use hull_controller::{Config, Hull, Instant};
use hull_sim::estop::{EStopModel, ACTUATOR_OUTPUTS};
use hull_sim::{BusRecorder, SimBoard};
use proptest::prelude::*;

// ---- The protocol, restated -------------------------------------------------------------

// The address and the command codes: `common` (spec §1, §3; the extension table of docs/protocol.md §6).
mod common;
use common::code::{self, *};
use common::ADDR;

/// 0xFF's data byte (spec §3).
const STOP: u8 = 0;
const RESUME: u8 = 1;

/// Spec §5.
const CANNON_READY: u8 = 1 << 0;
const LASER_ON: u8 = 1 << 1;
const IR_ON: u8 = 1 << 2;
const FRONT_LIGHT_ON: u8 = 1 << 3;
const REAR_LIGHT_ON: u8 = 1 << 4;
const BATTERY_RELAY: u8 = 1 << 5;
const ERROR_STATE: u8 = 1 << 6;
const EMERGENCY_STOP: u8 = 1 << 7;

/// docs/protocol.md §4: 0xEF byte 14.
const E_UNKNOWN: u8 = 1;
const E_LENGTH: u8 = 2;
const E_RANGE: u8 = 3;
const E_PEC: u8 = 4;
const E_VOLTAGE: u8 = 5;
const E_I2C_TIMEOUT: u8 = 6;

/// docs/protocol.md §8: 0xE0 byte 4.
const BATT_OK: u8 = 0;
const BATT_LOW: u8 = 1;
const BATT_FAULT: u8 = 2;
const BATT_NO_READING: u8 = 3;

/// Spec §8 and docs/protocol.md §2–3.
const MOTOR_TICK_MS: u32 = 20;
const RAMP_STEP: i32 = 5;
const TRACK_THRESHOLD: i32 = 20;
const TURRET_THRESHOLD: i32 = 25;
const BATTERY_CHECK_MS: u32 = 2000;
const COOLDOWN_MS: u32 = 2000;
const BLINK_MS: u32 = 500;
const I2C_TIMEOUT_MS: u32 = 35;
const CUTOFF_CV: u16 = 600;
const HYSTERESIS_CV: u16 = 30;

/// An ADC reading of 12.0 V with the spec's divider (spec §6.2: 443 / 1023 × 5 × 122 / 22).
const RAW_12V: u16 = 443;

const SMBUS: Crc<u8> = Crc::<u8>::new(&CRC_8_SMBUS);

/// docs/protocol.md §5: CRC(addr<<1 | 0, bytes…).
fn pec(bytes: &[u8]) -> u8 {
    let mut d = SMBUS.digest();
    d.update(&[ADDR << 1]);
    d.update(bytes);
    d.finalize()
}

/// Spec §6.2 in f64, centivolts rounded, with the spec's defaults.
fn reference_cv(raw: u16) -> f64 {
    (raw as f64 / 1023.0 * 5.0 * (100_000.0 + 22_000.0) / 22_000.0 * 100.0).round()
}

/// docs/protocol.md §2 with no battery reading: |speed| below the threshold drives 0, else
/// |speed| × 255 / 100, the sign as direction.
fn duty_of(speed: i32, threshold: i32) -> i16 {
    if speed.abs() < threshold {
        0
    } else {
        (speed.signum() * (speed.abs() * 255 / 100)) as i16
    }
}

/// The same with a battery reading of `cv`: the factor nominal (12.0 V) / measured, clamped
/// to 0.8…1.3, then ⌊|speed| × factor × 255 / 100⌋ (docs/protocol.md §2).
fn duty_at(speed: i32, threshold: i32, cv: u16) -> i16 {
    if speed.abs() < threshold {
        return 0;
    }
    let factor = (1200.0 / cv as f64).clamp(0.8, 1.3);
    let d = ((speed.abs() as f64 * factor * 255.0 / 100.0) + 1e-9)
        .floor()
        .min(255.0);
    (speed.signum() * d as i32) as i16
}

// ---- The rig: a hull, a clock, and the master's transactions -------------------------------

struct Rig {
    hull: Hull<SimBoard>,
    now: u32,
}

impl Rig {
    fn new(start_ms: u32) -> Rig {
        Rig::with_config(start_ms, Config::DEFAULT)
    }

    fn with_config(start_ms: u32, config: Config) -> Rig {
        let board = SimBoard {
            battery_raw: Some(RAW_12V),
            ..SimBoard::logging()
        };
        Rig {
            hull: Hull::new(config, Default::default(), board).unwrap(),
            now: start_ms,
        }
    }

    fn at(&self) -> Instant {
        Instant::from_millis(self.now)
    }

    fn board(&self) -> &SimBoard {
        self.hull.hw()
    }

    fn board_mut(&mut self) -> &mut SimBoard {
        self.hull.hw_mut()
    }

    fn bus(&mut self, e: BusEvent) -> Option<u8> {
        let now = self.at();
        self.hull.bus(now, e)
    }

    /// START, address+W, the bytes, STOP.
    fn write(&mut self, bytes: &[u8]) {
        self.bus(BusEvent::Start(Direction::Write));
        for &b in bytes {
            self.bus(BusEvent::Write(b));
        }
        self.bus(BusEvent::Stop);
    }

    fn read_bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.bus(BusEvent::Read).unwrap()).collect()
    }

    /// START, address+R, `n` bytes, STOP.
    fn read(&mut self, n: usize) -> Vec<u8> {
        self.bus(BusEvent::Start(Direction::Read));
        let out = self.read_bytes(n);
        self.bus(BusEvent::Stop);
        out
    }

    /// Write `bytes`, repeated START, read `n`, STOP.
    fn write_read(&mut self, bytes: &[u8], n: usize) -> Vec<u8> {
        self.bus(BusEvent::Start(Direction::Write));
        for &b in bytes {
            self.bus(BusEvent::Write(b));
        }
        self.bus(BusEvent::Start(Direction::Read));
        let out = self.read_bytes(n);
        self.bus(BusEvent::Stop);
        out
    }

    /// Python's `write_byte(addr, q)` then a read of `n` bytes.
    fn query(&mut self, code: u8, n: usize) -> Vec<u8> {
        self.write(&[code]);
        self.read(n)
    }

    fn status(&mut self) -> u8 {
        self.query(GET_STATUS, 1)[0]
    }

    fn tick(&mut self) {
        let now = self.at();
        self.hull.tick(now);
    }

    /// Advances the clock by `ms` without a tick.
    fn advance(&mut self, ms: u32) {
        self.now = self.now.wrapping_add(ms);
    }

    /// One tick per millisecond for `ms` ms.
    fn run_ms(&mut self, ms: u32) {
        for _ in 0..ms {
            self.advance(1);
            self.tick();
        }
    }

    fn duty(&self, m: Motor) -> i16 {
        self.board().duty[m.index()]
    }

    fn level(&self, o: Output) -> bool {
        self.board().levels[o.index()]
    }

    fn clear_log(&mut self) {
        self.board_mut().clear_log();
    }
}

#[track_caller]
fn assert_bits(status: u8, set: u8, clear: u8) {
    assert_eq!(
        status & set,
        set,
        "status {status:#04x}: expected bits {set:#04x} set"
    );
    assert_eq!(
        status & clear,
        0,
        "status {status:#04x}: expected bits {clear:#04x} clear"
    );
}

#[track_caller]
fn assert_all_motors_zero(rig: &Rig, what: &str) {
    for m in Motor::ALL {
        assert_eq!(rig.duty(m), 0, "{what}: {m:?} driven at {}", rig.duty(m));
    }
    for &(m, d) in &rig.board().drives {
        assert_eq!(d, 0, "{what}: {m:?} received duty {d}");
    }
}

#[track_caller]
fn assert_switched_off(rig: &Rig, outputs: &[Output], what: &str) {
    for &o in outputs {
        assert!(!rig.level(o), "{what}: {o:?} is on");
    }
    for &(o, on) in &rig.board().sets {
        assert!(!(outputs.contains(&o) && on), "{what}: {o:?} was set on");
    }
}

// ---- E-stop ------------------------------------------------------------------------------

#[test]
fn estop_stops_everything_at_once_and_holds_until_resume_and_a_new_command() {
    let mut rig = Rig::new(u32::MAX - 300);
    rig.tick();
    rig.write(&[TRACKS_MOVE, 200]);
    rig.write(&[TURRET_ROTATE, 0]);
    rig.write(&[LASER, 1]);
    rig.write(&[IR, 1]);
    rig.write(&[FRONT_LIGHTS, 1]);
    rig.write(&[REAR_LIGHTS, 2]);
    rig.run_ms(420);
    let cv = reference_cv(RAW_12V) as u16; // 12.01 V: the factor is 1200/1201
    assert_eq!(rig.duty(Motor::Left), duty_at(100, TRACK_THRESHOLD, cv));
    assert_eq!(rig.duty(Motor::Rotate), duty_at(-100, TURRET_THRESHOLD, cv));
    rig.write(&[CANNON_FIRE, 200]);
    assert!(rig.level(Output::Cannon), "fired");
    assert!(rig.level(Output::Relay));

    rig.clear_log();
    rig.write(&[code::EMERGENCY_STOP, STOP]);
    // At once, not at the next tick.
    assert_all_motors_zero(&rig, "right after FF 00");
    assert_switched_off(&rig, &Output::ALL, "right after FF 00");
    let s = rig.status();
    assert_bits(
        s,
        EMERGENCY_STOP,
        BATTERY_RELAY | LASER_ON | IR_ON | FRONT_LIGHT_ON | REAR_LIGHT_ON | CANNON_READY,
    );

    // Actuator commands are ignored while latched (no error).
    rig.clear_log();
    for cmd in [
        [TRACKS_MOVE, 200],
        [TRACKS_TURN, 0],
        [TURRET_ELEVATE, 150],
        [LASER, 1],
        [FRONT_LIGHTS, 2],
        [CANNON_FIRE, 10],
    ] {
        rig.write(&cmd);
        rig.run_ms(200);
    }
    assert_all_motors_zero(&rig, "latched");
    assert_switched_off(&rig, &Output::ALL, "latched");
    assert_bits(rig.status(), EMERGENCY_STOP, ERROR_STATE | BATTERY_RELAY);

    // Resume: the latch clears, the relay closes, nothing restarts by itself.
    rig.clear_log();
    rig.write(&[code::EMERGENCY_STOP, RESUME]);
    assert!(rig.level(Output::Relay), "relay closes on resume");
    rig.run_ms(1000);
    assert_all_motors_zero(&rig, "resumed, no new command");
    assert_switched_off(&rig, &ACTUATOR_OUTPUTS, "resumed, no new command");
    assert_bits(
        rig.status(),
        BATTERY_RELAY | CANNON_READY,
        EMERGENCY_STOP | ERROR_STATE,
    );

    // A new command: the motor ramps up from 0 again.
    rig.write(&[TRACKS_TURN, 150]);
    rig.run_ms(400);
    let want = (
        duty_at(50, TRACK_THRESHOLD, cv),
        duty_at(-50, TRACK_THRESHOLD, cv),
    );
    assert_eq!((rig.duty(Motor::Left), rig.duty(Motor::Right)), want);
    assert_eq!(rig.duty(Motor::Rotate), 0, "rotate was not commanded again");
}

#[test]
fn queries_work_in_estop() {
    let mut rig = Rig::new(u32::MAX - 10);
    rig.board_mut().position = Some(Position { x: -2, y: 300 });
    rig.board_mut().gps = Some(Gps {
        lat_centideg: 5152,
        lon_centideg: -12,
        alt_m: 35,
        fix: FixType::Fix3D,
        satellites: 9,
    });
    rig.tick();
    rig.write(&[code::EMERGENCY_STOP, STOP]);
    rig.run_ms(40);

    let cv = reference_cv(RAW_12V) as u16;
    assert_eq!(cv, 1201);
    // [Vlow, Vhigh, Type, Relay, Status]: relay open in E-stop.
    assert_eq!(
        rig.query(GET_BATTERY, 5),
        [cv as u8, (cv >> 8) as u8, 0, 0, BATT_OK]
    );
    assert_eq!(rig.query(GET_POSITION, 4), [0xFE, 0xFF, 0x2C, 0x01]);
    assert_eq!(rig.query(GET_CANNON, 1), [0], "not ready in E-stop");
    assert_eq!(rig.query(GET_GPS, 8), [0x20, 0x14, 0xF4, 0xFF, 35, 0, 2, 9]);
    let all = rig.query(GET_ALL, 16);
    assert_bits(all[0], EMERGENCY_STOP, BATTERY_RELAY);
    assert_eq!(
        &all[1..8],
        &[cv as u8, (cv >> 8) as u8, BATT_OK, 0xFE, 0xFF, 0x2C, 0x01]
    );
    assert_eq!(&all[12..14], &[2, 9]);
    assert_eq!(all[15], 0, "first 0xEF read after reset");
    assert_eq!(rig.query(GET_ALL, 16)[15], 1, "sequence counts reads");
    assert_bits(rig.status(), EMERGENCY_STOP, BATTERY_RELAY);
    // A combined transaction and the Arduino example's two-byte query form.
    assert_eq!(rig.write_read(&[GET_CANNON], 1), [0]);
    rig.write(&[GET_BATTERY, 0]);
    assert_eq!(rig.read(5)[4], BATT_OK);
    // Reads past the end: the PEC (plain read: CRC(addr<<1 | 1, response…)), then 0x00.
    rig.write(&[GET_STATUS]);
    let r = rig.read(3);
    let mut d = SMBUS.digest();
    d.update(&[(ADDR << 1) | 1, r[0]]);
    assert_eq!(r[1..], [d.finalize(), 0]);
    assert!(rig.hull.controller().estopped(), "queries do not resume");
}

// ---- Errors ------------------------------------------------------------------------------

#[test]
fn a_rejected_frame_never_stops_later_valid_ones() {
    let good = [LASER, 1];
    let bad: [(&[u8], u8); 10] = [
        (&[0x14, 0], E_UNKNOWN),
        (&[0x99], E_UNKNOWN),
        (&[TRACKS_MOVE], E_LENGTH),
        (&[0x00, 0x00], E_LENGTH),
        (&[TRACKS_MOVE, 1, 2, 3], E_LENGTH),
        (&[TRACKS_MOVE; 40], E_LENGTH),
        (&[TRACKS_MOVE, 201], E_RANGE),
        (&[LASER, 2], E_RANGE),
        (&[code::EMERGENCY_STOP, 2], E_RANGE),
        (&[TRACKS_MOVE, 150, 0], E_PEC),
    ];
    let mut rig = Rig::new(u32::MAX - 5000);
    rig.tick();
    for (i, (frame, code)) in bad.iter().enumerate() {
        assert_ne!(pec(&[TRACKS_MOVE, 150]), 0, "the PEC case must be wrong");
        rig.write(&[LASER, 0]);
        rig.write(frame);
        rig.run_ms(25);
        let all = rig.query(GET_ALL, 16);
        assert_eq!(all[14], *code, "{frame:02x?}: last error");
        assert_bits(all[0], ERROR_STATE, 0);
        assert_bits(rig.status(), 0, ERROR_STATE); // cleared by the 0xEF read
                                                   // The next valid command is obeyed.
        rig.write(&good);
        assert!(
            rig.level(Output::Laser),
            "case {i}: {frame:02x?} stopped a later frame"
        );
        rig.write(&[TRACKS_MOVE, 100 + i as u8]);
        rig.run_ms(200);
        assert_eq!(
            rig.hull.controller().motion().speed(Motor::Left).get(),
            i as i8
        );
        assert_bits(
            rig.status(),
            LASER_ON | BATTERY_RELAY,
            ERROR_STATE | EMERGENCY_STOP,
        );
    }
    // The same frames with a valid PEC are obeyed.
    let f = [TRACKS_MOVE, 150];
    rig.write(&[f[0], f[1], pec(&f)]);
    assert_eq!(
        rig.hull
            .controller()
            .motion()
            .target(hull_controller::wire::Axis::Move)
            .get(),
        50
    );
    assert_bits(rig.status(), 0, ERROR_STATE);
}

// ---- State machines to the millisecond across the wrap -------------------------------------

#[test]
fn cannon_pulse_and_cooldown_to_the_millisecond() {
    for start in [u32::MAX - 1000, u32::MAX - 130, 0] {
        let mut rig = Rig::new(start);
        rig.tick();
        assert_eq!(rig.query(GET_CANNON, 1), [1], "ready after reset");
        rig.run_ms(10);
        let pulse = 128;
        rig.write(&[CANNON_FIRE, pulse as u8]);
        assert!(rig.level(Output::Cannon), "the pulse starts at once");
        assert_bits(rig.status(), 0, CANNON_READY);
        let ignored = rig.hull.controller().counters().fire_ignored;
        for dt in 1..=pulse + COOLDOWN_MS + 5 {
            rig.run_ms(1);
            let firing = dt < pulse;
            let ready = dt >= pulse + COOLDOWN_MS;
            assert_eq!(
                rig.level(Output::Cannon),
                firing,
                "start {start}: trigger at +{dt} ms"
            );
            assert_eq!(
                rig.hull.controller().cannon_ready(),
                ready,
                "start {start}: ready at +{dt} ms"
            );
            if dt == pulse - 1 || dt == pulse + COOLDOWN_MS - 1 || dt == pulse + COOLDOWN_MS {
                assert_eq!(rig.query(GET_CANNON, 1), [ready as u8], "0xE2 at +{dt} ms");
                assert_eq!(
                    rig.status() & CANNON_READY != 0,
                    ready,
                    "status bit 0 at +{dt} ms"
                );
            }
            if dt == 50 || dt == 1000 || dt == pulse + COOLDOWN_MS - 1 {
                // Firing or cooling down: ignored and counted, no error.
                rig.write(&[CANNON_FIRE, 5]);
                assert_eq!(rig.level(Output::Cannon), firing);
            }
        }
        let c = rig.hull.controller().counters();
        assert_eq!(c.fire_ignored, ignored + 3);
        assert_bits(rig.status(), CANNON_READY, ERROR_STATE);
        // Fire with 0 is a no-op; 255 is the longest pulse.
        rig.write(&[CANNON_FIRE, 0]);
        assert!(!rig.level(Output::Cannon));
        rig.write(&[CANNON_FIRE, 255]);
        rig.run_ms(254);
        assert!(rig.level(Output::Cannon));
        rig.run_ms(1);
        assert!(!rig.level(Output::Cannon));
    }
}

#[test]
fn blink_500_on_500_off_across_the_wrap() {
    let start = u32::MAX - 700;
    let mut rig = Rig::new(start);
    rig.tick();
    rig.write(&[FRONT_LIGHTS, 2]);
    assert!(rig.level(Output::FrontLight), "BLINK starts on");
    for dt in 1..=3000u32 {
        rig.run_ms(1);
        let on = (dt / BLINK_MS).is_multiple_of(2);
        assert_eq!(rig.level(Output::FrontLight), on, "front at +{dt} ms");
        if dt == 700 {
            // A second light joins the running phase (off until +1000).
            rig.write(&[REAR_LIGHTS, 2]);
        }
        if dt >= 700 {
            assert_eq!(
                rig.level(Output::RearLight),
                rig.level(Output::FrontLight),
                "one phase, at +{dt} ms"
            );
        }
        if dt % 250 == 0 {
            // ON or BLINK sets the status bit, whatever the phase.
            assert_bits(rig.status(), FRONT_LIGHT_ON, 0);
        }
    }
    rig.write(&[FRONT_LIGHTS, 0]);
    assert!(!rig.level(Output::FrontLight));
    for dt in 3001..=4000u32 {
        rig.run_ms(1);
        assert_eq!(
            rig.level(Output::RearLight),
            (dt / BLINK_MS).is_multiple_of(2),
            "rear alone at +{dt} ms"
        );
    }
    assert_bits(rig.status(), REAR_LIGHT_ON, FRONT_LIGHT_ON);
    rig.write(&[REAR_LIGHTS, 1]);
    rig.run_ms(600);
    assert!(rig.level(Output::RearLight), "ON does not blink");
}

#[test]
fn battery_check_every_2000_ms_across_the_wrap() {
    let start = u32::MAX - 3000;
    let mut rig = Rig::new(start);
    assert_eq!(
        rig.query(GET_BATTERY, 5),
        [0, 0, 0, 0, BATT_NO_READING],
        "before the first check"
    );
    assert_bits(rig.status(), 0, BATTERY_RELAY);
    rig.tick();
    assert_eq!(
        rig.board().samples,
        1,
        "the first check is at the first tick"
    );
    assert_eq!(rig.query(GET_BATTERY, 5), [0xB1, 0x04, 0, 1, BATT_OK]);
    for dt in 1..=10_000u32 {
        rig.run_ms(1);
        assert_eq!(
            rig.board().samples,
            u64::from(1 + dt / BATTERY_CHECK_MS),
            "samples at +{dt} ms"
        );
    }
    // A conversion that is not ready is retried at the next tick, not skipped.
    rig.board_mut().battery_raw = None;
    rig.run_ms(BATTERY_CHECK_MS); // +12000: the check comes due and finds nothing
    let missed = rig.board().not_ready;
    assert!(missed >= 1);
    rig.board_mut().battery_raw = Some(RAW_12V);
    rig.run_ms(1);
    assert_eq!(rig.board().samples, 7, "taken late");
    rig.run_ms(BATTERY_CHECK_MS - 2);
    assert_eq!(rig.board().samples, 7);
    rig.run_ms(1);
    assert_eq!(
        rig.board().samples,
        8,
        "the schedule stays on the 2000 ms grid"
    );
}

#[test]
fn motor_ramp_5_percent_per_20_ms() {
    let start = u32::MAX - 200;
    let mut rig = Rig::new(start);
    // No battery reading: no compensation (docs/protocol.md §2).
    rig.board_mut().battery_raw = None;
    rig.tick();
    rig.write(&[TRACKS_MOVE, 200]);
    rig.write(&[TURRET_ELEVATE, 0]);
    for dt in 1..=450u32 {
        rig.run_ms(1);
        let ticks = (dt / MOTOR_TICK_MS) as i32;
        let speed = (RAMP_STEP * ticks).min(100);
        let want = duty_of(speed, TRACK_THRESHOLD);
        assert_eq!(rig.duty(Motor::Left), want, "left at +{dt} ms");
        assert_eq!(rig.duty(Motor::Right), want, "right at +{dt} ms");
        assert_eq!(
            rig.duty(Motor::Elevate),
            duty_of(-speed, TURRET_THRESHOLD),
            "elevate at +{dt} ms"
        );
        if dt % 60 == 0 {
            // 0xEF bytes 8–11: the ramped speed, before deadband.
            let all = rig.query(GET_ALL, 16);
            assert_eq!(
                (all[8] as i8, all[9] as i8, all[10] as i8, all[11] as i8),
                (speed as i8, speed as i8, 0, -speed as i8)
            );
        }
    }
    assert_eq!(rig.duty(Motor::Left), 255, "0 → 100 % in 400 ms");

    // Full reverse: 100 → −100 % takes 800 ms; Move and Turn are held and mixed.
    rig.write(&[TRACKS_MOVE, 0]);
    rig.run_ms(800);
    assert_eq!(rig.duty(Motor::Left), -255);
    rig.write(&[TRACKS_MOVE, 150]);
    rig.write(&[TRACKS_TURN, 120]);
    rig.run_ms(1000);
    assert_eq!(
        (rig.duty(Motor::Left), rig.duty(Motor::Right)),
        (duty_of(70, 20), duty_of(30, 20))
    );
    rig.write(&[TRACKS_TURN, 100]);
    rig.run_ms(200);
    assert_eq!(
        (rig.duty(Motor::Left), rig.duty(Motor::Right)),
        (127, 127),
        "Turn does not reset Move"
    );

    // With a 10.0 V reading the compensation is 12.0 / 10.0 = 1.2: 50 % drives as 60 %.
    rig.board_mut().battery_raw = Some(369);
    assert_eq!(reference_cv(369), 1000.0);
    rig.run_ms(BATTERY_CHECK_MS);
    assert_eq!(rig.query(GET_BATTERY, 5)[..2], [0xE8, 0x03]);
    rig.run_ms(20);
    assert_eq!(rig.duty(Motor::Left), 60 * 255 / 100);
    assert_eq!(rig.duty(Motor::Left), duty_at(50, TRACK_THRESHOLD, 1000));
    // At 7.0 V the factor clamps to 1.3: 100 % stays 255, 50 % drives as 65 %.
    rig.board_mut().battery_raw = Some(258);
    assert_eq!(reference_cv(258), 699.0);
    rig.run_ms(20 * BATTERY_CHECK_MS); // ten samples: the average is 7.0 V
    assert_eq!(
        u16::from_le_bytes([rig.query(GET_BATTERY, 5)[0], rig.query(GET_BATTERY, 5)[1]]),
        699
    );
    assert_eq!(rig.duty(Motor::Left), 65 * 255 / 100);
}

#[test]
fn i2c_timeout_abandons_an_open_transaction_after_35_ms() {
    for (start, read) in [(u32::MAX - 20, false), (u32::MAX - 20, true), (1000, false)] {
        let mut rig = Rig::new(start);
        rig.tick();
        if read {
            rig.bus(BusEvent::Start(Direction::Read));
            rig.bus(BusEvent::Read);
        } else {
            rig.bus(BusEvent::Start(Direction::Write));
            rig.bus(BusEvent::Write(LASER));
            rig.bus(BusEvent::Write(1));
        }
        rig.tick(); // the main loop sees it open now
        rig.run_ms(I2C_TIMEOUT_MS - 1);
        assert_eq!(
            rig.hull.controller().counters().bus_timeouts,
            0,
            "open for 34 ms"
        );
        assert!(rig.hull.target().open_transaction().is_some());
        rig.run_ms(1);
        assert_eq!(
            rig.hull.controller().counters().bus_timeouts,
            1,
            "open for 35 ms"
        );
        assert!(rig.hull.target().open_transaction().is_none(), "abandoned");
        // The master's late STOP changes nothing; the partial write is dropped.
        rig.bus(BusEvent::Stop);
        assert!(!rig.level(Output::Laser));
        let all = rig.query(GET_ALL, 16);
        assert_eq!(all[14], E_I2C_TIMEOUT);
        assert_bits(all[0], ERROR_STATE, 0);
        // The next transaction works.
        rig.write(&[LASER, 1]);
        assert!(rig.level(Output::Laser));
        assert_bits(rig.status(), LASER_ON, ERROR_STATE);
        rig.run_ms(1000);
        assert_eq!(
            rig.hull.controller().counters().bus_timeouts,
            1,
            "closed transactions never time out"
        );
    }
}

#[test]
fn watchdog_feed_withheld_after_a_stall_of_500_ms() {
    let mut rig = Rig::new(u32::MAX - 5000);
    rig.tick();
    for _ in 0..50 {
        rig.advance(MOTOR_TICK_MS);
        rig.tick();
    }
    assert_eq!(rig.board().feeds, 51, "fed on every pass on schedule");
    // A pass 499 ms late: still fed.
    rig.advance(MOTOR_TICK_MS + 499);
    rig.tick();
    assert_eq!(rig.board().feeds, 52);
    assert!(!rig.hull.controller().stalled());
    for _ in 0..300 {
        rig.advance(MOTOR_TICK_MS);
        rig.tick();
    }
    assert_eq!(rig.board().feeds, 352);
    // A pass 500 ms late (half the 1 s watchdog): withheld, and from then on.
    rig.advance(MOTOR_TICK_MS + 500);
    rig.tick();
    assert_eq!(rig.board().feeds, 352, "withheld after the stall");
    assert!(rig.hull.controller().stalled());
    for _ in 0..100 {
        rig.advance(1);
        rig.tick();
    }
    assert_eq!(
        rig.board().feeds,
        352,
        "stays withheld: the hardware watchdog resets the MCU"
    );
}

#[test]
fn voltage_fault_latches_estop_opens_the_relay_and_clears_with_hysteresis() {
    let mut rig = Rig::new(u32::MAX - 7000);
    rig.tick();
    rig.write(&[TRACKS_MOVE, 180]);
    rig.write(&[LASER, 1]);
    rig.run_ms(500);
    assert!(rig.level(Output::Relay) && rig.duty(Motor::Left) > 0);

    // The filtered voltage as this test expects it: a moving average of 5 samples.
    let mut window: Vec<f64> = vec![reference_cv(RAW_12V)];
    // Samples below the cut-off in a row.
    let mut low_run = 0;
    let mut fault = false;
    let mut raised_at = None;
    let mut cleared = 0;
    // Down below the cut-off, hold inside the hysteresis band, then back up.
    let raws = [
        [443u16; 3].as_slice(),
        &[200; 12],
        &[232; 14],
        &[233; 12],
        &[260; 12],
    ]
    .concat();
    let mut check = |rig: &mut Rig, raw: u16| -> u16 {
        rig.board_mut().battery_raw = Some(raw);
        rig.clear_log();
        // To the next battery check, a tick every 20 ms.
        for _ in 0..BATTERY_CHECK_MS / MOTOR_TICK_MS {
            rig.advance(MOTOR_TICK_MS);
            rig.tick();
        }
        window.push(reference_cv(raw));
        if window.len() > 5 {
            window.remove(0);
        }
        let mean = window.iter().sum::<f64>() / window.len() as f64;
        let e0 = rig.query(GET_BATTERY, 5);
        let cv = u16::from_le_bytes([e0[0], e0[1]]);
        assert!(
            (cv as f64 - mean).abs() <= 2.0,
            "filtered {cv} cV, expected ≈ {mean:.1}"
        );
        cv
    };
    for (i, &raw) in raws.iter().enumerate() {
        let was = fault;
        let cv = check(&mut rig, raw);
        low_run = if reference_cv(raw).round() < CUTOFF_CV as f64 {
            low_run + 1
        } else {
            0
        };
        // docs/protocol.md §3: fault below the cut-off, never at a single low sample, and at the
        // fourth in a row at the latest (8 s at 2 s a check, within the protocol's 10 s);
        // cleared above cut-off + hysteresis.
        if !fault && low_run >= 2 && (cv < CUTOFF_CV || low_run >= 4) {
            fault = true;
        } else if fault && cv > CUTOFF_CV + HYSTERESIS_CV {
            fault = false;
        }
        let e0 = rig.query(GET_BATTERY, 5);
        let status = rig.status();
        let ctx = format!("check {i}: raw {raw}, {cv} cV");
        assert_eq!(e0[4] == BATT_FAULT, fault, "{ctx}: 0xE0 status {}", e0[4]);
        assert_eq!(status & ERROR_STATE != 0, fault, "{ctx}: ERROR bit");
        if fault && !was {
            assert_eq!(raised_at, None, "{ctx}: raised twice");
            raised_at = Some(i);
            assert_bits(status, EMERGENCY_STOP, BATTERY_RELAY);
            // Levels now; the log of this period still holds the drives before the fault.
            for m in Motor::ALL {
                assert_eq!(rig.duty(m), 0, "{ctx}: {m:?}");
            }
            for o in Output::ALL {
                assert!(!rig.level(o), "{ctx}: {o:?}");
            }
            assert_eq!(rig.query(GET_ALL, 16)[14], E_VOLTAGE);
            // A resume is held while the fault is active.
            rig.write(&[code::EMERGENCY_STOP, RESUME]);
            assert_bits(rig.status(), EMERGENCY_STOP | ERROR_STATE, BATTERY_RELAY);
        }
        if !fault && was {
            cleared += 1;
            assert!(cv > CUTOFF_CV + HYSTERESIS_CV);
            assert_eq!(e0[4], if cv < 660 { BATT_LOW } else { BATT_OK });
            // The latch waits for resume; the relay stays open until then.
            assert_bits(status, EMERGENCY_STOP, BATTERY_RELAY | ERROR_STATE);
            assert!(!rig.level(Output::Relay));
        }
        if raised_at.is_some_and(|r| i > r) {
            // A whole period latched: every call the board received was "off".
            assert_all_motors_zero(&rig, &ctx);
            assert_switched_off(&rig, &Output::ALL, &ctx);
        }
    }
    assert!(
        raised_at.is_some() && cleared == 1,
        "raised at {raised_at:?}, cleared {cleared}"
    );
    rig.write(&[code::EMERGENCY_STOP, RESUME]);
    assert_bits(rig.status(), BATTERY_RELAY, EMERGENCY_STOP | ERROR_STATE);
    assert!(rig.level(Output::Relay), "closes on resume");
    rig.run_ms(500);
    assert_all_motors_zero(&rig, "after resume, before a new command");
    assert!(!rig.level(Output::Laser));
    rig.write(&[TRACKS_MOVE, 180]);
    rig.run_ms(500);
    assert!(rig.duty(Motor::Left) > 0);
}

// ---- The property: random event sequences ------------------------------------------------

#[derive(Debug, Clone)]
enum Step {
    Event(BusEvent),
    Write(Vec<u8>),
    Read(u8),
    WriteRead(Vec<u8>, u8),
    /// Time passes without a tick.
    Advance(u16),
    /// Time passes, then a tick.
    Tick(u16),
    Battery(Option<u16>),
}

fn bus_event() -> impl Strategy<Value = BusEvent> {
    prop_oneof![
        Just(BusEvent::Start(Direction::Write)),
        Just(BusEvent::Start(Direction::Read)),
        any::<u8>().prop_map(BusEvent::Write),
        Just(BusEvent::Read),
        Just(BusEvent::Stop),
    ]
}

/// Writes near the protocol: valid commands (often E-stop and resume), with and without PEC,
/// out-of-range data, and random bytes.
fn frame() -> impl Strategy<Value = Vec<u8>> {
    let codes = vec![
        TURRET_ROTATE,
        TURRET_ELEVATE,
        TRACKS_MOVE,
        TRACKS_TURN,
        LASER,
        IR,
        CANNON_FIRE,
        FRONT_LIGHTS,
        REAR_LIGHTS,
        GET_BATTERY,
        GET_POSITION,
        GET_CANNON,
        GET_GPS,
        GET_ALL,
        GET_STATUS,
        code::EMERGENCY_STOP,
        0x00,
        ARM,
        OPT_PEC_REQUIRED,
        OPT_ARMING_REQUIRED,
    ];
    let wide = vec![
        TURRET_ROTATE_16,
        TURRET_ELEVATE_16,
        TRACKS_MOVE_16,
        TRACKS_TURN_16,
        OPT_LINK_TIMEOUT,
    ];
    let small = prop_oneof![0u8..=2, 90u8..=210, any::<u8>()];
    prop_oneof![
        3 => Just(vec![code::EMERGENCY_STOP, STOP]),
        3 => Just(vec![code::EMERGENCY_STOP, RESUME]),
        1 => Just(vec![code::EMERGENCY_STOP, STOP, pec(&[code::EMERGENCY_STOP, STOP])]),
        1 => Just(vec![code::EMERGENCY_STOP, RESUME, pec(&[code::EMERGENCY_STOP, RESUME])]),
        6 => (proptest::sample::select(codes.clone()), small.clone()).prop_map(|(c, d)| vec![c, d]),
        2 => (proptest::sample::select(codes.clone()), small, any::<bool>()).prop_map(|(c, d, good)| {
            let p = pec(&[c, d]);
            vec![c, d, if good { p } else { !p }]
        }),
        1 => proptest::sample::select(codes).prop_map(|c| vec![c]),
        2 => (proptest::sample::select(wide), prop_oneof![-10_100i16..=10_100, any::<i16>()], any::<bool>())
            .prop_map(|(c, v, with_pec)| {
                let [lo, hi] = v.to_le_bytes();
                let mut f = vec![c, lo, hi];
                if with_pec {
                    f.push(pec(&f));
                }
                f
            }),
        1 => proptest::collection::vec(any::<u8>(), 0..7),
    ]
}

fn step() -> impl Strategy<Value = Step> {
    prop_oneof![
        4 => bus_event().prop_map(Step::Event),
        8 => frame().prop_map(Step::Write),
        2 => (0u8..20).prop_map(Step::Read),
        1 => (frame(), 0u8..20).prop_map(|(f, n)| Step::WriteRead(f, n)),
        1 => (0u16..100).prop_map(Step::Advance),
        8 => prop_oneof![0u16..=25, 0u16..=3000].prop_map(Step::Tick),
        1 => prop_oneof![
            Just(None),
            (180u16..=260).prop_map(Some),
            (400u16..=460).prop_map(Some),
            (0u16..=1023).prop_map(Some),
        ]
        .prop_map(Step::Battery),
    ]
}

/// What a closed write means, decoded here from docs/protocol.md §1–2, §5 and the extension table
/// of docs/protocol.md §6 (valid frames only; `None` for rejected ones).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Seen {
    Stop,
    Resume,
    /// A motion command for these motors (in `Motor::ALL` order).
    Motion([bool; 4]),
    /// A command that may switch this output on (in `ACTUATOR_OUTPUTS` order).
    SwitchOn(usize),
    Other,
}

const TRACKS: [bool; 4] = [true, true, false, false];
const ROTATE: [bool; 4] = [false, false, true, false];
const ELEVATE: [bool; 4] = [false, false, false, true];

/// `pec_required`: the PEC-mandatory option is on (0xF4 byte 1), so every write but queries
/// and `FF 00` needs a valid PEC; the 16-bit speeds need theirs always.
fn classify(b: &[u8], pec_required: bool) -> Option<Seen> {
    let (&code, _) = b.split_first()?;
    if [
        TURRET_ROTATE_16,
        TURRET_ELEVATE_16,
        TRACKS_MOVE_16,
        TRACKS_TURN_16,
    ]
    .contains(&code)
    {
        // Always with their PEC, PEC-mandatory option or not: `[code, lo, hi]` alone is
        // rejected (error 4), as a one-bit error in the code byte of `[0x20, 150, pec]` is.
        if b.len() != 4 || pec(&b[..3]) != b[3] {
            return None;
        }
        let v = i16::from_le_bytes([b[1], b[2]]);
        if !(-10_000..=10_000).contains(&v) {
            return None;
        }
        return Some(Seen::Motion(match code {
            TURRET_ROTATE_16 => ROTATE,
            TURRET_ELEVATE_16 => ELEVATE,
            _ => TRACKS,
        }));
    }
    let has_pec = match b.len() {
        2 => false,
        3 if pec(&b[..2]) == b[2] => true,
        _ => return None,
    };
    let data = b[1];
    if pec_required && !has_pec && !(code == code::EMERGENCY_STOP && data == STOP) {
        return None;
    }
    let speed = data <= 200;
    Some(match code {
        TRACKS_MOVE | TRACKS_TURN if speed => Seen::Motion(TRACKS),
        TURRET_ROTATE if speed => Seen::Motion(ROTATE),
        TURRET_ELEVATE if speed => Seen::Motion(ELEVATE),
        LASER if data == 1 => Seen::SwitchOn(0),
        IR if data == 1 => Seen::SwitchOn(1),
        CANNON_FIRE if data > 0 => Seen::SwitchOn(2),
        FRONT_LIGHTS if data == 1 || data == 2 => Seen::SwitchOn(3),
        REAR_LIGHTS if data == 1 || data == 2 => Seen::SwitchOn(4),
        code::EMERGENCY_STOP if data == STOP => Seen::Stop,
        code::EMERGENCY_STOP if data == RESUME => Seen::Resume,
        _ => Seen::Other,
    })
}

/// The test's own record of the master's events: the open write, and what the board may
/// receive since (the E-stop model of hull-sim, told what each write means by [`classify`],
/// not by the decoder under test).
struct Shadow {
    /// The open write's bytes.
    writing: BusRecorder,
    model: EStopModel,
}

impl Shadow {
    fn new() -> Shadow {
        Shadow {
            writing: BusRecorder::new(),
            model: EStopModel::new(),
        }
    }
}

struct Run {
    rig: Rig,
    shadow: Shadow,
    ops: usize,
}

impl Run {
    fn new(start: u32) -> Run {
        Run {
            rig: Rig::new(start),
            shadow: Shadow::new(),
            ops: 0,
        }
    }

    /// Checks what the board received during the last operation against the shadow.
    #[track_caller]
    fn check(&self, before_ok: [bool; 4], what: &dyn std::fmt::Debug) {
        let checked =
            self.shadow
                .model
                .check(before_ok, self.rig.board(), self.rig.hull.controller());
        if let Err(broken) = checked {
            panic!("op {}: {what:?}: {broken}", self.ops);
        }
        if self.shadow.model.latched {
            // The status byte's E-stop bit, by the test's own constant.
            assert!(self.rig.hull.controller().status().bits() & EMERGENCY_STOP != 0);
        }
    }

    fn event(&mut self, e: BusEvent) -> Option<u8> {
        self.ops += 1;
        self.rig.clear_log();
        let before_ok = self.shadow.model.motor_ok();
        let was_estopped = self.rig.hull.controller().estopped();
        let pec_required = self.rig.hull.controller().options().pec_required;
        let closed = self.shadow.writing.event(e);
        let out = self.rig.bus(e);
        let estopped = self.rig.hull.controller().estopped();
        match closed.as_deref().and_then(|b| classify(b, pec_required)) {
            Some(Seen::Stop) => {
                assert!(estopped, "op {}: FF 00 did not latch", self.ops);
                self.shadow.model.latch();
            }
            Some(Seen::Resume) if self.shadow.model.latched => {
                if estopped {
                    let st = self.rig.hull.controller().battery().status;
                    assert_eq!(
                        st,
                        BatteryStatus::Fault,
                        "op {}: resume held without a voltage fault",
                        self.ops
                    );
                } else {
                    self.shadow.model.resume();
                }
            }
            Some(Seen::Motion(motors)) if !was_estopped => self.shadow.model.motion(motors),
            Some(Seen::SwitchOn(i)) if !was_estopped => self.shadow.model.switch_on(i),
            _ => {}
        }
        if estopped && !self.shadow.model.latched {
            panic!(
                "op {}: {e:?} latched the E-stop without FF 00 or a fault",
                self.ops
            );
        }
        self.check(before_ok, &(e, &closed));
        out
    }

    fn tick(&mut self, dt: u16) {
        self.ops += 1;
        self.rig.clear_log();
        let before_ok = self.shadow.model.motor_ok();
        let timeouts = self.rig.hull.controller().counters().bus_timeouts;
        self.rig.advance(dt as u32);
        self.rig.tick();
        if self.rig.hull.controller().counters().bus_timeouts != timeouts {
            self.shadow.writing.abandon(); // abandoned
        }
        if self.rig.hull.controller().estopped() && !self.shadow.model.latched {
            // Only a voltage fault latches from a tick.
            let st = self.rig.hull.controller().battery().status;
            assert_eq!(
                st,
                BatteryStatus::Fault,
                "op {}: a tick latched the E-stop without a fault",
                self.ops
            );
            self.shadow.model.latch();
        }
        self.check(before_ok, &("tick", dt));
    }

    fn step(&mut self, s: &Step) {
        match s {
            Step::Event(e) => {
                self.event(*e);
            }
            Step::Write(bytes) => {
                self.event(BusEvent::Start(Direction::Write));
                for &b in bytes {
                    self.event(BusEvent::Write(b));
                }
                self.event(BusEvent::Stop);
            }
            Step::Read(n) => {
                self.event(BusEvent::Start(Direction::Read));
                for _ in 0..*n {
                    self.event(BusEvent::Read);
                }
                self.event(BusEvent::Stop);
            }
            Step::WriteRead(bytes, n) => {
                self.event(BusEvent::Start(Direction::Write));
                for &b in bytes {
                    self.event(BusEvent::Write(b));
                }
                self.event(BusEvent::Start(Direction::Read));
                for _ in 0..*n {
                    self.event(BusEvent::Read);
                }
                self.event(BusEvent::Stop);
            }
            Step::Advance(ms) => self.rig.advance(*ms as u32),
            Step::Tick(ms) => self.tick(*ms),
            Step::Battery(raw) => self.rig.board_mut().battery_raw = *raw,
        }
    }

    fn transaction(&mut self, write: &[u8], read: usize) -> Vec<u8> {
        self.event(BusEvent::Start(Direction::Write));
        for &b in write {
            self.event(BusEvent::Write(b));
        }
        self.event(BusEvent::Stop);
        self.event(BusEvent::Start(Direction::Read));
        let out = (0..read)
            .map(|_| self.event(BusEvent::Read).unwrap())
            .collect();
        self.event(BusEvent::Stop);
        out
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 192, ..ProptestConfig::default() })]

    #[test]
    fn random_event_sequences_keep_the_estop_invariant(
        start in prop_oneof![Just(u32::MAX - 2000), any::<u32>(), (u32::MAX - 60_000)..=u32::MAX],
        steps in proptest::collection::vec(step(), 1..300),
    ) {
        let mut run = Run::new(start);
        for s in &steps {
            run.step(s);
        }
        // Close whatever is open, then: queries work, in E-stop too, and answer the state.
        run.event(BusEvent::Stop);
        let st = run.transaction(&[GET_STATUS], 1)[0];
        prop_assert_eq!(st & EMERGENCY_STOP != 0, run.shadow.model.latched);
        let e0 = run.transaction(&[GET_BATTERY], 5);
        prop_assert_eq!(&e0[..], &run.rig.hull.controller().battery().encode()[..]);
        run.transaction(&[code::EMERGENCY_STOP, STOP], 0);
        let st = run.transaction(&[GET_STATUS], 1)[0];
        prop_assert_eq!(st & (EMERGENCY_STOP | BATTERY_RELAY), EMERGENCY_STOP);
        prop_assert_eq!(run.transaction(&[GET_BATTERY], 5)[3], 0, "relay open");
        run.tick(30);
        // Whatever came before, a valid command is obeyed once the latch can clear.
        if run.rig.hull.controller().battery().status != BatteryStatus::Fault {
            // With a PEC: the PEC-mandatory option may be on.
            run.transaction(&[code::EMERGENCY_STOP, RESUME, pec(&[code::EMERGENCY_STOP, RESUME])], 0);
            prop_assert!(!run.shadow.model.latched);
            run.transaction(&[IR, 1, pec(&[IR, 1])], 0);
            prop_assert!(run.rig.level(Output::Ir));
        }
    }
}
