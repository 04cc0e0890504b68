//! The controller's dispatch: [`Controller::handle`] decodes a write and obeys it, with the
//! rules of docs/protocol.md §2–3 (E-stop, cannon readiness, arming).

use super::*;

impl<C: ConfigSource> Controller<C> {
    /// Decodes and obeys one received write, then drives the outputs (an E-stop acts at once;
    /// with `ext`, only the outputs the write can have changed).
    pub fn handle(&mut self, now: Instant, frame: &RawFrame, hw: &mut impl Hardware) -> Outcome {
        #[cfg(not(feature = "ext"))]
        {
            let outcome = self.take_v1(now, frame);
            self.apply(hw);
            outcome
        }
        // With `ext`, only what the write can have changed: a write changes a duty only by
        // setting the E-stop latch (the duties follow the motion targets at the motor tick, and
        // stay 0 while latched), and a rejected one changes no output. (On AVR the four motors
        // are most of `apply`'s time, and a write's response waits for it.)
        #[cfg(feature = "ext")]
        {
            let estop = self.estop;
            let outcome = self.take(now, frame);
            match outcome {
                Outcome::Rejected(_) => {}
                _ if self.estop != estop => self.apply(hw),
                _ => self.apply_switches(hw),
            }
            outcome
        }
    }

    /// Protocol v1's `Controller::take`, fused: the write checked as its code and data byte
    /// ([`wire::check_v1`]) and obeyed from those ([`Controller::obey_v1`]), no [`Command`]
    /// built and matched again (on AVR, where the outcome goes unused and this is inlined into
    /// the main loop, 360 B less flash than `wire::decode` and `obey`).
    /// The tests compare it with `Controller::take` on every write.
    #[cfg(not(feature = "ext"))]
    #[inline(always)]
    pub(super) fn take_v1(&mut self, now: Instant, frame: &RawFrame) -> Outcome {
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
        if code == Raw::EmergencyStop {
            if data == 0 {
                self.emergency_stop(now);
            } else if self.battery.fault() {
                return false;
            } else {
                self.estop = false;
            }
            return true;
        }
        // Of the codes `check_v1` accepts, those from 0x10 to 0x41 drive an actuator (ignored
        // in E-stop); the others, a probe, the read pointer and the queries (the target
        // selected the response), do nothing.
        if !(Raw::TurretRotate..=Raw::RearLights).contains(&code) {
            return true;
        }
        if self.estop {
            return false;
        }
        match code {
            // `check_v1` let only 0 and 1 through: bit 0 is the switch (no compare: flash).
            Raw::Laser => self.laser = data & 1 != 0,
            Raw::Ir => self.ir = data & 1 != 0,
            Raw::CannonFire if data == 0 => {}
            Raw::CannonFire => {
                self.cannon.poll(now, self.cooldown());
                return self.cannon.fire(now, data).is_ok();
            }
            Raw::FrontLights | Raw::RearLights => {
                if let Some(mode) = LightMode::from_raw(data) {
                    self.set_light(now, wire::light_of(code), mode);
                }
            }
            // 0x10, 0x11, 0x20, 0x21.
            _ => {
                if let Some(w) = WireScale::new(data) {
                    // A match: with the code known to be one of these four, smaller on AVR
                    // than arithmetic on its bits.
                    let axis = match code {
                        Raw::TracksMove => Axis::Move,
                        Raw::TracksTurn => Axis::Turn,
                        Raw::TurretRotate => Axis::Rotate,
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
    pub(super) fn take(&mut self, now: Instant, frame: &RawFrame) -> Outcome {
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
    pub(super) fn emergency_stop(&mut self, now: Instant) {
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
}
