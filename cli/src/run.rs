//! Running commands: a [`Connection`] over any `embedded-hal` bus, and [`main_with`], the whole
//! program over given arguments and streams (what the `hull` binary calls).
//!
//! Every transaction waits for the spec's 20 ms command spacing first (the driver's
//! `with_spacing` on the connection's clock, `wait_for_spacing` through its delay). Extension
//! commands and queries probe the controller (0xF2) once first, so that one it lacks fails
//! with a clear message instead of going unanswered; v1 commands and queries never probe.

use std::io::{self, BufRead, Write};

use clap::Parser;
use embedded_hal::delay::DelayNs;
use embedded_hal::i2c::I2c;
use hull_controller::driver::{Clock, Error, HullController, Paced};
use hull_controller::wire::response::{TelemetryFields, Version};
use hull_controller::wire::{Axis, Light, LightMode, Status};
use serde_json::{json, Map, Value};

use crate::cli::{Cli, Command, Setting, ShellLine, Watch};
use crate::errors::{driver_failure, Failure};
use crate::report::Report;
use crate::sim::VirtualHull;

/// Where results go: text lines, or one JSON object per line.
pub struct Output<'a> {
    /// JSON instead of text.
    pub json: bool,
    /// The stream.
    pub out: &'a mut dyn Write,
}

impl Output<'_> {
    /// Prints one result and flushes (a watch shows each as it comes).
    pub fn emit(&mut self, r: &Report) -> Result<(), Failure> {
        let written = if self.json {
            writeln!(self.out, "{}", r.json())
        } else {
            writeln!(self.out, "{}", r.text())
        };
        written
            .and_then(|()| self.out.flush())
            .map_err(|e| Failure::bus(format!("cannot write the output: {e}")))
    }
}

/// A driver on a bus, with its spacing clock and its delay.
pub struct Connection<I, C, D> {
    hull: HullController<I, Paced<C>>,
    delay: D,
    address: u8,
}

fn done(command: &str, text: String, args: Value) -> Report {
    let args = match args {
        Value::Object(m) => m,
        _ => Map::new(),
    };
    Report::Done {
        command: command.into(),
        text,
        args,
    }
}

fn axis_name(axis: Axis) -> &'static str {
    match axis {
        Axis::Move => "move",
        Axis::Turn => "turn",
        Axis::Rotate => "rotate",
        Axis::Elevate => "elevate",
    }
}

fn light_name(light: Light) -> &'static str {
    match light {
        Light::Front => "front",
        Light::Rear => "rear",
    }
}

fn mode_name(mode: LightMode) -> &'static str {
    match mode {
        LightMode::Off => "off",
        LightMode::On => "on",
        LightMode::Blink => "blink",
    }
}

impl<I: I2c, C: Clock, D: DelayNs> Connection<I, C, D> {
    /// A connection with the driver at `address`, PEC as asked, spacing on `clock`.
    pub fn new(i2c: I, address: u8, pec: bool, clock: C, delay: D) -> Self {
        let mut hull = HullController::new_with_address(i2c, address);
        hull.enable_pec(pec);
        Connection {
            hull: hull.with_spacing(clock),
            delay,
            address,
        }
    }

    /// The driver.
    pub fn driver(&mut self) -> &mut HullController<I, Paced<C>> {
        &mut self.hull
    }

    /// Hands the driver back (and with it the bus, through `destroy`).
    pub fn into_driver(self) -> HullController<I, Paced<C>> {
        self.hull
    }

    fn fail(&self, e: Error<I::Error>) -> Failure {
        driver_failure(e, self.address)
    }

    /// Waits for the spacing, then makes one driver call.
    fn call<T>(
        &mut self,
        f: impl FnOnce(&mut HullController<I, Paced<C>>, &mut D) -> Result<T, Error<I::Error>>,
    ) -> Result<T, Failure> {
        self.hull.wait_for_spacing(&mut self.delay);
        let r = f(&mut self.hull, &mut self.delay);
        r.map_err(|e| self.fail(e))
    }

    /// Probes the controller (0xF2) unless this connection already has: `Err` for a plain v1
    /// controller, which has none of the extensions `what` needs.
    pub fn probe(&mut self, what: &str) -> Result<Option<Version>, Failure> {
        if self.hull.capabilities().is_some() {
            return Ok(None);
        }
        match self.call(|h, d| h.probe(d))? {
            Some(v) => Ok(Some(v)),
            None => Err(Failure::protocol(format!(
                "{what}: no answer to 0xF2, a plain v1 controller without the extensions"
            ))
            .because("unsupported")),
        }
    }

    /// One query's result.
    fn query(&mut self, cmd: &Command) -> Result<Report, Failure> {
        Ok(match cmd {
            Command::Status(_) => Report::Status(self.call(|h, _| h.status())?),
            Command::Battery(_) => Report::Battery(self.call(|h, _| h.battery())?),
            Command::Position(_) => Report::Position(self.call(|h, _| h.position())?),
            Command::Cannon(_) => Report::Cannon(self.call(|h, _| h.cannon_ready())?),
            Command::Gps { precise: false, .. } => Report::Gps(self.call(|h, _| h.gps())?),
            Command::Gps { precise: true, .. } => {
                self.probe("gps --precise")?;
                Report::GpsPrecise(self.call(|h, d| h.gps_precise(d))?)
            }
            Command::Sensors(_) => Report::Sensors(self.call(|h, _| h.all_sensors())?),
            Command::Telemetry { fields, .. } => {
                self.probe("telemetry")?;
                let wanted = if fields.is_empty() {
                    TelemetryFields::all()
                } else {
                    fields
                        .iter()
                        .fold(TelemetryFields::empty(), |m, f| m | f.bit())
                };
                if self.hull.telemetry_fields() != Some(wanted) {
                    self.call(|h, _| h.select_telemetry(wanted))?;
                }
                Report::Telemetry(self.call(|h, d| h.telemetry(d))?)
            }
            Command::Version(_) => {
                let v = self.call(|h, d| h.version(d))?;
                Report::Version(v)
            }
            Command::Diag(_) => {
                self.probe("diag")?;
                let text = self.call(|h, d| h.diagnostics(d))?;
                Report::Diagnostics(text.as_str().to_string())
            }
            Command::Counters(_) => {
                self.probe("counters")?;
                Report::Counters(self.call(|h, d| h.counters(d))?)
            }
            Command::Options(_) => {
                // A plain read first: while 0xF4 is still selected (the last query was
                // 0xF4), it shows `link lost` as it is; writing the query would restore a
                // lost link first.
                match self.call(|h, _| h.peek_options()) {
                    Ok(o) => Report::Options(o),
                    Err(_) => {
                        self.probe("options")?;
                        Report::Options(self.call(|h, d| h.options(d))?)
                    }
                }
            }
            _ => return Err(Failure::usage("not a query")),
        })
    }

    fn watch_of(cmd: &Command) -> Option<Watch> {
        match cmd {
            Command::Status(w)
            | Command::Battery(w)
            | Command::Position(w)
            | Command::Cannon(w)
            | Command::Sensors(w)
            | Command::Version(w)
            | Command::Diag(w)
            | Command::Counters(w)
            | Command::Options(w) => Some(*w),
            Command::Gps { watch, .. } | Command::Telemetry { watch, .. } => Some(*watch),
            _ => None,
        }
    }

    /// Runs one command or query (a query as often as its `--watch` says), printing each
    /// result to `out`.
    pub fn run(&mut self, cmd: &Command, out: &mut Output<'_>) -> Result<(), Failure> {
        if let Some(watch) = Self::watch_of(cmd) {
            let results = watch.results();
            let mut i = 0u64;
            let mut last: Option<Report> = None;
            while results.map_or(true, |n| i < n) {
                if i > 0 {
                    self.delay.delay_ms(watch.watch.unwrap_or(0));
                }
                let r = self.query(cmd)?;
                if let Some(notice) = rebooted(last.as_ref(), &r) {
                    out.emit(&Report::Notice(notice.into()))?;
                }
                out.emit(&r)?;
                last = Some(r);
                i += 1;
            }
            return Ok(());
        }
        let r = self.command(cmd)?;
        out.emit(&r)
    }

    /// One command (not a query).
    fn command(&mut self, cmd: &Command) -> Result<Report, Failure> {
        if let Some((axis, m)) = cmd.axis() {
            let name = axis_name(axis);
            if m.percent.fractional && !m.fine {
                return Err(Failure::usage(format!(
                    "{name}: {} % has decimals; the 8-bit command takes whole percent (add \
                     --fine for the 16-bit one)",
                    f64::from(m.percent.centi) / 100.0
                )));
            }
            if let Some(ms) = m.failsafe {
                self.probe("--failsafe")?;
                self.call(|h, _| h.set_link_timeout_ms(ms))?;
            }
            let text = if m.fine {
                self.probe("--fine")?;
                self.call(|h, _| h.set_speed16_centi(axis, m.percent.centi))?;
                format!("{axis:?} {:+.2} %", f64::from(m.percent.centi) / 100.0)
            } else {
                let pct = (m.percent.centi / 100) as i8;
                self.call(|h, _| h.set_speed_percent(axis, pct))?;
                format!("{axis:?} {pct:+} %")
            };
            let text = match m.failsafe {
                Some(ms) => format!("{text} (link-loss timeout {ms} ms)"),
                None => text,
            };
            return Ok(done(
                name,
                text,
                json!({
                    "percent": f64::from(m.percent.centi) / 100.0,
                    "fine": m.fine,
                    "failsafe_ms": m.failsafe,
                }),
            ));
        }
        Ok(match *cmd {
            Command::Stop => {
                for axis in [Axis::Move, Axis::Turn, Axis::Rotate, Axis::Elevate] {
                    self.call(|h, _| h.set_speed_percent(axis, 0))?;
                }
                done("stop", "every motion 0 %".into(), json!({}))
            }
            Command::Laser { state } => {
                self.call(|h, _| h.laser(state.on()))?;
                done(
                    "laser",
                    format!("laser {}", if state.on() { "on" } else { "off" }),
                    json!({ "on": state.on() }),
                )
            }
            Command::Ir { state } => {
                self.call(|h, _| h.ir(state.on()))?;
                done(
                    "ir",
                    format!("IR {}", if state.on() { "on" } else { "off" }),
                    json!({ "on": state.on() }),
                )
            }
            Command::Fire { ms } => {
                if !self.call(|h, _| h.cannon_ready())? {
                    return Err(Failure::protocol(
                        "cannon not ready (cooling down, firing, disarmed or E-stop): not fired",
                    ));
                }
                self.call(|h, _| h.fire(ms))?;
                done(
                    "fire",
                    format!("fired a {ms} ms pulse"),
                    json!({ "ms": ms }),
                )
            }
            Command::Lights { which, mode } => {
                let (light, mode) = (Light::from(which), LightMode::from(mode));
                self.call(|h, _| h.lights(light, mode))?;
                done(
                    "lights",
                    format!("{light:?} lights {mode:?}"),
                    json!({ "which": light_name(light), "mode": mode_name(mode) }),
                )
            }
            Command::Estop => {
                self.call(|h, _| h.emergency_stop())?;
                done(
                    "estop",
                    "E-stop latched: every output off until resume".into(),
                    json!({}),
                )
            }
            Command::Resume => {
                self.call(|h, _| h.resume())?;
                let s = self.call(|h, _| h.status())?;
                if s.contains(Status::EMERGENCY_STOP) {
                    return Err(Failure::protocol(
                        "still in E-stop: a battery voltage fault holds the latch",
                    ));
                }
                done(
                    "resume",
                    "resumed: targets stay 0 until new commands".into(),
                    json!({}),
                )
            }
            Command::Arm | Command::Disarm => {
                let on = *cmd == Command::Arm;
                let name = if on { "arm" } else { "disarm" };
                self.probe(name)?;
                if on {
                    self.call(|h, _| h.arm())?;
                } else {
                    self.call(|h, _| h.disarm())?;
                }
                let text = if on {
                    "armed (cannon and laser enabled while arming is required)"
                } else {
                    "disarmed"
                };
                done(name, text.into(), json!({}))
            }
            Command::Set(setting) => {
                self.probe("set")?;
                match setting {
                    Setting::PecRequired { state } => {
                        self.call(|h, _| h.set_pec_required(state.on()))?;
                        done(
                            "set pec-required",
                            format!("PEC mandatory {}", if state.on() { "on" } else { "off" }),
                            json!({ "on": state.on() }),
                        )
                    }
                    Setting::LinkTimeout { ms } => {
                        self.call(|h, _| h.set_link_timeout_ms(ms.0))?;
                        let text = match ms.0 {
                            0 => "link-loss timeout off".to_string(),
                            ms => format!("link-loss timeout {ms} ms"),
                        };
                        done("set link-timeout", text, json!({ "ms": ms.0 }))
                    }
                    Setting::ArmingRequired { state } => {
                        self.call(|h, _| h.set_arming_required(state.on()))?;
                        done(
                            "set arming-required",
                            format!(
                                "arming required {} (disarmed)",
                                if state.on() { "on" } else { "off" }
                            ),
                            json!({ "on": state.on() }),
                        )
                    }
                }
            }
            Command::Wait { ms } => {
                self.delay.delay_ms(ms);
                done("wait", format!("waited {ms} ms"), json!({ "ms": ms }))
            }
            Command::Shell => return Err(Failure::usage("`shell` inside a shell")),
            _ => return Err(Failure::usage("not a command")),
        })
    }

    /// `hull shell`: one command a line from `input`, until its end or the first failure.
    pub fn shell(&mut self, input: &mut dyn BufRead, out: &mut Output<'_>) -> Result<(), Failure> {
        let mut line = String::new();
        let mut n = 0usize;
        loop {
            line.clear();
            n += 1;
            let read = input
                .read_line(&mut line)
                .map_err(|e| Failure::bus(format!("cannot read stdin: {e}")))?;
            if read == 0 {
                return Ok(());
            }
            let code = line.split('#').next().unwrap_or("");
            let words: Vec<&str> = code.split_whitespace().collect();
            if words.is_empty() {
                continue;
            }
            let parsed = ShellLine::try_parse_from(&words).map_err(|e| {
                let text = e.render().to_string();
                let first = text.lines().next().unwrap_or("bad command").to_string();
                Failure::usage(format!("line {n}: {}", first.trim_start_matches("error: ")))
            })?;
            self.run(&parsed.command, out).map_err(|mut f| {
                f.message = format!("line {n}: {}", f.message);
                f
            })?;
        }
    }
}

/// A notice when the controller rebooted between two results of a watch.
fn rebooted(last: Option<&Report>, now: &Report) -> Option<&'static str> {
    match (last?, now) {
        (Report::Sensors(_), Report::Sensors(a)) if a.sequence == 0 => {
            Some("controller rebooted (sequence 0)")
        }
        (Report::Telemetry(a), Report::Telemetry(b)) => match (a.uptime_ms, b.uptime_ms) {
            (Some(before), Some(now)) if now < before => {
                Some("controller rebooted (uptime went back)")
            }
            _ => None,
        },
        (Report::Counters(a), Report::Counters(b)) if b.uptime_ms < a.uptime_ms => {
            Some("controller rebooted (uptime went back)")
        }
        _ => None,
    }
}

fn report_failure(f: &Failure, json: bool, err: &mut dyn Write) {
    let _ = if json {
        writeln!(err, "{}", f.json())
    } else {
        writeln!(err, "hull: {f}")
    };
}

fn run_connection<I: I2c, C: Clock, D: DelayNs>(
    connection: &mut Connection<I, C, D>,
    cli: &Cli,
    stdin: &mut dyn BufRead,
    out: &mut Output<'_>,
) -> Result<(), Failure> {
    match cli.command {
        Command::Shell => connection.shell(stdin, out),
        ref cmd => connection.run(cmd, out),
    }
}

#[cfg(target_os = "linux")]
fn run_bus(cli: &Cli, stdin: &mut dyn BufRead, out: &mut Output<'_>) -> Result<(), Failure> {
    let i2c = linux_embedded_hal::I2cdev::new(&cli.bus)
        .map_err(|e| crate::errors::open_failure(&cli.bus, &io::Error::from(e)))?;
    let start = std::time::Instant::now();
    let clock = move || start.elapsed().as_millis() as u32;
    let mut connection =
        Connection::new(i2c, cli.address, cli.pec, clock, linux_embedded_hal::Delay);
    run_connection(&mut connection, cli, stdin, out)
}

#[cfg(not(target_os = "linux"))]
fn run_bus(cli: &Cli, _stdin: &mut dyn BufRead, _out: &mut Output<'_>) -> Result<(), Failure> {
    Err(Failure::bus(format!(
        "cannot open {}: the I2C bus is reached through Linux's i2c-dev only",
        cli.bus
    ))
    .with_hint("use --virtual to try the commands on a simulated controller"))
}

/// The whole program: parses `args` (the program name first), runs the command on the bus or
/// the virtual hull, prints results to `stdout` and failures to `stderr`, and returns the exit
/// code (cli/README.md, "Exit status").
pub fn main_with(
    args: impl IntoIterator<Item = String>,
    stdin: &mut dyn BufRead,
    stdout: &mut dyn Write,
    stderr: &mut dyn Write,
) -> u8 {
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let text = e.render().to_string();
            let code = e.exit_code();
            let _ = if code == 0 {
                write!(stdout, "{text}")
            } else {
                write!(stderr, "{text}")
            };
            return u8::try_from(code).unwrap_or(2);
        }
    };
    let mut out = Output {
        json: cli.json,
        out: stdout,
    };
    let result = if cli.virtual_hull {
        let vh = VirtualHull::new();
        let mut connection = Connection::new(vh.clone(), cli.address, cli.pec, vh.clock(), vh);
        run_connection(&mut connection, &cli, stdin, &mut out)
    } else {
        run_bus(&cli, stdin, &mut out)
    };
    match result {
        Ok(()) => 0,
        Err(f) => {
            report_failure(&f, cli.json, stderr);
            f.code
        }
    }
}

/// Reads all of stdin for `hull shell`; a convenience for the binary.
pub fn stdin_lock() -> io::StdinLock<'static> {
    io::stdin().lock()
}
