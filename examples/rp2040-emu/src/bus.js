// The I2C bus master (a Raspberry Pi, as the tests play it), at bit-phase granularity on the
// emulated chip's clock, driving the I2C target model of `i2c-target.js`.
//
// Timing per bit period T = 1 / f_SCL: START, then T/2 to the first bit; a byte is 8 T and its
// ACK bit 1 T (the ACK is decided at the start of the ACK bit); STOP T/2 after the last ACK
// bit; then the bus free time t_BUF (4.7 µs at 100 kHz, 1.3 µs at 400 kHz, I2C-bus
// specification UM10204 table 10) before the next START. Where the target holds SCL the
// master waits (clock stretching) and the time is recorded.
//
// A transaction is a list of segments joined by repeated STARTs: { w: [bytes] } or { r: n }.
// `abandon: k` leaves the bus after k bytes of the last segment: no STOP, SCL and SDA released.

/** Bus free time between a STOP and the next START (ns). */
export function tBuf(hz) {
  return hz > 100_000 ? 1300 : 4700;
}

export class I2cMaster {
  /** @param {import('./chip.js').Chip} chip @param {number} hz SCL frequency */
  constructor(chip, hz) {
    this.chip = chip;
    this.hz = hz;
    this.T = 1e9 / hz;
    /** A START without a STOP since: the next START is a repeated one to the target. */
    this.busBusy = false;
    this.queue = [];
    this.current = null;
    this.results = [];
    /** SCL held by the target: [{ start, end, kind }] (ns, global time). */
    this.stretches = [];
    // A chip reset (the watchdog) ends whatever was on the bus.
    chip.onChip.push(() => {
      if (this.current && this.current.r) this.current.r.lostToReset = true;
      for (const q of this.queue) q.r.lostToReset = true;
      this.current = null;
      this.queue = [];
      this.busBusy = false;
    });
  }

  get target() {
    return this.chip.i2c;
  }

  get idle() {
    return this.current === null && this.queue.length === 0;
  }

  /**
   * Queues transactions to run back to back (t_BUF apart, or `gapNs` when given), the first at
   * global time `atNs` (default: now). Returns their result objects, filled in as they run.
   */
  send(txs, { atNs = null, gapNs = null } = {}) {
    const out = [];
    for (const tx of txs) {
      const r = { tx, start: null, stop: null, acked: [], nack: null, data: [], done: false };
      out.push(r);
      this.queue.push({ tx, r, gapNs });
    }
    if (this.current === null) this.kickAt(atNs ?? this.chip.now);
    return out;
  }

  kickAt(atNs) {
    this.current = { placeholder: true };
    this.schedule(Math.max(0, atNs - this.chip.now), () => this.next());
  }

  schedule(ns, fn) {
    const rp = this.chip.rp;
    const alarm = rp.clock.createAlarm(() => {
      if (this.chip.rp === rp) fn(); // a chip reset drops what was scheduled on the old one
    });
    alarm.schedule(ns);
  }

  next() {
    const item = this.queue.shift();
    if (!item) {
      this.current = null;
      return;
    }
    this.current = item;
    item.gen = this.transfer(item.tx, item.r);
    this.step();
  }

  step(value) {
    const item = this.current;
    const { value: y, done } = item.gen.next(value);
    if (done) {
      item.r.done = true;
      this.results.push(item.r);
      const gap = item.gapNs ?? tBuf(this.hz);
      this.current = null;
      if (this.queue.length) {
        this.current = { placeholder: true };
        this.schedule(gap, () => {
          this.current = null;
          this.next();
        });
      }
      return;
    }
    if (y.wait !== undefined) {
      this.schedule(y.wait, () => this.step());
    } else if (y.hold) {
      // SCL held by the target until it lets go (its `waiter`).
      const s = { start: this.chip.now, end: null, kind: y.hold };
      this.stretches.push(s);
      this.target.waiter = () => {
        s.end = this.chip.now;
        this.schedule(0, () => this.step());
      };
    }
  }

  *transfer(tx, r) {
    const T = this.T;
    const t = this.target;
    r.start = this.chip.now;
    const segs = tx.segments;
    for (let si = 0; si < segs.length; si++) {
      const seg = segs[si];
      const last = si === segs.length - 1;
      if (si > 0) yield { wait: T / 2 };
      t.busStart(si > 0 || this.busBusy);
      this.busBusy = true;
      yield { wait: T / 2 + 8 * T };
      const read = seg.r !== undefined;
      const ack = t.busAddress(tx.addr, read);
      yield { wait: T };
      if (!ack) {
        r.nack = { segment: si, byte: -1 };
        break;
      }
      const abandonAt = last && tx.abandon !== undefined ? tx.abandon : Infinity;
      if (!read) {
        let nacked = false;
        for (let i = 0; i < seg.w.length; i++) {
          if (i >= abandonAt) {
            r.abandoned = true;
            return; // no STOP: the bus is left as it is
          }
          yield { wait: 8 * T };
          let a = t.busWriteByte(seg.w[i]);
          while (a === 'hold') {
            yield { hold: 'rx' };
            a = t.busWriteByte(seg.w[i]);
          }
          yield { wait: T };
          if (a !== 'ack') {
            r.nack = { segment: si, byte: i };
            nacked = true;
            break;
          }
          r.acked.push(seg.w[i]);
        }
        if (nacked) break;
        if (abandonAt <= seg.w.length) {
          r.abandoned = true;
          return;
        }
      } else {
        for (let i = 0; i < seg.r; i++) {
          if (i >= abandonAt) {
            r.abandoned = true;
            return;
          }
          let b = t.busReadByte();
          while (b === null) {
            yield { hold: 'rd' };
            b = t.busReadByte();
          }
          yield { wait: 8 * T };
          r.data.push(b);
          t.busMasterAck(i < seg.r - 1);
          yield { wait: T };
        }
      }
    }
    yield { wait: T / 2 };
    t.busStop();
    this.busBusy = false;
    r.stop = this.chip.now;
  }
}

/** A write transaction. */
export function write(addr, bytes) {
  return { addr, segments: [{ w: [...bytes] }] };
}
/** A read transaction of `n` bytes. */
export function read(addr, n) {
  return { addr, segments: [{ r: n }] };
}
/** Write, repeated START, read `n`, STOP. */
export function writeRead(addr, bytes, n) {
  return { addr, segments: [{ w: [...bytes] }, { r: n }] };
}
