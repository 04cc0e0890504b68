//! [`BusRecorder`]: the master's writes as a stream of bus events spells them, for harnesses
//! that feed the target raw events (the fuzz targets, the property tests) and must know which
//! frame an event closes.

use hull_controller::target::{BusEvent, Direction};

/// Follows bus events as the target sees them and records the bytes of the open write
/// transaction: a START in the write direction opens one, a `Write` adds its byte, and the
/// next START (either direction) or STOP closes it. Reads record nothing.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct BusRecorder {
    writing: Option<Vec<u8>>,
}

impl BusRecorder {
    /// No transaction open.
    pub fn new() -> BusRecorder {
        BusRecorder::default()
    }

    /// Records `e`; returns the bytes of the write it closes, if it closes one (an
    /// address-only write closes with no bytes).
    pub fn event(&mut self, e: BusEvent) -> Option<Vec<u8>> {
        match e {
            BusEvent::Start(dir) => {
                let closed = self.writing.take();
                if dir == Direction::Write {
                    self.writing = Some(Vec::new());
                }
                closed
            }
            BusEvent::Write(b) => {
                if let Some(w) = &mut self.writing {
                    w.push(b);
                }
                None
            }
            BusEvent::Read => None,
            BusEvent::Stop => self.writing.take(),
        }
    }

    /// The bytes of the open write so far, `None` when no write is open.
    pub fn open_write(&self) -> Option<&[u8]> {
        self.writing.as_deref()
    }

    /// Forgets the open write, as the target does when it abandons a transaction (the I2C
    /// timeout).
    pub fn abandon(&mut self) {
        self.writing = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_closes_at_stop_or_at_the_next_start() {
        let mut r = BusRecorder::new();
        assert_eq!(r.event(BusEvent::Start(Direction::Write)), None);
        assert_eq!(r.event(BusEvent::Write(0x20)), None);
        assert_eq!(r.event(BusEvent::Write(0x96)), None);
        assert_eq!(r.open_write(), Some(&[0x20, 0x96][..]));
        assert_eq!(r.event(BusEvent::Stop), Some(vec![0x20, 0x96]));
        assert_eq!(r.open_write(), None);
        // A combined transaction: the repeated START closes the write part.
        r.event(BusEvent::Start(Direction::Write));
        r.event(BusEvent::Write(0xF0));
        assert_eq!(r.event(BusEvent::Start(Direction::Read)), Some(vec![0xF0]));
        assert_eq!(r.event(BusEvent::Read), None);
        assert_eq!(r.event(BusEvent::Stop), None);
        // Address only; an abandoned write closes nothing.
        r.event(BusEvent::Start(Direction::Write));
        assert_eq!(r.event(BusEvent::Stop), Some(vec![]));
        r.event(BusEvent::Start(Direction::Write));
        r.event(BusEvent::Write(0x30));
        r.abandon();
        assert_eq!(r.event(BusEvent::Stop), None);
        // Bytes outside a write are not recorded.
        assert_eq!(r.event(BusEvent::Write(1)), None);
        assert_eq!(r.open_write(), None);
    }
}
