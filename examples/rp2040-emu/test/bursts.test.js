// Traffic as a teleop master sends it (docs/protocol.md §1, §3), on the RP2040 firmware at 100
// and 400 kHz: bursts of 3 to 8 writes back to back, then `FF 00`, at 48 phases around the
// motor tick's pass and 8 around the battery check's (no write is refused, every motor pin is
// low within the E-stop budget, the E-stop is latched); bursts of output writes whose every
// write shows at its pin; and a burst longer than the frame queue while the main loop is busy
// (the writes it cannot take are refused on the bus, their data byte NACKed, none
// acknowledged and lost; `FF 00` is never refused).

import { test } from 'node:test';
import assert from 'node:assert/strict';
import { MS, US, OUT_PINS } from '../src/hull.js';
import { write, tBuf } from '../src/bus.js';
import { systickAt, nextMultiple, sendEndingAt, writeDuration } from '../src/phase.js';
import { boot, w, status, STATUS_ESTOP, ESTOP_BUDGET_NS } from '../src/testing.js';

const ADDR = 0x08;
/** The core's frame queue (`hull_controller::target::QUEUE`). */
const QUEUE = 8;
/** 0xF3's writes-refused counter, bytes 23-24 (docs/protocol.md §7). */
const F3_REFUSED = 23;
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

/** The time on the bus of `n` two-byte writes, the bus free time apart. */
function burstNs(hz, n) {
  return n * writeDuration(hz, 2) + (n - 1) * tBuf(hz);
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

/** 0xF3's rejected counters (unknown code, length, range, PEC), bytes 7-14. */
const F3_REJECTED = [7, 15];

/** 0xF3, the counters: written, then read once the main loop has rendered it. */
function counters(h) {
  w(h, [0xf3]);
  const c = h.read(27).data;
  h.settle();
  assert.equal(c[0], 0xf3, `0xF3: ${c}`);
  return c;
}

for (const hz of SPEEDS) {
  test(`bursts of 3 to 8 writes then FF 00 at 48 phases around the motor tick (${hz / 1000} kHz)`, (t) => {
    const h = boot(hz);
    let worst = 0;
    for (let k = 3; k <= 8; k++) {
      const len = burstNs(hz, k + 1);
      for (let j = 0; j < 48; j++) {
        motorsRunning(h);
        // The burst's start from its length before the pass to the pass's end.
        const start = -len + (j * (len + PASS_NS)) / 48;
        const ms = nextMultiple(h, 20);
        worst = Math.max(worst, check(h, k, systickAt(h, ms) + start + len, `K = ${k}, phase ${j}`));
      }
    }
    t.diagnostic(`worst STOP -> every motor pin low: ${(worst / US).toFixed(2)} µs`);
    noneRefusedOrRejected(h, 'after the sweep');
  });

  test(`bursts of 8 writes then FF 00 at 8 phases around the battery check (${hz / 1000} kHz)`, () => {
    const h = boot(hz);
    const len = burstNs(hz, 9);
    for (let j = 0; j < 8; j++) {
      motorsRunning(h);
      const start = -len + (j * (len + PASS_NS)) / 8;
      const ms = nextMultiple(h, 2000);
      check(h, 8, systickAt(h, ms) + start + len, `battery, phase ${j}`);
    }
  });
}

/** 0xF3: no write refused, none rejected. */
function noneRefusedOrRejected(h, what) {
  const c = counters(h);
  assert.equal(c[F3_REFUSED] | (c[F3_REFUSED + 1] << 8), 0, `${what}: 0xF3 refused: ${c}`);
  assert.ok(c.slice(...F3_REJECTED).every((b) => b === 0), `${what}: 0xF3 rejected: ${c}`);
}

// (laser, IR, front lights, rear lights): their codes and their indices in `outputs().level`.
const OUTPUTS = [[0x30, 0], [0x31, 1], [0x40, 3], [0x41, 4]];

for (const hz of SPEEDS) {
  test(`every write of an 8-write burst acts: each output on, then off, at 24 phases around the motor tick (${hz / 1000} kHz)`, () => {
    const h = boot(hz);
    motorsRunning(h);
    const writes = [1, 0].flatMap((on) => OUTPUTS.map(([c]) => [c, on]));
    const len = burstNs(hz, writes.length);
    const edges = [];
    for (const [, i] of OUTPUTS) {
      const pin = OUT_PINS[i];
      h.rp.gpio[pin].addListener(() => edges.push({ i, high: h.level(pin) }));
    }
    for (let p = 0; p < 24; p++) {
      const what = `phase ${p}`;
      const ms = nextMultiple(h, 20);
      edges.length = 0;
      const rs = sendEndingAt(h, writes.map((b) => write(ADDR, b)), systickAt(h, ms) - len + (p * len) / 16 + len);
      rs.forEach((r, i) => assert.equal(r.nack, null, `${what}: write ${i} refused`));
      h.settle();
      h.settle();
      for (const [c, i] of OUTPUTS) {
        const levels = edges.filter((e) => e.i === i).map((e) => e.high);
        const rose = levels.indexOf(true);
        assert.ok(rose >= 0 && levels.indexOf(false, rose) > rose, `${what}: 0x${c.toString(16)}'s pin did not go on then off: ${levels}`);
      }
      const o = h.outputs();
      assert.ok(OUTPUTS.every(([, i]) => !o.level[i]), `${what}: all off at the end: ${o.level}`);
    }
    noneRefusedOrRejected(h, 'after the sweep');
  });
}

for (const hz of SPEEDS) {
  test(`a burst longer than the queue, the main loop busy: refused on the bus, none lost (${hz / 1000} kHz)`, () => {
    const h = boot(hz);
    const taken = [[0x40, 1], [0x41, 1], [0x30, 1], [0x31, 1], [0x20, 150], [0x21, 130], [0x10, 60], [0x11, 160]];
    const refused = [[0x40, 0], [0x41, 0], [0x30, 0], [0x20, 100]];
    assert.equal(taken.length, QUEUE);
    h.chip.busyMainLoop(30 * MS);
    h.runFor(MS / 2);
    const rs = h.transact([...taken, ...refused].map((b) => write(ADDR, b)));
    rs.forEach((r, i) => {
      if (i < QUEUE) assert.equal(r.nack, null, `write ${i} refused`);
      else assert.deepEqual(r.nack, { segment: 0, byte: 1 }, `write ${i} (queue full) not refused at its data byte`);
    });
    // Back: the taken writes acted, the refused ones did not.
    h.runFor(40 * MS);
    h.settle();
    let o = h.outputs();
    assert.ok(o.level[0] && o.level[1] && o.level[3] && o.level[4], `laser, IR, both lights on, none turned off: ${o.level}`);
    const all = h.writeRead([0xef], 16).data;
    h.settle();
    const pct = (i) => (all[i] << 24) >> 24;
    assert.ok(pct(8) > 0 && pct(10) < 0 && pct(11) > 0, `the taken speeds are ramping: ${all}`);
    // The master retries what was refused: taken and obeyed.
    for (const b of refused) w(h, b);
    h.runFor(5 * MS);
    h.settle();
    o = h.outputs();
    assert.ok(!o.level[0] && o.level[1] && !o.level[3] && !o.level[4], `the retried writes acted: ${o.level}`);
    const c = counters(h);
    assert.equal(c[F3_REFUSED] | (c[F3_REFUSED + 1] << 8), refused.length, `0xF3: refused counted: ${c}`);

    // The queue full and the main loop busy: `FF 00` is taken and cuts the motors now.
    motorsRunning(h);
    h.chip.busyMainLoop(30 * MS);
    h.runFor(MS / 2);
    const more = burst(QUEUE + 3).slice(0, QUEUE + 3);
    const mr = h.transact(more);
    assert.ok(mr.slice(0, QUEUE).every((r) => r.nack === null), 'the first QUEUE writes taken');
    assert.ok(mr.slice(QUEUE).every((r) => r.nack !== null), 'the rest refused, the queue full');
    assert.ok(h.outputs().duty.every((d) => d !== 0), 'still running');
    const [e] = h.transact([write(ADDR, [0xff, 0x00])]);
    assert.equal(e.nack, null, 'FF 00 refused with the queue full');
    h.runFor(ESTOP_BUDGET_NS);
    assert.deepEqual(h.outputs().duty, [0, 0, 0, 0], 'the motors cut within the E-stop budget, the main loop still busy');
    // Everything queued before it acts first, then the E-stop holds.
    h.runFor(40 * MS);
    h.settle();
    assert.deepEqual(h.outputs().duty, [0, 0, 0, 0], 'latched');
    assert.ok(status(h) & STATUS_ESTOP, 'E-stop latched');
  });
}
