// A minimal reader for the firmware's ELF32 (little-endian ARM): loadable segments, section
// sizes and symbols. Enough to put the image into the emulated flash and to size it.
import { readFileSync } from 'node:fs';

/** Reads `path`: { segments: [{ paddr, data }], sections: Map(name -> {addr, size}), symbols: Map(name -> addr) }. */
export function readElf(path) {
  const buf = readFileSync(path);
  const dv = new DataView(buf.buffer, buf.byteOffset, buf.byteLength);
  if (buf.readUInt32BE(0) !== 0x7f454c46 || buf[4] !== 1 || buf[5] !== 1) {
    throw new Error(`${path}: not a little-endian ELF32 file`);
  }
  const u16 = (o) => dv.getUint16(o, true);
  const u32 = (o) => dv.getUint32(o, true);
  const phoff = u32(0x1c);
  const shoff = u32(0x20);
  const phentsize = u16(0x2a);
  const phnum = u16(0x2c);
  const shentsize = u16(0x2e);
  const shnum = u16(0x30);
  const shstrndx = u16(0x32);

  const segments = [];
  for (let i = 0; i < phnum; i++) {
    const p = phoff + i * phentsize;
    const type = u32(p);
    const offset = u32(p + 4);
    const paddr = u32(p + 12);
    const filesz = u32(p + 16);
    if (type === 1 && filesz > 0) {
      segments.push({ paddr, data: buf.subarray(offset, offset + filesz) });
    }
  }

  const sh = (i) => {
    const o = shoff + i * shentsize;
    return {
      name: u32(o),
      type: u32(o + 4),
      addr: u32(o + 12),
      offset: u32(o + 16),
      size: u32(o + 20),
      link: u32(o + 24),
      entsize: u32(o + 36),
    };
  };
  const cstr = (off) => {
    let end = off;
    while (buf[end] !== 0) end++;
    return buf.toString('latin1', off, end);
  };
  const strtab = sh(shstrndx);
  const sections = new Map();
  const symbols = new Map();
  for (let i = 0; i < shnum; i++) {
    const s = sh(i);
    sections.set(cstr(strtab.offset + s.name), { addr: s.addr, size: s.size });
    if (s.type === 2 /* SHT_SYMTAB */) {
      const names = sh(s.link);
      for (let o = s.offset; o < s.offset + s.size; o += s.entsize) {
        const name = cstr(names.offset + u32(o));
        if (name) symbols.set(name, u32(o + 4));
      }
    }
  }
  return { segments, sections, symbols };
}
