//! A small CSV table: a header row of column names, then records; lines starting with `#`
//! are comments. Values are looked up by column name, and every error names the file, the
//! line and the column.
//!
//! Numbers written by armcal use Rust's shortest round-trip formatting ([`fmt_f64`]), so a
//! value read back is bit-for-bit the value written.

use crate::error::{FormatError, Location};
use std::path::{Path, PathBuf};

/// One data record with its 1-based line number in the file.
#[derive(Debug, Clone)]
pub struct Record {
    /// 1-based line number (the header is line 1 when there are no comments before it).
    pub line: usize,
    /// The raw fields.
    pub fields: Vec<String>,
}

/// A parsed CSV file.
#[derive(Debug, Clone)]
pub struct Table {
    path: PathBuf,
    headers: Vec<String>,
    records: Vec<Record>,
}

impl Table {
    /// Read and parse a file.
    pub fn read(path: &Path) -> Result<Table, FormatError> {
        let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
        Table::parse(path, &text)
    }

    /// Parse text; `path` is used only in messages.
    pub fn parse(path: &Path, text: &str) -> Result<Table, FormatError> {
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let loc = || Location::file(path);
        let headers: Vec<String> = rdr
            .headers()
            .map_err(|e| csv_error(path, e))?
            .iter()
            .map(str::to_owned)
            .collect();
        if headers.iter().all(|h| h.is_empty()) {
            return Err(FormatError::invalid(loc(), "the file has no header row"));
        }
        for (i, h) in headers.iter().enumerate() {
            if headers[..i].contains(h) {
                return Err(FormatError::invalid(
                    loc().at_line(1).at_column(h.clone()),
                    format!("column `{h}` appears twice in the header"),
                ));
            }
        }
        let mut records = Vec::new();
        for r in rdr.records() {
            let r = r.map_err(|e| csv_error(path, e))?;
            let line = r.position().map(|p| p.line() as usize).unwrap_or(0);
            records.push(Record {
                line,
                fields: r.iter().map(str::to_owned).collect(),
            });
        }
        Ok(Table {
            path: path.to_path_buf(),
            headers,
            records,
        })
    }

    /// The file this table came from.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// Column names in file order.
    pub fn headers(&self) -> &[String] {
        &self.headers
    }
    /// The data records.
    pub fn records(&self) -> &[Record] {
        &self.records
    }

    /// Index of a required column, or an error listing the columns present.
    pub fn column(&self, name: &str) -> Result<usize, FormatError> {
        self.headers.iter().position(|h| h == name).ok_or_else(|| {
            FormatError::invalid(
                Location::file(&self.path).at_line(1),
                format!(
                    "missing column `{name}` (the header has: {})",
                    self.headers.join(", ")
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
                format!("`{s}` is not a finite number"),
            )),
            Err(_) => Err(FormatError::invalid(
                self.location(rec, col),
                if s.is_empty() {
                    "empty field where a number is expected".to_string()
                } else {
                    format!("`{s}` is not a number")
                },
            )),
        }
    }
}

fn csv_error(path: &Path, e: csv::Error) -> FormatError {
    let line = e.position().map(|p| p.line() as usize);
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
    /// A row of text fields (quoted where needed).
    pub fn row_str<'a>(&mut self, fields: impl IntoIterator<Item = &'a str>) {
        let mut first = true;
        for f in fields {
            if !first {
                self.buf.push(b',');
            }
            first = false;
            if f.contains([',', '"', '\n', '\r']) {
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
