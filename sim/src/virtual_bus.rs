//! [`VirtualHull`], the virtual hull behind `hull --virtual` and `Hull.virtual()` in Python:
//! the controller (`hull_controller::Hull`) on a [`SimBoard`] with a simulated clock, reached
//! through an in-process [`embedded_hal::i2c::I2c`] bus.
//!
//! - [`VirtualHull`] is a shared handle on the hull and its clock. It is the bus
//!   ([`embedded_hal::i2c::I2c`]): each transaction is turned into the target's bus events
//!   (START with the direction, one event per byte, repeated START at a change of direction,
//!   STOP) and advances the clock by the time the bytes take on a 100 kHz bus (9 bit times a
//!   byte, the address byte included: 90 µs). It is also the delay
//!   ([`embedded_hal::delay::DelayNs`], advancing the clock instead of sleeping) and the
//!   driver's spacing clock ([`VirtualHull::clock`]).
//! - The controller's main loop runs at every whole millisecond the clock passes
//!   (`Hull::tick`), so ramps, blinks, the cannon's cool-down and the link-loss failsafe
//!   happen in simulated time, deterministically.
//! - [`play_transaction`] turns one transaction into bus events for any bus model (this one,
//!   and the tests' buses that add NACKs or glitches).
//! - It records the bus events it delivers while asked to ([`VirtualHull::record_events`],
//!   [`VirtualHull::take_events`]).

use std::convert::Infallible;
use std::sync::{Arc, Mutex, MutexGuard};

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::{ErrorKind, ErrorType, I2c, NoAcknowledgeSource, Operation};
use hull_controller::hw::ResetCause;
use hull_controller::target::{BusEvent, Direction};
use hull_controller::{Config, Hull, Instant};

use crate::board::SimBoard;

/// Microseconds one byte takes on a 100 kHz bus: 8 data bits and the acknowledge bit.
pub const BYTE_US: u64 = 90;

/// The hull, its board and the simulated clock.
#[derive(Debug)]
struct World {
    hull: Hull<SimBoard>,
    /// The simulated time in µs since power-on.
    now_us: u64,
    /// The last millisecond the controller's main loop ran at.
    ticked_ms: u64,
    /// The bus events delivered, while recording.
    events: Option<Vec<BusEvent>>,
}

impl World {
    fn instant(&self) -> Instant {
        // The controller's clock wraps at 2³² ms, as a `u32` millisecond counter does.
        Instant::from_millis(self.ticked_ms as u32)
    }

    /// Lets `us` pass: one main-loop pass at every whole millisecond reached.
    fn advance_us(&mut self, us: u64) {
        self.now_us = self.now_us.saturating_add(us);
        while self.ticked_ms < self.now_us / 1000 {
            self.ticked_ms += 1;
            let now = self.instant();
            self.hull.tick(now);
        }
    }

    fn event(&mut self, e: BusEvent) -> Option<u8> {
        if let Some(log) = &mut self.events {
            log.push(e);
        }
        let now = self.instant();
        self.hull.bus(now, e)
    }

    fn transaction(&mut self, ops: &mut [Operation<'_>]) {
        let played = play_transaction(ops, |e| Ok::<_, Infallible>(self.event(e)));
        let Ok(bytes) = played;
        self.advance_us(bytes * BYTE_US);
    }
}

/// Plays one I2C transaction, as embedded-hal's operations spell it, as the target's bus
/// events, the way an I2C peripheral reports them: a START with the direction at the first
/// operation and at every change of direction (a write followed by a read is a repeated
/// START), one `Write(b)` per byte written, one `Read` per byte read, and a STOP at the end;
/// no operation at all is an address-only write (as `i2cdetect` probes).
///
/// `event` delivers each event and says what a `Read` gets: `Ok(None)` where the target has
/// nothing to send (the master reads 0xFF, SDA left high), or an error that ends the
/// transaction there (a NACK): the master sends STOP, and that error is returned. Returns
/// the bytes on the bus, each address byte included.
pub fn play_transaction<E>(
    ops: &mut [Operation<'_>],
    mut event: impl FnMut(BusEvent) -> Result<Option<u8>, E>,
) -> Result<u64, E> {
    let mut played = || -> Result<u64, E> {
        let mut dir = None;
        let mut bytes = 0u64;
        for op in ops.iter_mut() {
            match op {
                Operation::Write(data) => {
                    if dir != Some(Direction::Write) {
                        event(BusEvent::Start(Direction::Write))?;
                        dir = Some(Direction::Write);
                        bytes += 1;
                    }
                    for &b in data.iter() {
                        event(BusEvent::Write(b))?;
                        bytes += 1;
                    }
                }
                Operation::Read(buf) => {
                    if dir != Some(Direction::Read) {
                        event(BusEvent::Start(Direction::Read))?;
                        dir = Some(Direction::Read);
                        bytes += 1;
                    }
                    for slot in buf.iter_mut() {
                        *slot = event(BusEvent::Read)?.unwrap_or(0xFF);
                        bytes += 1;
                    }
                }
            }
        }
        if dir.is_none() {
            event(BusEvent::Start(Direction::Write))?;
            bytes += 1;
        }
        Ok(bytes)
    };
    let played = played();
    // The STOP ends the transaction either way; a NACK's error is the one returned.
    let stopped = event(BusEvent::Stop);
    let bytes = played?;
    stopped?;
    Ok(bytes)
}

/// A shared handle on a simulated hull and its clock: the bus, the delay and the clock of a
/// driver. Clones share the same hull. See the module docs.
#[derive(Debug, Clone)]
pub struct VirtualHull {
    world: Arc<Mutex<World>>,
    address: u8,
}

impl Default for VirtualHull {
    fn default() -> Self {
        VirtualHull::new()
    }
}

impl VirtualHull {
    /// A hull with the default configuration (address 0x08) on a fresh [`SimBoard`],
    /// powered on at 0 ms (its first main-loop pass has run).
    pub fn new() -> VirtualHull {
        VirtualHull::with_board(SimBoard::new())
    }

    /// A hull with the default configuration on this board, powered on at 0 ms.
    pub fn with_board(board: SimBoard) -> VirtualHull {
        let config = Config::DEFAULT;
        let mut hull = Hull::new(config, ResetCause::PowerOn, board)
            .expect("the default configuration is valid");
        hull.tick(Instant::from_millis(0));
        VirtualHull {
            world: Arc::new(Mutex::new(World {
                hull,
                now_us: 0,
                ticked_ms: 0,
                events: None,
            })),
            address: config.address,
        }
    }

    fn world(&self) -> MutexGuard<'_, World> {
        // A panic while the lock was held leaves a hull that is still consistent between
        // bus events: go on with it.
        self.world.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The hull's 7-bit bus address: a transaction to any other address is not acknowledged.
    pub fn address(&self) -> u8 {
        self.address
    }

    /// The simulated time in ms since power-on.
    pub fn now_ms(&self) -> u64 {
        self.world().now_us / 1000
    }

    /// The simulated time in µs since power-on.
    pub fn now_us(&self) -> u64 {
        self.world().now_us
    }

    /// Lets `ms` milliseconds of simulated time pass, the controller's main loop running at
    /// every millisecond.
    pub fn advance_ms(&self, ms: u64) {
        self.world().advance_us(ms.saturating_mul(1000));
    }

    /// Runs `f` on the hull (the controller's state, the board's outputs and inputs).
    pub fn with_hull<R>(&self, f: impl FnOnce(&mut Hull<SimBoard>) -> R) -> R {
        f(&mut self.world().hull)
    }

    /// The board as it is now (a copy).
    pub fn board(&self) -> SimBoard {
        self.world().hull.hw().clone()
    }

    /// Changes the board's inputs (battery ADC, position, GPS).
    pub fn with_board_mut<R>(&self, f: impl FnOnce(&mut SimBoard) -> R) -> R {
        f(self.world().hull.hw_mut())
    }

    /// Starts recording every bus event delivered to the hull (again empty if it was
    /// recording).
    pub fn record_events(&self) {
        self.world().events = Some(Vec::new());
    }

    /// The bus events delivered since recording started or since the last call, in order
    /// (none when not recording).
    pub fn take_events(&self) -> Vec<BusEvent> {
        self.world()
            .events
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// A millisecond clock on the simulated time, for `HullController::with_spacing`.
    pub fn clock(&self) -> impl FnMut() -> u32 + Send + 'static {
        let hull = self.clone();
        move || hull.now_ms() as u32
    }
}

impl ErrorType for VirtualHull {
    type Error = ErrorKind;
}

impl I2c for VirtualHull {
    fn transaction(&mut self, address: u8, ops: &mut [Operation<'_>]) -> Result<(), ErrorKind> {
        let mut world = self.world();
        if address != self.address {
            // Only the address byte went out, and nobody answered.
            world.advance_us(BYTE_US);
            return Err(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address));
        }
        world.transaction(ops);
        Ok(())
    }
}

impl DelayNs for VirtualHull {
    fn delay_ns(&mut self, ns: u32) {
        self.world().advance_us(u64::from(ns).div_ceil(1000));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_transaction_is_played_as_the_targets_events() {
        let vh = VirtualHull::new();
        vh.record_events();
        let mut bus = vh.clone();
        let mut got = [0u8; 1];
        bus.write_read(vh.address(), &[0xF0], &mut got).unwrap();
        bus.transaction(vh.address(), &mut []).unwrap();
        use BusEvent::*;
        assert_eq!(
            vh.take_events(),
            [
                Start(Direction::Write),
                Write(0xF0),
                Start(Direction::Read),
                Read,
                Stop,
                Start(Direction::Write),
                Stop
            ]
        );
        // Four bytes on the bus, address bytes included, then the address-only write: 450 µs.
        assert_eq!(vh.now_us(), 5 * BYTE_US);
        assert!(vh.take_events().is_empty());
        // Another address: not acknowledged, and nothing reaches the hull.
        assert_eq!(
            bus.write(0x09, &[0xF0]),
            Err(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address))
        );
        assert!(vh.take_events().is_empty());
    }

    #[test]
    fn an_error_ends_the_transaction_with_a_stop() {
        let mut seen = Vec::new();
        let mut buf = [0u8; 2];
        let mut ops = [Operation::Write(&[1, 2, 3]), Operation::Read(&mut buf)];
        let r = play_transaction(&mut ops, |e| {
            seen.push(e);
            if e == BusEvent::Write(2) {
                Err("nack")
            } else {
                Ok(None)
            }
        });
        assert_eq!(r, Err("nack"));
        use BusEvent::*;
        assert_eq!(seen, [Start(Direction::Write), Write(1), Write(2), Stop]);
        // Nothing to send reads as 0xFF.
        let mut buf = [0u8; 2];
        let n = play_transaction(&mut [Operation::Read(&mut buf)], |_| Ok::<_, ()>(None));
        assert_eq!((n, buf), (Ok(3), [0xFF, 0xFF]));
    }
}
