//! An interrupt-driven TWI (I2C) slave for the ATmega328P that releases SCL under 2 µs
//! (18 cycles, interrupt response included) after each bus event.
//!
//! The TWI holds SCL low from the moment it sets TWINT until software clears it, so every
//! cycle between the two is clock stretching (which the Raspberry Pi's I2C block mishandles).
//! This driver splits the interrupt in two:
//!
//! 1. **Front end** (`__vector_24`, naked asm): keeps r24 and r25 in GPIOR0 and GPIOR2 (one
//!    cycle each way, where a push and a pop take four), reads TWSR and the received byte
//!    (into GPIOR1), loads the byte to transmit — *prepared in advance* by the handler — into
//!    TWDR and writes TWCR to release SCL: 12 cycles from vector entry, 18 from TWINT (the
//!    vector's `rjmp` and the interrupt response included), whatever the state. It then
//!    dispatches on the status with skip instructions, which change no SREG flag. **The
//!    driver owns GPIOR0, GPIOR1 and GPIOR2** from [`init`] on; nothing else may use them
//!    then (before it, the board's boot code keeps the bootloader's reset flags in GPIOR0:
//!    `board::__hull_boot_flags`).
//! 2. **Handler** (your `fn(Event)`): runs with SCL already released and interrupts still off.
//!    It consumes the [`Event`] and calls [`set_tx`] with the byte the next read request will
//!    transmit. The [`twi_slave_interrupt!`](crate::twi_slave_interrupt) macro compiles it
//!    into three bodies: a byte received (0x80, 0x90), a byte sent (0xB8, and 0xA8 while
//!    [`read_ready`] is set), and the rest (STOP / repeated START, the read's NACK, and every
//!    other status). Own address + W while [`read_ready`] is set (0x60) has no body: the front
//!    end notes it in a few cycles, and the handler sees [`Event::StartWriteReady`] just before
//!    the event that follows it (the write's first byte, or its STOP).
//!
//! # Register saves
//!
//! No register list is kept by hand. The front end changes only r24 and r25 and no SREG flag
//! before it hands a status to its body, under a contract the compiler keeps whatever the
//! handler, the core, the opt-level or the toolchain:
//!
//! - the byte bodies are `extern "avr-interrupt"` functions: the front end gives r24 and r25
//!   back and jumps to the body, whose compiler-written prologue saves SREG and every register
//!   the body uses (all call-clobbered ones if it calls a function), and whose epilogue
//!   restores them and returns with `reti`;
//! - the rest is an `extern "C"` function, called with SREG and every register the C ABI lets
//!   a function change (r0, r1, r18–r23, r26, r27, r30, r31) pushed, r1 cleared.
//!
//! The simavr harness checks both sides on the disassembly of every build
//! (`simavr-harness/src/saves.rs`), and at run time that every interrupt gives back every
//! register; neither check is what keeps the saves right.
//!
//! # The byte to transmit is always ready
//!
//! A slave transmitter must have the next byte in TWDR *before* it releases SCL. The front end
//! always writes the last [`set_tx`] value, so the handler must keep it current: after an
//! [`Event::StartRead`] or [`Event::Sent`], the next byte of the read; at any other time, the
//! first byte of a read that might start now. [`Event::Sent`] relies on it: [`tx`] is the byte
//! being sent.
//!
//! # Repeated START versus STOP
//!
//! The TWI reports both as status 0xA0. The front end samples SDA (PC4) on its call path (so
//! for that status), a few dozen cycles after the SCL release, and passes it to the body:
//! after a STOP the bus is
//! idle (SDA high); after a repeated START to an address whose top three bits are 0 (0x08 is
//! `0001000`) the master holds SDA low for the first three address bits, at least 7.5 µs (120
//! cycles) at 400 kHz from the release. [`Event::Stop`] carries the guess; treat it as a hint
//! (a STOP followed at once by a new START reads as repeated START).
//!
//! # Budget
//!
//! ACKs (TWEA = 1) but for a data byte the handler refuses with [`nack_next`]; no general call.
//! Registers the front end uses before it releases SCL: r24, r25 (kept in GPIOR0 and GPIOR2,
//! not on the stack); the byte received goes to GPIOR1. The dispatch needs TWPS = 0 (TWSR's
//! low bits read 0), which [`init`] sets. A bus error (0x00) is released like every status,
//! then the TWI reset with TWSTO a few cycles later (in slave mode, TWSTO returns it to the
//! unaddressed state).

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
const GPIOR1: *const u8 = 0x4A as *const u8;

/// Shared with the asm front end (plain bytes: single-byte accesses are atomic on AVR).
#[doc(hidden)]
#[no_mangle]
pub static mut TWI_TX: u8 = 0;
/// 0: no read ready; 1: the read is ready ([`set_read_ready`]); 2: own address + W came on
/// the ready read, and the handler has not been told yet ([`Event::StartWriteReady`]).
#[doc(hidden)]
#[no_mangle]
pub static mut TWI_READY: u8 = 0;

/// What the bus did, as the handler sees it (SCL is already released).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Own address + W (0x60, or 0x68/0x70/0x78).
    StartWrite,
    /// Own address + W (0x60) while [`read_ready`] was set: the handler's speculative read is
    /// open and has served nothing. The front end noted it (and cleared [`read_ready`]) in the
    /// address's interrupt; the handler sees this event in the next interrupt of the write,
    /// just before that interrupt's own ([`Event::Received`], [`Event::Stop`], …).
    StartWriteReady,
    /// A data byte was received and acknowledged (0x80). Its body, as [`Event::Sent`]'s, is
    /// cheapest with no function call.
    Received(u8),
    /// A data byte was received and not acknowledged (0x88): the handler had called
    /// [`nack_next`]. The TWI no longer listens to this write; it recognises its address again.
    Nacked(u8),
    /// STOP or repeated START (0xA0). `repeated`: SDA was low (see the module docs).
    Stop {
        /// SDA was low when the event was seen: most likely a repeated START.
        repeated: bool,
    },
    /// Own address + R (0xA8 while [`read_ready`] is clear, 0xB0): the byte from [`set_tx`] is
    /// being sent.
    StartRead,
    /// The previous byte was acknowledged (0xB8), or own address + R (0xA8) while
    /// [`read_ready`] was set: the byte from [`set_tx`] is being sent. The handler must clear
    /// [`read_ready`] (a no-op for 0xB8), and should call no function (this body's prologue
    /// then saves only the registers it uses, where a call makes it save every call-clobbered
    /// one).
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
        write_volatile(TWSR, 0); // TWPS = 0, which the front end's dispatch relies on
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

/// Tells the front end whether the handler has the next read ready: with `true`, own
/// address + R (0xA8) arrives as [`Event::Sent`] (the read is under way already), else as
/// [`Event::StartRead`].
#[inline(always)]
pub fn set_read_ready(ready: bool) {
    // SAFETY: a byte store; the front end reads it with interrupts off.
    unsafe { write_volatile(core::ptr::addr_of_mut!(TWI_READY), ready as u8) }
}

/// The last [`set_read_ready`] value (false, too, once own address + W came on the ready
/// read: see [`Event::StartWriteReady`]).
#[inline(always)]
pub fn read_ready() -> bool {
    // SAFETY: a byte load (single-byte accesses are atomic on AVR).
    unsafe { read_volatile(core::ptr::addr_of!(TWI_READY)) == 1 }
}

/// The byte the next read request transmits.
#[inline(always)]
pub fn set_tx(b: u8) {
    // SAFETY: a byte store; the front end reads it with interrupts off.
    unsafe { write_volatile(core::ptr::addr_of_mut!(TWI_TX), b) }
}

/// The byte the front end received (TWDR when the interrupt began, kept in GPIOR1). Only
/// meaningful inside the handler.
#[inline(always)]
pub fn rx() -> u8 {
    // SAFETY: GPIOR1, which the front end of this same interrupt wrote.
    unsafe { read_volatile(GPIOR1) }
}

/// True once after the front end noted own address + W on a ready read (TWI_READY = 2, see
/// [`Event::StartWriteReady`]); clears the note.
#[doc(hidden)]
#[inline(always)]
pub fn take_write_started() -> bool {
    // SAFETY: byte accesses of a static the front end writes with interrupts off, as this.
    unsafe {
        let p = core::ptr::addr_of_mut!(TWI_READY);
        let started = read_volatile(p) == 2;
        if started {
            write_volatile(p, 0);
        }
        started
    }
}

/// The byte the front end loaded into TWDR in this interrupt: the last [`set_tx`] value.
#[inline(always)]
pub fn tx() -> u8 {
    // SAFETY: a byte load; the front end reads it with interrupts off.
    unsafe { read_volatile(core::ptr::addr_of!(TWI_TX)) }
}

/// The event of a status that reaches the front end's general body: every status but 0x80,
/// 0x90, 0xA0, 0xB8, 0xC0 and 0xC8 (and 0xA8 and 0x60 while [`read_ready`] is set), which have
/// paths of their own (so the handler's arms for those are not compiled into the general body
/// a second time: those statuses read as [`Event::Other`] here).
#[doc(hidden)]
#[inline(always)]
pub fn event_general(status: u8) -> Event {
    match status {
        0x60 | 0x68 | 0x70 | 0x78 => Event::StartWrite,
        0xA8 | 0xB0 => Event::StartRead,
        0x00 => Event::BusError,
        0x88 => Event::Nacked(rx()),
        0x80 | 0x90 | 0xA0 | 0xB8 | 0xC0 | 0xC8 => Event::Other(0),
        other => Event::Other(other),
    }
}

/// [`Event::Stop`] from `pins`, the PINC value the front end sampled for the STOP path: SDA
/// low is a repeated START (see the module docs).
#[doc(hidden)]
#[inline(always)]
pub fn event_stop(pins: u8) -> Event {
    Event::Stop {
        repeated: pins & SDA_MASK == 0,
    }
}

/// Refuses the next data byte of the write under way: clears TWEA, so the TWI NACKs that byte
/// (ATmega328P datasheet, slave receiver mode: "If the TWEA bit is reset during a transfer,
/// the TWI will return a Not Acknowledge after the next received data byte"). Call it from
/// the handler of [`Event::Received`], which runs after SCL was released and long before the
/// next byte's acknowledge bit (8 SCL periods, 320 cycles at 400 kHz). The front end sets TWEA
/// again at the next event ([`Event::Nacked`], or the STOP if the master ends the write first).
#[inline(always)]
pub fn nack_next() {
    // SAFETY: TWI register write; TWINT written 0 clears nothing and starts nothing.
    unsafe { write_volatile(TWCR, TWEN | TWIE) }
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
/// [`set_tx`] as described in the module docs and should be `#[inline(always)]`.
///
/// No register is saved from a list kept by hand; each status group's body is entered under a
/// contract the compiler keeps (see the module docs, "Register saves").
///
/// The invoking crate needs `#![feature(abi_avr_interrupt)]` (nightly): the byte bodies are
/// `extern "avr-interrupt"` functions. Keep the `Received` and `Sent` arms of the handler free
/// of function calls: a call makes their bodies save every call-clobbered register, 14 in
/// all, where the byte-received body of `src/bin/hull.rs` saves 7 (still correct, at 4 cycles a
/// register).
#[macro_export]
macro_rules! twi_slave_interrupt {
    ($handler:path) => {
        #[unsafe(naked)]
        #[no_mangle]
        pub unsafe extern "C" fn __vector_24() {
            core::arch::naked_asm!(
                // r24 and r25 kept in GPIOR0 and GPIOR2 (1 cycle each way, a push and a pop
                // cost 4), the byte received in GPIOR1. Up to the dispatch's end no
                // instruction changes SREG.
                "out 0x1e, r24",
                "out 0x2b, r25",
                "lds r24, 0xB9",  // TWSR (TWPS = 0: its low three bits read 0)
                "lds r25, 0xBB",  // TWDR: the byte received, if any
                "out 0x2a, r25",
                "lds r25, {tx}",  // the byte to transmit, prepared in advance
                "sts 0xBB, r25",
                "ldi r25, 0xC5",  // TWINT | TWEA | TWEN | TWIE
                "sts 0xBC, r25",  // release SCL
                // Dispatch on the status bits (skips, no flags). 0xA0–0xB8 (every byte of a
                // read, every transaction's end) are tested before 0x80–0x98, one cycle sooner.
                "sbrc r24, 6",
                "rjmp 60f",       // 0x60–0x78, 0xC0, 0xC8
                "sbrs r24, 5",
                "rjmp 80f",       // 0x00, 0x80–0x98
                // 0xA0–0xB8.
                "sbrs r24, 3",
                "rjmp 90f",       // 0xA0 (STOP / repeated START), 0xB0
                "sbrc r24, 4",
                "rjmp 35f",       // 0xB8: a byte sent
                // 0xA8: own address + R; with the read ready, as 0xB8.
                "lds r25, {ready}",
                "sbrs r25, 0",
                "rjmp 90f",
                "35:",
                $crate::__twi_enter!(body_sent),
                "80:",
                "sbrs r24, 7",
                "rjmp 20f",       // 0x00: bus error
                "sbrc r24, 3",
                "rjmp 90f",       // 0x88, 0x98: a byte NACKed
                // 0x80, 0x90: a byte received.
                $crate::__twi_enter!(body_rx),
                // Bus error: TWSTO too, which in slave mode returns the TWI to the unaddressed
                // state (ATmega328P datasheet, TWCR), a few cycles after the release.
                "20:",
                "ldi r25, 0xD5",  // TWINT | TWEA | TWSTO | TWEN | TWIE
                "sts 0xBC, r25",
                "rjmp 90f",
                "60:",
                "sbrs r24, 7",
                "rjmp 70f",       // 0x60–0x78
                // 0xC0, 0xC8 (the read's end), and every status the paths above do not take:
                // the `extern "C"` body, with the status (in r24 already) and PINC (SDA, for
                // the repeated-START guess after 0xA0: sampled after the SCL release, see the
                // module docs) as its arguments. SREG on the stack first (the pushes' `clr r1`
                // changes it), then every register the C ABI lets a function change (r24 and
                // r25 are in GPIOR0 and GPIOR2).
                "90:",
                "in r25, 0x3f",
                "push r25",
                "push r0\npush r1\npush r18\npush r19\npush r20\npush r21\npush r22\npush r23",
                "push r26\npush r27\npush r30\npush r31\nclr r1",
                "in r22, 0x06",
                "call {body}",
                "pop r31\npop r30\npop r27\npop r26\npop r23\npop r22\npop r21\npop r20",
                "pop r19\npop r18\npop r1\npop r0",
                "pop r25",
                "out 0x3f, r25",
                "in r25, 0x2b",
                "in r24, 0x1e",
                "reti",
                // 0x60, own address + W: with the read ready, noted here (TWI_READY = 2) and
                // passed to the handler with the next event (no body of its own).
                "70:",
                "ldi r25, 0x60",
                "cpse r24, r25",
                "rjmp 90b",       // 0x68, 0x70, 0x78
                "lds r25, {ready}",
                "sbrs r25, 0",
                "rjmp 90b",
                "ldi r25, 2",
                "sts {ready}, r25",
                "in r25, 0x2b",
                "in r24, 0x1e",
                "reti",
                tx = sym $crate::twi::TWI_TX,
                body = sym __twi_slave_body,
                body_rx = sym __twi_slave_body_rx,
                body_sent = sym __twi_slave_body_sent,
                ready = sym $crate::twi::TWI_READY,
            )
        }

        extern "C" fn __twi_slave_body(status: u8, pins: u8) {
            if status >= 0xC0 {
                // 0xC0, 0xC8 (no status above them reaches a slave)
                $handler($crate::twi::Event::ReadDone)
            } else {
                if $crate::twi::take_write_started() {
                    $handler($crate::twi::Event::StartWriteReady);
                }
                $handler(if status == 0xA0 {
                    $crate::twi::event_stop(pins)
                } else {
                    $crate::twi::event_general(status)
                })
            }
        }

        extern "avr-interrupt" fn __twi_slave_body_rx() {
            if $crate::twi::take_write_started() {
                $handler($crate::twi::Event::StartWriteReady);
            }
            $handler($crate::twi::Event::Received($crate::twi::rx()))
        }

        extern "avr-interrupt" fn __twi_slave_body_sent() {
            $handler($crate::twi::Event::Sent)
        }
    };
}

/// The front end's entry into an `extern "avr-interrupt"` body: r25 and r24 back from GPIOR2
/// and GPIOR0 (SREG was not changed), so the registers are the interrupted code's, which the
/// body's prologue saves as it needs; then a jump to the `$body` operand, whose epilogue ends
/// with `reti`. For [`twi_slave_interrupt!`].
#[doc(hidden)]
#[macro_export]
macro_rules! __twi_enter {
    ($body:ident) => {
        concat!(
            "in r25, 0x2b\nin r24, 0x1e\njmp {",
            stringify!($body),
            "}\n"
        )
    };
}
