//! An interrupt-driven TWI (I2C) slave for the ATmega328P that releases SCL under 2 µs
//! (24 cycles, interrupt response included) after each bus event.
//!
//! The TWI holds SCL low from the moment it sets TWINT until software clears it, so every
//! cycle between the two is clock stretching (which the Raspberry Pi's I2C block mishandles).
//! This driver splits the interrupt in two:
//!
//! 1. **Front end** (`__vector_24`, naked asm): keeps r24, SREG and r25 in GPIOR0–GPIOR2 (one
//!    cycle each way, where a push and a pop take four), reads TWSR and the received byte,
//!    loads the byte to transmit — *prepared in advance* by the handler — into TWDR and writes
//!    TWCR to release SCL: 18 cycles from vector entry, 24 from TWINT (the vector's `rjmp`
//!    and the interrupt response included), whatever the state. **The driver owns GPIOR0,
//!    GPIOR1 and GPIOR2** from [`init`] on; nothing else may use them then (before it, the
//!    board's boot code keeps the bootloader's reset flags in GPIOR0:
//!    `board::__hull_boot_flags`).
//! 2. **Handler** (your `fn(Event)`): runs with SCL already released and interrupts still off.
//!    It consumes the [`Event`] and calls [`set_tx`] with the byte the next read request will
//!    transmit. The [`twi_slave_interrupt!`](crate::twi_slave_interrupt) macro compiles it
//!    into six plain `extern "C"` bodies, one per status group: own address + W while
//!    [`read_ready`] is set (0x60, [`Event::StartWriteReady`]), a byte received (0x80–0x98), a
//!    byte sent (0xB8, and 0xA8 while [`read_ready`] is set), STOP / repeated START (0xA0), the
//!    read's NACK (0xC0, 0xC8), and the rest (with the status in r24). Before calling a body
//!    the front end pushes only the call-clobbered registers that body may touch, as the
//!    macro's invocation lists them (all twelve for the rest): no register is saved twice, and
//!    none that the body leaves alone. The simavr harness checks the lists against the
//!    disassembly.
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
//! The TWI reports both as status 0xA0. The front end samples SDA (PC4) for that status only,
//! a few cycles after the SCL release, and passes it to the STOP body: after a STOP the bus is
//! idle (SDA high); after a repeated START to an address whose top three bits are 0 (0x08 is
//! `0001000`) the master holds SDA low for the first three address bits, at least 7.5 µs (120
//! cycles) at 400 kHz from the release. [`Event::Stop`] carries the guess; treat it as a hint
//! (a STOP followed at once by a new START reads as repeated START). Sampled before the
//! release, for every status, it cost every interrupt 3 cycles.
//!
//! # Budget
//!
//! ACKs (TWEA = 1) but for a data byte the handler refuses with [`nack_next`]; no general call.
//! Registers the front end uses before it releases SCL: r24, r25, SREG (kept in GPIOR0–GPIOR2,
//! not on the stack).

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
pub static mut TWI_READY: u8 = 0;

/// What the bus did, as the handler sees it (SCL is already released).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Own address + W (0x60, or 0x68/0x70/0x78).
    StartWrite,
    /// Own address + W (0x60) while [`read_ready`] was set: the handler's speculative read is
    /// open and has served nothing. The handler must clear [`read_ready`], and should call no
    /// function (this status has a body of its own, whose save list stays short).
    StartWriteReady,
    /// A data byte was received and acknowledged (0x80).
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
    /// [`read_ready`] (a no-op for 0xB8), and should call no function (these two statuses have
    /// a body of their own, whose save list stays short).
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

/// Tells the front end whether the handler has the next read ready: with `true`, own
/// address + R (0xA8) arrives as [`Event::Sent`] (the read is under way already), else as
/// [`Event::StartRead`].
#[inline(always)]
pub fn set_read_ready(ready: bool) {
    // SAFETY: a byte store; the front end reads it with interrupts off.
    unsafe { write_volatile(core::ptr::addr_of_mut!(TWI_READY), ready as u8) }
}

/// The last [`set_read_ready`] value.
#[inline(always)]
pub fn read_ready() -> bool {
    // SAFETY: a byte load (single-byte accesses are atomic on AVR).
    unsafe { read_volatile(core::ptr::addr_of!(TWI_READY)) != 0 }
}

/// The byte the next read request transmits.
#[inline(always)]
pub fn set_tx(b: u8) {
    // SAFETY: a byte store; the front end reads it with interrupts off.
    unsafe { write_volatile(core::ptr::addr_of_mut!(TWI_TX), b) }
}

/// The byte the front end received (TWDR when the interrupt began). Only meaningful inside
/// the handler.
#[inline(always)]
pub fn rx() -> u8 {
    // SAFETY: a byte load of a static written by the front end of this same interrupt.
    unsafe { read_volatile(core::ptr::addr_of!(TWI_RX)) }
}

/// The byte the front end loaded into TWDR in this interrupt: the last [`set_tx`] value.
#[inline(always)]
pub fn tx() -> u8 {
    // SAFETY: a byte load; the front end reads it with interrupts off.
    unsafe { read_volatile(core::ptr::addr_of!(TWI_TX)) }
}

/// The event of a status that reaches the front end's general body: every status but
/// 0x80, 0x90, 0x98, 0xA0, 0xB8, 0xC0 and 0xC8, which go to bodies of their own (so the handler's
/// `Received`, `Sent`, `Stop` and `ReadDone` arms are not compiled into the general body a
/// second time: those statuses read as [`Event::Other`] here).
#[doc(hidden)]
#[inline(always)]
pub fn event_general(status: u8) -> Event {
    match status {
        0x60 | 0x68 | 0x70 | 0x78 => Event::StartWrite,
        0xA8 | 0xB0 => Event::StartRead,
        0x00 => Event::BusError,
        0x88 => Event::Nacked(rx()),
        0x80 | 0x90 | 0x98 | 0xA0 | 0xB8 | 0xC0 | 0xC8 => Event::Other(0),
        other => Event::Other(other),
    }
}

/// [`Event::Stop`] from `pins`, the PINC value the front end sampled for its body of its own:
/// SDA low is a repeated START (see the module docs).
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
/// Each TWI status has a C-ABI body of its own, and the front end saves, before calling it,
/// only the call-clobbered registers that body may touch (r24 and r25 it keeps in GPIOR0 and
/// GPIOR2 for every status). For the general body (every status not below) it saves all twelve
/// others. For the other five bodies the invocation lists them, as the compiler allocated them
/// for this handler, such as the protocol v1 build's in `src/bin/hull.rs`:
///
/// ```ignore
/// twi_slave_interrupt!(on_twi, saves {
///     start_write: [r1],                   // Event::StartWriteReady
///     received: [r18, r26, r27],           // Event::Received
///     sent: [r1, r26, r27],                // Event::Sent
///     read_done: [r1, r26, r27, r30, r31], // Event::ReadDone
///     stop: [r1, r18, r19, r20, r26, r27, r30, r31], // Event::Stop
/// });
/// ```
///
/// When a list has r1, the front end clears it after the pushes (C code reads it as zero). A
/// list that misses a register the body uses corrupts the interrupted code, so check the lists
/// against the disassembly whenever the handler or the compiler changes: the simavr harness
/// does (`simavr-harness/src/saves.rs`, run by its tests), and its emulation tests also check
/// at run time that every interrupt gives back every register. A body that calls a function
/// needs what that function uses saved too (the harness follows the calls), so keep the
/// per-byte arms call-free: their lists stay short.
#[macro_export]
macro_rules! twi_slave_interrupt {
    ($handler:path, saves {
        start_write: [$($start:ident),* $(,)?],
        received: [$($rx:ident),* $(,)?],
        sent: [$($sent:ident),* $(,)?],
        read_done: [$($done:ident),* $(,)?],
        stop: [$($stop:ident),* $(,)?] $(,)?
    }) => {
        #[unsafe(naked)]
        #[no_mangle]
        pub unsafe extern "C" fn __vector_24() {
            core::arch::naked_asm!(
                // r24, SREG and r25 kept in GPIOR0, GPIOR1 and GPIOR2 (1 cycle each way, a
                // push and a pop cost 4).
                "out 0x1e, r24",
                "in r24, 0x3f",
                "out 0x2a, r24",
                "out 0x2b, r25",
                "lds r25, 0xB9",  // TWSR
                "lds r24, 0xBB",  // TWDR: the byte received, if any
                "sts {rx}, r24",
                "lds r24, {tx}",  // the byte to transmit, prepared in advance
                "sts 0xBB, r24",
                "ldi r24, 0xC5",  // TWINT | TWEA | TWEN | TWIE
                "andi r25, 0xF8",
                "brne 1f",
                "ldi r24, 0xD5",  // bus error: + TWSTO
                "1:",
                "sts 0xBC, r24",  // release SCL
                // Dispatch (r24 and r25 only) to a body per status, each called with its own
                // save list (see the macro's docs). Own address + R first: it begins every
                // read.
                "cpi r25, 0xA8",  // own address + R, with the read ready: as 0xB8
                "brne 10f",
                "lds r24, {ready}",
                "tst r24",
                "brne 30f",
                "rjmp 90f",
                "10:",
                "cpi r25, 0x80",
                "brcs 5f",        // 0x60 (own address + W) with the read ready, or general
                "cpi r25, 0x88",  // a byte NACKed: the general body (rare)
                "breq 91f",
                "cpi r25, 0xA0",  // 0x80, 0x90, 0x98: a byte received
                "brcs 20f",
                "breq 41f",       // STOP / repeated START
                "cpi r25, 0xB8",
                "breq 30f",
                "cpi r25, 0xC0",  // the read's NACK
                "breq 50f",
                "cpi r25, 0xC8",
                "breq 50f",
                "rjmp 90f",
                "5:",
                "cpi r25, 0x60",
                "brne 91f",
                "lds r24, {ready}",
                "tst r24",
                "brne 60f",
                // Branches reach 64 words: the far blocks through a jump.
                "91:",
                "rjmp 90f",
                "41:",
                "rjmp 40f",
                // A byte sent (0xB8), or own address + R with the read ready.
                "30:",
                $crate::__twi_call!(body_sent, [$($sent),*]),
                // The read's NACK.
                "50:",
                $crate::__twi_call!(body_done, [$($done),*]),
                // A byte received.
                "20:",
                $crate::__twi_call!(body_rx, [$($rx),*]),
                // Own address + W while the speculative read is ready (nothing served).
                "60:",
                $crate::__twi_call!(body_start, [$($start),*]),
                // STOP / repeated START, with PINC (SDA for the repeated-START guess) in r24:
                // sampled after the SCL release (see the module docs).
                "40:",
                "in r24, 0x06",
                $crate::__twi_call!(body_stop, [$($stop),*]),
                // Every other status: the general body, with the status in r24.
                "90:",
                "mov r24, r25",
                $crate::__twi_call!(body, [r0, r1, r18, r19, r20, r21, r22, r23, r26, r27, r30, r31]),
                rx = sym $crate::twi::TWI_RX,
                tx = sym $crate::twi::TWI_TX,
                body = sym __twi_slave_body,
                body_rx = sym __twi_slave_body_rx,
                body_sent = sym __twi_slave_body_sent,
                body_start = sym __twi_slave_body_start,
                body_stop = sym __twi_slave_body_stop,
                body_done = sym __twi_slave_body_done,
                ready = sym $crate::twi::TWI_READY,
            )
        }

        extern "C" fn __twi_slave_body(status: u8) {
            $handler($crate::twi::event_general(status))
        }

        extern "C" fn __twi_slave_body_stop(pins: u8) {
            $handler($crate::twi::event_stop(pins))
        }

        extern "C" fn __twi_slave_body_done() {
            $handler($crate::twi::Event::ReadDone)
        }

        extern "C" fn __twi_slave_body_rx() {
            $handler($crate::twi::Event::Received($crate::twi::rx()))
        }

        extern "C" fn __twi_slave_body_sent() {
            $handler($crate::twi::Event::Sent)
        }

        extern "C" fn __twi_slave_body_start() {
            $handler($crate::twi::Event::StartWriteReady)
        }
    };
}

/// One body's call: its save list pushed (r1 cleared after the pushes when listed, since C
/// code reads it as zero), the call of the `$body` operand, the list popped, then the exit
/// (r25, SREG and r24 back from GPIOR2, GPIOR1 and GPIOR0, and RETI: a copy per body, since a
/// jump to a shared one costs 2 cycles). For [`twi_slave_interrupt!`].
#[doc(hidden)]
#[macro_export]
macro_rules! __twi_call {
    ($body:ident, [$($r:ident),*]) => {
        concat!(
            $crate::__twi_save!(@ [] [] $($r),*),
            "call {", stringify!($body), "}\n",
            $crate::__twi_restore!([] $($r),*),
            "in r25, 0x2b\nin r24, 0x2a\nout 0x3f, r24\nin r24, 0x1e\nreti\n"
        )
    };
}

/// The pushes of a save list, in order, then `clr r1` if r1 is among them. For
/// [`twi_slave_interrupt!`].
#[doc(hidden)]
#[macro_export]
macro_rules! __twi_save {
    (@ [$($push:tt)*] [$($clr:tt)*]) => {
        concat!($($push)* $($clr)*)
    };
    (@ [$($push:tt)*] [$($clr:tt)*] r1 $(, $rest:ident)*) => {
        $crate::__twi_save!(@ [$($push)* "push r1\n",] ["clr r1\n",] $($rest),*)
    };
    (@ [$($push:tt)*] [$($clr:tt)*] $r:ident $(, $rest:ident)*) => {
        $crate::__twi_save!(@ [$($push)* "push ", stringify!($r), "\n",] [$($clr)*] $($rest),*)
    };
}

/// The pops of a save list, in reverse order. For [`twi_slave_interrupt!`].
#[doc(hidden)]
#[macro_export]
macro_rules! __twi_restore {
    ([$($done:ident)*]) => {
        concat!($("pop ", stringify!($done), "\n",)*)
    };
    ([$($done:ident)*] $first:ident $(, $rest:ident)*) => {
        $crate::__twi_restore!([$first $($done)*] $($rest),*)
    };
}
