//! The hull controller on an Arduino Nano: protocol v1 at I2C address 0x08 (and the
//! extensions too with `--features ext`).
//!
//! Wiring: see the crate's README (motors on D3/D5/D6/D11 with direction pins D2/D4/D7/D12,
//! laser D8, IR D9, cannon D10, lights A1/A2, relay A3, battery divider on A0, I2C on A4/A5).
//!
//! Run: `cargo build --release` (nightly, pinned by `rust-toolchain.toml`), then flash
//! `target/avr-none/release/hull.elf` with avrdude, or run it in simavr with the harness in
//! `../simavr-harness`.
//!
//! Structure: the TWI interrupt ([`on_twi`]) moves bytes between the bus and the core's
//! `Target`; the main loop takes whole frames, runs the `Controller`, and installs a rendered
//! snapshot of every response while the bus is idle. The main loop's critical sections are a
//! few dozen cycles each: the snapshot is staged into the target's second buffer in parts of at
//! most 2 bytes and switched in with one flip.
#![no_std]
#![no_main]
#![feature(asm_experimental_arch)]
#![feature(optimize_attribute)]
#![feature(abi_avr_interrupt)]

use hull_atmega328p::board::{self, Board};
use hull_atmega328p::clock::Clock;
use hull_atmega328p::shared::IsrCell;
use hull_atmega328p::twi::{self, Event};
use hull_controller::config::{ConstConfig, Fixed};
use hull_controller::hw::ResetCause;
use hull_controller::target::lowlevel::FrontEnd;
#[cfg(feature = "ext")]
use hull_controller::target::EXT_LEN;
use hull_controller::target::{Direction, RawFrame, ReadNotes, Responses, Target, SNAPSHOT};
use hull_controller::{Config, Controller, Instant};

const CONFIG: Config = Config::DEFAULT;

/// [`CONFIG`] as a type: the controller reads it as a constant (`Controller::fixed`), so its
/// thresholds and intervals fold into the code and take no RAM.
struct Board328;

impl ConstConfig for Board328 {
    const CONFIG: Config = CONFIG;
}

/// The bus side, shared with the TWI interrupt. Built at compile time (no constructor code);
/// `start_bus` installs the first snapshot.
static TARGET: IsrCell<Bus> = IsrCell::new(Bus {
    target: Target::new(CONFIG.address, Responses::ZERO),
});
/// The controller, main loop only (a static so that `avr-size` counts it). Built at compile
/// time (`CONFIG` checked by the compiler; in the v1 build its bytes are all zero, so it sits
/// in `.bss`): no constructor code. The reset cause is read at run time and reported with
/// `Controller::set_reset_cause`.
static CONTROLLER: IsrCell<Controller<Fixed<Board328>>> =
    IsrCell::new(match Controller::fixed(ResetCause::PowerOn) {
        Ok(c) => c,
        Err(_) => panic!("CONFIG is invalid"),
    });

/// The core's target. The board's one bit of bus state, "speculative", is the TWI driver's
/// [`twi::read_ready`] flag: the target is in a read that the bus has not started yet. The ISR
/// opens one speculatively after every transaction, so that the first byte of the next read is
/// ready before its address arrives (the TWI needs it before it releases SCL). Such a read is
/// no open transaction for the I2C-timeout watch, and a snapshot may be installed.
struct Bus {
    target: Target,
}

impl Bus {
    /// Opens the speculative read and prepares its first byte. One copy, called (flash): the
    /// interrupt body that uses it (the driver's `extern "C"` one) has every call-clobbered
    /// register saved anyway.
    #[inline(never)]
    fn speculate(&mut self) {
        self.target.start(Direction::Read);
        // The E-stop fast path: every write closes here (STOP, or the repeated START of a
        // combined transaction), so `FF 00` cuts the motors now, not when the main loop next
        // takes its frames (up to a pass, ~1.25 ms, later). The frame is queued as usual.
        if self.target.take_estop() {
            board::estop_motors();
        }
        twi::set_read_ready(true);
        // The read was just opened: its first byte, inline.
        twi::set_tx(self.target.peek_first());
    }
}

/// The TWI handler: SCL is already released (see `twi`).
#[inline(always)]
fn on_twi(ev: Event) {
    // SAFETY: this is the one handler using TARGET.
    let bus = unsafe { TARGET.isr() };
    let t = &mut bus.target;
    match ev {
        Event::StartWrite => {
            twi::set_read_ready(false);
            t.start(Direction::Write);
        }
        Event::StartWriteReady => {
            // The speculative read is open and has served nothing (that is what the ready flag
            // says; the driver has cleared it): the target turns it into the write in a few
            // stores, no call. It returns false only if that were not so; the write is then
            // not received.
            let _ = t.start_write_unserved();
        }
        Event::Received(b) => {
            t.write(b);
            // The queue full: the next byte refused on the bus (an E-stop never is), so the
            // master's write fails and it can retry. Nothing acknowledged is lost.
            if !t.acks_next() {
                twi::nack_next();
            }
        }
        Event::StartRead => {
            // Own address + R with no read ready: does not happen (every transaction ends in
            // an interrupt that opens the next read; 0xB0 needs a master role this slave never
            // has). Should it, the byte the TWI just sent is stale, and the read is opened now,
            // as a speculative one is (which also applies the E-stop of a write it closes): the
            // master then gets the whole response after that byte.
            bus.speculate();
        }
        Event::Sent => {
            // 0xB8, or the address of the speculative read (its start is done already). `tx` is
            // the byte being sent, the last `peek_read`: no second lookup, and no call.
            twi::set_read_ready(false);
            // The byte being sent matters only to the PEC (`ext`).
            let sent = if cfg!(feature = "ext") { twi::tx() } else { 0 };
            twi::set_tx(t.advance_read_sent(sent));
        }
        // Repeated START: the target closes the write and opens the read, as one combined
        // transaction (its PEC covers the write).
        Event::Stop { repeated: true } => bus.speculate(),
        Event::ReadDone => {
            // At a read's end the next (speculative) read is the same query's, and no write
            // closes, so there is no E-stop to apply.
            if let Some(first) = t.reopen_read() {
                twi::set_read_ready(true);
                twi::set_tx(first);
            } else {
                // A NACK with no read open (the TWI and the target disagree; it does not
                // happen): the transaction is dropped, as after an I2C timeout. With no read
                // ready, the next own address + R or + W opens its transaction afresh.
                t.abandon();
                twi::set_read_ready(false);
            }
        }
        Event::Stop { repeated: false } | Event::BusError | Event::Nacked(_) => {
            match ev {
                // The refused byte: the target counts the refusal and forgets the write. The
                // TWI sees no STOP after it, so the next read is opened here, as after a STOP.
                Event::Nacked(_) => t.refused(),
                Event::BusError => t.abandon(),
                _ => t.stop(),
            }
            bus.speculate();
        }
        Event::Other(_) => {}
    }
}

hull_atmega328p::twi_slave_interrupt!(on_twi);

/// Main-loop passes started (wrapping). The emulation harness waits on it; one byte of RAM.
#[no_mangle]
static mut LOOP_PASSES: u8 = 0;

/// TEST ONLY (`stall-test`): the frame that stalls the main loop.
#[cfg(feature = "stall-test")]
const STALL_FRAME: [u8; 2] = [0xFE, 0x57];

/// The next frame from the target; the queue empty, every E-stop the interrupt applied has
/// reached the controller and the motors are released. Not inlined: the frame comes back in
/// registers, so the critical section holds no stores into the main loop's large stack frame
/// (an SCL stretch waits behind it).
#[inline(never)]
fn next_frame() -> Option<RawFrame> {
    TARGET.with(|bus| {
        let f = bus.target.take_frame();
        if f.is_none() {
            board::release_motors();
        }
        f
    })
}

/// The snapshot as its bytes: its flat image (`Responses::to_bytes`) without a copy.
fn bytes(r: &Responses) -> &[u8; SNAPSHOT] {
    // SAFETY: `Responses` is `repr(C)` of bytes and byte arrays, with no padding, and its memory
    // is its flat image (the core asserts its size, alignment 1 and every field's offset).
    unsafe { &*core::ptr::from_ref(r).cast::<[u8; SNAPSHOT]>() }
}

/// Copies `r` into the target's staging snapshot (`Target::staging`) 2 bytes per critical
/// section, reads going on from the current snapshot between them. The staging snapshot's place
/// in `TARGET` is taken once (only the main loop's flip moves it), so each critical section is
/// the two stores alone, shorter than the others.
/// With `ext`, the extension slot's bytes past its length are not copied (no read serves them).
#[inline(never)]
fn stage(r: &Responses) {
    let src = bytes(r);
    // The staging snapshot's offset in `Bus`.
    let off = TARGET.with(|bus| {
        let base = core::ptr::from_mut(&mut *bus) as usize;
        (bus.target.staging().as_mut_ptr() as usize).wrapping_sub(base)
    });
    // Two bytes per part, loaded before the critical section and stored in it, up to the
    // snapshot's last byte (with `ext`, the extension length), which is stored with the seal;
    // with `ext`, only up to the end of the extension response (no read serves the slot's other
    // bytes). Every part's bytes are below `SNAPSHOT` (at most 18 parts of 37 bytes, 35 of 70
    // with `ext`); 8-bit counts, the snapshot being shorter than 256 bytes.
    #[cfg(feature = "ext")]
    let parts = (SNAPSHOT - EXT_LEN) as u8 / 2 + r.ext_len.min(EXT_LEN as u8) / 2;
    #[cfg(not(feature = "ext"))]
    let parts = (SNAPSHOT - 1) as u8 / 2;
    let mut from = src.as_ptr();
    let mut to = off;
    let stop = off + 2 * parts as usize;
    while to != stop {
        // SAFETY: the part's bytes are below `SNAPSHOT` (above), in `src`.
        let (a, b) = unsafe { (from.read(), from.add(1).read()) };
        TARGET.with(|bus| {
            // SAFETY: `off` is the staging snapshot's offset in `bus` (taken above; the flip
            // has not run since) and the part's bytes are below `SNAPSHOT`: both stores are to
            // its bytes.
            unsafe {
                let dst = core::ptr::from_mut(bus).cast::<u8>().add(to);
                dst.write(a);
                dst.add(1).write(b);
            }
        });
        // SAFETY: at most one past the end of `src`.
        from = unsafe { from.add(2) };
        to += 2;
    }
    let last = src[SNAPSHOT - 1];
    // The last byte, and the target's own bytes of the staged snapshot, so that the flip need
    // not fill them in.
    TARGET.with(|bus| {
        if let Some(d) = bus.target.staging().last_mut() {
            *d = last;
        }
        bus.target.seal()
    });
}

/// Installs the first snapshot (as every later one), then opens the speculative read and
/// starts the TWI.
#[inline(never)]
fn start_bus(ctl: &mut Controller<Fixed<Board328>>) {
    publish(ctl);
    TARGET.with(|bus| {
        bus.speculate();
        twi::init(CONFIG.address);
    });
}

#[avr_device::entry]
// Optimised for size as `opt-level = "z"` would, main only: "z" for the whole build costs the
// interrupt ~50 cycles and the SCL stretch its budget; here 32 B less flash, stretch unchanged.
#[optimize(size)]
fn main() -> ! {
    let cause = board::reset_cause_and_watchdog();
    let mut board = Board::new();
    let mut clock = Clock::start();
    let ctl = CONTROLLER.with(|c| c as *mut Controller<Fixed<Board328>>);
    // SAFETY: only the main loop uses CONTROLLER, through this one reference.
    let ctl = unsafe { &mut *ctl };
    ctl.set_reset_cause(cause);
    ctl.apply(&mut board);
    start_bus(ctl);

    // SAFETY: everything the interrupt uses is initialised.
    unsafe { avr_device::interrupt::enable() };

    let mut dirty = false;
    let mut last_tick = Instant::from_millis(u32::MAX);
    // The tick due was put off for the publish of a write handled in the last round.
    let mut deferred = false;
    // The tick just ran: this round takes the frames that arrived meanwhile, then publishes.
    let mut ticked = false;
    loop {
        // A pass is one round, or a tick's round and the round after it that publishes.
        if !ticked {
            // SAFETY: a byte only the main loop writes.
            unsafe {
                let p = core::ptr::addr_of_mut!(LOOP_PASSES);
                p.write_volatile(p.read_volatile().wrapping_add(1));
            }
        }
        let now = clock.now();
        let notes = TARGET.with(|bus| bus.target.take_notes());
        if notes != ReadNotes::default() {
            ctl.notes(notes);
            dirty = true;
        }
        // The queue empty, every E-stop the interrupt applied has reached the controller.
        let mut frames = false;
        while let Some(frame) = next_frame() {
            #[cfg(feature = "stall-test")]
            if frame.kept() == STALL_FRAME {
                loop {}
            }
            #[cfg(feature = "stall-test")]
            if let [0xFE, ms @ 1..=100] = *frame.kept() {
                // Busy for `ms` ms, interrupts on: the TWI goes on filling the queue.
                let until = now.millis().wrapping_add(ms as u32);
                while (clock.now().millis().wrapping_sub(until) as i32) < 0 {}
                continue;
            }
            ctl.handle(now, &frame, &mut board);
            frames = true;
        }
        dirty |= frames;
        // The periodic work once per millisecond, as the host model's clock ticks. After it,
        // the loop goes round again before it publishes, so that a write that arrived during
        // the tick (the motor tick and the battery check are the longest work) is in the
        // publish. A round that handled a write publishes it before the tick, which waits for
        // the next round (once: a stream of writes does not hold it off), so that a write does
        // not wait for a tick and then a publish.
        if !ticked && now != last_tick {
            if frames && !deferred {
                deferred = true;
            } else {
                deferred = false;
                ctl.tick(now, &mut board);
                last_tick = now;
                dirty = true;
                ticked = true;
                continue;
            }
        }
        ticked = false;
        let open = TARGET.with(|bus| {
            if twi::read_ready() {
                None
            } else {
                bus.target.open_transaction()
            }
        });
        if ctl.watch_bus(now, open) {
            TARGET.with(|bus| {
                bus.target.abandon();
                twi::reinit(CONFIG.address);
                bus.speculate();
            });
            dirty = true;
        }
        if !dirty {
            continue;
        }
        dirty = publish(ctl);
    }
}

/// Renders the responses and installs them; returns whether the install is still owed (the
/// bus was busy). Every pass that ticked or changed something renders and installs, without
/// comparing with the last snapshot (a compare and a kept copy cost more flash than staging an
/// unchanged one). Not inlined: the new snapshot lives in this function's stack frame, not the
/// main loop's.
#[inline(never)]
fn publish(ctl: &mut Controller<Fixed<Board328>>) -> bool {
    let r = ctl.render();
    // Staged into the target's other snapshot a part (≤ 2 bytes) per critical section, reads
    // going on from the current one between them; then switched in one short critical
    // section while no read is open.
    stage(&r);
    let done = TARGET.with(|bus| {
        // The shortest switch (this runs with interrupts off): the ready flag read once, for
        // the test and for the first byte. `go` passes through an empty asm block, which hides
        // from the optimiser that it follows from `ready`; otherwise the flip is copied into
        // both cases (flash) and the test computes both flags apart.
        let ready = twi::read_ready();
        let mut go = (ready || bus.target.is_idle()) as u8;
        // SAFETY: an empty asm block that only hides `go`'s origin from the optimiser.
        unsafe {
            core::arch::asm!(
                "/* {0} */",
                inout(reg) go,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        if go == 0 {
            return false;
        }
        bus.target.flip();
        // The speculative read has served nothing: its first byte, inline.
        if ready {
            twi::set_tx(bus.target.peek_first());
        }
        true
    });
    !done
}

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    loop {}
}
