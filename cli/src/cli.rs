//! The command line: global options, commands and queries (clap, derive).

use clap::{Args, Parser, Subcommand, ValueEnum};
use hull_controller::wire::response::TelemetryFields;
use hull_controller::wire::{Axis, Light, LightMode};

const EXIT_CODES: &str = "\
Exit status:
  0  done
  1  the controller refused or could not answer (PEC mismatch, no response with the
     query's code, a capability it lacks, cannon not ready, E-stop still latched)
  2  usage: a bad command line
  3  bus or device: the I2C device cannot be opened, or a transaction failed

With --json, every result is one JSON object per line on stdout and an error is a JSON
object on stderr (cli/README.md has the schema).";

/// The hull controller of the RC tank, from the command line.
///
/// Talks to the controller (I2C address 0x08) on the Raspberry Pi's I2C bus, or with
/// --virtual to a simulated controller running in this process, with simulated hardware and
/// time: every command can be tried without a Pi.
#[derive(Debug, Clone, PartialEq, Eq, Parser)]
#[command(name = "hull", version, after_help = EXIT_CODES)]
pub struct Cli {
    /// The I2C bus device.
    #[arg(long, global = true, value_name = "PATH", default_value = "/dev/i2c-1")]
    pub bus: String,
    /// The controller's 7-bit address, decimal or 0x.. (0x08..=0x77).
    #[arg(long, short = 'a', global = true, value_name = "ADDR", default_value = "0x08",
          value_parser = parse_address)]
    pub address: u8,
    /// SMBus PEC on every write and read (an extension: a controller without it rejects
    /// PEC frames).
    #[arg(long, global = true)]
    pub pec: bool,
    /// Print results as JSON, one object per line.
    #[arg(long, global = true)]
    pub json: bool,
    /// Talk to a simulated controller in this process instead of the bus (simulated time:
    /// each transaction takes its time on a 100 kHz bus, --watch waits advance it).
    #[arg(long = "virtual", global = true)]
    pub virtual_hull: bool,
    /// The command or query.
    #[command(subcommand)]
    pub command: Command,
}

/// `--watch [MS]` and `--count N`, on every query.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Args)]
pub struct Watch {
    /// Repeat the query every MS milliseconds (default 500, at least 20) until Ctrl-C.
    #[arg(long, value_name = "MS", num_args = 0..=1, default_missing_value = "500",
          value_parser = clap::value_parser!(u32).range(20..))]
    pub watch: Option<u32>,
    /// With --watch: stop after N results.
    #[arg(long, value_name = "N", requires = "watch",
          value_parser = clap::value_parser!(u64).range(1..))]
    pub count: Option<u64>,
}

impl Watch {
    /// How many results to print: `None` for no end.
    pub fn results(&self) -> Option<u64> {
        match self.watch {
            None => Some(1),
            Some(_) => self.count,
        }
    }
}

/// A motion's argument and options.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Args)]
pub struct Motion {
    /// Speed in percent, -100..=100 (with --fine: two decimals, e.g. 12.34).
    #[arg(allow_negative_numbers = true, value_parser = parse_centi_percent)]
    pub percent: CentiPercentArg,
    /// Send the 16-bit command (0x22/0x23/0x12/0x13, in 0.01 %; an extension).
    #[arg(long)]
    pub fine: bool,
    /// Set the controller's link-loss timeout to MS first (50..=60000): without a valid frame
    /// for that long, it stops the motion by itself. Refused if the controller lacks it.
    #[arg(long, value_name = "MS", value_parser = clap::value_parser!(u16).range(50..=60000))]
    pub failsafe: Option<u16>,
}

/// A speed as typed: in 0.01 %, and whether it had decimals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CentiPercentArg {
    /// The speed in 0.01 %, -10000..=10000.
    pub centi: i16,
    /// True when the value had a non-zero fractional part.
    pub fractional: bool,
}

/// On or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    /// On.
    On,
    /// Off.
    Off,
}

impl OnOff {
    /// True for on.
    pub fn on(self) -> bool {
        self == OnOff::On
    }
}

/// Which lights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Which {
    /// Front lights (0x40).
    Front,
    /// Rear lights (0x41).
    Rear,
}

impl From<Which> for Light {
    fn from(w: Which) -> Light {
        match w {
            Which::Front => Light::Front,
            Which::Rear => Light::Rear,
        }
    }
}

/// A lights mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// Off.
    Off,
    /// On.
    On,
    /// Blinking.
    Blink,
}

impl From<Mode> for LightMode {
    fn from(m: Mode) -> LightMode {
        match m {
            Mode::Off => LightMode::Off,
            Mode::On => LightMode::On,
            Mode::Blink => LightMode::Blink,
        }
    }
}

/// A telemetry field (0x50's mask bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Field {
    /// Status byte.
    Status,
    /// Battery voltage.
    Battery,
    /// Battery state.
    BatteryStatus,
    /// Position X, Y.
    Position,
    /// Left and right track speeds.
    Tracks,
    /// Turret rotate and elevate speeds.
    Turret,
    /// GPS fix and satellites.
    Gps,
    /// Last error code.
    LastError,
    /// Uptime.
    Uptime,
    /// Cannon ready.
    Cannon,
}

impl Field {
    /// The mask bit.
    pub fn bit(self) -> TelemetryFields {
        match self {
            Field::Status => TelemetryFields::STATUS,
            Field::Battery => TelemetryFields::BATTERY_CV,
            Field::BatteryStatus => TelemetryFields::BATTERY_STATUS,
            Field::Position => TelemetryFields::POSITION,
            Field::Tracks => TelemetryFields::TRACKS,
            Field::Turret => TelemetryFields::TURRET,
            Field::Gps => TelemetryFields::GPS_FIX,
            Field::LastError => TelemetryFields::LAST_ERROR,
            Field::Uptime => TelemetryFields::UPTIME,
            Field::Cannon => TelemetryFields::CANNON,
        }
    }
}

/// The link-loss timeout: `off` or 50..=60000 ms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TimeoutArg(pub u16);

/// The `set` options (0x60–0x62, extensions).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Subcommand)]
pub enum Setting {
    /// PEC mandatory (0x60): the controller then rejects writes without a valid PEC. Turning
    /// it on also turns this tool's PEC on for that write.
    PecRequired {
        /// On or off.
        state: OnOff,
    },
    /// Link-loss timeout (0x61): no valid frame for MS → motion stops, laser and IR off.
    LinkTimeout {
        /// `off`, or 50..=60000 ms.
        #[arg(value_parser = parse_timeout)]
        ms: TimeoutArg,
    },
    /// Weapon arming required (0x62): the cannon and laser only work while armed.
    ArmingRequired {
        /// On or off.
        state: OnOff,
    },
}

/// The commands and queries.
#[derive(Debug, Clone, PartialEq, Eq, Subcommand)]
pub enum Command {
    /// Query: status flags (0xF0).
    Status(Watch),
    /// Query: battery voltage, type, relay, state (0xE0).
    Battery(Watch),
    /// Query: position X, Y (0xE1).
    Position(Watch),
    /// Query: is the cannon ready (0xE2).
    Cannon(Watch),
    /// Query: GPS fix (0xE3; --precise: 0xE4, an extension).
    Gps {
        /// Lat and lon in 1e-7 degrees, altitude in mm (0xE4).
        #[arg(long)]
        precise: bool,
        /// Repeat.
        #[command(flatten)]
        watch: Watch,
    },
    /// Query: all sensors in one read (0xEF, protocol v1).
    Sensors(Watch),
    /// Query: the telemetry set (0x50 then 0xE5, an extension).
    Telemetry {
        /// The fields to select (comma-separated; default: all).
        #[arg(long, value_delimiter = ',', value_name = "FIELD,...")]
        fields: Vec<Field>,
        /// Repeat.
        #[command(flatten)]
        watch: Watch,
    },
    /// Query: firmware, protocol and capabilities (0xF2, an extension; a plain v1
    /// controller does not answer it).
    Version(Watch),
    /// Query: the ASCII diagnostics summary (0xF1, an extension).
    Diag(Watch),
    /// Query: frames, rejections, timeouts, resets (0xF3, an extension).
    Counters(Watch),
    /// Query: PEC mandatory, link timeout, arming, link lost (0xF4, an extension).
    Options(Watch),
    /// Tracks forward (+) or backward (-) (0x20; --fine: 0x22).
    Move(Motion),
    /// Tracks turn, right (+) or left (-) (0x21; --fine: 0x23).
    Turn(Motion),
    /// Turret rotation (0x10; --fine: 0x12).
    Rotate(Motion),
    /// Cannon elevation (0x11; --fine: 0x13).
    Elevate(Motion),
    /// All four motions to 0 (0x20, 0x21, 0x10, 0x11).
    Stop,
    /// Laser on or off (0x30).
    Laser {
        /// On or off.
        state: OnOff,
    },
    /// IR on or off (0x31).
    Ir {
        /// On or off.
        state: OnOff,
    },
    /// Fire the cannon: a pulse of MS milliseconds (0x32), if it is ready (0xE2 first).
    Fire {
        /// Pulse length, 1..=255 ms.
        #[arg(value_parser = clap::value_parser!(u8).range(1..))]
        ms: u8,
    },
    /// Front or rear lights off, on or blinking (0x40, 0x41).
    Lights {
        /// Front or rear.
        which: Which,
        /// Off, on or blink.
        mode: Mode,
    },
    /// Emergency stop: every output off, latched until resume (0xFF 0x00).
    Estop,
    /// Resume after an emergency stop (0xFF 0x01); targets stay 0.
    Resume,
    /// Arm the weapon (0x33 0x01, an extension).
    Arm,
    /// Disarm the weapon (0x33 0x00, an extension).
    Disarm,
    /// Set a controller option (0x60–0x62, extensions).
    #[command(subcommand)]
    Set(Setting),
    /// Wait MS milliseconds (in a shell script; simulated time with --virtual).
    Wait {
        /// Milliseconds.
        ms: u32,
    },
    /// Read commands from stdin, one per line (`#` starts a comment), on one connection:
    /// with --virtual, one simulated controller for all of them. Stops at the first failure.
    Shell,
}

/// One line of `hull shell`: a command without the program name and global options.
#[derive(Debug, Clone, PartialEq, Eq, Parser)]
#[command(name = "hull", no_binary_name = true, disable_version_flag = true)]
pub struct ShellLine {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// Parses a 7-bit address, decimal or `0x..`, in 0x08..=0x77.
pub fn parse_address(s: &str) -> Result<u8, String> {
    let v = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u8::from_str_radix(hex, 16),
        None => s.parse(),
    }
    .map_err(|_| format!("`{s}` is not an address (decimal or 0x..)"))?;
    if (0x08..=0x77).contains(&v) {
        Ok(v)
    } else {
        Err(format!("address {v:#04x} is outside 0x08..=0x77"))
    }
}

/// Parses a speed in percent with up to two decimals, in -100..=100.
pub fn parse_centi_percent(s: &str) -> Result<CentiPercentArg, String> {
    let not_a_number = || format!("`{s}` is not a number (e.g. 50, -20, 12.34)");
    let (neg, digits) = match s.strip_prefix('-') {
        Some(d) => (true, d),
        None => (false, s.strip_prefix('+').unwrap_or(s)),
    };
    let (int, frac) = digits.split_once('.').unwrap_or((digits, ""));
    if int.is_empty()
        || !int.bytes().all(|b| b.is_ascii_digit())
        || !frac.bytes().all(|b| b.is_ascii_digit())
        || (digits.contains('.') && frac.is_empty())
    {
        return Err(not_a_number());
    }
    if frac.len() > 2 {
        return Err(format!("`{s}` has more than two decimals (0.01 % steps)"));
    }
    let int: u32 = int
        .parse()
        .map_err(|_| format!("`{s}` is outside -100..=100"))?;
    let frac_centi: u32 = format!("{frac:0<2}").parse().unwrap_or(0);
    let centi = int.saturating_mul(100).saturating_add(frac_centi);
    if centi > 10_000 {
        return Err(format!("`{s}` is outside -100..=100"));
    }
    let centi = centi as i16;
    Ok(CentiPercentArg {
        centi: if neg { -centi } else { centi },
        fractional: frac_centi != 0,
    })
}

/// Parses `off` or 50..=60000 ms.
pub fn parse_timeout(s: &str) -> Result<TimeoutArg, String> {
    if s == "off" || s == "0" {
        return Ok(TimeoutArg(0));
    }
    match s.parse::<u16>() {
        Ok(ms) if (50..=60000).contains(&ms) => Ok(TimeoutArg(ms)),
        _ => Err(format!("`{s}` is not `off` or 50..=60000 ms")),
    }
}

impl Command {
    /// The axis of a motion command.
    pub fn axis(&self) -> Option<(Axis, Motion)> {
        match *self {
            Command::Move(m) => Some((Axis::Move, m)),
            Command::Turn(m) => Some((Axis::Turn, m)),
            Command::Rotate(m) => Some((Axis::Rotate, m)),
            Command::Elevate(m) => Some((Axis::Elevate, m)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    fn parse(line: &str) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("hull").chain(line.split_whitespace()))
    }

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
        ShellLine::command().debug_assert();
    }

    #[test]
    fn global_options_go_anywhere() {
        let a = parse("--pec --json -a 0x09 --bus /dev/i2c-3 battery").unwrap();
        let b = parse("battery --pec --bus /dev/i2c-3 --json --address 9").unwrap();
        assert_eq!(a, b);
        assert_eq!((a.pec, a.json, a.address), (true, true, 9));
        assert_eq!(a.bus, "/dev/i2c-3");
        let c = parse("move 50 --pec").unwrap();
        assert!(c.pec);
    }

    #[test]
    fn motions_take_negative_fine_and_failsafe() {
        let m = parse("move -20").unwrap();
        let Command::Move(m) = m.command else {
            panic!()
        };
        assert_eq!(m.percent.centi, -2000);
        assert!(!m.fine && m.failsafe.is_none());
        let m = parse("turn 12.34 --fine --failsafe 500").unwrap();
        let Command::Turn(m) = m.command else {
            panic!()
        };
        assert_eq!(
            (m.percent.centi, m.percent.fractional, m.fine, m.failsafe),
            (1234, true, true, Some(500))
        );
    }

    #[test]
    fn watch_takes_an_optional_interval() {
        let Command::Status(w) = parse("status --watch").unwrap().command else {
            panic!()
        };
        assert_eq!((w.watch, w.results()), (Some(500), None));
        let Command::Battery(w) = parse("battery --watch 100 --count 3").unwrap().command else {
            panic!()
        };
        assert_eq!((w.watch, w.results()), (Some(100), Some(3)));
        let Command::Gps { watch, .. } = parse("gps --watch=40 --precise --json").unwrap().command
        else {
            panic!()
        };
        assert_eq!(watch.watch, Some(40));
        let Command::Options(w) = parse("options").unwrap().command else {
            panic!()
        };
        assert_eq!(w.results(), Some(1));
    }

    #[test]
    fn bad_input_is_a_usage_error() {
        for bad in [
            "move abc",
            "move 101",
            "move -100.01",
            "move 1.234",
            "move 5.",
            "move",
            "move 5 6",
            "turn --failsafe 20 10",
            "laser maybe",
            "fire 0",
            "fire 256",
            "lights side on",
            "lights front dim",
            "--address 0x80 status",
            "status --watch 5",
            "status --count 3",
            "set link-timeout 49",
            "set link-timeout 60001",
            "telemetry --fields speed",
            "version 2",
            "dance",
        ] {
            let e = parse(bad).expect_err(bad);
            assert_eq!(e.exit_code(), 2, "{bad}: {e}");
        }
    }

    #[test]
    fn speeds_parse_exactly() {
        let c = |s| parse_centi_percent(s).map(|a| a.centi);
        assert_eq!(c("100"), Ok(10_000));
        assert_eq!(c("-100"), Ok(-10_000));
        assert_eq!(c("+5"), Ok(500));
        assert_eq!(c("0.5"), Ok(50));
        assert_eq!(c("-0.05"), Ok(-5));
        assert!(c("100.01").is_err());
        assert!(c("1e2").is_err());
        assert!(c("").is_err());
        assert!(c("-").is_err());
        assert!(c("99999999999999").is_err());
        assert!(!parse_centi_percent("50.00").unwrap().fractional);
        assert_eq!(parse_timeout("off"), Ok(TimeoutArg(0)));
        assert_eq!(parse_timeout("50"), Ok(TimeoutArg(50)));
    }
}
