//! # The virtual hull: the hull controller on the host, with no hardware
//!
//! Runs `hull_controller::Hull` on simulated hardware (`hull_sim::SimBoard`, the simulation
//! crate's board: motor duties and output levels recorded, battery ADC, position and GPS
//! settable, watchdog feeds counted) and a simulated millisecond clock (`hull_sim::run`), and
//! plays a bus script: the bytes a master (the Raspberry Pi) would put on the I2C bus, and what
//! it would read back.
//!
//! ```text
//! cargo run --example virtual_hull -- examples/scripts/spec_python.hull
//! cargo run --example virtual_hull -- examples/scripts/spec_arduino.hull | diff - examples/scripts/spec_arduino.expected
//! ```
//!
//! (`-` reads the script from stdin.) No wiring: everything is simulated.
//! `--plot FILE.svg` also draws the run over script time: each motor's signed duty, each
//! switched output, the battery reading, E-stop and the ERROR bit, one row each (hand-written
//! SVG, viewable in any browser):
//!
//! ```text
//! cargo run --example virtual_hull -- --plot spec_arduino.svg examples/scripts/spec_arduino.hull
//! ```
//!
//! Shipped scripts, each commented with the answers docs/protocol.md implies and paired with a
//! hand-written `.expected` file that `tests/virtual_hull.rs` compares against:
//! `spec_python.hull` (spec §7.1), `spec_arduino.hull` (spec §7.2, ramp and mix),
//! `estop.hull`, `voltage_fault.hull`, `blink.hull`, `errors.hull` (rejected frames, the
//! ERROR bit, PEC) and `clock_wrap.hull` (every deadline across the `u32` wrap); one per
//! extension (docs/protocol.md §6): `ext_pec.hull` (PEC on writes and reads, PEC mandatory),
//! `ext_params16.hull` (0x22, 0x23, 0x12, 0x13), `ext_gps.hull` (0xE4), `ext_telemetry.hull`
//! (0x50, 0xE5), `ext_diagnostics.hull` (0xF1, 0xF2, 0xF3), `ext_link_loss.hull` (0x61) and
//! `ext_arming.hull` (0x62, 0x33).
//!
//! ## Script language
//!
//! One command per line; `#` starts a comment (also after a command); bytes in hex without
//! `0x` (one or two digits), counts and numbers in decimal.
//!
//! | line | meaning |
//! |---|---|
//! | `run_ms N` | advance the clock by N ms (at most 3600000, one hour, a line), calling `hull.tick(now)` every 1 ms |
//! | `w B0 B1 …` | one write transaction: START, address+W, the bytes, STOP; `w` alone is an address-only probe |
//! | `r N` | one read transaction of N bytes (1–255); prints `< b0 b1 …` |
//! | `wr B0 … N` | write the bytes, repeated START, read N bytes, STOP; prints like `r` |
//! | `set battery_raw N` | the battery ADC reads N (0–1023) from now on |
//! | `set position X Y` | the position source reports X, Y (i16) |
//! | `set gps LAT LON ALT FIX SATS` | the GPS reports these in 0xE3's units: i16 0.01°, i16 0.01°, i16 m, fix 0–2, satellites |
//! | `set clock_ms N` | set the simulated clock, e.g. just before the `u32` wrap |
//! | `outputs` | prints `outputs left=S right=S rotate=S elevate=S laser=B ir=B cannon=B front=B rear=B relay=B` |
//! | `pec on` / `pec off` | the master's SMBus PEC (docs/protocol.md §5) from then on, off at the start: each `w` / `wr` write part gets its PEC byte appended, CRC(address+W, its bytes); each `r N` / `wr … N` reads N + 1 bytes, prints `< …` with the N, then `# pec ok` or `# pec BAD (expected xx, got yy)`, or `# pec not checked (…)` when N is shorter than the response (the byte after the N is more of the response, not its PEC) |
//! | `## text` | prints the line as it is (labels in expected-output files) |
//!
//! In `outputs`, S is the signed PWM duty (−255…255) the board was last driven at and B the
//! level (0/1) of each switched output now. Reads print two lowercase hex digits a byte,
//! separated by single spaces.
//!
//! With `pec on`, the PEC a read must end with is CRC(address+R, the N bytes) for `r`, and
//! CRC(address+W, the bytes written, address+R, the N bytes) for `wr`, the bytes written
//! being those on the bus, their own PEC byte included (CRC-8/SMBUS, computed bit by bit in
//! `hull_sim::script`, independently of the crate's PEC). An address-only `w` stays
//! address-only. Mind what the appended byte makes of a frame: `w E4` sends `[E4, pec]`,
//! which the controller cannot tell from `[query, x]` and so does not check (`w E4 00` sends
//! a checked `[E4, 00, pec]`), and the read pointer `w 00` / `wr 00 N` becomes `[00, pec]`, a
//! wrong length: use `pec off` for it. A read longer than its response is not caught: past
//! the PEC come 0x00 bytes, and CRC-8/SMBUS over bytes and their own PEC is 0, which 0x00
//! keeps. `pec` lines are the master's: they do not power the hull on.
//!
//! ## Simulated time and the board's defaults
//!
//! The clock starts at 0 ms. The hull powers on at the first line that is not a `set` (or a
//! comment, a label or a `pec` line): it runs `tick(now)` once there, which takes the first battery sample, so a
//! script that starts with a bus command sees the hull at 0 ms just after power-on. `set`
//! lines before that configure the board before power-on: `set clock_ms` first makes the hull
//! power on at that time, `set battery_raw` first changes the first sample. Later, `set
//! clock_ms` makes the hull see a jump of its clock: forward, a main loop stalled that long
//! (from 500 ms on, the watchdog supervisor withholds every further feed, as it would before
//! a hardware watchdog reset); by 2³¹ ms or more, time going back.
//!
//! The battery ADC reads 443 by default: 443 / 1023 × 5 V × (100 kΩ + 22 kΩ) / 22 kΩ =
//! 12.01 V with the spec's divider (§6.2), a healthy battery at the nominal 12.0 V of the
//! battery compensation. There is no position source (0xE1 reports 0, 0) and no GPS receiver
//! (0xE3: no fix) until a `set` gives one; the controller reads both sources at every tick.
//!
//! ## Output and exit status
//!
//! Stdout holds only `< …` lines, `outputs …` lines and `#` lines (labels and `# pec …`), so a run can be diffed
//! against an expected-output file (see `examples/scripts/*.expected`). Stderr gets a note for
//! every frame the controller rejected, at its line (`# line 7 (w 99 01): rejected: unknown
//! code 0x99 (error 1)`; the error number is the one 0xEF reports as its last error), and a
//! summary at the end. The whole script is checked before it runs: a bad line is reported on
//! stderr with its line number, and the exit status is 2 (also for bad usage); 1 if the script
//! cannot be read. `--help` prints the usage.

use hull_sim::plot::plot_svg;
use hull_sim::run::{run_with, Sim};
use std::io::{self, BufWriter, Read, Write};
use std::process::ExitCode;

const USAGE: &str = "\
usage: virtual_hull [--plot FILE.svg] SCRIPT
       play a bus script (`-`: stdin) on the simulated hull controller; --plot draws the run
       over time (motors, outputs, battery, E-stop, ERROR bit) as an SVG picture

Each line of SCRIPT is one bus transaction or simulation step (`w B..`, `r N`, `wr B.. N`,
`run_ms N`, `set battery_raw|position|gps|clock_ms ..`, `outputs`, `pec on|off`, `## label`);
`#` starts a comment. Stdout: the bytes read back (`< ..`), `outputs ..` lines and labels, to
diff against an expected-output file. Stderr: the frames the controller rejected, by line, and
a summary. Exit status: 0 done, 1 the script cannot be read, 2 a bad line or bad usage.
The script language: `cargo doc --example virtual_hull` or examples/virtual_hull.rs.";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if matches!(args.as_slice(), [a] if a == "--help" || a == "-h") {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let (plot, path) = match args.as_slice() {
        [path] => (None, path),
        [flag, file, path] if flag == "--plot" => (Some(file), path),
        _ => {
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    let text = if path == "-" {
        let mut s = String::new();
        io::stdin().read_to_string(&mut s).map(|_| s)
    } else {
        std::fs::read_to_string(path)
    };
    let text = match text {
        Ok(t) => t,
        Err(e) => {
            eprintln!("virtual_hull: cannot read {path}: {e}");
            return ExitCode::from(1);
        }
    };
    let stdout = io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let mut sim = Sim::new();
    if plot.is_some() {
        sim.record();
    }
    let result = run_with(sim, &text, &mut out, &mut io::stderr());
    let flushed = out.flush();
    match result {
        Ok(sim) => {
            if let Err(e) = flushed {
                eprintln!("virtual_hull: cannot write output: {e}");
                return ExitCode::from(1);
            }
            if let Some(file) = plot {
                let title = format!("virtual_hull {path}");
                if let Err(e) =
                    std::fs::write(file, plot_svg(&title, sim.samples(), sim.elapsed_ms()))
                {
                    eprintln!("virtual_hull: cannot write {file}: {e}");
                    return ExitCode::from(1);
                }
            }
            let c = sim.hull().controller().counters();
            eprintln!(
                "# virtual_hull: {path}: done at t={} ms; {} frames obeyed, rejected {:?} \
                 (unknown, length, range, PEC); watchdog fed {} times; {} battery samples",
                sim.now(),
                c.frames,
                c.rejected,
                sim.board().feeds,
                sim.board().samples,
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("virtual_hull: {path}: {e}");
            ExitCode::from(2)
        }
    }
}
