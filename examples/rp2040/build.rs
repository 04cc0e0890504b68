//! Puts `memory.x` where the linker finds it, as embassy's `examples/rp/build.rs` does: the
//! linker runs in another directory, and cortex-m-rt's `link.x` includes `memory.x` by name.

use std::env;
use std::fs;
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::write(out.join("memory.x"), include_bytes!("memory.x")).expect("write memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    // Re-run only when the memory map changes, not on every source edit.
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
}
