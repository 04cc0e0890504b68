//! # `hull`: the hull controller on a Raspberry Pi Pico (RP2040)
//!
//! What it shows: the `hull-controller` core bound to real hardware. I2C0 is a bus target at
//! 0x08 (spec §1). Its interrupt moves bytes between the peripheral's FIFOs and
//! `hull_controller::target::Target`, and does one thing more: when a write closes that the
//! core's `Target::take_estop` flags as an Emergency Stop, it zeroes the four motor PWM duties
//! at once (docs/protocol.md §3), makes the zeros take effect at the next PWM count, and holds them
//! at 0 until the main loop has taken the frame. The
//! main loop decodes and obeys whole frames (`Controller::handle`), runs the timers
//! (`Controller::tick`, with `now` from the RP2040's microsecond timer in wrapping
//! milliseconds), watches for a hung transaction (`Controller::watch_bus`), and installs each
//! new response snapshot (`Controller::render`) while the bus is idle. Every protocol rule and
//! timer comes from the core; this file holds only pins, peripherals and the interrupt.
//!
//! Wiring (Raspberry Pi Pico; full table and notes in this crate's README.md):
//!
//! | Pico pin | GPIO | function |
//! |---|---|---|
//! | 6 | GP4 | I2C0 SDA, to the master's SDA (Raspberry Pi pin 3) |
//! | 7 | GP5 | I2C0 SCL, to the master's SCL (Raspberry Pi pin 5) |
//! | 9, 10 | GP6, GP7 | PWM3 A/B: left / right track motor driver PWM |
//! | 11, 12 | GP8, GP9 | PWM4 A/B: turret rotate / cannon elevate motor driver PWM |
//! | 14, 15, 16, 17 | GP10–GP13 | direction of left, right, rotate, elevate (high = forward) |
//! | 19, 20, 21, 22 | GP14–GP17 | laser, IR emitter, cannon trigger, front lights |
//! | 24, 25 | GP18, GP19 | rear lights, battery relay |
//! | 31 | GP26 / ADC0 | battery divider tap: battery + → 100 kΩ → ADC0 → 27 kΩ → AGND |
//! | 3, 8, 13, 33, … | GND | common ground with the master and the motor drivers |
//!
//! Every output is active high and low from reset (the RP2040's pads come up pulled down).
//!
//! How to run: `rustup target add thumbv6m-none-eabi`, then in `examples/rp2040/`:
//! `cargo build --release`, and `cargo run --release` to flash it and see the defmt log
//! through a debug probe (probe-rs), or `elf2uf2-rs` onto a Pico in BOOTSEL mode (no log).
//! From the Raspberry Pi: `i2cset -y 1 0x08 0x20 150` (tracks forward 50 %),
//! `i2cget -y 1 0x08 0xf0` (status byte).

#![no_std]
#![no_main]

use core::cell::RefCell;

use critical_section::Mutex;
use defmt_rtt as _;
use panic_probe as _;

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::exception;
use embedded_hal::digital::{OutputPin, PinState};
use embedded_hal::pwm::SetDutyCycle;
use fugit::MicrosDurationU32;
use rp2040_hal as hal;

use hal::adc::AdcPin;
use hal::clocks::Clock;
use hal::gpio::{bank0, DynPinId, FunctionI2C, FunctionSioInput, FunctionSioOutput, Pin};
use hal::gpio::{PullDown, PullNone, PullUp};
use hal::pac::{self, interrupt};
use hal::pwm::{FreeRunning, Pwm3, Pwm4, Slice};

use hull_controller::hw::{self, Motor, Output, ResetCause};
use hull_controller::scale::{AdcRaw, AdcScale, Duty};
use hull_controller::target::{Direction, ReadNotes, Target};
use hull_controller::{Config, Controller, Instant};

/// The second-stage bootloader for the Pico's W25Q16JV flash (boot ROM → XIP setup).
#[link_section = ".boot2"]
#[used]
pub static BOOT2_FIRMWARE: [u8; 256] = rp2040_boot2::BOOT_LOADER_W25Q080;

/// The Pico's crystal.
const XOSC_HZ: u32 = 12_000_000;

/// Battery divider, top resistor (battery + to ADC0).
const R1_OHM: u32 = 100_000;
/// Battery divider, bottom resistor (ADC0 to AGND).
const R2_OHM: u32 = 27_000;
/// The RP2040's ADC reference: ADC_VREF, the Pico's filtered 3.3 V rail. With R1 and R2,
/// full scale (ADC0 at 3.3 V) is a 15.5 V battery: a 3S LiPo (12.6 V full) with margin.
const ADC_VREF_MV: u16 = 3300;

/// The RP2040's ADC: 12 bits.
const ADC_BITS: u8 = 12;

/// The battery reading's scale: the ADC's 12 bits, its reference and the divider.
const ADC_SCALE: AdcScale = match AdcScale::with_resolution(ADC_BITS, ADC_VREF_MV, R1_OHM, R2_OHM) {
    Some(s) => s,
    None => panic!("battery divider out of AdcScale's range"),
};

/// The spec's configuration (spec §8, docs/protocol.md) with this board's ADC scale.
const CONFIG: Config = Config {
    adc_scale: ADC_SCALE,
    ..Config::DEFAULT
};

// Checked at compile time: `Controller::new` below cannot fail.
const _: () = assert!(CONFIG.check().is_ok());

/// PWM counter wrap: 255 steps, so the core's 8-bit duty is the compare value as it is
/// (0 = always low, 255 = always high).
const PWM_TOP: u16 = 254;
/// 125 MHz / 24.5 / 255 = 20.0 kHz: above hearing, within what H-bridge drivers take.
const PWM_DIV_INT: u8 = 24;
/// The divider's fraction in 1/16: 8/16 = 0.5.
const PWM_DIV_FRAC: u8 = 8;

type Sda = Pin<bank0::Gpio4, FunctionI2C, PullUp>;
type Scl = Pin<bank0::Gpio5, FunctionI2C, PullUp>;
/// I2C0 in peripheral (target) mode, as rp2040-hal sets it up (the interrupt then works on
/// its registers: [`Bus::serve`]).
type I2cTarget = hal::I2C<pac::I2C0, (Sda, Scl), hal::i2c::Peripheral>;
type OutPin = Pin<DynPinId, FunctionSioOutput, PullDown>;
type BatteryPin = AdcPin<Pin<bank0::Gpio26, FunctionSioInput, PullNone>>;

/// The four motor PWM channels, shared by the main loop (`hw::Motors::drive`) and the I2C
/// interrupt (the E-stop fast path, [`MotorPwm::estop`]). Kept apart from [`Bus`] so that the
/// motors can be driven before the bus is set up.
struct MotorPwm {
    /// Slice 3: channel A left track (GP6), B right track (GP7).
    tracks: Slice<Pwm3, FreeRunning>,
    /// Slice 4: channel A turret rotate (GP8), B cannon elevate (GP9).
    turret: Slice<Pwm4, FreeRunning>,
    /// Set by [`MotorPwm::estop`]: every motor is driven at duty 0 until
    /// [`MotorPwm::release`], whatever the controller asks.
    held: bool,
}

impl MotorPwm {
    /// One channel's compare value (the core's duty magnitude, 0…=255).
    fn set(&mut self, motor: Motor, compare: u8) {
        let compare = u16::from(compare);
        let Ok(()) = match motor {
            Motor::Left => self.tracks.channel_a.set_duty_cycle(compare),
            Motor::Right => self.tracks.channel_b.set_duty_cycle(compare),
            Motor::Rotate => self.turret.channel_a.set_duty_cycle(compare),
            Motor::Elevate => self.turret.channel_b.set_duty_cycle(compare),
        };
    }

    /// The E-stop fast path, for the I2C interrupt when `Target::take_estop` says an Emergency
    /// Stop frame just closed: every motor to duty 0 now, and held there until the main loop
    /// has handed the frame to the controller ([`MotorPwm::release`]), so that a motor write
    /// from the controller's earlier state (a ramp step in `tick`) cannot restart one. The
    /// frame itself is queued as usual; the controller latches the E-stop from it. Direction
    /// pins are left to the main loop (they do nothing with the PWM low).
    ///
    /// The PWM's CC register is double-buffered (RP2040 datasheet, PWM, "Double Buffering"):
    /// the 0 takes effect when the counter next wraps, which could leave a pin high for the
    /// rest of the current 50 µs period (20 kHz). So each slice's counter is then set to TOP:
    /// it wraps at its next count (24.5 system clocks, 0.2 µs), loading the 0.
    fn estop(&mut self) {
        for motor in Motor::ALL {
            self.set(motor, 0);
        }
        self.tracks.set_counter(PWM_TOP);
        self.turret.set_counter(PWM_TOP);
        self.held = true;
    }

    /// Ends the hold of [`MotorPwm::estop`]. Called in the critical section in which the main
    /// loop finds the frame queue empty: every frame flagged so far has gone to the controller,
    /// which has latched the E-stop and drives 0 itself.
    fn release(&mut self) {
        self.held = false;
    }
}

/// `None` only until `main` has set the PWM slices up (before the I2C interrupt is unmasked).
static MOTORS: Mutex<RefCell<Option<MotorPwm>>> = Mutex::new(RefCell::new(None));

/// What the I2C interrupt and the main loop share.
struct Bus {
    /// `None` only while the main loop re-initialises the peripheral (inside a critical
    /// section, so the interrupt never sees it).
    i2c: Option<I2cTarget>,
    target: Target,
    /// The target has a read open: opened by a repeated START or a read request, closed by
    /// the STOP or the next write's first byte.
    reading: bool,
    /// `IC_SLV_DATA_NACK_ONLY` is set: the open write's next data byte is NACKed, as
    /// `Target::acks_next` asked. Cleared when that write ends.
    nacking: bool,
    /// The byte the next read request is answered with, before anything else is done
    /// ([`Bus::ready`]).
    next: u8,
}

static BUS: Mutex<RefCell<Option<Bus>>> = Mutex::new(RefCell::new(None));

/// Runs `f` on the shared bus state in a (short) critical section.
fn with_bus<R>(f: impl FnOnce(&mut Bus) -> R) -> Option<R> {
    critical_section::with(|cs| BUS.borrow_ref_mut(cs).as_mut().map(f))
}

/// I2C0 as a target at the configured address.
fn target_mode(i2c0: pac::I2C0, sda: Sda, scl: Scl, resets: &mut pac::RESETS) -> I2cTarget {
    // The HAL sets the block up (target mode at the address, FIFO thresholds 0, SCL held when
    // the RX FIFO is full); the interrupt below then works on the registers themselves.
    let i2c = hal::I2C::new_peripheral_event_iterator(i2c0, sda, scl, resets, CONFIG.address);
    // SAFETY: this runs before the I2C interrupt is unmasked, or in the main loop's critical
    // section that re-initialises the block; IC_INTR_MASK and IC_ACK_GENERAL_CALL are written
    // nowhere else.
    let regs = unsafe { &*pac::I2C0::ptr() };
    // No general call (the Nano's TWI does not answer one either): a write to address 0 is
    // not ours.
    regs.ic_ack_general_call()
        .write(|w| w.ack_gen_call().disabled());
    // Bytes received, a read request, STOP and repeated START (START_DET is set by every
    // START on the bus, ours or not, and is not needed: a write's first byte carries
    // FIRST_DATA_BYTE). In this register a field's `disabled` means "mask disabled", i.e.
    // the flag interrupts.
    //
    // SAFETY: as above.
    unsafe {
        regs.ic_intr_mask().write_with_zero(|w| {
            w.m_rd_req().disabled();
            w.m_rx_full().disabled();
            w.m_stop_det().disabled();
            w.m_restart_det().disabled();
            w
        });
    }
    i2c
}

/// Bytes the TX FIFO holds (RP2040 datasheet, I2C, `IC_TX_BUFFER_DEPTH`).
const TX_FIFO: u8 = 16;

/// IC_RAW_INTR_STAT bits (RP2040 datasheet, I2C, `IC_RAW_INTR_STAT`).
const RX_FULL: u32 = 1 << 2;
const RD_REQ: u32 = 1 << 5;
const STOP_DET: u32 = 1 << 9;
const RESTART_DET: u32 = 1 << 12;

impl Bus {
    /// Moves bytes between I2C0's FIFOs and the target until the peripheral has nothing
    /// more, working on the block's registers (RP2040 datasheet §4.3, "Slave Mode
    /// Operation"). No decoding, formatting or output update happens here, with one
    /// exception: after a write closes that the core flags as an Emergency Stop, the motors
    /// go to 0 ([`estop`]).
    ///
    /// The block reports STOP and repeated START as flags, apart from the bytes in its RX
    /// FIFO, so what happened in which order is read from the bytes: every write's first
    /// byte carries FIRST_DATA_BYTE, and a read request holds SCL until it is served, so
    /// nothing follows it until then. In each round: the bytes received first (they may be
    /// the write part of a write-then-read), then a STOP (set together with a read request,
    /// it ended an earlier transaction), then a repeated START, then a read request.
    fn serve(&mut self, cs: critical_section::CriticalSection) {
        if self.i2c.is_none() {
            return;
        }
        // SAFETY: the block is set up while `i2c` is `Some`; only this interrupt reads and
        // clears its FIFOs and flags (the main loop only replaces it, in a critical section).
        let regs = unsafe { &*pac::I2C0::ptr() };
        loop {
            let raw = regs.ic_raw_intr_stat().read();
            if raw.bits() & (RX_FULL | STOP_DET | RESTART_DET | RD_REQ) == RD_REQ {
                // Only a read request, the case the master waits for: first.
                self.transmit(regs, raw.tx_abrt().bit_is_set());
            } else if raw.rx_full().bit_is_set() {
                // With IC_RX_TL = 0, RX_FULL means "at least one byte".
                self.receive(regs);
            } else if raw.stop_det().bit_is_set() {
                regs.ic_clr_stop_det().read();
                self.end_write(regs);
                self.target.stop();
                self.reading = false;
            } else if raw.restart_det().bit_is_set() {
                regs.ic_clr_restart_det().read();
                // In this protocol the transfer after a repeated START is the read of a
                // write-then-read: the write closes and the read opens now, while the master
                // sends the address byte, rather than while it waits (SCL held) for the first
                // byte. Should a write follow instead, its first byte opens it.
                self.end_write(regs);
                self.target.start(Direction::Read);
                self.reading = true;
            } else if self.stop_passed(regs) {
                // A write whose STOP came while this interrupt was held off long enough for a
                // later write's bytes to arrive too: one STOP_DET flag stood for both STOPs,
                // and went to the first. The block is idle and nothing is left to read: the
                // write is over.
                self.end_write(regs);
                self.target.stop();
            } else {
                break;
            }
            // The E-stop fast path (docs/protocol.md §3): a write closes at its STOP, at a
            // repeated START, or at the next write's first byte; the core flags it if it
            // decodes to Emergency Stop. Checked after every round, so `FF 00` cuts the
            // motors in this interrupt, not when the main loop next takes its frames.
            if self.target.take_estop() {
                estop(cs);
            }
            // What the round changed may change the byte a read request is answered with.
            self.ready();
        }
    }

    /// A write is open, and yet the block is idle with its RX FIFO empty: its STOP has passed
    /// without a STOP_DET flag of its own.
    fn stop_passed(&self, regs: &pac::i2c0::RegisterBlock) -> bool {
        if self.reading || self.target.is_idle() {
            return false;
        }
        let status = regs.ic_status().read();
        status.slv_activity().bit_is_clear() && status.rfne().bit_is_clear()
    }

    /// Switches the staged snapshot in (`Target::flip`) if no transaction is open; true if it
    /// did.
    fn flip(&mut self) -> bool {
        if !self.target.is_idle() {
            return false;
        }
        self.target.flip();
        self.ready();
        true
    }

    /// Fills the TX FIFO with the read's next bytes.
    fn fill(&mut self, regs: &pac::i2c0::RegisterBlock) {
        let queued = regs.ic_txflr().read().txflr().bits();
        for _ in queued..TX_FIFO {
            let byte = self.target.peek_read();
            // SAFETY: DAT takes any byte; CMD = 0 (bit 8) is what a target writes.
            regs.ic_data_cmd()
                .write(|w| unsafe { w.bits(u32::from(byte)) });
            self.target.advance_read();
        }
    }

    /// Takes every byte in the RX FIFO into the target, then sets the refusal the target
    /// asks for (`Target::acks_next`): with the queue full, the write's next data byte is
    /// NACKed (`IC_SLV_DATA_NACK_ONLY`), so the master's write fails and it can send it
    /// again (docs/protocol.md §1).
    fn receive(&mut self, regs: &pac::i2c0::RegisterBlock) {
        while regs.ic_status().read().rfne().bit_is_set() {
            let entry = regs.ic_data_cmd().read();
            if entry.first_data_byte().bit_is_set() {
                // A new write. What was open ended before this byte, at a STOP or a repeated
                // START whose flag is still set (the interrupt came late).
                if !self.target.is_idle() {
                    self.end_write(regs);
                    let raw = regs.ic_raw_intr_stat().read();
                    if raw.stop_det().bit_is_set() {
                        regs.ic_clr_stop_det().read();
                        self.target.stop();
                    } else if raw.restart_det().bit_is_set() {
                        regs.ic_clr_restart_det().read();
                    }
                }
                self.target.start(Direction::Write);
                self.reading = false;
            }
            self.target.write(entry.dat().bits());
        }
        if !self.nacking && !self.target.acks_next() {
            regs.ic_slv_data_nack_only().write(|w| w.nack().enabled());
            self.nacking = true;
        }
    }

    /// The open write has ended (or a read begins): a refusal set for it is lifted, so the
    /// next write's first byte is acknowledged, and settled with the target, which cannot
    /// learn from this block whether a data byte was NACKed (`Target::unreported_nack`).
    fn end_write(&mut self, regs: &pac::i2c0::RegisterBlock) {
        if self.nacking {
            regs.ic_slv_data_nack_only().write(|w| w.nack().disabled());
            self.nacking = false;
            self.target.unreported_nack();
        }
    }

    /// A read request: the master waits, SCL held low, until a byte is in the TX FIFO and
    /// RD_REQ is cleared. The byte is the one made ready in advance ([`Bus::ready`]): loaded,
    /// and the clock released, first; a plain read is opened after. Then the FIFO is filled
    /// while the master clocks that byte out (22 µs at 400 kHz), so the rest of the response
    /// and its PEC go out without another stretch. Bytes the master does not read are flushed
    /// by the block at the next read request (RP2040 datasheet §4.3.10.3, "bulk transfers",
    /// and TX_ABRT's SLVFLUSH_TXFIFO); past the PEC the target serves 0x00.
    fn transmit(&mut self, regs: &pac::i2c0::RegisterBlock, flushed: bool) {
        if !self.reading && !self.target.is_idle() {
            // The read of a write-then-read whose repeated START went with a write's first
            // byte above: the write closes, and the read opens, now.
            self.end_write(regs);
            self.target.start(Direction::Read);
            self.reading = true;
            self.ready();
        }
        if flushed {
            // The block flushed bytes left from an earlier read, and keeps the TX FIFO
            // flushed until TX_ABRT is cleared.
            regs.ic_clr_tx_abrt().read();
        }
        // SAFETY: DAT takes any byte; CMD = 0 (bit 8) is what a target writes.
        regs.ic_data_cmd()
            .write(|w| unsafe { w.bits(u32::from(self.next)) });
        regs.ic_clr_rd_req().read();
        if !self.reading {
            self.target.start(Direction::Read);
            self.reading = true;
        }
        self.target.advance_read();
        self.fill(regs);
    }

    /// Makes ready the byte the next read request is answered with: the open read's next
    /// byte (`Target::peek_read`), or with no transaction open the first byte of a plain read
    /// (`Target::first_read_byte`). Called whenever it may have changed: at the end of every
    /// interrupt, after a snapshot switch, after a reset of the block. (With a write open it
    /// is not used: [`Bus::transmit`] opens the read first.)
    fn ready(&mut self) {
        if self.reading {
            self.next = self.target.peek_read();
        } else if self.target.is_idle() {
            self.next = self.target.first_read_byte();
        }
    }

    /// Resets I2C0 and sets it up again (docs/protocol.md §3: a hung transaction).
    fn reinit(&mut self, resets: &mut pac::RESETS) {
        if let Some(i2c) = self.i2c.take() {
            let (block, (sda, scl)) = i2c.free(resets);
            self.i2c = Some(target_mode(block, sda, scl, resets));
        }
        self.reading = false;
        self.nacking = false;
        self.ready();
    }
}

/// The E-stop fast path, from the I2C interrupt: [`MotorPwm::estop`].
fn estop(cs: critical_section::CriticalSection) {
    if let Some(m) = MOTORS.borrow_ref_mut(cs).as_mut() {
        m.estop();
    }
}

#[interrupt]
fn I2C0_IRQ() {
    critical_section::with(|cs| {
        if let Some(bus) = BUS.borrow_ref_mut(cs).as_mut() {
            bus.serve(cs);
        }
    });
    // Wake the main loop's `wfe` at once: a frame may be waiting (an E-stop has already cut
    // the motors above; the controller latches it when the main loop takes the frame).
    cortex_m::asm::sev();
}

/// The 1 kHz tick that wakes the main loop when the bus is quiet.
#[exception]
fn SysTick() {}

/// The pins and peripherals the core drives: `hull_controller::hw::Hardware`. The motor PWM
/// slices are in [`MOTORS`], shared with the I2C interrupt.
struct Board {
    /// Direction pins in `Motor::ALL` order.
    dir: [OutPin; 4],
    /// Switched outputs in `Output::ALL` order.
    out: [OutPin; 6],
    adc: hal::Adc,
    battery: BatteryPin,
    watchdog: hal::Watchdog,
}

impl hw::Motors for Board {
    /// Direction pin, then PWM compare. The compare in a critical section: the I2C
    /// interrupt's [`MotorPwm::estop`] writes the same registers, and the HAL sets one channel
    /// by a read-modify-write of the slice's CC register (which holds both channels), so an
    /// interrupt between the read and the write would have its 0 overwritten. While the
    /// interrupt holds the motors, every duty is 0 (the direction pin, set before and outside
    /// the critical section, which the interrupt waits for, does nothing then).
    fn drive(&mut self, motor: Motor, duty: Duty) {
        if let Some(pin) = self.dir.get_mut(motor.index()) {
            let Ok(()) = pin.set_state(PinState::from(duty.is_forward()));
        }
        critical_section::with(|cs| {
            let mut motors = MOTORS.borrow_ref_mut(cs);
            let Some(pwm) = motors.as_mut() else {
                return; // set up in `main` before the first drive
            };
            let magnitude = if pwm.held { 0 } else { duty.magnitude() };
            pwm.set(motor, magnitude);
        });
    }
}

impl hw::Outputs for Board {
    fn set(&mut self, output: Output, on: bool) {
        if let Some(pin) = self.out.get_mut(output.index()) {
            let Ok(()) = pin.set_state(PinState::from(on));
        }
    }
}

impl hw::BatteryAdc for Board {
    fn sample(&mut self) -> Option<AdcRaw> {
        // One conversion: 96 ADC clocks at 48 MHz, 2 µs; all 12 bits go to the core, whose
        // scale (`CONFIG.adc_scale`) is a 12-bit one.
        let raw12: u16 = self.adc.read(&mut self.battery).ok()?;
        CONFIG.adc_scale.reading(raw12)
    }
}

impl hw::PositionSource for Board {}

impl hw::GpsSource for Board {}

impl hw::Watchdog for Board {
    fn feed(&mut self) {
        self.watchdog.feed();
    }
}

/// Why the chip last reset. WATCHDOG.REASON survives a watchdog reset and is cleared by a
/// chip-level one; CHIP_RESET tells the chip-level causes apart.
fn reset_cause(watchdog: &pac::WATCHDOG, chip: &pac::VREG_AND_CHIP_RESET) -> ResetCause {
    let reason = watchdog.reason().read();
    let chip = chip.chip_reset().read();
    if reason.timer().bit_is_set() {
        ResetCause::Watchdog
    } else if reason.force().bit_is_set() {
        // A watchdog reset forced by software (WATCHDOG.CTRL.TRIGGER); this firmware never
        // forces one, but other code on the chip may.
        ResetCause::Software
    } else if chip.had_run().bit_is_set() || chip.had_psm_restart().bit_is_set() {
        // The RUN pin (a reset button), or a debugger's reset through the debug port.
        ResetCause::External
    } else {
        // Power on; the RP2040's brown-out detector also reports as HAD_POR.
        ResetCause::PowerOn
    }
}

/// Milliseconds since boot from the 64-bit microsecond timer, wrapping as the core expects.
fn now(timer: &hal::Timer) -> Instant {
    Instant::from_millis((timer.get_counter().ticks() / 1000) as u32)
}

#[hal::entry]
fn main() -> ! {
    let Some(mut pac) = pac::Peripherals::take() else {
        defmt::panic!("peripherals already taken");
    };
    let Some(core) = pac::CorePeripherals::take() else {
        defmt::panic!("core peripherals already taken");
    };

    // Before anything touches the watchdog.
    let reset_cause = reset_cause(&pac.WATCHDOG, &pac.VREG_AND_CHIP_RESET);

    let mut watchdog = hal::Watchdog::new(pac.WATCHDOG);
    let Ok(clocks) = hal::clocks::init_clocks_and_plls(
        XOSC_HZ,
        pac.XOSC,
        pac.CLOCKS,
        pac.PLL_SYS,
        pac.PLL_USB,
        &mut pac.RESETS,
        &mut watchdog,
    ) else {
        defmt::panic!("clock setup failed");
    };
    // The hardware watchdog (spec §8: 1 s), from boot on. It is fed only from
    // `hw::Watchdog::feed`, which the core calls while its supervisor allows.
    watchdog.start(MicrosDurationU32::millis(u32::from(
        CONFIG.watchdog_timeout_ms,
    )));

    let sio = hal::Sio::new(pac.SIO);
    let pins = hal::gpio::Pins::new(
        pac.IO_BANK0,
        pac.PADS_BANK0,
        sio.gpio_bank0,
        &mut pac.RESETS,
    );

    // Outputs: driven low before anything else happens (they are pulled down from reset).
    let low = PinState::Low;
    let dir = [
        pins.gpio10
            .into_push_pull_output_in_state(low)
            .into_dyn_pin(),
        pins.gpio11
            .into_push_pull_output_in_state(low)
            .into_dyn_pin(),
        pins.gpio12
            .into_push_pull_output_in_state(low)
            .into_dyn_pin(),
        pins.gpio13
            .into_push_pull_output_in_state(low)
            .into_dyn_pin(),
    ];
    let out = [
        pins.gpio14
            .into_push_pull_output_in_state(low)
            .into_dyn_pin(), // laser
        pins.gpio15
            .into_push_pull_output_in_state(low)
            .into_dyn_pin(), // IR
        pins.gpio16
            .into_push_pull_output_in_state(low)
            .into_dyn_pin(), // cannon
        pins.gpio17
            .into_push_pull_output_in_state(low)
            .into_dyn_pin(), // front lights
        pins.gpio18
            .into_push_pull_output_in_state(low)
            .into_dyn_pin(), // rear lights
        pins.gpio19
            .into_push_pull_output_in_state(low)
            .into_dyn_pin(), // relay
    ];

    // Motor PWM at duty 0 before the pins are handed to the slices.
    let slices = hal::pwm::Slices::new(pac.PWM, &mut pac.RESETS);
    let mut tracks = slices.pwm3;
    tracks.set_top(PWM_TOP);
    tracks.set_div_int(PWM_DIV_INT);
    tracks.set_div_frac(PWM_DIV_FRAC);
    let Ok(()) = tracks.channel_a.set_duty_cycle(0);
    let Ok(()) = tracks.channel_b.set_duty_cycle(0);
    tracks.channel_a.output_to(pins.gpio6);
    tracks.channel_b.output_to(pins.gpio7);
    tracks.enable();
    let mut turret = slices.pwm4;
    turret.set_top(PWM_TOP);
    turret.set_div_int(PWM_DIV_INT);
    turret.set_div_frac(PWM_DIV_FRAC);
    let Ok(()) = turret.channel_a.set_duty_cycle(0);
    let Ok(()) = turret.channel_b.set_duty_cycle(0);
    turret.channel_a.output_to(pins.gpio8);
    turret.channel_b.output_to(pins.gpio9);
    turret.enable();

    let adc = hal::Adc::new(pac.ADC, &mut pac.RESETS);
    let Ok(battery) = AdcPin::new(pins.gpio26.into_floating_input()) else {
        defmt::panic!("GP26 is not an ADC pin");
    };

    let timer = hal::Timer::new(pac.TIMER, &mut pac.RESETS, &clocks);

    critical_section::with(|cs| {
        MOTORS.borrow(cs).replace(Some(MotorPwm {
            tracks,
            turret,
            held: false,
        }));
    });
    let mut board = Board {
        dir,
        out,
        adc,
        battery,
        watchdog,
    };

    let Ok(mut controller) = Controller::new(CONFIG, reset_cause) else {
        defmt::panic!("configuration rejected"); // ruled out at compile time above
    };
    controller.apply(&mut board);
    defmt::info!(
        "hull controller at {=u8:#x}, reset cause {}, battery scale {} mV x ({} + {}) / {}",
        CONFIG.address,
        reset_cause,
        ADC_VREF_MV,
        R1_OHM,
        R2_OHM,
        R2_OHM
    );

    let target = Target::new(CONFIG.address, controller.render());
    let first = target.first_read_byte();
    let sda: Sda = pins.gpio4.reconfigure();
    let scl: Scl = pins.gpio5.reconfigure();
    let i2c = target_mode(pac.I2C0, sda, scl, &mut pac.RESETS);
    critical_section::with(|cs| {
        BUS.borrow(cs).replace(Some(Bus {
            i2c: Some(i2c),
            target,
            reading: false,
            nacking: false,
            next: first,
        }));
    });
    // SAFETY: the handler only touches `BUS` and `MOTORS`, which are initialised above.
    unsafe { pac::NVIC::unmask(pac::Interrupt::I2C0_IRQ) };

    // Wake-up tick for the main loop: 1 ms, the resolution of `now`.
    let mut syst = core.SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(clocks.system_clock.freq().to_Hz() / 1000 - 1);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();

    let mut resets = pac.RESETS;
    // Something may have changed since the installed snapshot was rendered.
    let mut dirty = true;
    let mut last_ms = now(&timer);
    let mut stall_reported = false;

    loop {
        let now = now(&timer);

        // I2C timeout (docs/protocol.md §3): check and abandon in one critical section, so a
        // transaction that ends meanwhile is never the one abandoned.
        let timed_out = with_bus(|bus| {
            let hung = controller.watch_bus(now, bus.target.open_transaction());
            if hung {
                bus.target.abandon();
                bus.reinit(&mut resets);
            }
            hung
        })
        .unwrap_or(false);
        if timed_out {
            defmt::warn!(
                "I2C transaction open {=u16} ms: abandoned, I2C0 reset",
                CONFIG.i2c_timeout_ms
            );
        }

        // Periodic work (motor ramps, cannon, blink, battery); feeds the watchdog when allowed.
        // A new millisecond renders a new snapshot, as the host model's reads see the state
        // of their millisecond (the uptime, the timers) and as the Nano does.
        if now != last_ms {
            last_ms = now;
            dirty = true;
        }
        controller.tick(now, &mut board);
        if controller.stalled() && !stall_reported {
            stall_reported = true;
            defmt::error!("main loop stalled: watchdog feed withheld, reset follows");
        }

        let notes = with_bus(|bus| bus.target.take_notes()).unwrap_or_default();
        if notes != ReadNotes::default() {
            controller.notes(notes);
            dirty = true;
        }

        // The queue found empty, every E-stop the interrupt applied has reached the controller
        // (it queues the frame and sets the hold in one critical section): end the hold in the
        // same critical section as that last look, so a new one cannot slip in between.
        while let Some(frame) = critical_section::with(|cs| {
            let frame = BUS
                .borrow_ref_mut(cs)
                .as_mut()
                .and_then(|bus| bus.target.take_frame());
            if frame.is_none() {
                if let Some(pwm) = MOTORS.borrow_ref_mut(cs).as_mut() {
                    pwm.release();
                }
            }
            frame
        }) {
            let outcome = controller.handle(now, &frame, &mut board);
            dirty = true;
            defmt::debug!("{=[u8]:#04x} -> {}", frame.kept(), outcome);
        }

        // A new snapshot only between transactions, so no read is served half old, half new.
        // Rendered and flattened outside any critical section, staged a few bytes per critical
        // section (reads go on from the served snapshot meanwhile), then switched in by one
        // short critical section while no transaction is open: the I2C interrupt, which the
        // master waits for with SCL held at each read request, is never held off by a copy of
        // the whole snapshot.
        dirty |= timed_out;
        if dirty && with_bus(|bus| bus.target.is_idle()) == Some(true) {
            let image = controller.render().to_bytes();
            for (at, &byte) in image.iter().enumerate() {
                // One byte per critical section, loaded before it (a slice copy would call the
                // boot ROM's memcpy, over 100 cycles for a few bytes).
                with_bus(|bus| {
                    if let Some(d) = bus.target.staging().get_mut(at) {
                        *d = byte;
                    }
                });
            }
            with_bus(|bus| bus.target.seal());
            let installed = with_bus(Bus::flip);
            dirty = installed != Some(true);
        }

        // Sleep until the I2C interrupt (it signals with `sev`) or the next 1 ms tick.
        cortex_m::asm::wfe();
    }
}
