// Traffic as a teleop master sends it (docs/protocol.md §1, §3), on the RP2040 firmware at 100
// and 400 kHz: bursts of 3 to 8 writes back to back, then `FF 00`, at 48 phases around the
// motor tick's pass and 8 around the battery check's; no write is refused, every motor pin is
// low within the E-stop budget, and the E-stop is latched. (A write the frame queue cannot
// take is not refused by this board yet: examples/rp2040/README.md.)

import { test } from 'node:test';
import assert from 'node:assert/strict';
import { MS, US } from '../src/hull.js';
import { write } from '../src/bus.js';
import { systickAt, nextMultiple, sendEndingAt, writeDuration } from '../src/phase.js';
import { boot, w, status, STATUS_ESTOP, ESTOP_BUDGET_NS } from '../src/testing.js';

const ADDR = 0x08;
const SPEEDS = [100_000, 400_000];
/** The motor tick's pass and the battery check's take about 40 µs: the burst sweeps past it. */
const PASS_NS = 40 * US;

/** Resume and start every motor; returns once every motor pin toggles. */
function motorsRunning(h) {
  for (const cmd of [[0xff, 0x01], [0x20, 200], [0x21, 150], [0x10, 0], [0x11, 200]]) w(h, cmd);
  h.runFor(120 * MS);
  const o = h.outputs();
  assert.ok(o.duty.every((d) => d !== 0), `every motor runs: ${o.duty}`);
}

/** `k` motor writes (speeds that keep every motor running), then `FF 00`. */
function burst(k) {
  const speeds = [[0x20, 190], [0x21, 140], [0x10, 10], [0x11, 190]];
  const txs = [];
  for (let i = 0; i < k; i++) txs.push(write(ADDR, speeds[i % 4]));
  txs.push(write(ADDR, [0xff, 0x00]));
  return txs;
}

/** The burst's time on the bus, its writes the bus free time apart. */
function burstNs(hz, k) {
  const tBuf = hz > 100_000 ? 1300 : 4700;
  return (k + 1) * writeDuration(hz, 2) + k * tBuf;
}

/** One burst whose last STOP is at `stopNs`: no NACK, motors low within budget, latched. */
function check(h, k, stopNs, what) {
  const rs = sendEndingAt(h, burst(k), stopNs);
  rs.forEach((r, i) => assert.equal(r.nack, null, `${what}: write ${i} of the burst refused`));
  const stop = rs[rs.length - 1].stop;
  h.runFor(150 * US);
  const zero = h.motorsZeroAt(stop);
  assert.notEqual(zero, null, `${what}: every motor pin low after FF 00`);
  assert.ok(zero - stop <= ESTOP_BUDGET_NS, `${what}: motors low ${(zero - stop) / US} µs after the STOP`);
  h.settle();
  assert.ok(status(h) & STATUS_ESTOP, `${what}: E-stop latched`);
  return zero - stop;
}

for (const hz of SPEEDS) {
  test(`bursts of 3 to 8 writes then FF 00 at 48 phases around the motor tick (${hz / 1000} kHz)`, (t) => {
    const h = boot(hz);
    let worst = 0;
    for (let k = 3; k <= 8; k++) {
      const len = burstNs(hz, k);
      for (let j = 0; j < 48; j++) {
        motorsRunning(h);
        // The burst's start from its length before the pass to the pass's end.
        const start = -len + (j * (len + PASS_NS)) / 48;
        const ms = nextMultiple(h, 20);
        worst = Math.max(worst, check(h, k, systickAt(h, ms) + start + len, `K = ${k}, phase ${j}`));
      }
    }
    t.diagnostic(`worst STOP -> every motor pin low: ${(worst / US).toFixed(2)} µs`);
  });

  test(`bursts of 8 writes then FF 00 at 8 phases around the battery check (${hz / 1000} kHz)`, () => {
    const h = boot(hz);
    const len = burstNs(hz, 8);
    for (let j = 0; j < 8; j++) {
      motorsRunning(h);
      const start = -len + (j * (len + PASS_NS)) / 8;
      const ms = nextMultiple(h, 2000);
      check(h, 8, systickAt(h, ms) + start + len, `battery, phase ${j}`);
    }
  });
}
