//! The virtual hull's script interpreter: every shipped script against its expected output
//! (written by hand from docs/protocol.md), bad lines, the clock, and protocol invariants played
//! through scripts.
// The full protocol (default features); tests/v1_only.rs covers a build without `ext`.
#![cfg(feature = "ext")]

mod common;

use hull_sim::{plot, run as script, script as lang};

use std::path::{Path, PathBuf};

use common::{pec, status};
use script::{run, Sim};

fn scripts_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scripts")
}

/// Runs a script, returning stdout; panics with the error of a bad line.
#[track_caller]
fn play(script: &str) -> String {
    let mut out = Vec::new();
    if let Err(e) = run(script, &mut out) {
        panic!("script failed: {e}");
    }
    String::from_utf8(out).unwrap()
}

/// The `< …` lines of a run, without the prefix.
#[track_caller]
fn reads(script: &str) -> Vec<String> {
    play(script)
        .lines()
        .filter_map(|l| l.strip_prefix("< ").map(str::to_string))
        .collect()
}

/// The `outputs …` lines of a run.
#[track_caller]
fn outputs(script: &str) -> Vec<String> {
    play(script)
        .lines()
        .filter(|l| l.starts_with("outputs "))
        .map(str::to_string)
        .collect()
}

const SHIPPED: [&str; 14] = [
    "spec_python",
    "spec_arduino",
    "estop",
    "voltage_fault",
    "blink",
    "errors",
    "clock_wrap",
    // One per extension (docs/protocol.md §6).
    "ext_pec",
    "ext_params16",
    "ext_gps",
    "ext_telemetry",
    "ext_diagnostics",
    "ext_link_loss",
    "ext_arming",
];

#[test]
fn every_shipped_script_matches_its_expected_output() {
    let dir = scripts_dir();
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "hull").then(|| p.file_stem()?.to_str().map(str::to_string))?
        })
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = SHIPPED.iter().map(|s| s.to_string()).collect();
    listed.sort();
    assert_eq!(
        on_disk, listed,
        "every script under examples/scripts is checked"
    );
    for name in SHIPPED {
        let script = std::fs::read_to_string(dir.join(format!("{name}.hull"))).unwrap();
        let expected = std::fs::read_to_string(dir.join(format!("{name}.expected"))).unwrap();
        let got = play(&script);
        for line in got.lines() {
            assert!(
                line.starts_with("< ") || line.starts_with("outputs ") || line.starts_with('#'),
                "{name}: stdout line {line:?} is neither a read, outputs nor a comment"
            );
        }
        if got != expected {
            let first = got
                .lines()
                .zip(expected.lines())
                .position(|(g, e)| g != e)
                .unwrap_or(got.lines().count().min(expected.lines().count()));
            panic!(
                "{name}.hull differs from {name}.expected at output line {}:\n  got:      {:?}\n  expected: {:?}",
                first + 1,
                got.lines().nth(first),
                expected.lines().nth(first),
            );
        }
    }
}

#[test]
fn output_format() {
    assert_eq!(lang::format_read(&[0x0A, 0xFF, 0x00]), "< 0a ff 00");
    let out = play("## a label # kept as it is\nw F0 # a comment\nr 1\noutputs");
    assert_eq!(
        out,
        "## a label # kept as it is\n< 21\n\
         outputs left=0 right=0 rotate=0 elevate=0 laser=0 ir=0 cannon=0 front=0 rear=0 relay=1\n"
    );
    // Hex in either case, one or two digits.
    assert_eq!(reads("w e0\nw 0\nr 5\nw f0\nr 1"), ["b1 04 00 01 00", "21"]);
}

#[track_caller]
fn bad(script: &str, line: usize, needle: &str) {
    let mut out = Vec::new();
    match run(script, &mut out) {
        Ok(_) => panic!("{script:?} ran; expected an error on line {line}"),
        Err(e) => {
            assert_eq!(e.line, line, "{script:?}: {e}");
            assert!(
                e.msg.contains(needle),
                "{script:?}: {:?} lacks {needle:?}",
                e.msg
            );
        }
    }
    assert!(
        out.is_empty(),
        "{script:?}: nothing runs before a bad line is reported"
    );
}

#[test]
fn bad_lines_name_their_line_number() {
    bad("frobnicate", 1, "unknown command");
    bad("# comment\n\nw 20 96\nw 0x20", 4, "hex");
    bad("w 20 960", 1, "hex");
    bad("w 2g", 1, "hex");
    bad("r", 1, "usage");
    bad("r 0", 1, "count");
    bad("r 256", 1, "count");
    bad("r ff", 1, "decimal");
    bad("r 1 2", 1, "usage");
    bad("wr 5", 1, "usage");
    bad("wr", 1, "usage");
    bad("wr E0 0x5", 1, "decimal");
    bad("run_ms", 1, "usage");
    bad("run_ms -5", 1, "range");
    bad("run_ms 1.5", 1, "decimal");
    bad("run_ms 4294967296", 1, "range");
    bad("outputs now", 1, "usage");
    bad("set", 1, "usage");
    bad("set volume 3", 1, "unknown setting");
    bad("set battery_raw", 1, "usage");
    bad("set battery_raw 1024", 1, "1024");
    bad("set battery_raw -1", 1, "range");
    bad("set position 1", 1, "usage");
    bad("set position 40000 0", 1, "range");
    bad("set gps 1 2 3 3 4", 1, "FIX");
    bad("set gps 1 2 3 2 256", 1, "range");
    bad("set clock_ms", 1, "usage");
    bad("set clock_ms 4294967296", 1, "range");
    bad("pec", 1, "usage");
    bad("pec 1", 1, "usage");
    bad("pec ON", 1, "usage");
    bad("pec on off", 1, "usage");
    bad(
        "w 20 96   # fine\nrun_ms 20 # fine\n  r 1 # fine\nw 20 96 # x\nr 1 5",
        5,
        "usage",
    );
    // Edges that are fine.
    play("set battery_raw 1023\nset battery_raw 0\nset position -32768 32767\nset gps -1 -2 -3 0 255\nr 255\nrun_ms 0\nw\npec on # a comment\nr 255\npec off");
}

#[test]
fn defaults_and_power_on() {
    // Healthy battery by default: 443 → 12.01 V; the hull is up at t=0.
    let sim = run("", &mut Vec::new()).unwrap();
    assert_eq!(sim.board().battery_raw, Some(hull_sim::DEFAULT_BATTERY_RAW));
    assert_eq!(sim.board().battery_raw, Some(443));
    assert_eq!(sim.now(), 0);
    assert_eq!(
        sim.board().samples,
        1,
        "the power-on tick took the first battery sample"
    );
    assert_eq!(reads("wr E0 5\nwr F0 1"), ["b1 04 00 01 00", "21"]);
    // `set` before any other line configures the board before power-on: a flat battery's
    // first sample at t=0 (200 → 5.42 V < 6.00 V) opens the relay and reads low; a single low
    // sample is no voltage fault (docs/protocol.md §3), the second, at t=2000, is.
    assert_eq!(
        reads("set battery_raw 200\nwr F0 1\nwr E0 5\nrun_ms 2000\nwr F0 1\nwr E0 5"),
        ["01", "1e 02 00 00 01", "c0", "1e 02 00 00 02"]
    );
    // After power-on, a `set battery_raw` waits for the next check (t=2000).
    assert_eq!(
        reads("w\nset battery_raw 201\nrun_ms 1999\nwr E0 5\nrun_ms 1\nwr E0 5"),
        ["b1 04 00 01 00", "69 03 00 01 00"],
        "201 → 5.45 V (545 cV); (1201 + 545) / 2 = 873 cV, no fault"
    );
}

#[test]
fn watchdog_is_fed_every_tick() {
    let sim = run("run_ms 1000", &mut Vec::new()).unwrap();
    assert_eq!(sim.board().feeds, 1001, "power-on tick + 1000");
}

#[test]
fn position_and_gps_sources() {
    let out = reads(
        "wr E1 4\nwr E3 8\n\
         set position -2 300\nset gps 5152 -12 35 2 9\nrun_ms 20\n\
         wr E1 4\nwr E3 8\nwr EF 16",
    );
    assert_eq!(
        out,
        [
            "00 00 00 00",
            "00 00 00 00 00 00 00 00",
            "fe ff 2c 01",
            "20 14 f4 ff 23 00 02 09",
            "21 b1 04 00 fe ff 2c 01 00 00 00 00 02 09 00 00",
        ]
    );
}

#[test]
fn clock_across_the_wrap() {
    // Power-on 10 ms before the wrap; every deadline lies across it.
    let mut sim = Sim::new();
    sim.set_clock(u32::MAX - 9);
    sim.write(&[0x32, 30]); // fire 30 ms: on until t=20 (wrapped)
    sim.write(&[0x20, 200]); // move 100 %
    sim.write(&[0x41, 2]); // rear blink
    assert_eq!(sim.now(), u32::MAX - 9);
    let mut cannon_off_at = None;
    let mut rear = vec![];
    for _ in 0..3000 {
        sim.run_ms(1);
        if cannon_off_at.is_none() && !sim.board().levels[2] {
            cannon_off_at = Some(sim.now());
        }
        rear.push(sim.board().levels[4]);
    }
    assert_eq!(cannon_off_at, Some(20), "30 ms after 2^32 - 10");
    assert_eq!(sim.now(), 2990);
    // Blink toggles every 500 ms from power-on: off from +500 = t=490, on from t=990 …
    let toggles: Vec<u32> = (1..rear.len())
        .filter(|&i| rear[i] != rear[i - 1])
        .map(|i| (u32::MAX - 9).wrapping_add(i as u32 + 1))
        .collect();
    assert_eq!(toggles, [490, 990, 1490, 1990, 2490, 2990]);
    assert_eq!(sim.board().duty[0], 254, "100 % × 12.00 / 12.01");
    // Battery checks at power-on and +2000 (t=1990): two samples.
    assert_eq!(sim.board().samples, 2);
    // Cooldown from the pulse end (t=20) to t=2020.
    let ready = reads("set clock_ms 4294967286\nw 32 1e\nrun_ms 2029\nwr E2 1\nrun_ms 1\nwr E2 1");
    assert_eq!(ready, ["00", "01"], "ready at 20 + 2000 = 2020");
}

#[test]
fn clock_jump_after_power_on_is_a_stall() {
    // Fire at t=0, then the clock jumps to 10 s: the next tick finds the pulse and its
    // cooldown over, and the supervisor stops feeding the watchdog (the loop stalled).
    let mut sim = Sim::new();
    sim.run_ms(10);
    sim.write(&[0x32, 200]);
    assert!(sim.board().levels[2]);
    let fed = sim.board().feeds;
    sim.set_clock(10_000);
    sim.run_ms(1);
    assert!(!sim.board().levels[2]);
    assert_eq!(sim.write_read(&[0xE2], 1), [1]);
    sim.run_ms(100);
    assert_eq!(sim.board().feeds, fed, "no feed after a stall");
    assert!(sim.hull().controller().stalled());
}

#[test]
fn queries_work_in_estop() {
    let setup =
        "set position 7 -1\nset gps 100 200 300 1 4\nw 20 c8\nw 30 01\nrun_ms 100\nw ff 00\n";
    let got = reads(&format!(
        "{setup}wr F0 1\nwr E0 5\nwr E1 4\nwr E2 1\nwr E3 8\nwr EF 16\nw E0\nr 5\nw 00\nr 5"
    ));
    assert_eq!(
        got,
        [
            "80",
            "b1 04 00 00 00",
            "07 00 ff ff",
            "00",
            "64 00 c8 00 2c 01 01 04",
            "80 b1 04 00 07 00 ff ff 00 00 00 00 01 04 00 00",
            "b1 04 00 00 00",
            "b1 04 00 00 00",
        ]
    );
    // And the motors stay at 0 in E-stop, through resume, until a new command.
    let outs = outputs(&format!("{setup}outputs\nw 20 c8\nrun_ms 100\nw ff 01\nrun_ms 100\noutputs\nw 20 96\nrun_ms 80\noutputs"));
    let zero = "outputs left=0 right=0 rotate=0 elevate=0 laser=0 ir=0 cannon=0 front=0 rear=0";
    assert_eq!(outs[0], format!("{zero} relay=0"));
    assert_eq!(outs[1], format!("{zero} relay=1"));
    assert_eq!(
        outs[2],
        "outputs left=50 right=50 rotate=0 elevate=0 laser=0 ir=0 cannon=0 front=0 rear=0 relay=1"
    );
}

#[test]
fn a_rejected_frame_never_stops_later_valid_ones() {
    let rejected: &[&str] = &[
        "99",
        "99 00",
        "77 34 56",
        "20",
        "20 c9",
        "20 ff",
        "20 96 00 00",
        "20 96 00 00 00 00 00 00 00 00",
        "21 c9",
        "10 c9",
        "11 ff",
        "30 02",
        "31 ff",
        "40 03",
        "41 09",
        "ff 02",
        "ff",
        "00 00",
        "e0 01 02 03",
        "f0 00 00",
        "20 96 00", // wrong PEC
        "32",
    ];
    for frame in rejected {
        let script =
            format!("w {frame}\nwr F0 1\nwr F0 1\nw 30 01\nw 20 96\nrun_ms 80\noutputs\nwr F0 1");
        let out = play(&script);
        assert_eq!(
            out,
            "< 61\n< 21\n\
             outputs left=50 right=50 rotate=0 elevate=0 laser=1 ir=0 cannon=0 front=0 rear=0 relay=1\n\
             < 23\n",
            "after `w {frame}`"
        );
    }
    // Many bad frames in a row, then a valid one.
    let mut script: String = (0..200)
        // 0x80-0xDF: no code of the protocol or of its extensions (docs/protocol.md §6).
        .map(|i| format!("w {:02x} {:02x}\n", 0x80 + (i % 0x60), (i * 37) % 256))
        .collect();
    script.push_str("wr F0 1\nw 31 01\nwr F0 1\noutputs\n");
    assert_eq!(
        play(&script),
        "< 61\n< 25\noutputs left=0 right=0 rotate=0 elevate=0 laser=0 ir=1 cannon=0 front=0 rear=0 relay=1\n"
    );
}

#[test]
fn pec_on_reads() {
    // A combined read's PEC covers address+W, the code, address+R and the response.
    let got = reads("wr E0 7\nwr F0 2\nr 3");
    let battery = [0xB1, 0x04, 0, 1, 0];
    let mut covered = vec![common::ADDR_W, 0xE0, common::ADDR_R];
    covered.extend_from_slice(&battery);
    assert_eq!(
        got[0],
        format!("b1 04 00 01 00 {:02x} 00", pec(&covered)),
        "then 0x00"
    );
    let s = status::CANNON_READY | status::BATTERY_RELAY;
    assert_eq!(
        got[1],
        format!("21 {:02x}", pec(&[common::ADDR_W, 0xF0, common::ADDR_R, s]))
    );
    assert_eq!(got[2], format!("21 {:02x} 00", pec(&[common::ADDR_R, s])));
    // A write with its PEC is obeyed.
    let frame = [common::ADDR_W, 0x30, 0x01];
    let ok = format!("w 30 01 {:02x}\nwr F0 1", pec(&frame));
    assert_eq!(reads(&ok), ["23"]);
}

#[test]
fn the_scripts_crc_is_crc_8_smbus() {
    // The interpreter's own bit-by-bit CRC against the `crc` crate's catalogue entry.
    assert_eq!(
        lang::crc8(b"123456789"),
        0xF4,
        "the catalogue's check value"
    );
    assert_eq!(lang::crc8(&[]), 0);
    let mut bytes = Vec::new();
    for i in 0..300u32 {
        bytes.push((i.wrapping_mul(151) ^ (i >> 3)) as u8);
        assert_eq!(lang::crc8(&bytes), pec(&bytes), "{} bytes", bytes.len());
    }
    assert_eq!(lang::ADDRESS, common::ADDR);
}

#[test]
fn pec_on_appends_exactly_one_pec_byte_to_each_write() {
    use lang::PecMode;
    let on = PecMode { on: true };
    let off = PecMode::default();
    // `w 30 01` with PEC: 30 01 and CRC(0x10, 30, 01) = 0x5c (errors.hull), nothing else.
    assert_eq!(on.frame(&[0x30, 0x01]), [0x30, 0x01, 0x5C]);
    for frame in [&[0xF0][..], &[0x22, 0x88, 0x13], &[0xE4, 0x00], &[0x00]] {
        let mut want = frame.to_vec();
        want.push(pec(&[&[common::ADDR_W][..], frame].concat()));
        assert_eq!(on.frame(frame), want, "{frame:02x?}");
        assert_eq!(off.frame(frame), frame, "pec off: the bytes as written");
    }
    assert!(
        on.frame(&[]).is_empty(),
        "an address-only probe stays address-only"
    );
    assert_eq!((on.read_len(5), off.read_len(5)), (6, 5));

    // On the bus: with the PEC-mandatory option on, the controller obeys a write only with a
    // valid PEC, so `pec on` writes are obeyed and the same lines without it are not.
    let sim = run(
        "w 60 01\npec on\nw 30 01\nw 22 88 13\npec off\nw 31 01\nw 23 88 13",
        &mut Vec::new(),
    )
    .unwrap();
    let c = sim.hull().controller();
    assert_eq!(
        c.counters().rejected,
        [0, 0, 0, 2],
        "31 01 and 23 88 13: no PEC"
    );
    assert!(sim.board().output(hull_controller::hw::Output::Laser));
    assert!(!sim.board().output(hull_controller::hw::Output::Ir));
    assert_eq!(
        c.motion().target(hull_controller::wire::Axis::Move).get(),
        50,
        "the 4-byte 16-bit frame [22 88 13 pec]"
    );
    assert_eq!(
        c.motion().target(hull_controller::wire::Axis::Turn).get(),
        0
    );
    // `pec` lines are the master's: they do not power the hull on.
    let sim = run("pec on\nset clock_ms 100\nwr F0 00 1", &mut Vec::new()).unwrap();
    assert_eq!((sim.now(), sim.hull().controller().uptime_ms()), (100, 0));
    assert!(sim.pec().on);
}

#[test]
fn pec_on_reads_one_byte_more_and_checks_it() {
    let s = status::CANNON_READY | status::BATTERY_RELAY;
    // A plain read: `< …` shows the N bytes asked for, then the verdict.
    assert_eq!(play("w F0\npec on\nr 1"), "< 21\n# pec ok\n");
    // A combined read: the PEC covers the write part as on the bus, its own PEC included.
    let out = play("pec on\nwr E0 5\nwr F0 00 1\npec off\nwr F0 00 b6 2");
    assert_eq!(
        out,
        format!(
            "< b1 04 00 01 00\n# pec ok\n< 21\n# pec ok\n< 21 {:02x}\n",
            pec(&[common::ADDR_W, 0xF0, 0x00, 0xB6, common::ADDR_R, s])
        )
    );
    let p = pec(&[common::ADDR_W, 0xE0]);
    let battery = [0xB1, 0x04, 0, 1, 0];
    let mut covered = vec![common::ADDR_W, 0xE0, p, common::ADDR_R];
    covered.extend_from_slice(&battery);
    assert_eq!(
        reads(&format!("wr E0 {p:02x} 6")),
        [format!("b1 04 00 01 00 {:02x}", pec(&covered))],
        "what `pec on` + `wr E0 5` reads, byte for byte"
    );
    // Extension responses too (written, then read after a millisecond).
    assert_eq!(
        play("pec on\nw F2 00\nrun_ms 1\nr 9"),
        "< f2 48 43 00 01 00 01 ff 01\n# pec ok\n"
    );
}

#[test]
fn pec_on_detects_a_corrupted_reply() {
    use lang::PecMode;
    let on = PecMode { on: true };
    // The bytes a plain 5-byte battery read with PEC takes from the hull.
    let mut sim = Sim::new();
    sim.write(&[0xE0]);
    let good = sim.read(on.read_len(5));
    let right = pec(&[&[common::ADDR_R][..], &good[..5]].concat());
    assert_eq!(good[5], right);
    assert_eq!(on.reply(None, &good), "< b1 04 00 01 00\n# pec ok");
    // One data bit flipped on the way: detected; the line names both PECs.
    let mut bad = good.clone();
    bad[1] ^= 0x10;
    let expected = pec(&[common::ADDR_R, 0xB1, 0x14, 0, 1, 0]);
    assert_ne!(expected, right);
    assert_eq!(
        on.reply(None, &bad),
        format!("< b1 14 00 01 00\n# pec BAD (expected {expected:02x}, got {right:02x})")
    );
    // The PEC byte itself corrupted.
    let mut bad = good.clone();
    bad[5] ^= 0x01;
    assert_eq!(
        on.reply(None, &bad),
        format!(
            "< b1 04 00 01 00\n# pec BAD (expected {right:02x}, got {:02x})",
            right ^ 0x01
        )
    );
    // The right bytes checked as the wrong kind of transaction: a combined read's PEC
    // covers its write part, a plain read's does not.
    let combined = sim.write_read(&[0xE0], on.read_len(5));
    assert!(on.reply(Some(&[0xE0]), &combined).ends_with("# pec ok"));
    assert!(on.reply(None, &combined).contains("# pec BAD (expected"));
    // Off, nothing is checked: the bytes as read.
    assert_eq!(
        PecMode::default().reply(None, &bad),
        format!("< b1 04 00 01 00 {:02x}", right ^ 1)
    );
    // A limit of CRC-8/SMBUS, not of the script: reading past the PEC, the 0x00 that follows
    // checks out (the CRC over bytes and their own CRC is 0, and 0x00 keeps it 0), so an
    // over-long `r` is not caught.
    assert_eq!(
        play("w F0\npec on\nr 2"),
        format!("< 21 {:02x}\n# pec ok\n", pec(&[common::ADDR_R, 0x21]))
    );
}

#[test]
fn rejected_frames_are_noted_at_their_line() {
    let mut out = Vec::new();
    let mut notes = Vec::new();
    let script = "w 20 96\nw 99 00\n  w 20 c9 # too fast\nw 20\nw 20 96 00\nwr 42 1\nw 30 01\n";
    script::run_noting(script, &mut out, &mut notes).unwrap();
    assert_eq!(
        String::from_utf8(notes).unwrap(),
        "# line 2 (w 99 00): rejected: unknown code 0x99 (error 1)\n\
         # line 3 (w 20 c9): rejected: data out of range for 0x20 (error 3)\n\
         # line 4 (w 20): rejected: wrong length for 0x20 (error 2)\n\
         # line 5 (w 20 96 00): rejected: PEC mismatch on 0x20 (error 4)\n\
         # line 6 (wr 42 1): rejected: unknown code 0x42 (error 1)\n"
    );
    // The notes go elsewhere: stdout is what it always was.
    let mut plain = Vec::new();
    run(script, &mut plain).unwrap();
    assert_eq!(out, plain);
    // Valid frames, PEC on or off, are not noted.
    let mut notes = Vec::new();
    script::run_noting(
        "w 20 96\npec on\nw 30 01\nwr E0 5\n",
        &mut Vec::new(),
        &mut notes,
    )
    .unwrap();
    assert!(notes.is_empty(), "{}", String::from_utf8_lossy(&notes));
}

#[test]
fn run_ms_is_bounded() {
    bad("w 20 96\nrun_ms 3600001", 2, "at most 3600000 ms");
    bad("run_ms 4294967295", 1, "set clock_ms");
    assert_eq!(
        lang::parse("run_ms 3600000").unwrap(),
        [(1, lang::Cmd::RunMs(3_600_000))]
    );
}

#[test]
fn a_pec_check_after_a_short_read_says_so() {
    // 0xE0 is 5 bytes: reading 3 (and the byte after them as the PEC) stops 2 bytes short.
    assert_eq!(
        play("pec on\nwr E0 3"),
        "< b1 04 00\n# pec not checked (the read ended 2 bytes before the end of the response and its PEC)\n"
    );
    assert_eq!(play("pec on\nwr E0 5"), "< b1 04 00 01 00\n# pec ok\n");
    // One byte short: the byte in the PEC's place is the response's last.
    assert!(play("pec on\nw E0\nr 4")
        .ends_with("(the read ended 1 byte before the end of the response and its PEC)\n"));
    // Without PEC a short read is just a short read.
    assert_eq!(play("wr E0 3"), "< b1 04 00\n");
}

/// Plays `script` recording, returning the simulation.
fn recorded(script: &str) -> Sim {
    let mut sim = Sim::new();
    sim.record();
    script::run_with(sim, script, &mut Vec::new(), &mut std::io::sink()).unwrap()
}

#[test]
fn a_recorded_run_keeps_one_sample_per_change() {
    // Idle for 10 s: the state changes only at the battery's first readings, so a handful of
    // samples, not ten thousand.
    let sim = recorded("run_ms 10000");
    assert!(sim.samples().len() < 10, "{}", sim.samples().len());
    assert_eq!(sim.samples()[0].t, 0);
    // A 100 ms cannon pulse at t=50: on from 50, off from 150.
    let sim = recorded("run_ms 50\nw 32 64\nrun_ms 200");
    let cannon: Vec<(u64, bool)> = sim
        .samples()
        .windows(2)
        .filter(|w| w[0].levels[2] != w[1].levels[2])
        .map(|w| (w[1].t, w[1].levels[2]))
        .collect();
    assert_eq!(cannon, [(50, true), (150, false)]);
    // Every sample differs from the one before.
    let sim = recorded("w 20 c8\nrun_ms 500\nw ff 00\nrun_ms 100\nw ff 01\nrun_ms 100");
    for w in sim.samples().windows(2) {
        assert!(w[0].t <= w[1].t);
        assert_ne!(plot::Sample { t: 0, ..w[0] }, plot::Sample { t: 0, ..w[1] });
    }
    let estop: Vec<u64> = sim
        .samples()
        .windows(2)
        .filter(|w| w[0].estop != w[1].estop)
        .map(|w| w[1].t)
        .collect();
    assert_eq!(estop, [500, 600]);
}

#[test]
fn the_plot_draws_every_row() {
    let sim = recorded("w 40 02\nw 32 64\nw 20 c8\nrun_ms 1900");
    let svg = plot::plot_svg("a <test> & more", sim.samples(), sim.elapsed_ms());
    assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("a &lt;test&gt; &amp; more (1900 ms)"));
    for label in [
        "left track",
        "right track",
        "turret rotate",
        "turret elevate",
        "laser",
        ">IR<",
        "cannon",
        "front lights",
        "rear lights",
        "relay",
        "battery 12.01 V",
        "E-stop",
        "ERROR bit",
    ] {
        assert!(svg.contains(label), "{label}");
    }
    // Blinking 500/500 over 1.9 s: two bars for the front lights; one for the cannon's
    // pulse, one for the relay: four bars.
    assert_eq!(svg.matches("fill=\"#d9480f\"").count(), 4, "{svg}");
    // Time ticks at 0, 200, ..., 1800.
    assert!(svg.contains(">1800</text>") && svg.contains(">200</text>"));
    assert!(!svg.contains(">2000</text>"));
}

#[test]
fn the_shipped_plot_is_current() {
    let name = "ext_link_loss";
    let text = std::fs::read_to_string(scripts_dir().join(format!("{name}.hull"))).unwrap();
    let sim = recorded(&text);
    let svg = plot::plot_svg(
        &format!("virtual_hull examples/scripts/{name}.hull"),
        sim.samples(),
        sim.elapsed_ms(),
    );
    let shipped = std::fs::read_to_string(scripts_dir().join(format!("{name}.svg"))).unwrap();
    assert!(
        svg == shipped,
        "examples/scripts/{name}.svg is stale: regenerate it with \
         `cargo run --example virtual_hull -- --plot examples/scripts/{name}.svg examples/scripts/{name}.hull`"
    );
}
