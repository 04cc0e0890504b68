//! **Low level**: the calls an interrupt front end written to a cycle budget uses (the
//! ATmega328P firmware's asm front end and its per-status bodies), beside the main API of
//! [`Target`]. A board that feeds [`Target::event`] (or [`Target::start`], [`Target::write`],
//! [`Target::read_byte`] and [`Target::stop`]) needs none of them.
//!
//! Each is a shortcut for a sequence of main-API calls in one state of the bus, with fewer
//! checks, inlined so that an interrupt body that calls no function saves only the registers it
//! uses. They come as the trait [`FrontEnd`], implemented for [`Target`]: a board that wants
//! them adds `use hull_controller::target::lowlevel::FrontEnd;` and calls them as methods.
//!
//! ```
//! use hull_controller::target::lowlevel::FrontEnd;
//! use hull_controller::target::{Direction, Responses, Target};
//!
//! let mut t = Target::new(0x08, Responses::ZERO);
//! t.start(Direction::Read); // a speculative read: opened before the master asks
//! assert_eq!(t.peek_first(), t.peek_read());
//! assert!(t.start_write_unserved()); // the master wrote instead: no byte was served
//! ```

use super::*;

mod sealed {
    pub trait Sealed {}
    impl Sealed for super::Target {}
}

/// The low-level calls of an interrupt front end (see the [module docs](self)). Implemented
/// for [`Target`] only.
pub trait FrontEnd: sealed::Sealed {
    /// [`Target::peek_read`] of a read that has served no byte yet, such as a board's
    /// speculative read: the first byte of its response (or its PEC, for an empty one), with
    /// fewer checks, for a critical section (after [`Target::flip`]). On a read that has
    /// served bytes it still returns the first one, not the next.
    fn peek_first(&self) -> u8;

    /// [`Target::advance_read`] then [`Target::peek_read`], for a board that passes `sent`, the
    /// byte it is sending (the last [`Target::peek_read`] value), so the PEC needs no second
    /// lookup. Everything is inlined: an AVR interrupt body that calls no function saves only
    /// the registers it uses.
    ///
    /// For the bytes of an open read only (a board calls it when the bus says a byte of a read
    /// was sent). Unlike [`Target::advance_read`] it does not check that a read is open, which
    /// keeps a register and a test out of that interrupt: outside a read it moves the last
    /// read's position and PEC, which the next read sets afresh, and changes nothing else.
    fn advance_read_sent(&mut self, sent: u8) -> u8;

    /// START + W (own address, write) while the open transaction is a read that has served no
    /// byte, such as a board's speculative read: what `start(Direction::Write)` does then, in
    /// a few stores and no call (for an interrupt body that saves only the registers it uses).
    /// Returns false and changes nothing in any other state; call [`Target::start`] then.
    fn start_write_unserved(&mut self) -> bool;

    /// [`Target::stop`] then [`Target::start`]`(`[`Direction::Read`]`)` at the end of a read,
    /// for a board that opens the next read in advance (its speculative read) when the master
    /// NACKs the last byte: the same effect, with less work, since a read selects nothing: the
    /// new read is the same query's, from its first byte, its PEC from the read address byte
    /// alone. Returns the new read's first byte ([`Target::peek_read`]). Outside a read it
    /// does nothing and returns `None`: stop and start the read as usual then.
    fn reopen_read(&mut self) -> Option<u8>;
}

impl FrontEnd for Target {
    #[inline(always)]
    fn peek_first(&self) -> u8 {
        // Only an extension response can be empty: without `ext` every response has a first
        // byte, and the check is left out.
        if cfg!(feature = "ext") && self.read_start == self.read_end {
            return self.read_pec.value();
        }
        self.served(self.read_start)
    }

    #[inline(always)]
    fn advance_read_sent(&mut self, sent: u8) -> u8 {
        // `sent` counted (the PEC takes it if it is a response byte; the position moves up to
        // one past the PEC byte, then stays there: 0x00 padding, and `read_end` < 255, so no
        // overflow), then the byte at the new position (as `byte_at`), with the response's
        // bytes (every byte but the last two of a read) on one path that tests the position
        // twice, not four times.
        let (i, end) = (self.read_at, self.read_end);
        if i < end {
            let mut pec = self.read_pec;
            if PEC {
                pec = pec.update(sent);
                self.read_pec = pec;
            }
            let next = i + 1;
            self.read_at = next;
            if next < end {
                self.served(next)
            } else if PEC {
                pec.value()
            } else {
                0
            }
        } else {
            // The PEC byte (or, without `ext`, the first padding byte) was sent: past it,
            // padding, where the position stays.
            if i == end {
                self.read_at = i + 1;
            }
            0
        }
    }

    #[inline(always)]
    fn start_write_unserved(&mut self) -> bool {
        if self.phase != Phase::Reading || self.read_at != self.read_start {
            return false;
        }
        self.begin_write();
        true
    }

    #[inline]
    fn reopen_read(&mut self) -> Option<u8> {
        if self.phase != Phase::Reading {
            return None;
        }
        // Inlined with `ext`, where it spares the NACK 5 cycles; without, the call costs the
        // same as the registers the inlined copy needs saved, and the copy 150 B of flash.
        if PEC {
            self.close_read_inline();
        } else {
            self.close_read();
        }
        self.transaction = self.transaction.wrapping_add(1);
        // `read_query` is still `selected` (no write came since the read opened), and its
        // response is where it was.
        self.read_at = self.read_start;
        if PEC {
            self.read_pec = self.address_pecs[1];
        }
        Some(self.peek_first())
    }
}
