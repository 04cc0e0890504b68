#!/usr/bin/env node
// Plays a virtual-hull script on the emulated RP2040 and prints what the host model prints.
//
//   node bin/hull-script.js ../scripts/estop.hull [--hz 100000|400000]
import { readFileSync } from 'node:fs';
import { playScript } from '../src/script.js';

const args = process.argv.slice(2);
const hzAt = args.indexOf('--hz');
const hz = hzAt >= 0 ? Number(args.splice(hzAt, 2)[1]) : 400_000;
if (args.length !== 1 || !(hz > 0)) {
  console.error('usage: hull-script.js SCRIPT.hull [--hz 100000|400000]');
  process.exit(2);
}
const { output, late } = playScript(readFileSync(args[0], 'utf8'), { hz });
process.stdout.write(output);
for (const l of late) console.error(`late: line ${l.line}`);
