//! Scaling maps, all in integer arithmetic (docs/protocol.md §2, §8).
//!
//! Designed for the ATmega328P: no `u32` division from the compiler's runtime library (about
//! 1.1 KB of flash there) and no `u64` multiplication or division: every run-time division
//! (the PWM duty, the battery average, [`div_round`]) goes through one shift-and-subtract
//! routine, which keeps its remainder and quotient in one `u64` register pair (shifts,
//! compares and subtractions only), for as many quotient bits as the division needs (the
//! duty's 8, the others' 32). No `u32` multiplication from the runtime library either
//! (three routines, 84 B there): the duty's and the ADC conversion's go through one
//! shift-and-add routine on AVR.
//!
//! No function here panics: every division has a non-zero divisor by construction.

use crate::wire::Percent;

/// Quotient and remainder of `n / d`; `(u32::MAX, 0)` when `d` is 0 or above 2³¹ (no caller
/// comes near).
///
/// On AVR this is a shift-and-subtract division: the compiler's `u32` division costs about
/// 1.1 KB of flash there. Elsewhere it is the native division, with the same results.
#[inline]
pub const fn div_rem(n: u32, d: u32) -> (u32, u32) {
    if d == 0 || d > 1 << 31 {
        return (u32::MAX, 0);
    }
    if cfg!(target_arch = "avr") {
        div_rem_shift(n, d)
    } else {
        (n / d, n % d)
    }
}

/// [`div_rem`] by shift-and-subtract, small on an 8-bit MCU. Tested against the native
/// division on the host.
pub(crate) const fn div_rem_shift(n: u32, d: u32) -> (u32, u32) {
    if d == 0 || d > 1 << 31 {
        return (u32::MAX, 0);
    }
    let q = quotient_shift(n, d);
    (q, n.wrapping_sub(q.wrapping_mul(d)))
}

/// The quotient `n / d`; `u32::MAX` when `d` is 0 or above 2³¹ (as [`div_rem`]). What the
/// crate's own divisions of a 32-bit quotient use (the extensions' diagnostics): on AVR one call
/// of [`quotient_shift`], whose result comes back in registers.
#[inline]
#[cfg_attr(not(feature = "ext"), allow(dead_code))]
pub(crate) const fn div(n: u32, d: u32) -> u32 {
    if d == 0 || d > 1 << 31 {
        return u32::MAX;
    }
    if cfg!(target_arch = "avr") {
        quotient_shift(n, d)
    } else {
        n / d
    }
}

/// `n / d` capped at 255, for 0 < `d` ≤ 2³¹; 255 when `d` is 0. Eight steps of
/// [`shift_subtract`] where [`quotient_shift`]'s whole quotient takes 32 (the duty's; a motor
/// tick works out four). The same code on every target, so that the host's tests test the
/// AVR's. Never a panic: above 2³¹ the result is unspecified.
#[inline(always)]
const fn quotient_u8(n: u32, d: u32) -> u8 {
    // ⌊n / 256⌋ ≥ d: the quotient is above 255. Otherwise n's high 24 bits are below d, as
    // `shift_subtract`'s high half must be, and its low 8 bits are left for the 8 steps.
    if n >> 8 >= d {
        255
    } else {
        shift_subtract((n as u64) << 24, d, 8) as u8
    }
}

/// `n / d` for a quotient below 2¹⁶ (`n` < `d` × 2¹⁶, so `d` > 0), `d` ≤ 2³¹: 16 steps of
/// [`shift_subtract`] where [`quotient_shift`] takes 32 (the battery average's: a sum of at most
/// 16 samples of 16 bits over their number). The same code on every target, so that the host's
/// tests test the AVR's. Never a panic; outside its range the result is unspecified.
#[inline(always)]
pub(crate) const fn quotient_u16(n: u32, d: u32) -> u16 {
    // n's high 16 bits are below d, as `shift_subtract`'s high half must be; its low 16 bits
    // are left for the 16 steps.
    shift_subtract((n as u64) << 16, d, 16) as u16
}

/// `n / d` for 0 < `d` ≤ 2³¹ by shift-and-subtract: 32 steps of [`shift_subtract`].
#[inline(always)]
const fn quotient_shift(n: u32, d: u32) -> u32 {
    shift_subtract(n as u64, d, 32)
}

/// `steps` shift-and-subtract steps by `d` (0 < `d` ≤ 2³¹) of `x`, whose high half (the
/// remainder so far) is below `d`: the low half then holds ⌊x / (d × 2^(32 − steps))⌋ in its
/// low `steps` bits, below the bits of `x` not yet divided. Never inlined, so a firmware holds
/// one copy for every division.
#[inline(never)]
const fn shift_subtract(mut x: u64, d: u32, steps: u8) -> u32 {
    // One 64-bit register pair: the remainder in the high half, the dividend in the low half,
    // where the quotient's bits shift in as the dividend's shift out: a fixed one-bit shift per
    // step (a shift by a variable amount is a loop on AVR). The remainder stays below d ≤ 2^31
    // before each shift, so nothing shifts out of the top. The remainder is compared and reduced as the
    // `u32` high half alone (on AVR a 64-bit compare and subtract is longer).
    let mut i: u8 = 0;
    while i < steps {
        x = x.wrapping_add(x);
        let r = (x >> 32) as u32;
        if r >= d {
            x = (((r - d) as u64) << 32) | (x as u32 as u64) | 1;
        }
        i += 1;
    }
    x as u32
}

/// `a × b`, wrapping. On AVR this is [`mul_shift`]: the compiler's `u32` multiplication there
/// is a call into three runtime routines (84 B of flash). Elsewhere it is the native
/// multiplication, with the same results.
#[inline]
const fn mul(a: u32, b: u16) -> u32 {
    if cfg!(target_arch = "avr") {
        mul_shift(a, b)
    } else {
        a.wrapping_mul(b as u32)
    }
}

/// `a × b`, wrapping, by shift-and-add over the bits of `b` (one step per bit up to its
/// highest one); never inlined, so a firmware holds one copy. Tested against the native
/// multiplication on the host.
#[inline(never)]
const fn mul_shift(mut a: u32, mut b: u16) -> u32 {
    let mut product: u32 = 0;
    loop {
        if b & 1 != 0 {
            product = product.wrapping_add(a);
        }
        b >>= 1;
        if b == 0 {
            return product;
        }
        a = a.wrapping_add(a);
    }
}

/// Rounded `n / d` (half up), computed without overflow; `u32::MAX` when `d` is 0.
pub const fn div_round(n: u32, d: u16) -> u32 {
    let (q, r) = div_rem(n, d as u32);
    if d != 0 && r * 2 >= d as u32 && q < u32::MAX {
        q + 1
    } else {
        q
    }
}

/// The arcade mix of the two held track axes: left = move + turn, right = move − turn,
/// each clamped to ±100 % (docs/protocol.md §2).
pub const fn mix(move_: Percent, turn: Percent) -> (Percent, Percent) {
    // In 16 bits, clamped to ±100 and back to 8 (on AVR an 8-bit saturating add is longer).
    let m = move_.get() as i16;
    let t = turn.get() as i16;
    (
        Percent::clamped(clamp_100(m + t)),
        Percent::clamped(clamp_100(m - t)),
    )
}

/// `v` clamped to ±100, as an `i8`.
const fn clamp_100(v: i16) -> i8 {
    if v > 100 {
        100
    } else if v < -100 {
        -100
    } else {
        v as i8
    }
}

/// One ramp step: `current` moves toward `target` by at most `step` percent.
///
/// Not inlined: a motor tick ramps four motors, and one copy called four times is smaller on
/// AVR.
#[inline(never)]
pub const fn ramp(current: Percent, target: Percent, step: u8) -> Percent {
    ramp_step(current, target.get(), step)
}

/// [`ramp`] toward `target` clamped to ±100 first: the motor tick's, which passes the arcade
/// mix's sums unclamped ([`mix`] clamps them the same way), so that the clamp is in one called
/// copy. Not inlined, as [`ramp`].
#[inline(never)]
pub(crate) const fn ramp_toward(current: Percent, target: i16, step: u8) -> Percent {
    ramp_step(current, clamp_100(target), step)
}

#[inline(always)]
const fn ramp_step(current: Percent, target: i8, step: u8) -> Percent {
    // In 8 bits (an AVR register): the distance |target − current| ≤ 200 fits a `u8`, and the
    // result lies between `current` and `target`, so the wrapping byte arithmetic is exact.
    let (c, t) = (current.get() as u8, target as u8);
    let next = if target > current.get() {
        let d = t.wrapping_sub(c);
        c.wrapping_add(if d > step { step } else { d })
    } else {
        let d = c.wrapping_sub(t);
        c.wrapping_sub(if d > step { step } else { d })
    };
    Percent::clamped(next as i8)
}

/// A speed whose magnitude is below `threshold` percent drives 0.
pub const fn deadband(speed: Percent, threshold: u8) -> Percent {
    if speed.magnitude() < threshold {
        Percent::ZERO
    } else {
        speed
    }
}

/// Battery compensation factor nominal / measured, clamped to 0.8…1.3, kept as an exact
/// fraction so the duty below is exact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Compensation {
    num: u16,
    den: u16,
}

impl Compensation {
    /// No compensation.
    pub const UNITY: Compensation = Compensation { num: 1, den: 1 };
    /// The lower clamp, 0.8.
    pub const MIN: Compensation = Compensation { num: 4, den: 5 };
    /// The upper clamp, 1.3.
    pub const MAX: Compensation = Compensation { num: 13, den: 10 };

    /// nominal / measured, clamped to 0.8…1.3 (docs/protocol.md §2); no reading (0) is the upper
    /// clamp.
    pub const fn new(nominal_cv: u16, measured_cv: u16) -> Compensation {
        let (n, m) = (nominal_cv as u32, measured_cv as u32);
        if n * 10 >= m * 13 {
            Self::MAX
        } else if n * 5 <= m * 4 {
            Self::MIN
        } else {
            Compensation {
                num: nominal_cv,
                den: measured_cv,
            }
        }
    }

    /// The factor as (numerator, denominator).
    pub const fn fraction(self) -> (u16, u16) {
        (self.num, self.den)
    }

    /// The duty's multiplier and divisor for this factor, 255 × numerator and 100 ×
    /// denominator ([`duty`]): a motor tick works them out once for its four motors.
    pub(crate) const fn duty_terms(self) -> (u32, u32) {
        (mul(self.num as u32, 255), mul(self.den as u32, 100))
    }

    /// [`Compensation::duty_terms`] by the compiler's multiplication, for constants.
    const fn exact_duty_terms(self) -> (u32, u32) {
        (self.num as u32 * 255, self.den as u32 * 100)
    }
}

/// [`Compensation::new`] for one nominal voltage, with its upper clamp turned into a threshold
/// on the measured voltage, so that a motor tick compares instead of multiplying (`u32`
/// multiplications are calls on AVR), and the factor's duty terms
/// ([`Compensation::duty_terms`]) worked out for each clamp in advance. The controller builds
/// it at each motor tick from its configuration: with a constant configuration
/// ([`crate::config::Fixed`]) the threshold and the terms are constants, and nothing is kept in
/// RAM.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub(crate) struct CompensationFor {
    /// Measured at or below this: the upper clamp (nominal × 10 ≥ measured × 13 ⇔
    /// measured ≤ ⌊10 × nominal / 13⌋).
    max_up_to: u16,
    /// 255 × nominal, the duty's multiplier between the clamps.
    multiplier: u32,
}

impl CompensationFor {
    /// The duty terms of no compensation (no reading yet).
    pub(crate) const UNITY_TERMS: (u32, u32) = Compensation::UNITY.exact_duty_terms();
    /// The duty terms of the clamps.
    const MAX_TERMS: (u32, u32) = Compensation::MAX.exact_duty_terms();
    const MIN_TERMS: (u32, u32) = Compensation::MIN.exact_duty_terms();

    /// The threshold and multiplier for `nominal_cv`.
    pub(crate) const fn new(nominal_cv: u16) -> CompensationFor {
        CompensationFor {
            max_up_to: (nominal_cv as u32 * 10 / 13) as u16,
            multiplier: nominal_cv as u32 * 255,
        }
    }

    /// `Compensation::new(nominal_cv, measured_cv).duty_terms()`, for the `nominal_cv` given
    /// to `new`.
    pub(crate) const fn duty_terms(&self, nominal_cv: u16, measured_cv: u16) -> (u32, u32) {
        let (n, m) = (nominal_cv as u32, measured_cv as u32);
        if measured_cv <= self.max_up_to {
            Self::MAX_TERMS
        } else if (n << 2) + n <= m << 2 {
            // nominal × 5 ≤ measured × 4, in shifts and an add.
            Self::MIN_TERMS
        } else {
            (self.multiplier, mul(m, 100))
        }
    }
}

/// A signed PWM duty, −255…=+255; the sign is the direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Duty(i16);

impl Duty {
    /// Stopped.
    pub const ZERO: Duty = Duty(0);

    /// `Some` when within −255…=+255.
    pub const fn new(duty: i16) -> Option<Duty> {
        if duty >= -255 && duty <= 255 {
            Some(Duty(duty))
        } else {
            None
        }
    }

    /// The signed duty.
    pub const fn get(self) -> i16 {
        self.0
    }

    /// The 8-bit compare value, 0…=255.
    pub const fn magnitude(self) -> u8 {
        self.0.unsigned_abs() as u8
    }

    /// True for forward (positive) drive.
    pub const fn is_forward(self) -> bool {
        self.0 > 0
    }
}

/// PWM duty of a speed: ⌊|speed| × compensation × 255 / 100⌋, the sign as direction, at most
/// 255 (docs/protocol.md §2), exactly.
///
/// |speed| × 255 × numerator fits a `u32` (25 500 × 65 535 < 2³²); on AVR the multiplication
/// is a shift-and-add and the division a shift-and-subtract (as [`div_rem`]'s).
pub const fn duty(speed: Percent, compensation: Compensation) -> Duty {
    let (multiplier, divisor) = compensation.duty_terms();
    duty_of(speed, multiplier, divisor)
}

/// [`duty`] with the factor's terms of [`Compensation::duty_terms`].
pub(crate) const fn duty_of(speed: Percent, multiplier: u32, divisor: u32) -> Duty {
    let n = mul(multiplier, speed.magnitude() as u16);
    // The divisor, 100 × a denominator of 1…=65,535, is in `quotient_u8`'s range.
    let d = quotient_u8(n, divisor) as i16;
    if speed.get() < 0 {
        Duty(-d)
    } else {
        Duty(d)
    }
}

/// An ADC reading: 0…=1023 from a 10-bit ADC ([`AdcRaw::new`]), or up to 4095 from an ADC
/// of up to 12 bits ([`AdcRaw::with_bits`], [`AdcScale::reading`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AdcRaw(u16);

impl AdcRaw {
    /// The full-scale reading of a 10-bit ADC (spec §6.2).
    pub const MAX: u16 = 1023;

    /// The widest ADC a reading may come from, in bits.
    pub const MAX_BITS: u8 = 12;

    /// A 10-bit reading: `Some` when within 0…=1023.
    pub const fn new(raw: u16) -> Option<AdcRaw> {
        Self::with_bits(raw, 10)
    }

    /// A reading of a `bits`-bit ADC: `Some` when `bits` is 1…=12 and `raw` below 2^`bits`.
    pub const fn with_bits(raw: u16, bits: u8) -> Option<AdcRaw> {
        if bits == 0 || bits > Self::MAX_BITS || raw >> bits != 0 {
            None
        } else {
            Some(AdcRaw(raw))
        }
    }

    /// The reading.
    pub const fn get(self) -> u16 {
        self.0
    }
}

/// ADC reading → battery centivolts (spec §6.2): V = raw / full × Vref × (R1 + R2) / R2, where
/// full = 2^bits − 1 is the ADC's full-scale reading (1023 for the spec's 10 bits).
///
/// Holds the factor in 1/65536 cV per count, computed once (in a `const` where the board
/// wants it at compile time); each conversion is one `u32` multiply and a shift.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AdcScale {
    q16: u32,
    /// The full-scale reading, 2^bits − 1.
    full: u16,
}

impl AdcScale {
    /// The spec's defaults: a 10-bit ADC, Vref 5.0 V, R1 100 kΩ, R2 22 kΩ (scale ≈ 5.545).
    pub const DEFAULT: AdcScale = match AdcScale::new(5000, 100_000, 22_000) {
        Some(s) => s,
        None => AdcScale { q16: 0, full: 1023 },
    };

    /// The scale for a 10-bit ADC (spec §6.2) with a reference of `vref_mv` millivolts and a
    /// divider R1 (top), R2 (bottom) in ohms: [`AdcScale::with_resolution`] with 10 bits.
    pub const fn new(vref_mv: u16, r1_ohm: u32, r2_ohm: u32) -> Option<AdcScale> {
        Self::with_resolution(10, vref_mv, r1_ohm, r2_ohm)
    }

    /// The scale for a `bits`-bit ADC (full scale 2^`bits` − 1) with a reference of `vref_mv`
    /// millivolts and a divider R1 (top), R2 (bottom) in ohms. `None` when `bits` is outside
    /// 1…=12, R2 is 0, Vref is 0, or full scale would exceed 655.35 V.
    pub const fn with_resolution(
        bits: u8,
        vref_mv: u16,
        r1_ohm: u32,
        r2_ohm: u32,
    ) -> Option<AdcScale> {
        if bits == 0 || bits > AdcRaw::MAX_BITS || r2_ohm == 0 || vref_mv == 0 {
            return None;
        }
        let full = (1u128 << bits) - 1;
        // u128: Vref × (R1 + R2) × 2¹⁶ can exceed u64 for legal (if absurd) dividers. Meant for
        // const evaluation (as `Config::DEFAULT` does); at run time on an 8-bit MCU this is
        // costly, and a board computes it once.
        let num = vref_mv as u128 * (r1_ohm as u128 + r2_ohm as u128) * 65536;
        let den = 10 * full * r2_ohm as u128;
        let q16 = (num + den / 2) / den;
        // The largest conversion, full × q16 + 2¹⁵, must fit a u32, and its result a u16.
        let top = q16 * full + 32768;
        if top > u32::MAX as u128 || top >> 16 > u16::MAX as u128 {
            return None;
        }
        Some(AdcScale {
            q16: q16 as u32,
            full: full as u16,
        })
    }

    /// The ADC's full-scale reading, 2^bits − 1 (1023 for 10 bits, 4095 for 12).
    pub const fn full_scale(&self) -> u16 {
        self.full
    }

    /// `raw` as a reading of this scale's ADC: `None` above its full scale.
    pub const fn reading(&self, raw: u16) -> Option<AdcRaw> {
        if raw <= self.full {
            Some(AdcRaw(raw))
        } else {
            None
        }
    }

    /// The reading in centivolts, rounded to the nearest. A reading above this scale's full
    /// scale (one from a wider ADC than this scale's, which [`AdcScale::reading`] refuses)
    /// converts as full scale.
    pub const fn centivolts(&self, raw: AdcRaw) -> u16 {
        let r = if raw.0 > self.full { self.full } else { raw.0 };
        ((mul(self.q16, r) + 32768) >> 16) as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(v: i8) -> Percent {
        Percent::new(v).unwrap()
    }

    #[test]
    fn div_round_matches_the_compiler() {
        for (n, d) in [
            (0u32, 1u16),
            (7, 2),
            (5, 2),
            (307_200, 1201),
            (u32::MAX - 1, 1),
            (u32::MAX, 3),
            (1, 3),
            (u32::MAX, u16::MAX),
        ] {
            let want = ((n as u64 + d as u64 / 2) / d as u64) as u32;
            assert_eq!(div_round(n, d), want, "{n}/{d}");
        }
        assert_eq!(div_round(5, 0), u32::MAX);
        assert_eq!(div_rem(1234567, 10), (123456, 7));
        assert_eq!(div_rem(u32::MAX, 10), (u32::MAX / 10, 5));
        assert_eq!(div_rem(u32::MAX, 1 << 31), (1, (1 << 31) - 1));
        assert_eq!(div_rem(7, 0), (u32::MAX, 0));
        assert_eq!(div_rem_shift(7, 0), (u32::MAX, 0));
        let mut rng = crate::XorShift(0x9E37_79B9);
        for _ in 0..20_000 {
            let x = rng.next();
            let n = x;
            let d = ((x.rotate_left(7) & 0x7FFF_FFFF) >> (x % 31)).max(1);
            assert_eq!(div_rem_shift(n, d), (n / d, n % d), "{n} / {d}");
        }
        assert_eq!(div_rem_shift(u32::MAX, 1 << 31), (1, (1 << 31) - 1));
        assert_eq!(div_rem_shift(u32::MAX, 1), (u32::MAX, 0));
        assert_eq!(quotient_shift(u32::MAX, 3), u32::MAX / 3);
        assert_eq!(div(7, 0), u32::MAX);
        assert_eq!(div(7, (1 << 31) + 1), u32::MAX);
        assert_eq!(div(u32::MAX, 1 << 31), 1);
    }

    #[test]
    fn mul_shift_matches_the_compiler() {
        // Every `b`, for edge and random `a`; then random pairs.
        let mut rng = crate::XorShift(0x9E37_79B9);
        let mut next = || rng.next();
        let mut multiplicands = std::vec![0u32, 1, 2, 100, 255, 306_000, 177_628, u32::MAX];
        multiplicands.extend((0..8).map(|_| next()));
        for a in multiplicands {
            for b in 0..=u16::MAX {
                assert_eq!(mul_shift(a, b), a.wrapping_mul(b as u32), "{a} × {b}");
            }
        }
        for _ in 0..100_000 {
            let (a, b) = (next(), next() as u16);
            assert_eq!(mul_shift(a, b), a.wrapping_mul(b as u32), "{a} × {b}");
            assert_eq!(mul(a, b), a.wrapping_mul(b as u32), "{a} × {b}");
        }
    }

    #[test]
    fn quotient_is_div_in_its_range() {
        let mut rng = crate::XorShift(0x2545_F491);
        for _ in 0..20_000 {
            let x = rng.next();
            let d = (x.rotate_left(11) >> (x % 32)).clamp(1, 1 << 31);
            assert_eq!(quotient_shift(x, d), div(x, d), "{x} / {d}");
        }
        for n in [0, 1, 12_345, u32::MAX] {
            assert_eq!(quotient_shift(n, 0), u32::MAX, "the AVR path at 0");
        }
    }

    #[test]
    fn quotient_u16_is_the_quotient_in_its_range() {
        let mut rng = crate::XorShift(0x0BAD_F00D);
        for _ in 0..100_000 {
            let x = rng.next();
            let d = (x.rotate_left(13) >> (x % 32)).clamp(1, 1 << 31);
            // n below d × 2¹⁶: any n for d ≥ 2¹⁶, else below that bound (and at its top).
            let bound = (d as u64) << 16;
            let n = (x as u64 % bound) as u32;
            let top = (bound - 1).min(u32::MAX as u64) as u32;
            for n in [n, top] {
                assert_eq!(quotient_u16(n, d) as u32, n / d, "{n} / {d}");
            }
        }
        // The battery average's extremes: 16 samples of 65,535 and half the count, over 16.
        assert_eq!(quotient_u16(16 * 65_535 + 8, 16), 65_535);
        assert_eq!(quotient_u16(0, 1), 0);
    }

    #[test]
    fn quotient_u8_is_the_capped_quotient_in_its_range() {
        let capped = |n: u32, d: u32| (n / d).min(255) as u8;
        let mut rng = crate::XorShift(0x2545_F491);
        for _ in 0..100_000 {
            let x = rng.next();
            let d = (x.rotate_left(11) >> (x % 32)).clamp(1, 1 << 31);
            // Any n, and n near 256 × d, where the quotient's 8 bits run out.
            let near = d
                .wrapping_mul(x.rotate_left(5) & 0x1FF)
                .wrapping_add(x >> 29);
            for n in [x, near, x % d.saturating_mul(256)] {
                assert_eq!(quotient_u8(n, d), capped(n, d), "{n} / {d}");
            }
        }
        for d in [1, 2, 100, 6_553_500, (1 << 23) - 1] {
            for n in [
                0,
                d - 1,
                d,
                255 * d - 1,
                255 * d,
                256 * d - 1,
                256 * d,
                u32::MAX,
            ] {
                assert_eq!(quotient_u8(n, d), capped(n, d), "{n} / {d}");
            }
        }
        for n in [0, 1, (1 << 31) - 1, 1 << 31, u32::MAX] {
            assert_eq!(quotient_u8(n, 1 << 31), capped(n, 1 << 31), "{n} / 2^31");
            assert_eq!(quotient_u8(n, 0), 255);
        }
    }

    #[test]
    fn duty_terms_are_255_and_100_times_the_fraction() {
        for (n, m) in [
            (1200u16, 0u16),
            (1200, 1200),
            (1, 1),
            (65_535, 65_535),
            (1200, 1499),
        ] {
            let c = Compensation::new(n, m);
            let (num, den) = c.fraction();
            assert_eq!(c.duty_terms(), (num as u32 * 255, den as u32 * 100));
            assert_eq!(c.duty_terms(), c.exact_duty_terms());
        }
        assert_eq!(
            CompensationFor::UNITY_TERMS,
            Compensation::UNITY.duty_terms()
        );
    }

    #[test]
    fn the_battery_average_rounds_as_div_round() {
        // BatteryMonitor::push rounds its average as div(sum + len / 2, len).
        for d in 1..=16u16 {
            for n in (0..=16 * 65535u32).step_by(997).chain([16 * 65535]) {
                assert_eq!(
                    div(n + (d / 2) as u32, d as u32),
                    div_round(n, d),
                    "{n}/{d}"
                );
            }
        }
    }

    #[test]
    fn mixing_clamps() {
        assert_eq!(mix(p(50), p(0)), (p(50), p(50)));
        assert_eq!(mix(p(50), p(20)), (p(70), p(30)));
        assert_eq!(mix(p(100), p(100)), (p(100), p(0)));
        assert_eq!(mix(p(-100), p(100)), (p(0), p(-100)));
        assert_eq!(mix(p(-80), p(-80)), (p(-100), p(0)));
    }

    #[test]
    fn ramp_steps() {
        assert_eq!(ramp(p(0), p(100), 5), p(5));
        assert_eq!(ramp(p(98), p(100), 5), p(100));
        assert_eq!(ramp(p(0), p(-3), 5), p(-3));
        assert_eq!(ramp(p(-100), p(100), 100), p(0));
    }

    #[test]
    fn ramp_toward_is_ramp_toward_the_clamped_target() {
        // Every current speed, every sum the arcade mix can make, every valid step (and 0).
        for c in -100..=100i8 {
            let current = p(c);
            for target in -200..=200i16 {
                let clamped = Percent::saturating(target);
                for step in 0..=100u8 {
                    assert_eq!(
                        ramp_toward(current, target, step),
                        ramp(current, clamped, step),
                        "{c} {target} {step}"
                    );
                }
            }
        }
    }

    #[test]
    fn deadband_and_duty() {
        assert_eq!(deadband(p(19), 20), p(0));
        assert_eq!(deadband(p(-20), 20), p(-20));
        assert_eq!(duty(p(100), Compensation::UNITY).get(), 255);
        assert_eq!(duty(p(50), Compensation::UNITY).get(), 127);
        assert_eq!(duty(p(-50), Compensation::UNITY).get(), -127);
        assert_eq!(duty(p(0), Compensation::UNITY).get(), 0);
        // 1.3 × 100 % saturates at full duty.
        assert_eq!(duty(p(100), Compensation::new(1200, 600)).get(), 255);
        // 20 % at 12.01 V: 20 × 1200/1201 × 2.55 = 50.96.
        assert_eq!(duty(p(20), Compensation::new(1200, 1201)).get(), 50);
        // 50 % at 10.00 V: exactly 153.
        assert_eq!(duty(p(50), Compensation::new(1200, 1000)).get(), 153);
        // 50 % at 10.07 V: 50 × 1200/1007 × 2.55 = 151.94.
        assert_eq!(duty(p(50), Compensation::new(1200, 1007)).get(), 151);
        // 25 % at the 1.3 clamp: 82.875.
        assert_eq!(duty(p(25), Compensation::new(1200, 100)).get(), 82);
    }

    #[test]
    fn compensation_clamps() {
        assert_eq!(Compensation::new(1200, 1200).fraction(), (1200, 1200));
        assert_eq!(Compensation::new(1200, 2000), Compensation::MIN);
        assert_eq!(
            Compensation::new(1200, 1500),
            Compensation::MIN,
            "exactly 0.8"
        );
        assert_eq!(Compensation::new(1200, 1501), Compensation::MIN);
        assert_eq!(Compensation::new(1200, 1499).fraction(), (1200, 1499));
        assert_eq!(
            Compensation::new(1300, 1000),
            Compensation::MAX,
            "exactly 1.3"
        );
        assert_eq!(Compensation::new(1200, 100), Compensation::MAX);
        assert_eq!(Compensation::new(1200, 0), Compensation::MAX);
    }

    #[test]
    fn compensation_thresholds_match_compensation_new() {
        for n in [
            1u16,
            2,
            3,
            4,
            5,
            12,
            13,
            600,
            1200,
            1201,
            1300,
            9999,
            u16::MAX - 1,
            u16::MAX,
        ] {
            let c = CompensationFor::new(n);
            let mut m = 0u16;
            loop {
                // The terms are 255 × numerator and 100 × denominator: equal terms are equal
                // fractions.
                assert_eq!(
                    c.duty_terms(n, m),
                    Compensation::new(n, m).duty_terms(),
                    "{n} {m}"
                );
                m = match m.checked_add(if m < 2000 { 1 } else { 97 }) {
                    Some(m) => m,
                    None => break,
                };
            }
            for m in [u16::MAX - 1, u16::MAX] {
                assert_eq!(
                    c.duty_terms(n, m),
                    Compensation::new(n, m).duty_terms(),
                    "{n} {m}"
                );
            }
        }
    }

    #[test]
    fn adc_defaults() {
        let s = AdcScale::DEFAULT;
        assert_eq!(s.centivolts(AdcRaw::new(0).unwrap()), 0);
        // 443 / 1023 × 5 × 122 / 22 = 12.007 V
        assert_eq!(s.centivolts(AdcRaw::new(443).unwrap()), 1201);
        // 1023 → 27.727 V
        assert_eq!(s.centivolts(AdcRaw::new(1023).unwrap()), 2773);
        assert!(AdcRaw::new(1024).is_none());
        assert_eq!(AdcRaw::with_bits(4095, 12).map(AdcRaw::get), Some(4095));
        assert!(AdcRaw::with_bits(4096, 12).is_none());
        assert!(AdcRaw::with_bits(0, 13).is_none());
        assert!(AdcRaw::with_bits(0, 0).is_none());
        // a 12-bit reading on the 10-bit scale converts as its full scale
        assert_eq!(s.centivolts(AdcRaw::with_bits(4095, 12).unwrap()), 2773);
        assert!(s.reading(1024).is_none());
        assert!(AdcScale::new(5000, 1, 0).is_none());
        assert!(AdcScale::new(5000, 100_000_000, 1).is_none());
    }
}
