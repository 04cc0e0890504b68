//! [`SimBoard`]: the recording fake board, every trait of `hull_controller::hw` on one type.
//!
//! It keeps what the controller did to it (the signed duty each motor was last driven at, the
//! level each switched output was last set to, watchdog feeds, ADC samples) and, while
//! [`SimBoard::log_calls`] is on, every call in order. Its inputs (battery ADC, position, GPS)
//! are plain fields a script or a test sets.

use hull_controller::hw::{
    BatteryAdc, GpsSource, Motor, Motors, Output, Outputs, PositionSource, Watchdog,
};
use hull_controller::scale::{AdcRaw, Duty};
use hull_controller::wire::response::{Gps, Position};

/// The battery ADC reading a fresh board returns: 443 of 1023 is 12.01 V with the spec's
/// divider (Vref 5 V, R1 100 kΩ, R2 22 kΩ, spec §6.2), a healthy battery at the nominal
/// 12.0 V of the battery compensation.
pub const DEFAULT_BATTERY_RAW: u16 = 443;

/// Simulated hardware. See the module docs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimBoard {
    /// Signed duty last driven, by motor: left, right, rotate, elevate.
    pub duty: [i16; 4],
    /// Level last set, by output: laser, IR, cannon, front, rear, relay.
    pub levels: [bool; 6],
    /// What the battery ADC reads (0–1023); `None`, or a value above 1023: no conversion
    /// ready.
    pub battery_raw: Option<u16>,
    /// What the position source reports; `None`: no source.
    pub position: Option<Position>,
    /// What the GPS source reports; `None`: no receiver.
    pub gps: Option<Gps>,
    /// Watchdog feeds so far.
    pub feeds: u64,
    /// Battery ADC conversions handed out so far.
    pub samples: u64,
    /// Calls to the battery ADC that found no conversion ready.
    pub not_ready: u64,
    /// Record every call in [`SimBoard::drives`], [`SimBoard::sets`] and
    /// [`SimBoard::changes`] (off on a fresh board, so a long run keeps no log).
    pub log_calls: bool,
    /// Every motor call while logging: the motor and its signed duty.
    pub drives: Vec<(Motor, i16)>,
    /// Every output call while logging: the output and the level asked for.
    pub sets: Vec<(Output, bool)>,
    /// Every output call while logging that changed the output's level.
    pub changes: Vec<(Output, bool)>,
}

impl Default for SimBoard {
    fn default() -> Self {
        SimBoard::new()
    }
}

impl SimBoard {
    /// Everything off, a healthy battery, no position source, no GPS receiver, no call log.
    pub fn new() -> SimBoard {
        SimBoard {
            duty: [0; 4],
            levels: [false; 6],
            battery_raw: Some(DEFAULT_BATTERY_RAW),
            position: None,
            gps: None,
            feeds: 0,
            samples: 0,
            not_ready: 0,
            log_calls: false,
            drives: Vec::new(),
            sets: Vec::new(),
            changes: Vec::new(),
        }
    }

    /// [`SimBoard::new`] with the call log on.
    pub fn logging() -> SimBoard {
        SimBoard {
            log_calls: true,
            ..SimBoard::new()
        }
    }

    /// Empties the call log.
    pub fn clear_log(&mut self) {
        self.drives.clear();
        self.sets.clear();
        self.changes.clear();
    }

    /// The signed duty `m` was last driven at.
    pub fn motor(&self, m: Motor) -> i16 {
        self.duty[m.index()]
    }

    /// The level `o` was last set to.
    pub fn output(&self, o: Output) -> bool {
        self.levels[o.index()]
    }

    /// The `outputs` line of the script language.
    pub fn outputs_line(&self) -> String {
        let b = |o| u8::from(self.output(o));
        format!(
            "outputs left={} right={} rotate={} elevate={} laser={} ir={} cannon={} front={} rear={} relay={}",
            self.motor(Motor::Left),
            self.motor(Motor::Right),
            self.motor(Motor::Rotate),
            self.motor(Motor::Elevate),
            b(Output::Laser),
            b(Output::Ir),
            b(Output::Cannon),
            b(Output::FrontLight),
            b(Output::RearLight),
            b(Output::Relay),
        )
    }
}

impl Motors for SimBoard {
    fn drive(&mut self, motor: Motor, duty: Duty) {
        self.duty[motor.index()] = duty.get();
        if self.log_calls {
            self.drives.push((motor, duty.get()));
        }
    }
}

impl Outputs for SimBoard {
    fn set(&mut self, output: Output, on: bool) {
        if self.log_calls {
            self.sets.push((output, on));
            if self.levels[output.index()] != on {
                self.changes.push((output, on));
            }
        }
        self.levels[output.index()] = on;
    }
}

impl BatteryAdc for SimBoard {
    fn sample(&mut self) -> Option<AdcRaw> {
        let raw = self.battery_raw.and_then(AdcRaw::new);
        if raw.is_some() {
            self.samples += 1;
        } else {
            self.not_ready += 1;
        }
        raw
    }
}

impl PositionSource for SimBoard {
    fn position(&mut self) -> Option<Position> {
        self.position
    }
}

impl GpsSource for SimBoard {
    fn gps(&mut self) -> Option<Gps> {
        self.gps
    }
}

impl Watchdog for SimBoard {
    fn feed(&mut self) {
        self.feeds += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_is_kept_only_while_on() {
        let mut b = SimBoard::new();
        b.set(Output::Laser, true);
        b.drive(Motor::Left, Duty::new(-10).unwrap());
        assert!(b.sets.is_empty() && b.drives.is_empty() && b.changes.is_empty());
        assert!(b.output(Output::Laser));
        assert_eq!(b.motor(Motor::Left), -10);

        let mut b = SimBoard::logging();
        b.set(Output::Laser, true);
        b.set(Output::Laser, true);
        b.set(Output::Laser, false);
        b.drive(Motor::Rotate, Duty::new(200).unwrap());
        assert_eq!(
            b.sets,
            [
                (Output::Laser, true),
                (Output::Laser, true),
                (Output::Laser, false)
            ]
        );
        assert_eq!(b.changes, [(Output::Laser, true), (Output::Laser, false)]);
        assert_eq!(b.drives, [(Motor::Rotate, 200)]);
        b.clear_log();
        assert!(b.sets.is_empty() && b.drives.is_empty() && b.changes.is_empty());
    }

    #[test]
    fn a_missing_or_impossible_conversion_is_not_ready() {
        let mut b = SimBoard::new();
        assert_eq!(b.sample().map(AdcRaw::get), Some(DEFAULT_BATTERY_RAW));
        b.battery_raw = None;
        assert_eq!(b.sample(), None);
        b.battery_raw = Some(1024);
        assert_eq!(b.sample(), None);
        assert_eq!((b.samples, b.not_ready), (1, 2));
    }
}
