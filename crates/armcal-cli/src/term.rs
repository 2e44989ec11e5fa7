//! The terminal. A subcommand never prints: it puts its report into a [`Term`], and `main`
//! writes the report with [`deliver`] once the command has succeeded, that is after every
//! output file is written. So a closed or full standard output can never stop a file from
//! being written, and writing to it is an `io::Result`, never a panic:
//!
//! * a closed pipe (`armcal ... | head -1`): a quiet stop, exit code 0 (the files are
//!   written; the reader wanted no more);
//! * any other error (a full disk, `>/dev/full`): an error message on standard error, exit
//!   code 1.

use std::io::{self, Write};

/// A command's report: text for standard output, and notes for standard error.
#[derive(Debug, Default)]
pub struct Term {
    out: String,
    notes: String,
    /// The exit code of a command that ran but whose verdict is not a success (`armcal test`:
    /// 3 a figure fails, 4 a figure is not decidable or not measured); 0 otherwise.
    verdict: u8,
}

impl Term {
    /// Append one line (a newline is added) to the report. Every control character in it,
    /// line breaks too, is escaped, whatever the text came from (a machine's name, a label
    /// from a file).
    pub fn line(&mut self, text: impl AsRef<str>) {
        self.out.push_str(&armcal_io::error::escape(text.as_ref()));
        self.out.push('\n');
    }

    /// Append text as it is (line breaks kept, other control characters escaped).
    pub fn text(&mut self, text: &str) {
        push_clean(&mut self.out, text);
    }

    /// A line for standard error (progress notes that must not mix with a piped report).
    pub fn note(&mut self, text: impl AsRef<str>) {
        push_clean(&mut self.notes, text.as_ref());
        self.notes.push('\n');
    }

    /// Set the exit code of a verdict (kept at the largest set).
    pub fn set_verdict(&mut self, code: u8) {
        self.verdict = self.verdict.max(code);
    }

    /// The exit code of the verdict (0: success).
    pub fn verdict(&self) -> u8 {
        self.verdict
    }

    /// The report so far.
    #[cfg(test)]
    pub fn report(&self) -> &str {
        &self.out
    }
}

fn push_clean(buf: &mut String, text: &str) {
    for (i, line) in text.split('\n').enumerate() {
        if i > 0 {
            buf.push('\n');
        }
        buf.push_str(&armcal_io::error::escape(line));
    }
}

/// How delivering a report ended.
#[derive(Debug, PartialEq, Eq)]
pub enum Delivered {
    /// All of it was written.
    All,
    /// The reader closed the pipe; the rest was dropped.
    ReaderGone,
}

/// Write a report to `out` and its notes to `err`. A broken pipe is not an error (see the
/// module documentation); a failure to write the notes is ignored (standard error is the
/// last resort).
pub fn deliver(term: &Term, out: &mut impl Write, err: &mut impl Write) -> io::Result<Delivered> {
    let r = out.write_all(term.out.as_bytes()).and_then(|_| out.flush());
    let _ = err.write_all(term.notes.as_bytes());
    match r {
        Ok(()) => Ok(Delivered::All),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(Delivered::ReaderGone),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Failing(io::ErrorKind);
    impl Write for Failing {
        fn write(&mut self, _: &[u8]) -> io::Result<usize> {
            Err(io::Error::from(self.0))
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn broken_pipe_is_a_quiet_stop_and_other_errors_are_errors() {
        let mut t = Term::default();
        t.line("a\u{1b}[31m b\nc");
        t.note("note");
        assert_eq!(t.report(), "a\\u{1b}[31m b\\nc\n");
        t.text("x\ny\u{7}\n");
        assert!(t.report().ends_with("\nx\ny\\u{7}\n"), "{}", t.report());
        let mut err = Vec::new();
        let r = deliver(&t, &mut Failing(io::ErrorKind::BrokenPipe), &mut err).unwrap();
        assert_eq!(r, Delivered::ReaderGone);
        assert_eq!(err, b"note\n");
        let e = deliver(&t, &mut Failing(io::ErrorKind::Other), &mut Vec::new());
        assert!(e.is_err());
        let mut out = Vec::new();
        assert_eq!(
            deliver(&t, &mut out, &mut Vec::new()).unwrap(),
            Delivered::All
        );
        assert_eq!(out, t.report().as_bytes());
    }
}
