//! The command line, parsed the same way by every binary: help and version
//! as clap prints them, and a refused command line as one line with exit
//! code 2, like every other bad input.

use clap::Parser;
use clap::error::ErrorKind;
use std::process::ExitCode;

/// Parses the command line, or says in one line why not (`{prefix}error:
/// ...`, as the binary's other errors are) and gives the exit code: 2 for
/// a refused command line, 0 after `--help` or `--version`.
pub fn parse_or_exit<P: Parser>(prefix: &str) -> Result<P, ExitCode> {
    P::try_parse().map_err(|e| match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            let _ = e.print();
            ExitCode::SUCCESS
        }
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            ExitCode::from(2)
        }
        _ => {
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("").trim();
            let first = first.strip_prefix("error: ").unwrap_or(first);
            let name = P::command().get_name().to_string();
            eprintln!("{prefix}error: {first} (see {name} --help)");
            ExitCode::from(2)
        }
    })
}

/// The whole `main` of a process binary named `name`: parse, run `body`,
/// and turn its error into one line (`name: error: ...`) and the exit code
/// [`crate::exit_code`] gives it.
pub fn main_of<P: Parser>(name: &str, body: impl FnOnce(P) -> anyhow::Result<()>) -> ExitCode {
    let cli = match parse_or_exit::<P>(&format!("{name}: ")) {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match body(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            ExitCode::from(crate::exit_code(&e))
        }
    }
}
