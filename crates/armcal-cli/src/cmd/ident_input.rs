//! The identification data of a run, in one place for every command that takes
//! [`IdentDataArgs`] (`armcal identify`, and the commands that read the same data): the
//! `--data` files (identification or measurement CSV) and the `--joint-log` recordings
//! (headerless radians, every line a nest or sphere row of one target), read into one
//! [`IdentData`], the `--data` files first, then the joint logs, each in the order given.
//!
//! The joint-angle rule's notes (angles beyond a joint's declared range, accepted) become
//! warnings on standard error ([`range_warnings`]); the caller may add them to its result.

use crate::args::IdentDataArgs;
use crate::term::Term;
use armcal::machine::Machine;
use armcal_io::artefacts::ArtefactsFile;
use armcal_io::ident_data::{add_joint_log, read_ident_data, IdentData};
use armcal_io::output::{refuse_repeated_inputs, Outputs, RepeatedInput};
use armcal_io::poses::RangeNote;
use std::path::Path;

/// Declare the data files as the run's inputs (before its outputs), so no output replaces
/// one.
pub fn declare(outs: &mut Outputs, a: &IdentDataArgs) {
    for d in &a.data {
        outs.input("--data", d);
    }
    for j in &a.joint_log {
        outs.input("--joint-log", &j.path);
    }
}

/// Read every `--data` file and `--joint-log` recording for machine `m` and the artefacts
/// `art`, refusing a file given twice; the joint-range notes go to `t` as warnings (and stay
/// in [`IdentData::range_notes`]).
///
/// # Errors
/// [`RepeatedInput`] for a file given twice (under any spelling or link); the readers' located
/// errors, a joint log's with its option as context.
pub fn load(
    a: &IdentDataArgs,
    m: &Machine,
    art: &ArtefactsFile,
    t: &mut Term,
) -> anyhow::Result<IdentData> {
    refuse_repeated(a)?;
    let mut data = read_ident_data(&a.data, m, art)?;
    for j in &a.joint_log {
        add_joint_log(&mut data, &j.path, j.kind, &j.target, m, art).map_err(|e| {
            anyhow::Error::new(e).context(format!("--joint-log {}", super::name(&j.spec)))
        })?;
    }
    range_warnings(t, &data.range_notes);
    Ok(data)
}

/// The joint-range notes of any reader as warnings on standard error, one line each.
pub fn range_warnings(t: &mut Term, notes: &[RangeNote]) {
    for n in notes {
        t.note(format!("warning: {n}"));
    }
}

/// Refuse an input file given twice, as --data or --joint-log (its rows would count twice),
/// compared by device and inode so another spelling, a symbolic link or a hard link is
/// caught: the rule of every command's repeated inputs
/// ([`armcal_io::output::refuse_repeated_inputs`]).
fn refuse_repeated(a: &IdentDataArgs) -> Result<(), RepeatedInput> {
    let given: Vec<(&str, &Path)> = a
        .data
        .iter()
        .map(|p| ("--data", p.as_path()))
        .chain(
            a.joint_log
                .iter()
                .map(|j| ("--joint-log", j.path.as_path())),
        )
        .collect();
    refuse_repeated_inputs(&given, "its rows would count twice")
}
