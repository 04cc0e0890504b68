//! Plays a virtual-hull script (`examples/scripts/*.hull`) against the emulated firmware and
//! prints what the host interpreter prints, so the two outputs can be compared byte for byte.
//!
//! The parser is the host's own (`examples/virtual_hull/script.rs`, included by path), so both
//! read the same language.
//!
//! # Time
//!
//! Script time `t` (ms since power-on) is the firmware's own clock: millisecond `t` begins at
//! the Timer1 count where the firmware's clock reads `t`. The host model runs `tick(t)` and then
//! every bus transaction of that millisecond at the instant `t`. Here the runner waits after the
//! start of millisecond `t` until the main loop has completed a pass (so `tick(t)` ran), then
//! runs each transaction, and after each one waits for another complete pass (so the frame was
//! handled and a new snapshot installed), like a master leaving the bus idle between calls.
//! All of one millisecond's lines must fit in that millisecond: at 400 kHz about five short
//! transactions do; a line that spills over is still run, a little later than on the host.
//!
//! # Lines the firmware cannot emulate
//!
//! `set position`, `set gps` and `set clock_ms` have no counterpart on the Nano (no position
//! source, no GPS receiver, a clock that starts at 0). They print
//! `# skipped (host only): …`; a script that uses them is host-only and not compared.

use crate::avr::I2cError;
use crate::hull::Hull;
use std::io::{self, Write};

#[path = "../../virtual_hull/script.rs"]
#[allow(dead_code)]
pub mod host;
#[path = "../../virtual_hull/sim.rs"]
#[allow(dead_code)]
pub mod sim;

pub use host::{format_read, parse, Cmd, ScriptError};

/// True when every line of `cmds` can be emulated (no `set position`, `set gps`, `set clock_ms`).
pub fn emulatable(cmds: &[(usize, Cmd)]) -> bool {
    cmds.iter()
        .all(|(_, c)| !matches!(c, Cmd::Position(..) | Cmd::Gps(_) | Cmd::ClockMs(_)))
}

/// The script runner's state over one firmware.
pub struct Runner<'a> {
    /// The firmware.
    pub hull: &'a mut Hull,
    /// Script time in ms.
    pub t: u64,
    settled_for: Option<u64>,
    /// The master's PEC, as `pec on` / `pec off` set it (the host's own rules).
    pec: host::PecMode,
}

fn io_err(e: I2cError) -> io::Error {
    io::Error::other(format!("{e:?}"))
}

impl<'a> Runner<'a> {
    /// A runner at t = 0 (the firmware not yet booted).
    pub fn new(hull: &'a mut Hull) -> Runner<'a> {
        Runner { hull, t: 0, settled_for: None, pec: host::PecMode::default() }
    }

    /// Runs to millisecond `t` and until the main loop completed a pass in it.
    fn reach(&mut self) -> Result<(), I2cError> {
        if self.hull.avr.timer1_start().is_none() {
            self.hull.boot()?;
        }
        if self.settled_for == Some(self.t) {
            return Ok(());
        }
        let at = self.hull.ms_cycle(self.t);
        self.hull.avr.run_until(at)?;
        self.hull.settle(2)?;
        self.settled_for = Some(self.t);
        Ok(())
    }

    /// Runs one command, writing what it prints to `out`.
    pub fn exec(&mut self, cmd: &Cmd, out: &mut dyn Write) -> io::Result<()> {
        let pec = self.pec;
        let h = |w: Option<&[u8]>, r: Result<Vec<u8>, I2cError>| match r {
            Ok(bytes) => pec.reply(w, &bytes),
            Err(e) => format!("# bus error: {e:?}"),
        };
        match cmd {
            Cmd::Echo(text) => writeln!(out, "{text}")?,
            Cmd::RunMs(n) => {
                self.t += *n as u64;
                self.reach().map_err(io_err)?;
            }
            Cmd::Write(bytes) => {
                self.reach().map_err(io_err)?;
                if let Err(e) = self.hull.write(&pec.frame(bytes)) {
                    writeln!(out, "# bus error: {e:?}")?;
                }
                self.hull.settle(2).map_err(io_err)?;
            }
            Cmd::Read(n) => {
                self.reach().map_err(io_err)?;
                let r = self.hull.read(pec.read_len(*n));
                writeln!(out, "{}", h(None, r))?;
                self.hull.settle(2).map_err(io_err)?;
            }
            Cmd::WriteRead(bytes, n) => {
                self.reach().map_err(io_err)?;
                let w = pec.frame(bytes);
                let r = self.hull.write_read(&w, pec.read_len(*n));
                writeln!(out, "{}", h(Some(&w), r))?;
                self.hull.settle(2).map_err(io_err)?;
            }
            Cmd::BatteryRaw(n) => self.hull.set_battery_raw(*n),
            Cmd::Outputs => {
                self.reach().map_err(io_err)?;
                writeln!(out, "{}", self.hull.outputs().line())?;
            }
            Cmd::Position(x, y) => writeln!(out, "# skipped (host only): set position {x} {y}")?,
            Cmd::Gps(g) => writeln!(
                out,
                "# skipped (host only): set gps {} {} {} {} {}",
                g.lat_centideg,
                g.lon_centideg,
                g.alt_m,
                u8::from(g.fix),
                g.satellites
            )?,
            Cmd::ClockMs(ms) => writeln!(out, "# skipped (host only): set clock_ms {ms}")?,
            Cmd::Pec(on) => self.pec = host::PecMode { on: *on },
        }
        Ok(())
    }

    /// Runs every command.
    pub fn run(&mut self, cmds: &[(usize, Cmd)], out: &mut dyn Write) -> io::Result<()> {
        for (_, c) in cmds {
            self.exec(c, out)?;
        }
        Ok(())
    }
}
