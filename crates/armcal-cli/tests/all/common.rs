//! What the modules of this test binary share: the repository's root, the `armcal` binary run
//! from it, and a temporary path as the `&str` an argument list takes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository's root (the commands are run from it, as the README's are).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `armcal ARGS` run from the repository's root.
pub fn armcal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armcal"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("the armcal binary runs")
}

/// A path as an argument (temporary paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}
