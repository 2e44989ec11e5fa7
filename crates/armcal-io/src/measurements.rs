//! Measurement files of the calibration: one CSV row per recorded point, with exactly these
//! columns (other tools write them):
//!
//! ```text
//! experiment,posture,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,x_mm,y_mm,z_mm
//! ```
//!
//! `experiment` is `da1` .. `da6`, `posture` `A` or `B`; the angles are the encoder readings
//! (deg) and `x_mm, y_mm, z_mm` the probe-ball centre in the reference instrument's frame.

use crate::error::{echo, echo_num, FormatError, Location};
use crate::poses::{angles_of, check_joint_ranges, RangeNote};
use crate::table::{fmt_f64, CsvOut, Table};
use armcal::calib::{Experiment, Measurement, Posture};
use armcal::conventions::Real;
use armcal::machine::Machine;
use std::path::Path;

/// The header, in order.
pub const HEADER: [&str; 11] = [
    "experiment",
    "posture",
    "theta1_deg",
    "theta2_deg",
    "theta3_deg",
    "theta4_deg",
    "theta5_deg",
    "theta6_deg",
    "x_mm",
    "y_mm",
    "z_mm",
];

/// Encoder readings beyond this magnitude are rejected as out of range, deg (a joint turned
/// more than a full turn either way is not a reading of this procedure): the joint-angle
/// rule's [`crate::limits::MAX_JOINT_ANGLE_DEG`].
pub const MAX_ABS_ANGLE_DEG: Real = crate::limits::MAX_JOINT_ANGLE_DEG;

/// Read a measurement file. Errors name the file, line and column.
pub fn read_measurements(path: &Path) -> Result<Vec<Measurement>, FormatError> {
    let t = Table::read(path)?;
    parse_table(&t)
}

/// Read a measurement file to be used with machine `m`: [`read_measurements`], and every
/// angle through the joint-angle rule ([`crate::poses::check_joint_ranges`]): the
/// measurements, and the joints recorded beyond their declared range (accepted).
///
/// # Errors
/// As [`read_measurements`]; an angle beyond one turn, located.
pub fn read_measurements_for(
    path: &Path,
    m: &Machine,
) -> Result<(Vec<Measurement>, Vec<RangeNote>), FormatError> {
    let t = Table::read(path)?;
    let data = parse_table(&t)?;
    let rows = angles_of(&t, 6)?;
    let notes = check_joint_ranges(path, m, rows.iter().map(|(q, line)| (q.as_slice(), *line)))?;
    Ok((data, notes))
}

/// Parse an already-read table.
pub fn parse_table(t: &Table) -> Result<Vec<Measurement>, FormatError> {
    let ce = t.column("experiment")?;
    let cp = t.column("posture")?;
    let cx = [t.column("x_mm")?, t.column("y_mm")?, t.column("z_mm")?];
    let angles = angles_of(t, 6)?;
    let mut out = Vec::with_capacity(t.records().len());
    for (r, (q_deg, _)) in t.records().iter().zip(angles) {
        let e = t.text(r, ce);
        let experiment = Experiment::from_code(e).ok_or_else(|| {
            FormatError::invalid(
                t.location(r, ce),
                format!(
                    "unknown experiment `{}` (expected da1, da2, da3, da4, da5 or da6)",
                    echo(e)
                ),
            )
        })?;
        let p = t.text(r, cp);
        let posture = Posture::from_code(p).ok_or_else(|| {
            FormatError::invalid(
                t.location(r, cp),
                format!("unknown posture `{}` (expected A or B)", echo(p)),
            )
        })?;
        for (k, v) in q_deg.iter().enumerate() {
            if v.abs() > MAX_ABS_ANGLE_DEG {
                let col = t.column(crate::poses::ANGLE_COLUMNS[k])?;
                return Err(FormatError::invalid(
                    t.location(r, col),
                    format!(
                        "angle {} deg is out of range (|angle| <= {MAX_ABS_ANGLE_DEG} deg)",
                        echo_num(*v)
                    ),
                ));
            }
        }
        let mut point_mm = [0.0; 3];
        for (i, c) in cx.iter().enumerate() {
            point_mm[i] = t.coordinate_mm(r, *c)?;
        }
        out.push(Measurement {
            experiment,
            posture,
            joints_rad: std::array::from_fn(|k| q_deg[k].to_radians()),
            point_mm,
        });
    }
    if out.is_empty() {
        return Err(FormatError::invalid(
            Location::file(t.path()).at_line(t.header_line()),
            "the file has a header but no measurements",
        ));
    }
    Ok(out)
}

/// Serialise measurements (angles in degrees, shortest round-trip numbers).
pub fn measurements_to_csv(data: &[Measurement], comment: &str) -> Vec<u8> {
    let mut w = CsvOut::default();
    w.comment(comment);
    w.row_str(HEADER);
    for m in data {
        let mut row = vec![
            m.experiment.code().to_string(),
            m.posture.code().to_string(),
        ];
        row.extend(m.joints_rad.iter().map(|v| fmt_f64(v.to_degrees())));
        row.extend(m.point_mm.iter().map(|v| fmt_f64(*v)));
        w.row_str(row.iter().map(String::as_str));
    }
    w.into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Vec<Measurement>, FormatError> {
        parse_table(&Table::parse(Path::new("cal.csv"), text)?)
    }
    const H: &str = "experiment,posture,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,x_mm,y_mm,z_mm\n";

    #[test]
    fn errors_name_line_and_column() {
        let e = parse(&format!(
            "{H}da1,A,0,0,0,0,0,0,1,2,3\nda7,A,0,0,0,0,0,0,1,2,3\n"
        ))
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("line 3, column experiment") && e.contains("da7"),
            "{e}"
        );
        let e = parse(&format!("{H}da1,C,0,0,0,0,0,0,1,2,3\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2, column posture"), "{e}");
        let e = parse(&format!("{H}da1,A,0,0,0,0,0,0,1,inf,3\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 2, column y_mm") && e.contains("finite"),
            "{e}"
        );
        let e = parse(&format!("{H}da1,A,0,0,0,400,0,0,1,2,3\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("column theta4_deg") && e.contains("out of range"),
            "{e}"
        );
        let e = parse("experiment,posture,x_mm\nda1,A,1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing column"), "{e}");
    }

    #[test]
    fn header_angle_names_are_the_pose_files() {
        assert_eq!(&HEADER[2..8], &crate::poses::ANGLE_COLUMNS[..]);
    }

    #[test]
    fn round_trip() {
        let m = Measurement {
            experiment: Experiment::Da4,
            posture: Posture::B,
            joints_rad: [0.1, 0.2, 0.3, 0.4, 0.5, 1.0 / 3.0],
            point_mm: [1.0 / 7.0, -2.5, 1e-9],
        };
        let bytes = measurements_to_csv(&[m], "test");
        let back = parse(std::str::from_utf8(&bytes).unwrap()).unwrap();
        assert_eq!(back[0].experiment, m.experiment);
        assert_eq!(back[0].point_mm, m.point_mm);
        for k in 0..6 {
            // rad -> deg -> rad: within an ulp or two
            assert!((back[0].joints_rad[k] - m.joints_rad[k]).abs() < 1e-15);
        }
    }
}
