//! The controller's unit tests: [`Hull`] and [`Controller`] against a recording board.

use super::*;
use crate::hw::{BatteryAdc, GpsSource, Motors, Outputs, PositionSource, Watchdog};
use crate::scale::AdcRaw;
use crate::target::Direction;
use crate::wire::pec;
use std::vec;
use std::vec::Vec;

#[derive(Default)]
struct Board {
    duty: [i16; 4],
    out: [bool; 6],
    feeds: u32,
    /// The battery reads far below every threshold (a voltage fault at the first sample).
    flat_battery: bool,
}
impl Motors for Board {
    fn drive(&mut self, m: Motor, d: Duty) {
        self.duty[m.index()] = d.get();
    }
}
impl Outputs for Board {
    fn set(&mut self, o: Output, on: bool) {
        self.out[o.index()] = on;
    }
}
impl BatteryAdc for Board {
    fn sample(&mut self) -> Option<AdcRaw> {
        AdcRaw::new(if self.flat_battery { 100 } else { 443 })
    }
}
impl PositionSource for Board {}
impl GpsSource for Board {
    fn gps(&mut self) -> Option<Gps> {
        Some(Gps {
            lat_centideg: 5150,
            lon_centideg: -12,
            alt_m: 30,
            fix: response::FixType::Fix3D,
            satellites: 7,
        })
    }
}
impl Watchdog for Board {
    fn feed(&mut self) {
        self.feeds += 1;
    }
}

fn t(ms: u32) -> Instant {
    Instant::from_millis(ms)
}

/// `bytes` with their PEC appended (for the 16-bit codes, which always carry one).
#[cfg(feature = "ext")]
fn pec(bytes: &[u8]) -> Vec<u8> {
    let mut v = bytes.to_vec();
    v.push(pec::of_write(0x08, bytes));
    v
}

fn hull() -> Hull<Board> {
    let mut h = Hull::new(Config::DEFAULT, ResetCause::PowerOn, Board::default()).unwrap();
    h.tick(t(0));
    h
}

/// `[0x40 | 0x41, mode]`: 1 holds a light on, 0 off, 2 blinks it from the command on,
/// `blink_interval_ms` on and as long off, both lights in one phase.
#[test]
fn lights_obey_their_mode() {
    let (front, rear) = (Output::FrontLight.index(), Output::RearLight.index());
    let lights = |h: &Hull<Board>| (h.hw().out[front], h.hw().out[rear]);
    let half = Config::DEFAULT.blink_interval_ms as u32;
    let mut h = hull();
    h.write(t(10), &[0x41, 1]);
    h.tick(t(10));
    assert_eq!(lights(&h), (false, true));
    h.write(t(100), &[0x40, 2]);
    for ms in 100..100 + 4 * half {
        h.tick(t(ms));
        let on = ((ms - 100) / half).is_multiple_of(2);
        assert_eq!(h.hw().out[front], on, "front at +{ms}");
        let levels = h.controller().outputs();
        assert_eq!(levels.output(Output::FrontLight), on, "reported at +{ms}");
        assert!(h.hw().out[rear], "rear holds on at +{ms}");
    }
    let ms = 100 + 4 * half + 7;
    h.write(t(ms), &[0x41, 2]); // joins the running phase, now on
    h.tick(t(ms));
    assert_eq!(lights(&h), (true, true));
    h.tick(t(100 + 5 * half));
    assert_eq!(lights(&h), (false, false));
    // Off, in what would be an on phase.
    let ms = 100 + 6 * half;
    h.write(t(ms), &[0x40, 0]);
    h.tick(t(ms));
    assert_eq!(lights(&h), (false, true));
    h.write(t(ms), &[0x41, 0]);
    h.tick(t(ms));
    assert_eq!(lights(&h), (false, false));
}

/// Uptime counts from the first frame or tick, across the wrap.
#[test]
fn uptime_counts_from_the_first_frame_or_tick() {
    let mut b = Board::default();
    let mut c = Controller::new(Config::DEFAULT, ResetCause::PowerOn).unwrap();
    assert_eq!(c.uptime_ms(), 0);
    c.handle(t(u32::MAX - 9), &RawFrame::new(&[0x30, 1]), &mut b);
    assert_eq!(c.uptime_ms(), 0);
    c.tick(t(u32::MAX), &mut b);
    assert_eq!(c.uptime_ms(), 9);
    c.handle(t(990), &RawFrame::new(&[0x30, 0]), &mut b);
    assert_eq!(c.uptime_ms(), 1000);
    let mut c = Controller::new(Config::DEFAULT, ResetCause::PowerOn).unwrap();
    c.tick(t(500), &mut b);
    c.tick(t(1500), &mut b);
    assert_eq!(c.uptime_ms(), 1000, "from a first tick");
}

/// Each status bit (spec §5) follows what it reports, in either build.
#[test]
fn status_bits_follow_the_state() {
    let mut h = hull();
    let status = |h: &Hull<Board>| h.controller().status().bits();
    assert_eq!(status(&h), 0x21, "cannon ready, relay closed");
    assert!(!h.controller().estopped());
    for (write, bit) in [
        ([0x30, 1], 0x02),
        ([0x31, 1], 0x04),
        ([0x40, 1], 0x08),
        ([0x41, 2], 0x10),
        ([0x99, 0], 0x40), // unknown code: error latched
    ] {
        let before = status(&h);
        h.write(t(1), &write);
        assert_eq!(status(&h), before | bit, "after {write:02x?}");
    }
    h.write(t(1), &[0xFF, 0]);
    assert_eq!(
        status(&h),
        0xC0,
        "E-stop: everything off, relay open, error still latched"
    );
    assert!(h.controller().estopped());
    h.write(t(1), &[0xFF, 1]);
    assert_eq!(
        status(&h),
        0x61,
        "resumed: cannon ready, relay closed, error latched"
    );
    assert!(!h.controller().estopped());
    // A voltage fault (active) and a latched error: the bit is set either way.
    let flat = Board {
        flat_battery: true,
        ..Board::default()
    };
    let mut h = Hull::new(Config::DEFAULT, ResetCause::PowerOn, flat).unwrap();
    h.tick(t(0));
    assert_eq!(status(&h) & 0xC0, 0, "one low sample: no fault yet");
    h.tick(t(2000));
    assert_eq!(status(&h), 0xC0, "the second: voltage fault, E-stop, error");
    h.write(t(1), &[0x99, 0]);
    assert_eq!(status(&h), 0xC0, "and a latched error");
}

#[test]
fn reports_the_reset_cause_it_was_given() {
    for cause in [ResetCause::PowerOn, ResetCause::Watchdog] {
        let c = Controller::new(Config::DEFAULT, cause).unwrap();
        assert_eq!(c.reset_cause(), cause);
    }
}

#[test]
fn hull_poll_at_is_the_controllers() {
    let mut h = hull();
    h.write(t(3), &[0x32, 20]);
    for ms in [3, 10, 22, 23] {
        h.tick(t(ms));
        let next = h.poll_at(t(ms));
        assert_eq!(next, h.controller().poll_at(t(ms)));
        assert!(
            t(ms).since(next).millis() == 0 && next != t(ms),
            "{ms}: {next:?}"
        );
    }
}

fn wr(h: &mut Hull<Board>, now: Instant, bytes: &[u8], n: usize) -> Vec<u8> {
    h.bus(now, BusEvent::Start(Direction::Write));
    for &b in bytes {
        h.bus(now, BusEvent::Write(b));
    }
    h.bus(now, BusEvent::Start(Direction::Read));
    let out = (0..n).filter_map(|_| h.bus(now, BusEvent::Read)).collect();
    h.bus(now, BusEvent::Stop);
    out
}

/// Ticks every millisecond from `from` to `to` inclusive, across the wrap.
/// The target speed of an axis, in percent.
#[cfg(feature = "ext")]
fn target(h: &Hull<Board>, axis: crate::wire::Axis) -> i8 {
    h.controller().motion().target(axis).get()
}

fn run(h: &mut Hull<Board>, from: u32, to: u32) {
    for dt in 0..=to.wrapping_sub(from) {
        h.tick(t(from.wrapping_add(dt)));
    }
}

#[test]
#[cfg(feature = "ext")]
fn pec_mandatory_rejects_writes_without_pec_but_not_a_stop() {
    let mut h = hull();
    h.write(t(1), &[0x60, 1]);
    assert!(h.controller().options().pec_required);
    h.write(t(2), &[0x30, 1]);
    assert!(!h.hw().out[Output::Laser.index()]);
    assert_eq!(h.controller().last_error(), ErrorCode::PecMismatch);
    let p = pec::of_write(0x08, &[0x30, 1]);
    h.write(t(3), &[0x30, 1, p]);
    assert!(h.hw().out[Output::Laser.index()]);
    h.write(t(4), &[0xFF, 0]);
    assert!(h.controller().estopped(), "FF 00 needs no PEC");
    h.write(t(5), &[0xFF, 1]);
    assert!(h.controller().estopped(), "resume does");
    assert_eq!(h.controller().counters().rejected[3], 2);
}

#[test]
#[cfg(feature = "ext")]
fn link_loss_to_the_millisecond_across_the_wrap() {
    let start = u32::MAX - 300;
    let mut h = Hull::new(Config::DEFAULT, ResetCause::PowerOn, Board::default()).unwrap();
    h.tick(t(start));
    // 0x61: 500 ms.
    h.write(t(start), &pec(&[0x61, 0xF4, 0x01]));
    h.write(t(start), &[0x20, 200]);
    h.write(t(start), &[0x31, 1]);
    run(&mut h, start, start.wrapping_add(499));
    assert!(!h.controller().options().link_lost);
    assert!(h.hw().out[Output::Ir.index()]);
    h.tick(t(start.wrapping_add(500)));
    assert!(h.controller().options().link_lost);
    assert!(!h.hw().out[Output::Ir.index()], "IR off at once");
    assert_eq!(target(&h, crate::wire::Axis::Move), 0);
    assert_eq!(
        h.controller().motion().speed(Motor::Left).get(),
        95,
        "ramps down"
    );
    assert!(h.hw().duty[0] > 0, "no E-stop: {:?}", h.hw().duty);
    assert!(!h.controller().estopped());
    assert_eq!(h.controller().counters().link_losses, 1);
    h.write(t(start.wrapping_add(600)), &[0x20, 150]);
    assert!(
        !h.controller().options().link_lost,
        "the next valid frame restores it"
    );
    assert_eq!(target(&h, crate::wire::Axis::Move), 50);
}

/// After a long silence, a link timeout counts from the frame that sets it: no loss at once.
#[test]
#[cfg(feature = "ext")]
fn link_timeout_counts_from_its_own_frame() {
    let mut h = hull();
    h.write(t(1), &[0x20, 150]);
    run(&mut h, 1, 10_000);
    // 0x61: 100 ms, set 9,999 ms after the last frame.
    h.write(t(10_000), &pec(&[0x61, 100, 0]));
    assert_eq!(h.controller().options().link_timeout_ms, 100);
    run(&mut h, 10_000, 10_099);
    assert!(!h.controller().options().link_lost);
    h.tick(t(10_100));
    assert!(h.controller().options().link_lost);
}

#[test]
#[cfg(feature = "ext")]
fn arming_gates_fire_and_laser() {
    let mut h = hull();
    h.write(t(1), &[0x62, 1]);
    h.write(t(1), &[0x30, 1]);
    assert!(!h.hw().out[Output::Laser.index()], "not armed: laser dark");
    h.write(t(2), &[0x32, 50]);
    assert!(!h.hw().out[Output::Cannon.index()]);
    assert_eq!(h.controller().counters().fire_ignored, 1);
    h.write(t(3), &[0x33, 1]);
    assert!(h.hw().out[Output::Laser.index()]);
    h.write(t(4), &[0x32, 50]);
    assert!(h.hw().out[Output::Cannon.index()]);
    h.write(t(5), &[0xFF, 0]);
    assert!(!h.controller().options().armed, "E-stop disarms");
    h.write(t(6), &[0xFF, 1]);
    h.write(t(6), &[0x33, 1]);
    assert!(h.controller().options().armed);
    h.write(t(7), &[0x33, 0]);
    assert!(!h.controller().options().armed);
}

#[test]
#[cfg(feature = "ext")]
fn sixteen_bit_speed() {
    let mut h = hull();
    h.write(t(1), &pec(&[0x22, 0x88, 0x13])); // +5000 = 50.00 %
    assert_eq!(target(&h, crate::wire::Axis::Move), 50);
    h.write(t(1), &pec(&[0x13, 0x0C, 0xFE])); // -500 = -5.00 %
    assert_eq!(target(&h, crate::wire::Axis::Elevate), -5);
    h.write(t(1), &pec(&[0x22, 0x11, 0x27])); // 10001: out of range
    assert_eq!(h.controller().last_error(), ErrorCode::OutOfRange);
    assert_eq!(target(&h, crate::wire::Axis::Move), 50);
}

#[test]
#[cfg(feature = "ext")]
fn extension_queries_after_their_write() {
    let mut h = hull();
    run(&mut h, 1, 40);
    h.write(t(40), &[0xF2]);
    let v = wr(&mut h, t(41), &[0xF2], 9);
    assert_eq!(&v[..3], &[0xF2, b'H', b'C']);
    assert_eq!(v[6], 1);
    assert_eq!(u16::from_le_bytes([v[7], v[8]]), Capabilities::all().bits());

    let g = wr(&mut h, t(42), &[0xE4], 15);
    assert_eq!(
        g[0], 0xE4,
        "combined write-then-read of a new extension query"
    );
    assert_eq!(i32::from_le_bytes([g[1], g[2], g[3], g[4]]), 515_000_000);
    assert_eq!(i32::from_le_bytes([g[9], g[10], g[11], g[12]]), 30_000);
    assert_eq!(&g[13..], &[2, 7]);

    h.write(t(43), &pec(&[0x50, 0x03, 0x00])); // status + battery cV
    let tl = wr(&mut h, t(43), &[0xE5], 6);
    assert_eq!(tl[..3], [0xE5, 0x03, 0x00]);
    assert_eq!(u16::from_le_bytes([tl[4], tl[5]]), 1201);
    assert_eq!(tl[3] & 0x20, 0x20, "relay closed");

    h.write(t(44), &[0xF1]);
    let d = wr(&mut h, t(44), &[0xF1], 32);
    let text = core::str::from_utf8(&d[1..])
        .unwrap()
        .trim_end_matches('\0');
    assert_eq!(text, "HC0.1.0 S21 E0 B1201 U0");
}

#[test]
#[cfg(feature = "ext")]
fn counters_and_options_layouts() {
    let mut h = hull();
    h.write(t(1), &[0x99]);
    h.write(t(2), &[0x20, 250]);
    h.write(t(3), &[0xF3]);
    let c = wr(&mut h, t(1500), &[0xF3], 27);
    let r = CountersReport::decode(&c.clone().try_into().unwrap());
    assert_eq!(c[0], 0xF3);
    assert_eq!(r.rejected, [1, 0, 1, 0]);
    assert_eq!(r.uptime_ms, 1500);
    h.write(t(1501), &pec(&[0x61, 0x32, 0x00]));
    let o = wr(&mut h, t(1502), &[0xF4], 7);
    assert_eq!(o, vec![0xF4, 0, 50, 0, 0, 0, 0]);
    h.write(t(1503), &pec(&[0x61, 0x31, 0x00])); // 49 ms: below the minimum
    assert_eq!(h.controller().last_error(), ErrorCode::OutOfRange);
}

#[test]
fn a_controller_built_at_compile_time_takes_its_reset_cause_later() {
    const BUILT: Controller = match Controller::new(Config::DEFAULT, ResetCause::PowerOn) {
        Ok(c) => c,
        Err(_) => panic!("the default configuration is valid"),
    };
    for cause in [
        ResetCause::PowerOn,
        ResetCause::External,
        ResetCause::BrownOut,
        ResetCause::Watchdog,
        ResetCause::Software,
    ] {
        let mut c = BUILT;
        c.set_reset_cause(cause);
        let direct = Controller::new(Config::DEFAULT, cause).unwrap();
        assert_eq!(
            std::format!("{c:?}"),
            std::format!("{direct:?}"),
            "{cause:?}"
        );
    }
}

struct DefaultConst;
impl ConstConfig for DefaultConst {
    const CONFIG: Config = Config::DEFAULT;
}

struct BadConst;
impl ConstConfig for BadConst {
    const CONFIG: Config = Config {
        ramp_step: 0,
        ..Config::DEFAULT
    };
}

/// A board may sleep until `poll_at` (waking for the bus too) and miss nothing: a
/// controller woken only then behaves, output for output and millisecond for millisecond,
/// as one ticked every millisecond. Ramps, blink, cannon, the battery check (a voltage
/// fault), the I2C timeout and (`ext`) the link-loss failsafe all come due in the run,
/// which starts before the wrap.
#[test]
fn woken_only_at_poll_at_it_misses_nothing() {
    let start = u32::MAX - 2000;
    let mut frames: Vec<(u32, Vec<u8>)> = vec![
        (0, vec![0x20, 200]),
        (7, vec![0x21, 50]),
        (301, vec![0x40, 2]),
        (333, vec![0x32, 20]),
        (900, vec![0x10, 0]),
        (1500, vec![0x32, 255]),
        (2100, vec![0x11, 170]),
        (3001, vec![0x41, 1]),
        (3400, vec![0xFF, 0]),
        (3500, vec![0x21, 150]),
        (3600, vec![0xFF, 1]),
        (3601, vec![0x20, 20]),
    ];
    #[cfg(feature = "ext")]
    frames.extend([(50, pec(&[0x61, 150, 0])), (1200, vec![0x31, 1])]);
    frames.sort();
    // Transaction 9 left open from +2500 to +2600: the I2C timeout at +2535 and +2570.
    let open = |ms: u32| (2500..2600).contains(&ms).then_some(9);
    // A battery period off the motor tick's 20 ms grid, so the motor tick cannot hide it.
    let config = Config {
        battery_interval_ms: 1999,
        battery_window: 1,
        ..Config::DEFAULT
    };
    let new = || Controller::new(config, ResetCause::PowerOn).unwrap();
    let (mut a, mut b) = (new(), new());
    let (mut ha, mut hb) = (Board::default(), Board::default());
    let mut wake = t(start);
    let mut woken = 0;
    for ms in 0..5000u32 {
        let now = t(start.wrapping_add(ms));
        // The battery goes flat: the checks at +1999 and +3998 find it low, and the second
        // raises the voltage fault.
        if ms == 1000 {
            (ha.flat_battery, hb.flat_battery) = (true, true);
        }
        let frame = frames
            .iter()
            .find(|(at, _)| *at == ms)
            .map(|(_, f)| RawFrame::new(f));
        let bus_woke = frame.is_some() || open(ms) != open(ms.wrapping_sub(1));
        for (c, hw, awake) in [
            (&mut a, &mut ha, true),
            (&mut b, &mut hb, bus_woke || now == wake),
        ] {
            if !awake {
                continue;
            }
            if let Some(f) = &frame {
                c.handle(now, f, hw);
            }
            c.watch_bus(now, open(ms));
            c.tick(now, hw);
        }
        if bus_woke || now == wake {
            woken += 1;
            wake = b.poll_at(now);
            assert!(
                wake != now && now.since(wake).millis() == 0,
                "+{ms}: {wake:?}"
            );
            assert_eq!(a.render(), b.render(), "+{ms}");
        }
        assert_eq!(a.outputs(), b.outputs(), "+{ms}");
        assert_eq!((ha.duty, ha.out), (hb.duty, hb.out), "+{ms}");
        // And the levels it reports are the ones it drove.
        let levels = b.outputs();
        for m in Motor::ALL {
            assert_eq!(levels.motor(m).get(), hb.duty[m.index()], "+{ms}");
        }
        for o in Output::ALL {
            assert_eq!(levels.output(o), hb.out[o.index()], "+{ms}");
        }
    }
    assert!(woken < 600, "{woken} wakes in 5 s");
    assert!(b.estopped(), "the voltage fault");
    #[cfg(feature = "ext")]
    {
        assert_eq!(a.counters(), b.counters());
        // At +2535, and at +2570: the transaction was left open after the first.
        assert_eq!(b.counters().bus_timeouts, 2);
        assert!(b.counters().link_losses >= 3, "{:?}", b.counters());
    }
}

#[test]
fn a_fixed_configuration_behaves_as_the_same_value() {
    let mut a = Controller::new(Config::DEFAULT, ResetCause::Watchdog).unwrap();
    let mut b = Controller::<Fixed<DefaultConst>>::fixed(ResetCause::Watchdog).unwrap();
    assert_eq!(a.config(), b.config());
    let (mut ha, mut hb) = (Board::default(), Board::default());
    let frames: &[&[u8]] = &[
        &[0x20, 200],
        &[0x21, 50],
        &[0x40, 2],
        &[0x32, 20],
        &[0x99],
        &[0xF0],
        &[0x10, 0],
        &[0xFF, 0],
        &[0x11, 200],
        &[0xFF, 1],
        &[0x11, 30],
    ];
    for ms in 0..6000u32 {
        let now = t(ms);
        if ms % 250 == 0 {
            let f = RawFrame::new(frames[(ms / 250) as usize % frames.len()]);
            assert_eq!(a.handle(now, &f, &mut ha), b.handle(now, &f, &mut hb));
        }
        assert_eq!(a.watch_bus(now, None), b.watch_bus(now, None));
        a.tick(now, &mut ha);
        b.tick(now, &mut hb);
        assert_eq!(a.render(), b.render(), "{ms}");
        assert_eq!(a.outputs(), b.outputs(), "{ms}");
        assert_eq!(a.poll_at(now), b.poll_at(now), "{ms}");
    }
    assert_eq!((ha.duty, ha.out, ha.feeds), (hb.duty, hb.out, hb.feeds));
    assert_eq!(
        Controller::<Fixed<BadConst>>::fixed(ResetCause::PowerOn).err(),
        Some(ConfigError::RampStep)
    );
}

/// The fused protocol-v1 path (`take_v1`) against decode and obey (`take`): on every code,
/// with data bytes at and past each range's ends, at every length, PEC right and wrong,
/// from states where rules ignore commands (E-stop, a voltage fault, the cannon firing and
/// cooling down, a light blinking), the same outcome and the same controller afterwards.
#[test]
#[cfg(not(feature = "ext"))]
fn the_fused_v1_path_obeys_as_decode_and_obey() {
    let mut b = Board::default();
    let mut fresh = Controller::new(Config::DEFAULT, ResetCause::PowerOn).unwrap();
    fresh.tick(t(0), &mut b);
    let with = |frames: &[&[u8]]| {
        let mut c = fresh.clone();
        for f in frames {
            c.handle(t(1), &RawFrame::new(f), &mut Board::default());
        }
        c
    };
    let mut fault = Controller::new(Config::DEFAULT, ResetCause::Watchdog).unwrap();
    let mut flat = Board {
        flat_battery: true,
        ..Board::default()
    };
    // Two low samples: the voltage fault.
    fault.tick(t(0), &mut flat);
    fault.tick(t(2000), &mut flat);
    assert!(fault.battery.fault() && fault.estopped());
    let states = [
        (fresh.clone(), 1),
        (with(&[&[0xFF, 0]]), 1),
        (with(&[&[0xFF, 0], &[0xFF, 1]]), 1),
        (fault, 1),
        (with(&[&[0x32, 50]]), 2),
        (with(&[&[0x32, 50]]), 100),
        (with(&[&[0x40, 2], &[0x41, 1]]), 300),
    ];
    let mut frames: Vec<Vec<u8>> = vec![vec![]];
    for code in 0..=u8::MAX {
        frames.push(vec![code]);
        frames.push(vec![code; 7]);
        for data in [0, 1, 2, 3, 99, 100, 150, 200, 201, 255] {
            frames.push(vec![code, data]);
            let p = pec::of_write(0x08, &[code, data]);
            frames.push(vec![code, data, p]);
            frames.push(vec![code, data, p ^ 1]);
            frames.push(vec![code, data, 0, pec::of_write(0x08, &[code, data, 0])]);
        }
    }
    for (state, ms) in states {
        for f in &frames {
            let raw = RawFrame::new(f);
            let (mut fused, mut reference) = (state.clone(), state.clone());
            let now = t(ms);
            assert_eq!(
                fused.take_v1(now, &raw),
                reference.take(now, &raw),
                "{f:02x?}"
            );
            assert_eq!(
                std::format!("{fused:?}"),
                std::format!("{reference:?}"),
                "{f:02x?}"
            );
        }
    }
}

#[test]
fn watchdog_reset_is_reported_and_cleared_by_a_status_read() {
    let mut h = Hull::new(Config::DEFAULT, ResetCause::Watchdog, Board::default()).unwrap();
    h.tick(t(0));
    assert_eq!(h.controller().last_error(), ErrorCode::WatchdogReset);
    assert_eq!(wr(&mut h, t(1), &[0xF0], 1)[0] & 0x40, 0x40);
    assert_eq!(wr(&mut h, t(2), &[0xF0], 1)[0] & 0x40, 0);
    assert_eq!(wr(&mut h, t(3), &[0xEF], 16)[14], 7, "the code stays");
}

#[test]
fn a_status_read_clears_the_latch_however_many_renders_came_between() {
    for renders in [1u32, 100, 127, 128, 200, 255, 256, 300] {
        let mut h = hull();
        h.write(t(1), &[0x99]);
        for i in 0..renders {
            h.tick(t(2 + i));
        }
        let now = t(2 + renders);
        assert_eq!(wr(&mut h, now, &[0xF0], 1)[0] & 0x40, 0x40, "{renders}");
        assert_eq!(wr(&mut h, now, &[0xF0], 1)[0] & 0x40, 0, "{renders}");
    }
}

#[test]
fn an_error_after_the_rendered_snapshot_survives_the_read() {
    let mut c = Controller::new(Config::DEFAULT, ResetCause::PowerOn).unwrap();
    let mut b = Board::default();
    let now = t(0);
    c.handle(now, &RawFrame::new(&[0x99]), &mut b);
    let mut target = Target::new(0x08, c.render());
    // The master reads the status of that snapshot; meanwhile a second error latches.
    target.start(Direction::Read);
    assert_eq!(target.read_byte() & 0x40, 0x40);
    target.stop();
    c.handle(now, &RawFrame::new(&[0x20]), &mut b);
    c.notes(target.take_notes());
    assert!(
        c.status().contains(Status::ERROR_STATE),
        "the newer error stays"
    );
}

#[test]
fn supervisor_feeds_only_while_on_time() {
    let mut h = hull();
    run(&mut h, 1, 100);
    let fed = h.hw().feeds;
    assert_eq!(fed, 101);
    assert!(!h.controller().stalled());
    h.tick(t(620)); // the motor tick due at 100 is 520 ms late
    assert_eq!(h.hw().feeds, fed);
    run(&mut h, 621, 700);
    assert_eq!(h.hw().feeds, fed, "withheld until reset");
    assert!(h.controller().stalled());
}
