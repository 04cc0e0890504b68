//! What the fuzz targets share: the decoder checks, the controller harness with its E-stop
//! invariant, and the seed corpora (built from the spec's examples, and checked by this
//! crate's `cargo test`).
//!
//! The harness drives a [`Hull`] with the recording fake board (`hull_sim::SimBoard`, its call
//! log on) and keeps its own model of the master's transactions. Invariants, checked after
//! every event and tick:
//!
//! - nothing panics;
//! - after `FF 00` (or a voltage fault) every motor duty the board receives is 0 until a
//!   resume and then a new motion command for that motor; laser, IR, cannon and lights stay off
//!   until a new command switches them on; the relay stays open while the latch holds;
//! - the latch is set exactly when the model says so, and only a voltage fault holds a resume;
//! - a query read at the end answers, E-stop bit included.
//!
//! Under `cfg(fuzzing)` the wire layer skips the PEC check (as smoltcp skips checksums), so
//! the model classifies frames with [`wire::decode`] itself, which the `decode` target and the
//! library's property tests check against the protocol.

use arbitrary::Arbitrary;
use hull_controller::target::{BusEvent, Direction, RawFrame};
use hull_controller::wire::{self, Command, DecodeError, Light, LightMode};
use hull_controller::{Config, Hull, Instant};
use hull_sim::estop::{motors_of, EStopModel};
use hull_sim::{BusRecorder, SimBoard};

/// Spec §1.
pub const ADDR: u8 = 0x08;

/// Spec §5, bit 7.
const EMERGENCY_STOP: u8 = 0x80;

/// One input of the `controller` target.
#[derive(Arbitrary, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// A bus event at the current time.
    Bus(BusEvent),
    /// Time advances by this many ms, then the main loop ticks.
    Tick(u16),
    /// The battery ADC reads this from now on (0–1023), or has no conversion ready (above).
    Battery(u16),
}

// ---- decode --------------------------------------------------------------------------------

/// The `decode` target: any bytes decode without panicking, the same way as a received frame
/// and as a bare slice, and a decoded command re-encodes to itself with PEC, and without it
/// unless it is a 16-bit code's ([`Command::pec_always`]), which without it is rejected.
pub fn check_decode(data: &[u8]) {
    let direct = wire::decode(ADDR, data);
    let framed = RawFrame::new(data).decode(ADDR);
    if data.len() <= u8::MAX as usize {
        assert_eq!(direct, framed, "{data:02x?}");
    } else {
        // RawFrame's length saturates at 255: only the error kind must agree.
        assert_eq!(direct.map_err(|e| e.code()), framed.map_err(|e| e.code()));
    }
    match direct {
        Ok(f) => {
            let encoded = f.command.encode();
            if f.command.pec_always() {
                // `[code, lo, hi]` alone: the 16-bit codes always carry their PEC.
                let code = encoded.as_bytes().first().copied().unwrap_or_default();
                assert_eq!(
                    wire::decode(ADDR, encoded.as_bytes()),
                    Err(DecodeError::PecMissing { code }),
                    "{data:02x?} → {:02x?}",
                    encoded.as_bytes()
                );
            } else {
                let again =
                    wire::decode(ADDR, encoded.as_bytes()).expect("re-encoded command decodes");
                assert_eq!(
                    again.command,
                    f.command,
                    "{data:02x?} → {:02x?}",
                    encoded.as_bytes()
                );
            }
            if !matches!(f.command, Command::Probe | Command::ReadPointer) {
                let with = encoded.with_pec(ADDR);
                let again = wire::decode(ADDR, with.as_bytes()).expect("with PEC decodes");
                assert_eq!(again.command, f.command, "{:02x?}", with.as_bytes());
            }
        }
        Err(e) => {
            // Display never panics either.
            let _ = std::format!("{e}");
        }
    }
}

// ---- controller ----------------------------------------------------------------------------

/// The output a command may switch on, in `hull_sim::estop::ACTUATOR_OUTPUTS` order.
fn switches_on(c: Command) -> Option<usize> {
    match c {
        Command::Laser(true) => Some(0),
        Command::Ir(true) => Some(1),
        Command::Fire { pulse_ms } if pulse_ms > 0 => Some(2),
        Command::Light(Light::Front, LightMode::On | LightMode::Blink) => Some(3),
        Command::Light(Light::Rear, LightMode::On | LightMode::Blink) => Some(4),
        _ => None,
    }
}

/// The harness: the hull, its clock, and the model of what the master did.
struct Run {
    hull: Hull<SimBoard>,
    now: u32,
    writing: BusRecorder,
    model: EStopModel,
}

impl Run {
    fn new(start: u32) -> Run {
        // The battery ADC reads 443, 12.0 V with the spec's divider.
        let board = SimBoard::logging();
        Run {
            hull: Hull::new(Config::DEFAULT, Default::default(), board).expect("default config"),
            now: start,
            writing: BusRecorder::new(),
            model: EStopModel::new(),
        }
    }

    fn clear_log(&mut self) {
        self.hull.hw_mut().clear_log();
    }

    /// What the board received since the log was cleared must respect the model.
    fn check(&self, motor_ok_before: [bool; 4], what: &dyn core::fmt::Debug) {
        let checked = self
            .model
            .check(motor_ok_before, self.hull.hw(), self.hull.controller());
        if let Err(broken) = checked {
            panic!("{what:?}: {broken}");
        }
    }

    fn event(&mut self, e: BusEvent) -> Option<u8> {
        self.clear_log();
        let before = self.model.motor_ok();
        let was_estopped = self.hull.controller().estopped();
        let pec_required = self.hull.controller().options().pec_required;
        let closed = self.writing.event(e);
        let out = self.hull.bus(Instant::from_millis(self.now), e);
        let estopped = self.hull.controller().estopped();
        let command = closed.as_deref().and_then(|bytes| {
            let f = RawFrame::new(bytes).decode(ADDR).ok()?;
            let missing_pec = pec_required && !f.pec && f.command.needs_pec_when_required();
            (!missing_pec).then_some(f.command)
        });
        match command {
            Some(Command::EmergencyStop) => {
                assert!(estopped, "FF 00 did not latch");
                self.model.latch();
            }
            Some(Command::Resume) if self.model.latched => {
                if estopped {
                    let st = self.hull.controller().battery().status;
                    assert_eq!(
                        st,
                        hull_controller::wire::response::BatteryStatus::Fault,
                        "resume held without a voltage fault"
                    );
                } else {
                    self.model.resume();
                }
            }
            Some(Command::Speed(axis, _) | Command::Speed16(axis, _)) if !was_estopped => {
                self.model.motion(motors_of(axis));
            }
            Some(c) if !was_estopped => {
                if let Some(i) = switches_on(c) {
                    self.model.switch_on(i);
                }
            }
            _ => {}
        }
        assert!(
            !estopped || self.model.latched,
            "{e:?} latched the E-stop without FF 00 or a fault"
        );
        self.check(before, &(e, &closed));
        out
    }

    fn tick(&mut self, dt: u16) {
        self.clear_log();
        let before = self.model.motor_ok();
        let timeouts = self.hull.controller().counters().bus_timeouts;
        self.now = self.now.wrapping_add(dt as u32);
        self.hull.tick(Instant::from_millis(self.now));
        if self.hull.controller().counters().bus_timeouts != timeouts {
            self.writing.abandon(); // the open transaction was abandoned
        }
        if self.hull.controller().estopped() && !self.model.latched {
            let st = self.hull.controller().battery().status;
            assert_eq!(
                st,
                hull_controller::wire::response::BatteryStatus::Fault,
                "a tick latched the E-stop without a voltage fault"
            );
            self.model.latch();
        }
        self.check(before, &("tick", dt));
    }
}

/// The `controller` target: feeds the steps to a [`Hull`] started just before the `u32` wrap,
/// checking the invariants of the module docs after every event and tick.
pub fn run(steps: &[Step]) {
    let mut r = Run::new(u32::MAX - 20_000);
    for &s in steps {
        match s {
            Step::Bus(e) => {
                r.event(e);
            }
            Step::Tick(dt) => r.tick(dt),
            Step::Battery(raw) => r.hull.hw_mut().battery_raw = Some(raw),
        }
    }
    // Queries work, in E-stop too: close what is open, select Get Status, read it.
    r.event(BusEvent::Stop);
    r.event(BusEvent::Start(Direction::Write));
    r.event(BusEvent::Write(0xF0));
    r.event(BusEvent::Stop);
    r.event(BusEvent::Start(Direction::Read));
    let status = r.event(BusEvent::Read).expect("a read answers");
    r.event(BusEvent::Stop);
    assert_eq!(
        status & EMERGENCY_STOP != 0,
        r.model.latched,
        "status {status:#04x}"
    );
}

// ---- seeds ---------------------------------------------------------------------------------

/// The bytes from which the `controller` target's `Vec<Step>` input (arbitrary's
/// `arbitrary_take_rest`) is exactly `steps`.
pub fn encode(steps: &[Step]) -> Vec<u8> {
    fn variant(out: &mut Vec<u8>, index: u64, count: u64) {
        // The derive picks variant (x × count) >> 32 from a little-endian u32 x.
        let x = ((index << 32).div_ceil(count)) as u32;
        out.extend_from_slice(&x.to_le_bytes());
    }
    let mut out = Vec::new();
    for &s in steps {
        out.push(1); // "another element follows"
        match s {
            Step::Bus(e) => {
                variant(&mut out, 0, 3);
                match e {
                    BusEvent::Start(d) => {
                        variant(&mut out, 0, 4);
                        variant(&mut out, (d == Direction::Read) as u64, 2);
                    }
                    BusEvent::Write(b) => {
                        variant(&mut out, 1, 4);
                        out.push(b);
                    }
                    BusEvent::Read => variant(&mut out, 2, 4),
                    BusEvent::Stop => variant(&mut out, 3, 4),
                }
            }
            Step::Tick(ms) => {
                variant(&mut out, 1, 3);
                out.extend_from_slice(&ms.to_le_bytes());
            }
            Step::Battery(raw) => {
                variant(&mut out, 2, 3);
                out.extend_from_slice(&raw.to_le_bytes());
            }
        }
    }
    out
}

/// Steps of one write transaction.
pub fn write(bytes: &[u8]) -> Vec<Step> {
    let mut s = vec![Step::Bus(BusEvent::Start(Direction::Write))];
    s.extend(bytes.iter().map(|&b| Step::Bus(BusEvent::Write(b))));
    s.push(Step::Bus(BusEvent::Stop));
    s
}

/// Steps of one read transaction of `n` bytes.
pub fn read(n: usize) -> Vec<Step> {
    let mut s = vec![Step::Bus(BusEvent::Start(Direction::Read))];
    s.extend(std::iter::repeat_n(Step::Bus(BusEvent::Read), n));
    s.push(Step::Bus(BusEvent::Stop));
    s
}

/// `ms` of main loop, a tick every 20 ms.
pub fn run_ms(ms: u16) -> Vec<Step> {
    vec![Step::Tick(20); (ms / 20) as usize]
}

/// The `decode` seeds: every write of the spec's examples (§7.1, §7.2, §8), the v1 queries,
/// PEC forms, and a 16-bit write with its PEC and without (rejected: the PEC is required).
pub fn decode_seeds() -> Vec<(&'static str, Vec<u8>)> {
    let pec = |b: &[u8]| [b, &[wire::pec::of_write(ADDR, b)]].concat();
    vec![
        ("python-move", vec![0x20, 150]),
        ("python-front-lights", vec![0x40, 1]),
        ("python-fire", vec![0x32, 128]),
        ("python-get-battery", vec![0xE0]),
        ("python-read-pointer", vec![0x00]),
        ("arduino-stop-turning", vec![0x21, 100]),
        ("estop", vec![0xFF, 0]),
        ("resume", vec![0xFF, 1]),
        ("get-status", vec![0xF0]),
        ("get-all-sensors", vec![0xEF]),
        ("query-two-bytes", vec![0xE3, 0]),
        ("move-pec", pec(&[0x20, 150])),
        ("query-pec", pec(&[0xE0, 0])),
        ("out-of-range", vec![0x20, 201]),
        ("probe", vec![]),
        ("move16-pec", pec(&[0x22, 0x88, 0x13])),
        ("move16-no-pec", vec![0x22, 0x88, 0x13]),
    ]
}

/// The `controller` seeds: the spec's Python (§7.1) and Arduino (§7.2) examples and the E-stop
/// procedure of §8, as bus events and ticks.
pub fn controller_seeds() -> Vec<(&'static str, Vec<Step>)> {
    let python = [
        vec![Step::Tick(0)],
        write(&[0x20, 150]),
        run_ms(200),
        write(&[0x40, 1]),
        write(&[0x32, 128]),
        run_ms(200),
        write(&[0xE0]),
        write(&[0x00]),
        read(5),
    ]
    .concat();
    let arduino = [
        vec![Step::Tick(0)],
        write(&[0x20, 150]),
        vec![Step::Tick(1000)],
        write(&[0x21, 100]),
        run_ms(1000),
        write(&[0x20, 150]),
        vec![Step::Tick(1000)],
        write(&[0x21, 100]),
    ]
    .concat();
    let estop = [
        vec![Step::Tick(0)],
        write(&[0x20, 200]),
        write(&[0x30, 1]),
        run_ms(500),
        write(&[0xFF, 0]),
        run_ms(100),
        write(&[0x20, 200]),
        write(&[0xF0]),
        read(1),
        write(&[0xFF, 1]),
        run_ms(100),
        write(&[0x21, 150]),
        run_ms(500),
    ]
    .concat();
    let fault = [
        vec![Step::Tick(0), Step::Battery(200)],
        write(&[0x20, 200]),
        vec![Step::Tick(2000); 12],
        write(&[0xFF, 1]),
        vec![Step::Battery(443)],
        vec![Step::Tick(2000); 12],
        write(&[0xFF, 1]),
        write(&[0x20, 150]),
        run_ms(400),
    ]
    .concat();
    let timeout = [
        vec![Step::Tick(0)],
        vec![
            Step::Bus(BusEvent::Start(Direction::Write)),
            Step::Bus(BusEvent::Write(0x30)),
        ],
        vec![Step::Tick(1); 40],
        write(&[0x30, 1]),
        vec![
            Step::Bus(BusEvent::Start(Direction::Write)),
            Step::Bus(BusEvent::Write(0xE1)),
        ],
        read(4),
    ]
    .concat();
    vec![
        ("python", python),
        ("arduino", arduino),
        ("estop-resume", estop),
        ("voltage-fault", fault),
        ("i2c-timeout", timeout),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use hull_controller::hw::Motor;
    use std::path::PathBuf;

    fn corpus(target: &str, name: &str) -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("corpus")
            .join(target)
            .join(format!("seed-{name}"))
    }

    /// Compares a seed file with what it should hold; `HULL_FUZZ_WRITE_SEEDS=1` rewrites it.
    fn seed(target: &str, name: &str, bytes: &[u8]) {
        let path = corpus(target, name);
        if std::env::var_os("HULL_FUZZ_WRITE_SEEDS").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, bytes).unwrap();
        }
        let on_disk = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(
            on_disk,
            bytes,
            "{} is stale: HULL_FUZZ_WRITE_SEEDS=1 cargo test",
            path.display()
        );
    }

    #[test]
    fn decode_seeds_are_current_and_pass() {
        for (name, bytes) in decode_seeds() {
            check_decode(&bytes);
            seed("decode", name, &bytes);
        }
    }

    #[test]
    fn controller_seeds_parse_back_are_current_and_pass() {
        for (name, steps) in controller_seeds() {
            let bytes = encode(&steps);
            let parsed: Vec<Step> =
                Arbitrary::arbitrary_take_rest(arbitrary::Unstructured::new(&bytes)).unwrap();
            assert_eq!(parsed, steps, "{name}: the encoding does not parse back");
            run(&steps);
            seed("controller", name, &bytes);
        }
    }

    #[test]
    fn the_invariant_catches_a_board_driven_in_estop() {
        // The checker itself: a duty after FF 00 without resume must fail.
        let mut r = Run::new(0);
        r.event(BusEvent::Start(Direction::Write));
        r.event(BusEvent::Write(0xFF));
        r.event(BusEvent::Write(0x00));
        r.event(BusEvent::Stop);
        r.clear_log();
        r.hull.hw_mut().drives.push((Motor::Left, 100));
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            r.check([false; 4], &"forged")
        }));
        assert!(caught.is_err());
    }
}
