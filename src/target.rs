//! The bus target: the I2C slave side, small enough to run in an interrupt.
//!
//! [`Target`] consumes bus events (a start with its direction, written bytes, read requests,
//! a stop), collects each write into a [`RawFrame`] and hands whole frames to the main loop
//! through a small queue. Reads are served from [`Responses`], a snapshot the main loop
//! rendered *before* the read began, so answering a read byte is a table lookup: the slave
//! barely stretches the clock (the Raspberry Pi's I2C controller mishandles clock stretching).
//!
//! The target applies the protocol's selection rules itself (docs/protocol.md §1): a query frame
//! selects its response at once, so a query written and read back in one combined
//! transaction returns that query's data with no race against the main loop. It also applies
//! a read's side effects on what later reads see: the 0xEF sequence number and the clearing of
//! the latched error bit (docs/protocol.md §4, §8), and tells the main loop about them.
//!
//! Nothing the target acknowledges is lost (docs/protocol.md §1): it holds [`QUEUE`] frames,
//! and while they are all in use it asks the board to refuse the next data byte of a write
//! ([`Target::acks_next`]; the board NACKs it and reports it with [`Target::refused`]), so the
//! master's write fails and can be sent again. What it cannot refuse (a write's first byte,
//! and what an E-stop needs) it takes and hands over after the queued frames. `FF 00` is never
//! refused, and [`Target::take_estop`] flags it at once.
//!
//! # A board's calls
//!
//! - Bus events in, from the interrupt: [`Target::event`] with a [`BusEvent`], or its parts
//!   [`Target::start`], [`Target::write`] (then [`Target::acks_next`]: false means NACK the
//!   next data byte, and report it with [`Target::refused`]), [`Target::read_byte`] (or
//!   [`Target::peek_read`] and [`Target::advance_read`], with [`Target::read_remaining`] for a
//!   transmit FIFO) and [`Target::stop`]. A peripheral that NACKs without reporting the byte
//!   (the RP2040's): [`Target::unreported_nack`] when the write ends. One that must have a
//!   read's first byte ready before it releases the clock: [`Target::first_read_byte`].
//! - The E-stop flag, in the interrupt after a write closed: [`Target::take_estop`].
//! - Frames out, in the main loop: [`Target::take_frame`] until `None`, each to
//!   [`Controller::handle`](crate::Controller::handle).
//! - Notes: [`Target::take_notes`] to [`Controller::notes`](crate::Controller::notes).
//! - The bus watch: [`Target::open_transaction`] to
//!   [`Controller::watch_bus`](crate::Controller::watch_bus); on a timeout, [`Target::abandon`].
//! - Snapshot install, while [`Target::is_idle`]: [`Target::install`] of
//!   [`Controller::render`](crate::Controller::render)'s snapshot; or in short critical
//!   sections, [`Target::stage`] (or any writes into [`Target::staging`]), optionally
//!   [`Target::seal`], then [`Target::flip`].
//!
//! ```
//! use hull_controller::hw::ResetCause;
//! use hull_controller::target::{BusEvent, Direction, Target};
//! use hull_controller::{Config, Controller, Instant};
//! # use hull_controller::hw::*; use hull_controller::scale::*;
//! # struct Board; impl Motors for Board { fn drive(&mut self, _: Motor, _: Duty) {} }
//! # impl Outputs for Board { fn set(&mut self, _: Output, _: bool) {} }
//! # impl BatteryAdc for Board { fn sample(&mut self) -> Option<AdcRaw> { AdcRaw::new(443) } }
//! # impl PositionSource for Board {} impl GpsSource for Board {}
//! # impl Watchdog for Board { fn feed(&mut self) {} }
//! let mut ctl = Controller::new(Config::DEFAULT, ResetCause::PowerOn).unwrap();
//! let mut target = Target::new(Config::DEFAULT.address, ctl.render());
//! let mut board = Board;
//!
//! // The interrupt: one call per bus event (here a write of `FF 00`, then a status read).
//! let mut estop = false;
//! for e in [BusEvent::Start(Direction::Write), BusEvent::Write(0xFF), BusEvent::Write(0x00)] {
//!     target.event(e);
//! }
//! target.event(BusEvent::Stop);
//! estop |= target.take_estop(); // a board cuts the motors here
//!
//! // The main loop, each step in a short critical section.
//! let now = Instant::from_millis(0);
//! ctl.notes(target.take_notes());
//! while let Some(frame) = target.take_frame() {
//!     ctl.handle(now, &frame, &mut board);
//! }
//! ctl.tick(now, &mut board);
//! if ctl.watch_bus(now, target.open_transaction()) {
//!     target.abandon(); // and re-initialise the peripheral
//! }
//! if target.is_idle() {
//!     target.install(&ctl.render());
//! }
//!
//! target.event(BusEvent::Start(Direction::Read));
//! let status = target.event(BusEvent::Read).unwrap();
//! target.event(BusEvent::Stop);
//! assert!(estop && ctl.estopped());
//! assert_eq!(status & 0x80, 0x80, "the status byte's E-stop bit");
//! ```
//!
//! docs/porting.md has this recipe for each kind of board. [`lowlevel`] holds the shortcuts an
//! interrupt front end written to a cycle budget uses (the ATmega328P's); no other board
//! needs them.
//!
//! # Guarantees
//!
//! No method panics on any sequence of events; every index is bounds-checked by `get`.

use crate::wire::pec::{read_address, write_address};
use crate::wire::response::{next_sequence, AllSensors};
use crate::wire::{self, Code, Pec, Query, Status, MAX_FRAME};
// With PEC framing (`ext`), a read serves its PEC byte after the response and a write's PEC
// is checked; protocol v1 has neither, and serves 0x00 right after the response.
use crate::wire::PEC_FRAMING as PEC;

mod frame;
pub mod lowlevel;
mod queue;
mod read;
mod snapshot;
#[cfg(test)]
mod tests;

pub use frame::RawFrame;
pub use queue::QUEUE;
use queue::{Overflow, RING, SLOT};
use snapshot::{at, patch};
pub use snapshot::{Responses, EXT_LEN, SNAPSHOT, STAGE_PARTS};

/// Direction of a transaction, from the address byte's R/W bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub enum Direction {
    /// Master writes.
    Write,
    /// Master reads.
    Read,
}

/// One bus event at the target, as an I2C peripheral reports it (compare rp2040-hal's
/// `i2c::peripheral::Event`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "arbitrary", derive(arbitrary::Arbitrary))]
pub enum BusEvent {
    /// START or repeated START with our address; a start inside an open transaction is a
    /// repeated START.
    Start(Direction),
    /// The master wrote a byte.
    Write(u8),
    /// The master clocks a byte out of us (answered by [`Target::read_byte`]).
    Read,
    /// STOP.
    Stop,
}

/// What reads did since the main loop last looked, so the controller can follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ReadNotes {
    /// The [`Responses::error_epoch`] of the snapshot whose status byte was last read, if one
    /// was.
    pub status_read: Option<u8>,
    /// Writes refused on the bus (a data byte NACKed) because the queue was full.
    pub refused: u8,
}

/// `n + 1`, staying at 255: a compare and an add on AVR, where `saturating_add` compiles to
/// about twice that (this runs in the board's byte interrupts).
#[inline(always)]
const fn inc(n: u8) -> u8 {
    n.wrapping_add((n != u8::MAX) as u8)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
enum Phase {
    Idle,
    Writing,
    Reading,
}

/// The bus target. See the module docs.
///
/// Laid out for an 8-bit interrupt: both snapshots are one flat byte array, and an open read
/// is three 8-bit indices into the served snapshot (next byte, end, start), so serving a byte
/// is one indexed load; with `ext`, its PEC is complete (address bytes included) from the
/// moment the read opens.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Target {
    address: u8,
    phase: Phase,
    transaction: u8,
    /// Bytes the open write has sent (saturating at 255); they are received straight into
    /// the ring's free slot (at `queue_tail`), the first [`SLOT`] - 1 of them kept.
    rx_len: u8,
    /// PEC of the write part so far (address byte included).
    write_pec: Pec,
    selected: Query,
    read_query: Query,
    /// Index in the served snapshot of the read's next byte; `read_end` + 1 (where it stays),
    /// 0x00 padding.
    read_at: u8,
    /// Index in the served snapshot one past the read's response: the PEC byte's position.
    read_end: u8,
    /// Index in the served snapshot of the read's first byte (`read_at` still there: nothing
    /// served).
    read_start: u8,
    /// PEC of the read so far, address bytes included.
    read_pec: Pec,
    /// Two snapshots' flat images ([`Responses::to_bytes`]): reads serve the one at offset
    /// `active`; the main loop stages the next one into the other ([`Target::staging`]) in
    /// short pieces and switches with [`Target::flip`], so no critical section copies a whole
    /// snapshot. The served one's 0xEF status and sequence bytes are kept current by the
    /// target.
    bufs: [[u8; SNAPSHOT]; 2],
    /// Offset in `bufs` of the snapshot reads serve: 0 or [`SNAPSHOT`].
    active: u8,
    status_was_read: bool,
    sequence: u8,
    notes: ReadNotes,
    /// The ring of queued frames, [`SLOT`] bytes each (the five bytes of a [`RawFrame`], then
    /// its length), flat: offsets are 8-bit (cheap on AVR). `queue_head` is the oldest frame's
    /// offset, `queue_tail` the free slot after the newest, where the open write is received:
    /// closing it queues it in place, with no copy. With one slot more than [`QUEUE`], the free
    /// slot is never a queued frame's.
    queue: [u8; RING],
    queue_head: u8,
    queue_tail: u8,
    queue_len: u8,
    /// The PEC of the write address byte alone, and of the read address byte alone.
    address_pecs: [Pec; 2],
    /// The last write closed was an Emergency Stop ([`Target::take_estop`]): 0 or 1.
    estop: u8,
    /// The open write's next data byte is refused (NACKed): the queue can take no more of it
    /// ([`Target::acks_next`]).
    refuse: bool,
    /// What closed while the queue was full ([`Overflow`]).
    overflow: Overflow,
    /// Entries of `overflow` in use: while any is, the queue counts as full.
    overflowed: u8,
    /// The queue takes no more frames: its slots are in use, or `overflowed` is not 0. Kept up
    /// to date where either changes, so the byte interrupt reads one flag.
    full: bool,
    /// The open write so far is what an E-stop begins with (`FF`, and with PEC framing
    /// `FF 00`): its next byte is taken even with the queue full.
    estop_prefix: bool,
    /// The staging snapshot's 0xEF status and sequence bytes are what [`Target::flip`] would
    /// patch in ([`Target::seal`]): set by `seal`, cleared by anything that could change them.
    sealed: bool,
}

impl Target {
    /// A target at `address`, selecting Get Status (docs/protocol.md §1), serving `responses`.
    ///
    /// A `const fn`: a board can build its target at compile time.
    pub const fn new(address: u8, responses: Responses) -> Target {
        let mut image = responses.to_bytes();
        // `patch`, for the first snapshot: no status read yet, sequence 0.
        image[at::ALL_SENSORS as usize + AllSensors::STATUS_INDEX] = image[at::STATUS as usize];
        image[at::ALL_SENSORS as usize + AllSensors::SEQUENCE_INDEX] = 0;
        Target {
            address,
            phase: Phase::Idle,
            transaction: 0,
            rx_len: 0,
            write_pec: Pec::new(),
            selected: Query::Status,
            read_query: Query::Status,
            read_at: 0,
            read_end: 0,
            read_start: 0,
            read_pec: Pec::new(),
            bufs: [image; 2],
            active: 0,
            status_was_read: false,
            sequence: 0,
            notes: ReadNotes {
                status_read: None,
                refused: 0,
            },
            queue: [0; RING],
            queue_head: 0,
            queue_tail: 0,
            queue_len: 0,
            address_pecs: [
                Pec::new().update(write_address(address)),
                Pec::new().update(read_address(address)),
            ],
            estop: 0,
            refuse: false,
            overflow: [0; 4 * SLOT],
            overflowed: 0,
            full: false,
            estop_prefix: false,
            sealed: false,
        }
    }

    /// Feeds one event; for [`BusEvent::Read`] returns the byte to send.
    pub fn event(&mut self, event: BusEvent) -> Option<u8> {
        match event {
            BusEvent::Start(dir) => {
                self.start(dir);
                None
            }
            BusEvent::Write(b) => {
                // A byte after `acks_next` said false was NACKed: the write is refused.
                if self.refuse {
                    self.refused();
                } else {
                    self.write(b);
                }
                None
            }
            BusEvent::Read => Some(self.read_byte()),
            BusEvent::Stop => {
                self.stop();
                None
            }
        }
    }

    /// START or repeated START with our address.
    #[inline]
    pub fn start(&mut self, dir: Direction) {
        // A read after a write in the same transaction is a combined one: its PEC covers the
        // write.
        let combined = match self.phase {
            Phase::Idle => {
                self.transaction = self.transaction.wrapping_add(1);
                false
            }
            Phase::Writing => {
                self.close_write();
                true
            }
            Phase::Reading => {
                self.close_read();
                false
            }
        };
        match dir {
            Direction::Write => self.begin_write(),
            Direction::Read => {
                self.phase = Phase::Reading;
                self.read_query = self.selected;
                self.aim_read();
                // A plain read's PEC starts with the read address byte (precomputed); a
                // combined one's covers the write too. PEC is an extension (docs/protocol.md §5):
                // protocol v1 reads have none.
                if PEC {
                    self.read_pec = if combined {
                        self.write_pec.update(read_address(self.address))
                    } else {
                        self.address_pecs[1]
                    };
                }
            }
        }
    }

    #[inline(always)]
    fn begin_write(&mut self) {
        self.phase = Phase::Writing;
        self.rx_len = 0;
        // A write's first byte is always acknowledged: it may be an E-stop.
        self.refuse = false;
        if PEC {
            self.write_pec = self.address_pecs[0];
        }
    }

    /// STOP.
    #[inline]
    pub fn stop(&mut self) {
        match self.phase {
            Phase::Idle => {}
            Phase::Writing => self.close_write(),
            Phase::Reading => self.close_read(),
        }
        self.phase = Phase::Idle;
    }

    /// True when no transaction is open (a snapshot can be installed without a half-served
    /// read).
    pub fn is_idle(&self) -> bool {
        self.phase == Phase::Idle
    }

    /// The number of the open transaction, for [`crate::machines::BusWatch`].
    pub fn open_transaction(&self) -> Option<u8> {
        match self.phase {
            Phase::Idle => None,
            _ => Some(self.transaction),
        }
    }

    /// Abandons the open transaction (after an I2C timeout): its partial write is dropped.
    pub fn abandon(&mut self) {
        self.rx_len = 0;
        self.refuse = false;
        self.phase = Phase::Idle;
    }

    /// The query the next read returns.
    pub fn selected(&self) -> Query {
        self.selected
    }

    /// The 0xEF sequence number the next read returns.
    pub fn sequence(&self) -> u8 {
        self.sequence
    }
}
