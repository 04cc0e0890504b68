//! The driver's public types: its [`Error`] and the spacing clock.

use core::fmt;

use embedded_hal::i2c::{self, ErrorKind, NoAcknowledgeSource};

use crate::wire::response::Capabilities;

/// An error of a [`HullController`](super::HullController) call.
///
/// `E` is the bus's own error type. New variants may come with the protocol's extensions,
/// hence `#[non_exhaustive]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Error<E> {
    /// The I2C bus failed (NACK, arbitration loss, …). For a query, nothing returned is
    /// used. For a write: when the controller did not acknowledge a data byte it refused the
    /// write ([`Error::is_refused`]), which did not act and can be sent again; otherwise
    /// whether the write reached the controller depends on where the bus failed.
    /// [`Error::bus_error`] gives the HAL's own error.
    I2c(E),
    /// A response's PEC byte did not match (docs/protocol.md §5): the response is discarded.
    Pec {
        /// The PEC the driver computed over the transaction.
        expected: u8,
        /// The PEC byte the controller sent.
        received: u8,
    },
    /// An argument out of the protocol's range, or a bus address that is not a 7-bit
    /// address. Nothing was sent.
    InvalidInputData,
    /// Command spacing is on and the previous transaction started less than the minimum
    /// spacing ago (spec §8: 20 ms). Nothing was sent; retry in `wait_ms` milliseconds, or
    /// wait first with `wait_for_spacing`. Compare `nb::Error::WouldBlock`.
    TooSoon {
        /// Milliseconds until the next transaction may start.
        wait_ms: u32,
    },
    /// An extension query (**ext**, docs/protocol.md §6) was written, but none of the
    /// [`EXTENSION_READ_ATTEMPTS`](super::EXTENSION_READ_ATTEMPTS) reads after it returned a
    /// response starting with the query's code: the controller had not rendered it yet (call
    /// again), or it does not know the query (a v1 controller answers with its status byte;
    /// see `probe`).
    NotReady,
    /// The controller, as probed, lacks these capabilities (0xF2, **ext**): the call needs
    /// them and sent nothing. Only returned after a successful `probe`; without one, every
    /// extension call just tries.
    Unsupported(Capabilities),
    /// An extension response started with the right code, but its content cannot be what
    /// was asked for: a telemetry mask with undefined bits or more fields than were read
    /// (another master selected other fields; its PEC cannot be checked then, the length it
    /// covers being unknown), or diagnostics text that is not ASCII (found after its PEC,
    /// when on, passed).
    UnexpectedResponse,
}

impl<E> Error<E> {
    /// The bus's own error, for [`Error::I2c`]: what the HAL reported, with everything it
    /// knows (an errno on Linux, for example). `None` for the other variants, which the
    /// driver found itself.
    ///
    /// [`core::error::Error::source`] cannot return it (the bus error type of many HALs,
    /// [`ErrorKind`] included, does not implement `core::error::Error`), so it is reached
    /// here.
    pub fn bus_error(&self) -> Option<&E> {
        match self {
            Error::I2c(e) => Some(e),
            _ => None,
        }
    }
}

impl<E: i2c::Error> Error<E> {
    /// True when the controller refused a write: it did not acknowledge a data byte
    /// ([`ErrorKind::NoAcknowledge`] with [`NoAcknowledgeSource::Data`]).
    ///
    /// A controller refuses a write it cannot take now (its queue of received frames is
    /// full): the write is not obeyed, not latched as an error, and counted in 0xF3. Nothing
    /// of it acted, so the caller can send it again (for a Cannon Fire too: a refused fire
    /// did not fire). A controller never refuses `FF 00` (E-stop) once it acknowledged it, and
    /// never refuses writes paced like eight back to back at 400 kHz or slower.
    ///
    /// Only as good as the HAL's error: a HAL that cannot tell which byte was not
    /// acknowledged reports [`NoAcknowledgeSource::Unknown`] or [`ErrorKind::Other`], and
    /// then this is false. On Linux, `linux-embedded-hal` maps `ENODEV` to a data NACK,
    /// `ENXIO` to an address NACK, and other codes (such as `EREMOTEIO`) to
    /// [`ErrorKind::Other`]; which one a NACK produces depends on the I2C adapter's kernel
    /// driver.
    pub fn is_refused(&self) -> bool {
        matches!(
            self,
            Error::I2c(e) if e.kind() == ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data)
        )
    }
}

/// What a bus error means for this device, by its [`ErrorKind`].
fn describe_bus_error<E: i2c::Error>(e: &E, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    match e.kind() {
        ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address) => f.write_str(
            "I2C: no acknowledge of the controller's address (0x08 unless configured \
             otherwise): is the controller powered and wired?",
        ),
        ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data) => f.write_str(
            "I2C: the controller refused a data byte (its frame queue is full): the write \
             did not act, send it again",
        ),
        ErrorKind::NoAcknowledge(_) => f.write_str(
            "I2C: no acknowledge from the controller: is it powered and wired? (a refused \
             write can be sent again)",
        ),
        ErrorKind::Bus => f.write_str(
            "I2C bus error (a START or STOP out of place): check SDA, SCL, the pull-ups and \
             the common ground",
        ),
        ErrorKind::ArbitrationLoss => f.write_str(
            "I2C arbitration lost: another master is using the bus, or SDA or SCL is noisy",
        ),
        ErrorKind::Overrun => {
            f.write_str("I2C overrun: the bus controller's receive buffer overflowed; try again")
        }
        _ => write!(
            f,
            "I2C bus error of no known kind ({e:?}): is the controller powered and wired?"
        ),
    }
}

impl<E: i2c::Error> fmt::Display for Error<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::I2c(e) => describe_bus_error(e, f),
            Error::Pec { expected, received } => write!(
                f,
                "PEC mismatch on a response: expected {expected:#04x}, received {received:#04x}"
            ),
            Error::InvalidInputData => f.write_str("argument out of range, nothing sent"),
            Error::TooSoon { wait_ms } => {
                write!(
                    f,
                    "command spacing: next transaction allowed in {wait_ms} ms"
                )
            }
            Error::NotReady => f.write_str(
                "no response with the query's code: extension response not ready, or not supported",
            ),
            Error::Unsupported(missing) => write!(
                f,
                "the controller lacks capabilities {:#06x}, nothing sent",
                missing.bits()
            ),
            Error::UnexpectedResponse => f.write_str("response content does not fit the query"),
        }
    }
}

/// The bus error is reached with [`Error::bus_error`], not `source` (see there).
impl<E: i2c::Error> core::error::Error for Error<E> {}

/// A millisecond clock for command spacing
/// ([`HullController::with_spacing`](super::HullController::with_spacing)).
///
/// It may wrap at 2³² ms: the driver compares times with wrapping arithmetic. Any
/// `FnMut() -> u32` closure is a clock (and so is a `&mut` of one).
pub trait Clock {
    /// Milliseconds since an arbitrary epoch, wrapping.
    fn now_ms(&mut self) -> u32;
}

impl<F: FnMut() -> u32> Clock for F {
    fn now_ms(&mut self) -> u32 {
        self()
    }
}

mod sealed {
    pub trait Sealed {}
}

/// How a driver paces its transactions: [`Unpaced`] or [`Paced`]. Sealed.
pub trait Pacing: sealed::Sealed {
    /// Milliseconds until the next transaction may start (0: now).
    fn wait_ms(&mut self) -> u32;

    /// Starts a transaction now: `Err(wait_ms)` while the minimum spacing has not elapsed
    /// since the previous start; otherwise records now as the latest start.
    fn begin(&mut self) -> Result<(), u32>;
}

/// No command spacing: every call goes to the bus at once. The default.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Unpaced;

impl sealed::Sealed for Unpaced {}

impl Pacing for Unpaced {
    fn wait_ms(&mut self) -> u32 {
        0
    }

    fn begin(&mut self) -> Result<(), u32> {
        Ok(())
    }
}

/// Command spacing on a [`Clock`]: transactions start at least
/// [`Paced::MIN_SPACING_MS`] apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Paced<C> {
    clock: C,
    last: Option<u32>,
}

impl<C> Paced<C> {
    /// The spacing (spec §8: "Avoid sending commands faster than 20ms intervals").
    pub const MIN_SPACING_MS: u32 = 20;

    pub(crate) const fn new(clock: C) -> Paced<C> {
        Paced { clock, last: None }
    }

    /// The clock.
    pub fn clock(&self) -> &C {
        &self.clock
    }

    /// Hands the clock back.
    pub fn into_clock(self) -> C {
        self.clock
    }
}

impl<C: Clock> Paced<C> {
    fn remaining(&self, now: u32) -> u32 {
        match self.last {
            None => 0,
            Some(last) => Self::MIN_SPACING_MS.saturating_sub(now.wrapping_sub(last)),
        }
    }
}

impl<C> sealed::Sealed for Paced<C> {}

impl<C: Clock> Pacing for Paced<C> {
    fn wait_ms(&mut self) -> u32 {
        let now = self.clock.now_ms();
        self.remaining(now)
    }

    fn begin(&mut self) -> Result<(), u32> {
        let now = self.clock.now_ms();
        match self.remaining(now) {
            0 => {
                self.last = Some(now);
                Ok(())
            }
            wait => Err(wait),
        }
    }
}
