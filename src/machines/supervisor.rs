//! Watchdog supervision (spec §8, §9.1): the board may feed its hardware watchdog only while
//! the controller's periodic work runs on schedule.

use crate::time::Duration;

/// Decides whether the board may feed the hardware watchdog.
///
/// The controller asks it once per pass with the motor tick's lateness. Once a pass comes
/// later than half the watchdog timeout, the main loop has stalled: the feed is withheld from
/// then on, so the hardware watchdog resets the MCU within one timeout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Supervisor {
    withheld: bool,
}

impl Supervisor {
    /// Feeding allowed.
    pub const fn new() -> Supervisor {
        Supervisor { withheld: false }
    }

    /// True when the board may feed the watchdog now.
    pub fn may_feed(&mut self, lateness: Duration, watchdog_timeout: Duration) -> bool {
        if lateness.millis().saturating_mul(2) >= watchdog_timeout.millis() {
            self.withheld = true;
        }
        !self.withheld
    }

    /// True once a stall was seen (the feed stays withheld until reset).
    pub fn stalled(&self) -> bool {
        self.withheld
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn withholds_after_a_late_pass() {
        let w = Duration::from_millis(1000);
        let mut s = Supervisor::new();
        assert!(s.may_feed(Duration::from_millis(0), w));
        assert!(s.may_feed(Duration::from_millis(499), w));
        assert!(!s.may_feed(Duration::from_millis(500), w));
        assert!(!s.may_feed(Duration::from_millis(0), w), "stays withheld");
        assert!(s.stalled());
    }
}
