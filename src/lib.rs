//! # hull-controller
//!
//! The I2C command protocol of an RC tank's hull controller (an ATmega328P I2C target at
//! 0x08, a Raspberry Pi as the master), as a portable `no_std` library with no allocation,
//! no `unsafe` and no panic on any input.
//!
//! - [`wire`]: the command table ([`wire::Code::TABLE`]: every code, once), [`wire::decode`]
//!   of one write into a typed [`wire::Command`] or a typed [`wire::DecodeError`], the
//!   response layouts of [`wire::response`], the [`wire::Status`] byte and the SMBus
//!   [`wire::Pec`]. No state.
//! - [`scale`]: the maps between the wire's 0–200 scale, percent, the arcade mix, deadband,
//!   battery compensation, PWM [`scale::Duty`] and ADC → centivolts ([`scale::AdcScale`]),
//!   all in integer arithmetic sized for an 8-bit MCU.
//! - [`machines`]: the timing state machines (motor ramps, cannon pulse and cooldown, blink,
//!   battery monitor, I2C-timeout watch, watchdog supervisor) on a wrapping millisecond clock
//!   that the caller passes in ([`Instant`]).
//! - [`Controller`]: protocol v1's state (and, with `ext`, the extensions');
//!   [`target::Target`]: the bus side, small enough for an interrupt; [`Hull`]: both with a
//!   board's [`hw::Hardware`] for one thread of control.
//! - [`hw`]: the hardware boundary as small traits. The core owns no pins.
//! - [`Config`]: the spec's numbers as defaults, in one place.
//! - [`driver`]: the master's side, [`driver::HullController`] over an `embedded-hal` 1.0
//!   `I2c` (a Raspberry Pi through `linux-embedded-hal`, or any MCU): one method per command
//!   and query, typed values and errors, optional PEC and command spacing; its async twin is
//!   behind the `async` feature.
//!
//! The specification is the *Hull Controller API Reference*; where it is silent, the
//! project's `docs/protocol.md` decides. It sets out the whole protocol.
//!
//! ## Example
//!
//! ```
//! use hull_controller::wire::{decode, Axis, Command, Percent};
//!
//! // The spec's Python example: bus.write_byte_data(0x08, 0x20, 150)
//! let frame = decode(0x08, &[0x20, 150])?;
//! assert_eq!(frame.command, Command::Speed(Axis::Move, Percent::new(50).unwrap()));
//! # Ok::<(), hull_controller::wire::DecodeError>(())
//! ```
//!
//! ## Features
//!
//! - `ext` (default): the controller side of the protocol extensions (docs/protocol.md §5–7).
//!   Without it the [`Controller`] and [`target::Target`] implement protocol v1 only: the
//!   extension codes are unknown commands; the wire types and the driver stay complete.
//! - `async`: the driver's async twin over `embedded-hal-async`.
//! - `defmt`: `defmt::Format` on the public types.
//! - `arbitrary`: `arbitrary::Arbitrary` on commands, values and bus events, for fuzzing
//!   (links `std`, as `arbitrary` needs it).

#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

// `arbitrary` (a fuzzing aid, host only) and the unit tests need std; the library never
// uses it.
#[cfg(any(test, feature = "arbitrary"))]
extern crate std;

pub mod config;
pub mod controller;
/// The master-side driver: a `HullController` over an `embedded-hal` I2C bus.
pub mod driver;
pub mod hw;
pub mod machines;
pub mod scale;
pub mod target;
pub mod time;
pub mod wire;

pub use config::Config;
pub use controller::{Controller, Hull};
pub use time::{Duration, Instant};

/// xorshift32: the unit tests' reproducible pseudo-random inputs (one generator for all of them).
#[cfg(test)]
pub(crate) struct XorShift(pub(crate) u32);

#[cfg(test)]
impl XorShift {
    /// The next state, which is also the value.
    pub(crate) fn next(&mut self) -> u32 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        x
    }
}

/// The README's Rust examples, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

/// The porting guide's recipes (docs/porting.md), compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../docs/porting.md")]
pub struct PortingDoctests;
