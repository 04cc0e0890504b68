//! Plays virtual-hull scripts against the emulated firmware and prints what the host
//! interpreter would print (`cargo run --example virtual_hull -- FILE` at the root).
//!
//! usage: hull-script [--elf FW.elf] [--khz 100|400] FILE.hull...
//! The firmware defaults to `$HULL_ELF`, else `../atmega328p/target/avr-none/release/hull.elf`.
use simavr_harness::hull::{default_elf, Hull};
use simavr_harness::script::{parse, Runner};
use std::io::Write;
use std::path::PathBuf;

fn main() {
    let mut elf = default_elf();
    let mut khz = 400u32;
    let mut files = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--elf" => elf = PathBuf::from(args.next().expect("--elf PATH")),
            "--khz" => khz = args.next().and_then(|k| k.parse().ok()).expect("--khz N"),
            _ => files.push(PathBuf::from(a)),
        }
    }
    if files.is_empty() {
        eprintln!("usage: hull-script [--elf FW.elf] [--khz 100|400] FILE.hull...");
        std::process::exit(2);
    }
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let cmds = match parse(&text) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("{}: {e}", f.display());
                std::process::exit(1);
            }
        };
        let mut hull = Hull::new(&elf, khz * 1000);
        let mut runner = Runner::new(&mut hull);
        if let Err(e) = runner.run(&cmds, &mut out) {
            eprintln!("{}: {e}", f.display());
            std::process::exit(1);
        }
        for l in &runner.late {
            eprintln!(
                "{}: late (did not fit in its millisecond although the clock was held): {l}",
                f.display()
            );
        }
        out.flush().unwrap();
    }
}
