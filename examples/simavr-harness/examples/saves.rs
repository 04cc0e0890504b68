//! Prints each TWI body's save list and the registers it uses (see `simavr_harness::saves`):
//! what to write into the `saves { … }` lists of `src/bin/hull.rs` when `tests/saves.rs` fails
//! (the call-clobbered registers a body uses, but r24 and r25), and the registers a list saves
//! for nothing.
//!
//!     cargo run --release --example saves -- path/to/hull.elf

use simavr_harness::hull::default_elf;
use simavr_harness::saves::check;

fn main() {
    let elf = std::env::args()
        .nth(1)
        .map(Into::into)
        .unwrap_or_else(default_elf);
    for b in check(&elf, "__vector_24").unwrap_or_else(|e| panic!("{e}")) {
        let name = b.body.rsplit("___twi_slave_").next().unwrap_or(&b.body);
        let unused = b.unused();
        println!(
            "{name:12} saves {:?}{} uses {:?} {}{}",
            b.saved,
            if b.r1_cleared { " (r1 cleared)" } else { "" },
            b.used,
            if b.ok() { "ok" } else { "MISSING" },
            if unused.is_empty() {
                String::new()
            } else {
                format!(" (saved, not used: {unused:?})")
            }
        );
    }
}
