//! The `.hull` bus-script language: [`parse`] checks a whole script (a bad line is a
//! [`ScriptError`] naming its line number), [`PecMode`] is the master's SMBus PEC as `pec on`
//! / `pec off` set it, and [`format_read`] prints a read. The runner that plays parsed
//! [`Cmd`]s is [`crate::play`], on the host model (`run::Sim`) and on the emulation harnesses'
//! firmware alike. The language is described in `examples/virtual_hull.rs`.

use std::fmt;

use hull_controller::wire::response::{FixType, Gps};
use hull_controller::Config;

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

/// `< b0 b1 …`: two lowercase hex digits each, single spaces.
pub fn format_read(bytes: &[u8]) -> String {
    let mut s = String::from("<");
    for b in bytes {
        s.push_str(&format!(" {b:02x}"));
    }
    s
}
