//! `armcal`: the command-line program. A thin layer: [`args`] turns flags into a typed,
//! validated configuration before any work is done; each subcommand in `cmd` reads its files
//! through `armcal-io`, calls the library and prints; errors become exit codes in one place,
//! [`exit_code`].

mod args;
mod cmd;
mod report;

use clap::Parser;
use std::process::ExitCode;

/// Exit codes: 0 success, 1 a computation failed (did not converge, cannot be determined),
/// 2 bad input (a file, a value or an option).
fn exit_code(e: &anyhow::Error) -> u8 {
    use armcal::calib::CalibError;
    for cause in e.chain() {
        if cause.downcast_ref::<armcal_io::FormatError>().is_some()
            || cause.downcast_ref::<args::UsageError>().is_some()
            || cause.downcast_ref::<armcal::fit::FitError>().is_some()
        {
            return 2;
        }
        if let Some(c) = cause.downcast_ref::<CalibError>() {
            return match c {
                CalibError::TooFewPoints { .. }
                | CalibError::OutOfRange { .. }
                | CalibError::InvalidOption(_)
                | CalibError::Machine(_)
                | CalibError::Fit { .. } => 2,
                _ => 1,
            };
        }
    }
    1
}

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    match cmd::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let top = e.to_string();
            eprintln!("armcal: error: {top}");
            // causes whose text the message already carries are not repeated
            for cause in e.chain().skip(1) {
                let c = cause.to_string();
                if !top.contains(&c) {
                    eprintln!("  caused by: {c}");
                }
            }
            ExitCode::from(exit_code(&e))
        }
    }
}
