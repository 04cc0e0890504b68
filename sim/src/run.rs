//! The host model: [`Sim`], the hull on a [`SimBoard`] with a simulated millisecond clock, is a
//! [`Bench`] the shared runner ([`crate::play`]) plays parsed [`Cmd`]s on; [`run`],
//! [`run_noting`] and [`run_with`] parse and play a whole script. It needs the controller's
//! `ext` feature (the rejection notes read its counters).

use std::io::{self, Write};

use hull_controller::hw::ResetCause;
use hull_controller::target::{BusEvent, Direction};
use hull_controller::wire::response::{Gps, Position};
use hull_controller::{Config, Hull, Instant};

use crate::board::SimBoard;
use crate::play::{Bench, BusError, Player};
use crate::plot::Sample;
use crate::script::{parse, Cmd, PecMode, ScriptError};

/// The hull on simulated hardware with a simulated clock.
///
/// The hull powers on (its first `tick`, which takes the first battery sample) at the first
/// command that is not a `set`, a `pec` or a label, at the clock then: 0 unless `set
/// clock_ms` came first.
#[derive(Debug)]
pub struct Sim {
    hull: Hull<SimBoard>,
    now: u32,
    booted: bool,
    /// The shared runner's state (the master's PEC).
    player: Player,
    /// Frames the controller rejected since the last [`Sim::take_rejections`].
    rejections: Vec<String>,
    /// Bytes of the last read's response and PEC that it did not read.
    short: usize,
    /// Script time since the start, in ms.
    elapsed: u64,
    /// The recorded samples, when recording (see [`Sim::record`]).
    samples: Option<Vec<Sample>>,
}

impl Default for Sim {
    fn default() -> Self {
        Sim::new()
    }
}

impl Sim {
    /// A hull with the default configuration on a fresh [`SimBoard`], not yet powered on.
    pub fn new() -> Sim {
        Sim::with_board(SimBoard::new())
    }

    /// A hull on this board, not yet powered on.
    pub fn with_board(board: SimBoard) -> Sim {
        let hull = Hull::new(Config::DEFAULT, ResetCause::PowerOn, board)
            .expect("the default configuration is valid");
        Sim {
            hull,
            now: 0,
            booted: false,
            player: Player::default(),
            rejections: Vec::new(),
            short: 0,
            elapsed: 0,
            samples: None,
        }
    }

    /// The simulated clock in ms (wrapping).
    pub fn now(&self) -> u32 {
        self.now
    }

    /// The master's PEC, as the last `pec` line set it.
    pub fn pec(&self) -> PecMode {
        self.player.pec()
    }

    /// True once the hull has powered on.
    pub fn booted(&self) -> bool {
        self.booted
    }

    /// The hull.
    pub fn hull(&self) -> &Hull<SimBoard> {
        &self.hull
    }

    /// The simulated board.
    pub fn board(&self) -> &SimBoard {
        self.hull.hw()
    }

    /// The simulated board, to change its inputs.
    pub fn board_mut(&mut self) -> &mut SimBoard {
        self.hull.hw_mut()
    }

    fn instant(&self) -> Instant {
        Instant::from_millis(self.now)
    }

    /// Powers the hull on now (its first tick), unless it already is.
    pub fn boot(&mut self) {
        if !self.booted {
            self.booted = true;
            self.hull.tick(self.instant());
            self.sample();
        }
    }

    /// Sets the clock. After power-on the hull sees a jump: forward, a stall of the main
    /// loop; by 2³¹ ms or more, time going back (deadlines compare wrapping).
    pub fn set_clock(&mut self, ms: u32) {
        self.now = ms;
    }

    /// Advances the clock by `ms`, one tick per millisecond.
    pub fn run_ms(&mut self, ms: u32) {
        self.boot();
        for _ in 0..ms {
            self.now = self.now.wrapping_add(1);
            self.elapsed += 1;
            self.hull.tick(self.instant());
            self.sample();
        }
    }

    /// Starts recording a [`Sample`] whenever the state changes (after every tick and every
    /// command), from the state now (or from power-on, if the hull is not on yet).
    pub fn record(&mut self) {
        self.samples = Some(Vec::new());
        self.sample();
    }

    /// Script time since the start in ms: the sum of the `run_ms` so far.
    pub fn elapsed_ms(&self) -> u64 {
        self.elapsed
    }

    /// The samples recorded since [`Sim::record`]: the first, then one at each change.
    pub fn samples(&self) -> &[Sample] {
        self.samples.as_deref().unwrap_or(&[])
    }

    /// Records the state now if recording and it changed since the last sample.
    pub fn sample(&mut self) {
        let Some(samples) = &self.samples else {
            return;
        };
        if !self.booted {
            // Before power-on there is nothing to draw.
            return;
        }
        let board = self.hull.hw();
        let c = self.hull.controller();
        let s = Sample {
            t: self.elapsed,
            duty: board.duty,
            levels: board.levels,
            battery_cv: c.battery().centivolts,
            estop: c.estopped(),
            error: c
                .status()
                .contains(hull_controller::wire::Status::ERROR_STATE),
        };
        let changed = !matches!(samples.last(), Some(l) if Sample { t: s.t, ..*l } == s);
        if changed {
            if let Some(v) = self.samples.as_mut() {
                v.push(s);
            }
        }
    }

    fn bus(&mut self, event: BusEvent) -> Option<u8> {
        let now = self.instant();
        self.hull.bus(now, event)
    }

    /// What the controller said of the frames it rejected since the last call, one line
    /// each: `rejected: unknown code 0x99 (error 1)`, `rejected: wrong length for 0x20 (error
    /// 2)`, `rejected: data out of range for 0x20 (error 3)`, `rejected: PEC mismatch on 0x20
    /// (error 4)`; the error number is the code 0xEF reports as its last error.
    pub fn take_rejections(&mut self) -> Vec<String> {
        std::mem::take(&mut self.rejections)
    }

    /// Bytes of the last read's response (and, with `ext`, its PEC byte) that it did not read:
    /// 0 when it read them all.
    pub fn last_read_short(&self) -> usize {
        self.short
    }

    fn rejected(&self) -> [u16; 4] {
        self.hull.controller().counters().rejected
    }

    /// Notes every rejection counted since `before`, for a frame starting with `code`.
    fn note_rejections(&mut self, before: [u16; 4], code: Option<u8>) {
        let after = self.rejected();
        let code = code.map_or("(none)".to_string(), |c| format!("{c:#04x}"));
        for (i, (a, b)) in after.iter().zip(before).enumerate() {
            for _ in 0..a.wrapping_sub(b) {
                let what = match i {
                    0 => format!("unknown code {code}"),
                    1 => format!("wrong length for {code}"),
                    2 => format!("data out of range for {code}"),
                    _ => format!("PEC mismatch on {code}"),
                };
                self.rejections
                    .push(format!("rejected: {what} (error {})", i + 1));
            }
        }
    }

    /// One write transaction.
    pub fn write(&mut self, bytes: &[u8]) {
        self.boot();
        let before = self.rejected();
        self.bus(BusEvent::Start(Direction::Write));
        for &b in bytes {
            self.bus(BusEvent::Write(b));
        }
        self.bus(BusEvent::Stop);
        self.note_rejections(before, bytes.first().copied());
    }

    fn read_bytes(&mut self, n: usize) -> Vec<u8> {
        self.bus(BusEvent::Start(Direction::Read));
        let out = (0..n)
            .map(|_| self.bus(BusEvent::Read).unwrap_or(0))
            .collect();
        self.short = self.hull.target().read_remaining();
        self.bus(BusEvent::Stop);
        out
    }

    /// One read transaction of `n` bytes.
    pub fn read(&mut self, n: usize) -> Vec<u8> {
        self.boot();
        self.read_bytes(n)
    }

    /// Write, repeated START, read `n` bytes, STOP.
    pub fn write_read(&mut self, bytes: &[u8], n: usize) -> Vec<u8> {
        self.boot();
        let before = self.rejected();
        self.bus(BusEvent::Start(Direction::Write));
        for &b in bytes {
            self.bus(BusEvent::Write(b));
        }
        let out = self.read_bytes(n);
        self.note_rejections(before, bytes.first().copied());
        out
    }

    /// Runs one command with the shared runner ([`Player::exec`]), printing what it prints to
    /// `out`.
    pub fn exec(&mut self, cmd: &Cmd, out: &mut dyn Write) -> io::Result<()> {
        let mut player = self.player;
        let done = player.exec(self, cmd, out);
        self.player = player;
        self.sample();
        done
    }
}

/// The host model as a script's board: every primitive, the host-only settings too.
impl Bench for Sim {
    fn run_ms(&mut self, ms: u32) -> io::Result<()> {
        Sim::run_ms(self, ms);
        Ok(())
    }

    fn write(&mut self, bytes: &[u8]) -> io::Result<Result<(), BusError>> {
        Sim::write(self, bytes);
        Ok(Ok(()))
    }

    fn read(&mut self, n: usize) -> io::Result<Result<Vec<u8>, BusError>> {
        Ok(Ok(Sim::read(self, n)))
    }

    fn write_read(&mut self, bytes: &[u8], n: usize) -> io::Result<Result<Vec<u8>, BusError>> {
        Ok(Ok(Sim::write_read(self, bytes, n)))
    }

    fn read_short(&self) -> usize {
        self.short
    }

    fn outputs(&mut self) -> io::Result<String> {
        self.boot();
        Ok(self.board().outputs_line())
    }

    fn battery_raw(&mut self, raw: u16) -> io::Result<()> {
        self.board_mut().battery_raw = Some(raw);
        Ok(())
    }

    fn clock_ms(&mut self, ms: u32) -> io::Result<bool> {
        self.set_clock(ms);
        Ok(true)
    }

    fn position(&mut self, x: i16, y: i16) -> io::Result<bool> {
        self.board_mut().position = Some(Position { x, y });
        Ok(true)
    }

    fn gps(&mut self, gps: &Gps) -> io::Result<bool> {
        self.board_mut().gps = Some(*gps);
        Ok(true)
    }
}

/// Parses `script` and plays it on a fresh [`Sim`], writing to `out`. Returns the simulation
/// for inspection. A bad line is an error before anything runs.
pub fn run(script: &str, out: &mut impl Write) -> Result<Sim, ScriptError> {
    run_noting(script, out, &mut io::sink())
}

/// [`run`], writing a note to `notes` for every frame the controller rejected, at its line:
/// `# line 7 (w 99 01): rejected: unknown code 0x99 (error 1)` (see [`Sim::take_rejections`]).
pub fn run_noting(
    script: &str,
    out: &mut impl Write,
    notes: &mut dyn Write,
) -> Result<Sim, ScriptError> {
    run_with(Sim::new(), script, out, notes)
}

/// [`run_noting`] on the given simulation (e.g. one that records, [`Sim::record`]).
pub fn run_with(
    mut sim: Sim,
    script: &str,
    out: &mut impl Write,
    notes: &mut dyn Write,
) -> Result<Sim, ScriptError> {
    let cmds = parse(script)?;
    let lines: Vec<&str> = script.lines().collect();
    for (line, cmd) in &cmds {
        let failed = |e: io::Error| ScriptError {
            line: *line,
            msg: format!("cannot write output: {e}"),
        };
        sim.exec(cmd, out).map_err(failed)?;
        let text = lines
            .get(line - 1)
            .map_or("", |l| l.split('#').next().unwrap_or("").trim());
        for r in sim.take_rejections() {
            // What was printed before comes first on a terminal too.
            out.flush().map_err(failed)?;
            writeln!(notes, "# line {line} ({text}): {r}").map_err(failed)?;
        }
    }
    sim.boot();
    Ok(sim)
}
