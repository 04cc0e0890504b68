//! The cannon: a pulse of 1–255 ms, then a cooldown measured from the end of the pulse
//! (spec §8: 2000 ms; docs/protocol.md §2).

use crate::time::{Duration, Instant};

/// Where the cannon is in its cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CannonState {
    /// Ready to fire.
    #[default]
    Ready,
    /// The trigger output is on until the deadline.
    Firing {
        /// End of the pulse.
        until: Instant,
    },
    /// Cooling down until the deadline.
    Cooldown {
        /// End of the cooldown.
        until: Instant,
    },
}

/// Why a fire command was not obeyed (ignored and counted, no error: docs/protocol.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FireError {
    /// A pulse is in progress.
    Firing,
    /// The cooldown has not elapsed.
    CoolingDown,
}

/// The cannon's pulse and cooldown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Cannon {
    // A phase byte and one deadline rather than a `CannonState` (an enum with a payload per
    // variant): smaller code on an 8-bit MCU. `until` is meaningless when ready.
    phase: Phase,
    until: Instant,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
enum Phase {
    #[default]
    Ready,
    Firing,
    Cooldown,
}

impl Cannon {
    /// Ready.
    pub const fn new() -> Cannon {
        Cannon {
            phase: Phase::Ready,
            until: Instant::from_millis(0),
        }
    }

    /// The state now (call [`Cannon::poll`] first).
    pub fn state(&self) -> CannonState {
        let until = self.until;
        match self.phase {
            Phase::Ready => CannonState::Ready,
            Phase::Firing => CannonState::Firing { until },
            Phase::Cooldown => CannonState::Cooldown { until },
        }
    }

    /// True when ready to fire.
    pub fn is_ready(&self) -> bool {
        self.phase == Phase::Ready
    }

    /// True while the trigger output is on.
    pub fn is_firing(&self) -> bool {
        self.phase == Phase::Firing
    }

    /// Starts a pulse of `pulse_ms` (≥ 1) at `now`, if ready.
    pub fn fire(&mut self, now: Instant, pulse_ms: u8) -> Result<(), FireError> {
        match self.phase {
            Phase::Ready => {
                self.phase = Phase::Firing;
                self.until = now + Duration::from_millis(pulse_ms as u32);
                Ok(())
            }
            Phase::Firing => Err(FireError::Firing),
            Phase::Cooldown => Err(FireError::CoolingDown),
        }
    }

    /// Cuts a pulse short at `now` (E-stop, failsafe); the cooldown starts now.
    pub fn cut(&mut self, now: Instant, cooldown: Duration) {
        if self.is_firing() {
            self.phase = Phase::Cooldown;
            self.until = now + cooldown;
        }
    }

    /// Advances to `now`: a pulse ends at its deadline and the cooldown starts there.
    // Not inlined: the controller polls it from its tick and before a fire (flash).
    #[inline(never)]
    pub fn poll(&mut self, now: Instant, cooldown: Duration) {
        // The deadline loaded and compared once in each phase (a pulse's end, then its
        // cooldown's if that has passed too).
        let mut until = self.until;
        if self.phase == Phase::Ready || !now.reached(until) {
            return;
        }
        if self.phase == Phase::Firing {
            until = until + cooldown;
            self.until = until;
            if !now.reached(until) {
                self.phase = Phase::Cooldown;
                return;
            }
        }
        self.phase = Phase::Ready;
    }

    /// The next deadline, if any.
    pub fn poll_at(&self) -> Option<Instant> {
        match self.phase {
            Phase::Ready => None,
            Phase::Firing | Phase::Cooldown => Some(self.until),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const COOL: Duration = Duration::from_millis(2000);

    fn t(ms: u32) -> Instant {
        Instant::from_millis(ms)
    }

    #[test]
    fn pulse_then_cooldown_from_its_end() {
        let mut c = Cannon::new();
        c.fire(t(100), 128).unwrap();
        c.poll(t(227), COOL);
        assert!(c.is_firing());
        c.poll(t(228), COOL);
        assert_eq!(c.state(), CannonState::Cooldown { until: t(2228) });
        assert_eq!(c.fire(t(2000), 5), Err(FireError::CoolingDown));
        c.poll(t(2227), COOL);
        assert!(!c.is_ready());
        c.poll(t(2228), COOL);
        assert!(c.is_ready());
    }

    #[test]
    fn late_poll_still_measures_from_the_pulse_end() {
        let mut c = Cannon::new();
        c.fire(t(0), 10).unwrap();
        c.poll(t(3000), COOL);
        assert!(c.is_ready());
    }

    #[test]
    fn across_the_wrap() {
        let mut c = Cannon::new();
        let start = u32::MAX - 50;
        c.fire(t(start), 100).unwrap();
        assert_eq!(c.fire(t(start + 1), 1), Err(FireError::Firing));
        c.poll(t(start.wrapping_add(100)), COOL);
        assert_eq!(c.poll_at(), Some(t(start.wrapping_add(2100))));
    }

    /// `poll` as first written.
    fn poll_reference(c: &mut Cannon, now: Instant, cooldown: Duration) {
        if c.phase == Phase::Firing && now.reached(c.until) {
            c.phase = Phase::Cooldown;
            c.until = c.until + cooldown;
        }
        if c.phase == Phase::Cooldown && now.reached(c.until) {
            c.phase = Phase::Ready;
        }
    }

    #[test]
    fn poll_matches_its_reference() {
        let mut values = std::vec::Vec::new();
        for base in [0u32, 1 << 31, u32::MAX - 100] {
            for e in [
                0u32,
                1,
                127,
                128,
                1999,
                2000,
                2001,
                2128,
                2129,
                1 << 30,
                (1 << 31) - 1,
            ] {
                values.push(base.wrapping_add(e));
                values.push(base.wrapping_sub(e));
            }
        }
        for phase in [Phase::Ready, Phase::Firing, Phase::Cooldown] {
            for &until in &values {
                for &now in &values {
                    for cooldown in [0u32, 1, 2000, 1 << 31, u32::MAX] {
                        let cooldown = Duration::from_millis(cooldown);
                        let mut a = Cannon {
                            phase,
                            until: t(until),
                        };
                        let mut b = a;
                        a.poll(t(now), cooldown);
                        poll_reference(&mut b, t(now), cooldown);
                        assert_eq!(a, b, "{phase:?} {until} {now} {cooldown:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn cut_starts_cooldown_now() {
        let mut c = Cannon::new();
        c.fire(t(0), 200).unwrap();
        c.cut(t(50), COOL);
        assert_eq!(c.state(), CannonState::Cooldown { until: t(2050) });
    }
}
