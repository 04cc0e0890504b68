//! Runs the ATmega328P hull firmware (`examples/atmega328p`) in simavr, as the I2C bus master.
//!
//! - [`avr`]: the simulator with a cycle-timed I2C master, SCL-stretch and ISR-cycle logs,
//!   pin and PWM logs, ADC inputs; survives MCU resets (watchdog).
//! - [`hull`]: the firmware's pin map, clock and main-loop synchronisation.
//! - [`script`]: the virtual hull's script language against the emulated firmware.
//! - [`elf`]: symbol addresses and section sizes from the ELF.
//! - [`saves`]: the TWI front end's register saves checked against the disassembly.
//!
//! Binaries: `hull-script` (play scripts), `report` (the budget report). Tests: `tests/`.
//!
//! simavr's TWI is message based (no wires); see `avr.rs` for the bus timing model and the
//! model's quirks the master works around.

pub mod avr;
pub mod elf;
pub mod hull;
pub mod saves;
pub mod script;
