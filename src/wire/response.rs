//! Response layouts (spec §4, docs/protocol.md §8). All multi-byte values little-endian.
//!
//! Each layout encodes to a fixed-size array and decodes back from one; decoding never fails
//! on a byte the layout reserves: enums keep unknown values.

use super::{ErrorCode, Status};

byte_enum! {
    /// Battery chemistry reported in 0xE0 byte 2.
    pub enum BatteryType {
        /// 0: not configured.
        Unknown = 0,
        /// 1: NiMH.
        NiMh = 1,
        /// 2: LiPo, 2 cells.
        LiPo2S = 2,
        /// 3: LiPo, 3 cells.
        LiPo3S = 3,
    }
    /// A value the protocol reserves; the byte is kept.
    Reserved
}

byte_enum! {
    /// Battery state reported in 0xE0 byte 4 and 0xEF byte 3.
    pub enum BatteryStatus {
        /// 0: healthy.
        Ok = 0,
        /// 1: below the low-warning level.
        Low = 1,
        /// 2: voltage fault (below cut-off; E-stop).
        Fault = 2,
        /// 3: no reading taken yet.
        NoReading = 3,
    }
    /// A value the protocol reserves; the byte is kept.
    Reserved
}

byte_enum! {
    /// GPS fix quality (0xE3 byte 6, 0xEF byte 12).
    pub enum FixType {
        /// 0: no fix.
        None = 0,
        /// 1: 2D fix.
        Fix2D = 1,
        /// 2: 3D fix.
        Fix3D = 2,
    }
    /// A value the protocol reserves; the byte is kept.
    Reserved
}

fn le16(b: &[u8], i: usize) -> u16 {
    let lo = b.get(i).copied().unwrap_or(0);
    let hi = b.get(i + 1).copied().unwrap_or(0);
    u16::from_le_bytes([lo, hi])
}

/// 0xE0 Get Battery, 5 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub struct Battery {
    /// Filtered battery voltage in 0.01 V (the spec's Python divides by 100); 0 without a reading.
    pub centivolts: u16,
    /// Configured chemistry.
    pub kind: BatteryType,
    /// The battery relay is closed.
    pub relay: bool,
    /// Battery state.
    pub status: BatteryStatus,
}

impl Battery {
    /// Bytes on the wire.
    pub const LEN: usize = 5;

    /// `[Vlow, Vhigh, Type, Relay, Status]`.
    pub fn encode(&self) -> [u8; Self::LEN] {
        let [lo, hi] = self.centivolts.to_le_bytes();
        [
            lo,
            hi,
            self.kind.into(),
            self.relay as u8,
            self.status.into(),
        ]
    }

    /// From the wire. A relay byte other than 0 reads as closed.
    pub fn decode(b: &[u8; Self::LEN]) -> Battery {
        Battery {
            centivolts: le16(b, 0),
            kind: b[2].into(),
            relay: b[3] != 0,
            status: b[4].into(),
        }
    }

    /// The voltage in millivolts.
    pub const fn millivolts(&self) -> u32 {
        self.centivolts as u32 * 10
    }
}

/// 0xE1 Get Position, 4 bytes: X, Y as i16 from the board's position source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub struct Position {
    /// X.
    pub x: i16,
    /// Y.
    pub y: i16,
}

impl Position {
    /// Bytes on the wire.
    pub const LEN: usize = 4;

    /// `[Xlow, Xhigh, Ylow, Yhigh]`.
    pub fn encode(&self) -> [u8; Self::LEN] {
        let [x0, x1] = self.x.to_le_bytes();
        let [y0, y1] = self.y.to_le_bytes();
        [x0, x1, y0, y1]
    }

    /// From the wire.
    pub fn decode(b: &[u8; Self::LEN]) -> Position {
        Position {
            x: le16(b, 0) as i16,
            y: le16(b, 2) as i16,
        }
    }
}

/// 0xE3 Get GPS, 8 bytes (docs/protocol.md §6: lat and lon in 0.01°, altitude in m).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub struct Gps {
    /// Latitude in 0.01°.
    pub lat_centideg: i16,
    /// Longitude in 0.01°.
    pub lon_centideg: i16,
    /// Altitude in m.
    pub alt_m: i16,
    /// Fix quality.
    pub fix: FixType,
    /// Satellites in use.
    pub satellites: u8,
}

impl Default for Gps {
    fn default() -> Self {
        Gps {
            lat_centideg: 0,
            lon_centideg: 0,
            alt_m: 0,
            fix: FixType::None,
            satellites: 0,
        }
    }
}

impl Gps {
    /// Bytes on the wire.
    pub const LEN: usize = 8;

    /// `[Lat_L, Lat_H, Lon_L, Lon_H, Alt_L, Alt_H, Fix, SatCount]`.
    pub fn encode(&self) -> [u8; Self::LEN] {
        let [a0, a1] = self.lat_centideg.to_le_bytes();
        let [o0, o1] = self.lon_centideg.to_le_bytes();
        let [h0, h1] = self.alt_m.to_le_bytes();
        [a0, a1, o0, o1, h0, h1, self.fix.into(), self.satellites]
    }

    /// From the wire.
    pub fn decode(b: &[u8; Self::LEN]) -> Gps {
        Gps {
            lat_centideg: le16(b, 0) as i16,
            lon_centideg: le16(b, 2) as i16,
            alt_m: le16(b, 4) as i16,
            fix: b[6].into(),
            satellites: b[7],
        }
    }
}

/// 0xEF Get All Sensors, 16 bytes (docs/protocol.md §8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AllSensors {
    /// Byte 0: the status byte.
    pub status: Status,
    /// Bytes 1–2: battery in 0.01 V.
    pub battery_centivolts: u16,
    /// Byte 3: battery state.
    pub battery_status: BatteryStatus,
    /// Bytes 4–7: position.
    pub position: Position,
    /// Byte 8: left track, the ramped speed now in % (before deadband and compensation).
    pub left: i8,
    /// Byte 9: right track %.
    pub right: i8,
    /// Byte 10: turret rotation %.
    pub rotate: i8,
    /// Byte 11: turret elevation %.
    pub elevate: i8,
    /// Byte 12: GPS fix.
    pub fix: FixType,
    /// Byte 13: satellites.
    pub satellites: u8,
    /// Byte 14: the most recent error since reset, as a raw code (see [`ErrorCode`]).
    pub last_error: u8,
    /// Byte 15: sequence number, 0 after reset, then +1 per read, wrapping to 1.
    pub sequence: u8,
}

impl AllSensors {
    /// Bytes on the wire.
    pub const LEN: usize = 16;
    /// Index of the status byte.
    pub const STATUS_INDEX: usize = 0;
    /// Index of the sequence number.
    pub const SEQUENCE_INDEX: usize = 15;

    /// The 16 bytes.
    pub fn encode(&self) -> [u8; Self::LEN] {
        let [v0, v1] = self.battery_centivolts.to_le_bytes();
        let p = self.position.encode();
        [
            self.status.bits(),
            v0,
            v1,
            self.battery_status.into(),
            p[0],
            p[1],
            p[2],
            p[3],
            self.left as u8,
            self.right as u8,
            self.rotate as u8,
            self.elevate as u8,
            self.fix.into(),
            self.satellites,
            self.last_error,
            self.sequence,
        ]
    }

    /// From the wire.
    pub fn decode(b: &[u8; Self::LEN]) -> AllSensors {
        AllSensors {
            status: Status::from_bits_retain(b[0]),
            battery_centivolts: le16(b, 1),
            battery_status: b[3].into(),
            position: Position {
                x: le16(b, 4) as i16,
                y: le16(b, 6) as i16,
            },
            left: b[8] as i8,
            right: b[9] as i8,
            rotate: b[10] as i8,
            elevate: b[11] as i8,
            fix: b[12].into(),
            satellites: b[13],
            last_error: b[14],
            sequence: b[15],
        }
    }

    /// The last error as a typed code, `None` for a value docs/protocol.md does not define.
    pub const fn last_error_code(&self) -> Option<ErrorCode> {
        ErrorCode::from_raw(self.last_error)
    }
}

/// The 0xEF sequence number after `seq`: +1, wrapping from 255 to 1 (0 only after reset).
pub const fn next_sequence(seq: u8) -> u8 {
    // An increment and a test of its zero flag on AVR (this runs in the board's interrupt).
    let next = seq.wrapping_add(1);
    if next == 0 {
        1
    } else {
        next
    }
}

/// 0xE4 Get GPS, precise (**ext**, docs/protocol.md §6), 15 bytes: the code, lat and lon as i32 in
/// 1e-7°, altitude i32 in mm, fix, satellites.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub struct GpsPrecise {
    /// Latitude in 1e-7°.
    pub lat_e7: i32,
    /// Longitude in 1e-7°.
    pub lon_e7: i32,
    /// Altitude in mm.
    pub alt_mm: i32,
    /// Fix quality.
    pub fix: FixType,
    /// Satellites in use.
    pub satellites: u8,
}

impl Default for GpsPrecise {
    fn default() -> Self {
        GpsPrecise::from(Gps::default())
    }
}

impl From<Gps> for GpsPrecise {
    /// The 0xE3 values in 0xE4's units (for a source with no better precision). Values
    /// beyond ±214.74° (which no valid fix has, but an i16 holds) saturate.
    fn from(g: Gps) -> GpsPrecise {
        GpsPrecise {
            lat_e7: (g.lat_centideg as i32).saturating_mul(100_000),
            lon_e7: (g.lon_centideg as i32).saturating_mul(100_000),
            alt_mm: g.alt_m as i32 * 1000,
            fix: g.fix,
            satellites: g.satellites,
        }
    }
}

fn le32(b: &[u8], i: usize) -> u32 {
    le16(b, i) as u32 | (le16(b, i + 2) as u32) << 16
}

impl GpsPrecise {
    /// Bytes on the wire, the leading code included.
    pub const LEN: usize = 15;

    /// `[0xE4, lat i32, lon i32, alt i32, fix, sats]`.
    pub fn encode(&self) -> [u8; Self::LEN] {
        let mut b = [0u8; Self::LEN];
        b[0] = 0xE4;
        b[1..5].copy_from_slice(&self.lat_e7.to_le_bytes());
        b[5..9].copy_from_slice(&self.lon_e7.to_le_bytes());
        b[9..13].copy_from_slice(&self.alt_mm.to_le_bytes());
        b[13] = self.fix.into();
        b[14] = self.satellites;
        b
    }

    /// From the wire (byte 0, the code, is not checked here).
    pub fn decode(b: &[u8; Self::LEN]) -> GpsPrecise {
        GpsPrecise {
            lat_e7: le32(b, 1) as i32,
            lon_e7: le32(b, 5) as i32,
            alt_mm: le32(b, 9) as i32,
            fix: b[13].into(),
            satellites: b[14],
        }
    }
}

bitflags::bitflags! {
    /// The fields of 0xE5 (**ext**, "Dynamic Telemetry"), selected with 0x50. They appear in
    /// bit order, each in the layout given here.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub struct TelemetryFields: u16 {
        /// Bit 0: status byte (1 byte; reading it here does not clear the latched error).
        const STATUS = 1 << 0;
        /// Bit 1: battery centivolts (u16).
        const BATTERY_CV = 1 << 1;
        /// Bit 2: battery status (1 byte).
        const BATTERY_STATUS = 1 << 2;
        /// Bit 3: position X, Y (2 × i16).
        const POSITION = 1 << 3;
        /// Bit 4: left and right track % (2 × i8, ramped speed now).
        const TRACKS = 1 << 4;
        /// Bit 5: turret rotate and elevate % (2 × i8).
        const TURRET = 1 << 5;
        /// Bit 6: GPS fix and satellites (2 bytes).
        const GPS_FIX = 1 << 6;
        /// Bit 7: last error code (1 byte).
        const LAST_ERROR = 1 << 7;
        /// Bit 8: uptime in ms (u32, wrapping).
        const UPTIME = 1 << 8;
        /// Bit 9: cannon ready (1 byte).
        const CANNON = 1 << 9;
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for TelemetryFields {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "TelemetryFields({=u16:#06x})", self.bits())
    }
}

#[cfg(feature = "arbitrary")]
impl<'a> arbitrary::Arbitrary<'a> for TelemetryFields {
    fn arbitrary(u: &mut arbitrary::Unstructured<'a>) -> arbitrary::Result<Self> {
        Ok(TelemetryFields::from_bits_truncate(u16::arbitrary(u)?))
    }
}

impl TelemetryFields {
    /// Size in bytes of each field, in bit order.
    const SIZES: [u8; 10] = [1, 2, 1, 4, 2, 2, 2, 1, 4, 1];

    /// The length of 0xE5's response for these fields: code, mask, fields. Bits no field
    /// has count nothing.
    pub const fn response_len(&self) -> usize {
        let mut n = 3;
        let mut i = 0;
        while i < Self::SIZES.len() {
            if self.bits() & (1 << i) != 0 {
                n += Self::SIZES[i] as usize;
            }
            i += 1;
        }
        n
    }
}

/// The values 0xE5 can report; [`Telemetry::encode`] writes those selected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Telemetry {
    /// Status byte.
    pub status: Status,
    /// Battery in 0.01 V.
    pub battery_centivolts: u16,
    /// Battery state.
    pub battery_status: BatteryStatus,
    /// Position.
    pub position: Position,
    /// Left, right track %.
    pub tracks: [i8; 2],
    /// Turret rotate, elevate %.
    pub turret: [i8; 2],
    /// GPS fix.
    pub fix: FixType,
    /// Satellites.
    pub satellites: u8,
    /// Last error code (raw).
    pub last_error: u8,
    /// Uptime in ms.
    pub uptime_ms: u32,
    /// Cannon ready.
    pub cannon_ready: bool,
}

/// The largest 0xE5 response.
pub const TELEMETRY_MAX: usize = 25;

impl Telemetry {
    /// Writes `[0xE5, mask lo, mask hi, fields…]` into `out`; returns the length. Bits of
    /// `fields` that no field has are left out of the mask.
    pub fn encode(&self, fields: TelemetryFields, out: &mut [u8; TELEMETRY_MAX]) -> usize {
        self.encode_into(fields, out)
    }

    /// [`Telemetry::encode`] into any buffer (bytes past its end are dropped; the length
    /// returned is at most `out.len()` and [`TELEMETRY_MAX`]), for a caller that renders in
    /// place.
    pub(crate) fn encode_into(&self, fields: TelemetryFields, out: &mut [u8]) -> usize {
        let mut n = 0;
        let mut put = |bytes: &[u8]| {
            for &b in bytes {
                if let Some(slot) = out.get_mut(n) {
                    *slot = b;
                }
                n += 1;
            }
        };
        // Bits no field has (`from_bits_retain` keeps them) are neither reported nor sent.
        let fields = TelemetryFields::from_bits_truncate(fields.bits());
        let [m0, m1] = fields.bits().to_le_bytes();
        put(&[0xE5, m0, m1]);
        let has = |f| fields.contains(f);
        if has(TelemetryFields::STATUS) {
            put(&[self.status.bits()]);
        }
        if has(TelemetryFields::BATTERY_CV) {
            put(&self.battery_centivolts.to_le_bytes());
        }
        if has(TelemetryFields::BATTERY_STATUS) {
            put(&[self.battery_status.into()]);
        }
        if has(TelemetryFields::POSITION) {
            put(&self.position.encode());
        }
        if has(TelemetryFields::TRACKS) {
            put(&[self.tracks[0] as u8, self.tracks[1] as u8]);
        }
        if has(TelemetryFields::TURRET) {
            put(&[self.turret[0] as u8, self.turret[1] as u8]);
        }
        if has(TelemetryFields::GPS_FIX) {
            put(&[self.fix.into(), self.satellites]);
        }
        if has(TelemetryFields::LAST_ERROR) {
            put(&[self.last_error]);
        }
        if has(TelemetryFields::UPTIME) {
            put(&self.uptime_ms.to_le_bytes());
        }
        if has(TelemetryFields::CANNON) {
            put(&[self.cannon_ready as u8]);
        }
        n.min(TELEMETRY_MAX).min(out.len())
    }

    /// Decodes a 0xE5 response: the fields it names (in its mask) are `Some`.
    pub fn decode(bytes: &[u8]) -> Option<TelemetryReport> {
        let fields = TelemetryFields::from_bits(le16(bytes, 1))?;
        if bytes.first() != Some(&0xE5) || bytes.len() < fields.response_len() {
            return None;
        }
        let mut r = TelemetryReport {
            fields,
            ..TelemetryReport::default()
        };
        let mut i = 3;
        let mut take = |n: usize| {
            let at = i;
            i += n;
            at
        };
        let has = |f| fields.contains(f);
        if has(TelemetryFields::STATUS) {
            r.status = Some(Status::from_bits_retain(bytes[take(1)]));
        }
        if has(TelemetryFields::BATTERY_CV) {
            r.battery_centivolts = Some(le16(bytes, take(2)));
        }
        if has(TelemetryFields::BATTERY_STATUS) {
            r.battery_status = Some(bytes[take(1)].into());
        }
        if has(TelemetryFields::POSITION) {
            let at = take(4);
            r.position = Some(Position {
                x: le16(bytes, at) as i16,
                y: le16(bytes, at + 2) as i16,
            });
        }
        if has(TelemetryFields::TRACKS) {
            let at = take(2);
            r.tracks = Some([bytes[at] as i8, bytes[at + 1] as i8]);
        }
        if has(TelemetryFields::TURRET) {
            let at = take(2);
            r.turret = Some([bytes[at] as i8, bytes[at + 1] as i8]);
        }
        if has(TelemetryFields::GPS_FIX) {
            let at = take(2);
            r.gps_fix = Some((bytes[at].into(), bytes[at + 1]));
        }
        if has(TelemetryFields::LAST_ERROR) {
            r.last_error = Some(bytes[take(1)]);
        }
        if has(TelemetryFields::UPTIME) {
            r.uptime_ms = Some(le32(bytes, take(4)));
        }
        if has(TelemetryFields::CANNON) {
            r.cannon_ready = Some(bytes[take(1)] != 0);
        }
        Some(r)
    }
}

/// A decoded 0xE5 response: each field present when selected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TelemetryReport {
    /// The fields the response carries.
    pub fields: TelemetryFields,
    /// Status byte.
    pub status: Option<Status>,
    /// Battery in 0.01 V.
    pub battery_centivolts: Option<u16>,
    /// Battery state.
    pub battery_status: Option<BatteryStatus>,
    /// Position.
    pub position: Option<Position>,
    /// Left, right track %.
    pub tracks: Option<[i8; 2]>,
    /// Turret rotate, elevate %.
    pub turret: Option<[i8; 2]>,
    /// GPS fix and satellites.
    pub gps_fix: Option<(FixType, u8)>,
    /// Last error code.
    pub last_error: Option<u8>,
    /// Uptime in ms.
    pub uptime_ms: Option<u32>,
    /// Cannon ready.
    pub cannon_ready: Option<bool>,
}

bitflags::bitflags! {
    /// Capability bits of 0xF2 (**ext**): what a controller supports beyond protocol v1.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub struct Capabilities: u16 {
        /// SMBus PEC on writes and reads (docs/protocol.md §5).
        const PEC = 1 << 0;
        /// 16-bit parameters 0x12, 0x13, 0x22, 0x23.
        const PARAMS_16 = 1 << 1;
        /// 0xE4 precise GPS.
        const GPS_PRECISE = 1 << 2;
        /// 0x50 / 0xE5 telemetry sets.
        const TELEMETRY = 1 << 3;
        /// 0xF1 ASCII diagnostics.
        const DIAGNOSTICS_ASCII = 1 << 4;
        /// 0xF3 counters.
        const COUNTERS = 1 << 5;
        /// 0x60–0x62 options and 0xF4.
        const OPTIONS = 1 << 6;
        /// Link-loss failsafe (0x61).
        const LINK_LOSS = 1 << 7;
        /// Weapon arming (0x33, 0x62).
        const ARMING = 1 << 8;
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for Capabilities {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "Capabilities({=u16:#06x})", self.bits())
    }
}

/// 0xF2 Get Version (**ext**), 9 bytes: `[0xF2, 'H', 'C', major, minor, patch, protocol,
/// capabilities u16]`. The magic `HC` tells it apart from a v1 controller's answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Version {
    /// Firmware version, major.
    pub major: u8,
    /// Firmware version, minor.
    pub minor: u8,
    /// Firmware version, patch.
    pub patch: u8,
    /// Protocol version (1: v1, with the extensions its capabilities name).
    pub protocol: u8,
    /// What the controller supports beyond v1.
    pub capabilities: Capabilities,
}

impl Version {
    /// Bytes on the wire.
    pub const LEN: usize = 9;
    /// The magic after the code.
    pub const MAGIC: [u8; 2] = *b"HC";

    /// The 9 bytes.
    pub fn encode(&self) -> [u8; Self::LEN] {
        let [c0, c1] = self.capabilities.bits().to_le_bytes();
        [
            0xF2,
            Self::MAGIC[0],
            Self::MAGIC[1],
            self.major,
            self.minor,
            self.patch,
            self.protocol,
            c0,
            c1,
        ]
    }

    /// `None` when the code or the magic is wrong (a v1 controller, or a read too early).
    pub fn decode(b: &[u8; Self::LEN]) -> Option<Version> {
        if b[0] != 0xF2 || b[1..3] != Self::MAGIC {
            return None;
        }
        Some(Version {
            major: b[3],
            minor: b[4],
            patch: b[5],
            protocol: b[6],
            capabilities: Capabilities::from_bits_retain(le16(b, 7)),
        })
    }
}

/// 0xF3 Get Counters (**ext**), 27 bytes: the code, uptime ms u32, then u16 counters (frames,
/// rejected: unknown code, wrong length, out of range, PEC mismatch; ignored in E-stop, fire
/// ignored, I2C timeouts, link losses, writes refused), reset cause, watchdog resets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CountersReport {
    /// Milliseconds since the controller started (wrapping).
    pub uptime_ms: u32,
    /// Valid frames.
    pub frames: u16,
    /// Rejected frames by cause: unknown code, wrong length, out of range, PEC mismatch.
    pub rejected: [u16; 4],
    /// Actuator commands ignored in E-stop.
    pub ignored_in_estop: u16,
    /// Fire commands ignored (not ready, or not armed while arming is required).
    pub fire_ignored: u16,
    /// Transactions abandoned after the I2C timeout.
    pub bus_timeouts: u16,
    /// Link-loss failsafe activations.
    pub link_losses: u16,
    /// Writes refused on the bus (a data byte NACKed: the target's queue was full).
    pub refused: u16,
    /// Reset cause: 0 power-on, 1 external, 2 brown-out, 3 watchdog, 4 software.
    pub reset_cause: u8,
    /// Watchdog resets seen (this boot's cause; counts are not kept across resets).
    pub watchdog_resets: u8,
}

impl CountersReport {
    /// Bytes on the wire.
    pub const LEN: usize = 27;

    /// The 27 bytes.
    pub fn encode(&self) -> [u8; Self::LEN] {
        let mut b = [0u8; Self::LEN];
        self.encode_into(&mut b);
        b
    }

    /// [`CountersReport::encode`] written into `b` (every byte of it), for a caller that
    /// renders in place.
    pub(crate) fn encode_into(&self, b: &mut [u8; Self::LEN]) {
        b[0] = 0xF3;
        b[1..5].copy_from_slice(&self.uptime_ms.to_le_bytes());
        let words = [
            self.frames,
            self.rejected[0],
            self.rejected[1],
            self.rejected[2],
            self.rejected[3],
            self.ignored_in_estop,
            self.fire_ignored,
            self.bus_timeouts,
            self.link_losses,
            self.refused,
        ];
        for (i, w) in words.iter().enumerate() {
            b[5 + 2 * i..7 + 2 * i].copy_from_slice(&w.to_le_bytes());
        }
        b[25] = self.reset_cause;
        b[26] = self.watchdog_resets;
    }

    /// From the wire (byte 0, the code, is not checked here).
    pub fn decode(b: &[u8; Self::LEN]) -> CountersReport {
        let w = |i: usize| le16(b, 5 + 2 * i);
        CountersReport {
            uptime_ms: le32(b, 1),
            frames: w(0),
            rejected: [w(1), w(2), w(3), w(4)],
            ignored_in_estop: w(5),
            fire_ignored: w(6),
            bus_timeouts: w(7),
            link_losses: w(8),
            refused: w(9),
            reset_cause: b[25],
            watchdog_resets: b[26],
        }
    }
}

/// 0xF4 Get Options (**ext**), 7 bytes: `[0xF4, pec required, link timeout ms u16, arming
/// required, armed, link lost]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Options {
    /// Writes need a valid PEC.
    pub pec_required: bool,
    /// Link-loss timeout in ms, 0 = off.
    pub link_timeout_ms: u16,
    /// Weapons need arming.
    pub arming_required: bool,
    /// Weapons armed now.
    pub armed: bool,
    /// The link-loss failsafe is active now.
    pub link_lost: bool,
}

impl Options {
    /// Bytes on the wire.
    pub const LEN: usize = 7;

    /// The 7 bytes.
    pub fn encode(&self) -> [u8; Self::LEN] {
        let [t0, t1] = self.link_timeout_ms.to_le_bytes();
        [
            0xF4,
            self.pec_required as u8,
            t0,
            t1,
            self.arming_required as u8,
            self.armed as u8,
            self.link_lost as u8,
        ]
    }

    /// From the wire (byte 0, the code, is not checked here).
    pub fn decode(b: &[u8; Self::LEN]) -> Options {
        Options {
            pec_required: b[1] != 0,
            link_timeout_ms: le16(b, 2),
            arming_required: b[4] != 0,
            armed: b[5] != 0,
            link_lost: b[6] != 0,
        }
    }
}

/// Length of 0xF1's response: the code, then at most 31 ASCII bytes padded with NUL.
pub const DIAGNOSTICS_LEN: usize = 32;

/// The 0xF1 text being written: bytes past the end are dropped.
struct Ascii<'a> {
    out: &'a mut [u8; DIAGNOSTICS_LEN],
    len: usize,
}

impl Ascii<'_> {
    fn byte(&mut self, b: u8) {
        if let Some(slot) = self.out.get_mut(self.len) {
            *slot = b;
            self.len += 1;
        }
    }

    /// Two bytes, passed by value: a `&[u8]` literal would be a constant in SRAM on AVR.
    fn pair(&mut self, [a, b]: [u8; 2]) {
        self.byte(a);
        self.byte(b);
    }

    fn decimal(&mut self, v: u32) {
        let mut digits = [0u8; 10];
        let (mut v, mut k) = (v, 0);
        while k < digits.len() {
            let (q, r) = crate::scale::div_rem(v, 10);
            digits[k] = b'0' + r as u8;
            k += 1;
            v = q;
            if v == 0 {
                break;
            }
        }
        while k > 0 {
            k -= 1;
            self.byte(digits[k]);
        }
    }

    fn hex(&mut self, v: u8) {
        let digit = |d: u8| if d < 10 { b'0' + d } else { b'A' + d - 10 };
        self.byte(digit(v >> 4));
        self.byte(digit(v & 0xF));
    }
}

/// Writes the 0xF1 summary: `[0xF1, "HC<major>.<minor>.<patch> S<status hex> E<error>
/// B<cV> U<uptime s>", NUL…]`, e.g. `HC0.1.0 S21 E0 B1201 U42`.
///
/// Formatted by hand: `core::fmt` costs about 5 KB of flash on the ATmega328P.
pub fn diagnostics(
    version: &Version,
    status: Status,
    last_error: u8,
    battery_cv: u16,
    uptime_s: u32,
) -> [u8; DIAGNOSTICS_LEN] {
    let mut out = [0; DIAGNOSTICS_LEN];
    diagnostics_into(&mut out, version, status, last_error, battery_cv, uptime_s);
    out
}

/// [`diagnostics`] written into `out` (every byte of it: the text, then NUL), for a caller
/// that renders in place.
pub fn diagnostics_into(
    out: &mut [u8; DIAGNOSTICS_LEN],
    version: &Version,
    status: Status,
    last_error: u8,
    battery_cv: u16,
    uptime_s: u32,
) {
    *out = [0; DIAGNOSTICS_LEN];
    let mut a = Ascii { out, len: 0 };
    a.byte(0xF1);
    a.pair(*b"HC");
    a.decimal(version.major as u32);
    a.byte(b'.');
    a.decimal(version.minor as u32);
    a.byte(b'.');
    a.decimal(version.patch as u32);
    a.pair(*b" S");
    a.hex(status.bits());
    a.pair(*b" E");
    a.decimal(last_error as u32);
    a.pair(*b" B");
    a.decimal(battery_cv as u32);
    a.pair(*b" U");
    a.decimal(uptime_s);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagnostics_text_and_in_place() {
        let v = Version {
            major: 0,
            minor: 12,
            patch: 3,
            protocol: 1,
            capabilities: Capabilities::empty(),
        };
        let d = diagnostics(&v, Status::from_bits_retain(0x21), 4, 1201, 4_294_967);
        let text = b"HC0.12.3 S21 E4 B1201 U4294967";
        assert_eq!(d[0], 0xF1);
        assert_eq!(&d[1..=text.len()], text);
        assert!(d[text.len() + 1..].iter().all(|&b| b == 0));
        // In place: every byte written, whatever the buffer held.
        let mut out = [0xAA; DIAGNOSTICS_LEN];
        diagnostics_into(
            &mut out,
            &v,
            Status::from_bits_retain(0x21),
            4,
            1201,
            4_294_967,
        );
        assert_eq!(out, d);
        // The longest text is cut at 31 bytes, never past the buffer.
        let wide = Version {
            major: 255,
            minor: 255,
            patch: 255,
            ..v
        };
        let d = diagnostics(&wide, Status::all(), 255, u16::MAX, u32::MAX);
        assert_eq!(&d[1..], b"HC255.255.255 SFF E255 B65535 U");
    }

    #[test]
    fn battery_layout() {
        let b = Battery {
            centivolts: 1201,
            kind: BatteryType::LiPo3S,
            relay: true,
            status: BatteryStatus::Ok,
        };
        assert_eq!(b.encode(), [0xB1, 0x04, 3, 1, 0]);
        assert_eq!(Battery::decode(&b.encode()), b);
        assert_eq!(
            Battery::decode(&[0, 0, 9, 0, 7]).kind,
            BatteryType::Reserved(9)
        );
    }

    #[test]
    fn position_and_gps_layouts() {
        let p = Position { x: -2, y: 300 };
        assert_eq!(p.encode(), [0xFE, 0xFF, 0x2C, 0x01]);
        let g = Gps {
            lat_centideg: 5152,
            lon_centideg: -12,
            alt_m: 35,
            fix: FixType::Fix3D,
            satellites: 9,
        };
        assert_eq!(g.encode(), [0x20, 0x14, 0xF4, 0xFF, 35, 0, 2, 9]);
        assert_eq!(Gps::decode(&g.encode()), g);
    }

    #[test]
    fn all_sensors_layout() {
        let a = AllSensors {
            status: Status::CANNON_READY | Status::BATTERY_RELAY,
            battery_centivolts: 0x0102,
            battery_status: BatteryStatus::Low,
            position: Position { x: 3, y: -1 },
            left: -50,
            right: 50,
            rotate: 1,
            elevate: -1,
            fix: FixType::Fix2D,
            satellites: 4,
            last_error: 3,
            sequence: 7,
        };
        assert_eq!(
            a.encode(),
            [0x21, 0x02, 0x01, 1, 3, 0, 0xFF, 0xFF, 0xCE, 50, 1, 0xFF, 1, 4, 3, 7]
        );
        assert_eq!(AllSensors::decode(&a.encode()), a);
        assert_eq!(a.last_error_code(), Some(ErrorCode::OutOfRange));
        let undefined = AllSensors { last_error: 8, ..a };
        assert_eq!(undefined.last_error_code(), None);
    }

    #[test]
    fn sequence_wraps_to_one() {
        assert_eq!(next_sequence(0), 1);
        assert_eq!(next_sequence(254), 255);
        assert_eq!(next_sequence(255), 1);
    }
}
