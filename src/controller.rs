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
use crate::wire::{self, Axis, Raw, WireScale};
use crate::wire::{Command, DecodeError, ErrorCode, Light, LightMode, Status};
#[cfg(feature = "ext")]
use crate::wire::{Query, Setting};

pub use hull::Hull;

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
}

mod hull;
mod obey;
mod render;
#[cfg(test)]
mod tests;
mod tick;
