#!/usr/bin/env node
// The RP2040 board's budget report (issue 17), as a Markdown table; exits 1 when a budget is
// missed, unless that budget's key is in $RP2040_BUDGET_ALLOW (comma-separated: estop, rd_req,
// read_after_write), which prints it as "missed (allowed)".
//
//   node bin/report.js            # the release firmware ($HULL_RP2040_ELF to choose another)
//
// At 100 and 400 kHz, over the main-loop phases of `phase.js` (56: 48 around the motor tick's
// pass, 8 around the battery sample's):
// - `FF 00` STOP -> every motor output low at the pin, for good (the last falling edge of the
//   four PWM pins): <= 20 µs.
// - RD_REQ -> the byte in the TX FIFO (SCL held by the target meanwhile), for plain reads and
//   for the read part of a write-then-read, with RD_REQ at each phase: <= 2 µs.
// - A read starting 100 µs after a write's STOP returns that write's effect (the front lights
//   toggled, read in the status byte), with the STOP at each phase: always.
// Flash and static RAM from the ELF (the RTT buffer, `.uninit`, shown apart).

import { Hull, MS, US, ADDR } from '../src/hull.js';
import { write, read, writeRead } from '../src/bus.js';
import { systickAt, nextMultiple, sendEndingAt, phases } from '../src/phase.js';

const BUDGET = {
  estop: 20 * US,
  rd_req: 2 * US,
};
const STATUS_ESTOP = 0x80;
const STATUS_FRONT = 0x08;
const allow = new Set((process.env.RP2040_BUDGET_ALLOW ?? '').split(',').filter(Boolean));

function w(h, bytes) {
  const r = h.write(bytes);
  if (r.nack) throw new Error(`write ${bytes} NACKed`);
  h.settle();
}

function estopWorst(hz) {
  const h = new Hull({ hz });
  h.boot();
  let worst = { ns: -1 };
  for (const p of phases()) {
    w(h, [0xff, 0x01]);
    for (const cmd of [[0x20, 200], [0x10, 200], [0x11, 0]]) w(h, cmd);
    h.runFor(420 * MS);
    const ms = nextMultiple(h, p.every);
    const [r] = sendEndingAt(h, [write(ADDR, [0xff, 0x00])], systickAt(h, ms) + p.offset);
    h.runFor(150 * US);
    const zero = h.motorsZeroAt(r.stop);
    const ns = zero === null ? Infinity : zero - r.stop;
    h.settle();
    const st = h.writeRead([0xf0], 1).data[0];
    if (!(st & STATUS_ESTOP)) throw new Error(`E-stop not latched at ${JSON.stringify(p)}`);
    if (ns > worst.ns) worst = { ns, where: `${(p.offset / US).toFixed(1)} µs from the SysTick of ms ${ms}` };
  }
  return worst;
}

/** Where RD_REQ falls after a transaction's START (ns), measured once. */
function rdReqOffset(h, tx) {
  const before = h.chip.i2c.readRequests.length;
  const [r] = h.transact([tx]);
  h.settle();
  return h.chip.i2c.readRequests[before].rdReq - r.start;
}

function rdReqWorst(hz) {
  const h = new Hull({ hz });
  h.boot();
  const kinds = [
    { name: 'plain read', tx: () => read(ADDR, 1) },
    { name: 'write-then-read', tx: () => writeRead(ADDR, [0xf0], 1) },
    { name: 'write-then-read 0xE0', tx: () => writeRead(ADDR, [0xe0], 5) },
  ];
  let worst = { ns: -1 };
  let n = 0;
  const byKind = {};
  for (const k of kinds) {
    const off = rdReqOffset(h, k.tx());
    for (const p of phases()) {
      const ms = nextMultiple(h, p.every);
      const at = systickAt(h, ms) + p.offset - off;
      const before = h.chip.i2c.readRequests.length;
      h.transact([k.tx()], { atNs: at });
      h.settle();
      for (const q of h.chip.i2c.readRequests.slice(before)) {
        n++;
        const ns = q.filled === null ? Infinity : q.filled - q.rdReq;
        byKind[k.name] = Math.max(byKind[k.name] ?? -1, ns);
        if (ns > worst.ns) worst = { ns, where: `${k.name}, ${(p.offset / US).toFixed(1)} µs from the SysTick of ms ${ms}` };
      }
    }
  }
  worst.n = n;
  worst.byKind = byKind;
  return worst;
}

function readAfterWrite(hz) {
  const h = new Hull({ hz });
  h.boot();
  let on = false;
  let failures = 0;
  let n = 0;
  let first = null;
  for (const p of phases()) {
    on = !on;
    const ms = nextMultiple(h, p.every);
    const [r] = sendEndingAt(h, [write(ADDR, [0x40, on ? 1 : 0])], systickAt(h, ms) + p.offset);
    const [q] = h.transact([writeRead(ADDR, [0xf0], 1)], { atNs: r.stop + 100 * US });
    h.settle();
    n++;
    if (!!(q.data[0] & STATUS_FRONT) !== on) {
      failures++;
      first ??= `${(p.offset / US).toFixed(1)} µs from the SysTick of ms ${ms}: status ${q.data[0].toString(16)}`;
    }
  }
  return { n, failures, first };
}

const rows = [];
let missed = false;
function verdict(key, ok) {
  if (ok) return 'met';
  if (allow.has(key)) return 'missed (allowed)';
  missed = true;
  return '**missed**';
}

const results = {};
for (const hz of [100_000, 400_000]) {
  results[hz] = { estop: estopWorst(hz), rd: rdReqWorst(hz), raw: readAfterWrite(hz) };
}
const us = (ns) => (ns === Infinity ? 'never' : `${(ns / US).toFixed(2)} µs`);
for (const hz of [100_000, 400_000]) {
  const { estop, rd, raw } = results[hz];
  const k = `${hz / 1000} kHz`;
  rows.push([`\`FF 00\` STOP → every motor output 0 at the pin (${k}, worst of ${phases().length} phases)`, '≤ 20 µs', `${us(estop.ns)} (${estop.where})`, verdict('estop', estop.ns <= BUDGET.estop)]);
  const kinds = Object.entries(rd.byKind).map(([name, ns]) => `${name} ${us(ns)}`).join('; ');
  rows.push([`\`RD_REQ\` → the byte in the TX FIFO, SCL held (${k}, worst of ${rd.n})`, '≤ 2 µs', `${us(rd.ns)} (${rd.where}; worst per kind: ${kinds})`, verdict('rd_req', rd.ns <= BUDGET.rd_req)]);
  rows.push([`a read 100 µs after a write's STOP reflects it (${k}, ${raw.n} phases)`, 'always', raw.failures ? `${raw.failures} stale (first: ${raw.first})` : `always (${raw.n} of ${raw.n})`, verdict('read_after_write', raw.failures === 0)]);
}
const h = new Hull();
const s = h.chip.sizes();
rows.push(['flash (boot2, vectors, code, read-only data, .data image)', 'printed', `${s.flash} B`, '']);
rows.push(['static RAM (.data, .bss; the RTT buffer .uninit apart)', 'printed', `${s.ram - s.rtt} B + ${s.rtt} B RTT`, '']);

console.log('## RP2040 budgets (rp2040js emulation)\n');
console.log('| measure | budget | measured | |');
console.log('|---|---|---|---|');
for (const r of rows) console.log(`| ${r.join(' | ')} |`);
if (missed) {
  console.error('\nA budget is missed.');
  process.exit(1);
}
