// The hull firmware (examples/rp2040) on the emulated chip: its pin map, its battery input, its
// main loop, and the bus master. The pin map and the divider are restated here from the
// firmware's source (examples/rp2040/src/bin/hull.rs), so a wrong constant there cannot pass
// its own test.

import { fileURLToPath } from 'node:url';
import { Chip } from './chip.js';
import { I2cMaster, write, read, writeRead } from './bus.js';

/** The hull's I2C address. */
export const ADDR = 0x08;
/** GP6–GP9: PWM of left, right, rotate, elevate. */
export const MOTOR_PINS = [6, 7, 8, 9];
/** GP10–GP13: direction of the same (high = forward). */
export const DIR_PINS = [10, 11, 12, 13];
/** GP14–GP19: laser, IR, cannon, front, rear, relay. */
export const OUT_PINS = [14, 15, 16, 17, 18, 19];
/** Battery divider and ADC reference of the Pico board. */
export const R1_OHM = 100_000;
export const R2_OHM = 27_000;
export const VREF_MV = 3300;
export const ADC_FULL = 4095;
/** The host model's (the virtual hull's) ADC: 10-bit at 5 V, divider 100 kΩ / 22 kΩ. */
export const HOST_ADC = { full: 1023, vrefMv: 5000, r1: 100_000, r2: 22_000 };
/** The virtual hull's default battery reading (12.01 V). */
export const DEFAULT_BATTERY_RAW = 443;

export const MS = 1_000_000; // ns
export const US = 1_000; // ns

/** The release firmware: `$HULL_RP2040_ELF`, else the release build of examples/rp2040. */
export function defaultElf() {
  return (
    process.env.HULL_RP2040_ELF ??
    fileURLToPath(new URL('../../rp2040/target/thumbv6m-none-eabi/release/hull', import.meta.url))
  );
}

/** Battery millivolts that the host model's 10-bit reading `raw` stands for (spec §6.2). */
export function hostBatteryMv(raw) {
  const { full, vrefMv, r1, r2 } = HOST_ADC;
  return ((raw / full) * vrefMv * (r1 + r2)) / r2;
}

/** The Pico's 12-bit ADC code for a battery at `mv` (ideal converter, rounded to the nearest code). */
export function picoAdcCode(mv) {
  const pin = (mv * R2_OHM) / (R1_OHM + R2_OHM);
  return Math.max(0, Math.min(ADC_FULL, Math.round((pin / VREF_MV) * ADC_FULL)));
}

export class Hull {
  /**
   * @param {object} [opts] { elf, hz (SCL, default 400 kHz), clockOffsetUs, holdFromStart, verbose }
   */
  constructor(opts = {}) {
    this.chip = new Chip(opts.elf ?? defaultElf(), {
      verbose: opts.verbose,
      clockOffsetUs: opts.clockOffsetUs ?? 0,
    });
    if (opts.holdFromStart) this.chip.holdClock();
    this.master = new I2cMaster(this.chip, opts.hz ?? 400_000);
    this.batteryMv = hostBatteryMv(DEFAULT_BATTERY_RAW);
    /** Pin edges of the motor pins: [{ pin, at, high }], newest last (kept to `edgeWindow`). */
    this.edges = [];
    this.chip.onChip.push(() => this.attach());
    this.attach();
  }

  get rp() {
    return this.chip.rp;
  }

  get now() {
    return this.chip.now;
  }

  /** Listeners on the new chip's pins, the battery on its ADC. */
  attach() {
    const rp = this.chip.rp;
    for (const pin of MOTOR_PINS) {
      rp.gpio[pin].addListener(() => {
        this.edges.push({ pin, at: this.chip.now, high: this.level(pin) });
        if (this.edges.length > 4096) this.edges.splice(0, 2048);
      });
    }
    this.applyBattery();
  }

  /** A pin's driven level (false when not driven). */
  level(pin) {
    const p = this.chip.rp.gpio[pin];
    return !!(p.outputEnable && p.outputValue);
  }

  /** Puts a battery of `mv` millivolts on the divider (ADC0 reads it from the next conversion). */
  setBatteryMv(mv) {
    this.batteryMv = mv;
    this.applyBattery();
  }

  applyBattery() {
    this.chip.rp.adc.channelValues[0] = picoAdcCode(this.batteryMv);
  }

  // ---- running ----

  /** Runs for `ns`. */
  runFor(ns) {
    this.chip.run(this.now + ns);
  }

  /** Runs until `pred()` or `limitNs` from now; throws on the limit. */
  runUntil(pred, limitNs, what = 'condition') {
    const until = this.now + limitNs;
    if (!this.chip.run(until, pred)) throw new Error(`${what}: not reached within ${limitNs / MS} ms`);
  }

  /** Boots: runs until the main loop has ended `passes` passes (its first WFEs). */
  boot(passes = 2) {
    this.runUntil(() => this.chip.passes >= passes, 200 * MS, 'boot to the main loop');
  }

  /** Runs until the main loop has ended `n` more passes. */
  settle(n = 2) {
    const start = this.chip.passes;
    this.runUntil(() => this.chip.passes - start >= n, 50 * MS, 'main-loop passes');
  }

  /**
   * Runs `txs` on the bus, back to back (the bus free time apart, or `gapNs`), the first at
   * `atNs` (global time; default now), and returns their results once all are done.
   */
  transact(txs, opts = {}) {
    const rs = this.master.send(txs, opts);
    const wait = Math.max(0, (opts.atNs ?? this.now) - this.now) + 100 * MS;
    this.runUntil(() => rs.every((r) => r.done || r.abandoned || r.lostToReset), wait, 'bus transactions');
    return rs;
  }

  /** One write; returns its result (`nack` set when a byte was refused). */
  write(bytes) {
    return this.transact([write(ADDR, bytes)])[0];
  }

  read(n) {
    return this.transact([read(ADDR, n)])[0];
  }

  writeRead(bytes, n) {
    return this.transact([writeRead(ADDR, bytes, n)])[0];
  }

  // ---- outputs at the pins ----

  /**
   * The outputs, read at the pins: each motor's duty measured from its PWM pin's edges over
   * the next `windowNs` (two rising edges give the period and the high time; a pin without
   * edges is at 0 or 255), signed by its direction pin; the switched outputs' levels.
   */
  outputs(windowNs = 110 * US) {
    const from = this.now;
    const startLevels = MOTOR_PINS.map((p) => this.level(p));
    this.runFor(windowNs);
    const duty = MOTOR_PINS.map((pin, i) => {
      const e = this.edges.filter((x) => x.pin === pin && x.at >= from);
      const rises = e.filter((x) => x.high);
      let mag;
      if (rises.length >= 2) {
        const [r1, r2] = rises;
        const fall = e.find((x) => !x.high && x.at > r1.at);
        const period = r2.at - r1.at;
        mag = fall && fall.at < r2.at ? Math.round(((fall.at - r1.at) / period) * 255) : 255;
      } else if (e.length === 0) {
        mag = startLevels[i] ? 255 : 0;
      } else {
        // a change without a full period in the window: the level it ended at
        mag = this.level(pin) ? 255 : 0;
      }
      return this.level(DIR_PINS[i]) || mag === 0 ? mag : -mag;
    });
    const level = OUT_PINS.map((p) => this.level(p));
    return { duty, level };
  }

  /** True when every motor pin is low now. */
  motorsLow() {
    return MOTOR_PINS.every((p) => !this.level(p));
  }

  /**
   * When every motor pin went low for good after `fromNs`: the time of the last falling edge
   * of a motor pin if all are low now and none rose after it (watching for `holdNs`), else null.
   */
  motorsZeroAt(fromNs) {
    if (!this.motorsLow()) return null;
    const after = this.edges.filter((x) => x.at >= fromNs);
    if (after.some((x) => x.high)) {
      const lastRise = Math.max(...after.filter((x) => x.high).map((x) => x.at));
      const falls = after.filter((x) => !x.high && x.at > lastRise);
      return falls.length ? Math.max(...falls.map((x) => x.at)) : null;
    }
    const falls = after.filter((x) => !x.high);
    return falls.length ? Math.max(...falls.map((x) => x.at)) : fromNs;
  }
}

/** The virtual hull's `outputs` line. */
export function outputsLine({ duty, level }) {
  const l = level.map((b) => (b ? 1 : 0));
  return (
    `outputs left=${duty[0]} right=${duty[1]} rotate=${duty[2]} elevate=${duty[3]} ` +
    `laser=${l[0]} ir=${l[1]} cannon=${l[2]} front=${l[3]} rear=${l[4]} relay=${l[5]}`
  );
}
