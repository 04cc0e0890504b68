// One emulated RP2040 running a firmware ELF: rp2040js with what this project adds to it.
//
// - Boot: the B1 boot ROM is loaded (ROM table look-ups of rp2040-hal: memcpy, memset, float
//   routines), the ELF's segments go to flash, and the core starts as the boot ROM would after
//   boot2: VTOR = 0x10000100, SP and PC from that vector table (boot2 itself is skipped: XIP
//   needs no set-up in rp2040js).
// - I2C0 and I2C1 are `I2CTarget`s (target mode from the datasheet; rp2040js has controller
//   mode only), held in reset by their RESETS bits.
// - Exception entry clears the vector's Thumb bit (rp2040js keeps it in PC, which breaks the
//   PC-relative jump tables of a handler whose first instructions do not branch).
// - SysTick: rp2040js sets the pending flag but neither wakes a core in WFE nor tells the core
//   to look: the run loop takes pending exceptions. SEV sets the event register (rp2040js only
//   logs it).
// - VREG_AND_CHIP_RESET: a stub with CHIP_RESET.HAD_POR set (power-on), which rp2040js lacks.
// - Watchdog: rp2040js only calls a hook when it fires; here the chip is reset (a new chip on the
//   same timeline, the same flash) and WATCHDOG.REASON says TIMER.
// - TIMER: follows simulated time, plus an offset (a script's `set clock_ms`) and less the time
//   the harness held it (`holdClock`, as the simavr harness holds Timer1).

import { RP2040, BasePeripheral, ConsoleLogger, LogLevel } from 'rp2040js';
import { readFileSync } from 'node:fs';
import { I2CTarget } from './i2c-target.js';
import { readElf } from './elf.js';

const FLASH_BASE = 0x10000000;
const VECTORS = 0x10000100;
const IRQ_I2C0 = 23;
const IRQ_I2C1 = 24;
const RESETS_I2C0 = 1 << 3;
const RESETS_I2C1 = 1 << 4;
const WFE = 0xbf20;

/** The VREG_AND_CHIP_RESET block (datasheet §2.10.6): VREG, BOD, CHIP_RESET. */
class VregAndChipReset extends BasePeripheral {
  constructor(rp2040, name, chipReset) {
    super(rp2040, name);
    this.vreg = 0xb1;
    this.bod = 0x91;
    this.chipReset = chipReset;
  }
  readUint32(offset) {
    switch (offset) {
      case 0x0:
        return this.vreg;
      case 0x4:
        return this.bod;
      case 0x8:
        return this.chipReset;
    }
    return super.readUint32(offset);
  }
  writeUint32(offset, value) {
    switch (offset) {
      case 0x0:
        this.vreg = (this.vreg & ~0xf3) | (value & 0xf3);
        return;
      case 0x4:
        this.bod = value & 0xf1;
        return;
      case 0x8: // PSM_RESTART_FLAG (bit 24) is the only writable bit
        this.chipReset = (this.chipReset & ~(1 << 24)) | (value & (1 << 24));
        return;
    }
    super.writeUint32(offset, value);
  }
}

/** Logger: warnings and errors kept (and printed with `verbose`), SEV taken as the event it is. */
class ChipLogger extends ConsoleLogger {
  constructor(chip) {
    super(LogLevel.Error, false);
    this.chip = chip;
  }
  debug() {}
  info(component, message) {
    if (message === 'SEV' && this.chip.rp) this.chip.rp.core.eventRegistered = true;
  }
  warn(component, message) {
    this.chip.warnings.push(`${component}: ${message}`);
    if (this.chip.verbose) console.warn(`[${component}] ${message}`);
  }
  error(component, message) {
    this.chip.warnings.push(`${component}: ${message}`);
    if (this.chip.verbose) console.error(`[${component}] ${message}`);
  }
}

let bootromCache = null;
/** The B1 boot ROM, as extracted by scripts/setup.sh (`$RP2040_BOOTROM` or bootrom/b1.bin here). */
export function bootrom() {
  if (bootromCache) return bootromCache;
  const path = process.env.RP2040_BOOTROM ?? new URL('../bootrom/b1.bin', import.meta.url);
  let buf;
  try {
    buf = readFileSync(path);
  } catch (e) {
    throw new Error(`no boot ROM at ${path}: run scripts/setup.sh (it extracts it) (${e.message})`);
  }
  if (buf.length !== 16384) throw new Error(`boot ROM ${path}: ${buf.length} bytes, not 16384`);
  bootromCache = new Uint32Array(buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.length));
  return bootromCache;
}

export class Chip {
  /**
   * @param {string} elfPath the firmware
   * @param {object} [opts] { verbose, clockOffsetUs }
   */
  constructor(elfPath, opts = {}) {
    this.elf = readElf(elfPath);
    this.verbose = !!opts.verbose;
    this.warnings = [];
    /** Global time at which the current chip started (ns). */
    this.epochNs = 0;
    /** The timer's offset (µs), as `set clock_ms` puts it. */
    this.clockOffsetUs = opts.clockOffsetUs ?? 0;
    this.heldNs = 0;
    this.holdStartNs = null;
    /** Main-loop passes (WFE executed in thread mode) since power-on, and when the last began. */
    this.passes = 0;
    this.lastWfeNs = 0;
    /** Wake-ups from WFE (a pass begins), and when the last one was. */
    this.wakes = 0;
    this.lastWakeNs = 0;
    this.asleep = false;
    this.resets = []; // { at, reason }
    this.pendingReset = null;
    this.onChip = []; // callbacks (chip) after every (re)start
    this.fault = null;
    /** When set, the main loop spins at the end of its pass (a stall), until a reset. */
    this.stallMainLoop = false;
    /** Until this global time (ns) the main loop spins at the end of its pass (`busyMainLoop`). */
    this.busyUntilNs = 0;
    this.start(0, 0x100 /* CHIP_RESET.HAD_POR */);
  }

  /** Global simulated time, ns. */
  get now() {
    return this.epochNs + this.rp.clock.nanos;
  }

  /** (Re)starts the chip at global time `atNs`: WATCHDOG.REASON = `reason`. */
  start(reason, chipReset = 0x100) {
    const epoch = this.rp ? this.now : 0;
    this.epochNs = epoch;
    const rp = new RP2040();
    this.rp = rp;
    rp.logger = new ChipLogger(this);
    for (const [i, base, irq] of [
      [0, 0x40044, IRQ_I2C0],
      [1, 0x40048, IRQ_I2C1],
    ]) {
      const t = new I2CTarget(rp, `I2C${i}`, irq);
      rp.i2c[i] = t;
      rp.peripherals[base] = t;
    }
    rp.peripherals[0x40064] = new VregAndChipReset(rp, 'VREG_AND_CHIP_RESET', chipReset);

    // RESETS: the I2C blocks follow their reset bits (rp2040js stores the register only).
    const resets = rp.peripherals[0x4000c];
    const resetsWrite = resets.writeUint32.bind(resets);
    resets.writeUint32 = (offset, value) => {
      resetsWrite(offset, value);
      if (offset === 0) {
        rp.i2c[0].setReset(!!(resets.reset & RESETS_I2C0));
        rp.i2c[1].setReset(!!(resets.reset & RESETS_I2C1));
        resets.reset_done = 0x1ffffff & ~resets.reset;
      }
    };
    resets.reset = 0x1ffffff; // every block in reset until the firmware takes it out
    resets.reset_done = 0;
    rp.i2c[0].setReset(true);
    rp.i2c[1].setReset(true);

    // TIMER: simulated time + offset - held time.
    const timer = rp.peripherals[0x40054];
    const timerRead = timer.readUint32.bind(timer);
    let latchedHigh = 0;
    timer.readUint32 = (offset) => {
      const us = this.timerMicros();
      switch (offset) {
        case 0x08: // TIMEHR
          return latchedHigh;
        case 0x0c: // TIMELR
          latchedHigh = Math.floor(us / 2 ** 32) >>> 0;
          return us >>> 0;
        case 0x24: // TIMERAWH
          return Math.floor(us / 2 ** 32) >>> 0;
        case 0x28: // TIMERAWL
          return us >>> 0;
      }
      return timerRead(offset);
    };

    // Watchdog: reset the chip, REASON.TIMER (bit 0) or REASON.FORCE (bit 1).
    const wd = rp.peripherals[0x40058];
    wd.reason = reason;
    wd.onWatchdogTrigger = () => {
      this.pendingReset = wd.reason;
      // The chip resets (at the run loop's next step): the timer stops here, or its alarm
      // would fire again at once, forever.
      wd.alarm.enable = false;
      wd.timer.enable = false;
    };

    // Exception entry: rp2040js loads PC from the vector as it is, Thumb bit included, and
    // the odd PC then offsets PC-relative reads (`add rX, pc` of a jump table) by one byte
    // until a branch realigns it. The architecture takes the vector with bit 0 cleared.
    const entry = rp.core.exceptionEntry.bind(rp.core);
    rp.core.exceptionEntry = (n) => {
      entry(n);
      rp.core.PC &= ~1;
    };

    rp.loadBootrom(bootrom());
    for (const { paddr, data } of this.elf.segments) {
      if (paddr >= FLASH_BASE && paddr < FLASH_BASE + rp.flash.length) {
        rp.flash.set(data, paddr - FLASH_BASE);
      }
    }
    rp.core.VTOR = VECTORS;
    rp.core.reset();
    rp.onBreak = (code) => {
      this.fault = `BKPT ${code} at ${(rp.core.PC >>> 0).toString(16)} (a panic)`;
    };
    for (const f of this.onChip) f(this);
  }

  /** The firmware clock in µs: what TIMER reads. */
  timerMicros() {
    const held = this.heldNs + (this.holdStartNs !== null ? this.now - this.holdStartNs : 0);
    const ns = this.rp.clock.nanos - Math.min(held, this.rp.clock.nanos);
    return Math.floor(ns / 1000) + this.clockOffsetUs;
  }

  /** Stops the firmware's TIMER (the CPU, the bus and the other peripherals run on). */
  holdClock() {
    if (this.holdStartNs === null) this.holdStartNs = this.now;
  }

  /** Lets the TIMER run again, without losing or gaining a count. */
  releaseClock() {
    if (this.holdStartNs !== null) {
      this.heldNs += this.now - this.holdStartNs;
      this.holdStartNs = null;
    }
  }

  get i2c() {
    return this.rp.i2c[0];
  }

  reboot(reason) {
    this.resets.push({ at: this.now, reason });
    this.pendingReset = null;
    this.stallMainLoop = false;
    this.heldNs = 0;
    this.holdStartNs = null;
    this.start(reason);
  }

  /**
   * Runs until global time `untilNs`, or until `stop()` returns true (checked after every
   * instruction and every idle skip). Returns true when `stop` ended it.
   */
  run(untilNs, stop = null) {
    for (;;) {
      if (this.pendingReset !== null) this.reboot(this.pendingReset);
      if (this.fault) throw new Error(`firmware fault: ${this.fault}`);
      const rp = this.rp;
      const { core, clock } = rp;
      const now = this.epochNs + clock.nanos;
      if (stop && stop()) return true;
      if (now >= untilNs) return false;
      if (core.waiting) {
        this.asleep = true;
        if (core.pendingSystick || core.pendingPendSV) {
          core.interruptsUpdated = true;
          if (core.checkForInterrupts()) {
            core.waiting = false;
            continue;
          }
        }
        let dt = untilNs - now;
        if (clock.nextAlarm) dt = Math.min(dt, Math.max(0, clock.nextAlarm.nanos - clock.nanos));
        clock.tick(dt);
        continue;
      }
      if (this.asleep) {
        // the core left WFE: a main-loop pass begins (after the handler that woke it)
        this.asleep = false;
        this.lastWakeNs = now;
        this.wakes++;
      }
      // Take a pending exception first (as executeInstruction would), so that the WFE
      // counted below is the instruction that runs next, not one an interrupt pre-empts.
      if (core.interruptsUpdated && core.checkForInterrupts()) {
        core.waiting = false;
        continue;
      }
      const pc = core.PC;
      if (core.IPSR === 0 && pc >= FLASH_BASE && rp.flash16[(pc - FLASH_BASE) >> 1] === WFE) {
        const busy = now < this.busyUntilNs;
        if (this.stallMainLoop || busy) {
          // A hung main loop: it spins here (interrupts are still taken), never to pass
          // again (or, busy, not before `busyUntilNs`). Nothing changes until the next
          // peripheral event: skip to it.
          let dt = Math.max(16, untilNs - now);
          if (busy) dt = Math.min(dt, Math.max(16, this.busyUntilNs - now));
          if (clock.nextAlarm) dt = Math.min(dt, Math.max(16, clock.nextAlarm.nanos - clock.nanos));
          clock.tick(dt);
          if (core.pendingSystick) core.interruptsUpdated = true;
          continue;
        }
        this.passes++;
        this.lastWfeNs = now;
      }
      const cycles = core.executeInstruction();
      clock.tick((cycles * 1e9) / rp.clkSys);
      if (core.pendingSystick) core.interruptsUpdated = true;
    }
  }

  /**
   * Keeps the main loop busy for `ns` from now: it spins at the end of its pass, as if its
   * work took that long, while interrupts are still taken (frames pile up in the queue).
   */
  busyMainLoop(ns) {
    this.busyUntilNs = this.now + ns;
  }

  /** Runs for `ns` nanoseconds. */
  runFor(ns) {
    this.run(this.now + ns);
  }

  // ---- sizes (the report) ----

  /** { flash, ram, rtt } in bytes, from the ELF's sections. */
  sizes() {
    const s = (n) => this.elf.sections.get(n)?.size ?? 0;
    return {
      flash: s('.boot2') + s('.vector_table') + s('.text') + s('.rodata') + s('.data'),
      ram: s('.data') + s('.bss') + s('.uninit'),
      rtt: s('.uninit'),
    };
  }
}
