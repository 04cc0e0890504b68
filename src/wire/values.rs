//! Checked values carried by commands: every type here can only hold what the protocol allows.

/// A signed percentage, −100…=+100.
///
/// The wire carries it as [`WireScale`]; the motor maps work on it directly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Percent(i8);

impl Percent {
    /// 0 %.
    pub const ZERO: Percent = Percent(0);
    /// +100 %.
    pub const MAX: Percent = Percent(100);
    /// −100 %.
    pub const MIN: Percent = Percent(-100);

    /// `Some` when `value` is within −100…=+100.
    pub const fn new(value: i8) -> Option<Percent> {
        if value >= -100 && value <= 100 {
            Some(Percent(value))
        } else {
            None
        }
    }

    /// Saturates `value` into −100…=+100. Used only where the protocol itself says
    /// "clamped" (the arcade mix of docs/protocol.md §2), never for input from the bus.
    pub const fn saturating(value: i16) -> Percent {
        if value > 100 {
            Percent(100)
        } else if value < -100 {
            Percent(-100)
        } else {
            Percent(value as i8)
        }
    }

    /// `value` clamped into −100…=+100, in 8-bit arithmetic (the maps of [`crate::scale`]).
    pub(crate) const fn clamped(value: i8) -> Percent {
        Percent(if value > 100 {
            100
        } else if value < -100 {
            -100
        } else {
            value
        })
    }

    /// The percentage, −100…=+100.
    pub const fn get(self) -> i8 {
        self.0
    }

    /// The magnitude, 0…=100.
    pub const fn magnitude(self) -> u8 {
        self.0.unsigned_abs()
    }

    /// The same value on the 0–200 wire scale (`percent + 100`).
    pub const fn to_wire(self) -> WireScale {
        WireScale((self.0 as i16 + 100) as u8)
    }
}

#[cfg(feature = "arbitrary")]
impl<'a> arbitrary::Arbitrary<'a> for Percent {
    fn arbitrary(u: &mut arbitrary::Unstructured<'a>) -> arbitrary::Result<Self> {
        Ok(Percent(u.int_in_range(-100..=100)?))
    }
}

/// A data byte on the spec's 0–200 scale, 100 being neutral (spec §2, §6.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct WireScale(u8);

impl WireScale {
    /// The neutral point, 100 (0 %).
    pub const NEUTRAL: WireScale = WireScale(100);

    /// `Some` when `raw` is within 0…=200.
    pub const fn new(raw: u8) -> Option<WireScale> {
        if raw <= 200 {
            Some(WireScale(raw))
        } else {
            None
        }
    }

    /// The byte as sent on the bus.
    pub const fn raw(self) -> u8 {
        self.0
    }

    /// The percentage it stands for: `raw − 100` (spec §6.1).
    pub const fn to_percent(self) -> Percent {
        Percent((self.0 as i16 - 100) as i8)
    }
}

/// A signed percentage in units of 0.01 %, −10000…=+10000 (the 16-bit parameter
/// extension of docs/protocol.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CentiPercent(i16);

impl CentiPercent {
    /// `Some` when `value` is within −10000…=+10000.
    pub const fn new(value: i16) -> Option<CentiPercent> {
        if value >= -10000 && value <= 10000 {
            Some(CentiPercent(value))
        } else {
            None
        }
    }

    /// The value in 0.01 %.
    pub const fn get(self) -> i16 {
        self.0
    }

    /// Rounded to the nearest whole percent (half away from zero).
    pub const fn to_percent(self) -> Percent {
        let v = self.0;
        let r = if v >= 0 {
            (v + 50) / 100
        } else {
            (v - 50) / 100
        };
        Percent(r as i8)
    }
}

#[cfg(feature = "arbitrary")]
impl<'a> arbitrary::Arbitrary<'a> for CentiPercent {
    fn arbitrary(u: &mut arbitrary::Unstructured<'a>) -> arbitrary::Result<Self> {
        Ok(CentiPercent(u.int_in_range(-10000..=10000)?))
    }
}

/// Mode of a light (spec §3.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub enum LightMode {
    /// 0: off.
    #[default]
    Off,
    /// 1: on.
    On,
    /// 2: blinking, 500 ms on / 500 ms off.
    Blink,
}

impl LightMode {
    /// The mode for a data byte, `None` when out of range.
    pub const fn from_raw(raw: u8) -> Option<LightMode> {
        match raw {
            0 => Some(LightMode::Off),
            1 => Some(LightMode::On),
            2 => Some(LightMode::Blink),
            _ => None,
        }
    }

    /// The data byte.
    pub const fn raw(self) -> u8 {
        self as u8
    }
}

/// The four speed axes a master sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub enum Axis {
    /// Tracks forward/backward (0x20).
    Move,
    /// Tracks turn, positive to the right (0x21).
    Turn,
    /// Turret rotation (0x10).
    Rotate,
    /// Cannon elevation (0x11).
    Elevate,
}

/// The two lights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub enum Light {
    /// Front lights (0x40).
    Front,
    /// Rear lights (0x41).
    Rear,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_scale_table_of_spec_6_1() {
        for (raw, pct) in [(0u8, -100i8), (50, -50), (100, 0), (150, 50), (200, 100)] {
            assert_eq!(WireScale::new(raw).unwrap().to_percent().get(), pct);
            assert_eq!(Percent::new(pct).unwrap().to_wire().raw(), raw);
        }
        assert_eq!(WireScale::new(201), None);
        assert_eq!(WireScale::new(255), None);
    }

    #[test]
    fn percent_bounds() {
        assert!(Percent::new(101).is_none());
        assert!(Percent::new(-101).is_none());
        assert_eq!(Percent::saturating(250).get(), 100);
        assert_eq!(Percent::saturating(-250).get(), -100);
        assert_eq!(Percent::new(-100).unwrap().magnitude(), 100);
        assert_eq!(Percent::new(-100), Some(Percent::MIN));
        assert_eq!(Percent::new(100), Some(Percent::MAX));
        assert_eq!(Percent::new(0), Some(Percent::ZERO));
        for (v, s) in [(-101, -100), (-100, -100), (7, 7), (100, 100), (101, 100)] {
            assert_eq!(Percent::saturating(v).get(), s, "{v}");
        }
    }

    #[test]
    fn centi_percent_rounds_half_away() {
        assert_eq!(CentiPercent::new(149).unwrap().to_percent().get(), 1);
        assert_eq!(CentiPercent::new(150).unwrap().to_percent().get(), 2);
        assert_eq!(CentiPercent::new(-150).unwrap().to_percent().get(), -2);
        assert_eq!(CentiPercent::new(10000).unwrap().to_percent().get(), 100);
        assert!(CentiPercent::new(10001).is_none());
    }

    #[test]
    fn light_modes() {
        assert_eq!(LightMode::from_raw(2), Some(LightMode::Blink));
        assert_eq!(LightMode::from_raw(3), None);
        assert_eq!(LightMode::Blink.raw(), 2);
    }
}
