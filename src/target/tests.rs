//! The target's unit tests: event sequences against what reads serve and frames hand over.

use super::lowlevel::FrontEnd;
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
