//! The one error type of the file adapters: every variant says which file and, where it
//! can, which line and column.

use std::fmt;
use std::path::PathBuf;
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
        write!(f, "{}", self.path.display())?;
        if let Some(l) = self.line {
            write!(f, ", line {l}")?;
        }
        if let Some(c) = &self.column {
            write!(f, ", column {c}")?;
        }
        Ok(())
    }
}

/// An error reading or writing one of armcal's file formats.
#[derive(Debug, Error)]
pub enum FormatError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The content is malformed or invalid.
    #[error("{location}: {message}")]
    Invalid {
        /// Where.
        location: Location,
        /// What is wrong, for a person.
        message: String,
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
    /// The location, if the error has one beyond the file.
    pub fn location(&self) -> Option<&Location> {
        match self {
            FormatError::Invalid { location, .. } => Some(location),
            FormatError::Io { .. } => None,
        }
    }
}

/// Write `contents` to `path` atomically: into a temporary file beside it, then renamed over
/// it, so a failure never leaves a half-written or corrupted output behind.
pub fn write_atomic(path: &std::path::Path, contents: &[u8]) -> Result<(), FormatError> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{file_name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(FormatError::io(path, e));
    }
    Ok(())
}
