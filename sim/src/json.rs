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
    let doc = Value::parse(doc)?;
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
        .map(|(i, v)| outcome(v).ok_or(format!("outcome {i} is not of the form: {v:?}")))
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
    let Value::Object(fields) = v else {
        return None;
    };
    match fields.as_slice() {
        [] => Some(Outcome::Done),
        [(k, Value::Array(items))] if k == "data" => items
            .iter()
            .map(|b| b.as_u64().and_then(|b| u8::try_from(b).ok()))
            .collect::<Option<_>>()
            .map(Outcome::Bytes),
        [(k, Value::String(s))] if k == "nack" && s == "address" => Some(Outcome::Nack(None)),
        [(k, n)] if k == "nack" => n
            .as_u64()
            .and_then(|n| usize::try_from(n).ok())
            .map(|n| Outcome::Nack(Some(n))),
        [(k, Value::String(s))] if k == "outputs" => Some(Outcome::Outputs(s.clone())),
        _ => None,
    }
}

/// A JSON value, as far as pass 2's document needs one read.
#[derive(Debug, Clone, PartialEq)]
enum Value {
    Null,
    Bool(bool),
    Number(f64),
    String(String),
    Array(Vec<Value>),
    Object(Vec<(String, Value)>),
}

impl Value {
    /// The whole of `text` as one value.
    fn parse(text: &str) -> Result<Value, String> {
        let mut r = Reader {
            s: text.as_bytes(),
            i: 0,
        };
        let v = r.value()?;
        r.space();
        if r.i == r.s.len() {
            Ok(v)
        } else {
            Err(r.error("text after the document"))
        }
    }

    fn get(&self, key: &str) -> Option<&Value> {
        match self {
            Value::Object(fields) => fields.iter().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }

    fn as_str(&self) -> Option<&str> {
        match self {
            Value::String(s) => Some(s),
            _ => None,
        }
    }

    fn as_array(&self) -> Option<&[Value]> {
        match self {
            Value::Array(items) => Some(items),
            _ => None,
        }
    }

    fn as_u64(&self) -> Option<u64> {
        match *self {
            Value::Number(n) if n >= 0.0 && n.fract() == 0.0 && n < 2f64.powi(53) => Some(n as u64),
            _ => None,
        }
    }
}

/// A recursive-descent JSON reader (RFC 8259) over the bytes of a document.
struct Reader<'a> {
    s: &'a [u8],
    i: usize,
}

impl Reader<'_> {
    fn error(&self, what: &str) -> String {
        format!("bad JSON at byte {}: {what}", self.i)
    }

    fn space(&mut self) {
        while self.s.get(self.i).is_some_and(|c| b" \t\n\r".contains(c)) {
            self.i += 1;
        }
    }

    /// Skips space, then `c` if it is next; whether it was.
    fn eat(&mut self, c: u8) -> bool {
        self.space();
        let here = self.s.get(self.i) == Some(&c);
        if here {
            self.i += 1;
        }
        here
    }

    fn word(&mut self, w: &str, v: Value) -> Result<Value, String> {
        if self.s[self.i..].starts_with(w.as_bytes()) {
            self.i += w.len();
            Ok(v)
        } else {
            Err(self.error("not a value"))
        }
    }

    /// The items of an array or the fields of an object, after its opening bracket, up to
    /// `close`.
    fn items<T>(
        &mut self,
        close: u8,
        mut item: impl FnMut(&mut Self) -> Result<T, String>,
    ) -> Result<Vec<T>, String> {
        let mut items = Vec::new();
        if self.eat(close) {
            return Ok(items);
        }
        loop {
            items.push(item(self)?);
            if self.eat(close) {
                return Ok(items);
            }
            if !self.eat(b',') {
                return Err(self.error("`,` or the closing bracket expected"));
            }
        }
    }

    fn value(&mut self) -> Result<Value, String> {
        self.space();
        match self.s.get(self.i) {
            Some(b'{') => {
                self.i += 1;
                self.items(b'}', |r| {
                    r.space();
                    let k = r.string()?;
                    if !r.eat(b':') {
                        return Err(r.error("`:` expected"));
                    }
                    Ok((k, r.value()?))
                })
                .map(Value::Object)
            }
            Some(b'[') => {
                self.i += 1;
                self.items(b']', Self::value).map(Value::Array)
            }
            Some(b'"') => self.string().map(Value::String),
            Some(b't') => self.word("true", Value::Bool(true)),
            Some(b'f') => self.word("false", Value::Bool(false)),
            Some(b'n') => self.word("null", Value::Null),
            Some(_) => self.number(),
            None => Err(self.error("a value expected")),
        }
    }

    fn number(&mut self) -> Result<Value, String> {
        let start = self.i;
        while self
            .s
            .get(self.i)
            .is_some_and(|c| c.is_ascii_digit() || b"+-.eE".contains(c))
        {
            self.i += 1;
        }
        std::str::from_utf8(&self.s[start..self.i])
            .ok()
            .and_then(|t| t.parse().ok())
            .map(Value::Number)
            .ok_or_else(|| self.error("not a number"))
    }

    /// The four hex digits of a `\u` escape.
    fn hex4(&mut self) -> Result<u32, String> {
        let v = self
            .s
            .get(self.i..self.i + 4)
            .and_then(|d| std::str::from_utf8(d).ok())
            .and_then(|d| u32::from_str_radix(d, 16).ok())
            .ok_or_else(|| self.error(r"bad \u escape"))?;
        self.i += 4;
        Ok(v)
    }

    fn string(&mut self) -> Result<String, String> {
        if self.s.get(self.i) != Some(&b'"') {
            return Err(self.error("a string expected"));
        }
        self.i += 1;
        let mut out = Vec::new();
        loop {
            let Some(&c) = self.s.get(self.i) else {
                return Err(self.error("unterminated string"));
            };
            self.i += 1;
            if c == b'"' {
                break;
            }
            if c != b'\\' {
                out.push(c);
                continue;
            }
            let Some(&e) = self.s.get(self.i) else {
                return Err(self.error("unterminated string"));
            };
            self.i += 1;
            let ch = match e {
                b'"' => '"',
                b'\\' => '\\',
                b'/' => '/',
                b'b' => '\u{8}',
                b'f' => '\u{c}',
                b'n' => '\n',
                b'r' => '\r',
                b't' => '\t',
                b'u' => {
                    let mut u = self.hex4()?;
                    if (0xD800..0xDC00).contains(&u) && self.s[self.i..].starts_with(br"\u") {
                        // a surrogate pair: the high half, then the low
                        self.i += 2;
                        let low = self.hex4()?;
                        if (0xDC00..0xE000).contains(&low) {
                            u = 0x10000 + ((u - 0xD800) << 10) + (low - 0xDC00);
                        }
                    }
                    char::from_u32(u).ok_or_else(|| self.error(r"bad \u escape"))?
                }
                _ => return Err(self.error("bad escape")),
            };
            out.extend_from_slice(ch.encode_utf8(&mut [0; 4]).as_bytes());
        }
        String::from_utf8(out).map_err(|_| self.error("not UTF-8"))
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
            r#"outcome 0 is not of the form: Object([("data", Array([Number(256.0)]))])"#
        );
        assert!(bad(r#"{"script":"r 1","outcomes":[{}]"#).starts_with("bad JSON at byte "));
        assert!(bad(r#"{"script":"r 1"} x"#).contains("text after the document"));
        assert_eq!(
            bad(r#"{"script":"r 1","outcomes":[{}]}"#),
            "line 1: Done is not an outcome of a read"
        );
    }
}
