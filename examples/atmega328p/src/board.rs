//! The Nano's pins and peripherals behind the `hull_controller::hw` traits.
//!
//! | function | pin | MCU | peripheral |
//! |---|---|---|---|
//! | left track PWM / direction | D6 / D7 | PD6 / PD7 | OC0A (Timer0 fast PWM, 976 Hz) |
//! | right track PWM / direction | D5 / D4 | PD5 / PD4 | OC0B |
//! | turret rotate PWM / direction | D11 / D12 | PB3 / PB4 | OC2A (Timer2 fast PWM, 976 Hz) |
//! | turret elevate PWM / direction | D3 / D2 | PD3 / PD2 | OC2B |
//! | laser, IR, cannon | D8, D9, D10 | PB0, PB1, PB2 | outputs |
//! | front light, rear light, relay | A1, A2, A3 | PC1, PC2, PC3 | outputs |
//! | battery divider | A0 | PC0 | ADC0, AVcc reference |
//! | I2C SDA / SCL | A4 / A5 | PC4 / PC5 | TWI slave 0x08 |
//!
//! Timer1 is the millisecond clock ([`crate::clock`]). Direction pins are high for forward.
//! A duty of 0 disconnects the PWM pin from its timer (pin low): fast PWM with OCR = 0 would
//! still give a 62.5 ns spike every period.

use core::ptr::{read_volatile, write_volatile};
use hull_controller::hw::{
    BatteryAdc, GpsSource, Motor, Motors, Output, Outputs, PositionSource, ResetCause, Watchdog,
};
use hull_controller::scale::{AdcRaw, Duty};

const DDRB: *mut u8 = 0x24 as *mut u8;
const PORTB: *mut u8 = 0x25 as *mut u8;
const DDRC: *mut u8 = 0x27 as *mut u8;
const PORTC: *mut u8 = 0x28 as *mut u8;
const DDRD: *mut u8 = 0x2A as *mut u8;
const PORTD: *mut u8 = 0x2B as *mut u8;
const TCCR0A: *mut u8 = 0x44 as *mut u8;
const TCCR0B: *mut u8 = 0x45 as *mut u8;
const OCR0A: *mut u8 = 0x47 as *mut u8;
const OCR0B: *mut u8 = 0x48 as *mut u8;
const MCUSR: *mut u8 = 0x54 as *mut u8;
const WDTCSR: *mut u8 = 0x60 as *mut u8;
const ADCL: *mut u8 = 0x78 as *mut u8;
const ADCSRA: *mut u8 = 0x7A as *mut u8;
const ADMUX: *mut u8 = 0x7C as *mut u8;
const DIDR0: *mut u8 = 0x7E as *mut u8;
const TCCR2A: *mut u8 = 0xB0 as *mut u8;
const TCCR2B: *mut u8 = 0xB1 as *mut u8;
const OCR2A: *mut u8 = 0xB3 as *mut u8;
const OCR2B: *mut u8 = 0xB4 as *mut u8;

/// Fast PWM (WGM 3), both channels non-inverting (COMxA1 | COMxB1).
const PWM_MODE: u8 = 0x03;
const COM_A: u8 = 0x80;
const COM_B: u8 = 0x20;
/// ADEN | ADSC | ADATE | prescaler 128 (125 kHz ADC clock): converting continuously (free
/// running, ADCSRB's trigger source 0 from reset), a conversion every 13 ADC clocks (104 µs).
const ADC_FREE_RUNNING: u8 = 0xE7;
/// Set by every completed conversion; nothing clears it (no ADC interrupt, no write of it).
const ADIF: u8 = 0x10;

#[inline(always)]
fn rd(r: *mut u8) -> u8 {
    // SAFETY: an I/O register of the ATmega328P.
    unsafe { read_volatile(r) }
}

#[inline(always)]
fn wr(r: *mut u8, v: u8) {
    // SAFETY: an I/O register of the ATmega328P.
    unsafe { write_volatile(r, v) }
}

#[inline(always)]
fn set_bit(r: *mut u8, mask: u8, on: bool) {
    let v = rd(r);
    wr(r, if on { v | mask } else { v & !mask });
}

/// GPIOR0: where [`__hull_boot_flags`] leaves r2 for [`reset_cause_and_watchdog`]. The TWI
/// driver owns GPIOR0 from `twi::init` on; before it, nothing else uses it.
const GPIOR0: *mut u8 = 0x3E as *mut u8;

/// The reset flags a bootloader passes in r2, kept in GPIOR0 for [`reset_cause_and_watchdog`].
///
/// Optiboot (the Nano's bootloader, "ATmega328P" in the Arduino IDE) reads MCUSR, may clear it,
/// and hands its value to the application in r2. This runs first after the reset vector
/// (`.init0`, before the C runtime's start-up code, which does not touch r2 but would
/// overwrite a RAM variable), so the reset cause survives the bootloader. Without a
/// bootloader, r2 holds whatever it held, and MCUSR decides (it is never 0 after a reset).
#[unsafe(naked)]
#[unsafe(no_mangle)]
#[unsafe(link_section = ".init0")]
pub unsafe extern "C" fn __hull_boot_flags() {
    // Falls through into `.init2` (stack and r1), like every `.initN` section.
    core::arch::naked_asm!("out 0x1e, r2")
}

/// Reads and clears the reset flags, then (re)starts the watchdog at 1 s.
///
/// The flags are MCUSR's, or, when a bootloader has cleared MCUSR, those it passed in r2
/// (Optiboot; see [`__hull_boot_flags`]). Call first thing at boot with interrupts disabled:
/// after a watchdog reset the watchdog stays enabled at its shortest timeout (16 ms) until WDRF
/// is cleared and it is reconfigured.
pub fn reset_cause_and_watchdog() -> ResetCause {
    let mcusr = rd(MCUSR);
    wr(MCUSR, 0); // clears WDRF (needed before WDE can change) and the others

    // A reset always sets one of the four flags: MCUSR reads 0 only when a bootloader cleared
    // it. Only the four flag bits of r2 count (r2 is not a flag register without Optiboot).
    let flags = if mcusr != 0 { mcusr } else { rd(GPIOR0) & 0x0F };

    // SAFETY: `wdr`, then the timed sequence: WDCE | WDE, then within 4 cycles the new value.
    unsafe {
        core::arch::asm!(
            "wdr",
            "sts 0x60, {ce}",
            "sts 0x60, {val}",
            ce = in(reg) 0x18u8,  // WDCE | WDE
            val = in(reg) 0x0Eu8, // WDE | WDP2 | WDP1: 1 s, reset mode
        );
    }
    let _ = WDTCSR;
    if flags & 0x08 != 0 {
        ResetCause::Watchdog
    } else if flags & 0x04 != 0 {
        ResetCause::BrownOut
    } else if flags & 0x02 != 0 {
        ResetCause::External
    } else {
        ResetCause::PowerOn
    }
}

/// The Nano's outputs, ADC and watchdog.
pub struct Board {
    _private: (),
}

impl Board {
    /// Configures every pin with every output off, the PWM timers and the ADC.
    pub fn new() -> Board {
        // All outputs low first, then direction registers.
        wr(PORTB, 0);
        wr(PORTC, 0);
        wr(PORTD, 0);
        wr(DDRB, 0x1F); // PB0..PB4
        wr(DDRC, 0x0E); // PC1..PC3
        wr(DDRD, 0xFC); // PD2..PD7
        wr(OCR0A, 0);
        wr(OCR0B, 0);
        wr(OCR2A, 0);
        wr(OCR2B, 0);
        wr(TCCR0A, PWM_MODE); // pins disconnected until a duty is driven
        wr(TCCR0B, 0x03); // clk/64: 976 Hz
        wr(TCCR2A, PWM_MODE);
        wr(TCCR2B, 0x04); // clk/64 on Timer2
        wr(DIDR0, 0x01); // ADC0 digital input off
        wr(ADMUX, 0x40); // AVcc reference, channel 0
        wr(ADCSRA, ADC_FREE_RUNNING);
        Board { _private: () }
    }
}

impl Default for Board {
    fn default() -> Self {
        Board::new()
    }
}

/// Set by [`estop_motors`]: [`Motors::drive`] gives every motor duty 0 until
/// [`release_motors`].
static mut MOTORS_HELD: u8 = 0;

/// The E-stop fast path, for the TWI interrupt when the core's `Target::take_estop` says an
/// Emergency Stop frame just closed: every motor to duty 0 at once, as [`Motors::drive`] does for
/// duty 0 (PWM pins disconnected from their timers, so low; compare registers 0), and held there
/// until the main loop has handed the frame to the controller ([`release_motors`]), so that a
/// motor write from the controller's earlier state cannot restart one. Direction pins are left
/// to the controller (they do nothing with the PWM pin low). Call with interrupts disabled.
#[inline(always)]
pub fn estop_motors() {
    wr(TCCR0A, PWM_MODE);
    wr(TCCR2A, PWM_MODE);
    wr(OCR0A, 0);
    wr(OCR0B, 0);
    wr(OCR2A, 0);
    wr(OCR2B, 0);
    // SAFETY: a byte store; the main loop reads it with interrupts disabled.
    unsafe { write_volatile(core::ptr::addr_of_mut!(MOTORS_HELD), 1) };
}

/// Ends the hold of [`estop_motors`]: call with interrupts disabled, once every frame queued so
/// far has gone to the controller (which has latched the E-stop, so drives 0 itself).
#[inline(always)]
pub fn release_motors() {
    // SAFETY: a byte store, with interrupts disabled.
    unsafe { write_volatile(core::ptr::addr_of_mut!(MOTORS_HELD), 0) };
}

impl Motors for Board {
    /// The register writes with interrupts disabled (the TWI interrupt's [`estop_motors`] writes
    /// the same registers); which registers, and the values, are worked out before, so the
    /// critical section (an SCL stretch may wait behind it) is the writes alone.
    fn drive(&mut self, motor: Motor, duty: Duty) {
        // Worked out rather than looked up (a four-arm match of five registers and masks is
        // longer on AVR): the tracks on Timer0, the turret on Timer2; channel A (OCRxA, the
        // timer's control register + 3) for Left and Rotate, B (+ 4) for Right and Elevate.
        let m = motor as u8;
        let tccr = if m < 2 { TCCR0A } else { TCCR2A };
        let channel_b = m & 1 != 0;
        let com = if channel_b { COM_B } else { COM_A };
        let ocr = tccr.wrapping_add(3 + channel_b as usize);
        let port = if motor == Motor::Rotate { PORTB } else { PORTD };
        let dir = if m == 0 {
            1 << 7
        } else if m == 3 {
            1 << 2
        } else {
            1 << 4
        };
        let (mag, forward) = (duty.magnitude(), duty.is_forward());
        avr_device::interrupt::free(|_| {
            // SAFETY: a byte load; interrupts are disabled.
            let held = unsafe { read_volatile(core::ptr::addr_of!(MOTORS_HELD)) } != 0;
            let (mag, forward) = if held { (0, false) } else { (mag, forward) };
            if mag == 0 {
                set_bit(tccr, com, false);
            }
            if rd(ocr) != mag {
                wr(ocr, mag);
            }
            set_bit(port, dir, forward);
            if mag != 0 {
                set_bit(tccr, com, true);
            }
        });
    }
}

impl Outputs for Board {
    fn set(&mut self, output: Output, on: bool) {
        let (port, mask) = match output {
            Output::Laser => (PORTB, 1 << 0),
            Output::Ir => (PORTB, 1 << 1),
            Output::Cannon => (PORTB, 1 << 2),
            Output::FrontLight => (PORTC, 1 << 1),
            Output::RearLight => (PORTC, 1 << 2),
            Output::Relay => (PORTC, 1 << 3),
        };
        set_bit(port, mask, on);
    }
}

impl BatteryAdc for Board {
    /// The last completed conversion, at most 104 µs old (the ADC converts continuously): no
    /// wait for a conversion in the battery check's pass, which a write's response would wait
    /// behind. Only a reading before the first conversion has completed (25 ADC clocks, 200 µs
    /// after `Board::new`) waits for it.
    fn sample(&mut self) -> Option<AdcRaw> {
        while rd(ADCSRA) & ADIF == 0 {}
        // ADCL and ADCH in one 16-bit load, which the AVR backend does low byte first (`lds`
        // 0x78, then 0x79), as the ADC needs (reading ADCL locks ADCH until it is read).
        // Right-adjusted: ADCH holds the top two of the ten bits, its others read 0. Masked, so
        // the compiler sees that every reading is in range (`AdcRaw::new` is always `Some`).
        // SAFETY: ADCL and ADCH, the ADC's data register (ADCL at the lower address).
        let raw = unsafe { read_volatile(ADCL as *const u16) };
        AdcRaw::new(raw & 0x3FF)
    }
}

impl PositionSource for Board {}
impl GpsSource for Board {}

impl Watchdog for Board {
    fn feed(&mut self) {
        // SAFETY: `wdr` restarts the watchdog timer; no other effect.
        unsafe { core::arch::asm!("wdr") };
    }
}
