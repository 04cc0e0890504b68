// The RP2040's I2C block (Synopsys DW_apb_i2c) in target (slave) mode, from the RP2040
// datasheet's I2C chapter (§4.3: "Slave mode operation", the register list and each
// register's description). rp2040js models the block as a bus controller only; this subclass
// of its `RPI2C` takes over the registers whenever IC_CON selects target mode (MASTER_MODE 0,
// IC_SLAVE_DISABLE 0) and is driven, bit phase by bit phase, by the bus master of `bus.js`.
//
// What is modelled: address match against IC_SAR (7-bit) and the general call (IC_ACK_GENERAL_CALL);
// the 16-entry RX and TX FIFOs through IC_DATA_CMD, with FIRST_DATA_BYTE (bit 11) on the first
// byte after each address; RX_FULL (level > IC_RX_TL) and TX_EMPTY (level <= IC_TX_TL) as
// levels; RD_REQ with SCL held until the TX FIFO has a byte and RD_REQ is cleared (raised again
// if it is cleared with the FIFO still empty); RX_DONE on the master's NACK; TX_ABRT with
// ABRT_SLVFLUSH_TXFIFO (a read request finding stale bytes: they are flushed, and the FIFO stays
// flushed until IC_CLR_TX_ABRT is read) and ABRT_SLVRD_INTX (CMD = 1 written in target mode);
// START_DET, RESTART_DET (a repeated START while addressed), STOP_DET (with
// STOP_DET_IFADDRESSED); RX_OVER, or SCL held with RX_FIFO_FULL_HLD_CTRL, when a byte arrives
// with the RX FIFO full; RX_UNDER, TX_OVER; IC_SLV_DATA_NACK_ONLY (data bytes NACKed, not
// stored); IC_STATUS, IC_TXFLR / IC_RXFLR, IC_INTR_MASK / IC_INTR_STAT / IC_RAW_INTR_STAT, every
// clear register, IC_TX_ABRT_SOURCE (with TX_FLUSH_CNT), IC_ENABLE / IC_ENABLE_STATUS; IC_CON
// and IC_SAR writable only while disabled; the block held at its reset values while its
// RESETS bit is set.
//
// Not modelled: 10-bit addressing, DMA, spike suppression, SDA hold/setup timing (the bus
// master works at bit-phase granularity), arbitration.

import { RPI2C } from 'rp2040js';

// Register offsets (datasheet §4.3.17, List of Registers).
export const IC_CON = 0x00;
export const IC_TAR = 0x04;
export const IC_SAR = 0x08;
export const IC_DATA_CMD = 0x10;
export const IC_INTR_STAT = 0x2c;
export const IC_INTR_MASK = 0x30;
export const IC_RAW_INTR_STAT = 0x34;
export const IC_RX_TL = 0x38;
export const IC_TX_TL = 0x3c;
export const IC_CLR_INTR = 0x40;
export const IC_CLR_RX_UNDER = 0x44;
export const IC_CLR_RX_OVER = 0x48;
export const IC_CLR_TX_OVER = 0x4c;
export const IC_CLR_RD_REQ = 0x50;
export const IC_CLR_TX_ABRT = 0x54;
export const IC_CLR_RX_DONE = 0x58;
export const IC_CLR_ACTIVITY = 0x5c;
export const IC_CLR_STOP_DET = 0x60;
export const IC_CLR_START_DET = 0x64;
export const IC_CLR_GEN_CALL = 0x68;
export const IC_ENABLE = 0x6c;
export const IC_STATUS = 0x70;
export const IC_TXFLR = 0x74;
export const IC_RXFLR = 0x78;
export const IC_TX_ABRT_SOURCE = 0x80;
export const IC_SLV_DATA_NACK_ONLY = 0x84;
export const IC_ACK_GENERAL_CALL = 0x98;
export const IC_ENABLE_STATUS = 0x9c;
export const IC_CLR_RESTART_DET = 0xa8;

// IC_CON bits.
export const CON_MASTER_MODE = 1 << 0;
export const CON_SLAVE_DISABLE = 1 << 6;
export const CON_STOP_DET_IFADDRESSED = 1 << 7;
export const CON_RX_FIFO_FULL_HLD_CTRL = 1 << 9;
const CON_RESET = 0x65;

// IC_RAW_INTR_STAT / IC_INTR_STAT / IC_INTR_MASK bits.
export const RX_UNDER = 1 << 0;
export const RX_OVER = 1 << 1;
export const RX_FULL = 1 << 2;
export const TX_OVER = 1 << 3;
export const TX_EMPTY = 1 << 4;
export const RD_REQ = 1 << 5;
export const TX_ABRT = 1 << 6;
export const RX_DONE = 1 << 7;
export const ACTIVITY = 1 << 8;
export const STOP_DET = 1 << 9;
export const START_DET = 1 << 10;
export const GEN_CALL = 1 << 11;
export const RESTART_DET = 1 << 12;
const INTR_MASK_RESET = 0x8ff;

// IC_DATA_CMD bits.
export const DATA_CMD = 1 << 8;
export const FIRST_DATA_BYTE = 1 << 11;

// IC_STATUS bits.
export const ST_ACTIVITY = 1 << 0;
export const ST_TFNF = 1 << 1;
export const ST_TFE = 1 << 2;
export const ST_RFNE = 1 << 3;
export const ST_RFF = 1 << 4;
export const ST_SLV_ACTIVITY = 1 << 6;

// IC_TX_ABRT_SOURCE bits.
export const ABRT_SLVFLUSH_TXFIFO = 1 << 13;
export const ABRT_SLVRD_INTX = 1 << 15;
const TX_FLUSH_CNT_SHIFT = 23;

// IC_ENABLE_STATUS bits.
const EN_IC_EN = 1 << 0;
const EN_SLV_DISABLED_WHILE_BUSY = 1 << 1;
const EN_SLV_RX_DATA_LOST = 1 << 2;

const FIFO_DEPTH = 16;

/** The target's bus state. */
export const Slave = Object.freeze({
  Idle: 'idle', // no transaction, or one addressed to another device
  Address: 'address', // a START seen, the address byte coming
  Rx: 'rx', // addressed for a write (or a general call)
  Tx: 'tx', // addressed for a read
  TxDone: 'tx-done', // the master NACKed the last byte read; STOP or repeated START next
  Other: 'other', // the transaction is for another address
});

export class I2CTarget extends RPI2C {
  constructor(rp2040, name, irq) {
    super(rp2040, name, irq);
    /** Called (once) when a held SCL may be released: set by the bus master. */
    this.waiter = null;
    /** RD_REQ timings, for the report: { rdReq: ns, filled: ns|null, released: ns|null }. */
    this.readRequests = [];
    /** Events on the bus side, for tests: [{ at, what, ... }] (only when `trace` is set). */
    this.trace = null;
    this.inReset = false;
    this.resetTarget();
  }

  /** Every register at its reset value, FIFOs empty, the bus state idle. */
  resetTarget() {
    this.con = CON_RESET;
    this.sar = 0x55;
    this.en = 0;
    this.enStatusBits = 0;
    this.mask = INTR_MASK_RESET;
    this.raw = 0; // the latched bits (RX_FULL and TX_EMPTY are levels, computed)
    this.rxTl = 0;
    this.txTl = 0;
    this.abrtSource = 0;
    this.nackOnly = 0;
    this.ackGenCall = 1;
    this.regs = new Map(); // timing and DMA registers: stored, not acted on
    this.rx = [];
    this.tx = [];
    this.txFlushed = false;
    this.state = Slave.Idle;
    this.addressed = false;
    this.firstByte = false;
    this.hold = null; // 'rd' (waiting for a TX byte) or 'rx' (waiting for RX FIFO space)
    this.pendingRead = null;
  }

  get now() {
    return this.rp2040.clock.nanos;
  }

  log(what, extra = {}) {
    if (this.trace) this.trace.push({ at: this.now, what, ...extra });
  }

  /** True while IC_CON selects target mode (the registers are this model's). */
  get targetMode() {
    return !(this.con & CON_MASTER_MODE);
  }

  /** True when the target takes part in bus traffic. */
  get active() {
    return !this.inReset && (this.en & 1) && !(this.con & CON_MASTER_MODE) && !(this.con & CON_SLAVE_DISABLE);
  }

  get rawStatus() {
    let r = this.raw;
    if (this.en & 1) {
      if (this.rx.length > this.rxTl) r |= RX_FULL;
      if (this.tx.length <= this.txTl) r |= TX_EMPTY;
    }
    return r;
  }

  get intrStatus() {
    return this.rawStatus & this.mask;
  }

  /** Recomputes the interrupt line and releases a held SCL whose condition has cleared. */
  update() {
    this.rp2040.setInterrupt(this.irq, this.intrStatus !== 0);
    if (this.hold === 'rd') {
      if (!this.active || this.state !== Slave.Tx) {
        this.release();
      } else if (this.tx.length > 0 && !this.txFlushed && !(this.raw & RD_REQ)) {
        this.release();
      } else if (this.tx.length === 0 && !(this.raw & RD_REQ)) {
        // RD_REQ cleared with nothing to send: the request stands.
        this.raiseReadRequest();
      }
    } else if (this.hold === 'rx') {
      if (!this.active || this.state !== Slave.Rx || this.rx.length < FIFO_DEPTH) this.release();
    }
  }

  raiseReadRequest() {
    this.raw |= RD_REQ;
    this.pendingRead = { rdReq: this.now, filled: null, released: null };
    this.readRequests.push(this.pendingRead);
    this.log('rd_req');
    this.rp2040.setInterrupt(this.irq, this.intrStatus !== 0);
  }

  release() {
    const w = this.waiter;
    if (this.hold === 'rd' && this.pendingRead) this.pendingRead.released = this.now;
    this.hold = null;
    this.waiter = null;
    if (w) w();
  }

  /** The block's RESETS bit: while set, every register reads and stays at its reset value. */
  setReset(on) {
    if (on && !this.inReset) {
      this.inReset = true;
      const w = this.waiter;
      this.resetTarget();
      this.update();
      this.waiter = null;
      if (w) w(); // a held SCL is let go: the bus sees the target gone
    } else if (!on) {
      this.inReset = false;
    }
  }

  // ---- the bus side, called by the master at each bit phase ----

  /** A START (or, with `repeated`, a repeated START: no STOP since the last START). */
  busStart(repeated) {
    if (!this.active) return;
    this.raw |= START_DET;
    if (repeated && this.addressed) this.raw |= RESTART_DET;
    this.log(repeated ? 'restart' : 'start');
    this.state = Slave.Address;
    this.update();
  }

  /** The address byte (7-bit `addr`, `read` = R/W bit) at its ACK clock: returns the ACK. */
  busAddress(addr, read) {
    if (!this.active || this.state !== Slave.Address) {
      this.state = Slave.Other;
      return false;
    }
    const general = addr === 0 && !read && (this.ackGenCall & 1);
    if (!general && addr !== (this.sar & 0x7f)) {
      this.state = Slave.Other;
      this.log('other-address', { addr });
      return false;
    }
    this.addressed = true;
    this.raw |= ACTIVITY;
    if (general) this.raw |= GEN_CALL;
    this.log('address', { addr, read });
    if (read) {
      this.state = Slave.Tx;
      if (this.tx.length > 0) {
        // "Slave has received a read command and some data exists in the TX FIFO, so the
        // slave issues a TX_ABRT interrupt to flush old data in TX FIFO."
        this.abrtSource = ABRT_SLVFLUSH_TXFIFO | (this.tx.length << TX_FLUSH_CNT_SHIFT);
        this.tx = [];
        this.txFlushed = true;
        this.raw |= TX_ABRT;
        this.log('tx_abrt-slvflush');
      }
    } else {
      this.state = Slave.Rx;
      this.firstByte = true;
    }
    this.update();
    return true;
  }

  /**
   * A data byte written by the master, at its ACK clock: 'ack', 'nack', or 'hold' (the RX FIFO
   * is full and RX_FIFO_FULL_HLD_CTRL is set: SCL is held; `waiter` is called when there is
   * room, and the master offers the byte again).
   */
  busWriteByte(byte) {
    if (!this.active || this.state !== Slave.Rx) return 'nack';
    if (this.nackOnly & 1) {
      this.log('nack-only', { byte });
      return 'nack';
    }
    if (this.rx.length >= FIFO_DEPTH) {
      if (this.con & CON_RX_FIFO_FULL_HLD_CTRL) {
        this.hold = 'rx';
        this.log('hold-rx');
        return 'hold';
      }
      this.raw |= RX_OVER;
      this.update();
      return 'ack';
    }
    this.rx.push(byte | (this.firstByte ? FIRST_DATA_BYTE : 0));
    this.firstByte = false;
    this.log('rx', { byte });
    this.update();
    return 'ack';
  }

  /**
   * The target's turn to send a byte: the byte, or null when SCL is held (RD_REQ raised, or
   * still standing); `waiter` is called when the firmware has filled the TX FIFO and cleared
   * RD_REQ, and the master asks again.
   */
  busReadByte() {
    if (!this.active || this.state !== Slave.Tx) return 0xff; // nobody drives SDA
    if (this.tx.length > 0 && !this.txFlushed && !(this.raw & RD_REQ)) {
      const byte = this.tx.shift();
      this.log('tx', { byte });
      this.update();
      return byte;
    }
    this.hold = 'rd';
    if (!(this.raw & RD_REQ)) this.raiseReadRequest();
    this.update();
    return this.hold === 'rd' ? null : this.busReadByte();
  }

  /** The master's ACK (true) or NACK (false) after a byte read. */
  busMasterAck(ack) {
    if (this.state !== Slave.Tx) return;
    if (!ack) {
      this.raw |= RX_DONE;
      this.state = Slave.TxDone;
      this.log('rx_done');
      this.update();
    }
  }

  /** A STOP. */
  busStop() {
    if (!this.active) return;
    if (!(this.con & CON_STOP_DET_IFADDRESSED) || this.addressed) this.raw |= STOP_DET;
    this.log('stop');
    this.state = Slave.Idle;
    this.addressed = false;
    this.update();
  }

  // ---- the register side ----

  clear(bits) {
    const was = this.raw & bits ? 1 : 0;
    this.raw &= ~bits;
    this.update();
    return was;
  }

  readUint32(offset) {
    if (this.inReset) return 0;
    switch (offset) {
      case IC_CON:
        return this.con;
      case IC_SAR:
        return this.sar;
      case IC_INTR_MASK:
        return this.mask;
      case IC_ENABLE:
        return this.en;
      case IC_ENABLE_STATUS:
        return (this.en & 1 ? EN_IC_EN : 0) | this.enStatusBits;
      case IC_SLV_DATA_NACK_ONLY:
        return this.nackOnly;
      case IC_ACK_GENERAL_CALL:
        return this.ackGenCall;
    }
    if (!this.targetMode) return super.readUint32(offset);
    switch (offset) {
      case IC_DATA_CMD: {
        if (this.rx.length === 0) {
          this.raw |= RX_UNDER;
          this.update();
          return 0;
        }
        const v = this.rx.shift();
        this.update();
        return v;
      }
      case IC_INTR_STAT:
        return this.intrStatus;
      case IC_RAW_INTR_STAT:
        return this.rawStatus;
      case IC_RX_TL:
        return this.rxTl;
      case IC_TX_TL:
        return this.txTl;
      case IC_CLR_INTR:
        this.abrtSource = 0;
        if (this.raw & TX_ABRT) this.txFlushed = false;
        return this.clear(
          RX_UNDER | RX_OVER | TX_OVER | RD_REQ | TX_ABRT | RX_DONE | ACTIVITY | STOP_DET | START_DET | GEN_CALL | RESTART_DET,
        );
      case IC_CLR_RX_UNDER:
        return this.clear(RX_UNDER);
      case IC_CLR_RX_OVER:
        return this.clear(RX_OVER);
      case IC_CLR_TX_OVER:
        return this.clear(TX_OVER);
      case IC_CLR_RD_REQ:
        return this.clear(RD_REQ);
      case IC_CLR_TX_ABRT:
        this.abrtSource = 0;
        this.txFlushed = false;
        return this.clear(TX_ABRT);
      case IC_CLR_RX_DONE:
        return this.clear(RX_DONE);
      case IC_CLR_ACTIVITY:
        return this.clear(ACTIVITY);
      case IC_CLR_STOP_DET:
        return this.clear(STOP_DET);
      case IC_CLR_START_DET:
        return this.clear(START_DET);
      case IC_CLR_GEN_CALL:
        return this.clear(GEN_CALL);
      case IC_CLR_RESTART_DET:
        return this.clear(RESTART_DET);
      case IC_STATUS: {
        const busy = this.active && this.state !== Slave.Idle && this.state !== Slave.Other;
        return (
          (busy ? ST_ACTIVITY | ST_SLV_ACTIVITY : 0) |
          (this.tx.length < FIFO_DEPTH ? ST_TFNF : 0) |
          (this.tx.length === 0 ? ST_TFE : 0) |
          (this.rx.length > 0 ? ST_RFNE : 0) |
          (this.rx.length === FIFO_DEPTH ? ST_RFF : 0)
        );
      }
      case IC_TXFLR:
        return this.tx.length;
      case IC_RXFLR:
        return this.rx.length;
      case IC_TX_ABRT_SOURCE:
        return this.abrtSource;
      case IC_TAR:
        return this.targetAddress;
    }
    return this.regs.get(offset) ?? super.readUint32(offset);
  }

  writeUint32(offset, value) {
    if (this.inReset) return;
    switch (offset) {
      case IC_CON:
        if (this.en & 1) {
          this.warn('IC_CON written while enabled: ignored (datasheet: only while IC_ENABLE is 0)');
          return;
        }
        this.con = value & 0x7ff;
        super.writeUint32(offset, value); // the controller side keeps its copy
        return;
      case IC_SAR:
        if (this.en & 1) {
          this.warn('IC_SAR written while enabled: ignored');
          return;
        }
        this.sar = value & 0x3ff;
        return;
      case IC_INTR_MASK:
        this.mask = value & 0x1fff;
        this.update();
        return;
      case IC_SLV_DATA_NACK_ONLY:
        this.nackOnly = value & 1;
        return;
      case IC_ACK_GENERAL_CALL:
        this.ackGenCall = value & 1;
        return;
      case IC_ENABLE:
        if (!this.targetMode) {
          this.en = value & 7;
          super.writeUint32(offset, value);
          return;
        }
        if ((this.en & 1) && !(value & 1)) this.disable();
        this.en = value & 7;
        this.update();
        return;
    }
    if (!this.targetMode) {
      super.writeUint32(offset, value);
      return;
    }
    switch (offset) {
      case IC_DATA_CMD:
        if (value & DATA_CMD) {
          // "the processor side responds to a slave mode request for data ... and user writes
          // a 1 in CMD (bit 8)"
          this.abrtSource = ABRT_SLVRD_INTX;
          this.raw |= TX_ABRT;
          this.txFlushed = true;
          this.tx = [];
          this.update();
          return;
        }
        if (this.txFlushed) return; // flushed until IC_CLR_TX_ABRT is read
        if (this.tx.length >= FIFO_DEPTH) {
          this.raw |= TX_OVER;
        } else {
          this.tx.push(value & 0xff);
          if (this.pendingRead && this.pendingRead.filled === null) this.pendingRead.filled = this.now;
        }
        this.update();
        return;
      case IC_RX_TL:
        this.rxTl = Math.min(value & 0xff, FIFO_DEPTH - 1);
        this.update();
        return;
      case IC_TX_TL:
        this.txTl = Math.min(value & 0xff, FIFO_DEPTH - 1);
        this.update();
        return;
      default:
        this.regs.set(offset, value >>> 0);
    }
  }

  /** IC_ENABLE 1 -> 0: FIFOs flushed and held, the latched interrupts cleared, a transfer in progress aborted. */
  disable() {
    const busy = this.state === Slave.Rx || this.state === Slave.Tx || this.state === Slave.Address;
    this.enStatusBits = 0;
    if (busy) this.enStatusBits |= EN_SLV_DISABLED_WHILE_BUSY;
    if (this.state === Slave.Rx && !this.firstByte) this.enStatusBits |= EN_SLV_RX_DATA_LOST;
    this.rx = [];
    this.tx = [];
    this.txFlushed = false;
    this.raw = 0;
    this.abrtSource = 0;
    this.state = Slave.Idle;
    this.addressed = false;
  }
}
