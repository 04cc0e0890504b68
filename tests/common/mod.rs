//! Shared by the integration tests: the protocol's numbers written out again from the spec
//! and docs/protocol.md (not imported from the crate, so a wrong constant there cannot pass its
//! own test), and a bench that plays bus transactions against `Hull` on the simulation
//! crate's recording board (`hull_sim::SimBoard`).

#![allow(dead_code)]

use hull_controller::hw::ResetCause;
use hull_controller::target::{BusEvent, Direction};
use hull_controller::{Config, Hull, Instant};
use hull_sim::SimBoard;

/// The hull's 7-bit address (spec §1).
pub const ADDR: u8 = 0x08;
/// Address byte of a write (docs/protocol.md §5).
pub const ADDR_W: u8 = ADDR << 1;
/// Address byte of a read.
pub const ADDR_R: u8 = (ADDR << 1) | 1;

/// Command codes (spec §3).
pub mod code {
    pub const READ_POINTER: u8 = 0x00;
    pub const TURRET_ROTATE: u8 = 0x10;
    pub const TURRET_ELEVATE: u8 = 0x11;
    pub const TRACKS_MOVE: u8 = 0x20;
    pub const TRACKS_TURN: u8 = 0x21;
    pub const LASER: u8 = 0x30;
    pub const IR: u8 = 0x31;
    pub const CANNON_FIRE: u8 = 0x32;
    pub const FRONT_LIGHTS: u8 = 0x40;
    pub const REAR_LIGHTS: u8 = 0x41;
    pub const GET_BATTERY: u8 = 0xE0;
    pub const GET_POSITION: u8 = 0xE1;
    pub const GET_CANNON: u8 = 0xE2;
    pub const GET_GPS: u8 = 0xE3;
    pub const GET_ALL: u8 = 0xEF;
    pub const GET_STATUS: u8 = 0xF0;
    pub const EMERGENCY_STOP: u8 = 0xFF;

    // The extensions (docs/protocol.md §6–7, the extension table of docs/protocol.md §6).
    pub const TURRET_ROTATE_16: u8 = 0x12;
    pub const TURRET_ELEVATE_16: u8 = 0x13;
    pub const TRACKS_MOVE_16: u8 = 0x22;
    pub const TRACKS_TURN_16: u8 = 0x23;
    pub const ARM: u8 = 0x33;
    pub const TELEMETRY_SELECT: u8 = 0x50;
    pub const OPT_PEC_REQUIRED: u8 = 0x60;
    pub const OPT_LINK_TIMEOUT: u8 = 0x61;
    pub const OPT_ARMING_REQUIRED: u8 = 0x62;
    pub const GET_GPS_PRECISE: u8 = 0xE4;
    pub const GET_TELEMETRY: u8 = 0xE5;
    pub const GET_DIAGNOSTICS: u8 = 0xF1;
    pub const GET_VERSION: u8 = 0xF2;
    pub const GET_COUNTERS: u8 = 0xF3;
    pub const GET_OPTIONS: u8 = 0xF4;
}

/// Status byte bits (spec §5).
pub mod status {
    pub const CANNON_READY: u8 = 1 << 0;
    pub const LASER_ON: u8 = 1 << 1;
    pub const IR_ON: u8 = 1 << 2;
    pub const FRONT_LIGHT_ON: u8 = 1 << 3;
    pub const REAR_LIGHT_ON: u8 = 1 << 4;
    pub const BATTERY_RELAY: u8 = 1 << 5;
    pub const ERROR_STATE: u8 = 1 << 6;
    pub const EMERGENCY_STOP: u8 = 1 << 7;
}

/// 0xEF byte 14 (docs/protocol.md §4).
pub mod error_code {
    pub const NONE: u8 = 0;
    pub const UNKNOWN_CODE: u8 = 1;
    pub const WRONG_LENGTH: u8 = 2;
    pub const OUT_OF_RANGE: u8 = 3;
    pub const PEC_MISMATCH: u8 = 4;
    pub const VOLTAGE_FAULT: u8 = 5;
}

/// Response lengths (spec §4).
pub const BATTERY_LEN: usize = 5;
pub const ALL_LEN: usize = 16;

/// ADC raw 443 = 443 / 1023 × 5 V × 122 / 22 = 12.007 V → 1201 cV (spec §6.2).
pub const RAW_12V: u16 = 443;
pub const CV_12V: u16 = 1201;

/// CRC-8/SMBUS (docs/protocol.md §5), via the `crc` crate rather than the crate's own PEC.
pub fn pec(bytes: &[u8]) -> u8 {
    crc::Crc::<u8>::new(&crc::CRC_8_SMBUS).checksum(bytes)
}

/// `Hull` on a [`SimBoard`] (its call log on) with a millisecond clock: power-on (`tick(start)`) at construction,
/// `run_ms` ticks every millisecond, transactions happen at the current time.
pub struct Bench {
    pub hull: Hull<SimBoard>,
    pub now: u32,
}

impl Default for Bench {
    fn default() -> Self {
        Bench::new()
    }
}

impl Bench {
    /// Powers on at t=0 with the battery ADC reading `raw`.
    pub fn with_battery(raw: u16) -> Bench {
        Bench::at(0, raw)
    }

    /// Powers on at t=0 with a 12.01 V battery.
    pub fn new() -> Bench {
        Bench::at(0, RAW_12V)
    }

    /// Powers on at `start` ms with the battery ADC reading `raw`.
    pub fn at(start: u32, raw: u16) -> Bench {
        let board = SimBoard {
            battery_raw: Some(raw),
            ..SimBoard::logging()
        };
        let mut hull = Hull::new(Config::DEFAULT, ResetCause::PowerOn, board).unwrap();
        hull.tick(Instant::from_millis(start));
        Bench { hull, now: start }
    }

    fn t(&self) -> Instant {
        Instant::from_millis(self.now)
    }

    /// Advances by `ms`, one tick per millisecond.
    pub fn run_ms(&mut self, ms: u32) {
        for _ in 0..ms {
            self.now = self.now.wrapping_add(1);
            let t = self.t();
            self.hull.tick(t);
        }
    }

    fn ev(&mut self, e: BusEvent) -> Option<u8> {
        let t = self.t();
        self.hull.bus(t, e)
    }

    /// START, address+W, `bytes`, STOP.
    pub fn w(&mut self, bytes: &[u8]) {
        self.ev(BusEvent::Start(Direction::Write));
        for &b in bytes {
            self.ev(BusEvent::Write(b));
        }
        self.ev(BusEvent::Stop);
    }

    fn read_part(&mut self, n: usize) -> Vec<u8> {
        self.ev(BusEvent::Start(Direction::Read));
        let got = (0..n).map(|_| self.ev(BusEvent::Read).unwrap()).collect();
        self.ev(BusEvent::Stop);
        got
    }

    /// START, address+R, `n` bytes, STOP.
    pub fn r(&mut self, n: usize) -> Vec<u8> {
        self.read_part(n)
    }

    /// START, address+W, `bytes`, repeated START, address+R, `n` bytes, STOP.
    pub fn wr(&mut self, bytes: &[u8], n: usize) -> Vec<u8> {
        self.ev(BusEvent::Start(Direction::Write));
        for &b in bytes {
            self.ev(BusEvent::Write(b));
        }
        self.read_part(n)
    }

    /// The status byte by a combined 0xF0 read (which clears a latched error).
    pub fn status(&mut self) -> u8 {
        self.wr(&[code::GET_STATUS], 1)[0]
    }

    /// Duties now: left, right, rotate, elevate.
    pub fn duties(&self) -> [i16; 4] {
        self.hull.hw().duty
    }

    /// Output levels now: laser, IR, cannon, front, rear, relay.
    pub fn levels(&self) -> [bool; 6] {
        self.hull.hw().levels
    }

    /// The cannon trigger output now.
    pub fn cannon(&self) -> bool {
        self.levels()[2]
    }
}
