//! Nothing acknowledged is lost (docs/protocol.md §1), end to end on the host: the driver
//! against a real `Target` and `Controller`, over a bus that NACKs a data byte as a board does
//! when `Target::acks_next` says so, with the main loop held busy. A write the queue cannot
//! take fails with an error the caller can see is a refusal and send again; `FF 00` always
//! goes through and acts.

use embedded_hal::i2c::{ErrorKind, ErrorType, I2c, NoAcknowledgeSource, Operation};
use hull_controller::driver::HullController;
use hull_controller::hw::{Output, ResetCause};
use hull_controller::target::{BusEvent, Responses, Target, QUEUE};
use hull_controller::wire::LightMode;
use hull_controller::{Config, Controller, Instant};

mod common;
use common::{ADDR, RAW_12V};
use hull_sim::virtual_bus::play_transaction;
use hull_sim::SimBoard;

/// A board: the target as its I2C interrupt drives it, and a main loop that runs after each
/// transaction unless it is held busy.
struct Bus {
    target: Target,
    ctl: Controller,
    board: SimBoard,
    now: u32,
    busy: bool,
    nacks: usize,
}

impl Bus {
    fn new() -> Bus {
        let mut b = Bus {
            target: Target::new(ADDR, Responses::ZERO),
            ctl: Controller::new(Config::DEFAULT, ResetCause::PowerOn).unwrap(),
            board: SimBoard {
                battery_raw: Some(RAW_12V),
                ..SimBoard::logging()
            },
            now: 0,
            busy: false,
            nacks: 0,
        };
        b.pass();
        b
    }

    /// One main-loop pass.
    fn pass(&mut self) {
        let now = Instant::from_millis(self.now);
        self.ctl.notes(self.target.take_notes());
        while let Some(f) = self.target.take_frame() {
            self.ctl.handle(now, &f, &mut self.board);
        }
        self.ctl.tick(now, &mut self.board);
        if self.target.is_idle() {
            self.target.install(&self.ctl.render());
        }
        self.now += 1;
    }
}

impl ErrorType for Bus {
    type Error = ErrorKind;
}

impl I2c for Bus {
    fn transaction(&mut self, address: u8, ops: &mut [Operation<'_>]) -> Result<(), ErrorKind> {
        if address != ADDR {
            return Err(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address));
        }
        play_transaction(ops, |e| {
            match e {
                BusEvent::Start(dir) => self.target.start(dir),
                BusEvent::Write(b) => {
                    if !self.target.acks_next() {
                        // The board NACKs this byte; the master stops.
                        self.target.refused();
                        self.nacks += 1;
                        return Err(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data));
                    }
                    self.target.write(b);
                }
                BusEvent::Read => return Ok(Some(self.target.read_byte())),
                BusEvent::Stop => self.target.stop(),
            }
            Ok(None)
        })?;
        if !self.busy {
            self.pass();
        }
        Ok(())
    }
}

#[test]
fn with_the_main_loop_busy_a_write_past_the_queue_is_refused_and_sent_again() {
    let mut d = HullController::new(Bus::new());
    d.tracks_move_percent(40).unwrap();
    let mut bus = d.destroy();
    bus.busy = true;
    bus.board.changes.clear();
    let mut d = HullController::new(bus);
    // The queue takes QUEUE writes; the next is refused at its data byte.
    for _ in 0..QUEUE / 2 {
        d.laser(true).unwrap();
        d.front_lights(LightMode::On).unwrap();
    }
    let e = d.ir(true).unwrap_err();
    assert!(e.is_refused(), "{e:?}");
    // `FF 00` is never refused, and the target flags it at once.
    d.emergency_stop().unwrap();
    let mut bus = d.destroy();
    assert_eq!(bus.nacks, 1);
    assert!(bus.target.take_estop());
    // The main loop back: every acknowledged write acted, in order, the refused one did not,
    // and the E-stop came after them.
    bus.busy = false;
    bus.pass();
    assert_eq!(
        bus.board.changes,
        [
            (Output::Laser, true),
            (Output::FrontLight, true),
            (Output::Laser, false),
            (Output::FrontLight, false),
            (Output::Relay, false),
        ]
    );
    assert!(bus.ctl.estopped());
    assert_eq!(bus.board.duty, [0; 4]);
    #[cfg(feature = "ext")]
    assert_eq!(bus.ctl.counters().refused, 1);
    // The caller sends the refused write again, after the resume: it acts.
    let mut d = HullController::new(bus);
    d.resume().unwrap();
    d.ir(true).unwrap();
    let bus = d.destroy();
    assert!(bus.board.levels[Output::Ir.index()]);
    assert!(!bus.ctl.estopped());
}
