//! `hull`: see `hull --help` and cli/README.md.

use std::io;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut stdin = hull_cli::run::stdin_lock();
    let code = hull_cli::run::main_with(
        std::env::args(),
        &mut stdin,
        &mut io::stdout().lock(),
        &mut io::stderr().lock(),
    );
    ExitCode::from(code)
}
