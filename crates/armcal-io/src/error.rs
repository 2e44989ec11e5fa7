//! The one error type of the file adapters: every variant says which file and, where it
//! can, which line and column.

use std::fmt;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Where in a file something went wrong. Lines are 1-based (the header of a CSV file is
/// line 1); the column is a name (CSV) or a 1-based character position (TOML).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Location {
    /// The file.
    pub path: PathBuf,
    /// 1-based line, if known.
    pub line: Option<usize>,
    /// Column name or position, if known.
    pub column: Option<String>,
}

impl Location {
    /// A location naming only the file.
    pub fn file(path: impl Into<PathBuf>) -> Self {
        Location {
            path: path.into(),
            line: None,
            column: None,
        }
    }
    /// The same file at `line` (1-based).
    pub fn at_line(mut self, line: usize) -> Self {
        self.line = Some(line);
        self
    }
    /// The same location in column `column`.
    pub fn at_column(mut self, column: impl Into<String>) -> Self {
        self.column = Some(column.into());
        self
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", escape_path(&self.path))?;
        if let Some(l) = self.line {
            write!(f, ", line {l}")?;
        }
        if let Some(c) = &self.column {
            write!(f, ", column {}", echo(c))?;
        }
        Ok(())
    }
}

/// Text for a message or the terminal with every control character escaped (`\n`, `\t`,
/// `\u{1b}`, and the bidirectional overrides that reorder what a terminal shows), so that a
/// name or a path from a file can neither break a line nor send escape sequences. Nothing
/// else changes; escaping twice gives the same text.
///
/// ```
/// use armcal_io::error::escape;
/// assert_eq!(escape("arm\u{1b}[31m\nred"), "arm\\u{1b}[31m\\nred");
/// assert_eq!(escape("ROMER µ 2.0"), "ROMER µ 2.0");
/// ```
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_control()
                || matches!(c, '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}') =>
            {
                out.push_str(&format!("\\u{{{:x}}}", c as u32));
            }
            c => out.push(c),
        }
    }
    out
}

/// A path for a message: [`escape`]d (a file name may hold any character but `/`).
pub fn escape_path(p: &std::path::Path) -> String {
    escape(&p.to_string_lossy())
}

/// Where key `key` of a JSON file is: its line (the first `"key":` in the text, at any
/// depth) and the key as the column, as a CSV error names its column. For checks made after
/// a JSON file is parsed (a result's method, machine, covariance): the file is read again,
/// only then. Without the file or the key: the file and the key alone.
///
/// ```
/// use armcal_io::error::json_key_location;
/// let dir = tempfile::tempdir().unwrap();
/// let p = dir.path().join("r.json");
/// std::fs::write(&p, "{\n  \"name\": \"machine\",\n  \"machine\": \"x\"\n}\n").unwrap();
/// assert!(json_key_location(&p, "machine").to_string().ends_with("r.json, line 3, column machine"));
/// ```
pub fn json_key_location(path: &Path, key: &str) -> Location {
    let at = Location::file(path);
    let Ok(text) = std::fs::read_to_string(path) else {
        return at.at_column(key);
    };
    let quoted = format!("\"{key}\"");
    let mut from = 0;
    while let Some(k) = text[from..].find(&quoted) {
        let start = from + k;
        let after = &text[start + quoted.len()..];
        if after.trim_start().starts_with(':') {
            let (line, _) = LineIndex::new(&text).line_col(&text, start);
            return at.at_line(line).at_column(key);
        }
        from = start + quoted.len();
    }
    at.at_column(key)
}

/// A number as a message echoes it: its shortest round-trip form when that is short (at most
/// 24 characters: any double of moderate size), else in scientific notation with 7
/// significant digits (a 1e300 angle is `1.000000e300`, not 301 digits).
pub fn echo_num(v: f64) -> String {
    armcal::conventions::echo_num(v)
}

/// A value from a file as a message repeats it: [`escape`]d and cut to
/// [`crate::limits::MAX_ECHO_CHARS`] characters with an ellipsis.
///
/// ```
/// use armcal_io::error::echo;
/// assert_eq!(echo("da9"), "da9");
/// let long = "x".repeat(1_000_000);
/// assert_eq!(echo(&long), format!("{}…", "x".repeat(40)));
/// ```
pub fn echo(s: &str) -> String {
    let max = crate::limits::MAX_ECHO_CHARS;
    let mut cut: String = s.chars().take(max + 1).collect();
    let long = cut.chars().count() > max;
    if long {
        cut = cut.chars().take(max).collect();
    }
    let mut out = escape(&cut);
    if long {
        out.push('…');
    }
    out
}

/// Where each line of a text starts, computed once, so that turning many byte offsets into
/// lines and columns costs a binary search each (not a count from the start of the file,
/// which made a reader quadratic: issue 19, class 5). Lines end at `\n`; columns count
/// characters, 1-based.
///
/// ```
/// use armcal_io::error::LineIndex;
/// let text = "a = 1\n# comment\nbé = 2\n";
/// let ix = LineIndex::new(text);
/// assert_eq!(ix.line_col(text, 0), (1, 1));
/// assert_eq!(ix.line_col(text, text.find('=').unwrap()), (1, 3));
/// assert_eq!(ix.line_col(text, text.rfind('=').unwrap()), (3, 4));
/// assert_eq!(ix.line_col(text, usize::MAX), (4, 1));
/// ```
#[derive(Debug, Clone)]
pub struct LineIndex {
    /// Byte offset of the start of every line; the first is 0.
    starts: Vec<usize>,
}

impl LineIndex {
    /// The index of `text` (one pass).
    pub fn new(text: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(
            text.bytes()
                .enumerate()
                .filter(|(_, b)| *b == b'\n')
                .map(|(i, _)| i + 1),
        );
        LineIndex { starts }
    }

    /// 1-based line and column (in characters) of byte `offset` of `text` (the text the
    /// index was made from); an offset past the end is the end, one inside a character
    /// that character.
    pub fn line_col(&self, text: &str, offset: usize) -> (usize, usize) {
        let mut o = offset.min(text.len());
        while o > 0 && !text.is_char_boundary(o) {
            o -= 1;
        }
        let line = self.starts.partition_point(|s| *s <= o).max(1);
        let start = self.starts[line - 1].min(o);
        let col = text.get(start..o).map_or(0, |s| s.chars().count()) + 1;
        (line, col)
    }

    /// The 1-based line of byte `offset`.
    pub fn line(&self, offset: usize) -> usize {
        self.starts.partition_point(|s| *s <= offset).max(1)
    }

    /// The text of 1-based line `line` (without its line break), or `""`.
    pub fn line_text<'t>(&self, text: &'t str, line: usize) -> &'t str {
        let Some(start) = line.checked_sub(1).and_then(|i| self.starts.get(i)) else {
            return "";
        };
        let end = self.starts.get(line).map_or(text.len(), |e| e - 1);
        let s = text.get(*start..end.max(*start)).unwrap_or("");
        s.strip_suffix('\r').unwrap_or(s)
    }
}

/// An error reading or writing one of armcal's file formats.
#[derive(Debug, Error)]
pub enum FormatError {
    /// The file could not be opened, read or written.
    #[error("{}: {source}", escape_path(path))]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The content is malformed or invalid.
    #[error("{location}: {}", escape(message))]
    Invalid {
        /// Where.
        location: Location,
        /// What is wrong, for a person.
        message: String,
    },
    /// An output file that armcal will not write (it is an input, a directory, read-only,
    /// ...; see [`crate::output`]). Nothing was written.
    #[error("{}: {}", escape_path(path), escape(reason))]
    Refused {
        /// The output asked for.
        path: PathBuf,
        /// Why it is refused, and what to do instead.
        reason: String,
    },
    /// A computed value to be written is NaN or infinite: the computation failed, and the
    /// file is not written (exit code 1, not 2).
    #[error(
        "{}: not written: {what} is not a finite number ({value})",
        escape_path(path)
    )]
    NotFinite {
        /// The output.
        path: PathBuf,
        /// Which value, with its unit.
        what: String,
        /// The value.
        value: f64,
    },
}

impl FormatError {
    /// An invalid-content error at `location`.
    pub fn invalid(location: Location, message: impl Into<String>) -> Self {
        FormatError::Invalid {
            location,
            message: message.into(),
        }
    }
    /// An IO error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        FormatError::Io {
            path: path.into(),
            source,
        }
    }
    /// A refused output.
    pub fn refused(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        FormatError::Refused {
            path: path.into(),
            reason: reason.into(),
        }
    }
    /// The location, if the error has one beyond the file.
    pub fn location(&self) -> Option<&Location> {
        match self {
            FormatError::Invalid { location, .. } => Some(location),
            _ => None,
        }
    }
}

/// Write `contents` to `path` by the rules of [`crate::output`] (atomic replacement of a
/// regular file; a device or FIFO written through; a directory, a read-only file or a
/// dangling symbolic link refused), so a failure never leaves a half-written or corrupted
/// output behind. Several outputs of one run: use [`crate::output::Outputs`].
pub fn write_atomic(path: &std::path::Path, contents: &[u8]) -> Result<(), FormatError> {
    let mut outs = crate::output::Outputs::new(false);
    let slot = outs.output("output", path)?;
    outs.set(slot, contents.to_vec());
    outs.commit()
}

/// Read a text file; bytes that are not UTF-8 are an error naming the line they are on.
pub fn read_text(path: &std::path::Path) -> Result<String, FormatError> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = valid.iter().filter(|b| **b == b'\n').count() + 1;
        FormatError::invalid(
            Location::file(path).at_line(line),
            "the file is not valid UTF-8 text",
        )
    })
}

/// Exit codes of a fit's error: 1 if the computation failed (no convergence, a singular
/// problem), 2 if the points cannot define the shape (too few, degenerate, a bad parameter).
fn fit_exit_code(e: &armcal::fit::FitError) -> u8 {
    use armcal::fit::FitError;
    match e {
        FitError::NotConverged { .. } | FitError::Singular { .. } => 1,
        _ => 2,
    }
}

/// The exit code one error of a chain stands for, by the CLI's rule: `Some(2)` bad input (a
/// file, a value, an option, an output that may not be written), `Some(1)` a failed
/// computation (no convergence, undetermined, implausible or non-finite), `None` for an error
/// that is not armcal's own (the caller looks further down the chain, and gives 1 at its
/// end). One place for the CLI's exit code and the Python package's two exceptions.
pub fn exit_code_of(cause: &(dyn std::error::Error + 'static)) -> Option<u8> {
    use armcal::calib::CalibError;
    use armcal::identify::IdentifyError;
    use armcal::standards::StandardsError;
    if let Some(f) = cause.downcast_ref::<FormatError>() {
        return Some(match f {
            FormatError::NotFinite { .. } => 1,
            _ => 2,
        });
    }
    if let Some(u) = cause.downcast_ref::<crate::urdf_export::UrdfExportError>() {
        use crate::urdf_export::UrdfExportError as U;
        return Some(match u {
            U::Format(FormatError::NotFinite { .. }) => 1,
            U::Format(_) => 2,
            U::Export(_) | U::SelfCheck { .. } => 1,
        });
    }
    if cause
        .downcast_ref::<crate::output::RepeatedInput>()
        .is_some()
    {
        return Some(2);
    }
    if let Some(f) = cause.downcast_ref::<armcal::fit::FitError>() {
        return Some(fit_exit_code(f));
    }
    if let Some(d) = cause.downcast_ref::<armcal::identify::design::DesignError>() {
        use armcal::identify::design::DesignError as D;
        return match d {
            D::InvalidOption(_) | D::BadArtefacts(_) => Some(2),
            D::NotReached { .. } | D::Singular(_) => Some(1),
            D::Identify(i) => exit_code_of(i),
        };
    }
    if let Some(p) = cause.downcast_ref::<armcal::identify::placement::PlacementError>() {
        use armcal::identify::placement::PlacementError as P;
        return match p {
            P::InvalidOption(_) | P::Unplaceable(_) => Some(2),
            P::Design(d) => exit_code_of(d),
        };
    }
    if let Some(i) = cause.downcast_ref::<IdentifyError>() {
        return Some(match i {
            IdentifyError::BadData(_)
            | IdentifyError::InvalidOption(_)
            | IdentifyError::Machine(_) => 2,
            IdentifyError::NotConverged { .. }
            | IdentifyError::Implausible { .. }
            | IdentifyError::BadRows(_)
            | IdentifyError::NothingIdentifiable(_)
            | IdentifyError::Ik(_) => 1,
        });
    }
    if let Some(s) = cause.downcast_ref::<StandardsError>() {
        return Some(match s {
            StandardsError::Fit { source, .. } => fit_exit_code(source),
            StandardsError::BadData(_)
            | StandardsError::InvalidOption(_)
            | StandardsError::Unreachable(_) => 2,
        });
    }
    if let Some(c) = cause.downcast_ref::<CalibError>() {
        return Some(match c {
            CalibError::TooFewPoints { .. }
            | CalibError::OutOfRange { .. }
            | CalibError::OutsideVolume { .. }
            | CalibError::InvalidOption(_)
            | CalibError::NotSixAxis { .. }
            | CalibError::Machine(_) => 2,
            CalibError::Fit { source, .. } => fit_exit_code(source),
            _ => 1,
        });
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Numbers are echoed short: a huge or tiny one in scientific notation (issue 19, class 4).
    #[test]
    fn numbers_are_echoed_short() {
        assert_eq!(echo_num(400.0), "400");
        assert_eq!(echo_num(-0.25), "-0.25");
        assert_eq!(echo_num(6.981317007977318), "6.981317007977318");
        assert_eq!(echo_num(1e300), "1.000000e300");
        assert_eq!(echo_num(1.234_567_890_123_4e-20), "1.234568e-20");
        assert!(echo_num(f64::MAX).len() < 20);
        assert_eq!(echo_num(f64::NAN), "NaN");
    }
}
