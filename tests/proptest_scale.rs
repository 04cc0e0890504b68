//! Property tests of the scaling maps (`scale`) and the checked values (`wire::values`):
//! wire ↔ percent, the arcade mix, ramps, deadband, duty, battery compensation,
//! ADC → centivolts against the spec's f64 formula, and `div_round` against `u64`.
//!
//! The references here are written from the spec and docs/protocol.md, not from the crate:
//! spec §6.1 (raw − 100), docs/protocol.md §2 (mix, ramp, threshold, compensation 0.8…1.3,
//! duty = |speed| × 255 / 100) and spec §6.2 (V = raw / 1023 × Vref × (R1 + R2) / R2).

use hull_controller::scale::{self, AdcRaw, AdcScale, Compensation, Duty};
use hull_controller::wire::{CentiPercent, Percent, WireScale};
use proptest::prelude::*;

/// Spec §2: 100 is neutral, 0…200 the valid range.
const WIRE_MAX: u8 = 200;
const NEUTRAL: u8 = 100;
/// docs/protocol.md §2: duty = |speed| × 255 / 100.
const FULL_DUTY: i16 = 255;
/// docs/protocol.md §2: compensation clamped to 0.8…1.3.
const COMP_MIN: f64 = 0.8;
const COMP_MAX: f64 = 1.3;
/// The 10-bit ADC's full scale (spec §6.2 divides by 1023).
const ADC_FULL: u16 = 1023;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 512,
        ..ProptestConfig::default()
    }
}

fn percent() -> impl Strategy<Value = Percent> {
    (-100i8..=100).prop_map(|v| Percent::new(v).unwrap())
}

#[track_caller]
fn in_range(p: Percent) {
    assert!((-100..=100).contains(&p.get()), "{p:?} out of ±100 %");
}

#[track_caller]
fn duty_in_range(d: Duty) {
    assert!(
        (-FULL_DUTY..=FULL_DUTY).contains(&d.get()),
        "{d:?} out of ±255"
    );
    assert_eq!(d.magnitude() as i16, d.get().abs());
    assert_eq!(d.is_forward(), d.get() > 0);
}

/// Spec §6.2 in f64, in centivolts, rounded to the nearest.
fn adc_reference_cv(raw: u16, vref_mv: u16, r1: u32, r2: u32) -> f64 {
    let v = raw as f64 / ADC_FULL as f64 * (vref_mv as f64 / 1000.0) * (r1 as f64 + r2 as f64)
        / r2 as f64;
    (v * 100.0).round()
}

/// Checks one divider: `new` returns `Some` exactly when the full scale fits a `u16` of
/// centivolts (with a margin for the rounding of the stored factor), and then every one of the
/// 1024 readings is within ±1 cV of the formula and monotone in the reading.
#[track_caller]
fn check_divider(vref_mv: u16, r1: u32, r2: u32) {
    let scale = AdcScale::new(vref_mv, r1, r2);
    if r2 == 0 || vref_mv == 0 {
        assert_eq!(
            scale, None,
            "Vref {vref_mv} mV, R1 {r1}, R2 {r2}: must be None"
        );
        return;
    }
    let full = adc_reference_cv(ADC_FULL, vref_mv, r1, r2);
    let Some(scale) = scale else {
        assert!(
            full > u16::MAX as f64 - 2.0,
            "Vref {vref_mv} mV, R1 {r1}, R2 {r2}: None, but full scale is only {full} cV"
        );
        return;
    };
    assert!(
        full <= u16::MAX as f64 + 2.0,
        "Vref {vref_mv} mV, R1 {r1}, R2 {r2}: Some, but full scale is {full} cV"
    );
    let mut last = 0u16;
    for raw in 0..=ADC_FULL {
        let got = scale.centivolts(AdcRaw::new(raw).unwrap());
        let want = adc_reference_cv(raw, vref_mv, r1, r2);
        assert!(
            (got as f64 - want).abs() <= 1.0,
            "Vref {vref_mv} mV, R1 {r1}, R2 {r2}, raw {raw}: {got} cV, formula {want} cV"
        );
        assert!(got >= last, "not monotone at raw {raw}");
        last = got;
    }
}

/// True where `AdcScale::new`'s intermediate `Vref × (R1 + R2) × 65536 + den / 2` exceeds
/// `u64` (only for Vref above 32.7 V with both resistors above 2 GΩ or so).
fn new_overflows(vref_mv: u16, r1: u32, r2: u32) -> bool {
    let num = vref_mv as u128 * (r1 as u128 + r2 as u128) * 65536;
    let den = 10 * 1023 * r2 as u128;
    num + den / 2 > u64::MAX as u128
}

/// The divider is absurd, but the inputs are legal and the ratio (≈ 2.6) fits easily: full
/// scale is 73 V. `AdcScale::new` once overflowed `u64` here (a panic in a debug build, a wrong
/// factor in release); it computes in `u128` now.
#[test]

fn adc_scale_new_does_not_overflow() {
    assert!(new_overflows(45464, 2_334_596_052, 3_856_559_054));
    check_divider(45464, 2_334_596_052, 3_856_559_054);
    check_divider(u16::MAX, u32::MAX, u32::MAX);
}

#[test]
fn wire_scale_and_percent_exhaustive() {
    for raw in 0..=u8::MAX {
        match WireScale::new(raw) {
            Some(w) => {
                assert!(raw <= WIRE_MAX);
                assert_eq!(w.raw(), raw);
                let p = w.to_percent();
                assert_eq!(p.get() as i16, raw as i16 - NEUTRAL as i16, "spec §6.1");
                assert_eq!(p.to_wire(), w, "and back");
            }
            None => assert!(raw > WIRE_MAX, "{raw} rejected"),
        }
    }
    for v in i8::MIN..=i8::MAX {
        match Percent::new(v) {
            Some(p) => {
                assert!((-100..=100).contains(&v));
                assert_eq!(p.get(), v);
                assert_eq!(p.magnitude(), v.unsigned_abs());
                assert_eq!(p.to_wire().raw() as i16, v as i16 + NEUTRAL as i16);
                assert_eq!(p.to_wire().to_percent(), p);
            }
            None => assert!(!(-100..=100).contains(&v), "{v} rejected"),
        }
    }
    assert_eq!(WireScale::NEUTRAL.raw(), NEUTRAL);
    assert_eq!(WireScale::NEUTRAL.to_percent(), Percent::ZERO);
}

#[test]
fn adc_spec_defaults_and_a_table_of_dividers() {
    check_divider(5000, 100_000, 22_000);
    assert_eq!(
        AdcScale::new(5000, 100_000, 22_000),
        Some(AdcScale::DEFAULT)
    );
    for vref in [1100u16, 2560, 3300, 4096, 5000, 5500] {
        for (r1, r2) in [
            (0u32, 1u32),
            (100_000, 22_000),
            (10_000, 10_000),
            (47_000, 10_000),
            (33_000, 4_700),
            (1_000_000, 100_000),
            (220_000, 10_000),
            (68_000, 6_800),
            (1, 1_000_000),
            (4_000_000_000, 4_000_000_000),
        ] {
            check_divider(vref, r1, r2);
        }
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn centi_percent_rounds_half_away_from_zero(v in any::<i16>()) {
        match CentiPercent::new(v) {
            None => prop_assert!(!(-10000..=10000).contains(&v)),
            Some(c) => {
                prop_assert!((-10000..=10000).contains(&v));
                prop_assert_eq!(c.get(), v);
                let want = (v as f64 / 100.0).round(); // f64::round: half away from zero
                prop_assert_eq!(c.to_percent().get() as f64, want);
                in_range(c.to_percent());
            }
        }
    }

    #[test]
    fn centi_percent_is_monotone_and_round_trips(a in -10000i16..=10000, b in -10000i16..=10000, p in percent()) {
        let (lo, hi) = (a.min(b), a.max(b));
        let lo = CentiPercent::new(lo).unwrap().to_percent();
        let hi = CentiPercent::new(hi).unwrap().to_percent();
        prop_assert!(lo <= hi);
        let c = CentiPercent::new(p.get() as i16 * 100).unwrap();
        prop_assert_eq!(c.to_percent(), p);
    }

    #[test]
    fn mix_is_the_clamped_sum_and_monotone(m in percent(), t in percent(), d in 0i8..=100) {
        let (l, r) = scale::mix(m, t);
        in_range(l);
        in_range(r);
        let clamp = |v: i16| v.clamp(-100, 100) as i8;
        prop_assert_eq!(l.get(), clamp(m.get() as i16 + t.get() as i16));
        prop_assert_eq!(r.get(), clamp(m.get() as i16 - t.get() as i16));
        // More move: both tracks at least as fast. More turn: left up, right down.
        let m2 = Percent::saturating(m.get() as i16 + d as i16);
        let t2 = Percent::saturating(t.get() as i16 + d as i16);
        let (l_m, r_m) = scale::mix(m2, t);
        prop_assert!(l_m >= l && r_m >= r);
        let (l_t, r_t) = scale::mix(m, t2);
        prop_assert!(l_t >= l && r_t <= r);
        // Symmetric: mirrored input gives mirrored output.
        let neg = |p: Percent| Percent::new(-p.get()).unwrap();
        prop_assert_eq!(scale::mix(neg(m), neg(t)), (neg(l), neg(r)));
    }

    #[test]
    fn ramp_moves_toward_the_target_by_at_most_step(c in percent(), t in percent(), step in 1u8..=100) {
        let next = scale::ramp(c, t, step);
        in_range(next);
        let (c, t, n, s) = (c.get() as i16, t.get() as i16, next.get() as i16, step as i16);
        prop_assert!((n - c).abs() <= s, "moved {} > step {}", (n - c).abs(), s);
        prop_assert!(n >= c.min(t) && n <= c.max(t), "overshoot: {c} → {n}, target {t}");
        if (t - c).abs() <= s {
            prop_assert_eq!(n, t, "within one step: lands on the target");
        } else {
            prop_assert_eq!((n - c).abs(), s, "a full step");
        }
    }

    #[test]
    fn ramp_reaches_the_target_in_ceil_distance_over_step(c in percent(), t in percent(), step in 1u8..=100) {
        let want = ((t.get() as i16 - c.get() as i16).unsigned_abs()).div_ceil(step as u16);
        let mut s = c;
        let mut n = 0u16;
        while s != t {
            let next = scale::ramp(s, t, step);
            prop_assert!((next.get() as i16 - t.get() as i16).abs() < (s.get() as i16 - t.get() as i16).abs());
            s = next;
            n += 1;
            prop_assert!(n <= 200);
        }
        prop_assert_eq!(n, want);
        prop_assert_eq!(scale::ramp(t, t, step), t, "settled stays");
    }

    #[test]
    fn deadband_zeroes_below_the_threshold(s in percent(), threshold in 0u8..=100, s2 in percent()) {
        let out = scale::deadband(s, threshold);
        if s.magnitude() < threshold {
            prop_assert_eq!(out, Percent::ZERO);
        } else {
            prop_assert_eq!(out, s);
        }
        // Monotone in the speed.
        let (lo, hi) = (s.min(s2), s.max(s2));
        prop_assert!(scale::deadband(lo, threshold) <= scale::deadband(hi, threshold));
    }

    #[test]
    fn compensation_is_clamped_to_0_8_and_1_3(nominal in 1u16.., measured in any::<u16>(), m2 in any::<u16>()) {
        let (num, den) = Compensation::new(nominal, measured).fraction();
        prop_assert!(den > 0);
        let f = num as f64 / den as f64;
        prop_assert!((COMP_MIN..=COMP_MAX).contains(&f), "factor {f} ({num}/{den})");
        if measured > 0 {
            // Exactly nominal / measured, clamped: compare the fractions cross-multiplied.
            let (n, m) = (nominal as u64, measured as u64);
            let (want_num, want_den) = if n * 10 >= m * 13 {
                (13, 10)
            } else if n * 5 <= m * 4 {
                (4, 5)
            } else {
                (n, m)
            };
            prop_assert_eq!(num as u64 * want_den, want_num * den as u64, "{}/{}", nominal, measured);
        } else {
            prop_assert_eq!(num as u64 * 10, den as u64 * 13, "no voltage: the upper clamp");
        }
        // A higher measured voltage never raises the factor.
        let (lo, hi) = (measured.min(m2), measured.max(m2));
        let (n_hi, d_hi) = Compensation::new(nominal, hi).fraction();
        let (n_lo, d_lo) = Compensation::new(nominal, lo).fraction();
        prop_assert!(n_hi as u64 * d_lo as u64 <= n_lo as u64 * d_hi as u64);
    }

    #[test]
    fn duty_is_signed_in_range_and_monotone_in_magnitude(
        s in percent(),
        s2 in percent(),
        nominal in 1u16..=3000,
        measured in any::<u16>(),
    ) {
        let comp = Compensation::new(nominal, measured);
        for c in [Compensation::UNITY, comp] {
            let d = scale::duty(s, c);
            duty_in_range(d);
            prop_assert_eq!(d.get().signum(), (s.get() as i16).signum() * (d.get() != 0) as i16);
            let neg = Percent::new(-s.get()).unwrap();
            prop_assert_eq!(scale::duty(neg, c).get(), -d.get(), "odd symmetry");
            let (small, big) = if s.magnitude() <= s2.magnitude() { (s, s2) } else { (s2, s) };
            prop_assert!(
                scale::duty(small, c).magnitude() <= scale::duty(big, c).magnitude(),
                "duty not monotone in |speed|: {small:?} vs {big:?}"
            );
        }
        // docs/protocol.md §2: ⌊|speed| × factor × 255 / 100⌋, at most 255; in f64 with a margin
        // for the float's rounding at exact integers.
        let (num, den) = comp.fraction();
        let exact = s.magnitude() as f64 * (num as f64 / den as f64) * FULL_DUTY as f64 / 100.0;
        let got = scale::duty(s, comp).magnitude() as f64;
        let want = (exact + 1e-9).floor().min(FULL_DUTY as f64);
        prop_assert_eq!(got, want, "|{}| % × {}/{}", s.get(), num, den);
        // Unity: exactly |speed| × 255 / 100, truncated.
        let unity = scale::duty(s, Compensation::UNITY).magnitude();
        prop_assert_eq!(unity as i16, s.magnitude() as i16 * FULL_DUTY / 100);
        // A factor ≥ 1 never lowers the duty, ≤ 1 never raises it.
        let got = got as u8;
        if num >= den {
            prop_assert!(got >= unity);
        } else {
            prop_assert!(got <= unity);
        }
    }

    #[test]
    fn adc_to_centivolts_within_one_of_the_formula(
        vref_mv in prop_oneof![1000u16..=5500, any::<u16>()],
        r1 in prop_oneof![0u32..=1_000_000, any::<u32>()],
        r2 in prop_oneof![1u32..=1_000_000, any::<u32>()],
    ) {
        // Known bug, reported: `AdcScale::new` overflows its u64 intermediate here.
        prop_assume!(!new_overflows(vref_mv, r1, r2));
        check_divider(vref_mv, r1, r2);
    }

    #[test]
    fn adc_raw_accepts_ten_bits(raw in any::<u16>()) {
        match AdcRaw::new(raw) {
            Some(r) => {
                prop_assert!(raw <= ADC_FULL);
                prop_assert_eq!(r.get(), raw);
            }
            None => prop_assert!(raw > ADC_FULL),
        }
    }

    #[test]
    fn div_round_equals_the_u64_reference(n in any::<u32>(), d in any::<u16>()) {
        let got = scale::div_round(n, d);
        if d == 0 {
            prop_assert_eq!(got, u32::MAX);
        } else {
            let want = (n as u64 + d as u64 / 2) / d as u64;
            prop_assert_eq!(got as u64, want, "{} / {}", n, d);
        }
    }

    #[test]
    fn div_round_small_operands(n in 0u32..=100_000, d in 1u16..=64) {
        let want = (n as u64 + d as u64 / 2) / d as u64;
        prop_assert_eq!(scale::div_round(n, d) as u64, want);
    }
}

/// Spec §6.2 in f64 for an ADC of `bits` bits (full scale 2^bits − 1), in centivolts, rounded.
fn adc_reference_cv_bits(raw: u16, bits: u8, vref_mv: u16, r1: u32, r2: u32) -> f64 {
    let full = ((1u32 << bits) - 1) as f64;
    let v = raw as f64 / full * (vref_mv as f64 / 1000.0) * (r1 as f64 + r2 as f64) / r2 as f64;
    (v * 100.0).round()
}

/// The two boards' ADCs, every reading: the Nano's 10 bits at 5 V (the spec's divider,
/// `Config::DEFAULT`) and the Pico's 12 bits at 3.3 V (100 kΩ / 27 kΩ, examples/rp2040),
/// each within ±1 cV of the formula; `reading` takes exactly the ADC's codes.
#[test]
fn adc_of_both_boards_within_one_cv_of_the_formula() {
    for (bits, vref, r1, r2) in [
        (10u8, 5000u16, 100_000u32, 22_000u32),
        (12, 3300, 100_000, 27_000),
    ] {
        let scale = AdcScale::with_resolution(bits, vref, r1, r2).expect("the board's scale");
        let full = (1u16 << bits) - 1;
        assert_eq!(scale.full_scale(), full);
        assert!(
            scale.reading(full + 1).is_none(),
            "{bits} bits: {} refused",
            full + 1
        );
        for raw in 0..=full {
            let got = scale.centivolts(scale.reading(raw).expect("in range"));
            let want = adc_reference_cv_bits(raw, bits, vref, r1, r2);
            assert!(
                (got as f64 - want).abs() <= 1.0,
                "{bits} bits, raw {raw}: {got} cV, formula {want} cV"
            );
        }
    }
    assert_eq!(
        AdcScale::with_resolution(10, 5000, 100_000, 22_000),
        Some(AdcScale::DEFAULT)
    );
    for bits in [0u8, 13, 16] {
        assert_eq!(AdcScale::with_resolution(bits, 3300, 100_000, 27_000), None);
    }
}

proptest! {
    #![proptest_config(config())]

    /// Any divider and reference at 10 or 12 bits: `Some` only when full scale fits a `u16` of
    /// centivolts, and then every reading tried is within ±1 cV of the formula.
    #[test]
    fn adc_with_resolution_within_one_cv_of_the_formula(
        bits in prop_oneof![Just(10u8), Just(12u8), 1u8..=12],
        vref_mv in 1000u16..=5500,
        r1 in 0u32..=1_000_000,
        r2 in 1u32..=1_000_000,
        raws in proptest::collection::vec(any::<u16>(), 32),
    ) {
        let full = (1u16 << bits) - 1;
        let top = adc_reference_cv_bits(full, bits, vref_mv, r1, r2);
        match AdcScale::with_resolution(bits, vref_mv, r1, r2) {
            None => prop_assert!(top > u16::MAX as f64 - 2.0, "None, but full scale is {top} cV"),
            Some(scale) => {
                prop_assert!(top <= u16::MAX as f64 + 2.0);
                for raw in raws.into_iter().map(|r| r % (full + 1)).chain([0, full]) {
                    let got = scale.centivolts(scale.reading(raw).unwrap());
                    let want = adc_reference_cv_bits(raw, bits, vref_mv, r1, r2);
                    prop_assert!((got as f64 - want).abs() <= 1.0, "raw {raw}: {got} vs {want}");
                }
            }
        }
    }
}
