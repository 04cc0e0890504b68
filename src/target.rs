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
//! # Guarantees
//!
//! No method panics on any sequence of events; every index is bounds-checked by `get`.

use crate::wire::pec::{read_address, write_address};
use crate::wire::response::{next_sequence, AllSensors};
use crate::wire::{self, Code, Pec, Query, Status, MAX_FRAME};
// With PEC framing (`ext`), a read serves its PEC byte after the response and a write's PEC
// is checked; protocol v1 has neither, and serves 0x00 right after the response.
use crate::wire::PEC_FRAMING as PEC;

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

/// One received write, as many bytes as the master sent; its first [`RawFrame::KEPT`] bytes are
/// kept, the rest counted (no longer write decodes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RawFrame {
    bytes: [u8; MAX_FRAME],
    len: u8,
}

impl RawFrame {
    /// The bytes a frame keeps: [`MAX_FRAME`] with the extensions, 2 in a protocol v1 build
    /// (no v1 write is longer).
    pub const KEPT: usize = if PEC { MAX_FRAME } else { 2 };

    /// A frame of these bytes (longer input is counted, not kept).
    pub fn new(bytes: &[u8]) -> RawFrame {
        let mut f = RawFrame::default();
        for &b in bytes {
            f.push(b);
        }
        f
    }

    /// Appends a byte.
    #[inline]
    pub fn push(&mut self, b: u8) {
        let len = self.len;
        if (len as usize) < Self::KEPT {
            if let Some(slot) = self.bytes.get_mut(len as usize) {
                *slot = b;
            }
        }
        // Not `saturating_add`: on AVR this compare-and-increment is half its code.
        if len != u8::MAX {
            self.len = len + 1;
        }
    }

    /// The number of bytes the master wrote (saturating at 255).
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// True for an address-only write.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The bytes kept: all of them when the frame is no longer than [`RawFrame::KEPT`].
    pub fn kept(&self) -> &[u8] {
        let n = (self.len as usize).min(Self::KEPT);
        self.bytes.get(..n).unwrap_or(&[])
    }

    /// Decodes the frame (see [`wire::decode`]); a frame longer than any the protocol defines
    /// is an unknown code or a wrong length.
    pub fn decode(&self, address: u8) -> Result<wire::Frame, wire::DecodeError> {
        // An over-long frame is unknown exactly when `wire::decode` says so of the code alone
        // (which, without the `ext` feature, includes the extension codes). One call of
        // `wire::decode` for both cases (flash).
        let long = self.len() > Self::KEPT;
        let bytes = if long {
            self.bytes.get(..1).unwrap_or(&[])
        } else {
            self.kept()
        };
        match wire::decode(address, bytes) {
            Err(wire::DecodeError::UnknownCode(c)) => Err(wire::DecodeError::UnknownCode(c)),
            r if !long => r,
            _ => Err(wire::DecodeError::WrongLength {
                code: self.bytes[0],
                len: self.len(),
            }),
        }
    }
}

/// Every response, rendered by the main loop from one consistent state (docs/protocol.md §1).
///
/// The status byte is rendered twice: as it is, and with the latched error cleared, which is
/// what reads after a status read see until the next snapshot.
///
/// `repr(C)`, bytes only: its memory is its flat image ([`Responses::to_bytes`], the layout a
/// [`Target`] serves reads from), so a board may copy it as bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(C)]
pub struct Responses {
    /// How many errors had latched when this snapshot was rendered (wrapping). A status read
    /// reports it, so the controller clears only the errors that read showed.
    pub error_epoch: u8,
    /// The status byte.
    pub status: Status,
    /// The status byte once its latched error is cleared.
    pub status_cleared: Status,
    /// 0xE0.
    pub battery: [u8; 5],
    /// 0xE1.
    pub position: [u8; 4],
    /// 0xE2.
    pub cannon: u8,
    /// 0xE3.
    pub gps: [u8; 8],
    /// 0xEF; bytes 0 (status) and 15 (sequence) are filled in by the target.
    pub all_sensors: [u8; 16],
    /// The extension response the controller rendered for the extension query selected last
    /// (its first byte is that query's code; see [`Query::is_extension`]). `ext` feature.
    #[cfg(feature = "ext")]
    pub ext: [u8; EXT_LEN],
    /// Bytes of `ext` in use. `ext` feature.
    #[cfg(feature = "ext")]
    pub ext_len: u8,
}

/// Room for the longest extension response (0xF1, 32 bytes).
pub const EXT_LEN: usize = 32;

/// Bytes of a snapshot's flat image ([`Responses::to_bytes`]): 37, and 70 with `ext`.
pub const SNAPSHOT: usize = 37
    + if cfg!(feature = "ext") {
        EXT_LEN + 1
    } else {
        0
    };

/// Offsets of the fields of [`Responses`] in its flat image (its `repr(C)` layout).
mod at {
    pub const EPOCH: u8 = 0;
    pub const STATUS: u8 = 1;
    pub const BATTERY: u8 = 3;
    pub const POSITION: u8 = 8;
    pub const CANNON: u8 = 12;
    pub const GPS: u8 = 13;
    pub const ALL_SENSORS: u8 = 21;
    #[cfg(feature = "ext")]
    pub const EXT: u8 = 37;
    #[cfg(feature = "ext")]
    pub const EXT_LEN: u8 = 69;
}

// The flat image is the struct's memory: a board may copy a `Responses` as bytes.
const _: () = {
    use core::mem::{align_of, offset_of, size_of};
    assert!(size_of::<Responses>() == SNAPSHOT && align_of::<Responses>() == 1);
    assert!(offset_of!(Responses, error_epoch) == at::EPOCH as usize);
    assert!(offset_of!(Responses, status) == at::STATUS as usize);
    assert!(offset_of!(Responses, status_cleared) == at::STATUS as usize + 1);
    assert!(offset_of!(Responses, battery) == at::BATTERY as usize);
    assert!(offset_of!(Responses, position) == at::POSITION as usize);
    assert!(offset_of!(Responses, cannon) == at::CANNON as usize);
    assert!(offset_of!(Responses, gps) == at::GPS as usize);
    assert!(offset_of!(Responses, all_sensors) == at::ALL_SENSORS as usize);
    #[cfg(feature = "ext")]
    assert!(offset_of!(Responses, ext) == at::EXT as usize);
    #[cfg(feature = "ext")]
    assert!(offset_of!(Responses, ext_len) == at::EXT_LEN as usize);
    // Both snapshots are indexed in 8 bits, one past the end included.
    assert!(2 * SNAPSHOT < 255);
};

impl Default for Responses {
    fn default() -> Self {
        Responses::ZERO
    }
}

/// `dst` with `dst[at..at + N] = src`, in a `const fn` (by value: `&mut` in a `const fn` needs
/// Rust 1.83, and the crate's MSRV is 1.81).
const fn put<const N: usize>(mut dst: [u8; SNAPSHOT], at: u8, src: &[u8; N]) -> [u8; SNAPSHOT] {
    let mut i = 0;
    while i < N {
        dst[at as usize + i] = src[i];
        i += 1;
    }
    dst
}

impl Responses {
    /// Every byte zero (also [`Responses::default`]), for a [`Target`] built at compile time.
    pub const ZERO: Responses = Responses {
        error_epoch: 0,
        status: Status::empty(),
        status_cleared: Status::empty(),
        battery: [0; 5],
        position: [0; 4],
        cannon: 0,
        gps: [0; 8],
        all_sensors: [0; 16],
        #[cfg(feature = "ext")]
        ext: [0; EXT_LEN],
        #[cfg(feature = "ext")]
        ext_len: 0,
    };

    /// The flat image: the fields in order, as a [`Target`] holds a snapshot.
    pub const fn to_bytes(&self) -> [u8; SNAPSHOT] {
        let mut b = [0; SNAPSHOT];
        b[at::EPOCH as usize] = self.error_epoch;
        b[at::STATUS as usize] = self.status.bits();
        b[at::STATUS as usize + 1] = self.status_cleared.bits();
        b = put(b, at::BATTERY, &self.battery);
        b = put(b, at::POSITION, &self.position);
        b[at::CANNON as usize] = self.cannon;
        b = put(b, at::GPS, &self.gps);
        b = put(b, at::ALL_SENSORS, &self.all_sensors);
        #[cfg(feature = "ext")]
        {
            b = put(b, at::EXT, &self.ext);
            b[at::EXT_LEN as usize] = self.ext_len;
        }
        b
    }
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

/// The parts [`Target::stage`] copies a snapshot in: [`SNAPSHOT`] bytes, 4 per part.
pub const STAGE_PARTS: u8 = SNAPSHOT.div_ceil(4) as u8;

/// Sets a snapshot's 0xEF status byte (the status byte as reads see it: cleared once a status
/// read was seen) and sequence number.
#[inline(always)]
fn patch(snapshot: &mut [u8; SNAPSHOT], status_was_read: bool, sequence: u8) {
    let status = snapshot[at::STATUS as usize + status_was_read as usize];
    snapshot[at::ALL_SENSORS as usize + AllSensors::STATUS_INDEX] = status;
    snapshot[at::ALL_SENSORS as usize + AllSensors::SEQUENCE_INDEX] = sequence;
}

/// Frames the target holds for the main loop: eight back-to-back writes are never refused
/// (docs/protocol.md §1), whatever the main loop is doing while they arrive.
pub const QUEUE: usize = 8;

/// Bytes of one queue slot: the bytes a [`RawFrame`] keeps, then its length.
const SLOT: usize = RawFrame::KEPT + 1;

/// Bytes of the queue's ring: [`QUEUE`] slots and one more, the one the open write is received
/// into (never a queued frame's).
const RING: usize = (QUEUE + 1) * SLOT;
const _: () = assert!(RING < 256);

/// A three-byte write's last byte is a right PEC (with PEC framing; protocol v1 has none): the
/// PEC of the whole write, its address byte included (`write_pec`), is then 0.
#[inline(always)]
fn pec_right(len: u8, write_pec: Pec) -> bool {
    PEC && len == 3 && (cfg!(fuzzing) || write_pec.value() == 0)
}

/// What `wire::decode` makes `Command::EmergencyStop` of, from a write's first two bytes, its
/// length and its PEC: `[FF, 00]`, or `[FF, 00, pec]` with its PEC right. The controller obeys
/// it even when PEC is required and whatever its state.
#[inline(always)]
fn is_estop(first: u8, second: u8, len: u8, write_pec: Pec) -> bool {
    first == u8::from(Code::EmergencyStop) && second == 0 && (len == 2 || pec_right(len, write_pec))
}

/// The offset of the slot after the one at `at` in the ring.
#[inline(always)]
const fn next_slot(at: u8) -> u8 {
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
type Overflow = [u8; 4 * SLOT];

/// The offsets of [`Overflow`]'s entries.
mod kind {
    use super::SLOT;
    pub const REJECT: u8 = 0;
    pub const SELECT: u8 = SLOT as u8;
    pub const ESTOP: u8 = 2 * SLOT as u8;
    pub const RESUME: u8 = 3 * SLOT as u8;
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

    /// Byte `i` of the served snapshot (0 out of range).
    #[inline(always)]
    fn served(&self, i: u8) -> u8 {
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
    fn patch(&mut self) {
        let (was_read, sequence) = (self.status_was_read, self.sequence);
        patch(self.served_mut(), was_read, sequence);
    }

    /// The snapshot reads serve.
    #[inline(always)]
    fn served_mut(&mut self) -> &mut [u8; SNAPSHOT] {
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
    fn span(&self, q: Query) -> (u8, u8) {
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
    fn ext_span(&self) -> (u8, u8) {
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
    fn aim_read(&mut self) {
        let (off, len) = self.span(self.read_query);
        self.read_at = off;
        self.read_start = off;
        self.read_end = off + len;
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
        if first == 0 || Query::accepted(first).is_some() {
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
    fn byte_at(&self, i: u8, pec: Pec) -> u8 {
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

    fn close_write(&mut self) {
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
    fn overflow_write(&mut self) {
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
        } else if len == 1 && (first == 0 || Query::accepted(first).is_some()) {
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
    fn overflow_entry(&mut self, k: u8) -> Option<&mut [u8; SLOT]> {
        self.overflow
            .get_mut(k as usize..)
            .and_then(|o| o.first_chunk_mut::<SLOT>())
    }

    /// Empties the overflow's entry at offset `k`.
    fn drop_overflow(&mut self, k: u8) {
        if let Some(e) = self.overflow_entry(k) {
            if e[SLOT - 1] != 0 {
                e[SLOT - 1] = 0;
                self.overflowed -= 1;
            }
        }
    }

    /// The offset of the overflow's first entry in use, if any.
    #[inline(always)]
    fn overflow_first(&self) -> Option<u8> {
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

    /// The read's side effects (a status read seen, the sequence advanced). One copy, called,
    /// for STOP and START; with `ext`, [`Target::reopen_read`] inlines
    /// [`Target::close_read_inline`].
    #[inline(never)]
    fn close_read(&mut self) {
        self.close_read_inline();
    }

    /// [`Target::close_read`], inlined: the NACK that ends a read (an interrupt of every read)
    /// is spared a call.
    #[inline(always)]
    fn close_read_inline(&mut self) {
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

    fn note_status_read(&mut self) {
        self.status_was_read = true;
        self.notes.status_read = Some(self.served_epoch());
    }

    /// The served snapshot's error epoch: a load from one of two fixed places (no bounds
    /// check, unlike `served`).
    #[inline(always)]
    fn served_epoch(&self) -> u8 {
        if self.active == 0 {
            self.bufs[0][at::EPOCH as usize]
        } else {
            self.bufs[1][at::EPOCH as usize]
        }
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

    /// What reads did since the last call.
    pub fn take_notes(&mut self) -> ReadNotes {
        self.sealed = false;
        core::mem::take(&mut self.notes)
    }

    /// Installs a new snapshot: copies it whole into [`Target::staging`], then
    /// [`Target::flip`]. A status read since the last [`Target::take_notes`] keeps its effect on
    /// the new snapshot. (An interrupt-driven board stages in parts instead, [`Target::stage`],
    /// so that no critical section copies a whole snapshot.)
    pub fn install(&mut self, responses: &Responses) {
        *self.staging() = responses.to_bytes();
        self.flip();
    }

    /// Copies part `part` (0…[`STAGE_PARTS`]) of `responses`' flat image into the snapshot
    /// that reads do not serve; other parts are ignored. Each part is at most 4 bytes, so an
    /// interrupt-driven board can stage a snapshot in critical sections of a few dozen cycles
    /// each, with interrupts between them (reads go on from the other snapshot), and then
    /// switch to it with [`Target::flip`] while no read is open.
    pub fn stage(&mut self, responses: &Responses, part: u8) {
        let at = part as usize * 4;
        let end = (at + 4).min(SNAPSHOT);
        let image = responses.to_bytes();
        if let (Some(d), Some(s)) = (self.staging().get_mut(at..end), image.get(at..end)) {
            d.copy_from_slice(s);
        }
    }

    /// The snapshot that reads do not serve, the one [`Target::flip`] switches to, as its flat
    /// image ([`Responses::to_bytes`]): what [`Target::stage`] copies into. A board may fill
    /// it any way, in as many pieces (critical sections) as it likes, such as a few bytes at a
    /// time from a byte view of a [`Responses`].
    #[inline(always)]
    pub fn staging(&mut self) -> &mut [u8; SNAPSHOT] {
        self.sealed = false;
        if self.active == 0 {
            &mut self.bufs[1]
        } else {
            &mut self.bufs[0]
        }
    }

    /// Makes the staged snapshot the one reads serve (and the served one the next to stage).
    /// Call it while no read is open ([`Target::is_idle`], or a read that has served no byte
    /// yet: [`Target::peek_read`] then returns the new snapshot's first byte).
    #[inline]
    pub fn flip(&mut self) {
        // Short (a board calls it with interrupts off): an open read's indices are relative to
        // the served snapshot and every response keeps its place, so only an extension
        // response, whose length is the snapshot's, takes the new length.
        self.active = if self.active == 0 { SNAPSHOT as u8 } else { 0 };
        self.status_was_read = self.notes.status_read.is_some();
        if !self.sealed {
            self.patch();
        }
        self.sealed = false;
        // An open read that has served bytes (not allowed) keeps its indices.
        // (The extension response is the only one that starts at `at::EXT`: one compare.)
        #[cfg(feature = "ext")]
        if self.read_start == at::EXT
            && self.phase == Phase::Reading
            && self.read_at == self.read_start
        {
            self.read_end = at::EXT + self.ext_span().1;
        }
    }

    /// Fills in the staged snapshot's bytes that the target keeps (0xEF's status byte and
    /// sequence number) as [`Target::flip`] would, so that the flip, if nothing changes them
    /// first, does not have to: for a board that flips with interrupts off, one short critical
    /// section before that one. Optional; a read, [`Target::take_notes`] or
    /// [`Target::staging`] in between makes the flip fill them in again.
    pub fn seal(&mut self) {
        let (was_read, sequence) = (self.notes.status_read.is_some(), self.sequence);
        patch(self.staging(), was_read, sequence);
        self.sealed = true;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::Command;
    extern crate std;
    use std::vec;
    use std::vec::Vec;

    fn snapshot() -> Responses {
        Responses {
            error_epoch: 1,
            status: Status::ERROR_STATE | Status::CANNON_READY,
            status_cleared: Status::CANNON_READY,
            battery: [1, 2, 3, 4, 5],
            position: [6, 7, 8, 9],
            cannon: 1,
            gps: [10, 11, 12, 13, 14, 15, 16, 17],
            all_sensors: [0xAA; 16],
            #[cfg(feature = "ext")]
            ext: [0xF4; EXT_LEN],
            #[cfg(feature = "ext")]
            ext_len: 3,
        }
    }

    /// The PEC byte a read serves after its response: `pec` with `ext`, 0x00 (the padding)
    /// in protocol v1, which has no PEC.
    fn pec_byte(pec: u8) -> u8 {
        if PEC {
            pec
        } else {
            0
        }
    }

    /// A whole write, its bytes as bus events (a byte after `acks_next` said false is NACKed).
    fn write(t: &mut Target, bytes: &[u8]) {
        t.start(Direction::Write);
        for &b in bytes {
            t.event(BusEvent::Write(b));
        }
        t.stop();
    }

    fn read(t: &mut Target, n: usize) -> [u8; 8] {
        let mut out = [0; 8];
        t.start(Direction::Read);
        for o in out.iter_mut().take(n) {
            *o = t.read_byte();
        }
        t.stop();
        out
    }

    #[test]
    fn selects_and_queues() {
        let mut t = Target::new(0x08, snapshot());
        write(&mut t, &[0xE0]);
        assert_eq!(t.selected(), Query::Battery);
        assert_eq!(t.take_frame().map(|f| f.len()), Some(1));
        assert_eq!(
            &read(&mut t, 7)[..7],
            &[
                1,
                2,
                3,
                4,
                5,
                pec_byte(Pec::new().update(0x11).update_all(&[1, 2, 3, 4, 5]).value()),
                0
            ]
        );
        write(&mut t, &[0x20, 150]);
        assert_eq!(
            t.selected(),
            Query::Battery,
            "actuator commands keep the selection"
        );
        write(&mut t, &[0x00]);
        assert_eq!(
            t.selected(),
            Query::Battery,
            "read pointer keeps the selection"
        );
        write(&mut t, &[]);
        assert_eq!(t.take_frame().unwrap().kept(), &[0x20, 150]);
        assert_eq!(t.take_frame().unwrap().kept(), &[0x00]);
        assert_eq!(t.take_frame(), None, "address-only probes are not queued");
    }

    #[test]
    fn read_remaining_counts_response_and_pec() {
        let mut t = Target::new(0x08, snapshot());
        assert_eq!(t.read_remaining(), 0);
        write(&mut t, &[0xE1]);
        t.start(Direction::Read);
        assert_eq!(t.read_remaining(), 4 + PEC as usize);
        t.read_byte();
        assert_eq!(t.read_remaining(), 3 + PEC as usize);
        for _ in 0..6 {
            t.read_byte();
        }
        assert_eq!(t.read_remaining(), 0);
        t.stop();
        write(&mut t, &[0xF4]);
        t.start(Direction::Read);
        if cfg!(feature = "ext") {
            assert_eq!(t.read_remaining(), 4, "extension: ext_len + PEC");
        } else {
            assert_eq!(t.selected(), Query::Position, "v1: 0xF4 is no query");
        }
    }

    /// A board's `Responses` whose `ext_len` is past the slot: the read stops at the slot's
    /// end, then its PEC (never bytes past the snapshot).
    #[test]
    #[cfg(feature = "ext")]
    fn an_ext_len_past_the_slot_is_cut_to_it() {
        for (ext_len, served) in [
            (EXT_LEN as u8, EXT_LEN),
            (EXT_LEN as u8 + 1, EXT_LEN),
            (255, EXT_LEN),
        ] {
            let mut r = snapshot();
            r.ext_len = ext_len;
            let mut t = Target::new(0x08, r);
            write(&mut t, &[0xF4]);
            t.start(Direction::Read);
            assert_eq!(t.read_remaining(), served + 1, "ext_len {ext_len}");
            let bytes: Vec<u8> = (0..=served).map(|_| t.read_byte()).collect();
            t.stop();
            assert!(
                bytes[..served].iter().all(|&b| b == 0xF4),
                "ext_len {ext_len}"
            );
            // A plain read: its PEC covers the read address byte, then the bytes served.
            let pec = Pec::new()
                .update(read_address(0x08))
                .update_all(&bytes[..served]);
            assert_eq!(bytes[served], pec.value(), "ext_len {ext_len}");
        }
    }

    #[test]
    fn combined_transaction_pec_covers_the_write() {
        let mut t = Target::new(0x08, snapshot());
        t.start(Direction::Write);
        t.write(0xE1);
        t.start(Direction::Read);
        let got: [u8; 5] = core::array::from_fn(|_| t.read_byte());
        t.stop();
        let pec = Pec::new()
            .update_all(&[0x10, 0xE1, 0x11, 6, 7, 8, 9])
            .value();
        assert_eq!(got, [6, 7, 8, 9, pec_byte(pec)]);
    }

    #[test]
    fn status_read_clears_the_latched_bit_and_notes_it() {
        let mut t = Target::new(0x08, snapshot());
        assert_eq!(read(&mut t, 1)[0], 0x41);
        assert_eq!(read(&mut t, 1)[0], 0x01);
        assert_eq!(t.take_notes().status_read, Some(1));
        assert_eq!(t.take_notes().status_read, None);
    }

    /// 0xEF's status byte is the status byte as a status read sees it, within one snapshot:
    /// latched until a status read (0xF0 or 0xEF itself), cleared after it.
    #[test]
    fn all_sensors_status_follows_a_status_read_in_the_same_snapshot() {
        let mut r = snapshot();
        r.error_epoch = 9; // like neither status byte
        for first in [0xF0, 0xEF] {
            let mut t = Target::new(0x08, r);
            write(&mut t, &[first]);
            assert_eq!(read(&mut t, 1)[0], 0x41, "latched, before a status read");
            write(&mut t, &[0xEF]);
            assert_eq!(read(&mut t, 1)[0], 0x01, "cleared by the {first:02X} read");
        }
    }

    /// A status read notes the error epoch of the snapshot it was served from, never the
    /// other buffer's (the controller clears only the errors that read could show).
    #[test]
    fn status_read_notes_the_served_snapshots_epoch() {
        let mut t = Target::new(0x08, snapshot());
        for epoch in [2, 3, 4] {
            let mut r = snapshot();
            r.error_epoch = epoch;
            t.install(&r); // into the other buffer, then served
            assert_eq!(read(&mut t, 1)[0], 0x41);
            assert_eq!(t.take_notes().status_read, Some(epoch));
        }
    }

    #[test]
    fn sequence_counts_all_sensor_reads() {
        let mut t = Target::new(0x08, snapshot());
        write(&mut t, &[0xEF]);
        let mut seqs = [0u8; 3];
        for (i, s) in seqs.iter_mut().enumerate() {
            assert_eq!(t.sequence() as usize, i, "the next read's");
            t.start(Direction::Read);
            let bytes: [u8; 16] = core::array::from_fn(|_| t.read_byte());
            t.stop();
            *s = bytes[15];
        }
        assert_eq!(seqs, [0, 1, 2]);
        // A new snapshot keeps the count, and the sequence number lands in 0xEF's byte 15
        // alone: the battery response beside it is the snapshot's.
        t.install(&snapshot());
        t.start(Direction::Read);
        let bytes: [u8; 16] = core::array::from_fn(|_| t.read_byte());
        t.stop();
        assert_eq!((bytes[14], bytes[15]), (0xAA, 3));
        write(&mut t, &[0xE0]);
        assert_eq!(read(&mut t, 5)[..5], [1, 2, 3, 4, 5]);
    }

    #[test]
    fn a_full_queue_refuses_the_next_data_byte_and_counts_it() {
        let mut t = Target::new(0x08, snapshot());
        // Round the ring once first, so that the free slot is not its last.
        write(&mut t, &[0x31, 1]);
        assert!(t.take_frame().is_some());
        for i in 0..QUEUE as u8 {
            t.start(Direction::Write);
            assert!(t.acks_next());
            t.write(0x30);
            assert!(t.acks_next(), "room for frame {i}");
            t.write(i);
            assert!(t.acks_next());
            t.stop();
        }
        // Full: the first byte is taken, the next refused; the write is forgotten.
        t.start(Direction::Write);
        assert!(t.acks_next(), "a first byte is always acknowledged");
        t.write(0x30);
        assert!(!t.acks_next());
        t.event(BusEvent::Write(1));
        assert!(t.is_idle(), "a refused write ends there");
        t.stop();
        // A long write into the free slot, whose next slot is the oldest frame's: refused
        // after its first byte, and the frames queued are untouched.
        write(&mut t, &[0x99; 12]);
        assert_eq!(t.take_notes().refused, 2);
        let mut n = 0;
        while let Some(f) = t.take_frame() {
            assert_eq!(f.kept(), [0x30, n]);
            n += 1;
        }
        assert_eq!(n as usize, QUEUE);
        // Room again: taken, not refused.
        write(&mut t, &[0x30, 1]);
        assert_eq!(t.take_frame(), Some(RawFrame::new(&[0x30, 1])));
        assert_eq!(t.take_notes().refused, 0);
    }

    fn full() -> Target {
        let mut t = Target::new(0x08, snapshot());
        for i in 0..QUEUE as u8 {
            write(&mut t, &[0x20, i]);
        }
        t
    }

    #[test]
    fn first_read_byte_is_what_a_plain_read_serves_first() {
        let mut t = Target::new(0x08, snapshot());
        for code in 0..=255u8 {
            write(&mut t, &[code]);
            for _ in 0..3 {
                let expected = t.first_read_byte();
                assert_eq!(read(&mut t, 1)[0], expected, "after a write of {code:#04x}");
            }
            // A switched-in snapshot (another one, then the first again).
            let mut other = snapshot();
            other.status = Status::CANNON_READY;
            #[cfg(feature = "ext")]
            {
                other.ext_len = 0; // an empty response: its PEC comes first
            }
            t.install(&other);
            let expected = t.first_read_byte();
            assert_eq!(
                read(&mut t, 1)[0],
                expected,
                "after a flip, {code:#04x} selected"
            );
            t.install(&snapshot());
        }
    }

    /// A board that cannot see its NACKs: the write's acknowledged bytes, then its end.
    fn unreported(t: &mut Target, acked: &[u8]) -> bool {
        t.start(Direction::Write);
        for &b in acked {
            t.write(b);
        }
        let refused = t.unreported_nack();
        t.stop();
        refused
    }

    #[test]
    fn an_unreported_nack_refuses_a_command_cut_after_its_code() {
        let mut t = full();
        // `30 01` with its data byte NACKed: the peripheral stored only the code.
        assert!(unreported(&mut t, &[0x30]));
        assert_eq!(t.take_notes().refused, 1);
        // A query code alone is a whole frame: selected, as on any board.
        assert!(!unreported(&mut t, &[0xE0]));
        assert_eq!(t.selected(), Query::Battery);
        // The read pointer alone, and what an E-stop needs, are never refused.
        assert!(!unreported(&mut t, &[0x00]));
        assert!(!unreported(&mut t, &[0xFF, 0x00]));
        assert!(t.take_estop());
        assert_eq!(t.take_notes().refused, 0);
        // With room in the queue nothing is refused, whatever the write.
        let mut t = Target::new(0x08, snapshot());
        assert!(!unreported(&mut t, &[0x30]));
        assert_eq!(t.take_frame(), Some(RawFrame::new(&[0x30])));
        // The queued frames, then the E-stop: nothing acknowledged was lost.
        let mut t = full();
        assert!(unreported(&mut t, &[0x20]));
        assert!(!unreported(&mut t, &[0xFF, 0x00]));
        let mut n = 0;
        while let Some(f) = t.take_frame() {
            if n < QUEUE as u8 {
                assert_eq!(f.kept(), [0x20, n]);
            } else {
                assert_eq!(f.kept()[..2], [0xFF, 0x00]);
            }
            n += 1;
        }
        assert_eq!(n as usize, QUEUE + 1);
    }

    fn take_all(t: &mut Target) -> Vec<Vec<u8>> {
        core::iter::from_fn(|| t.take_frame().map(|f| f.kept().to_vec())).collect()
    }

    /// docs/protocol.md §1, §3: `FF 00` is never refused and always acts, whatever the queue
    /// holds: flagged at once, and handled after the frames queued before it.
    #[test]
    fn with_the_queue_full_an_estop_is_never_refused() {
        let mut t = full();
        t.start(Direction::Write);
        t.write(0xFF);
        assert!(t.acks_next(), "an 0xFF write may be an E-stop");
        t.write(0x00);
        assert_eq!(t.acks_next(), PEC, "FF 00 pec, with PEC framing");
        t.stop();
        assert!(t.take_estop());
        if PEC {
            let pec = crate::wire::pec::of_write(0x08, &[0xFF, 0x00]);
            write(&mut t, &[0xFF, 0x00, pec]);
            assert!(t.take_estop(), "FF 00 pec");
            // FF 00 with a wrong PEC: kept, to be rejected.
            write(&mut t, &[0xFF, 0x00, pec ^ 1]);
            assert!(!t.take_estop());
        }
        assert_eq!(t.take_notes().refused, 0);
        let mut want: Vec<Vec<u8>> = (0..QUEUE as u8).map(|i| vec![0x20, i]).collect();
        if PEC {
            // The rejected one, then the last E-stop as it came.
            let pec = crate::wire::pec::of_write(0x08, &[0xFF, 0x00]);
            want.extend([vec![0xFF, 0x00, pec ^ 1], vec![0xFF, 0x00, pec]]);
        } else {
            want.push(vec![0xFF, 0x00]);
        }
        assert_eq!(take_all(&mut t), want);
    }

    /// What can close with the queue full, kept and handed over after the queue in the
    /// documented order; until then later writes are refused, so none overtakes them.
    #[test]
    fn what_closes_with_the_queue_full_comes_after_the_queue() {
        let mut t = full();
        write(&mut t, &[0x99]); // unknown, one byte: to be rejected
        write(&mut t, &[0x20]); // one byte of a two-byte command: to be rejected
        write(&mut t, &[0x00]); // the read pointer: nothing
        write(&mut t, &[0xE1]); // a query: selected now, and handed over
        assert_eq!(t.selected(), Query::Position);
        write(&mut t, &[0xFF, 1]); // resume, superseded by the E-stop after it
        write(&mut t, &[0xFF, 0]);
        write(&mut t, &[0xFF, 1]); // resume after the E-stop
        write(&mut t, &[0xFF, 5]); // out of range: to be rejected

        // Refused: more than the code byte of any other write, and the PEC of a resume.
        write(&mut t, &[0x20, 0x80]);
        write(&mut t, &[0xFF, 1, 0x12]);
        write(&mut t, &[0xFF, 0, 1, 2]);
        assert!(t.take_estop());
        assert_eq!(t.take_notes().refused, 3);
        // The queue, then the overflow; a frame taken makes room, but the queue counts as full
        // until the overflow is handed over too.
        assert_eq!(t.take_frame(), Some(RawFrame::new(&[0x20, 0])));
        write(&mut t, &[0x30, 1]);
        assert_eq!(t.take_notes().refused, 1, "no write overtakes the overflow");
        let mut want: Vec<Vec<u8>> = (1..QUEUE as u8).map(|i| vec![0x20, i]).collect();
        want.push(vec![0xFF, 5]);
        if PEC {
            // Protocol v1's controller does nothing with a query write: not handed over.
            want.push(vec![0xE1]);
        }
        want.extend([vec![0xFF, 0], vec![0xFF, 1]]);
        assert_eq!(take_all(&mut t), want);
        // Then writes are taken again.
        write(&mut t, &[0x30, 1]);
        assert_eq!(take_all(&mut t), [vec![0x30, 1]]);
        assert_eq!(t.take_notes().refused, 0);
    }

    /// A resume alone, an E-stop after a resume, a reject alone: each as itself.
    #[test]
    fn the_overflow_hands_over_exactly_what_came() {
        for (writes, want) in [
            (&[&[0xFF, 1][..]][..], &[&[0xFF, 1][..]][..]),
            (&[&[0xFF, 1], &[0xFF, 0]], &[&[0xFF, 0]]),
            (&[&[0xFF, 0], &[0xFF, 0]], &[&[0xFF, 0]]),
            (&[&[0x42]], &[&[0x42]]),
            (&[&[0xFF]], &[&[0xFF]]),
            (&[&[0xF0], &[0xE0]], &[&[0xE0]]),
            (&[&[0x00]], &[]),
        ] {
            let mut t = full();
            for w in writes {
                write(&mut t, w);
            }
            let got = take_all(&mut t);
            // Protocol v1's controller does nothing with a query write: not handed over.
            let want: Vec<&[u8]> = want
                .iter()
                .copied()
                .filter(|w| PEC || Query::accepted(w[0]).is_none())
                .collect();
            assert_eq!(got[QUEUE..], want, "{writes:02x?}");
            assert_eq!(t.take_notes().refused, 0);
        }
    }

    /// A START + W on a read that served nothing (a board's speculative read) is a `start`
    /// of the write, as `start_write_unserved`; in every other state it changes nothing.
    #[test]
    fn start_write_unserved_is_start_on_an_unserved_read() {
        let fresh = Target::new(0x08, snapshot());
        let (mut a, mut b) = (fresh.clone(), fresh.clone());
        for t in [&mut a, &mut b] {
            write(t, &[0xE0]);
            t.start(Direction::Read);
        }
        assert!(a.start_write_unserved());
        b.start(Direction::Write);
        assert_eq!(a, b);
        for t in [&mut a, &mut b] {
            t.write(0x30);
            t.write(1);
            t.stop();
        }
        assert_eq!(a, b);
        let frames: Vec<_> = core::iter::from_fn(|| a.take_frame()).collect();
        assert_eq!(frames, [RawFrame::new(&[0xE0]), RawFrame::new(&[0x30, 1])]);
        // Idle, writing, and a read that served a byte: false, nothing changed.
        let mut idle = fresh.clone();
        assert!(!idle.start_write_unserved());
        assert_eq!(idle, fresh);
        let mut writing = fresh.clone();
        writing.start(Direction::Write);
        writing.write(0x20);
        let before = writing.clone();
        assert!(!writing.start_write_unserved());
        assert_eq!(writing, before);
        let mut served = fresh.clone();
        served.start(Direction::Read);
        served.read_byte();
        let before = served.clone();
        assert!(!served.start_write_unserved());
        assert_eq!(served, before);
    }

    #[test]
    fn frames_are_kept_across_the_ring_and_while_a_write_is_open() {
        // The open write is received into the ring's free slot: taking frames meanwhile, and
        // going round the ring many times, loses or mixes nothing.
        let mut t = Target::new(0x08, snapshot());
        let mut next = 0u8;
        let mut expect = std::collections::VecDeque::new();
        for round in 0..40u8 {
            t.start(Direction::Write);
            t.write(0x20);
            // the main loop takes a frame while this write is open
            if round % 3 == 0 {
                assert_eq!(
                    t.take_frame().map(|f| f.kept().to_vec()),
                    expect.pop_front()
                );
            }
            t.write(next);
            t.stop();
            expect.push_back(vec![0x20, next]);
            next = next.wrapping_add(7);
            // a long write (counted, its first `KEPT` bytes kept) and a probe in between
            if round % 5 == 0 {
                let long = [0x30, 1, 2, 3, 4, 5, 6];
                write(&mut t, &long);
                expect.push_back(long[..RawFrame::KEPT].to_vec());
                write(&mut t, &[]);
            }
            while expect.len() > 2 {
                let f = t.take_frame().unwrap();
                assert_eq!(Some(f.kept().to_vec()), expect.pop_front());
                if f.kept()[0] == 0x30 {
                    assert_eq!(f.len(), 7);
                }
            }
        }
        while let Some(e) = expect.pop_front() {
            assert_eq!(t.take_frame().map(|f| f.kept().to_vec()), Some(e));
        }
        assert_eq!(t.take_frame(), None);
        assert_eq!(t.take_notes().refused, 0);
    }

    /// Every byte of every query's read (response, PEC, one 0), but those that reads
    /// themselves change (the status byte once read, 0xEF's sequence number, their PECs).
    fn read_all(t: &mut Target) -> Vec<u8> {
        let mut out = Vec::new();
        for q in Query::ALL {
            write(t, &[q.code()]);
            while t.take_frame().is_some() {}
            t.start(Direction::Read);
            let n = t.read_remaining() + 1;
            let bytes: Vec<u8> = (0..n).map(|_| t.read_byte()).collect();
            t.stop();
            match q {
                Query::Status => {}
                Query::AllSensors => out.extend(&bytes[1..15]),
                _ => out.extend(bytes),
            }
        }
        out
    }

    #[test]
    fn staged_snapshots_serve_only_after_the_flip() {
        let a = snapshot();
        let mut b = snapshot();
        b.status = Status::LASER_ON;
        b.status_cleared = Status::LASER_ON;
        b.battery = [21, 22, 23, 24, 25];
        b.position = [26, 27, 28, 29];
        b.cannon = 0;
        b.gps = [30, 31, 32, 33, 34, 35, 36, 37];
        b.all_sensors = core::array::from_fn(|i| 40 + i as u8);
        #[cfg(feature = "ext")]
        {
            b.ext = core::array::from_fn(|i| 0xF4 ^ i as u8);
            b.ext_len = 7;
        }
        let mut with_a = Target::new(0x08, a);
        let mut with_b = Target::new(0x08, b);
        let (want_a, want_b) = (read_all(&mut with_a), read_all(&mut with_b));
        assert_ne!(want_a, want_b);
        let mut t = Target::new(0x08, a);
        for part in 0..STAGE_PARTS + 2 {
            t.stage(&b, part);
            assert_eq!(read_all(&mut t), want_a, "part {part} staged, not flipped");
        }
        t.flip();
        assert_eq!(read_all(&mut t), want_b, "flipped: every part of b");
        // The other buffer is the next to stage; staging `a` into it and flipping serves `a`.
        for part in 0..STAGE_PARTS {
            t.stage(&a, part);
        }
        assert_eq!(read_all(&mut t), want_b);
        t.flip();
        assert_eq!(read_all(&mut t), want_a);
        // install is stage + flip.
        t.install(&b);
        assert_eq!(read_all(&mut t), want_b);
    }

    #[test]
    fn a_sealed_snapshot_serves_as_an_unsealed_one_whatever_happens_before_the_flip() {
        let mut b = snapshot();
        b.all_sensors = core::array::from_fn(|i| 40 + i as u8);
        // What may come between the seal and the flip.
        type Step = fn(&mut Target);
        let between: [(&str, Step); 4] = [
            ("nothing", |_| {}),
            ("an 0xEF read", |t| {
                write(t, &[0xEF]);
                read(t, 2);
            }),
            ("a status read", |t| {
                write(t, &[0xF0]);
                read(t, 1);
            }),
            ("take_notes", |t| {
                t.take_notes();
            }),
        ];
        for (what, step) in between {
            let mut sealed = Target::new(0x08, snapshot());
            let mut plain = Target::new(0x08, snapshot());
            write(&mut sealed, &[0xF0]);
            read(&mut sealed, 1); // a status read the notes still hold
            write(&mut plain, &[0xF0]);
            read(&mut plain, 1);
            for t in [&mut sealed, &mut plain] {
                for part in 0..STAGE_PARTS {
                    t.stage(&b, part);
                }
            }
            sealed.seal();
            step(&mut sealed);
            step(&mut plain);
            sealed.flip();
            plain.flip();
            // 0xEF whole: its status byte, sequence number and PEC
            let all = |t: &mut Target| {
                write(t, &[0xEF]);
                t.start(Direction::Read);
                let bytes: [u8; 17] = core::array::from_fn(|_| t.read_byte());
                t.stop();
                bytes
            };
            assert_eq!(all(&mut sealed), all(&mut plain), "{what}");
            assert_eq!(read_all(&mut sealed), read_all(&mut plain), "{what}");
        }
    }

    #[test]
    fn reopen_read_is_stop_then_start_read() {
        // every query, read for 0..=20 bytes, plain or combined, status read or not first
        for q in Query::ALL {
            for n in 0..=20 {
                for combined in [false, true] {
                    let mut a = Target::new(0x08, snapshot());
                    let mut b = Target::new(0x08, snapshot());
                    for t in [&mut a, &mut b] {
                        if n % 3 == 0 {
                            write(t, &[0xF0]);
                            read(t, 1);
                        }
                        t.start(Direction::Write);
                        t.write(q.code());
                        if !combined {
                            t.stop();
                        }
                        t.start(Direction::Read);
                        for _ in 0..n {
                            t.read_byte();
                        }
                    }
                    let first = a.reopen_read().unwrap();
                    b.stop();
                    b.start(Direction::Read);
                    assert_eq!(first, b.peek_read(), "{q:?} {n} {combined}");
                    assert_eq!(a, b, "{q:?} {n} {combined}");
                    let ra: [u8; 20] = core::array::from_fn(|_| a.read_byte());
                    let rb: [u8; 20] = core::array::from_fn(|_| b.read_byte());
                    assert_eq!(ra, rb, "{q:?} {n} {combined}");
                }
            }
        }
        // outside a read
        let mut a = Target::new(0x08, snapshot());
        let mut b = a.clone();
        a.start(Direction::Write);
        b.start(Direction::Write);
        a.write(0xE1);
        b.write(0xE1);
        assert_eq!(a.reopen_read(), None);
        assert_eq!(a, b, "nothing changed");
    }

    #[test]
    fn staging_is_what_stage_fills() {
        let mut b = snapshot();
        b.battery = [21, 22, 23, 24, 25];
        b.status = Status::LASER_ON;
        let mut staged = Target::new(0x08, snapshot());
        let mut written = Target::new(0x08, snapshot());
        for part in 0..STAGE_PARTS {
            staged.stage(&b, part);
        }
        *written.staging() = b.to_bytes();
        assert_eq!(staged, written);
        assert_eq!(*staged.staging(), b.to_bytes());
        written.flip();
        assert_eq!(read_all(&mut written), read_all(&mut Target::new(0x08, b)));
    }

    #[test]
    fn peek_first_is_peek_read_before_the_first_byte() {
        let mut b = snapshot();
        #[cfg(feature = "ext")]
        {
            b.ext_len = 0; // an empty extension response: its first byte is the PEC
        }
        b.status = Status::LASER_ON;
        for snap in [snapshot(), b] {
            let mut t = Target::new(0x08, snapshot());
            t.install(&snap);
            for q in Query::ALL {
                for combined in [false, true] {
                    for status_read_first in [false, true] {
                        if status_read_first {
                            write(&mut t, &[0xF0]);
                            read(&mut t, 1);
                            t.flip();
                            t.install(&snap);
                        }
                        if combined {
                            t.start(Direction::Write);
                            t.write(q.code());
                        } else {
                            write(&mut t, &[q.code()]);
                        }
                        t.start(Direction::Read);
                        assert_eq!(t.peek_first(), t.peek_read(), "{q:?} {combined}");
                        t.stop();
                        while t.take_frame().is_some() {}
                    }
                }
            }
        }
    }

    #[test]
    fn a_read_far_past_its_end_serves_zeros_and_never_wraps() {
        // 600 bytes: past 255, where an 8-bit position would wrap into the snapshot again.
        let r = snapshot();
        let expected = {
            let mut v = r.battery.to_vec();
            let p = Pec::new()
                .update(read_address(0x08))
                .update_all(&r.battery)
                .value();
            v.push(pec_byte(p));
            v.resize(600, 0);
            v
        };
        let mut a = Target::new(0x08, r);
        let mut b = Target::new(0x08, r);
        for t in [&mut a, &mut b] {
            write(t, &[0xE0]);
            t.start(Direction::Read);
        }
        let by_read_byte: Vec<u8> = (0..600).map(|_| a.read_byte()).collect();
        let mut sent = b.peek_read();
        let mut by_sent = vec![sent];
        for _ in 1..600 {
            sent = b.advance_read_sent(sent);
            by_sent.push(sent);
        }
        assert_eq!(by_read_byte, expected);
        assert_eq!(by_sent, expected);
        assert_eq!(a.read_remaining(), 0);
    }

    #[test]
    fn advance_read_sent_serves_what_read_byte_serves() {
        for q in [0xE0u8, 0xE1, 0xE2, 0xE3, 0xEF, 0xF0, 0xF4] {
            let mut a = Target::new(0x08, snapshot());
            let mut b = Target::new(0x08, snapshot());
            for t in [&mut a, &mut b] {
                t.start(Direction::Write);
                t.write(q);
                t.start(Direction::Read);
            }
            let mut sent = a.peek_read();
            for _ in 0..20 {
                assert_eq!(sent, b.read_byte(), "query {q:02x}");
                sent = a.advance_read_sent(sent);
            }
            a.stop();
            b.stop();
            assert_eq!(a, b);
        }
    }

    #[test]
    fn three_byte_query_frames_select_as_decode_does() {
        for pec_ok in [true, false] {
            let good = crate::wire::pec::of_write(0x08, &[0xE1, 0x33]);
            let frame = [0xE1, 0x33, if pec_ok { good } else { good ^ 0x01 }];
            let decoded = matches!(
                wire::decode(0x08, &frame).map(|f| f.command),
                Ok(Command::Select(Query::Position))
            );
            let mut t = Target::new(0x08, snapshot());
            write(&mut t, &frame);
            assert_eq!(t.selected() == Query::Position, decoded);
            // PEC framing is an extension: without `ext` a three-byte frame never selects.
            assert_eq!(decoded, PEC && pec_ok);
        }
    }

    #[test]
    fn short_query_frames_always_select() {
        for c in 0..=255u8 {
            if let Some(q) = Query::accepted(c) {
                for f in [&[c][..], &[c, 0x5A]] {
                    assert_eq!(
                        wire::decode(0x08, f).map(|f| f.command),
                        Ok(Command::Select(q))
                    );
                }
            }
        }
    }

    #[test]
    fn emergency_stop_frames_are_flagged_as_decode_decides() {
        let pec = |b: &[u8]| crate::wire::pec::of_write(0x08, b);
        let good = pec(&[0xFF, 0x00]);
        let frames: [&[u8]; 9] = [
            &[0xFF, 0x00],
            &[0xFF, 0x00, good],
            &[0xFF, 0x00, good ^ 0x01],
            &[0xFF, 0x01],
            &[0xFF, 0x01, pec(&[0xFF, 0x01])],
            &[0xFF],
            &[0xFF, 0x00, good, 0x00],
            &[0x20, 0x00],
            &[0xF0],
        ];
        for f in frames {
            let decoded = matches!(
                wire::decode(0x08, f).map(|f| f.command),
                Ok(Command::EmergencyStop)
            );
            let mut t = Target::new(0x08, snapshot());
            write(&mut t, f);
            assert_eq!(t.take_estop(), decoded, "{f:02x?}");
            assert!(!t.take_estop(), "{f:02x?}: cleared by taking");
            assert_eq!(
                t.take_frame().map(|r| r.len()),
                Some(f.len()),
                "still queued"
            );
        }
        assert_eq!(
            frames.map(|f| matches!(
                wire::decode(0x08, f).map(|f| f.command),
                Ok(Command::EmergencyStop)
            ))[..3],
            [true, PEC, false]
        );
        // closed by a repeated START too
        let mut t = Target::new(0x08, snapshot());
        t.start(Direction::Write);
        t.write(0xFF);
        t.write(0x00);
        assert!(!t.take_estop(), "not before the write closes");
        t.start(Direction::Read);
        assert!(t.take_estop());
        // with the queue full, flagged all the same
        let mut t = Target::new(0x08, snapshot());
        for _ in 0..QUEUE {
            write(&mut t, &[0x30, 1]);
        }
        write(&mut t, &[0xFF, 0x00]);
        assert!(t.take_estop());
        write(&mut t, &[0xFF, 0x01]);
        assert!(!t.take_estop());
    }

    #[test]
    fn long_frames_are_counted_not_kept() {
        let f = RawFrame::new(&[0x20; 40]);
        assert_eq!(f.len(), 40);
        assert!(!f.is_empty());
        assert!(RawFrame::new(&[]).is_empty(), "an address-only write");
        assert!(!RawFrame::new(&[0x00]).is_empty());
        let mut long = RawFrame::new(&[0x20; 300]);
        assert_eq!(long.len(), 255, "saturating");
        long.push(1);
        assert_eq!(long.len(), 255);
        assert_eq!(
            f.decode(0x08),
            Err(wire::DecodeError::WrongLength {
                code: 0x20,
                len: 40
            })
        );
        assert_eq!(
            RawFrame::new(&[0x99; 9]).decode(0x08),
            Err(wire::DecodeError::UnknownCode(0x99))
        );
    }

    #[test]
    fn abandon_and_transaction_numbers() {
        let mut t = Target::new(0x08, snapshot());
        assert_eq!(t.open_transaction(), None);
        assert!(t.is_idle());
        t.start(Direction::Write);
        assert!(!t.is_idle());
        t.write(0x20);
        let id = t.open_transaction().unwrap();
        t.abandon();
        assert!(t.is_idle());
        assert_eq!(t.take_frame(), None);
        t.start(Direction::Write);
        assert_eq!(t.open_transaction(), Some(id.wrapping_add(1)));
    }
}
