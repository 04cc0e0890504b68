//! `pi_cli`: the hull controller from a Raspberry Pi's command line, through the crate's
//! driver (`hull_controller::driver::HullController`) over `linux-embedded-hal`'s `I2cdev`.
//!
//! It shows the driver on real hardware: one command or query per run, typed values printed,
//! optional PEC (`--pec`), and the spec's 20 ms command spacing kept by the driver
//! (`with_spacing` on a monotonic clock, `wait_for_spacing` sleeping the thread). The
//! extension commands (`version`, `diag`, `counters`, `options`, `arm`, `disarm`, and
//! `telemetry` with a telemetry set) first ask the controller what it supports (0xF2) and
//! say so plainly when it lacks what they need.
//!
//! # Wiring
//!
//! | Raspberry Pi (40-pin header) | Arduino Nano (hull controller) |
//! |---|---|
//! | pin 3, GPIO2 / SDA1 | A4 (SDA) |
//! | pin 5, GPIO3 / SCL1 | A5 (SCL) |
//! | pin 6, GND | GND (common with the motor supply's ground, spec §8) |
//!
//! The Pi's I2C is 3.3 V and the Nano's 5 V: put a bidirectional level shifter between them
//! (or pull SDA and SCL up to 3.3 V only, never to 5 V). Turn the bus on with
//! `sudo raspi-config` → Interface Options → I2C (or `dtparam=i2c_arm=on` in
//! `/boot/firmware/config.txt`); `i2cdetect -y 1` then shows `08`.
//!
//! # Running
//!
//! On the Pi (or cross-built with `--target aarch64-unknown-linux-gnu` and copied over):
//!
//! ```text
//! cargo run --example pi_cli -- status
//! cargo run --example pi_cli -- battery
//! cargo run --example pi_cli -- move 50          # tracks forward 50 %
//! cargo run --example pi_cli -- turn -20         # turn left 20 %
//! cargo run --example pi_cli -- rotate 30
//! cargo run --example pi_cli -- elevate -10
//! cargo run --example pi_cli -- laser on
//! cargo run --example pi_cli -- fire 128         # a 128 ms pulse, if the cannon is ready
//! cargo run --example pi_cli -- lights front blink
//! cargo run --example pi_cli -- estop
//! cargo run --example pi_cli -- resume
//! cargo run --example pi_cli -- telemetry --watch   # twice a second, Ctrl-C stops
//! cargo run --example pi_cli -- version          # firmware, protocol, capabilities (0xF2)
//! cargo run --example pi_cli -- diag             # the ASCII summary (0xF1)
//! cargo run --example pi_cli -- counters         # frames, rejections, resets (0xF3)
//! cargo run --example pi_cli -- options          # PEC mandatory, link timeout, arming (0xF4)
//! cargo run --example pi_cli -- arm              # weapon arm / disarm (0x33)
//! cargo run --example pi_cli -- --pec --bus /dev/i2c-1 --addr 0x08 status
//! ```
//!
//! `telemetry` reads the extension telemetry set (0xE5, every field selected) when the
//! controller has it, else Get All Sensors (0xEF). Finding out means writing 0xF2, a code the
//! published reference firmware does not know and answers by stopping its periodic work for
//! good (docs/protocol.md §9): with that firmware, use `telemetry --v1` (0xEF only, no probe) and
//! leave the extension commands alone.
//!
//! `help` lists everything. The user needs access to `/dev/i2c-1` (group `i2c`). The exit
//! status is 0 on success, 1 on a bus or PEC error, 2 on a usage error.

use std::fmt::Write as _;
use std::process::ExitCode;

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;
use hull_controller::driver::{Clock, Error, HullController, Paced};
use hull_controller::wire::response::{
    AllSensors, Capabilities, CountersReport, Options, TelemetryFields, TelemetryReport, Version,
};
use hull_controller::wire::{Axis, Light, LightMode, Status};

const USAGE: &str = "\
usage: pi_cli [--bus PATH] [--addr ADDR] [--pec] COMMAND

options:
  --bus PATH     I2C bus device (default /dev/i2c-1)
  --addr ADDR    controller address, decimal or 0x.. (default 0x08)
  --pec          SMBus PEC on every write and read (docs/protocol.md §5; an extension:
                 a controller built without `ext` rejects PEC frames)

commands:
  status                        status flags (0xF0)
  battery                       battery voltage, type, relay, state (0xE0)
  position                      X, Y (0xE1)
  cannon                        is the cannon ready (0xE2)
  gps                           GPS fix (0xE3)
  telemetry [--watch [--interval MS] [--count N]] [--v1]
                                telemetry set (0xE5) if available, else all
                                sensors (0xEF), once or repeatedly; --v1: 0xEF
                                without probing (for the reference firmware)
  move PCT | turn PCT           tracks, -100..100 (0x20, 0x21)
  rotate PCT | elevate PCT      turret, -100..100 (0x10, 0x11)
  laser on|off | ir on|off      (0x30, 0x31)
  fire MS                       cannon pulse of 1..255 ms (0x32)
  lights front|rear off|on|blink   (0x40, 0x41)
  estop | resume                emergency stop / resume (0xFF)

extensions (probed with 0xF2 first):
  version                       firmware, protocol, capabilities (0xF2)
  diag                          ASCII diagnostics (0xF1)
  counters                      frames, rejections, timeouts, resets (0xF3)
  options                       PEC mandatory, link timeout, arming (0xF4)
  arm | disarm                  weapon arming (0x33)
  help                          this text";

/// What the user asked for.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Cmd {
    Status,
    Battery,
    Position,
    Cannon,
    Gps,
    Telemetry {
        watch: bool,
        interval_ms: u32,
        count: Option<u32>,
        v1: bool,
    },
    Speed(Axis, i8),
    Laser(bool),
    Ir(bool),
    Fire(u8),
    Lights(Light, LightMode),
    EmergencyStop,
    Resume,
    Version,
    Diagnostics,
    Counters,
    Options,
    Arm(bool),
    Help,
}

/// Options and the command.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Cli {
    bus: String,
    address: u8,
    pec: bool,
    cmd: Cmd,
}

fn parse_address(s: &str) -> Result<u8, String> {
    let v = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u8::from_str_radix(hex, 16),
        None => s.parse(),
    }
    .map_err(|_| format!("bad address {s:?}"))?;
    if (0x08..=0x77).contains(&v) {
        Ok(v)
    } else {
        Err(format!("address {v:#04x} is outside 0x08..=0x77"))
    }
}

fn parse_percent(s: Option<&String>) -> Result<i8, String> {
    let s = s.ok_or("missing percentage")?;
    match s.parse::<i8>() {
        Ok(v) if (-100..=100).contains(&v) => Ok(v),
        _ => Err(format!("percentage {s:?} is outside -100..=100")),
    }
}

fn parse_switch(s: Option<&String>) -> Result<bool, String> {
    match s.map(String::as_str) {
        Some("on") => Ok(true),
        Some("off") => Ok(false),
        other => Err(format!("expected on or off, got {other:?}")),
    }
}

fn parse(args: &[String]) -> Result<Cli, String> {
    let mut cli = Cli {
        bus: "/dev/i2c-1".into(),
        address: 0x08,
        pec: false,
        cmd: Cmd::Help,
    };
    let mut it = args.iter();
    let word = loop {
        match it.next().map(String::as_str) {
            Some("--bus") => cli.bus = it.next().ok_or("--bus needs a path")?.clone(),
            Some("--addr") => {
                cli.address = parse_address(it.next().ok_or("--addr needs a value")?)?
            }
            Some("--pec") => cli.pec = true,
            Some(w) => break w,
            None => return Ok(cli),
        }
    };
    let rest: Vec<&String> = it.collect();
    let arg = |i: usize| rest.get(i).copied();
    let expect_args = |n: usize| {
        if rest.len() > n {
            Err(format!("{word}: unexpected {:?}", rest[n]))
        } else {
            Ok(())
        }
    };
    cli.cmd = match word {
        "status" => Cmd::Status,
        "battery" => Cmd::Battery,
        "position" => Cmd::Position,
        "cannon" => Cmd::Cannon,
        "gps" => Cmd::Gps,
        "telemetry" => {
            let (mut watch, mut interval_ms, mut count, mut v1) = (false, 500, None, false);
            let mut i = rest.iter();
            while let Some(a) = i.next() {
                match a.as_str() {
                    "--watch" => watch = true,
                    "--v1" => v1 = true,
                    "--interval" => {
                        interval_ms = i
                            .next()
                            .and_then(|v| v.parse().ok())
                            .filter(|&ms| ms >= 20)
                            .ok_or("--interval needs milliseconds, at least 20")?
                    }
                    "--count" => {
                        count = Some(
                            i.next()
                                .and_then(|v| v.parse().ok())
                                .ok_or("--count needs a number")?,
                        )
                    }
                    other => return Err(format!("telemetry: unexpected {other:?}")),
                }
            }
            return Ok(Cli {
                cmd: Cmd::Telemetry {
                    watch,
                    interval_ms,
                    count,
                    v1,
                },
                ..cli
            });
        }
        "move" => Cmd::Speed(Axis::Move, parse_percent(arg(0))?),
        "turn" => Cmd::Speed(Axis::Turn, parse_percent(arg(0))?),
        "rotate" => Cmd::Speed(Axis::Rotate, parse_percent(arg(0))?),
        "elevate" => Cmd::Speed(Axis::Elevate, parse_percent(arg(0))?),
        "laser" => Cmd::Laser(parse_switch(arg(0))?),
        "ir" => Cmd::Ir(parse_switch(arg(0))?),
        "fire" => {
            let s = arg(0).ok_or("fire: missing pulse length in ms")?;
            match s.parse::<u8>() {
                Ok(ms) if ms > 0 => Cmd::Fire(ms),
                _ => return Err(format!("fire: pulse {s:?} is outside 1..=255 ms")),
            }
        }
        "lights" => {
            let light = match arg(0).map(String::as_str) {
                Some("front") => Light::Front,
                Some("rear") => Light::Rear,
                other => return Err(format!("lights: expected front or rear, got {other:?}")),
            };
            let mode = match arg(1).map(String::as_str) {
                Some("off") => LightMode::Off,
                Some("on") => LightMode::On,
                Some("blink") => LightMode::Blink,
                other => return Err(format!("lights: expected off, on or blink, got {other:?}")),
            };
            expect_args(2)?;
            return Ok(Cli {
                cmd: Cmd::Lights(light, mode),
                ..cli
            });
        }
        "estop" => Cmd::EmergencyStop,
        "resume" => Cmd::Resume,
        "version" => Cmd::Version,
        "diag" => Cmd::Diagnostics,
        "counters" => Cmd::Counters,
        "options" => Cmd::Options,
        "arm" => Cmd::Arm(true),
        "disarm" => Cmd::Arm(false),
        "help" | "--help" | "-h" => Cmd::Help,
        other => return Err(format!("unknown command {other:?}")),
    };
    let takes = match cli.cmd {
        Cmd::Speed(..) | Cmd::Laser(_) | Cmd::Ir(_) | Cmd::Fire(_) => 1,
        _ => 0,
    };
    expect_args(takes)?;
    Ok(cli)
}

/// The set flags of a status byte, by name.
fn flags(s: Status) -> String {
    let names: Vec<&str> = s.iter_names().map(|(name, _)| name).collect();
    if names.is_empty() {
        "(none)".into()
    } else {
        names.join(" ")
    }
}

fn volts(cv: u16) -> String {
    format!("{}.{:02} V", cv / 100, cv % 100)
}

fn telemetry_line(a: &AllSensors) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "seq {:3}  battery {} {:?}  pos {},{}  tracks L{:+} R{:+}  turret rot {:+} elev {:+}  gps {:?} sats {}  last error {}  [{}]",
        a.sequence,
        volts(a.battery_centivolts),
        a.battery_status,
        a.position.x,
        a.position.y,
        a.left,
        a.right,
        a.rotate,
        a.elevate,
        a.fix,
        a.satellites,
        a.last_error,
        flags(a.status),
    );
    s
}

/// The set flags of a capability word, by name.
fn capability_names(c: Capabilities) -> String {
    let names: Vec<&str> = c.iter_names().map(|(name, _)| name).collect();
    if names.is_empty() {
        "(none)".into()
    } else {
        names.join(" ")
    }
}

fn on_off(b: bool) -> &'static str {
    if b {
        "on"
    } else {
        "off"
    }
}

fn describe<E: embedded_hal::i2c::Error>(e: Error<E>) -> String {
    match e {
        Error::Unsupported(missing) => format!(
            "the controller lacks {} (0xF2 capabilities): not sent",
            capability_names(missing)
        ),
        other => other.to_string(),
    }
}

fn version_line(v: &Version) -> String {
    format!(
        "firmware {}.{}.{}, protocol {}, capabilities {:#06x}: {}",
        v.major,
        v.minor,
        v.patch,
        v.protocol,
        v.capabilities.bits(),
        capability_names(v.capabilities)
    )
}

fn counters_lines(c: &CountersReport) -> Vec<String> {
    let cause = match c.reset_cause {
        0 => "power-on",
        1 => "external",
        2 => "brown-out",
        3 => "watchdog",
        _ => "unknown",
    };
    vec![
        format!(
            "uptime {}.{:03} s, frames {}",
            c.uptime_ms / 1000,
            c.uptime_ms % 1000,
            c.frames
        ),
        format!(
            "rejected: unknown code {}, wrong length {}, out of range {}, PEC {}",
            c.rejected[0], c.rejected[1], c.rejected[2], c.rejected[3]
        ),
        format!(
            "ignored in E-stop {}, fire ignored {}, I2C timeouts {}, link losses {}, refused {}",
            c.ignored_in_estop, c.fire_ignored, c.bus_timeouts, c.link_losses, c.refused
        ),
        format!(
            "reset cause {} ({cause}), watchdog resets {}",
            c.reset_cause, c.watchdog_resets
        ),
    ]
}

fn options_line(o: &Options) -> String {
    let timeout = match o.link_timeout_ms {
        0 => "off".to_string(),
        ms => format!("{ms} ms"),
    };
    format!(
        "PEC mandatory {}, link timeout {timeout}, arming required {}, armed {}, link lost {}",
        on_off(o.pec_required),
        on_off(o.arming_required),
        if o.armed { "yes" } else { "no" },
        if o.link_lost { "yes" } else { "no" },
    )
}

/// One line of a telemetry set, with the fields it carries.
fn telemetry_set_line(t: &TelemetryReport) -> String {
    let mut s = String::new();
    if let Some(ms) = t.uptime_ms {
        let _ = write!(s, "up {:5}.{:03} s  ", ms / 1000, ms % 1000);
    }
    if let Some(cv) = t.battery_centivolts {
        let _ = write!(s, "battery {} ", volts(cv));
    }
    if let Some(b) = t.battery_status {
        let _ = write!(s, "{b:?}");
    }
    if t.battery_centivolts.is_some() || t.battery_status.is_some() {
        s.push_str("  ");
    }
    if let Some(p) = t.position {
        let _ = write!(s, "pos {},{}  ", p.x, p.y);
    }
    if let Some([l, r]) = t.tracks {
        let _ = write!(s, "tracks L{l:+} R{r:+}  ");
    }
    if let Some([rot, elev]) = t.turret {
        let _ = write!(s, "turret rot {rot:+} elev {elev:+}  ");
    }
    if let Some((fix, sats)) = t.gps_fix {
        let _ = write!(s, "gps {fix:?} sats {sats}  ");
    }
    if let Some(e) = t.last_error {
        let _ = write!(s, "last error {e}  ");
    }
    if let Some(ready) = t.cannon_ready {
        let _ = write!(s, "cannon {}  ", if ready { "ready" } else { "not ready" });
    }
    if let Some(st) = t.status {
        let _ = write!(s, "[{}]", flags(st));
    }
    s.trim_end().to_string()
}

/// Probes the controller (0xF2) so that an extension call it lacks fails with a clear
/// message instead of going unanswered. `Err` for a plain v1 controller.
fn probe<I, C, D>(
    hull: &mut HullController<I, Paced<C>>,
    delay: &mut D,
    what: &str,
) -> Result<Version, String>
where
    I: I2c,
    C: Clock,
    D: DelayNs,
{
    hull.wait_for_spacing(delay);
    match hull.probe(delay).map_err(describe)? {
        Some(v) => {
            hull.wait_for_spacing(delay);
            Ok(v)
        }
        None => Err(format!(
            "{what}: no answer to 0xF2, a plain v1 controller without the extensions"
        )),
    }
}

/// Runs one command, handing each line of output to `print`. Every transaction waits for
/// the spacing first.
fn run<I, C, D>(
    hull: &mut HullController<I, Paced<C>>,
    delay: &mut D,
    cmd: &Cmd,
    print: &mut dyn FnMut(&str),
) -> Result<(), String>
where
    I: I2c,
    C: Clock,
    D: DelayNs,
{
    let err = describe::<I::Error>;
    let mut out = String::new();
    hull.wait_for_spacing(delay);
    match *cmd {
        Cmd::Help => out.push_str(USAGE),
        Cmd::Status => {
            let s = hull.status().map_err(err)?;
            let _ = write!(out, "status {:#04x}: {}", s.bits(), flags(s));
        }
        Cmd::Battery => {
            let b = hull.battery().map_err(err)?;
            let relay = if b.relay { "closed" } else { "open" };
            let _ = write!(
                out,
                "battery {} ({:?}), relay {relay}, {:?}",
                volts(b.centivolts),
                b.kind,
                b.status
            );
        }
        Cmd::Position => {
            let p = hull.position().map_err(err)?;
            let _ = write!(out, "position x {} y {}", p.x, p.y);
        }
        Cmd::Cannon => {
            let ready = hull.cannon_ready().map_err(err)?;
            out.push_str(if ready {
                "cannon ready"
            } else {
                "cannon not ready"
            });
        }
        Cmd::Gps => {
            let g = hull.gps().map_err(err)?;
            let _ = write!(
                out,
                "gps lat {:.2}° lon {:.2}° alt {} m, {:?}, {} satellites",
                f32::from(g.lat_centideg) / 100.0,
                f32::from(g.lon_centideg) / 100.0,
                g.alt_m,
                g.fix,
                g.satellites
            );
        }
        Cmd::Telemetry {
            watch,
            interval_ms,
            count,
            v1,
        } => {
            // The telemetry set when the controller has one (every field selected: another
            // master may have chosen fewer), else 0xEF.
            let set = if v1 {
                false
            } else {
                let v = hull.probe(delay).map_err(err)?;
                hull.wait_for_spacing(delay);
                match v {
                    Some(v) if v.capabilities.contains(Capabilities::TELEMETRY) => {
                        hull.select_telemetry(TelemetryFields::all()).map_err(err)?;
                        hull.wait_for_spacing(delay);
                        true
                    }
                    _ => {
                        print("no telemetry set on this controller: reading 0xEF");
                        false
                    }
                }
            };
            // Once, N times, or until Ctrl-C; each line printed as it comes.
            let n = if watch { count } else { Some(1) };
            let mut i = 0u32;
            let mut last_uptime = None;
            while n.is_none_or(|n| i < n) {
                if i > 0 {
                    delay.delay_ms(interval_ms);
                    hull.wait_for_spacing(delay);
                }
                if set {
                    let t = hull.telemetry(delay).map_err(err)?;
                    if let (Some(before), Some(now)) = (last_uptime, t.uptime_ms) {
                        if now < before {
                            print("controller rebooted (uptime went back)");
                        }
                    }
                    last_uptime = t.uptime_ms;
                    print(&telemetry_set_line(&t));
                } else {
                    let a = hull.all_sensors().map_err(err)?;
                    if i > 0 && a.sequence == 0 {
                        print("controller rebooted (sequence 0)");
                    }
                    print(&telemetry_line(&a));
                }
                i += 1;
            }
        }
        Cmd::Speed(axis, pct) => {
            hull.set_speed_percent(axis, pct).map_err(err)?;
            let _ = write!(out, "{axis:?} {pct:+} %");
        }
        Cmd::Laser(on) => {
            hull.laser(on).map_err(err)?;
            let _ = write!(out, "laser {}", if on { "on" } else { "off" });
        }
        Cmd::Ir(on) => {
            hull.ir(on).map_err(err)?;
            let _ = write!(out, "IR {}", if on { "on" } else { "off" });
        }
        Cmd::Fire(ms) => {
            let ready = hull.cannon_ready().map_err(err)?;
            if !ready {
                return Err("cannon not ready (cooling down, firing, or E-stop): not fired".into());
            }
            hull.wait_for_spacing(delay);
            hull.fire(ms).map_err(err)?;
            let _ = write!(out, "fired a {ms} ms pulse");
        }
        Cmd::Lights(light, mode) => {
            hull.lights(light, mode).map_err(err)?;
            let _ = write!(out, "{light:?} lights {mode:?}");
        }
        Cmd::EmergencyStop => {
            hull.emergency_stop().map_err(err)?;
            out.push_str("E-stop latched: every output off until resume");
        }
        Cmd::Resume => {
            hull.resume().map_err(err)?;
            hull.wait_for_spacing(delay);
            let s = hull.status().map_err(err)?;
            if s.contains(Status::EMERGENCY_STOP) {
                return Err("still in E-stop: a voltage fault holds the latch".into());
            }
            out.push_str("resumed: targets stay 0 until new commands");
        }
        Cmd::Version => match hull.version(delay).map_err(err)? {
            Some(v) => out.push_str(&version_line(&v)),
            None => out.push_str(
                "no answer to 0xF2: a plain v1 controller (protocol v1 only, no extensions)",
            ),
        },
        Cmd::Diagnostics => {
            probe(hull, delay, "diag")?;
            let text = hull.diagnostics(delay).map_err(err)?;
            let _ = write!(out, "diagnostics: {text}");
        }
        Cmd::Counters => {
            probe(hull, delay, "counters")?;
            let c = hull.counters(delay).map_err(err)?;
            for line in counters_lines(&c) {
                print(&line);
            }
        }
        Cmd::Options => {
            // A plain read first: if 0xF4 is still selected (the last query was 0xF4), it
            // shows `link lost` as it is; writing the query would restore a lost link first.
            let o = match hull.peek_options() {
                Ok(o) => o,
                Err(Error::NotReady) | Err(Error::Pec { .. }) => {
                    probe(hull, delay, "options")?;
                    hull.options(delay).map_err(err)?
                }
                Err(e) => return Err(err(e)),
            };
            out.push_str(&options_line(&o));
        }
        Cmd::Arm(on) => {
            probe(hull, delay, if on { "arm" } else { "disarm" })?;
            if on {
                hull.arm().map_err(err)?;
                out.push_str("armed (cannon and laser enabled while arming is required)");
            } else {
                hull.disarm().map_err(err)?;
                out.push_str("disarmed");
            }
        }
    }
    if !out.is_empty() {
        print(&out);
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cli = match parse(&args) {
        Ok(cli) => cli,
        Err(e) => {
            eprintln!("pi_cli: {e}\n\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    if cli.cmd == Cmd::Help {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let i2c = match linux_embedded_hal::I2cdev::new(&cli.bus) {
        Ok(i2c) => i2c,
        Err(e) => {
            eprintln!("pi_cli: cannot open {}: {e}", cli.bus);
            return ExitCode::FAILURE;
        }
    };
    let start = std::time::Instant::now();
    let clock = move || start.elapsed().as_millis() as u32;
    let mut hull = HullController::new_with_address(i2c, cli.address);
    hull.enable_pec(cli.pec);
    let mut hull = hull.with_spacing(clock);
    let mut print = |line: &str| println!("{line}");
    match run(
        &mut hull,
        &mut linux_embedded_hal::Delay,
        &cli.cmd,
        &mut print,
    ) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pi_cli: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_hal_mock::eh1::delay::NoopDelay;
    use embedded_hal_mock::eh1::i2c::{Mock, Transaction};

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn parses_the_commands_of_the_docs() {
        let cmd = |s: &str| parse(&args(s)).map(|c| c.cmd);
        assert_eq!(cmd("status"), Ok(Cmd::Status));
        assert_eq!(cmd("move 50"), Ok(Cmd::Speed(Axis::Move, 50)));
        assert_eq!(cmd("turn -20"), Ok(Cmd::Speed(Axis::Turn, -20)));
        assert_eq!(cmd("laser on"), Ok(Cmd::Laser(true)));
        assert_eq!(cmd("fire 128"), Ok(Cmd::Fire(128)));
        assert_eq!(
            cmd("lights front blink"),
            Ok(Cmd::Lights(Light::Front, LightMode::Blink))
        );
        assert_eq!(cmd("estop"), Ok(Cmd::EmergencyStop));
        assert_eq!(
            cmd("telemetry --watch"),
            Ok(Cmd::Telemetry {
                watch: true,
                interval_ms: 500,
                count: None,
                v1: false,
            })
        );
        assert_eq!(
            cmd("telemetry --v1 --count 3 --watch"),
            Ok(Cmd::Telemetry {
                watch: true,
                interval_ms: 500,
                count: Some(3),
                v1: true,
            })
        );
        assert_eq!(cmd("version"), Ok(Cmd::Version));
        assert_eq!(cmd("diag"), Ok(Cmd::Diagnostics));
        assert_eq!(cmd("counters"), Ok(Cmd::Counters));
        assert_eq!(cmd("options"), Ok(Cmd::Options));
        assert_eq!(cmd("arm"), Ok(Cmd::Arm(true)));
        assert_eq!(cmd("disarm"), Ok(Cmd::Arm(false)));
        assert_eq!(cmd(""), Ok(Cmd::Help));
        let cli = parse(&args("--pec --addr 0x09 --bus /dev/i2c-3 battery")).unwrap();
        assert_eq!(
            (cli.pec, cli.address, cli.bus.as_str()),
            (true, 9, "/dev/i2c-3")
        );
    }

    #[test]
    fn rejects_bad_input() {
        for bad in [
            "move 101",
            "move",
            "turn -128",
            "laser maybe",
            "fire 0",
            "fire 256",
            "lights side on",
            "lights front dim",
            "move 5 6",
            "--addr 0x80 status",
            "telemetry --interval 5",
            "version 2",
            "arm now",
            "dance",
        ] {
            assert!(parse(&args(bad)).is_err(), "{bad}");
        }
    }

    fn lines(
        hull: &mut HullController<Mock, Paced<impl FnMut() -> u32>>,
        cmd: &Cmd,
    ) -> Result<Vec<String>, String> {
        let mut v = Vec::new();
        run(hull, &mut NoopDelay, cmd, &mut |l: &str| {
            v.push(l.to_string())
        })?;
        Ok(v)
    }

    fn driver(expect: &[Transaction]) -> HullController<Mock, Paced<impl FnMut() -> u32>> {
        // A clock far ahead each call: the spacing never refuses here.
        let mut t = 0u32;
        HullController::new(Mock::new(expect)).with_spacing(move || {
            t += 100;
            t
        })
    }

    #[test]
    fn runs_commands_on_the_bus() {
        let mut hull = driver(&[
            Transaction::write(0x08, vec![0x20, 150]),
            Transaction::write_read(0x08, vec![0xE2], vec![1]),
            Transaction::write(0x08, vec![0x32, 128]),
            Transaction::write_read(0x08, vec![0xE0], vec![0xB0, 0x04, 2, 1, 0]),
            Transaction::write_read(0x08, vec![0xF0], vec![0xA1]),
        ]);
        for (cmd, text) in [
            (Cmd::Speed(Axis::Move, 50), "Move +50 %"),
            (Cmd::Fire(128), "fired a 128 ms pulse"),
            (Cmd::Battery, "battery 12.00 V (LiPo2S), relay closed, Ok"),
            (
                Cmd::Status,
                "status 0xa1: CANNON_READY BATTERY_RELAY EMERGENCY_STOP",
            ),
        ] {
            assert_eq!(lines(&mut hull, &cmd), Ok(vec![text.to_string()]));
        }
        hull.destroy().done();
    }

    #[test]
    fn telemetry_watch_notices_a_reboot() {
        let mut a = [0u8; 16];
        a[15] = 5;
        let mut b = [0u8; 16];
        b[15] = 0;
        let mut hull = driver(&[
            Transaction::write_read(0x08, vec![0xEF], a.to_vec()),
            Transaction::write_read(0x08, vec![0xEF], b.to_vec()),
        ]);
        let cmd = Cmd::Telemetry {
            watch: true,
            interval_ms: 20,
            count: Some(2),
            v1: true,
        };
        let out = lines(&mut hull, &cmd).unwrap();
        assert_eq!(out.len(), 3, "{out:?}");
        assert!(out[0].starts_with("seq   5"), "{out:?}");
        assert_eq!(out[1], "controller rebooted (sequence 0)");
        assert!(out[2].starts_with("seq   0"), "{out:?}");
        hull.destroy().done();
    }

    #[test]
    fn fire_refuses_when_not_ready() {
        let mut hull = driver(&[Transaction::write_read(0x08, vec![0xE2], vec![0])]);
        assert!(lines(&mut hull, &Cmd::Fire(10)).is_err());
        hull.destroy().done();
    }

    /// 0xF2 as this crate's controller answers: 0.1.0, protocol 1, `caps`.
    fn version_script(caps: u16) -> Vec<Transaction> {
        let [c0, c1] = caps.to_le_bytes();
        vec![
            Transaction::write(0x08, vec![0xF2]),
            Transaction::read(0x08, vec![0xF2, b'H', b'C', 0, 1, 0, 1, c0, c1]),
        ]
    }

    /// 0xF2 as a plain v1 controller answers: its status byte, then zeros, at every read.
    fn v1_version_script() -> Vec<Transaction> {
        let mut v = vec![Transaction::write(0x08, vec![0xF2])];
        for _ in 0..3 {
            v.push(Transaction::read(0x08, vec![0x21, 0, 0, 0, 0, 0, 0, 0, 0]));
        }
        v
    }

    #[test]
    fn version_of_an_extended_and_of_a_v1_controller() {
        let mut script = version_script(0x01FF);
        script.extend(v1_version_script());
        let mut hull = driver(&script);
        let out = lines(&mut hull, &Cmd::Version).unwrap();
        assert_eq!(out.len(), 1);
        assert!(
            out[0].starts_with("firmware 0.1.0, protocol 1, capabilities 0x01ff: PEC PARAMS_16"),
            "{out:?}"
        );
        let out = lines(&mut hull, &Cmd::Version).unwrap();
        assert!(out[0].contains("plain v1 controller"), "{out:?}");
        hull.destroy().done();
    }

    #[test]
    fn diag_counters_options_arm_disarm() {
        let mut script = version_script(0x01FF);
        let mut diag = vec![0xF1];
        diag.extend_from_slice(b"HC0.1.0 S21 E0 B1201 U42");
        diag.resize(32, 0);
        script.push(Transaction::write(0x08, vec![0xF1]));
        script.push(Transaction::read(0x08, diag));
        script.extend(version_script(0x01FF));
        let mut counters = vec![0xF3];
        counters.extend_from_slice(&1500u32.to_le_bytes());
        for w in [40u16, 1, 2, 3, 4, 5, 6, 7, 8, 9] {
            counters.extend_from_slice(&w.to_le_bytes());
        }
        counters.extend_from_slice(&[3, 1]);
        script.push(Transaction::write(0x08, vec![0xF3]));
        script.push(Transaction::read(0x08, counters));
        // options: the peek finds 0xF3 selected, so probe and write 0xF4.
        script.push(Transaction::read(0x08, vec![0xF3, 0xDC, 5, 0, 0, 40, 0]));
        script.extend(version_script(0x01FF));
        script.push(Transaction::write(0x08, vec![0xF4]));
        script.push(Transaction::read(0x08, vec![0xF4, 1, 0xF4, 1, 1, 0, 0]));
        // options again: the peek finds 0xF4, which shows the link lost.
        script.push(Transaction::read(0x08, vec![0xF4, 1, 0xF4, 1, 1, 0, 1]));
        script.extend(version_script(0x01FF));
        script.push(Transaction::write(0x08, vec![0x33, 1]));
        script.extend(version_script(0x01FF));
        script.push(Transaction::write(0x08, vec![0x33, 0]));
        let mut hull = driver(&script);
        assert_eq!(
            lines(&mut hull, &Cmd::Diagnostics),
            Ok(vec!["diagnostics: HC0.1.0 S21 E0 B1201 U42".to_string()])
        );
        let out = lines(&mut hull, &Cmd::Counters).unwrap();
        assert_eq!(
            out,
            vec![
                "uptime 1.500 s, frames 40",
                "rejected: unknown code 1, wrong length 2, out of range 3, PEC 4",
                "ignored in E-stop 5, fire ignored 6, I2C timeouts 7, link losses 8, refused 9",
                "reset cause 3 (watchdog), watchdog resets 1",
            ]
        );
        assert_eq!(
            lines(&mut hull, &Cmd::Options),
            Ok(vec![
                "PEC mandatory on, link timeout 500 ms, arming required on, armed no, link lost no"
                    .to_string()
            ])
        );
        assert!(lines(&mut hull, &Cmd::Options).unwrap()[0].ends_with("link lost yes"));
        assert!(lines(&mut hull, &Cmd::Arm(true)).unwrap()[0].starts_with("armed"));
        assert_eq!(
            lines(&mut hull, &Cmd::Arm(false)),
            Ok(vec!["disarmed".to_string()])
        );
        hull.destroy().done();
    }

    #[test]
    fn extension_commands_say_what_the_controller_lacks() {
        let mut script = v1_version_script();
        script.extend(version_script(0x0001 | 0x0040)); // PEC and options, no arming
        let mut hull = driver(&script);
        let e = lines(&mut hull, &Cmd::Counters).unwrap_err();
        assert!(e.contains("plain v1 controller"), "{e}");
        let e = lines(&mut hull, &Cmd::Arm(true)).unwrap_err();
        assert!(e.contains("lacks ARMING"), "{e}");
        hull.destroy().done();
    }

    #[test]
    fn telemetry_watch_uses_the_telemetry_set_when_there_is_one() {
        let mut script = version_script(0x01FF);
        script.push(Transaction::write(0x08, vec![0x50, 0xFF, 0x03, 0x9D]));
        let set = |uptime: u32| {
            let mut v = vec![0xE5, 0xFF, 0x03, 0x21, 0xB1, 0x04, 0, 0, 0, 0, 0];
            v.extend_from_slice(&[0xCE, 50, 1, 0xFF, 2, 9, 0]);
            v.extend_from_slice(&uptime.to_le_bytes());
            v.push(1);
            assert_eq!(v.len(), 23);
            v
        };
        for up in [12_345u32, 12_845, 40] {
            script.push(Transaction::write(0x08, vec![0xE5]));
            script.push(Transaction::read(0x08, set(up)));
        }
        let mut hull = driver(&script);
        let cmd = Cmd::Telemetry {
            watch: true,
            interval_ms: 500,
            count: Some(3),
            v1: false,
        };
        let out = lines(&mut hull, &cmd).unwrap();
        assert_eq!(out.len(), 4, "{out:?}");
        assert_eq!(
            out[0],
            "up    12.345 s  battery 12.01 V Ok  pos 0,0  tracks L-50 R+50  turret rot +1 elev -1  \
             gps Fix3D sats 9  last error 0  cannon ready  [CANNON_READY BATTERY_RELAY]"
        );
        assert!(out[1].starts_with("up    12.845 s"), "{out:?}");
        assert_eq!(out[2], "controller rebooted (uptime went back)");
        assert!(out[3].starts_with("up     0.040 s"), "{out:?}");
        hull.destroy().done();
    }

    #[test]
    fn telemetry_falls_back_to_all_sensors_on_a_v1_controller() {
        let mut script = v1_version_script();
        let mut a = [0u8; 16];
        a[15] = 5;
        script.push(Transaction::write_read(0x08, vec![0xEF], a.to_vec()));
        let mut hull = driver(&script);
        let cmd = Cmd::Telemetry {
            watch: false,
            interval_ms: 500,
            count: None,
            v1: false,
        };
        let out = lines(&mut hull, &cmd).unwrap();
        assert_eq!(out[0], "no telemetry set on this controller: reading 0xEF");
        assert!(out[1].starts_with("seq   5"), "{out:?}");
        hull.destroy().done();
    }
}
