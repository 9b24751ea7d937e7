//! Thin binary: parse arguments, run, map the outcome to an exit code
//! (0 success, 1 the job failed, 2 bad input or usage).

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = match padgrip::cli::Cli::try_parse() {
        Ok(cli) => cli,
        // clap exits 0 for --help/--version and 2 for usage errors.
        Err(e) => e.exit(),
    };
    match padgrip::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let e: anyhow::Error = e.into();
            let code = e
                .downcast_ref::<padgrip::cli::CliError>()
                .map_or(1, |c| c.exit_code());
            eprintln!("error: {e:#}");
            ExitCode::from(code)
        }
    }
}
