//! The wire format: command codes, frame decoding and encoding, response layouts, the status
//! byte and the PEC. Nothing here holds state.
//!
//! # Guarantees
//!
//! No function in this module panics, on any input: decoding takes any `&[u8]` and returns a
//! typed [`Command`] or a typed [`DecodeError`]; encoders write fixed-size arrays. The fuzz
//! target `decode` (in `fuzz/`) checks this.

/// A `u8`-backed enum that keeps every byte: its named values, and a catch-all variant
/// (`$other`, documented at the call) holding any other byte; `From` both ways. Used for the
/// command codes here and for the enums of the response layouts (`response`).
macro_rules! byte_enum {
    (
        $(#[$m:meta])* pub enum $name:ident { $($(#[$vm:meta])* $variant:ident = $value:expr,)+ }
        $(#[$om:meta])* $other:ident
    ) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "defmt", derive(defmt::Format))]
        #[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
        pub enum $name {
            $($(#[$vm])* $variant,)+
            $(#[$om])*
            $other(u8),
        }

        impl From<u8> for $name {
            fn from(value: u8) -> Self {
                match value {
                    $($value => $name::$variant,)+
                    other => $name::$other(other),
                }
            }
        }

        impl From<$name> for u8 {
            fn from(value: $name) -> u8 {
                match value {
                    $($name::$variant => $value,)+
                    $name::$other(other) => other,
                }
            }
        }
    };
}

pub mod pec;
pub mod response;
mod status;
mod values;

pub use pec::Pec;
pub use status::Status;
pub use values::{Axis, CentiPercent, Light, LightMode, Percent, WireScale};

use core::fmt;

/// The longest write frame the protocol defines, PEC included.
pub const MAX_FRAME: usize = 4;

/// The longest response the protocol defines (0xEF), PEC excluded.
pub const MAX_RESPONSE: usize = 16;

byte_enum! {
    /// Byte 0 of every write (spec §3, docs/protocol.md §1).
    pub enum Code {
        /// 0x00: the read-pointer no-op Linux sends before a block read (docs/protocol.md §1).
        ReadPointer = 0x00,
        /// 0x10 Turret Rotate.
        TurretRotate = 0x10,
        /// 0x11 Turret Elevate.
        TurretElevate = 0x11,
        /// 0x12 Turret Rotate, 16-bit (**ext**, docs/protocol.md §6).
        TurretRotate16 = 0x12,
        /// 0x13 Turret Elevate, 16-bit (**ext**).
        TurretElevate16 = 0x13,
        /// 0x20 Tracks Move.
        TracksMove = 0x20,
        /// 0x21 Tracks Turn.
        TracksTurn = 0x21,
        /// 0x22 Tracks Move, 16-bit (**ext**).
        TracksMove16 = 0x22,
        /// 0x23 Tracks Turn, 16-bit (**ext**).
        TracksTurn16 = 0x23,
        /// 0x30 Laser Toggle.
        Laser = 0x30,
        /// 0x31 IR Toggle.
        Ir = 0x31,
        /// 0x32 Cannon Fire.
        CannonFire = 0x32,
        /// 0x33 Weapon Arm / Disarm (**ext**, docs/protocol.md §7).
        Arm = 0x33,
        /// 0x40 Front Lights.
        FrontLights = 0x40,
        /// 0x41 Rear Lights.
        RearLights = 0x41,
        /// 0x50 Select the fields of 0xE5 (**ext**, "Dynamic Telemetry").
        TelemetrySelect = 0x50,
        /// 0x60 Option: PEC mandatory (**ext**).
        OptionPecRequired = 0x60,
        /// 0x61 Option: link-loss timeout (**ext**, docs/protocol.md §7).
        OptionLinkTimeout = 0x61,
        /// 0x62 Option: weapon arming required (**ext**, docs/protocol.md §7).
        OptionArmingRequired = 0x62,
        /// 0xE0 Get Battery.
        GetBattery = 0xE0,
        /// 0xE1 Get Position.
        GetPosition = 0xE1,
        /// 0xE2 Get Cannon Status.
        GetCannonStatus = 0xE2,
        /// 0xE3 Get GPS.
        GetGps = 0xE3,
        /// 0xE4 Get GPS, precise (**ext**).
        GetGpsPrecise = 0xE4,
        /// 0xE5 Get Telemetry Set (**ext**).
        GetTelemetry = 0xE5,
        /// 0xEF Get All Sensors.
        GetAllSensors = 0xEF,
        /// 0xF0 Get Status.
        GetStatus = 0xF0,
        /// 0xF1 Get Diagnostics, ASCII (**ext**).
        GetDiagnostics = 0xF1,
        /// 0xF2 Get Version and capabilities (**ext**).
        GetVersion = 0xF2,
        /// 0xF3 Get Counters (**ext**).
        GetCounters = 0xF3,
        /// 0xF4 Get Options (**ext**).
        GetOptions = 0xF4,
        /// 0xFF Emergency Stop.
        EmergencyStop = 0xFF,
    }
    /// A code this protocol does not define; the byte is kept.
    Unknown
}

impl Code {
    /// True for the codes docs/protocol.md §6–7 adds to the spec's (**ext**). Without the `ext`
    /// feature [`decode`] rejects them as unknown codes.
    pub const fn is_extension(self) -> bool {
        // The 16-bit codes, and the extensions with one data byte or none.
        self.pec_always()
            || matches!(
                self,
                Code::Arm
                    | Code::OptionPecRequired
                    | Code::OptionArmingRequired
                    | Code::GetGpsPrecise
                    | Code::GetTelemetry
                    | Code::GetDiagnostics
                    | Code::GetVersion
                    | Code::GetCounters
                    | Code::GetOptions
            )
    }

    /// True for the codes whose writes always carry a PEC (**ext**): those with 16-bit data
    /// (0x12, 0x13, 0x22, 0x23, 0x50, 0x61). A write `[code, lo, hi]` is three bytes, as is a
    /// one-data-byte write with its PEC, and a one-bit error in the code byte must not turn the
    /// one into the other.
    pub const fn pec_always(self) -> bool {
        matches!(
            self,
            Code::TurretRotate16
                | Code::TurretElevate16
                | Code::TracksMove16
                | Code::TracksTurn16
                | Code::TelemetrySelect
                | Code::OptionLinkTimeout
        )
    }
}

/// A query: a code whose write selects what the next read returns (spec §4, docs/protocol.md §6).
///
/// Each variant's discriminant is its code, so [`Query::code`] is a cast and
/// [`Query::from_code`] a range check: no lookup table (on AVR one would take SRAM).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
#[repr(u8)]
pub enum Query {
    /// 0xE0, 5 bytes.
    Battery = 0xE0,
    /// 0xE1, 4 bytes.
    Position = 0xE1,
    /// 0xE2, 1 byte.
    CannonStatus = 0xE2,
    /// 0xE3, 8 bytes.
    Gps = 0xE3,
    /// 0xEF, 16 bytes.
    AllSensors = 0xEF,
    /// 0xF0, 1 byte; selected after reset (docs/protocol.md §1).
    #[default]
    Status = 0xF0,
    /// 0xE4 (**ext**), 15 bytes: see [`response::GpsPrecise`].
    GpsPrecise = 0xE4,
    /// 0xE5 (**ext**), 3 bytes + the selected fields: see [`response::Telemetry`].
    Telemetry = 0xE5,
    /// 0xF1 (**ext**), 32 bytes: the code, then an ASCII summary padded with NUL.
    Diagnostics = 0xF1,
    /// 0xF2 (**ext**), 9 bytes: see [`response::Version`].
    Version = 0xF2,
    /// 0xF3 (**ext**), 27 bytes: see [`response::CountersReport`].
    Counters = 0xF3,
    /// 0xF4 (**ext**), 7 bytes: see [`response::Options`].
    Options = 0xF4,
}

impl Query {
    /// The queries of protocol v1 (spec §4), in code order.
    pub const V1: [Query; 6] = [
        Query::Battery,
        Query::Position,
        Query::CannonStatus,
        Query::Gps,
        Query::AllSensors,
        Query::Status,
    ];

    /// Every query, v1 first, then the extensions.
    pub const ALL: [Query; 12] = [
        Query::Battery,
        Query::Position,
        Query::CannonStatus,
        Query::Gps,
        Query::AllSensors,
        Query::Status,
        Query::GpsPrecise,
        Query::Telemetry,
        Query::Diagnostics,
        Query::Version,
        Query::Counters,
        Query::Options,
    ];

    /// The query a code selects, if it is one.
    pub const fn from_code(code: u8) -> Option<Query> {
        // Two ranges, each a match whose every arm returns the variant equal to `code`: LLVM
        // folds each to `code` itself, where one match over both would become a lookup table
        // (in SRAM on AVR) because of the hole between them.
        match code {
            0xE0..=0xE5 => Some(match code {
                0xE0 => Query::Battery,
                0xE1 => Query::Position,
                0xE2 => Query::CannonStatus,
                0xE3 => Query::Gps,
                0xE4 => Query::GpsPrecise,
                _ => Query::Telemetry,
            }),
            0xEF..=0xF4 => Some(match code {
                0xEF => Query::AllSensors,
                0xF0 => Query::Status,
                0xF1 => Query::Diagnostics,
                0xF2 => Query::Version,
                0xF3 => Query::Counters,
                _ => Query::Options,
            }),
            _ => None,
        }
    }

    /// The query a controller of this build answers for `code`: [`Query::from_code`], and
    /// without the `ext` feature only the queries of protocol v1 ([`Query::V1`]).
    #[inline]
    pub const fn accepted(code: u8) -> Option<Query> {
        if cfg!(feature = "ext") {
            return Query::from_code(code);
        }
        match code {
            0xE0..=0xE3 | 0xEF | 0xF0 => Query::from_code(code),
            _ => None,
        }
    }

    /// Its command code.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// True for the extension queries of docs/protocol.md §6.
    ///
    /// Their responses start with the query's code and come from one buffer the main loop
    /// fills once it has seen the query's write: a master writes the query, then reads (the
    /// driver does); a combined write-then-read sent before the controller saw the query may
    /// return another extension response, which its first byte tells apart, and is retried.
    pub const fn is_extension(self) -> bool {
        matches!(
            self,
            Query::GpsPrecise
                | Query::Telemetry
                | Query::Diagnostics
                | Query::Version
                | Query::Counters
                | Query::Options
        )
    }

    /// Length of its response in bytes, PEC excluded (spec §4). For 0xE5 the length depends
    /// on the selected fields ([`response::TelemetryFields::response_len`]); this is its
    /// maximum.
    pub const fn response_len(self) -> usize {
        match self {
            Query::Battery => response::Battery::LEN,
            Query::Position => response::Position::LEN,
            Query::CannonStatus => 1,
            Query::Gps => response::Gps::LEN,
            Query::AllSensors => response::AllSensors::LEN,
            Query::Status => 1,
            Query::GpsPrecise => response::GpsPrecise::LEN,
            Query::Telemetry => response::TelemetryFields::all().response_len(),
            Query::Diagnostics => response::DIAGNOSTICS_LEN,
            Query::Version => response::Version::LEN,
            Query::Counters => response::CountersReport::LEN,
            Query::Options => response::Options::LEN,
        }
    }
}

/// A controller option (**ext**, docs/protocol.md §6–7), set with 0x60–0x62.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub enum Setting {
    /// 0x60: writes other than queries and `FF 00` need a valid PEC.
    PecRequired(bool),
    /// 0x61: link-loss timeout in ms, 0 = off, else 50…=60000 ([`LinkTimeout`]).
    LinkTimeout(LinkTimeout),
    /// 0x62: the cannon fires and the laser lights only while armed.
    ArmingRequired(bool),
}

/// The link-loss timeout: off, or 50…=60000 ms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LinkTimeout(u16);

impl LinkTimeout {
    /// Off (the default: a v1 master may send a setpoint once and expect it to hold).
    pub const OFF: LinkTimeout = LinkTimeout(0);
    /// The shortest timeout accepted, in ms.
    pub const MIN_MS: u16 = 50;
    /// The longest timeout accepted, in ms.
    pub const MAX_MS: u16 = 60_000;

    /// `Some` for 0 (off) and for 50…=60000 ms.
    pub const fn from_millis(ms: u16) -> Option<LinkTimeout> {
        if ms == 0 || (ms >= Self::MIN_MS && ms <= Self::MAX_MS) {
            Some(LinkTimeout(ms))
        } else {
            None
        }
    }

    /// The timeout in ms, 0 when off.
    pub const fn millis(self) -> u16 {
        self.0
    }
}

#[cfg(feature = "arbitrary")]
impl<'a> arbitrary::Arbitrary<'a> for LinkTimeout {
    fn arbitrary(u: &mut arbitrary::Unstructured<'a>) -> arbitrary::Result<Self> {
        let ms = u.int_in_range(0..=LinkTimeout::MAX_MS)?;
        Ok(LinkTimeout::from_millis(ms).unwrap_or(LinkTimeout::OFF))
    }
}

/// A decoded, checked write. It cannot hold data out of the protocol's range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub enum Command {
    /// `[]`: an address-only probe, as `i2cdetect` sends. No effect.
    Probe,
    /// `[0x00]`: the read-pointer no-op. Keeps the current selection.
    ReadPointer,
    /// A query code: selects the response of the next read.
    Select(Query),
    /// 0x20, 0x21, 0x10, 0x11: the target speed of one axis.
    Speed(Axis, Percent),
    /// 0x30: laser on or off.
    Laser(bool),
    /// 0x31: IR emitter on or off.
    Ir(bool),
    /// 0x32: fire a pulse of this many milliseconds; 0 is a no-op.
    Fire {
        /// Pulse length in ms.
        pulse_ms: u8,
    },
    /// 0x40, 0x41: a light's mode.
    Light(Light, LightMode),
    /// `0xFF 0x00`: set the E-stop latch.
    EmergencyStop,
    /// `0xFF 0x01`: clear the E-stop latch (unless a voltage fault holds it).
    Resume,
    /// 0x22, 0x23, 0x12, 0x13 (**ext**): the target speed of one axis in 0.01 %.
    Speed16(Axis, CentiPercent),
    /// 0x33 (**ext**): arm (`true`) or disarm the weapons.
    Arm(bool),
    /// 0x50 (**ext**): the fields 0xE5 returns.
    SelectTelemetry(response::TelemetryFields),
    /// 0x60–0x62 (**ext**): set an option.
    Set(Setting),
}

impl Command {
    /// True for commands that drive an actuator (those ignored in E-stop, docs/protocol.md §3).
    pub const fn is_actuator(&self) -> bool {
        matches!(
            self,
            Command::Speed(..)
                | Command::Speed16(..)
                | Command::Laser(_)
                | Command::Ir(_)
                | Command::Fire { .. }
                | Command::Light(..)
                | Command::Arm(true)
        )
    }

    /// True for writes that need a valid PEC once the PEC-mandatory option is on: everything
    /// but probes, the read pointer, queries and `FF 00` (a stop must always get through).
    pub const fn needs_pec_when_required(&self) -> bool {
        !matches!(
            self,
            Command::Probe | Command::ReadPointer | Command::Select(_) | Command::EmergencyStop
        )
    }

    /// True when this command's write must carry a PEC ([`Code::pec_always`]): encode it with
    /// [`Encoded::with_pec`].
    pub fn pec_always(&self) -> bool {
        self.encode()
            .as_bytes()
            .first()
            .is_some_and(|&c| Code::from(c).pec_always())
    }

    /// The bytes of this command's write, without PEC (which [`Command::pec_always`] commands
    /// need: add it with [`Encoded::with_pec`]).
    pub fn encode(&self) -> Encoded {
        let (code, data): (u8, Option<u8>) = match *self {
            Command::Probe => return Encoded::default(),
            Command::ReadPointer => (0x00, None),
            Command::Select(q) => (q.code(), None),
            Command::Speed(axis, pct) => {
                let code = match axis {
                    Axis::Move => Code::TracksMove,
                    Axis::Turn => Code::TracksTurn,
                    Axis::Rotate => Code::TurretRotate,
                    Axis::Elevate => Code::TurretElevate,
                };
                (code.into(), Some(pct.to_wire().raw()))
            }
            Command::Laser(on) => (Code::Laser.into(), Some(on as u8)),
            Command::Ir(on) => (Code::Ir.into(), Some(on as u8)),
            Command::Fire { pulse_ms } => (Code::CannonFire.into(), Some(pulse_ms)),
            Command::Light(light, mode) => {
                let code = match light {
                    Light::Front => Code::FrontLights,
                    Light::Rear => Code::RearLights,
                };
                (code.into(), Some(mode.raw()))
            }
            Command::EmergencyStop => (Code::EmergencyStop.into(), Some(0)),
            Command::Resume => (Code::EmergencyStop.into(), Some(1)),
            Command::Speed16(axis, value) => {
                let code = match axis {
                    Axis::Move => Code::TracksMove16,
                    Axis::Turn => Code::TracksTurn16,
                    Axis::Rotate => Code::TurretRotate16,
                    Axis::Elevate => Code::TurretElevate16,
                };
                return Encoded::with16(code.into(), value.get() as u16);
            }
            Command::Arm(on) => (Code::Arm.into(), Some(on as u8)),
            Command::SelectTelemetry(fields) => {
                return Encoded::with16(Code::TelemetrySelect.into(), fields.bits());
            }
            Command::Set(Setting::PecRequired(on)) => {
                (Code::OptionPecRequired.into(), Some(on as u8))
            }
            Command::Set(Setting::ArmingRequired(on)) => {
                (Code::OptionArmingRequired.into(), Some(on as u8))
            }
            Command::Set(Setting::LinkTimeout(t)) => {
                return Encoded::with16(Code::OptionLinkTimeout.into(), t.millis());
            }
        };
        let mut out = Encoded::default();
        out.push(code);
        if let Some(d) = data {
            out.push(d);
        }
        out
    }
}

/// The bytes of one encoded write, at most [`MAX_FRAME`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Encoded {
    buf: [u8; MAX_FRAME],
    len: u8,
}

impl Encoded {
    fn with16(code: u8, value: u16) -> Encoded {
        let mut out = Encoded::default();
        let [lo, hi] = value.to_le_bytes();
        out.push(code);
        out.push(lo);
        out.push(hi);
        out
    }

    fn push(&mut self, b: u8) {
        if let Some(slot) = self.buf.get_mut(self.len as usize) {
            *slot = b;
            self.len += 1;
        }
    }

    /// Appends the PEC of this write to `address` (docs/protocol.md §5).
    pub fn with_pec(mut self, address: u8) -> Encoded {
        let p = pec::of_write(address, self.as_bytes());
        self.push(p);
        self
    }

    /// The bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len as usize]
    }
}

/// A decoded frame: the command and whether a valid PEC byte came with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Frame {
    /// The command.
    pub command: Command,
    /// True when the frame carried a PEC byte that matched.
    pub pec: bool,
}

/// Why a write was rejected (docs/protocol.md §1, §2, §5). Each maps to an [`ErrorCode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum DecodeError {
    /// Byte 0 is no code of this protocol.
    UnknownCode(u8),
    /// The frame's length is wrong for its code.
    WrongLength {
        /// The code.
        code: u8,
        /// The frame's length in bytes.
        len: usize,
    },
    /// The data byte is outside the code's range.
    OutOfRange {
        /// The code.
        code: u8,
        /// The rejected data: the data byte, or the little-endian 16-bit value.
        data: u16,
    },
    /// The write carried no PEC where one is required (**ext**): the PEC-mandatory option is
    /// on, or the code has 16-bit data ([`Code::pec_always`]).
    PecMissing {
        /// The code.
        code: u8,
    },
    /// The PEC byte did not match.
    PecMismatch {
        /// The PEC computed over the frame.
        expected: u8,
        /// The PEC byte received.
        received: u8,
    },
}

impl DecodeError {
    /// The error code reported in byte 14 of 0xEF (docs/protocol.md §4).
    pub const fn code(&self) -> ErrorCode {
        match self {
            DecodeError::UnknownCode(_) => ErrorCode::UnknownCode,
            DecodeError::WrongLength { .. } => ErrorCode::WrongLength,
            DecodeError::OutOfRange { .. } => ErrorCode::OutOfRange,
            DecodeError::PecMismatch { .. } | DecodeError::PecMissing { .. } => {
                ErrorCode::PecMismatch
            }
        }
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::UnknownCode(c) => write!(f, "unknown command code {c:#04x}"),
            DecodeError::WrongLength { code, len } => {
                write!(f, "wrong frame length {len} for code {code:#04x}")
            }
            DecodeError::OutOfRange { code, data } => {
                write!(f, "data {data} out of range for code {code:#04x}")
            }
            DecodeError::PecMissing { code } => {
                write!(f, "PEC required but missing on code {code:#04x}")
            }
            DecodeError::PecMismatch { expected, received } => {
                write!(
                    f,
                    "PEC mismatch: expected {expected:#04x}, received {received:#04x}"
                )
            }
        }
    }
}

impl core::error::Error for DecodeError {}

/// The error codes of docs/protocol.md §4 (0xEF byte 14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u8)]
pub enum ErrorCode {
    /// 0: none since reset.
    #[default]
    None = 0,
    /// 1: unknown command code.
    UnknownCode = 1,
    /// 2: wrong frame length.
    WrongLength = 2,
    /// 3: data out of range.
    OutOfRange = 3,
    /// 4: PEC mismatch.
    PecMismatch = 4,
    /// 5: voltage fault.
    VoltageFault = 5,
    /// 6: I2C timeout.
    I2cTimeout = 6,
    /// 7: watchdog reset.
    WatchdogReset = 7,
}

impl ErrorCode {
    /// The code for a byte, `None` for values docs/protocol.md does not define.
    pub const fn from_raw(raw: u8) -> Option<ErrorCode> {
        Some(match raw {
            0 => ErrorCode::None,
            1 => ErrorCode::UnknownCode,
            2 => ErrorCode::WrongLength,
            3 => ErrorCode::OutOfRange,
            4 => ErrorCode::PecMismatch,
            5 => ErrorCode::VoltageFault,
            6 => ErrorCode::I2cTimeout,
            7 => ErrorCode::WatchdogReset,
            _ => return None,
        })
    }
}

/// Checks the optional PEC byte of a frame whose payload is `bytes[..payload]`.
pub(crate) fn check_pec(address: u8, bytes: &[u8], payload: usize) -> Result<bool, DecodeError> {
    match bytes.get(payload) {
        None => Ok(false),
        Some(&received) => {
            let expected = pec::of_write(address, bytes.get(..payload).unwrap_or(&[]));
            if cfg!(fuzzing) || expected == received {
                Ok(true)
            } else {
                Err(DecodeError::PecMismatch { expected, received })
            }
        }
    }
}

#[cfg(feature = "ext")]
/// The codes whose data is a little-endian `u16`/`i16` (**ext**): `[code, lo, hi, pec]`, the
/// PEC not optional ([`Code::pec_always`]). `None` for every other code.
fn decode16(address: u8, code: u8, bytes: &[u8]) -> Option<Result<Frame, DecodeError>> {
    // 0x12 Rotate, 0x13 Elevate, 0x22 Move, 0x23 Turn; 0x50 telemetry select, 0x61 link timeout.
    let axis = match code {
        0x12 | 0x13 | 0x22 | 0x23 => Some(axis_of(code)),
        0x50 | 0x61 => None,
        _ => return None,
    };
    // Always with their PEC: `[code, lo, hi]` alone would be what a one-bit error in the code
    // byte makes of a PEC-protected one-data-byte write such as `[0x20, 150, pec]`.
    let len = bytes.len();
    let pec = match len {
        3 => Err(DecodeError::PecMissing { code }),
        4 => check_pec(address, bytes, 3),
        _ => Err(DecodeError::WrongLength { code, len }),
    };
    Some(pec.and_then(|pec| {
        let lo = bytes.get(1).copied().unwrap_or(0);
        let hi = bytes.get(2).copied().unwrap_or(0);
        let data = u16::from_le_bytes([lo, hi]);
        let out_of_range = DecodeError::OutOfRange { code, data };
        let command = match axis {
            Some(axis) => CentiPercent::new(data as i16)
                .map(|v| Command::Speed16(axis, v))
                .ok_or(out_of_range)?,
            None if code == 0x50 => response::TelemetryFields::from_bits(data)
                .map(Command::SelectTelemetry)
                .ok_or(out_of_range)?,
            None => LinkTimeout::from_millis(data)
                .map(|t| Command::Set(Setting::LinkTimeout(t)))
                .ok_or(out_of_range)?,
        };
        Ok(Frame { command, pec })
    }))
}

/// The axis of a speed code: bit 0 is Move/Rotate (0) or Turn/Elevate (1), bit 4 the turret
/// (0x1x) or the tracks (0x2x). Arithmetic, not a `match` on the code (a lookup table, which on
/// AVR sits in SRAM).
pub(crate) const fn axis_of(code: u8) -> Axis {
    match (code & 1) | ((code >> 3) & 2) {
        0 => Axis::Move,
        1 => Axis::Turn,
        2 => Axis::Rotate,
        _ => Axis::Elevate,
    }
}

/// PEC framing (docs/protocol.md §5, the spec's "Checksum Byte" future extension) is part of the
/// extensions: without `ext`, a frame with a PEC byte is a frame of the wrong length, and the
/// target serves no PEC byte after a response (`target`).
pub(crate) const PEC_FRAMING: bool = cfg!(feature = "ext");

/// The codes that take exactly one data byte (plus an optional PEC, with `ext`) in this build.
const fn takes_one_byte(code: u8) -> bool {
    // 0x10, 0x11 turret; 0x20, 0x21 tracks; 0x30 laser, 0x31 IR, 0x32 fire; 0x40, 0x41 lights;
    // 0xFF E-stop; with `ext` also 0x33 arm, 0x60 PEC mandatory, 0x62 arming required.
    matches!(
        code,
        0x10 | 0x11 | 0x20 | 0x21 | 0x30..=0x32 | 0x40 | 0x41 | 0xFF
    ) || (cfg!(feature = "ext") && matches!(code, 0x33 | 0x60 | 0x62))
}

/// Decodes one write received at `address` (docs/protocol.md §1–2, §5).
///
/// Without the `ext` feature only protocol v1 decodes: the spec's codes, without PEC framing
/// (a `[cmd, data, pec]` frame is [`DecodeError::WrongLength`]), and the extension codes
/// ([`Code::is_extension`]) are [`DecodeError::UnknownCode`].
///
/// ```
/// use hull_controller::wire::{decode, Axis, Command, Percent};
/// let frame = decode(0x08, &[0x20, 150]).unwrap();
/// assert_eq!(frame.command, Command::Speed(Axis::Move, Percent::new(50).unwrap()));
/// assert!(decode(0x08, &[0x20, 201]).is_err());
/// ```
pub fn decode(address: u8, bytes: &[u8]) -> Result<Frame, DecodeError> {
    // On the code byte itself, not a `Code` (its conversion from `u8` is a 32-way match: about
    // 400 B of flash on AVR).
    let Some((&code, rest)) = bytes.split_first() else {
        return Ok(Frame {
            command: Command::Probe,
            pec: false,
        });
    };
    let len = bytes.len();
    let wrong_length = DecodeError::WrongLength { code, len };
    if code == 0x00 {
        // The read pointer.
        return if len == 1 {
            Ok(Frame {
                command: Command::ReadPointer,
                pec: false,
            })
        } else {
            Err(wrong_length)
        };
    }
    if let Some(query) = Query::accepted(code) {
        // [q], [q, x] (x ignored, or a PEC: indistinguishable), [q, x, pec] (`ext`).
        let pec = match len {
            1 | 2 => false,
            3 if PEC_FRAMING => check_pec(address, bytes, 2)?,
            _ => return Err(wrong_length),
        };
        return Ok(Frame {
            command: Command::Select(query),
            pec,
        });
    }
    #[cfg(feature = "ext")]
    if let Some(result) = decode16(address, code, bytes) {
        return result;
    }
    // Protocol v1 only: the extension codes are as unknown as any other.
    if !takes_one_byte(code) {
        return Err(DecodeError::UnknownCode(code));
    }
    // Every other known code takes exactly one data byte, plus an optional PEC (`ext`).
    let pec = match len {
        2 => false,
        3 if PEC_FRAMING => check_pec(address, bytes, 2)?,
        _ => return Err(wrong_length),
    };
    let data = rest.first().copied().unwrap_or(0);
    let out_of_range = DecodeError::OutOfRange {
        code,
        data: data as u16,
    };
    let switch = |f: fn(bool) -> Command| match data {
        0 => Ok(f(false)),
        1 => Ok(f(true)),
        _ => Err(out_of_range),
    };
    let command = match code {
        0x10 | 0x11 | 0x20 | 0x21 => WireScale::new(data)
            .map(|w| Command::Speed(axis_of(code), w.to_percent()))
            .ok_or(out_of_range)?,
        0x30 => switch(Command::Laser)?,
        0x31 => switch(Command::Ir)?,
        0x32 => Command::Fire { pulse_ms: data },
        0x40 | 0x41 => LightMode::from_raw(data)
            .map(|m| Command::Light(light_of(code), m))
            .ok_or(out_of_range)?,
        0xFF => match data {
            0 => Command::EmergencyStop,
            1 => Command::Resume,
            _ => return Err(out_of_range),
        },
        #[cfg(feature = "ext")]
        0x33 => switch(Command::Arm)?,
        #[cfg(feature = "ext")]
        0x60 => switch(|on| Command::Set(Setting::PecRequired(on)))?,
        #[cfg(feature = "ext")]
        0x62 => switch(|on| Command::Set(Setting::ArmingRequired(on)))?,
        // `takes_one_byte` let no other code through.
        _ => return Err(DecodeError::UnknownCode(code)),
    };
    Ok(Frame { command, pec })
}

/// Checks a protocol-v1 write as [`decode`] does without the `ext` feature, but leaves it as its
/// code and data byte: the controller of such a build obeys those directly, with no
/// [`Command`] built and matched again (flash on AVR). `bytes` are the bytes kept of a write of
/// `len` bytes (all of them when `len` ≤ [`MAX_FRAME`]; at least the first otherwise; a
/// [`crate::target::RawFrame`]'s length, which saturates at 255).
///
/// `Err` exactly when [`decode`] fails on the write (for an over-long one: as
/// [`crate::target::RawFrame::decode`] does), with the same error and its
/// [`DecodeError::code`] (a constant where the error is made: no lookup table). `Ok((code, data))` otherwise,
/// with `data` 0 for a write without a data byte; the empty write (a probe) is `Ok((0, 0))`, as
/// the read pointer `[0x00]` is. [`v1_command`] is the command [`decode`] makes of it.
#[cfg(not(feature = "ext"))]
pub(crate) fn check_v1(bytes: &[u8], len: u8) -> Result<(u8, u8), (ErrorCode, DecodeError)> {
    let code = bytes.first().copied().unwrap_or(0);
    let data = bytes.get(1).copied().unwrap_or(0);
    let wrong_length = Err((
        ErrorCode::WrongLength,
        DecodeError::WrongLength {
            code,
            len: len as usize,
        },
    ));
    // The largest data byte the code takes (255: any; a query's is ignored or its PEC). Ranges
    // shared by the codes: one compare for all of them below.
    let max = match code {
        // The read pointer (or the probe): no data, no PEC.
        0x00 => {
            return if len <= 1 { Ok((0, 0)) } else { wrong_length };
        }
        // The queries of protocol v1 ([`Query::accepted`]): [q], [q, x] (x ignored, or a PEC:
        // indistinguishable), [q, x, pec]; and the fire pulse, any length.
        0xE0..=0xE3 | 0xEF | 0xF0 | 0x32 => u8::MAX,
        0xFF => 1,
        // The pairs 0x10/0x11, 0x20/0x21 (the axes: 200), 0x30/0x31 (1), 0x40/0x41 (2): worked
        // out from the high nibble (no compare a code, and no lookup table in SRAM).
        _ if code.wrapping_sub(0x10) & 0xCE == 0 => {
            let pair = code.wrapping_sub(0x10) >> 4;
            if pair < 2 {
                200
            } else {
                pair - 1
            }
        }
        _ => return Err((ErrorCode::UnknownCode, DecodeError::UnknownCode(code))),
    };
    // Queries (0xE0..=0xFE here) take their code alone, everything else a data byte; no PEC
    // byte in protocol v1 (PEC framing is an extension).
    let min_len = if code.wrapping_add(1) > 0xE0 { 1 } else { 2 };
    if len > 2 || len < min_len {
        return wrong_length;
    }
    if data > max {
        return Err((
            ErrorCode::OutOfRange,
            DecodeError::OutOfRange {
                code,
                data: data as u16,
            },
        ));
    }
    Ok((code, data))
}

/// The command [`decode`] makes of a write [`check_v1`] accepted as `(code, data)`; `probe`
/// for the empty write.
#[cfg(not(feature = "ext"))]
pub(crate) fn v1_command(code: u8, data: u8, probe: bool) -> Command {
    let on = data != 0;
    match code {
        0x00 if probe => Command::Probe,
        0x00 => Command::ReadPointer,
        0x10 | 0x11 | 0x20 | 0x21 => match WireScale::new(data) {
            Some(w) => Command::Speed(axis_of(code), w.to_percent()),
            None => Command::Probe,
        },
        0x30 => Command::Laser(on),
        0x31 => Command::Ir(on),
        0x32 => Command::Fire { pulse_ms: data },
        0x40 | 0x41 => match LightMode::from_raw(data) {
            Some(m) => Command::Light(light_of(code), m),
            None => Command::Probe,
        },
        0xFF if on => Command::Resume,
        0xFF => Command::EmergencyStop,
        _ => match Query::accepted(code) {
            Some(q) => Command::Select(q),
            None => Command::Probe,
        },
    }
}

/// The light of a light code: bit 0 is front (0) or rear (1).
pub(crate) const fn light_of(code: u8) -> Light {
    if code & 1 == 0 {
        Light::Front
    } else {
        Light::Rear
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: u8 = 0x08;

    #[track_caller]
    fn ok(bytes: &[u8], command: Command) {
        assert_eq!(
            decode(A, bytes).map(|f| f.command),
            Ok(command),
            "{bytes:02x?}"
        );
    }

    #[track_caller]
    fn err(bytes: &[u8], e: DecodeError) {
        assert_eq!(decode(A, bytes), Err(e), "{bytes:02x?}");
    }

    fn pct(v: i8) -> Percent {
        Percent::new(v).unwrap()
    }

    #[test]
    fn spec_examples() {
        ok(&[0x20, 150], Command::Speed(Axis::Move, pct(50)));
        ok(&[0x21, 100], Command::Speed(Axis::Turn, pct(0)));
        ok(&[0x40, 1], Command::Light(Light::Front, LightMode::On));
        ok(&[0x32, 128], Command::Fire { pulse_ms: 128 });
        ok(&[0xE0], Command::Select(Query::Battery));
        ok(&[0xFF, 0], Command::EmergencyStop);
        ok(&[0xFF, 1], Command::Resume);
    }

    #[test]
    fn every_code() {
        ok(&[0x10, 0], Command::Speed(Axis::Rotate, pct(-100)));
        ok(&[0x11, 200], Command::Speed(Axis::Elevate, pct(100)));
        ok(&[0x30, 1], Command::Laser(true));
        ok(&[0x31, 0], Command::Ir(false));
        ok(&[0x41, 2], Command::Light(Light::Rear, LightMode::Blink));
        ok(&[0x32, 0], Command::Fire { pulse_ms: 0 });
        ok(&[0x32, 255], Command::Fire { pulse_ms: 255 });
        for q in Query::ALL {
            if cfg!(feature = "ext") || !q.is_extension() {
                ok(&[q.code()], Command::Select(q));
                ok(&[q.code(), 0x5A], Command::Select(q));
            } else {
                err(&[q.code()], DecodeError::UnknownCode(q.code()));
            }
        }
    }

    /// The wire types are complete in either build: every query's code maps back to it, and
    /// no other byte is a query.
    #[test]
    fn every_query_has_its_own_code() {
        for b in 0..=u8::MAX {
            let q = Query::ALL.into_iter().find(|q| q.code() == b);
            assert_eq!(Query::from_code(b), q, "{b:#04x}");
        }
    }

    /// The PEC rules of commands, in either build: only the 16-bit writes, 0x50 and 0x61
    /// always carry a PEC; with PEC mandatory, every write but a probe, the read pointer, a
    /// query and `FF 00` needs one.
    #[test]
    fn pec_rules_of_commands() {
        let p = Percent::new(5).unwrap();
        let cp = CentiPercent::new(-500).unwrap();
        let timeout = LinkTimeout::from_millis(500).unwrap();
        let fields = response::TelemetryFields::STATUS;
        // (command, pec_always, needs_pec_when_required)
        let rules = [
            (Command::Probe, false, false),
            (Command::ReadPointer, false, false),
            (Command::Select(Query::Status), false, false),
            (Command::Select(Query::Telemetry), false, false),
            (Command::EmergencyStop, false, false),
            (Command::Resume, false, true),
            (Command::Speed(Axis::Move, p), false, true),
            (Command::Laser(true), false, true),
            (Command::Ir(false), false, true),
            (Command::Fire { pulse_ms: 20 }, false, true),
            (Command::Light(Light::Rear, LightMode::Blink), false, true),
            (Command::Arm(true), false, true),
            (Command::Set(Setting::PecRequired(true)), false, true),
            (Command::Set(Setting::ArmingRequired(false)), false, true),
            (Command::Speed16(Axis::Elevate, cp), true, true),
            (Command::SelectTelemetry(fields), true, true),
            (Command::Set(Setting::LinkTimeout(timeout)), true, true),
        ];
        for (c, always, when_required) in rules {
            assert_eq!(c.pec_always(), always, "{c:?}");
            assert_eq!(c.needs_pec_when_required(), when_required, "{c:?}");
        }
    }

    #[test]
    #[cfg(not(feature = "ext"))]
    fn without_ext_every_extension_code_is_unknown() {
        let mut n = 0;
        for c in 0..=u8::MAX {
            if Code::from(c).is_extension() {
                n += 1;
                for bytes in [&[c][..], &[c, 1], &[c, 1, 0], &[c, 0x10, 0x27, 0]] {
                    err(bytes, DecodeError::UnknownCode(c));
                }
                assert_eq!(Query::accepted(c), None);
            }
        }
        assert_eq!(n, 15);
        // PEC framing is an extension too (docs/protocol.md §5): without `ext` a v1 write with its
        // PEC is a write of the wrong length, a query's too.
        let p = pec::of_write(A, &[0x20, 150]);
        err(
            &[0x20, 150, p],
            DecodeError::WrongLength { code: 0x20, len: 3 },
        );
        let q = pec::of_write(A, &[0xE0, 0]);
        err(
            &[0xE0, 0, q],
            DecodeError::WrongLength { code: 0xE0, len: 3 },
        );
    }

    #[test]
    fn probe_and_read_pointer() {
        ok(&[], Command::Probe);
        ok(&[0x00], Command::ReadPointer);
        err(&[0x00, 0x00], DecodeError::WrongLength { code: 0, len: 2 });
    }

    #[test]
    fn out_of_range_is_rejected_not_clamped() {
        err(
            &[0x20, 201],
            DecodeError::OutOfRange {
                code: 0x20,
                data: 201,
            },
        );
        err(
            &[0x11, 255],
            DecodeError::OutOfRange {
                code: 0x11,
                data: 255,
            },
        );
        err(
            &[0x30, 2],
            DecodeError::OutOfRange {
                code: 0x30,
                data: 2,
            },
        );
        err(
            &[0x41, 3],
            DecodeError::OutOfRange {
                code: 0x41,
                data: 3,
            },
        );
        err(
            &[0xFF, 2],
            DecodeError::OutOfRange {
                code: 0xFF,
                data: 2,
            },
        );
    }

    #[test]
    fn wrong_lengths() {
        err(&[0x20], DecodeError::WrongLength { code: 0x20, len: 1 });
        err(
            &[0x20, 1, 2, 3],
            DecodeError::WrongLength { code: 0x20, len: 4 },
        );
        err(&[0xFF], DecodeError::WrongLength { code: 0xFF, len: 1 });
        err(
            &[0xE0, 1, 2, 3],
            DecodeError::WrongLength { code: 0xE0, len: 4 },
        );
    }

    #[test]
    fn unknown_codes() {
        err(&[0x14, 0], DecodeError::UnknownCode(0x14));
        err(&[0x99], DecodeError::UnknownCode(0x99));
    }

    #[test]
    #[cfg(all(feature = "ext", not(fuzzing)))]
    fn pec_frames() {
        let p = pec::of_write(A, &[0x20, 150]);
        assert_eq!(
            decode(A, &[0x20, 150, p]),
            Ok(Frame {
                command: Command::Speed(Axis::Move, pct(50)),
                pec: true
            })
        );
        err(
            &[0x20, 150, p ^ 1],
            DecodeError::PecMismatch {
                expected: p,
                received: p ^ 1,
            },
        );
        let q = pec::of_write(A, &[0xE0, 0]);
        assert_eq!(decode(A, &[0xE0, 0, q]).map(|f| f.pec), Ok(true));
    }

    #[test]
    fn encode_round_trips() {
        let cmds = [
            Command::ReadPointer,
            Command::Select(Query::Gps),
            Command::Speed(Axis::Turn, pct(-37)),
            Command::Laser(true),
            Command::Fire { pulse_ms: 9 },
            Command::Light(Light::Rear, LightMode::Blink),
            Command::EmergencyStop,
            Command::Resume,
            Command::Probe,
        ];
        for c in cmds {
            assert_eq!(decode(A, c.encode().as_bytes()).unwrap().command, c);
            let with = c.encode().with_pec(A);
            if cfg!(feature = "ext") && c != Command::Probe && c != Command::ReadPointer {
                let f = decode(A, with.as_bytes()).unwrap();
                assert_eq!(f.command, c);
            }
        }
    }

    #[test]
    #[cfg(all(feature = "ext", not(fuzzing)))]
    fn sixteen_bit_writes_always_carry_their_pec() {
        let bytes = [0x22, 0x88, 0x13];
        err(&bytes, DecodeError::PecMissing { code: 0x22 });
        let p = pec::of_write(A, &bytes);
        assert_eq!(
            decode(A, &[0x22, 0x88, 0x13, p]),
            Ok(Frame {
                command: Command::Speed16(Axis::Move, CentiPercent::new(5000).unwrap()),
                pec: true
            })
        );
        err(
            &[0x22, 0x88, 0x13, p ^ 0x80],
            DecodeError::PecMismatch {
                expected: p,
                received: p ^ 0x80,
            },
        );
        // A one-bit error turning [0x20, 150, pec] into a 16-bit code is rejected.
        let q = pec::of_write(A, &[0x20, 150]);
        assert!(decode(A, &[0x22, 150, q]).is_err());
        let c = Command::Set(Setting::LinkTimeout(LinkTimeout::from_millis(500).unwrap()));
        assert!(c.pec_always());
        assert!(!Command::Laser(true).pec_always());
        assert_eq!(
            decode(A, c.encode().with_pec(A).as_bytes())
                .unwrap()
                .command,
            c
        );
    }

    #[test]
    fn unknown_exactly_for_the_codes_code_does_not_know() {
        // `decode` matches on the raw byte; `Code` is the reference for which bytes are codes.
        for c in 0..=u8::MAX {
            let known = match Code::from(c) {
                Code::Unknown(_) => false,
                k => cfg!(feature = "ext") || !k.is_extension(),
            };
            for bytes in [&[c][..], &[c, 1], &[c, 1, 0], &[c, 0x10, 0x27, 0]] {
                let unknown = decode(A, bytes) == Err(DecodeError::UnknownCode(c));
                assert_eq!(unknown, !known, "{bytes:02x?}");
            }
        }
    }

    /// `check_v1` and `v1_command` against `decode` (through `RawFrame::decode`, which
    /// handles over-long writes): the same command or the same error, on every write of up to
    /// two bytes, every three-byte write with its PEC right and wrong, and longer ones.
    #[test]
    #[cfg(not(feature = "ext"))]
    fn check_v1_agrees_with_decode() {
        use crate::target::RawFrame;
        #[track_caller]
        fn same(bytes: &[u8]) {
            let raw = RawFrame::new(bytes);
            let checked = check_v1(raw.kept(), raw.len() as u8);
            if let Err((code, e)) = checked {
                assert_eq!(code, e.code(), "{bytes:02x?}");
            }
            let fused = checked
                .map(|(code, data)| v1_command(code, data, bytes.is_empty()))
                .map_err(|(_, e)| e);
            let reference = raw.decode(A).map(|f| f.command);
            assert_eq!(fused, reference, "{bytes:02x?}");
        }
        same(&[]);
        for code in 0..=u8::MAX {
            same(&[code]);
            for data in 0..=u8::MAX {
                same(&[code, data]);
                let p = pec::of_write(A, &[code, data]);
                for last in [p, p ^ 1, p ^ 0x80, 0] {
                    same(&[code, data, last]);
                }
            }
            for data in [0, 1, 2, 3, 100, 200, 201, 255] {
                let p = pec::of_write(A, &[code, data, 0]);
                same(&[code, data, 0, p]);
                same(&[code, data, 0, p, 0]);
                same(&[code, data, 0, p, 0, 1]);
                same(&[code; 255]);
                same(&[code; 300]);
            }
        }
    }

    #[test]
    fn codes_keep_unknown_values() {
        for b in 0..=255u8 {
            assert_eq!(u8::from(Code::from(b)), b);
        }
        assert_eq!(Code::from(0x77), Code::Unknown(0x77));
    }

    /// Exactly the codes docs/protocol.md §6–7 adds are extensions, in either build.
    #[test]
    fn extension_codes_are_exactly_protocol_md_s() {
        let codes: std::vec::Vec<u8> = (0..=u8::MAX)
            .filter(|&c| Code::from(c).is_extension())
            .collect();
        assert_eq!(
            codes,
            [
                0x12, 0x13, 0x22, 0x23, 0x33, 0x50, 0x60, 0x61, 0x62, 0xE4, 0xE5, 0xF1, 0xF2, 0xF3,
                0xF4
            ]
        );
        let queries: std::vec::Vec<u8> = Query::ALL
            .iter()
            .filter(|q| q.is_extension())
            .map(|q| q.code())
            .collect();
        assert_eq!(queries, [0xE4, 0xE5, 0xF1, 0xF2, 0xF3, 0xF4]);
        for q in Query::ALL {
            assert_eq!(
                q.is_extension(),
                Code::from(q.code()).is_extension(),
                "{q:?}"
            );
        }
    }

    #[test]
    fn error_codes_from_raw() {
        for raw in 0..=u8::MAX {
            match ErrorCode::from_raw(raw) {
                Some(e) => assert_eq!(e as u8, raw),
                None => assert!(raw > 7, "{raw}"),
            }
        }
        assert_eq!(ErrorCode::from_raw(4), Some(ErrorCode::PecMismatch));
    }

    #[test]
    fn decode_errors_print() {
        use std::string::ToString;
        assert_eq!(
            DecodeError::UnknownCode(0x77).to_string(),
            "unknown command code 0x77"
        );
        assert_eq!(
            DecodeError::OutOfRange {
                code: 0x20,
                data: 201
            }
            .to_string(),
            "data 201 out of range for code 0x20"
        );
        assert_eq!(
            DecodeError::PecMismatch {
                expected: 0x0A,
                received: 0xB0
            }
            .to_string(),
            "PEC mismatch: expected 0x0a, received 0xb0"
        );
    }
}

/// The hand-written `Arbitrary` impls, which the fuzz targets build their inputs from: every
/// value they make is valid, and every valid value can be made.
#[cfg(all(test, feature = "arbitrary"))]
mod arbitrary_inputs {
    use super::response::TelemetryFields;
    use super::*;
    use arbitrary::{Arbitrary, Unstructured};
    use std::collections::BTreeSet;

    /// `T` made from every 1-byte (`wide` false) or 2-byte input.
    fn every<T: for<'a> Arbitrary<'a>>(wide: bool) -> impl Iterator<Item = T> {
        let n: u32 = if wide { 1 << 16 } else { 1 << 8 };
        (0..n).map(move |i| {
            let bytes = (i as u16).to_be_bytes();
            let input = if wide { &bytes[..] } else { &bytes[1..] };
            T::arbitrary(&mut Unstructured::new(input)).unwrap()
        })
    }

    #[test]
    fn percent_covers_its_range() {
        let seen: BTreeSet<i8> = every::<Percent>(false).map(|p| p.get()).collect();
        assert_eq!(seen, (-100..=100).collect());
    }

    #[test]
    fn centi_percent_covers_its_range() {
        let seen: BTreeSet<i16> = every::<CentiPercent>(true).map(|p| p.get()).collect();
        assert_eq!(seen, (-10_000..=10_000).collect());
    }

    #[test]
    fn link_timeout_covers_off_and_its_range() {
        let seen: BTreeSet<u16> = every::<LinkTimeout>(true).map(|t| t.millis()).collect();
        let valid: BTreeSet<u16> = core::iter::once(0)
            .chain(LinkTimeout::MIN_MS..=LinkTimeout::MAX_MS)
            .collect();
        assert_eq!(seen, valid);
    }

    #[test]
    fn telemetry_fields_cover_every_defined_set() {
        let seen: BTreeSet<u16> = every::<TelemetryFields>(true).map(|f| f.bits()).collect();
        assert_eq!(seen, (0..=TelemetryFields::all().bits()).collect());
    }
}
