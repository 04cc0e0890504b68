//! The script runner every player shares: a [`Bench`] is a board a script plays on (its
//! primitives only: run, write, read, write-then-read, the outputs line, the battery reading,
//! the host-only settings it may lack), and [`Player`] plays parsed [`Cmd`]s on one, writing
//! what each line prints; [`play`] plays a whole script.
//!
//! Everything a line means apart from the board is here: labels are echoed, the master's PEC
//! ([`PecMode`]) frames the writes and lengthens the reads, a read prints `< …` and, with PEC
//! on, its verdict, a transaction the bus did not complete prints `# bus error: …`, and a
//! host-only setting the board does not have prints `# skipped (host only): …`. The host model
//! (`run::Sim`, with the `ext` feature), the simavr harness's firmware and the RP2040
//! emulation (through [`crate::plan`]) are benches.

use std::fmt;
use std::io::{self, Write};

use hull_controller::wire::response::Gps;

use crate::script::{Cmd, PecMode};

/// A transaction the bus did not complete: its line prints `# bus error: ` and this.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusError {
    /// The target did not acknowledge its address (`None`) or the written byte at this
    /// 0-based index: `NACK (address)`, `NACK (byte 2)`.
    Nack(Option<usize>),
    /// Any other failure, in the board's own words.
    Other(String),
}

impl fmt::Display for BusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BusError::Nack(None) => write!(f, "NACK (address)"),
            BusError::Nack(Some(i)) => write!(f, "NACK (byte {i})"),
            BusError::Other(what) => f.write_str(what),
        }
    }
}

/// A board a script plays on: the primitives [`Player`] needs. An `Err` of the outer
/// `io::Result` stops the script (the board itself failed); a [`BusError`] is one
/// transaction's outcome, printed at its line.
///
/// Each timed primitive (`run_ms`, the transactions, `outputs`) powers the board on first if it
/// is not yet on; the settings do not.
pub trait Bench {
    /// `run_ms N`: moves script time on by `ms`.
    fn run_ms(&mut self, ms: u32) -> io::Result<()>;

    /// One write transaction of exactly these bytes (no bytes: an address-only probe).
    fn write(&mut self, bytes: &[u8]) -> io::Result<Result<(), BusError>>;

    /// One read transaction of `n` bytes.
    fn read(&mut self, n: usize) -> io::Result<Result<Vec<u8>, BusError>>;

    /// Writes `bytes`, repeated START, reads `n` bytes, STOP.
    fn write_read(&mut self, bytes: &[u8], n: usize) -> io::Result<Result<Vec<u8>, BusError>>;

    /// How many bytes of the response (and its PEC) the last read left unread, when the board
    /// can tell: a PEC check after a short read then says it checked nothing. Default 0.
    fn read_short(&self) -> usize {
        0
    }

    /// The `outputs` line (`outputs left=S right=S …`).
    fn outputs(&mut self) -> io::Result<String>;

    /// `set battery_raw N`: the host's 10-bit battery reading from now on.
    fn battery_raw(&mut self, raw: u16) -> io::Result<()>;

    /// `set clock_ms N`; `Ok(false)`: the board cannot set its clock (the default).
    fn clock_ms(&mut self, _ms: u32) -> io::Result<bool> {
        Ok(false)
    }

    /// `set position X Y`; `Ok(false)`: the board has no position source (the default).
    fn position(&mut self, _x: i16, _y: i16) -> io::Result<bool> {
        Ok(false)
    }

    /// `set gps …`; `Ok(false)`: the board has no GPS receiver (the default).
    fn gps(&mut self, _gps: &Gps) -> io::Result<bool> {
        Ok(false)
    }

    /// [`play`] is at script line `line` (1-based): the primitives that follow are its own.
    fn line(&mut self, _line: usize) {}
}

/// The runner's own state between lines: the master's PEC. Plays one line at a time
/// ([`Player::exec`]); [`play`] plays a whole script.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Player {
    pec: PecMode,
}

impl Player {
    /// The master's PEC, as the last `pec` line set it (off at the start).
    pub fn pec(&self) -> PecMode {
        self.pec
    }

    /// Plays one line on `bench`, writing what it prints to `out`.
    pub fn exec<B: Bench + ?Sized>(
        &mut self,
        bench: &mut B,
        cmd: &Cmd,
        out: &mut dyn Write,
    ) -> io::Result<()> {
        let pec = self.pec;
        match cmd {
            Cmd::Echo(text) => writeln!(out, "{text}")?,
            Cmd::RunMs(ms) => bench.run_ms(*ms)?,
            Cmd::Write(bytes) => {
                if let Err(e) = bench.write(&pec.frame(bytes))? {
                    writeln!(out, "# bus error: {e}")?;
                }
            }
            Cmd::Read(n) => {
                let got = bench.read(pec.read_len(*n))?;
                writeln!(out, "{}", reply(bench, pec, None, got))?;
            }
            Cmd::WriteRead(bytes, n) => {
                let written = pec.frame(bytes);
                let got = bench.write_read(&written, pec.read_len(*n))?;
                writeln!(out, "{}", reply(bench, pec, Some(&written), got))?;
            }
            Cmd::Outputs => {
                let line = bench.outputs()?;
                writeln!(out, "{line}")?;
            }
            Cmd::BatteryRaw(raw) => bench.battery_raw(*raw)?,
            Cmd::ClockMs(ms) => {
                if !bench.clock_ms(*ms)? {
                    skipped(out, format_args!("set clock_ms {ms}"))?;
                }
            }
            Cmd::Position(x, y) => {
                if !bench.position(*x, *y)? {
                    skipped(out, format_args!("set position {x} {y}"))?;
                }
            }
            Cmd::Gps(g) => {
                if !bench.gps(g)? {
                    skipped(
                        out,
                        format_args!(
                            "set gps {} {} {} {} {}",
                            g.lat_centideg,
                            g.lon_centideg,
                            g.alt_m,
                            u8::from(g.fix),
                            g.satellites
                        ),
                    )?;
                }
            }
            Cmd::Pec(on) => self.pec = PecMode { on: *on },
        }
        Ok(())
    }
}

/// What a read line prints: its bytes and PEC verdict, or the bus error.
fn reply<B: Bench + ?Sized>(
    bench: &B,
    pec: PecMode,
    written: Option<&[u8]>,
    got: Result<Vec<u8>, BusError>,
) -> String {
    match got {
        Ok(bytes) => pec.reply_after(written, &bytes, bench.read_short()),
        Err(e) => format!("# bus error: {e}"),
    }
}

fn skipped(out: &mut dyn Write, line: fmt::Arguments<'_>) -> io::Result<()> {
    writeln!(out, "# skipped (host only): {line}")
}

/// Plays every line of a parsed script on `bench` from a fresh [`Player`], writing to `out`;
/// returns the player as the script left it. The first error stops it.
pub fn play<B: Bench + ?Sized>(
    bench: &mut B,
    cmds: &[(usize, Cmd)],
    out: &mut dyn Write,
) -> io::Result<Player> {
    let mut player = Player::default();
    for (line, cmd) in cmds {
        bench.line(*line);
        player.exec(bench, cmd, out)?;
    }
    Ok(player)
}
