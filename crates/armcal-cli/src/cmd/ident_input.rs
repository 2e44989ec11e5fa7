//! The identification data of a run, in one place for every command that takes
//! [`IdentDataArgs`] (`armcal identify`, and the commands that read the same data): the
//! `--data` files (identification or measurement CSV) and the `--joint-log` recordings
//! (headerless radians, every line a nest or sphere row of one target), read into one
//! [`IdentData`], the `--data` files first, then the joint logs, each in the order given.
//!
//! The joint-angle rule's notes (angles beyond a joint's declared range, accepted) become
//! warnings on standard error ([`range_warnings`]); the caller may add them to its result.

use super::shown;
use crate::args::{IdentDataArgs, UsageError};
use crate::term::Term;
use armcal::machine::Machine;
use armcal_io::artefacts::ArtefactsFile;
use armcal_io::ident_data::{add_joint_log, read_ident_data, IdentData};
use armcal_io::output::Outputs;
use armcal_io::poses::RangeNote;
use std::path::{Path, PathBuf};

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
/// [`UsageError`] for a file given twice (under any spelling or link); the readers' located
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

/// Which file a path is: device and inode (links followed), or where there are none the
/// canonical path; `None` if it cannot be examined (the reader will say why).
fn identity(p: &Path) -> Option<(u64, u64, Option<PathBuf>)> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let m = std::fs::metadata(p).ok()?;
        Some((m.dev(), m.ino(), None))
    }
    #[cfg(not(unix))]
    {
        std::fs::canonicalize(p).ok().map(|c| (0, 0, Some(c)))
    }
}

/// Refuse an input file given twice, as --data or --joint-log (its rows would count twice),
/// compared by device and inode so another spelling, a symbolic link or a hard link is
/// caught.
fn refuse_repeated(a: &IdentDataArgs) -> Result<(), UsageError> {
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
    let ids: Vec<_> = given.iter().map(|(_, p)| identity(p)).collect();
    for (i, id) in ids.iter().enumerate() {
        let Some(id) = id else { continue };
        if let Some(j) = ids[..i].iter().position(|b| b.as_ref() == Some(id)) {
            return Err(UsageError(format!(
                "{} {} is the same file as {} {}: its rows would count twice",
                given[i].0,
                shown(given[i].1),
                given[j].0,
                shown(given[j].1)
            )));
        }
    }
    Ok(())
}
