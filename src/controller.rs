//! The controller: protocol v1's state, fed with decoded frames and `tick(now)`, rendering
//! every response into a [`Responses`] snapshot.
//!
//! [`Hull`] wires a [`Controller`], a [`Target`] and a board's [`Hardware`] together for a
//! single thread of control (the host model, tests, a polled board). Interrupt-driven boards
//! use the parts directly: the interrupt feeds the [`Target`], the main loop takes its frames,
//! calls [`Controller::handle`] and [`Controller::tick`], and installs
//! [`Controller::render`]'s snapshot while the bus is idle.
//!
//! # Guarantees
//!
//! No method panics, on any frame or event sequence (the `controller` fuzz target checks this
//! together with the E-stop invariant: after `FF 00` every motor duty is 0 until resume and a
//! new command).

use crate::config::{Config, ConfigError, ConfigSource, ConstConfig, Fixed};
use crate::hw::{Hardware, Motor, Output, ResetCause};
#[cfg(feature = "ext")]
use crate::machines::LinkWatch;
use crate::machines::{
    BatteryEvent, BatteryMonitor, Blinker, BusWatch, Cannon, Motion, Supervisor,
};
use crate::scale::{duty_of, CompensationFor, Duty};
#[cfg(feature = "ext")]
use crate::target::EXT_LEN;
use crate::target::{BusEvent, RawFrame, ReadNotes, Responses, Target};
use crate::time::{lateness, poll_schedule, Duration, Instant};
use crate::wire::response::{self, AllSensors, Capabilities, FixType, Gps, Position, Version};
#[cfg(feature = "ext")]
use crate::wire::response::{CountersReport, GpsPrecise, Options, Telemetry, TelemetryFields};
#[cfg(not(feature = "ext"))]
use crate::wire::{self, Axis, WireScale};
use crate::wire::{Command, DecodeError, ErrorCode, Light, LightMode, Status};
#[cfg(feature = "ext")]
use crate::wire::{Query, Setting};

const fn parse_u8(s: &str) -> u8 {
    let b = s.as_bytes();
    let mut v: u8 = 0;
    let mut i = 0;
    while i < b.len() {
        v = v.wrapping_mul(10).wrapping_add(b[i].wrapping_sub(b'0'));
        i += 1;
    }
    v
}

/// What 0xF2 reports (`ext` builds; without `ext` 0xF2 is an unknown command): this crate's
/// version, protocol 1, every extension.
pub const VERSION: Version = Version {
    major: parse_u8(env!("CARGO_PKG_VERSION_MAJOR")),
    minor: parse_u8(env!("CARGO_PKG_VERSION_MINOR")),
    patch: parse_u8(env!("CARGO_PKG_VERSION_PATCH")),
    protocol: 1,
    capabilities: Capabilities::all(),
};

/// Counters of what the controller saw since reset (for diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Counters {
    /// Valid frames obeyed or ignored by rule.
    pub frames: u16,
    /// Frames rejected, by cause: unknown code, wrong length, out of range, PEC mismatch.
    pub rejected: [u16; 4],
    /// Actuator commands ignored because the E-stop latch was set.
    pub ignored_in_estop: u16,
    /// Fire commands ignored because the cannon was not ready.
    pub fire_ignored: u16,
    /// Transactions abandoned after the I2C timeout.
    pub bus_timeouts: u16,
    /// Writes the target refused on the bus (NACKed) because its queue was full.
    pub refused: u16,
    /// Link-loss failsafe activations.
    pub link_losses: u16,
}

/// What a frame did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Outcome {
    /// Obeyed (or, for a query, selected).
    Done(Command),
    /// Valid, but ignored by rule: in E-stop, or the cannon was not ready, or a resume held
    /// by a voltage fault. Counted; no error.
    Ignored(Command),
    /// Rejected: error latched and counted.
    Rejected(DecodeError),
}

/// The levels of every output now.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct OutputLevels {
    /// Duty of each motor, in [`Motor::ALL`] order.
    pub duty: [Duty; 4],
    /// Level of each switched output, in [`Output::ALL`] order.
    pub switches: [bool; 6],
}

impl OutputLevels {
    /// The duty of one motor.
    pub fn motor(&self, m: Motor) -> Duty {
        self.duty[m.index()]
    }

    /// The level of one output.
    pub fn output(&self, o: Output) -> bool {
        self.switches[o.index()]
    }
}

/// The hull controller's protocol state. See the module docs.
///
/// `C` is where it reads its [`Config`]: a value it keeps ([`Controller::new`]), or a constant
/// ([`Controller::fixed`], a [`Fixed`]) whose thresholds and intervals the compiler folds.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Controller<C = Config> {
    config: C,
    estop: bool,
    motion: Motion,
    duty: [Duty; 4],
    laser: bool,
    ir: bool,
    lights: [LightMode; 2],
    blinker: Blinker,
    cannon: Cannon,
    battery: BatteryMonitor,
    /// The next motor tick (`None`: due at the first tick), every `config.motor_interval_ms`.
    motor_next: Option<Instant>,
    supervisor: Supervisor,
    bus_watch: BusWatch,
    /// What the position and GPS sources gave at the last tick.
    sources: Sources,
    error_latched: bool,
    /// Errors latched so far (wrapping): a status read clears the latch only when the snapshot
    /// it read had seen every one of them.
    error_epoch: u8,
    last_error: ErrorCode,
    reset_cause: ResetCause,
    #[cfg(feature = "ext")]
    ext: Extensions,
    started: Option<Instant>,
    now: Instant,
}

/// What the position and GPS sources gave.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
struct Sources {
    position: Position,
    gps: Gps,
}

/// The state of the extensions (docs/protocol.md §5–7), `ext` feature only.
#[cfg(feature = "ext")]
#[derive(Debug, Clone)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
struct Extensions {
    counters: Counters,
    pec_required: bool,
    arming_required: bool,
    armed: bool,
    link_timeout: crate::wire::LinkTimeout,
    link: LinkWatch,
    telemetry: TelemetryFields,
    /// The extension query selected last: its response is the one rendered.
    selected: Option<Query>,
    gps_precise: GpsPrecise,
}

impl Controller {
    /// A controller with every output off, coming up after a reset of `reset_cause`
    /// (a watchdog reset is reported as error 7, docs/protocol.md §3–4).
    ///
    /// A `const fn`: a board can build its controller at compile time (a `static`, whose
    /// initial bytes the startup code copies; no constructor code) with
    /// [`ResetCause::PowerOn`] and report the cause it reads at run time with
    /// [`Controller::set_reset_cause`].
    pub const fn new(config: Config, reset_cause: ResetCause) -> Result<Controller, ConfigError> {
        Controller::build(config, config, reset_cause)
    }
}

impl<K: ConstConfig> Controller<Fixed<K>> {
    /// A controller whose configuration is `K::CONFIG`, a constant: otherwise as
    /// [`Controller::new`] (the configuration is checked the same way). Built in a `const` or
    /// `static`, a bad configuration fails the build.
    pub const fn fixed(reset_cause: ResetCause) -> Result<Controller<Fixed<K>>, ConfigError> {
        Controller::build(Fixed::new(), K::CONFIG, reset_cause)
    }
}

impl<C: ConfigSource> Controller<C> {
    /// The controller of [`Controller::new`], reading its configuration from `source`, whose
    /// configuration is `config`.
    const fn build(
        source: C,
        config: Config,
        reset_cause: ResetCause,
    ) -> Result<Controller<C>, ConfigError>
    where
        C: Copy,
    {
        if let Err(e) = config.check() {
            return Err(e);
        }
        let watchdog = matches!(reset_cause, ResetCause::Watchdog);
        Ok(Controller {
            config: source,
            estop: false,
            motion: Motion::new(),
            duty: [Duty::ZERO; 4],
            laser: false,
            ir: false,
            lights: [LightMode::Off; 2],
            blinker: Blinker::new(),
            cannon: Cannon::new(),
            battery: BatteryMonitor::unscheduled(),
            motor_next: None,
            supervisor: Supervisor::new(),
            bus_watch: BusWatch::new(),
            sources: Sources {
                position: Position { x: 0, y: 0 },
                gps: Gps {
                    lat_centideg: 0,
                    lon_centideg: 0,
                    alt_m: 0,
                    fix: FixType::None,
                    satellites: 0,
                },
            },
            error_latched: watchdog,
            error_epoch: watchdog as u8,
            last_error: if watchdog {
                ErrorCode::WatchdogReset
            } else {
                ErrorCode::None
            },
            reset_cause,
            #[cfg(feature = "ext")]
            ext: Extensions {
                counters: Counters {
                    frames: 0,
                    rejected: [0; 4],
                    ignored_in_estop: 0,
                    fire_ignored: 0,
                    bus_timeouts: 0,
                    refused: 0,
                    link_losses: 0,
                },
                pec_required: false,
                arming_required: false,
                armed: false,
                link_timeout: crate::wire::LinkTimeout::OFF,
                link: LinkWatch::new(),
                telemetry: TelemetryFields::all(),
                selected: None,
                gps_precise: GpsPrecise {
                    lat_e7: 0,
                    lon_e7: 0,
                    alt_mm: 0,
                    fix: FixType::None,
                    satellites: 0,
                },
            },
            started: None,
            now: Instant::from_millis(0),
        })
    }

    /// Reports the cause of the reset this controller came up after, for one that
    /// [`Controller::new`] or [`Controller::fixed`] built with [`ResetCause::PowerOn`] at
    /// compile time: afterwards it is as that constructor with `reset_cause` would have made it
    /// (a watchdog reset latches error 7). Call it before the first frame or tick.
    pub fn set_reset_cause(&mut self, reset_cause: ResetCause) {
        self.reset_cause = reset_cause;
        if reset_cause == ResetCause::Watchdog {
            self.latch_error(ErrorCode::WatchdogReset);
        }
    }

    /// The configuration.
    #[inline(always)]
    pub fn config(&self) -> &Config {
        self.config.config()
    }

    fn cooldown(&self) -> Duration {
        Duration::from_millis(self.config().cannon_cooldown_ms as u32)
    }

    fn blink_half(&self) -> Duration {
        Duration::from_millis(self.config().blink_interval_ms as u32)
    }

    /// Counts in the diagnostics counters (**ext**; nothing without the `ext` feature).
    #[inline(always)]
    fn count(&mut self, _f: impl FnOnce(&mut Counters)) {
        #[cfg(feature = "ext")]
        _f(&mut self.ext.counters);
    }

    /// True when the weapons may act: armed, or arming not required (**ext**).
    #[inline(always)]
    fn weapons_free(&self) -> bool {
        #[cfg(feature = "ext")]
        return self.ext.armed || !self.ext.arming_required;
        #[cfg(not(feature = "ext"))]
        true
    }

    /// True while the link-loss failsafe holds (**ext**).
    #[inline(always)]
    fn link_lost_now(&self) -> bool {
        #[cfg(feature = "ext")]
        return self.ext.link.lost();
        #[cfg(not(feature = "ext"))]
        false
    }

    // One called copy for every place that latches an error (flash).
    #[inline(never)]
    fn latch_error(&mut self, code: ErrorCode) {
        self.error_latched = true;
        self.error_epoch = self.error_epoch.wrapping_add(1);
        self.last_error = code;
    }

    /// Decodes and obeys one received write, then drives the outputs (an E-stop acts at once).
    pub fn handle(&mut self, now: Instant, frame: &RawFrame, hw: &mut impl Hardware) -> Outcome {
        #[cfg(not(feature = "ext"))]
        let outcome = self.take_v1(now, frame);
        #[cfg(feature = "ext")]
        let outcome = self.take(now, frame);
        self.apply(hw);
        outcome
    }

    /// Protocol v1's `Controller::take`, fused: the write checked as its code and data byte
    /// ([`wire::check_v1`]) and obeyed from those ([`Controller::obey_v1`]), no [`Command`]
    /// built and matched again (on AVR, where the outcome goes unused and this is inlined into
    /// the main loop, 360 B less flash than `wire::decode` and `obey`).
    /// The tests compare it with `Controller::take` on every write.
    #[cfg(not(feature = "ext"))]
    #[inline(always)]
    fn take_v1(&mut self, now: Instant, frame: &RawFrame) -> Outcome {
        // Observed first: the check's result is not kept across the call (flash on AVR).
        self.observe(now);
        match wire::check_v1(frame.kept(), frame.len() as u8) {
            Err((error, e)) => {
                self.latch_error(error);
                Outcome::Rejected(e)
            }
            Ok((code, data)) => {
                let obeyed = self.obey_v1(now, code, data);
                let command = wire::v1_command(code, data, frame.is_empty());
                if obeyed {
                    Outcome::Done(command)
                } else {
                    Outcome::Ignored(command)
                }
            }
        }
    }

    /// `Controller::obey` for a write [`wire::check_v1`] accepted: false when it is ignored
    /// by rule.
    #[cfg(not(feature = "ext"))]
    #[inline(always)]
    fn obey_v1(&mut self, now: Instant, code: u8, data: u8) -> bool {
        // `FF 00`, `FF 01`: no actuator, they act in E-stop too.
        if code == 0xFF {
            if data == 0 {
                self.emergency_stop(now);
            } else if self.battery.fault() {
                return false;
            } else {
                self.estop = false;
            }
            return true;
        }
        // Of the codes `check_v1` accepts, those in 0x10..=0x41 drive an actuator (ignored in
        // E-stop); the others, a probe, the read pointer and the queries (the target selected
        // the response), do nothing.
        if !(0x10..=0x41).contains(&code) {
            return true;
        }
        if self.estop {
            return false;
        }
        match code {
            // `check_v1` let only 0 and 1 through: bit 0 is the switch (no compare: flash).
            0x30 => self.laser = data & 1 != 0,
            0x31 => self.ir = data & 1 != 0,
            0x32 if data == 0 => {}
            0x32 => {
                self.cannon.poll(now, self.cooldown());
                return self.cannon.fire(now, data).is_ok();
            }
            0x40 | 0x41 => {
                if let Some(mode) = LightMode::from_raw(data) {
                    self.set_light(now, wire::light_of(code), mode);
                }
            }
            // 0x10, 0x11, 0x20, 0x21.
            _ => {
                if let Some(w) = WireScale::new(data) {
                    // A match, not `wire::axis_of`: with the code known to be one of these
                    // four, 16 B less on AVR.
                    let axis = match code {
                        0x20 => Axis::Move,
                        0x21 => Axis::Turn,
                        0x10 => Axis::Rotate,
                        _ => Axis::Elevate,
                    };
                    self.motion.set(axis, w.to_percent());
                }
            }
        }
        true
    }

    /// Decodes and obeys one received write ([`Controller::handle`] but for the outputs).
    #[cfg(any(feature = "ext", test))]
    fn take(&mut self, now: Instant, frame: &RawFrame) -> Outcome {
        let decoded = frame.decode(self.config().address);
        #[cfg(feature = "ext")]
        let decoded = decoded.and_then(|f| {
            if self.ext.pec_required && !f.pec && f.command.needs_pec_when_required() {
                Err(DecodeError::PecMissing {
                    code: frame.kept().first().copied().unwrap_or(0),
                })
            } else {
                Ok(f)
            }
        });
        self.observe(now);
        match decoded {
            Err(e) => {
                let i = e.code() as usize - 1;
                self.count(|c| {
                    if let Some(c) = c.rejected.get_mut(i) {
                        *c = c.saturating_add(1);
                    }
                });
                self.latch_error(e.code());
                Outcome::Rejected(e)
            }
            Ok(f) => {
                self.count(|c| c.frames = c.frames.wrapping_add(1));
                #[cfg(feature = "ext")]
                self.ext.link.frame(now);
                self.obey(now, f.command)
            }
        }
    }

    #[cfg(any(feature = "ext", test))]
    fn obey(&mut self, now: Instant, command: Command) -> Outcome {
        if self.estop && command.is_actuator() {
            self.count(|c| c.ignored_in_estop = c.ignored_in_estop.saturating_add(1));
            return Outcome::Ignored(command);
        }
        match command {
            Command::Probe | Command::ReadPointer => {}
            #[cfg(feature = "ext")]
            Command::Select(q) => {
                if q.is_extension() {
                    self.ext.selected = Some(q);
                }
            }
            #[cfg(not(feature = "ext"))]
            Command::Select(_) => {}
            Command::Speed(axis, value) => self.motion.set(axis, value),
            #[cfg(feature = "ext")]
            Command::Speed16(axis, value) => self.motion.set(axis, value.to_percent()),
            #[cfg(feature = "ext")]
            Command::Arm(on) => self.ext.armed = on,
            #[cfg(feature = "ext")]
            Command::SelectTelemetry(fields) => self.ext.telemetry = fields,
            #[cfg(feature = "ext")]
            Command::Set(Setting::PecRequired(on)) => self.ext.pec_required = on,
            #[cfg(feature = "ext")]
            Command::Set(Setting::ArmingRequired(on)) => {
                self.ext.arming_required = on;
                self.ext.armed = false;
            }
            #[cfg(feature = "ext")]
            // The new timeout counts from this frame: `take` has just told the watch of it.
            Command::Set(Setting::LinkTimeout(t)) => self.ext.link_timeout = t,
            // Without `ext`, decode never makes these (their codes are unknown).
            #[cfg(not(feature = "ext"))]
            Command::Speed16(..)
            | Command::Arm(_)
            | Command::SelectTelemetry(_)
            | Command::Set(_) => return Outcome::Ignored(command),
            Command::Laser(on) => self.laser = on,
            Command::Ir(on) => self.ir = on,
            Command::Fire { pulse_ms: 0 } => {}
            Command::Fire { .. } if !self.weapons_free() => {
                self.count(|c| c.fire_ignored = c.fire_ignored.saturating_add(1));
                return Outcome::Ignored(command);
            }
            Command::Fire { pulse_ms } => {
                self.cannon.poll(now, self.cooldown());
                if self.cannon.fire(now, pulse_ms).is_err() {
                    self.count(|c| c.fire_ignored = c.fire_ignored.saturating_add(1));
                    return Outcome::Ignored(command);
                }
            }
            Command::Light(light, mode) => self.set_light(now, light, mode),
            Command::EmergencyStop => self.emergency_stop(now),
            Command::Resume => {
                if self.battery.fault() {
                    return Outcome::Ignored(command);
                }
                self.estop = false;
            }
        }
        Outcome::Done(command)
    }

    fn set_light(&mut self, now: Instant, light: Light, mode: LightMode) {
        self.lights[light as usize] = mode;
        if mode == LightMode::Blink {
            self.blinker.start(now, self.blink_half());
        } else if !matches!(self.lights, [LightMode::Blink, _] | [_, LightMode::Blink]) {
            self.blinker.stop();
        }
    }

    /// Sets the E-stop latch and stops everything at once (docs/protocol.md §3).
    // Not inlined, here and below where marked: one called copy is smaller on AVR.
    #[inline(never)]
    fn emergency_stop(&mut self, now: Instant) {
        // The pulse cut first: `now` is not kept across the zeroing below (a call on AVR).
        self.cannon.cut(now, self.cooldown());
        self.estop = true;
        self.motion.stop();
        self.duty = [Duty::ZERO; 4];
        self.laser = false;
        self.ir = false;
        self.lights = [LightMode::Off; 2];
        self.blinker.stop();
        #[cfg(feature = "ext")]
        {
            self.ext.armed = false;
        }
    }

    /// The link-loss failsafe (docs/protocol.md §7): motion targets to 0 (ramped), laser and IR
    /// off, any pulse cut, weapons disarmed. Not an E-stop latch.
    #[cfg(feature = "ext")]
    fn link_lost(&mut self, now: Instant) {
        self.motion.zero_targets();
        self.laser = false;
        self.ir = false;
        self.cannon.cut(now, self.cooldown());
        self.ext.armed = false;
        self.count(|c| c.link_losses = c.link_losses.saturating_add(1));
    }

    /// Notes the time of a frame or tick. Not inlined: one called copy for `handle` and `tick`
    /// (flash).
    #[inline(never)]
    fn observe(&mut self, now: Instant) {
        self.started.get_or_insert(now);
        self.now = now;
    }

    /// Milliseconds since the controller's first tick or frame (wrapping).
    pub fn uptime_ms(&self) -> u32 {
        match self.started {
            Some(s) => self.now.millis().wrapping_sub(s.millis()),
            None => 0,
        }
    }

    /// Takes note of what reads did: a status read clears the latched error unless an error
    /// latched after the snapshot that was read was rendered (docs/protocol.md §4).
    pub fn notes(&mut self, notes: ReadNotes) {
        if notes.status_read == Some(self.error_epoch) {
            self.error_latched = false;
        }
        self.count(|c| c.refused = c.refused.saturating_add(notes.refused as u16));
    }

    /// Watches the target's open transaction (docs/protocol.md §3). True when it timed out: the
    /// caller abandons it ([`Target::abandon`]) and re-initialises the I2C peripheral.
    #[inline(never)]
    pub fn watch_bus(&mut self, now: Instant, open_transaction: Option<u8>) -> bool {
        let timeout = Duration::from_millis(self.config().i2c_timeout_ms as u32);
        if self.bus_watch.poll(now, open_transaction, timeout) {
            self.count(|c| c.bus_timeouts = c.bus_timeouts.saturating_add(1));
            self.latch_error(ErrorCode::I2cTimeout);
            true
        } else {
            false
        }
    }

    /// Runs the periodic work due at `now`, reads the position and GPS sources, drives the
    /// outputs, and feeds the watchdog when the supervisor allows it. Call it every pass of the
    /// main loop (at least every millisecond for millisecond-exact pulses and blinks).
    #[inline(never)]
    pub fn tick(&mut self, now: Instant, hw: &mut impl Hardware) {
        self.observe(now);
        #[cfg(feature = "ext")]
        {
            let link_timeout = Duration::from_millis(self.ext.link_timeout.millis() as u32);
            if self.ext.link.poll(now, link_timeout) {
                self.link_lost(now);
            }
        }
        // The supervisor's verdict on the motor tick's lateness, taken before the tick moves
        // its schedule on; nothing else in the pass changes it, so the feed at the end reads it
        // back from the supervisor (no byte kept across the pass).
        let timeout = Duration::from_millis(self.config().watchdog_timeout_ms as u32);
        self.supervisor
            .may_feed(lateness(self.motor_next, now), timeout);
        let motor_interval = Duration::from_millis(self.config().motor_interval_ms as u32);
        if poll_schedule(&mut self.motor_next, now, motor_interval) {
            self.motion.tick(self.config().ramp_step);
            let (multiplier, divisor) = self.compensation_terms();
            // By index into the speeds where they are, not over `Motor::ALL` or a copy (on AVR
            // either is an array on the stack).
            let speeds = self.motion.speeds();
            let (track, turret) = (
                self.config().track_threshold,
                self.config().turret_threshold,
            );
            // A `u8` count (a `usize` one or a zipped array of thresholds is longer on AVR).
            for ((duty, &speed), i) in self.duty.iter_mut().zip(speeds).zip(0u8..) {
                let threshold = if i < 2 { track } else { turret };
                // The deadband (`scale::deadband`), then the duty of what is left.
                *duty = if speed.magnitude() < threshold {
                    Duty::ZERO
                } else {
                    duty_of(speed, multiplier, divisor)
                };
            }
        }
        // Both in one assignment: on AVR the fields of one struct are stored together.
        self.sources = Sources {
            position: hw.position().unwrap_or_default(),
            gps: hw.gps().unwrap_or_default(),
        };
        #[cfg(feature = "ext")]
        {
            self.ext.gps_precise = hw.gps_precise().unwrap_or_default();
        }
        self.cannon.poll(now, self.cooldown());
        self.blinker.poll(now, self.blink_half());
        let battery_interval = Duration::from_millis(self.config().battery_interval_ms as u32);
        match self
            .battery
            .poll_every(now, battery_interval, self.config.config(), || hw.sample())
        {
            Some(BatteryEvent::FaultRaised) => {
                self.emergency_stop(now);
                self.last_error = ErrorCode::VoltageFault;
            }
            Some(BatteryEvent::FaultCleared) | None => {}
        }
        self.apply(hw);
        if !self.supervisor.stalled() {
            hw.feed();
        }
    }

    /// The compensation's duty terms ([`crate::scale::Compensation::duty_terms`]) for the
    /// filtered battery voltage now.
    fn compensation_terms(&self) -> (u32, u32) {
        match self.battery.filtered_cv() {
            // The clamp's threshold and terms computed here, not kept: with a fixed
            // configuration they are constants.
            Some(cv) => {
                let nominal = self.config().nominal_cv;
                CompensationFor::new(nominal).duty_terms(nominal, cv)
            }
            None => CompensationFor::UNITY_TERMS,
        }
    }

    /// When [`Controller::tick`] next has work to do.
    pub fn poll_at(&self, now: Instant) -> Instant {
        let next = self.motor_next.unwrap_or(now);
        let next = Instant::earliest(now, Some(next), self.cannon.poll_at());
        let next = Instant::earliest(now, next, self.blinker.poll_at());
        let next = Instant::earliest(now, next, Some(self.battery.poll_at(now)));
        #[cfg(feature = "ext")]
        let next = {
            let link_timeout = Duration::from_millis(self.ext.link_timeout.millis() as u32);
            Instant::earliest(now, next, self.ext.link.poll_at(link_timeout))
        };
        let timeout = Duration::from_millis(self.config().i2c_timeout_ms as u32);
        Instant::earliest(now, next, self.bus_watch.poll_at(timeout)).unwrap_or(now)
    }

    /// The battery relay: closed while the filtered reading is above the cut-off and the
    /// E-stop latch is clear (docs/protocol.md §3).
    pub fn relay(&self) -> bool {
        !self.estop && self.battery.above_cutoff(self.config())
    }

    /// The cannon would fire now.
    pub fn cannon_ready(&self) -> bool {
        self.cannon.is_ready() && !self.estop && !self.link_lost_now() && self.weapons_free()
    }

    /// The laser is lit: switched on and, when arming is required, armed.
    fn laser_lit(&self) -> bool {
        self.laser && self.weapons_free()
    }

    /// True while the E-stop latch is set.
    pub fn estopped(&self) -> bool {
        self.estop
    }

    /// The status byte without its latched error.
    fn status_active(&self) -> Status {
        // Each flag or-ed in where it is set (no clearing of a bit already clear: flash).
        let flag = |on: bool, f: Status| if on { f.bits() } else { 0 };
        Status::from_bits_retain(
            flag(self.cannon_ready(), Status::CANNON_READY)
                | flag(self.laser_lit(), Status::LASER_ON)
                | flag(self.ir, Status::IR_ON)
                | flag(self.lights[0] != LightMode::Off, Status::FRONT_LIGHT_ON)
                | flag(self.lights[1] != LightMode::Off, Status::REAR_LIGHT_ON)
                | flag(self.relay(), Status::BATTERY_RELAY)
                | flag(self.battery.fault(), Status::ERROR_STATE)
                | flag(self.estop, Status::EMERGENCY_STOP),
        )
    }

    /// The status byte (spec §5, docs/protocol.md §4).
    pub fn status(&self) -> Status {
        self.latched(self.status_active())
    }

    /// `active` ([`Controller::status_active`]) with the latched error.
    fn latched(&self, active: Status) -> Status {
        if self.error_latched {
            active | Status::ERROR_STATE
        } else {
            active
        }
    }

    /// 0xE0's content.
    pub fn battery(&self) -> response::Battery {
        response::Battery {
            relay: self.relay(),
            ..self.battery_unrelayed()
        }
    }

    /// [`Controller::battery`] but for the relay, which is `false`.
    fn battery_unrelayed(&self) -> response::Battery {
        response::Battery {
            centivolts: self.battery.filtered_cv().unwrap_or(0),
            kind: self.config().battery_type,
            relay: false,
            status: self.battery.status(self.config()),
        }
    }

    /// Renders every response from the state now: a new snapshot.
    pub fn render(&self) -> Responses {
        // The status byte without its latched error computed once (a second call is flash),
        // and the relay and the cannon taken from it, not computed again.
        let status_cleared = self.status_active();
        let status = self.latched(status_cleared);
        let battery = response::Battery {
            relay: status_cleared.contains(Status::BATTERY_RELAY),
            ..self.battery_unrelayed()
        };
        let speed = |m| self.motion.speed(m).get();
        let all = AllSensors {
            status,
            battery_centivolts: battery.centivolts,
            battery_status: battery.status,
            position: self.sources.position,
            left: speed(Motor::Left),
            right: speed(Motor::Right),
            rotate: speed(Motor::Rotate),
            elevate: speed(Motor::Elevate),
            fix: self.sources.gps.fix,
            satellites: self.sources.gps.satellites,
            last_error: self.last_error as u8,
            sequence: 0,
        };
        #[cfg(feature = "ext")]
        let mut ext = [0u8; EXT_LEN];
        #[cfg(feature = "ext")]
        let ext_len = match self.ext.selected {
            Some(q) => self.render_extension(q, &all, &mut ext),
            None => 0,
        };
        Responses {
            error_epoch: self.error_epoch,
            status,
            status_cleared,
            battery: battery.encode(),
            position: self.sources.position.encode(),
            cannon: status_cleared.contains(Status::CANNON_READY) as u8,
            gps: self.sources.gps.encode(),
            all_sensors: all.encode(),
            #[cfg(feature = "ext")]
            ext,
            #[cfg(feature = "ext")]
            ext_len: ext_len as u8,
        }
    }

    /// Not inlined: its temporaries then live in a frame of their own, not in the caller's,
    /// which with the whole snapshot is past the 64 bytes AVR addresses directly (142 B less
    /// flash on the ATmega328P). 0xE5 and 0xF1 are written straight into `out`.
    #[cfg(feature = "ext")]
    #[inline(never)]
    fn render_extension(&self, q: Query, all: &AllSensors, out: &mut [u8; EXT_LEN]) -> usize {
        let mut put = |bytes: &[u8]| {
            let n = bytes.len().min(EXT_LEN);
            out[..n].copy_from_slice(&bytes[..n]);
            n
        };
        match q {
            Query::GpsPrecise => put(&self.ext.gps_precise.encode()),
            Query::Telemetry => {
                let t = Telemetry {
                    status: all.status,
                    battery_centivolts: all.battery_centivolts,
                    battery_status: all.battery_status,
                    position: all.position,
                    tracks: [all.left, all.right],
                    turret: [all.rotate, all.elevate],
                    fix: all.fix,
                    satellites: all.satellites,
                    last_error: all.last_error,
                    uptime_ms: self.uptime_ms(),
                    cannon_ready: self.cannon_ready(),
                };
                // In place (the slot is longer than the longest 0xE5): no buffer, no copy.
                t.encode_into(self.ext.telemetry, out)
            }
            Query::Diagnostics => {
                response::diagnostics_into(
                    out,
                    &VERSION,
                    all.status,
                    all.last_error,
                    all.battery_centivolts,
                    crate::scale::div(self.uptime_ms(), 1000),
                );
                response::DIAGNOSTICS_LEN
            }
            Query::Version => put(&VERSION.encode()),
            Query::Counters => {
                let c = &self.ext.counters;
                let watchdog = self.reset_cause == ResetCause::Watchdog;
                put(&CountersReport {
                    uptime_ms: self.uptime_ms(),
                    frames: c.frames,
                    rejected: c.rejected,
                    ignored_in_estop: c.ignored_in_estop,
                    fire_ignored: c.fire_ignored,
                    bus_timeouts: c.bus_timeouts,
                    link_losses: c.link_losses,
                    refused: c.refused,
                    reset_cause: self.reset_cause as u8,
                    watchdog_resets: watchdog as u8,
                }
                .encode())
            }
            Query::Options => put(&self.options().encode()),
            Query::Battery
            | Query::Position
            | Query::CannonStatus
            | Query::Gps
            | Query::AllSensors
            | Query::Status => 0,
        }
    }

    /// The options and arming state (0xF4; `ext` feature).
    #[cfg(feature = "ext")]
    pub fn options(&self) -> Options {
        Options {
            pec_required: self.ext.pec_required,
            link_timeout_ms: self.ext.link_timeout.millis(),
            arming_required: self.ext.arming_required,
            armed: self.ext.armed,
            link_lost: self.ext.link.lost(),
        }
    }

    /// Every output's level now.
    pub fn outputs(&self) -> OutputLevels {
        // The blink phase read once for both lights.
        // Off (0) is never lit, On (1) always, Blink (2) in the on phase: one mask test (no
        // three-way match per light: flash).
        let lit = 1 | (self.blinker.is_on() as u8) << 1;
        let light = |i: usize| self.lights[i] as u8 & lit != 0;
        const _: () = assert!(
            LightMode::Off as u8 == 0 && LightMode::On as u8 == 1 && LightMode::Blink as u8 == 2
        );
        OutputLevels {
            duty: self.duty,
            switches: [
                self.laser_lit(),
                self.ir,
                self.cannon.is_firing(),
                light(0),
                light(1),
                self.relay(),
            ],
        }
    }

    /// Drives every output to its level now.
    pub fn apply(&self, hw: &mut impl Hardware) {
        // One call per motor and per output rather than loops over `Motor::ALL` and
        // `Output::ALL`: on AVR the arrays would be constants copied to the stack or SRAM.
        // Each duty read just before its call (not all four first: on AVR they would be held
        // in saved registers across the calls, flash).
        hw.drive(Motor::Left, self.duty[0]);
        hw.drive(Motor::Right, self.duty[1]);
        hw.drive(Motor::Rotate, self.duty[2]);
        hw.drive(Motor::Elevate, self.duty[3]);
        let levels = self.outputs();
        let mut set = |o| hw.set(o, levels.output(o));
        set(Output::Laser);
        set(Output::Ir);
        set(Output::Cannon);
        set(Output::FrontLight);
        set(Output::RearLight);
        set(Output::Relay);
    }

    /// The counters (`ext` feature).
    #[cfg(feature = "ext")]
    pub fn counters(&self) -> &Counters {
        &self.ext.counters
    }

    /// The most recent error since reset.
    pub fn last_error(&self) -> ErrorCode {
        self.last_error
    }

    /// Why the MCU last reset.
    pub fn reset_cause(&self) -> ResetCause {
        self.reset_cause
    }

    /// The motion state (targets and ramped speeds).
    pub fn motion(&self) -> &Motion {
        &self.motion
    }

    /// True once the supervisor saw a stall and withholds the watchdog feed.
    pub fn stalled(&self) -> bool {
        self.supervisor.stalled()
    }
}

/// A [`Controller`], its [`Target`] and the board's [`Hardware`] for one thread of control.
///
/// Every bus event is handled to completion: frames are obeyed and a new snapshot installed
/// before the next event, as an interrupt-driven board does between transactions.
///
/// ```
/// use hull_controller::{Config, Hull, Instant};
/// use hull_controller::target::{BusEvent, Direction};
/// # use hull_controller::hw::*; use hull_controller::scale::*;
/// # struct Board; impl Motors for Board { fn drive(&mut self, _: Motor, _: Duty) {} }
/// # impl Outputs for Board { fn set(&mut self, _: Output, _: bool) {} }
/// # impl BatteryAdc for Board { fn sample(&mut self) -> Option<AdcRaw> { AdcRaw::new(443) } }
/// # impl PositionSource for Board {} impl GpsSource for Board {}
/// # impl Watchdog for Board { fn feed(&mut self) {} }
/// let mut hull = Hull::new(Config::DEFAULT, Default::default(), Board).unwrap();
/// let now = Instant::from_millis(0);
/// hull.tick(now);
/// hull.write(now, &[0x20, 150]); // Tracks Move +50 %
/// assert_eq!(hull.controller().motion().target(hull_controller::wire::Axis::Move).get(), 50);
/// hull.write(now, &[0xF0]);
/// hull.bus(now, BusEvent::Start(Direction::Read));
/// let status = hull.bus(now, BusEvent::Read).unwrap();
/// hull.bus(now, BusEvent::Stop);
/// assert_eq!(status & 0x20, 0x20, "battery relay closed");
/// ```
#[derive(Debug)]
pub struct Hull<H> {
    controller: Controller,
    target: Target,
    hw: H,
}

impl<H: Hardware> Hull<H> {
    /// Every output off; the first [`Hull::tick`] takes the first battery sample.
    pub fn new(config: Config, reset_cause: ResetCause, mut hw: H) -> Result<Hull<H>, ConfigError> {
        let controller = Controller::new(config, reset_cause)?;
        controller.apply(&mut hw);
        let target = Target::new(config.address, controller.render());
        Ok(Hull {
            controller,
            target,
            hw,
        })
    }

    /// Obeys the target's frames and notes, then renders and installs a new snapshot if
    /// anything could have changed (a tick, a frame, a read's side effect).
    fn sync(&mut self, now: Instant, ticked: bool) {
        let notes = self.target.take_notes();
        let mut changed = ticked || notes != ReadNotes::default();
        self.controller.notes(notes);
        while let Some(frame) = self.target.take_frame() {
            self.controller.handle(now, &frame, &mut self.hw);
            changed = true;
        }
        // Events are handled one at a time, so no read is ever half-served here.
        if changed {
            let r = self.controller.render();
            self.target.install(&r);
        }
    }

    /// One bus event; for [`BusEvent::Read`] the byte sent.
    pub fn bus(&mut self, now: Instant, event: BusEvent) -> Option<u8> {
        let out = self.target.event(event);
        if !matches!(event, BusEvent::Write(_) | BusEvent::Read) {
            self.sync(now, false);
        }
        out
    }

    /// One whole write transaction (START, address+W, `bytes`, STOP).
    pub fn write(&mut self, now: Instant, bytes: &[u8]) {
        self.bus(now, BusEvent::Start(crate::target::Direction::Write));
        for &b in bytes {
            self.bus(now, BusEvent::Write(b));
        }
        self.bus(now, BusEvent::Stop);
    }

    /// Periodic work at `now`, with the I2C-timeout watch.
    pub fn tick(&mut self, now: Instant) {
        if self
            .controller
            .watch_bus(now, self.target.open_transaction())
        {
            self.target.abandon();
        }
        self.controller.tick(now, &mut self.hw);
        self.sync(now, true);
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The bus target.
    pub fn target(&self) -> &Target {
        &self.target
    }

    /// The hardware.
    pub fn hw(&self) -> &H {
        &self.hw
    }

    /// The hardware, mutably (a simulation changes its inputs).
    pub fn hw_mut(&mut self) -> &mut H {
        &mut self.hw
    }

    /// When [`Hull::tick`] next has work.
    pub fn poll_at(&self, now: Instant) -> Instant {
        self.controller.poll_at(now)
    }

    /// Hands the hardware back.
    pub fn destroy(self) -> H {
        self.hw
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hw::{BatteryAdc, GpsSource, Motors, Outputs, PositionSource, Watchdog};
    use crate::scale::AdcRaw;
    use crate::target::Direction;
    use crate::wire::pec;
    use std::vec;
    use std::vec::Vec;

    #[derive(Default)]
    struct Board {
        duty: [i16; 4],
        out: [bool; 6],
        feeds: u32,
        /// The battery reads far below every threshold (a voltage fault at the first sample).
        flat_battery: bool,
    }
    impl Motors for Board {
        fn drive(&mut self, m: Motor, d: Duty) {
            self.duty[m.index()] = d.get();
        }
    }
    impl Outputs for Board {
        fn set(&mut self, o: Output, on: bool) {
            self.out[o.index()] = on;
        }
    }
    impl BatteryAdc for Board {
        fn sample(&mut self) -> Option<AdcRaw> {
            AdcRaw::new(if self.flat_battery { 100 } else { 443 })
        }
    }
    impl PositionSource for Board {}
    impl GpsSource for Board {
        fn gps(&mut self) -> Option<Gps> {
            Some(Gps {
                lat_centideg: 5150,
                lon_centideg: -12,
                alt_m: 30,
                fix: response::FixType::Fix3D,
                satellites: 7,
            })
        }
    }
    impl Watchdog for Board {
        fn feed(&mut self) {
            self.feeds += 1;
        }
    }

    fn t(ms: u32) -> Instant {
        Instant::from_millis(ms)
    }

    /// `bytes` with their PEC appended (for the 16-bit codes, which always carry one).
    #[cfg(feature = "ext")]
    fn pec(bytes: &[u8]) -> Vec<u8> {
        let mut v = bytes.to_vec();
        v.push(pec::of_write(0x08, bytes));
        v
    }

    fn hull() -> Hull<Board> {
        let mut h = Hull::new(Config::DEFAULT, ResetCause::PowerOn, Board::default()).unwrap();
        h.tick(t(0));
        h
    }

    /// `[0x40 | 0x41, mode]`: 1 holds a light on, 0 off, 2 blinks it from the command on,
    /// `blink_interval_ms` on and as long off, both lights in one phase.
    #[test]
    fn lights_obey_their_mode() {
        let (front, rear) = (Output::FrontLight.index(), Output::RearLight.index());
        let lights = |h: &Hull<Board>| (h.hw().out[front], h.hw().out[rear]);
        let half = Config::DEFAULT.blink_interval_ms as u32;
        let mut h = hull();
        h.write(t(10), &[0x41, 1]);
        h.tick(t(10));
        assert_eq!(lights(&h), (false, true));
        h.write(t(100), &[0x40, 2]);
        for ms in 100..100 + 4 * half {
            h.tick(t(ms));
            let on = ((ms - 100) / half).is_multiple_of(2);
            assert_eq!(h.hw().out[front], on, "front at +{ms}");
            let levels = h.controller().outputs();
            assert_eq!(levels.output(Output::FrontLight), on, "reported at +{ms}");
            assert!(h.hw().out[rear], "rear holds on at +{ms}");
        }
        let ms = 100 + 4 * half + 7;
        h.write(t(ms), &[0x41, 2]); // joins the running phase, now on
        h.tick(t(ms));
        assert_eq!(lights(&h), (true, true));
        h.tick(t(100 + 5 * half));
        assert_eq!(lights(&h), (false, false));
        // Off, in what would be an on phase.
        let ms = 100 + 6 * half;
        h.write(t(ms), &[0x40, 0]);
        h.tick(t(ms));
        assert_eq!(lights(&h), (false, true));
        h.write(t(ms), &[0x41, 0]);
        h.tick(t(ms));
        assert_eq!(lights(&h), (false, false));
    }

    /// Uptime counts from the first frame or tick, across the wrap.
    #[test]
    fn uptime_counts_from_the_first_frame_or_tick() {
        let mut b = Board::default();
        let mut c = Controller::new(Config::DEFAULT, ResetCause::PowerOn).unwrap();
        assert_eq!(c.uptime_ms(), 0);
        c.handle(t(u32::MAX - 9), &RawFrame::new(&[0x30, 1]), &mut b);
        assert_eq!(c.uptime_ms(), 0);
        c.tick(t(u32::MAX), &mut b);
        assert_eq!(c.uptime_ms(), 9);
        c.handle(t(990), &RawFrame::new(&[0x30, 0]), &mut b);
        assert_eq!(c.uptime_ms(), 1000);
        let mut c = Controller::new(Config::DEFAULT, ResetCause::PowerOn).unwrap();
        c.tick(t(500), &mut b);
        c.tick(t(1500), &mut b);
        assert_eq!(c.uptime_ms(), 1000, "from a first tick");
    }

    /// Each status bit (spec §5) follows what it reports, in either build.
    #[test]
    fn status_bits_follow_the_state() {
        let mut h = hull();
        let status = |h: &Hull<Board>| h.controller().status().bits();
        assert_eq!(status(&h), 0x21, "cannon ready, relay closed");
        assert!(!h.controller().estopped());
        for (write, bit) in [
            ([0x30, 1], 0x02),
            ([0x31, 1], 0x04),
            ([0x40, 1], 0x08),
            ([0x41, 2], 0x10),
            ([0x99, 0], 0x40), // unknown code: error latched
        ] {
            let before = status(&h);
            h.write(t(1), &write);
            assert_eq!(status(&h), before | bit, "after {write:02x?}");
        }
        h.write(t(1), &[0xFF, 0]);
        assert_eq!(
            status(&h),
            0xC0,
            "E-stop: everything off, relay open, error still latched"
        );
        assert!(h.controller().estopped());
        h.write(t(1), &[0xFF, 1]);
        assert_eq!(
            status(&h),
            0x61,
            "resumed: cannon ready, relay closed, error latched"
        );
        assert!(!h.controller().estopped());
        // A voltage fault (active) and a latched error: the bit is set either way.
        let flat = Board {
            flat_battery: true,
            ..Board::default()
        };
        let mut h = Hull::new(Config::DEFAULT, ResetCause::PowerOn, flat).unwrap();
        h.tick(t(0));
        assert_eq!(status(&h) & 0xC0, 0, "one low sample: no fault yet");
        h.tick(t(2000));
        assert_eq!(status(&h), 0xC0, "the second: voltage fault, E-stop, error");
        h.write(t(1), &[0x99, 0]);
        assert_eq!(status(&h), 0xC0, "and a latched error");
    }

    #[test]
    fn reports_the_reset_cause_it_was_given() {
        for cause in [ResetCause::PowerOn, ResetCause::Watchdog] {
            let c = Controller::new(Config::DEFAULT, cause).unwrap();
            assert_eq!(c.reset_cause(), cause);
        }
    }

    #[test]
    fn hull_poll_at_is_the_controllers() {
        let mut h = hull();
        h.write(t(3), &[0x32, 20]);
        for ms in [3, 10, 22, 23] {
            h.tick(t(ms));
            let next = h.poll_at(t(ms));
            assert_eq!(next, h.controller().poll_at(t(ms)));
            assert!(
                t(ms).since(next).millis() == 0 && next != t(ms),
                "{ms}: {next:?}"
            );
        }
    }

    fn wr(h: &mut Hull<Board>, now: Instant, bytes: &[u8], n: usize) -> Vec<u8> {
        h.bus(now, BusEvent::Start(Direction::Write));
        for &b in bytes {
            h.bus(now, BusEvent::Write(b));
        }
        h.bus(now, BusEvent::Start(Direction::Read));
        let out = (0..n).filter_map(|_| h.bus(now, BusEvent::Read)).collect();
        h.bus(now, BusEvent::Stop);
        out
    }

    /// Ticks every millisecond from `from` to `to` inclusive, across the wrap.
    fn run(h: &mut Hull<Board>, from: u32, to: u32) {
        for dt in 0..=to.wrapping_sub(from) {
            h.tick(t(from.wrapping_add(dt)));
        }
    }

    #[test]
    #[cfg(feature = "ext")]
    fn pec_mandatory_rejects_writes_without_pec_but_not_a_stop() {
        let mut h = hull();
        h.write(t(1), &[0x60, 1]);
        assert!(h.controller().options().pec_required);
        h.write(t(2), &[0x30, 1]);
        assert!(!h.hw().out[Output::Laser.index()]);
        assert_eq!(h.controller().last_error(), ErrorCode::PecMismatch);
        let p = pec::of_write(0x08, &[0x30, 1]);
        h.write(t(3), &[0x30, 1, p]);
        assert!(h.hw().out[Output::Laser.index()]);
        h.write(t(4), &[0xFF, 0]);
        assert!(h.controller().estopped(), "FF 00 needs no PEC");
        h.write(t(5), &[0xFF, 1]);
        assert!(h.controller().estopped(), "resume does");
        assert_eq!(h.controller().counters().rejected[3], 2);
    }

    #[test]
    #[cfg(feature = "ext")]
    fn link_loss_to_the_millisecond_across_the_wrap() {
        let start = u32::MAX - 300;
        let mut h = Hull::new(Config::DEFAULT, ResetCause::PowerOn, Board::default()).unwrap();
        h.tick(t(start));
        // 0x61: 500 ms.
        h.write(t(start), &pec(&[0x61, 0xF4, 0x01]));
        h.write(t(start), &[0x20, 200]);
        h.write(t(start), &[0x31, 1]);
        run(&mut h, start, start.wrapping_add(499));
        assert!(!h.controller().options().link_lost);
        assert!(h.hw().out[Output::Ir.index()]);
        h.tick(t(start.wrapping_add(500)));
        assert!(h.controller().options().link_lost);
        assert!(!h.hw().out[Output::Ir.index()], "IR off at once");
        assert_eq!(
            h.controller()
                .motion()
                .target(crate::wire::Axis::Move)
                .get(),
            0
        );
        assert_eq!(
            h.controller().motion().speed(Motor::Left).get(),
            95,
            "ramps down"
        );
        assert!(h.hw().duty[0] > 0, "no E-stop: {:?}", h.hw().duty);
        assert!(!h.controller().estopped());
        assert_eq!(h.controller().counters().link_losses, 1);
        h.write(t(start.wrapping_add(600)), &[0x20, 150]);
        assert!(
            !h.controller().options().link_lost,
            "the next valid frame restores it"
        );
        assert_eq!(
            h.controller()
                .motion()
                .target(crate::wire::Axis::Move)
                .get(),
            50
        );
    }

    /// After a long silence, a link timeout counts from the frame that sets it: no loss at once.
    #[test]
    #[cfg(feature = "ext")]
    fn link_timeout_counts_from_its_own_frame() {
        let mut h = hull();
        h.write(t(1), &[0x20, 150]);
        run(&mut h, 1, 10_000);
        // 0x61: 100 ms, set 9,999 ms after the last frame.
        h.write(t(10_000), &pec(&[0x61, 100, 0]));
        assert_eq!(h.controller().options().link_timeout_ms, 100);
        run(&mut h, 10_000, 10_099);
        assert!(!h.controller().options().link_lost);
        h.tick(t(10_100));
        assert!(h.controller().options().link_lost);
    }

    #[test]
    #[cfg(feature = "ext")]
    fn arming_gates_fire_and_laser() {
        let mut h = hull();
        h.write(t(1), &[0x62, 1]);
        h.write(t(1), &[0x30, 1]);
        assert!(!h.hw().out[Output::Laser.index()], "not armed: laser dark");
        h.write(t(2), &[0x32, 50]);
        assert!(!h.hw().out[Output::Cannon.index()]);
        assert_eq!(h.controller().counters().fire_ignored, 1);
        h.write(t(3), &[0x33, 1]);
        assert!(h.hw().out[Output::Laser.index()]);
        h.write(t(4), &[0x32, 50]);
        assert!(h.hw().out[Output::Cannon.index()]);
        h.write(t(5), &[0xFF, 0]);
        assert!(!h.controller().options().armed, "E-stop disarms");
        h.write(t(6), &[0xFF, 1]);
        h.write(t(6), &[0x33, 1]);
        assert!(h.controller().options().armed);
        h.write(t(7), &[0x33, 0]);
        assert!(!h.controller().options().armed);
    }

    #[test]
    #[cfg(feature = "ext")]
    fn sixteen_bit_speed() {
        let mut h = hull();
        h.write(t(1), &pec(&[0x22, 0x88, 0x13])); // +5000 = 50.00 %
        assert_eq!(
            h.controller()
                .motion()
                .target(crate::wire::Axis::Move)
                .get(),
            50
        );
        h.write(t(1), &pec(&[0x13, 0x0C, 0xFE])); // -500 = -5.00 %
        assert_eq!(
            h.controller()
                .motion()
                .target(crate::wire::Axis::Elevate)
                .get(),
            -5
        );
        h.write(t(1), &pec(&[0x22, 0x11, 0x27])); // 10001: out of range
        assert_eq!(h.controller().last_error(), ErrorCode::OutOfRange);
        assert_eq!(
            h.controller()
                .motion()
                .target(crate::wire::Axis::Move)
                .get(),
            50
        );
    }

    #[test]
    #[cfg(feature = "ext")]
    fn extension_queries_after_their_write() {
        let mut h = hull();
        run(&mut h, 1, 40);
        h.write(t(40), &[0xF2]);
        let v = wr(&mut h, t(41), &[0xF2], 9);
        assert_eq!(&v[..3], &[0xF2, b'H', b'C']);
        assert_eq!(v[6], 1);
        assert_eq!(u16::from_le_bytes([v[7], v[8]]), Capabilities::all().bits());

        let g = wr(&mut h, t(42), &[0xE4], 15);
        assert_eq!(
            g[0], 0xE4,
            "combined write-then-read of a new extension query"
        );
        assert_eq!(i32::from_le_bytes([g[1], g[2], g[3], g[4]]), 515_000_000);
        assert_eq!(i32::from_le_bytes([g[9], g[10], g[11], g[12]]), 30_000);
        assert_eq!(&g[13..], &[2, 7]);

        h.write(t(43), &pec(&[0x50, 0x03, 0x00])); // status + battery cV
        let tl = wr(&mut h, t(43), &[0xE5], 6);
        assert_eq!(tl[..3], [0xE5, 0x03, 0x00]);
        assert_eq!(u16::from_le_bytes([tl[4], tl[5]]), 1201);
        assert_eq!(tl[3] & 0x20, 0x20, "relay closed");

        h.write(t(44), &[0xF1]);
        let d = wr(&mut h, t(44), &[0xF1], 32);
        let text = core::str::from_utf8(&d[1..])
            .unwrap()
            .trim_end_matches('\0');
        assert_eq!(text, "HC0.1.0 S21 E0 B1201 U0");
    }

    #[test]
    #[cfg(feature = "ext")]
    fn counters_and_options_layouts() {
        let mut h = hull();
        h.write(t(1), &[0x99]);
        h.write(t(2), &[0x20, 250]);
        h.write(t(3), &[0xF3]);
        let c = wr(&mut h, t(1500), &[0xF3], 27);
        let r = CountersReport::decode(&c.clone().try_into().unwrap());
        assert_eq!(c[0], 0xF3);
        assert_eq!(r.rejected, [1, 0, 1, 0]);
        assert_eq!(r.uptime_ms, 1500);
        h.write(t(1501), &pec(&[0x61, 0x32, 0x00]));
        let o = wr(&mut h, t(1502), &[0xF4], 7);
        assert_eq!(o, vec![0xF4, 0, 50, 0, 0, 0, 0]);
        h.write(t(1503), &pec(&[0x61, 0x31, 0x00])); // 49 ms: below the minimum
        assert_eq!(h.controller().last_error(), ErrorCode::OutOfRange);
    }

    #[test]
    fn a_controller_built_at_compile_time_takes_its_reset_cause_later() {
        const BUILT: Controller = match Controller::new(Config::DEFAULT, ResetCause::PowerOn) {
            Ok(c) => c,
            Err(_) => panic!("the default configuration is valid"),
        };
        for cause in [
            ResetCause::PowerOn,
            ResetCause::External,
            ResetCause::BrownOut,
            ResetCause::Watchdog,
            ResetCause::Software,
        ] {
            let mut c = BUILT;
            c.set_reset_cause(cause);
            let direct = Controller::new(Config::DEFAULT, cause).unwrap();
            assert_eq!(
                std::format!("{c:?}"),
                std::format!("{direct:?}"),
                "{cause:?}"
            );
        }
    }

    struct DefaultConst;
    impl ConstConfig for DefaultConst {
        const CONFIG: Config = Config::DEFAULT;
    }

    struct BadConst;
    impl ConstConfig for BadConst {
        const CONFIG: Config = Config {
            ramp_step: 0,
            ..Config::DEFAULT
        };
    }

    /// A board may sleep until `poll_at` (waking for the bus too) and miss nothing: a
    /// controller woken only then behaves, output for output and millisecond for millisecond,
    /// as one ticked every millisecond. Ramps, blink, cannon, the battery check (a voltage
    /// fault), the I2C timeout and (`ext`) the link-loss failsafe all come due in the run,
    /// which starts before the wrap.
    #[test]
    fn woken_only_at_poll_at_it_misses_nothing() {
        let start = u32::MAX - 2000;
        let mut frames: Vec<(u32, Vec<u8>)> = vec![
            (0, vec![0x20, 200]),
            (7, vec![0x21, 50]),
            (301, vec![0x40, 2]),
            (333, vec![0x32, 20]),
            (900, vec![0x10, 0]),
            (1500, vec![0x32, 255]),
            (2100, vec![0x11, 170]),
            (3001, vec![0x41, 1]),
            (3400, vec![0xFF, 0]),
            (3500, vec![0x21, 150]),
            (3600, vec![0xFF, 1]),
            (3601, vec![0x20, 20]),
        ];
        #[cfg(feature = "ext")]
        frames.extend([(50, pec(&[0x61, 150, 0])), (1200, vec![0x31, 1])]);
        frames.sort();
        // Transaction 9 left open from +2500 to +2600: the I2C timeout at +2535 and +2570.
        let open = |ms: u32| (2500..2600).contains(&ms).then_some(9);
        // A battery period off the motor tick's 20 ms grid, so the motor tick cannot hide it.
        let config = Config {
            battery_interval_ms: 1999,
            battery_window: 1,
            ..Config::DEFAULT
        };
        let new = || Controller::new(config, ResetCause::PowerOn).unwrap();
        let (mut a, mut b) = (new(), new());
        let (mut ha, mut hb) = (Board::default(), Board::default());
        let mut wake = t(start);
        let mut woken = 0;
        for ms in 0..5000u32 {
            let now = t(start.wrapping_add(ms));
            // The battery goes flat: the checks at +1999 and +3998 find it low, and the second
            // raises the voltage fault.
            if ms == 1000 {
                (ha.flat_battery, hb.flat_battery) = (true, true);
            }
            let frame = frames
                .iter()
                .find(|(at, _)| *at == ms)
                .map(|(_, f)| RawFrame::new(f));
            let bus_woke = frame.is_some() || open(ms) != open(ms.wrapping_sub(1));
            for (c, hw, awake) in [
                (&mut a, &mut ha, true),
                (&mut b, &mut hb, bus_woke || now == wake),
            ] {
                if !awake {
                    continue;
                }
                if let Some(f) = &frame {
                    c.handle(now, f, hw);
                }
                c.watch_bus(now, open(ms));
                c.tick(now, hw);
            }
            if bus_woke || now == wake {
                woken += 1;
                wake = b.poll_at(now);
                assert!(
                    wake != now && now.since(wake).millis() == 0,
                    "+{ms}: {wake:?}"
                );
                assert_eq!(a.render(), b.render(), "+{ms}");
            }
            assert_eq!(a.outputs(), b.outputs(), "+{ms}");
            assert_eq!((ha.duty, ha.out), (hb.duty, hb.out), "+{ms}");
            // And the levels it reports are the ones it drove.
            let levels = b.outputs();
            for m in Motor::ALL {
                assert_eq!(levels.motor(m).get(), hb.duty[m.index()], "+{ms}");
            }
            for o in Output::ALL {
                assert_eq!(levels.output(o), hb.out[o.index()], "+{ms}");
            }
        }
        assert!(woken < 600, "{woken} wakes in 5 s");
        assert!(b.estopped(), "the voltage fault");
        #[cfg(feature = "ext")]
        {
            assert_eq!(a.counters(), b.counters());
            // At +2535, and at +2570: the transaction was left open after the first.
            assert_eq!(b.counters().bus_timeouts, 2);
            assert!(b.counters().link_losses >= 3, "{:?}", b.counters());
        }
    }

    #[test]
    fn a_fixed_configuration_behaves_as_the_same_value() {
        let mut a = Controller::new(Config::DEFAULT, ResetCause::Watchdog).unwrap();
        let mut b = Controller::<Fixed<DefaultConst>>::fixed(ResetCause::Watchdog).unwrap();
        assert_eq!(a.config(), b.config());
        let (mut ha, mut hb) = (Board::default(), Board::default());
        let frames: &[&[u8]] = &[
            &[0x20, 200],
            &[0x21, 50],
            &[0x40, 2],
            &[0x32, 20],
            &[0x99],
            &[0xF0],
            &[0x10, 0],
            &[0xFF, 0],
            &[0x11, 200],
            &[0xFF, 1],
            &[0x11, 30],
        ];
        for ms in 0..6000u32 {
            let now = t(ms);
            if ms % 250 == 0 {
                let f = RawFrame::new(frames[(ms / 250) as usize % frames.len()]);
                assert_eq!(a.handle(now, &f, &mut ha), b.handle(now, &f, &mut hb));
            }
            assert_eq!(a.watch_bus(now, None), b.watch_bus(now, None));
            a.tick(now, &mut ha);
            b.tick(now, &mut hb);
            assert_eq!(a.render(), b.render(), "{ms}");
            assert_eq!(a.outputs(), b.outputs(), "{ms}");
            assert_eq!(a.poll_at(now), b.poll_at(now), "{ms}");
        }
        assert_eq!((ha.duty, ha.out, ha.feeds), (hb.duty, hb.out, hb.feeds));
        assert_eq!(
            Controller::<Fixed<BadConst>>::fixed(ResetCause::PowerOn).err(),
            Some(ConfigError::RampStep)
        );
    }

    /// The fused protocol-v1 path (`take_v1`) against decode and obey (`take`): on every code,
    /// with data bytes at and past each range's ends, at every length, PEC right and wrong,
    /// from states where rules ignore commands (E-stop, a voltage fault, the cannon firing and
    /// cooling down, a light blinking), the same outcome and the same controller afterwards.
    #[test]
    #[cfg(not(feature = "ext"))]
    fn the_fused_v1_path_obeys_as_decode_and_obey() {
        let mut b = Board::default();
        let mut fresh = Controller::new(Config::DEFAULT, ResetCause::PowerOn).unwrap();
        fresh.tick(t(0), &mut b);
        let with = |frames: &[&[u8]]| {
            let mut c = fresh.clone();
            for f in frames {
                c.handle(t(1), &RawFrame::new(f), &mut Board::default());
            }
            c
        };
        let mut fault = Controller::new(Config::DEFAULT, ResetCause::Watchdog).unwrap();
        let mut flat = Board {
            flat_battery: true,
            ..Board::default()
        };
        // Two low samples: the voltage fault.
        fault.tick(t(0), &mut flat);
        fault.tick(t(2000), &mut flat);
        assert!(fault.battery.fault() && fault.estopped());
        let states = [
            (fresh.clone(), 1),
            (with(&[&[0xFF, 0]]), 1),
            (with(&[&[0xFF, 0], &[0xFF, 1]]), 1),
            (fault, 1),
            (with(&[&[0x32, 50]]), 2),
            (with(&[&[0x32, 50]]), 100),
            (with(&[&[0x40, 2], &[0x41, 1]]), 300),
        ];
        let mut frames: Vec<Vec<u8>> = vec![vec![]];
        for code in 0..=u8::MAX {
            frames.push(vec![code]);
            frames.push(vec![code; 7]);
            for data in [0, 1, 2, 3, 99, 100, 150, 200, 201, 255] {
                frames.push(vec![code, data]);
                let p = pec::of_write(0x08, &[code, data]);
                frames.push(vec![code, data, p]);
                frames.push(vec![code, data, p ^ 1]);
                frames.push(vec![code, data, 0, pec::of_write(0x08, &[code, data, 0])]);
            }
        }
        for (state, ms) in states {
            for f in &frames {
                let raw = RawFrame::new(f);
                let (mut fused, mut reference) = (state.clone(), state.clone());
                let now = t(ms);
                assert_eq!(
                    fused.take_v1(now, &raw),
                    reference.take(now, &raw),
                    "{f:02x?}"
                );
                assert_eq!(
                    std::format!("{fused:?}"),
                    std::format!("{reference:?}"),
                    "{f:02x?}"
                );
            }
        }
    }

    #[test]
    fn watchdog_reset_is_reported_and_cleared_by_a_status_read() {
        let mut h = Hull::new(Config::DEFAULT, ResetCause::Watchdog, Board::default()).unwrap();
        h.tick(t(0));
        assert_eq!(h.controller().last_error(), ErrorCode::WatchdogReset);
        assert_eq!(wr(&mut h, t(1), &[0xF0], 1)[0] & 0x40, 0x40);
        assert_eq!(wr(&mut h, t(2), &[0xF0], 1)[0] & 0x40, 0);
        assert_eq!(wr(&mut h, t(3), &[0xEF], 16)[14], 7, "the code stays");
    }

    #[test]
    fn a_status_read_clears_the_latch_however_many_renders_came_between() {
        for renders in [1u32, 100, 127, 128, 200, 255, 256, 300] {
            let mut h = hull();
            h.write(t(1), &[0x99]);
            for i in 0..renders {
                h.tick(t(2 + i));
            }
            let now = t(2 + renders);
            assert_eq!(wr(&mut h, now, &[0xF0], 1)[0] & 0x40, 0x40, "{renders}");
            assert_eq!(wr(&mut h, now, &[0xF0], 1)[0] & 0x40, 0, "{renders}");
        }
    }

    #[test]
    fn an_error_after_the_rendered_snapshot_survives_the_read() {
        let mut c = Controller::new(Config::DEFAULT, ResetCause::PowerOn).unwrap();
        let mut b = Board::default();
        let now = t(0);
        c.handle(now, &RawFrame::new(&[0x99]), &mut b);
        let mut target = Target::new(0x08, c.render());
        // The master reads the status of that snapshot; meanwhile a second error latches.
        target.start(Direction::Read);
        assert_eq!(target.read_byte() & 0x40, 0x40);
        target.stop();
        c.handle(now, &RawFrame::new(&[0x20]), &mut b);
        c.notes(target.take_notes());
        assert!(
            c.status().contains(Status::ERROR_STATE),
            "the newer error stays"
        );
    }

    #[test]
    fn supervisor_feeds_only_while_on_time() {
        let mut h = hull();
        run(&mut h, 1, 100);
        let fed = h.hw().feeds;
        assert_eq!(fed, 101);
        assert!(!h.controller().stalled());
        h.tick(t(620)); // the motor tick due at 100 is 520 ms late
        assert_eq!(h.hw().feeds, fed);
        run(&mut h, 621, 700);
        assert_eq!(h.hw().feeds, fed, "withheld until reset");
        assert!(h.controller().stalled());
    }
}
