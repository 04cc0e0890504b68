// The release firmware in the emulator, at 100 and 400 kHz: the E-stop at the pins over the
// phases of the main loop, the watchdog, the I2C timeout, random traffic. Constants (address,
// codes, bits) are restated here from docs/protocol.md rather than taken from the firmware.

import { test } from 'node:test';
import assert from 'node:assert/strict';
import { MS, US } from '../src/hull.js';
import { write, read, writeRead } from '../src/bus.js';
import { systickAt, nextMultiple, sendEndingAt, phases } from '../src/phase.js';
import { boot, w, status, STATUS_ESTOP, ESTOP_BUDGET_NS } from '../src/testing.js';

const ADDR = 0x08;
const SPEEDS = [100_000, 400_000];
/** Error code "watchdog reset" (docs/protocol.md §3), in 0xEF byte 14. */
const ERR_WATCHDOG = 7;
/** `ResetCause::Watchdog` as 0xF3 reports it (byte 25). */
const CAUSE_WATCHDOG = 3;

/** Every motor running at full speed (tracks +100 %, rotate +100 %, elevate -100 %). */
function motorsFull(h) {
  for (const cmd of [[0x20, 200], [0x10, 200], [0x11, 0]]) w(h, cmd);
  h.runFor(420 * MS);
  const o = h.outputs();
  assert.ok(o.duty.every((d) => Math.abs(d) >= 250), `every motor near full duty: ${o.duty}`);
}

/**
 * `FF 00` with its STOP at `stopNs`: returns the time from the STOP until every motor pin is
 * low for good (watched for 150 µs, three PWM periods), and checks the latch.
 */
function estopAt(h, stopNs) {
  const [r] = sendEndingAt(h, [write(ADDR, [0xff, 0x00])], stopNs);
  assert.equal(r.nack, null);
  h.runFor(150 * US);
  const zero = h.motorsZeroAt(r.stop);
  assert.notEqual(zero, null, 'every motor pin low after FF 00');
  h.settle();
  assert.ok(status(h) & STATUS_ESTOP, 'E-stop latched');
  return zero - r.stop;
}

for (const hz of SPEEDS) {
  test(`FF 00 zeroes every motor pin within 20 µs, worst over 56 phases of the main loop (${hz / 1000} kHz)`, (t) => {
    const h = boot(hz);
    let worst = { lat: -1 };
    for (const p of phases()) {
      w(h, [0xff, 0x01]); // resume
      motorsFull(h);
      const ms = nextMultiple(h, p.every);
      const stopNs = systickAt(h, ms) + p.offset;
      const lat = estopAt(h, stopNs);
      if (lat > worst.lat) worst = { lat, ...p, ms };
    }
    t.diagnostic(`worst ${(worst.lat / US).toFixed(2)} µs (offset ${worst.offset / US} µs, ms ${worst.ms})`);
    assert.ok(
      worst.lat <= ESTOP_BUDGET_NS,
      `worst E-stop latency ${(worst.lat / US).toFixed(2)} µs at ${worst.offset / US} µs from the SysTick of ms ${worst.ms}`,
    );
  });

  test(`a stalled main loop: watchdog reset within 1.1 s, outputs safe, reset cause reported (${hz / 1000} kHz)`, () => {
    const h = boot(hz);
    const ef = h.writeRead([0xef], 16).data;
    assert.equal(ef[14], 0, 'power-on: no error');
    h.settle();
    for (const cmd of [[0x20, 200], [0x30, 1], [0x40, 1]]) w(h, cmd);
    h.runFor(300 * MS);
    const before = h.outputs();
    assert.ok(before.duty[0] > 0 && before.level[0] && before.level[3], `running: ${JSON.stringify(before)}`);
    const t0 = h.now;
    h.chip.stallMainLoop = true;
    h.runUntil(() => h.chip.resets.length > 0, 1500 * MS, 'watchdog reset');
    const after = h.now - t0;
    assert.ok(after <= 1100 * MS, `reset ${after / MS} ms after the stall`);
    assert.equal(h.chip.resets[0].reason, 1, 'WATCHDOG.REASON = TIMER');
    h.boot(h.chip.passes + 2);
    const o = h.outputs();
    assert.deepEqual(o.duty, [0, 0, 0, 0], 'motors off after the reset');
    assert.deepEqual(o.level.slice(0, 5), [false, false, false, false, false], 'laser, IR, cannon, lights off');
    const all = h.writeRead([0xef], 16).data;
    h.settle();
    assert.equal(all[14], ERR_WATCHDOG, `0xEF byte 14: watchdog reset: ${all}`);
    assert.equal(all[15], 0, 'sequence restarted');
    w(h, [0xf3]);
    h.runFor(2 * MS);
    const diag = h.read(27).data;
    assert.equal(diag[0], 0xf3);
    assert.equal(diag[25], CAUSE_WATCHDOG, `0xF3 reset cause: ${diag}`);
    assert.equal(diag[26], 1, '0xF3: one watchdog reset');
  });

  test(`an abandoned transaction: I2C timeout, I2C0 reset, the next command obeyed (${hz / 1000} kHz)`, () => {
    const h = boot(hz);
    // the master stops in the middle of a write: address and one byte, no STOP
    const [r] = h.transact([{ addr: ADDR, segments: [{ w: [0x30, 0x01] }], abandon: 1 }]);
    assert.ok(r.abandoned);
    h.runFor(10 * MS);
    const resetsBefore = h.chip.i2c.inReset;
    assert.equal(resetsBefore, false);
    h.runFor(40 * MS); // past the 35 ms timeout
    // the bus is free again: a new START (the target was reset and sees a fresh one)
    w(h, [0x30, 0x01]);
    assert.equal(h.outputs().level[0], true, 'laser on: the command after the timeout is obeyed');
    const st = status(h);
    assert.equal(st & 0x40, 0x40, `the timeout is reported as an error: ${st.toString(16)}`);
    const ef = h.writeRead([0xef], 16).data;
    assert.equal(ef[14], 6, `0xEF byte 14: I2C timeout: ${ef}`);
  });
}

/** xorshift32, so a failure reproduces from its seed. */
function rng(seed) {
  let x = seed >>> 0;
  return (n) => {
    x ^= x << 13;
    x >>>= 0;
    x ^= x >>> 17;
    x ^= x << 5;
    x >>>= 0;
    return x % n;
  };
}

const CODES = [0x10, 0x11, 0x20, 0x21, 0x30, 0x31, 0x32, 0x40, 0x41, 0xe0, 0xe1, 0xe2, 0xe3, 0xef, 0xf0, 0xff, 0x00, 0x99];

for (const [seed, hz] of [
  [0x12345678, 100_000],
  [0x0badf00d, 400_000],
]) {
  test(`random transactions (seed ${seed.toString(16)}) keep the E-stop invariant (${hz / 1000} kHz)`, () => {
    const n = Number(process.env.HULL_RANDOM_N ?? 150);
    const next = rng(seed);
    const h = boot(hz);
    let latched = false; // FF 00 seen, no FF 01 since
    let mustBeZero = false; // and no speed command since the resume
    let estops = 0;
    for (let i = 0; i < n; i++) {
      // an E-stop or a resume one time in eight each, on top of the random codes
      const pick = next(16);
      const code = pick === 0 ? 0xff : CODES[next(CODES.length)];
      let data;
      if ([0x10, 0x11, 0x20, 0x21].includes(code)) data = next(230);
      else if (code === 0x32) data = next(40);
      else if (code === 0xff) data = pick === 0 ? next(2) : next(3) === 0 ? 0 : 1;
      else data = next(4);
      const kind = pick === 0 ? 0 : next(3);
      let tx;
      if (kind === 0) tx = write(ADDR, [code, data]);
      else if (kind === 1) tx = writeRead(ADDR, [code], 1 + next(16));
      else tx = read(ADDR, 1 + next(8));
      const [r] = h.transact([tx]);
      assert.ok(r.done && !r.nack, `transaction ${i} completes, ACKed`);
      if (kind === 0 && code === 0xff) {
        if (data === 0) {
          latched = true;
          mustBeZero = true;
          estops++;
          h.runFor(120 * US);
          const zero = h.motorsZeroAt(r.stop);
          assert.ok(zero !== null && zero - r.stop <= ESTOP_BUDGET_NS, `${i}: every motor pin low within 20 µs of FF 00's STOP`);
        } else if (data === 1) {
          latched = false;
        }
      } else if (kind === 0 && !latched && [0x10, 0x11, 0x20, 0x21].includes(code)) {
        mustBeZero = false;
      }
      h.runFor((next(20) * MS) / 10);
      h.settle();
      if (mustBeZero) {
        const o = h.outputs(60 * US);
        assert.deepEqual(o.duty, [0, 0, 0, 0], `${i}: E-stop holds every motor at 0 until resume and a new command`);
      }
      if (latched) assert.ok(status(h) & STATUS_ESTOP, `${i}: the E-stop bit stays set while latched`);
    }
    assert.ok(estops >= 3, `the sequence has E-stops (${estops})`);
  });
}
