// What the tests share: booting the firmware, a write that must be acknowledged, the status
// byte, and this board's E-stop budget. Constants are restated from docs/protocol.md rather
// than taken from the firmware.

import assert from 'node:assert/strict';
import { Hull, US } from './hull.js';

/** The status byte's E-stop bit (docs/protocol.md §4). */
export const STATUS_ESTOP = 0x80;
/** FF 00's STOP -> every motor pin low: this board's budget (issue 17). */
export const ESTOP_BUDGET_NS = 20 * US;

/** The release firmware at `hz`, booted to its main loop. */
export function boot(hz) {
  const h = new Hull({ hz });
  h.boot();
  return h;
}

/** A write that must be acknowledged, then two main-loop passes. */
export function w(h, bytes) {
  const r = h.write(bytes);
  assert.equal(r.nack, null, `write ${bytes.map((b) => b.toString(16))} ACKed`);
  h.settle();
}

/** The status byte (0xF0 written and read back). */
export function status(h) {
  const r = h.writeRead([0xf0], 1);
  h.settle();
  return r.data[0];
}
