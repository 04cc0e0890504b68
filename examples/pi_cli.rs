//! `pi_cli`: the hull controller from a Raspberry Pi's command line, through the crate's
//! driver (`hull_controller::driver::HullController`) over `linux-embedded-hal`'s `I2cdev`.
//!
//! It shows the driver on real hardware: one command or query per run, typed values printed,
//! optional PEC (`--pec`), and the spec's 20 ms command spacing kept by the driver
//! (`with_spacing` on a monotonic clock, `wait_for_spacing` sleeping the thread).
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
//! cargo run --example pi_cli -- telemetry --watch   # 0xEF twice a second, Ctrl-C stops
//! cargo run --example pi_cli -- --pec --bus /dev/i2c-1 --addr 0x08 status
//! ```
//!
//! `help` lists everything. The user needs access to `/dev/i2c-1` (group `i2c`). The exit
//! status is 0 on success, 1 on a bus or PEC error, 2 on a usage error.

use std::fmt::Write as _;
use std::process::ExitCode;

use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;
use hull_controller::driver::{Clock, HullController, Paced};
use hull_controller::wire::response::AllSensors;
use hull_controller::wire::{Axis, Light, LightMode, Status};

const USAGE: &str = "\
usage: pi_cli [--bus PATH] [--addr ADDR] [--pec] COMMAND

options:
  --bus PATH     I2C bus device (default /dev/i2c-1)
  --addr ADDR    controller address, decimal or 0x.. (default 0x08)
  --pec          SMBus PEC on every write and read (PROTOCOL.md §5)

commands:
  status                        status flags (0xF0)
  battery                       battery voltage, type, relay, state (0xE0)
  position                      X, Y (0xE1)
  cannon                        is the cannon ready (0xE2)
  gps                           GPS fix (0xE3)
  telemetry [--watch [--interval MS] [--count N]]
                                all sensors (0xEF), once or repeatedly
  move PCT | turn PCT           tracks, -100..100 (0x20, 0x21)
  rotate PCT | elevate PCT      turret, -100..100 (0x10, 0x11)
  laser on|off | ir on|off      (0x30, 0x31)
  fire MS                       cannon pulse of 1..255 ms (0x32)
  lights front|rear off|on|blink   (0x40, 0x41)
  estop | resume                emergency stop / resume (0xFF)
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
    },
    Speed(Axis, i8),
    Laser(bool),
    Ir(bool),
    Fire(u8),
    Lights(Light, LightMode),
    EmergencyStop,
    Resume,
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
            let (mut watch, mut interval_ms, mut count) = (false, 500, None);
            let mut i = rest.iter();
            while let Some(a) = i.next() {
                match a.as_str() {
                    "--watch" => watch = true,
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
    let err = |e: hull_controller::driver::Error<I::Error>| e.to_string();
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
        } => {
            // Once, N times, or until Ctrl-C; each line printed as it comes.
            let n = if watch { count } else { Some(1) };
            let mut i = 0u32;
            while n.map_or(true, |n| i < n) {
                if i > 0 {
                    delay.delay_ms(interval_ms);
                    hull.wait_for_spacing(delay);
                }
                let a = hull.all_sensors().map_err(err)?;
                if i > 0 && a.sequence == 0 {
                    print("controller rebooted (sequence 0)");
                }
                print(&telemetry_line(&a));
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
                count: None
            })
        );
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
}
