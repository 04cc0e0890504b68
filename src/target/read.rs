//! The read side: where each query's response sits in the served snapshot, serving its bytes
//! and PEC, and a read's side effects (a status read seen, the 0xEF sequence number).

use super::lowlevel::FrontEnd;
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

    /// The next byte of the read, without advancing: an indexed load, cheap enough to answer
    /// before releasing the clock. Follow it with [`Target::advance_read`].
    #[inline(always)]
    pub fn peek_read(&self) -> u8 {
        self.byte_at(self.read_at, self.read_pec)
    }

    /// The first byte a plain read (START, then our address with R) would serve if it opened
    /// now: the selected response's first byte, or, for an empty one, its PEC. A board can
    /// load it into its transmitter the moment the read request comes, and open the read
    /// ([`Target::start`]) after releasing the clock. It changes when a transaction closes
    /// and when a snapshot is switched in ([`Target::flip`], [`Target::install`]): ask again
    /// after each.
    pub fn first_read_byte(&self) -> u8 {
        let (off, len) = self.span(self.selected);
        if len != 0 {
            self.served(off)
        } else if PEC {
            self.address_pecs[1].value()
        } else {
            0
        }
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
    /// for STOP and START; with `ext`, [`FrontEnd::reopen_read`] inlines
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
