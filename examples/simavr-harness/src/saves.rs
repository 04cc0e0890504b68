//! A static check of the TWI interrupt's register saves, from the firmware's disassembly.
//!
//! The asm front end (`__vector_24`) calls a C-ABI body per TWI status, and before each call
//! it pushes only the call-clobbered registers that body may touch (r24 and r25 it keeps in
//! GPIOR0/GPIOR2 anyway). Which registers those are is the compiler's choice, so this module
//! reads them back from `avr-objdump -d`: for each `call` in the vector, the registers pushed
//! just before it (the save list), and every register the called body, and whatever it calls
//! in turn, names. A call-clobbered register named but not saved would be a corrupted main
//! loop, and fails the check; so does r1 named without being cleared first (C code reads it as
//! zero, and the main loop's `mul` leaves other values in it).
//!
//! Conservative: a register the code only reads counts as used, and so does every register of
//! an instruction that names a pair (`movw`, `adiw`, `sbiw`) or a pointer (X, Y, Z).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// The registers a C function may change without restoring them (avr-gcc's ABI).
pub const CALL_CLOBBERED: [u8; 14] = [0, 1, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 30, 31];

/// The front end keeps these itself (GPIOR0, GPIOR2), for every status.
pub const KEPT: [u8; 2] = [24, 25];

struct Insn {
    addr: u32,
    op: String,
    args: String,
}

struct Func {
    name: String,
    start: u32,
    insns: Vec<Insn>,
}

/// One body the front end calls: what it saves and what the body may touch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BodySaves {
    /// The body's symbol.
    pub body: String,
    /// Registers pushed before the call.
    pub saved: BTreeSet<u8>,
    /// r1 cleared after it was pushed.
    pub r1_cleared: bool,
    /// Call-clobbered registers the body and its callees name.
    pub used: BTreeSet<u8>,
}

impl BodySaves {
    /// Call-clobbered registers the body may change that nobody saved.
    pub fn unsaved(&self) -> BTreeSet<u8> {
        self.used
            .iter()
            .copied()
            .filter(|r| !self.saved.contains(r) && !KEPT.contains(r))
            .collect()
    }

    /// Registers saved that the body does not use: cycles spent for nothing (4 each), not an
    /// error.
    pub fn unused(&self) -> BTreeSet<u8> {
        self.saved
            .iter()
            .copied()
            .filter(|r| !self.used.contains(r))
            .collect()
    }

    /// True when the saves cover the body (r1 cleared if the body uses it).
    pub fn ok(&self) -> bool {
        self.unsaved().is_empty() && (!self.used.contains(&1) || self.r1_cleared)
    }
}

fn disassemble(elf: &Path) -> Result<Vec<Func>, String> {
    let out = Command::new("avr-objdump")
        .args(["-d", "--no-show-raw-insn"])
        .arg(elf)
        .output()
        .map_err(|e| format!("avr-objdump: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "avr-objdump failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut funcs: Vec<Func> = Vec::new();
    for line in text.lines() {
        if let Some(head) = line.strip_suffix(">:") {
            if let Some((addr, name)) = head.split_once(" <") {
                if let Ok(start) = u32::from_str_radix(addr.trim(), 16) {
                    funcs.push(Func {
                        name: name.to_string(),
                        start,
                        insns: Vec::new(),
                    });
                }
            }
            continue;
        }
        let Some((addr, rest)) = line.trim_start().split_once(":\t") else {
            continue;
        };
        let Ok(addr) = u32::from_str_radix(addr, 16) else {
            continue;
        };
        let rest = rest.split(';').next().unwrap_or("").trim();
        let (op, args) = rest.split_once('\t').unwrap_or((rest, ""));
        if let Some(f) = funcs.last_mut() {
            f.insns.push(Insn {
                addr,
                op: op.trim().to_string(),
                args: args.trim().to_string(),
            });
        }
    }
    Ok(funcs)
}

/// The registers an instruction names, pairs and pointers widened (see the module docs).
fn regs_of(insn: &Insn) -> BTreeSet<u8> {
    let mut set = BTreeSet::new();
    let pair = matches!(insn.op.as_str(), "movw" | "adiw" | "sbiw");
    for tok in insn.args.split(|c: char| c == ',' || c.is_whitespace()) {
        let tok = tok.trim_matches(|c| c == '+' || c == '-');
        let base = tok.split('+').next().unwrap_or("");
        if let Some(n) = base.strip_prefix('r').and_then(|n| n.parse::<u8>().ok()) {
            set.insert(n);
            if pair {
                set.insert(n + 1);
            }
        }
        match base {
            "X" => set.extend([26, 27]),
            "Y" => set.extend([28, 29]),
            "Z" => set.extend([30, 31]),
            _ => {}
        }
    }
    match insn.op.as_str() {
        "mul" | "muls" | "mulsu" | "fmul" | "fmuls" | "fmulsu" => set.extend([0, 1]),
        "lpm" | "elpm" if insn.args.is_empty() => set.extend([0, 30, 31]),
        "spm" => set.extend([0, 1, 30, 31]),
        _ => {}
    }
    set
}

fn target_of(insn: &Insn) -> Option<u32> {
    if !matches!(insn.op.as_str(), "call" | "rcall" | "jmp" | "rjmp") {
        return None;
    }
    let a = insn.args.trim_start_matches("0x").trim_start_matches(".");
    if insn.op.starts_with('r') {
        // "rcall .+12": relative to the next instruction
        let off: i64 = insn.args.trim_start_matches('.').parse().ok()?;
        return Some((insn.addr as i64 + 2 + off) as u32);
    }
    u32::from_str_radix(a, 16).ok()
}

/// Call-clobbered registers named by the function at `start` and everything it calls or jumps
/// to outside itself; an error for an indirect call or jump (its target is unknown).
fn used_from(funcs: &[Func], start: u32) -> Result<BTreeSet<u8>, String> {
    let by_start: BTreeMap<u32, usize> = funcs
        .iter()
        .enumerate()
        .map(|(i, f)| (f.start, i))
        .collect();
    let mut used = BTreeSet::new();
    let mut seen = BTreeSet::new();
    let mut todo = vec![start];
    while let Some(s) = todo.pop() {
        if !seen.insert(s) {
            continue;
        }
        let i = *by_start
            .get(&s)
            .ok_or_else(|| format!("no function starts at {s:#x}"))?;
        let f = &funcs[i];
        let end = funcs.get(i + 1).map_or(u32::MAX, |n| n.start);
        for insn in &f.insns {
            if matches!(insn.op.as_str(), "icall" | "ijmp" | "eicall" | "eijmp") {
                return Err(format!(
                    "{}: indirect {} at {:#x}",
                    f.name, insn.op, insn.addr
                ));
            }
            used.extend(
                regs_of(insn)
                    .into_iter()
                    .filter(|r| CALL_CLOBBERED.contains(r)),
            );
            if let Some(t) = target_of(insn) {
                if t < f.start || t >= end {
                    todo.push(t);
                }
            }
        }
    }
    Ok(used)
}

/// The save list before every `call` in `vector` (the TWI front end), and what each callee
/// uses.
pub fn check(elf: &Path, vector: &str) -> Result<Vec<BodySaves>, String> {
    let funcs = disassemble(elf)?;
    let front = funcs
        .iter()
        .find(|f| f.name == vector)
        .ok_or_else(|| format!("no {vector} in {}", elf.display()))?;
    let mut out = Vec::new();
    let mut saved = BTreeSet::new();
    let mut r1_cleared = false;
    for insn in &front.insns {
        match insn.op.as_str() {
            "push" => saved.extend(regs_of(insn)),
            "eor" | "clr" if insn.args.replace(' ', "") == "r1,r1" || insn.args == "r1" => {
                r1_cleared = saved.contains(&1);
            }
            // the general body's status argument
            "mov" => {}
            "call" | "rcall" => {
                let t = target_of(insn).ok_or("call without a target")?;
                let body = funcs
                    .iter()
                    .find(|f| f.start == t)
                    .map_or(format!("{t:#x}"), |f| f.name.clone());
                out.push(BodySaves {
                    body,
                    saved: std::mem::take(&mut saved),
                    r1_cleared,
                    used: used_from(&funcs, t)?,
                });
                r1_cleared = false;
            }
            _ => {
                saved.clear();
                r1_cleared = false;
            }
        }
    }
    Ok(out)
}
