//! The `frametree` binary: parse the command line, set up logging, run the subcommand, and
//! print any error with its causes.

use clap::Parser;
use frametree_daemon::{cli, logging};

fn main() -> std::process::ExitCode {
    let args = cli::Cli::parse();
    logging::init(args.verbosity());
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("frametree: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
