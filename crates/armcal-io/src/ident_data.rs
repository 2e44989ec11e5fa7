//! Identification data (CSV): the rows `armcal identify --data` reads, from any number of
//! files, and `armcal simulate-artefacts` writes.
//!
//! ```text
//! kind,target,theta1_deg,...,thetaN_deg,x_mm,y_mm,z_mm
//! nest,hole_0,12.5,-40.1,...,,,
//! sphere,s1,3.2,10.7,...,,,
//! point,tracker 1,0.0,45.0,...,812.25,-3.5,140.0
//! ```
//!
//! * `kind` `point`: the reference instrument read the probe-ball centre at `x_mm, y_mm,
//!   z_mm` (in its own frame); `target` is a free label (may be empty).
//! * `kind` `nest`: the probe ball was seated in the nest `target` (a `[[nest]]` of the
//!   artefacts file); `x_mm, y_mm, z_mm` are empty.
//! * `kind` `sphere`: the probe ball touched the sphere `target` (a `[[sphere]]`); `x_mm,
//!   y_mm, z_mm` are empty.
//!
//! `N` is the machine's joint count: the file's angle columns must be exactly
//! `theta1_deg..thetaN_deg` ([`crate::poses::angle_indices`]). Rows may come in any order;
//! other columns are ignored; a file without point rows may leave out `x_mm, y_mm, z_mm`.
//! Every angle passes the joint-angle rule ([`crate::poses::JointRangeCheck`]: beyond its
//! joint's declared range accepted, noted in [`IdentData::range_notes`]; beyond one turn
//! refused), and every coordinate the limit of [`crate::limits::MAX_COORDINATE_MM`]. Errors
//! name the file, line and column.
//!
//! A calibration measurement file (`experiment,posture,theta1_deg..theta6_deg,x_mm,y_mm,
//! z_mm`, [`crate::measurements`]) is read too, as `point` rows (told apart by its header).
//! So is a robot's headerless joint log in radians ([`add_joint_log`],
//! [`crate::poses::read_joint_log`]): every line a `nest` (or `sphere`) row of one target.
//!
//! Every observation keeps its source (file and line), so that a report can say where the
//! worst rows are. At most [`MAX_ROWS`] rows are read over all the files.

use crate::artefacts::{kind_word, ArtefactsFile};
use crate::error::{echo, escape_path, FormatError, Location};
use crate::limits::MAX_ROWS;
use crate::poses::{angle_columns, angle_indices, read_joint_log, JointRangeCheck, RangeNote};
use crate::table::{fmt_f64, Columns, CsvOut, Record, Table, TableReader};
use armcal::conventions::{deg_to_rad, rad_to_deg, Real};
use armcal::identify::{Artefacts, ObsKind, Observation, TargetKind};
use armcal::machine::Machine;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The data kinds of the `kind` column.
pub const KINDS: [&str; 3] = ["point", "nest", "sphere"];

/// The coordinate columns.
pub const XYZ_COLUMNS: [&str; 3] = ["x_mm", "y_mm", "z_mm"];

/// Which format a file was in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataFormat {
    /// `kind,target,theta1_deg..,x_mm,y_mm,z_mm`.
    Identification,
    /// A calibration measurement file (`experiment,posture,...`), read as point rows.
    Measurements,
    /// A headerless joint log in radians, every row a nest or sphere row of one target
    /// ([`add_joint_log`]).
    JointLog,
}

/// What the rows of a joint log are ([`add_joint_log`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointLogKind {
    /// The probe ball sat in the nest.
    Nest,
    /// The probe ball touched the sphere.
    Sphere,
}

impl JointLogKind {
    /// `nest` or `sphere`.
    pub fn word(self) -> &'static str {
        match self {
            JointLogKind::Nest => "nest",
            JointLogKind::Sphere => "sphere",
        }
    }

    /// From `nest` or `sphere`.
    pub fn from_word(w: &str) -> Option<Self> {
        match w {
            "nest" => Some(JointLogKind::Nest),
            "sphere" => Some(JointLogKind::Sphere),
            _ => None,
        }
    }
}

/// Where an observation came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RowSource {
    /// Index into [`IdentData::files`].
    pub file: usize,
    /// 1-based line in that file.
    pub line: usize,
    /// The row's `target` text (a point row's label; for a measurement file
    /// `experiment/posture`, e.g. `da3/B`).
    pub label: String,
}

/// The identification data of one run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IdentData {
    /// The files, in the order given.
    pub files: Vec<PathBuf>,
    /// The format of each file.
    pub formats: Vec<DataFormat>,
    /// The rows, file by file in file order.
    pub observations: Vec<Observation>,
    /// The source of each row (parallel to `observations`).
    pub sources: Vec<RowSource>,
    /// The joints recorded beyond their declared range (accepted), one per joint and file,
    /// in file order.
    pub range_notes: Vec<RangeNote>,
}

/// Rows of one kind and target.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TargetCount {
    /// The target's name (`instrument` for point rows).
    pub name: String,
    /// `point`, `nest` or `sphere`.
    pub kind: String,
    /// Rows.
    pub rows: usize,
}

impl IdentData {
    /// Rows per kind (`point`, `nest`, `sphere`; kinds without rows left out).
    pub fn count_by_kind(&self) -> BTreeMap<String, usize> {
        let mut m = BTreeMap::new();
        for o in &self.observations {
            *m.entry(obs_kind_word(&o.kind).to_string()).or_insert(0) += 1;
        }
        m
    }

    /// Rows per target, in the artefacts' order, then the point rows as `instrument`;
    /// targets without rows are listed with 0.
    pub fn count_by_target(&self, a: &Artefacts) -> Vec<TargetCount> {
        let mut rows = vec![0usize; a.targets.len()];
        let mut points = 0;
        for o in &self.observations {
            match o.kind {
                ObsKind::Point { .. } => points += 1,
                ObsKind::Nest { target } | ObsKind::Sphere { target } => {
                    if let Some(r) = rows.get_mut(target) {
                        *r += 1;
                    }
                }
            }
        }
        let mut out: Vec<TargetCount> = a
            .targets
            .iter()
            .zip(rows)
            .map(|(t, rows)| TargetCount {
                name: t.name.clone(),
                kind: kind_word(&t.kind).to_string(),
                rows,
            })
            .collect();
        if points > 0 {
            out.push(TargetCount {
                name: "instrument".into(),
                kind: "point".into(),
                rows: points,
            });
        }
        out
    }

    /// The file of a row's source, escaped for a message.
    pub fn file_of(&self, row: usize) -> String {
        self.sources
            .get(row)
            .and_then(|s| self.files.get(s.file))
            .map(|p| escape_path(p))
            .unwrap_or_default()
    }
}

/// `point`, `nest` or `sphere`.
pub fn obs_kind_word(k: &ObsKind) -> &'static str {
    match k {
        ObsKind::Point { .. } => "point",
        ObsKind::Nest { .. } => "nest",
        ObsKind::Sphere { .. } => "sphere",
    }
}

/// Read identification data files for machine `m` and the artefacts `a`.
///
/// # Errors
/// [`FormatError`] naming the file, line and column of the first problem; more than
/// [`MAX_ROWS`] rows over all the files.
pub fn read_ident_data(
    paths: &[PathBuf],
    m: &Machine,
    a: &ArtefactsFile,
) -> Result<IdentData, FormatError> {
    let mut data = IdentData::default();
    for p in paths {
        let mut reader = TableReader::open(p)?;
        if is_measurement_file(reader.columns()) {
            // a calibration measurement file: small, and parsed as a whole
            add_table(&mut data, &Table::read(p)?, m, a)?;
            continue;
        }
        // the identification format, a row at a time: memory for the rows, not the text
        let cols = IdentColumns::of(reader.columns(), m)?;
        let file = data.files.len();
        let before = data.observations.len();
        let mut ranges = JointRangeCheck::new(p, m);
        while let Some(r) = reader.next_record()? {
            let (o, line, label) = ident_row(reader.columns(), &cols, &r, &mut ranges, a)?;
            if data.observations.len() == MAX_ROWS {
                return Err(too_many_rows(Location::file(p).at_line(line)));
            }
            data.observations.push(o);
            data.sources.push(RowSource { file, line, label });
        }
        if data.observations.len() == before {
            return Err(no_rows(reader.columns()));
        }
        data.files.push(p.clone());
        data.formats.push(DataFormat::Identification);
        data.range_notes.extend(ranges.notes());
    }
    Ok(data)
}

/// Add the rows of a headerless joint log in radians ([`read_joint_log`]: one configuration
/// a line, exactly the machine's joint count, joint 1 first) to `data`: every row a `kind`
/// row of `target`, which must be a target of that kind in the artefacts `a`. The rows'
/// source is the file and line, their label the target.
///
/// # Errors
/// [`FormatError::Invalid`] at the file for a target the artefacts do not define (listing
/// those they do) or of the other kind; the reader's errors (line and field); an angle
/// beyond one turn; more than [`MAX_ROWS`] rows over all the files.
pub fn add_joint_log(
    data: &mut IdentData,
    path: &Path,
    kind: JointLogKind,
    target: &str,
    m: &Machine,
    a: &ArtefactsFile,
) -> Result<(), FormatError> {
    let word = kind.word();
    let want_nest = kind == JointLogKind::Nest;
    let at = || Location::file(path);
    let Some(i) = a.artefacts.target_index(target) else {
        return Err(FormatError::invalid(
            at(),
            format!(
                "the joint log's target `{}` is not in the artefacts file {} (it defines the \
                 {word}s: {})",
                echo(target),
                escape_path(&a.path),
                a.names_for_message(Some(&wanted_kind(want_nest)))
            ),
        ));
    };
    let tk = &a.artefacts.targets[i].kind;
    if matches!(tk, TargetKind::Nest) != want_nest {
        return Err(FormatError::invalid(
            at(),
            format!(
                "`{}` is a {} in the artefacts file {} (line {}), but the joint log's rows are \
                 given as {word} rows",
                echo(target),
                kind_word(tk),
                escape_path(&a.path),
                a.target_lines.get(i).copied().unwrap_or(0)
            ),
        ));
    }
    let log = read_joint_log(path, m.dof())?;
    let notes = log.check_ranges(path, m)?;
    if data.observations.len() + log.rows_rad.len() > MAX_ROWS {
        return Err(too_many_rows(Location::file(path)));
    }
    let file = data.files.len();
    data.files.push(path.to_path_buf());
    data.formats.push(DataFormat::JointLog);
    for (q, line) in log.rows_rad.into_iter().zip(log.lines) {
        data.observations.push(Observation {
            kind: if want_nest {
                ObsKind::Nest { target: i }
            } else {
                ObsKind::Sphere { target: i }
            },
            joints_rad: q,
        });
        data.sources.push(RowSource {
            file,
            line,
            label: target.to_string(),
        });
    }
    data.range_notes.extend(notes);
    Ok(())
}

/// Whether a header is that of a calibration measurement file ([`crate::measurements`]).
fn is_measurement_file(t: &Columns) -> bool {
    t.optional_column("kind").is_none()
        && t.optional_column("experiment").is_some()
        && t.optional_column("posture").is_some()
}

/// A file of a header and no rows: at the header's line.
fn no_rows(t: &Columns) -> FormatError {
    FormatError::invalid(
        Location::file(t.path()).at_line(t.header_line()),
        "the file has a header but no rows",
    )
}

/// More rows than armcal reads, at `loc` (the line where the limit was passed, if known).
fn too_many_rows(loc: Location) -> FormatError {
    FormatError::invalid(
        loc,
        format!(
            "more than {MAX_ROWS} rows over all the data files, the most armcal reads for one \
             identification"
        ),
    )
}

/// Add the rows of one parsed table (a file of either format) to `data`.
///
/// # Errors
/// As [`read_ident_data`].
pub fn add_table(
    data: &mut IdentData,
    t: &Table,
    m: &Machine,
    a: &ArtefactsFile,
) -> Result<(), FormatError> {
    let mut ranges = JointRangeCheck::new(t.path(), m);
    let (format, rows) = if is_measurement_file(t) {
        (
            DataFormat::Measurements,
            measurement_rows(t, m, &mut ranges)?,
        )
    } else {
        (
            DataFormat::Identification,
            ident_rows(t, m, &mut ranges, a)?,
        )
    };
    if rows.is_empty() {
        return Err(no_rows(t));
    }
    if data.observations.len() + rows.len() > MAX_ROWS {
        return Err(too_many_rows(Location::file(t.path())));
    }
    let file = data.files.len();
    data.files.push(t.path().to_path_buf());
    data.formats.push(format);
    for (o, line, label) in rows {
        data.observations.push(o);
        data.sources.push(RowSource { file, line, label });
    }
    data.range_notes.extend(ranges.notes());
    Ok(())
}

type Row = (Observation, usize, String);

/// A measurement file's rows as point rows.
fn measurement_rows(
    t: &Table,
    m: &Machine,
    ranges: &mut JointRangeCheck,
) -> Result<Vec<Row>, FormatError> {
    if m.dof() != 6 {
        return Err(FormatError::invalid(
            Location::file(t.path()).at_line(t.header_line()),
            format!(
                "a calibration measurement file (experiment, posture, theta1_deg..theta6_deg, \
                 x_mm, y_mm, z_mm) holds the six angles of a 6-joint arm, but machine `{}` has \
                 {} joints: write the rows as point rows (kind,target,{},x_mm,y_mm,z_mm)",
                echo(m.name()),
                m.dof(),
                angle_columns(m.dof()).join(",")
            ),
        ));
    }
    let cols = angle_indices(t, 6)?;
    let meas = crate::measurements::parse_table(t)?;
    let mut rows = Vec::with_capacity(meas.len());
    for (r, x) in t.records().iter().zip(meas) {
        let deg: Vec<Real> = cols
            .iter()
            .map(|c| t.number(r, *c))
            .collect::<Result<_, _>>()?;
        ranges.row(&deg, r.line)?;
        rows.push((
            Observation {
                kind: ObsKind::Point {
                    point_mm: x.point_mm,
                },
                joints_rad: deg.iter().map(|d| deg_to_rad(*d)).collect(),
            },
            r.line,
            format!("{}/{}", x.experiment.code(), x.posture.code()),
        ));
    }
    Ok(rows)
}

/// The rows of a file in the identification format.
fn ident_rows(
    t: &Table,
    m: &Machine,
    ranges: &mut JointRangeCheck,
    a: &ArtefactsFile,
) -> Result<Vec<Row>, FormatError> {
    let cols = IdentColumns::of(t, m)?;
    t.records()
        .iter()
        .map(|r| ident_row(t, &cols, r, ranges, a))
        .collect()
}

/// Where the columns of the identification format are in one file.
struct IdentColumns {
    ck: usize,
    ct: usize,
    angles: Vec<usize>,
    xyz: Option<[usize; 3]>,
}

impl IdentColumns {
    fn of(t: &Columns, m: &Machine) -> Result<Self, FormatError> {
        let ck = t.column("kind")?;
        let ct = t.column("target")?;
        let angles = angle_indices(t, m.dof())?;
        let present: Vec<Option<usize>> =
            XYZ_COLUMNS.iter().map(|c| t.optional_column(c)).collect();
        let xyz: Option<[usize; 3]> = if present.iter().all(Option::is_some) {
            Some([
                present[0].unwrap_or(0),
                present[1].unwrap_or(0),
                present[2].unwrap_or(0),
            ])
        } else if present.iter().any(Option::is_some) {
            // one or two of them: say which is missing
            let missing = XYZ_COLUMNS
                .iter()
                .zip(&present)
                .find(|(_, p)| p.is_none())
                .map_or("x_mm", |(c, _)| *c);
            return Err(t.column(missing).unwrap_err());
        } else {
            None
        };
        Ok(IdentColumns {
            ck,
            ct,
            angles,
            xyz,
        })
    }
}

/// One row of a file in the identification format.
fn ident_row(
    t: &Columns,
    cols: &IdentColumns,
    r: &Record,
    ranges: &mut JointRangeCheck,
    a: &ArtefactsFile,
) -> Result<Row, FormatError> {
    let IdentColumns {
        ck,
        ct,
        ref angles,
        xyz,
    } = *cols;
    let art = &a.artefacts;
    {
        let kind = t.text(r, ck);
        let target = t.text(r, ct);
        let deg: Vec<Real> = angles
            .iter()
            .map(|c| t.number(r, *c))
            .collect::<Result<_, _>>()?;
        ranges.row(&deg, r.line)?;
        let obs = match kind {
            "point" => {
                let Some(xyz) = xyz else {
                    return Err(FormatError::invalid(
                        t.location(r, ck),
                        "a point row needs the instrument's reading in columns x_mm, y_mm, z_mm, \
                         which this file does not have",
                    ));
                };
                let mut p = [0.0; 3];
                for (v, c) in p.iter_mut().zip(xyz) {
                    *v = t.coordinate_mm(r, c)?;
                }
                ObsKind::Point { point_mm: p }
            }
            "nest" | "sphere" => {
                let want_nest = kind == "nest";
                if target.is_empty() {
                    return Err(FormatError::invalid(
                        t.location(r, ct),
                        format!(
                            "a {kind} row must name its {kind} in `target` (the artefacts file \
                             {} defines: {})",
                            escape_path(&a.path),
                            a.names_for_message(Some(&wanted_kind(want_nest)))
                        ),
                    ));
                }
                let Some(i) = art.target_index(target) else {
                    return Err(FormatError::invalid(
                        t.location(r, ct),
                        format!(
                            "unknown target `{}` (the artefacts file {} defines the {kind}s: {})",
                            echo(target),
                            escape_path(&a.path),
                            a.names_for_message(Some(&wanted_kind(want_nest)))
                        ),
                    ));
                };
                let tk = &art.targets[i].kind;
                if matches!(tk, TargetKind::Nest) != want_nest {
                    return Err(FormatError::invalid(
                        t.location(r, ck),
                        format!(
                            "`{}` is a {} in the artefacts file {} (line {}), but this row's \
                             kind is {kind}",
                            echo(target),
                            kind_word(tk),
                            escape_path(&a.path),
                            a.target_lines.get(i).copied().unwrap_or(0)
                        ),
                    ));
                }
                if let Some(xyz) = xyz {
                    for c in xyz {
                        if !t.text(r, c).is_empty() {
                            return Err(FormatError::invalid(
                                t.location(r, c),
                                format!(
                                    "a {kind} row takes no {} (the {kind}'s centre is in the \
                                     artefacts file or solved for; only point rows carry the \
                                     instrument's reading): leave it empty",
                                    XYZ_COLUMNS[xyz.iter().position(|x| *x == c).unwrap_or(0)]
                                ),
                            ));
                        }
                    }
                }
                if want_nest {
                    ObsKind::Nest { target: i }
                } else {
                    ObsKind::Sphere { target: i }
                }
            }
            other => {
                return Err(FormatError::invalid(
                    t.location(r, ck),
                    if other.is_empty() {
                        "empty `kind` (expected point, nest or sphere)".to_string()
                    } else {
                        format!(
                            "unknown kind `{}` (expected point, nest or sphere)",
                            echo(other)
                        )
                    },
                ))
            }
        };
        Ok((
            Observation {
                kind: obs,
                joints_rad: deg.iter().map(|d| deg_to_rad(*d)).collect(),
            },
            r.line,
            target.to_string(),
        ))
    }
}

fn wanted_kind(nest: bool) -> TargetKind {
    if nest {
        TargetKind::Nest
    } else {
        TargetKind::Sphere { diameter_mm: 1.0 }
    }
}

/// Identification data as CSV: a `#` comment header (`comment`, any number of lines), then
/// `kind,target,theta1_deg..thetaN_deg,x_mm,y_mm,z_mm` with `N` the joint count of the
/// first row; angles in degrees and coordinates in shortest round-trip form. `labels` gives
/// the point rows' `target` text (by row; missing or empty: empty).
///
/// # Errors
/// [`FormatError::Invalid`] (at `path`) if a row refers to a target the artefacts do not
/// have or has another joint count than the first.
pub fn ident_data_to_csv(
    path: &Path,
    data: &[Observation],
    a: &Artefacts,
    labels: &[String],
    comment: &str,
) -> Result<Vec<u8>, FormatError> {
    let dof = data.first().map_or(0, |o| o.joints_rad.len());
    let angles = angle_columns(dof);
    let mut header: Vec<&str> = vec!["kind", "target"];
    header.extend(angles.iter().map(String::as_str));
    header.extend(XYZ_COLUMNS);
    let mut w = CsvOut::default();
    w.comment(comment);
    w.row_str(header);
    let bad = |msg: String| FormatError::invalid(Location::file(path), msg);
    for (i, o) in data.iter().enumerate() {
        if o.joints_rad.len() != dof {
            return Err(bad(format!(
                "row {}: {} joint angles, the first row has {dof}",
                i + 1,
                o.joints_rad.len()
            )));
        }
        let name = |t: usize| {
            a.targets
                .get(t)
                .map(|t| t.name.clone())
                .ok_or_else(|| bad(format!("row {}: target {t} is not in the artefacts", i + 1)))
        };
        let (target, xyz) = match &o.kind {
            ObsKind::Point { point_mm } => (
                labels.get(i).cloned().unwrap_or_default(),
                point_mm.map(fmt_f64).to_vec(),
            ),
            ObsKind::Nest { target } | ObsKind::Sphere { target } => {
                (name(*target)?, vec![String::new(); 3])
            }
        };
        let mut row = vec![obs_kind_word(&o.kind).to_string(), target];
        row.extend(o.joints_rad.iter().map(|q| fmt_f64(rad_to_deg(*q))));
        row.extend(xyz);
        w.row_str(row.iter().map(String::as_str));
    }
    Ok(w.into_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::artefacts::parse_artefacts;
    use crate::machine_toml::read_machine;

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    fn romer() -> Machine {
        read_machine(&root().join("machines/romer-infinite-2.0.toml")).unwrap()
    }

    fn arm7() -> Machine {
        read_machine(&root().join("machines/arm7-2.5m.toml")).unwrap()
    }

    fn art() -> ArtefactsFile {
        parse_artefacts(
            Path::new("A.toml"),
            "[[nest]]\nname = \"hole_0\"\n\n[[nest]]\nname = \"hole_1\"\n\n[[sphere]]\n\
             name = \"s1\"\ndiameter_mm = 25\n",
        )
        .unwrap()
    }

    const H6: &str = "kind,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,x_mm,y_mm,z_mm\n";

    fn parse(text: &str, m: &Machine) -> Result<IdentData, FormatError> {
        let t = Table::parse(Path::new("D.csv"), text)?;
        let mut d = IdentData::default();
        add_table(&mut d, &t, m, &art())?;
        Ok(d)
    }

    fn err(text: &str, m: &Machine) -> (String, Location) {
        let e = parse(text, m).unwrap_err();
        (e.to_string(), e.location().cloned().unwrap_or_default())
    }

    #[test]
    fn reads_every_kind_with_sources() {
        let text = format!(
            "# a comment\n{H6}nest,hole_0,0,10,0,10,0,10,,,\n\
             point,,1,2,3,4,5,6,100.5,-2,3\n\
             sphere,s1,0,0,0,0,0,0,,,\n\
             point,tracker A,0,0,0,0,0,90,1,2,3\n"
        );
        let d = parse(&text, &romer()).unwrap();
        assert_eq!(d.observations.len(), 4);
        assert_eq!(d.observations[0].kind, ObsKind::Nest { target: 0 });
        assert_eq!(
            d.observations[1].kind,
            ObsKind::Point {
                point_mm: [100.5, -2.0, 3.0]
            }
        );
        assert_eq!(d.observations[2].kind, ObsKind::Sphere { target: 2 });
        assert!((d.observations[3].joints_rad[5] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        let lines: Vec<usize> = d.sources.iter().map(|s| s.line).collect();
        assert_eq!(lines, vec![3, 4, 5, 6]);
        assert_eq!(d.sources[3].label, "tracker A");
        assert_eq!(d.formats, vec![DataFormat::Identification]);
        let by_kind = d.count_by_kind();
        assert_eq!(by_kind["point"], 2);
        assert_eq!(by_kind["nest"], 1);
        let by_target = d.count_by_target(&art().artefacts);
        assert_eq!(by_target[1].rows, 0);
        assert_eq!(by_target[3].name, "instrument");
        // nest rows only: no x, y, z columns needed
        let d = parse(
            "kind,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,note\n\
             nest,hole_1,0,0,0,0,0,0,first\n",
            &romer(),
        )
        .unwrap();
        assert_eq!(d.observations[0].kind, ObsKind::Nest { target: 1 });
    }

    #[test]
    fn targets_are_checked_with_lines() {
        let m = romer();
        let (e, loc) = err(
            &format!("{H6}nest,hole_0,0,0,0,0,0,0,,,\nnest,foo,0,0,0,0,0,0,,,\n"),
            &m,
        );
        assert_eq!((loc.line, loc.column.as_deref()), (Some(3), Some("target")));
        assert!(
            e.contains("D.csv, line 3, column target: unknown target `foo`")
                && e.contains("the artefacts file A.toml defines the nests: hole_0, hole_1"),
            "{e}"
        );
        let (e, loc) = err(&format!("{H6}nest,s1,0,0,0,0,0,0,,,\n"), &m);
        assert_eq!((loc.line, loc.column.as_deref()), (Some(2), Some("kind")));
        assert!(
            e.contains("`s1` is a sphere in the artefacts file A.toml (line 7)"),
            "{e}"
        );
        let (e, _) = err(&format!("{H6}sphere,hole_0,0,0,0,0,0,0,,,\n"), &m);
        assert!(e.contains("`hole_0` is a nest"), "{e}");
        let (e, loc) = err(&format!("{H6}nest,,0,0,0,0,0,0,,,\n"), &m);
        assert_eq!(loc.column.as_deref(), Some("target"));
        assert!(e.contains("must name its nest"), "{e}");
        let (e, loc) = err(&format!("{H6}nest,hole_0,0,0,0,0,0,0,1,,\n"), &m);
        assert_eq!((loc.line, loc.column.as_deref()), (Some(2), Some("x_mm")));
        assert!(e.contains("a nest row takes no x_mm"), "{e}");
        let (e, loc) = err(&format!("{H6}sphere,s1,0,0,0,0,0,0,,,7\n"), &m);
        assert_eq!(loc.column.as_deref(), Some("z_mm"));
        assert!(e.contains("a sphere row takes no z_mm"), "{e}");
        let (e, loc) = err(&format!("{H6}cone,hole_0,0,0,0,0,0,0,,,\n"), &m);
        assert_eq!(loc.column.as_deref(), Some("kind"));
        assert!(e.contains("unknown kind `cone`"), "{e}");
        let (e, _) = err(&format!("{H6},hole_0,0,0,0,0,0,0,,,\n"), &m);
        assert!(e.contains("empty `kind`"), "{e}");
    }

    #[test]
    fn numbers_angles_and_columns() {
        let m = romer();
        let (e, loc) = err(&format!("{H6}point,,0,0,0,0,0,0,1,,3\n"), &m);
        assert_eq!((loc.line, loc.column.as_deref()), (Some(2), Some("y_mm")));
        assert!(e.contains("empty field"), "{e}");
        let (e, _) = err(&format!("{H6}point,,0,0,0,0,0,0,1,2,1e9\n"), &m);
        assert!(e.contains("beyond the limit"), "{e}");
        // beyond the declared range: accepted, noted once for the joint with its span
        let d = parse(
            &format!(
                "{H6}nest,hole_0,0,0,0,170,0,0,,,\nnest,hole_0,0,0,0,-20,0,0,,,\n\
                 nest,hole_0,0,0,0,155.5,0,0,,,\n"
            ),
            &m,
        )
        .unwrap();
        assert_eq!(d.observations.len(), 3);
        assert_eq!(d.range_notes.len(), 1, "{:?}", d.range_notes);
        let n = &d.range_notes[0];
        assert_eq!(
            (n.joint, n.min_deg, n.max_deg, n.declared),
            (4, -20.0, 170.0, (-150.0, 150.0))
        );
        assert_eq!(
            n.to_string(),
            "D.csv: joint 4 recorded -20.00..170.00 deg, beyond its declared range \
             [-150, 150] deg (the machine file's limits are not the robot's?): accepted"
        );
        // beyond one turn: refused at the line and column
        let (e, loc) = err(
            &format!("{H6}nest,hole_0,0,0,0,170,0,0,,,\nnest,hole_0,0,0,0,0,-400,0,,,\n"),
            &m,
        );
        assert_eq!(
            (loc.line, loc.column.as_deref()),
            (Some(3), Some("theta5_deg"))
        );
        assert!(
            e.contains("joint 5 at -400 deg is outside the range") && e.contains("360 deg"),
            "{e}"
        );
        let (e, loc) = err(&format!("{H6}nest,hole_0,0,nan,0,0,0,0,,,\n"), &m);
        assert_eq!(loc.column.as_deref(), Some("theta2_deg"));
        assert!(e.contains("not a finite number"), "{e}");
        // six angle columns for a 7-joint machine, seven for a 6-joint one
        let (e, _) = err(&format!("{H6}nest,hole_0,0,0,0,0,0,0,,,\n"), &arm7());
        assert!(e.contains("missing column `theta7_deg`"), "{e}");
        let h7 = "kind,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,theta7_deg\n";
        let (e, loc) = err(&format!("{h7}nest,hole_0,0,0,0,0,0,0,0\n"), &m);
        assert_eq!(loc.column.as_deref(), Some("theta7_deg"));
        assert!(e.contains("the machine has 6 joints"), "{e}");
        assert!(parse(&format!("{h7}nest,hole_0,0,0,0,0,0,0,0\n"), &arm7()).is_ok());
        // a point row in a file without coordinates; half of the coordinate columns
        let (e, loc) = err(
            "kind,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n\
             point,,0,0,0,0,0,0\n",
            &m,
        );
        assert_eq!((loc.line, loc.column.as_deref()), (Some(2), Some("kind")));
        assert!(e.contains("x_mm, y_mm, z_mm"), "{e}");
        let (e, _) = err(
            "kind,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,x_mm\n\
             nest,hole_0,0,0,0,0,0,0,\n",
            &m,
        );
        assert!(e.contains("missing column `y_mm`"), "{e}");
        let (e, _) = err("kind,theta1_deg\nnest,0\n", &m);
        assert!(e.contains("missing column `target`"), "{e}");
        let (e, _) = err(H6, &m);
        assert!(e.contains("no rows"), "{e}");
    }

    #[test]
    fn measurement_files_are_point_rows() {
        let text = format!(
            "{}\nda1,A,0,10,0,10,0,10,1,2,3\nda3,B,0,0,0,0,0,0,4,5,6\n",
            crate::measurements::HEADER.join(",")
        );
        let d = parse(&text, &romer()).unwrap();
        assert_eq!(d.formats, vec![DataFormat::Measurements]);
        assert_eq!(
            d.observations[1].kind,
            ObsKind::Point {
                point_mm: [4.0, 5.0, 6.0]
            }
        );
        assert_eq!(d.sources[1].label, "da3/B");
        assert_eq!(d.sources[1].line, 3);
        let (e, _) = err(&text, &arm7());
        assert!(
            e.contains("machine `7-axis") && e.contains("7 joints"),
            "{e}"
        );
        let d = parse(
            &format!(
                "{}\nda1,A,0,10,0,170,0,10,1,2,3\n",
                crate::measurements::HEADER.join(",")
            ),
            &romer(),
        )
        .unwrap();
        assert_eq!(
            d.range_notes
                .iter()
                .map(|n| (n.joint, n.max_deg))
                .collect::<Vec<_>>(),
            vec![(4, 170.0)]
        );
        let (e, loc) = err(
            &format!(
                "{}\nda1,A,0,10,0,370,0,10,1,2,3\n",
                crate::measurements::HEADER.join(",")
            ),
            &romer(),
        );
        assert_eq!(loc.column.as_deref(), Some("theta4_deg"));
        assert!(e.contains("out of range"), "{e}");
    }

    #[test]
    fn round_trip_through_csv() {
        let m = arm7();
        let a = art();
        let obs = vec![
            Observation {
                kind: ObsKind::Nest { target: 1 },
                joints_rad: vec![0.1, -0.2, 0.3, 1.0 / 3.0, 0.5, -0.6, 3.0],
            },
            Observation {
                kind: ObsKind::Point {
                    point_mm: [1.0 / 7.0, -2.5, 1e-9],
                },
                joints_rad: vec![0.0; 7],
            },
            Observation {
                kind: ObsKind::Sphere { target: 2 },
                joints_rad: vec![0.01; 7],
            },
        ];
        let labels = vec![String::new(), "ref, \"one\"".to_string()];
        let bytes = ident_data_to_csv(
            Path::new("o.csv"),
            &obs,
            &a.artefacts,
            &labels,
            "test\nfile",
        )
        .unwrap();
        let text = String::from_utf8(bytes).unwrap();
        assert!(
            text.starts_with("# test\n# file\nkind,target,theta1_deg,"),
            "{text}"
        );
        let t = Table::parse(Path::new("o.csv"), &text).unwrap();
        let mut d = IdentData::default();
        add_table(&mut d, &t, &m, &a).unwrap();
        assert_eq!(d.sources[1].label, "ref, \"one\"");
        for (x, y) in d.observations.iter().zip(&obs) {
            assert_eq!(x.kind, y.kind);
            for (p, q) in x.joints_rad.iter().zip(&y.joints_rad) {
                assert!((p - q).abs() < 1e-15, "{p} {q}");
            }
        }
        assert_eq!(d.sources[0].line, 4);
        let mut bad = obs.clone();
        bad[2].joints_rad.pop();
        assert!(ident_data_to_csv(Path::new("o.csv"), &bad, &a.artefacts, &[], "").is_err());
    }

    fn joint_log(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn joint_logs_are_nest_or_sphere_rows_of_their_target() {
        let dir = tempfile::tempdir().unwrap();
        let m = romer();
        let a = art();
        // radians, numpy's savetxt form, blank lines and spaces
        let log = joint_log(
            dir.path(),
            "hole_1.csv",
            "1.000000000000000000e-01,2.0e-01, 0.3 ,0,0,0\n\n-0.1,0,0,0,0,1.5707963267948966\n",
        );
        let mut d = IdentData::default();
        add_joint_log(&mut d, &log, JointLogKind::Nest, "hole_1", &m, &a).unwrap();
        add_joint_log(&mut d, &log, JointLogKind::Sphere, "s1", &m, &a).unwrap();
        assert_eq!(d.formats, vec![DataFormat::JointLog; 2]);
        assert_eq!(d.observations.len(), 4);
        assert_eq!(d.observations[0].kind, ObsKind::Nest { target: 1 });
        assert_eq!(d.observations[3].kind, ObsKind::Sphere { target: 2 });
        assert_eq!(
            d.observations[0].joints_rad,
            vec![0.1, 0.2, 0.3, 0.0, 0.0, 0.0]
        );
        let lines: Vec<(usize, usize, &str)> = d
            .sources
            .iter()
            .map(|s| (s.file, s.line, s.label.as_str()))
            .collect();
        assert_eq!(
            lines,
            vec![
                (0, 1, "hole_1"),
                (0, 3, "hole_1"),
                (1, 1, "s1"),
                (1, 3, "s1")
            ]
        );
        assert!(d.range_notes.is_empty());
        // the same angles as a headered degree file give the same rows
        let mut text = H6.to_string();
        for o in &d.observations[..2] {
            let deg: Vec<String> = o
                .joints_rad
                .iter()
                .map(|q| fmt_f64(rad_to_deg(*q)))
                .collect();
            text.push_str(&format!("nest,hole_1,{},,,\n", deg.join(",")));
        }
        let from_deg = parse(&text, &m).unwrap();
        for (x, y) in from_deg.observations.iter().zip(&d.observations) {
            assert_eq!(x.kind, y.kind);
            for (p, q) in x.joints_rad.iter().zip(&y.joints_rad) {
                assert!((p - q).abs() <= 4.0 * f64::EPSILON * q.abs(), "{p} {q}");
            }
        }
    }

    #[test]
    fn joint_log_errors_name_the_place() {
        let dir = tempfile::tempdir().unwrap();
        let m = romer();
        let a = art();
        let add = |p: &Path, kind, target: &str| {
            let mut d = IdentData::default();
            add_joint_log(&mut d, p, kind, target, &m, &a).map(|_| d)
        };
        let good = joint_log(dir.path(), "good.csv", "0,0,0,0,0,0\n");
        let e = add(&good, JointLogKind::Nest, "hole_9").unwrap_err();
        assert_eq!(e.location().map(|l| l.line), Some(None));
        let t = e.to_string();
        assert!(
            t.contains(
                "good.csv: the joint log's target `hole_9` is not in the artefacts file \
                        A.toml (it defines the nests: hole_0, hole_1)"
            ),
            "{t}"
        );
        let t = add(&good, JointLogKind::Nest, "s1")
            .unwrap_err()
            .to_string();
        assert!(
            t.contains("`s1` is a sphere in the artefacts file A.toml (line 7)")
                && t.contains("given as nest rows"),
            "{t}"
        );
        // a wrong joint count: line and column of the first field too many / missing
        let seven = joint_log(dir.path(), "seven.csv", "0,0,0,0,0,0\n0,0,0,0,0,0,0\n");
        let e = add(&seven, JointLogKind::Nest, "hole_0").unwrap_err();
        let loc = e.location().cloned().unwrap();
        assert_eq!((loc.line, loc.column.as_deref()), (Some(2), Some("7")));
        assert!(e.to_string().contains("found 7 fields"), "{e}");
        let five = joint_log(dir.path(), "five.csv", "\n0,0,0,0,0\n");
        let loc = add(&five, JointLogKind::Nest, "hole_0")
            .unwrap_err()
            .location()
            .cloned()
            .unwrap();
        assert_eq!((loc.line, loc.column.as_deref()), (Some(2), Some("6")));
        // beyond the declared range: noted with the span; beyond one turn: refused
        let wide = joint_log(dir.path(), "wide.csv", "0,0,0,2.8,0,0\n0,0,0,-0.5,0,0\n");
        let d = add(&wide, JointLogKind::Nest, "hole_0").unwrap();
        let n = &d.range_notes;
        assert_eq!((n.len(), n[0].joint), (1, 4), "{n:?}");
        assert!(
            n[0].to_string().contains(
                "wide.csv: joint 4 recorded -28.65..160.43 deg, beyond its declared range \
                 [-150, 150] deg"
            ),
            "{}",
            n[0]
        );
        let far = joint_log(
            dir.path(),
            "far.csv",
            "0,0,0,0,0,0\n0,0,6.981317007977318,0,0,0\n",
        );
        let e = add(&far, JointLogKind::Nest, "hole_0").unwrap_err();
        let loc = e.location().cloned().unwrap();
        assert_eq!((loc.line, loc.column.as_deref()), (Some(2), Some("3")));
        assert!(e.to_string().contains("joint 3 at 6.98"), "{e}");
        let nan = joint_log(dir.path(), "nan.csv", "0,0,0,0,nan,0\n");
        let e = add(&nan, JointLogKind::Nest, "hole_0").unwrap_err();
        let loc = e.location().cloned().unwrap();
        assert_eq!((loc.line, loc.column.as_deref()), (Some(1), Some("5")));
    }
}
