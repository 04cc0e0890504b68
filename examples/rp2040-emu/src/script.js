// Plays a virtual-hull script (examples/scripts/*.hull) on the emulated RP2040 and prints what
// the host model prints (sim/, the simulation crate), so the two outputs compare byte for
// byte. The script is parsed by the host's own parser (the `hull-script-json` binary of sim/);
// the timing follows the simavr harness's runner (examples/simavr-harness/src/script.rs):
//
// Script time is the firmware's own clock (TIMER). The host model runs `tick(t)` and then every
// bus transaction of millisecond t at the instant t, in no time. Here the runner runs until
// the firmware's clock reads millisecond t, holds TIMER there (the CPU, the bus and the other
// peripherals run on) and waits until the main loop has ended two passes (so `tick(t)` ran);
// each line of that millisecond then runs with the clock held: its transaction, then two more
// main-loop passes (the frame handled, a new snapshot installed), like a master leaving the
// bus idle between calls. The clock runs again only for `run_ms`. The power-on is held the
// same way: TIMER stands at the power-on time until the main loop's first passes are done.
//
// Lines the board plays its own way:
// - `set battery_raw N`: N is the host's 10-bit reading (5 V reference, divider 100 kΩ / 22 kΩ);
//   the battery is put at the voltage N stands for, and the Pico's own ADC reads it through its
//   own divider (100 kΩ / 27 kΩ, 12 bits at 3.3 V, the nearest code). Battery lines (0xE0, the
//   compensated duties) follow the board's ADC; at 12 bits it reads every voltage the host's
//   10 bits can stand for to the same centivolt.
// - `set clock_ms N`: TIMER is offset so that the firmware's clock reads N ms (before power-on:
//   at power-on; after it: a jump, as on the host).
// - `set position`, `set gps`: the board has no position source or GPS receiver. They print
//   `# skipped (host only): …`, and a script that uses them is host-only: not compared.

import { Hull, hostBatteryMv, ADDR, MS } from './hull.js';
import { outputsLine } from './hull.js';
import { write, read, writeRead } from './bus.js';
import { execFileSync } from 'node:child_process';
import { fileURLToPath } from 'node:url';

export class ScriptError extends Error {
  constructor(line, msg) {
    super(`line ${line}: ${msg}`);
    this.line = line;
  }
}

const root = fileURLToPath(new URL('../../../', import.meta.url));
const parsed = new Map();

/**
 * A whole script: [{ line, cmd }]; the first bad line throws a ScriptError. The host's own
 * parser does the work: `hull-script-json` (sim/, the simulation crate) prints the parsed
 * script as JSON (its `json` module lists the command objects). HULL_SCRIPT_JSON names a
 * built binary; without it, cargo builds and runs it.
 */
export function parse(text) {
  if (!parsed.has(text)) {
    const bin = process.env.HULL_SCRIPT_JSON;
    const [cmd, args] = bin
      ? [bin, ['-']]
      : ['cargo', ['run', '--quiet', '--manifest-path', root + 'sim/Cargo.toml', '--bin', 'hull-script-json', '--', '-']];
    let out;
    try {
      out = execFileSync(cmd, args, { input: text, encoding: 'utf8', stdio: ['pipe', 'pipe', 'inherit'] });
    } catch (e) {
      if (e.status !== 2 || !e.stdout) throw e; // 2: a bad line, reported in the JSON
      out = e.stdout;
    }
    parsed.set(text, JSON.parse(out));
  }
  const doc = parsed.get(text);
  if (doc.error) throw new ScriptError(doc.error.line, doc.error.msg);
  return doc.cmds.map(({ line, cmd }) => ({ line, cmd: { ...cmd } }));
}

/** True when every line can be played on the board (no `set position`, no `set gps`). */
export function emulatable(cmds) {
  return cmds.every(({ cmd }) => cmd.op !== 'position' && cmd.op !== 'gps');
}

/** CRC-8/SMBUS (polynomial 0x07), bit by bit (docs/protocol.md §5). */
export function crc8(bytes) {
  let crc = 0;
  for (const b of bytes) {
    crc ^= b;
    for (let i = 0; i < 8; i++) crc = crc & 0x80 ? ((crc << 1) ^ 0x07) & 0xff : (crc << 1) & 0xff;
  }
  return crc;
}

const hex2 = (b) => b.toString(16).padStart(2, '0');

/** `< b0 b1 …`. */
export function formatRead(bytes) {
  return '<' + bytes.map((b) => ' ' + hex2(b)).join('');
}

/** The master's PEC (as the host's `PecMode`). */
export class PecMode {
  constructor(on = false) {
    this.on = on;
  }
  frame(bytes) {
    if (!this.on || bytes.length === 0) return [...bytes];
    return [...bytes, crc8([ADDR << 1, ...bytes])];
  }
  readLen(n) {
    return n + (this.on ? 1 : 0);
  }
  reply(written, got) {
    if (!this.on) return formatRead(got);
    if (got.length === 0) return '<\n# pec BAD (nothing read)';
    const data = got.slice(0, -1);
    const pec = got[got.length - 1];
    const covered = written ? [ADDR << 1, ...written] : [];
    covered.push((ADDR << 1) | 1, ...data);
    const expected = crc8(covered);
    const verdict = pec === expected ? '# pec ok' : `# pec BAD (expected ${hex2(expected)}, got ${hex2(pec)})`;
    return `${formatRead(data)}\n${verdict}`;
  }
}

/** Plays a script on the emulated board. */
export class Runner {
  /** @param {object} opts { hz, elf, verbose } */
  constructor(opts = {}) {
    this.opts = opts;
    this.hull = null;
    this.batteryMv = null;
    this.clockOffsetUs = 0;
    /** The firmware µs at which the current line plays. */
    this.targetUs = 0;
    this.settledFor = null;
    this.pec = new PecMode();
    /** Lines whose work did not finish before the firmware's clock left their millisecond. */
    this.late = [];
    this.out = [];
  }

  print(s) {
    this.out.push(s);
  }

  /** Runs to millisecond `targetUs` and a main-loop pass in it, and holds the firmware's clock there. */
  reach() {
    if (!this.hull) {
      this.hull = new Hull({ ...this.opts, clockOffsetUs: this.clockOffsetUs, holdFromStart: true });
      if (this.batteryMv !== null) this.hull.setBatteryMv(this.batteryMv);
      this.hull.boot();
      this.hull.settle(2);
      this.settledFor = this.targetUs;
      return;
    }
    const chip = this.hull.chip;
    if (this.settledFor === this.targetUs) {
      chip.holdClock();
      return;
    }
    chip.releaseClock();
    const needUs = this.targetUs - chip.timerMicros();
    if (needUs > 0) chip.run(chip.now + needUs * 1000);
    // simulated time is a float: finish the last fraction of a µs
    while (chip.timerMicros() < this.targetUs) chip.run(chip.now + 100);
    chip.holdClock();
    this.hull.settle(2);
    this.settledFor = this.targetUs;
  }

  bus(tx) {
    const [r] = this.hull.transact([tx]);
    this.hull.settle(2);
    return r;
  }

  reply(written, r) {
    if (r.nack) return `# bus error: NACK (${r.nack.byte < 0 ? 'address' : `byte ${r.nack.byte}`})`;
    return this.pec.reply(written, r.data);
  }

  exec({ line, cmd }) {
    const h = () => this.hull;
    switch (cmd.op) {
      case 'echo':
        this.print(cmd.text);
        break;
      case 'run_ms':
        if (!this.hull) this.reach();
        this.targetUs += cmd.ms * 1000;
        this.reach();
        break;
      case 'w': {
        this.reach();
        const r = this.bus(write(ADDR, this.pec.frame(cmd.bytes)));
        if (r.nack) this.print(this.reply(null, r));
        break;
      }
      case 'r': {
        this.reach();
        const r = this.bus(read(ADDR, this.pec.readLen(cmd.n)));
        this.print(this.reply(null, r));
        break;
      }
      case 'wr': {
        this.reach();
        const w = this.pec.frame(cmd.bytes);
        const r = this.bus(writeRead(ADDR, w, this.pec.readLen(cmd.n)));
        this.print(this.reply(w, r));
        break;
      }
      case 'outputs':
        this.reach();
        this.print(outputsLine(h().outputs()));
        break;
      case 'battery_raw':
        this.batteryMv = hostBatteryMv(cmd.n);
        if (this.hull) this.hull.setBatteryMv(this.batteryMv);
        break;
      case 'clock_ms':
        if (!this.hull) {
          this.clockOffsetUs = cmd.ms * 1000;
          this.targetUs = this.clockOffsetUs;
        } else {
          const chip = h().chip;
          chip.clockOffsetUs += cmd.ms * 1000 - chip.timerMicros();
          this.targetUs = cmd.ms * 1000;
          this.settledFor = null;
        }
        break;
      case 'position':
        this.print(`# skipped (host only): set position ${cmd.x} ${cmd.y}`);
        break;
      case 'gps':
        this.print(`# skipped (host only): set gps ${cmd.args.join(' ')}`);
        break;
      case 'pec':
        this.pec = new PecMode(cmd.on);
        break;
    }
    if (this.hull) {
      const chip = this.hull.chip;
      if (['run_ms', 'w', 'r', 'wr', 'outputs'].includes(cmd.op)) {
        const doneUs = chip.timerMicros();
        if (doneUs >= this.targetUs + 1000) this.late.push({ line, targetUs: this.targetUs, doneUs });
      }
      chip.releaseClock();
    }
  }

  /** Plays every command; returns the output text (lines joined, a final newline). */
  run(cmds) {
    for (const c of cmds) this.exec(c);
    if (!this.hull) this.reach();
    return this.out.length ? this.out.join('\n') + '\n' : '';
  }
}

/** Plays `text` at `hz`: { output, late, runner }. */
export function playScript(text, opts = {}) {
  const cmds = parse(text);
  const runner = new Runner(opts);
  const output = runner.run(cmds);
  return { output, late: runner.late, runner, emulatable: emulatable(cmds) };
}

export { MS };
