//! Decoding one write into a [`Frame`]: [`decode`], which takes each code's data type and
//! command from the command table (`code.rs`) and its frame checks (length, PEC) from here; and
//! the fused protocol-v1 check the controller of a v1 build obeys from ([`check_v1`],
//! [`v1_command`]).

use super::code::{command_of, takes_word, Raw};
#[cfg(not(feature = "ext"))]
use super::ErrorCode;
#[cfg(not(feature = "ext"))]
use super::Light;
use super::{pec, Command, DecodeError, Frame, Query, PEC_FRAMING};

/// Checks the optional PEC byte of a frame whose payload is `bytes[..payload]`.
fn check_pec(address: u8, bytes: &[u8], payload: usize) -> Result<bool, DecodeError> {
    match bytes.get(payload) {
        None => Ok(false),
        Some(&received) => {
            let expected = pec::of_write(address, bytes.get(..payload).unwrap_or(&[]));
            if cfg!(fuzzing) || expected == received {
                Ok(true)
            } else {
                Err(DecodeError::PecMismatch { expected, received })
            }
        }
    }
}

/// Decodes one write received at `address` (docs/protocol.md §1–2, §5).
///
/// Without the `ext` feature only protocol v1 decodes: the spec's codes, without PEC framing
/// (a `[cmd, data, pec]` frame is [`DecodeError::WrongLength`]), and the extension codes
/// ([`Code::is_extension`](super::Code::is_extension)) are [`DecodeError::UnknownCode`].
///
/// ```
/// use hull_controller::wire::{decode, Axis, Command, Percent};
/// let frame = decode(0x08, &[0x20, 150]).unwrap();
/// assert_eq!(frame.command, Command::Speed(Axis::Move, Percent::new(50).unwrap()));
/// assert!(decode(0x08, &[0x20, 201]).is_err());
/// ```
pub fn decode(address: u8, bytes: &[u8]) -> Result<Frame, DecodeError> {
    // On the code byte itself, not a `Code` (its conversion from `u8` is a 32-way match:
    // about 400 B of flash on AVR).
    let Some(&code) = bytes.first() else {
        return Ok(Frame {
            command: Command::Probe,
            pec: false,
        });
    };
    let len = bytes.len();
    let wrong_length = DecodeError::WrongLength { code, len };
    if code == Raw::ReadPointer {
        return match len {
            1 => Ok(Frame {
                command: Command::ReadPointer,
                pec: false,
            }),
            _ => Err(wrong_length),
        };
    }
    if let Some(query) = Query::accepted(code) {
        // [q], [q, x] (x ignored, or a PEC: indistinguishable), [q, x, pec] (`ext`).
        let pec = match len {
            1 | 2 => false,
            3 if PEC_FRAMING => check_pec(address, bytes, 2)?,
            _ => return Err(wrong_length),
        };
        return Ok(Frame {
            command: Command::Select(query),
            pec,
        });
    }
    let Some(word) = takes_word(code) else {
        return Err(DecodeError::UnknownCode(code));
    };
    let pec = frame_pec(address, bytes, word)?;
    let lo = bytes.get(1).copied().unwrap_or(0);
    let hi = if word {
        bytes.get(2).copied().unwrap_or(0)
    } else {
        0
    };
    match command_of(code, lo, hi) {
        Some(command) => Ok(Frame { command, pec }),
        None => Err(DecodeError::OutOfRange {
            code,
            data: u16::from_le_bytes([lo, hi]),
        }),
    }
}

/// Checks the frame of a write `[code, d]` (`word` false: a PEC may follow, with `ext`) or
/// `[code, lo, hi, pec]` (`word`: the PEC not optional, [`Code::pec_always`](super::Code::pec_always)):
/// whether it carried a PEC.
fn frame_pec(address: u8, bytes: &[u8], word: bool) -> Result<bool, DecodeError> {
    let code = bytes.first().copied().unwrap_or(0);
    let len = bytes.len();
    match (word, len) {
        (false, 2) => Ok(false),
        (false, 3) if PEC_FRAMING => check_pec(address, bytes, 2),
        // `[code, lo, hi]` alone would be what a one-bit error in the code byte makes of a
        // PEC-protected one-data-byte write such as `[0x20, 150, pec]`.
        (true, 3) => Err(DecodeError::PecMissing { code }),
        (true, 4) => check_pec(address, bytes, 3),
        _ => Err(DecodeError::WrongLength { code, len }),
    }
}

/// For a protocol-v1 code, the largest data byte a write of it takes and its shortest and
/// longest lengths, `(max, min_len, max_len)`: the read pointer alone (or the empty write, a
/// probe); a command's one data byte up to its row's largest value; a query's code alone or with
/// a byte it ignores (255: any). No PEC byte in protocol v1 (PEC framing is an extension).
/// `None` for a code protocol v1 does not define.
///
/// Worked out from the code's nibbles, not a `match` that lists the codes (on AVR: no lookup
/// table in SRAM, and fewer compares); the build checks it against the command table for
/// every byte (`code.rs`), so a v1 row it does not know fails to compile.
#[cfg(not(feature = "ext"))]
pub(crate) const fn v1_limits(code: u8) -> Option<(u8, u8, u8)> {
    // Queries (0xE0..=0xFE here) take their code alone, everything else a data byte.
    let min_len = if code.wrapping_add(1) > 0xE0 { 1 } else { 2 };
    let max = match code {
        Raw::ReadPointer => return Some((0, 0, 1)),
        // The queries of protocol v1 ([`Query::accepted`]), and the fire pulse: any byte.
        Raw::GetBattery..=Raw::GetGps | Raw::GetAllSensors | Raw::GetStatus | Raw::CannonFire => {
            u8::MAX
        }
        Raw::EmergencyStop => 1,
        // The pairs 0x10/0x11, 0x20/0x21 (the axes: 200), 0x30/0x31 (1), 0x40/0x41 (2): worked
        // out from the high nibble.
        _ if code.wrapping_sub(0x10) & 0xCE == 0 => {
            let pair = code.wrapping_sub(0x10) >> 4;
            if pair < 2 {
                200
            } else {
                pair - 1
            }
        }
        _ => return None,
    };
    Some((max, min_len, 2))
}

/// Checks a protocol-v1 write as [`decode`] does without the `ext` feature, but leaves it as its
/// code and data byte: the controller of such a build obeys those directly, with no
/// [`Command`] built and matched again (flash on AVR). `bytes` are the bytes kept of a write of
/// `len` bytes (all of them when `len` ≤ [`MAX_FRAME`]; at least the first otherwise; a
/// [`crate::target::RawFrame`]'s length, which saturates at 255).
///
/// `Err` exactly when [`decode`] fails on the write (for an over-long one: as
/// [`crate::target::RawFrame::decode`] does), with the same error and its
/// [`DecodeError::code`] (a constant where the error is made: no lookup table). `Ok((code, data))` otherwise,
/// with `data` 0 for a write without a data byte; the empty write (a probe) is `Ok((0, 0))`, as
/// the read pointer `[0x00]` is. [`v1_command`] is the command [`decode`] makes of it.
#[cfg(not(feature = "ext"))]
pub(crate) fn check_v1(bytes: &[u8], len: u8) -> Result<(u8, u8), (ErrorCode, DecodeError)> {
    let code = bytes.first().copied().unwrap_or(0);
    let data = bytes.get(1).copied().unwrap_or(0);
    let wrong_length = Err((
        ErrorCode::WrongLength,
        DecodeError::WrongLength {
            code,
            len: len as usize,
        },
    ));
    let Some((max, min_len, max_len)) = v1_limits(code) else {
        return Err((ErrorCode::UnknownCode, DecodeError::UnknownCode(code)));
    };
    if len > max_len || len < min_len {
        return wrong_length;
    }
    if data > max {
        return Err((
            ErrorCode::OutOfRange,
            DecodeError::OutOfRange {
                code,
                data: data as u16,
            },
        ));
    }
    Ok((code, data))
}

/// The command [`decode`] makes of a write [`check_v1`] accepted as `(code, data)`; `probe`
/// for the empty write.
#[cfg(not(feature = "ext"))]
pub(crate) fn v1_command(code: u8, data: u8, probe: bool) -> Command {
    // The write as `decode` takes it: the read pointer alone, any other code with the byte
    // `check_v1` kept (a query ignores it).
    let len = match (probe, code) {
        (true, _) => 0,
        (false, Raw::ReadPointer) => 1,
        _ => 2,
    };
    let write = [code, data];
    match decode(0, write.get(..len).unwrap_or(&[])) {
        Ok(frame) => frame.command,
        Err(_) => Command::Probe,
    }
}

/// The light of a light code: bit 0 is front (0) or rear (1).
#[cfg(not(feature = "ext"))]
pub(crate) const fn light_of(code: u8) -> Light {
    if code & 1 == 0 {
        Light::Front
    } else {
        Light::Rear
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::*;

    const A: u8 = 0x08;

    #[track_caller]
    fn ok(bytes: &[u8], command: Command) {
        assert_eq!(
            decode(A, bytes).map(|f| f.command),
            Ok(command),
            "{bytes:02x?}"
        );
    }

    #[track_caller]
    fn err(bytes: &[u8], e: DecodeError) {
        assert_eq!(decode(A, bytes), Err(e), "{bytes:02x?}");
    }

    /// What `decode` does with a write, by kind.
    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Outcome {
        Ok,
        /// Decoded, or out of range: a 16-bit value's range is its type's.
        OkOrOutOfRange,
        Err(ErrorCode),
        PecMissing,
    }

    /// What the command table's row says `decode` does with `bytes`.
    fn by_the_table(bytes: &[u8]) -> Outcome {
        let code = bytes[0];
        let Some(row) = Code::TABLE
            .iter()
            .find(|r| r.code == code)
            .filter(|r| r.in_this_build())
        else {
            return Outcome::Err(ErrorCode::UnknownCode);
        };
        let n = bytes.len();
        let (_, longest) = row.lengths();
        let data = |ok: Outcome| match row.data {
            CodeData::Byte { max } if bytes[1] > max => Outcome::Err(ErrorCode::OutOfRange),
            CodeData::Word => Outcome::OkOrOutOfRange,
            _ => ok,
        };
        let with_pec = PEC_FRAMING && row.pec != PecRule::Never && n == longest + 1;
        let pec_right = bytes[n - 1] == pec::of_write(A, &bytes[..n - 1]);
        if with_pec && !pec_right {
            Outcome::Err(ErrorCode::PecMismatch)
        } else if with_pec {
            data(Outcome::Ok)
        } else if row.pec == PecRule::Always && n == longest {
            Outcome::PecMissing
        } else if row.pec != PecRule::Always && (row.lengths().0..=longest).contains(&n) {
            data(Outcome::Ok)
        } else {
            Outcome::Err(ErrorCode::WrongLength)
        }
    }

    /// `decode` against the command table (`Code::TABLE`): every code, with every data byte, at
    /// every length up to one past the longest, with a right and a wrong PEC, is decoded or
    /// rejected as its row says; what decodes is a command of that code, and re-encodes to it.
    #[test]
    #[cfg(not(fuzzing))]
    fn decode_follows_the_command_table() {
        for code in 0..=u8::MAX {
            for data in 0..=u8::MAX {
                let payloads: [&[u8]; 3] = [&[code], &[code, data], &[code, data, 0x10]];
                for payload in payloads {
                    let p = pec::of_write(A, payload);
                    let mut writes = std::vec![payload.to_vec()];
                    for last in [p, p ^ 1] {
                        let mut w = payload.to_vec();
                        w.push(last);
                        writes.push(w);
                    }
                    for bytes in writes {
                        let expected = by_the_table(&bytes);
                        let got = decode(A, &bytes);
                        let seen = match got {
                            Ok(_) if expected == Outcome::OkOrOutOfRange => expected,
                            Err(DecodeError::OutOfRange { .. })
                                if expected == Outcome::OkOrOutOfRange =>
                            {
                                expected
                            }
                            Ok(_) => Outcome::Ok,
                            Err(DecodeError::PecMissing { .. }) => Outcome::PecMissing,
                            Err(e) => Outcome::Err(e.code()),
                        };
                        assert_eq!(seen, expected, "{bytes:02x?}: {got:?}");
                        if let Ok(f) = got {
                            let encoded = f.command.encode();
                            assert_eq!(encoded.as_bytes().first(), Some(&code), "{bytes:02x?}");
                            let longest = Code::from(code).info().map_or(0, |r| r.lengths().1);
                            assert_eq!(f.pec, bytes.len() > longest, "{bytes:02x?}");
                        }
                    }
                }
            }
        }
    }

    fn pct(v: i8) -> Percent {
        Percent::new(v).unwrap()
    }

    #[test]
    fn spec_examples() {
        ok(&[0x20, 150], Command::Speed(Axis::Move, pct(50)));
        ok(&[0x21, 100], Command::Speed(Axis::Turn, pct(0)));
        ok(&[0x40, 1], Command::Light(Light::Front, LightMode::On));
        ok(&[0x32, 128], Command::Fire { pulse_ms: 128 });
        ok(&[0xE0], Command::Select(Query::Battery));
        ok(&[0xFF, 0], Command::EmergencyStop);
        ok(&[0xFF, 1], Command::Resume);
    }

    #[test]
    fn every_code() {
        ok(&[0x10, 0], Command::Speed(Axis::Rotate, pct(-100)));
        ok(&[0x11, 200], Command::Speed(Axis::Elevate, pct(100)));
        ok(&[0x30, 1], Command::Laser(true));
        ok(&[0x31, 0], Command::Ir(false));
        ok(&[0x41, 2], Command::Light(Light::Rear, LightMode::Blink));
        ok(&[0x32, 0], Command::Fire { pulse_ms: 0 });
        ok(&[0x32, 255], Command::Fire { pulse_ms: 255 });
        for q in Query::ALL {
            if cfg!(feature = "ext") || !q.is_extension() {
                ok(&[q.code()], Command::Select(q));
                ok(&[q.code(), 0x5A], Command::Select(q));
            } else {
                err(&[q.code()], DecodeError::UnknownCode(q.code()));
            }
        }
    }

    #[test]
    #[cfg(not(feature = "ext"))]
    fn without_ext_every_extension_code_is_unknown() {
        let mut n = 0;
        for c in 0..=u8::MAX {
            if Code::from(c).is_extension() {
                n += 1;
                for bytes in [&[c][..], &[c, 1], &[c, 1, 0], &[c, 0x10, 0x27, 0]] {
                    err(bytes, DecodeError::UnknownCode(c));
                }
                assert_eq!(Query::accepted(c), None);
            }
        }
        assert_eq!(n, 15);
        // PEC framing is an extension too (docs/protocol.md §5): without `ext` a v1 write with its
        // PEC is a write of the wrong length, a query's too.
        let p = pec::of_write(A, &[0x20, 150]);
        err(
            &[0x20, 150, p],
            DecodeError::WrongLength { code: 0x20, len: 3 },
        );
        let q = pec::of_write(A, &[0xE0, 0]);
        err(
            &[0xE0, 0, q],
            DecodeError::WrongLength { code: 0xE0, len: 3 },
        );
    }

    #[test]
    fn probe_and_read_pointer() {
        ok(&[], Command::Probe);
        ok(&[0x00], Command::ReadPointer);
        err(&[0x00, 0x00], DecodeError::WrongLength { code: 0, len: 2 });
    }

    #[test]
    fn out_of_range_is_rejected_not_clamped() {
        err(
            &[0x20, 201],
            DecodeError::OutOfRange {
                code: 0x20,
                data: 201,
            },
        );
        err(
            &[0x11, 255],
            DecodeError::OutOfRange {
                code: 0x11,
                data: 255,
            },
        );
        err(
            &[0x30, 2],
            DecodeError::OutOfRange {
                code: 0x30,
                data: 2,
            },
        );
        err(
            &[0x41, 3],
            DecodeError::OutOfRange {
                code: 0x41,
                data: 3,
            },
        );
        err(
            &[0xFF, 2],
            DecodeError::OutOfRange {
                code: 0xFF,
                data: 2,
            },
        );
    }

    #[test]
    fn wrong_lengths() {
        err(&[0x20], DecodeError::WrongLength { code: 0x20, len: 1 });
        err(
            &[0x20, 1, 2, 3],
            DecodeError::WrongLength { code: 0x20, len: 4 },
        );
        err(&[0xFF], DecodeError::WrongLength { code: 0xFF, len: 1 });
        err(
            &[0xE0, 1, 2, 3],
            DecodeError::WrongLength { code: 0xE0, len: 4 },
        );
    }

    #[test]
    fn unknown_codes() {
        err(&[0x14, 0], DecodeError::UnknownCode(0x14));
        err(&[0x99], DecodeError::UnknownCode(0x99));
    }

    #[test]
    #[cfg(all(feature = "ext", not(fuzzing)))]
    fn pec_frames() {
        let p = pec::of_write(A, &[0x20, 150]);
        assert_eq!(
            decode(A, &[0x20, 150, p]),
            Ok(Frame {
                command: Command::Speed(Axis::Move, pct(50)),
                pec: true
            })
        );
        err(
            &[0x20, 150, p ^ 1],
            DecodeError::PecMismatch {
                expected: p,
                received: p ^ 1,
            },
        );
        let q = pec::of_write(A, &[0xE0, 0]);
        assert_eq!(decode(A, &[0xE0, 0, q]).map(|f| f.pec), Ok(true));
    }

    #[test]
    fn encode_round_trips() {
        let cmds = [
            Command::ReadPointer,
            Command::Select(Query::Gps),
            Command::Speed(Axis::Turn, pct(-37)),
            Command::Laser(true),
            Command::Fire { pulse_ms: 9 },
            Command::Light(Light::Rear, LightMode::Blink),
            Command::EmergencyStop,
            Command::Resume,
            Command::Probe,
        ];
        for c in cmds {
            assert_eq!(decode(A, c.encode().as_bytes()).unwrap().command, c);
            let with = c.encode().with_pec(A);
            if cfg!(feature = "ext") && c != Command::Probe && c != Command::ReadPointer {
                let f = decode(A, with.as_bytes()).unwrap();
                assert_eq!(f.command, c);
            }
        }
    }

    #[test]
    #[cfg(all(feature = "ext", not(fuzzing)))]
    fn sixteen_bit_writes_always_carry_their_pec() {
        let bytes = [0x22, 0x88, 0x13];
        err(&bytes, DecodeError::PecMissing { code: 0x22 });
        let p = pec::of_write(A, &bytes);
        assert_eq!(
            decode(A, &[0x22, 0x88, 0x13, p]),
            Ok(Frame {
                command: Command::Speed16(Axis::Move, CentiPercent::new(5000).unwrap()),
                pec: true
            })
        );
        err(
            &[0x22, 0x88, 0x13, p ^ 0x80],
            DecodeError::PecMismatch {
                expected: p,
                received: p ^ 0x80,
            },
        );
        // A one-bit error turning [0x20, 150, pec] into a 16-bit code is rejected.
        let q = pec::of_write(A, &[0x20, 150]);
        assert!(decode(A, &[0x22, 150, q]).is_err());
        let c = Command::Set(Setting::LinkTimeout(LinkTimeout::from_millis(500).unwrap()));
        assert!(c.pec_always());
        assert!(!Command::Laser(true).pec_always());
        assert_eq!(
            decode(A, c.encode().with_pec(A).as_bytes())
                .unwrap()
                .command,
            c
        );
    }

    #[test]
    fn unknown_exactly_for_the_codes_code_does_not_know() {
        // `decode` matches on the raw byte; `Code` is the reference for which bytes are codes.
        for c in 0..=u8::MAX {
            let known = match Code::from(c) {
                Code::Unknown(_) => false,
                k => cfg!(feature = "ext") || !k.is_extension(),
            };
            for bytes in [&[c][..], &[c, 1], &[c, 1, 0], &[c, 0x10, 0x27, 0]] {
                let unknown = decode(A, bytes) == Err(DecodeError::UnknownCode(c));
                assert_eq!(unknown, !known, "{bytes:02x?}");
            }
        }
    }

    /// `check_v1` and `v1_command` against `decode` (through `RawFrame::decode`, which
    /// handles over-long writes): the same command or the same error, on every write of up to
    /// two bytes, every three-byte write with its PEC right and wrong, and longer ones.
    #[test]
    #[cfg(not(feature = "ext"))]
    fn check_v1_agrees_with_decode() {
        use crate::target::RawFrame;
        #[track_caller]
        fn same(bytes: &[u8]) {
            let raw = RawFrame::new(bytes);
            let checked = check_v1(raw.kept(), raw.len() as u8);
            if let Err((code, e)) = checked {
                assert_eq!(code, e.code(), "{bytes:02x?}");
            }
            let fused = checked
                .map(|(code, data)| v1_command(code, data, bytes.is_empty()))
                .map_err(|(_, e)| e);
            let reference = raw.decode(A).map(|f| f.command);
            assert_eq!(fused, reference, "{bytes:02x?}");
        }
        same(&[]);
        for code in 0..=u8::MAX {
            same(&[code]);
            for data in 0..=u8::MAX {
                same(&[code, data]);
                let p = pec::of_write(A, &[code, data]);
                for last in [p, p ^ 1, p ^ 0x80, 0] {
                    same(&[code, data, last]);
                }
            }
            for data in [0, 1, 2, 3, 100, 200, 201, 255] {
                let p = pec::of_write(A, &[code, data, 0]);
                same(&[code, data, 0, p]);
                same(&[code, data, 0, p, 0]);
                same(&[code, data, 0, p, 0, 1]);
                same(&[code; 255]);
                same(&[code; 300]);
            }
        }
    }
}
