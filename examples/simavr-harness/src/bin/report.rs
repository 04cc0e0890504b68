//! The ATmega328P budget report (issue 3): flash and static RAM of the firmware, TWI interrupt
//! cycles per interrupt averaged over each transaction, the longest SCL stretch, and the
//! `FF 00` → duty 0 latency, at 100 and 400 kHz. Prints a Markdown table; exits 1 when a budget
//! is exceeded (flash > 6144 B, RAM > 384 B, ISR average > 150 cycles, a stretch > 100 cycles,
//! E-stop latency > 1 ms), or when the firmware does not fit the chip (flash beside Optiboot,
//! static RAM and the stack high-water in its 2 KB).
//!
//! usage: report [--ext] [FW.elf]   (default `$HULL_ELF`, else the release build of
//! ../atmega328p). `--ext`, for the build with the extensions: the traffic measured also has
//! what only the extensions have (PEC on writes and reads, as smbus2 with `bus.pec = 1` and the
//! crate's driver send it; 16-bit commands; the extension queries, plain and combined).
//! `AVR_BUDGET_ALLOW=isr,...` lets those budgets be exceeded without exit 1 (still printed).
//! The back-to-back rows (bursts of eight writes and reads with no gap, at phases around the
//! motor tick and the battery pass) have keys of their own: `b2b-isr`, `b2b-stretch`,
//! `refused` (a write of such a burst refused). The freshness row (a status read 500 µs after a
//! write's STOP reflects the write, at 112 phases around the motor tick and the battery pass)
//! has the key `fresh`; `REPORT_STALE=1` prints every stale read (stderr).
//! `REPORT_EVERY_TX=1` also prints every transaction measured (stderr): its average, then TWI
//! status:cycles per interrupt.
//!
//! Cycle counts are simavr's plus the AVR's 4-cycle interrupt response, which simavr does not
//! charge: ISR = 4 + vector entry .. RETI inclusive; stretch = TWINT set .. the TWCR write
//! that clears it, + 4. simavr raises TWINT at most one instruction late (±2 cycles).

use hull_controller::wire::{Query, Status};
use simavr_harness::avr::TWI_VECTOR;
use simavr_harness::elf::Elf;
use simavr_harness::hull::{default_elf, Hull, F_CPU};
use simavr_harness::script::host::PecMode;
use std::path::PathBuf;

const FLASH_BUDGET: u32 = 6144;
/// The ATmega328P's 32 KB of flash less Optiboot's 512 B: what a Nano can be flashed with.
const DEVICE_FLASH: u32 = 32 * 1024 - 512;
/// The ATmega328P's SRAM.
const DEVICE_RAM: u32 = 2048;
const RAM_BUDGET: u32 = 384;
const ISR_BUDGET: f64 = 150.0;
const STRETCH_BUDGET: u64 = 100;
const ESTOP_BUDGET_US: f64 = 1000.0;
const HW_RESPONSE: u64 = 4;
const MS: u64 = F_CPU as u64 / 1000;

/// Back-to-back traffic (docs/protocol.md §1): bursts as a teleop master sends them, each
/// START right after the last STOP, at phases around the motor tick and the battery pass.
struct BackToBack {
    /// TWI ISR cycles per interrupt, averaged over a transaction: the worst transaction.
    isr_avg_worst: f64,
    stretch_max: u64,
    stretch_status: u8,
    stretch_pc: u32,
    /// Writes the firmware refused (NACKed): none may be.
    refused: usize,
    transactions: usize,
    worst_tx: String,
}

/// Freshness (docs/protocol.md §1): a status read that starts [`FRESH_US`] after a write's
/// STOP reflects the write, with the STOP at phases around the motor tick and the battery pass.
struct Fresh {
    /// Reads that did not reflect their write.
    stale: usize,
    reads: usize,
    /// The first stale read: where, and what it returned.
    first_stale: String,
}

/// How long after a write's STOP a read must reflect it.
const FRESH_US: u64 = 500;
/// Phases of the freshness check, around the motor tick's pass and around the battery pass:
/// [`FRESH_SPREAD`] of them from 1 ms before the pass to 1 ms after it, then
/// [`FRESH_DENSE`] from the pass's start on, [`FRESH_DENSE_STEP_US`] apart, where a write
/// waits longest (it just missed the frames the pass took before its tick).
const FRESH_SPREAD: [u64; 2] = [48, 16];
const FRESH_DENSE: u64 = 24;
const FRESH_DENSE_STEP_US: u64 = 10;
/// The phases of the freshness check in all.
const FRESH_PHASES: u64 = FRESH_SPREAD[0] + FRESH_SPREAD[1] + 2 * FRESH_DENSE;

/// [`Fresh`]: writes that change the status byte, each STOP at a phase, then the status read
/// (0xF0 written and read back) [`FRESH_US`] after it. The writes alternate: an unknown code
/// (the error bit must be set) and the front lights toggled (their bit must follow). The
/// phases run from 1 ms before the pass to 1 ms into it (the motor tick's, every 20 ms; the
/// battery check's, every 2000 ms), so that STOPs fall before, during and after it.
fn freshness(h: &mut Hull, ext: bool) -> Fresh {
    let with_pec = |bytes: &[u8]| PecMode { on: ext }.frame(bytes);
    let error = Status::ERROR_STATE.bits();
    let front = Status::FRONT_LIGHT_ON.bits();
    let mut out = Fresh {
        stale: 0,
        reads: 0,
        first_stale: String::new(),
    };
    // The bus time of a write of two bytes (and of three, with PEC), measured once.
    let len = |h: &mut Hull, w: &[u8]| {
        let t0 = h.avr.cycles();
        h.write(w).unwrap();
        let n = h.avr.cycles() - t0;
        h.settle(2).unwrap();
        let _ = h.write_read(&[0xF0], 1).unwrap(); // clears an error it latched
        h.settle(2).unwrap();
        n
    };
    let unknown = vec![0x77];
    let lights = |on: bool| with_pec(&[0x40, u8::from(on)]);
    let len_unknown = len(h, &unknown);
    let len_lights = len(h, &lights(false));
    let mut on = false;
    let mut phase = |h: &mut Hull, stop: u64, what: String, out: &mut Fresh, n: u64| {
        // The write, its bus time, and the status bit that must show it (and its value).
        let (w, n_len, bit, want) = if n.is_multiple_of(2) {
            (unknown.clone(), len_unknown, error, true)
        } else {
            on = !on;
            (lights(on), len_lights, front, on)
        };
        h.avr
            .run_cycles((stop - n_len).saturating_sub(h.avr.cycles()))
            .unwrap();
        h.write(&w).unwrap();
        h.avr.run_cycles(FRESH_US * MS / 1000).unwrap();
        let st = h.write_read(&[0xF0], 1).unwrap()[0];
        out.reads += 1;
        if (st & bit != 0) != want {
            out.stale += 1;
            let stale = format!("{w:02X?} {what}: status {st:#04x}");
            if std::env::var_os("REPORT_STALE").is_some() {
                eprintln!("stale: {stale}");
            }
            if out.first_stale.is_empty() {
                out.first_stale = stale;
            }
        }
        h.settle(2).unwrap();
        // A read that came too early cleared nothing: clear a latched error now.
        let _ = h.write_read(&[0xF0], 1).unwrap();
        h.settle(2).unwrap();
    };
    // Around the motor tick's pass (0), then the battery check's (1): the first
    // FRESH_SPREAD[pass] phases spread over 2 ms, then FRESH_DENSE from the pass's start.
    let mut n = 0;
    for (pass, spread) in FRESH_SPREAD.into_iter().enumerate() {
        for p in 0..spread + FRESH_DENSE {
            let (at, name) = if pass == 0 {
                (
                    h.motor_tick_start().unwrap() + 20 * MS,
                    "the motor tick".to_string(),
                )
            } else {
                let ms = h.next_battery_ms();
                (h.ms_cycle(ms), format!("the battery pass of ms {ms}"))
            };
            let stop = if p < spread {
                at - MS + p * 2 * MS / spread
            } else {
                at + (p - spread) * FRESH_DENSE_STEP_US * MS / 1000
            };
            let what = format!(
                "{:+} µs from {name}",
                (stop as i64 - at as i64) * 1000 / MS as i64
            );
            phase(h, stop, what, &mut out, n);
            n += 1;
        }
    }
    out
}

struct Speed {
    b2b: BackToBack,
    fresh: Fresh,
    isr_avg_worst: f64,
    isr_avg_all: f64,
    isr_max: u64,
    stretch_max: u64,
    stretch_status: u8,
    stretch_pc: u32,
    estop_us: f64,
    transactions: usize,
    /// The worst transaction: what the master did, and (TWI status, cycles) per interrupt.
    worst_tx: String,
}

/// xorshift32
fn rng(s: &mut u32) -> u32 {
    *s ^= *s << 13;
    *s ^= *s >> 17;
    *s ^= *s << 5;
    *s
}

/// The extensions' own traffic (`--ext`): (write, bytes to read, whether the read ends with its
/// response's PEC, which is then checked). A read of a response with its PEC is one byte longer
/// than the response.
fn ext_traffic() -> Vec<(Vec<u8>, usize, bool)> {
    // The script language's PEC framing (docs/protocol.md §5), as the `pec on` line turns it on.
    let with_pec = |bytes: &[u8]| PecMode { on: true }.frame(bytes);
    let mut t = vec![
        // smbus2 `write_byte_data` with PEC, the spec's commands.
        (with_pec(&[0x20, 150]), 0, false),
        (with_pec(&[0x40, 1]), 0, false),
        (with_pec(&[0x21, 120]), 0, false),
        // 16-bit Tracks Move +50.00 % (0x1388), which always carries its PEC.
        (with_pec(&[0x22, 0x88, 0x13]), 0, false),
        (with_pec(&[0xFF, 0]), 0, false),
        (with_pec(&[0xFF, 1]), 0, false),
    ];
    for q in Query::ALL {
        let n = q.response_len() + 1;
        // `write_byte` with PEC (`[q, pec]`) then a plain read with PEC (`read_byte`, or a
        // block read one byte longer); then `read_byte_data` / a block read with PEC: the query
        // written and read back in one combined transaction (its response rendered by then).
        t.push((with_pec(&[q.code()]), 0, false));
        t.push((vec![], n, true));
        t.push((vec![q.code()], n, true));
        t.push((vec![q.code()], 2, false));
    }
    t
}

fn measure(elf: &std::path::Path, scl: u32, ext: bool) -> Speed {
    let mut h = Hull::new(elf, scl);
    h.boot().unwrap();
    h.settle(2).unwrap();
    h.avr.run_cycles(5 * MS).unwrap();
    h.settle(2).unwrap();
    h.avr.take_isr_runs();
    h.avr.take_stretches();

    // A fixed set (the spec's examples and every query), then random traffic with random gaps
    // so that transactions also start while the main loop is busy.
    let fixed: Vec<(Vec<u8>, usize)> = vec![
        (vec![0x20, 150], 0),
        (vec![0x40, 1], 0),
        (vec![0x32, 128], 0),
        (vec![0xE0], 0),
        (vec![0x00], 5),
        (vec![], 5),
        (vec![0xF0], 1),
        (vec![0xE1], 4),
        (vec![0xE2], 1),
        (vec![0xE3], 8),
        (vec![0xEF], 16),
        (vec![0x21, 120], 0),
        (vec![0xFF, 0], 0),
        (vec![0xFF, 1], 0),
        // Plain reads of the selected response: the spec's Python example reads a status byte
        // with `read_byte` after `write_byte` (two transactions), and a master may read a
        // response again without selecting it again.
        (vec![0xF0], 0),
        (vec![], 1),
        (vec![0xEF], 0),
        (vec![], 1),
        (vec![], 16),
        // A quick write (address + W, then STOP): how `i2cdetect` probes 0x08 by default.
        (vec![], 0),
    ];
    let mut fixed: Vec<(Vec<u8>, usize, bool)> =
        fixed.into_iter().map(|(w, n)| (w, n, false)).collect();
    if ext {
        fixed.extend(ext_traffic());
    }
    let mut per_tx: Vec<f64> = Vec::new();
    let mut worst_tx = (0.0f64, String::new());
    let mut all_cycles = 0u64;
    let mut all_n = 0u64;
    let mut isr_max = 0;
    let mut run = |h: &mut Hull, bytes: &[u8], n: usize| {
        let r = if n == 0 {
            h.write(bytes).map(|_| Vec::new())
        } else if bytes.is_empty() {
            h.read(n)
        } else {
            h.write_read(bytes, n)
        };
        let got = r.unwrap_or_else(|e| panic!("{bytes:02x?}/{n}: {e:?}"));
        // the last interrupt of a read (0xC0, after the master's NACK) may still be running
        h.avr.finish_isrs(10_000).unwrap();
        let twi: Vec<(u8, u64)> = h
            .avr
            .take_isr_runs()
            .iter()
            .filter(|r| r.vector == TWI_VECTOR)
            .map(|r| (r.twsr, r.cycles() + HW_RESPONSE))
            .collect();
        let runs: Vec<u64> = twi.iter().map(|r| r.1).collect();
        if !runs.is_empty() {
            let sum: u64 = runs.iter().sum();
            let avg = sum as f64 / runs.len() as f64;
            per_tx.push(avg);
            let what = match (bytes.is_empty(), n) {
                (_, 0) => format!("write {bytes:02X?}"),
                (true, n) => format!("read {n}"),
                (false, n) => format!("write {bytes:02X?}, read {n}"),
            };
            let per: Vec<String> = twi.iter().map(|(s, c)| format!("{s:02X}:{c}")).collect();
            if avg > worst_tx.0 {
                worst_tx = (avg, format!("{what}: {}", per.join(" ")));
            }
            if std::env::var_os("REPORT_EVERY_TX").is_some() {
                eprintln!("{avg:6.1}  {what}: {}", per.join(" "));
            }
            all_cycles += sum;
            all_n += runs.len() as u64;
            isr_max = isr_max.max(*runs.iter().max().unwrap());
        }
        got
    };
    for (b, n, pec) in &fixed {
        let got = run(&mut h, b, *n);
        // The traffic is what it says: a response read with its PEC ends with the right one.
        if *pec {
            let (&last, response) = got.split_last().expect("a read with its PEC");
            let written = (!b.is_empty()).then_some(&b[..]);
            assert_eq!(
                last,
                PecMode::expected(written, response),
                "{b:02x?}/{n}: read {got:02x?}, its PEC is wrong"
            );
        }
        // the TWI interrupts of a transaction end before the main loop's next pass
        h.settle(2).unwrap();
        h.avr.take_isr_runs();
    }
    let mut seed = 0xC0FF_EE00u32 ^ scl;
    let codes = [0x20u8, 0x21, 0x10, 0x11, 0x30, 0x40, 0xE0, 0xEF, 0xF0, 0xE3];
    for _ in 0..300 {
        let c = codes[(rng(&mut seed) % codes.len() as u32) as usize];
        let d = (rng(&mut seed) % 201) as u8;
        let d = if matches!(c, 0x30 | 0x40) { d % 2 } else { d };
        let (bytes, n) = if c >= 0xE0 {
            // A query written then read back in one transaction, or written alone and read
            // in a transaction of its own (here its first read), half and half.
            let n = 1 + (rng(&mut seed) % 16) as usize;
            if rng(&mut seed) & 1 == 0 {
                run(&mut h, &[c], 0);
                h.avr.run_cycles(rng(&mut seed) as u64 % MS).unwrap();
                h.avr.take_isr_runs();
                (vec![], n)
            } else {
                (vec![c], n)
            }
        } else {
            (vec![c, d], 0)
        };
        run(&mut h, &bytes, n);
        let gap = rng(&mut seed) as u64 % (3 * MS);
        h.avr.run_cycles(gap).unwrap();
        h.avr.take_isr_runs();
    }
    let stretches = h.avr.take_stretches();
    let worst = stretches.iter().max_by_key(|s| s.cycles()).copied();

    // E-stop latency: motors at full, then FF 00; time from its STOP to all duties 0.
    for cmd in [[0xFF, 1], [0x20, 200], [0x21, 150], [0x10, 0], [0x11, 200]] {
        h.write(&cmd).unwrap();
        h.settle(2).unwrap();
    }
    h.avr.run_cycles(500 * MS).unwrap();
    h.write(&[0xFF, 0]).unwrap();
    let stop = h.avr.cycles();
    let mut estop = None;
    while h.avr.cycles() < stop + 50 * MS {
        h.avr.run_cycles(16).unwrap();
        if h.outputs().duty == [0; 4] {
            estop = Some(h.avr.cycles() - stop);
            break;
        }
    }
    let b2b = back_to_back(&mut h, ext);
    let fresh = freshness(&mut h, ext);
    Speed {
        b2b,
        fresh,
        isr_avg_worst: per_tx.iter().cloned().fold(0.0, f64::max),
        isr_avg_all: all_cycles as f64 / all_n.max(1) as f64,
        isr_max,
        stretch_max: worst.map_or(0, |s| s.cycles() + HW_RESPONSE),
        stretch_status: worst.map_or(0, |s| s.status),
        stretch_pc: worst.map_or(0, |s| s.set_pc),
        estop_us: estop.map_or(f64::INFINITY, |c| c as f64 * 1e6 / F_CPU as f64),
        transactions: per_tx.len(),
        worst_tx: worst_tx.1,
    }
}

/// Phases of the back-to-back bursts around the motor tick, and around the battery pass.
const B2B_TICK_PHASES: u64 = 48;
const B2B_BATTERY_PHASES: u64 = 8;

/// The back-to-back measurement: with every motor running, a burst (eight writes, a combined
/// status read, a combined 0xEF read; with `ext` the writes carry their PEC and an extension
/// query is written and read back) sent with each START right after the last STOP (eight
/// writes: none may be refused, docs/protocol.md §1), at
/// [`B2B_TICK_PHASES`] phases from a burst's length before the motor tick to 0.6 ms into it,
/// and at [`B2B_BATTERY_PHASES`] around the battery pass.
fn back_to_back(h: &mut Hull, ext: bool) -> BackToBack {
    let with_pec = |bytes: &[u8]| PecMode { on: ext }.frame(bytes);
    let mut burst: Vec<(Vec<u8>, usize)> = [
        [0x20u8, 190],
        [0x21, 140],
        [0x10, 10],
        [0x11, 190],
        [0x40, 1],
        [0x30, 1],
        [0x41, 2],
        [0x31, 0],
    ]
    .iter()
    .map(|w| (with_pec(w), 0))
    .collect();
    burst.push((vec![0xF0], 1));
    burst.push((vec![0xEF], 16));
    if ext {
        // An extension query written and read back at once (its response may not be rendered
        // yet: a master retries; here only the bus is measured).
        burst.push((vec![0xF4], Query::Options.response_len()));
    }
    for cmd in [[0xFF, 1], [0x20, 190], [0x21, 140], [0x10, 10], [0x11, 190]] {
        h.write(&with_pec(&cmd)).unwrap();
        h.settle(2).unwrap();
    }
    h.avr.run_cycles(300 * MS).unwrap();
    h.settle(2).unwrap();
    let mut out = BackToBack {
        isr_avg_worst: 0.0,
        stretch_max: 0,
        stretch_status: 0,
        stretch_pc: 0,
        refused: 0,
        transactions: 0,
        worst_tx: String::new(),
    };
    let send = |h: &mut Hull, out: &mut BackToBack| {
        h.avr.take_isr_runs();
        h.avr.take_stretches();
        let mut spans = Vec::new();
        for (w, n) in &burst {
            let t0 = h.avr.cycles();
            let r = match (w.is_empty(), *n) {
                (_, 0) => h.write(w).map(|_| ()),
                (true, n) => h.read(n).map(|_| ()),
                (false, n) => h.write_read(w, n).map(|_| ()),
            };
            if let Err(e) = r {
                out.refused += 1;
                eprintln!("back-to-back {w:02x?}/{n}: {e:?}");
            }
            spans.push((t0, h.avr.cycles(), w.clone(), *n));
        }
        h.avr.finish_isrs(10_000).unwrap();
        let runs: Vec<_> = h
            .avr
            .take_isr_runs()
            .into_iter()
            .filter(|r| r.vector == TWI_VECTOR)
            .collect();
        for (t0, t1, w, n) in spans {
            let mine: Vec<(u8, u64)> = runs
                .iter()
                .filter(|r| r.enter >= t0 && r.enter < t1)
                .map(|r| (r.twsr, r.cycles() + HW_RESPONSE))
                .collect();
            if mine.is_empty() {
                continue;
            }
            out.transactions += 1;
            let avg = mine.iter().map(|r| r.1).sum::<u64>() as f64 / mine.len() as f64;
            if avg > out.isr_avg_worst {
                let per: Vec<String> = mine.iter().map(|(s, c)| format!("{s:02X}:{c}")).collect();
                out.isr_avg_worst = avg;
                out.worst_tx = format!("{w:02X?}/{n}: {}", per.join(" "));
            }
        }
        for st in h.avr.take_stretches() {
            let c = st.cycles() + HW_RESPONSE;
            if c > out.stretch_max {
                (out.stretch_max, out.stretch_status, out.stretch_pc) = (c, st.status, st.set_pc);
            }
        }
        h.settle(2).unwrap();
    };
    // The burst's length on the bus.
    let t0 = h.avr.cycles();
    send(h, &mut out);
    let len = h.avr.cycles() - t0;
    let window = len + 600 * MS / 1000;
    for p in 0..B2B_TICK_PHASES {
        let start = h.motor_tick_start().unwrap() + 20 * MS - len + p * window / B2B_TICK_PHASES;
        h.avr
            .run_cycles(start.saturating_sub(h.avr.cycles()))
            .unwrap();
        send(h, &mut out);
    }
    for p in 0..B2B_BATTERY_PHASES {
        let ms = h.next_battery_ms();
        let start = h.ms_cycle(ms) - len + p * window / B2B_BATTERY_PHASES;
        h.avr
            .run_cycles(start.saturating_sub(h.avr.cycles()))
            .unwrap();
        send(h, &mut out);
    }
    out
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let ext = args.first().is_some_and(|a| a == "--ext");
    if ext {
        args.remove(0);
    }
    let elf: PathBuf = args.first().map(PathBuf::from).unwrap_or_else(default_elf);
    let info = Elf::read(&elf).unwrap_or_else(|e| panic!("{}: {e}", elf.display()));
    let text = info.section_size(".text");
    let data = info.section_size(".data");
    let bss = info.section_size(".bss");
    let noinit = info.section_size(".noinit");
    let flash = text + data;
    let ram = data + bss + noinit;
    let fmt_syms: Vec<&String> = info
        .symbols
        .keys()
        .filter(|n| n.contains("core3fmt") || n.contains("fmt9Formatter"))
        .collect();

    let speeds: Vec<Speed> = [100_000, 400_000]
        .iter()
        .map(|&s| measure(&elf, s, ext))
        .collect();
    // stack high-water over a separate run (boot, traffic, a second)
    let stack = {
        let mut h = Hull::new(&elf, 400_000);
        h.boot().unwrap();
        h.settle(2).unwrap();
        for b in [&[0x20u8, 150][..], &[0xEF], &[0x40, 2], &[0xFF, 0]] {
            h.write(b).unwrap();
            h.settle(2).unwrap();
            let _ = h.write_read(b, 16);
        }
        h.avr.run_cycles(2100 * MS).unwrap();
        h.stack_use().1
    };

    let mut fails: Vec<(&str, String)> = Vec::new();
    let mut check = |key: &'static str, ok: bool, what: String| {
        if !ok {
            fails.push((key, what));
        }
        if ok {
            "ok"
        } else {
            "**over**"
        }
    };
    println!(
        "## ATmega328P budgets (simavr, 16 MHz, {})\n",
        elf.display()
    );
    println!("| measure | budget | 100 kHz | 400 kHz | |");
    println!("|---|---|---|---|---|");
    let f_ok = check(
        "flash",
        flash <= FLASH_BUDGET,
        format!(
            "flash {flash} B > {FLASH_BUDGET} B (+{})",
            flash as i64 - FLASH_BUDGET as i64
        ),
    );
    println!("| flash (.text {text} + .data {data}) | ≤ {FLASH_BUDGET} B | {flash} B | {flash} B | {f_ok} |");
    let r_ok = check(
        "ram",
        ram <= RAM_BUDGET,
        format!(
            "static RAM {ram} B > {RAM_BUDGET} B (+{})",
            ram as i64 - RAM_BUDGET as i64
        ),
    );
    println!("| static RAM (.data {data} + .bss {bss}) | ≤ {RAM_BUDGET} B | {ram} B | {ram} B | {r_ok} |");
    println!("| stack high-water (not budgeted) | | {stack} B | {stack} B | |");
    // What the chip holds, whatever the budgets: the firmware must fit beside Optiboot, and
    // static RAM and the deepest stack seen must fit the SRAM.
    let used = ram + stack as u32;
    let d_ok = check(
        "device",
        flash <= DEVICE_FLASH && used <= DEVICE_RAM,
        format!("flash {flash} B (≤ {DEVICE_FLASH}) or RAM + stack {used} B (≤ {DEVICE_RAM}): does not fit the ATmega328P"),
    );
    println!("| fits the ATmega328P: flash beside Optiboot; static RAM + stack high-water | ≤ {DEVICE_FLASH} B; ≤ {DEVICE_RAM} B | {flash} B; {used} B | | {d_ok} |");
    let (a, b) = (&speeds[0], &speeds[1]);
    // The interrupt-average and stretch rows, for spaced traffic (no prefix) and for
    // back-to-back traffic: the same measure and budget under a key of their own.
    let isr_row = |check: &mut dyn FnMut(&'static str, bool, String) -> &'static str,
                   key,
                   prefix: &str,
                   x: f64,
                   y: f64| {
        let ok = check(
            key,
            x <= ISR_BUDGET && y <= ISR_BUDGET,
            format!(
                "{prefix}TWI ISR average per transaction {x:.1} / {y:.1} cycles > {ISR_BUDGET}"
            ),
        );
        println!(
            "| {prefix}TWI ISR cycles per interrupt, averaged over a transaction (worst transaction) | ≤ {ISR_BUDGET} | {x:.1} | {y:.1} | {ok} |"
        );
    };
    isr_row(&mut check, "isr", "", a.isr_avg_worst, b.isr_avg_worst);
    println!("| TWI ISR cycles per interrupt, all transactions / longest single run | | {:.1} / {} | {:.1} / {} | |", a.isr_avg_all, a.isr_max, b.isr_avg_all, b.isr_max);
    let stretch_row = |check: &mut dyn FnMut(&'static str, bool, String) -> &'static str,
                       key,
                       prefix: &str,
                       (x, xs): (u64, u8),
                       (y, ys): (u64, u8)| {
        let ok = check(
            key,
            x <= STRETCH_BUDGET && y <= STRETCH_BUDGET,
            format!(
                "{prefix}max SCL stretch {x} (status 0x{xs:02X}) / {y} (status 0x{ys:02X}) cycles > {STRETCH_BUDGET}"
            ),
        );
        println!(
            "| {prefix}max SCL stretch, cycles (TWI status) | ≤ {STRETCH_BUDGET} | {x} (0x{xs:02X}) | {y} (0x{ys:02X}) | {ok} |"
        );
    };
    stretch_row(
        &mut check,
        "stretch",
        "",
        (a.stretch_max, a.stretch_status),
        (b.stretch_max, b.stretch_status),
    );
    let e_ok = check(
        "estop",
        a.estop_us <= ESTOP_BUDGET_US && b.estop_us <= ESTOP_BUDGET_US,
        format!(
            "FF 00 -> duty 0 {:.0} / {:.0} us > 1 ms",
            a.estop_us, b.estop_us
        ),
    );
    println!(
        "| `FF 00` STOP → every duty 0 | ≤ 1 ms | {:.0} µs | {:.0} µs | {e_ok} |",
        a.estop_us, b.estop_us
    );
    println!(
        "| transactions measured | | {} | {} | |",
        a.transactions, b.transactions
    );
    let (ab, bb) = (&a.b2b, &b.b2b);
    isr_row(
        &mut check,
        "b2b-isr",
        "back to back: ",
        ab.isr_avg_worst,
        bb.isr_avg_worst,
    );
    stretch_row(
        &mut check,
        "b2b-stretch",
        "back to back: ",
        (ab.stretch_max, ab.stretch_status),
        (bb.stretch_max, bb.stretch_status),
    );
    let br_ok = check(
        "refused",
        ab.refused == 0 && bb.refused == 0,
        format!(
            "back to back: {} / {} transactions refused",
            ab.refused, bb.refused
        ),
    );
    println!(
        "| back to back: transactions refused (bursts of 8 writes and reads, {} phases) | none | {} of {} | {} of {} | {br_ok} |",
        B2B_TICK_PHASES + B2B_BATTERY_PHASES, ab.refused, ab.transactions, bb.refused, bb.transactions
    );
    let (af, bf) = (&a.fresh, &b.fresh);
    let fr_ok = check(
        "fresh",
        af.stale == 0 && bf.stale == 0,
        format!(
            "freshness: {} / {} reads stale (first: {}; {})",
            af.stale, bf.stale, af.first_stale, bf.first_stale
        ),
    );
    let fresh_cell = |f: &Fresh| {
        if f.stale == 0 {
            format!("always ({} of {})", f.reads, f.reads)
        } else {
            format!("stale in {} of {} ({})", f.stale, f.reads, f.first_stale)
        }
    };
    println!(
        "| a status read {FRESH_US} µs after a write's STOP reflects it ({FRESH_PHASES} phases around the motor tick and the battery pass) | always | {} | {} | {fr_ok} |",
        fresh_cell(af),
        fresh_cell(bf)
    );
    println!(
        "| core::fmt symbols linked | none | {} | | {} |",
        fmt_syms.len(),
        if fmt_syms.is_empty() {
            "ok"
        } else {
            "**linked**"
        }
    );
    if !fmt_syms.is_empty() {
        fails.push((
            "fmt",
            format!("core::fmt linked: {} symbols", fmt_syms.len()),
        ));
    }
    println!("\nISR = 4 (interrupt response) + vector entry .. RETI; stretch = TWINT set .. TWCR write + 4.");
    println!(
        "The longest stretches began with the CPU at pc 0x{:04x} / 0x{:04x} (`avr-addr2line -fCe FW.elf`).",
        a.stretch_pc, b.stretch_pc
    );
    println!(
        "Worst transaction (TWI status:cycles per interrupt): 100 kHz {}; 400 kHz {}.",
        a.worst_tx, b.worst_tx
    );
    println!(
        "Back to back: the longest stretches began at pc 0x{:04x} / 0x{:04x}; worst transaction 100 kHz {}; 400 kHz {}.",
        ab.stretch_pc, bb.stretch_pc, ab.worst_tx, bb.worst_tx
    );
    // AVR_BUDGET_ALLOW: budgets (flash, ram, isr, stretch, b2b-isr, b2b-stretch, refused,
    // fresh, estop, device, fmt; comma-separated) that
    // may be exceeded without failing, for a budget still being worked on; every other one
    // fails the report.
    let allow = std::env::var("AVR_BUDGET_ALLOW").unwrap_or_default();
    let allowed = |k: &str| allow.split(',').any(|a| a.trim() == k);
    if fails.is_empty() {
        println!("\nall budgets met");
    } else {
        println!("\nover budget:");
        for (k, f) in &fails {
            let note = if allowed(k) {
                " (allowed: AVR_BUDGET_ALLOW)"
            } else {
                ""
            };
            println!("- {f}{note}");
        }
        if fails.iter().any(|(k, _)| !allowed(k)) {
            std::process::exit(1);
        }
    }
}
