//! Per-status TWI ISR cycles and SCL stretches for a few transactions (diagnostics).
//! usage: cargo run --release --example isr_breakdown [FW.elf]
use simavr_harness::avr::TWI_VECTOR;
use simavr_harness::hull::{default_elf, Hull};
use std::collections::BTreeMap;
fn main() {
    let elf = std::env::args()
        .nth(1)
        .map(Into::into)
        .unwrap_or_else(default_elf);
    for scl in [100_000, 400_000] {
        let mut h = Hull::new(&elf, scl);
        h.boot().unwrap();
        h.settle(2).unwrap();
        h.avr.take_isr_runs();
        h.avr.take_stretches();
        let mut isr: BTreeMap<u8, Vec<u64>> = BTreeMap::new();
        let mut st: BTreeMap<u8, Vec<(u64, u64)>> = BTreeMap::new();
        for _ in 0..3 {
            h.write(&[0x20, 150]).unwrap();
            h.settle(2).unwrap();
            h.write_read(&[0xEF], 16).unwrap();
            h.settle(2).unwrap();
            h.read(1).unwrap();
            h.settle(2).unwrap();
        }
        for r in h
            .avr
            .take_isr_runs()
            .iter()
            .filter(|r| r.vector == TWI_VECTOR)
        {
            isr.entry(r.twsr).or_default().push(r.cycles() + 4);
        }
        for s in h.avr.take_stretches() {
            st.entry(s.status)
                .or_default()
                .push((s.cycles() + 4, s.latency().unwrap_or(0)));
        }
        println!(
            "== {} kHz: TWSR  n  ISR cycles min..max | stretch min..max (latency max)",
            scl / 1000
        );
        for (k, v) in &isr {
            let s = st.get(k).cloned().unwrap_or_default();
            println!(
                "   0x{k:02X} {:3}  {:4}..{:<4} | {:4}..{:<4} ({})",
                v.len(),
                v.iter().min().unwrap(),
                v.iter().max().unwrap(),
                s.iter().map(|x| x.0).min().unwrap_or(0),
                s.iter().map(|x| x.0).max().unwrap_or(0),
                s.iter().map(|x| x.1).max().unwrap_or(0)
            );
        }
    }
}
