//! I2C-timeout tracking (docs/protocol.md §3): a transaction left open longer than the SMBus
//! clock-low timeout (35 ms) is abandoned and the peripheral re-initialised.

use crate::time::{Duration, Instant};

/// Watches the bus target's open transaction from the main loop.
///
/// The target numbers its transactions; the watch remembers when it first saw the current
/// one open. It needs no clock in the interrupt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BusWatch {
    seen: Option<(u8, Instant)>,
}

impl BusWatch {
    /// Nothing seen yet.
    pub const fn new() -> BusWatch {
        BusWatch { seen: None }
    }

    /// `open` is the number of the transaction open now, if any. True when it has been open
    /// for `timeout` or longer: the caller abandons it and re-initialises the peripheral.
    pub fn poll(&mut self, now: Instant, open: Option<u8>, timeout: Duration) -> bool {
        match (open, self.seen) {
            (None, _) => {
                self.seen = None;
                false
            }
            (Some(id), Some((seen_id, since))) if id == seen_id => {
                if now.since(since) >= timeout {
                    self.seen = None;
                    true
                } else {
                    false
                }
            }
            (Some(id), _) => {
                self.seen = Some((id, now));
                false
            }
        }
    }

    /// When the open transaction times out, if one is open.
    pub fn poll_at(&self, timeout: Duration) -> Option<Instant> {
        self.seen.map(|(_, since)| since + timeout)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Duration = Duration::from_millis(35);

    #[test]
    fn times_out_at_35_ms() {
        let mut w = BusWatch::new();
        let t0 = u32::MAX - 10;
        assert!(!w.poll(Instant::from_millis(t0), Some(3), T));
        assert!(!w.poll(Instant::from_millis(t0.wrapping_add(34)), Some(3), T));
        assert!(w.poll(Instant::from_millis(t0.wrapping_add(35)), Some(3), T));
    }

    #[test]
    fn poll_at_is_the_open_transactions_timeout() {
        let mut w = BusWatch::new();
        assert_eq!(w.poll_at(T), None, "nothing open");
        let t0 = u32::MAX - 10;
        w.poll(Instant::from_millis(t0), Some(3), T);
        w.poll(Instant::from_millis(t0.wrapping_add(20)), Some(3), T);
        assert_eq!(
            w.poll_at(T),
            Some(Instant::from_millis(t0.wrapping_add(35)))
        );
        w.poll(Instant::from_millis(t0.wrapping_add(21)), Some(4), T);
        assert_eq!(
            w.poll_at(T),
            Some(Instant::from_millis(t0.wrapping_add(56)))
        );
        w.poll(Instant::from_millis(t0.wrapping_add(22)), None, T);
        assert_eq!(w.poll_at(T), None, "closed");
    }

    #[test]
    fn a_new_transaction_restarts_the_clock() {
        let mut w = BusWatch::new();
        assert!(!w.poll(Instant::from_millis(0), Some(1), T));
        assert!(!w.poll(Instant::from_millis(30), Some(2), T));
        assert!(!w.poll(Instant::from_millis(60), Some(2), T));
        assert!(w.poll(Instant::from_millis(65), Some(2), T));
        assert!(!w.poll(Instant::from_millis(66), None, T));
    }
}
