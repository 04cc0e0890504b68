//! Criterion benches: `wire::decode`, and one full bus cycle on `Hull` as a master runs it:
//! write `[0x20, 150]` (Tracks Move +50 %), a main-loop tick with the 20 ms motor work due,
//! write `[0xF0]` (Get Status) and read one byte, every step as bus events, on the simulation
//! crate's board (`hull_sim::SimBoard`, its call log off: it stores the last duty and level).
//!
//! `cargo bench --bench cycle` (add `-- --quick` for a short run). On a 400 kHz bus a
//! two-byte command alone takes about 75 µs, so the cycle should cost well under 1 µs.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use hull_controller::target::{BusEvent, Direction};
use hull_controller::wire::{self, pec};
use hull_controller::{Config, Hull, Instant};
use hull_sim::SimBoard;

const ADDR: u8 = 0x08;

fn decode(c: &mut Criterion) {
    let move_pec = [0x20, 150, pec::of_write(ADDR, &[0x20, 150])];
    let frames: [(&str, &[u8]); 5] = [
        ("move [20 96]", &[0x20, 150]),
        ("move with PEC [20 96 pec]", &move_pec),
        ("query [e0]", &[0xE0]),
        ("out of range [20 c9]", &[0x20, 201]),
        ("unknown code [99 00]", &[0x99, 0x00]),
    ];
    let mut g = c.benchmark_group("decode");
    for (name, bytes) in frames {
        g.bench_function(name, |b| {
            b.iter(|| wire::decode(black_box(ADDR), black_box(bytes)))
        });
    }
    g.finish();
}

fn write(hull: &mut Hull<SimBoard>, t: Instant, bytes: &[u8]) {
    hull.bus(t, BusEvent::Start(Direction::Write));
    for &b in bytes {
        hull.bus(t, BusEvent::Write(b));
    }
    hull.bus(t, BusEvent::Stop);
}

fn cycle(c: &mut Criterion) {
    let mut g = c.benchmark_group("hull");
    let mut hull = Hull::new(Config::DEFAULT, Default::default(), SimBoard::new()).unwrap();
    let mut now = u32::MAX - 1_000_000;
    hull.tick(Instant::from_millis(now));

    // The cycle of the issue; the clock advances 20 ms each time, so every tick runs the motor
    // work (and every 100th the battery check).
    g.bench_function("cycle: write [20 96] + tick + write [f0] + read 1", |b| {
        b.iter(|| {
            now = now.wrapping_add(20);
            let t = Instant::from_millis(now);
            write(&mut hull, t, black_box(&[0x20, 150]));
            hull.tick(t);
            write(&mut hull, t, black_box(&[0xF0]));
            hull.bus(t, BusEvent::Start(Direction::Read));
            let status = hull.bus(t, BusEvent::Read);
            hull.bus(t, BusEvent::Stop);
            black_box(status)
        })
    });

    // Its parts.
    g.bench_function("write [20 96] (4 events)", |b| {
        b.iter(|| {
            write(
                &mut hull,
                Instant::from_millis(now),
                black_box(&[0x20, 150]),
            )
        })
    });
    g.bench_function("tick with the motor work due", |b| {
        b.iter(|| {
            now = now.wrapping_add(20);
            hull.tick(Instant::from_millis(now))
        })
    });
    g.bench_function("tick with nothing due", |b| {
        b.iter(|| hull.tick(Instant::from_millis(now)))
    });
    g.bench_function("combined write [f0], read 1 (5 events)", |b| {
        b.iter(|| {
            let t = Instant::from_millis(now);
            hull.bus(t, BusEvent::Start(Direction::Write));
            hull.bus(t, BusEvent::Write(0xF0));
            hull.bus(t, BusEvent::Start(Direction::Read));
            let status = hull.bus(t, BusEvent::Read);
            hull.bus(t, BusEvent::Stop);
            black_box(status)
        })
    });
    g.finish();
}

criterion_group!(benches, decode, cycle);
criterion_main!(benches);
