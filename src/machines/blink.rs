//! BLINK: 500 ms on / 500 ms off, one phase shared by every blinking light (docs/protocol.md §2).

use crate::time::{poll_schedule, Duration, Instant};

/// The shared blink phase.
///
/// It starts "on" when the first light enters BLINK and runs while any light blinks; a light
/// that enters BLINK while another blinks joins the running phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Blinker {
    /// `Some(next toggle)` while running.
    next: Option<Instant>,
    on: bool,
}

impl Blinker {
    /// Not running.
    pub const fn new() -> Blinker {
        Blinker {
            next: None,
            on: false,
        }
    }

    /// Starts the phase "on" at `now`, unless it is already running.
    pub fn start(&mut self, now: Instant, half_period: Duration) {
        if self.next.is_none() {
            self.on = true;
            self.next = Some(now + half_period);
        }
    }

    /// Stops the phase (no light blinks any more).
    pub fn stop(&mut self) {
        *self = Blinker::new();
    }

    /// True while running.
    pub fn running(&self) -> bool {
        self.next.is_some()
    }

    /// Advances the phase to `now`.
    pub fn poll(&mut self, now: Instant, half_period: Duration) {
        // A ticker's rule (one shared copy): after a stall of more than a half period, the
        // phase restarts from now.
        if self.next.is_some() && poll_schedule(&mut self.next, now, half_period) {
            self.on = !self.on;
        }
    }

    /// The blinking lights' level now.
    pub fn is_on(&self) -> bool {
        self.on && self.next.is_some()
    }

    /// The next toggle, while running.
    pub fn poll_at(&self) -> Option<Instant> {
        self.next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: Duration = Duration::from_millis(500);

    #[test]
    fn half_periods_to_the_millisecond() {
        let mut b = Blinker::new();
        assert!(!b.running());
        let t0 = u32::MAX - 700; // crosses the wrap
        b.start(Instant::from_millis(t0), H);
        assert!(b.running());
        for (dt, on) in [
            (0, true),
            (499, true),
            (500, false),
            (999, false),
            (1000, true),
            (1499, true),
            (1500, false),
        ] {
            b.poll(Instant::from_millis(t0.wrapping_add(dt)), H);
            assert_eq!(b.is_on(), on, "at +{dt}");
        }
    }

    #[test]
    fn second_light_joins_the_phase() {
        let mut b = Blinker::new();
        b.start(Instant::from_millis(0), H);
        b.poll(Instant::from_millis(600), H);
        b.start(Instant::from_millis(600), H);
        assert!(!b.is_on());
        assert_eq!(b.poll_at(), Some(Instant::from_millis(1000)));
    }

    #[test]
    fn stop_ends_the_phase_off() {
        let mut b = Blinker::new();
        b.start(Instant::from_millis(0), H);
        b.poll(Instant::from_millis(100), H);
        assert!(b.is_on() && b.running());
        b.stop();
        assert!(!b.is_on() && !b.running());
        assert_eq!(b.poll_at(), None);
        b.poll(Instant::from_millis(600), H);
        assert!(!b.is_on(), "a stopped phase does not toggle");
    }
}
