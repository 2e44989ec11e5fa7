//! Output files, written safely: the one mechanism every subcommand writes its files with.
//!
//! A run first names its inputs ([`Outputs::input`]) and its outputs ([`Outputs::output`]);
//! conflicts and unwritable targets are refused at once, before any work. When the results
//! are ready, [`Outputs::set`] gives each output its bytes and [`Outputs::commit`] writes
//! them all, or none.
//! A large output is streamed instead ([`Outputs::stream`]): written as it is computed into
//! an unnamed temporary file on the target's file system, which has no name to leave behind,
//! and copied into place by the same commit (so the rules below hold for it too; the signals
//! are then held for the time of the copy).
//!
//! The rules (the README's "Safety rules"):
//!
//! * **Regular file, or a new file**: written to a fresh temporary file in the same
//!   directory (random name `.armcal-XXXXXX.tmp`, created with `O_EXCL`, so a planted file
//!   or symbolic link there is never written through), flushed to disk, then renamed over
//!   the target: a reader sees the old file or the new one, never a part. A replaced file
//!   keeps its permission bits (and, where allowed, its owner); a new one gets `0666` less
//!   the umask, as a shell redirection would.
//! * **Symbolic link**: followed; the file it resolves to is replaced by the rule above and
//!   the link is kept. A link to a missing file is refused.
//! * **Character device or FIFO** (`/dev/null`, `/dev/stdout`, a named pipe): written
//!   through, never replaced (as root, `--output /dev/null` must not replace the system's
//!   `/dev/null` with a regular file).
//! * **Read-only file** (no write permission bit, or one this user may not write): refused;
//!   armcal does not replace what it may not write, even where the directory would let it.
//! * **Directory, block device, socket**: refused.
//! * **An output that is also an input** of the same run (the same file, compared by device
//!   and inode, so another spelling, a symbolic link or a hard link is caught): refused,
//!   unless the run allows it (`--overwrite`). **Two outputs that are the same file**:
//!   always refused (one would be lost), except devices and FIFOs.
//! * **Several outputs**: all are staged as temporary files first; only when every one is
//!   written are they renamed into place. If one fails, the others are removed, and files
//!   they had already replaced are put back, so a failed run leaves its outputs as they
//!   were. Devices and FIFOs are written before the files are staged (they cannot be undone).
//! * **Interruption**: SIGINT, SIGTERM, SIGHUP and SIGQUIT are held back while the files are
//!   staged and renamed (a few milliseconds) and act right after, so an interrupted run
//!   leaves no temporary file; only SIGKILL or a crash in that window can leave a
//!   `.armcal-*.tmp` file. The temporary name does not grow with the target's, so a long
//!   target name works.

use crate::error::{escape_path, FormatError};
use std::fs::{self, File, Metadata};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use tempfile::{NamedTempFile, TempPath};

/// Prefix of armcal's temporary files.
pub const TEMP_PREFIX: &str = ".armcal-";
/// Suffix of armcal's temporary files.
pub const TEMP_SUFFIX: &str = ".tmp";

/// Which file a path is: device and inode for an existing file, the directory's device and
/// inode and the name for one that does not exist yet.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
enum Identity {
    Existing(u64, u64),
    New(u64, u64, std::ffi::OsString),
}

#[cfg(unix)]
fn ids(m: &Metadata) -> (u64, u64) {
    use std::os::unix::fs::MetadataExt;
    (m.dev(), m.ino())
}

#[cfg(not(unix))]
fn ids(_m: &Metadata) -> (u64, u64) {
    (0, 0)
}

/// The identity of an existing file (symbolic links followed), if it exists.
fn existing_identity(path: &Path) -> Option<Identity> {
    let m = fs::metadata(path).ok()?;
    if cfg!(unix) {
        let (d, i) = ids(&m);
        Some(Identity::Existing(d, i))
    } else {
        // no inodes: compare canonical paths, hashed into the pair
        let c = fs::canonicalize(path).ok()?;
        Some(Identity::New(0, 0, c.into_os_string()))
    }
}

/// An input file given twice to options whose contents add up (`--data`, `--joint-log`,
/// `report --test`): the second would count its rows again. Inputs are compared as outputs
/// are, by device and inode (symbolic links followed), so another spelling, a symbolic link
/// or a hard link is caught (issue 19, class 3). Bad input: exit code 2.
#[derive(Debug, thiserror::Error)]
#[error(
    "{flag} {} is the same file as {first_flag} {}: {consequence}",
    escape_path(path),
    escape_path(first)
)]
pub struct RepeatedInput {
    /// The option of the second mention.
    pub flag: String,
    /// The path as given the second time.
    pub path: PathBuf,
    /// The option of the first mention.
    pub first_flag: String,
    /// The path as given the first time.
    pub first: PathBuf,
    /// What counting it twice would do ("its rows would count twice").
    pub consequence: String,
}

/// Refuse an input given twice among `given` (option, path), by [`RepeatedInput`]'s rule;
/// a path that cannot be examined is left to its reader (which says why).
///
/// ```
/// use armcal_io::output::refuse_repeated_inputs;
/// let dir = tempfile::tempdir()?;
/// let d = dir.path().join("d.csv");
/// std::fs::write(&d, "kind\n")?;
/// let link = dir.path().join("link.csv");
/// std::fs::hard_link(&d, &link)?;
/// let e = refuse_repeated_inputs(&[("--data", &d), ("--data", &link)], "its rows would count twice")
///     .unwrap_err();
/// assert!(e.to_string().contains("link.csv is the same file as --data"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn refuse_repeated_inputs(
    given: &[(&str, &Path)],
    consequence: &str,
) -> Result<(), RepeatedInput> {
    let mut seen: std::collections::HashMap<Identity, usize> = std::collections::HashMap::new();
    for (i, (flag, path)) in given.iter().enumerate() {
        let Some(id) = existing_identity(path) else {
            continue;
        };
        if let Some(&j) = seen.get(&id) {
            return Err(RepeatedInput {
                flag: flag.to_string(),
                path: path.to_path_buf(),
                first_flag: given[j].0.to_string(),
                first: given[j].1.to_path_buf(),
                consequence: consequence.to_string(),
            });
        }
        seen.insert(id, i);
    }
    Ok(())
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// What an output path is, and how it will be written.
#[derive(Debug, Clone)]
enum Target {
    /// A regular file (existing or to be created) at this path, symbolic links resolved;
    /// replaced atomically. `existing`: its metadata, if it exists.
    Replace {
        resolved: PathBuf,
        existing: Option<Metadata>,
    },
    /// A character device or a FIFO: opened and written, never replaced.
    WriteThrough,
}

#[cfg(unix)]
fn is_char_or_fifo(ft: &fs::FileType) -> bool {
    use std::os::unix::fs::FileTypeExt;
    ft.is_char_device() || ft.is_fifo()
}

#[cfg(not(unix))]
fn is_char_or_fifo(_ft: &fs::FileType) -> bool {
    false
}

/// Classify `path` by the rules of the module documentation.
fn classify(path: &Path) -> Result<Target, FormatError> {
    let refuse = |why: String| FormatError::refused(path, why);
    let link = match fs::symlink_metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            let dir = parent_dir(path);
            return match fs::metadata(&dir) {
                Ok(m) if m.is_dir() => Ok(Target::Replace {
                    resolved: path.to_path_buf(),
                    existing: None,
                }),
                Ok(_) => Err(refuse(format!(
                    "cannot create this file: `{}` is not a directory",
                    escape_path(&dir)
                ))),
                Err(e) if e.kind() == io::ErrorKind::NotFound => Err(refuse(format!(
                    "cannot create this file: the directory `{}` does not exist",
                    escape_path(&dir)
                ))),
                Err(e) => Err(FormatError::io(path, e)),
            };
        }
        Err(e) => return Err(FormatError::io(path, e)),
        Ok(m) => m,
    };
    let (resolved, meta) = if link.file_type().is_symlink() {
        match fs::metadata(path) {
            Ok(m) => {
                let resolved = if m.is_file() {
                    fs::canonicalize(path).map_err(|e| FormatError::io(path, e))?
                } else {
                    path.to_path_buf()
                };
                (resolved, m)
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                let to = fs::read_link(path).unwrap_or_default();
                return Err(refuse(format!(
                    "a symbolic link to a missing file (`{}`): armcal follows links to \
                     existing files only",
                    escape_path(&to)
                )));
            }
            Err(e) => return Err(FormatError::io(path, e)),
        }
    } else {
        (path.to_path_buf(), link)
    };
    let ft = meta.file_type();
    if ft.is_file() {
        if meta.permissions().readonly() {
            return Err(refuse(
                "the file is read-only: armcal does not replace it (make it writable, or \
                 choose another output)"
                    .into(),
            ));
        }
        if let Err(e) = fs::OpenOptions::new().write(true).open(&resolved) {
            if e.kind() == io::ErrorKind::PermissionDenied {
                return Err(refuse(
                    "this user may not write the file: armcal does not replace it".into(),
                ));
            }
        }
        Ok(Target::Replace {
            resolved,
            existing: Some(meta),
        })
    } else if ft.is_dir() {
        Err(refuse("a directory, not a file".into()))
    } else if is_char_or_fifo(&ft) {
        Ok(Target::WriteThrough)
    } else {
        Err(refuse(
            "neither a regular file nor a character device or FIFO (a block device or a \
             socket): armcal does not write it"
                .into(),
        ))
    }
}

/// The identity of an output: existing file, or directory + name of a new one.
fn output_identity(path: &Path, target: &Target) -> Option<Identity> {
    match target {
        Target::Replace {
            existing: Some(_), ..
        }
        | Target::WriteThrough => existing_identity(path),
        Target::Replace {
            resolved,
            existing: None,
        } => {
            let dir = parent_dir(resolved);
            let name = resolved.file_name()?.to_os_string();
            let m = fs::metadata(&dir).ok()?;
            let (d, i) = ids(&m);
            if cfg!(unix) {
                Some(Identity::New(d, i, name))
            } else {
                let c = fs::canonicalize(&dir).ok()?.join(name);
                Some(Identity::New(0, 0, c.into_os_string()))
            }
        }
    }
}

#[derive(Debug)]
struct Named {
    flag: String,
    path: PathBuf,
}

#[derive(Debug)]
struct Planned {
    flag: String,
    path: PathBuf,
    bytes: Option<Content>,
}

/// What an output will hold: bytes in memory, or a streamed file ([`Outputs::stream`]).
#[derive(Debug)]
enum Content {
    Bytes(Vec<u8>),
    File(File),
}

/// An output's content written as it is computed, into an unnamed temporary file (on the
/// target's file system, or the system's temporary directory for a device or FIFO), so that
/// a large output costs no memory. Hand it back with [`Outputs::set_stream`]; the file only
/// gets a name, under the rules of [`Outputs::commit`], when every output is ready, and it
/// vanishes without a trace if the run fails or is interrupted before that.
#[derive(Debug)]
pub struct Stream {
    slot: Slot,
    path: PathBuf,
    file: io::BufWriter<File>,
}

impl Stream {
    /// The output's path (for messages).
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Write for Stream {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.file.write_all(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

/// An output declared with [`Outputs::output`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot(usize);

/// The inputs and outputs of one run; see the module documentation.
///
/// ```
/// use armcal_io::output::Outputs;
/// let dir = tempfile::tempdir()?;
/// let input = dir.path().join("in.csv");
/// std::fs::write(&input, "x_mm\n1\n")?;
/// let mut outs = Outputs::new(false);
/// outs.input("--data", &input);
/// assert!(outs.output("--output", &input).is_err()); // would replace the input
/// let a = outs.output("--output", &dir.path().join("a.json"))?;
/// let b = outs.output("--write-machine", &dir.path().join("b.toml"))?;
/// outs.set(a, b"{}\n".to_vec());
/// outs.set(b, b"name = \"x\"\n".to_vec());
/// outs.commit()?;
/// assert_eq!(std::fs::read(dir.path().join("a.json"))?, b"{}\n");
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Default)]
pub struct Outputs {
    overwrite_inputs: bool,
    inputs: Vec<Named>,
    outputs: Vec<Planned>,
}

impl Outputs {
    /// A run's set of outputs; `overwrite_inputs`: an output may replace an input file.
    pub fn new(overwrite_inputs: bool) -> Self {
        Outputs {
            overwrite_inputs,
            ..Outputs::default()
        }
    }

    /// Declare an input file (`flag` names it in messages, e.g. `--data`). Declare the
    /// inputs before the outputs.
    pub fn input(&mut self, flag: &str, path: &Path) {
        self.inputs.push(Named {
            flag: flag.into(),
            path: path.to_path_buf(),
        });
    }

    /// Declare an output file and check it now: its kind (see the module documentation),
    /// that it is none of the inputs (unless allowed) and none of the other outputs.
    ///
    /// # Errors
    /// [`FormatError::Refused`] saying why; [`FormatError::Io`] if the file cannot be
    /// examined.
    pub fn output(&mut self, flag: &str, path: &Path) -> Result<Slot, FormatError> {
        self.check(flag, path, self.outputs.len())?;
        self.outputs.push(Planned {
            flag: flag.into(),
            path: path.to_path_buf(),
            bytes: None,
        });
        Ok(Slot(self.outputs.len() - 1))
    }

    /// Declare an output if there is one.
    pub fn optional(
        &mut self,
        flag: &str,
        path: Option<&Path>,
    ) -> Result<Option<Slot>, FormatError> {
        path.map(|p| self.output(flag, p)).transpose()
    }

    /// Check output `path` (to be output number `index`) against the inputs and the
    /// outputs before it.
    fn check(&self, flag: &str, path: &Path, index: usize) -> Result<Target, FormatError> {
        let target = classify(path)?;
        let Some(id) = output_identity(path, &target) else {
            return Ok(target);
        };
        if !self.overwrite_inputs {
            for i in &self.inputs {
                if existing_identity(&i.path).as_ref() == Some(&id) {
                    return Err(FormatError::refused(
                        path,
                        format!(
                            "`{flag}` is the same file as the input `{}` ({}): writing it would \
                             replace that input; choose another file, or give --overwrite to \
                             replace it",
                            i.flag,
                            escape_path(&i.path)
                        ),
                    ));
                }
            }
        }
        if matches!(target, Target::Replace { .. }) {
            for o in &self.outputs[..index] {
                let other = classify(&o.path)
                    .ok()
                    .and_then(|t| output_identity(&o.path, &t));
                if other.as_ref() == Some(&id) {
                    return Err(FormatError::refused(
                        path,
                        format!(
                            "`{flag}` and `{}` name the same file ({}): one output would be \
                             lost; give them different files",
                            o.flag,
                            escape_path(&o.path)
                        ),
                    ));
                }
            }
        }
        Ok(target)
    }

    /// Give an output its content.
    pub fn set(&mut self, slot: Slot, bytes: Vec<u8>) {
        if let Some(p) = self.outputs.get_mut(slot.0) {
            p.bytes = Some(Content::Bytes(bytes));
        }
    }

    /// Start writing an output's content as it is computed (see [`Stream`]).
    ///
    /// # Errors
    /// [`FormatError::Io`] if no temporary file can be made beside the target.
    pub fn stream(&self, slot: Slot) -> Result<Stream, FormatError> {
        let Some(o) = self.outputs.get(slot.0) else {
            return Err(FormatError::refused(
                "(unknown output)",
                "an output that was never declared",
            ));
        };
        let dir = match classify(&o.path)? {
            Target::Replace { resolved, .. } => parent_dir(&resolved),
            Target::WriteThrough => std::env::temp_dir(),
        };
        let file = tempfile::tempfile_in(&dir).map_err(|e| FormatError::io(&o.path, e))?;
        Ok(Stream {
            slot,
            path: o.path.clone(),
            file: io::BufWriter::with_capacity(1 << 16, file),
        })
    }

    /// Give an output the content streamed into `s`.
    ///
    /// # Errors
    /// [`FormatError::Io`] if the buffered rest cannot be written.
    pub fn set_stream(&mut self, s: Stream) -> Result<(), FormatError> {
        let Stream { slot, path, file } = s;
        let file = file
            .into_inner()
            .map_err(|e| FormatError::io(&path, e.into_error()))?;
        if let Some(p) = self.outputs.get_mut(slot.0) {
            p.bytes = Some(Content::File(file));
        }
        Ok(())
    }

    /// Give an output its content if it was declared.
    pub fn set_optional(&mut self, slot: Option<Slot>, bytes: impl FnOnce() -> Vec<u8>) {
        if let Some(s) = slot {
            self.set(s, bytes());
        }
    }

    /// The paths of the outputs, in declaration order.
    pub fn paths(&self) -> impl Iterator<Item = &Path> {
        self.outputs.iter().map(|o| o.path.as_path())
    }

    /// Write every output that has content, or none (see the module documentation).
    ///
    /// # Errors
    /// A target that became unwritable since it was declared ([`FormatError::Refused`]),
    /// or an IO error ([`FormatError::Io`], naming the file); the files are then as they
    /// were before the run.
    pub fn commit(self) -> Result<(), FormatError> {
        self.commit_with(|| {})
    }

    fn commit_with(self, between_stage_and_rename: impl FnOnce()) -> Result<(), FormatError> {
        // the checks again: the files may have changed while the run computed
        let mut replace = Vec::new();
        let mut through = Vec::new();
        for (k, o) in self.outputs.iter().enumerate() {
            let Some(bytes) = &o.bytes else { continue };
            match self.check(&o.flag, &o.path, k)? {
                Target::WriteThrough => through.push((o, bytes)),
                Target::Replace { resolved, existing } => {
                    replace.push((o, bytes, resolved, existing))
                }
            }
        }
        for (o, bytes) in through {
            write_through(&o.path, bytes).map_err(|e| FormatError::io(&o.path, e))?;
        }
        if replace.is_empty() {
            return Ok(());
        }
        let _held = signals::Hold::new();
        let mut staged = Vec::with_capacity(replace.len());
        for (o, bytes, resolved, existing) in replace {
            let tmp = stage(&resolved, bytes, existing.as_ref())
                .map_err(|e| FormatError::io(&o.path, e))?;
            staged.push((o, tmp, resolved, existing.is_some()));
        }
        between_stage_and_rename();
        // rename each into place, keeping a link to the file it replaces until all are done
        let mut done: Vec<(PathBuf, Option<TempPath>)> = Vec::with_capacity(staged.len());
        let mut failure = None;
        for (o, tmp, resolved, existed) in staged {
            let backup = if existed {
                match backup(&resolved) {
                    Ok(b) => Some(b),
                    Err(e) => {
                        failure = Some(FormatError::io(&o.path, e));
                        break;
                    }
                }
            } else {
                None
            };
            if let Err(e) = tmp.persist(&resolved) {
                failure = Some(FormatError::io(&o.path, e.error));
                break;
            }
            done.push((resolved, backup));
        }
        if let Some(err) = failure {
            // undo: put back what was replaced, remove what was new
            for (resolved, backup) in done.into_iter().rev() {
                match backup {
                    Some(b) => {
                        let _ = b.persist(&resolved);
                    }
                    None => {
                        let _ = fs::remove_file(&resolved);
                    }
                }
            }
            return Err(err);
        }
        let mut dirs: Vec<PathBuf> = done.iter().map(|(r, _)| parent_dir(r)).collect();
        drop(done); // removes the backups
        dirs.dedup();
        for d in dirs {
            // make the renames durable; not every file system can sync a directory
            if let Ok(f) = File::open(&d) {
                let _ = f.sync_all();
            }
        }
        Ok(())
    }
}

/// Copy an output's content into `w`.
fn copy_content(content: &Content, w: &mut impl Write) -> io::Result<()> {
    match content {
        Content::Bytes(b) => w.write_all(b),
        Content::File(f) => {
            use std::io::{Seek, SeekFrom};
            let mut f = f;
            f.seek(SeekFrom::Start(0))?;
            io::copy(&mut f, w).map(|_| ())
        }
    }
}

/// Write into an existing device or FIFO (opened without creating or truncating).
fn write_through(path: &Path, content: &Content) -> io::Result<()> {
    let mut f = fs::OpenOptions::new().write(true).open(path)?;
    copy_content(content, &mut f)?;
    f.flush()
}

/// A temporary file beside `target` holding `content`, flushed to disk, with the permissions
/// (and owner, where allowed) of the file it will replace.
fn stage(
    target: &Path,
    content: &Content,
    existing: Option<&Metadata>,
) -> io::Result<NamedTempFile> {
    let mut b = tempfile::Builder::new();
    b.prefix(TEMP_PREFIX).suffix(TEMP_SUFFIX);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // the umask applies, as for a shell redirection
        b.permissions(fs::Permissions::from_mode(0o666));
    }
    let mut tmp = b.tempfile_in(parent_dir(target))?;
    if let Some(m) = existing {
        tmp.as_file().set_permissions(m.permissions())?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt;
            // only root may give a file away; for others this is a no-op or refused
            let _ = std::os::unix::fs::fchown(tmp.as_file(), Some(m.uid()), Some(m.gid()));
        }
    }
    copy_content(content, &mut tmp)?;
    tmp.as_file().sync_all()?;
    Ok(tmp)
}

/// A second name for `target` (a hard link, or a copy where links are not supported),
/// removed when dropped; persisting it puts the file back.
fn backup(target: &Path) -> io::Result<TempPath> {
    let mut b = tempfile::Builder::new();
    b.prefix(TEMP_PREFIX).suffix(".bak");
    let dir = parent_dir(target);
    match b.make_in(&dir, |p| fs::hard_link(target, p)) {
        Ok(t) => Ok(t.into_temp_path()),
        Err(_) => {
            let t = b.tempfile_in(&dir)?;
            fs::copy(target, t.path())?;
            Ok(t.into_temp_path())
        }
    }
}

/// Check that every value is finite before it is written to `path`.
///
/// # Errors
/// [`FormatError::NotFinite`] naming the first value that is not.
pub fn ensure_finite(
    path: &Path,
    what: &str,
    values: impl IntoIterator<Item = f64>,
) -> Result<(), FormatError> {
    for (i, v) in values.into_iter().enumerate() {
        if !v.is_finite() {
            return Err(FormatError::NotFinite {
                path: path.to_path_buf(),
                what: format!("{what} (value {})", i + 1),
                value: v,
            });
        }
    }
    Ok(())
}

/// Holding back the signals that end a process while the outputs are renamed into place.
mod signals {
    /// While alive, SIGINT, SIGTERM, SIGHUP and SIGQUIT wait (this thread; armcal's
    /// program is single-threaded); dropping it lets a pending one act.
    pub struct Hold {
        #[cfg(unix)]
        old: Option<libc::sigset_t>,
    }

    impl Hold {
        #[cfg(unix)]
        pub fn new() -> Hold {
            // SAFETY: sigemptyset/sigaddset fill a local set; pthread_sigmask only changes
            // this thread's mask and writes the old one into `old`.
            unsafe {
                let mut set: libc::sigset_t = std::mem::zeroed();
                let mut old: libc::sigset_t = std::mem::zeroed();
                libc::sigemptyset(&mut set);
                for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGQUIT] {
                    libc::sigaddset(&mut set, s);
                }
                let ok = libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old) == 0;
                Hold {
                    old: ok.then_some(old),
                }
            }
        }
        #[cfg(not(unix))]
        pub fn new() -> Hold {
            Hold {}
        }
    }

    impl Drop for Hold {
        fn drop(&mut self) {
            #[cfg(unix)]
            if let Some(old) = self.old {
                // SAFETY: restores the mask saved by `new`.
                unsafe {
                    libc::pthread_sigmask(libc::SIG_SETMASK, &old, std::ptr::null_mut());
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_files(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(TEMP_PREFIX))
            .collect()
    }

    #[test]
    fn a_failed_rename_puts_back_the_files_already_replaced() {
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("a.json");
        let b = d.path().join("b.toml");
        let c = d.path().join("c.csv");
        fs::write(&a, "old a").unwrap();
        let mut o = Outputs::new(false);
        let sa = o.output("--a", &a).unwrap();
        let sc = o.output("--c", &c).unwrap();
        let sb = o.output("--b", &b).unwrap();
        o.set(sa, b"new a".to_vec());
        o.set(sc, b"new c".to_vec());
        o.set(sb, b"new b".to_vec());
        // b becomes a non-empty directory after staging: its rename must fail
        let err = o
            .commit_with(|| {
                fs::create_dir(&b).unwrap();
                fs::write(b.join("x"), "x").unwrap();
            })
            .unwrap_err();
        assert!(matches!(err, FormatError::Io { .. }), "{err}");
        assert!(err.to_string().contains("b.toml"), "{err}");
        assert_eq!(fs::read_to_string(&a).unwrap(), "old a");
        assert!(!c.exists(), "a new output of a failed run is removed");
        assert!(
            temp_files(d.path()).is_empty(),
            "{:?}",
            temp_files(d.path())
        );
    }

    #[cfg(unix)]
    #[test]
    fn replaced_files_keep_their_mode_and_new_ones_follow_the_umask() {
        use std::os::unix::fs::PermissionsExt;
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("a");
        fs::write(&a, "old").unwrap();
        fs::set_permissions(&a, fs::Permissions::from_mode(0o640)).unwrap();
        write_atomic_for_test(&a, b"new");
        let m = fs::metadata(&a).unwrap().permissions().mode() & 0o777;
        assert_eq!(m, 0o640);
        let n = d.path().join("n");
        write_atomic_for_test(&n, b"new");
        let m = fs::metadata(&n).unwrap().permissions().mode() & 0o777;
        assert_ne!(m, 0o600, "not the temporary file's private mode");
        assert_eq!(m & 0o600, 0o600);
    }

    fn write_atomic_for_test(p: &Path, b: &[u8]) {
        crate::error::write_atomic(p, b).unwrap();
    }

    #[test]
    fn a_long_target_name_is_not_made_longer() {
        let d = tempfile::tempdir().unwrap();
        // 255 bytes: the longest name most file systems allow
        let p = d.path().join("n".repeat(255));
        write_atomic_for_test(&p, b"x");
        assert_eq!(fs::read(&p).unwrap(), b"x");
    }

    /// `/dev/null` is written through, never replaced (checked without writing: a bug here
    /// must not replace the machine's `/dev/null`); a directory and a dangling link are refused.
    #[cfg(unix)]
    #[test]
    fn devices_are_written_through_and_odd_targets_refused() {
        assert!(matches!(
            classify(Path::new("/dev/null")),
            Ok(Target::WriteThrough)
        ));
        let d = tempfile::tempdir().unwrap();
        assert!(matches!(
            classify(d.path()),
            Err(FormatError::Refused { .. })
        ));
        let link = d.path().join("l");
        std::os::unix::fs::symlink("nowhere", &link).unwrap();
        let e = classify(&link).unwrap_err().to_string();
        assert!(
            e.contains("a symbolic link to a missing file (`nowhere`)"),
            "{e}"
        );
        let real = d.path().join("real");
        fs::write(&real, "x").unwrap();
        let link2 = d.path().join("l2");
        std::os::unix::fs::symlink("real", &link2).unwrap();
        match classify(&link2) {
            Ok(Target::Replace { resolved, .. }) => {
                assert_eq!(resolved, fs::canonicalize(&real).unwrap())
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn non_finite_values_are_named() {
        let e = ensure_finite(Path::new("o.csv"), "x_mm", [1.0, f64::NAN]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "o.csv: not written: x_mm (value 2) is not a finite number (NaN)"
        );
    }
}
