//! The porting guide's recipes for two RP2040 HALs (docs/porting.md §3 and §4), as code that
//! CI compiles (`cargo check --target thumbv6m-none-eabi` here). The guide shows the part of
//! each between its `// recipe begin` and `// recipe end` lines, and `scripts/check-recipes.sh`
//! checks that the two are the same.
//!
//! Neither is a firmware: each is the interrupt's (or the task's) mapping from the HAL's I2C
//! target events to `hull_controller::target::Target`. The RP2040 board
//! (`examples/rp2040`) goes further than §3, on the peripheral's registers.

#![no_std]

pub mod embassy_i2c_slave;
pub mod hal_event_iterator;
