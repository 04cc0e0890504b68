//! The command codes: [`Code`], byte 0 of every write, and [`Query`], the codes whose write
//! selects what the next read returns.

use super::response;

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
    /// feature [`decode`](super::decode) rejects them as unknown codes.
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
}
