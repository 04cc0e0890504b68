//! `hull-script-json [--plan | --replay] FILE` (`-`: stdin), for the script players that cannot
//! link this crate (`hull_sim::json`):
//!
//! - `hull-script-json SCRIPT` parses a `.hull` script with this crate's parser and prints it as
//!   one JSON document.
//! - `hull-script-json --plan SCRIPT` prints pass 1 of `hull_sim::plan`: the board primitives
//!   the script needs, as worked out by the shared runner.
//! - `hull-script-json --replay DOC` reads pass 2's document (the script and the outcome of
//!   each primitive) and prints the script's output.
//!
//! Exit status: 0 done, 2 a bad line (the JSON says which), a document that does not fit, or
//! bad usage, 1 the file cannot be read (or the output written).

use std::io::{Read, Write};
use std::process::ExitCode;

const USAGE: &str = "usage: hull-script-json [--plan | --replay] FILE (`-`: stdin)";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mode, path) = match args.as_slice() {
        [path] if !path.starts_with("--") => (None, path),
        [mode, path] if mode == "--plan" || mode == "--replay" => (Some(mode.as_str()), path),
        _ => {
            eprintln!("{USAGE}");
            return ExitCode::from(2);
        }
    };
    let text = if path == "-" {
        let mut s = String::new();
        std::io::stdin().read_to_string(&mut s).map(|_| s)
    } else {
        std::fs::read_to_string(path)
    };
    let text = match text {
        Ok(text) => text,
        Err(e) => {
            eprintln!("hull-script-json: cannot read {path}: {e}");
            return ExitCode::from(1);
        }
    };
    let (json, ok) = match mode {
        None => hull_sim::json::script_json(&text),
        Some("--plan") => hull_sim::json::plan_json(&text),
        _ => {
            return match hull_sim::json::replay_json(&text) {
                Ok(output) => {
                    let mut stdout = std::io::stdout().lock();
                    if let Err(e) = stdout.write_all(output.as_bytes()).and(stdout.flush()) {
                        eprintln!("hull-script-json: cannot write output: {e}");
                        return ExitCode::from(1);
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("hull-script-json: {path}: {e}");
                    ExitCode::from(2)
                }
            };
        }
    };
    println!("{json}");
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(2)
    }
}
