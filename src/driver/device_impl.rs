//! The driver structs, their constructors, `destroy()` and one method per command and query.
//!
//! The sync [`HullController`] and the async `HullControllerAsync` come from one source: the
//! `driver!` macro below, expanded once with no keywords and once with `async` / `.await`.
//! Everything that is not bus I/O (framing, PEC, range checks, pacing) lives in [`Core`] and
//! is shared as plain code.

use super::types::{Clock, Error, Paced, Pacing, Unpaced};
use crate::wire::pec::{self, read_address, write_address};
use crate::wire::response::{
    AllSensors, Battery, Capabilities, CountersReport, Gps, GpsPrecise, Options, Position,
    Telemetry, TelemetryFields, TelemetryReport, Version, DIAGNOSTICS_LEN,
};
use crate::wire::{
    Axis, CentiPercent, Command, Light, LightMode, LinkTimeout, Pec, Percent, Query, Setting,
    Status,
};

/// The controller's default address (spec §1).
pub const DEFAULT_ADDRESS: u8 = 0x08;

/// The longest write the driver sends, PEC included: room for extension codes with
/// multi-byte data (a v1 write is at most 3 bytes).
pub const MAX_WRITE: usize = 8;

/// The longest response the driver reads, PEC excluded: room for the 32-byte ASCII
/// diagnostics of docs/protocol.md §6 (a v1 response is at most 16 bytes).
pub const MAX_READ: usize = 32;

/// Reads an extension query makes after its write, at most (docs/protocol.md §1):
/// the first at once, each further one after [`EXTENSION_RETRY_US`].
pub const EXTENSION_READ_ATTEMPTS: u32 = 3;

/// The pause before each further read of an extension query, in µs, through the caller's
/// `DelayNs`: about one pass of the controller's main loop, which renders the response once
/// it has seen the query's write.
pub const EXTENSION_RETRY_US: u32 = 1000;

/// The ASCII text of 0xF1 (at most 31 bytes).
pub type DiagnosticsText = heapless::String<{ DIAGNOSTICS_LEN - 1 }>;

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

/// The bytes of one extension response as read, PEC included.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ExtResponse {
    buf: [u8; MAX_READ + 1],
    /// The response's length, PEC excluded.
    len: usize,
}

impl ExtResponse {
    /// The response, PEC excluded.
    fn bytes(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }

    /// The first `N` bytes (zeros past the response).
    fn array<const N: usize>(&self) -> [u8; N] {
        let mut out = [0u8; N];
        for (o, &b) in out.iter_mut().zip(self.bytes()) {
            *o = b;
        }
        out
    }
}

/// True when `rx` can be `query`'s extension response: it starts with the query's code (and,
/// for 0xF2, the magic `HC`). Anything else is another extension response the controller has
/// not replaced yet, or a v1 controller's status byte.
fn answers(query: Query, rx: &[u8]) -> bool {
    match rx.split_first() {
        Some((&code, rest)) if code == query.code() => {
            query != Query::Version || rest.starts_with(&Version::MAGIC)
        }
        _ => false,
    }
}

/// Everything of a driver but the bus: address, PEC switch, pacing, what it knows of the
/// controller.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Core<P> {
    pub(crate) address: u8,
    pub(crate) pec: bool,
    pub(crate) pacing: P,
    /// The capabilities found by the last `probe`; `None` before one.
    pub(crate) caps: Option<Capabilities>,
    /// The telemetry fields this driver selected (or read) last; `None` when unknown.
    pub(crate) telemetry: Option<TelemetryFields>,
}

impl Core<Unpaced> {
    pub(crate) const fn new(address: u8) -> Core<Unpaced> {
        Core {
            address,
            pec: false,
            pacing: Unpaced,
            caps: None,
            telemetry: None,
        }
    }
}

impl<P> Core<P> {
    /// The same state with other pacing; the old pacing handed back.
    pub(crate) fn repace<Q>(self, pacing: Q) -> (Core<Q>, P) {
        let core = Core {
            address: self.address,
            pec: self.pec,
            pacing,
            caps: self.caps,
            telemetry: self.telemetry,
        };
        (core, self.pacing)
    }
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
    /// (docs/protocol.md §5: CRC(addr<<1 | 0, payload…)).
    pub(crate) fn frame<E>(&self, payload: &[u8]) -> Result<WriteBuf, Error<E>> {
        self.check_address()?;
        let mut out = WriteBuf {
            buf: [0; MAX_WRITE],
            len: 0,
        };
        // The 16-bit codes always carry their PEC (`wire::Code::pec_always`).
        let with_pec = self.pec
            || payload
                .first()
                .is_some_and(|&c| crate::wire::Code::from(c).pec_always());
        // The 16-bit codes' own PEC comes with their extension.
        self.require_pec()?;
        let len = payload.len() + with_pec as usize;
        let dst = out.buf.get_mut(..len).ok_or(Error::InvalidInputData)?;
        for (d, &b) in dst.iter_mut().zip(payload) {
            *d = b;
        }
        if with_pec {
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
        self.require_pec()?;
        Ok(len + self.pec as usize)
    }

    /// With PEC on, [`Capabilities::PEC`] (once a probe found the controller's): PEC is an
    /// extension, and a v1 controller takes a PEC byte for a frame of the wrong length and
    /// serves none after a response (0x00 follows it).
    fn require_pec<E>(&self) -> Result<(), Error<E>> {
        if self.pec {
            self.require(Capabilities::PEC)
        } else {
            Ok(())
        }
    }

    /// Checks the PEC of a combined write-then-read: `rx` holds the response and, with PEC,
    /// its PEC byte: CRC(addr<<1 | 0, request…, addr<<1 | 1, response…) (docs/protocol.md §5).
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

    /// `Err(Unsupported(missing))` when a probe found the controller without `needed`.
    pub(crate) fn require<E>(&self, needed: Capabilities) -> Result<(), Error<E>> {
        match self.caps {
            Some(caps) if !caps.contains(needed) => Err(Error::Unsupported(needed - caps)),
            _ => Ok(()),
        }
    }

    /// The write of an extension query: `[code]`, or with PEC `[code, 0x00, pec]`
    /// (docs/protocol.md §1 `[query, x, pec]`). The 3-byte form, not `[code, pec]`: the controller
    /// checks the PEC of a 3-byte query frame, and of a 3-byte frame of every command with one
    /// data byte, so a code byte corrupted into such a command is rejected, where `[code,
    /// pec]` would be obeyed with the PEC byte as its data. (A frame of a 16-bit code always
    /// carries its PEC: `[code, lo, hi]` alone is rejected.)
    pub(crate) fn query_frame<E>(&self, query: Query) -> Result<WriteBuf, Error<E>> {
        if self.pec {
            self.frame(&[query.code(), 0x00])
        } else {
            self.frame(&[query.code()])
        }
    }

    /// The length of the extension response in `rx` (of which `read` bytes were asked for,
    /// PEC excluded), after checking its PEC when on: a plain read's PEC is
    /// CRC(addr<<1 | 1, response…) (docs/protocol.md §5). 0xE5's length follows its mask.
    pub(crate) fn checked_len<E>(
        &self,
        query: Query,
        rx: &[u8],
        read: usize,
    ) -> Result<usize, Error<E>> {
        let len = if query == Query::Telemetry {
            let mask = u16::from_le_bytes([
                rx.get(1).copied().unwrap_or(0),
                rx.get(2).copied().unwrap_or(0),
            ]);
            let fields = TelemetryFields::from_bits(mask).ok_or(Error::UnexpectedResponse)?;
            let len = fields.response_len();
            if len > read {
                return Err(Error::UnexpectedResponse);
            }
            len
        } else {
            read
        };
        if self.pec {
            let response = rx.get(..len).ok_or(Error::InvalidInputData)?;
            let received = rx.get(len).copied().ok_or(Error::InvalidInputData)?;
            let expected = Pec::new()
                .update(read_address(self.address))
                .update_all(response)
                .value();
            if expected != received {
                return Err(Error::Pec { expected, received });
            }
        }
        Ok(len)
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
                    core: Core::new(address),
                }
            }

            /// Turns command spacing on: transactions start at least
            /// [`Paced::MIN_SPACING_MS`] (20 ms, spec §8) apart, measured on `clock`. A call
            /// made sooner sends nothing and returns [`Error::TooSoon`]; the driver never
            /// waits on its own. See `wait_for_spacing`.
            pub fn with_spacing<C: Clock>(self, clock: C) -> $name<I2C, Paced<C>> {
                let (core, Unpaced) = self.core.repace(Paced::new(clock));
                $name { i2c: self.i2c, core }
            }
        }

        impl<I2C, P> $name<I2C, P> {
            /// Hands the bus back.
            pub fn destroy(self) -> I2C {
                self.i2c
            }

            /// Turns the PEC (docs/protocol.md §5) on or off. On: every write carries a PEC byte,
            /// and every query reads one byte more and checks it, returning [`Error::Pec`]
            /// on a mismatch. The controller accepts writes with and without PEC, unless its
            /// PEC-mandatory option is on (`set_pec_required`, which turns the driver's PEC
            /// on): then turning it off here gets every write but queries and `FF 00` rejected.
            /// PEC is an extension: a plain v1 controller has none (it takes a PEC byte for a
            /// frame of the wrong length), so once a `probe` found no
            /// [`Capabilities::PEC`], every call with PEC on returns [`Error::Unsupported`]
            /// and sends nothing.
            pub fn enable_pec(&mut self, on: bool) {
                self.core.pec = on;
            }

            /// The capabilities the last `probe` found (empty for a v1 controller); `None`
            /// before a probe. Extension calls check them and return
            /// [`Error::Unsupported`] without touching the bus when one is missing.
            pub const fn capabilities(&self) -> Option<Capabilities> {
                self.core.caps
            }

            /// Forgets what `probe` found (for a controller that was replaced or updated):
            /// extension calls just try again.
            pub fn forget_capabilities(&mut self) {
                self.core.caps = None;
            }

            /// The telemetry fields the driver believes 0xE5 returns: those it selected or
            /// read last; `None` when unknown (then `telemetry` reads the longest response).
            pub const fn telemetry_fields(&self) -> Option<TelemetryFields> {
                self.core.telemetry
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
                let (core, paced) = self.core.repace(Unpaced);
                ($name { i2c: self.i2c, core }, paced.into_clock())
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
            /// (docs/protocol.md §2).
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
            /// (docs/protocol.md §2); check [`Self::cannon_ready`] first to know.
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
            /// [`Self::resume`] (docs/protocol.md §3).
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
            /// latched error bit (docs/protocol.md §4).
            pub $($kw)* fn status(&mut self) -> Result<Status, Error<I2C::Error>> {
                let [b] = self.query::<1>(Query::Status) $($aw)*?;
                Ok(Status::from_bits_retain(b))
            }

            // ---- Extensions (**ext**, docs/protocol.md §5–7) ----

            /// Writes the extension query `query` (a transaction of its own, ended by STOP),
            /// then reads its response with plain reads: up to [`EXTENSION_READ_ATTEMPTS`],
            /// the first at once, each further one after `delay.delay_us(`
            /// [`EXTENSION_RETRY_US`]`)`, until one starts with the query's code. `read` is the
            /// response length asked for, PEC excluded. The pacing counts the whole query as
            /// one transaction: it is checked before the write, not before each read.
            $($kw)* fn extension<D: $delay>(
                &mut self,
                query: Query,
                read: usize,
                delay: &mut D,
            ) -> Result<ExtResponse, Error<I2C::Error>> {
                let n = self.core.read_len(read)?;
                let frame = self.core.query_frame(query)?;
                self.core.begin()?;
                self.i2c
                    .write(self.core.address, frame.as_bytes())
                    $($aw)*
                    .map_err(Error::I2c)?;
                let mut rx = ExtResponse {
                    buf: [0; MAX_READ + 1],
                    len: 0,
                };
                for attempt in 0..EXTENSION_READ_ATTEMPTS {
                    if attempt > 0 {
                        delay.delay_us(EXTENSION_RETRY_US) $($aw)*;
                    }
                    let buf = rx.buf.get_mut(..n).ok_or(Error::InvalidInputData)?;
                    self.i2c
                        .read(self.core.address, buf)
                        $($aw)*
                        .map_err(Error::I2c)?;
                    if answers(query, buf) {
                        rx.len = self.core.checked_len(query, buf, read)?;
                        return Ok(rx);
                    }
                }
                Err(Error::NotReady)
            }

            /// A checked extension command, if the probed capabilities allow it.
            $($kw)* fn ext_command(
                &mut self,
                needed: Capabilities,
                command: Command,
            ) -> Result<(), Error<I2C::Error>> {
                self.core.require(needed)?;
                self.command(command) $($aw)*
            }

            /// 0xF2 Get Version (9 bytes): firmware version, protocol version and capability
            /// bits. `Ok(None)` when the controller answers like a plain v1 controller: no
            /// read of the [`EXTENSION_READ_ATTEMPTS`] starts with `F2 'H' 'C'` (a v1
            /// controller keeps answering with its status byte, and latches its error bit for
            /// the unknown code 0xF2: read [`Self::status`] to clear it; the published
            /// reference firmware instead stops its periodic work for good, docs/protocol.md §9, so
            /// do not ask it). Does not change [`Self::capabilities`]; [`Self::probe`] does.
            pub $($kw)* fn version<D: $delay>(
                &mut self,
                delay: &mut D,
            ) -> Result<Option<Version>, Error<I2C::Error>> {
                match self.extension(Query::Version, Version::LEN, delay) $($aw)* {
                    Ok(rx) => Ok(Version::decode(&rx.array::<{ Version::LEN }>())),
                    Err(Error::NotReady) => Ok(None),
                    Err(e) => Err(e),
                }
            }

            /// [`Self::version`], remembering the capabilities (none for a v1 controller):
            /// from then on an extension call the controller lacks returns
            /// [`Error::Unsupported`] and sends nothing. An error leaves what was known.
            pub $($kw)* fn probe<D: $delay>(
                &mut self,
                delay: &mut D,
            ) -> Result<Option<Version>, Error<I2C::Error>> {
                let v = self.version(delay) $($aw)*?;
                self.core.caps = Some(v.map_or(Capabilities::empty(), |v| v.capabilities));
                Ok(v)
            }

            /// 0x22 / 0x23 / 0x12 / 0x13, 16-bit speed (**ext**): `[code, lo, hi, pec]` (always
            /// with its PEC), an i16 in 0.01 % (the controller applies it at 1 %). Needs
            /// [`Capabilities::PARAMS_16`].
            pub $($kw)* fn set_speed16(
                &mut self,
                axis: Axis,
                speed: CentiPercent,
            ) -> Result<(), Error<I2C::Error>> {
                self.ext_command(Capabilities::PARAMS_16, Command::Speed16(axis, speed)) $($aw)*
            }

            /// [`Self::set_speed16`] from a plain value in 0.01 %:
            /// [`Error::InvalidInputData`] outside −10000…=10000, before anything is sent.
            pub $($kw)* fn set_speed16_centi(
                &mut self,
                axis: Axis,
                centi_percent: i16,
            ) -> Result<(), Error<I2C::Error>> {
                let speed = CentiPercent::new(centi_percent).ok_or(Error::InvalidInputData)?;
                self.set_speed16(axis, speed) $($aw)*
            }

            /// `0x33 0x01` Weapon Arm (**ext**, docs/protocol.md §7): with arming required, the
            /// cannon fires and the laser lights only while armed. Ignored in E-stop; E-stop
            /// and link loss disarm. Needs [`Capabilities::ARMING`].
            pub $($kw)* fn arm(&mut self) -> Result<(), Error<I2C::Error>> {
                self.ext_command(Capabilities::ARMING, Command::Arm(true)) $($aw)*
            }

            /// `0x33 0x00` Weapon Disarm (**ext**). Needs [`Capabilities::ARMING`].
            pub $($kw)* fn disarm(&mut self) -> Result<(), Error<I2C::Error>> {
                self.ext_command(Capabilities::ARMING, Command::Arm(false)) $($aw)*
            }

            /// 0x50 Telemetry Select (**ext**): `[0x50, mask lo, mask hi, pec]`, the fields 0xE5
            /// returns. The driver remembers them, so [`Self::telemetry`] reads just that many
            /// bytes. Needs [`Capabilities::TELEMETRY`].
            pub $($kw)* fn select_telemetry(
                &mut self,
                fields: TelemetryFields,
            ) -> Result<(), Error<I2C::Error>> {
                self.core.require(Capabilities::TELEMETRY)?;
                let before = self.core.telemetry;
                let result = self.command(Command::SelectTelemetry(fields)) $($aw)*;
                self.core.telemetry = match result {
                    Ok(()) => Some(fields),
                    // Nothing sent: what was known still holds.
                    Err(Error::TooSoon { .. }) | Err(Error::InvalidInputData) => before,
                    // The controller may or may not have it.
                    Err(_) => None,
                };
                result
            }

            /// `0x60` Option: PEC mandatory (**ext**, docs/protocol.md §5). Turning it on turns the
            /// driver's own PEC on first (this write already carries one), and leaves it on:
            /// from then on the controller rejects every write without a valid PEC but
            /// queries and `FF 00`. Turning it off leaves the driver's PEC as it is. Needs
            /// [`Capabilities::OPTIONS`] and [`Capabilities::PEC`].
            pub $($kw)* fn set_pec_required(&mut self, on: bool) -> Result<(), Error<I2C::Error>> {
                self.core.require(Capabilities::OPTIONS | Capabilities::PEC)?;
                let before = self.core.pec;
                if on {
                    self.core.pec = true;
                }
                let result = self.command(Command::Set(Setting::PecRequired(on))) $($aw)*;
                if let Err(Error::TooSoon { .. }) | Err(Error::InvalidInputData) = result {
                    // Nothing sent.
                    self.core.pec = before;
                }
                result
            }

            /// `0x61` Option: link-loss timeout (**ext**, docs/protocol.md §7): `[0x61, lo, hi, pec]` ms,
            /// off or 50…=60000. No valid frame (command or query write) for that long → the
            /// controller's failsafe: motion targets 0, laser and IR off, cannon inhibited,
            /// disarmed, until the next valid frame. Needs [`Capabilities::OPTIONS`] and
            /// [`Capabilities::LINK_LOSS`].
            pub $($kw)* fn set_link_timeout(
                &mut self,
                timeout: LinkTimeout,
            ) -> Result<(), Error<I2C::Error>> {
                self.ext_command(
                    Capabilities::OPTIONS | Capabilities::LINK_LOSS,
                    Command::Set(Setting::LinkTimeout(timeout)),
                ) $($aw)*
            }

            /// [`Self::set_link_timeout`] from milliseconds: [`Error::InvalidInputData`] for
            /// 1…=49 and above 60000, before anything is sent.
            pub $($kw)* fn set_link_timeout_ms(&mut self, ms: u16) -> Result<(), Error<I2C::Error>> {
                let timeout = LinkTimeout::from_millis(ms).ok_or(Error::InvalidInputData)?;
                self.set_link_timeout(timeout) $($aw)*
            }

            /// `0x62` Option: weapon arming required (**ext**, docs/protocol.md §7). Setting it
            /// disarms. Needs [`Capabilities::OPTIONS`] and [`Capabilities::ARMING`].
            pub $($kw)* fn set_arming_required(&mut self, on: bool) -> Result<(), Error<I2C::Error>> {
                self.ext_command(
                    Capabilities::OPTIONS | Capabilities::ARMING,
                    Command::Set(Setting::ArmingRequired(on)),
                ) $($aw)*
            }

            /// 0xE4 Get GPS, precise (**ext**, 15 bytes): lat and lon in 1e-7°, altitude in
            /// mm. Needs [`Capabilities::GPS_PRECISE`].
            pub $($kw)* fn gps_precise<D: $delay>(
                &mut self,
                delay: &mut D,
            ) -> Result<GpsPrecise, Error<I2C::Error>> {
                self.core.require(Capabilities::GPS_PRECISE)?;
                let rx = self.extension(Query::GpsPrecise, GpsPrecise::LEN, delay) $($aw)*?;
                Ok(GpsPrecise::decode(&rx.array::<{ GpsPrecise::LEN }>()))
            }

            /// 0xE5 Get Telemetry Set (**ext**): the fields selected with
            /// [`Self::select_telemetry`], decoded by the mask the response carries. Reads as
            /// many bytes as the fields this driver selected need, or the longest response
            /// when it does not know them (another master, or none selected yet: the
            /// controller's default is every field). [`Error::UnexpectedResponse`] when the
            /// response names more fields than were read; the driver then forgets the fields
            /// and the next call reads the longest response. Needs
            /// [`Capabilities::TELEMETRY`].
            pub $($kw)* fn telemetry<D: $delay>(
                &mut self,
                delay: &mut D,
            ) -> Result<TelemetryReport, Error<I2C::Error>> {
                self.core.require(Capabilities::TELEMETRY)?;
                let read = match self.core.telemetry {
                    Some(fields) => fields.response_len(),
                    None => Query::Telemetry.response_len(),
                };
                let rx = match self.extension(Query::Telemetry, read, delay) $($aw)* {
                    Err(Error::UnexpectedResponse) => {
                        self.core.telemetry = None;
                        return Err(Error::UnexpectedResponse);
                    }
                    other => other?,
                };
                let report = Telemetry::decode(rx.bytes()).ok_or(Error::UnexpectedResponse)?;
                self.core.telemetry = Some(report.fields);
                Ok(report)
            }

            /// 0xF1 Get Diagnostics (**ext**, 32 bytes): the ASCII summary after the code, up
            /// to its first NUL, e.g. `HC0.1.0 S21 E0 B1201 U42`.
            /// [`Error::UnexpectedResponse`] for a byte that is not ASCII. Needs
            /// [`Capabilities::DIAGNOSTICS_ASCII`].
            pub $($kw)* fn diagnostics<D: $delay>(
                &mut self,
                delay: &mut D,
            ) -> Result<DiagnosticsText, Error<I2C::Error>> {
                self.core.require(Capabilities::DIAGNOSTICS_ASCII)?;
                let rx = self.extension(Query::Diagnostics, DIAGNOSTICS_LEN, delay) $($aw)*?;
                let text = rx.bytes().get(1..).unwrap_or(&[]);
                let end = text.iter().position(|&b| b == 0).unwrap_or(text.len());
                let text = text.get(..end).unwrap_or(&[]);
                let mut out = DiagnosticsText::new();
                for &b in text {
                    if !b.is_ascii() {
                        return Err(Error::UnexpectedResponse);
                    }
                    out.push(b as char).map_err(|_| Error::UnexpectedResponse)?;
                }
                Ok(out)
            }

            /// 0xF3 Get Counters (**ext**, 27 bytes): uptime, frames, rejections by cause,
            /// ignored commands, I2C timeouts, link losses, reset cause. Needs
            /// [`Capabilities::COUNTERS`].
            pub $($kw)* fn counters<D: $delay>(
                &mut self,
                delay: &mut D,
            ) -> Result<CountersReport, Error<I2C::Error>> {
                self.core.require(Capabilities::COUNTERS)?;
                let rx = self.extension(Query::Counters, CountersReport::LEN, delay) $($aw)*?;
                Ok(CountersReport::decode(&rx.array::<{ CountersReport::LEN }>()))
            }

            /// 0xF4 Get Options (**ext**, 7 bytes): PEC mandatory, link timeout, arming
            /// required, armed, link lost. Its query write is a valid frame, which restores
            /// a lost link before the controller renders the answer: `link_lost` reads false
            /// here. [`Self::peek_options`] reads without writing and can see it true. Needs
            /// [`Capabilities::OPTIONS`].
            pub $($kw)* fn options<D: $delay>(
                &mut self,
                delay: &mut D,
            ) -> Result<Options, Error<I2C::Error>> {
                self.core.require(Capabilities::OPTIONS)?;
                let rx = self.extension(Query::Options, Options::LEN, delay) $($aw)*?;
                Ok(Options::decode(&rx.array::<{ Options::LEN }>()))
            }

            /// 0xF4 by one plain read, without writing the query: for when 0xF4 is still the
            /// controller's selection (this driver's last query was [`Self::options`];
            /// commands do not change the selection). A read is no frame, so it leaves the
            /// link-loss watch alone and reports `link_lost` as it is. [`Error::NotReady`]
            /// when the response does not start with 0xF4 (another query is selected): call
            /// [`Self::options`]. Needs [`Capabilities::OPTIONS`].
            pub $($kw)* fn peek_options(&mut self) -> Result<Options, Error<I2C::Error>> {
                self.core.require(Capabilities::OPTIONS)?;
                let n = self.core.read_len(Options::LEN)?;
                let mut rx = ExtResponse {
                    buf: [0; MAX_READ + 1],
                    len: 0,
                };
                let buf = rx.buf.get_mut(..n).ok_or(Error::InvalidInputData)?;
                self.core.begin()?;
                self.i2c
                    .read(self.core.address, buf)
                    $($aw)*
                    .map_err(Error::I2c)?;
                if !answers(Query::Options, buf) {
                    return Err(Error::NotReady);
                }
                rx.len = self.core.checked_len(Query::Options, buf, Options::LEN)?;
                Ok(Options::decode(&rx.array::<{ Options::LEN }>()))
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
        let mut c = Core::new(0x08);
        c.pec = pec;
        c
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

    /// 0xF1's response is 32 bytes (docs/protocol.md §6), its code and then at most 31 of text,
    /// and the text type holds exactly that.
    #[test]
    fn diagnostics_text_holds_31_bytes() {
        assert_eq!(DiagnosticsText::new().capacity(), 31);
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
        c.address = 0x7F; // the highest 7-bit address is still one
        assert!(c.frame::<()>(&[0x20, 1]).is_ok());
        assert_eq!(c.read_len::<()>(1), Ok(1));
    }

    #[test]
    fn unpaced_never_waits() {
        let mut p = Unpaced;
        for _ in 0..3 {
            assert_eq!(p.wait_ms(), 0);
            assert_eq!(p.begin(), Ok(()));
        }
    }

    #[test]
    fn read_lengths() {
        assert_eq!(core(false).read_len::<()>(5), Ok(5));
        assert_eq!(core(true).read_len::<()>(5), Ok(6));
        assert_eq!(core(true).read_len::<()>(MAX_READ), Ok(MAX_READ + 1));
        assert!(core(true).read_len::<()>(MAX_READ + 1).is_err());
    }

    #[test]
    fn extension_query_frames() {
        assert_eq!(
            core(false)
                .query_frame::<()>(Query::Version)
                .unwrap()
                .as_bytes(),
            &[0xF2]
        );
        assert_eq!(
            core(true)
                .query_frame::<()>(Query::Version)
                .unwrap()
                .as_bytes(),
            &[0xF2, 0x00, pec::of_write(0x08, &[0xF2, 0x00])]
        );
    }

    #[test]
    fn answers_needs_the_code_and_for_version_the_magic() {
        assert!(answers(Query::Options, &[0xF4, 0, 0]));
        assert!(!answers(Query::Options, &[0xF3, 0, 0]));
        assert!(!answers(Query::Options, &[]));
        assert!(answers(Query::Version, &[0xF2, b'H', b'C', 0]));
        assert!(
            !answers(Query::Version, &[0xF2, 0, 0, 0]),
            "status 0xF2 of a v1"
        );
    }

    #[test]
    fn checked_lengths() {
        // Telemetry: the mask decides; more fields than read is unexpected.
        let rx = [0xE5, 0x03, 0x00, 0x21, 0xB1, 0x04, 0, 0];
        assert_eq!(
            core(false).checked_len::<()>(Query::Telemetry, &rx, 6),
            Ok(6)
        );
        assert_eq!(
            core(false).checked_len::<()>(Query::Telemetry, &rx, 5),
            Err(Error::UnexpectedResponse)
        );
        let undefined = [0xE5, 0x00, 0x04, 0, 0];
        assert_eq!(
            core(false).checked_len::<()>(Query::Telemetry, &undefined, 4),
            Err(Error::UnexpectedResponse)
        );
        // PEC of a plain read: CRC(addr<<1 | 1, response…).
        let resp = [0xF4, 1, 0, 0, 0, 0, 0];
        let p = Pec::new().update(0x11).update_all(&resp).value();
        let mut rx = resp.to_vec();
        rx.push(p);
        assert_eq!(core(true).checked_len::<()>(Query::Options, &rx, 7), Ok(7));
        rx[7] ^= 1;
        assert_eq!(
            core(true).checked_len::<()>(Query::Options, &rx, 7),
            Err(Error::Pec {
                expected: p,
                received: p ^ 1
            })
        );
    }

    #[test]
    fn require_only_after_a_probe() {
        let mut c = core(false);
        assert_eq!(c.require::<()>(Capabilities::ARMING), Ok(()));
        c.caps = Some(Capabilities::PEC | Capabilities::OPTIONS);
        assert_eq!(c.require::<()>(Capabilities::OPTIONS), Ok(()));
        assert_eq!(
            c.require::<()>(Capabilities::OPTIONS | Capabilities::ARMING),
            Err(Error::Unsupported(Capabilities::ARMING))
        );
    }
}
