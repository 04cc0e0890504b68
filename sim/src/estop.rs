//! The E-stop invariant (docs/protocol.md §3) as a model a harness keeps beside the hull: after
//! `FF 00` (or a voltage fault) no motor is driven and no actuator output switched on until a
//! resume and then a new command for that motor or output; the relay stays open while
//! latched; and the controller's latch is the model's.
//!
//! A harness tells the model what the master's writes mean ([`EStopModel::latch`],
//! [`EStopModel::resume`], [`EStopModel::motion`], [`EStopModel::switch_on`]), in its own way
//! (the `controller` fuzz target decodes them; the invariants test classifies the bytes on
//! its own, apart from the decoder under test), and after each event or tick checks what the
//! board received against it ([`EStopModel::check`]).

use hull_controller::hw::Output;
use hull_controller::wire::{Axis, Status};
use hull_controller::Controller;

use crate::SimBoard;

/// The outputs an E-stop switches off and only a new command may switch on again, in the
/// order [`EStopModel::switch_on`] counts them.
pub const ACTUATOR_OUTPUTS: [Output; 5] = [
    Output::Laser,
    Output::Ir,
    Output::Cannon,
    Output::FrontLight,
    Output::RearLight,
];

/// The motors a motion command of `axis` drives, in `Motor::index` order (left, right, turret
/// rotation, turret elevation).
pub const fn motors_of(axis: Axis) -> [bool; 4] {
    match axis {
        Axis::Move | Axis::Turn => [true, true, false, false],
        Axis::Rotate => [false, false, true, false],
        Axis::Elevate => [false, false, false, true],
    }
}

/// What the master's events allow the board to receive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EStopModel {
    /// The E-stop latch as the master's writes (and a voltage fault) set it.
    pub latched: bool,
    /// Per motor: may be driven (no E-stop since, or a motion command since the resume).
    motor_ok: [bool; 4],
    /// Per output of [`ACTUATOR_OUTPUTS`]: may be switched on.
    switch_ok: [bool; 5],
}

impl Default for EStopModel {
    fn default() -> Self {
        EStopModel::new()
    }
}

impl EStopModel {
    /// Not latched; every motor and output free.
    pub const fn new() -> EStopModel {
        EStopModel {
            latched: false,
            motor_ok: [true; 4],
            switch_ok: [true; 5],
        }
    }

    /// `FF 00` was obeyed, or a voltage fault latched the E-stop: nothing may move or switch on.
    pub fn latch(&mut self) {
        self.latched = true;
        self.motor_ok = [false; 4];
        self.switch_ok = [false; 5];
    }

    /// `FF 01` cleared the latch; each motor and output still waits for its own new command.
    pub fn resume(&mut self) {
        self.latched = false;
    }

    /// A motion command for these motors ([`motors_of`]) was obeyed.
    pub fn motion(&mut self, motors: [bool; 4]) {
        for (ok, m) in self.motor_ok.iter_mut().zip(motors) {
            *ok |= m;
        }
    }

    /// A command that may switch on output `i` of [`ACTUATOR_OUTPUTS`] was obeyed.
    pub fn switch_on(&mut self, i: usize) {
        if let Some(ok) = self.switch_ok.get_mut(i) {
            *ok = true;
        }
    }

    /// Which motors may be driven now; pass it to [`EStopModel::check`] as the state before an
    /// operation.
    pub fn motor_ok(&self) -> [bool; 4] {
        self.motor_ok
    }

    /// Checks what `board` received since its log was cleared, and the controller's latch,
    /// against the model; `before` is [`EStopModel::motor_ok`] from before the operation (a
    /// duty the operation sent may be non-zero only when the motor was free before and after).
    /// `Err` says what broke the invariant.
    pub fn check(
        &self,
        before: [bool; 4],
        board: &SimBoard,
        controller: &Controller,
    ) -> Result<(), String> {
        for &(m, d) in &board.drives {
            let i = m.index();
            if d != 0 && !(before[i] && self.motor_ok[i]) {
                return Err(format!(
                    "{m:?} driven at {d} after E-stop without resume and a new motion command"
                ));
            }
        }
        for &(o, on) in &board.sets {
            if o == Output::Relay {
                if on && self.latched {
                    return Err("relay closed while latched".into());
                }
            } else if let Some(i) = ACTUATOR_OUTPUTS.iter().position(|&x| x == o) {
                if on && !self.switch_ok[i] {
                    return Err(format!("{o:?} on after E-stop without a new command"));
                }
            }
        }
        if controller.estopped() != self.latched {
            return Err(format!(
                "latch: the controller's is {}, the model's {}",
                controller.estopped(),
                self.latched
            ));
        }
        if self.latched
            && (controller.relay() || !controller.status().contains(Status::EMERGENCY_STOP))
        {
            return Err("latched, but the relay is closed or the status lacks E-stop".into());
        }
        Ok(())
    }
}
