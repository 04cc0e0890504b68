//! The response snapshot: [`Responses`], its flat image ([`SNAPSHOT`] bytes, the layout reads
//! are served from), and how a board installs a new one ([`Target::install`], or in parts with
//! [`Target::stage`] / [`Target::staging`], [`Target::seal`] and [`Target::flip`]).

use super::*;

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
pub(super) mod at {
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
pub(super) const fn put<const N: usize>(
    mut dst: [u8; SNAPSHOT],
    at: u8,
    src: &[u8; N],
) -> [u8; SNAPSHOT] {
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

/// The parts [`Target::stage`] copies a snapshot in: [`SNAPSHOT`] bytes, 4 per part.
pub const STAGE_PARTS: u8 = SNAPSHOT.div_ceil(4) as u8;

/// Sets a snapshot's 0xEF status byte (the status byte as reads see it: cleared once a status
/// read was seen) and sequence number.
#[inline(always)]
pub(super) fn patch(snapshot: &mut [u8; SNAPSHOT], status_was_read: bool, sequence: u8) {
    let status = snapshot[at::STATUS as usize + status_was_read as usize];
    snapshot[at::ALL_SENSORS as usize + AllSensors::STATUS_INDEX] = status;
    snapshot[at::ALL_SENSORS as usize + AllSensors::SEQUENCE_INDEX] = sequence;
}

impl Target {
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
}
