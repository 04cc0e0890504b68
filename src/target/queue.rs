//! The write side: bytes into the ring of queued frames ([`QUEUE`]), the refusal of writes
//! while it is full and the overflow that keeps what cannot be refused, the E-stop flag, and
//! [`Target::take_frame`].

use super::*;

/// Frames the target holds for the main loop: eight back-to-back writes are never refused
/// (docs/protocol.md §1), whatever the main loop is doing while they arrive.
pub const QUEUE: usize = 8;

/// Bytes of one queue slot: the bytes a [`RawFrame`] keeps, then its length.
pub(super) const SLOT: usize = RawFrame::KEPT + 1;

/// Bytes of the queue's ring: [`QUEUE`] slots and one more, the one the open write is received
/// into (never a queued frame's).
pub(super) const RING: usize = (QUEUE + 1) * SLOT;
const _: () = assert!(RING < 256);

/// A three-byte write's last byte is a right PEC (with PEC framing; protocol v1 has none): the
/// PEC of the whole write, its address byte included (`write_pec`), is then 0.
#[inline(always)]
pub(super) fn pec_right(len: u8, write_pec: Pec) -> bool {
    PEC && len == 3 && (cfg!(fuzzing) || write_pec.value() == 0)
}

/// What `wire::decode` makes `Command::EmergencyStop` of, from a write's first two bytes, its
/// length and its PEC: `[FF, 00]`, or `[FF, 00, pec]` with its PEC right. The controller obeys
/// it even when PEC is required and whatever its state.
#[inline(always)]
pub(super) fn is_estop(first: u8, second: u8, len: u8, write_pec: Pec) -> bool {
    first == u8::from(Code::EmergencyStop) && second == 0 && (len == 2 || pec_right(len, write_pec))
}

/// The offset of the slot after the one at `at` in the ring.
#[inline(always)]
pub(super) const fn next_slot(at: u8) -> u8 {
    let n = at + SLOT as u8;
    if n as usize >= RING {
        0
    } else {
        n
    }
}

/// The writes that closed while the queue was full, kept so that nothing acknowledged is lost
/// (docs/protocol.md §1).
///
/// With the queue full the target refuses every further data byte of a write
/// ([`Target::acks_next`]), but it cannot refuse a write's first byte, which says whether the
/// write is an E-stop, nor the data byte of an `0xFF` write, which says whether it is
/// `FF 00`. So what can still close is a write of one byte, or an `0xFF` write (`FF d`, or
/// `FF 00 pec` with PEC framing). Each is kept here, in a form that does not grow, and handed
/// to the main loop after the queued frames ([`Target::take_frame`]) as the frames that have
/// the same effect, in this order:
///
/// 1. the last rejected one (a one-byte write that is not a query or the read pointer, or an
///    `0xFF` write with bad data or a bad PEC), so its error is latched;
/// 2. the last one-byte query (its response is selected at once, as always; the controller
///    hears of it too, with the extensions: it renders an extension query's response);
/// 3. `FF 00`, if an E-stop was among them;
/// 4. `FF 01`, if a resume came after the last E-stop among them (a resume before an E-stop
///    has no effect that lasts).
///
/// Until they have all been taken the queue counts as full, so no later write overtakes them.
///
/// Kept as four entries, one per kind in that order, each laid out as a queue slot (the bytes,
/// then the length; 0: empty), flat (8-bit offsets: cheap on AVR).
pub(super) type Overflow = [u8; 4 * SLOT];

/// The offsets of [`Overflow`]'s entries.
pub(super) mod kind {
    use super::SLOT;
    pub const REJECT: u8 = 0;
    pub const SELECT: u8 = SLOT as u8;
    pub const ESTOP: u8 = 2 * SLOT as u8;
    pub const RESUME: u8 = 3 * SLOT as u8;
}

impl Target {
    /// The master wrote `b` and the board acknowledged it. Ignored outside a write.
    ///
    /// A byte the board NACKed, as [`Target::acks_next`] asked, is not written: call
    /// [`Target::refused`] for it ([`Target::event`] does, for a [`BusEvent::Write`] that came
    /// after `acks_next` said false).
    #[inline]
    pub fn write(&mut self, b: u8) {
        if self.phase == Phase::Writing {
            // Into the ring's free slot (its first `SLOT - 1` bytes); the rest are counted.
            let len = self.rx_len;
            if (len as usize) < SLOT - 1 {
                // 8-bit: the ring is shorter than 256 bytes.
                if let Some(slot) = self
                    .queue
                    .get_mut(self.queue_tail.wrapping_add(len) as usize)
                {
                    *slot = b;
                }
            }
            // Not `saturating_add`: on AVR this compare-and-increment is half its code (this
            // runs in the board's byte-received interrupt). Not `inc` either: its form cost that
            // interrupt 12 more cycles.
            if len != u8::MAX {
                self.rx_len = len + 1;
            }
            if PEC {
                self.write_pec = self.write_pec.update(b);
            }
            // Whether the next byte is taken (docs/protocol.md §1, §3): with room in the
            // queue, always (`refuse` stays as `begin_write` left it); with the queue full,
            // only as far as an E-stop needs. A queue that has room during a write keeps it to
            // the write's end (only closing a write fills it), so one that is full now was full
            // at every byte before: the prefix is followed from the first byte on.
            if self.full {
                let ff = u8::from(Code::EmergencyStop);
                let prefix = if len == 0 {
                    b == ff
                } else {
                    PEC && len == 1 && b == 0 && self.estop_prefix
                };
                // Only PEC framing reads it back (protocol v1: an E-stop is two bytes).
                if PEC {
                    self.estop_prefix = prefix;
                }
                self.refuse = !prefix;
            }
        }
    }

    /// The board NACKed the open write's next byte, as [`Target::acks_next`] asked: the write
    /// is refused, counted ([`ReadNotes::refused`]) and forgotten, and the target is idle (the
    /// peripheral no longer listens to that write). [`Target::event`] calls it for a
    /// [`BusEvent::Write`] that came after `acks_next` said false; a board whose peripheral
    /// reports the NACKed byte apart (the AVR TWI's status 0x88) calls it for that byte.
    #[inline]
    pub fn refused(&mut self) {
        self.notes.refused = inc(self.notes.refused);
        self.abandon();
    }

    /// For a board whose peripheral NACKs as [`Target::acks_next`] asks but does not say
    /// whether the master sent the byte it NACKed (the RP2040's I2C with
    /// `IC_SLV_DATA_NACK_ONLY`: a NACKed byte is not stored and raises nothing). Call it when
    /// the open write ends (its STOP, a repeated START, or the next write's first byte),
    /// before [`Target::stop`] or [`Target::start`].
    ///
    /// A write refused after its first byte whose first byte is not a frame on its own (a
    /// query code or the read pointer 0x00 is one) must have had a data byte, which was
    /// NACKed: the write is refused as by [`Target::refused`], and this returns true. In
    /// every other case nothing changes, and the write closes with the bytes that were
    /// acknowledged. The one write it cannot tell apart is a command code written alone
    /// (a malformed one-byte frame) while the queue is full: it counts as refused, not
    /// rejected.
    pub fn unreported_nack(&mut self) -> bool {
        if self.phase != Phase::Writing || !self.refuse || self.rx_len != 1 {
            return false;
        }
        let first = self
            .queue
            .get(self.queue_tail as usize)
            .copied()
            .unwrap_or(0);
        if whole_alone(first) {
            return false;
        }
        self.refused();
        true
    }

    /// Whether the next data byte of the open write is to be acknowledged. A board asks after
    /// every [`Target::start`] and [`Target::write`] of a write, and NACKs the next byte when
    /// this is false (the AVR TWI clears TWEA; the RP2040's I2C sets `IC_SLV_DATA_NACK_ONLY`);
    /// the master's write then fails and it can retry. False only while the queue is full
    /// ([`QUEUE`]), and never for the first byte of a write or for what an E-stop needs.
    #[inline(always)]
    pub fn acks_next(&self) -> bool {
        !self.refuse
    }

    pub(super) fn close_write(&mut self) {
        let len = self.rx_len;
        self.rx_len = 0;
        self.refuse = false;
        if PEC {
            self.estop_prefix = false;
        }
        // What `wire::decode` would make of the frame, without decoding it (which keeps the
        // board's interrupt short): only a query code decodes to `Select`; `[q]` and `[q, x]`
        // always do, `[q, x, pec]` when its PEC is right, which is when the PEC of the whole
        // write (address byte included) is 0; longer frames never do.
        if len == 0 {
            return;
        }
        let write_pec = self.write_pec;
        // The frame was received into the ring's free slot: queuing it is storing its length
        // and moving the tail on.
        let tail = self.queue_tail;
        let full = self.full;
        let Some(slot) = self
            .queue
            .get_mut(tail as usize..)
            .and_then(|q| q.first_chunk_mut::<SLOT>())
        else {
            return;
        };
        let (first, second) = (slot[0], slot[1]);
        if let Some(q) = Query::accepted(first) {
            if len <= 2 || pec_right(len, write_pec) {
                self.selected = q;
            }
        }
        let estop = is_estop(first, second, len, write_pec);
        slot[SLOT - 1] = len;
        if estop {
            self.estop = 1;
        }
        if !full {
            self.queue_tail = next_slot(tail);
            let n = self.queue_len + 1;
            self.queue_len = n;
            self.full = n as usize >= QUEUE;
        } else {
            // The queue is full: only what `write` let through got here, all of it
            // acknowledged. Nothing acknowledged is lost.
            self.overflow_write();
        }
    }

    /// Keeps a write that closed while the queue was full ([`Overflow`]). Not inlined: it runs
    /// only then.
    #[inline(never)]
    pub(super) fn overflow_write(&mut self) {
        // The write, as it was received into the free slot.
        let Some(&image) = self
            .queue
            .get(self.queue_tail as usize..)
            .and_then(|q| q.first_chunk::<SLOT>())
        else {
            return;
        };
        let (first, second, len) = (image[0], image[1], image[SLOT - 1]);
        // As `close_write` judged it (this runs rarely: computed again, not passed).
        let k = if first == u8::from(Code::EmergencyStop) && len >= 2 {
            if is_estop(first, second, len, self.write_pec) {
                // A resume before it has no effect that lasts.
                self.drop_overflow(kind::RESUME);
                kind::ESTOP
            } else if second == 1 && len == 2 {
                kind::RESUME
            } else {
                kind::REJECT
            }
        } else if len == 1 && whole_alone(first) {
            // The read pointer does nothing; a query's response is selected already, and only
            // an extension query's needs the controller (protocol v1's controller does nothing
            // with a query write).
            if first == 0 || !PEC {
                return;
            }
            kind::SELECT
        } else {
            kind::REJECT
        };
        if let Some(e) = self.overflow_entry(k) {
            let was = e[SLOT - 1];
            *e = image;
            if was == 0 {
                self.overflowed += 1;
            }
        }
    }

    /// The overflow's entry at offset `k`.
    #[inline(always)]
    pub(super) fn overflow_entry(&mut self, k: u8) -> Option<&mut [u8; SLOT]> {
        self.overflow
            .get_mut(k as usize..)
            .and_then(|o| o.first_chunk_mut::<SLOT>())
    }

    /// Empties the overflow's entry at offset `k`.
    pub(super) fn drop_overflow(&mut self, k: u8) {
        if let Some(e) = self.overflow_entry(k) {
            if e[SLOT - 1] != 0 {
                e[SLOT - 1] = 0;
                self.overflowed -= 1;
            }
        }
    }

    /// The offset of the overflow's first entry in use, if any.
    #[inline(always)]
    pub(super) fn overflow_first(&self) -> Option<u8> {
        if self.overflowed == 0 {
            return None;
        }
        let used = |k: u8| {
            self.overflow
                .get(k as usize + SLOT - 1)
                .is_some_and(|&n| n != 0)
        };
        Some(if used(kind::REJECT) {
            kind::REJECT
        } else if used(kind::SELECT) {
            kind::SELECT
        } else if used(kind::ESTOP) {
            kind::ESTOP
        } else {
            kind::RESUME
        })
    }

    /// True once after a write closed (by STOP or repeated START) with a frame that
    /// [`wire::decode`] makes [`wire::Command::EmergencyStop`]: `FF 00`, or `FF 00 pec` with
    /// its PEC right (a wrong PEC, a longer frame or `FF 01` is not flagged). Clears the flag.
    ///
    /// For an interrupt-driven board, to cut the motors in the interrupt itself instead of
    /// waiting for the main loop (docs/protocol.md §3 gives the E-stop 1 ms). The frame reaches
    /// the controller as usual ([`Target::take_frame`], also when it closed with the queue
    /// full), and the controller latches the E-stop from it. Until [`Target::take_frame`] has
    /// returned `None` (every frame before and including it handled), the board should hold
    /// its motors at duty 0 against the controller's earlier state (see the ATmega328P
    /// firmware).
    #[inline]
    pub fn take_estop(&mut self) -> bool {
        core::mem::take(&mut self.estop) != 0
    }

    /// The next frame for the main loop, oldest first; after the queued ones, those that closed
    /// while the queue was full, with the effect docs/protocol.md §1 describes.
    pub fn take_frame(&mut self) -> Option<RawFrame> {
        // From the queue's oldest slot, or, the queue empty, from the overflow's first entry
        // (then emptied): one copy of the slot into the frame, byte by byte (on AVR a `memcpy`
        // call costs more than the copy, and this runs with interrupts off).
        let from_queue = self.queue_len != 0;
        let h = self.queue_head;
        let slot = if from_queue {
            self.queue
                .get_mut(h as usize..)
                .and_then(|q| q.first_chunk_mut::<SLOT>())
        } else {
            let k = self.overflow_first()?;
            self.overflow_entry(k)
        }?;
        // The kept bytes one by one, spelled out: a loop or an iterator here compiled to a
        // loop through the stack on AVR.
        const _: () = assert!(MAX_FRAME == 4);
        let at = |i: usize| if i < RawFrame::KEPT { slot[i] } else { 0 };
        let bytes = [at(0), at(1), at(2), at(3)];
        let len = slot[SLOT - 1];
        if from_queue {
            self.queue_head = next_slot(h);
            self.queue_len -= 1;
        } else {
            slot[SLOT - 1] = 0;
            self.overflowed -= 1;
        }
        // Room now, unless the overflow still holds some (it comes out first).
        self.full = self.overflowed != 0;
        Some(RawFrame { bytes, len })
    }
}

/// A write of this code alone is a whole frame: the read pointer 0x00, or a query (which
/// selects its response).
#[inline(always)]
fn whole_alone(first: u8) -> bool {
    first == 0 || Query::accepted(first).is_some()
}
