// Plays a virtual-hull script (examples/scripts/*.hull) on the emulated RP2040 and prints what
// the host model prints (sim/, the simulation crate), so the two outputs compare byte for
// byte. The host's own parser and runner do everything but the board's part, through the
// `hull-script-json` binary of sim/, in two passes (a line's work never depends on what an
// earlier one read): `--plan` lists the board primitives the script needs, the PEC already
// framed and counted (sim/src/plan.rs), this runner performs them on the board and keeps what
// each gave, and `--replay` plays the script again on those outcomes and prints its output.
// The timing follows the simavr harness's runner (examples/simavr-harness/src/script.rs):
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
const answers = new Map();

/**
 * What `hull-script-json` (sim/, the simulation crate) prints for `input` on stdin, in `mode`
 * (none: the parsed script; `--plan`, `--replay`: the two passes). HULL_SCRIPT_JSON names a
 * built binary; without it, cargo builds and runs it. Exit status 2 with a JSON document is
 * a bad line, reported in the document; any other failure throws.
 */
function hostTool(mode, input) {
  const key = `${mode}\n${input}`;
  if (!answers.has(key)) {
    const bin = process.env.HULL_SCRIPT_JSON;
    const args = [...(mode ? [mode] : []), '-'];
    const [cmd, argv] = bin
      ? [bin, args]
      : ['cargo', ['run', '--quiet', '--manifest-path', root + 'sim/Cargo.toml', '--bin', 'hull-script-json', '--', ...args]];
    let out;
    try {
      out = execFileSync(cmd, argv, { input, encoding: 'utf8', stdio: ['pipe', 'pipe', 'inherit'], maxBuffer: 64 << 20 });
    } catch (e) {
      if (e.status !== 2 || !e.stdout || mode === '--replay') throw e;
      out = e.stdout;
    }
    answers.set(key, out);
  }
  return answers.get(key);
}

/** A JSON document of `hull-script-json`; a bad line throws a ScriptError. */
function document(mode, text) {
  const doc = JSON.parse(hostTool(mode, text));
  if (doc.error) throw new ScriptError(doc.error.line, doc.error.msg);
  return doc;
}

/**
 * A whole script: [{ line, cmd }]; the first bad line throws a ScriptError. The host's own
 * parser does the work (its `json` module lists the command objects).
 */
export function parse(text) {
  return document(null, text).cmds;
}

/** True when every line can be played on the board (no `set position`, no `set gps`). */
export function emulatable(cmds) {
  return cmds.every(({ cmd }) => cmd.op !== 'position' && cmd.op !== 'gps');
}

/**
 * Pass 1: the board primitives the script needs, [{ line, op, … }], as the host's runner
 * works them out (sim/src/json.rs lists the step objects); a bad line throws a ScriptError.
 */
export function plan(text) {
  return document('--plan', text).plan;
}

/** Pass 2: the script's output, from the host's runner given each step's outcome. */
export function replay(text, outcomes) {
  return hostTool('--replay', JSON.stringify({ script: text, outcomes }));
}

/** A transaction's outcome, as pass 2 takes it: its bytes (`data`) or the NACK's place. */
function outcome(r, data) {
  if (r.nack) return { nack: r.nack.byte < 0 ? 'address' : r.nack.byte };
  return data ? { data: r.data } : {};
}

/** Performs the steps of a script's plan on the emulated board. */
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
    /** Lines whose work did not finish before the firmware's clock left their millisecond. */
    this.late = [];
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
    this.reach();
    const [r] = this.hull.transact([tx]);
    this.hull.settle(2);
    return r;
  }

  /** Performs one step; returns its outcome. */
  step({ line, op, ...s }) {
    let done = {};
    switch (op) {
      case 'run_ms':
        if (!this.hull) this.reach();
        this.targetUs = s.t_ms * 1000;
        this.reach();
        break;
      case 'w':
        done = outcome(this.bus(write(ADDR, s.bytes)), false);
        break;
      case 'r':
        done = outcome(this.bus(read(ADDR, s.n)), true);
        break;
      case 'wr':
        done = outcome(this.bus(writeRead(ADDR, s.bytes, s.n)), true);
        break;
      case 'outputs':
        this.reach();
        done = { outputs: outputsLine(this.hull.outputs()) };
        break;
      case 'battery_raw':
        this.batteryMv = hostBatteryMv(s.n);
        if (this.hull) this.hull.setBatteryMv(this.batteryMv);
        break;
      case 'clock_ms':
        if (!this.hull) {
          this.clockOffsetUs = s.ms * 1000;
          this.targetUs = this.clockOffsetUs;
        } else {
          const chip = this.hull.chip;
          chip.clockOffsetUs += s.ms * 1000 - chip.timerMicros();
          this.targetUs = s.ms * 1000;
          this.settledFor = null;
        }
        break;
      default:
        throw new Error(`line ${line}: unknown step ${op}`);
    }
    if (this.hull) {
      const chip = this.hull.chip;
      if (['run_ms', 'w', 'r', 'wr', 'outputs'].includes(op)) {
        const doneUs = chip.timerMicros();
        if (doneUs >= this.targetUs + 1000) this.late.push({ line, targetUs: this.targetUs, doneUs });
      }
      chip.releaseClock();
    }
    return done;
  }

  /** Performs every step; returns their outcomes, in order. */
  run(steps) {
    const outcomes = steps.map((s) => this.step(s));
    if (!this.hull) this.reach();
    return outcomes;
  }
}

/** Plays `text` at `hz`: { output, late, runner, emulatable }. */
export function playScript(text, opts = {}) {
  const steps = plan(text);
  const runner = new Runner(opts);
  const output = replay(text, runner.run(steps));
  return { output, late: runner.late, runner, emulatable: emulatable(parse(text)) };
}

export { MS };
