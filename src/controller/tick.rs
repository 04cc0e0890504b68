//! Time and the bus: [`Controller::tick`] (motor ramps, pulses, blinks, battery, link loss,
//! watchdog), [`Controller::poll_at`], [`Controller::notes`] and [`Controller::watch_bus`].

use super::*;

impl<C: ConfigSource> Controller<C> {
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
    pub(super) fn observe(&mut self, now: Instant) {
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
}
