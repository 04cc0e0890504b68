//! A parsed script as JSON, for script players that cannot link this crate (the RP2040
//! emulation harness, `examples/rp2040-emu/src/script.js`), so that they read the language
//! through this crate's parser instead of a copy of it.
//!
//! [`script_json`] prints one JSON document: `{"cmds":[{"line":N,"cmd":{…}},…]}` for a good
//! script, `{"error":{"line":N,"msg":"…"}}` for the first bad line ([`ScriptError`]). Each
//! command is an object with an `op`:
//!
//! | line | object |
//! |---|---|
//! | `## text` | `{"op":"echo","text":"## text"}` |
//! | `run_ms N` | `{"op":"run_ms","ms":N}` |
//! | `w B…` | `{"op":"w","bytes":[…]}` |
//! | `r N` | `{"op":"r","n":N}` |
//! | `wr B… N` | `{"op":"wr","bytes":[…],"n":N}` |
//! | `outputs` | `{"op":"outputs"}` |
//! | `pec on` / `pec off` | `{"op":"pec","on":true}` / `false` |
//! | `set battery_raw N` | `{"op":"battery_raw","n":N}` |
//! | `set position X Y` | `{"op":"position","x":X,"y":Y}` |
//! | `set gps LAT LON ALT FIX SATS` | `{"op":"gps","args":[LAT,LON,ALT,FIX,SATS]}` |
//! | `set clock_ms N` | `{"op":"clock_ms","ms":N}` |

use std::fmt::Write as _;

use crate::script::{parse, Cmd, ScriptError};

/// A JSON string literal of `s`.
fn string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn bytes(b: &[u8]) -> String {
    let items: Vec<String> = b.iter().map(u8::to_string).collect();
    format!("[{}]", items.join(","))
}

/// One command as a JSON object (see the module docs).
pub fn cmd_json(cmd: &Cmd) -> String {
    match cmd {
        Cmd::Echo(text) => format!(r#"{{"op":"echo","text":{}}}"#, string(text)),
        Cmd::RunMs(ms) => format!(r#"{{"op":"run_ms","ms":{ms}}}"#),
        Cmd::Write(b) => format!(r#"{{"op":"w","bytes":{}}}"#, bytes(b)),
        Cmd::Read(n) => format!(r#"{{"op":"r","n":{n}}}"#),
        Cmd::WriteRead(b, n) => format!(r#"{{"op":"wr","bytes":{},"n":{n}}}"#, bytes(b)),
        Cmd::Outputs => r#"{"op":"outputs"}"#.to_string(),
        Cmd::Pec(on) => format!(r#"{{"op":"pec","on":{on}}}"#),
        Cmd::BatteryRaw(n) => format!(r#"{{"op":"battery_raw","n":{n}}}"#),
        Cmd::Position(x, y) => format!(r#"{{"op":"position","x":{x},"y":{y}}}"#),
        Cmd::Gps(g) => format!(
            r#"{{"op":"gps","args":[{},{},{},{},{}]}}"#,
            g.lat_centideg,
            g.lon_centideg,
            g.alt_m,
            u8::from(g.fix),
            g.satellites
        ),
        Cmd::ClockMs(ms) => format!(r#"{{"op":"clock_ms","ms":{ms}}}"#),
    }
}

/// The whole script parsed, or its first bad line, as one JSON document (see the module
/// docs), and whether it parsed.
pub fn script_json(script: &str) -> (String, bool) {
    match parse(script) {
        Ok(cmds) => {
            let items: Vec<String> = cmds
                .iter()
                .map(|(line, cmd)| format!(r#"{{"line":{line},"cmd":{}}}"#, cmd_json(cmd)))
                .collect();
            (format!(r#"{{"cmds":[{}]}}"#, items.join(",")), true)
        }
        Err(ScriptError { line, msg }) => (
            format!(r#"{{"error":{{"line":{line},"msg":{}}}}}"#, string(&msg)),
            false,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_command_and_an_error() {
        let (json, ok) = script_json(
            "## a \"label\"\nrun_ms 5 # wait\n\nw\nw 20 96\nr 2\nwr e0 5\noutputs\npec on\n\
             set battery_raw 400\nset position -1 2\nset gps 5152 -12 35 2 9\nset clock_ms 7",
        );
        assert!(ok);
        assert_eq!(
            json,
            concat!(
                r###"{"cmds":[{"line":1,"cmd":{"op":"echo","text":"## a \"label\""}},"###,
                r#"{"line":2,"cmd":{"op":"run_ms","ms":5}},"#,
                r#"{"line":4,"cmd":{"op":"w","bytes":[]}},"#,
                r#"{"line":5,"cmd":{"op":"w","bytes":[32,150]}},"#,
                r#"{"line":6,"cmd":{"op":"r","n":2}},"#,
                r#"{"line":7,"cmd":{"op":"wr","bytes":[224],"n":5}},"#,
                r#"{"line":8,"cmd":{"op":"outputs"}},"#,
                r#"{"line":9,"cmd":{"op":"pec","on":true}},"#,
                r#"{"line":10,"cmd":{"op":"battery_raw","n":400}},"#,
                r#"{"line":11,"cmd":{"op":"position","x":-1,"y":2}},"#,
                r#"{"line":12,"cmd":{"op":"gps","args":[5152,-12,35,2,9]}},"#,
                r#"{"line":13,"cmd":{"op":"clock_ms","ms":7}}]}"#
            )
        );
        let (json, ok) = script_json("w 20\nr 0");
        assert!(!ok);
        assert_eq!(
            json,
            r#"{"error":{"line":2,"msg":"byte count 0 outside 1-255"}}"#
        );
    }
}
