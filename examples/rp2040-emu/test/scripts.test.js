// Every shipped script the board can play prints what the host model prints (its `.expected`
// file, byte for byte) at 100 and 400 kHz, with no line late (each line's work done within
// its millisecond of the firmware's clock). Host-only scripts (`set position`, `set gps`)
// are listed and skipped.

import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readdirSync, readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { playScript, parse, emulatable } from '../src/script.js';

const dir = fileURLToPath(new URL('../../scripts/', import.meta.url));
const scripts = readdirSync(dir).filter((f) => f.endsWith('.hull')).sort();

test('the shipped scripts are there', () => {
  assert.ok(scripts.length >= 10, `${scripts.length} scripts in ${dir}`);
});

for (const file of scripts) {
  const text = readFileSync(dir + file, 'utf8');
  const playable = emulatable(parse(text));
  for (const hz of [100_000, 400_000]) {
    test(`${file} at ${hz / 1000} kHz prints what the host model prints`, { skip: !playable && 'host only (set position / set gps)' }, () => {
      const expected = readFileSync(dir + file.replace(/\.hull$/, '.expected'), 'utf8');
      const { output, late } = playScript(text, { hz });
      assert.equal(output, expected);
      assert.deepEqual(late, [], 'lines done within their millisecond');
    });
  }
}
