//! The driver against the real controller: an in-memory bus implementing
//! `embedded_hal::i2c::I2c` drives a [`Hull`] through its bus events, and every driver call
//! is checked against the controller's state, with PEC off and on.
//!
//! The bus turns each `transaction()` into target events as an I2C peripheral reports them:
//! a START with the direction at the first operation and at every change of direction
//! (a Write operation followed by a Read operation is a repeated START), one `Write(b)` per
//! written byte, one `Read` per read byte, and a STOP at the end.
// The full protocol (default features); tests/v1_only.rs covers a build without `ext`.
#![cfg(feature = "ext")]

use std::cell::RefCell;
use std::rc::Rc;

use embedded_hal::i2c::{ErrorKind, ErrorType, I2c, NoAcknowledgeSource, Operation};
use hull_controller::driver::{Error, HullController};
use hull_controller::hw::{Motor, Output};
use hull_controller::target::{BusEvent, Direction};
use hull_controller::wire::response::{FixType, Gps, Position};
use hull_controller::wire::{Axis, LightMode, Percent, Status};
use hull_controller::{Config, Hull, Instant};
use hull_sim::virtual_bus::play_transaction;
use hull_sim::SimBoard as Board;

/// The controller and the bus between it and the driver.
struct World {
    hull: Hull<Board>,
    address: u8,
    now: u32,
    events: Vec<BusEvent>,
    /// Flip this bit mask into the next read's byte at this index (a glitch on SDA).
    corrupt_read: Option<(usize, u8)>,
    /// Flip this bit mask into the next write's byte at this index.
    corrupt_write: Option<(usize, u8)>,
}

impl World {
    fn new() -> World {
        let board = Board {
            // 443 counts ≈ 12.0 V with the spec's divider: healthy, relay closed.
            battery_raw: Some(443),
            position: Some(Position { x: -120, y: 4500 }),
            gps: Some(Gps {
                lat_centideg: 5152,
                lon_centideg: -12,
                alt_m: 35,
                fix: FixType::Fix3D,
                satellites: 9,
            }),
            ..Board::default()
        };
        let mut hull = Hull::new(Config::DEFAULT, Default::default(), board).unwrap();
        hull.tick(Instant::from_millis(0));
        World {
            hull,
            address: Config::DEFAULT.address,
            now: 0,
            events: Vec::new(),
            corrupt_read: None,
            corrupt_write: None,
        }
    }

    fn event(&mut self, e: BusEvent) -> Option<u8> {
        self.events.push(e);
        self.hull.bus(Instant::from_millis(self.now), e)
    }

    /// Lets `ms` milliseconds pass, ticking the controller every millisecond.
    fn advance(&mut self, ms: u32) {
        for _ in 0..ms {
            self.now = self.now.wrapping_add(1);
            self.hull.tick(Instant::from_millis(self.now));
        }
    }

    fn transaction(&mut self, address: u8, ops: &mut [Operation<'_>]) -> Result<(), ErrorKind> {
        if address != self.address {
            return Err(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address));
        }
        // A glitch flips a bit of byte `i` of the next write (or read) part, counted from its
        // START.
        let (mut flip, mut i) = (None, 0);
        play_transaction(ops, |e| {
            Ok::<_, ErrorKind>(match e {
                BusEvent::Start(dir) => {
                    (flip, i) = match dir {
                        Direction::Write => (self.corrupt_write.take(), 0),
                        Direction::Read => (self.corrupt_read.take(), 0),
                    };
                    self.event(e)
                }
                BusEvent::Write(b) => {
                    let b = match flip {
                        Some((j, mask)) if j == i => b ^ mask,
                        _ => b,
                    };
                    i += 1;
                    self.event(BusEvent::Write(b))
                }
                BusEvent::Read => {
                    let b = self.event(e).unwrap_or(0xFF);
                    let b = match flip {
                        Some((j, mask)) if j == i => b ^ mask,
                        _ => b,
                    };
                    i += 1;
                    Some(b)
                }
                BusEvent::Stop => self.event(e),
            })
        })?;
        Ok(())
    }
}

/// The bus: a shared handle on the world, so the test can look at the controller while the
/// driver owns the bus.
#[derive(Clone)]
struct Loopback(Rc<RefCell<World>>);

impl Loopback {
    fn new() -> Loopback {
        Loopback(Rc::new(RefCell::new(World::new())))
    }
    fn world(&self) -> std::cell::RefMut<'_, World> {
        self.0.borrow_mut()
    }
    fn advance(&self, ms: u32) {
        self.world().advance(ms);
    }
    fn status(&self) -> Status {
        self.world().hull.controller().status()
    }
    fn target(&self, axis: Axis) -> i8 {
        self.world().hull.controller().motion().target(axis).get()
    }
    fn output(&self, o: Output) -> bool {
        self.world().hull.hw().levels[o.index()]
    }
    fn rejected(&self) -> [u16; 4] {
        self.world().hull.controller().counters().rejected
    }
    fn frames(&self) -> u16 {
        self.world().hull.controller().counters().frames
    }
    fn take_events(&self) -> Vec<BusEvent> {
        std::mem::take(&mut self.world().events)
    }
}

impl ErrorType for Loopback {
    type Error = ErrorKind;
}

impl I2c for Loopback {
    fn transaction(&mut self, address: u8, ops: &mut [Operation<'_>]) -> Result<(), ErrorKind> {
        self.world().transaction(address, ops)
    }
}

#[cfg(feature = "async")]
impl embedded_hal_async::i2c::I2c for Loopback {
    async fn transaction(
        &mut self,
        address: u8,
        ops: &mut [Operation<'_>],
    ) -> Result<(), ErrorKind> {
        self.world().transaction(address, ops)
    }
}

fn pct(v: i8) -> Percent {
    Percent::new(v).unwrap()
}

fn driver(pec: bool) -> (HullController<Loopback>, Loopback) {
    let bus = Loopback::new();
    let mut d = HullController::new(bus.clone());
    d.enable_pec(pec);
    (d, bus)
}

/// Runs every call of the driver against the controller and checks each result.
fn every_call(pec: bool) {
    let (mut d, bus) = driver(pec);

    // Motion: each axis held independently.
    d.tracks_move(pct(50)).unwrap();
    assert_eq!(bus.target(Axis::Move), 50);
    d.tracks_turn_percent(-20).unwrap();
    assert_eq!(bus.target(Axis::Turn), -20);
    assert_eq!(bus.target(Axis::Move), 50, "a turn keeps the move");
    d.turret_rotate(pct(-100)).unwrap();
    assert_eq!(bus.target(Axis::Rotate), -100);
    d.turret_elevate_percent(100).unwrap();
    assert_eq!(bus.target(Axis::Elevate), 100);
    assert_eq!(d.tracks_move_percent(101), Err(Error::InvalidInputData));
    assert_eq!(bus.target(Axis::Move), 50, "nothing sent");

    // Let the ramps run (5 % per 20 ms tick) and read them back in the telemetry.
    bus.advance(200);
    let all = d.all_sensors().unwrap();
    let expected = {
        let w = bus.world();
        let m = w.hull.controller().motion();
        (
            m.speed(Motor::Left).get(),
            m.speed(Motor::Right).get(),
            m.speed(Motor::Rotate).get(),
            m.speed(Motor::Elevate).get(),
        )
    };
    assert_eq!((all.left, all.right, all.rotate, all.elevate), expected);
    assert_ne!(expected, (0, 0, 0, 0));
    assert_eq!(all.position, Position { x: -120, y: 4500 });
    assert_eq!((all.fix, all.satellites), (FixType::Fix3D, 9));
    assert_eq!(all.sequence, 0, "first 0xEF read after reset");
    assert_eq!(d.all_sensors().unwrap().sequence, 1);

    // Switches and lights, in the controller's state and on the board's pins.
    d.laser(true).unwrap();
    assert!(bus.status().contains(Status::LASER_ON));
    assert!(bus.output(Output::Laser));
    d.ir(true).unwrap();
    assert!(bus.output(Output::Ir));
    d.ir(false).unwrap();
    assert!(!bus.output(Output::Ir));
    d.front_lights(LightMode::Blink).unwrap();
    d.rear_lights(LightMode::On).unwrap();
    assert!(bus.output(Output::RearLight));
    let s = d.status().unwrap();
    assert_eq!(s, bus.status());
    assert!(s.contains(Status::LASER_ON | Status::FRONT_LIGHT_ON | Status::REAR_LIGHT_ON));
    assert!(!s.contains(Status::IR_ON));

    // Battery and position, as the controller holds them.
    let b = d.battery().unwrap();
    assert_eq!(b, bus.world().hull.controller().battery());
    assert!(b.centivolts > 1100 && b.centivolts < 1300, "{b:?}");
    assert!(b.relay);
    assert_eq!(d.position().unwrap(), Position { x: -120, y: 4500 });
    let g = d.gps().unwrap();
    assert_eq!((g.lat_centideg, g.lon_centideg, g.alt_m), (5152, -12, 35));

    // The cannon: ready, fires, cools down for 2 s after the pulse (spec §8).
    assert!(d.cannon_ready().unwrap());
    d.fire(100).unwrap();
    assert!(bus.output(Output::Cannon), "pulse running");
    assert!(!d.cannon_ready().unwrap());
    bus.advance(100);
    assert!(!bus.output(Output::Cannon), "pulse over");
    assert!(!d.cannon_ready().unwrap(), "cooling down");
    bus.advance(2000);
    assert!(d.cannon_ready().unwrap());
    assert!(d.status().unwrap().contains(Status::CANNON_READY));

    // E-stop: everything off at once, latched; queries still work; resume restarts nothing.
    d.emergency_stop().unwrap();
    assert!(bus.world().hull.controller().estopped());
    let s = d.status().unwrap();
    assert!(s.contains(Status::EMERGENCY_STOP));
    assert!(!s.contains(Status::LASER_ON | Status::BATTERY_RELAY));
    assert!(!d.cannon_ready().unwrap());
    assert_eq!(bus.target(Axis::Move), 0);
    d.laser(true).unwrap();
    assert!(!bus.output(Output::Laser), "ignored in E-stop");
    d.resume().unwrap();
    assert!(!bus.world().hull.controller().estopped());
    assert!(!d.status().unwrap().contains(Status::EMERGENCY_STOP));
    assert_eq!(bus.target(Axis::Move), 0, "nothing restarts by itself");

    // Every frame was accepted: no PEC mismatch, no wrong length, no bad range.
    assert_eq!(bus.rejected(), [0; 4]);
    assert!(!d.status().unwrap().contains(Status::ERROR_STATE));
    let _bus: Loopback = d.destroy();
}

#[test]
fn every_call_without_pec() {
    every_call(false);
}

#[test]
fn every_call_with_pec() {
    every_call(true);
}

#[test]
fn a_query_is_one_combined_transaction() {
    for pec in [false, true] {
        let (mut d, bus) = driver(pec);
        bus.take_events();
        d.battery().unwrap();
        let mut expected = vec![
            BusEvent::Start(Direction::Write),
            BusEvent::Write(0xE0),
            BusEvent::Start(Direction::Read), // repeated START, no STOP before it
        ];
        expected.extend(std::iter::repeat_n(BusEvent::Read, 5 + pec as usize));
        expected.push(BusEvent::Stop);
        assert_eq!(bus.take_events(), expected);
    }
}

#[test]
fn a_command_is_one_write() {
    let (mut d, bus) = driver(true);
    bus.take_events();
    d.tracks_move(pct(50)).unwrap();
    let ev = bus.take_events();
    assert_eq!(ev.len(), 5, "{ev:?}");
    assert_eq!(
        &ev[..3],
        &[
            BusEvent::Start(Direction::Write),
            BusEvent::Write(0x20),
            BusEvent::Write(150),
        ]
    );
    assert!(matches!(ev[3], BusEvent::Write(_)), "the PEC byte");
    assert_eq!(ev[4], BusEvent::Stop);
}

#[test]
fn the_controller_checks_the_drivers_pec() {
    let (mut d, bus) = driver(true);
    let frames = bus.frames();
    d.laser(true).unwrap();
    assert_eq!(bus.frames(), frames + 1);
    assert_eq!(bus.rejected(), [0; 4]);
    // The data byte glitches on the way: the controller rejects the frame by its PEC.
    bus.world().corrupt_write = Some((1, 0x01));
    d.laser(false).unwrap();
    assert_eq!(bus.rejected(), [0, 0, 0, 1], "one PEC mismatch");
    assert!(
        bus.output(Output::Laser),
        "the corrupted frame was not obeyed"
    );
    // Without PEC a glitch goes through: 150 ^ 0x08 = 158 commands +58 %, not +50 %.
    d.enable_pec(false);
    bus.world().corrupt_write = Some((1, 0x08));
    d.tracks_move(pct(50)).unwrap();
    assert_eq!(bus.target(Axis::Move), 58, "no PEC, no protection");
    // The status read reports the latched error once, then clears it.
    assert!(d.status().unwrap().contains(Status::ERROR_STATE));
    assert!(!d.status().unwrap().contains(Status::ERROR_STATE));
}

#[test]
fn the_driver_checks_the_controllers_pec() {
    let (mut d, bus) = driver(true);
    for (i, query) in [
        (0usize, "battery"),
        (4, "battery status byte"),
        (5, "PEC byte"),
    ] {
        bus.world().corrupt_read = Some((i, 0x10));
        match d.battery() {
            Err(Error::Pec { expected, received }) => assert_ne!(expected, received, "{query}"),
            other => panic!("{query}: {other:?}"),
        }
    }
    bus.world().corrupt_read = Some((0, 0x80));
    assert!(matches!(d.status(), Err(Error::Pec { .. })));
    bus.world().corrupt_read = Some((15, 0x01));
    assert!(matches!(d.all_sensors(), Err(Error::Pec { .. })));
    // Undisturbed, the same reads pass.
    d.battery().unwrap();
    d.status().unwrap();
    d.all_sensors().unwrap();
}

#[test]
fn without_pec_a_glitch_goes_unnoticed() {
    let (mut d, bus) = driver(false);
    let good = d.battery().unwrap();
    bus.world().corrupt_read = Some((0, 0x01));
    let bad = d.battery().unwrap();
    assert_eq!(bad.centivolts, good.centivolts ^ 1);
}

#[test]
fn a_controller_at_another_address_does_not_answer() {
    let bus = Loopback::new();
    let mut d = HullController::new_with_address(bus.clone(), 0x09);
    assert_eq!(
        d.status(),
        Err(Error::I2c(ErrorKind::NoAcknowledge(
            NoAcknowledgeSource::Address
        )))
    );
    assert_eq!(
        d.laser(true),
        Err(Error::I2c(ErrorKind::NoAcknowledge(
            NoAcknowledgeSource::Address
        )))
    );
    assert!(!bus.output(Output::Laser));
}

#[test]
fn spacing_on_the_bus_clock() {
    let bus = Loopback::new();
    let clock = {
        let world = bus.0.clone();
        move || world.borrow().now
    };
    let mut d = HullController::new(bus.clone()).with_spacing(clock);
    d.enable_pec(true);
    d.tracks_move(pct(30)).unwrap();
    bus.advance(10);
    assert_eq!(d.tracks_move(pct(60)), Err(Error::TooSoon { wait_ms: 10 }));
    assert_eq!(bus.target(Axis::Move), 30, "nothing sent");
    bus.advance(10);
    d.tracks_move(pct(60)).unwrap();
    assert_eq!(bus.target(Axis::Move), 60);
    bus.advance(20);
    assert!(d.status().is_ok());
}

// ---- Extensions (docs/protocol.md §5–7) ----

use hull_controller::driver::DiagnosticsText;
use hull_controller::wire::response::{Capabilities, TelemetryFields};

/// A `DelayNs` that lets the controller run: each delay advances the world's clock (rounded
/// up to whole milliseconds) and records the call in ns.
struct WorldDelay {
    bus: Loopback,
    calls: Vec<u32>,
}

impl WorldDelay {
    fn new(bus: &Loopback) -> WorldDelay {
        WorldDelay {
            bus: bus.clone(),
            calls: Vec::new(),
        }
    }
}

impl embedded_hal::delay::DelayNs for WorldDelay {
    fn delay_ns(&mut self, ns: u32) {
        self.calls.push(ns);
        self.bus.advance(ns.div_ceil(1_000_000));
    }
}

impl Loopback {
    fn counters(&self) -> hull_controller::controller::Counters {
        *self.world().hull.controller().counters()
    }
    fn options(&self) -> hull_controller::wire::response::Options {
        self.world().hull.controller().options()
    }
}

/// Every extension call against the controller, checked against its state.
fn every_extension_call(pec: bool) {
    let (mut d, bus) = driver(pec);
    let mut delay = WorldDelay::new(&bus);

    // Discovery.
    assert_eq!(d.capabilities(), None);
    let v = d
        .probe(&mut delay)
        .unwrap()
        .expect("an extended controller");
    assert_eq!(v, hull_controller::controller::VERSION);
    assert_eq!(v.protocol, 1);
    assert_eq!(v.capabilities.bits(), 0x01FF, "every extension");
    assert_eq!(d.capabilities(), Some(Capabilities::all()));
    assert_eq!(d.version(&mut delay).unwrap(), Some(v));
    assert!(delay.calls.is_empty(), "answered at the first read");

    // 16-bit speeds, applied at 1 %.
    d.set_speed16_centi(Axis::Move, 5000).unwrap();
    assert_eq!(bus.target(Axis::Move), 50);
    d.set_speed16_centi(Axis::Turn, -2049).unwrap();
    assert_eq!(bus.target(Axis::Turn), -20);
    d.set_speed16_centi(Axis::Rotate, 10000).unwrap();
    assert_eq!(bus.target(Axis::Rotate), 100);
    d.set_speed16_centi(Axis::Elevate, -500).unwrap();
    assert_eq!(bus.target(Axis::Elevate), -5);
    assert_eq!(
        d.set_speed16_centi(Axis::Move, 10001),
        Err(Error::InvalidInputData)
    );
    assert_eq!(bus.target(Axis::Move), 50, "nothing sent");
    bus.advance(100);

    // Precise GPS: the board's 0xE3 fix in 0xE4's units.
    let g = d.gps_precise(&mut delay).unwrap();
    assert_eq!(
        (g.lat_e7, g.lon_e7, g.alt_mm),
        (515_200_000, -1_200_000, 35_000)
    );
    assert_eq!((g.fix, g.satellites), (FixType::Fix3D, 9));

    // Telemetry: every field by default (the driver reads the longest response), then a set.
    let t = d.telemetry(&mut delay).unwrap();
    assert_eq!(t.fields, TelemetryFields::all());
    let (status, speeds, uptime) = {
        let w = bus.world();
        let c = w.hull.controller();
        let m = c.motion();
        (
            c.status(),
            [m.speed(Motor::Left).get(), m.speed(Motor::Right).get()],
            c.uptime_ms(),
        )
    };
    assert_eq!(t.status, Some(status));
    assert_eq!(t.tracks, Some(speeds));
    assert_ne!(speeds, [0, 0]);
    assert_eq!(t.position, Some(Position { x: -120, y: 4500 }));
    assert_eq!(t.uptime_ms, Some(uptime));
    assert_eq!(t.cannon_ready, Some(true));
    let set = TelemetryFields::BATTERY_CV | TelemetryFields::UPTIME | TelemetryFields::CANNON;
    d.select_telemetry(set).unwrap();
    bus.advance(7);
    let t = d.telemetry(&mut delay).unwrap();
    assert_eq!(t.fields, set);
    assert_eq!(
        t.battery_centivolts,
        Some(bus.world().hull.controller().battery().centivolts)
    );
    assert_eq!(t.uptime_ms, Some(uptime + 7));
    assert_eq!((t.status, t.tracks, t.position), (None, None, None));

    // Diagnostics text.
    let text: DiagnosticsText = d.diagnostics(&mut delay).unwrap();
    assert!(text.starts_with("HC"), "{text}");
    assert!(text.starts_with("HC0.1.0 S"), "{text}");
    assert!(text.contains(" B1"), "battery in cV: {text}");

    // Options, arming.
    let o = d.options(&mut delay).unwrap();
    assert_eq!(o, bus.options());
    assert!(!o.pec_required && !o.arming_required && !o.armed && !o.link_lost);
    assert_eq!(o.link_timeout_ms, 0);
    assert_eq!(d.peek_options().unwrap(), o);
    d.arm().unwrap();
    assert!(bus.options().armed);
    assert!(
        d.peek_options().unwrap().armed,
        "commands keep the selection"
    );
    d.disarm().unwrap();
    assert!(!d.options(&mut delay).unwrap().armed);

    // Counters: every frame accepted.
    let c = d.counters(&mut delay).unwrap();
    assert_eq!(c.rejected, [0; 4]);
    assert_eq!(c.frames, bus.counters().frames);
    assert!(c.frames >= 15, "{c:?}");
    assert_eq!(c.uptime_ms, bus.world().hull.controller().uptime_ms());
    assert!(
        delay.calls.is_empty(),
        "no retry needed: the loopback renders at once"
    );

    // v1 calls still work next to the extensions.
    assert!(!d.status().unwrap().contains(Status::ERROR_STATE));
    assert_eq!(bus.rejected(), [0; 4]);
}

#[test]
fn every_extension_call_without_pec() {
    every_extension_call(false);
}

#[test]
fn every_extension_call_with_pec() {
    every_extension_call(true);
}

#[test]
fn an_extension_query_is_a_write_then_a_separate_plain_read() {
    for pec in [false, true] {
        let (mut d, bus) = driver(pec);
        bus.take_events();
        d.options(&mut NoDelay).unwrap();
        let mut expected = vec![BusEvent::Start(Direction::Write), BusEvent::Write(0xF4)];
        if pec {
            expected.push(BusEvent::Write(0x00));
            expected.push(BusEvent::Write(hull_controller::wire::pec::of_write(
                0x08,
                &[0xF4, 0x00],
            )));
        }
        expected.extend([BusEvent::Stop, BusEvent::Start(Direction::Read)]);
        expected.extend(std::iter::repeat_n(BusEvent::Read, 7 + pec as usize));
        expected.push(BusEvent::Stop);
        assert_eq!(bus.take_events(), expected, "pec {pec}");
        assert_eq!(bus.rejected(), [0; 4]);
    }
}

#[test]
fn telemetry_reads_just_the_selected_fields() {
    for pec in [false, true] {
        let (mut d, bus) = driver(pec);
        d.select_telemetry(TelemetryFields::STATUS).unwrap();
        bus.take_events();
        let t = d.telemetry(&mut NoDelay).unwrap();
        assert_eq!(t.status, Some(bus.status()));
        let reads = bus
            .take_events()
            .iter()
            .filter(|e| **e == BusEvent::Read)
            .count();
        assert_eq!(reads, 4 + pec as usize, "code, mask, status (+ PEC)");
    }
}

/// A `DelayNs` that must not be called.
struct NoDelay;
impl embedded_hal::delay::DelayNs for NoDelay {
    fn delay_ns(&mut self, ns: u32) {
        panic!("unexpected delay of {ns} ns");
    }
}

#[test]
fn link_timeout_then_silence_loses_the_link() {
    for pec in [false, true] {
        let (mut d, bus) = driver(pec);
        let mut delay = WorldDelay::new(&bus);
        d.probe(&mut delay).unwrap();
        assert!(!d.options(&mut delay).unwrap().link_lost);
        d.set_link_timeout_ms(100).unwrap();
        d.tracks_move(pct(60)).unwrap();
        d.ir(true).unwrap();
        assert_eq!(bus.options().link_timeout_ms, 100);
        // No frame for 99 ms: still up. Peeking is a read, not a frame.
        bus.advance(99);
        let o = d.peek_options().unwrap();
        assert_eq!((o.link_timeout_ms, o.link_lost), (100, false));
        assert!(bus.output(Output::Ir));
        // The 100th millisecond without a frame: the failsafe.
        bus.advance(1);
        assert!(d.peek_options().unwrap().link_lost, "pec {pec}");
        assert!(bus.options().link_lost);
        assert!(!bus.output(Output::Ir), "IR off");
        assert_eq!(bus.target(Axis::Move), 0, "motion targets 0");
        assert!(!bus.world().hull.controller().estopped(), "not an E-stop");
        // Any query write is a valid frame: it restores the link before the answer.
        let c = d.counters(&mut delay).unwrap();
        assert_eq!(c.link_losses, 1);
        assert!(!d.options(&mut delay).unwrap().link_lost);
        assert!(!bus.options().link_lost);
        d.tracks_move(pct(30)).unwrap();
        assert_eq!(bus.target(Axis::Move), 30, "obeyed normally");
        // Off again: silence is fine.
        d.set_link_timeout(hull_controller::wire::LinkTimeout::OFF)
            .unwrap();
        bus.advance(1000);
        assert!(!d.options(&mut delay).unwrap().link_lost);
        assert_eq!(bus.counters().link_losses, 1);
        assert_eq!(bus.rejected(), [0; 4]);
    }
}

#[test]
fn arming_required_ignores_fire_until_armed() {
    for pec in [false, true] {
        let (mut d, bus) = driver(pec);
        let mut delay = WorldDelay::new(&bus);
        d.set_arming_required(true).unwrap();
        let o = d.options(&mut delay).unwrap();
        assert!(o.arming_required && !o.armed);
        d.laser(true).unwrap();
        assert!(!bus.output(Output::Laser), "not armed: dark");
        assert!(!d.cannon_ready().unwrap(), "not armed: not ready");
        d.fire(50).unwrap();
        assert!(!bus.output(Output::Cannon), "fire ignored");
        assert_eq!(d.counters(&mut delay).unwrap().fire_ignored, 1);
        d.arm().unwrap();
        assert!(d.options(&mut delay).unwrap().armed);
        assert!(bus.output(Output::Laser), "armed: lit");
        assert!(d.cannon_ready().unwrap());
        d.fire(50).unwrap();
        assert!(bus.output(Output::Cannon), "armed: fires");
        bus.advance(50);
        assert!(!bus.output(Output::Cannon));
        d.disarm().unwrap();
        assert!(!bus.output(Output::Laser));
        bus.advance(2000);
        d.fire(50).unwrap();
        assert!(!bus.output(Output::Cannon), "disarmed again");
        assert_eq!(d.counters(&mut delay).unwrap().fire_ignored, 2);
        // E-stop disarms.
        d.arm().unwrap();
        d.emergency_stop().unwrap();
        d.resume().unwrap();
        assert!(!d.options(&mut delay).unwrap().armed);
        // Not required: fires unarmed.
        d.set_arming_required(false).unwrap();
        d.fire(10).unwrap();
        assert!(bus.output(Output::Cannon));
        assert_eq!(bus.rejected(), [0; 4]);
    }
}

#[test]
fn pec_mandatory_rejects_a_write_without_pec() {
    for pec in [false, true] {
        let (mut d, bus) = driver(pec);
        let mut delay = WorldDelay::new(&bus);
        d.set_pec_required(true).unwrap();
        assert!(d.pec_enabled(), "turned on by the driver");
        assert!(d.options(&mut delay).unwrap().pec_required);
        d.laser(true).unwrap();
        assert!(bus.output(Output::Laser), "with PEC: obeyed");
        assert_eq!(d.counters(&mut delay).unwrap().rejected, [0; 4]);
        // The driver's PEC off: its next write is rejected, queries still work.
        d.enable_pec(false);
        d.laser(false).unwrap();
        assert!(bus.output(Output::Laser), "without PEC: rejected");
        let c = d.counters(&mut delay).unwrap();
        assert_eq!(c.rejected, [0, 0, 0, 1], "counted as a PEC error");
        assert!(d.status().unwrap().contains(Status::ERROR_STATE));
        assert_eq!(d.all_sensors().unwrap().last_error, 4);
        // A stop needs no PEC.
        d.emergency_stop().unwrap();
        assert!(bus.world().hull.controller().estopped());
        d.resume().unwrap();
        assert!(bus.world().hull.controller().estopped(), "a resume does");
        assert_eq!(bus.counters().rejected, [0, 0, 0, 2]);
        d.enable_pec(true);
        d.resume().unwrap();
        assert!(!bus.world().hull.controller().estopped());
        d.set_pec_required(false).unwrap();
        d.enable_pec(false);
        d.laser(true).unwrap();
        assert!(bus.output(Output::Laser), "optional again");
        assert!(!d.options(&mut delay).unwrap().pec_required);
    }
}

#[test]
fn the_driver_checks_the_pec_of_extension_responses() {
    let (mut d, bus) = driver(true);
    let mut delay = WorldDelay::new(&bus);
    // A glitch past byte 0: the PEC catches it.
    bus.world().corrupt_read = Some((3, 0x01));
    assert!(matches!(d.counters(&mut delay), Err(Error::Pec { .. })));
    bus.world().corrupt_read = Some((7, 0x80)); // the PEC byte of 0xF4
    assert!(matches!(d.options(&mut delay), Err(Error::Pec { .. })));
    // A glitch in byte 0: not this query's response, read again after a delay.
    bus.world().corrupt_read = Some((0, 0x01));
    let v = d.version(&mut delay).unwrap();
    assert!(v.is_some());
    assert_eq!(delay.calls, vec![1_000_000]);
    // The controller checks the PEC of the query's write `[0xF4, 0x00, pec]`: a glitch is
    // rejected, the selection stays 0xF2, and no read starts with 0xF4.
    bus.world().corrupt_write = Some((1, 0x20));
    assert_eq!(d.options(&mut delay), Err(Error::NotReady));
    assert_eq!(bus.rejected(), [0, 0, 0, 1]);
    assert!(d.options(&mut delay).is_ok());
}

/// The controller as an interrupt-driven board runs it: the interrupt feeds the target, the
/// main loop (here: `advance`) takes frames, ticks and installs a new snapshot. A response
/// to an extension query is rendered only at the next main-loop pass after its write.
struct Lagging {
    controller: hull_controller::Controller,
    target: hull_controller::target::Target,
    board: Board,
    now: u32,
}

impl Lagging {
    fn new() -> Lagging {
        let mut controller =
            hull_controller::Controller::new(Config::DEFAULT, Default::default()).unwrap();
        let mut board = Board {
            battery_raw: Some(443),
            ..Board::default()
        };
        controller.tick(Instant::from_millis(0), &mut board);
        let target = hull_controller::target::Target::new(0x08, controller.render());
        Lagging {
            controller,
            target,
            board,
            now: 0,
        }
    }

    /// One main-loop pass per millisecond.
    fn advance(&mut self, ms: u32) {
        for _ in 0..ms {
            self.now += 1;
            let now = Instant::from_millis(self.now);
            self.controller.notes(self.target.take_notes());
            while let Some(f) = self.target.take_frame() {
                self.controller.handle(now, &f, &mut self.board);
            }
            self.controller.tick(now, &mut self.board);
            let r = self.controller.render();
            self.target.install(&r);
        }
    }
}

#[derive(Clone)]
struct LaggingBus(Rc<RefCell<Lagging>>);

impl ErrorType for LaggingBus {
    type Error = ErrorKind;
}

impl I2c for LaggingBus {
    fn transaction(&mut self, address: u8, ops: &mut [Operation<'_>]) -> Result<(), ErrorKind> {
        assert_eq!(address, 0x08);
        let mut w = self.0.borrow_mut();
        let mut dir = None;
        for op in ops.iter_mut() {
            match op {
                Operation::Write(bytes) => {
                    if dir != Some(Direction::Write) {
                        w.target.event(BusEvent::Start(Direction::Write));
                        dir = Some(Direction::Write);
                    }
                    for &b in bytes.iter() {
                        w.target.event(BusEvent::Write(b));
                    }
                }
                Operation::Read(buf) => {
                    if dir != Some(Direction::Read) {
                        w.target.event(BusEvent::Start(Direction::Read));
                        dir = Some(Direction::Read);
                    }
                    for slot in buf.iter_mut() {
                        *slot = w.target.event(BusEvent::Read).unwrap_or(0xFF);
                    }
                }
            }
        }
        w.target.event(BusEvent::Stop);
        Ok(())
    }
}

struct LaggingDelay(LaggingBus, Vec<u32>);

impl embedded_hal::delay::DelayNs for LaggingDelay {
    fn delay_ns(&mut self, ns: u32) {
        self.1.push(ns);
        self.0 .0.borrow_mut().advance(ns.div_ceil(1_000_000));
    }
}

#[test]
fn a_lagging_controller_is_read_again_after_its_main_loop_ran() {
    for pec in [false, true] {
        let bus = LaggingBus(Rc::new(RefCell::new(Lagging::new())));
        let mut delay = LaggingDelay(bus.clone(), Vec::new());
        let mut d = HullController::new(bus.clone());
        d.enable_pec(pec);
        // The first read comes before the main loop saw the write: no extension response yet.
        let v = d.probe(&mut delay).unwrap();
        assert_eq!(v, Some(hull_controller::controller::VERSION));
        assert_eq!(delay.1, vec![1_000_000], "one delay, then the answer");
        // The buffer holds 0xF2 now; asking for 0xF4 reads the stale 0xF2 first.
        let o = d.options(&mut delay).unwrap();
        assert!(!o.pec_required);
        assert_eq!(delay.1.len(), 2);
        // A combined write-then-read would have returned the stale buffer: the driver's way
        // does not.
        let text = d.diagnostics(&mut delay).unwrap();
        assert!(text.starts_with("HC"), "{text}");
        // Without main-loop passes, the attempts run out: NotReady, and a retry succeeds.
        let mut stuck = NoDelayCounting(0);
        assert_eq!(d.counters(&mut stuck), Err(Error::NotReady));
        assert_eq!(stuck.0, 2);
        bus.0.borrow_mut().advance(1);
        assert!(d.counters(&mut stuck).is_ok());
        assert_eq!(bus.0.borrow().controller.counters().rejected, [0; 4]);
    }
}

/// A `DelayNs` that counts calls and lets no time pass.
struct NoDelayCounting(u32);
impl embedded_hal::delay::DelayNs for NoDelayCounting {
    fn delay_ns(&mut self, _: u32) {
        self.0 += 1;
    }
}

#[cfg(feature = "async")]
mod asynchronous {
    use super::*;
    use hull_controller::driver::HullControllerAsync;
    use std::future::Future;
    use std::pin::pin;
    use std::sync::Arc;
    use std::task::{Context, Poll, Wake, Waker};

    struct Noop;
    impl Wake for Noop {
        fn wake(self: Arc<Self>) {}
    }

    /// Runs a future whose every await is ready at once (the loopback never waits).
    fn block_on<F: Future>(f: F) -> F::Output {
        let waker = Waker::from(Arc::new(Noop));
        let mut cx = Context::from_waker(&waker);
        let mut f = pin!(f);
        for _ in 0..1000 {
            if let Poll::Ready(v) = f.as_mut().poll(&mut cx) {
                return v;
            }
        }
        panic!("the future did not finish");
    }

    async fn every_call(pec: bool) {
        let bus = Loopback::new();
        let mut d = HullControllerAsync::new(bus.clone());
        d.enable_pec(pec);
        d.tracks_move(pct(50)).await.unwrap();
        d.tracks_turn(pct(-20)).await.unwrap();
        d.turret_rotate_percent(40).await.unwrap();
        d.turret_elevate(pct(-40)).await.unwrap();
        assert_eq!(
            [Axis::Move, Axis::Turn, Axis::Rotate, Axis::Elevate].map(|a| bus.target(a)),
            [50, -20, 40, -40]
        );
        assert_eq!(
            d.tracks_move_percent(-101).await,
            Err(Error::InvalidInputData)
        );
        d.laser(true).await.unwrap();
        d.ir(true).await.unwrap();
        d.front_lights(LightMode::On).await.unwrap();
        d.rear_lights(LightMode::Blink).await.unwrap();
        let s = d.status().await.unwrap();
        assert_eq!(s, bus.status());
        assert!(s.contains(Status::LASER_ON | Status::IR_ON | Status::REAR_LIGHT_ON));
        assert_eq!(
            d.battery().await.unwrap(),
            bus.world().hull.controller().battery()
        );
        assert_eq!(d.position().await.unwrap(), Position { x: -120, y: 4500 });
        assert_eq!(d.gps().await.unwrap().satellites, 9);
        assert_eq!(d.all_sensors().await.unwrap().sequence, 0);
        assert!(d.cannon_ready().await.unwrap());
        d.fire(50).await.unwrap();
        assert!(bus.output(Output::Cannon));
        assert!(!d.cannon_ready().await.unwrap());
        d.emergency_stop().await.unwrap();
        assert!(d.status().await.unwrap().contains(Status::EMERGENCY_STOP));
        d.resume().await.unwrap();
        assert!(!d.status().await.unwrap().contains(Status::EMERGENCY_STOP));
        if pec {
            bus.world().corrupt_read = Some((0, 1));
            assert!(matches!(d.status().await, Err(Error::Pec { .. })));
        }
        assert_eq!(bus.rejected(), [0; 4]);
        let _bus = d.destroy();
    }

    #[test]
    fn every_call_async_without_pec() {
        block_on(every_call(false));
    }

    #[test]
    fn every_call_async_with_pec() {
        block_on(every_call(true));
    }

    struct AsyncDelay(Loopback, Vec<u32>);
    impl embedded_hal_async::delay::DelayNs for AsyncDelay {
        async fn delay_ns(&mut self, ns: u32) {
            self.1.push(ns / 1_000_000);
            self.0.advance(ns / 1_000_000);
        }
        async fn delay_ms(&mut self, ms: u32) {
            self.1.push(ms);
            self.0.advance(ms);
        }
    }

    async fn every_extension_call(pec: bool) {
        let bus = Loopback::new();
        let mut d = HullControllerAsync::new(bus.clone());
        d.enable_pec(pec);
        let mut delay = AsyncDelay(bus.clone(), vec![]);
        let v = d.probe(&mut delay).await.unwrap();
        assert_eq!(v, Some(hull_controller::controller::VERSION));
        assert_eq!(d.capabilities(), Some(Capabilities::all()));
        d.set_speed16_centi(Axis::Turn, 2500).await.unwrap();
        assert_eq!(bus.target(Axis::Turn), 25);
        assert_eq!(d.gps_precise(&mut delay).await.unwrap().lat_e7, 515_200_000);
        d.select_telemetry(TelemetryFields::STATUS | TelemetryFields::TURRET)
            .await
            .unwrap();
        let t = d.telemetry(&mut delay).await.unwrap();
        assert_eq!(t.status, Some(bus.status()));
        assert_eq!(t.turret, Some([0, 0]));
        assert!(d.diagnostics(&mut delay).await.unwrap().starts_with("HC"));
        d.set_arming_required(true).await.unwrap();
        d.fire(20).await.unwrap();
        assert!(!bus.output(Output::Cannon));
        d.arm().await.unwrap();
        d.fire(20).await.unwrap();
        assert!(bus.output(Output::Cannon));
        d.disarm().await.unwrap();
        let o = d.options(&mut delay).await.unwrap();
        assert!(o.arming_required && !o.armed);
        d.set_link_timeout_ms(50).await.unwrap();
        bus.advance(50);
        assert!(d.peek_options().await.unwrap().link_lost);
        d.set_link_timeout_ms(0).await.unwrap();
        d.set_pec_required(true).await.unwrap();
        assert!(d.pec_enabled());
        d.enable_pec(false);
        d.laser(true).await.unwrap();
        let c = d.counters(&mut delay).await.unwrap();
        assert_eq!(c.rejected, [0, 0, 0, 1], "the write without PEC");
        assert_eq!((c.fire_ignored, c.link_losses), (1, 1));
        assert_eq!(d.version(&mut delay).await.unwrap(), v);
        assert!(delay.1.is_empty(), "no retries on the loopback");
    }

    #[test]
    fn every_extension_call_async_without_pec() {
        block_on(every_extension_call(false));
    }

    #[test]
    fn every_extension_call_async_with_pec() {
        block_on(every_extension_call(true));
    }

    #[test]
    fn async_spacing_waits_through_the_delay() {
        let bus = Loopback::new();
        let clock = {
            let world = bus.0.clone();
            move || world.borrow().now
        };
        let mut delay = AsyncDelay(bus.clone(), vec![]);
        let mut d = HullControllerAsync::new(bus.clone()).with_spacing(clock);
        block_on(async {
            d.laser(true).await.unwrap();
            bus.advance(5);
            assert_eq!(d.laser(false).await, Err(Error::TooSoon { wait_ms: 15 }));
            d.wait_for_spacing(&mut delay).await;
            d.laser(false).await.unwrap();
        });
        assert_eq!(delay.1, vec![15]);
        assert!(!bus.output(Output::Laser));
    }
}
