//! A static check of the TWI interrupt's register saves, from the firmware's disassembly.
//!
//! The asm front end (`__vector_24`) keeps r24 and r25 in GPIOR0 and GPIOR2 while it releases
//! SCL and dispatches on the status, and changes no other register and no SREG flag. It then
//! hands each status group to a body under one of two contracts, which this module reads back
//! from `avr-objdump -d`:
//!
//! - **jump** into an `extern "avr-interrupt"` body: r24 and r25 given back just before the
//!   jump, so the body's compiler-written prologue finds the interrupted code's registers and
//!   SREG. The body must save SREG and every register it and whatever it calls may change
//!   (all it names, and the call-clobbered ones its callees name), and end in `reti`.
//! - **call** of an `extern "C"` body: SREG pushed first, then every register the C ABI lets
//!   a function change (r24 and r25 aside), and r1 cleared, whatever the body uses; after it,
//!   the pops, SREG, r25 and r24 back, and `reti`.
//!
//! Neither contract depends on how the compiler allocated the bodies' registers; the check
//! confirms the front end keeps its side and the compiler its own. Conservative: a register
//! the code only reads counts as used, and so does every register of an instruction that names
//! a pair (`movw`, `adiw`, `sbiw`) or a pointer (X, Y, Z).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// The registers a C function may change without restoring them (avr-gcc's ABI).
pub const CALL_CLOBBERED: [u8; 14] = [0, 1, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 30, 31];

/// The front end keeps these itself (GPIOR0, GPIOR2), for every status.
pub const KEPT: [u8; 2] = [24, 25];

/// I/O addresses: SREG, GPIOR0 (r24), GPIOR2 (r25).
const SREG: &str = "0x3f";
const GPIOR0: &str = "0x1e";
const GPIOR2: &str = "0x2b";

struct Insn {
    addr: u32,
    op: String,
    args: String,
}

impl Insn {
    /// `args` without spaces, for exact matches such as `r24,0x3f`.
    fn a(&self) -> String {
        self.args.replace(' ', "")
    }
}

struct Func {
    name: String,
    start: u32,
    insns: Vec<Insn>,
}

/// How the front end enters a body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entry {
    /// A jump into an `extern "avr-interrupt"` body (which saves what it uses).
    Jump,
    /// A call of an `extern "C"` body (the front end saves what the C ABI lets it change).
    Call,
}

/// One body the front end enters: what is saved and what the body may touch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BodySaves {
    /// The body's symbol.
    pub body: String,
    /// Jump or call.
    pub entry: Entry,
    /// Registers saved: pushed by the front end before the call, or by the body's prologue.
    pub saved: BTreeSet<u8>,
    /// r1 cleared after it was pushed.
    pub r1_cleared: bool,
    /// SREG saved before anything changed it (the body's prologue, or the front end's first push
    /// on the call path).
    pub sreg_saved: bool,
    /// Jump: r24 and r25 given back from GPIOR0 and GPIOR2 just before the jump. Call: SREG,
    /// r25 and r24 given back after the pops, then `reti`.
    pub handed_back: bool,
    /// Jump: every exit of the body is `reti` (none is `ret`).
    pub returns_reti: bool,
    /// Registers the body may change: jump, every register it names and the call-clobbered
    /// ones its callees name; call, the call-clobbered ones it and its callees name.
    pub used: BTreeSet<u8>,
}

impl BodySaves {
    /// Registers the body may change that nobody saved.
    pub fn unsaved(&self) -> BTreeSet<u8> {
        match self.entry {
            Entry::Jump => self.used.difference(&self.saved).copied().collect(),
            // Whatever the body uses today, the C ABI lets it change all of these.
            Entry::Call => CALL_CLOBBERED
                .iter()
                .copied()
                .filter(|r| !self.saved.contains(r) && !KEPT.contains(r))
                .collect(),
        }
    }

    /// True when the body's contract holds (see the module docs).
    pub fn ok(&self) -> bool {
        let r1 = match self.entry {
            Entry::Jump => !self.used.contains(&1) || self.r1_cleared,
            Entry::Call => self.r1_cleared,
        };
        self.unsaved().is_empty()
            && r1
            && self.sreg_saved
            && self.handed_back
            && (self.entry == Entry::Call || self.returns_reti)
    }
}

/// What the front end itself does wrong, if anything: it may change only r24 and r25 (kept in
/// GPIOR0 and GPIOR2) and no SREG flag, but on the call path between SREG's copy and its
/// return, where it pushes what it changes.
pub fn front_end_faults(elf: &Path, vector: &str) -> Result<Vec<String>, String> {
    let funcs = disassemble(elf)?;
    let front = find(&funcs, vector)?;
    let mut faults = Vec::new();
    let mut in_call_block = false;
    for insn in &front.insns {
        let a = insn.a();
        if insn.op == "in" && a.ends_with(&format!(",{SREG}")) {
            in_call_block = true;
            continue;
        }
        if insn.op == "out" && a.starts_with(&format!("{SREG},")) {
            in_call_block = false;
            continue;
        }
        if in_call_block {
            continue;
        }
        if changes_flags(insn) {
            faults.push(format!(
                "{:#x}: {} {} changes SREG with SREG unsaved",
                insn.addr, insn.op, insn.args
            ));
        }
        let other: Vec<u8> = regs_of(insn)
            .into_iter()
            .filter(|r| !KEPT.contains(r))
            .collect();
        if !other.is_empty() {
            faults.push(format!(
                "{:#x}: {} {} names r{other:?}, which the front end does not keep",
                insn.addr, insn.op, insn.args
            ));
        }
    }
    Ok(faults)
}

/// Instructions that leave SREG alone (the rest change a flag, or might).
fn changes_flags(insn: &Insn) -> bool {
    !matches!(
        insn.op.as_str(),
        "in" | "out"
            | "lds"
            | "sts"
            | "ld"
            | "st"
            | "ldd"
            | "std"
            | "ldi"
            | "mov"
            | "movw"
            | "push"
            | "pop"
            | "sbrc"
            | "sbrs"
            | "sbic"
            | "sbis"
            | "sbi"
            | "cbi"
            | "cpse"
            | "rjmp"
            | "jmp"
            | "rcall"
            | "call"
            | "ret"
            | "reti"
            | "nop"
    )
}

fn find<'a>(funcs: &'a [Func], name: &str) -> Result<&'a Func, String> {
    funcs
        .iter()
        .find(|f| f.name == name)
        .ok_or_else(|| format!("no {name} in the disassembly"))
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

/// Registers named by the function at `start` (all of them, `own`: for an interrupt body; or
/// only call-clobbered ones) and the call-clobbered ones named by everything it calls or jumps
/// to outside itself; an error for an indirect call or jump (its target is unknown). Also
/// whether the function itself has a `ret`.
fn used_from(funcs: &[Func], start: u32, own: bool) -> Result<(BTreeSet<u8>, bool), String> {
    let by_start: BTreeMap<u32, usize> = funcs
        .iter()
        .enumerate()
        .map(|(i, f)| (f.start, i))
        .collect();
    let mut used = BTreeSet::new();
    let mut seen = BTreeSet::new();
    let mut todo = vec![start];
    let mut has_ret = false;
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
            if s == start && insn.op == "ret" {
                has_ret = true;
            }
            used.extend(
                regs_of(insn)
                    .into_iter()
                    .filter(|r| (own && s == start) || CALL_CLOBBERED.contains(r)),
            );
            if let Some(t) = target_of(insn) {
                if t < f.start || t >= end {
                    todo.push(t);
                }
            }
        }
    }
    Ok((used, has_ret))
}

/// The prologue of an interrupt body: the registers it pushes, whether it copies SREG to a
/// pushed register before any flag changes, and whether it clears r1 after pushing it.
fn prologue(f: &Func) -> (BTreeSet<u8>, bool, bool) {
    let mut pushed = BTreeSet::new();
    let (mut sreg, mut r1_cleared) = (false, false);
    let mut sreg_reg = None;
    for insn in &f.insns {
        let a = insn.a();
        match insn.op.as_str() {
            "push" => {
                let r = regs_of(insn);
                if sreg_reg.is_some_and(|s| r.contains(&s)) {
                    sreg = true;
                }
                pushed.extend(r);
            }
            "in" if a.ends_with(&format!(",{SREG}")) => {
                sreg_reg = regs_of(insn).into_iter().next();
            }
            "eor" | "clr" if a == "r1,r1" || a == "r1" => {
                r1_cleared = pushed.contains(&1);
            }
            _ => break,
        }
    }
    (pushed, sreg, r1_cleared)
}

/// Every body `vector` (the TWI front end) enters, by jump or by call, with what is saved and
/// what the body uses.
pub fn check(elf: &Path, vector: &str) -> Result<Vec<BodySaves>, String> {
    let funcs = disassemble(elf)?;
    let front = find(&funcs, vector)?;
    let front_end = front.insns.last().map_or(front.start, |i| i.addr + 4);
    let inside = |t: u32| t >= front.start && t < front_end;
    let mut out = Vec::new();
    let insns = &front.insns;
    for (k, insn) in insns.iter().enumerate() {
        let Some(t) = target_of(insn) else { continue };
        if inside(t) && matches!(insn.op.as_str(), "jmp" | "rjmp") {
            continue;
        }
        let body = funcs
            .iter()
            .find(|f| f.start == t)
            .ok_or_else(|| format!("{:#x}: no function starts at {t:#x}", insn.addr))?;
        let before: Vec<&Insn> = insns[..k].iter().rev().collect();
        if matches!(insn.op.as_str(), "jmp" | "rjmp") {
            let (saved, sreg_saved, r1_cleared) = prologue(body);
            let (used, has_ret) = used_from(&funcs, t, true)?;
            let gives_back = |reg: &str, io: &str| {
                before
                    .iter()
                    .take(2)
                    .any(|i| i.op == "in" && i.a() == format!("{reg},{io}"))
            };
            out.push(BodySaves {
                body: body.name.clone(),
                entry: Entry::Jump,
                saved,
                r1_cleared,
                sreg_saved,
                handed_back: gives_back("r24", GPIOR0) && gives_back("r25", GPIOR2),
                returns_reti: !has_ret,
                used,
            });
        } else {
            // The call path, back to SREG's copy: the pushes, r1 cleared after them, SREG
            // read and pushed first.
            let mut saved = BTreeSet::new();
            let (mut r1_cleared, mut sreg_saved) = (false, false);
            for (j, i) in before.iter().enumerate() {
                let a = i.a();
                match i.op.as_str() {
                    "push" => saved.extend(regs_of(i)),
                    "eor" | "clr" if a == "r1,r1" || a == "r1" => r1_cleared = true,
                    "in" if a.ends_with(&format!(",{SREG}")) => {
                        // the instruction after it, in program order: the push of that register
                        sreg_saved = j > 0
                            && before[j - 1].op == "push"
                            && regs_of(before[j - 1]) == regs_of(i);
                        break;
                    }
                    _ => {}
                }
            }
            // After the call: the pops (SREG's register last), SREG back, then r25 and r24,
            // then `reti`.
            let pops: Vec<&Insn> = insns[k + 1..]
                .iter()
                .take_while(|i| i.op == "pop")
                .collect();
            let after: Vec<String> = insns[k + 1 + pops.len()..]
                .iter()
                .take(4)
                .map(|i| format!("{} {}", i.op, i.a()))
                .collect();
            let sreg_reg = pops.last().map(|p| p.a()).unwrap_or_default();
            let handed_back = after
                == [
                    format!("out {SREG},{sreg_reg}"),
                    format!("in r25,{GPIOR2}"),
                    format!("in r24,{GPIOR0}"),
                    "reti ".to_string(),
                ];
            let popped: BTreeSet<u8> = pops.iter().copied().flat_map(regs_of).collect();
            out.push(BodySaves {
                body: body.name.clone(),
                entry: Entry::Call,
                saved: saved.intersection(&popped).copied().collect(),
                r1_cleared,
                sreg_saved,
                handed_back,
                returns_reti: true,
                used: used_from(&funcs, t, false)?.0,
            });
        }
    }
    Ok(out)
}
