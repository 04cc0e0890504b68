//! The read side: where each query's response sits in the served snapshot, serving its bytes
//! and PEC, and a read's side effects (a status read seen, the 0xEF sequence number).

use super::*;

impl Target {
    /// Byte `i` of the served snapshot (0 out of range).
    #[inline(always)]
    pub(super) fn served(&self, i: u8) -> u8 {
        // `active + i` is below 256: an index past the snapshot reads the staging one's bytes
        // only when `i` is out of range, which no caller passes (a read's indices stay within
        // its response, checked against `read_end`).
        self.bufs
            .as_flattened()
            .get(self.active.wrapping_add(i) as usize)
            .copied()
            .unwrap_or(0)
    }

    /// Keeps the served snapshot's 0xEF bytes 0 (the status byte, as a status read now sees
    /// it) and 15 (the sequence number) current: after a flip, and after a read that changed
    /// either. Reads then serve 0xEF, like every response, straight from the buffer.
    #[inline(always)]
    pub(super) fn patch(&mut self) {
        let (was_read, sequence) = (self.status_was_read, self.sequence);
        patch(self.served_mut(), was_read, sequence);
    }

    /// The snapshot reads serve.
    #[inline(always)]
    pub(super) fn served_mut(&mut self) -> &mut [u8; SNAPSHOT] {
        if self.active == 0 {
            &mut self.bufs[0]
        } else {
            &mut self.bufs[1]
        }
    }

    /// Where `q`'s response is in the served snapshot: (offset from the snapshot's start,
    /// length, PEC excluded).
    ///
    /// Not inlined: without `ext` its arms are constants, and LLVM makes two 21-byte lookup
    /// tables of them (on AVR in SRAM), one pair per copy.
    #[inline(never)]
    pub(super) fn span(&self, q: Query) -> (u8, u8) {
        match q {
            // The status byte as reads see it: 0xEF's byte 0, which the target keeps current
            // (`patch`), so its place does not move when a status read clears it.
            Query::Status => (at::ALL_SENSORS + AllSensors::STATUS_INDEX as u8, 1),
            Query::Battery => (at::BATTERY, const { Query::Battery.response_len() as u8 }),
            Query::Position => (at::POSITION, const { Query::Position.response_len() as u8 }),
            Query::CannonStatus => (
                at::CANNON,
                const { Query::CannonStatus.response_len() as u8 },
            ),
            Query::Gps => (at::GPS, const { Query::Gps.response_len() as u8 }),
            Query::AllSensors => (
                at::ALL_SENSORS,
                const { Query::AllSensors.response_len() as u8 },
            ),
            Query::GpsPrecise
            | Query::Telemetry
            | Query::Diagnostics
            | Query::Version
            | Query::Counters
            | Query::Options => self.ext_span(),
        }
    }

    /// The extension response's span (never past its room; empty without `ext`, whose target
    /// never selects an extension query).
    #[inline(always)]
    pub(super) fn ext_span(&self) -> (u8, u8) {
        #[cfg(feature = "ext")]
        {
            let len = self.served(at::EXT_LEN);
            (
                at::EXT,
                if len as usize > EXT_LEN {
                    EXT_LEN as u8
                } else {
                    len
                },
            )
        }
        #[cfg(not(feature = "ext"))]
        (0, 0)
    }

    /// Points the read at `read_query`'s response in the served snapshot, nothing served.
    #[inline(always)]
    pub(super) fn aim_read(&mut self) {
        let (off, len) = self.span(self.read_query);
        self.read_at = off;
        self.read_start = off;
        self.read_end = off + len;
    }

    /// START + W (own address, write) while the open transaction is a read that has served no
    /// byte, such as a board's speculative read: what `start(Direction::Write)` does then, in
    /// a few stores and no call (for an interrupt body that saves only the registers it uses).
    /// Returns false and changes nothing in any other state; call [`Target::start`] then.
    #[inline(always)]
    pub fn start_write_unserved(&mut self) -> bool {
        if self.phase != Phase::Reading || self.read_at != self.read_start {
            return false;
        }
        self.begin_write();
        true
    }

    /// [`Target::stop`] then [`Target::start`]`(`[`Direction::Read`]`)` at the end of a read,
    /// for a board that opens the next read in advance (its speculative read) when the master
    /// NACKs the last byte: the same effect, with less work, since a read selects nothing: the
    /// new read is the same query's, from its first byte, its PEC from the read address byte
    /// alone. Returns the new read's first byte ([`Target::peek_read`]). Outside a read it
    /// does nothing and returns `None`: stop and start the read as usual then.
    #[inline]
    pub fn reopen_read(&mut self) -> Option<u8> {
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

    /// [`Target::peek_read`] of a read that has served no byte yet, such as a board's
    /// speculative read: the first byte of its response (or its PEC, for an empty one), with
    /// fewer checks, for a critical section (after [`Target::flip`]). On a read that has
    /// served bytes it still returns the first one, not the next.
    #[inline(always)]
    pub fn peek_first(&self) -> u8 {
        // Only an extension response can be empty: without `ext` every response has a first
        // byte, and the check is left out.
        if cfg!(feature = "ext") && self.read_start == self.read_end {
            return self.read_pec.value();
        }
        self.served(self.read_start)
    }

    /// The next byte of the read, without advancing: an indexed load, cheap enough to answer
    /// before releasing the clock. Follow it with [`Target::advance_read`].
    #[inline(always)]
    pub fn peek_read(&self) -> u8 {
        self.byte_at(self.read_at, self.read_pec)
    }

    /// The byte a read serves at index `i` of the served snapshot, with `pec` the read's PEC so
    /// far.
    #[inline(always)]
    pub(super) fn byte_at(&self, i: u8, pec: Pec) -> u8 {
        let end = self.read_end;
        if i < end {
            self.served(i)
        } else if PEC && i == end {
            pec.value()
        } else {
            0
        }
    }

    /// Counts the byte [`Target::peek_read`] gave as sent and updates the read's PEC.
    #[inline]
    pub fn advance_read(&mut self) {
        if self.phase != Phase::Reading {
            return;
        }
        // The byte sent is the response's byte here (what `peek_read` gave); past the response
        // it is not used. The next byte that comes back is not needed.
        let _ = self.advance_read_sent(self.served(self.read_at));
    }

    /// [`Target::advance_read`] then [`Target::peek_read`], for a board that passes `sent`, the
    /// byte it is sending (the last [`Target::peek_read`] value), so the PEC needs no second
    /// lookup. Everything is inlined: an AVR interrupt body that calls no function saves only
    /// the registers it uses.
    ///
    /// For the bytes of an open read only (a board calls it when the bus says a byte of a read
    /// was sent). Unlike [`Target::advance_read`] it does not check that a read is open, which
    /// keeps a register and a test out of that interrupt: outside a read it moves the last
    /// read's position and PEC, which the next read sets afresh, and changes nothing else.
    #[inline(always)]
    pub fn advance_read_sent(&mut self, sent: u8) -> u8 {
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

    /// Bytes of the current read still to come before the 0x00 padding: the rest of the
    /// response and (with `ext`) its PEC byte; 0 outside a read. A board with a transmit FIFO
    /// fills this many.
    pub fn read_remaining(&self) -> usize {
        if self.phase != Phase::Reading {
            return 0;
        }
        (self.read_end as usize + PEC as usize).saturating_sub(self.read_at as usize)
    }

    /// [`Target::peek_read`] then [`Target::advance_read`]. Outside a read, 0x00.
    #[inline]
    pub fn read_byte(&mut self) -> u8 {
        if self.phase != Phase::Reading {
            return 0;
        }
        let b = self.peek_read();
        self.advance_read();
        b
    }

    /// The read's side effects (a status read seen, the sequence advanced). One copy, called,
    /// for STOP and START; with `ext`, [`Target::reopen_read`] inlines
    /// [`Target::close_read_inline`].
    #[inline(never)]
    pub(super) fn close_read(&mut self) {
        self.close_read_inline();
    }

    /// [`Target::close_read`], inlined: the NACK that ends a read (an interrupt of every read)
    /// is spared a call.
    #[inline(always)]
    pub(super) fn close_read_inline(&mut self) {
        if self.read_at == self.read_start {
            return;
        }
        match self.read_query {
            Query::Status => self.note_status_read(),
            Query::AllSensors => {
                self.note_status_read();
                self.sequence = next_sequence(self.sequence);
            }
            _ => return,
        }
        self.sealed = false;
        self.patch();
    }

    pub(super) fn note_status_read(&mut self) {
        self.status_was_read = true;
        self.notes.status_read = Some(self.served_epoch());
    }

    /// The served snapshot's error epoch: a load from one of two fixed places (no bounds
    /// check, unlike `served`).
    #[inline(always)]
    pub(super) fn served_epoch(&self) -> u8 {
        if self.active == 0 {
            self.bufs[0][at::EPOCH as usize]
        } else {
            self.bufs[1][at::EPOCH as usize]
        }
    }
}
