//! The motor ramps: held axes, arcade mix, and one ramp step per 20 ms tick (docs/protocol.md §2).

use crate::hw::Motor;
use crate::scale::{self, Compensation, Duty};
use crate::wire::{Axis, Percent};

/// Targets and ramped speeds of the four motors.
///
/// Move and Turn are two independent held axes; a tick mixes them into the left and right
/// track targets and ramps each motor's speed toward its target by at most `step` percent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Motion {
    move_: Percent,
    turn: Percent,
    rotate: Percent,
    elevate: Percent,
    /// Ramped speeds now, in [`Motor::ALL`] order.
    speed: [Percent; 4],
}

impl Motion {
    /// All targets and speeds 0.
    pub const fn new() -> Motion {
        Motion {
            move_: Percent::ZERO,
            turn: Percent::ZERO,
            rotate: Percent::ZERO,
            elevate: Percent::ZERO,
            speed: [Percent::ZERO; 4],
        }
    }

    /// Sets one axis's target; the others are held.
    pub fn set(&mut self, axis: Axis, value: Percent) {
        match axis {
            Axis::Move => self.move_ = value,
            Axis::Turn => self.turn = value,
            Axis::Rotate => self.rotate = value,
            Axis::Elevate => self.elevate = value,
        }
    }

    /// The target of one axis.
    pub fn target(&self, axis: Axis) -> Percent {
        match axis {
            Axis::Move => self.move_,
            Axis::Turn => self.turn,
            Axis::Rotate => self.rotate,
            Axis::Elevate => self.elevate,
        }
    }

    /// Targets of the four motors, in [`Motor::ALL`] order (tracks mixed).
    pub fn motor_targets(&self) -> [Percent; 4] {
        let (l, r) = scale::mix(self.move_, self.turn);
        [l, r, self.rotate, self.elevate]
    }

    /// All targets to 0, ramping down (the link-loss failsafe).
    pub fn zero_targets(&mut self) {
        self.move_ = Percent::ZERO;
        self.turn = Percent::ZERO;
        self.rotate = Percent::ZERO;
        self.elevate = Percent::ZERO;
    }

    /// Targets and speeds to 0 at once, no ramp (E-stop).
    pub fn stop(&mut self) {
        *self = Motion::new();
    }

    /// One motor tick: every speed moves toward its target by at most `step`.
    pub fn tick(&mut self, step: u8) {
        // Motor by motor, not over an array of targets (on AVR that array is packed into
        // registers and unpacked again, about 200 B of flash).
        // The arcade mix's sums go to the ramp unclamped: it clamps them as `scale::mix` does,
        // in its one called copy.
        let (m, t) = (self.move_.get() as i16, self.turn.get() as i16);
        let [l, r, ro, el] = &mut self.speed;
        *l = scale::ramp_toward(*l, m + t, step);
        *r = scale::ramp_toward(*r, m - t, step);
        *ro = scale::ramp_toward(*ro, self.rotate.get() as i16, step);
        *el = scale::ramp_toward(*el, self.elevate.get() as i16, step);
    }

    /// The ramped speed of a motor now (before deadband and compensation).
    pub fn speed(&self, motor: Motor) -> Percent {
        self.speed[motor.index()]
    }

    /// The ramped speeds of the four motors now, in [`Motor::ALL`] order, where they are.
    pub(crate) fn speeds(&self) -> &[Percent; 4] {
        &self.speed
    }

    /// True when every speed has reached its target.
    pub fn settled(&self) -> bool {
        self.speed == self.motor_targets()
    }

    /// The duty a motor drives: deadband at `threshold`, then compensation (docs/protocol.md §2).
    pub fn duty(&self, motor: Motor, threshold: u8, compensation: Compensation) -> Duty {
        scale::duty(scale::deadband(self.speed(motor), threshold), compensation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(v: i8) -> Percent {
        Percent::new(v).unwrap()
    }

    #[test]
    fn zero_to_full_takes_twenty_ticks() {
        let mut m = Motion::new();
        m.set(Axis::Move, p(100));
        for i in 1..=20 {
            assert!(!m.settled(), "tick {i}");
            m.tick(5);
            assert_eq!(m.speed(Motor::Left).get(), (i * 5) as i8);
        }
        assert!(m.settled());
    }

    #[test]
    fn axes_are_held_independently() {
        let mut m = Motion::new();
        m.set(Axis::Move, p(50));
        m.set(Axis::Turn, p(20));
        assert_eq!(m.target(Axis::Move), p(50));
        assert_eq!(m.motor_targets(), [p(70), p(30), p(0), p(0)]);
        m.set(Axis::Turn, p(0));
        assert_eq!(m.target(Axis::Move), p(50));
    }

    #[test]
    fn stop_is_immediate() {
        let mut m = Motion::new();
        m.set(Axis::Rotate, p(-60));
        for _ in 0..20 {
            m.tick(5);
        }
        m.stop();
        assert_eq!(m.speed(Motor::Rotate), p(0));
        assert_eq!(m.target(Axis::Rotate), p(0));
    }

    #[test]
    fn deadband_in_duty() {
        let mut m = Motion::new();
        m.set(Axis::Elevate, p(30));
        for _ in 0..4 {
            m.tick(5);
        }
        assert_eq!(m.duty(Motor::Elevate, 25, Compensation::UNITY).get(), 0);
        m.tick(5);
        assert_eq!(m.duty(Motor::Elevate, 25, Compensation::UNITY).get(), 63);
    }
}
