//! Link arguments that depend on the features (`.cargo/config.toml` has the others).
fn main() {
    // The `ext` build copies with memcpy (extension responses): avr-libc's (18 B), not
    // compiler-builtins' (384 B). Marked undefined, it is taken from libc, which the config
    // puts before the other libraries; the v1 build calls no memcpy and leaves it out.
    if std::env::var_os("CARGO_FEATURE_EXT").is_some() {
        println!("cargo:rustc-link-arg-bins=-Wl,-u,memcpy");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
