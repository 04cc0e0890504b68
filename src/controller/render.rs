//! What the controller reports: the status byte, [`Controller::render`]'s snapshot of every
//! response, the output levels [`Controller::apply`] drives, and the read-only accessors.

use super::*;

impl<C: ConfigSource> Controller<C> {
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
    /// flash on the ATmega328P). 0xE5, 0xF1 and 0xF3 are written straight into `out`.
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
                // In place (the slot is longer than 0xF3): no buffer, no copy. The `else` is
                // never taken (checked at compile time), and compiles to nothing.
                const { assert!(EXT_LEN >= CountersReport::LEN) };
                let Some(slot) = out.first_chunk_mut::<{ CountersReport::LEN }>() else {
                    return 0;
                };
                CountersReport {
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
                .encode_into(slot);
                CountersReport::LEN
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
        self.apply_switches(hw);
    }

    /// Drives every output but the motors to its level now. One called copy with `ext`, where
    /// `handle` calls it too (flash); part of `apply` without.
    #[cfg_attr(feature = "ext", inline(never))]
    #[cfg_attr(not(feature = "ext"), inline(always))]
    pub(super) fn apply_switches(&self, hw: &mut impl Hardware) {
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
