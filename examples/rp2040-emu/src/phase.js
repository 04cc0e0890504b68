// Bus traffic at a chosen phase of the main loop.
//
// The main loop sleeps in WFE and wakes at every SysTick (1 ms) and after every I2C
// interrupt; the pass that a SysTick wakes in millisecond M runs that millisecond's periodic
// work (the motor tick when M is a multiple of 20, the battery sample every 2000). A *phase*
// is an offset from such a SysTick: `systickAt(hull, M)` is the SysTick that starts the pass of
// millisecond M, and `sendEndingAt` lines a burst of writes up so that its last STOP falls at
// a given instant (writes take a known time: nothing stretches them while the RX FIFO has
// room).

import { tBuf } from './bus.js';

const US = 1000;

/** Global time (ns) at which the firmware's TIMER reads `us` (the clock not held). */
export function timeOfTimer(hull, us) {
  return hull.now + (us - hull.chip.timerMicros()) * 1000;
}

/** The SysTick period (ns) and the time of its next expiry. */
export function sysTick(hull) {
  const { ppb, clkSys } = hull.rp;
  const cycle = 1e9 / clkSys;
  // rp2040js counts RELOAD cycles per SysTick period, one short of the architecture's
  // RELOAD + 1 (8 ns a millisecond at 125 MHz): the prediction follows the emulator.
  const period = ppb.systickReload * cycle;
  const next = hull.now + ppb.systickTimer.counter * cycle;
  return { period, next };
}

/** The first SysTick at or after the firmware's millisecond `ms` begins (global ns). */
export function systickAt(hull, ms) {
  const start = timeOfTimer(hull, ms * 1000);
  const { period, next } = sysTick(hull);
  const k = Math.max(0, Math.ceil((start - next) / period));
  return next + k * period;
}

/** The next firmware millisecond after `afterMs` from now that is a multiple of `every`. */
export function nextMultiple(hull, every, afterMs = 2) {
  const ms = Math.floor(hull.chip.timerMicros() / 1000) + afterMs;
  return Math.ceil(ms / every) * every;
}

/** Bus time (ns) of a write of `n` bytes from START to STOP at `hz`: address + n bytes, 9 bits each. */
export function writeDuration(hz, n) {
  const T = 1e9 / hz;
  return T / 2 + 9 * T * (n + 1) + T / 2;
}

/**
 * Sends `txs` (writes only) back to back, the bus free time apart (or `gapNs`), so that the
 * last one's STOP falls at `stopNs`; runs until they are done and returns their results.
 */
export function sendEndingAt(hull, txs, stopNs, { gapNs = null } = {}) {
  const hz = hull.master.hz;
  const gap = gapNs ?? tBuf(hz);
  let total = 0;
  txs.forEach((tx, i) => {
    if (tx.segments.length !== 1 || !tx.segments[0].w) throw new Error('sendEndingAt: writes only');
    total += writeDuration(hz, tx.segments[0].w.length) + (i > 0 ? gap : 0);
  });
  const start = stopNs - total;
  if (start < hull.now) throw new Error('sendEndingAt: that instant is past');
  return hull.transact(txs, { atNs: start, gapNs });
}

/**
 * The phases: the STOP of FF 00 at 48 offsets from the SysTick that starts a motor-tick pass
 * (every 0.9 µs from 4 µs before it to 38 µs after it: the pass, with the tick, takes about
 * 36 µs), and 8 at the pass of a battery sample (a multiple of 2000 ms, about 39 µs), every
 * 5.5 µs.
 */
export function phases() {
  const out = [];
  for (let j = 0; j < 48; j++) out.push({ every: 20, offset: -4 * US + j * 0.9 * US });
  for (let j = 0; j < 8; j++) out.push({ every: 2000, offset: -2 * US + j * 5.5 * US });
  return out;
}

