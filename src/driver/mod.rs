//!
//! The hull controller as an I2C device, for a Raspberry Pi (`linux-embedded-hal`) or any MCU
//! with an `embedded-hal` 1.0 bus. [`HullController`](crate::driver::HullController) is generic over [`embedded_hal::i2c::I2c`]. It has one method per
//! command of protocol v1 and one per query, takes and returns typed values, and rejects an
//! argument out of range with [`Error::InvalidInputData`](crate::driver::Error::InvalidInputData) before anything reaches the bus.
//! [`HullController::destroy`](crate::driver::HullController::destroy) hands the bus back. With the `async` feature,
//! `HullControllerAsync` has the same methods over `embedded_hal_async::i2c::I2c`, generated
//! from the same source.
//!
//! | call | on the bus (address 0x08, PEC off) |
//! |---|---|
//! | [`tracks_move`](crate::driver::HullController::tracks_move), [`tracks_turn`](crate::driver::HullController::tracks_turn), [`turret_rotate`](crate::driver::HullController::turret_rotate), [`turret_elevate`](crate::driver::HullController::turret_elevate) | write `[0x20 / 0x21 / 0x10 / 0x11, percent + 100]` |
//! | [`laser`](crate::driver::HullController::laser), [`ir`](crate::driver::HullController::ir) | write `[0x30 / 0x31, 0 / 1]` |
//! | [`fire`](crate::driver::HullController::fire) | write `[0x32, pulse_ms]` |
//! | [`front_lights`](crate::driver::HullController::front_lights), [`rear_lights`](crate::driver::HullController::rear_lights) | write `[0x40 / 0x41, 0 / 1 / 2]` |
//! | [`emergency_stop`](crate::driver::HullController::emergency_stop), [`resume`](crate::driver::HullController::resume) | write `[0xFF, 0 / 1]` |
//! | [`battery`](crate::driver::HullController::battery), [`position`](crate::driver::HullController::position), [`cannon_ready`](crate::driver::HullController::cannon_ready), [`gps`](crate::driver::HullController::gps), [`all_sensors`](crate::driver::HullController::all_sensors), [`status`](crate::driver::HullController::status) | `write_read`: write `[0xE0 / 0xE1 / 0xE2 / 0xE3 / 0xEF / 0xF0]`, repeated START, read 5 / 4 / 1 / 8 / 16 / 1 bytes |
//!
//! # Guarantees
//!
//! - A query is one combined transaction (write the code, repeated START, read), so the
//!   controller answers exactly that query: no race with its main loop, and no other master's
//!   selection in between (PROTOCOL.md §1).
//! - No method panics. A call that returns [`Error::InvalidInputData`](crate::driver::Error::InvalidInputData) or [`Error::TooSoon`](crate::driver::Error::TooSoon)
//!   has sent nothing.
//!
//! # PEC
//!
//! [`HullController::enable_pec`](crate::driver::HullController::enable_pec) turns on the SMBus PEC of PROTOCOL.md §5. Every write then
//! ends with CRC-8/SMBUS over the address byte and the written bytes, `CRC(addr<<1 | 0, code,
//! data)`. Every query reads one byte more and checks `CRC(addr<<1 | 0, code, addr<<1 | 1,
//! response…)`, returning [`Error::Pec`](crate::driver::Error::Pec) on a mismatch. Its write part carries no PEC of its
//! own (SMBus "Read Byte" style: the one PEC at the end covers the whole transaction). The
//! driver does this itself because the Linux kernel does not check PEC on I2C block reads.
//!
//! # Command spacing
//!
//! The spec (§8) says not to send commands faster than every 20 ms.
//! [`HullController::with_spacing`](crate::driver::HullController::with_spacing) takes a [`Clock`](crate::driver::Clock) and makes every transaction (command or
//! query) start at least [`Paced::MIN_SPACING_MS`](crate::driver::Paced::MIN_SPACING_MS) after the previous one. The driver never
//! busy-waits and never waits by itself: a call made too soon sends nothing and returns
//! [`Error::TooSoon`](crate::driver::Error::TooSoon) with the milliseconds left, like `nb::Error::WouldBlock`. To wait,
//! call [`HullController::wait_for_spacing`](crate::driver::HullController::wait_for_spacing) with a `DelayNs` first. It makes one
//! `delay_ms` call for exactly the time left, so a thread sleeps on Linux and an async task
//! yields to its executor.
//!
//! # Example
//!
//! ```
//! use hull_controller::driver::{Error, HullController};
//! use hull_controller::wire::{LightMode, Percent, Status};
//! # use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
//! # let mut i2c = Mock::new(&[
//! #     Transaction::write(0x08, vec![0x20, 150]),
//! #     Transaction::write(0x08, vec![0x40, 2]),
//! #     Transaction::write_read(0x08, vec![0xE0], vec![0xB0, 0x04, 3, 1, 0]),
//! #     Transaction::write_read(0x08, vec![0xF0], vec![0x29]),
//! # ]);
//!
//! let mut hull = HullController::new(i2c); // 0x08
//! hull.tracks_move(Percent::new(50).unwrap())?; // [0x20, 150]
//! hull.front_lights(LightMode::Blink)?;
//! assert_eq!(hull.tracks_move_percent(101), Err(Error::InvalidInputData)); // nothing sent
//!
//! let battery = hull.battery()?;
//! assert_eq!(battery.centivolts, 1200); // 12.00 V
//! let status = hull.status()?;
//! assert!(status.contains(Status::BATTERY_RELAY | Status::FRONT_LIGHT_ON));
//!
//! let mut i2c = hull.destroy();
//! # i2c.done();
//! # Ok::<(), Error<embedded_hal::i2c::ErrorKind>>(())
//! ```
//!
//! # Adding a call
//!
//! A new command or query is one more method in the `driver!` macro of `device_impl.rs`,
//! written once for sync and async. It frames its bytes through `write_payload(&[code,
//! data…])` or reads through `read_payload(&[code…], &mut response)`, which add and check the
//! PEC and apply the spacing, and then decodes the response with a layout of
//! [`crate::wire::response`]. Writes of up to [`MAX_WRITE`](crate::driver::MAX_WRITE) bytes and responses of up to
//! [`MAX_READ`](crate::driver::MAX_READ) bytes fit.

mod device_impl;
mod types;

#[cfg(feature = "async")]
pub use device_impl::HullControllerAsync;
pub use device_impl::{HullController, DEFAULT_ADDRESS, MAX_READ, MAX_WRITE};
pub use types::{Clock, Error, Paced, Pacing, Unpaced};
