//! Time as a value passed in: milliseconds on a wrapping `u32` clock.
//!
//! The library never reads a clock. Every state machine takes `now: Instant` and can say when
//! it next needs a call. Comparisons are wrapping, so a deadline works across the `u32` wrap
//! (every 49.7 days) as long as it lies less than 2³¹ ms ahead.

use core::ops::Add;

/// A point in time: milliseconds since an arbitrary epoch, wrapping at 2³².
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Instant(u32);

/// A span of time in milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Duration(u32);

impl Instant {
    /// The instant `ms` milliseconds after the epoch (wrapping).
    pub const fn from_millis(ms: u32) -> Instant {
        Instant(ms)
    }

    /// Milliseconds since the epoch, wrapped.
    pub const fn millis(self) -> u32 {
        self.0
    }

    /// Time from `earlier` to `self`, wrapping; 0 when `earlier` is in the future.
    pub const fn since(self, earlier: Instant) -> Duration {
        let d = self.0.wrapping_sub(earlier.0);
        if d > i32::MAX as u32 {
            Duration(0)
        } else {
            Duration(d)
        }
    }

    /// True when `self` is at or after `deadline` (wrapping comparison).
    pub const fn reached(self, deadline: Instant) -> bool {
        (self.0.wrapping_sub(deadline.0) as i32) >= 0
    }

    /// The earlier of two deadlines, relative to `now`.
    pub const fn earliest(now: Instant, a: Option<Instant>, b: Option<Instant>) -> Option<Instant> {
        match (a, b) {
            (None, x) | (x, None) => x,
            (Some(x), Some(y)) => {
                if x.0.wrapping_sub(now.0) as i32 <= y.0.wrapping_sub(now.0) as i32 {
                    Some(x)
                } else {
                    Some(y)
                }
            }
        }
    }
}

impl Add<Duration> for Instant {
    type Output = Instant;
    fn add(self, rhs: Duration) -> Instant {
        Instant(self.0.wrapping_add(rhs.0))
    }
}

impl Duration {
    /// A span of `ms` milliseconds.
    pub const fn from_millis(ms: u32) -> Duration {
        Duration(ms)
    }

    /// The span in milliseconds.
    pub const fn millis(self) -> u32 {
        self.0
    }
}

/// [`Ticker::poll`] on a bare next deadline (`None`: due at once), for the ticker and the
/// blinker (which passes its period in). Not inlined: the controller polls two tickers and the
/// blinker, and one called copy is smaller on AVR.
#[inline(never)]
pub(crate) fn poll_schedule(next: &mut Option<Instant>, now: Instant, period: Duration) -> bool {
    // The next deadline is one period after `base`: `now` at the first poll or when `now` has
    // reached the deadline after the one that came due (a stall of a period or more), else the
    // deadline that came due. One lateness, compared twice; one addition, one store.
    let base = match *next {
        None => now,
        Some(due) => {
            let late = now.0.wrapping_sub(due.0);
            if (late as i32) < 0 {
                return false;
            }
            // `now.reached(due + period)`.
            if (late.wrapping_sub(period.0) as i32) >= 0 {
                now
            } else {
                due
            }
        }
    };
    *next = Some(base + period);
    true
}

/// [`Ticker::lateness`] on a bare next deadline (`since` is 0 for a deadline not reached).
pub(crate) fn lateness(next: Option<Instant>, now: Instant) -> Duration {
    match next {
        Some(next) => now.since(next),
        None => Duration(0),
    }
}

/// A periodic schedule: due at its first poll, then every `period`.
///
/// A caller that falls behind by more than one period is not paid back with a burst of
/// catch-up ticks: the schedule restarts from `now`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Ticker {
    next: Option<Instant>,
    period: Duration,
}

impl Ticker {
    /// A schedule with this period, due at the first poll.
    pub const fn new(period: Duration) -> Ticker {
        Ticker { next: None, period }
    }

    /// True when a period is due at `now`; advances the schedule.
    pub fn poll(&mut self, now: Instant) -> bool {
        poll_schedule(&mut self.next, now, self.period)
    }

    /// How late `now` is for the next period; zero when on time or not started.
    pub fn lateness(&self, now: Instant) -> Duration {
        lateness(self.next, now)
    }

    /// When the next period is due; `None` before the first poll (due at once).
    pub const fn next(&self) -> Option<Instant> {
        self.next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(ms: u32) -> Instant {
        Instant::from_millis(ms)
    }

    #[test]
    fn wrapping_comparisons() {
        let before = t(u32::MAX - 5);
        let after = before + Duration::from_millis(10);
        assert_eq!(after.millis(), 4);
        assert!(after.reached(before));
        assert!(!before.reached(after));
        assert_eq!(after.since(before).millis(), 10);
        assert_eq!(before.since(after).millis(), 0);
    }

    /// The horizon: 2³¹ - 1 ms back is still the past (as `reached` says), 2³¹ is the future.
    #[test]
    fn since_at_the_horizon() {
        let earlier = t(u32::MAX - 2);
        let last_past = earlier + Duration::from_millis(i32::MAX as u32);
        assert!(last_past.reached(earlier));
        assert_eq!(last_past.since(earlier).millis(), i32::MAX as u32);
        let first_future = last_past + Duration::from_millis(1);
        assert!(!first_future.reached(earlier));
        assert_eq!(first_future.since(earlier).millis(), 0);
    }

    #[test]
    fn ticker_across_the_wrap() {
        let mut k = Ticker::new(Duration::from_millis(20));
        let start = u32::MAX - 30;
        assert!(k.poll(t(start)));
        assert!(!k.poll(t(start + 19)));
        assert!(k.poll(t(start + 20)));
        assert!(!k.poll(t(start.wrapping_add(39))));
        assert!(k.poll(t(start.wrapping_add(40))));
        assert_eq!(k.next(), Some(t(start.wrapping_add(60))));
    }

    #[test]
    fn ticker_resyncs_after_a_stall() {
        let mut k = Ticker::new(Duration::from_millis(20));
        assert!(k.poll(t(0)));
        assert_eq!(k.lateness(t(19)).millis(), 0, "not due yet");
        assert_eq!(k.lateness(t(25)).millis(), 5);
        assert!(k.poll(t(500)));
        assert!(!k.poll(t(501)));
        assert_eq!(k.next(), Some(t(520)));
    }

    /// `poll_schedule` as first written (the deadline after the one due, computed and
    /// compared as an `Instant`).
    fn poll_schedule_reference(next: &mut Option<Instant>, now: Instant, period: Duration) -> bool {
        match *next {
            None => {
                *next = Some(now + period);
                true
            }
            Some(due) if now.reached(due) => {
                let after = due + period;
                *next = Some(if now.reached(after) {
                    now + period
                } else {
                    after
                });
                true
            }
            Some(_) => false,
        }
    }

    #[test]
    fn poll_schedule_matches_its_reference() {
        let edges = [
            0u32,
            1,
            2,
            19,
            20,
            21,
            499,
            500,
            1999,
            2000,
            1 << 31,
            u32::MAX,
        ];
        let mut values: std::vec::Vec<u32> = std::vec::Vec::new();
        for e in edges {
            for base in [0u32, 7, 1 << 31, u32::MAX - 3] {
                values.push(base.wrapping_add(e));
                values.push(base.wrapping_sub(e));
            }
        }
        let mut rng = crate::XorShift(0x2545_F491);
        for _ in 0..64 {
            values.push(rng.next());
        }
        for &period in &[1u32, 20, 500, 2000, 65_535, 1 << 31, u32::MAX] {
            let period = Duration::from_millis(period);
            for &now in &values {
                let mut a = None;
                let mut b = None;
                assert_eq!(
                    poll_schedule(&mut a, t(now), period),
                    poll_schedule_reference(&mut b, t(now), period)
                );
                assert_eq!(a, b);
                for &due in &values {
                    let mut a = Some(t(due));
                    let mut b = Some(t(due));
                    assert_eq!(
                        poll_schedule(&mut a, t(now), period),
                        poll_schedule_reference(&mut b, t(now), period),
                        "{due} {now} {period:?}"
                    );
                    assert_eq!(a, b, "{due} {now} {period:?}");
                }
            }
        }
    }

    #[test]
    fn earliest() {
        let now = t(u32::MAX);
        assert_eq!(
            Instant::earliest(now, Some(t(3)), Some(t(u32::MAX))),
            Some(t(u32::MAX))
        );
        assert_eq!(Instant::earliest(now, None, Some(t(3))), Some(t(3)));
    }
}
