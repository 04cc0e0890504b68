//! An interrupt-driven TWI (I2C) slave for the ATmega328P that releases SCL ~1.5 µs after
//! each bus event.
//!
//! The TWI holds SCL low from the moment it sets TWINT until software clears it, so every
//! cycle between the two is clock stretching (which the Raspberry Pi's I2C block mishandles).
//! This driver splits the interrupt in two:
//!
//! 1. **Front end** (`__vector_24`, naked asm, 3 registers saved): reads TWSR and the received
//!    byte, loads the byte to transmit — *prepared in advance* by the handler — into TWDR,
//!    samples SDA (for the repeated-START guess below) and writes TWCR to release SCL. About
//!    20 cycles from vector entry, whatever the state.
//! 2. **Handler** (your `fn(Event)`, called through an `extern "avr-interrupt"` body that the
//!    [`twi_slave_interrupt!`] macro generates): runs with SCL already released and
//!    interrupts still off. It consumes the [`Event`] and calls [`set_tx`] with the byte the
//!    next read request will transmit.
//!
//! # The byte to transmit is always ready
//!
//! A slave transmitter must have the next byte in TWDR *before* it releases SCL. The front end
//! always writes the last [`set_tx`] value, so the handler must keep it current: after an
//! [`Event::StartRead`] or [`Event::Sent`], the next byte of the read; at any other time, the
//! first byte of a read that might start now.
//!
//! # Repeated START versus STOP
//!
//! The TWI reports both as status 0xA0. The front end samples SDA (PC4) at that moment: after a
//! STOP the bus is idle (SDA high); after a repeated START to an address whose top bit is 0
//! (0x08 is `0001000`) the master holds SDA low for the first address bits. [`Event::Stop`]
//! carries the guess; treat it as a hint (a STOP followed at once by a new START reads as
//! repeated START).
//!
//! # Budget
//!
//! Always ACKs (TWEA = 1); no general call. Registers saved by the front end: r24, r25, SREG.

use core::ptr::{read_volatile, write_volatile};

/// TWCR bits.
pub const TWINT: u8 = 1 << 7;
/// Acknowledge enable.
pub const TWEA: u8 = 1 << 6;
/// STOP (in slave mode: recover from a bus error).
pub const TWSTO: u8 = 1 << 4;
/// TWI enable.
pub const TWEN: u8 = 1 << 2;
/// TWI interrupt enable.
pub const TWIE: u8 = 1 << 0;

const TWSR: *mut u8 = 0xB9 as *mut u8;
const TWAR: *mut u8 = 0xBA as *mut u8;
const TWDR: *mut u8 = 0xBB as *mut u8;
const TWCR: *mut u8 = 0xBC as *mut u8;
const SDA_MASK: u8 = 1 << 4; // PC4

/// Shared with the asm front end (plain bytes: single-byte accesses are atomic on AVR).
#[doc(hidden)]
#[no_mangle]
pub static mut TWI_TX: u8 = 0;
#[doc(hidden)]
#[no_mangle]
pub static mut TWI_RX: u8 = 0;
#[doc(hidden)]
#[no_mangle]
pub static mut TWI_ST: u8 = 0;
#[doc(hidden)]
#[no_mangle]
pub static mut TWI_PINS: u8 = 0;

/// What the bus did, as the handler sees it (SCL is already released).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Own address + W (0x60, or 0x68/0x70/0x78).
    StartWrite,
    /// A data byte was received and acknowledged (0x80/0x88/0x90/0x98).
    Received(u8),
    /// STOP or repeated START (0xA0). `repeated`: SDA was low (see the module docs).
    Stop {
        /// SDA was low when the event was seen: most likely a repeated START.
        repeated: bool,
    },
    /// Own address + R (0xA8/0xB0): the byte from [`set_tx`] is being sent.
    StartRead,
    /// The previous byte was acknowledged (0xB8): the byte from [`set_tx`] is being sent.
    Sent,
    /// The master NACKed the last byte (0xC0/0xC8): the read is over.
    ReadDone,
    /// Bus error (0x00): the front end already reset the TWI with TWSTO.
    BusError,
    /// Anything else.
    Other(u8),
}

/// Address and enable the slave at `address` (7-bit). Call with interrupts disabled.
pub fn init(address: u8) {
    // SAFETY: TWI registers of the ATmega328P.
    unsafe {
        write_volatile(TWAR, address << 1);
        write_volatile(TWCR, TWEA | TWEN | TWIE);
    }
}

/// Disable and re-enable the TWI (the recovery after an I2C timeout): drops whatever
/// transaction the hardware was in. Call with interrupts disabled.
pub fn reinit(address: u8) {
    // SAFETY: TWI registers of the ATmega328P.
    unsafe { write_volatile(TWCR, 0) };
    init(address);
}

/// The byte the next read request transmits.
#[inline(always)]
pub fn set_tx(b: u8) {
    // SAFETY: a byte store; the front end reads it with interrupts off.
    unsafe { write_volatile(core::ptr::addr_of_mut!(TWI_TX), b) }
}

/// Decodes what the front end captured. Only meaningful inside the handler.
#[inline(always)]
pub fn event() -> Event {
    // SAFETY: byte loads of statics written by the front end of this same interrupt.
    let (st, rx, pins) = unsafe {
        (
            read_volatile(core::ptr::addr_of!(TWI_ST)),
            read_volatile(core::ptr::addr_of!(TWI_RX)),
            read_volatile(core::ptr::addr_of!(TWI_PINS)),
        )
    };
    match st {
        0x60 | 0x68 | 0x70 | 0x78 => Event::StartWrite,
        0x80 | 0x88 | 0x90 | 0x98 => Event::Received(rx),
        0xA0 => Event::Stop {
            repeated: pins & SDA_MASK == 0,
        },
        0xA8 | 0xB0 => Event::StartRead,
        0xB8 => Event::Sent,
        0xC0 | 0xC8 => Event::ReadDone,
        0x00 => Event::BusError,
        other => Event::Other(other),
    }
}

/// The TWI status register now (masked), for diagnostics.
pub fn status() -> u8 {
    // SAFETY: TWI register read.
    unsafe { read_volatile(TWSR) & 0xF8 }
}

/// Reads TWDR (diagnostics).
pub fn data() -> u8 {
    // SAFETY: TWI register read.
    unsafe { read_volatile(TWDR) }
}

/// Defines the TWI interrupt: the asm front end, then `$handler(event)`.
///
/// `$handler: fn(Event)` runs with interrupts disabled, after SCL was released. It must call
/// [`set_tx`] as described in the module docs, and should call nothing that is not inlined
/// (every call makes LLVM save all call-clobbered registers in the body's prologue).
#[macro_export]
macro_rules! twi_slave_interrupt {
    ($handler:path) => {
        #[unsafe(naked)]
        #[no_mangle]
        pub unsafe extern "C" fn __vector_24() {
            core::arch::naked_asm!(
                "push r24",
                "in r24, 0x3f",
                "push r24",
                "push r25",
                "lds r25, 0xB9",  // TWSR
                "lds r24, 0xBB",  // TWDR: the byte received, if any
                "sts {rx}, r24",
                "lds r24, {tx}",  // the byte to transmit, prepared in advance
                "sts 0xBB, r24",
                "in r24, 0x06",   // PINC: SDA for the repeated-START guess
                "sts {pins}, r24",
                "ldi r24, 0xC5",  // TWINT | TWEA | TWEN | TWIE
                "andi r25, 0xF8",
                "brne 1f",
                "ldi r24, 0xD5",  // bus error: + TWSTO
                "1:",
                "sts 0xBC, r24",  // release SCL
                "sts {st}, r25",
                "pop r25",
                "pop r24",
                "out 0x3f, r24",
                "pop r24",
                "jmp {body}",
                rx = sym $crate::twi::TWI_RX,
                tx = sym $crate::twi::TWI_TX,
                pins = sym $crate::twi::TWI_PINS,
                st = sym $crate::twi::TWI_ST,
                body = sym __twi_slave_body,
            )
        }

        unsafe extern "avr-interrupt" fn __twi_slave_body() {
            $handler($crate::twi::event())
        }
    };
}
