//! The `frametree` binary: parse the command line, set up logging, run the subcommand, and
//! print any error with its causes.

use clap::Parser;
use frametree_daemon::{cli, logging};

fn main() -> std::process::ExitCode {
    let args = cli::Cli::parse();
    if !args.command.is_server() {
        // `frametree echo ... | head`: when the reader goes away, end quietly, as Unix tools do,
        // rather than report (or panic on) the broken pipe.
        // SAFETY: called before any other thread exists; SIG_DFL is a valid disposition.
        unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    }
    logging::init(args.verbosity());
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("frametree: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
