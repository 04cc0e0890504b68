//! The hardware boundary: small traits a board implements. The core owns no pins.
//!
//! A board implements all of [`Hardware`]'s parts on one type (usually a struct of its pins
//! and peripherals); [`Hardware`] is then implemented for it automatically. Position and GPS
//! sources that a board lacks return `None`.

use crate::scale::{AdcRaw, Duty};
use crate::wire::response::{Gps, GpsPrecise, Position};

/// The four motors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Motor {
    /// Left track.
    Left,
    /// Right track.
    Right,
    /// Turret rotation.
    Rotate,
    /// Cannon elevation.
    Elevate,
}

impl Motor {
    /// Every motor.
    pub const ALL: [Motor; 4] = [Motor::Left, Motor::Right, Motor::Rotate, Motor::Elevate];

    /// This motor's place in [`Motor::ALL`] (0 to 3), for a board or a test that keeps a value
    /// per motor in an array.
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// The switched outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Output {
    /// Laser sight.
    Laser,
    /// Infrared emitter.
    Ir,
    /// Cannon trigger (high for the pulse).
    Cannon,
    /// Front lights.
    FrontLight,
    /// Rear lights.
    RearLight,
    /// Battery relay (motor power).
    Relay,
}

impl Output {
    /// Every output.
    pub const ALL: [Output; 6] = [
        Output::Laser,
        Output::Ir,
        Output::Cannon,
        Output::FrontLight,
        Output::RearLight,
        Output::Relay,
    ];

    /// This output's place in [`Output::ALL`] (0 to 5), for a board or a test that keeps a
    /// value per output in an array.
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// Motor drivers taking a signed duty (sign = direction).
pub trait Motors {
    /// Drive `motor` at `duty` until told otherwise.
    fn drive(&mut self, motor: Motor, duty: Duty);
}

/// Switched outputs.
pub trait Outputs {
    /// Set `output` on (`true`) or off.
    fn set(&mut self, output: Output, on: bool);
}

/// The battery voltage divider's ADC.
pub trait BatteryAdc {
    /// The latest conversion, or `None` when none is ready (the controller tries again at the
    /// next tick).
    fn sample(&mut self) -> Option<AdcRaw>;
}

/// Where 0xE1's position comes from.
pub trait PositionSource {
    /// The current position, `None` when there is no source (reported as 0, 0).
    fn position(&mut self) -> Option<Position> {
        None
    }
}

/// Where 0xE3's and 0xE4's GPS data comes from.
pub trait GpsSource {
    /// The current fix, `None` when there is no receiver (reported as no fix).
    fn gps(&mut self) -> Option<Gps> {
        None
    }

    /// The current fix at 0xE4's precision (**ext**); by default 0xE3's values, rescaled.
    fn gps_precise(&mut self) -> Option<GpsPrecise> {
        self.gps().map(GpsPrecise::from)
    }
}

/// The MCU's hardware watchdog.
pub trait Watchdog {
    /// Restart the watchdog's timeout. Called only while the supervisor allows it.
    fn feed(&mut self);
}

/// Everything the controller drives and reads.
pub trait Hardware: Motors + Outputs + BatteryAdc + PositionSource + GpsSource + Watchdog {}

impl<T: Motors + Outputs + BatteryAdc + PositionSource + GpsSource + Watchdog> Hardware for T {}

/// Why the MCU last reset, read by the board at boot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u8)]
pub enum ResetCause {
    /// 0: power on, or unknown.
    #[default]
    PowerOn = 0,
    /// 1: the external reset pin.
    External = 1,
    /// 2: the brown-out detector.
    BrownOut = 2,
    /// 3: the hardware watchdog: the main loop stalled (spec §9.1).
    Watchdog = 3,
    /// 4: a reset the firmware asked for (e.g. the RP2040's forced watchdog reset).
    Software = 4,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_is_the_place_in_all() {
        for (i, m) in Motor::ALL.into_iter().enumerate() {
            assert_eq!(m.index(), i);
        }
        for (i, o) in Output::ALL.into_iter().enumerate() {
            assert_eq!(o.index(), i);
        }
    }

    /// A board with neither source, as the module docs promise: `None` from both, so the
    /// controller reports position 0, 0 and no fix.
    #[test]
    fn sources_a_board_lacks_say_none() {
        struct Bare;
        impl PositionSource for Bare {}
        impl GpsSource for Bare {}
        assert_eq!(Bare.position(), None);
        assert_eq!(Bare.gps(), None);
        assert_eq!(Bare.gps_precise(), None);
    }
}
