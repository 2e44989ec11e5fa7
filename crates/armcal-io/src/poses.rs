//! Pose files: CSV with columns `theta1_deg .. thetaN_deg` (encoder angles, degrees, one per
//! joint of the machine); other columns are kept and passed through to outputs.
//!
//! **The joint-angle rule**, one for every file armcal reads angles from (pose files,
//! sphere logs, measurement files, identification data, joint logs, test logs) and every
//! subcommand: [`JointRangeCheck`] (and [`check_joint_ranges`] on rows in hand). An angle that
//! is not finite or beyond one turn either way ([`MAX_JOINT_ANGLE_DEG`]) is an error naming
//! the file, line and column. An angle outside its joint's `[min_deg, max_deg]` in the
//! machine file, widened by [`JOINT_RANGE_TOLERANCE_DEG`] for encoder noise at a limit, is
//! **accepted**: the reader returns a [`RangeNote`] per joint and file (the recorded span and
//! the declared range) for the caller to show, since the limits a URDF declares are not
//! always the robot's. Planning postures keeps to the declared ranges (the library's).
//! Also joint logs as robot software writes them ([`read_joint_log`], [`read_headerless_rad`]):
//! no header, one configuration a line, the joint angles in radians (the MUKCa recordings in
//! `shared/realdata/mukca`).

use crate::error::escape_path;
use crate::error::{echo_num, escape, FormatError, Location};
use crate::limits::{JOINT_RANGE_TOLERANCE_DEG, MAX_JOINT_ANGLE_DEG, MAX_ROWS};
use crate::table::{fmt_f64, Columns, CsvOut, Table, TableReader};
use armcal::conventions::{rad_to_deg, Real, MAX_JOINTS};
use armcal::machine::Machine;
use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

/// The six angle columns of the paper's arm, in order.
pub const ANGLE_COLUMNS: [&str; 6] = [
    "theta1_deg",
    "theta2_deg",
    "theta3_deg",
    "theta4_deg",
    "theta5_deg",
    "theta6_deg",
];

/// The name of joint `k`'s angle column (1-based): `theta{k}_deg`.
pub fn angle_column(k: usize) -> String {
    format!("theta{k}_deg")
}

/// The angle columns of a `dof`-joint machine, in order.
pub fn angle_columns(dof: usize) -> Vec<String> {
    (1..=dof).map(angle_column).collect()
}

/// Whether a column name is an angle column `theta<k>_deg`, and which joint (1-based).
pub fn angle_column_joint(name: &str) -> Option<usize> {
    name.strip_prefix("theta")?
        .strip_suffix("_deg")?
        .parse::<usize>()
        .ok()
        .filter(|k| *k >= 1)
}

/// A pose file: angles plus the other columns verbatim.
#[derive(Debug, Clone)]
pub struct PoseFile {
    /// Joint angles, deg, one row per pose, one angle per joint.
    pub joints_deg: Vec<Vec<Real>>,
    /// Names of the columns that are not angles, in file order.
    pub extra_headers: Vec<String>,
    /// Their values per row.
    pub extra_values: Vec<Vec<String>>,
    /// 1-based line of each row in the file.
    pub lines: Vec<usize>,
}

/// The indices of the angle columns `theta1_deg..theta<dof>_deg` of a table, checking that
/// the table has exactly the machine's joint count of them.
pub fn angle_indices(t: &Columns, dof: usize) -> Result<Vec<usize>, FormatError> {
    let found: Vec<(usize, usize)> = t
        .headers()
        .iter()
        .enumerate()
        .filter_map(|(i, h)| angle_column_joint(h).map(|k| (k, i)))
        .collect();
    if let Some((k, i)) = found.iter().find(|(k, _)| *k > dof) {
        return Err(FormatError::invalid(
            Location::file(t.path())
                .at_line(t.header_line())
                .at_column(t.headers()[*i].clone()),
            format!(
                "the file has an angle column for joint {k} but the machine has {dof} joints \
                 (expected {})",
                angle_columns(dof).join(", ")
            ),
        ));
    }
    (1..=dof.min(MAX_JOINTS))
        .map(|k| t.column(&angle_column(k)))
        .collect()
}

/// Read the angle columns of a table for a `dof`-joint machine (rows as encoder angles in
/// degrees) with each row's line.
pub fn angles_of(t: &Table, dof: usize) -> Result<Vec<(Vec<Real>, usize)>, FormatError> {
    let cols = angle_indices(t, dof)?;
    t.records()
        .iter()
        .map(|r| {
            let q = cols
                .iter()
                .map(|c| t.number(r, *c))
                .collect::<Result<Vec<_>, _>>()?;
            Ok((q, r.line))
        })
        .collect()
}

/// Read a pose file for a `dof`-joint machine into memory (at most
/// [`MAX_ROWS`](crate::limits::MAX_ROWS) poses); [`PoseReader`] reads one of any length a
/// pose at a time.
pub fn read_poses(path: &Path, dof: usize) -> Result<PoseFile, FormatError> {
    collect_poses(PoseReader::open(path, dof)?, path)
}

/// A pose file from its text (the Python package's arrays and dicts come as CSV text, named
/// `path` in messages): the rules and messages of [`read_poses`].
///
/// # Errors
/// As [`read_poses`].
pub fn parse_poses(path: &Path, text: &str, dof: usize) -> Result<PoseFile, FormatError> {
    collect_poses(PoseReader::new(path, text.as_bytes(), dof)?, path)
}

/// Every pose of a reader, at most [`crate::limits::MAX_ROWS`].
fn collect_poses<R: Read>(mut r: PoseReader<R>, path: &Path) -> Result<PoseFile, FormatError> {
    let mut file = PoseFile {
        joints_deg: Vec::new(),
        extra_headers: r.extra_headers(),
        extra_values: Vec::new(),
        lines: Vec::new(),
    };
    while let Some(row) = r.next_pose()? {
        if file.lines.len() == MAX_ROWS {
            return Err(FormatError::invalid(
                Location::file(path).at_line(row.line),
                format!(
                    "more than {} poses, the most armcal holds in memory from one file (split \
                     the file, or give --output, which streams)",
                    MAX_ROWS
                ),
            ));
        }
        file.joints_deg.push(row.joints_deg);
        file.extra_values.push(row.extra);
        file.lines.push(row.line);
    }
    if file.lines.is_empty() {
        return Err(FormatError::invalid(
            Location::file(path).at_line(r.columns().header_line()),
            "the file has a header but no poses",
        ));
    }
    Ok(file)
}

/// One pose of a pose file.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseRow {
    /// Joint angles, deg, one per joint.
    pub joints_deg: Vec<Real>,
    /// The values of the columns that are not angles ([`PoseReader::extra_headers`]).
    pub extra: Vec<String>,
    /// 1-based line in the file.
    pub line: usize,
}

/// A pose file read one pose at a time, in memory bounded by the longest line (issue 10:
/// joint-angle logs of millions of rows). Same rules and messages as [`read_poses`].
///
/// ```
/// use armcal_io::poses::PoseReader;
/// let text = "id,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n\
///             a,1,2,3,4,5,6\n";
/// let mut r = PoseReader::new(std::path::Path::new("p.csv"), text.as_bytes(), 6)?;
/// assert_eq!(r.extra_headers(), ["id"]);
/// let p = r.next_pose()?.ok_or("no pose")?;
/// assert_eq!((p.joints_deg[5], p.extra[0].as_str(), p.line), (6.0, "a", 2));
/// assert!(r.next_pose()?.is_none());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct PoseReader<R: Read> {
    table: TableReader<R>,
    angles: Vec<usize>,
    extra: Vec<usize>,
}

impl PoseReader<std::io::BufReader<std::fs::File>> {
    /// Open a pose file for a `dof`-joint machine and check its header.
    pub fn open(path: &Path, dof: usize) -> Result<Self, FormatError> {
        PoseReader::from_table(TableReader::open(path)?, dof)
    }
}

impl<R: Read> PoseReader<R> {
    /// Read a pose file's header from `reader`; `path` is used only in messages.
    pub fn new(path: &Path, reader: R, dof: usize) -> Result<Self, FormatError> {
        PoseReader::from_table(TableReader::new(path, reader)?, dof)
    }

    fn from_table(table: TableReader<R>, dof: usize) -> Result<Self, FormatError> {
        let c = table.columns();
        let angles = angle_indices(c, dof)?;
        let extra = (0..c.headers().len())
            .filter(|i| angle_column_joint(&c.headers()[*i]).is_none())
            .collect();
        Ok(PoseReader {
            table,
            angles,
            extra,
        })
    }

    /// The file's header.
    pub fn columns(&self) -> &Columns {
        self.table.columns()
    }

    /// Names of the columns that are not angles, in file order.
    pub fn extra_headers(&self) -> Vec<String> {
        let h = self.table.columns().headers();
        self.extra.iter().map(|i| h[*i].clone()).collect()
    }

    /// The next pose, or `None` at the end of the file.
    ///
    /// # Errors
    /// A field that is not a finite number, or a malformed row, located.
    pub fn next_pose(&mut self) -> Result<Option<PoseRow>, FormatError> {
        let Some(r) = self.table.next_record()? else {
            return Ok(None);
        };
        let c = self.table.columns();
        let joints_deg = self
            .angles
            .iter()
            .map(|k| c.number(&r, *k))
            .collect::<Result<Vec<_>, _>>()?;
        let extra = self
            .extra
            .iter()
            .map(|i| c.text(&r, *i).to_string())
            .collect();
        Ok(Some(PoseRow {
            joints_deg,
            extra,
            line: r.line,
        }))
    }
}

/// An angle beyond its joint's declared range, accepted (the joint-angle rule of the module
/// documentation): one per joint and file, whatever the number of rows beyond. Its
/// [`Display`](fmt::Display) is the warning armcal shows, e.g. `data/front.csv: joint 6
/// recorded -157.20..152.50 deg, beyond its declared range [-119.75, 119.75] deg (the machine
/// file's limits are not the robot's?): accepted`.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeNote {
    /// The file the angles came from.
    pub path: PathBuf,
    /// The joint, 1-based.
    pub joint: usize,
    /// The smallest angle of this joint over the whole file, deg.
    pub min_deg: Real,
    /// The largest, deg.
    pub max_deg: Real,
    /// The joint's `[min_deg, max_deg]` in the machine file, deg.
    pub declared: (Real, Real),
}

impl fmt::Display for RangeNote {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: joint {} recorded {:.2}..{:.2} deg, beyond its declared range [{}, {}] deg \
             (the machine file's limits are not the robot's?): accepted",
            escape_path(&self.path),
            self.joint,
            self.min_deg,
            self.max_deg,
            short(self.declared.0),
            short(self.declared.1)
        )
    }
}

/// A limit for a warning: two decimals at most, trailing zeros dropped (`-150`, `119.75`).
fn short(deg: Real) -> String {
    let s = format!("{deg:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// How a file's angles are written, for the messages of [`JointRangeCheck`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AngleColumns {
    /// Degrees in columns `theta<k>_deg`.
    Degrees,
    /// Radians in the 1-based fields of a headerless joint log.
    Radians,
}

/// The joint-angle rule over the rows of one file, a row at a time (so a streamed file is
/// checked as it is read): [`row`](Self::row) refuses an angle that is not finite or beyond
/// [`MAX_JOINT_ANGLE_DEG`], and keeps each joint's span; [`notes`](Self::notes) gives a
/// [`RangeNote`] for each joint that went beyond its declared range (and the tolerance).
///
/// ```
/// use armcal_io::poses::JointRangeCheck;
/// let m = armcal_io::machine_toml::read_machine(std::path::Path::new(concat!(
///     env!("CARGO_MANIFEST_DIR"), "/../../machines/romer-infinite-2.0.toml")))?;
/// let mut c = JointRangeCheck::new(std::path::Path::new("log.csv"), &m);
/// c.row(&[0.0, 0.0, 0.0, 160.0, 0.0, 0.0], 2)?; // joint 4: [-150, 150] deg
/// c.row(&[0.0, 0.0, 0.0, -10.0, 0.0, 0.0], 3)?;
/// assert!(c.row(&[0.0, 0.0, 0.0, 400.0, 0.0, 0.0], 4).is_err());
/// let n = c.notes();
/// assert_eq!((n.len(), n[0].joint, n[0].min_deg, n[0].max_deg), (1, 4, -10.0, 160.0));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone)]
pub struct JointRangeCheck {
    path: PathBuf,
    machine: String,
    declared: Vec<(Real, Real)>,
    span: Vec<(Real, Real)>,
    beyond: Vec<bool>,
    columns: AngleColumns,
}

impl JointRangeCheck {
    /// The rule for the degree columns `theta<k>_deg` of `path`, with machine `m`.
    pub fn new(path: &Path, m: &Machine) -> Self {
        let declared: Vec<(Real, Real)> = m.links().iter().map(|l| l.range_deg()).collect();
        JointRangeCheck {
            path: path.to_path_buf(),
            machine: m.name().to_string(),
            span: vec![(Real::INFINITY, Real::NEG_INFINITY); declared.len()],
            beyond: vec![false; declared.len()],
            declared,
            columns: AngleColumns::Degrees,
        }
    }

    /// The rule for a headerless joint log in radians ([`read_joint_log`]): the same, the
    /// messages naming the 1-based field and the angle in radians too. The rows are still
    /// given to [`row`](Self::row) in degrees.
    pub fn for_joint_log(path: &Path, m: &Machine) -> Self {
        JointRangeCheck {
            columns: AngleColumns::Radians,
            ..JointRangeCheck::new(path, m)
        }
    }

    /// Check one row of angles (deg) on 1-based `line`.
    ///
    /// # Errors
    /// [`FormatError::Invalid`] at the line and column of the first angle that is not finite
    /// or beyond [`MAX_JOINT_ANGLE_DEG`] in magnitude.
    pub fn row(&mut self, q_deg: &[Real], line: usize) -> Result<(), FormatError> {
        let tol = JOINT_RANGE_TOLERANCE_DEG;
        for (k, angle) in q_deg.iter().enumerate() {
            let Some(&(lo, hi)) = self.declared.get(k) else {
                break;
            };
            let angle = *angle;
            if !angle.is_finite() || angle.abs() > MAX_JOINT_ANGLE_DEG {
                return Err(self.refused(k, angle, line));
            }
            let s = &mut self.span[k];
            s.0 = s.0.min(angle);
            s.1 = s.1.max(angle);
            if angle < lo - tol || angle > hi + tol {
                self.beyond[k] = true;
            }
        }
        Ok(())
    }

    fn refused(&self, k: usize, angle: Real, line: usize) -> FormatError {
        let (lo, hi) = self.declared[k];
        let (column, value) = match self.columns {
            AngleColumns::Degrees => (angle_column(k + 1), format!("{} deg", echo_num(angle))),
            AngleColumns::Radians => (
                (k + 1).to_string(),
                format!(
                    "{} rad ({} deg)",
                    echo_num(angle.to_radians()),
                    echo_num(angle)
                ),
            ),
        };
        FormatError::invalid(
            Location::file(&self.path).at_line(line).at_column(column),
            if angle.is_finite() {
                format!(
                    "joint {} at {value} is outside the range [{}, {}] deg of machine `{}` and \
                     beyond one turn: angles beyond a joint's range are accepted (with a \
                     warning) up to |angle| <= {MAX_JOINT_ANGLE_DEG} deg, not beyond",
                    k + 1,
                    tidy(lo),
                    tidy(hi),
                    escape(&self.machine)
                )
            } else {
                format!("joint {} at {value} is not a finite angle", k + 1)
            },
        )
    }

    /// The joints whose angles went beyond their declared range (by more than
    /// [`JOINT_RANGE_TOLERANCE_DEG`]), each with its span over every row checked.
    pub fn notes(&self) -> Vec<RangeNote> {
        (0..self.declared.len())
            .filter(|k| self.beyond[*k])
            .map(|k| RangeNote {
                path: self.path.clone(),
                joint: k + 1,
                min_deg: self.span[k].0,
                max_deg: self.span[k].1,
                declared: self.declared[k],
            })
            .collect()
    }
}

/// The joint-angle rule (see the module documentation) on rows in hand: every row of angles
/// (deg, with its 1-based line in `path`) through one [`JointRangeCheck`].
///
/// # Errors
/// The line and column of the first angle that is not finite or beyond one turn.
pub fn check_joint_ranges<'a>(
    path: &Path,
    m: &Machine,
    rows: impl IntoIterator<Item = (&'a [Real], usize)>,
) -> Result<Vec<RangeNote>, FormatError> {
    let mut c = JointRangeCheck::new(path, m);
    for (q, line) in rows {
        c.row(q, line)?;
    }
    Ok(c.notes())
}

/// A range limit as the machine file wrote it: the degree/radian round trip's last-bit
/// noise (119.99999999999999) rounded away.
fn tidy(deg: Real) -> String {
    format!("{}", (deg * 1e9).round() / 1e9)
}

impl PoseFile {
    /// Check every pose against the machine's joint ranges ([`check_joint_ranges`]): the
    /// joints beyond their declared range, accepted.
    ///
    /// # Errors
    /// An angle that is not finite or beyond one turn, located.
    pub fn check_ranges(&self, path: &Path, m: &Machine) -> Result<Vec<RangeNote>, FormatError> {
        check_joint_ranges(
            path,
            m,
            self.joints_deg
                .iter()
                .map(Vec::as_slice)
                .zip(self.lines.iter().copied()),
        )
    }

    /// The same poses without the pass-through columns named in `names`, and the names of
    /// those that were there (e.g. to replace a file's `x_mm, y_mm, z_mm` by computed ones).
    pub fn without_columns(&self, names: &[&str]) -> (PoseFile, Vec<String>) {
        let keep: Vec<usize> = (0..self.extra_headers.len())
            .filter(|i| !names.contains(&self.extra_headers[*i].as_str()))
            .collect();
        let dropped = self
            .extra_headers
            .iter()
            .filter(|h| names.contains(&h.as_str()))
            .cloned()
            .collect();
        let pick = |row: &Vec<String>| keep.iter().filter_map(|i| row.get(*i).cloned()).collect();
        (
            PoseFile {
                joints_deg: self.joints_deg.clone(),
                extra_headers: keep
                    .iter()
                    .map(|i| self.extra_headers[*i].clone())
                    .collect(),
                extra_values: self.extra_values.iter().map(pick).collect(),
                lines: self.lines.clone(),
            },
            dropped,
        )
    }
}

/// The header of a pose file written by armcal: the pass-through columns, the angle
/// columns of a `dof`-joint machine, then `appended` (e.g. `x_mm,y_mm,z_mm`).
pub fn pose_csv_header(extra_headers: &[String], dof: usize, appended: &[&str]) -> CsvOut {
    let angles = angle_columns(dof);
    let mut header: Vec<&str> = extra_headers.iter().map(String::as_str).collect();
    header.extend(angles.iter().map(String::as_str));
    header.extend_from_slice(appended);
    CsvOut::new(&header)
}

/// One row of the layout of [`pose_csv_header`], every number in shortest round-trip form.
pub fn pose_csv_row(w: &mut CsvOut, extra: &[String], joints_deg: &[Real], appended: &[Real]) {
    let mut row: Vec<String> = extra.to_vec();
    row.extend(joints_deg.iter().map(|v| fmt_f64(*v)));
    row.extend(appended.iter().map(|v| fmt_f64(*v)));
    w.row_str(row.iter().map(String::as_str));
}

/// Write poses (deg) with the extra columns and appended named value columns
/// (e.g. `x_mm,y_mm,z_mm`), every number in shortest round-trip form.
pub fn poses_to_csv(
    poses: &PoseFile,
    appended_headers: &[&str],
    appended: &[Vec<Real>],
) -> Vec<u8> {
    let dof = poses.joints_deg.first().map_or(0, Vec::len);
    let mut w = pose_csv_header(&poses.extra_headers, dof, appended_headers);
    for (i, q) in poses.joints_deg.iter().enumerate() {
        let extra = poses.extra_values.get(i).map_or(&[][..], Vec::as_slice);
        let app = appended.get(i).map_or(&[][..], Vec::as_slice);
        pose_csv_row(&mut w, extra, q, app);
    }
    w.into_bytes()
}

/// A headerless joint log as read ([`read_joint_log`]): the configurations and the line of
/// each.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointLog {
    /// Joint angles, **radians**, one row per configuration, joint 1 first.
    pub rows_rad: Vec<Vec<Real>>,
    /// 1-based line of each row in the file.
    pub lines: Vec<usize>,
}

impl JointLog {
    /// The joint-angle rule ([`JointRangeCheck::for_joint_log`]) on every row: the joints
    /// beyond their declared range, accepted.
    ///
    /// # Errors
    /// An angle beyond one turn, at its line and 1-based field.
    pub fn check_ranges(&self, path: &Path, m: &Machine) -> Result<Vec<RangeNote>, FormatError> {
        let mut c = JointRangeCheck::for_joint_log(path, m);
        let mut deg = Vec::with_capacity(m.dof());
        for (q, line) in self.rows_rad.iter().zip(&self.lines) {
            deg.clear();
            deg.extend(q.iter().map(|v| rad_to_deg(*v)));
            c.row(&deg, *line)?;
        }
        Ok(c.notes())
    }
}

/// Read a headerless joint log: one configuration a line, exactly `dof` comma-separated
/// finite numbers, **radians**, joint 1 first (as numpy's `savetxt(..., delimiter=",")`
/// writes them); whitespace around a value is allowed. Blank lines and lines starting with
/// `#` are skipped; a UTF-8 byte-order mark at the start is accepted; at most [`MAX_ROWS`]
/// configurations. Every error names the file, the line and the 1-based field. The joint
/// ranges are not checked here: [`JointLog::check_ranges`].
///
/// ```no_run
/// let log = armcal_io::poses::read_joint_log(std::path::Path::new("hole_0.csv"), 7)?;
/// assert_eq!((log.rows_rad[0].len(), log.lines[0]), (7, 1));
/// # Ok::<(), armcal_io::FormatError>(())
/// ```
pub fn read_joint_log(path: &Path, dof: usize) -> Result<JointLog, FormatError> {
    let text = crate::error::read_text(path)?;
    parse_joint_log(path, &text, dof)
}

/// [`read_joint_log`] without the lines: the configurations, radians.
///
/// ```no_run
/// let q = armcal_io::poses::read_headerless_rad(std::path::Path::new("hole_0.csv"), 7)?;
/// assert_eq!(q[0].len(), 7);
/// # Ok::<(), armcal_io::FormatError>(())
/// ```
pub fn read_headerless_rad(path: &Path, dof: usize) -> Result<Vec<Vec<Real>>, FormatError> {
    Ok(read_joint_log(path, dof)?.rows_rad)
}

/// [`read_headerless_rad`] on text; `path` is used only in messages.
pub fn parse_headerless_rad(
    path: &Path,
    text: &str,
    dof: usize,
) -> Result<Vec<Vec<Real>>, FormatError> {
    Ok(parse_joint_log(path, text, dof)?.rows_rad)
}

/// [`read_joint_log`] on text; `path` is used only in messages.
pub fn parse_joint_log(path: &Path, text: &str, dof: usize) -> Result<JointLog, FormatError> {
    // a UTF-8 byte-order mark is accepted, as in every text format (issue 10)
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut log = JointLog::default();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let t = raw.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let at = || Location::file(path).at_line(line);
        if log.lines.len() == MAX_ROWS {
            return Err(FormatError::invalid(
                at(),
                format!(
                    "more than {MAX_ROWS} joint configurations, the most armcal reads from one \
                     file (split the file)"
                ),
            ));
        }
        if log.lines.is_empty()
            && t.chars()
                .any(|c| c.is_ascii_alphabetic() && c != 'e' && c != 'E')
        {
            // a header row, or text: say what the format is
            if t.split(',').any(|f| f.trim().parse::<Real>().is_err()) {
                return Err(FormatError::invalid(
                    at(),
                    format!(
                        "expected {dof} joint angles in radians separated by commas (a joint log \
                         has no header row), found `{}`",
                        shorten(t)
                    ),
                ));
            }
        }
        let fields: Vec<&str> = t.split(',').map(str::trim).collect();
        if fields.len() != dof {
            // the column of the first field too many, or of the first one missing
            return Err(FormatError::invalid(
                at().at_column((fields.len().min(dof) + 1).to_string()),
                format!(
                    "expected {dof} joint angles in radians separated by commas, found {} \
                     field{}",
                    fields.len(),
                    if fields.len() == 1 { "" } else { "s" }
                ),
            ));
        }
        let mut q = Vec::with_capacity(dof);
        for (k, f) in fields.iter().enumerate() {
            match f.parse::<Real>() {
                Ok(v) if v.is_finite() => q.push(v),
                _ => {
                    return Err(FormatError::invalid(
                        at().at_column((k + 1).to_string()),
                        format!("joint {}: `{f}` is not a finite number (radians)", k + 1),
                    ))
                }
            }
        }
        log.rows_rad.push(q);
        log.lines.push(line);
    }
    if log.lines.is_empty() {
        return Err(FormatError::invalid(
            Location::file(path),
            "the file holds no joint angles",
        ));
    }
    Ok(log)
}

fn shorten(t: &str) -> String {
    if t.chars().count() > 60 {
        let s: String = t.chars().take(57).collect();
        format!("{s}...")
    } else {
        t.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_other_columns_through_and_round_trips() {
        let dir = std::env::temp_dir().join(format!("armcal-poses-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("in.csv");
        std::fs::write(
            &p,
            "id,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,note\n\
             7,0.1,20,30,40,50,60,first\n8,1,2,3,4,5,6.000000000000001,x\n",
        )
        .unwrap();
        let f = read_poses(&p, 6).unwrap();
        assert!(read_poses(&p, 7).is_err());
        assert_eq!(f.extra_headers, vec!["id", "note"]);
        assert_eq!(f.joints_deg[1][5], 6.000000000000001);
        let out = poses_to_csv(&f, &["x_mm"], &[vec![1.0 / 3.0], vec![2.0]]);
        let q = dir.join("out.csv");
        std::fs::write(&q, out).unwrap();
        let t = Table::read(&q).unwrap();
        let c = t.column("x_mm").unwrap();
        assert_eq!(t.number(&t.records()[0], c).unwrap(), 1.0 / 3.0);
        let g = read_poses(&q, 6).unwrap();
        assert_eq!(g.joints_deg, f.joints_deg);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn missing_angle_column_is_named() {
        let t = Table::parse(Path::new("p.csv"), "theta1_deg,theta2_deg\n1,2\n").unwrap();
        let e = angles_of(&t, 6).unwrap_err().to_string();
        assert!(e.contains("missing column `theta3_deg`"), "{e}");
        let t = Table::parse(
            Path::new("p.csv"),
            "theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,theta7_deg\n\
             1,2,3,4,5,6,7\n",
        )
        .unwrap();
        let e = angles_of(&t, 6).unwrap_err().to_string();
        assert!(
            e.contains("column theta7_deg") && e.contains("6 joints"),
            "{e}"
        );
        assert_eq!(angles_of(&t, 7).unwrap()[0].0.len(), 7);
    }

    #[test]
    fn headerless_radians() {
        let p = Path::new("log.csv");
        let q = parse_headerless_rad(
            p,
            "# a comment\n1.5e-01, -2,3\r\n\n4,5,6.000000000000001\n",
            3,
        )
        .unwrap();
        assert_eq!(
            q,
            vec![vec![0.15, -2.0, 3.0], vec![4.0, 5.0, 6.000000000000001]]
        );
        let err = |text: &str| {
            let e = parse_headerless_rad(p, text, 3).unwrap_err();
            (e.to_string(), e.location().cloned().unwrap())
        };
        let (e, loc) = err("1,2,3\n4,5\n");
        assert!(
            e.contains("expected 3 joint angles") && e.contains("found 2 fields"),
            "{e}"
        );
        assert_eq!(loc.line, Some(2));
        let (e, loc) = err("1,2,3\n4,x,6\n");
        assert!(e.contains("joint 2: `x` is not a finite number"), "{e}");
        assert_eq!((loc.line, loc.column.as_deref()), (Some(2), Some("2")));
        let (e, loc) = err("1,2,nan\n");
        assert!(e.contains("joint 3: `nan`"), "{e}");
        assert_eq!(loc.line, Some(1));
        let (e, _) = err("q1,q2,q3\n1,2,3\n");
        assert!(
            e.contains("has no header row") && e.contains("q1,q2,q3"),
            "{e}"
        );
        let (e, loc) = err("# only a comment\n\n");
        assert!(e.contains("no joint angles"), "{e}");
        assert_eq!(loc.line, None);
        let e = read_headerless_rad(Path::new("/nonexistent/log.csv"), 3).unwrap_err();
        assert!(matches!(e, FormatError::Io { .. }));
    }

    fn romer() -> Machine {
        crate::machine_toml::read_machine(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../machines/romer-infinite-2.0.toml"),
        )
        .unwrap()
    }

    #[test]
    fn beyond_the_declared_range_is_noted_once_per_joint_with_the_files_span() {
        let m = romer(); // joint 4: [-150, 150], joint 5: [-180, 180], joint 6: [-88.02, 124.38]
        let p = Path::new("data/front.csv");
        let rows: Vec<(Vec<Real>, usize)> = vec![
            (vec![0.0, 0.0, 0.0, 151.0, 0.0, 0.0], 2),
            (vec![0.0, 0.0, 0.0, -12.5, 0.0, 180.25], 3),
            (vec![0.0, 0.0, 0.0, 160.25, 0.0, -200.0], 4),
            (vec![0.0, 0.0, 0.0, 155.0, 0.0, 0.0], 5),
            // 180.01: within the tolerance, no note for joint 5
            (vec![0.0, 0.0, 0.0, 0.0, 180.01, 0.0], 6),
        ];
        let notes =
            check_joint_ranges(p, &m, rows.iter().map(|(q, l)| (q.as_slice(), *l))).unwrap();
        let brief: Vec<(usize, Real, Real)> = notes
            .iter()
            .map(|n| (n.joint, n.min_deg, n.max_deg))
            .collect();
        assert_eq!(brief, vec![(4, -12.5, 160.25), (6, -200.0, 180.25)]);
        assert_eq!(
            notes[0].to_string(),
            "data/front.csv: joint 4 recorded -12.50..160.25 deg, beyond its declared range \
             [-150, 150] deg (the machine file's limits are not the robot's?): accepted"
        );
        assert!(notes[1].to_string().contains(
            "joint 6 recorded -200.00..180.25 deg, beyond its declared range [-88.02, 124.38] deg"
        ));
        assert_eq!(
            [
                short(-119.748179182),
                short(150.0),
                short(-0.001),
                short(0.5)
            ],
            ["-119.75", "150", "0", "0.5"]
        );
        // inside the ranges (and the tolerance): no note
        let inside = [(&[0.0, 0.0, 0.0, 150.005, 0.0, -88.025][..], 2)];
        assert!(check_joint_ranges(p, &m, inside).unwrap().is_empty());
    }

    #[test]
    fn beyond_one_turn_and_not_finite_are_refused_where_they_are() {
        let m = romer();
        let p = Path::new("q.csv");
        let e = |q: &[Real], line| {
            let e = check_joint_ranges(p, &m, [(q, line)]).unwrap_err();
            (e.to_string(), e.location().cloned().unwrap())
        };
        let (t, loc) = e(&[0.0, 400.0, 0.0, 0.0, 0.0, 0.0], 7);
        assert_eq!(
            (loc.line, loc.column.as_deref()),
            (Some(7), Some("theta2_deg"))
        );
        assert!(
            t.contains("joint 2 at 400 deg is outside the range [-100, 100] deg of machine")
                && t.contains("|angle| <= 360 deg"),
            "{t}"
        );
        // exactly one turn is still an angle
        let turn = [(&[360.0, 0.0, 0.0, 0.0, 0.0, -360.0][..], 2)];
        assert_eq!(
            check_joint_ranges(p, &m, turn).map(|n| n.len()).ok(),
            Some(2)
        );
        let (t, loc) = e(&[0.0, 0.0, 0.0, 0.0, Real::NAN, 0.0], 3);
        assert_eq!(loc.column.as_deref(), Some("theta5_deg"));
        assert!(
            t.contains("joint 5 at NaN deg is not a finite angle"),
            "{t}"
        );
        let (_, loc) = e(&[Real::NEG_INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0], 4);
        assert_eq!(
            (loc.line, loc.column.as_deref()),
            (Some(4), Some("theta1_deg"))
        );
        // a joint log: the field and the radians
        let log = parse_joint_log(p, "0,0,0,0,0,0\n\n0,-7,0,0,0,0\n", 6).unwrap();
        assert_eq!(log.lines, vec![1, 3]);
        let err = log.check_ranges(p, &m).unwrap_err();
        let loc = err.location().cloned().unwrap();
        assert_eq!((loc.line, loc.column.as_deref()), (Some(3), Some("2")));
        assert!(
            err.to_string().contains("joint 2 at -7 rad (-401.07"),
            "{err}"
        );
    }
}
