//! A parsed script, and the two passes of [`crate::plan`], as JSON, for script players that
//! cannot link this crate (the RP2040 emulation harness, `examples/rp2040-emu/src/script.js`),
//! so that they read and play the language through this crate's parser and runner instead of
//! copies of them.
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
//!
//! [`plan_json`] prints pass 1, the board primitives the script needs, each a [`Step`]: its
//! line, the script time after it (`t_ms`; for a `run_ms`, the time it runs to), and its
//! command object from the table above, the bytes as on the bus and the counts as read
//! (`{"plan":[{"line":N,"t_ms":T,"op":…},…]}`, or the same `error` document).
//!
//! [`replay_json`] takes pass 2's input, `{"script":"…","outcomes":[…]}`, one [`Outcome`] for
//! each step of the plan in order, and returns the script's output:
//!
//! | outcome | object |
//! |---|---|
//! | [`Outcome::Done`] | `{}` |
//! | [`Outcome::Bytes`] | `{"data":[…]}` |
//! | [`Outcome::Nack`] | `{"nack":"address"}` / `{"nack":I}` (the written byte at index I) |
//! | [`Outcome::Outputs`] | `{"outputs":"outputs left=…"}` |

use std::fmt::Write as _;

use serde_json::Value;

use crate::plan::{Outcome, Recorder, Replay, Step};
use crate::play::play;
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
        Err(e) => (error_json(e), false),
    }
}

fn error_json(ScriptError { line, msg }: ScriptError) -> String {
    format!(r#"{{"error":{{"line":{line},"msg":{}}}}}"#, string(&msg))
}

/// One step as a JSON object (see the module docs).
pub fn step_json(step: &Step) -> String {
    // `{"line":N,"t_ms":T,` then the command's own fields
    let Step { line, cmd, t_ms } = step;
    format!(r#"{{"line":{line},"t_ms":{t_ms},{}"#, &cmd_json(cmd)[1..])
}

/// Pass 1 of [`crate::plan`]: the steps the script needs, or its first bad line, as one JSON
/// document (see the module docs), and whether it parsed.
pub fn plan_json(script: &str) -> (String, bool) {
    match parse(script) {
        Ok(cmds) => {
            let items: Vec<String> = Recorder::plan(&cmds).iter().map(step_json).collect();
            (format!(r#"{{"plan":[{}]}}"#, items.join(",")), true)
        }
        Err(e) => (error_json(e), false),
    }
}

/// Pass 2 of [`crate::plan`]: plays the script of `doc` (see the module docs) on its
/// outcomes and returns what it prints; the error says what does not fit (a bad line of the
/// script, a document or an outcome not of the form, fewer or more outcomes than steps).
pub fn replay_json(doc: &str) -> Result<String, String> {
    let doc: Value = serde_json::from_str(doc).map_err(|e| e.to_string())?;
    let script = doc
        .get("script")
        .and_then(Value::as_str)
        .ok_or(r#"no "script" string"#)?;
    let outcomes = doc
        .get("outcomes")
        .and_then(Value::as_array)
        .ok_or(r#"no "outcomes" array"#)?
        .iter()
        .enumerate()
        .map(|(i, v)| outcome(v).ok_or(format!("outcome {i} is not of the form: {v}")))
        .collect::<Result<Vec<_>, _>>()?;
    let cmds = parse(script).map_err(|e| e.to_string())?;
    let mut replay = Replay::new(outcomes);
    let mut out = Vec::new();
    play(&mut replay, &cmds, &mut out).map_err(|e| e.to_string())?;
    if !replay.finished() {
        return Err("more outcomes than steps".into());
    }
    String::from_utf8(out).map_err(|e| e.to_string())
}

fn outcome(v: &Value) -> Option<Outcome> {
    let fields = v.as_object()?;
    let mut fields = fields.iter();
    let Some((k, v)) = fields.next() else {
        return Some(Outcome::Done);
    };
    if fields.next().is_some() {
        return None;
    }
    match (k.as_str(), v) {
        ("data", Value::Array(items)) => items
            .iter()
            .map(|b| b.as_u64().and_then(|b| u8::try_from(b).ok()))
            .collect::<Option<_>>()
            .map(Outcome::Bytes),
        ("nack", Value::String(s)) if s == "address" => Some(Outcome::Nack(None)),
        ("nack", n) => n
            .as_u64()
            .and_then(|n| usize::try_from(n).ok())
            .map(|n| Outcome::Nack(Some(n))),
        ("outputs", Value::String(s)) => Some(Outcome::Outputs(s.clone())),
        _ => None,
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

    #[test]
    fn a_plan_and_its_replay() {
        let script =
            "pec on\nset clock_ms 7\nrun_ms 3\nwr F0 00 1\nw 20\noutputs\nset gps 1 2 3 1 4\n";
        let (json, ok) = plan_json(script);
        assert!(ok);
        let on = crate::script::PecMode { on: true };
        assert_eq!(
            json,
            format!(
                concat!(
                    r#"{{"plan":[{{"line":2,"t_ms":7,"op":"clock_ms","ms":7}},"#,
                    r#"{{"line":3,"t_ms":10,"op":"run_ms","ms":3}},"#,
                    r#"{{"line":4,"t_ms":10,"op":"wr","bytes":[240,0,{}],"n":2}},"#,
                    r#"{{"line":5,"t_ms":10,"op":"w","bytes":[32,{}]}},"#,
                    r#"{{"line":6,"t_ms":10,"op":"outputs"}}]}}"#
                ),
                on.frame(&[0xF0, 0x00])[2],
                on.frame(&[0x20])[1]
            )
        );
        assert_eq!(plan_json("r 0"), script_json("r 0"));
        // The script as a JSON string, with escapes; outcomes of every form.
        let doc = format!(
            r#" {{ "script" : {}, "outcomes" : [ {{}}, {{}}, {{"data":[33, 0]}}, {{"nack":1}}, {{"outputs":"outputs \u00e9\ud83d\ude00\t"}} ] }} "#,
            string(script)
        );
        let pec = crate::script::PecMode::expected(Some(&on.frame(&[0xF0, 0x00])), &[0x21]);
        assert_eq!(
            replay_json(&doc).unwrap(),
            format!(
                "< 21\n# pec BAD (expected {pec:02x}, got 00)\n# bus error: NACK (byte 1)\n\
                 outputs \u{e9}\u{1f600}\t\n# skipped (host only): set gps 1 2 3 1 4\n"
            )
        );
        let nack = r#"{"script":"w 20","outcomes":[{"nack":"address"}]}"#;
        assert_eq!(replay_json(nack).unwrap(), "# bus error: NACK (address)\n");
    }

    #[test]
    fn a_replay_that_does_not_fit() {
        let bad = |doc: &str| replay_json(doc).unwrap_err();
        assert_eq!(
            bad(r#"{"script":"r 0","outcomes":[]}"#),
            "line 1: byte count 0 outside 1-255"
        );
        assert_eq!(bad(r#"{"outcomes":[]}"#), r#"no "script" string"#);
        assert_eq!(
            bad(r#"{"script":"","outcomes":[{}]}"#),
            "more outcomes than steps"
        );
        assert_eq!(
            bad(r#"{"script":"r 1","outcomes":[{"data":[256]}]}"#),
            r#"outcome 0 is not of the form: {"data":[256]}"#
        );
        assert!(bad(r#"{"script":"r 1","outcomes":[{}]"#).starts_with("EOF while parsing"));
        assert!(bad(r#"{"script":"r 1"} x"#).starts_with("trailing characters"));
        assert_eq!(
            bad(r#"{"script":"r 1","outcomes":[{}]}"#),
            "line 1: Done is not an outcome of a read"
        );
    }
}
