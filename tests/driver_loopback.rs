//! The driver against the real controller: an in-memory bus implementing
//! `embedded_hal::i2c::I2c` drives a [`Hull`] through its bus events, and every driver call
//! is checked against the controller's state, with PEC off and on.
//!
//! The bus turns each `transaction()` into target events as an I2C peripheral reports them:
//! a START with the direction at the first operation and at every change of direction
//! (a Write operation followed by a Read operation is a repeated START), one `Write(b)` per
//! written byte, one `Read` per read byte, and a STOP at the end.

use std::cell::RefCell;
use std::rc::Rc;

use embedded_hal::i2c::{ErrorKind, ErrorType, I2c, NoAcknowledgeSource, Operation};
use hull_controller::driver::{Error, HullController};
use hull_controller::hw::{
    BatteryAdc, GpsSource, Motor, Motors, Output, Outputs, PositionSource, Watchdog,
};
use hull_controller::scale::{AdcRaw, Duty};
use hull_controller::target::{BusEvent, Direction};
use hull_controller::wire::response::{FixType, Gps, Position};
use hull_controller::wire::{Axis, LightMode, Percent, Status};
use hull_controller::{Config, Hull, Instant};

/// A board whose inputs the test sets and whose outputs it reads.
#[derive(Debug, Default)]
struct Board {
    adc: u16,
    position: Option<Position>,
    gps: Option<Gps>,
    duty: [Duty; 4],
    outputs: [bool; 6],
}

impl Motors for Board {
    fn drive(&mut self, motor: Motor, duty: Duty) {
        self.duty[motor as usize] = duty;
    }
}
impl Outputs for Board {
    fn set(&mut self, output: Output, on: bool) {
        self.outputs[output as usize] = on;
    }
}
impl BatteryAdc for Board {
    fn sample(&mut self) -> Option<AdcRaw> {
        AdcRaw::new(self.adc)
    }
}
impl PositionSource for Board {
    fn position(&mut self) -> Option<Position> {
        self.position
    }
}
impl GpsSource for Board {
    fn gps(&mut self) -> Option<Gps> {
        self.gps
    }
}
impl Watchdog for Board {
    fn feed(&mut self) {}
}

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
            adc: 443,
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
        let mut dir = None;
        for op in ops.iter_mut() {
            match op {
                Operation::Write(bytes) => {
                    if dir != Some(Direction::Write) {
                        self.event(BusEvent::Start(Direction::Write));
                        dir = Some(Direction::Write);
                    }
                    let flip = self.corrupt_write.take();
                    for (i, &b) in bytes.iter().enumerate() {
                        let b = match flip {
                            Some((j, mask)) if j == i => b ^ mask,
                            _ => b,
                        };
                        self.event(BusEvent::Write(b));
                    }
                }
                Operation::Read(buf) => {
                    if dir != Some(Direction::Read) {
                        self.event(BusEvent::Start(Direction::Read));
                        dir = Some(Direction::Read);
                    }
                    let flip = self.corrupt_read.take();
                    for (i, slot) in buf.iter_mut().enumerate() {
                        let b = self.event(BusEvent::Read).unwrap_or(0xFF);
                        *slot = match flip {
                            Some((j, mask)) if j == i => b ^ mask,
                            _ => b,
                        };
                    }
                }
            }
        }
        if dir.is_none() {
            // An empty transaction: an address-only write, as i2cdetect probes.
            self.event(BusEvent::Start(Direction::Write));
        }
        self.event(BusEvent::Stop);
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
        self.world().hull.hw().outputs[o as usize]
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
        expected.extend(std::iter::repeat(BusEvent::Read).take(5 + pec as usize));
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
