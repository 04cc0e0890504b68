//! `hull-sim`: the hull controller on the host, with no hardware. One crate for everything
//! that simulates the hull: the library's integration tests, benches and fuzz targets, the
//! `virtual_hull` example, the `hull --virtual` backend of the command-line tool (and through
//! it the Python package) and the emulation harnesses' script players.
//!
//! - [`board`]: [`SimBoard`], the recording fake board (every trait of `hull_controller::hw`
//!   on one type, with an optional log of every call).
//! - [`virtual_bus`]: [`VirtualHull`], the hull on a [`SimBoard`] behind an in-process
//!   `embedded_hal::i2c::I2c` bus with a simulated µs clock, recording the bus events it
//!   delivers when asked; [`virtual_bus::play_transaction`], one transaction as the target's
//!   bus events, for any bus model (the tests' buses with NACKs or glitches too).
//! - [`recorder`]: [`BusRecorder`], the master's write transactions as a stream of bus events
//!   spells them (which frame an event closes), for harnesses that feed the target raw events.
//! - [`script`]: the `.hull` bus-script language: [`script::parse`] into [`script::Cmd`]s, the
//!   master's PEC ([`script::PecMode`]) and the read format ([`script::format_read`]). The
//!   language is described in `examples/virtual_hull.rs` (`cargo doc --example
//!   virtual_hull`); `examples/scripts/*.hull` are the shipped scripts, each with the output
//!   it must print.
//! - [`play`]: the script runner every player shares: [`play::Bench`], a board a script plays
//!   on (its primitives only), and [`play::play`], which plays a parsed script on one and
//!   writes what each line prints.
//! - [`run`] (with the `ext` feature): [`run::Sim`], the host model, the hull with a simulated
//!   millisecond clock as a bench, and [`run::run`] to parse and play a whole script on it.
//! - [`plan`]: a script in two passes for a player that cannot link this crate: the steps it
//!   needs ([`plan::Recorder`]), then its output from their outcomes ([`plan::Replay`]).
//! - [`estop`]: [`estop::EStopModel`], the E-stop invariant as a model a harness keeps beside
//!   the hull and checks the board against (the fuzz targets and the invariants test).
//! - [`plot`]: a recorded run as an SVG picture.
//! - [`json`]: a parsed script, and the two passes of [`plan`], as JSON, for players that
//!   cannot link this crate (the RP2040 emulation harness, in JavaScript); the
//!   `hull-script-json` binary prints them.
//!
//! The crate depends on `hull-controller` without its default features: the build that uses
//! it decides (the library's own `cargo test --no-default-features` stays a protocol v1
//! build). The `ext` feature turns on the controller's `ext` and the script runner.

#![warn(missing_docs)]

pub mod board;
pub mod estop;
pub mod json;
pub mod plan;
pub mod play;
pub mod plot;
pub mod recorder;
#[cfg(feature = "ext")]
pub mod run;
pub mod script;
pub mod virtual_bus;

pub use board::{SimBoard, DEFAULT_BATTERY_RAW};
pub use recorder::BusRecorder;
pub use virtual_bus::VirtualHull;
