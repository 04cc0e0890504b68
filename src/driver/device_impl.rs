//! The driver structs, their constructors, `destroy()` and one method per command and query.
//!
//! The sync [`HullController`] and the async `HullControllerAsync` come from one source: the
//! `driver!` macro below, expanded once with no keywords and once with `async` / `.await`.
//! Everything that is not bus I/O (framing, PEC, range checks, pacing) lives in [`Core`] and
//! is shared as plain code.

use super::types::{Clock, Error, Paced, Pacing, Unpaced};
use crate::wire::pec::{self, read_address, write_address};
use crate::wire::response::{AllSensors, Battery, Gps, Position};
use crate::wire::{Axis, Command, Light, LightMode, Pec, Percent, Query, Status};

/// The controller's default address (spec §1).
pub const DEFAULT_ADDRESS: u8 = 0x08;

/// The longest write the driver sends, PEC included: room for extension codes with
/// multi-byte data (a v1 write is at most 3 bytes).
pub const MAX_WRITE: usize = 8;

/// The longest response the driver reads, PEC excluded: room for the 32-byte ASCII
/// diagnostics of PROTOCOL.md §6 (a v1 response is at most 16 bytes).
pub const MAX_READ: usize = 32;

/// One write, PEC included.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WriteBuf {
    buf: [u8; MAX_WRITE],
    len: usize,
}

impl WriteBuf {
    pub(crate) fn as_bytes(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }
}

/// Everything of a driver but the bus: address, PEC switch, pacing.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Core<P> {
    pub(crate) address: u8,
    pub(crate) pec: bool,
    pub(crate) pacing: P,
}

impl<P: Pacing> Core<P> {
    fn check_address<E>(&self) -> Result<(), Error<E>> {
        if self.address > 0x7F {
            Err(Error::InvalidInputData)
        } else {
            Ok(())
        }
    }

    /// The bytes of a write of `payload` (code and data), with its PEC when enabled
    /// (PROTOCOL.md §5: CRC(addr<<1 | 0, payload…)).
    pub(crate) fn frame<E>(&self, payload: &[u8]) -> Result<WriteBuf, Error<E>> {
        self.check_address()?;
        let mut out = WriteBuf {
            buf: [0; MAX_WRITE],
            len: 0,
        };
        let len = payload.len() + self.pec as usize;
        let dst = out.buf.get_mut(..len).ok_or(Error::InvalidInputData)?;
        for (d, &b) in dst.iter_mut().zip(payload) {
            *d = b;
        }
        if self.pec {
            if let Some(last) = dst.last_mut() {
                *last = pec::of_write(self.address, payload);
            }
        }
        out.len = len;
        Ok(out)
    }

    /// The number of bytes to read for a response of `len` bytes: one more with PEC.
    pub(crate) fn read_len<E>(&self, len: usize) -> Result<usize, Error<E>> {
        self.check_address()?;
        if len > MAX_READ {
            return Err(Error::InvalidInputData);
        }
        Ok(len + self.pec as usize)
    }

    /// Checks the PEC of a combined write-then-read: `rx` holds the response and, with PEC,
    /// its PEC byte: CRC(addr<<1 | 0, request…, addr<<1 | 1, response…) (PROTOCOL.md §5).
    pub(crate) fn check_response<E>(&self, request: &[u8], rx: &[u8]) -> Result<(), Error<E>> {
        if !self.pec {
            return Ok(());
        }
        let Some((&received, response)) = rx.split_last() else {
            return Err(Error::InvalidInputData);
        };
        let expected = Pec::new()
            .update(write_address(self.address))
            .update_all(request)
            .update(read_address(self.address))
            .update_all(response)
            .value();
        if expected == received {
            Ok(())
        } else {
            Err(Error::Pec { expected, received })
        }
    }

    /// Starts a transaction if the pacing allows it.
    pub(crate) fn begin<E>(&mut self) -> Result<(), Error<E>> {
        self.pacing
            .begin()
            .map_err(|wait_ms| Error::TooSoon { wait_ms })
    }
}

/// Generates one driver struct and all its methods. `[$($kw)*]` is empty or `async`,
/// `[$($aw)*]` empty or `.await`; `$i2c` and `$delay` are the bus and delay traits.
macro_rules! driver {
    (
        $(#[$attr:meta])*
        pub struct $name:ident;
        i2c: $i2c:path;
        delay: $delay:path;
        keywords: [$($kw:tt)*] [$($aw:tt)*];
    ) => {
        $(#[$attr])*
        #[derive(Debug)]
        pub struct $name<I2C, P = Unpaced> {
            i2c: I2C,
            core: Core<P>,
        }

        impl<I2C> $name<I2C, Unpaced> {
            /// A driver for the controller at its default address 0x08 (spec §1), PEC off,
            /// no command spacing.
            pub const fn new(i2c: I2C) -> Self {
                Self::new_with_address(i2c, DEFAULT_ADDRESS)
            }

            /// A driver for a controller at another 7-bit `address` (its `Config::address`).
            /// An address above 0x7F makes every call return [`Error::InvalidInputData`].
            pub const fn new_with_address(i2c: I2C, address: u8) -> Self {
                $name {
                    i2c,
                    core: Core {
                        address,
                        pec: false,
                        pacing: Unpaced,
                    },
                }
            }

            /// Turns command spacing on: transactions start at least
            /// [`Paced::MIN_SPACING_MS`] (20 ms, spec §8) apart, measured on `clock`. A call
            /// made sooner sends nothing and returns [`Error::TooSoon`]; the driver never
            /// waits on its own. See `wait_for_spacing`.
            pub fn with_spacing<C: Clock>(self, clock: C) -> $name<I2C, Paced<C>> {
                $name {
                    i2c: self.i2c,
                    core: Core {
                        address: self.core.address,
                        pec: self.core.pec,
                        pacing: Paced::new(clock),
                    },
                }
            }
        }

        impl<I2C, P> $name<I2C, P> {
            /// Hands the bus back.
            pub fn destroy(self) -> I2C {
                self.i2c
            }

            /// Turns the PEC (PROTOCOL.md §5) on or off. On: every write carries a PEC byte,
            /// and every query reads one byte more and checks it, returning [`Error::Pec`]
            /// on a mismatch. The controller accepts writes with and without PEC.
            pub fn enable_pec(&mut self, on: bool) {
                self.core.pec = on;
            }

            /// True when PEC is on.
            pub const fn pec_enabled(&self) -> bool {
                self.core.pec
            }

            /// The controller's 7-bit address.
            pub const fn address(&self) -> u8 {
                self.core.address
            }
        }

        impl<I2C, C: Clock> $name<I2C, Paced<C>> {
            /// Milliseconds until the next transaction may start (0: now).
            pub fn ready_in_ms(&mut self) -> u32 {
                self.core.pacing.wait_ms()
            }

            /// Turns command spacing off, handing the clock back.
            pub fn without_spacing(self) -> ($name<I2C, Unpaced>, C) {
                let driver = $name {
                    i2c: self.i2c,
                    core: Core {
                        address: self.core.address,
                        pec: self.core.pec,
                        pacing: Unpaced,
                    },
                };
                (driver, self.core.pacing.into_clock())
            }
        }

        impl<I2C, C: Clock> $name<I2C, Paced<C>> {
            /// Waits until the next transaction may start: one `delay_ms` call for exactly
            /// the time left, none when no time is left. The driver does not poll; how the
            /// delay waits is the `delay`'s business (a thread sleep on Linux, a timer on an
            /// async executor).
            pub $($kw)* fn wait_for_spacing<D: $delay>(&mut self, delay: &mut D) {
                let ms = self.core.pacing.wait_ms();
                if ms > 0 {
                    delay.delay_ms(ms) $($aw)*;
                }
            }
        }

        impl<I2C: $i2c, P: Pacing> $name<I2C, P> {
            /// Sends one write: `payload` is the code and its data; the PEC is appended when
            /// on. Extension commands call this with their own code.
            $($kw)* fn write_payload(&mut self, payload: &[u8]) -> Result<(), Error<I2C::Error>> {
                let frame = self.core.frame(payload)?;
                self.core.begin()?;
                self.i2c
                    .write(self.core.address, frame.as_bytes())
                    $($aw)*
                    .map_err(Error::I2c)
            }

            /// One combined write-then-read (write `request`, repeated START, read): fills
            /// `out` with the response, checking its PEC when on. Extension queries call
            /// this with their own request.
            $($kw)* fn read_payload(
                &mut self,
                request: &[u8],
                out: &mut [u8],
            ) -> Result<(), Error<I2C::Error>> {
                let n = self.core.read_len(out.len())?;
                let mut rx = [0u8; MAX_READ + 1];
                let rx = rx.get_mut(..n).ok_or(Error::InvalidInputData)?;
                self.core.begin()?;
                self.i2c
                    .write_read(self.core.address, request, rx)
                    $($aw)*
                    .map_err(Error::I2c)?;
                self.core.check_response(request, rx)?;
                for (o, &b) in out.iter_mut().zip(rx.iter()) {
                    *o = b;
                }
                Ok(())
            }

            /// A v1 query's `N` response bytes.
            $($kw)* fn query<const N: usize>(&mut self, query: Query) -> Result<[u8; N], Error<I2C::Error>> {
                let mut out = [0u8; N];
                self.read_payload(&[query.code()], &mut out) $($aw)*?;
                Ok(out)
            }

            /// Sends a checked v1 command.
            $($kw)* fn command(&mut self, command: Command) -> Result<(), Error<I2C::Error>> {
                self.write_payload(command.encode().as_bytes()) $($aw)*
            }

            /// Sets the target speed of one axis: `[code, percent + 100]` with code 0x20 Move,
            /// 0x21 Turn, 0x10 Rotate, 0x11 Elevate (spec §3.1–3.2).
            pub $($kw)* fn set_speed(&mut self, axis: Axis, speed: Percent) -> Result<(), Error<I2C::Error>> {
                self.command(Command::Speed(axis, speed)) $($aw)*
            }

            /// [`Self::set_speed`] from a plain percentage: [`Error::InvalidInputData`]
            /// outside −100…=100, before anything reaches the bus.
            pub $($kw)* fn set_speed_percent(&mut self, axis: Axis, percent: i8) -> Result<(), Error<I2C::Error>> {
                let speed = Percent::new(percent).ok_or(Error::InvalidInputData)?;
                self.set_speed(axis, speed) $($aw)*
            }

            /// 0x20 Tracks Move: forward (+) or backward (−).
            pub $($kw)* fn tracks_move(&mut self, speed: Percent) -> Result<(), Error<I2C::Error>> {
                self.set_speed(Axis::Move, speed) $($aw)*
            }

            /// 0x20 Tracks Move from −100…=100; [`Error::InvalidInputData`] otherwise.
            pub $($kw)* fn tracks_move_percent(&mut self, percent: i8) -> Result<(), Error<I2C::Error>> {
                self.set_speed_percent(Axis::Move, percent) $($aw)*
            }

            /// 0x21 Tracks Turn: right (+) or left (−). Move and Turn are independent axes
            /// (PROTOCOL.md §2).
            pub $($kw)* fn tracks_turn(&mut self, speed: Percent) -> Result<(), Error<I2C::Error>> {
                self.set_speed(Axis::Turn, speed) $($aw)*
            }

            /// 0x21 Tracks Turn from −100…=100; [`Error::InvalidInputData`] otherwise.
            pub $($kw)* fn tracks_turn_percent(&mut self, percent: i8) -> Result<(), Error<I2C::Error>> {
                self.set_speed_percent(Axis::Turn, percent) $($aw)*
            }

            /// 0x10 Turret Rotate.
            pub $($kw)* fn turret_rotate(&mut self, speed: Percent) -> Result<(), Error<I2C::Error>> {
                self.set_speed(Axis::Rotate, speed) $($aw)*
            }

            /// 0x10 Turret Rotate from −100…=100; [`Error::InvalidInputData`] otherwise.
            pub $($kw)* fn turret_rotate_percent(&mut self, percent: i8) -> Result<(), Error<I2C::Error>> {
                self.set_speed_percent(Axis::Rotate, percent) $($aw)*
            }

            /// 0x11 Turret Elevate.
            pub $($kw)* fn turret_elevate(&mut self, speed: Percent) -> Result<(), Error<I2C::Error>> {
                self.set_speed(Axis::Elevate, speed) $($aw)*
            }

            /// 0x11 Turret Elevate from −100…=100; [`Error::InvalidInputData`] otherwise.
            pub $($kw)* fn turret_elevate_percent(&mut self, percent: i8) -> Result<(), Error<I2C::Error>> {
                self.set_speed_percent(Axis::Elevate, percent) $($aw)*
            }

            /// 0x30 Laser Toggle: `[0x30, 0 | 1]`.
            pub $($kw)* fn laser(&mut self, on: bool) -> Result<(), Error<I2C::Error>> {
                self.command(Command::Laser(on)) $($aw)*
            }

            /// 0x31 IR Toggle: `[0x31, 0 | 1]`.
            pub $($kw)* fn ir(&mut self, on: bool) -> Result<(), Error<I2C::Error>> {
                self.command(Command::Ir(on)) $($aw)*
            }

            /// 0x32 Cannon Fire: a pulse of `pulse_ms` ms (0 is a no-op on the controller).
            /// The controller fires only when ready and ignores the command otherwise
            /// (PROTOCOL.md §2); check [`Self::cannon_ready`] first to know.
            pub $($kw)* fn fire(&mut self, pulse_ms: u8) -> Result<(), Error<I2C::Error>> {
                self.command(Command::Fire { pulse_ms }) $($aw)*
            }

            /// 0x40 / 0x41: one light's mode.
            pub $($kw)* fn lights(&mut self, light: Light, mode: LightMode) -> Result<(), Error<I2C::Error>> {
                self.command(Command::Light(light, mode)) $($aw)*
            }

            /// 0x40 Front Lights: off, on or blink.
            pub $($kw)* fn front_lights(&mut self, mode: LightMode) -> Result<(), Error<I2C::Error>> {
                self.lights(Light::Front, mode) $($aw)*
            }

            /// 0x41 Rear Lights: off, on or blink.
            pub $($kw)* fn rear_lights(&mut self, mode: LightMode) -> Result<(), Error<I2C::Error>> {
                self.lights(Light::Rear, mode) $($aw)*
            }

            /// `0xFF 0x00` Emergency Stop: every output off at once, latched until
            /// [`Self::resume`] (PROTOCOL.md §3).
            pub $($kw)* fn emergency_stop(&mut self) -> Result<(), Error<I2C::Error>> {
                self.command(Command::EmergencyStop) $($aw)*
            }

            /// `0xFF 0x01` Resume: clears the E-stop latch unless a voltage fault holds it.
            /// Nothing restarts by itself.
            pub $($kw)* fn resume(&mut self) -> Result<(), Error<I2C::Error>> {
                self.command(Command::Resume) $($aw)*
            }

            /// 0xE0 Get Battery (5 bytes).
            pub $($kw)* fn battery(&mut self) -> Result<Battery, Error<I2C::Error>> {
                let b = self.query::<{ Battery::LEN }>(Query::Battery) $($aw)*?;
                Ok(Battery::decode(&b))
            }

            /// 0xE1 Get Position (4 bytes).
            pub $($kw)* fn position(&mut self) -> Result<Position, Error<I2C::Error>> {
                let b = self.query::<{ Position::LEN }>(Query::Position) $($aw)*?;
                Ok(Position::decode(&b))
            }

            /// 0xE2 Get Cannon Status (1 byte): true when the cannon would fire now. A byte
            /// other than 0 reads as ready.
            pub $($kw)* fn cannon_ready(&mut self) -> Result<bool, Error<I2C::Error>> {
                let [b] = self.query::<1>(Query::CannonStatus) $($aw)*?;
                Ok(b != 0)
            }

            /// 0xE3 Get GPS (8 bytes).
            pub $($kw)* fn gps(&mut self) -> Result<Gps, Error<I2C::Error>> {
                let b = self.query::<{ Gps::LEN }>(Query::Gps) $($aw)*?;
                Ok(Gps::decode(&b))
            }

            /// 0xEF Get All Sensors (16 bytes). Like [`Self::status`], it clears the
            /// controller's latched error bit; its sequence number tells a reboot (0).
            pub $($kw)* fn all_sensors(&mut self) -> Result<AllSensors, Error<I2C::Error>> {
                let b = self.query::<{ AllSensors::LEN }>(Query::AllSensors) $($aw)*?;
                Ok(AllSensors::decode(&b))
            }

            /// 0xF0 Get Status (1 byte), every bit kept. Reading it clears the controller's
            /// latched error bit (PROTOCOL.md §4).
            pub $($kw)* fn status(&mut self) -> Result<Status, Error<I2C::Error>> {
                let [b] = self.query::<1>(Query::Status) $($aw)*?;
                Ok(Status::from_bits_retain(b))
            }
        }
    };
}

driver! {
    /// The master-side driver over a blocking [`embedded_hal::i2c::I2c`] bus.
    ///
    /// `P` is its pacing: [`Unpaced`] (the default) or [`Paced`] after
    /// [`HullController::with_spacing`]. See the [module docs](super) for an example.
    pub struct HullController;
    i2c: embedded_hal::i2c::I2c;
    delay: embedded_hal::delay::DelayNs;
    keywords: [] [];
}

#[cfg(feature = "async")]
driver! {
    /// The master-side driver over an async [`embedded_hal_async::i2c::I2c`] bus: the same
    /// methods as [`HullController`], each `async`.
    ///
    /// `P` is its pacing: [`Unpaced`] (the default) or [`Paced`] after
    /// [`HullControllerAsync::with_spacing`].
    pub struct HullControllerAsync;
    i2c: embedded_hal_async::i2c::I2c;
    delay: embedded_hal_async::delay::DelayNs;
    keywords: [async] [.await];
}

#[cfg(test)]
mod tests {
    use super::*;

    fn core(pec: bool) -> Core<Unpaced> {
        Core {
            address: 0x08,
            pec,
            pacing: Unpaced,
        }
    }

    #[test]
    fn frames() {
        let f = core(false).frame::<()>(&[0x20, 150]).unwrap();
        assert_eq!(f.as_bytes(), &[0x20, 150]);
        let f = core(true).frame::<()>(&[0x20, 150]).unwrap();
        assert_eq!(
            f.as_bytes(),
            &[0x20, 150, pec::of_write(0x08, &[0x20, 150])]
        );
        assert_eq!(
            core(true).frame::<()>(&[0; MAX_WRITE]).unwrap_err(),
            Error::InvalidInputData
        );
        assert_eq!(
            core(false).frame::<()>(&[0; MAX_WRITE]).unwrap().len,
            MAX_WRITE
        );
    }

    #[test]
    fn bad_address() {
        let mut c = core(false);
        c.address = 0x80;
        assert_eq!(
            c.frame::<()>(&[0x20, 1]).unwrap_err(),
            Error::InvalidInputData
        );
        assert_eq!(c.read_len::<()>(1).unwrap_err(), Error::InvalidInputData);
    }

    #[test]
    fn read_lengths() {
        assert_eq!(core(false).read_len::<()>(5), Ok(5));
        assert_eq!(core(true).read_len::<()>(5), Ok(6));
        assert_eq!(core(true).read_len::<()>(MAX_READ), Ok(MAX_READ + 1));
        assert!(core(true).read_len::<()>(MAX_READ + 1).is_err());
    }
}
