//! Response layouts (spec §4, PROTOCOL.md §8). All multi-byte values little-endian.
//!
//! Each layout encodes to a fixed-size array and decodes back from one; decoding never fails
//! on a byte the layout reserves: enums keep unknown values.

use super::{ErrorCode, Status};

macro_rules! raw_enum {
    ($(#[$m:meta])* pub enum $name:ident { $($(#[$vm:meta])* $variant:ident = $value:expr,)+ }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[cfg_attr(feature = "defmt", derive(defmt::Format))]
        #[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
        pub enum $name {
            $($(#[$vm])* $variant,)+
            /// A value the protocol reserves; the byte is kept.
            Reserved(u8),
        }

        impl From<u8> for $name {
            fn from(value: u8) -> Self {
                match value {
                    $($value => $name::$variant,)+
                    other => $name::Reserved(other),
                }
            }
        }

        impl From<$name> for u8 {
            fn from(value: $name) -> u8 {
                match value {
                    $($name::$variant => $value,)+
                    $name::Reserved(other) => other,
                }
            }
        }
    };
}

raw_enum! {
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
}

raw_enum! {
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
}

raw_enum! {
    /// GPS fix quality (0xE3 byte 6, 0xEF byte 12).
    pub enum FixType {
        /// 0: no fix.
        None = 0,
        /// 1: 2D fix.
        Fix2D = 1,
        /// 2: 3D fix.
        Fix3D = 2,
    }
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

/// 0xE3 Get GPS, 8 bytes (PROTOCOL.md §6: lat and lon in 0.01°, altitude in m).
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

/// 0xEF Get All Sensors, 16 bytes (PROTOCOL.md §8).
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

    /// The last error as a typed code, `None` for a value PROTOCOL.md does not define.
    pub const fn last_error_code(&self) -> Option<ErrorCode> {
        ErrorCode::from_raw(self.last_error)
    }
}

/// The 0xEF sequence number after `seq`: +1, wrapping from 255 to 1 (0 only after reset).
pub const fn next_sequence(seq: u8) -> u8 {
    if seq == u8::MAX {
        1
    } else {
        seq + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }

    #[test]
    fn sequence_wraps_to_one() {
        assert_eq!(next_sequence(0), 1);
        assert_eq!(next_sequence(254), 255);
        assert_eq!(next_sequence(255), 1);
    }
}
