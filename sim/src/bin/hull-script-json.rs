//! `hull-script-json SCRIPT`: parses a `.hull` script (`-`: stdin) with this crate's parser and
//! prints it as one JSON document (`hull_sim::json`), for the script players that cannot link
//! the crate. Exit status: 0 parsed, 2 a bad line (the JSON says which) or bad usage, 1 the
//! script cannot be read.

use std::io::Read;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path] = args.as_slice() else {
        eprintln!("usage: hull-script-json SCRIPT (`-`: stdin)");
        return ExitCode::from(2);
    };
    let text = if path == "-" {
        let mut s = String::new();
        std::io::stdin().read_to_string(&mut s).map(|_| s)
    } else {
        std::fs::read_to_string(path)
    };
    match text {
        Ok(text) => {
            let (json, ok) = hull_sim::json::script_json(&text);
            println!("{json}");
            if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            }
        }
        Err(e) => {
            eprintln!("hull-script-json: cannot read {path}: {e}");
            ExitCode::from(1)
        }
    }
}
