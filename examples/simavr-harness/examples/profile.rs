//! Cycle profile of the firmware by program counter (diagnostics): runs a scenario and prints
//! `pc cycles isr` lines (pc in bytes, hex; isr 1 inside an interrupt handler), for
//! post-processing with avr-addr2line (see `scripts/avr-profile.sh`).
//! usage: cargo run --release --example profile -- idle|motor|traffic [FW.elf] > prof.txt
use simavr_harness::hull::{default_elf, Hull};

fn main() {
    let mut args = std::env::args().skip(1);
    let what = args.next().unwrap_or_else(|| "idle".into());
    let elf = args.next().map(Into::into).unwrap_or_else(default_elf);
    let mut h = Hull::new(&elf, 400_000);
    h.boot().unwrap();
    h.settle(2).unwrap();
    h.avr.run_ms(5).unwrap();
    match what.as_str() {
        "idle" => {
            h.avr.profile_start();
            h.avr.run_ms(100).unwrap();
        }
        "motor" => {
            h.write(&[0x20, 200]).unwrap();
            h.write(&[0x10, 150]).unwrap();
            h.avr.profile_start();
            h.avr.run_ms(200).unwrap();
        }
        "traffic" => {
            h.avr.profile_start();
            for _ in 0..20 {
                for (b, n) in [
                    (&[0x20u8, 150][..], 0usize),
                    (&[0xEF], 16),
                    (&[0xF0], 1),
                    (&[0xE0], 5),
                    (&[], 3),
                ] {
                    if n == 0 {
                        h.write(b).unwrap()
                    } else if b.is_empty() {
                        h.read(n).map(|_| ()).unwrap()
                    } else {
                        h.write_read(b, n).map(|_| ()).unwrap()
                    }
                    h.settle(2).unwrap();
                }
            }
        }
        _ => panic!("idle|motor|traffic"),
    }
    let calls = h.avr.calls_take();
    if let Some(path) = std::env::var_os("CALLS_OUT") {
        let mut c: Vec<_> = calls.into_iter().collect();
        c.sort();
        let text: String = c
            .iter()
            .map(|(pc, (n, cyc))| format!("{pc:x} {n} {cyc}\n"))
            .collect();
        std::fs::write(path, text).unwrap();
    }
    let mut v: Vec<_> = h.avr.profile_take().into_iter().collect();
    v.sort();
    for ((pc, isr), c) in v {
        println!("{pc:x} {c} {}", isr as u8);
    }
}
