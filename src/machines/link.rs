//! The link-loss failsafe (**ext**, docs/protocol.md §7): no valid frame for the timeout → the
//! controller makes the hull safe; the next valid frame restores the link.

use crate::time::{Duration, Instant};

/// Watches the time since the last valid frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LinkWatch {
    last: Option<Instant>,
    lost: bool,
}

impl LinkWatch {
    /// No frame seen yet; the clock starts at the first [`LinkWatch::poll`] or frame.
    pub const fn new() -> LinkWatch {
        LinkWatch {
            last: None,
            lost: false,
        }
    }

    /// A valid frame arrived at `now`: the link is up.
    pub fn frame(&mut self, now: Instant) {
        self.last = Some(now);
        self.lost = false;
    }

    /// True exactly once when the link is lost: `timeout` passed since the last valid frame
    /// (or since the watch started). A zero timeout means off.
    pub fn poll(&mut self, now: Instant, timeout: Duration) -> bool {
        let last = *self.last.get_or_insert(now);
        if timeout.millis() == 0 || self.lost {
            return false;
        }
        if now.since(last) >= timeout {
            self.lost = true;
            true
        } else {
            false
        }
    }

    /// Restarts the clock at `now` without a frame: a lost link stays lost (only a frame
    /// restores it). The controller needs no call of it: the frame that sets a timeout is a
    /// frame ([`LinkWatch::frame`]), so the timeout counts from it.
    pub fn restart(&mut self, now: Instant) {
        self.last = Some(now);
    }

    /// True while the failsafe is active.
    pub fn lost(&self) -> bool {
        self.lost
    }

    /// When the link is lost if no frame comes, while a timeout is set.
    pub fn poll_at(&self, timeout: Duration) -> Option<Instant> {
        match self.last {
            Some(last) if timeout.millis() != 0 && !self.lost => Some(last + timeout),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Duration = Duration::from_millis(500);

    #[test]
    fn lost_once_after_the_timeout_across_the_wrap() {
        let t0 = u32::MAX - 100;
        let at = |dt: u32| Instant::from_millis(t0.wrapping_add(dt));
        let mut w = LinkWatch::new();
        w.frame(at(0));
        assert!(!w.poll(at(499), T));
        assert_eq!(w.poll_at(T), Some(at(500)));
        assert!(w.poll(at(500), T));
        assert!(w.lost());
        assert!(!w.poll(at(501), T), "reported once");
        w.frame(at(600));
        assert!(!w.lost());
        assert!(!w.poll(at(1099), T));
        assert!(w.poll(at(1100), T));
    }

    #[test]
    fn restart_moves_the_deadline_and_keeps_a_loss() {
        let mut w = LinkWatch::new();
        w.frame(Instant::from_millis(0));
        w.restart(Instant::from_millis(400));
        assert_eq!(w.poll_at(T), Some(Instant::from_millis(900)));
        assert!(!w.poll(Instant::from_millis(899), T));
        assert!(w.poll(Instant::from_millis(900), T));
        w.restart(Instant::from_millis(1000));
        assert!(w.lost(), "only a frame restores the link");
    }

    #[test]
    fn off_when_zero() {
        let mut w = LinkWatch::new();
        w.frame(Instant::from_millis(0));
        assert!(!w.poll(Instant::from_millis(1_000_000), Duration::from_millis(0)));
        assert_eq!(w.poll_at(Duration::from_millis(0)), None);
    }
}
