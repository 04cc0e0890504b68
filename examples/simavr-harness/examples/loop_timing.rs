//! Main-loop pass durations (cycles between LOOP_PASSES increments), idle and around
//! transactions (diagnostics). usage: cargo run --release --example loop_timing [FW.elf]
use simavr_harness::hull::{default_elf, Hull};

fn passes(h: &mut Hull, cycles: u64) -> Vec<u64> {
    let mut out = Vec::new();
    let end = h.avr.cycles() + cycles;
    let mut t0 = h.avr.cycles();
    while let Some(now) = h.next_pass(4, end).unwrap() {
        out.push(now - t0);
        t0 = now;
    }
    out
}

fn summary(name: &str, v: &[u64]) {
    let max = v.iter().max().copied().unwrap_or(0);
    let min = v.iter().min().copied().unwrap_or(0);
    let mut big: Vec<u64> = v.iter().copied().filter(|&c| c > 2000).collect();
    big.sort_unstable();
    big.reverse();
    big.truncate(8);
    println!(
        "{name}: {} passes, min {min} max {max} cycles; longest: {big:?}",
        v.len()
    );
}

fn main() {
    let elf = std::env::args()
        .nth(1)
        .map(Into::into)
        .unwrap_or_else(default_elf);
    let mut h = Hull::new(&elf, 400_000);
    h.boot().unwrap();
    h.settle(2).unwrap();
    let v = passes(&mut h, 50 * 16_000);
    summary("idle 50 ms", &v);
    for (name, bytes) in [
        ("w 20 96", vec![0x20u8, 0x96]),
        ("w 40 02", vec![0x40, 2]),
        ("w EF", vec![0xEF]),
        ("w F1", vec![0xF1]),
        ("w F3", vec![0xF3]),
    ] {
        let t0 = h.avr.cycles();
        h.write(&bytes).unwrap();
        let t1 = h.avr.cycles();
        h.settle(2).unwrap();
        let t2 = h.avr.cycles();
        println!(
            "{name}: bus {} cycles, settle(2) {} cycles",
            t1 - t0,
            t2 - t1
        );
        let v = passes(&mut h, 30 * 16_000);
        summary(&format!("  after {name}, 30 ms"), &v);
    }
    let t0 = h.avr.cycles();
    let r = h.write_read(&[0xF0], 1).unwrap();
    let t1 = h.avr.cycles();
    h.settle(2).unwrap();
    println!(
        "wr F0 1 -> {r:02x?}: bus {} cycles, settle {}",
        t1 - t0,
        h.avr.cycles() - t1
    );
}
