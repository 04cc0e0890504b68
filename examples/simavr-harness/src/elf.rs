//! The few facts the harness needs from the firmware's ELF: symbol addresses and section sizes
//! (a minimal ELF32 reader: no dependency).

use std::collections::HashMap;

/// Symbols and allocated sections of an ELF32 little-endian file.
pub struct Elf {
    /// name -> (value, size)
    pub symbols: HashMap<String, (u32, u32)>,
    /// name -> (address, size) of every section
    pub sections: Vec<(String, u32, u32)>,
}

fn u16le(b: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([b[o], b[o + 1]])
}
fn u32le(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}
fn cstr(b: &[u8], o: usize) -> String {
    let end = b[o..]
        .iter()
        .position(|&c| c == 0)
        .map_or(b.len(), |e| o + e);
    String::from_utf8_lossy(&b[o..end]).into_owned()
}

impl Elf {
    /// Reads `path`.
    pub fn read(path: &std::path::Path) -> std::io::Result<Elf> {
        let b = std::fs::read(path)?;
        let bad = |m: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, m.to_string());
        if b.len() < 52 || &b[..4] != b"\x7fELF" || b[4] != 1 || b[5] != 1 {
            return Err(bad("not an ELF32 little-endian file"));
        }
        let shoff = u32le(&b, 32) as usize;
        let shentsize = u16le(&b, 46) as usize;
        let shnum = u16le(&b, 48) as usize;
        let shstrndx = u16le(&b, 50) as usize;
        let sh = |i: usize| shoff + i * shentsize;
        let shstr_off = u32le(&b, sh(shstrndx) + 16) as usize;
        let mut sections = Vec::new();
        let mut symbols = HashMap::new();
        for i in 0..shnum {
            let h = sh(i);
            let name = cstr(&b, shstr_off + u32le(&b, h) as usize);
            let kind = u32le(&b, h + 4);
            let addr = u32le(&b, h + 12);
            let off = u32le(&b, h + 16) as usize;
            let size = u32le(&b, h + 20);
            let link = u32le(&b, h + 24) as usize;
            sections.push((name, addr, size));
            if kind == 2 {
                // SHT_SYMTAB
                let str_off = u32le(&b, sh(link) + 16) as usize;
                for s in (off..off + size as usize).step_by(16) {
                    let n = cstr(&b, str_off + u32le(&b, s) as usize);
                    symbols.insert(n, (u32le(&b, s + 4), u32le(&b, s + 8)));
                }
            }
        }
        Ok(Elf { symbols, sections })
    }

    /// A data-space address (SRAM symbols are at 0x800000 + address in AVR ELFs).
    pub fn data_addr(&self, name: &str) -> Option<u16> {
        self.symbols.get(name).map(|&(v, _)| (v & 0xFFFF) as u16)
    }

    /// Size of a section, 0 when absent.
    pub fn section_size(&self, name: &str) -> u32 {
        self.sections
            .iter()
            .find(|s| s.0 == name)
            .map_or(0, |s| s.2)
    }
}
