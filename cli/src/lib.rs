//! `hull`: the RC tank's hull controller from a Raspberry Pi's command line.
//!
//! The binary is a thin `main` over this library: [`cli`] is the command line (clap), the
//! commands run through the crate's driver (`hull_controller::driver::HullController`) over
//! either the Pi's I2C bus (`linux-embedded-hal`) or [`sim::VirtualHull`], the controller
//! running in-process on simulated hardware and time (`hull --virtual …`). [`errors`] turns
//! the driver's errors into the documented exit codes and into hints a Pi user can act on.
//!
//! See `cli/README.md` for the commands, the exit codes and the JSON schema.

#![warn(missing_docs)]

pub mod cli;
pub mod errors;
pub mod report;
pub mod run;
/// The simulation crate (`hull-sim`): [`sim::VirtualHull`] is the bus, delay and clock of
/// `hull --virtual`.
pub use hull_sim as sim;
