//! A small CSV table: a header row of column names, then records; lines starting with `#`
//! are comments, empty lines are skipped. Values are looked up by column name, and every
//! error names the file, the line and the column.
//!
//! Line numbers count line breaks in the text itself (`\n`, `\r\n` or a lone `\r`), so
//! they are right for CRLF files, after comments and blank lines, and after quoted fields
//! that hold line breaks; a record's line is the line it starts on. A UTF-8 byte-order mark
//! at the start is accepted. A [`Table`] holds at most [`MAX_ROWS`] data rows in memory; a
//! [`TableReader`] gives the records of a file of any length one at a time, in bounded
//! memory (issue 10: logs of millions of poses).
//!
//! Numbers written by armcal use Rust's shortest round-trip formatting ([`fmt_f64`]), so a
//! value read back is bit-for-bit the value written.

use crate::error::{echo, FormatError, Location};
use crate::limits::{MAX_COORDINATE_MM, MAX_ROWS};
use std::cell::RefCell;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// One data record with its 1-based line number in the file.
#[derive(Debug, Clone)]
pub struct Record {
    /// 1-based line number (the header is line 1 when there are no comments before it).
    pub line: usize,
    /// The raw fields.
    pub fields: Vec<String>,
}

/// The header of a CSV file: where it came from and its column names; the lookups and
/// number parsing that every reader of records shares ([`Table`] and [`TableReader`]).
#[derive(Debug, Clone)]
pub struct Columns {
    path: PathBuf,
    header_line: usize,
    headers: Vec<String>,
}

/// A parsed CSV file, held in memory (at most [`MAX_ROWS`] records). Its column lookups are
/// those of [`Columns`] (through `Deref`).
#[derive(Debug, Clone)]
pub struct Table {
    columns: Columns,
    records: Vec<Record>,
}

impl std::ops::Deref for Table {
    type Target = Columns;
    fn deref(&self) -> &Columns {
        &self.columns
    }
}

/// The bytes the csv reader has read and the line counter has not yet passed: a window that
/// starts at absolute offset `base` (kept small by [`Lines::trim`]).
#[derive(Debug, Default)]
struct Window {
    base: usize,
    bytes: Vec<u8>,
}

/// A reader that keeps a copy of what passes through it in the shared [`Window`].
struct Tee<R> {
    inner: R,
    window: Rc<RefCell<Window>>,
}

impl<R: Read> Read for Tee<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.window.borrow_mut().bytes.extend_from_slice(&buf[..n]);
        Ok(n)
    }
}

/// Turns the byte offsets the csv reader gives into 1-based line numbers, counting line
/// breaks in the text; offsets must come in increasing order (then the whole file costs one
/// pass, and only the bytes not yet counted are kept).
struct Lines {
    window: Rc<RefCell<Window>>,
    pos: usize,
    line: usize,
}

/// Bytes already counted that are dropped from the window at once.
const TRIM_BYTES: usize = 1 << 16;

impl Lines {
    fn new(window: Rc<RefCell<Window>>) -> Self {
        Lines {
            window,
            pos: 0,
            line: 1,
        }
    }

    /// The line of the record the reader says starts at byte `start`: the reader's start
    /// is before the comment and empty lines it skipped, so skip them here too.
    fn record_line(&mut self, start: usize) -> usize {
        let p = {
            let w = self.window.borrow();
            let at = |p: usize| p.checked_sub(w.base).and_then(|i| w.bytes.get(i)).copied();
            let mut p = start.max(self.pos);
            if p == 0 && w.base == 0 && w.bytes.starts_with(b"\xEF\xBB\xBF") {
                p = 3;
            }
            loop {
                match at(p) {
                    Some(b'#') => {
                        while let Some(c) = at(p) {
                            p += 1;
                            if c == b'\n' {
                                break;
                            }
                            if c == b'\r' {
                                if at(p) == Some(b'\n') {
                                    p += 1;
                                }
                                break;
                            }
                        }
                    }
                    Some(b'\n' | b'\r') => p += 1,
                    _ => break,
                }
            }
            p
        };
        self.line_at(p)
    }

    /// The 1-based line of byte `p` (not before the last one asked).
    fn line_at(&mut self, p: usize) -> usize {
        let w = self.window.borrow();
        let at = |p: usize| p.checked_sub(w.base).and_then(|i| w.bytes.get(i)).copied();
        while self.pos < p {
            match at(self.pos) {
                Some(b'\n') => self.line += 1,
                // a lone CR ends a line too; CRLF is counted at its LF
                Some(b'\r') if at(self.pos + 1) != Some(b'\n') => self.line += 1,
                Some(_) => {}
                None => break,
            }
            self.pos += 1;
        }
        self.line
    }

    /// Forget the bytes before the last position asked.
    fn trim(&mut self) {
        let mut w = self.window.borrow_mut();
        let done = self.pos.saturating_sub(w.base).min(w.bytes.len());
        if done >= TRIM_BYTES {
            w.bytes.drain(..done);
            w.base += done;
        }
    }
}

/// A CSV file read one record at a time, in memory bounded by the longest record (not the
/// file): for logs of millions of rows. The rules are those of [`Table`] (the same header
/// checks, comments, line numbers and errors), without its row limit.
///
/// ```
/// use armcal_io::table::TableReader;
/// let text = "# a log\nx_mm,y_mm\n1,2\n\n3,4\n";
/// let mut r = TableReader::new(std::path::Path::new("log.csv"), text.as_bytes())?;
/// let y = r.columns().column("y_mm")?;
/// let mut lines = Vec::new();
/// while let Some(rec) = r.next_record()? {
///     lines.push((rec.line, r.columns().number(&rec, y)?));
/// }
/// assert_eq!(lines, [(3, 2.0), (5, 4.0)]);
/// # Ok::<(), armcal_io::FormatError>(())
/// ```
pub struct TableReader<R: Read> {
    columns: Columns,
    rdr: csv::Reader<Tee<R>>,
    lines: Lines,
    record: csv::StringRecord,
}

impl TableReader<std::io::BufReader<std::fs::File>> {
    /// Open a file and read its header.
    ///
    /// # Errors
    /// [`FormatError::Io`] if it cannot be opened; the header errors of [`TableReader::new`].
    pub fn open(path: &Path) -> Result<Self, FormatError> {
        let f = std::fs::File::open(path).map_err(|e| FormatError::io(path, e))?;
        TableReader::new(path, std::io::BufReader::new(f))
    }
}

impl<R: Read> TableReader<R> {
    /// Read the header from `reader`; `path` is used only in messages.
    ///
    /// # Errors
    /// No header row, a column named twice, or unreadable text, located.
    pub fn new(path: &Path, reader: R) -> Result<Self, FormatError> {
        let window = Rc::new(RefCell::new(Window::default()));
        let mut lines = Lines::new(window.clone());
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(Tee {
                inner: reader,
                window,
            });
        let loc = || Location::file(path);
        let header_record = rdr
            .headers()
            .map_err(|e| csv_error(path, e, &mut lines))?
            .clone();
        let header_line = header_record
            .position()
            .map_or(1, |p| lines.record_line(p.byte() as usize));
        let headers: Vec<String> = header_record.iter().map(str::to_owned).collect();
        if headers.iter().all(|h| h.is_empty()) {
            return Err(FormatError::invalid(loc(), "the file has no header row"));
        }
        for (i, h) in headers.iter().enumerate() {
            if headers[..i].contains(h) {
                return Err(FormatError::invalid(
                    loc().at_line(header_line).at_column(h.clone()),
                    format!("column `{}` appears twice in the header", echo(h)),
                ));
            }
        }
        Ok(TableReader {
            columns: Columns {
                path: path.to_path_buf(),
                header_line,
                headers,
            },
            rdr,
            lines,
            record: csv::StringRecord::new(),
        })
    }

    /// The file's header.
    pub fn columns(&self) -> &Columns {
        &self.columns
    }

    /// The next data record, or `None` at the end of the file.
    ///
    /// # Errors
    /// A row with the wrong number of fields, text that is not UTF-8, or a read error,
    /// located.
    pub fn next_record(&mut self) -> Result<Option<Record>, FormatError> {
        let more = self
            .rdr
            .read_record(&mut self.record)
            .map_err(|e| csv_error(&self.columns.path, e, &mut self.lines))?;
        if !more {
            return Ok(None);
        }
        let line = self
            .record
            .position()
            .map_or(0, |p| self.lines.record_line(p.byte() as usize));
        self.lines.trim();
        Ok(Some(Record {
            line,
            fields: self.record.iter().map(str::to_owned).collect(),
        }))
    }
}

impl Table {
    /// Read and parse a file.
    pub fn read(path: &Path) -> Result<Table, FormatError> {
        let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
        Table::parse(path, &text)
    }

    /// Parse text; `path` is used only in messages.
    pub fn parse(path: &Path, text: &str) -> Result<Table, FormatError> {
        let mut rdr = TableReader::new(path, text.as_bytes())?;
        let mut records = Vec::new();
        while let Some(r) = rdr.next_record()? {
            if records.len() == MAX_ROWS {
                return Err(FormatError::invalid(
                    Location::file(path).at_line(r.line),
                    format!(
                        "more than {MAX_ROWS} data rows, the most armcal reads from one file \
                         (split the file)"
                    ),
                ));
            }
            records.push(r);
        }
        Ok(Table {
            columns: rdr.columns,
            records,
        })
    }

    /// The data records.
    pub fn records(&self) -> &[Record] {
        &self.records
    }
}

impl Columns {
    /// The file this table came from.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// Column names in file order.
    pub fn headers(&self) -> &[String] {
        &self.headers
    }

    /// 1-based line of the header row.
    pub fn header_line(&self) -> usize {
        self.header_line
    }

    /// Index of a required column, or an error listing the columns present.
    pub fn column(&self, name: &str) -> Result<usize, FormatError> {
        self.headers.iter().position(|h| h == name).ok_or_else(|| {
            let present: Vec<String> = self.headers.iter().map(|h| echo(h)).collect();
            FormatError::invalid(
                Location::file(&self.path).at_line(self.header_line),
                format!(
                    "missing column `{name}` (the header has: {})",
                    present.join(", ")
                ),
            )
        })
    }

    /// Index of an optional column.
    pub fn optional_column(&self, name: &str) -> Option<usize> {
        self.headers.iter().position(|h| h == name)
    }

    /// The location of field `col` of record `rec`.
    pub fn location(&self, rec: &Record, col: usize) -> Location {
        Location::file(&self.path)
            .at_line(rec.line)
            .at_column(self.headers.get(col).cloned().unwrap_or_default())
    }

    /// Field `col` of `rec` as text.
    pub fn text<'a>(&self, rec: &'a Record, col: usize) -> &'a str {
        rec.fields.get(col).map(String::as_str).unwrap_or("")
    }

    /// Field `col` of `rec` as a finite number.
    pub fn number(&self, rec: &Record, col: usize) -> Result<f64, FormatError> {
        let s = self.text(rec, col);
        match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(FormatError::invalid(
                self.location(rec, col),
                format!("`{}` is not a finite number", echo(s)),
            )),
            Err(_) => Err(FormatError::invalid(
                self.location(rec, col),
                if s.is_empty() {
                    "empty field where a number is expected".to_string()
                } else {
                    format!("`{}` is not a number", echo(s))
                },
            )),
        }
    }

    /// Field `col` of `rec` as a measured coordinate, mm: a finite number within
    /// +-[`MAX_COORDINATE_MM`].
    pub fn coordinate_mm(&self, rec: &Record, col: usize) -> Result<f64, FormatError> {
        let v = self.number(rec, col)?;
        check_coordinate_mm(v, || self.location(rec, col))
    }
}

/// The rule of a measured coordinate, mm, for every reader and interface (a point file's
/// `x_mm`, the Python package's point arrays): a finite number within
/// +-[`MAX_COORDINATE_MM`]; the error at `at()`.
///
/// # Errors
/// [`FormatError::Invalid`] saying which rule the value breaks.
pub fn check_coordinate_mm(v: f64, at: impl Fn() -> Location) -> Result<f64, FormatError> {
    if !v.is_finite() {
        return Err(FormatError::invalid(
            at(),
            format!("`{}` is not a finite number", crate::error::echo_num(v)),
        ));
    }
    if v.abs() > MAX_COORDINATE_MM {
        return Err(FormatError::invalid(
            at(),
            format!(
                "{} mm is beyond the limit of +-{MAX_COORDINATE_MM} mm for a measured \
                 coordinate",
                crate::error::echo_num(v)
            ),
        ));
    }
    Ok(v)
}

fn csv_error(path: &Path, e: csv::Error, lines: &mut Lines) -> FormatError {
    let line = e.position().map(|p| lines.record_line(p.byte() as usize));
    let message = match e.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!("this row has {len} fields but the header has {expected_len}"),
        csv::ErrorKind::Utf8 { .. } => "the file is not valid UTF-8 text".to_string(),
        _ => e.to_string(),
    };
    let mut loc = Location::file(path);
    loc.line = line;
    FormatError::invalid(loc, message)
}

/// Format a number in its shortest round-trip form (what data files get; rounding is for
/// the terminal only).
///
/// ```
/// use armcal_io::table::fmt_f64;
/// let x = 0.1 + 0.2;
/// assert_eq!(fmt_f64(x).parse::<f64>()?, x);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn fmt_f64(v: f64) -> String {
    // Rust's Debug for f64 is the shortest string that parses back to the same value, and it
    // switches to exponent notation for very small and very large magnitudes (1e-22, not
    // 0.0000000000000000000001).
    format!("{v:?}")
}

/// A CSV writer into memory; write the bytes with [`crate::error::write_atomic`].
#[derive(Debug, Default)]
pub struct CsvOut {
    buf: Vec<u8>,
}

impl CsvOut {
    /// A writer starting with `header`.
    pub fn new(header: &[&str]) -> Self {
        let mut w = CsvOut { buf: Vec::new() };
        w.row_str(header.iter().copied());
        w
    }
    /// A comment line (`# ...`).
    pub fn comment(&mut self, text: &str) {
        for l in text.lines() {
            self.buf.extend_from_slice(b"# ");
            self.buf.extend_from_slice(l.as_bytes());
            self.buf.push(b'\n');
        }
    }
    /// A row of text fields (quoted where needed: a separator, quote or line break inside,
    /// or a leading `#` or U+FEFF, which reading back would take for a comment or, at the
    /// start of the file, a byte-order mark: issue 10).
    pub fn row_str<'a>(&mut self, fields: impl IntoIterator<Item = &'a str>) {
        let mut first = true;
        for f in fields {
            if !first {
                self.buf.push(b',');
            }
            first = false;
            if f.contains([',', '"', '\n', '\r']) || f.starts_with(['#', '\u{feff}']) {
                self.buf.push(b'"');
                self.buf
                    .extend_from_slice(f.replace('"', "\"\"").as_bytes());
                self.buf.push(b'"');
            } else {
                self.buf.extend_from_slice(f.as_bytes());
            }
        }
        self.buf.push(b'\n');
    }
    /// The bytes written so far.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_line_and_column() {
        let p = Path::new("t.csv");
        let t = Table::parse(p, "# comment\nx_mm,y_mm\n1,2\n3,NaN\n").unwrap();
        let c = t.column("y_mm").unwrap();
        assert_eq!(t.number(&t.records()[0], c).unwrap(), 2.0);
        let e = t.number(&t.records()[1], c).unwrap_err().to_string();
        assert!(e.contains("t.csv, line 4, column y_mm"), "{e}");
        assert!(e.contains("not a finite number"), "{e}");
        let e = t.column("z_mm").unwrap_err().to_string();
        assert!(
            e.contains("missing column `z_mm`") && e.contains("x_mm, y_mm"),
            "{e}"
        );
        let e = Table::parse(p, "a,b\n1,2,3\n").unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("3 fields"), "{e}");
        let e = Table::parse(p, "a,a\n1,2\n").unwrap_err().to_string();
        assert!(e.contains("appears twice"), "{e}");
    }

    #[test]
    fn line_numbers_with_crlf_comments_blank_lines_and_quoted_newlines() {
        let p = Path::new("t.csv");
        let lines_of = |text: &str| -> Vec<usize> {
            Table::parse(p, text)
                .unwrap()
                .records()
                .iter()
                .map(|r| r.line)
                .collect()
        };
        // LF and CRLF give the same lines
        for nl in ["\n", "\r\n"] {
            let t = ["# c", "a,b", "1,2", "# c2", "3,4", "", "5,6", ""].join(nl);
            assert_eq!(lines_of(&t), vec![3, 5, 7], "{nl:?}");
            let h = Table::parse(p, &t).unwrap().header_line();
            assert_eq!(h, 2, "{nl:?}");
        }
        // a lone CR ends a line too (the csv reader's comments end at LF only)
        assert_eq!(lines_of("a,b\r1,2\r\r3,4\r"), vec![2, 4]);
        // a quoted field with line breaks: the next record is on its own line
        let t = "a,b\r\n\"x\r\ny\",2\r\n3,4\r\n";
        assert_eq!(lines_of(t), vec![2, 4]);
        let t = "\u{feff}# bom\na,b\n\n\n1,2\n";
        assert_eq!(lines_of(t), vec![5]);
        // errors too
        let e = Table::parse(p, "a,b\r\n1,2\r\n# c\r\n\r\n1,2,3\r\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 5") && e.contains("3 fields"), "{e}");
        let t = Table::parse(p, "# c\r\na,b\r\n# d\r\n1,x\r\n").unwrap();
        let e = t.number(&t.records()[0], 1).unwrap_err().to_string();
        assert_eq!(e, "t.csv, line 4, column b: `x` is not a number");
        let e = t.column("c").unwrap_err().to_string();
        assert!(e.starts_with("t.csv, line 2: missing column `c`"), "{e}");
    }

    /// Issue 10: the streaming reader drops the text it has counted; over a file many times
    /// the window's size, with CRLF, lone CR, comments, blank lines and quoted line breaks
    /// at every offset, its lines and fields stay exactly those of a whole-text parse (which
    /// the test above checks by hand), and an error far into the file is still located.
    #[test]
    fn streaming_reader_keeps_lines_past_the_window() {
        let mut text = String::from("\u{feff}# log\r\na,b\r\n");
        let mut want = Vec::new();
        let mut line = 3;
        for i in 0..100_000 {
            match i % 5 {
                0 => {
                    text.push_str(&format!("{i},x\r\n"));
                    want.push(line);
                    line += 1;
                }
                1 => {
                    text.push_str(&format!("# c{i}\n{i},y\n"));
                    want.push(line + 1);
                    line += 2;
                }
                2 => {
                    text.push_str(&format!("\r\n{i},\"q\r\nr\"\r\n"));
                    want.push(line + 1);
                    line += 3;
                }
                3 => {
                    text.push_str(&format!("{i},z\r"));
                    want.push(line);
                    line += 1;
                }
                _ => {
                    text.push_str(&format!("\r\n\r\n{i},w\n"));
                    want.push(line + 2);
                    line += 3;
                }
            }
        }
        assert!(
            text.len() > 8 * TRIM_BYTES,
            "the test must cross the window"
        );
        let p = Path::new("big.csv");
        let whole = Table::parse(p, &text).unwrap();
        let mut r = TableReader::new(p, text.as_bytes()).unwrap();
        let mut got = Vec::new();
        while let Some(rec) = r.next_record().unwrap() {
            got.push(rec);
        }
        assert_eq!(got.len(), 100_000);
        let lines: Vec<usize> = got.iter().map(|r| r.line).collect();
        let first_diff = lines.iter().zip(&want).position(|(a, b)| a != b);
        assert_eq!(first_diff, None, "the first record whose line differs");
        for (a, b) in got.iter().zip(whole.records()) {
            assert_eq!((a.line, &a.fields), (b.line, &b.fields));
        }
        assert!(r.lines.window.borrow().bytes.len() < 4 * TRIM_BYTES);
        // an error at the end of the file names its line
        let bad = format!("{text}1,2,3\n");
        let mut r = TableReader::new(p, bad.as_bytes()).unwrap();
        let e = loop {
            match r.next_record() {
                Ok(Some(_)) => continue,
                Ok(None) => panic!("the bad row was read"),
                Err(e) => break e.to_string(),
            }
        };
        assert!(
            e.contains(&format!("line {line}")) && e.contains("3 fields"),
            "{e}"
        );
    }

    #[test]
    fn echoed_values_are_escaped_and_cut() {
        let p = Path::new("t.csv");
        let big = "9".repeat(1_000_000) + "x";
        let t = Table::parse(p, &format!("a\n{big}\n\"\u{1b}[2J\"\n")).unwrap();
        let e = t.number(&t.records()[0], 0).unwrap_err().to_string();
        assert!(
            e.len() < 200 && e.contains("…"),
            "{}",
            &e[..200.min(e.len())]
        );
        let e = t.number(&t.records()[1], 0).unwrap_err().to_string();
        assert!(e.contains("`\\u{1b}[2J`") && !e.contains('\u{1b}'), "{e}");
    }

    #[test]
    fn round_trip_numbers() {
        for v in [0.1, 1.0 / 3.0, -1234.5678e-12, 1e300, 5e-324] {
            assert_eq!(fmt_f64(v).parse::<f64>().unwrap().to_bits(), v.to_bits());
        }
        let mut w = CsvOut::new(&["a", "b"]);
        w.row_str(["x,y", "2"]);
        let s = String::from_utf8(w.into_bytes()).unwrap();
        let t = Table::parse(Path::new("w"), &s).unwrap();
        assert_eq!(t.text(&t.records()[0], 0), "x,y");
    }
}
