//! The spec's own examples (§7.1 Python, §7.2 Arduino master) replayed at the byte level
//! against `Hull`, with the response bytes and outputs docs/protocol.md implies, worked out by
//! hand from its rules:
//!
//! - speed ramps 5 % per 20 ms motor tick (ticks at power-on and every 20 ms after);
//! - tracks below 20 %, turret below 25 % drive 0;
//! - battery compensation: nominal 12.00 V / filtered battery voltage, clamped to 0.8…1.3;
//! - duty = ⌊|speed| × factor × 255 / 100⌋, sign = direction (the formula of docs/protocol.md §2
//!   taken exactly, truncated once at the end). At the default battery's 12.01 V the factor is
//!   12.00 / 12.01 = 0.99917, so 20 % drives 50 (not 51) and 100 % drives 254;
//! - cannon: the pulse in ms, then 2000 ms of cooldown from its end;
//! - 0xE0: `[cV lo, cV hi, type 0, relay, status]`.

mod common;

use common::{code, status, Bench, CV_12V};

/// Duty of a 0…100 % track speed at 12.01 V, from the rules above (not from the crate).
fn track_duty_12v(speed: i16) -> i16 {
    if speed.abs() < 20 {
        0
    } else {
        let magnitude = (speed.unsigned_abs() as u32 * 255 * 1200 / (1201 * 100)) as i16;
        magnitude * speed.signum()
    }
}

/// Spec §7.1: `write_byte_data(0x08, 0x20, 150)`, `(0x40, 1)`, `(0x32, 128)`,
/// `write_byte(0x08, 0xE0)`, `read_i2c_block_data(0x08, 0, 5)`.
#[test]
fn python_example() {
    let mut b = Bench::new();
    b.w(&[code::TRACKS_MOVE, 150]);
    b.w(&[code::FRONT_LIGHTS, 1]);
    b.w(&[code::CANNON_FIRE, 128]);
    b.w(&[code::GET_BATTERY]);
    // read_i2c_block_data(addr, 0, 5): write 0x00, repeated START, read 5.
    let data = b.wr(&[code::READ_POINTER], 5);
    assert_eq!(
        data,
        [0xB1, 0x04, 0, 1, 0],
        "1201 cV, type unknown, relay closed, ok"
    );
    let voltage = (data[0] as u16 | (data[1] as u16) << 8) as f64 / 100.0;
    assert_eq!(format!("Battery: {voltage}V"), "Battery: 12.01V");
    assert_eq!(CV_12V, 0x04B1);

    // At t=0 the tracks have not moved (the command came after the power-on tick), the
    // lights are on, the cannon fires.
    assert_eq!(b.duties(), [0, 0, 0, 0]);
    assert_eq!(b.levels(), [false, false, true, true, false, true]);
    assert_eq!(b.status(), status::FRONT_LIGHT_ON | status::BATTERY_RELAY);

    // Every millisecond up to 2200: the ramp, the pulse, the cooldown.
    for t in 1..=2200u32 {
        b.run_ms(1);
        let speed = (5 * (t / 20) as i16).min(50);
        let want = track_duty_12v(speed);
        assert_eq!(b.duties(), [want, want, 0, 0], "duties at t={t}");
        assert_eq!(b.cannon(), t < 128, "cannon output at t={t}");
        let ready = t >= 128 + 2000;
        assert_eq!(b.wr(&[code::GET_CANNON], 1), [ready as u8], "0xE2 at t={t}");
        let s = b.status();
        assert_eq!(
            s & status::CANNON_READY != 0,
            ready,
            "status bit 0 at t={t}"
        );
        assert_eq!(
            s & !status::CANNON_READY,
            status::FRONT_LIGHT_ON | status::BATTERY_RELAY
        );
    }
    // The literal values of the ramp.
    let mut b = Bench::new();
    b.w(&[code::TRACKS_MOVE, 150]);
    let mut seen = vec![];
    for _ in 0..10 {
        b.run_ms(20);
        seen.push(b.duties()[0]);
    }
    assert_eq!(seen, [0, 0, 0, 50, 63, 76, 89, 101, 114, 127]);
}

/// Cooldown from the end of the pulse; a fire while not ready is ignored (no pulse, no error,
/// no new cooldown).
#[test]
fn cannon_cycle() {
    let mut b = Bench::new();
    b.run_ms(100);
    b.w(&[code::CANNON_FIRE, 128]); // t=100: on 100..227
    b.run_ms(1000); // t=1100
    b.w(&[code::CANNON_FIRE, 50]); // ignored: cooling down
    assert!(!b.cannon());
    assert_eq!(b.status(), status::BATTERY_RELAY, "not ready, no error");
    b.run_ms(1127); // t=2227
    assert_eq!(b.wr(&[code::GET_CANNON], 1), [0]);
    b.run_ms(1); // t=2228 = 100 + 128 + 2000
    assert_eq!(b.wr(&[code::GET_CANNON], 1), [1]);
    b.w(&[code::CANNON_FIRE, 1]);
    assert!(b.cannon());
    b.run_ms(1);
    assert!(!b.cannon(), "a 1 ms pulse");
}

/// Spec §7.2: `setup()` waits 1000 ms; `loop()` sends `0x20 150`, waits 1000 ms, sends
/// `0x21 100`. Turn 0 does not stop Move (docs/protocol.md §2: two held axes).
#[test]
fn arduino_master_example() {
    let mut b = Bench::new();
    b.run_ms(1000); // delay(1000) in setup()
    assert_eq!(b.duties(), [0; 4]);
    for round in 0..3u32 {
        b.w(&[code::TRACKS_MOVE, 150]); // sendCommand(0x20, 150)
        for dt in 1..=1000u32 {
            b.run_ms(1);
            // The first round ramps from 0 (ticks every 20 ms after the command at t=1000);
            // later rounds hold 50 %.
            let speed = if round == 0 {
                (5 * (dt / 20) as i16).min(50)
            } else {
                50
            };
            let want = track_duty_12v(speed);
            assert_eq!(b.duties(), [want, want, 0, 0], "round {round}, +{dt} ms");
        }
        b.w(&[code::TRACKS_TURN, 100]); // sendCommand(0x21, 100)
        assert_eq!(b.duties(), [127, 127, 0, 0]);
    }
    assert_eq!(
        b.wr(&[code::GET_ALL], 16),
        [0x21, 0xB1, 0x04, 0, 0, 0, 0, 0, 50, 50, 0, 0, 0, 0, 0, 0]
    );
    // The mix (beyond the example): left = move + turn, right = move − turn.
    b.w(&[code::TRACKS_TURN, 120]);
    b.run_ms(80);
    assert_eq!(b.duties(), [178, 76, 0, 0], "70 % and 30 %");
    b.w(&[code::TRACKS_MOVE, 100]);
    b.w(&[code::TRACKS_TURN, 50]);
    b.run_ms(480);
    assert_eq!(b.duties(), [-127, 127, 0, 0], "-50 % and +50 %");
    b.w(&[code::TRACKS_MOVE, 200]);
    b.w(&[code::TRACKS_TURN, 200]);
    b.run_ms(1000);
    assert_eq!(
        b.duties(),
        [254, 0, 0, 0],
        "clamped to 100 % (× 0.99917 = 254), and 0 %"
    );
}

/// Battery compensation away from 12 V.
#[test]
fn battery_compensation() {
    // raw 369 → 10.001 V → 1000 cV: factor 1.2 exactly.
    let mut b = Bench::with_battery(369);
    assert_eq!(b.wr(&[code::GET_BATTERY], 5), [0xE8, 0x03, 0, 1, 0]);
    b.w(&[code::TRACKS_MOVE, 150]);
    b.w(&[code::TURRET_ROTATE, 70]); // −30 %
    b.run_ms(80);
    assert_eq!(
        b.duties(),
        [61, 61, 0, 0],
        "20 % × 1.2 = 24 % → 61; rotate 20 % < 25 %"
    );
    b.run_ms(20);
    assert_eq!(
        b.duties(),
        [76, 76, -76, 0],
        "25 % × 1.2 = 30 % → 76; −25 % → −76"
    );
    b.run_ms(100);
    assert_eq!(
        b.duties(),
        [153, 153, -91, 0],
        "50 % × 1.2 = 60 % → 153; −30 % → −36 % → −91"
    );

    // raw 300 → 8.131 V → 813 cV: 12.00 / 8.13 = 1.48, clamped to 1.3.
    let mut b = Bench::with_battery(300);
    assert_eq!(b.wr(&[code::GET_BATTERY], 5), [0x2D, 0x03, 0, 1, 0]);
    b.w(&[code::TRACKS_MOVE, 170]);
    b.run_ms(80);
    assert_eq!(b.duties()[0], 66, "20 % × 1.3 = 26 % → 66");
    b.run_ms(40);
    assert_eq!(b.duties()[0], 99, "30 % × 1.3 = 39 % → 99");
    b.run_ms(160);
    assert_eq!(b.duties()[0], 232, "70 % × 1.3 = 91 % → 232");
    b.w(&[code::TRACKS_MOVE, 200]);
    b.run_ms(200);
    assert_eq!(b.duties()[0], 255, "100 % × 1.3 → at most 255");

    // raw 600 → 16.262 V → 1626 cV: 0.74, clamped to 0.8.
    let mut b = Bench::with_battery(600);
    assert_eq!(b.wr(&[code::GET_BATTERY], 5), [0x5A, 0x06, 0, 1, 0]);
    b.w(&[code::TRACKS_MOVE, 150]);
    b.run_ms(200);
    assert_eq!(b.duties()[0], 102, "50 % × 0.8 = 40 % → 102");
    b.w(&[code::TRACKS_MOVE, 200]);
    b.run_ms(200);
    assert_eq!(b.duties()[0], 204, "100 % × 0.8 = 80 % → 204");
}
