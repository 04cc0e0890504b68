//! The command table: every code of the protocol, once, and what derives from it: [`Code`]
//! (byte 0 of every write), [`Query`] (the codes whose write selects what the next read
//! returns), the table itself as data ([`Code::TABLE`], one [`CodeInfo`] per code), the decoder's
//! code sets and the [`Command`] each code's data makes ([`decode`](super::decode)), and
//! [`Command::encode`].
//!
//! Adding a command is one row in `command_table!` below: its code, name, v1 or extension, the
//! type of its data ([`WireValue`]: the range and the encoding) and the [`Command`] it makes.
//! The decoder, the encoder, the PEC rule and [`Code::TABLE`] follow from the row. A command of
//! a new kind is a new [`Command`] variant too, and the compiler then names each place that
//! must decide about it (the controller's dispatch, [`Command::is_actuator`],
//! [`Command::needs_pec_when_required`]); the tests check docs/protocol.md's and the README's
//! tables against the rows. Protocol v1 is the spec's fixed set: a new command is an extension,
//! and the fused v1 paths (`check_v1`, the controller's `obey_v1`), checked against the table
//! on every write by the tests, do not change.

use super::{
    response, Axis, CentiPercent, Command, Encoded, Light, LightMode, LinkTimeout, Percent,
    Setting, WireScale, PEC_FRAMING,
};

/// What a code's write is (docs/protocol.md §1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CodeKind {
    /// The read pointer `[0x00]`: no data, no effect.
    Pointer,
    /// An actuator or system command, or an option: data follows the code.
    Command,
    /// A query: selects the response of the next read; a second byte is ignored.
    Query,
}

/// The data a code's write carries after the code (docs/protocol.md §1–2, §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CodeData {
    /// None (a query's optional second byte is ignored).
    None,
    /// One byte, 0…=`max`; above is rejected (error 3), never clamped.
    Byte {
        /// The largest value accepted.
        max: u8,
    },
    /// A little-endian 16-bit value, checked by its type ([`super::CentiPercent`],
    /// [`response::TelemetryFields`], [`super::LinkTimeout`]).
    Word,
}

/// Whether a code's write carries an SMBus PEC byte after its data (docs/protocol.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PecRule {
    /// Never (the read pointer).
    Never,
    /// Optional (**ext**: PEC framing is an extension; protocol v1 writes carry none).
    Optional,
    /// Always (**ext**): the 16-bit writes, which a one-bit error in the code byte must not make
    /// of a one-data-byte write with its PEC ([`Code::pec_always`]).
    Always,
}

/// One row of the command table ([`Code::TABLE`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CodeInfo {
    /// The code, byte 0 of the write.
    pub code: u8,
    /// Its name, as docs/protocol.md gives it.
    pub name: &'static str,
    /// Query or command.
    pub kind: CodeKind,
    /// The data after the code.
    pub data: CodeData,
    /// The PEC rule.
    pub pec: PecRule,
    /// A query's response length in bytes, PEC excluded (the most, for 0xE5); `None` for the
    /// others.
    pub response_len: Option<usize>,
    /// An extension (**ext**, docs/protocol.md §6–7): without the `ext` feature the controller
    /// treats the code as unknown.
    pub extension: bool,
}

impl CodeData {
    /// True for data after the code: one byte or a word.
    const fn has_data(self) -> bool {
        !matches!(self, CodeData::None)
    }
}

impl CodeInfo {
    /// A row of the table, its PEC rule worked out: none on the read pointer, always on 16-bit
    /// data (a one-bit error in the code byte must not make `[code, lo, hi]` of a one-data-byte
    /// write with its PEC), optional on the others (docs/protocol.md §5).
    const fn row(
        code: u8,
        name: &'static str,
        kind: CodeKind,
        data: CodeData,
        response_len: Option<usize>,
        extension: bool,
    ) -> CodeInfo {
        let pec = match (kind, data) {
            (CodeKind::Pointer, _) => PecRule::Never,
            (_, CodeData::Word) => PecRule::Always,
            _ => PecRule::Optional,
        };
        CodeInfo {
            code,
            name,
            kind,
            data,
            pec,
            response_len,
            extension,
        }
    }

    /// The lengths of its write without the PEC byte: (shortest, longest). A query takes its
    /// code alone or with one ignored byte.
    pub const fn lengths(&self) -> (usize, usize) {
        match (self.kind, self.data) {
            (CodeKind::Query, _) => (1, 2),
            (_, CodeData::None) => (1, 1),
            (_, CodeData::Byte { .. }) => (2, 2),
            (_, CodeData::Word) => (3, 3),
        }
    }

    /// True when a controller of this build decodes the code: every code with the `ext`
    /// feature, the protocol v1 ones without.
    pub const fn in_this_build(&self) -> bool {
        PEC_FRAMING || !self.extension
    }
}

/// A value a command's write carries after its code. The type a row of the command table names
/// gives the row its data ([`CodeData`]), its range check and its encoding: the decoder, the
/// encoder and [`Code::TABLE`] all take them from here.
pub(crate) trait WireValue: Sized + Copy {
    /// One data byte up to a largest value, or a little-endian 16-bit word.
    const DATA: CodeData;
    /// The value of the data `raw` (the byte, or the word); `None` when out of range.
    fn from_wire(raw: u16) -> Option<Self>;
    /// The data of this value.
    fn to_wire(self) -> u16;
}

impl WireValue for bool {
    const DATA: CodeData = CodeData::Byte { max: 1 };
    fn from_wire(raw: u16) -> Option<bool> {
        if raw > 1 {
            None
        } else {
            Some(raw != 0)
        }
    }
    fn to_wire(self) -> u16 {
        self as u16
    }
}

impl WireValue for u8 {
    const DATA: CodeData = CodeData::Byte { max: u8::MAX };
    fn from_wire(raw: u16) -> Option<u8> {
        u8::try_from(raw).ok()
    }
    fn to_wire(self) -> u16 {
        self as u16
    }
}

/// On the wire as [`WireScale`], 0…=200.
impl WireValue for Percent {
    const DATA: CodeData = CodeData::Byte { max: 200 };
    fn from_wire(raw: u16) -> Option<Percent> {
        let raw = u8::try_from(raw).ok()?;
        WireScale::new(raw).map(WireScale::to_percent)
    }
    fn to_wire(self) -> u16 {
        // The inherent `Percent::to_wire`: the 0–200 scale.
        Percent::to_wire(self).raw() as u16
    }
}

impl WireValue for LightMode {
    const DATA: CodeData = CodeData::Byte { max: 2 };
    fn from_wire(raw: u16) -> Option<LightMode> {
        LightMode::from_raw(u8::try_from(raw).ok()?)
    }
    fn to_wire(self) -> u16 {
        self.raw() as u16
    }
}

/// On the wire as an `i16`.
impl WireValue for CentiPercent {
    const DATA: CodeData = CodeData::Word;
    fn from_wire(raw: u16) -> Option<CentiPercent> {
        CentiPercent::new(raw as i16)
    }
    fn to_wire(self) -> u16 {
        self.get() as u16
    }
}

impl WireValue for response::TelemetryFields {
    const DATA: CodeData = CodeData::Word;
    fn from_wire(raw: u16) -> Option<Self> {
        Self::from_bits(raw)
    }
    fn to_wire(self) -> u16 {
        self.bits()
    }
}

impl WireValue for LinkTimeout {
    const DATA: CodeData = CodeData::Word;
    fn from_wire(raw: u16) -> Option<LinkTimeout> {
        LinkTimeout::from_millis(raw)
    }
    fn to_wire(self) -> u16 {
        self.millis()
    }
}

/// The command table and everything derived from it. A row is `code Variant "Name": v1 | ext`,
/// then what the write carries:
///
/// - nothing: the read pointer;
/// - `(v: Type) => Command::Variant(.., v, ..)`: a value of that [`WireValue`] type, and the
///   [`Command`] it makes, written so that it is both the decoder's expression and the encoder's
///   pattern;
/// - `[Command::A, Command::B]`: data 0 makes `A`, 1 makes `B`;
/// - `=> QueryVariant(response length)`: a query.
macro_rules! command_table {
    (@ext v1) => { false };
    (@ext ext) => { true };
    (@len) => { None };
    (@len $len:expr) => { Some($len) };
    (@kind) => { CodeKind::Pointer };
    (@kind query $query:ident) => { CodeKind::Query };
    (@kind $($command:tt)+) => { CodeKind::Command };
    (@data) => { CodeData::None };
    (@data query $query:ident) => { CodeData::None };
    (@data value $ty:ty) => { <$ty as WireValue>::DATA };
    (@data either $($a:tt)+) => { <bool as WireValue>::DATA };
    (@command $byte:ident $word:ident;) => { None };
    (@command $byte:ident $word:ident; value ($v:ident: $ty:ty) $c:ident $args:tt) => {
        match <$ty as WireValue>::from_wire(match <$ty as WireValue>::DATA {
            CodeData::Word => $word,
            _ => $byte as u16,
        }) {
            Some($v) => Some(Command::$c $args),
            None => None,
        }
    };
    (@command $byte:ident $word:ident; either $a:ident $b:ident) => {
        match $byte {
            0 => Some(Command::$a),
            1 => Some(Command::$b),
            _ => None,
        }
    };
    (
        $(
            $(#[$m:meta])*
            $code:literal $variant:ident $name:literal: $since:ident
                $(($v:ident: $ty:ty) => Command::$c:ident $args:tt)?
                $([Command::$a:ident, Command::$b:ident])?
                $(=> $(#[$qm:meta])* $query:ident($len:expr))?;
        )+
    ) => {
        byte_enum! {
            /// Byte 0 of every write (spec §3, docs/protocol.md §1): one variant per row of the
            /// command table ([`Code::TABLE`]).
            pub enum Code {
                $($(#[$m])* $variant = $code,)+
            }
            /// A code this protocol does not define; the byte is kept.
            Unknown
        }

        impl Code {
            /// The command table: one row per code, in code order.
            pub const TABLE: &'static [CodeInfo] = &[$(CodeInfo::row(
                $code,
                $name,
                command_table!(@kind $(value $v)? $(either $a)? $(query $query)?),
                command_table!(@data $(value $ty)? $(either $a)? $(query $query)?),
                command_table!(@len $($len)?),
                command_table!(@ext $since),
            ),)+];

            /// Its row of [`Code::TABLE`]; `None` for an unknown code. A search of the table:
            /// for host tools and tests (on AVR a table read at run time is copied to SRAM).
            pub const fn info(self) -> Option<&'static CodeInfo> {
                let code = match self {
                    $(Code::$variant => $code,)+
                    Code::Unknown(_) => return None,
                };
                let mut i = 0;
                while i < Code::TABLE.len() {
                    if Code::TABLE[i].code == code {
                        return Some(&Code::TABLE[i]);
                    }
                    i += 1;
                }
                None
            }

            /// Its name, as docs/protocol.md gives it; `None` for an unknown code.
            pub const fn name(self) -> Option<&'static str> {
                match self {
                    $(Code::$variant => Some($name),)+
                    Code::Unknown(_) => None,
                }
            }

            /// True for the codes docs/protocol.md §6–7 adds to the spec's (**ext**). Without the
            /// `ext` feature [`decode`](super::decode) rejects them as unknown codes.
            pub const fn is_extension(self) -> bool {
                match self {
                    $(Code::$variant => command_table!(@ext $since),)+
                    Code::Unknown(_) => false,
                }
            }

            /// True for the codes whose writes always carry a PEC (**ext**): those with 16-bit
            /// data (0x12, 0x13, 0x22, 0x23, 0x50, 0x61). A write `[code, lo, hi]` is three
            /// bytes, as is a one-data-byte write with its PEC, and a one-bit error in the code
            /// byte must not turn the one into the other.
            pub const fn pec_always(self) -> bool {
                match self {
                    $(Code::$variant => matches!(
                        command_table!(@data $(value $ty)? $(either $a)? $(query $query)?),
                        CodeData::Word
                    ),)+
                    Code::Unknown(_) => false,
                }
            }
        }

        /// Whether a write of `code`, a code with data, takes a word (`Some(true)`) or one byte
        /// (`Some(false)`) in this build, by its row; `None` for every other code.
        pub(super) fn takes_word(code: u8) -> Option<bool> {
            match code {
                $($code if const {
                    (PEC_FRAMING || !command_table!(@ext $since))
                        && command_table!(@data $(value $ty)? $(either $a)? $(query $query)?)
                            .has_data()
                } => Some(matches!(
                    command_table!(@data $(value $ty)? $(either $a)? $(query $query)?),
                    CodeData::Word
                )),)+
                _ => None,
            }
        }

        /// The command a write of `code`, a code with data, makes of its data (the byte `lo`,
        /// or the word `lo`, `hi`), by the code's row; `None` when the data is out of the
        /// row's range. The frame is checked already ([`takes_word`]).
        pub(super) fn command_of(code: u8, lo: u8, hi: u8) -> Option<Command> {
            let word = u16::from_le_bytes([lo, hi]);
            match code {
                $($code if const {
                    command_table!(@data $(value $ty)? $(either $a)? $(query $query)?).has_data()
                } => {
                    command_table!(@command lo word; $(value ($v: $ty) $c $args)? $(either $a $b)?)
                })+
                _ => None,
            }
        }

        impl Command {
            /// The bytes of this command's write, without PEC (which [`Command::pec_always`]
            /// commands need: add it with [`Encoded::with_pec`]).
            pub fn encode(&self) -> Encoded {
                match *self {
                    Command::Probe => Encoded::default(),
                    Command::ReadPointer => Encoded::code(Raw::ReadPointer),
                    $(
                        $(Command::$c $args => Encoded::value($code, $v),)?
                        $(Command::$a => Encoded::value($code, false),
                        Command::$b => Encoded::value($code, true),)?
                        $(Command::Select(Query::$query) => Encoded::code($code),)?
                    )+
                }
            }
        }

        /// A query: a code whose write selects what the next read returns (spec §4,
        /// docs/protocol.md §6); one variant per query row of the command table.
        ///
        /// Each variant's discriminant is its code, so [`Query::code`] is a cast and
        /// [`Query::from_code`] a range check: no lookup table (on AVR one would take SRAM).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "defmt", derive(defmt::Format))]
        #[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
        #[repr(u8)]
        pub enum Query {
            $($($(#[$qm])* $query = $code,)?)+
        }

        impl Query {
            /// Every query, in code order.
            const IN_CODE_ORDER: &'static [Query] = &[$($(Query::$query,)?)+];

            /// True for the extension queries of docs/protocol.md §6.
            ///
            /// Their responses start with the query's code and come from one buffer the main
            /// loop fills once it has seen the query's write: a master writes the query, then
            /// reads (the driver does); a combined write-then-read sent before the controller
            /// saw the query may return another extension response, which its first byte tells
            /// apart, and is retried.
            pub const fn is_extension(self) -> bool {
                match self {
                    $($(Query::$query => command_table!(@ext $since),)?)+
                }
            }

            /// Length of its response in bytes, PEC excluded (spec §4). For 0xE5 the length
            /// depends on the selected fields ([`response::TelemetryFields::response_len`]);
            /// this is its maximum.
            pub const fn response_len(self) -> usize {
                match self {
                    $($(Query::$query => $len,)?)+
                }
            }
        }

        /// Each code as a `u8` constant named after its [`Code`] variant, for `match`es on the
        /// code byte (the controller's), which the compiler turns into compares (a match on
        /// [`Code`] would convert the byte first: a 32-way match).
        pub(crate) struct Raw;

        #[allow(non_upper_case_globals, dead_code)]
        impl Raw {
            $(pub(crate) const $variant: u8 = $code;)+
        }
    };
}

command_table! {
    /// 0x00: the read-pointer no-op Linux sends before a block read (docs/protocol.md §1).
    0x00 ReadPointer "Read Pointer": v1;
    /// 0x10 Turret Rotate.
    0x10 TurretRotate "Turret Rotate": v1 (v: Percent) => Command::Speed(Axis::Rotate, v);
    /// 0x11 Turret Elevate.
    0x11 TurretElevate "Turret Elevate": v1 (v: Percent) => Command::Speed(Axis::Elevate, v);
    /// 0x12 Turret Rotate, 16-bit (**ext**, docs/protocol.md §6).
    0x12 TurretRotate16 "Turret Rotate, 16-bit": ext
        (v: CentiPercent) => Command::Speed16(Axis::Rotate, v);
    /// 0x13 Turret Elevate, 16-bit (**ext**).
    0x13 TurretElevate16 "Turret Elevate, 16-bit": ext
        (v: CentiPercent) => Command::Speed16(Axis::Elevate, v);
    /// 0x20 Tracks Move.
    0x20 TracksMove "Tracks Move": v1 (v: Percent) => Command::Speed(Axis::Move, v);
    /// 0x21 Tracks Turn.
    0x21 TracksTurn "Tracks Turn": v1 (v: Percent) => Command::Speed(Axis::Turn, v);
    /// 0x22 Tracks Move, 16-bit (**ext**).
    0x22 TracksMove16 "Tracks Move, 16-bit": ext
        (v: CentiPercent) => Command::Speed16(Axis::Move, v);
    /// 0x23 Tracks Turn, 16-bit (**ext**).
    0x23 TracksTurn16 "Tracks Turn, 16-bit": ext
        (v: CentiPercent) => Command::Speed16(Axis::Turn, v);
    /// 0x30 Laser Toggle.
    0x30 Laser "Laser": v1 (on: bool) => Command::Laser(on);
    /// 0x31 IR Toggle.
    0x31 Ir "IR": v1 (on: bool) => Command::Ir(on);
    /// 0x32 Cannon Fire.
    0x32 CannonFire "Cannon Fire": v1 (ms: u8) => Command::Fire { pulse_ms: ms };
    /// 0x33 Weapon Arm / Disarm (**ext**, docs/protocol.md §7).
    0x33 Arm "Weapon Arm": ext (on: bool) => Command::Arm(on);
    /// 0x40 Front Lights.
    0x40 FrontLights "Front Lights": v1 (m: LightMode) => Command::Light(Light::Front, m);
    /// 0x41 Rear Lights.
    0x41 RearLights "Rear Lights": v1 (m: LightMode) => Command::Light(Light::Rear, m);
    /// 0x50 Select the fields of 0xE5 (**ext**, "Dynamic Telemetry").
    0x50 TelemetrySelect "Telemetry Select": ext
        (f: response::TelemetryFields) => Command::SelectTelemetry(f);
    /// 0x60 Option: PEC mandatory (**ext**).
    0x60 OptionPecRequired "Option: PEC mandatory": ext
        (on: bool) => Command::Set(Setting::PecRequired(on));
    /// 0x61 Option: link-loss timeout (**ext**, docs/protocol.md §7).
    0x61 OptionLinkTimeout "Option: link-loss timeout": ext
        (t: LinkTimeout) => Command::Set(Setting::LinkTimeout(t));
    /// 0x62 Option: weapon arming required (**ext**, docs/protocol.md §7).
    0x62 OptionArmingRequired "Option: arming required": ext
        (on: bool) => Command::Set(Setting::ArmingRequired(on));
    /// 0xE0 Get Battery.
    0xE0 GetBattery "Get Battery": v1
        => /// 0xE0, 5 bytes: see [`response::Battery`].
        Battery(response::Battery::LEN);
    /// 0xE1 Get Position.
    0xE1 GetPosition "Get Position": v1
        => /// 0xE1, 4 bytes: see [`response::Position`].
        Position(response::Position::LEN);
    /// 0xE2 Get Cannon Status.
    0xE2 GetCannonStatus "Get Cannon Status": v1
        => /// 0xE2, 1 byte: 1 ready, 0 not.
        CannonStatus(1);
    /// 0xE3 Get GPS.
    0xE3 GetGps "Get GPS": v1
        => /// 0xE3, 8 bytes: see [`response::Gps`].
        Gps(response::Gps::LEN);
    /// 0xE4 Get GPS, precise (**ext**).
    0xE4 GetGpsPrecise "Get GPS, precise": ext
        => /// 0xE4 (**ext**), 15 bytes: see [`response::GpsPrecise`].
        GpsPrecise(response::GpsPrecise::LEN);
    /// 0xE5 Get Telemetry Set (**ext**).
    0xE5 GetTelemetry "Get Telemetry Set": ext
        => /// 0xE5 (**ext**), 3 bytes + the selected fields: see [`response::Telemetry`].
        Telemetry(response::TelemetryFields::all().response_len());
    /// 0xEF Get All Sensors.
    0xEF GetAllSensors "Get All Sensors": v1
        => /// 0xEF, 16 bytes: see [`response::AllSensors`].
        AllSensors(response::AllSensors::LEN);
    /// 0xF0 Get Status.
    0xF0 GetStatus "Get Status": v1
        => /// 0xF0, 1 byte; selected after reset (docs/protocol.md §1).
        Status(1);
    /// 0xF1 Get Diagnostics, ASCII (**ext**).
    0xF1 GetDiagnostics "Get Diagnostics": ext
        => /// 0xF1 (**ext**), 32 bytes: the code, then an ASCII summary padded with NUL.
        Diagnostics(response::DIAGNOSTICS_LEN);
    /// 0xF2 Get Version and capabilities (**ext**).
    0xF2 GetVersion "Get Version": ext
        => /// 0xF2 (**ext**), 9 bytes: see [`response::Version`].
        Version(response::Version::LEN);
    /// 0xF3 Get Counters (**ext**).
    0xF3 GetCounters "Get Counters": ext
        => /// 0xF3 (**ext**), 27 bytes: see [`response::CountersReport`].
        Counters(response::CountersReport::LEN);
    /// 0xF4 Get Options (**ext**).
    0xF4 GetOptions "Get Options": ext
        => /// 0xF4 (**ext**), 7 bytes: see [`response::Options`].
        Options(response::Options::LEN);
    /// 0xFF Emergency Stop: data 0 sets the latch, 1 clears it.
    0xFF EmergencyStop "Emergency Stop": v1 [Command::EmergencyStop, Command::Resume];
}

impl Default for Query {
    /// Get Status, selected after reset (docs/protocol.md §1).
    fn default() -> Self {
        Query::Status
    }
}

/// How many rows of the table are queries, and of those, protocol v1's.
const fn count_queries(v1_only: bool) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < Query::IN_CODE_ORDER.len() {
        if !v1_only || !Query::IN_CODE_ORDER[i].is_extension() {
            n += 1;
        }
        i += 1;
    }
    n
}

/// The queries in code order, protocol v1's first (`v1_only`: only those).
const fn queries<const N: usize>(v1_only: bool) -> [Query; N] {
    let mut out = [Query::Status; N];
    let mut n = 0;
    let mut pass = 0;
    while pass < 2 {
        let mut i = 0;
        while i < Query::IN_CODE_ORDER.len() {
            let q = Query::IN_CODE_ORDER[i];
            if q.is_extension() == (pass == 1) && n < N {
                out[n] = q;
                n += 1;
            }
            i += 1;
        }
        if v1_only {
            break;
        }
        pass += 1;
    }
    out
}

impl Query {
    /// The queries of protocol v1 (spec §4), in code order.
    pub const V1: [Query; count_queries(true)] = queries(true);

    /// Every query, v1 first, then the extensions (each in code order).
    pub const ALL: [Query; count_queries(false)] = queries(false);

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
        // As in `from_code`, every arm returns the variant equal to `code`, which LLVM folds to
        // `code` itself after the range tests (a call of `from_code` here would keep its range
        // tests as well: 9 cycles more for 0xEF and 0xF0 in the AVR firmware's STOP interrupt).
        match code {
            0xE0..=0xE3 => Some(match code {
                0xE0 => Query::Battery,
                0xE1 => Query::Position,
                0xE2 => Query::CannonStatus,
                _ => Query::Gps,
            }),
            0xEF => Some(Query::AllSensors),
            0xF0 => Some(Query::Status),
            _ => None,
        }
    }

    /// Its command code.
    pub const fn code(self) -> u8 {
        self as u8
    }
}

// The hand-tuned conversions agree with the table, for every byte: a row added to the table
// fails the build here until they know it (`Query::from_code`, `Query::accepted` and, without
// `ext`, the fused v1 check's limits).
const _: () = {
    let mut b = 0;
    while b <= u8::MAX as usize {
        let code = b as u8;
        let mut row = None;
        let mut i = 0;
        while i < Code::TABLE.len() {
            if Code::TABLE[i].code == code {
                row = Some(Code::TABLE[i]);
            }
            i += 1;
        }
        let (is_query, in_build) = match row {
            Some(r) => (matches!(r.kind, CodeKind::Query), r.in_this_build()),
            None => (false, false),
        };
        match Query::from_code(code) {
            Some(q) => assert!(is_query && q as u8 == code),
            None => assert!(!is_query),
        }
        match Query::accepted(code) {
            Some(q) => assert!(is_query && in_build && q as u8 == code),
            None => assert!(!(is_query && in_build)),
        }
        // The fused protocol-v1 check's limits (`decode::v1_limits`) are the table's.
        #[cfg(not(feature = "ext"))]
        {
            let expected = match row {
                Some(r) if r.in_this_build() => match (r.kind, r.data) {
                    (CodeKind::Pointer, _) => Some((0, 0, 1)),
                    (CodeKind::Query, _) => Some((u8::MAX, 1, 2)),
                    (_, CodeData::Byte { max }) => Some((max, 2, 2)),
                    _ => None,
                },
                _ => None,
            };
            match (expected, super::decode::v1_limits(code)) {
                (None, None) => {}
                (Some(e), Some(got)) => {
                    assert!(
                        e.0 == got.0 && e.1 == got.1 && e.2 == got.2,
                        "v1_limits: a row"
                    )
                }
                _ => panic!("v1_limits: a code the table has or has not in protocol v1"),
            }
        }
        b += 1;
    }
    // Codes ascend in the table (one row per code).
    let mut i = 1;
    while i < Code::TABLE.len() {
        assert!(Code::TABLE[i - 1].code < Code::TABLE[i].code);
        i += 1;
    }
};

#[cfg(test)]
mod tests {
    use super::*;

    /// The wire types are complete in either build: every query's code maps back to it, and
    /// no other byte is a query.
    #[test]
    fn every_query_has_its_own_code() {
        for b in 0..=u8::MAX {
            let q = Query::ALL.into_iter().find(|q| q.code() == b);
            assert_eq!(Query::from_code(b), q, "{b:#04x}");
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

    // ---- the documentation's tables against the command table ----------------------------

    use std::collections::BTreeSet;
    use std::string::{String, ToString};
    use std::vec::Vec;

    const PROTOCOL_MD: &str = include_str!("../../docs/protocol.md");
    const README_MD: &str = include_str!("../../README.md");

    /// The text of the section whose `## ` heading starts with `heading`, to the next `## `.
    #[track_caller]
    fn section<'a>(doc: &'a str, heading: &str) -> &'a str {
        let start = doc
            .find(&std::format!("\n## {heading}"))
            .unwrap_or_else(|| panic!("no section '## {heading}'"));
        let rest = &doc[start + 1..];
        let end = rest[3..].find("\n## ").map_or(rest.len(), |e| e + 3);
        &rest[..end]
    }

    /// The body rows of the Markdown table whose header row starts with `header`, as cells.
    #[track_caller]
    fn table(text: &str, header: &str) -> Vec<Vec<String>> {
        let lines: Vec<&str> = text.lines().collect();
        let at = lines
            .iter()
            .position(|l| l.starts_with(header))
            .unwrap_or_else(|| panic!("no table '{header}'"));
        lines[at + 2..]
            .iter()
            .take_while(|l| l.starts_with('|'))
            .map(|l| {
                l.trim_matches('|')
                    .split('|')
                    .map(|c| c.trim().to_string())
                    .collect()
            })
            .collect()
    }

    /// The codes a cell names: `0x20`, `0x30, 0x31`, ranges `0xF1–0xF4`.
    fn codes(cell: &str) -> Vec<u8> {
        let hex = |s: &str| u8::from_str_radix(s.get(2..4)?, 16).ok();
        let mut out = Vec::new();
        let mut rest = cell;
        while let Some(i) = rest.find("0x") {
            rest = &rest[i..];
            let Some(first) = hex(rest) else { break };
            rest = &rest[4..];
            match rest.strip_prefix('–').filter(|r| r.starts_with("0x")) {
                Some(r) => {
                    let last = hex(r).unwrap();
                    out.extend(first..=last);
                    rest = &r[4..];
                }
                None => out.push(first),
            }
        }
        out
    }

    /// The numbers in a text, in order.
    fn numbers(text: &str) -> Vec<u32> {
        text.split(|c: char| !c.is_ascii_digit())
            .filter_map(|n| n.parse().ok())
            .collect()
    }

    #[track_caller]
    fn row(code: u8) -> &'static CodeInfo {
        Code::from(code)
            .info()
            .unwrap_or_else(|| panic!("{code:#04x} is no code of the table"))
    }

    /// The codes of the table's rows that `f` picks.
    fn rows(f: impl Fn(&CodeInfo) -> bool) -> BTreeSet<u8> {
        Code::TABLE
            .iter()
            .filter(|r| f(r))
            .map(|r| r.code)
            .collect()
    }

    /// A cell describing a one-byte command's data names its largest value, the largest number
    /// before any `→`.
    #[track_caller]
    fn check_data(r: &CodeInfo, cell: &str) {
        let CodeData::Byte { max } = r.data else {
            panic!("{:#04x}: no one-byte data in the table", r.code)
        };
        let before = cell.split('→').next().unwrap_or("");
        assert_eq!(
            numbers(before).into_iter().max(),
            Some(max as u32),
            "{:#04x}: data '{cell}'",
            r.code
        );
    }

    /// A cell giving a query's response length: `5 bytes`, `1 byte`.
    #[track_caller]
    fn check_response(r: &CodeInfo, cell: &str) {
        let n = numbers(cell);
        assert_eq!(
            n.first().map(|&n| n as usize),
            r.response_len,
            "{:#04x}: response '{cell}'",
            r.code
        );
    }

    /// docs/protocol.md §1's length table: each row's codes, v1 and **ext**, are the table's
    /// codes of that kind.
    #[test]
    fn protocol_md_lengths_follow_the_table() {
        let rows_md = table(section(PROTOCOL_MD, "1. "), "| codes | accepted lengths");
        assert_eq!(rows_md.len(), 4);
        for cells in rows_md {
            let cell = &cells[0];
            let (v1, ext) = cell.split_once("**ext**").unwrap_or((cell, ""));
            let is: fn(&CodeInfo) -> bool = if cell.starts_with("0x00") {
                |r| r.kind == CodeKind::Pointer
            } else if cell.starts_with("queries") {
                |r| r.kind == CodeKind::Query
            } else if cell.starts_with("one data byte") {
                |r| matches!(r.data, CodeData::Byte { .. })
            } else if cell.starts_with("16-bit data") {
                |r| r.data == CodeData::Word && r.pec == PecRule::Always
            } else {
                panic!("a length row the test does not know: {cell}")
            };
            let named = |part: &str| codes(part).into_iter().collect::<BTreeSet<u8>>();
            assert_eq!(named(v1), rows(|r| is(r) && !r.extension), "v1: {cell}");
            assert_eq!(named(ext), rows(|r| is(r) && r.extension), "ext: {cell}");
        }
    }

    /// docs/protocol.md §2's command table: the protocol v1 commands, their names and data.
    #[test]
    fn protocol_md_commands_follow_the_table() {
        let mut seen = BTreeSet::new();
        for cells in table(section(PROTOCOL_MD, "2. "), "| code | name | data |") {
            let [code] = codes(&cells[0])[..] else {
                panic!("one code per row: {cells:?}")
            };
            let r = row(code);
            assert!(r.kind == CodeKind::Command && !r.extension, "{code:#04x}");
            assert_eq!(cells[1], r.name, "{code:#04x}");
            check_data(r, &cells[2]);
            seen.insert(code);
        }
        assert_eq!(seen, rows(|r| r.kind == CodeKind::Command && !r.extension));
    }

    /// docs/protocol.md §6's table: every extension code, its name (a row of one code), its
    /// write and its response.
    #[test]
    fn protocol_md_extensions_follow_the_table() {
        let mut seen = BTreeSet::new();
        for cells in table(section(PROTOCOL_MD, "6. "), "| code | name | write |") {
            if cells[0] == "any" {
                continue; // PEC framing, on every code
            }
            let listed = codes(&cells[0]);
            for &code in &listed {
                let r = row(code);
                assert!(r.extension, "{code:#04x}");
                if listed.len() == 1 {
                    assert_eq!(cells[1], r.name, "{code:#04x}");
                }
                let write = &cells[2];
                if write == "query" {
                    assert_eq!(r.kind, CodeKind::Query, "{code:#04x}");
                    if cells[3].contains('+') {
                        // 0xE5: so many bytes + the selected fields.
                        assert!(r.response_len > numbers(&cells[3]).first().map(|&n| n as usize));
                    } else {
                        check_response(r, &cells[3]);
                    }
                } else {
                    // `[code, d]` or `[code, lo, hi, pec]`.
                    let bracket = write.split(['[', ']']).nth(1).unwrap_or("");
                    let fields: Vec<&str> = bracket.split(", ").collect();
                    if fields.len() == 4 {
                        assert_eq!(
                            (r.data, r.pec),
                            (CodeData::Word, PecRule::Always),
                            "{write}"
                        );
                    } else {
                        assert_eq!(fields.len(), 2, "{code:#04x}: {write}");
                        check_data(r, fields[1]);
                    }
                }
                seen.insert(code);
            }
        }
        assert_eq!(seen, rows(|r| r.extension));
    }

    /// docs/protocol.md §8's headings: one per query, `### 0xE0 Get Battery (5 bytes)`, with
    /// **ext** on the extensions' and the response length (at most, for 0xE5).
    #[test]
    fn protocol_md_layouts_follow_the_table() {
        let mut seen = BTreeSet::new();
        for line in section(PROTOCOL_MD, "8. ").lines() {
            let Some(heading) = line.strip_prefix("### 0x") else {
                continue;
            };
            let code = u8::from_str_radix(&heading[..2], 16).unwrap();
            let (name, paren) = heading[3..].split_once(" (").unwrap();
            let r = row(code);
            assert_eq!(r.kind, CodeKind::Query, "{code:#04x}");
            assert_eq!(name, r.name, "{code:#04x}");
            assert_eq!(
                paren.contains("**ext**"),
                r.extension,
                "{code:#04x}: {line}"
            );
            let len = numbers(paren).last().map(|&n| n as usize);
            assert_eq!(len, r.response_len, "{code:#04x}: {line}");
            seen.insert(code);
        }
        assert_eq!(seen, rows(|r| r.kind == CodeKind::Query));
    }

    /// The README's table: every protocol v1 code but the read pointer, with its name, and a
    /// command's data or a query's response length.
    #[test]
    fn readme_protocol_table_follows_the_table() {
        let mut seen = BTreeSet::new();
        let text = section(README_MD, "The protocol at a glance");
        for cells in table(text, "| code | command | data | code | query |") {
            for triple in cells.chunks(3) {
                let listed = codes(&triple[0]);
                let names: Vec<&str> = triple[1].split(", ").collect();
                assert_eq!(names.len(), listed.len(), "{triple:?}");
                for (&code, name) in listed.iter().zip(names) {
                    let r = row(code);
                    assert!(!r.extension, "{code:#04x}");
                    assert_eq!(name, r.name, "{code:#04x}");
                    match r.kind {
                        CodeKind::Query => check_response(r, &triple[2]),
                        _ => check_data(r, &triple[2]),
                    }
                    seen.insert(code);
                }
            }
        }
        assert_eq!(seen, rows(|r| !r.extension && r.kind != CodeKind::Pointer));
    }
}
