//! The battery monitor: a sample every check interval (spec §8: 2000 ms), a moving average
//! (docs/protocol.md §8: 5 samples), the voltage fault with hysteresis (docs/protocol.md §3).
//!
//! # When the voltage fault trips
//!
//! docs/protocol.md §3: a battery that falls below the cut-off and stays there trips the fault
//! within 10 s of the drop, whatever the voltage before; a single low sample never does. The
//! monitor raises the fault at a sample below the cut-off that follows another one below it
//! (never at the first), when either
//!
//! - the moving average is below the cut-off, or
//! - the run of samples below the cut-off has lasted so long that the next sample would come
//!   [`TRIP_MS`] or more after the drop.
//!
//! A drop just after a sample is first seen one interval later, so with the spec's 2000 ms
//! interval the fault trips at the fourth low sample at the latest: at most 8 s after the
//! drop, whatever the window and the voltage before. [`Config::check`] keeps the interval at
//! most [`Config::MAX_BATTERY_INTERVAL_MS`], so that two samples fit in [`TRIP_MS`].

use crate::config::Config;
use crate::scale::{quotient_u16, AdcRaw};
use crate::time::{poll_schedule, Duration, Instant};
use crate::wire::response::BatteryStatus;

const WINDOW: usize = Config::MAX_BATTERY_WINDOW as usize;

/// A run of low samples trips the fault before the next sample would come this long after the
/// drop: the protocol's 10 s (docs/protocol.md §3) less a margin for the ADC conversion and a late
/// poll.
pub const TRIP_MS: u32 = 9_000;
// `push` takes ring positions modulo the window with a mask.
const _: () = assert!(WINDOW.is_power_of_two());

/// A change of the voltage fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum BatteryEvent {
    /// The filtered voltage fell below the cut-off.
    FaultRaised,
    /// The filtered voltage rose above cut-off + hysteresis.
    FaultCleared,
}

/// Samples, filter and fault state of the battery.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BatteryMonitor {
    samples: [u16; WINDOW],
    len: u8,
    head: u8,
    /// The moving average, computed once per sample (0 before the first).
    average: u16,
    fault: bool,
    /// The next check; `None`: due at the first poll.
    next: Option<Instant>,
    /// The check interval ([`BatteryMonitor::poll`]; the controller passes its own).
    interval: Duration,
    /// A check came due but the ADC had no conversion ready: try at the next poll.
    pending: bool,
    /// The newest samples below the cut-off, in a row (saturating).
    low_run: u8,
}

impl BatteryMonitor {
    /// No reading yet; the first check is due at the first poll.
    pub const fn new(interval: Duration) -> BatteryMonitor {
        BatteryMonitor {
            samples: [0; WINDOW],
            len: 0,
            head: 0,
            average: 0,
            fault: false,
            next: None,
            interval,
            pending: false,
            low_run: 0,
        }
    }

    /// A monitor whose caller passes the check interval to every poll
    /// ([`BatteryMonitor::poll_every`]): the controller's, which reads it from its
    /// configuration (a constant there folds, and the monitor's bytes start all zero).
    pub(crate) const fn unscheduled() -> BatteryMonitor {
        BatteryMonitor::new(Duration::from_millis(0))
    }

    /// Runs a battery check when one is due at `now`, taking one sample from `sample`.
    pub fn poll(
        &mut self,
        now: Instant,
        config: &Config,
        sample: impl FnOnce() -> Option<AdcRaw>,
    ) -> Option<BatteryEvent> {
        self.poll_every(now, self.interval, config, sample)
    }

    /// [`BatteryMonitor::poll`] with the check interval passed in.
    #[inline(always)]
    pub(crate) fn poll_every(
        &mut self,
        now: Instant,
        interval: Duration,
        config: &Config,
        sample: impl FnOnce() -> Option<AdcRaw>,
    ) -> Option<BatteryEvent> {
        if !poll_schedule(&mut self.next, now, interval) && !self.pending {
            return None;
        }
        // Due: pending until a conversion is ready.
        let Some(raw) = sample() else {
            self.pending = true;
            return None;
        };
        self.pending = false;
        let cv = config.adc_scale.centivolts(raw);
        self.push(cv, config.battery_window);
        // `+ 1` staying at 255, in the form that is half the code of `saturating_add` on AVR.
        let run = self.low_run;
        self.low_run = if cv < config.cutoff_cv {
            run.wrapping_add((run != u8::MAX) as u8)
        } else {
            0
        };
        self.update_fault(config, interval)
    }

    fn push(&mut self, cv: u16, window: u8) {
        // Ring positions in `u8`, modulo the window size 16 by a mask (8-bit arithmetic).
        const MASK: u8 = WINDOW as u8 - 1;
        let window = window.clamp(1, WINDOW as u8);
        // At a full window the oldest sample (the one `len` places behind the head) drops out
        // as the new one comes in; the average is over the `len` newest.
        if self.len < window {
            self.len += 1;
        }
        self.samples[(self.head & MASK) as usize] = cv;
        self.head = self.head.wrapping_add(1) & MASK;
        // Their sum, added up again (at most 16 × 65535): smaller on AVR than keeping a `u32`
        // sum and subtracting the sample that drops out.
        let mut sum: u32 = 0;
        let mut at = self.head;
        let mut n = self.len;
        while n != 0 {
            at = at.wrapping_sub(1) & MASK;
            sum += self.samples[at as usize] as u32;
            n -= 1;
        }
        // Rounded half up, as `scale::div_round`: the sum + len / 2 fits, and its quotient by
        // len fits 16 bits (the sum is at most len × 65,535).
        self.average = quotient_u16(sum + (self.len >> 1) as u32, self.len as u32);
    }

    fn update_fault(&mut self, config: &Config, interval: Duration) -> Option<BatteryEvent> {
        let v = self.filtered_cv()?;
        // See the module docs: never at the first low sample; at a later one when the average
        // is low too, or when the next sample would be too late.
        let run = self.low_run as u32;
        let trip = run >= 2 && (v < config.cutoff_cv || (run + 1) * interval.millis() >= TRIP_MS);
        if !self.fault && trip {
            self.fault = true;
            Some(BatteryEvent::FaultRaised)
        } else if self.fault && v as u32 > config.cutoff_cv as u32 + config.hysteresis_cv as u32 {
            self.fault = false;
            Some(BatteryEvent::FaultCleared)
        } else {
            None
        }
    }

    /// The moving average in centivolts, rounded; `None` before the first sample.
    pub fn filtered_cv(&self) -> Option<u16> {
        if self.len == 0 {
            None
        } else {
            Some(self.average)
        }
    }

    /// True while the voltage fault is active.
    pub fn fault(&self) -> bool {
        self.fault
    }

    /// True when the latest filtered reading exists and is above the cut-off.
    pub fn above_cutoff(&self, config: &Config) -> bool {
        matches!(self.filtered_cv(), Some(v) if v > config.cutoff_cv)
    }

    /// The status of 0xE0 byte 4.
    pub fn status(&self, config: &Config) -> BatteryStatus {
        match self.filtered_cv() {
            None => BatteryStatus::NoReading,
            Some(_) if self.fault => BatteryStatus::Fault,
            Some(v) if v < config.low_warning_cv => BatteryStatus::Low,
            Some(_) => BatteryStatus::Ok,
        }
    }

    /// The next battery check.
    pub fn poll_at(&self, now: Instant) -> Instant {
        if self.pending {
            now
        } else {
            self.next.unwrap_or(now)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> Config {
        Config::DEFAULT
    }

    /// The raw reading nearest to `cv` under the default divider.
    fn raw_for(cv: u16) -> AdcRaw {
        let s = cfg().adc_scale;
        (0..=1023)
            .map(|r| AdcRaw::new(r).unwrap())
            .min_by_key(|&r| (s.centivolts(r) as i32 - cv as i32).abs())
            .unwrap()
    }

    /// The moving average as first written: a kept `u32` sum, the sample that drops out
    /// subtracted.
    struct ReferenceAverage {
        samples: [u16; WINDOW],
        len: u8,
        head: u8,
        sum: u32,
    }

    impl ReferenceAverage {
        fn push(&mut self, cv: u16, window: u8) -> u16 {
            const MASK: u8 = WINDOW as u8 - 1;
            let window = window.clamp(1, WINDOW as u8);
            if self.len >= window {
                let oldest = self.head.wrapping_sub(self.len) & MASK;
                self.sum -= self.samples[oldest as usize] as u32;
                self.len -= 1;
            }
            self.samples[(self.head & MASK) as usize] = cv;
            self.sum += cv as u32;
            self.head = self.head.wrapping_add(1) & MASK;
            self.len += 1;
            ((self.sum + (self.len >> 1) as u32) / self.len as u32) as u16
        }
    }

    #[test]
    fn the_average_matches_a_kept_sum() {
        let mut rng = crate::XorShift(0x1234_5678);
        let mut next = || rng.next();
        for run in 0..400 {
            let mut b = BatteryMonitor::new(Duration::from_millis(1));
            let mut r = ReferenceAverage {
                samples: [0; WINDOW],
                len: 0,
                head: 0,
                sum: 0,
            };
            // A fixed window in most runs, a changing one (0…=20, clamped) in the others.
            let fixed = (next() % 21) as u8;
            for _ in 0..100 {
                let window = if run % 4 == 0 {
                    (next() % 21) as u8
                } else {
                    fixed
                };
                let cv = match next() % 4 {
                    0 => u16::MAX,
                    1 => (next() % 3000) as u16,
                    _ => next() as u16,
                };
                b.push(cv, window);
                assert_eq!(b.filtered_cv(), Some(r.push(cv, window)), "run {run}");
                assert_eq!(b.len, r.len);
            }
        }
    }

    #[test]
    fn checks_every_2000_ms_from_the_first_poll() {
        let c = cfg();
        let mut b = BatteryMonitor::new(Duration::from_millis(2000));
        let mut taken = 0;
        let t0 = u32::MAX - 1000;
        for dt in 0..=4000u32 {
            b.poll(Instant::from_millis(t0.wrapping_add(dt)), &c, || {
                taken += 1;
                Some(raw_for(1200))
            });
            let want = 1 + dt / 2000;
            assert_eq!(taken, want, "at +{dt}");
        }
    }

    #[test]
    fn moving_average_over_the_samples_so_far() {
        let c = cfg();
        let mut b = BatteryMonitor::new(Duration::from_millis(1));
        assert_eq!(b.filtered_cv(), None);
        assert_eq!(b.status(&c), BatteryStatus::NoReading);
        let r1 = raw_for(1200);
        let r2 = raw_for(1000);
        let v1 = c.adc_scale.centivolts(r1);
        let v2 = c.adc_scale.centivolts(r2);
        b.poll(Instant::from_millis(0), &c, || Some(r1));
        assert_eq!(b.filtered_cv(), Some(v1));
        b.poll(Instant::from_millis(1), &c, || Some(r2));
        assert_eq!(
            b.filtered_cv(),
            Some((v1 as u32 + v2 as u32).div_ceil(2) as u16)
        );
        for t in 2..12 {
            b.poll(Instant::from_millis(t), &c, || Some(r2));
        }
        assert_eq!(
            b.filtered_cv(),
            Some(v2),
            "a window of 5 has forgotten the first"
        );
    }

    #[test]
    fn fault_with_hysteresis() {
        let c = Config {
            battery_window: 1,
            ..cfg()
        };
        let mut b = BatteryMonitor::new(Duration::from_millis(1));
        let mut t = 0;
        let mut feed = |b: &mut BatteryMonitor, cv| {
            t += 1;
            b.poll(Instant::from_millis(t), &c, || Some(raw_for(cv)))
        };
        assert_eq!(feed(&mut b, 700), None);
        assert_eq!(feed(&mut b, 590), None, "a single low sample never trips");
        assert_eq!(feed(&mut b, 590), Some(BatteryEvent::FaultRaised));
        assert_eq!(b.status(&c), BatteryStatus::Fault);
        assert_eq!(feed(&mut b, 620), None, "inside the hysteresis");
        assert!(b.fault());
        assert_eq!(feed(&mut b, 640), Some(BatteryEvent::FaultCleared));
        assert_eq!(b.status(&c), BatteryStatus::Low);
    }

    /// "Below" is strict (docs/protocol.md §3): at the cut-off no fault, at the warning level Ok.
    #[test]
    fn thresholds_are_strict() {
        let s = cfg().adc_scale;
        let r = raw_for(600);
        let at = s.centivolts(r);
        let below = AdcRaw::new(r.get() - 1).unwrap();
        assert!(s.centivolts(below) < at);
        let run = |c: &Config, raws: &[AdcRaw]| {
            let mut b = BatteryMonitor::new(Duration::from_millis(1));
            let events: std::vec::Vec<_> = (0..)
                .zip(raws)
                .map(|(t, &r)| b.poll(Instant::from_millis(t), c, || Some(r)))
                .collect();
            (events, b.status(c))
        };
        let fault_at = Config {
            battery_window: 1,
            cutoff_cv: at,
            ..cfg()
        };
        assert_eq!(run(&fault_at, &[r]), (std::vec![None], BatteryStatus::Low));
        assert_eq!(
            run(&fault_at, &[r, r, below, below]),
            (
                std::vec![None, None, None, Some(BatteryEvent::FaultRaised)],
                BatteryStatus::Fault
            )
        );
        let warn_at = Config {
            battery_window: 1,
            cutoff_cv: 100,
            low_warning_cv: at,
            ..cfg()
        };
        assert_eq!(run(&warn_at, &[r]), (std::vec![None], BatteryStatus::Ok));
        assert_eq!(
            run(&warn_at, &[below]),
            (std::vec![None], BatteryStatus::Low)
        );
    }

    /// docs/protocol.md §3: a sustained drop below the cut-off trips the fault within 10 s,
    /// whatever the voltage before, at every phase of the drop against the 2000 ms check,
    /// polled every millisecond; the moment is the one the rule in the module docs names.
    #[test]
    fn a_sustained_drop_trips_within_10_s_to_the_millisecond() {
        let c = cfg();
        let mut worst = 0;
        for before in [1210u16, 1680, 610, 2500] {
            for after in [540u16, 0, 599, 300] {
                for phase in [0u32, 1, 2, 500, 999, 1000, 1001, 1998, 1999] {
                    let (rb, ra) = (raw_for(before), raw_for(after));
                    let (vb, va) = (c.adc_scale.centivolts(rb), c.adc_scale.centivolts(ra));
                    assert!(va < c.cutoff_cv && vb >= c.cutoff_cv);
                    let mut b = BatteryMonitor::new(Duration::from_millis(2000));
                    // Samples at 0, 2000, …; the drop at `drop`, 10 s of samples in.
                    let t0 = u32::MAX - 7_000; // across the clock's wrap
                    let drop = 10_000 + phase;
                    let mut tripped = None;
                    let mut samples: std::vec::Vec<(u32, u16)> = std::vec::Vec::new();
                    for ms in 0..drop + 12_000 {
                        let raw = if ms >= drop { ra } else { rb };
                        let ev = b.poll(Instant::from_millis(t0.wrapping_add(ms)), &c, || {
                            samples.push((ms, c.adc_scale.centivolts(raw)));
                            Some(raw)
                        });
                        if ev == Some(BatteryEvent::FaultRaised) {
                            tripped = Some(ms);
                            break;
                        }
                    }
                    // The expected moment, from the samples: the n-th low one, n >= 2, where
                    // the window's average is below the cut-off or n = 4.
                    let lows: std::vec::Vec<_> = samples.iter().filter(|s| s.0 >= drop).collect();
                    let expected = (2..=lows.len()).find_map(|n| {
                        let last = samples.len() - lows.len() + n;
                        let window = &samples[last.saturating_sub(5)..last];
                        let avg =
                            window.iter().map(|s| s.1 as f64).sum::<f64>() / window.len() as f64;
                        (avg.round() < c.cutoff_cv as f64 || n == 4).then(|| lows[n - 1].0)
                    });
                    let what = std::format!("{before} cV -> {after} cV at phase {phase}");
                    assert_eq!(tripped, expected, "{what}");
                    let late = tripped.expect("tripped") - drop;
                    assert!(late <= 8_000, "{what}: {late} ms");
                    worst = worst.max(late);
                }
            }
        }
        // A drop 1 ms after a check is seen 1999 ms later and trips at the fourth low sample.
        assert_eq!(worst, 7_999);
    }

    /// A single low sample never trips, however low and whatever the average does; nor do low
    /// samples that never come two in a row.
    #[test]
    fn a_single_low_sample_never_trips() {
        let c = cfg();
        for before in [601u16, 610, 1210] {
            let mut b = BatteryMonitor::new(Duration::from_millis(1));
            let mut t = 0;
            let mut feed = |b: &mut BatteryMonitor, cv| {
                t += 1;
                b.poll(Instant::from_millis(t), &c, || Some(raw_for(cv)))
            };
            for _ in 0..5 {
                assert_eq!(feed(&mut b, before), None);
            }
            for _ in 0..20 {
                assert_eq!(feed(&mut b, 0), None, "from {before} cV");
                assert!(b.filtered_cv().unwrap() < c.cutoff_cv || before > 700);
                assert_eq!(feed(&mut b, before), None, "from {before} cV");
                assert!(!b.fault());
            }
            // Two in a row with the average below: the fault.
            assert_eq!(feed(&mut b, 0), None);
            assert_eq!(feed(&mut b, 0), Some(BatteryEvent::FaultRaised));
        }
    }

    /// The run rule follows the interval: the fewest low samples whose next one would come
    /// [`TRIP_MS`] or more after the drop, and never fewer than two (at 100 ms the average of
    /// the 16-sample window falls below the cut-off first, at the 16th).
    #[test]
    fn the_run_that_trips_follows_the_interval() {
        let c = Config {
            battery_window: 16, // an average that stays above the cut-off for long
            ..cfg()
        };
        for (interval, run) in [
            (2000u32, 4u32),
            (1000, 8),
            (3000, 2),
            (2999, 3),
            (4500, 2),
            (100, 16),
        ] {
            let mut b = BatteryMonitor::new(Duration::from_millis(interval));
            let mut t = 0u32;
            for _ in 0..16 {
                b.poll(Instant::from_millis(t), &c, || Some(raw_for(1600)));
                t += interval;
            }
            let mut n = 0;
            loop {
                n += 1;
                let ev = b.poll(Instant::from_millis(t), &c, || Some(raw_for(590)));
                t += interval;
                if ev.is_some() {
                    break;
                }
                assert!(n < run, "interval {interval}: not tripped at {n}");
            }
            assert_eq!(n, run, "interval {interval}");
        }
    }

    #[test]
    fn adc_not_ready_retries_next_poll() {
        let c = cfg();
        let mut b = BatteryMonitor::new(Duration::from_millis(2000));
        b.poll(Instant::from_millis(0), &c, || None);
        assert_eq!(b.poll_at(Instant::from_millis(1)), Instant::from_millis(1));
        b.poll(Instant::from_millis(1), &c, || Some(raw_for(1200)));
        assert!(b.filtered_cv().is_some());
        assert_eq!(
            b.poll_at(Instant::from_millis(2)),
            Instant::from_millis(2000)
        );
    }
}
