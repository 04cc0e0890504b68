//! Prints how the TWI front end enters each body (see `simavr_harness::saves`): by a jump into
//! an `extern "avr-interrupt"` body (the registers its prologue saves and those it uses) or by
//! a call of an `extern "C"` body (the registers the front end pushes), and whether the
//! contract holds; then anything the front end itself changes that it should not.
//!
//!     cargo run --release --example saves -- path/to/hull.elf

use simavr_harness::hull::default_elf;
use simavr_harness::saves::{check, front_end_faults};

fn main() {
    let elf = std::env::args()
        .nth(1)
        .map(Into::into)
        .unwrap_or_else(default_elf);
    for b in check(&elf, "__vector_24").unwrap_or_else(|e| panic!("{e}")) {
        let name = b.body.rsplit("___twi_slave_").next().unwrap_or(&b.body);
        println!(
            "{name:12} {:?}: saves {:?}{} uses {:?} {}",
            b.entry,
            b.saved,
            if b.r1_cleared { " (r1 cleared)" } else { "" },
            b.used,
            if b.ok() {
                "ok".to_string()
            } else {
                format!("BROKEN (unsaved {:?})", b.unsaved())
            }
        );
    }
    for f in front_end_faults(&elf, "__vector_24").unwrap_or_else(|e| panic!("{e}")) {
        println!("front end: {f}");
    }
}
