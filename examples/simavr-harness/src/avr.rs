//! The simulator: runs an AVR ELF in simavr (the copy bundled by `simavr-ffi`) and acts as the
//! I2C bus master against the firmware's TWI slave, with cycle-exact bookkeeping of
//! ISR durations and of how long the slave holds SCL (TWINT set -> TWINT cleared).
//!
//! simavr's TWI model is message based (no SCL/SDA wires). The master sends `avr_twi_msg`
//! values into `TWI_IRQ_INPUT`; simavr sets the slave's status + TWINT 9 "TWI cycles" later
//! (9 x (16 + 2*TWBR*4^TWPS) CPU cycles, i.e. 144 cycles with the slave's TWBR = 0). This
//! harness adds the bus timing itself: after the slave releases SCL it waits one byte time
//! (9 SCL periods) minus those 144 cycles before the next message, so byte-to-byte spacing
//! matches the chosen SCL frequency.
//!
//! What the master sees is taken from the firmware's TWCR writes (hooked with
//! `avr_register_io_write`): a write with TWINT=1 releases SCL; its TWEA bit is the ACK the
//! slave gives to the next byte / address, unless a later write (TWINT 0) changes TWEA before
//! that byte ends; TWDR at that instant is the byte it transmits.

use simavr_ffi as ffi;
use std::collections::VecDeque;
use std::ffi::{c_void, CString};
use std::path::Path;

// ATmega328P data-space addresses
pub mod reg {
    pub const PINB: u16 = 0x23;
    pub const DDRB: u16 = 0x24;
    pub const PORTB: u16 = 0x25;
    pub const PINC: u16 = 0x26;
    pub const DDRC: u16 = 0x27;
    pub const PORTC: u16 = 0x28;
    pub const PIND: u16 = 0x29;
    pub const DDRD: u16 = 0x2A;
    pub const PORTD: u16 = 0x2B;
    pub const TCCR0A: u16 = 0x44;
    pub const TCCR0B: u16 = 0x45;
    pub const OCR0A: u16 = 0x47;
    pub const OCR0B: u16 = 0x48;
    pub const TCCR1A: u16 = 0x80;
    pub const TCCR1B: u16 = 0x81;
    pub const TCNT1L: u16 = 0x84;
    pub const TCNT1H: u16 = 0x85;
    pub const OCR1AL: u16 = 0x88;
    pub const OCR1BL: u16 = 0x8A;
    pub const TCCR2A: u16 = 0xB0;
    pub const OCR2A: u16 = 0xB3;
    pub const OCR2B: u16 = 0xB4;
    pub const TWBR: u16 = 0xB8;
    pub const TWSR: u16 = 0xB9;
    pub const TWAR: u16 = 0xBA;
    pub const TWDR: u16 = 0xBB;
    pub const TWCR: u16 = 0xBC;
    pub const MCUSR: u16 = 0x54;
    pub const WDTCSR: u16 = 0x60;
}

pub const TWI_VECTOR: u8 = 24;
pub const TIMER0_COMPA_VECTOR: u8 = 14;
const TWINT: u8 = 0x80;
const TWEA: u8 = 0x40;

fn ioctl(a: u8, b: u8, c: u8, d: u8) -> u32 {
    (a as u32) << 24 | (b as u32) << 16 | (c as u32) << 8 | d as u32
}

/// One slave stretch: TWINT raised by the TWI model (SCL held low from here) until the
/// firmware wrote TWCR with TWINT=1.
#[derive(Debug, Clone, Copy)]
pub struct Stretch {
    pub status: u8,
    /// TWINT raised (SCL held low from here)
    pub set: u64,
    /// program counter (bytes) when TWINT was raised: what the interrupt waited behind
    pub set_pc: u32,
    /// TWI vector entered (None: released outside the ISR)
    pub isr_enter: Option<u64>,
    /// TWCR written with TWINT=1
    pub release: u64,
}
impl Stretch {
    pub fn cycles(&self) -> u64 {
        self.release - self.set
    }
    /// interrupt latency: main loop critical sections, other ISRs, instruction in flight
    pub fn latency(&self) -> Option<u64> {
        self.isr_enter.map(|e| e - self.set)
    }
    /// vector entry to the TWCR write: the ISR's own share of the stretch
    pub fn isr_part(&self) -> Option<u64> {
        self.isr_enter.map(|e| self.release - e)
    }
}

/// One run of an interrupt handler: vector entry (PC at the vector) to the RETI, inclusive
/// of the RETI's 4 cycles. Add the AVR's 4-cycle interrupt response for the full cost.
#[derive(Debug, Clone, Copy)]
pub struct IsrRun {
    pub vector: u8,
    /// TWSR & 0xF8 at entry (meaningful for the TWI vector)
    pub twsr: u8,
    pub enter: u64,
    pub exit: u64,
}
impl IsrRun {
    pub fn cycles(&self) -> u64 {
        self.exit - self.enter
    }
}

/// r0–r31, then SREG without its I flag (which the interrupt response clears and RETI sets).
pub type Regs = [u8; 33];

/// An interrupt handler that returned with a register or an SREG flag other than it found
/// them: the main loop's state corrupted ([`Avr::take_clobbers`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Clobber {
    pub vector: u8,
    /// TWSR & 0xF8 at entry (meaningful for the TWI vector)
    pub twsr: u8,
    /// Index in [`Regs`] of the first difference (32: SREG), its value at entry and at RETI.
    pub reg: usize,
    pub before: u8,
    pub after: u8,
    /// Cycle of the vector entry, and of the RETI.
    pub enter: u64,
    pub exit: u64,
}

/// The registers and SREG flags an interrupt must give back unchanged.
unsafe fn regs(avr: *const ffi::avr_t) -> Regs {
    let mut r = [0u8; 33];
    std::ptr::copy_nonoverlapping((*avr).data, r.as_mut_ptr(), 32);
    r[32] = (0..7).fold(0, |b, i| b | ((*avr).sreg[i] & 1) << i);
    r
}

impl std::fmt::Display for Clobber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let reg = match self.reg {
            32 => "SREG".to_string(),
            r => format!("r{r}"),
        };
        write!(
            f,
            "vector {}, TWSR {:#04x}: {reg} {:#04x} at entry, {:#04x} at RETI (cycles {}..{})",
            self.vector, self.twsr, self.before, self.after, self.enter, self.exit
        )
    }
}

#[derive(Debug, Clone, Copy)]
pub struct TwcrWrite {
    pub cycle: u64,
    pub value: u8,
    pub twdr: u8,
    pub status: u8,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum I2cError {
    /// address not acknowledged
    AddrNack,
    /// data byte `index` not acknowledged
    DataNack(usize),
    /// the slave held SCL longer than the timeout (status it was stuck in)
    Stretched { status: u8, cycles: u64 },
    /// the CPU stopped (crash / sleep with interrupts off)
    CpuState(i32),
}

/// Timer1 held by the harness (see [`Avr::hold_clock`]).
struct Hold {
    /// simavr's position in the timer period when the hold began (`cycle - tov_base`): kept
    /// constant while held, so TCNT1 and its prescaler phase stand still
    k: u64,
    /// `cycles()` when the hold began
    since: u64,
    /// Timer1's own cycle timers (overflow, compare matches), taken off the schedule during
    /// the hold: (callback, cycles it had left)
    timers: Vec<(ffi::avr_cycle_timer_t, u64)>,
}

#[derive(Default)]
struct Inner {
    /// Cycles before the last MCU reset (simavr restarts `avr->cycle` at 0 on a reset).
    base: u64,
    /// Resets seen (watchdog).
    resets: u32,
    /// TCCR1B writes (the firmware's clock start): absolute cycle of the last one.
    timer1_start: Option<u64>,
    status_events: u64,
    /// The data byte on its way is NACKed by the slave (TWEA was 0): simavr's model reports
    /// every received data byte as 0x80 (ACK returned), so the status it sets is turned into
    /// 0x88 (NOT ACK returned), as the TWI reports it.
    nack_data: bool,
    pending_set: Option<(u8, u64, u32)>,
    pending_enter: Option<u64>,
    stretches: Vec<Stretch>,
    twcr_writes: VecDeque<TwcrWrite>,
    /// (vector, TWSR, entry cycle, registers at entry: [`Regs`])
    isr_stack: Vec<(u8, u8, u64, Regs)>,
    isr_runs: Vec<IsrRun>,
    /// interrupt runs that returned with a register or SREG flag changed
    clobbers: Vec<Clobber>,
    /// (cycle, port letter, new PORTx output value) from IOPORT_IRQ_PIN_ALL
    pin_changes: Vec<(u64, u8, u8)>,
    /// (cycle, timer '0'..'2', channel 0=A 1=B, value) from TIMER_IRQ_OUT_PWMx
    pwm_changes: Vec<(u64, u8, u8, u32)>,
}

/// Byte written to all of SRAM before the firmware runs.
pub const STACK_PAINT: u8 = 0x5A;

pub struct Avr {
    avr: *mut ffi::avr_t,
    inner: *mut Inner,
    ctx: *mut (*mut Inner, *mut ffi::avr_t),
    pub freq: u32,
    /// SCL frequency of the emulated master
    pub scl_hz: u32,
    /// give up when the slave holds SCL longer (default 35 ms, the SMBus clock-low timeout)
    pub stretch_timeout_cycles: u64,
    last_bus_event: u64,
    twi_in: *mut ffi::avr_irq_t,
    /// Timer1 held now (see [`Avr::hold_clock`])
    hold: Option<Hold>,
    /// cycles Timer1 was held since the firmware started it (finished holds)
    held: u64,
    profile: Option<std::collections::HashMap<(u32, bool), u64>>,
    /// call-site pc -> (calls, inclusive cycles), and the shadow stack of open calls
    calls: Option<CallProfile>,
}

/// Call-site pc -> (calls, inclusive cycles), and the shadow stack of open calls (site, start).
type CallProfile = (std::collections::HashMap<u32, (u64, u64)>, Vec<(u32, u64)>);

unsafe extern "C" fn wake_timer(
    _avr: *mut ffi::avr_t,
    _when: ffi::avr_cycle_count_t,
    _p: *mut c_void,
) -> ffi::avr_cycle_count_t {
    0
}

/// simavr's logger, silenced: its loader prints "Loaded N bytes" to stdout at every load.
unsafe extern "C" fn quiet_logger(
    _avr: *mut ffi::avr_t,
    _level: std::os::raw::c_int,
    _f: *const std::os::raw::c_char,
    _ap: *mut ffi::__va_list_tag,
) {
}

unsafe extern "C" fn no_sleep(_avr: *mut ffi::avr_t, _how_long: ffi::avr_cycle_count_t) {}

unsafe extern "C" fn on_twi_status(_irq: *mut ffi::avr_irq_t, value: u32, param: *mut c_void) {
    let (inner, avr) = &*(param as *const (*mut Inner, *mut ffi::avr_t));
    let inner = &mut **inner;
    let mut st = value as u8;
    if st == 0x80 && std::mem::take(&mut inner.nack_data) {
        st = 0x88;
        let twsr = (**avr).data.add(reg::TWSR as usize);
        *twsr = (*twsr & 0x07) | st;
    }
    // 0xF8 is "no state" and never comes with TWINT
    if st != 0xF8 {
        inner.status_events += 1;
        inner.pending_set = Some((st, inner.base + (**avr).cycle, (**avr).pc));
        inner.pending_enter = None;
    }
}

unsafe extern "C" fn on_twcr_write(avr: *mut ffi::avr_t, _addr: u16, v: u8, param: *mut c_void) {
    let inner = &mut *(param as *mut Inner);
    let data = (*avr).data;
    let w = TwcrWrite {
        cycle: inner.base + (*avr).cycle,
        value: v,
        twdr: *data.add(reg::TWDR as usize),
        status: *data.add(reg::TWSR as usize) & 0xF8,
    };
    if v & TWINT != 0 {
        if let Some((status, set, set_pc)) = inner.pending_set.take() {
            let isr_enter = inner.pending_enter.take();
            inner.stretches.push(Stretch {
                status,
                set,
                set_pc,
                isr_enter,
                release: w.cycle,
            });
        }
    }
    inner.twcr_writes.push_back(w);
}

unsafe extern "C" fn on_tccr1b_write(avr: *mut ffi::avr_t, addr: u16, v: u8, param: *mut c_void) {
    let inner = &mut *(param as *mut Inner);
    if v & 0x07 != 0 {
        inner.timer1_start = Some(inner.base + (*avr).cycle);
    }
    // simavr's timer keeps its own write handler (the io-write muxer calls both)
    let _ = addr;
}

unsafe extern "C" fn on_vector<const V: u8>(
    _irq: *mut ffi::avr_irq_t,
    value: u32,
    param: *mut c_void,
) {
    let (inner, avr) = &*(param as *const (*mut Inner, *mut ffi::avr_t));
    let inner = &mut **inner;
    let now = inner.base + (**avr).cycle;
    if value != 0 {
        let twsr = *(**avr).data.add(reg::TWSR as usize) & 0xF8;
        if V == TWI_VECTOR && inner.pending_set.is_some() && inner.pending_enter.is_none() {
            inner.pending_enter = Some(now);
        }
        inner.isr_stack.push((V, twsr, now, regs(*avr)));
    } else if let Some((vector, twsr, enter, before)) = inner.isr_stack.pop() {
        // RETI restores nothing but the PC and I: every register and flag is back by now
        let after = regs(*avr);
        if let Some(reg) = (0..33).find(|&i| before[i] != after[i]) {
            inner.clobbers.push(Clobber {
                vector,
                twsr,
                reg,
                before: before[reg],
                after: after[reg],
                enter,
                exit: now,
            });
        }
        // `now` is the start of RETI (cycles are added after an instruction): +4 for RETI
        inner.isr_runs.push(IsrRun {
            vector,
            twsr,
            enter,
            exit: now + 4,
        });
    }
}

unsafe extern "C" fn on_port<const P: u8>(
    _irq: *mut ffi::avr_irq_t,
    value: u32,
    param: *mut c_void,
) {
    let (inner, avr) = &*(param as *const (*mut Inner, *mut ffi::avr_t));
    (**inner)
        .pin_changes
        .push(((**inner).base + (**avr).cycle, P, value as u8));
}

unsafe extern "C" fn on_pwm<const T: u8, const C: u8>(
    _irq: *mut ffi::avr_irq_t,
    value: u32,
    param: *mut c_void,
) {
    let (inner, avr) = &*(param as *const (*mut Inner, *mut ffi::avr_t));
    (**inner)
        .pwm_changes
        .push(((**inner).base + (**avr).cycle, T, C, value));
}

impl Avr {
    /// Load `elf` into a fresh atmega328p at `freq` Hz (Vcc = AVcc = ARef = 5000 mV).
    pub fn new(elf: &Path, freq: u32) -> Avr {
        unsafe {
            ffi::avr_global_logger_set(Some(quiet_logger));
            let name = CString::new("atmega328p").unwrap();
            let avr = ffi::avr_make_mcu_by_name(name.as_ptr());
            assert!(!avr.is_null(), "simavr: no atmega328p core");
            assert_eq!(ffi::avr_init(avr), 0, "avr_init failed");
            (*avr).set_log(ffi::LOG_ERROR as _);
            // simavr's default sleep callback usleep()s to keep pace with the wall clock:
            // replace it so SLEEP costs no host time
            (*avr).sleep = Some(no_sleep);
            let path = CString::new(elf.to_str().unwrap()).unwrap();
            let mut fw: Box<ffi::elf_firmware_t> = Box::new(std::mem::zeroed());
            assert_eq!(
                ffi::elf_read_firmware(path.as_ptr(), &mut *fw),
                0,
                "cannot read ELF {}",
                elf.display()
            );
            ffi::avr_load_firmware(avr, &mut *fw);
            (*avr).frequency = freq;
            (*avr).vcc = 5000;
            (*avr).avcc = 5000;
            (*avr).aref = 5000;

            let inner = Box::into_raw(Box::new(Inner::default()));
            // leaked on purpose for the life of the simulator (callbacks hold it)
            let ctx_box = Box::into_raw(Box::new((inner, avr)));
            let ctx = ctx_box as *mut c_void;

            let twi = ioctl(b't', b'w', b'i', 0);
            let status = ffi::avr_io_getirq(avr, twi, ffi::TWI_IRQ_STATUS as i32);
            ffi::avr_irq_register_notify(status, Some(on_twi_status), ctx);
            let twi_in = ffi::avr_io_getirq(avr, twi, ffi::TWI_IRQ_INPUT as i32);
            ffi::avr_register_io_write(avr, reg::TWCR, Some(on_twcr_write), inner as *mut c_void);
            ffi::avr_register_io_write(
                avr,
                reg::TCCR1B,
                Some(on_tccr1b_write),
                inner as *mut c_void,
            );

            let hook = |v: u8, f: ffi::avr_irq_notify_t| {
                let irq = ffi::avr_get_interrupt_irq(avr, v);
                // irq[AVR_INT_IRQ_RUNNING]
                ffi::avr_irq_register_notify(irq.add(ffi::AVR_INT_IRQ_RUNNING as usize), f, ctx);
            };
            hook(TWI_VECTOR, Some(on_vector::<TWI_VECTOR>));
            hook(TIMER0_COMPA_VECTOR, Some(on_vector::<TIMER0_COMPA_VECTOR>));

            for (p, f) in [
                (b'B', on_port::<b'B'> as unsafe extern "C" fn(_, _, _)),
                (b'C', on_port::<b'C'>),
                (b'D', on_port::<b'D'>),
            ] {
                let irq = ffi::avr_io_getirq(
                    avr,
                    ioctl(b'i', b'o', b'g', p),
                    ffi::IOPORT_IRQ_PIN_ALL as i32,
                );
                ffi::avr_irq_register_notify(irq, Some(f), ctx);
            }
            let pwm: [(
                u8,
                u8,
                unsafe extern "C" fn(*mut ffi::avr_irq_t, u32, *mut c_void),
            ); 6] = [
                (b'0', 0, on_pwm::<b'0', 0>),
                (b'0', 1, on_pwm::<b'0', 1>),
                (b'1', 0, on_pwm::<b'1', 0>),
                (b'1', 1, on_pwm::<b'1', 1>),
                (b'2', 0, on_pwm::<b'2', 0>),
                (b'2', 1, on_pwm::<b'2', 1>),
            ];
            for (t, c, f) in pwm {
                let irq = ffi::avr_io_getirq(
                    avr,
                    ioctl(b't', b'm', b'r', t),
                    ffi::TIMER_IRQ_OUT_PWM0 as i32 + c as i32,
                );
                ffi::avr_irq_register_notify(irq, Some(f), ctx);
            }

            // Fill SRAM with a pattern, to find the stack's low-water mark later.
            for a in 0x100..=0x8FF {
                *(*avr).data.add(a) = STACK_PAINT;
            }
            // SDA idles high (the bus pull-up); the firmware samples it at STOP / Sr.
            ffi::avr_raise_irq(ffi::avr_io_getirq(avr, ioctl(b'i', b'o', b'g', b'C'), 4), 1);

            Avr {
                avr,
                inner,
                ctx: ctx_box,
                freq,
                scl_hz: 100_000,
                stretch_timeout_cycles: freq as u64 * 35 / 1000,
                last_bus_event: 0,
                twi_in,
                hold: None,
                held: 0,
                profile: None,
                calls: None,
            }
        }
    }

    /// Drive SDA (PC4) as the bus would: low during a repeated START's address bits.
    pub fn set_sda(&mut self, high: bool) {
        self.drive_pin('C', 4, high);
    }

    /// The lowest SRAM address the stack reached (everything below it still holds the paint
    /// put there at load time, as far as up from `bss_end`).
    pub fn stack_low_water(&self, bss_end: u16) -> u16 {
        let mut a = bss_end;
        while a < 0x8FF && self.peek(a) == STACK_PAINT {
            a += 1;
        }
        a
    }

    fn inner(&mut self) -> &mut Inner {
        unsafe { &mut *self.inner }
    }

    /// Cycles since power-on, across MCU resets.
    pub fn cycles(&self) -> u64 {
        unsafe { (*self.inner).base + (*self.avr).cycle }
    }
    /// The program counter (byte address).
    pub fn pc(&self) -> u32 {
        unsafe { (*self.avr).pc }
    }
    /// MCU resets seen since power-on (watchdog resets).
    pub fn resets(&self) -> u32 {
        unsafe { (*self.inner).resets }
    }
    /// When the firmware started Timer1 (its millisecond clock) last, if it did.
    pub fn timer1_start(&self) -> Option<u64> {
        unsafe { (*self.inner).timer1_start }
    }
    /// Cycles Timer1 has been held (see [`Avr::hold_clock`]) since the firmware started it,
    /// the running hold included: Timer1 has counted `cycles() - timer1_start() - held()`.
    pub fn held(&self) -> u64 {
        self.held + self.hold.as_ref().map_or(0, |h| self.cycles() - h.since)
    }

    /// Timer1's state in simavr (the read handler of TCNT1L carries it).
    fn timer1(&self) -> *mut ffi::avr_timer_t {
        unsafe {
            let io = &(*self.avr).io[(reg::TCNT1L - 0x20) as usize];
            let p = io.r.param as *mut ffi::avr_timer_t;
            assert!(
                !p.is_null()
                    && (*p).name == b'1' as core::ffi::c_char
                    && (*p).r_tcnt == reg::TCNT1L,
                "simavr: Timer1 not found"
            );
            p
        }
    }

    /// Holds Timer1 (the firmware's millisecond clock): from now until
    /// [`Avr::release_clock`] TCNT1 and its prescaler phase stand still, while the CPU, the
    /// TWI and the other timers run on. For the script runner: the host model's bus
    /// transactions take no time, so the firmware's clock must not advance during one.
    ///
    /// simavr cannot do this through TCCR1B: with the clock-select bits at 0 its TCNT1 reads 0
    /// (not the count it stopped at), and restarting the clock restarts the count at 0. So the
    /// hold keeps simavr's own time base of Timer1 (`tov_base`) in step with the cycle counter
    /// after every instruction, and takes Timer1's overflow and compare timers off the
    /// schedule until the release (they come back with the cycles they had left). No-op while
    /// Timer1 does not run or is already held.
    pub fn hold_clock(&mut self) {
        if self.hold.is_some() {
            return;
        }
        let p = self.timer1();
        unsafe {
            if (*p).tov_cycles == 0 {
                return;
            }
            let avr = self.avr;
            let now = (*avr).cycle;
            let mut timers = Vec::new();
            let mut slot = (*avr).cycle_timers.timer;
            while !slot.is_null() {
                if (*slot).param == p as *mut c_void {
                    timers.push(((*slot).timer, (*slot).when.saturating_sub(now)));
                }
                slot = (*slot).next;
            }
            for &(f, _) in &timers {
                ffi::avr_cycle_timer_cancel(avr, f, p as *mut c_void);
            }
            self.hold = Some(Hold {
                k: now - (*p).tov_base,
                since: self.cycles(),
                timers,
            });
        }
    }

    /// Ends [`Avr::hold_clock`]: Timer1 counts on from where it stood, as if the hold's
    /// cycles had not happened.
    pub fn release_clock(&mut self) {
        let Some(h) = self.hold.take() else { return };
        let p = self.timer1();
        unsafe {
            let now = (*self.avr).cycle;
            (*p).tov_base = now - h.k;
            for (f, left) in h.timers {
                ffi::avr_cycle_timer_register(self.avr, left, f, p as *mut c_void);
            }
        }
        self.held += self.cycles() - h.since;
    }

    /// True while [`Avr::hold_clock`] holds Timer1.
    pub fn clock_held(&self) -> bool {
        self.hold.is_some()
    }

    /// TCNT1 read through simavr's IO path, as the firmware reads it (like a firmware read, it
    /// also latches TCNT1H).
    pub fn read_tcnt1(&mut self) -> u16 {
        unsafe {
            let io = (*self.avr).io[(reg::TCNT1L - 0x20) as usize];
            let lo = (io.r.c.expect("TCNT1L read handler"))(self.avr, reg::TCNT1L, io.r.param);
            lo as u16 | (self.peek(reg::TCNT1H) as u16) << 8
        }
    }

    pub fn state(&self) -> i32 {
        unsafe { (*self.avr).state }
    }
    pub fn us_to_cycles(&self, us: u64) -> u64 {
        us * self.freq as u64 / 1_000_000
    }
    pub fn millis(&self) -> f64 {
        self.cycles() as f64 * 1000.0 / self.freq as f64
    }

    /// Starts (or restarts) a cycle profile by program counter: every instruction the
    /// simulator runs from now on adds its cycles to `(pc, in an interrupt handler)`.
    pub fn profile_start(&mut self) {
        self.profile = Some(std::collections::HashMap::new());
        self.calls = Some(Default::default());
    }

    /// Calls since [`Avr::profile_start`]: call-site pc -> (number of calls, cycles from the
    /// call to its return, inclusive).
    pub fn calls_take(&mut self) -> std::collections::HashMap<u32, (u64, u64)> {
        self.calls.take().map(|c| c.0).unwrap_or_default()
    }

    /// Puts a stand-in for Optiboot's hand-over in the boot section (0x7E00, where Optiboot
    /// lives on a Nano) and starts there, now and after every reset: it reads MCUSR into r2,
    /// clears MCUSR and jumps to the application (`in r2, MCUSR; ldi r24, 0; out MCUSR, r24;
    /// jmp 0`), as the Optiboot that Arduino ships does when it starts the application (it
    /// reads MCUSR, clears it and passes the value in r2; newer Optiboot versions leave most of
    /// MCUSR set and pass the same value). So a test sees what the firmware sees on a Nano
    /// flashed over USB: MCUSR 0 and the reset flags in r2.
    pub fn boot_through_optiboot(&mut self) {
        const AT: u32 = 0x7E00;
        const STUB: [u16; 5] = [0xB624, 0xE080, 0xBF84, 0x940C, 0x0000];
        unsafe {
            let f = (*self.avr).flash;
            for (i, w) in STUB.iter().enumerate() {
                let [lo, hi] = w.to_le_bytes();
                *f.add(AT as usize + 2 * i) = lo;
                *f.add(AT as usize + 2 * i + 1) = hi;
            }
            (*self.avr).reset_pc = AT;
            (*self.avr).pc = AT;
        }
    }

    fn flash_word(&self, byte_addr: u32) -> u16 {
        unsafe {
            let f = (*self.avr).flash;
            u16::from_le_bytes([*f.add(byte_addr as usize), *f.add(byte_addr as usize + 1)])
        }
    }

    /// The profile since [`Avr::profile_start`] (and stops it).
    pub fn profile_take(&mut self) -> std::collections::HashMap<(u32, bool), u64> {
        self.profile.take().unwrap_or_default()
    }

    fn step(&mut self) -> Result<(), I2cError> {
        let before = unsafe { (*self.avr).cycle };
        let prof_key = if self.profile.is_some() {
            Some((self.pc(), !self.inner().isr_stack.is_empty()))
        } else {
            None
        };
        let site = self.calls.is_some().then(|| {
            let pc = self.pc();
            (pc, self.flash_word(pc), unsafe {
                (*self.inner).base + before
            })
        });
        if let (Some((pc, op, abs)), Some(c)) = (site, self.calls.as_mut()) {
            let is_call = op & 0xFE0E == 0x940E || op & 0xF000 == 0xD000 || op == 0x9509;
            if is_call {
                c.1.push((pc, abs));
            } else if op == 0x9508 {
                if let Some((site, t0)) = c.1.pop() {
                    let e = c.0.entry(site).or_default();
                    e.0 += 1;
                    e.1 += abs + 4 - t0;
                }
            }
        }
        let st = unsafe { ffi::avr_run(self.avr) };
        let after = unsafe { (*self.avr).cycle };
        if after < before {
            // simavr reset the MCU (watchdog) and restarted its cycle counter at 0
            let inner = self.inner();
            inner.base += before;
            inner.resets += 1;
            inner.timer1_start = None;
            inner.pending_set = None;
            inner.pending_enter = None;
            inner.isr_stack.clear();
            // the reset stopped Timer1 and cleared its timers: nothing is held any more
            self.hold = None;
            self.held = 0;
            unsafe {
                ffi::avr_raise_irq(
                    ffi::avr_io_getirq(self.avr, ioctl(b'i', b'o', b'g', b'C'), 4),
                    1,
                )
            };
        }
        if let Some(h) = &self.hold {
            // Timer1 held: its time base moves with the cycle counter
            let p = self.timer1();
            unsafe { (*p).tov_base = after - h.k };
        }
        if let (Some(key), Some(p)) = (prof_key, self.profile.as_mut()) {
            *p.entry(key).or_default() += after.saturating_sub(before);
        }
        if st == ffi::cpu_Done as i32 || st == ffi::cpu_Crashed as i32 {
            return Err(I2cError::CpuState(st));
        }
        Ok(())
    }

    /// Run until the cycle counter reaches `target`.
    pub fn run_until(&mut self, target: u64) -> Result<(), I2cError> {
        let now = self.cycles();
        if target > now {
            // a sleeping CPU jumps straight to the next cycle timer: put one at `target`
            // so that the harness gets control back on time
            unsafe {
                ffi::avr_cycle_timer_register(
                    self.avr,
                    target - now,
                    Some(wake_timer),
                    std::ptr::null_mut(),
                )
            };
        }
        while self.cycles() < target {
            self.step()?;
        }
        Ok(())
    }
    /// Runs until no interrupt handler is executing (at most `limit` cycles), so that the
    /// interrupts a bus transaction caused, such as the slave's 0xC0 after the master's final
    /// NACK, have completed and are in [`Avr::take_isr_runs`].
    pub fn finish_isrs(&mut self, limit: u64) -> Result<(), I2cError> {
        let end = self.cycles() + limit;
        while !self.inner().isr_stack.is_empty() && self.cycles() < end {
            self.step()?;
        }
        Ok(())
    }
    pub fn run_cycles(&mut self, n: u64) -> Result<(), I2cError> {
        let t = self.cycles() + n;
        self.run_until(t)
    }
    pub fn run_us(&mut self, us: u64) -> Result<(), I2cError> {
        let n = self.us_to_cycles(us);
        self.run_cycles(n)
    }
    pub fn run_ms(&mut self, ms: u64) -> Result<(), I2cError> {
        self.run_us(ms * 1000)
    }

    // ---- registers, pins, analog ------------------------------------------------------------

    /// Any data-space byte (I/O registers at their data address, see [`reg`]; SRAM 0x100..).
    pub fn peek(&self, addr: u16) -> u8 {
        unsafe { *(*self.avr).data.add(addr as usize) }
    }
    pub fn peek16(&self, addr_lo: u16) -> u16 {
        self.peek(addr_lo) as u16 | (self.peek(addr_lo + 1) as u16) << 8
    }
    /// Output latch of port 'B' / 'C' / 'D'.
    pub fn port(&self, p: char) -> u8 {
        self.peek(match p {
            'B' => reg::PORTB,
            'C' => reg::PORTC,
            _ => reg::PORTD,
        })
    }
    pub fn ddr(&self, p: char) -> u8 {
        self.peek(match p {
            'B' => reg::DDRB,
            'C' => reg::DDRC,
            _ => reg::DDRD,
        })
    }
    /// Drive an input pin from outside (IOPORT_IRQ_PINn).
    pub fn drive_pin(&mut self, p: char, bit: u8, high: bool) {
        unsafe {
            let irq = ffi::avr_io_getirq(self.avr, ioctl(b'i', b'o', b'g', p as u8), bit as i32);
            ffi::avr_raise_irq(irq, high as u32);
        }
    }
    /// Put `mv` millivolts on ADC channel `ch` (sampled at the next conversion).
    pub fn set_adc_mv(&mut self, ch: u8, mv: u32) {
        unsafe {
            let irq = ffi::avr_io_getirq(
                self.avr,
                ioctl(b'a', b'd', b'c', b'0'),
                ffi::ADC_IRQ_ADC0 as i32 + ch as i32,
            );
            ffi::avr_raise_irq(irq, mv);
        }
    }
    /// (cycle, port, value) for every change of a port's output pins since the last call.
    pub fn take_pin_changes(&mut self) -> Vec<(u64, u8, u8)> {
        std::mem::take(&mut self.inner().pin_changes)
    }
    /// (cycle, timer, channel, value) for every OCRnx update seen by the PWM IRQs.
    pub fn take_pwm_changes(&mut self) -> Vec<(u64, u8, u8, u32)> {
        std::mem::take(&mut self.inner().pwm_changes)
    }

    // ---- measurements ------------------------------------------------------------------------

    pub fn take_stretches(&mut self) -> Vec<Stretch> {
        std::mem::take(&mut self.inner().stretches)
    }
    pub fn take_isr_runs(&mut self) -> Vec<IsrRun> {
        std::mem::take(&mut self.inner().isr_runs)
    }
    /// Interrupt runs since the last call that returned with a register or SREG flag changed
    /// (a handler that does not save what it uses). [`crate::Hull`] checks it when dropped.
    pub fn take_clobbers(&mut self) -> Vec<Clobber> {
        std::mem::take(&mut self.inner().clobbers)
    }

    // ---- I2C master --------------------------------------------------------------------------

    fn byte_cycles(&self) -> u64 {
        9 * self.freq as u64 / self.scl_hz as u64
    }

    fn send(&mut self, msg: u32, addr: u8, data: u8) {
        unsafe {
            let v = ffi::avr_twi_irq_msg(msg as u8, addr, data);
            ffi::avr_raise_irq(self.twi_in, v);
        }
    }

    /// Wait for the firmware to release SCL (TWCR write with TWINT=1) after `from`.
    fn wait_release(&mut self) -> Result<TwcrWrite, I2cError> {
        let start = self.cycles();
        loop {
            while let Some(w) = self.inner().twcr_writes.pop_front() {
                if w.value & TWINT != 0 {
                    self.last_bus_event = w.cycle;
                    return Ok(w);
                }
            }
            if self.cycles() - start > self.stretch_timeout_cycles {
                let status = self.peek(reg::TWSR) & 0xF8;
                return Err(I2cError::Stretched {
                    status,
                    cycles: self.cycles() - start,
                });
            }
            self.step()?;
        }
    }

    /// Schedule the next bus event one byte time after the release at `rel`.
    fn wait_byte_time(&mut self, rel: u64) -> Result<(), I2cError> {
        // simavr adds 9*16 cycles itself between our message and TWINT
        let t = rel + self.byte_cycles().saturating_sub(144);
        self.run_until(t)
    }

    /// START + address. ACK = the model raised a status (0x60 / 0xA8) for our address.
    /// Returns the release and the TWEA the slave left set (= its ACK for the next byte).
    fn start(&mut self, addr: u8, read: bool) -> Result<TwcrWrite, I2cError> {
        // START (or Sr) + 9 clocks for the address byte, measured from the last bus event;
        // simavr adds its own 144 cycles between our message and TWINT.
        let t =
            self.last_bus_event + (10 * self.freq as u64 / self.scl_hz as u64).saturating_sub(144);
        self.run_until(t)?;
        // The address's fourth bit (1 for 0x08): SDA is high again after a repeated START.
        self.set_sda(true);
        self.inner().twcr_writes.clear();
        // A bare START first resets simavr's TWI state: otherwise a slave that was addressed
        // before takes the WRITE flag of START|ADDR|WRITE as a data byte (model quirk).
        self.send(ffi::TWI_COND_START, 0, 0);
        let before = self.inner().status_events;
        let flags =
            ffi::TWI_COND_START | ffi::TWI_COND_ADDR | if read { 0 } else { ffi::TWI_COND_WRITE };
        self.send(flags, addr, addr << 1 | read as u8);
        let deadline = self.cycles() + 144 + self.byte_cycles() + 64;
        while self.inner().status_events == before {
            if self.cycles() > deadline {
                self.last_bus_event = self.cycles();
                return Err(I2cError::AddrNack);
            }
            self.step()?;
        }
        self.wait_release()
    }

    /// Write phase without the final STOP; returns the last release time.
    /// On a data NACK the error is returned after the STOP was sent.
    fn write_bytes(&mut self, addr: u8, data: &[u8]) -> Result<u64, I2cError> {
        let w = self.start(addr, false)?;
        let mut rel = w.cycle;
        let mut ack = w.value & TWEA != 0;
        for (i, &b) in data.iter().enumerate() {
            self.wait_byte_time(rel)?;
            // A TWCR write after the release (TWINT written 0) that changed TWEA during the
            // byte: the slave ACKs with the TWEA in force when the byte ends.
            while let Some(w) = self.inner().twcr_writes.front().copied() {
                if w.value & TWINT != 0 {
                    break;
                }
                ack = w.value & TWEA != 0;
                self.inner().twcr_writes.pop_front();
            }
            self.inner().nack_data = !ack;
            self.send(ffi::TWI_COND_WRITE, addr, b);
            let w = self.wait_release()?;
            rel = w.cycle;
            if !ack {
                // the slave had TWEA=0 when byte i arrived: it NACKed it
                self.stop_after_write(rel, false)?;
                return Err(I2cError::DataNack(i));
            }
            ack = w.value & TWEA != 0;
        }
        Ok(rel)
    }

    /// STOP (or repeated START: the slave sees the same 0xA0) after a write phase.
    fn stop_after_write(&mut self, rel: u64, repeated: bool) -> Result<(), I2cError> {
        // ~1 SCL period for the STOP setup
        let t = rel
            + (self.freq as u64 / self.scl_hz as u64)
                .saturating_sub(144)
                .max(1);
        self.run_until(t)?;
        // A repeated START to 0x08 leaves SDA low for the address's first bits (0, 0, 0: at
        // least three bit times after the SCL release, which the firmware may sample in that
        // time); a STOP leaves the bus idle (SDA high). The model sees both as STOP (status
        // 0xA0, as the hardware). After a repeated START, `start` lets SDA go high just before
        // the address.
        self.set_sda(!repeated);
        self.send(ffi::TWI_COND_STOP, 0, 0);
        let r = self.wait_release();
        if r.is_err() {
            self.set_sda(true);
        }
        r?;
        Ok(())
    }

    /// START, SLA+W, `data`, and then the master stops clocking: no STOP, the bus is left
    /// as it is (a master that crashed half-way through a transaction).
    pub fn i2c_write_abandon(&mut self, addr: u8, data: &[u8]) -> Result<(), I2cError> {
        self.write_bytes(addr, data).map(|_| ())
    }

    /// Read phase: START + SLA+R, `n` bytes, master NACKs the last. No STOP is sent to the
    /// model afterwards: on real hardware a slave transmitter ends at 0xC0 and sees no 0xA0.
    fn read_bytes(&mut self, addr: u8, n: usize) -> Result<Vec<u8>, I2cError> {
        let mut out = Vec::with_capacity(n);
        let w = self.start(addr, true)?;
        if n == 0 {
            return Ok(out);
        }
        out.push(w.twdr);
        let mut rel = w.cycle;
        for i in 1..=n {
            self.wait_byte_time(rel)?;
            let last = i == n;
            // master ACKs byte i-1 unless it is the last one
            self.send(
                ffi::TWI_COND_READ | if last { 0 } else { ffi::TWI_COND_ACK },
                addr,
                0,
            );
            let w = self.wait_release()?;
            rel = w.cycle;
            if !last {
                out.push(w.twdr);
            }
        }
        // bus free time before anything else
        let t = rel + self.freq as u64 / self.scl_hz as u64;
        self.run_until(t)?;
        self.last_bus_event = t;
        Ok(out)
    }

    /// START, SLA+W, bytes, STOP.
    pub fn i2c_write(&mut self, addr: u8, data: &[u8]) -> Result<(), I2cError> {
        let rel = self.write_bytes(addr, data)?;
        self.stop_after_write(rel, false)
    }
    /// START, SLA+R, n bytes (last NACKed), STOP.
    pub fn i2c_read(&mut self, addr: u8, n: usize) -> Result<Vec<u8>, I2cError> {
        self.read_bytes(addr, n)
    }
    /// START, SLA+W, bytes, repeated START, SLA+R, n bytes, STOP (SMBus block read style).
    pub fn i2c_write_read(&mut self, addr: u8, data: &[u8], n: usize) -> Result<Vec<u8>, I2cError> {
        let rel = self.write_bytes(addr, data)?;
        self.stop_after_write(rel, true)?;
        self.read_bytes(addr, n)
    }
}

impl Drop for Avr {
    fn drop(&mut self) {
        unsafe {
            ffi::avr_terminate(self.avr);
            drop(Box::from_raw(self.ctx));
            drop(Box::from_raw(self.inner));
        }
    }
}
