//! One file per subcommand; [`run`] dispatches. Every subcommand declares its inputs and
//! outputs in an [`armcal_io::output::Outputs`] before it reads anything, writes its files
//! through it, and puts its report into the [`Term`] that `main` prints last.

mod calibrate;
mod design;
mod export;
mod fit;
mod fk;
mod ident_input;
mod identify;
mod import;
mod paper_check;
mod plan;
mod plan_test;
mod report_cmd;
mod simulate;
mod sphere;
mod standards;
mod validate;

use crate::args::{Cli, Command, ExportCommand, ImportCommand};
use crate::term::Term;

/// Run a parsed command line.
pub fn run(cli: Cli, t: &mut Term) -> anyhow::Result<()> {
    match cli.command {
        Command::Fk(a) => fk::run(a, t),
        Command::Fit(a) => fit::run(a, t),
        Command::Plan(a) => plan::run(a, t),
        Command::Simulate(a) => simulate::run(a, t),
        Command::Calibrate(a) => calibrate::run(a, t),
        Command::SimulateSphere(a) => sphere::simulate(a, t),
        Command::Verify(a) => sphere::verify(a, t),
        Command::Identify(a) => identify::run(a, t),
        Command::SimulateArtefacts(a) => identify::simulate(a, t),
        Command::Validate(a) => validate::run(a, t),
        Command::Design(a) => design::run(a, t),
        Command::Test(a) => standards::run(a, t),
        Command::SimulateTest(a) => standards::simulate(a, t),
        Command::PlanTest(a) => plan_test::run(a, t),
        Command::Report(a) => report_cmd::run(a, t),
        Command::PaperCheck(a) => paper_check::run(a, t),
        Command::Import(ImportCommand::Urdf(a)) => import::urdf(a, t),
        Command::Export(ExportCommand::Urdf(a)) => export::urdf(a, t),
        Command::Export(ExportCommand::Dh(a)) => export::dh(a, t),
    }
}

/// A path for the terminal or a message (control characters escaped).
pub fn shown(p: &std::path::Path) -> String {
    armcal_io::error::escape_path(p)
}

/// A name from a file for the terminal or a message (control characters escaped).
pub fn name(s: &str) -> String {
    armcal_io::error::escape(s)
}

/// Where a `--json [PATH]` goes: `--json` alone or `--json -` prints the JSON on standard
/// output instead of the text (the first value: true), `--json PATH` writes it to that file
/// and the text is printed as usual (the second). The one rule of every command that has
/// `--json` (README, "Options").
pub fn json_target(json: Option<&std::path::Path>) -> (bool, Option<&std::path::Path>) {
    match json {
        Some(p) if p == std::path::Path::new("-") => (true, None),
        other => (false, other),
    }
}
