//!
//! The hull controller as an I2C device, for a Raspberry Pi (`linux-embedded-hal`) or any MCU
//! with an `embedded-hal` 1.0 bus. [`HullController`](crate::driver::HullController) is generic over [`embedded_hal::i2c::I2c`]. It has one method per
//! command of protocol v1 and one per query, the same for the extensions, takes and returns typed values, and rejects an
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
//! The extensions (**ext**, docs/protocol.md §5–7, the extension table of docs/protocol.md §6):
//!
//! | call | on the bus (address 0x08, PEC off) | needs |
//! |---|---|---|
//! | [`version`](crate::driver::HullController::version), [`probe`](crate::driver::HullController::probe) | write `[0xF2]`, STOP; read 9 bytes | — |
//! | [`set_speed16`](crate::driver::HullController::set_speed16) | write `[0x22 / 0x23 / 0x12 / 0x13, lo, hi, pec]`, i16 in 0.01 % (PEC always) | `PARAMS_16` |
//! | [`arm`](crate::driver::HullController::arm), [`disarm`](crate::driver::HullController::disarm) | write `[0x33, 1 / 0]` | `ARMING` |
//! | [`select_telemetry`](crate::driver::HullController::select_telemetry) | write `[0x50, mask lo, mask hi, pec]` (PEC always) | `TELEMETRY` |
//! | [`set_pec_required`](crate::driver::HullController::set_pec_required) | write `[0x60, 0 / 1]` | `OPTIONS`, `PEC` |
//! | [`set_link_timeout`](crate::driver::HullController::set_link_timeout) | write `[0x61, ms lo, ms hi, pec]` (PEC always) | `OPTIONS`, `LINK_LOSS` |
//! | [`set_arming_required`](crate::driver::HullController::set_arming_required) | write `[0x62, 0 / 1]` | `OPTIONS`, `ARMING` |
//! | [`gps_precise`](crate::driver::HullController::gps_precise) | write `[0xE4]`, STOP; read 15 bytes | `GPS_PRECISE` |
//! | [`telemetry`](crate::driver::HullController::telemetry) | write `[0xE5]`, STOP; read 3 + the selected fields' bytes | `TELEMETRY` |
//! | [`diagnostics`](crate::driver::HullController::diagnostics) | write `[0xF1]`, STOP; read 32 bytes | `DIAGNOSTICS_ASCII` |
//! | [`counters`](crate::driver::HullController::counters) | write `[0xF3]`, STOP; read 27 bytes | `COUNTERS` |
//! | [`options`](crate::driver::HullController::options) / [`peek_options`](crate::driver::HullController::peek_options) | write `[0xF4]`, STOP; read 7 bytes / the read only | `OPTIONS` |
//!
//! # Guarantees
//!
//! - A v1 query is one combined transaction (write the code, repeated START, read), so the
//!   controller answers exactly that query: no race with its main loop, and no other master's
//!   selection in between (docs/protocol.md §1).
//! - An extension query is a write, then plain reads (see [Extensions](#extensions)); a
//!   response is used only when its byte 0 is the query's code (and, with PEC, its PEC
//!   matches), so a stale or foreign response is never decoded as this query's.
//! - No method panics. A call that returns [`Error::InvalidInputData`](crate::driver::Error::InvalidInputData), [`Error::TooSoon`](crate::driver::Error::TooSoon)
//!   or [`Error::Unsupported`](crate::driver::Error::Unsupported) has sent nothing.
//!
//! # PEC
//!
//! [`HullController::enable_pec`](crate::driver::HullController::enable_pec) turns on the SMBus PEC of docs/protocol.md §5. Every write then
//! ends with CRC-8/SMBUS over the address byte and the written bytes, `CRC(addr<<1 | 0, code,
//! data)`. Every query reads one byte more and checks `CRC(addr<<1 | 0, code, addr<<1 | 1,
//! response…)`, returning [`Error::Pec`](crate::driver::Error::Pec) on a mismatch. Its write part carries no PEC of its
//! own (SMBus "Read Byte" style: the one PEC at the end covers the whole transaction). The
//! driver does this itself because the Linux kernel does not check PEC on I2C block reads.
//!
//! # Extensions
//!
//! **Discovery.** [`HullController::probe`](crate::driver::HullController::probe) reads 0xF2 and
//! remembers the capability bits ([`Capabilities`](crate::wire::response::Capabilities)); a
//! controller that answers like a plain v1 controller (no `F2 'H' 'C'`) gets none. After a
//! probe, an extension call the controller lacks returns
//! [`Error::Unsupported`](crate::driver::Error::Unsupported) with the missing bits and sends
//! nothing. Without a probe every call just tries: a v1 controller ignores an extension
//! command (latching its error bit for the unknown code) and answers an extension query with
//! its status byte, which the driver reports as [`Error::NotReady`](crate::driver::Error::NotReady)
//! ([`version`](crate::driver::HullController::version): `Ok(None)`). Every v1 call works on
//! either kind of controller, unchanged. One caution: the published reference firmware stops
//! its periodic work for good on an unknown code (docs/protocol.md §9), 0xF2 included; do not
//! probe a controller that may run it.
//!
//! A probe, then an extension command (extension queries take a `DelayNs` for the short wait
//! they may need, see below):
//!
//! ```rust
//! use hull_controller::driver::{Error, HullController};
//! use hull_controller::wire::response::Capabilities;
//! # use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
//! # struct NoDelay;
//! # impl embedded_hal::delay::DelayNs for NoDelay { fn delay_ns(&mut self, _: u32) {} }
//! # let i2c = Mock::new(&[
//! #     Transaction::write(0x08, vec![0xF2]),
//! #     Transaction::read(0x08, vec![0xF2, b'H', b'C', 0, 1, 0, 1, 0xFF, 0x01]),
//! #     Transaction::write(0x08, vec![0x61, 0xF4, 0x01, 0x8E]),
//! # ]);
//! # let mut delay = NoDelay;
//! let mut hull = HullController::new(i2c);
//! let version = hull.probe(&mut delay)?.expect("an extended controller");
//! assert!(version.capabilities.contains(Capabilities::LINK_LOSS));
//! hull.set_link_timeout_ms(500)?; // failsafe after 500 ms without a valid frame
//! # hull.destroy().done();
//! # Ok::<(), Error<embedded_hal::i2c::ErrorKind>>(())
//! ```
//!
//! **Extension queries** are two transactions. The controller renders extension responses
//! into one buffer once its main loop has seen the query's write (an 8-bit MCU cannot
//! pre-render them all), so the driver writes the query, ends it with STOP, and then reads
//! with plain reads, checking that byte 0 is the query's code (0xF2 also its magic `HC`).
//! A read that starts otherwise is the buffer's previous content: the driver reads again, at
//! most [`EXTENSION_READ_ATTEMPTS`](crate::driver::EXTENSION_READ_ATTEMPTS) reads in all, and
//! then returns [`Error::NotReady`](crate::driver::Error::NotReady), which a caller may retry.
//! Between reads it waits [`EXTENSION_RETRY_US`](crate::driver::EXTENSION_RETRY_US) through the
//! `DelayNs` every extension query takes as an argument (a thread sleep on Linux, a timer
//! await in the async twin): the driver never busy-waits. The choice of an argument over a
//! bare `NotReady`: the wait is nearly always needed once on real hardware (the first read
//! comes before the controller's next main-loop pass), and a `DelayNs` makes that one call
//! instead of a retry loop in every caller.
//!
//! With PEC on, the query's write is `[code, 0x00, pec]`, docs/protocol.md §1's
//! `[query, x, pec]` (the controller checks its PEC, and a code byte corrupted into a
//! one-data-byte command is rejected by it too, where `[code, pec]` would be obeyed), and
//! each read takes one byte more, checked as a plain read's PEC, CRC(addr<<1 | 1,
//! response…), once byte 0 matched.
//!
//! **PEC mandatory.** [`set_pec_required(true)`](crate::driver::HullController::set_pec_required)
//! turns the driver's PEC on before it sends the option (so that write carries one already)
//! and leaves it on; turning the driver's PEC off afterwards gets the driver's writes
//! rejected (queries and `FF 00` excepted).
//!
//! **Link loss.** Every valid frame keeps the controller's link-loss watch alive, query
//! writes included: polling any query counts as a live master. The flip side:
//! [`options`](crate::driver::HullController::options) writes 0xF4, which restores a lost link
//! before the answer is rendered; [`peek_options`](crate::driver::HullController::peek_options)
//! re-reads the selected 0xF4 without a write and can see `link_lost` true.
//! [`CountersReport::link_losses`](crate::wire::response::CountersReport::link_losses) counts
//! every activation either way.
//!
//! # Refused writes
//!
//! A controller that cannot take a write now (its queue of received frames is full) refuses
//! it on the bus: it does not acknowledge a data byte. The write did not act and is not
//! latched as an error (0xF3 counts it), so it can simply be sent again. The driver reports
//! it as [`Error::I2c`](crate::driver::Error::I2c) with the bus's
//! `ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data)`, for which
//! [`Error::is_refused`](crate::driver::Error::is_refused) is true; the driver does not
//! retry by itself. A controller never refuses `FF 00` once acknowledged, and a master that
//! sends eight writes back to back at 400 kHz sees no refusal. Whether a refusal is told
//! apart from other NACKs depends on the HAL (see `is_refused`).
//!
//! # Command spacing
//!
//! The spec (§8) says not to send commands faster than every 20 ms.
//! [`HullController::with_spacing`](crate::driver::HullController::with_spacing) takes a [`Clock`](crate::driver::Clock) and makes every transaction (command or
//! query) start at least [`Paced::MIN_SPACING_MS`](crate::driver::Paced::MIN_SPACING_MS) after the previous one. An extension query's
//! write and the reads after it count as one transaction: the spacing is checked before the
//! write only. The driver never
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
//! # Example: extensions
//!
//! ```
//! use embedded_hal_mock::eh1::delay::NoopDelay;
//! use hull_controller::driver::{Error, HullController};
//! use hull_controller::wire::response::{Capabilities, TelemetryFields};
//! # use embedded_hal_mock::eh1::i2c::{Mock, Transaction};
//! # let i2c = Mock::new(&[
//! #     Transaction::write(0x08, vec![0xF2]),
//! #     Transaction::read(0x08, vec![0xF2, b'H', b'C', 0, 1, 0, 1, 0x08, 0x00]),
//! #     Transaction::write(0x08, vec![0x50, 0x02, 0x00, 0x69]),
//! #     Transaction::write(0x08, vec![0xE5]),
//! #     Transaction::read(0x08, vec![0xE5, 0x02, 0x00, 0xB0, 0x04]),
//! # ]);
//!
//! let mut hull = HullController::new(i2c);
//! let mut delay = NoopDelay; // e.g. linux_embedded_hal::Delay
//! let version = hull.probe(&mut delay)?.expect("not a plain v1 controller");
//! assert_eq!(version.capabilities, Capabilities::TELEMETRY);
//!
//! hull.select_telemetry(TelemetryFields::BATTERY_CV)?; // [0x50, 0x02, 0x00, pec]
//! let t = hull.telemetry(&mut delay)?; // write [0xE5], STOP, read 5 bytes
//! assert_eq!(t.battery_centivolts, Some(1200));
//! assert_eq!(hull.arm(), Err(Error::Unsupported(Capabilities::ARMING))); // nothing sent
//! # hull.destroy().done();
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
//! [`MAX_READ`](crate::driver::MAX_READ) bytes fit. `read_payload` is for v1 queries, answered
//! within the combined transaction; an extension query goes through `extension(query, len,
//! delay)` (write, STOP, checked reads, see "Extensions" above), and an extension call first
//! checks the probed capabilities with `self.core.require(..)`.

mod device_impl;
mod types;

#[cfg(feature = "async")]
pub use device_impl::HullControllerAsync;
pub use device_impl::{
    DiagnosticsText, HullController, DEFAULT_ADDRESS, EXTENSION_READ_ATTEMPTS, EXTENSION_RETRY_US,
    MAX_READ, MAX_WRITE,
};
pub use types::{Clock, Error, Paced, Pacing, Unpaced};
