//! Point files: lists of measured points, mm, for the fits of [`armcal::fit`].
//!
//! * CSV ([`read_points`]): a header row with the columns `x_mm`, `y_mm`, `z_mm` (in any
//!   order; other columns are ignored), one point per row, `#` comment lines allowed:
//!
//!   ```text
//!   # probe ball on the reference sphere
//!   x_mm,y_mm,z_mm,note
//!   -481.15637,197.29997,57.34974,first
//!   ```
//!
//! * NIST `.ds` files ([`read_nist_ds`]), the data sets of NIST's Algorithm Testing System:
//!   the first line holds the number of points N, then come N lines of three numbers
//!   `x y z` separated by spaces or tabs.
//!
//! Every error names the file, the line and, where it can, the column (the column name in
//! a CSV file, the 1-based character position in a `.ds` file). Coordinates must lie within
//! +-[`MAX_COORDINATE_MM`]; a file holds at most [`MAX_ROWS`] points; a UTF-8 byte-order
//! mark at the start is accepted.

use crate::error::{echo, FormatError, Location};
use crate::limits::{MAX_COORDINATE_MM, MAX_ROWS};
use crate::table::Table;
use armcal::fit::Point3;
use std::path::Path;

/// The coordinate columns of a CSV point file.
pub const COLUMNS: [&str; 3] = ["x_mm", "y_mm", "z_mm"];

/// Read a CSV point file with columns `x_mm,y_mm,z_mm` (other columns ignored).
///
/// # Errors
/// The file cannot be read; a coordinate column is missing; a coordinate is not a finite
/// number (the error names line and column); the file holds no points.
pub fn read_points(path: &Path) -> Result<Vec<Point3>, FormatError> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
    parse_points(path, &text)
}

/// Parse the text of a CSV point file; `path` is used only in messages.
///
/// ```
/// use armcal_io::points::parse_points;
/// use std::path::Path;
/// let text = "# two points\nid,z_mm,y_mm,x_mm\na,3,2,1\nb,6,5,4\n";
/// let pts = parse_points(Path::new("p.csv"), text)?;
/// assert_eq!(pts, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
/// let err = parse_points(Path::new("p.csv"), "x_mm,y_mm,z_mm\n1,2,three\n").unwrap_err();
/// assert_eq!(err.to_string(), "p.csv, line 2, column z_mm: `three` is not a number");
/// # Ok::<(), armcal_io::FormatError>(())
/// ```
pub fn parse_points(path: &Path, text: &str) -> Result<Vec<Point3>, FormatError> {
    let table = Table::parse(path, text)?;
    let cols = [
        table.column(COLUMNS[0])?,
        table.column(COLUMNS[1])?,
        table.column(COLUMNS[2])?,
    ];
    let points = table
        .records()
        .iter()
        .map(|rec| {
            Ok([
                table.coordinate_mm(rec, cols[0])?,
                table.coordinate_mm(rec, cols[1])?,
                table.coordinate_mm(rec, cols[2])?,
            ])
        })
        .collect::<Result<Vec<Point3>, FormatError>>()?;
    if points.is_empty() {
        return Err(FormatError::invalid(
            Location::file(path).at_line(table.header_line()),
            "the file holds no points (a header but no data rows)",
        ));
    }
    Ok(points)
}

/// Read a NIST `.ds` data set: the number of points N on the first line, then N lines of
/// `x y z`.
///
/// # Errors
/// The file cannot be read; the first line is not a whole number; a line does not hold
/// exactly three finite numbers; the number of point lines differs from N; N is zero.
/// Errors name the line and, for a bad number, its 1-based character position.
pub fn read_nist_ds(path: &Path) -> Result<Vec<Point3>, FormatError> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
    parse_nist_ds(path, &text)
}

/// Parse the text of a NIST `.ds` data set; `path` is used only in messages. Blank lines
/// (e.g. a trailing one) are ignored.
///
/// ```
/// use armcal_io::points::parse_nist_ds;
/// use std::path::Path;
/// let pts = parse_nist_ds(Path::new("a.ds"), "2\n1.5\t2\t3\n4 5 6\n")?;
/// assert_eq!(pts, vec![[1.5, 2.0, 3.0], [4.0, 5.0, 6.0]]);
/// let err = parse_nist_ds(Path::new("a.ds"), "2\n1 2 3\n").unwrap_err();
/// assert!(err.to_string().starts_with("a.ds, line 1: the first line announces 2 points"));
/// # Ok::<(), armcal_io::FormatError>(())
/// ```
pub fn parse_nist_ds(path: &Path, text: &str) -> Result<Vec<Point3>, FormatError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let at = |line: usize| Location::file(path).at_line(line);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((count_line, count_text)) = lines.next() else {
        return Err(FormatError::invalid(
            Location::file(path),
            "the file is empty (expected the number of points on the first line)",
        ));
    };
    let count_fields = tokens(count_text);
    let n: usize = match count_fields.as_slice() {
        [(col, t)] => {
            let n = t.parse::<u128>().map_err(|_| {
                FormatError::invalid(
                    at(count_line).at_column(col.to_string()),
                    format!("`{}` is not a number of points (a whole number)", echo(t)),
                )
            })?;
            if n > MAX_ROWS as u128 {
                return Err(FormatError::invalid(
                    at(count_line).at_column(col.to_string()),
                    format!(
                        "the first line announces {n} points, more than the {MAX_ROWS} armcal \
                         reads from one file"
                    ),
                ));
            }
            n as usize
        }
        _ => {
            return Err(FormatError::invalid(
                at(count_line),
                format!(
                    "the first line must hold only the number of points, found {} fields",
                    count_fields.len()
                ),
            ))
        }
    };
    if n == 0 {
        return Err(FormatError::invalid(
            at(count_line),
            "the file holds no points (the count is 0)",
        ));
    }
    // the count is bounded, but a file may still hold far fewer lines than it announces
    let mut points = Vec::with_capacity(n.min(text.len() / 6 + 1));
    for (line, l) in lines {
        if points.len() == n {
            return Err(FormatError::invalid(
                at(line),
                format!(
                    "more point lines than the {n} announced on line {count_line} \
                     (this would be point {})",
                    n + 1
                ),
            ));
        }
        let fields = tokens(l);
        if fields.len() != 3 {
            return Err(FormatError::invalid(
                at(line),
                format!("expected 3 numbers (x y z), found {} fields", fields.len()),
            ));
        }
        let mut p = [0.0; 3];
        for (k, (col, t)) in fields.iter().enumerate() {
            let axis = ["x", "y", "z"][k];
            p[k] = match t.parse::<f64>() {
                Ok(v) if v.is_finite() && v.abs() <= MAX_COORDINATE_MM => v,
                Ok(v) if v.is_finite() => {
                    return Err(FormatError::invalid(
                        at(line).at_column(col.to_string()),
                        format!(
                            "{v:?} mm is beyond the limit of +-{MAX_COORDINATE_MM} mm for a \
                             measured coordinate (the {axis} coordinate)"
                        ),
                    ))
                }
                Ok(_) => {
                    return Err(FormatError::invalid(
                        at(line).at_column(col.to_string()),
                        format!(
                            "`{}` is not a finite number (the {axis} coordinate)",
                            echo(t)
                        ),
                    ))
                }
                Err(_) => {
                    return Err(FormatError::invalid(
                        at(line).at_column(col.to_string()),
                        format!("`{}` is not a number (the {axis} coordinate)", echo(t)),
                    ))
                }
            };
        }
        points.push(p);
    }
    if points.len() != n {
        return Err(FormatError::invalid(
            at(count_line),
            format!(
                "the first line announces {n} points but the file holds {}",
                points.len()
            ),
        ));
    }
    Ok(points)
}

/// The whitespace-separated fields of a line with their 1-based character positions.
fn tokens(line: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut start: Option<(usize, usize)> = None; // (byte offset, char position)
    let mut chars = 0;
    for (byte, c) in line.char_indices() {
        chars += 1;
        match (c.is_whitespace(), start) {
            (false, None) => start = Some((byte, chars)),
            (true, Some((b0, c0))) => {
                out.push((c0, &line[b0..byte]));
                start = None;
            }
            _ => {}
        }
    }
    if let Some((b0, c0)) = start {
        out.push((c0, &line[b0..]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn repo() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    #[test]
    fn csv_points_any_column_order_extra_columns() {
        let p = Path::new("pts.csv");
        let t = "# comment\nname,x_mm,z_mm,y_mm\nA, 1.5 ,3,2\n# another\nB,-4e2,6,5\n";
        let pts = parse_points(p, t).unwrap();
        assert_eq!(pts, vec![[1.5, 2.0, 3.0], [-400.0, 5.0, 6.0]]);
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let p = Path::new("pts.csv");
        let e = parse_points(p, "x_mm,y_mm,z_mm\n1,2,3\n4,,6\n")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "pts.csv, line 3, column y_mm: empty field where a number is expected"
        );
        let e = parse_points(p, "# c\nx_mm,y_mm,z_mm\n1,2,inf\n")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "pts.csv, line 3, column z_mm: `inf` is not a finite number"
        );
        let e = parse_points(p, "x_mm,y,z_mm\n1,2,3\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 1") && e.contains("missing column `y_mm`"),
            "{e}"
        );
        let e = parse_points(p, "x_mm,y_mm,z_mm\n1,2\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("2 fields"), "{e}");
        let e = parse_points(p, "x_mm,y_mm,z_mm\n").unwrap_err().to_string();
        assert!(e.contains("no points"), "{e}");
        let missing = Path::new("/nonexistent/armcal/points.csv");
        let e = read_points(missing).unwrap_err();
        assert!(matches!(e, FormatError::Io { .. }));
        assert!(e
            .to_string()
            .starts_with("/nonexistent/armcal/points.csv: "));
    }

    #[test]
    fn ds_parses_tabs_spaces_crlf_and_trailing_blank() {
        let p = Path::new("a.ds");
        let pts = parse_nist_ds(p, "3\r\n1\t2\t3\r\n  -4.5  5 6e1 \r\n7 8 9\r\n\r\n").unwrap();
        assert_eq!(
            pts,
            vec![[1.0, 2.0, 3.0], [-4.5, 5.0, 60.0], [7.0, 8.0, 9.0]]
        );
    }

    #[test]
    fn ds_errors_name_line_and_column() {
        let p = Path::new("a.ds");
        let msg = |t: &str| parse_nist_ds(p, t).unwrap_err().to_string();
        assert_eq!(
            msg("2\n1 2 3\n4\t5.5.5\t6\n"),
            "a.ds, line 3, column 3: `5.5.5` is not a number (the y coordinate)"
        );
        assert_eq!(
            msg("1\n1 2 NaN\n"),
            "a.ds, line 2, column 5: `NaN` is not a finite number (the z coordinate)"
        );
        assert_eq!(
            msg("2\n1 2 3\n4 5\n"),
            "a.ds, line 3: expected 3 numbers (x y z), found 2 fields"
        );
        assert_eq!(
            msg("3\n1 2 3\n4 5 6\n"),
            "a.ds, line 1: the first line announces 3 points but the file holds 2"
        );
        assert_eq!(
            msg("1\n1 2 3\n4 5 6\n"),
            "a.ds, line 3: more point lines than the 1 announced on line 1 (this would be point 2)"
        );
        assert_eq!(
            msg("x\n1 2 3\n"),
            "a.ds, line 1, column 1: `x` is not a number of points (a whole number)"
        );
        assert_eq!(
            msg("3 1\n"),
            "a.ds, line 1: the first line must hold only the number of points, found 2 fields"
        );
        assert!(msg("").contains("empty"));
        assert!(msg("0\n").contains("no points"));
        // absurd counts are refused before any memory is asked for
        assert_eq!(
            msg("18446744073709551615\n1 2 3\n"),
            "a.ds, line 1, column 1: the first line announces 18446744073709551615 points, \
             more than the 1000000 armcal reads from one file"
        );
        assert!(msg("2000000000\n1 2 3\n").contains("more than the 1000000"));
        assert!(
            msg("99999999999999999999999999999999999999999\n").contains("not a number of points")
        );
        assert_eq!(
            msg("1\n1 2 1e160\n"),
            "a.ds, line 2, column 5: 1e160 mm is beyond the limit of +-1000000 mm for a measured \
             coordinate (the z coordinate)"
        );
        // a byte-order mark is not part of the count
        assert_eq!(
            parse_nist_ds(p, "\u{feff}1\n1 2 3\n").unwrap(),
            vec![[1.0, 2.0, 3.0]]
        );
    }

    #[test]
    fn nist_fixture_and_example_csv_agree() {
        let ds = repo().join("crates/armcal/tests/fixtures/nist/Sphere/sph16.ds");
        let csv = repo().join("examples/data/nist-sph16.csv");
        let a = read_nist_ds(&ds).unwrap();
        let b = read_points(&csv).unwrap();
        assert_eq!(a.len(), 37);
        assert_eq!(a, b);
        assert_eq!(a[0], [-481.15637, 197.29997, 57.34974]);
        // and the example is NIST's sphere
        let f = armcal::fit::sphere(&b).unwrap();
        assert!((f.diameter_mm - 42.119_611_147_906_39).abs() < 1e-12);
    }

    #[test]
    fn token_positions() {
        assert_eq!(tokens("  a\tbb  c"), vec![(3, "a"), (5, "bb"), (9, "c")]);
        assert_eq!(tokens("µ x"), vec![(1, "µ"), (3, "x")]);
        assert!(tokens("   ").is_empty());
    }
}
