// The I2C target model against the sequences of the RP2040 datasheet's I2C chapter (§4.3,
// "Slave mode operation": slave-receiver, slave-transmitter, bulk transfers) and its register
// descriptions. The firmware's side is played here by register accesses, as rp2040-hal's
// `i2c::peripheral` makes them; the bus side by the model's bit-phase calls.

import { test } from 'node:test';
import assert from 'node:assert/strict';
import { RP2040 } from 'rp2040js';
import * as R from '../src/i2c-target.js';

const IRQ = 23;

/** A target at 0x08, set up as `new_peripheral_event_iterator` does, and the firmware's mask. */
function setup({ con = 0 } = {}) {
  const rp = new RP2040();
  rp.logger = { debug() {}, info() {}, warn() {}, error() {} };
  const t = new R.I2CTarget(rp, 'I2C0', IRQ);
  const w = (o, v) => t.writeUint32(o, v);
  const r = (o) => t.readUint32(o);
  w(R.IC_ENABLE, 0);
  w(R.IC_SAR, 0x08);
  // fast speed (2 << 1), slave enabled, master disabled, RX hold, restart enabled
  w(R.IC_CON, (2 << 1) | R.CON_RX_FIFO_FULL_HLD_CTRL | (1 << 5) | con);
  w(R.IC_TX_TL, 0);
  w(R.IC_RX_TL, 0);
  r(R.IC_CLR_INTR);
  w(R.IC_INTR_MASK, R.RD_REQ | R.RX_FULL | R.STOP_DET);
  w(R.IC_ENABLE, 1);
  const irq = () => !!(rp.core.pendingInterrupts & (1 << IRQ));
  return { rp, t, w, r, irq };
}

test('reset values (IC_CON 0x65, IC_SAR 0x55, IC_INTR_MASK 0x8ff) and the RESETS bit', () => {
  const { t, r } = setup();
  assert.equal(r(R.IC_SAR), 0x08);
  t.setReset(true);
  assert.equal(r(R.IC_CON), 0, 'reads 0 while held in reset');
  t.setReset(false);
  assert.equal(r(R.IC_CON), 0x65);
  assert.equal(r(R.IC_SAR), 0x55);
  assert.equal(r(R.IC_INTR_MASK), 0x8ff);
  assert.equal(r(R.IC_ENABLE), 0);
  assert.equal(r(R.IC_ACK_GENERAL_CALL), 1);
});

test('IC_CON and IC_SAR are written only while the block is disabled', () => {
  const { w, r } = setup();
  w(R.IC_SAR, 0x30);
  assert.equal(r(R.IC_SAR), 0x08);
  w(R.IC_ENABLE, 0);
  w(R.IC_SAR, 0x30);
  assert.equal(r(R.IC_SAR), 0x30);
});

test('slave-receiver: a write of two bytes', () => {
  const { t, r, irq } = setup();
  assert.equal(irq(), false);
  assert.equal(r(R.IC_STATUS) & R.ST_SLV_ACTIVITY, 0);
  t.busStart(false);
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.START_DET);
  assert.equal(r(R.IC_INTR_STAT) & R.START_DET, 0, 'START_DET masked');
  assert.equal(t.busAddress(0x08, false), true, 'our address: ACK');
  assert.ok(r(R.IC_STATUS) & R.ST_SLV_ACTIVITY);
  assert.equal(t.busWriteByte(0x20), 'ack');
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.RX_FULL, 'RX_FULL: level 1 > RX_TL 0');
  assert.equal(irq(), true, 'RX_FULL unmasked: I2C0_IRQ');
  assert.equal(t.busWriteByte(0xc8), 'ack');
  assert.equal(r(R.IC_RXFLR), 2);
  t.busStop();
  assert.ok(r(R.IC_INTR_STAT) & R.STOP_DET);
  assert.ok(r(R.IC_STATUS) & R.ST_RFNE);
  assert.equal(r(R.IC_STATUS) & R.ST_SLV_ACTIVITY, 0);
  assert.equal(r(R.IC_DATA_CMD), 0x20 | R.FIRST_DATA_BYTE, 'first byte after the address');
  assert.equal(r(R.IC_DATA_CMD), 0xc8);
  assert.equal(r(R.IC_RAW_INTR_STAT) & R.RX_FULL, 0, 'RX_FULL is a level: cleared when read out');
  assert.equal(r(R.IC_DATA_CMD), 0, 'empty');
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.RX_UNDER);
  assert.equal(r(R.IC_CLR_STOP_DET), 1);
  assert.equal(r(R.IC_CLR_STOP_DET), 0);
  assert.equal(r(R.IC_CLR_RX_UNDER), 1);
  r(R.IC_CLR_START_DET);
  assert.equal(r(R.IC_INTR_STAT), 0);
  assert.equal(irq(), false);
});

test('slave-transmitter: RD_REQ holds SCL until the TX FIFO has a byte and RD_REQ is cleared', () => {
  const { t, w, r, irq } = setup();
  t.busStart(false);
  assert.equal(t.busAddress(0x08, true), true);
  let released = 0;
  t.waiter = () => released++;
  assert.equal(t.busReadByte(), null, 'SCL held');
  assert.ok(r(R.IC_INTR_STAT) & R.RD_REQ);
  assert.equal(irq(), true);
  w(R.IC_DATA_CMD, 0x21);
  assert.equal(released, 0, 'RD_REQ not yet cleared: still held');
  assert.equal(r(R.IC_TXFLR), 1);
  assert.equal(r(R.IC_CLR_RD_REQ), 1);
  assert.equal(released, 1, 'released');
  assert.equal(t.busReadByte(), 0x21);
  assert.equal(r(R.IC_TXFLR), 0);
  t.busMasterAck(false);
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.RX_DONE, 'the master NACKed the last byte');
  t.busStop();
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.STOP_DET);
  assert.equal(t.readRequests.length, 1);
});

test('RD_REQ cleared with the TX FIFO still empty is raised again, SCL still held', () => {
  const { t, w, r } = setup();
  t.busStart(false);
  t.busAddress(0x08, true);
  let released = 0;
  t.waiter = () => released++;
  assert.equal(t.busReadByte(), null);
  r(R.IC_CLR_RD_REQ);
  assert.equal(released, 0);
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.RD_REQ, 'raised again');
  w(R.IC_DATA_CMD, 0x55);
  r(R.IC_CLR_RD_REQ);
  assert.equal(released, 1);
});

test('bulk transfer: bytes already in the TX FIFO go out without another RD_REQ', () => {
  const { t, w, r } = setup();
  t.busStart(false);
  t.busAddress(0x08, true);
  t.waiter = () => {};
  assert.equal(t.busReadByte(), null);
  for (const b of [1, 2, 3]) w(R.IC_DATA_CMD, b);
  r(R.IC_CLR_RD_REQ);
  const got = [];
  for (let i = 0; i < 3; i++) {
    got.push(t.busReadByte());
    t.busMasterAck(i < 2);
  }
  assert.deepEqual(got, [1, 2, 3]);
  assert.equal(t.readRequests.length, 1);
  assert.equal(r(R.IC_RAW_INTR_STAT) & R.RD_REQ, 0);
});

test('combined write, repeated START, read: RESTART_DET, START_DET, FIRST_DATA_BYTE', () => {
  const { t, w, r } = setup();
  t.busStart(false);
  t.busAddress(0x08, false);
  t.busWriteByte(0xf0);
  r(R.IC_CLR_START_DET);
  t.busStart(true);
  const raw = r(R.IC_RAW_INTR_STAT);
  assert.ok(raw & R.RESTART_DET, 'repeated START while addressed');
  assert.ok(raw & R.START_DET);
  assert.equal(raw & R.STOP_DET, 0, 'no STOP in between');
  assert.equal(t.busAddress(0x08, true), true);
  t.waiter = () => {};
  assert.equal(t.busReadByte(), null);
  assert.equal(r(R.IC_DATA_CMD), 0xf0 | R.FIRST_DATA_BYTE, 'the write part is in the RX FIFO');
  w(R.IC_DATA_CMD, 0x33);
  r(R.IC_CLR_RD_REQ);
  assert.equal(t.busReadByte(), 0x33);
  t.busMasterAck(false);
  t.busStop();
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.STOP_DET);
  assert.equal(r(R.IC_CLR_RESTART_DET), 1);
});

test('a read NACKed early: the rest stays until the next read request flushes it (TX_ABRT, SLVFLUSH)', () => {
  const { t, w, r } = setup();
  t.busStart(false);
  t.busAddress(0x08, true);
  t.waiter = () => {};
  t.busReadByte();
  for (const b of [0xa, 0xb, 0xc, 0xd]) w(R.IC_DATA_CMD, b);
  r(R.IC_CLR_RD_REQ);
  assert.equal(t.busReadByte(), 0xa);
  t.busMasterAck(false); // the master wanted one byte
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.RX_DONE);
  t.busStop();
  assert.equal(r(R.IC_TXFLR), 3, 'three bytes left over');
  // the next read
  t.busStart(false);
  assert.equal(t.busAddress(0x08, true), true);
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.TX_ABRT);
  const src = r(R.IC_TX_ABRT_SOURCE);
  assert.ok(src & R.ABRT_SLVFLUSH_TXFIFO);
  assert.equal(src >>> 23, 3, 'TX_FLUSH_CNT');
  assert.equal(r(R.IC_TXFLR), 0, 'flushed');
  assert.equal(t.busReadByte(), null, 'RD_REQ for the new read');
  w(R.IC_DATA_CMD, 0x77);
  assert.equal(r(R.IC_TXFLR), 0, 'held flushed until IC_CLR_TX_ABRT is read');
  assert.equal(r(R.IC_CLR_TX_ABRT), 1);
  assert.equal(r(R.IC_TX_ABRT_SOURCE), 0);
  w(R.IC_DATA_CMD, 0x77);
  r(R.IC_CLR_RD_REQ);
  assert.equal(t.busReadByte(), 0x77);
});

test('an address that is not ours: NACK, nothing stored; STOP_DET unless STOP_DET_IFADDRESSED', () => {
  for (const ifAddressed of [false, true]) {
    const { t, r } = setup({ con: ifAddressed ? R.CON_STOP_DET_IFADDRESSED : 0 });
    t.busStart(false);
    assert.ok(r(R.IC_RAW_INTR_STAT) & R.START_DET, 'START_DET for any START');
    assert.equal(t.busAddress(0x09, false), false);
    assert.equal(t.busWriteByte(0x20), 'nack', 'not addressed');
    t.busStop();
    assert.equal(r(R.IC_RXFLR), 0);
    assert.equal(!!(r(R.IC_RAW_INTR_STAT) & R.STOP_DET), !ifAddressed);
    assert.equal(r(R.IC_RAW_INTR_STAT) & R.ACTIVITY, 0);
  }
});

test('a full RX FIFO: SCL held with RX_FIFO_FULL_HLD_CTRL, else RX_OVER and the byte lost', () => {
  const { t, r } = setup();
  t.busStart(false);
  t.busAddress(0x08, false);
  for (let i = 0; i < 16; i++) assert.equal(t.busWriteByte(i), 'ack');
  assert.ok(r(R.IC_STATUS) & R.ST_RFF);
  let released = 0;
  t.waiter = () => released++;
  assert.equal(t.busWriteByte(16), 'hold');
  r(R.IC_DATA_CMD);
  assert.equal(released, 1);
  assert.equal(t.busWriteByte(16), 'ack');

  const b = setup({ con: 0 });
  b.w(R.IC_ENABLE, 0);
  b.w(R.IC_CON, 2 << 1); // no hold
  b.w(R.IC_ENABLE, 1);
  b.t.busStart(false);
  b.t.busAddress(0x08, false);
  for (let i = 0; i < 16; i++) b.t.busWriteByte(i);
  assert.equal(b.t.busWriteByte(16), 'ack', 'ACKed all the same');
  assert.ok(b.r(R.IC_RAW_INTR_STAT) & R.RX_OVER);
  assert.equal(b.r(R.IC_RXFLR), 16);
});

test('IC_SLV_DATA_NACK_ONLY: data bytes NACKed and not stored, the address still ACKed', () => {
  const { t, w, r } = setup();
  w(R.IC_SLV_DATA_NACK_ONLY, 1);
  t.busStart(false);
  assert.equal(t.busAddress(0x08, false), true);
  assert.equal(t.busWriteByte(0x20), 'nack');
  assert.equal(r(R.IC_RXFLR), 0);
});

test('CMD = 1 written in target mode: TX_ABRT with ABRT_SLVRD_INTX', () => {
  const { w, r } = setup();
  w(R.IC_DATA_CMD, 0x100);
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.TX_ABRT);
  assert.ok(r(R.IC_TX_ABRT_SOURCE) & R.ABRT_SLVRD_INTX);
  assert.equal(r(R.IC_TXFLR), 0);
});

test('disabling mid-transfer: FIFOs flushed, SLV_DISABLED_WHILE_BUSY and SLV_RX_DATA_LOST, a held SCL let go', () => {
  const { t, w, r } = setup();
  t.busStart(false);
  t.busAddress(0x08, false);
  t.busWriteByte(1);
  w(R.IC_ENABLE, 0);
  assert.equal(r(R.IC_RXFLR), 0);
  assert.equal(r(R.IC_ENABLE_STATUS), 0b110);
  assert.equal(t.busWriteByte(2), 'nack');
  w(R.IC_ENABLE, 1);
  t.busStart(false);
  t.busAddress(0x08, true);
  let released = 0;
  t.waiter = () => released++;
  t.busReadByte();
  t.setReset(true);
  assert.equal(released, 1, 'reset lets SCL go');
});

test('TX_EMPTY is a level: at or below IC_TX_TL', () => {
  const { w, r } = setup();
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.TX_EMPTY);
  w(R.IC_TX_TL, 1);
  w(R.IC_DATA_CMD, 1);
  assert.ok(r(R.IC_RAW_INTR_STAT) & R.TX_EMPTY, 'level 1 <= TX_TL 1');
  w(R.IC_DATA_CMD, 2);
  assert.equal(r(R.IC_RAW_INTR_STAT) & R.TX_EMPTY, 0);
});
