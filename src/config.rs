//! Configuration: the spec's values as defaults, in one place.

use crate::scale::AdcScale;
use crate::wire::response::BatteryType;
use core::fmt;
use core::marker::PhantomData;

/// The hull controller's configuration. [`Config::DEFAULT`] holds the values of spec §8 and
/// docs/protocol.md §2–3, each with its source.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Config {
    /// 7-bit bus address (spec §1: 0x08). Used for the PEC (docs/protocol.md §5).
    pub address: u8,
    /// Motor update interval in ms (spec §8: 20).
    pub motor_interval_ms: u16,
    /// Largest change of a motor's speed per tick, in % (docs/protocol.md §2: 5).
    pub ramp_step: u8,
    /// Speeds below this magnitude drive the tracks at 0, in % (docs/protocol.md §2: 20).
    pub track_threshold: u8,
    /// Speeds below this magnitude drive a turret motor at 0, in % (docs/protocol.md §2: 25).
    pub turret_threshold: u8,
    /// Nominal battery voltage for compensation, in cV (docs/protocol.md §2: 12.0 V).
    pub nominal_cv: u16,
    /// Battery check interval in ms (spec §8: 2000), at most
    /// [`Config::MAX_BATTERY_INTERVAL_MS`].
    pub battery_interval_ms: u16,
    /// Samples in the battery moving average, 1…=[`Config::MAX_BATTERY_WINDOW`]
    /// (docs/protocol.md §8: 5).
    pub battery_window: u8,
    /// ADC to centivolts: the ADC's resolution and reference and the battery divider (spec
    /// §6.2: 10 bits, Vref 5 V, R1 100 kΩ, R2 22 kΩ; see [`AdcScale::with_resolution`]).
    pub adc_scale: AdcScale,
    /// Voltage fault below this, in cV (docs/protocol.md §3: 6.0 V).
    pub cutoff_cv: u16,
    /// The fault clears above cut-off + this, in cV (docs/protocol.md §3: 0.3 V).
    pub hysteresis_cv: u16,
    /// Battery status "low" below this, in cV (this crate: cut-off + 10 %, 6.6 V).
    pub low_warning_cv: u16,
    /// Battery chemistry reported in 0xE0 (default: unknown).
    pub battery_type: BatteryType,
    /// Cannon cooldown from the end of a pulse, in ms (spec §8: 2000).
    pub cannon_cooldown_ms: u16,
    /// Half period of BLINK, in ms (spec §8: 500 on, 500 off).
    pub blink_interval_ms: u16,
    /// An open transaction older than this is abandoned, in ms (docs/protocol.md §3: SMBus 35).
    pub i2c_timeout_ms: u16,
    /// The hardware watchdog's timeout, in ms (spec §8: 1 s). The supervisor withholds the
    /// feed once the motor tick is late by half of it.
    pub watchdog_timeout_ms: u16,
}

impl Config {
    /// The largest battery moving-average window.
    pub const MAX_BATTERY_WINDOW: u8 = 16;

    /// The longest battery check interval: two samples (the fewest that trip the voltage
    /// fault) within [`crate::machines::BATTERY_TRIP_MS`], so that a sustained low battery
    /// trips within the protocol's 10 s (docs/protocol.md §3).
    pub const MAX_BATTERY_INTERVAL_MS: u16 = 4_500;

    /// The spec's values.
    pub const DEFAULT: Config = Config {
        address: 0x08,
        motor_interval_ms: 20,
        ramp_step: 5,
        track_threshold: 20,
        turret_threshold: 25,
        nominal_cv: 1200,
        battery_interval_ms: 2000,
        battery_window: 5,
        adc_scale: AdcScale::DEFAULT,
        cutoff_cv: 600,
        hysteresis_cv: 30,
        low_warning_cv: 660,
        battery_type: BatteryType::Unknown,
        cannon_cooldown_ms: 2000,
        blink_interval_ms: 500,
        i2c_timeout_ms: 35,
        watchdog_timeout_ms: 1000,
    };

    /// Checks every field; the controller takes only a checked configuration.
    pub const fn check(&self) -> Result<(), ConfigError> {
        if self.address < 0x08 || self.address > 0x77 {
            return Err(ConfigError::Address);
        }
        if self.motor_interval_ms == 0
            || self.battery_interval_ms == 0
            || self.blink_interval_ms == 0
            || self.i2c_timeout_ms == 0
            || self.watchdog_timeout_ms == 0
        {
            return Err(ConfigError::ZeroInterval);
        }
        if self.ramp_step == 0 || self.ramp_step > 100 {
            return Err(ConfigError::RampStep);
        }
        if self.track_threshold > 100 || self.turret_threshold > 100 {
            return Err(ConfigError::Threshold);
        }
        if self.battery_window == 0 || self.battery_window > Self::MAX_BATTERY_WINDOW {
            return Err(ConfigError::BatteryWindow);
        }
        if self.battery_interval_ms > Self::MAX_BATTERY_INTERVAL_MS {
            return Err(ConfigError::BatteryInterval);
        }
        if self.nominal_cv == 0 {
            return Err(ConfigError::Voltage);
        }
        if self.cutoff_cv as u32 + self.hysteresis_cv as u32 > u16::MAX as u32 {
            return Err(ConfigError::Voltage);
        }
        Ok(())
    }
}

/// Where a [`Controller`](crate::Controller) reads its configuration: a [`Config`] it keeps
/// (the default, [`Controller::new`](crate::Controller::new)), or a zero-sized [`Fixed`] whose
/// configuration is a constant ([`Controller::fixed`](crate::Controller::fixed)), which lets
/// the compiler fold every threshold and interval into the code (smaller on an 8-bit MCU).
pub trait ConfigSource {
    /// The configuration.
    fn config(&self) -> &Config;
}

impl ConfigSource for Config {
    #[inline(always)]
    fn config(&self) -> &Config {
        self
    }
}

/// A configuration known at compile time, for [`Fixed`].
pub trait ConstConfig {
    /// The configuration; [`Controller::fixed`](crate::Controller::fixed) checks it like any
    /// other ([`Config::check`]).
    const CONFIG: Config;
}

/// The [`ConfigSource`] of `K::CONFIG`: a constant, so it takes no RAM and its values fold.
pub struct Fixed<K>(PhantomData<K>);

impl<K> Fixed<K> {
    /// The source of `K::CONFIG`.
    pub const fn new() -> Fixed<K> {
        Fixed(PhantomData)
    }
}

impl<K> Default for Fixed<K> {
    fn default() -> Self {
        Fixed::new()
    }
}

impl<K> Clone for Fixed<K> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<K> Copy for Fixed<K> {}

impl<K> fmt::Debug for Fixed<K> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Fixed")
    }
}

#[cfg(feature = "defmt")]
impl<K> defmt::Format for Fixed<K> {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "Fixed")
    }
}

impl<K: ConstConfig> ConfigSource for Fixed<K> {
    #[inline(always)]
    fn config(&self) -> &Config {
        const { &K::CONFIG }
    }
}

impl Default for Config {
    fn default() -> Self {
        Config::DEFAULT
    }
}

/// A configuration field out of range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ConfigError {
    /// The address is not a 7-bit non-reserved address (0x08…=0x77).
    Address,
    /// An interval or timeout is 0.
    ZeroInterval,
    /// The ramp step is not within 1…=100.
    RampStep,
    /// A threshold is above 100 %.
    Threshold,
    /// The battery window is not within 1…=16.
    BatteryWindow,
    /// The battery check interval is over [`Config::MAX_BATTERY_INTERVAL_MS`].
    BatteryInterval,
    /// The nominal voltage is 0, or cut-off + hysteresis overflows.
    Voltage,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ConfigError::Address => "address outside 0x08..=0x77",
            ConfigError::ZeroInterval => "an interval is zero",
            ConfigError::RampStep => "ramp step outside 1..=100",
            ConfigError::Threshold => "threshold above 100 %",
            ConfigError::BatteryWindow => "battery window outside 1..=16",
            ConfigError::BatteryInterval => "battery check interval over 4500 ms",
            ConfigError::Voltage => "nominal voltage zero or cut-off out of range",
        })
    }
}

impl core::error::Error for ConfigError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid() {
        assert_eq!(Config::DEFAULT.check(), Ok(()));
    }

    #[test]
    fn errors_and_fixed_print() {
        use std::format;
        assert_eq!(
            format!("{}", ConfigError::BatteryWindow),
            "battery window outside 1..=16"
        );
        assert_eq!(format!("{:?}", Fixed::<()>::new()), "Fixed");
    }

    /// Every rule at its edges: the last value accepted and the first rejected, on each side
    /// (and 0x80, the first address past 7 bits).
    #[test]
    fn every_rule_at_its_edges() {
        type Set = fn(&mut Config, u16);
        /// A rule: its name, how to set the field, values accepted, values rejected, the error.
        type Rule = (
            &'static str,
            Set,
            &'static [u16],
            &'static [u16],
            ConfigError,
        );
        let rules: [Rule; 14] = [
            (
                "address",
                |c, v| c.address = v as u8,
                &[0x08, 0x77],
                &[0x07, 0x78, 0x80, 0],
                ConfigError::Address,
            ),
            (
                "motor",
                |c, v| c.motor_interval_ms = v,
                &[1],
                &[0],
                ConfigError::ZeroInterval,
            ),
            (
                "battery",
                |c, v| c.battery_interval_ms = v as _,
                &[1],
                &[0],
                ConfigError::ZeroInterval,
            ),
            (
                "battery interval",
                |c, v| c.battery_interval_ms = v as _,
                &[Config::MAX_BATTERY_INTERVAL_MS],
                &[Config::MAX_BATTERY_INTERVAL_MS + 1, u16::MAX],
                ConfigError::BatteryInterval,
            ),
            (
                "blink",
                |c, v| c.blink_interval_ms = v,
                &[1],
                &[0],
                ConfigError::ZeroInterval,
            ),
            (
                "i2c",
                |c, v| c.i2c_timeout_ms = v,
                &[1],
                &[0],
                ConfigError::ZeroInterval,
            ),
            (
                "watchdog",
                |c, v| c.watchdog_timeout_ms = v,
                &[1],
                &[0],
                ConfigError::ZeroInterval,
            ),
            (
                "ramp",
                |c, v| c.ramp_step = v as u8,
                &[1, 100],
                &[0, 101],
                ConfigError::RampStep,
            ),
            (
                "track",
                |c, v| c.track_threshold = v as u8,
                &[0, 100],
                &[101],
                ConfigError::Threshold,
            ),
            (
                "turret",
                |c, v| c.turret_threshold = v as u8,
                &[0, 100],
                &[101],
                ConfigError::Threshold,
            ),
            (
                "window",
                |c, v| c.battery_window = v as u8,
                &[1, Config::MAX_BATTERY_WINDOW as u16],
                &[0, Config::MAX_BATTERY_WINDOW as u16 + 1],
                ConfigError::BatteryWindow,
            ),
            (
                "nominal",
                |c, v| c.nominal_cv = v,
                &[1],
                &[0],
                ConfigError::Voltage,
            ),
            // cut-off + hysteresis must fit in u16 (hysteresis at its default).
            (
                "cut-off",
                |c, v| c.cutoff_cv = v,
                &[u16::MAX - Config::DEFAULT.hysteresis_cv],
                &[u16::MAX - Config::DEFAULT.hysteresis_cv + 1],
                ConfigError::Voltage,
            ),
            (
                "hysteresis",
                |c, v| c.hysteresis_cv = v,
                &[u16::MAX - Config::DEFAULT.cutoff_cv],
                &[u16::MAX - Config::DEFAULT.cutoff_cv + 1, u16::MAX],
                ConfigError::Voltage,
            ),
        ];
        for (name, set, ok, bad, error) in rules {
            let ok = ok.iter().map(|&v| (v, Ok(())));
            for (v, want) in ok.chain(bad.iter().map(|&v| (v, Err(error)))) {
                let mut c = Config::DEFAULT;
                set(&mut c, v);
                assert_eq!(c.check(), want, "{name} {v}");
            }
        }
    }
}
