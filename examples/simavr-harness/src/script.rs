//! Plays a virtual-hull script (`examples/scripts/*.hull`) against the emulated firmware and
//! prints what the host interpreter prints, so the two outputs can be compared byte for byte.
//!
//! The parser and the runner are the host's own (`hull_sim::script` and `hull_sim::play`, the
//! simulation crate), so both read the same language and print it the same way: [`Runner`]
//! is only the board's part, a `hull_sim::play::Bench`.
//!
//! # Time
//!
//! Script time `t` (ms since power-on) is the firmware's own clock: millisecond `t` begins at
//! the Timer1 count where the firmware's clock reads `t`. The host model runs `tick(t)` and then
//! every bus transaction of that millisecond at the instant `t`, in no time. Here the runner
//! runs to the start of millisecond `t`, then *holds the firmware's clock*
//! ([`crate::avr::Avr::hold_clock`]: Timer1 stands still, the CPU and the bus run on) and waits
//! until the main loop has completed a pass (so `tick(t)` ran); each line of that millisecond
//! then runs with the clock held: its transaction, and another complete pass of the main loop
//! (the frame handled, a new snapshot installed), like a master leaving the bus idle between
//! calls. The clock is let go at the end of each line and held again by the next one with no
//! cycle in between: it runs only when `run_ms` moves script time on. So the firmware sees
//! every line of millisecond `t` at its own millisecond `t`, however long the bus takes, as the
//! host model does. The power-on is held the same way: the firmware's clock stands at 0 from
//! the moment it starts until the main loop's first passes are done (the host's power-on takes
//! no time either). The hold is the runner's alone; the other tests run in real time.
//!
//! A line whose work is still not done before the firmware's clock reaches `t + 1` (which the
//! hold should make impossible) is recorded in [`Runner::late`]: the firmware saw it later than
//! the host model does.
//!
//! # Lines the firmware cannot emulate
//!
//! `set position`, `set gps` and `set clock_ms` have no counterpart on the Nano (no position
//! source, no GPS receiver, a clock that starts at 0). They print
//! `# skipped (host only): …`; a script that uses them is host-only and not compared.

use crate::avr::I2cError;
use crate::hull::Hull;
use hull_sim::play::{play, Bench, BusError};
use std::io::{self, Write};

/// The host's script language (`hull_sim::script`), for the master's PEC rules.
pub use hull_sim::script as host;

pub use hull_sim::script::{format_read, parse, Cmd, ScriptError};

/// True when every line of `cmds` can be emulated (no `set position`, `set gps`, `set clock_ms`).
pub fn emulatable(cmds: &[(usize, Cmd)]) -> bool {
    cmds.iter()
        .all(|(_, c)| !matches!(c, Cmd::Position(..) | Cmd::Gps(_) | Cmd::ClockMs(_)))
}

/// A line whose work did not fit in its millisecond: the firmware saw it later than the host
/// model does, so its output may differ. With the firmware's clock held during each line's work
/// (see the module's doc) this means the hold failed.
#[derive(Debug, Clone, PartialEq)]
pub struct Late {
    /// 1-based script line.
    pub line: usize,
    /// Script time of the line, ms.
    pub t: u64,
    /// Firmware time when the line's work was done (ms, fractional).
    pub done_ms: f64,
}

impl std::fmt::Display for Late {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "line {}: script time {} ms, done at {:.2} ms",
            self.line, self.t, self.done_ms
        )
    }
}

/// The script runner's state over one firmware.
pub struct Runner<'a> {
    /// The firmware.
    pub hull: &'a mut Hull,
    /// Script time in ms.
    pub t: u64,
    settled_for: Option<u64>,
    /// Lines that did not fit in their millisecond (see [`Late`]).
    pub late: Vec<Late>,
    line: usize,
}

fn io_err(e: I2cError) -> io::Error {
    io::Error::other(format!("{e:?}"))
}

impl<'a> Runner<'a> {
    /// A runner at t = 0 (the firmware not yet booted).
    pub fn new(hull: &'a mut Hull) -> Runner<'a> {
        Runner {
            hull,
            t: 0,
            settled_for: None,
            late: Vec::new(),
            line: 0,
        }
    }

    /// Runs to millisecond `t` and until the main loop completed a pass in it, and leaves the
    /// firmware's clock held there (see the module's doc). The first call boots the firmware,
    /// its clock held from the moment it starts: the host's power-on takes no time either.
    fn reach(&mut self) -> Result<(), I2cError> {
        if self.hull.avr.timer1_start().is_none() {
            self.hull.boot()?;
            self.hull.avr.hold_clock();
            self.hull.settle(2)?;
            self.settled_for = Some(0);
        }
        if self.settled_for == Some(self.t) {
            self.hull.avr.hold_clock();
            return Ok(());
        }
        self.hull.avr.release_clock();
        let at = self.hull.ms_cycle(self.t);
        self.hull.avr.run_until(at)?;
        self.hull.avr.hold_clock();
        self.hull.settle(2)?;
        self.settled_for = Some(self.t);
        Ok(())
    }

    /// Firmware time in ms (fractional), on the firmware's own clock.
    fn fw_ms(&self) -> f64 {
        self.hull.clock_cycles() as f64 / 16_000.0
    }

    /// Records the current line as late unless its work finished before millisecond `t + 1`
    /// began on the firmware's clock (then the firmware saw it at `t`, as the host does).
    fn check_fits(&mut self) {
        if self.hull.avr.cycles() > self.hull.ms_cycle(self.t + 1) {
            self.late.push(Late {
                line: self.line,
                t: self.t,
                done_ms: self.fw_ms(),
            });
        }
    }

    /// Runs a timed primitive (`f` reaches the line's millisecond itself): the firmware's clock
    /// runs again after it (no cycles pass before the next line holds it), and the line is
    /// recorded as late if its work did not fit in its millisecond.
    fn timed<T>(&mut self, f: impl FnOnce(&mut Self) -> Result<T, I2cError>) -> io::Result<T> {
        let r = f(self);
        self.hull.avr.release_clock();
        let r = r.map_err(io_err)?;
        self.check_fits();
        Ok(r)
    }

    /// One transaction at the line's millisecond, then two main-loop passes.
    fn transaction<T>(
        &mut self,
        f: impl FnOnce(&mut Hull) -> Result<T, I2cError>,
    ) -> io::Result<Result<T, BusError>> {
        self.timed(|s| {
            s.reach()?;
            let r = f(s.hull).map_err(|e| BusError::Other(format!("{e:?}")));
            s.hull.settle(2)?;
            Ok(r)
        })
    }

    /// Plays every command with the shared runner (`hull_sim::play`).
    pub fn run(&mut self, cmds: &[(usize, Cmd)], out: &mut dyn Write) -> io::Result<()> {
        play(self, cmds, out).map(drop)
    }
}

/// The firmware as a script's board. A bus error prints as the master names it (`AddrNack`,
/// `DataNack(1)`, …). The board has no position source, GPS receiver or settable clock: those
/// lines print `# skipped (host only): …`.
impl Bench for Runner<'_> {
    fn run_ms(&mut self, ms: u32) -> io::Result<()> {
        self.t += u64::from(ms);
        self.timed(Self::reach)
    }

    fn write(&mut self, bytes: &[u8]) -> io::Result<Result<(), BusError>> {
        self.transaction(|h| h.write(bytes))
    }

    fn read(&mut self, n: usize) -> io::Result<Result<Vec<u8>, BusError>> {
        self.transaction(|h| h.read(n))
    }

    fn write_read(&mut self, bytes: &[u8], n: usize) -> io::Result<Result<Vec<u8>, BusError>> {
        self.transaction(|h| h.write_read(bytes, n))
    }

    fn outputs(&mut self) -> io::Result<String> {
        self.timed(|s| {
            s.reach()?;
            Ok(s.hull.outputs().line())
        })
    }

    fn battery_raw(&mut self, raw: u16) -> io::Result<()> {
        self.hull.set_battery_raw(raw);
        Ok(())
    }

    fn line(&mut self, line: usize) {
        self.line = line;
    }
}
