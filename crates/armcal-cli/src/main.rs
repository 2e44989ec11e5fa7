//! `armcal`: the command-line program. A thin layer: [`args`] turns flags into a typed,
//! validated configuration before any work is done; each subcommand in `cmd` reads its files
//! through `armcal-io`, calls the library, writes its output files through
//! `armcal_io::output::Outputs` and puts its report into a [`term::Term`], which `main`
//! writes last; errors become exit codes in one place, [`exit_code`].

mod args;
mod cmd;
mod report;
mod term;

use clap::Parser;
use std::io::Write;
use std::process::ExitCode;

/// Exit codes: 0 success, 1 a computation failed (did not converge, cannot be determined,
/// an implausible or non-finite result) or the report could not be written, 2 bad input (a
/// file, a value or an option, an output that may not be written); a command that ran may
/// end with a verdict ([`term::Term::set_verdict`]: `armcal test` 3 when a figure fails its
/// limit, 4 when none fails but one is not decidable or has a limit and no data).
fn exit_code(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        if cause.downcast_ref::<args::UsageError>().is_some() {
            return 2;
        }
        if let Some(code) = armcal_io::error::exit_code_of(cause) {
            return code;
        }
    }
    1
}

/// The error and its causes on standard error (control characters escaped); a failure to
/// write there is ignored, there is nowhere else to say it.
fn print_error(e: &anyhow::Error) {
    use armcal_io::error::escape;
    let mut err = std::io::stderr().lock();
    let top = e.to_string();
    let _ = writeln!(err, "armcal: error: {}", escape(&top));
    // causes whose text the message (or a cause already shown) carries are not repeated
    let mut shown = vec![top];
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !shown.iter().any(|s| s.contains(&c)) {
            let _ = writeln!(err, "  caused by: {}", escape(&c));
            shown.push(c);
        }
    }
}

fn main() -> ExitCode {
    let cli = match args::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // usage errors go to stderr (exit 2); --help and --version to stdout (exit 0),
            // under the same rule as a report: a closed pipe is a quiet stop, a full disk an
            // error
            let printed = e.print().and_then(|_| std::io::stdout().flush());
            if let Err(io) = printed {
                if !e.use_stderr() && io.kind() != std::io::ErrorKind::BrokenPipe {
                    print_error(
                        &anyhow::Error::new(io).context("cannot write the help to standard output"),
                    );
                    return ExitCode::from(1);
                }
            }
            return ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2));
        }
    };
    let mut term = term::Term::default();
    if let Err(e) = cmd::run(cli, &mut term) {
        print_error(&e);
        return ExitCode::from(exit_code(&e));
    }
    match term::deliver(
        &term,
        &mut std::io::stdout().lock(),
        &mut std::io::stderr().lock(),
    ) {
        // a command that ran may still give a verdict (`armcal test`: 3 a figure fails)
        Ok(_) => ExitCode::from(term.verdict()),
        Err(e) => {
            print_error(
                &anyhow::Error::new(e).context("cannot write the report to standard output"),
            );
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use armcal::calib::CalibError;
    use armcal::fit::FitError;

    #[test]
    fn exit_codes_by_kind_of_failure() {
        let code = |e: anyhow::Error| exit_code(&e);
        // a fit that does not converge is a failed computation, as the README says
        let not_converged = FitError::NotConverged {
            iterations: 100,
            residual_rms_mm: 1.0,
        };
        assert_eq!(
            code(anyhow::Error::new(not_converged).context("fitting p.csv")),
            1
        );
        let degenerate = FitError::Degenerate {
            what: "collinear points",
            relative_spread: 0.0,
            limit: 1e-9,
        };
        assert_eq!(code(anyhow::Error::new(degenerate)), 2);
        let implausible = CalibError::Implausible {
            what: "|dalpha_1|".into(),
            value: 178.0,
            limit: 5.0,
            unit: "deg",
        };
        assert_eq!(code(anyhow::Error::new(implausible)), 1);
        let not_finite = armcal_io::FormatError::NotFinite {
            path: "r.json".into(),
            what: "x".into(),
            value: f64::NAN,
        };
        assert_eq!(code(anyhow::Error::new(not_finite)), 1);
        let refused = armcal_io::FormatError::refused("r.json", "an input");
        assert_eq!(code(anyhow::Error::new(refused)), 2);
        let fit_in_calib = CalibError::Fit {
            experiment: armcal::calib::Experiment::Da1,
            posture: "A",
            source: FitError::NotConverged {
                iterations: 1,
                residual_rms_mm: 1.0,
            },
        };
        assert_eq!(code(anyhow::Error::new(fit_in_calib)), 1);
        use armcal::identify::IdentifyError;
        let ident = |e: IdentifyError| code(anyhow::Error::new(e).context("identifying"));
        assert_eq!(ident(IdentifyError::BadData("x".into())), 2);
        assert_eq!(ident(IdentifyError::InvalidOption("x".into())), 2);
        assert_eq!(
            ident(IdentifyError::Implausible {
                what: "x".into(),
                residual_rms_mm: 9.0
            }),
            1
        );
        assert_eq!(
            ident(IdentifyError::NotConverged {
                iterations: 3,
                residual_rms_mm: 1.0,
                reason: "x".into()
            }),
            1
        );
        assert_eq!(ident(IdentifyError::NothingIdentifiable("x".into())), 1);
    }
}
