//! Traffic as a teleop master sends it (docs/protocol.md §1, §3): bursts of writes back to back
//! at the bus's own pace, at every phase of the main loop, in both firmware builds and at 100 and
//! 400 kHz. Nothing the firmware acknowledges is lost, an acknowledged `FF 00` always acts, and
//! a write it cannot take is refused on the bus (a data byte NACKed), never acknowledged and
//! dropped.
//!
//! Constants are restated here rather than imported from the core.

use simavr_harness::avr::I2cError;
use simavr_harness::hull::{default_elf, ext_elf, stall_elf, stall_ext_elf, Hull};
use std::path::PathBuf;
use std::sync::Mutex;

/// simavr is not known to be safe with several simulators on several threads: one at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

const SPEEDS: [u32; 2] = [100_000, 400_000];
const MS: u64 = 16_000;
const STATUS_ESTOP: u8 = 0x80;
/// The frames the firmware holds for its main loop (`target::QUEUE`).
const QUEUE: usize = 8;
/// `FF 00`'s STOP to every motor output 0, in cycles: 100 µs.
const ESTOP_BUDGET: u64 = 100 * MS / 1000;

fn lock() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// The two builds: protocol v1 and the one with the extensions.
fn builds() -> [(&'static str, PathBuf); 2] {
    [("v1", default_elf()), ("ext", ext_elf())]
}

fn boot(elf: &std::path::Path, scl: u32) -> Hull {
    let mut h = Hull::new(elf, scl);
    h.boot().expect("firmware boots");
    h.settle(2).expect("main loop runs");
    h
}

fn w(h: &mut Hull, bytes: &[u8]) {
    h.write(bytes)
        .unwrap_or_else(|e| panic!("write {bytes:02x?}: {e:?}"));
    h.settle(2).unwrap();
}

fn status(h: &mut Hull) -> u8 {
    let r = h.write_read(&[0xF0], 1).expect("status read");
    h.settle(2).unwrap();
    r[0]
}

/// 0xF3, the counters (ext): written, then read once the main loop has rendered it.
fn counters(h: &mut Hull) -> Vec<u8> {
    w(h, &[0xF3]);
    let c = h.read(27).unwrap();
    h.settle(2).unwrap();
    assert_eq!(c[0], 0xF3, "{c:02x?}");
    c
}

/// Sends `writes` back to back (each START follows the last STOP at the bus's pace); the
/// result of each.
fn burst(h: &mut Hull, writes: &[Vec<u8>]) -> Vec<Result<(), I2cError>> {
    writes.iter().map(|b| h.write(b)).collect()
}

/// `k` motor writes (each a speed that keeps every motor running), then `FF 00`.
fn burst_then_estop(k: usize) -> Vec<Vec<u8>> {
    let speeds = [[0x20, 190], [0x21, 140], [0x10, 10], [0x11, 190]];
    let mut v: Vec<Vec<u8>> = (0..k).map(|i| speeds[i % 4].to_vec()).collect();
    v.push(vec![0xFF, 0x00]);
    v
}

/// How long a burst takes on the bus, in cycles.
fn burst_cycles(h: &mut Hull, writes: &[Vec<u8>]) -> u64 {
    let t0 = h.avr.cycles();
    for r in burst(h, writes) {
        r.expect("burst");
    }
    let d = h.avr.cycles() - t0;
    h.settle(2).unwrap();
    d
}

/// Checks one burst ending in `FF 00` whose last STOP was at cycle `stop`: no write refused,
/// every motor output 0 within `budget` cycles and staying 0, then the E-stop latched.
fn check_estop(
    h: &mut Hull,
    results: &[Result<(), I2cError>],
    stop: u64,
    budget: u64,
    what: &str,
) -> u64 {
    for (i, r) in results.iter().enumerate() {
        assert!(r.is_ok(), "{what}: write {i} of the burst refused: {r:?}");
    }
    let lat = h
        .duties_zero_after(stop, stop + 2 * MS)
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(lat <= budget, "{what}: every duty 0 after {lat} cycles");
    h.settle(2).unwrap();
    let st = status(h);
    assert_eq!(
        st & STATUS_ESTOP,
        STATUS_ESTOP,
        "{what}: E-stop latched: {st:#04x}"
    );
    lat
}

/// docs/protocol.md §1, §3: bursts of 3 to 8 writes back to back, then `FF 00`, with every motor
/// running, at 48 phases of the main loop around the motor tick (each burst starts from a
/// burst's length before the tick to 0.6 ms into it): no write is refused, every motor output
/// is 0 within 100 µs of the E-stop's STOP (the interrupt cuts them) and stays 0, and the
/// E-stop is latched. A burst one longer than the queue ([`QUEUE`] + the E-stop) is among
/// them: the E-stop is never refused, even with the queue full.
#[test]
fn bursts_then_estop_at_every_phase_of_the_motor_tick() {
    let _g = lock();
    const PHASES: u64 = 48;
    for (build, elf) in builds() {
        for scl in SPEEDS {
            let mut h = boot(&elf, scl);
            let mut worst = 0;
            for k in 3..=QUEUE {
                let writes = burst_then_estop(k);
                h.start_every_motor()
                    .unwrap_or_else(|e| panic!("{build}: {e}"));
                let len = burst_cycles(&mut h, &writes);
                let window = len + 600 * MS / 1000;
                for p in 0..PHASES {
                    let what = format!("{build}, {scl} Hz, K = {k}, phase {p}");
                    h.start_every_motor()
                        .unwrap_or_else(|e| panic!("{what}: {e}"));
                    let start = h.motor_tick_start().unwrap() + 20 * MS - len + p * window / PHASES;
                    h.avr
                        .run_cycles(start.saturating_sub(h.avr.cycles()))
                        .unwrap();
                    let results = burst(&mut h, &writes);
                    let stop = h.avr.cycles();
                    worst = worst.max(check_estop(&mut h, &results, stop, ESTOP_BUDGET, &what));
                }
            }
            eprintln!(
                "{build}, {scl} Hz: bursts of 3-8 + FF 00 at {PHASES} phases: worst STOP -> \
                 every duty 0 {worst} cycles"
            );
            if build == "ext" {
                // 0xF3: no write refused, none rejected (bytes 7-14), over every burst.
                let c = counters(&mut h);
                assert_eq!(
                    u16::from_le_bytes([c[23], c[24]]),
                    0,
                    "{build}, {scl} Hz: {c:02x?}"
                );
                assert!(
                    c[7..15].iter().all(|&b| b == 0),
                    "{build}, {scl} Hz: {c:02x?}"
                );
            }
        }
    }
}

/// The battery pass (every 2 s, with the motor tick): bursts of [`QUEUE`] writes then `FF 00`
/// at 12 phases around it.
#[test]
fn bursts_then_estop_around_the_battery_pass() {
    let _g = lock();
    const PHASES: u64 = 12;
    for (build, elf) in builds() {
        for scl in SPEEDS {
            let mut h = boot(&elf, scl);
            let writes = burst_then_estop(QUEUE);
            h.start_every_motor()
                .unwrap_or_else(|e| panic!("{build}: {e}"));
            let len = burst_cycles(&mut h, &writes);
            let window = len + 600 * MS / 1000;
            for p in 0..PHASES {
                let what = format!("{build}, {scl} Hz, battery pass, phase {p}");
                h.start_every_motor()
                    .unwrap_or_else(|e| panic!("{what}: {e}"));
                let ms = h.next_battery_ms();
                let start = h.ms_cycle(ms) - len + p * window / PHASES;
                h.avr
                    .run_cycles(start.saturating_sub(h.avr.cycles()))
                    .unwrap();
                let results = burst(&mut h, &writes);
                let stop = h.avr.cycles();
                check_estop(&mut h, &results, stop, ESTOP_BUDGET, &what);
            }
        }
    }
}

/// Every acknowledged write of a burst acts: eight writes back to back turn the laser, the IR
/// and both lights on, then off again, at phases around the motor tick; each output's pin goes
/// high and then low, in the order written, and nothing is refused.
#[test]
fn every_write_of_a_burst_acts() {
    let _g = lock();
    // (port, bit) of the laser, IR, front and rear lights.
    let pins = [(b'B', 0u8), (b'B', 1), (b'C', 1), (b'C', 2)];
    let codes = [0x30u8, 0x31, 0x40, 0x41];
    let writes: Vec<Vec<u8>> = [1u8, 0]
        .iter()
        .flat_map(|&on| codes.iter().map(move |&c| vec![c, on]))
        .collect();
    for (build, elf) in builds() {
        for scl in SPEEDS {
            let mut h = boot(&elf, scl);
            h.start_every_motor()
                .unwrap_or_else(|e| panic!("{build}: {e}"));
            let len = burst_cycles(&mut h, &writes);
            for p in 0..24u64 {
                let what = format!("{build}, {scl} Hz, phase {p}");
                let start = h.motor_tick_start().unwrap() + 20 * MS - len + p * len / 16;
                h.avr
                    .run_cycles(start.saturating_sub(h.avr.cycles()))
                    .unwrap();
                h.avr.take_pin_changes();
                let results = burst(&mut h, &writes);
                h.settle(3).unwrap();
                for (i, r) in results.iter().enumerate() {
                    assert!(r.is_ok(), "{what}: write {i} refused: {r:?}");
                }
                let changes = h.avr.take_pin_changes();
                for (&(port, bit), c) in pins.iter().zip(codes) {
                    let levels: Vec<bool> = changes
                        .iter()
                        .filter(|ch| ch.1 == port)
                        .map(|ch| ch.2 & (1 << bit) != 0)
                        .collect();
                    let rose = levels.iter().position(|&l| l);
                    let fell = rose.and_then(|r| levels[r..].iter().position(|&l| !l));
                    assert!(
                        rose.is_some() && fell.is_some(),
                        "{what}: 0x{c:02X}'s pin P{}{bit} did not go on then off: {levels:?}",
                        port as char
                    );
                }
                let o = h.outputs();
                assert!(
                    !o.level[0] && !o.level[1] && !o.level[3] && !o.level[4],
                    "{what}: all off at the end: {o:?}"
                );
            }
        }
    }
}

/// A burst longer than the queue while the main loop is busy (the `stall-test` build's `FE n`
/// keeps it busy for n ms): the first [`QUEUE`] writes are taken, the rest refused on the bus
/// at their data byte (the master sees its write fail), none acknowledged and lost. When the
/// main loop is back, every taken write has acted and no refused one has; the master's retries
/// act. An `FF 00` sent with the queue full is never refused and cuts the motors at once, the
/// main loop still busy.
#[test]
fn a_burst_longer_than_the_queue_is_refused_not_lost() {
    let _g = lock();
    for (build, elf) in [("v1", stall_elf()), ("ext", stall_ext_elf())] {
        for scl in SPEEDS {
            let what = format!("{build}, {scl} Hz");
            let mut h = boot(&elf, scl);
            let taken: Vec<Vec<u8>> = vec![
                vec![0x40, 1],
                vec![0x41, 1],
                vec![0x30, 1],
                vec![0x31, 1],
                vec![0x20, 150],
                vec![0x21, 130],
                vec![0x10, 60],
                vec![0x11, 160],
            ];
            let refused: Vec<Vec<u8>> =
                vec![vec![0x40, 0], vec![0x41, 0], vec![0x30, 0], vec![0x20, 100]];
            assert_eq!(taken.len(), QUEUE);
            // The main loop busy for 30 ms from the busy frame on.
            h.write(&[0xFE, 30]).unwrap();
            h.avr.run_cycles(MS / 2).unwrap();
            let mut writes = taken.clone();
            writes.extend(refused.iter().cloned());
            let results = burst(&mut h, &writes);
            for (i, r) in results.iter().enumerate() {
                if i < QUEUE {
                    assert!(r.is_ok(), "{what}: write {i} refused: {r:?}");
                } else {
                    assert!(
                        matches!(r, Err(I2cError::DataNack(1))),
                        "{what}: write {i} (queue full) not refused at its data byte: {r:?}"
                    );
                }
            }
            // Back: the taken writes acted, the refused ones did not.
            h.avr.run_cycles(40 * MS).unwrap();
            h.settle(2).unwrap();
            let o = h.outputs();
            assert!(
                o.level[0] && o.level[1] && o.level[3] && o.level[4],
                "{what}: laser, IR, both lights on, none turned off: {o:?}"
            );
            let all = h.write_read(&[0xEF], 16).unwrap();
            h.settle(2).unwrap();
            let pct = |i: usize| all[i] as i8;
            assert!(
                pct(8) > 0 && pct(10) < 0 && pct(11) > 0,
                "{what}: the taken speeds are ramping: {all:02x?}"
            );
            // The master retries what was refused: taken and obeyed.
            for r in &refused {
                w(&mut h, r);
            }
            h.avr.run_cycles(5 * MS).unwrap();
            h.settle(2).unwrap();
            let o = h.outputs();
            assert!(
                !o.level[0] && o.level[1] && !o.level[3] && !o.level[4],
                "{what}: the retried writes acted: {o:?}"
            );
            if build == "ext" {
                // 0xF3: writes refused (bytes 23-24), four.
                let c = counters(&mut h);
                assert_eq!(
                    u16::from_le_bytes([c[23], c[24]]),
                    4,
                    "{what}: refused counted"
                );
            }

            // The queue full and the main loop busy: `FF 00` is taken and cuts the motors now.
            h.start_every_motor()
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            h.write(&[0xFE, 30]).unwrap();
            h.avr.run_cycles(MS / 2).unwrap();
            let mut writes = burst_then_estop(QUEUE + 3);
            writes.remove(QUEUE + 3);
            let results = burst(&mut h, &writes);
            assert!(
                results[..QUEUE].iter().all(|r| r.is_ok()),
                "{what}: {results:?}"
            );
            assert!(
                results[QUEUE..].iter().all(|r| r.is_err()),
                "{what}: queue full: {results:?}"
            );
            assert!(
                h.outputs().duty.iter().all(|&d| d != 0),
                "{what}: still running"
            );
            h.write(&[0xFF, 0x00])
                .unwrap_or_else(|e| panic!("{what}: FF 00 refused with the queue full: {e:?}"));
            let stop = h.avr.cycles();
            h.avr.run_cycles(20 * MS / 1000).unwrap();
            assert_eq!(
                h.outputs().duty,
                [0; 4],
                "{what}: the motors cut within 20 us, the main loop still busy"
            );
            // Everything queued before it acts first, then the E-stop holds.
            h.avr.run_cycles(40 * MS).unwrap();
            h.settle(2).unwrap();
            assert!(h.avr.cycles() > stop + 30 * MS);
            assert_eq!(h.outputs().duty, [0; 4], "{what}: latched");
            let st = status(&mut h);
            assert_eq!(st & STATUS_ESTOP, STATUS_ESTOP, "{what}: {st:#04x}");
        }
    }
}
