//! The hull firmware in the simulator: its pin map, its clock, and waiting for its main loop.
//!
//! Pin map and registers as in `examples/atmega328p/src/board.rs`; this file restates them
//! (so a wrong constant there cannot pass its own test).

use crate::avr::{reg, Avr, I2cError};
use crate::elf::Elf;
use std::path::{Path, PathBuf};

/// The hull's I2C address.
pub const ADDR: u8 = 0x08;
/// The ADC reading the virtual hull's board returns by default (12.01 V).
pub const DEFAULT_BATTERY_RAW: u16 = 443;
/// CPU clock of the Nano.
pub const F_CPU: u32 = 16_000_000;
/// A main-loop pass longer than this, in cycles, is the motor tick's when every motor runs
/// (those take 5,200–6,900 cycles, every other pass at most about 2,600 in the v1 build, 4,200
/// in the `ext` one).
pub const LONG_PASS: u64 = 4_700;

/// `$var` if set, else `rel` under the firmware crate (`examples/atmega328p`).
fn elf_path(var: &str, rel: &str) -> PathBuf {
    std::env::var_os(var).map(PathBuf::from).unwrap_or_else(|| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../atmega328p")
            .join(rel)
    })
}

/// The firmware ELF: `$HULL_ELF`, else the release build next to this crate.
pub fn default_elf() -> PathBuf {
    elf_path("HULL_ELF", "target/avr-none/release/hull.elf")
}

/// The `stall-test` firmware ELF: `$HULL_STALL_ELF`, else `target/stall` of the firmware crate.
pub fn stall_elf() -> PathBuf {
    elf_path("HULL_STALL_ELF", "target/stall/avr-none/release/hull.elf")
}

/// The `stall-test` firmware with the extensions: `$HULL_STALL_EXT_ELF`, else
/// `target/stall-ext` of the firmware crate.
pub fn stall_ext_elf() -> PathBuf {
    elf_path(
        "HULL_STALL_EXT_ELF",
        "target/stall-ext/avr-none/release/hull.elf",
    )
}

/// The firmware built with the `ext` feature (the protocol extensions): `$HULL_EXT_ELF`, else
/// `target/ext` of the firmware crate.
pub fn ext_elf() -> PathBuf {
    elf_path("HULL_EXT_ELF", "target/ext/avr-none/release/hull.elf")
}

/// Signed duties and output levels, read from the OCR registers, the COM bits and the pins.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Outputs {
    /// left, right, rotate, elevate: −255…255
    pub duty: [i16; 4],
    /// laser, ir, cannon, front, rear, relay
    pub level: [bool; 6],
}

impl Outputs {
    /// The virtual hull's `outputs` line.
    pub fn line(&self) -> String {
        let d = self.duty;
        let l = self.level.map(|b| b as u8);
        format!(
            "outputs left={} right={} rotate={} elevate={} laser={} ir={} cannon={} front={} rear={} relay={}",
            d[0], d[1], d[2], d[3], l[0], l[1], l[2], l[3], l[4], l[5]
        )
    }
}

/// The running firmware.
pub struct Hull {
    /// The simulator (bus master, registers, measurements).
    pub avr: Avr,
    passes_addr: u16,
    bss_end: u16,
}

/// Every run of the firmware checks that its interrupt handlers give back every register and
/// SREG flag as they found them (the TWI front end saves only what each body may use): a
/// `Hull` dropped with a clobber on record panics, so every test and the report fail on one.
impl Drop for Hull {
    fn drop(&mut self) {
        let clobbers = self.avr.take_clobbers();
        if !clobbers.is_empty() && !std::thread::panicking() {
            panic!(
                "{} interrupt run(s) changed a register or SREG flag; first: {}",
                clobbers.len(),
                clobbers[0]
            );
        }
    }
}

impl Hull {
    /// Loads `elf`, puts the default battery on ADC0 and runs until the firmware's clock runs.
    pub fn new(elf: &Path, scl_hz: u32) -> Hull {
        let info = Elf::read(elf).unwrap_or_else(|e| panic!("cannot read {}: {e}", elf.display()));
        let passes_addr = info
            .data_addr("LOOP_PASSES")
            .expect("firmware exports LOOP_PASSES");
        let bss_end = info.data_addr("__bss_end").unwrap_or(0x100);
        let mut avr = Avr::new(elf, F_CPU);
        avr.scl_hz = scl_hz;
        let mut h = Hull {
            avr,
            passes_addr,
            bss_end,
        };
        h.set_battery_raw(DEFAULT_BATTERY_RAW);
        h
    }

    /// Millivolts on ADC0 that read as `raw` with the 5 V AVcc reference (simavr converts
    /// `mv * 1023 / 5000`, truncating).
    pub fn battery_mv(raw: u16) -> u32 {
        (raw as u32 * 5000).div_ceil(1023)
    }

    /// Drives ADC0 so the next conversion reads `raw`.
    pub fn set_battery_raw(&mut self, raw: u16) {
        self.avr.set_adc_mv(0, Self::battery_mv(raw));
    }

    /// Main-loop passes started so far (mod 256).
    pub fn passes(&self) -> u8 {
        self.avr.peek(self.passes_addr)
    }

    /// Runs in steps of `step` cycles until the main loop starts its next pass; returns the
    /// cycle at which that was seen, or `None` once cycle `until` is reached first.
    pub fn next_pass(&mut self, step: u64, until: u64) -> Result<Option<u64>, I2cError> {
        let last = self.passes();
        while self.avr.cycles() < until {
            self.avr.run_cycles(step)?;
            if self.passes() != last {
                return Ok(Some(self.avr.cycles()));
            }
        }
        Ok(None)
    }

    /// Runs until a main-loop pass longer than [`LONG_PASS`] cycles ends (the motor tick's,
    /// with every motor running); returns the cycle that pass began. The next motor tick
    /// begins 20 ms after it.
    pub fn motor_tick_start(&mut self) -> Result<u64, I2cError> {
        let end = self.avr.cycles() + 100 * F_CPU as u64 / 1000;
        let mut began = self.avr.cycles();
        while let Some(now) = self.next_pass(8, end)? {
            if now - began > LONG_PASS {
                return Ok(began);
            }
            began = now;
        }
        Err(I2cError::CpuState(-3))
    }

    /// Resumes and starts every motor (tracks +100 % and a turn, rotate −100 %, elevate
    /// +100 %), each write then two main-loop passes; returns once all four duties are not 0
    /// (the ramp and the thresholds take about 100 ms), with the bus cycles of one such write.
    pub fn start_every_motor(&mut self) -> Result<u64, String> {
        let mut write_len = 0;
        for cmd in [
            [0xFF, 0x01],
            [0x20, 200],
            [0x21, 150],
            [0x10, 0],
            [0x11, 200],
        ] {
            let t0 = self.avr.cycles();
            self.write(&cmd)
                .map_err(|e| format!("write {cmd:02x?}: {e:?}"))?;
            write_len = self.avr.cycles() - t0;
            self.settle(2).map_err(|e| format!("{e:?}"))?;
        }
        let mut waited = 0;
        while self.outputs().duty.contains(&0) {
            if waited == 1000 {
                return Err(format!("motors start: {:?}", self.outputs()));
            }
            self.avr
                .run_cycles(F_CPU as u64 / 1000)
                .map_err(|e| format!("{e:?}"))?;
            waited += 1;
        }
        Ok(write_len)
    }

    /// From cycle `stop` (an `FF 00`'s STOP) until `until`: the cycles until every motor duty
    /// read 0, or an error that says what went wrong (never 0, or a duty back after 0).
    pub fn duties_zero_after(&mut self, stop: u64, until: u64) -> Result<u64, String> {
        let mut zero_at = None;
        while self.avr.cycles() < until {
            self.avr.run_cycles(16).map_err(|e| format!("{e:?}"))?;
            let d = self.outputs().duty;
            match zero_at {
                None if d == [0; 4] => zero_at = Some(self.avr.cycles()),
                Some(z) if d != [0; 4] => {
                    return Err(format!(
                        "a motor restarted {} cycles after the STOP: {d:?}",
                        self.avr.cycles() - z
                    ))
                }
                _ => {}
            }
        }
        zero_at
            .map(|z| z - stop)
            .ok_or_else(|| "the motors never stopped".to_string())
    }

    /// Runs until the main loop has started `n` more passes (so with `n = 2`, a whole pass ran
    /// after now: frames taken and handled, the tick done, a snapshot installed).
    pub fn settle(&mut self, n: u8) -> Result<(), I2cError> {
        let start = self.passes();
        let limit = self.avr.cycles() + 100 * F_CPU as u64 / 1000;
        while self.passes().wrapping_sub(start) < n {
            if self.avr.cycles() > limit {
                return Err(I2cError::CpuState(-1));
            }
            self.avr.run_cycles(16)?;
        }
        Ok(())
    }

    /// Boots the firmware: runs until its clock (Timer1) has started.
    pub fn boot(&mut self) -> Result<u64, I2cError> {
        let limit = self.avr.cycles() + 50 * F_CPU as u64 / 1000;
        loop {
            if let Some(c) = self.avr.timer1_start() {
                return Ok(c);
            }
            if self.avr.cycles() > limit {
                return Err(I2cError::CpuState(-2));
            }
            self.avr.run_cycles(64)?;
        }
    }

    /// The cycle at which the firmware's millisecond clock reads `ms` (Timer1 at clk/1024:
    /// millisecond `ms` begins at count ⌈ms × 125 / 8⌉), counting the cycles Timer1 was held
    /// so far ([`Avr::hold_clock`]) as none of its time.
    pub fn ms_cycle(&self, ms: u64) -> u64 {
        let c0 = self.avr.timer1_start().unwrap_or(0);
        c0 + self.avr.held() + (ms * 125).div_ceil(8) * 1024
    }

    /// The millisecond of the firmware's next battery check after now: the next multiple of
    /// the check interval (`Config::DEFAULT.battery_interval_ms`, 2000 ms).
    pub fn next_battery_ms(&self) -> u64 {
        let every = u64::from(hull_controller::Config::DEFAULT.battery_interval_ms);
        (self.clock_cycles() / (F_CPU as u64 / 1000) / every + 1) * every
    }

    /// Cycles the firmware's clock (Timer1) has counted since it started: the cycles since
    /// then less those it was held.
    pub fn clock_cycles(&self) -> u64 {
        let c0 = self.avr.timer1_start().unwrap_or(0);
        self.avr.cycles().saturating_sub(c0 + self.avr.held())
    }

    /// The firmware's outputs now.
    pub fn outputs(&self) -> Outputs {
        let a = &self.avr;
        let bit = |r: u16, b: u8| a.peek(r) & (1 << b) != 0;
        let duty = |ocr: u16, tccr: u16, com: u8, port: u16, dir: u8| -> i16 {
            if !bit(tccr, com) {
                return 0;
            }
            let v = a.peek(ocr) as i16;
            if bit(port, dir) {
                v
            } else {
                -v
            }
        };
        Outputs {
            duty: [
                duty(reg::OCR0A, reg::TCCR0A, 7, reg::PORTD, 7),
                duty(reg::OCR0B, reg::TCCR0A, 5, reg::PORTD, 4),
                duty(reg::OCR2A, reg::TCCR2A, 7, reg::PORTB, 4),
                duty(reg::OCR2B, reg::TCCR2A, 5, reg::PORTD, 2),
            ],
            level: [
                bit(reg::PORTB, 0),
                bit(reg::PORTB, 1),
                bit(reg::PORTB, 2),
                bit(reg::PORTC, 1),
                bit(reg::PORTC, 2),
                bit(reg::PORTC, 3),
            ],
        }
    }

    /// The lowest address the stack has reached so far, and the bytes of stack that means.
    pub fn stack_use(&self) -> (u16, u16) {
        let low = self.avr.stack_low_water(self.bss_end);
        (low, 0x8FF - low + 1)
    }

    /// Write `bytes` to the hull.
    pub fn write(&mut self, bytes: &[u8]) -> Result<(), I2cError> {
        self.avr.i2c_write(ADDR, bytes)
    }

    /// Read `n` bytes.
    pub fn read(&mut self, n: usize) -> Result<Vec<u8>, I2cError> {
        self.avr.i2c_read(ADDR, n)
    }

    /// Write, repeated START, read `n`.
    pub fn write_read(&mut self, bytes: &[u8], n: usize) -> Result<Vec<u8>, I2cError> {
        self.avr.i2c_write_read(ADDR, bytes, n)
    }
}
