//! Milliseconds from Timer1, free-running at 16 MHz / 1024 (64 µs per count), no interrupt.
//!
//! No timer interrupt means nothing but the TWI interrupt ever delays the TWI interrupt, and
//! Timer0 and Timer2 stay free for four PWM outputs. [`Clock::now`] must be called at least
//! once per Timer1 wrap (4.19 s); the watchdog resets the MCU long before a main loop that slow.
//! 125 counts × 8 = 1000 × 1: the remainder is kept in eighths of a count, so no time is lost.

use core::ptr::{read_volatile, write_volatile};
use hull_controller::Instant;

const TCCR1A: *mut u8 = 0x80 as *mut u8;
const TCCR1B: *mut u8 = 0x81 as *mut u8;
const TCNT1L: *mut u8 = 0x84 as *mut u8;

/// The millisecond clock.
pub struct Clock {
    last: u16,
    /// counts × 8 not yet turned into milliseconds (125 per ms); below 125 between calls
    rem: u16,
    ms: u32,
}

fn tcnt1() -> u16 {
    // TCNT1L and TCNT1H in one 16-bit load, which the AVR backend does low byte first (`lds`
    // 0x84, then 0x85).
    // SAFETY: Timer1 registers; low byte first latches the high byte (TEMP). No interrupt
    // handler touches a 16-bit Timer1 register, so TEMP cannot be clobbered in between.
    unsafe { read_volatile(TCNT1L as *const u16) }
}

impl Clock {
    /// Starts Timer1 (normal mode, /1024) at 0 ms.
    pub fn start() -> Clock {
        // SAFETY: Timer1 registers.
        unsafe {
            write_volatile(TCCR1A, 0);
            write_volatile(TCCR1B, 0x05); // CS12 | CS10: clk/1024
        }
        Clock {
            last: tcnt1(),
            rem: 0,
            ms: 0,
        }
    }

    /// Milliseconds since [`Clock::start`].
    ///
    /// One subtraction per elapsed millisecond (a pass of the main loop is far shorter than a
    /// millisecond, so usually none or one), in 16 bits: whole 125-count blocks (8 ms each)
    /// first, then the remainder in eighths. `black_box` keeps LLVM from turning the loops into
    /// a division (`__udivmodsi4`, 1.1 KB of flash and ~300 cycles a call).
    pub fn now(&mut self) -> Instant {
        let t = tcnt1();
        let mut delta = t.wrapping_sub(self.last);
        self.last = t;
        let mut ms = self.ms;
        // The step through `black_box` once, not the values every iteration (which kept them
        // in memory): a subtraction loop by an unknown step is not worth a division to LLVM.
        let step = core::hint::black_box(125u8) as u16;
        while delta >= step {
            delta -= step;
            ms = ms.wrapping_add(8);
        }
        // delta < 125 now: rem + delta × 8 < 125 + 992 fits.
        let mut rem = self.rem + (delta << 3);
        while rem >= step {
            rem -= step;
            ms = ms.wrapping_add(1);
        }
        self.rem = rem;
        self.ms = ms;
        Instant::from_millis(ms)
    }
}
