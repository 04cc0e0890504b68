//! The emulation suite: the release firmware in simavr, this crate as the I2C master, at 100 and
//! 400 kHz. Needs the firmware built first (see the crate README): `$HULL_ELF` /
//! `$HULL_STALL_ELF` or the default paths of `simavr_harness::hull`.
//!
//! Constants (address, codes, bits) are restated here rather than imported from the core.

use simavr_harness::hull::{default_elf, ext_elf, stall_elf, Hull};
use simavr_harness::script::{self, parse, Runner};
use std::sync::Mutex;

/// simavr is not known to be safe with several simulators on several threads: one at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

const SPEEDS: [u32; 2] = [100_000, 400_000];
const MS: u64 = 16_000;

const STATUS_CANNON_READY: u8 = 0x01;
const STATUS_FRONT: u8 = 0x08;
const STATUS_RELAY: u8 = 0x20;
const STATUS_ERROR: u8 = 0x40;
const STATUS_ESTOP: u8 = 0x80;

fn lock() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn boot(scl: u32) -> Hull {
    let mut h = Hull::new(&default_elf(), scl);
    h.boot().expect("firmware boots");
    h.settle(2).expect("main loop runs");
    h
}

fn run_ms(h: &mut Hull, ms: u64) {
    h.avr.run_cycles(ms * MS).unwrap();
    h.settle(2).unwrap();
}

fn w(h: &mut Hull, bytes: &[u8]) {
    h.write(bytes)
        .unwrap_or_else(|e| panic!("write {bytes:02x?}: {e:?}"));
    h.settle(2).unwrap();
}

fn wr(h: &mut Hull, bytes: &[u8], n: usize) -> Vec<u8> {
    let r = h
        .write_read(bytes, n)
        .unwrap_or_else(|e| panic!("wr {bytes:02x?}: {e:?}"));
    h.settle(2).unwrap();
    r
}

#[test]
fn spec_python_example() {
    let _g = lock();
    for scl in SPEEDS {
        let mut h = boot(scl);
        w(&mut h, &[0x20, 150]); // bus.write_byte_data(ADDR, 0x20, 150)
        w(&mut h, &[0x40, 1]); // front lights
        w(&mut h, &[0x32, 128]); // fire
        w(&mut h, &[0xE0]); // bus.write_byte(ADDR, 0xE0)
        let data = wr(&mut h, &[0x00], 5); // read_i2c_block_data(ADDR, 0, 5)
        assert_eq!(
            data,
            [0xB1, 0x04, 0, 1, 0],
            "{scl}: 12.01 V, relay closed, ok"
        );
        let o = h.outputs();
        assert!(
            o.level[2] && o.level[3] && o.level[5],
            "{scl}: cannon, front, relay on: {o:?}"
        );
        run_ms(&mut h, 250);
        let o = h.outputs();
        assert_eq!(o.duty[0..2], [127, 127], "{scl}: 50 % after the ramp");
        assert!(!o.level[2], "{scl}: the 128 ms pulse is over");
    }
}

#[test]
fn spec_arduino_example() {
    let _g = lock();
    for scl in SPEEDS {
        let mut h = boot(scl);
        // loop() { sendCommand(0x20, 150); delay(1000); sendCommand(0x21, 100); }
        for _ in 0..2 {
            h.write(&[0x20, 150]).expect("endTransmission() == 0");
            run_ms(&mut h, 1000);
            h.write(&[0x21, 100]).expect("endTransmission() == 0");
            h.settle(2).unwrap();
        }
        assert_eq!(h.outputs().duty, [127, 127, 0, 0], "{scl}");
        let st = wr(&mut h, &[0xF0], 1)[0];
        assert_eq!(
            st & (STATUS_ERROR | STATUS_ESTOP),
            0,
            "{scl}: no error: {st:#04x}"
        );
    }
}

/// `FF 00` drives every motor duty to 0 within 1 ms of its STOP (docs/protocol.md §3).
#[test]
fn estop_zeroes_every_duty_within_1_ms() {
    let _g = lock();
    for scl in SPEEDS {
        let mut h = boot(scl);
        for cmd in [[0x20, 200], [0x21, 150], [0x10, 0], [0x11, 200]] {
            w(&mut h, &cmd);
        }
        run_ms(&mut h, 500);
        let before = h.outputs();
        assert!(
            before.duty.iter().all(|&d| d != 0),
            "{scl}: all motors run: {before:?}"
        );
        w(&mut h, &[0x30, 1]);
        h.avr.take_pwm_changes();
        h.avr.take_stretches();
        h.write(&[0xFF, 0x00]).unwrap();
        let stop = h.avr.cycles(); // the STOP's release is the last bus event of the write
        let mut zero_at = None;
        while h.avr.cycles() < stop + 2 * MS {
            h.avr.run_cycles(16).unwrap();
            if zero_at.is_none() && h.outputs().duty == [0; 4] {
                zero_at = Some(h.avr.cycles());
            }
        }
        let lat = zero_at.expect("duties reach 0") - stop;
        assert!(lat <= MS, "{scl}: E-stop took {lat} cycles (> 1 ms)");
        // and the PWM compare registers themselves went to 0
        let pwm = h.avr.take_pwm_changes();
        for (t, c) in [(b'0', 0), (b'0', 1), (b'2', 0), (b'2', 1)] {
            let last = pwm.iter().rev().find(|p| p.1 == t && p.2 == c);
            assert!(
                matches!(last, Some(p) if p.3 == 0 && p.0 - stop <= MS),
                "{scl}: OC{}{} {last:?}",
                t as char,
                c
            );
        }
        let o = h.outputs();
        assert!(
            !o.level[0] && !o.level[5],
            "{scl}: laser off, relay open: {o:?}"
        );
        let st = wr(&mut h, &[0xF0], 1)[0];
        assert_eq!(st & STATUS_ESTOP, STATUS_ESTOP, "{scl}");
        // latched: commands ignored until resume, and nothing restarts by itself
        w(&mut h, &[0x20, 200]);
        run_ms(&mut h, 100);
        assert_eq!(h.outputs().duty, [0; 4], "{scl}: ignored while latched");
        w(&mut h, &[0xFF, 0x01]);
        run_ms(&mut h, 100);
        assert_eq!(
            h.outputs().duty,
            [0; 4],
            "{scl}: nothing restarts after resume"
        );
        w(&mut h, &[0x20, 200]);
        run_ms(&mut h, 500);
        // 100 % at 12.01 V: 100 x 1200/1201 x 255/100 = 254.8 -> 254 (docs/protocol.md §2)
        assert_eq!(
            h.outputs().duty[0..2],
            [254, 254],
            "{scl}: a new command is obeyed"
        );
    }
}

/// Phases of the `FF 00` sweep below, and the step between them (cycles): 48 x 700 cycles,
/// 2.1 ms, from 1.6 ms before the start of the longest main-loop pass (the motor tick, every
/// 20 ms) to 0.5 ms into it.
const ESTOP_PHASES: u64 = 48;
const ESTOP_STEP: u64 = 700;
const ESTOP_FROM: u64 = 1600 * MS / 1000;

/// The worst case of the E-stop deadline, not one sample: with every motor running, `FF 00`'s
/// STOP lands at [`ESTOP_PHASES`] phases around the start of the longest main-loop pass; from
/// each STOP every duty must be 0 within 1 ms and stay 0 (no later motor write brings one back).
#[test]
fn estop_worst_case_over_main_loop_phases_within_1_ms() {
    let _g = lock();
    let mut over = Vec::new();
    for scl in SPEEDS {
        let mut h = boot(scl);
        let mut worst = (0, 0);
        for k in 0..ESTOP_PHASES {
            let write_len = h
                .start_every_motor()
                .unwrap_or_else(|e| panic!("{scl}: {e}"));
            // the next motor tick begins 20 ms after this one
            let at = h.motor_tick_start().unwrap() + 20 * MS - ESTOP_FROM + k * ESTOP_STEP;
            h.avr.run_cycles(at - write_len - h.avr.cycles()).unwrap();
            h.write(&[0xFF, 0x00]).unwrap();
            let stop = h.avr.cycles();
            let lat = h
                .duties_zero_after(stop, stop + 3 * MS)
                .unwrap_or_else(|e| panic!("{scl}, phase {k}: {e}"));
            worst = worst.max((lat, k));
            h.settle(2).unwrap();
            let st = wr(&mut h, &[0xF0], 1)[0];
            assert_eq!(st & STATUS_ESTOP, STATUS_ESTOP, "{scl}, phase {k}: latched");
        }
        let (lat, k) = worst;
        eprintln!(
            "{scl} Hz: worst FF 00 STOP -> every duty 0 over {ESTOP_PHASES} phases: {lat} cycles \
             ({:.0} us, phase {k})",
            lat as f64 / 16.0
        );
        if lat > MS {
            over.push(format!("{scl} Hz: {lat} cycles, phase {k}"));
        }
    }
    assert!(over.is_empty(), "worst E-stop latency > 1 ms: {over:?}");
}

/// A battery below the 6.0 V cut-off: voltage fault, E-stop latch, relay open; resume refused.
#[test]
fn voltage_fault_from_the_adc() {
    let _g = lock();
    for scl in SPEEDS {
        let mut h = Hull::new(&default_elf(), scl);
        h.set_battery_raw(200); // 5.42 V
        h.boot().unwrap();
        h.settle(2).unwrap();
        run_ms(&mut h, 5);
        // One low sample: no fault yet (docs/protocol.md §3), the relay open (below the cut-off).
        let b = wr(&mut h, &[0xE0], 5);
        assert_eq!(b, [0x1E, 0x02, 0, 0, 1], "{scl}: 542 cV, relay open, low");
        assert_eq!(
            wr(&mut h, &[0xF0], 1)[0] & STATUS_ESTOP,
            0,
            "{scl}: no fault yet"
        );
        // The second, at 2000 ms: the fault.
        run_ms(&mut h, 2000);
        let b = wr(&mut h, &[0xE0], 5);
        assert_eq!(b, [0x1E, 0x02, 0, 0, 2], "{scl}: 542 cV, relay open, fault");
        let st = wr(&mut h, &[0xF0], 1)[0];
        assert_eq!(
            st & (STATUS_ESTOP | STATUS_ERROR | STATUS_RELAY),
            STATUS_ESTOP | STATUS_ERROR,
            "{scl}: {st:#04x}"
        );
        assert!(!h.outputs().level[5], "{scl}: relay pin low");
        w(&mut h, &[0xFF, 0x01]);
        w(&mut h, &[0x20, 200]);
        run_ms(&mut h, 200);
        assert_eq!(
            h.outputs().duty,
            [0; 4],
            "{scl}: resume refused during the fault"
        );
        let all = wr(&mut h, &[0xEF], 16);
        assert_eq!(all[14], 5, "{scl}: last error = voltage fault");
    }
}

/// The master stops clocking half-way: after the 35 ms I2C timeout the firmware abandons the
/// transaction and re-initialises the TWI; the next transaction works.
#[test]
fn abandoned_transaction_recovers() {
    let _g = lock();
    for scl in SPEEDS {
        let mut h = boot(scl);
        h.avr.i2c_write_abandon(0x08, &[0x20]).unwrap();
        run_ms(&mut h, 40);
        w(&mut h, &[0x40, 1]);
        assert!(h.outputs().level[3], "{scl}: the next command is obeyed");
        let all = wr(&mut h, &[0xEF], 16);
        assert_eq!(all[14], 6, "{scl}: last error = I2C timeout: {all:02x?}");
        assert_eq!(all[0] & STATUS_ERROR, STATUS_ERROR, "{scl}: error latched");
        // and a plain read works too
        let st = h.read(1).unwrap()[0];
        assert_eq!(st & STATUS_FRONT, STATUS_FRONT, "{scl}");
    }
}

/// `stall-test` firmware: the main loop stalls, the hardware watchdog resets the MCU within
/// its 1 s, every output is off after it, and 0xEF byte 14 reports 7 (watchdog reset). Also
/// through a stand-in for Optiboot (`Avr::boot_through_optiboot`: MCUSR cleared, the reset
/// flags passed in r2), as on a Nano flashed over USB.
#[test]
fn watchdog_resets_a_stalled_main_loop() {
    let _g = lock();
    for (hz, optiboot) in [(100_000, false), (400_000, false), (400_000, true)] {
        let scl = format!(
            "{hz} Hz{}",
            if optiboot { ", through Optiboot" } else { "" }
        );
        let mut h = Hull::new(&stall_elf(), hz);
        if optiboot {
            h.avr.boot_through_optiboot();
        }
        h.boot().unwrap();
        h.settle(2).unwrap();
        let all = wr(&mut h, &[0xEF], 16);
        assert_eq!(all[14], 0, "{scl}: power-on, no error: {all:02x?}");
        for cmd in [[0x20, 200], [0x30, 1], [0x40, 1]] {
            w(&mut h, &cmd);
        }
        run_ms(&mut h, 300);
        assert!(
            h.outputs().duty[0] > 0 && h.outputs().level[0],
            "{scl}: running before the stall"
        );
        h.write(&[0xFE, 0x57]).unwrap();
        let t0 = h.avr.cycles();
        while h.avr.resets() == 0 && h.avr.cycles() < t0 + 1500 * MS {
            h.avr.run_cycles(1000).unwrap();
        }
        assert_eq!(h.avr.resets(), 1, "{scl}: one watchdog reset");
        let after = h.avr.cycles() - t0;
        assert!(
            after <= 1100 * MS,
            "{scl}: reset {} ms after the stall",
            after / MS
        );
        h.boot().unwrap();
        h.settle(2).unwrap();
        assert_eq!(h.outputs().duty, [0; 4], "{scl}");
        run_ms(&mut h, 5);
        let o = h.outputs();
        assert_eq!(o.duty, [0; 4], "{scl}: safe after the reset");
        assert!(
            !o.level[0] && !o.level[2] && !o.level[3],
            "{scl}: laser, cannon, lights off"
        );
        let all = wr(&mut h, &[0xEF], 16);
        assert_eq!(all[14], 7, "{scl}: reset cause reported: {all:02x?}");
        assert_eq!(all[15], 0, "{scl}: sequence restarted");
    }
}

/// xorshift32: the random tests are reproducible from their seed.
struct Rng(u32);
impl Rng {
    fn next(&mut self) -> u32 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        x
    }
    fn below(&mut self, n: u32) -> u32 {
        self.next() % n
    }
}

const CODES: [u8; 18] = [
    0x10, 0x11, 0x20, 0x21, 0x30, 0x31, 0x32, 0x40, 0x41, 0xE0, 0xE1, 0xE2, 0xE3, 0xEF, 0xF0, 0xFF,
    0x00, 0x99,
];

/// Thousands of random transactions: none hangs the bus or the firmware, no SCL stretch
/// exceeds the 35 ms timeout, and after `FF 00` every duty stays 0 until resume and a new
/// speed command.
#[test]
fn random_transactions_keep_the_estop_invariant() {
    let _g = lock();
    let n: usize = std::env::var("HULL_RANDOM_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1500);
    for (seed, scl) in [(0x1234_5678u32, 100_000), (0x0BAD_F00D, 400_000)] {
        let mut rng = Rng(seed);
        let mut h = boot(scl);
        // docs/protocol.md §3: latched until resume; after resume still 0 until a new command
        let mut latched = false;
        let mut must_be_zero = false;
        let mut estops = 0;
        for i in 0..n {
            let code = CODES[rng.below(CODES.len() as u32) as usize];
            let data = match code {
                0x10 | 0x11 | 0x20 | 0x21 => rng.below(230) as u8,
                0x32 => rng.below(40) as u8,
                0xFF => {
                    if rng.below(3) == 0 {
                        0
                    } else {
                        1
                    }
                }
                _ => rng.below(4) as u8,
            };
            let len = match rng.below(10) {
                0 => 1,
                1 => 3,
                2 => 0,
                _ => 2,
            };
            let all = [code, data, rng.next() as u8];
            let frame: Vec<u8> = all[..len].to_vec();
            let kind = rng.below(4);
            let r = match kind {
                0 | 1 => h.write(&frame).map(|_| Vec::new()),
                2 => h.read(1 + rng.below(17) as usize),
                _ => h.write_read(&all[..len.max(1)], 1 + rng.below(17) as usize),
            };
            if let Err(e) = r {
                panic!("{scl} #{i}: {frame:02x?} kind {kind}: {e:?}");
            }
            h.settle(2).unwrap();
            // protocol v1 (the firmware tested here) has no PEC framing: a 3-byte frame is a
            // frame of the wrong length, whatever its third byte
            if kind != 2 && len >= 1 {
                match (code, len, data) {
                    (0xFF, 2, 0) => {
                        latched = true;
                        must_be_zero = true;
                        estops += 1;
                    }
                    (0xFF, 2, 1) => latched = false,
                    (0x10 | 0x11 | 0x20 | 0x21, 2, d) if !latched && d <= 200 => {
                        must_be_zero = false
                    }
                    _ => {}
                }
            }
            if must_be_zero {
                assert_eq!(
                    h.outputs().duty,
                    [0; 4],
                    "{scl} #{i}: E-stop invariant after {frame:02x?}"
                );
            }
            if rng.below(8) == 0 {
                h.avr.run_cycles(rng.below(30) as u64 * MS).unwrap();
            }
        }
        assert!(estops > 10, "{scl}: the sequence exercised the E-stop");
        let st = wr(&mut h, &[0xF0], 1);
        assert_eq!(st.len(), 1, "{scl}: still answering");
        let worst = h
            .avr
            .take_stretches()
            .iter()
            .map(|s| s.cycles())
            .max()
            .unwrap_or(0);
        assert!(worst < 35 * MS, "{scl}: worst stretch {worst} cycles");
    }
}

/// The script runner's clock hold (`Avr::hold_clock`): while held, TCNT1 stands still and the
/// firmware's clock with it, while the CPU and the bus run on (a transaction is taken and
/// handled); after the release Timer1 counts on from where it stood. Checked against the
/// cycle count less the held cycles, at random instants and on both sides of count edges,
/// over a Timer1 wrap (4.19 s): no count is lost or gained, the prescaler phase neither.
#[test]
fn clock_hold_stops_timer1_without_losing_counts() {
    let _g = lock();
    // The build with the extensions: the check at the end reads the uptime from 0xF3.
    let mut h = Hull::new(&ext_elf(), 400_000);
    h.boot().expect("firmware boots");
    h.settle(2).expect("main loop runs");
    let mut rng = Rng(0x5EED_0001);
    let count = |h: &Hull| (h.clock_cycles() / 1024 % 65536) as u16;
    let mut held_total = 0;
    for i in 0..300u32 {
        h.avr.run_cycles(1 + rng.below(60_000) as u64).unwrap();
        if i % 3 == 0 {
            // just before / after a count edge
            let c = h.clock_cycles();
            let edge = h.avr.cycles() + (1024 - c % 1024);
            h.avr.run_until(edge - 1 - rng.below(2) as u64).unwrap();
        }
        let before = h.avr.read_tcnt1();
        assert_eq!(before, count(&h), "#{i}: TCNT1 = counted cycles / 1024");
        let fw = h.clock_cycles();
        let c0 = h.avr.cycles();
        h.avr.hold_clock();
        assert!(h.avr.clock_held());
        let lights = i % 2 == 0;
        h.write(&[0x40, lights as u8]).unwrap();
        h.settle(2).unwrap();
        h.avr.run_cycles(rng.below(20_000) as u64).unwrap();
        assert_eq!(
            h.avr.read_tcnt1(),
            before,
            "#{i}: TCNT1 stands still while held"
        );
        assert_eq!(h.clock_cycles(), fw, "#{i}");
        assert_eq!(
            h.outputs().level[3],
            lights,
            "#{i}: the frame was handled during the hold"
        );
        h.avr.release_clock();
        held_total += h.avr.cycles() - c0;
        assert_eq!(h.avr.held(), held_total, "#{i}");
        assert_eq!(h.avr.read_tcnt1(), before, "#{i}: resumes where it stood");
        h.avr.run_cycles(1 + rng.below(4) as u64).unwrap();
        assert_eq!(
            h.avr.read_tcnt1(),
            count(&h),
            "#{i}: and counts on in phase"
        );
    }
    // past a Timer1 wrap: the overflow came back on schedule, shifted by the holds
    let held = h.avr.held();
    assert!(held > 300 * 10_000, "held {held} cycles");
    for _ in 0..50 {
        h.avr
            .run_cycles(100 * MS + rng.below(20_000) as u64)
            .unwrap();
        assert_eq!(h.avr.read_tcnt1(), count(&h));
    }
    assert!(h.clock_cycles() > 65536 * 1024, "ran past a wrap");
    assert_eq!(h.avr.held(), held);
    // and the firmware's own clock agrees: its uptime (0xF3 bytes 1-4, the last tick's
    // millisecond) is the counted time, not the cycles since its start (held > 180 ms).
    // Compared with the clock when the read starts: the read serves the snapshot installed
    // before it, and its 28 bytes at 400 kHz (0.7 ms) may cross a millisecond edge.
    w(&mut h, &[0xF3]);
    let ms = h.clock_cycles() / 1024 * 8 / 125;
    let c = h.read(27).unwrap();
    let uptime = u32::from_le_bytes([c[1], c[2], c[3], c[4]]) as u64;
    assert!(
        uptime == ms || uptime + 1 == ms,
        "uptime {uptime} ms, clock {ms} ms"
    );
}

/// Every shipped script that uses only emulatable lines prints the same bytes here as on the
/// host model (`examples/scripts/*.hull`; the host side runs the virtual hull's own code).
/// The runner holds the firmware's clock during each line's work (`script` module doc), so
/// the emulated transactions take no firmware time, as the host model's.
#[test]
fn shipped_scripts_match_the_host_model() {
    let _g = lock();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "hull"))
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    let mut compared = 0;
    let mut failures = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let cmds = parse(&text).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        if !script::emulatable(&cmds) {
            eprintln!("{}: host only (set position / gps / clock_ms)", f.display());
            continue;
        }
        let mut host_out = Vec::new();
        hull_sim::run::run(&text, &mut host_out).unwrap();
        // The extension scripts against the firmware built with them (`--features ext`), the
        // rest against the protocol v1 build that the budgets are for.
        let ext = f
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with("ext_"));
        let elf = if ext { ext_elf() } else { default_elf() };
        let mut hull = Hull::new(&elf, 400_000);
        let mut emu_out = Vec::new();
        let mut runner = Runner::new(&mut hull);
        runner.run(&cmds, &mut emu_out).unwrap();
        compared += 1;
        if !runner.late.is_empty() {
            let lines: Vec<String> = runner
                .late
                .iter()
                .take(5)
                .map(|l| format!("  {l}"))
                .collect();
            failures.push(format!(
                "{}: {} line(s) did not fit in their millisecond on a 400 kHz bus (the clock hold failed):\n{}",
                f.display(),
                runner.late.len(),
                lines.join("\n")
            ));
        }
        if host_out != emu_out {
            let (h, e) = (
                String::from_utf8_lossy(&host_out),
                String::from_utf8_lossy(&emu_out),
            );
            let diff: Vec<String> = h
                .lines()
                .zip(e.lines())
                .enumerate()
                .filter(|(_, (a, b))| a != b)
                .take(5)
                .map(|(i, (a, b))| format!("  line {}: host `{a}` / emulator `{b}`", i + 1))
                .collect();
            failures.push(format!("{}:\n{}", f.display(), diff.join("\n")));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {compared} scripts differ:\n{}",
        failures.len(),
        failures.join("\n")
    );
    let _ = STATUS_CANNON_READY;
}

/// The firmware tells a repeated START from a STOP (both are TWI status 0xA0) by SDA, sampled
/// after the SCL release: with the extensions, the PEC of a combined read covers the write
/// (address bytes included, docs/protocol.md §5) and that of a plain read only the read. A wrong
/// guess gives the other PEC, at either bus speed.
#[test]
fn repeated_start_is_told_from_stop() {
    use hull_controller::wire::pec::{read_address, write_address, Pec};
    let _g = lock();
    for scl in [100_000, 400_000] {
        let mut h = Hull::new(&ext_elf(), scl);
        h.boot().expect("firmware boots");
        h.settle(2).expect("main loop runs");
        let combined = wr(&mut h, &[0xF0], 2);
        let over_write = Pec::new()
            .update_all(&[write_address(0x08), 0xF0, read_address(0x08), combined[0]])
            .value();
        assert_eq!(
            combined[1], over_write,
            "{scl} Hz: combined read {combined:02x?}"
        );
        w(&mut h, &[0xF0]);
        let plain = h.read(2).unwrap();
        let over_read = Pec::new()
            .update_all(&[read_address(0x08), plain[0]])
            .value();
        assert_eq!(plain[1], over_read, "{scl} Hz: plain read {plain:02x?}");
        assert_ne!(
            over_write, over_read,
            "the two PECs must differ for the test to tell"
        );
    }
}
