//! The core built without the `ext` feature (`cargo test --no-default-features`): protocol v1
//! exactly, as the ATmega328P firmware's budget build runs it. Every extension code is an
//! unknown command (ignored, error latched, docs/protocol.md §4), the selection stays, and there is
//! no PEC framing (docs/protocol.md §5 is an extension, the spec's "Checksum Byte").
#![cfg(not(feature = "ext"))]

use hull_controller::hw::Output;
use hull_controller::target::{BusEvent, Direction};
use hull_controller::wire::{pec, Code};
use hull_controller::{Config, Hull, Instant};
use hull_sim::SimBoard as Board;

const A: u8 = 0x08;

fn hull() -> Hull<Board> {
    let mut h = Hull::new(Config::DEFAULT, Default::default(), Board::default()).unwrap();
    h.tick(Instant::from_millis(0));
    h
}

/// A plain read of `n` bytes at `now`.
fn read_at(h: &mut Hull<Board>, now: Instant, n: usize) -> Vec<u8> {
    h.bus(now, BusEvent::Start(Direction::Read));
    let out = (0..n)
        .map(|_| h.bus(now, BusEvent::Read).unwrap())
        .collect();
    h.bus(now, BusEvent::Stop);
    out
}

fn read(h: &mut Hull<Board>, n: usize) -> Vec<u8> {
    read_at(h, Instant::from_millis(0), n)
}

/// `[code]` written, then `n` bytes read, at `now`.
fn query_at(h: &mut Hull<Board>, now: Instant, code: u8, n: usize) -> Vec<u8> {
    h.write(now, &[code]);
    read_at(h, now, n)
}

fn query(h: &mut Hull<Board>, code: u8, n: usize) -> Vec<u8> {
    query_at(h, Instant::from_millis(0), code, n)
}

const ERROR_STATE: u8 = 0x40;

#[test]
fn every_extension_code_is_an_unknown_command() {
    let ext: Vec<u8> = (0..=u8::MAX)
        .filter(|&c| Code::from(c).is_extension())
        .collect();
    assert_eq!(ext.len(), 15);
    for &c in &ext {
        // Every length, past the longest frame too (error 1, not a wrong length).
        for frame in [
            &[c][..],
            &[c, 1],
            &[c, 0x10, 0x27, 0],
            &[c, 1, 2, 3, 4, 5, 6],
        ] {
            let mut h = hull();
            let now = Instant::from_millis(0);
            h.write(now, &[0xE1]);
            let position = read(&mut h, 4);
            h.write(now, frame);
            // Ignored: no motion, no laser; the selection is still 0xE1.
            assert_eq!(h.hw().duty, [0; 4], "{frame:02x?}");
            assert!(!h.hw().output(Output::Laser));
            assert_eq!(read(&mut h, 4), position, "{frame:02x?} kept the selection");
            let all = query(&mut h, 0xEF, 16);
            assert_eq!(all[14], 1, "{frame:02x?}: last error = unknown code");
            assert_eq!(all[0] & ERROR_STATE, ERROR_STATE, "{frame:02x?}");
        }
    }
}

#[test]
fn v1_has_no_pec_framing() {
    let mut h = hull();
    let now = Instant::from_millis(0);
    h.write(now, &[0x30, 1]);
    assert!(h.hw().output(Output::Laser));
    // `[cmd, data, pec]`, its PEC right: a write of the wrong length, ignored, error 2.
    let p = pec::of_write(A, &[0x30, 0]);
    h.write(now, &[0x30, 0, p]);
    assert!(
        h.hw().output(Output::Laser),
        "a v1 write with a PEC byte is not obeyed"
    );
    let all = query(&mut h, 0xEF, 16);
    assert_eq!(all[14], 2, "last error = wrong frame length");
    assert_eq!(all[0] & ERROR_STATE, ERROR_STATE);
    // A query with a PEC byte does not select either: the selection is still 0xEF.
    let q = pec::of_write(A, &[0xE0, 0]);
    h.write(now, &[0xE0, 0, q]);
    assert_eq!(read(&mut h, 16)[..14], all[..14], "still 0xEF's response");
    // Past the end of a response: 0x00 at once, no PEC byte.
    let got = query(&mut h, 0xE0, 8);
    assert_eq!(got[5..], [0, 0, 0]);
    // The battery reading is there after the first check.
    assert_ne!(u16::from_le_bytes([got[0], got[1]]), 0);
}

/// 0xE0's relay byte is the relay's state: closed on a battery above the cut-off, open in
/// E-stop, closed again after Resume; `Controller::battery` says what 0xE0 serves.
#[test]
fn battery_response_reports_the_relay() {
    let mut h = hull();
    let now = Instant::from_millis(0);
    for (write, relay) in [(None, 1), (Some([0xFF, 0]), 0), (Some([0xFF, 1]), 1)] {
        if let Some(w) = write {
            h.write(now, &w);
        }
        let served = query(&mut h, 0xE0, 5);
        assert_eq!(served[3], relay, "after {write:02x?}");
        assert_eq!(h.controller().battery().encode()[..], served[..]);
    }
}

/// The I2C timeout (docs/protocol.md §3) in protocol v1: a write the main loop has seen open for
/// 34 ms is kept; at 35 ms it is abandoned, its partial bytes dropped, and error 6 latched.
/// The next transaction works.
#[test]
fn an_open_write_is_abandoned_at_the_i2c_timeout() {
    let t = Instant::from_millis;
    let mut h = hull();
    h.bus(t(1), BusEvent::Start(Direction::Write));
    h.bus(t(1), BusEvent::Write(0x30));
    h.bus(t(1), BusEvent::Write(1));
    for ms in 1..=35 {
        h.tick(t(ms)); // first seen open at +1
        assert!(h.target().open_transaction().is_some(), "open at +{ms}");
    }
    h.tick(t(36));
    assert!(h.target().open_transaction().is_none(), "abandoned at +36");
    h.bus(t(36), BusEvent::Stop); // the master's late STOP
    assert!(
        !h.hw().output(Output::Laser),
        "the partial write is dropped"
    );
    let all = query_at(&mut h, t(37), 0xEF, 16);
    assert_eq!(all[14], 6, "last error: I2C timeout");
    assert_eq!(all[0] & ERROR_STATE, ERROR_STATE);
    h.write(t(38), &[0x30, 1]);
    assert!(h.hw().output(Output::Laser));
}
