//! The bus-script interpreter of the virtual hull.
//!
//! [`parse`] checks a whole script first (a bad line is a [`ScriptError`] naming its line
//! number, and nothing runs); [`run`] then plays it on a [`Sim`]: a `hull_controller::Hull`
//! on a [`SimBoard`] with a simulated millisecond clock. The language is described in
//! `examples/virtual_hull.rs`.
//!
//! Tests include this file (and its sibling `sim.rs`) with `#[path]`, so it refers to the
//! board as `super::sim`.

use std::fmt;
use std::io::{self, Write};

use hull_controller::hw::ResetCause;
use hull_controller::target::{BusEvent, Direction};
use hull_controller::wire::response::{FixType, Gps, Position};
use hull_controller::{Config, Hull, Instant};

use super::sim::SimBoard;

/// A bad script line, or output that could not be written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScriptError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong with it.
    pub msg: String,
}

impl fmt::Display for ScriptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.msg)
    }
}

impl std::error::Error for ScriptError {}

/// One parsed script line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Cmd {
    /// `## text`: echoed to the output as it is (a label for the expected-output file).
    Echo(String),
    /// `run_ms N`.
    RunMs(u32),
    /// `w B…`: one write transaction (no bytes: an address-only probe).
    Write(Vec<u8>),
    /// `r N`: one read transaction of N bytes.
    Read(usize),
    /// `wr B… N`: write, repeated START, read N bytes, STOP.
    WriteRead(Vec<u8>, usize),
    /// `set battery_raw N`.
    BatteryRaw(u16),
    /// `set position X Y`.
    Position(i16, i16),
    /// `set gps LAT LON ALT FIX SATS`.
    Gps(Gps),
    /// `set clock_ms N`.
    ClockMs(u32),
    /// `outputs`.
    Outputs,
    /// `pec on` / `pec off`: the master's SMBus PEC from then on (see [`PecMode`]).
    Pec(bool),
}

impl Cmd {
    /// True for the `set` commands: before the hull powers on they configure the board.
    pub fn is_set(&self) -> bool {
        matches!(
            self,
            Cmd::BatteryRaw(_) | Cmd::Position(..) | Cmd::Gps(_) | Cmd::ClockMs(_)
        )
    }
}

/// The longest read one line may ask for.
pub const MAX_READ: usize = 255;

/// The longest `run_ms` one line may ask for: one hour of simulated time (3.6 million main-loop
/// passes, seconds of real time). A longer wait is several lines; a jump of the clock is `set
/// clock_ms`.
pub const MAX_RUN_MS: u32 = 3_600_000;

fn hex_byte(tok: &str) -> Result<u8, String> {
    if (1..=2).contains(&tok.len()) && tok.bytes().all(|b| b.is_ascii_hexdigit()) {
        u8::from_str_radix(tok, 16).map_err(|e| e.to_string())
    } else {
        Err(format!(
            "bad byte `{tok}`: one or two hex digits, without 0x"
        ))
    }
}

fn decimal<T: std::str::FromStr>(tok: &str, what: &str) -> Result<T, String> {
    let digits = tok.strip_prefix('-').unwrap_or(tok);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!("bad {what} `{tok}`: a decimal number"));
    }
    tok.parse::<T>()
        .map_err(|_| format!("{what} `{tok}` out of range"))
}

fn count(tok: &str) -> Result<usize, String> {
    let n: usize = decimal(tok, "byte count")?;
    if (1..=MAX_READ).contains(&n) {
        Ok(n)
    } else {
        Err(format!("byte count {n} outside 1-{MAX_READ}"))
    }
}

fn arity(args: &[&str], n: usize, usage: &str) -> Result<(), String> {
    if args.len() == n {
        Ok(())
    } else {
        Err(format!("usage: {usage}"))
    }
}

/// Parses one line: `Ok(None)` for a blank or comment-only line.
pub fn parse_line(line: &str) -> Result<Option<Cmd>, String> {
    let trimmed = line.trim();
    if trimmed.starts_with("##") {
        return Ok(Some(Cmd::Echo(trimmed.to_string())));
    }
    let code = match trimmed.find('#') {
        Some(i) => &trimmed[..i],
        None => trimmed,
    };
    let mut toks = code.split_whitespace();
    let Some(op) = toks.next() else {
        return Ok(None);
    };
    let args: Vec<&str> = toks.collect();
    let cmd = match op {
        "run_ms" => {
            arity(&args, 1, "run_ms N")?;
            let ms: u32 = decimal(args[0], "duration")?;
            if ms > MAX_RUN_MS {
                return Err(format!(
                    "run_ms {ms}: at most {MAX_RUN_MS} ms (one hour of simulated time) a line; \
                     split a longer wait into several lines, or jump the clock with `set clock_ms`"
                ));
            }
            Cmd::RunMs(ms)
        }
        "w" => Cmd::Write(args.iter().map(|t| hex_byte(t)).collect::<Result<_, _>>()?),
        "r" => {
            arity(&args, 1, "r N")?;
            Cmd::Read(count(args[0])?)
        }
        "wr" => {
            let Some((n, bytes)) = args.split_last().filter(|(_, b)| !b.is_empty()) else {
                return Err("usage: wr B0 [B1 ...] N (at least one byte, then a count)".into());
            };
            let bytes = bytes
                .iter()
                .map(|t| hex_byte(t))
                .collect::<Result<_, _>>()?;
            Cmd::WriteRead(bytes, count(n)?)
        }
        "outputs" => {
            arity(&args, 0, "outputs")?;
            Cmd::Outputs
        }
        "pec" => match args.as_slice() {
            ["on"] => Cmd::Pec(true),
            ["off"] => Cmd::Pec(false),
            _ => return Err("usage: pec on|off".into()),
        },
        "set" => parse_set(&args)?,
        other => return Err(format!("unknown command `{other}`")),
    };
    Ok(Some(cmd))
}

fn parse_set(args: &[&str]) -> Result<Cmd, String> {
    let Some((what, rest)) = args.split_first() else {
        return Err("usage: set battery_raw|position|gps|clock_ms ...".into());
    };
    match *what {
        "battery_raw" => {
            arity(rest, 1, "set battery_raw N (0-1023)")?;
            let n: u16 = decimal(rest[0], "battery_raw")?;
            if n > 1023 {
                return Err(format!("battery_raw {n} outside 0-1023"));
            }
            Ok(Cmd::BatteryRaw(n))
        }
        "position" => {
            arity(rest, 2, "set position X Y (i16)")?;
            Ok(Cmd::Position(
                decimal(rest[0], "X")?,
                decimal(rest[1], "Y")?,
            ))
        }
        "gps" => {
            arity(
                rest,
                5,
                "set gps LAT LON ALT FIX SATS (0.01 deg, 0.01 deg, m, 0-2, count)",
            )?;
            let fix: u8 = decimal(rest[3], "FIX")?;
            if fix > 2 {
                return Err(format!("FIX {fix} outside 0-2"));
            }
            Ok(Cmd::Gps(Gps {
                lat_centideg: decimal(rest[0], "LAT")?,
                lon_centideg: decimal(rest[1], "LON")?,
                alt_m: decimal(rest[2], "ALT")?,
                fix: FixType::from(fix),
                satellites: decimal(rest[4], "SATS")?,
            }))
        }
        "clock_ms" => {
            arity(rest, 1, "set clock_ms N")?;
            Ok(Cmd::ClockMs(decimal(rest[0], "clock_ms")?))
        }
        other => Err(format!("unknown setting `{other}`")),
    }
}

/// The hull's 7-bit address: the address bytes the PEC covers are `ADDRESS << 1` (write) and
/// `ADDRESS << 1 | 1` (read).
pub const ADDRESS: u8 = Config::DEFAULT.address;

/// CRC-8/SMBUS (polynomial 0x07, initial value 0, no reflection, no final XOR; docs/protocol.md §5),
/// bit by bit: written out again here rather than taken from the crate, so a script checks
/// the controller's PEC against an independent one.
pub fn crc8(bytes: &[u8]) -> u8 {
    let mut crc = 0u8;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x07
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// The master's SMBus PEC (docs/protocol.md §5), as `pec on` / `pec off` set it; off at the start.
///
/// While on, every write part of a `w` or `wr` line gets its PEC byte appended (an
/// address-only `w` stays address-only), and every read takes one byte more, the PEC, which
/// [`PecMode::reply`] checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PecMode {
    /// PEC on.
    pub on: bool,
}

impl PecMode {
    /// The bytes a write part puts on the bus: `bytes`, then, while on and unless `bytes` is
    /// empty, CRC(address+W, `bytes`).
    pub fn frame(self, bytes: &[u8]) -> Vec<u8> {
        let mut out = bytes.to_vec();
        if self.on && !bytes.is_empty() {
            let mut covered = vec![ADDRESS << 1];
            covered.extend_from_slice(bytes);
            out.push(crc8(&covered));
        }
        out
    }

    /// How many bytes a read of `n` takes: `n`, and the PEC while on.
    pub fn read_len(self, n: usize) -> usize {
        n + usize::from(self.on)
    }

    /// The PEC a read returning `data` must end with: CRC(address+R, `data`) for a plain read;
    /// CRC(address+W, `written`, address+R, `data`) after the write part `written` (the bytes
    /// on the bus, its own PEC byte included) of a combined transaction.
    pub fn expected(written: Option<&[u8]>, data: &[u8]) -> u8 {
        let mut covered = Vec::new();
        if let Some(w) = written {
            covered.push(ADDRESS << 1);
            covered.extend_from_slice(w);
        }
        covered.push((ADDRESS << 1) | 1);
        covered.extend_from_slice(data);
        crc8(&covered)
    }

    /// What a read prints, given the bytes `got` it took ([`PecMode::read_len`] of them) and,
    /// for a combined transaction, the write part `written` as on the bus: the `< …` line of
    /// the bytes asked for; while on, then a second line, `# pec ok` or `# pec BAD (expected
    /// xx, got yy)`.
    pub fn reply(self, written: Option<&[u8]>, got: &[u8]) -> String {
        self.reply_after(written, got, 0)
    }

    /// [`PecMode::reply`] for a read that ended `short` bytes before the end of the response
    /// and its PEC (0: it read them all): while on and `short` > 0, the last byte read is not
    /// the PEC, so the second line is `# pec not checked (…)` instead of a verdict.
    pub fn reply_after(self, written: Option<&[u8]>, got: &[u8], short: usize) -> String {
        if !self.on {
            return format_read(got);
        }
        if short > 0 && !got.is_empty() {
            let data = &got[..got.len() - 1];
            return format!(
                "{}\n# pec not checked (the read ended {short} byte{} before the end of the response and its PEC)",
                format_read(data),
                if short == 1 { "" } else { "s" }
            );
        }
        match got.split_last() {
            None => "<\n# pec BAD (nothing read)".to_string(),
            Some((&pec, data)) => {
                let expected = Self::expected(written, data);
                let verdict = if pec == expected {
                    "# pec ok".to_string()
                } else {
                    format!("# pec BAD (expected {expected:02x}, got {pec:02x})")
                };
                format!("{}\n{verdict}", format_read(data))
            }
        }
    }
}

/// Parses a whole script into numbered commands; the first bad line is the error.
pub fn parse(script: &str) -> Result<Vec<(usize, Cmd)>, ScriptError> {
    let mut out = Vec::new();
    for (i, line) in script.lines().enumerate() {
        match parse_line(line) {
            Ok(Some(cmd)) => out.push((i + 1, cmd)),
            Ok(None) => {}
            Err(msg) => return Err(ScriptError { line: i + 1, msg }),
        }
    }
    Ok(out)
}

/// The state of the hull at one moment of a run, as `virtual_hull --plot` draws it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sample {
    /// Script time in ms since the start: the sum of the `run_ms` so far (a `set clock_ms`
    /// does not move it).
    pub t: u64,
    /// Signed duty by motor: left, right, rotate, elevate (−255…255).
    pub duty: [i16; 4],
    /// Output levels: laser, IR, cannon, front, rear, relay.
    pub levels: [bool; 6],
    /// The controller's battery reading in 0.01 V.
    pub battery_cv: u16,
    /// E-stop latched.
    pub estop: bool,
    /// The status byte's ERROR bit.
    pub error: bool,
}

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
    pec: PecMode,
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
            pec: PecMode::default(),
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
        self.pec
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

    /// Runs one command, printing what it prints to `out`.
    pub fn exec(&mut self, cmd: &Cmd, out: &mut dyn Write) -> io::Result<()> {
        if !cmd.is_set() && !matches!(cmd, Cmd::Echo(_) | Cmd::Pec(_)) {
            self.boot();
        }
        match cmd {
            Cmd::Echo(text) => writeln!(out, "{text}")?,
            Cmd::RunMs(n) => self.run_ms(*n),
            Cmd::Write(bytes) => self.write(&self.pec.frame(bytes)),
            Cmd::Read(n) => {
                let got = self.read(self.pec.read_len(*n));
                let reply = self.pec.reply_after(None, &got, self.short);
                writeln!(out, "{reply}")?;
            }
            Cmd::WriteRead(bytes, n) => {
                let written = self.pec.frame(bytes);
                let got = self.write_read(&written, self.pec.read_len(*n));
                let reply = self.pec.reply_after(Some(&written), &got, self.short);
                writeln!(out, "{reply}")?;
            }
            Cmd::BatteryRaw(n) => self.board_mut().battery_raw = *n,
            Cmd::Position(x, y) => self.board_mut().position = Some(Position { x: *x, y: *y }),
            Cmd::Gps(g) => self.board_mut().gps = Some(*g),
            Cmd::ClockMs(ms) => self.set_clock(*ms),
            Cmd::Outputs => writeln!(out, "{}", self.board().outputs_line())?,
            Cmd::Pec(on) => self.pec = PecMode { on: *on },
        }
        self.sample();
        Ok(())
    }
}

/// `< b0 b1 …`: two lowercase hex digits each, single spaces.
pub fn format_read(bytes: &[u8]) -> String {
    let mut s = String::from("<");
    for b in bytes {
        s.push_str(&format!(" {b:02x}"));
    }
    s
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

/// The plot's rows: a name, and how to read it from a sample.
enum Row {
    /// A signed motor duty, −255…255, drawn as a step line around a zero line.
    Duty(&'static str, usize),
    /// The battery reading, drawn as a step line between the run's lowest and highest.
    Battery,
    /// An on/off signal, drawn as a bar where it is on.
    Level(&'static str, fn(&Sample) -> bool),
}

const PLOT_ROWS: [Row; 13] = [
    Row::Duty("left track", 0),
    Row::Duty("right track", 1),
    Row::Duty("turret rotate", 2),
    Row::Duty("turret elevate", 3),
    Row::Level("laser", |s| s.levels[0]),
    Row::Level("IR", |s| s.levels[1]),
    Row::Level("cannon", |s| s.levels[2]),
    Row::Level("front lights", |s| s.levels[3]),
    Row::Level("rear lights", |s| s.levels[4]),
    Row::Level("relay", |s| s.levels[5]),
    Row::Battery,
    Row::Level("E-stop", |s| s.estop),
    Row::Level("ERROR bit", |s| s.error),
];

/// A tick step for an axis of `span`: 1, 2 or 5 times a power of ten, at most ten ticks.
fn tick_step(span: u64) -> u64 {
    let mut step = 1u64;
    loop {
        for m in [1, 2, 5] {
            if span / (step * m) <= 10 {
                return step * m;
            }
        }
        step *= 10;
    }
}

/// The run `samples` recorded ([`Sim::record`]) as an SVG picture: one row per motor (signed
/// duty), per switched output, the battery, E-stop and the ERROR bit, over script time.
/// `end_ms` is the run's length ([`Sim::elapsed_ms`]). Hand-written SVG 1.1, no scripts, no
/// external resources.
pub fn plot_svg(title: &str, samples: &[Sample], end_ms: u64) -> String {
    use std::fmt::Write as _;
    const LEFT: f64 = 150.0;
    const WIDTH: f64 = 960.0;
    const RIGHT: f64 = 24.0;
    const TOP: f64 = 40.0;
    const ANALOG_H: f64 = 48.0;
    const LEVEL_H: f64 = 14.0;
    const GAP: f64 = 10.0;
    let end = samples.last().map_or(0, |s| s.t).max(end_ms).max(1);
    let pw = WIDTH - LEFT - RIGHT;
    let x = |t: u64| LEFT + t as f64 / end as f64 * pw;
    let (bmin, bmax) = samples.iter().fold((u16::MAX, 0u16), |(lo, hi), s| {
        (lo.min(s.battery_cv), hi.max(s.battery_cv))
    });
    let (bmin, bmax) = if bmin > bmax {
        (0, 1)
    } else {
        (bmin, bmax.max(bmin + 1))
    };
    let height: f64 = PLOT_ROWS
        .iter()
        .map(|r| match r {
            Row::Level(..) => LEVEL_H + GAP,
            _ => ANALOG_H + GAP,
        })
        .sum::<f64>()
        + TOP
        + 40.0;
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" viewBox="0 0 {WIDTH} {height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        svg,
        r#"<text x="{LEFT}" y="22" font-size="14" font-weight="bold">{} ({end} ms)</text>"#,
        esc(title)
    );
    let mut y = TOP;
    for row in &PLOT_ROWS {
        let h = match row {
            Row::Level(..) => LEVEL_H,
            _ => ANALOG_H,
        };
        let label = match row {
            Row::Duty(name, _) | Row::Level(name, _) => (*name).to_string(),
            Row::Battery if bmax == bmin + 1 && !samples.iter().any(|s| s.battery_cv == bmax) => {
                format!("battery {}.{:02} V", bmin / 100, bmin % 100)
            }
            Row::Battery => format!(
                "battery {}.{:02}–{}.{:02} V",
                bmin / 100,
                bmin % 100,
                bmax / 100,
                bmax % 100
            ),
        };
        let _ = writeln!(
            svg,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
            LEFT - 8.0,
            y + h / 2.0 + 4.0,
            esc(&label)
        );
        let _ = writeln!(
            svg,
            r##"<rect x="{LEFT}" y="{y:.1}" width="{pw:.1}" height="{h:.1}" fill="#f4f4f4"/>"##
        );
        match row {
            Row::Level(_, on) => {
                // A bar for each stretch the signal is on.
                let mut start = None;
                for (i, s) in samples.iter().enumerate() {
                    let next_t = samples.get(i + 1).map_or(end, |n| n.t);
                    match (on(s), start) {
                        (true, None) => start = Some(s.t),
                        (false, Some(t0)) => {
                            let _ = writeln!(
                                svg,
                                r##"<rect x="{:.2}" y="{y:.1}" width="{:.2}" height="{h:.1}" fill="#d9480f"/>"##,
                                x(t0),
                                (x(s.t) - x(t0)).max(0.8)
                            );
                            start = None;
                        }
                        _ => {}
                    }
                    if i + 1 == samples.len() {
                        if let Some(t0) = start {
                            let _ = writeln!(
                                svg,
                                r##"<rect x="{:.2}" y="{y:.1}" width="{:.2}" height="{h:.1}" fill="#d9480f"/>"##,
                                x(t0),
                                (x(next_t) - x(t0)).max(0.8)
                            );
                        }
                    }
                }
            }
            _ => {
                let value = |s: &Sample| -> f64 {
                    match row {
                        Row::Duty(_, m) => f64::from(s.duty[*m]) / 255.0, // −1…1
                        _ => {
                            (f64::from(s.battery_cv) - f64::from(bmin)) / f64::from(bmax - bmin)
                                * 2.0
                                - 1.0
                        }
                    }
                };
                let vy = |v: f64| y + h / 2.0 - v * (h / 2.0 - 2.0);
                if let Row::Duty(..) = row {
                    let _ = writeln!(
                        svg,
                        r##"<line x1="{LEFT}" y1="{0:.1}" x2="{1:.1}" y2="{0:.1}" stroke="#bbb"/>"##,
                        y + h / 2.0,
                        LEFT + pw
                    );
                }
                if let Some(first) = samples.first() {
                    let mut d = format!("M{:.2} {:.2}", x(first.t), vy(value(first)));
                    for s in &samples[1..] {
                        let _ = write!(d, " H{:.2} V{:.2}", x(s.t), vy(value(s)));
                    }
                    let _ = write!(d, " H{:.2}", x(end));
                    let _ = writeln!(
                        svg,
                        r##"<path d="{d}" fill="none" stroke="#1864ab" stroke-width="1.5"/>"##
                    );
                }
            }
        }
        y += h + GAP;
    }
    // The time axis.
    let step = tick_step(end);
    let mut t = 0;
    while t <= end {
        let _ = writeln!(
            svg,
            r##"<line x1="{0:.2}" y1="{TOP}" x2="{0:.2}" y2="{1:.1}" stroke="#ccc" stroke-dasharray="2,3"/><text x="{0:.2}" y="{2:.1}" text-anchor="middle">{t}</text>"##,
            x(t),
            y - GAP + 4.0,
            y + 12.0
        );
        t += step;
    }
    let _ = writeln!(
        svg,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="end">ms</text>"#,
        WIDTH - RIGHT,
        y + 28.0
    );
    svg.push_str("</svg>\n");
    svg
}
