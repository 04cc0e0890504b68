//! [`Hull`]: a [`Controller`], its [`Target`] and a board's [`Hardware`] for one thread of
//! control.

use super::*;

/// A [`Controller`], its [`Target`] and the board's [`Hardware`] for one thread of control.
///
/// Every bus event is handled to completion: frames are obeyed and a new snapshot installed
/// before the next event, as an interrupt-driven board does between transactions.
///
/// ```
/// use hull_controller::{Config, Hull, Instant};
/// use hull_controller::target::{BusEvent, Direction};
/// # use hull_controller::hw::*; use hull_controller::scale::*;
/// # struct Board; impl Motors for Board { fn drive(&mut self, _: Motor, _: Duty) {} }
/// # impl Outputs for Board { fn set(&mut self, _: Output, _: bool) {} }
/// # impl BatteryAdc for Board { fn sample(&mut self) -> Option<AdcRaw> { AdcRaw::new(443) } }
/// # impl PositionSource for Board {} impl GpsSource for Board {}
/// # impl Watchdog for Board { fn feed(&mut self) {} }
/// let mut hull = Hull::new(Config::DEFAULT, Default::default(), Board).unwrap();
/// let now = Instant::from_millis(0);
/// hull.tick(now);
/// hull.write(now, &[0x20, 150]); // Tracks Move +50 %
/// assert_eq!(hull.controller().motion().target(hull_controller::wire::Axis::Move).get(), 50);
/// hull.write(now, &[0xF0]);
/// hull.bus(now, BusEvent::Start(Direction::Read));
/// let status = hull.bus(now, BusEvent::Read).unwrap();
/// hull.bus(now, BusEvent::Stop);
/// assert_eq!(status & 0x20, 0x20, "battery relay closed");
/// ```
#[derive(Debug)]
pub struct Hull<H> {
    controller: Controller,
    target: Target,
    hw: H,
}

impl<H: Hardware> Hull<H> {
    /// Every output off; the first [`Hull::tick`] takes the first battery sample.
    pub fn new(config: Config, reset_cause: ResetCause, mut hw: H) -> Result<Hull<H>, ConfigError> {
        let controller = Controller::new(config, reset_cause)?;
        controller.apply(&mut hw);
        let target = Target::new(config.address, controller.render());
        Ok(Hull {
            controller,
            target,
            hw,
        })
    }

    /// Obeys the target's frames and notes, then renders and installs a new snapshot if
    /// anything could have changed (a tick, a frame, a read's side effect).
    fn sync(&mut self, now: Instant, ticked: bool) {
        let notes = self.target.take_notes();
        let mut changed = ticked || notes != ReadNotes::default();
        self.controller.notes(notes);
        while let Some(frame) = self.target.take_frame() {
            self.controller.handle(now, &frame, &mut self.hw);
            changed = true;
        }
        // Events are handled one at a time, so no read is ever half-served here.
        if changed {
            let r = self.controller.render();
            self.target.install(&r);
        }
    }

    /// One bus event; for [`BusEvent::Read`] the byte sent.
    pub fn bus(&mut self, now: Instant, event: BusEvent) -> Option<u8> {
        let out = self.target.event(event);
        if !matches!(event, BusEvent::Write(_) | BusEvent::Read) {
            self.sync(now, false);
        }
        out
    }

    /// One whole write transaction (START, address+W, `bytes`, STOP).
    pub fn write(&mut self, now: Instant, bytes: &[u8]) {
        self.bus(now, BusEvent::Start(crate::target::Direction::Write));
        for &b in bytes {
            self.bus(now, BusEvent::Write(b));
        }
        self.bus(now, BusEvent::Stop);
    }

    /// Periodic work at `now`, with the I2C-timeout watch.
    pub fn tick(&mut self, now: Instant) {
        if self
            .controller
            .watch_bus(now, self.target.open_transaction())
        {
            self.target.abandon();
        }
        self.controller.tick(now, &mut self.hw);
        self.sync(now, true);
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The bus target.
    pub fn target(&self) -> &Target {
        &self.target
    }

    /// The hardware.
    pub fn hw(&self) -> &H {
        &self.hw
    }

    /// The hardware, mutably (a simulation changes its inputs).
    pub fn hw_mut(&mut self) -> &mut H {
        &mut self.hw
    }

    /// When [`Hull::tick`] next has work.
    pub fn poll_at(&self, now: Instant) -> Instant {
        self.controller.poll_at(now)
    }

    /// Hands the hardware back.
    pub fn destroy(self) -> H {
        self.hw
    }
}
