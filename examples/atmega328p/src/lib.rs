//! Board support for the hull controller on an Arduino Nano (ATmega328P at 16 MHz).
//!
//! - [`twi`]: an interrupt-driven TWI slave driver with an asm front end that releases SCL
//!   18 cycles (under 2 µs) after each bus event (reusable on its own).
//! - [`board`]: pins, PWM, ADC, watchdog and reset cause: the `hull_controller::hw` traits.
//! - [`clock`]: a millisecond clock read from Timer1, with no interrupt.
//! - [`shared`]: a cell shared between the main loop and the TWI interrupt.
//!
//! The binary is `src/bin/hull.rs`; the wiring is in the crate's README.
#![no_std]
#![feature(asm_experimental_arch)]

pub mod board;
pub mod clock;
pub mod shared;
pub mod twi;
