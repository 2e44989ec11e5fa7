//! ASME B89.4.22-2004 single-point articulation test (SPAT).
//!
//! Source: the standard's public summaries and vendors' test descriptions (see
//! `docs/standards.md`): the probe seated in one nest (a cone) and the arm moved through many
//! postures, at near, middle and far reach; per location the maximum deviation of the points
//! from their mean, and the 2-sigma value.
//!
//! Implemented here, per location (`test = spat`, `position` the location): the probe-ball
//! centres `p_i`, their mean `m`, the deviations `d_i = |p_i - m|`; `max = max d_i` and
//! `2 sigma = 2 sqrt(sum d_i^2 / (n - 1))` (**our reading** of the 2-sigma value: the radial
//! deviations' root-sum-square with `n - 1`). The figures are the largest over locations.
//!
//! A location whose rows are all in one posture ([`distinct_postures`] below 2) is refused: it
//! gives a zero figure that says nothing about the arm.
//!
//! Also, as a **vendor's reading** (FARO's manual shows the single-point test's deviations
//! per coordinate as `(max - min) / 2`), per location the half range of the points' X, Y
//! and Z coordinates (`per_coordinate_mm`), and over all locations and coordinates the
//! largest (`SpatResult::per_coordinate_mm`, `spat_per_coordinate_mm` in the JSON). It is
//! not a B89.4.22 figure: it is there to compare with a FARO report. With it the per-axis
//! 2 sigma (`two_sigma_per_coordinate_mm`, twice each coordinate's sample standard deviation
//! about the mean), the vendors' "+-2 sigma"; both can be limited in a spec.

use super::{by_position, two_sigma, StandardsError, TestKind, TestRow};
use crate::conventions::Real;
use crate::identify::{Artefacts, TargetKind};
use crate::kinematics::Chain;
use crate::machine::Machine;
use nalgebra::Vector3;

/// One location.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatPosition {
    /// The log's position number.
    pub position: u32,
    /// The nest.
    pub target: usize,
    /// Points.
    pub points: usize,
    /// The largest deviation from the mean, mm.
    pub max_mm: Real,
    /// `2 sqrt(sum d^2 / (n - 1))`, mm.
    pub two_sigma_mm: Real,
    /// `(max - min) / 2` of the points' X, Y, Z coordinates, mm (FARO's per-coordinate
    /// reading, not B89.4.22's).
    pub per_coordinate_mm: [Real; 3],
    /// `2 sqrt(sum (x_i - mean x)^2 / (n - 1))` per coordinate X, Y, Z, mm (the vendors'
    /// +-2 sigma per axis).
    pub two_sigma_per_coordinate_mm: [Real; 3],
    /// Index (into the location's rows, in log order) of the seating farthest from the mean.
    pub worst_row: usize,
    /// The ball centres, mm, in log order.
    pub centres_mm: Vec<[Real; 3]>,
}

/// One location's figures from its ball centres (at least 2).
#[derive(Debug, Clone, PartialEq)]
pub struct LocationFigures {
    /// The largest deviation from the mean, mm.
    pub max_mm: Real,
    /// `2 sqrt(sum d^2 / (n - 1))`, mm.
    pub two_sigma_mm: Real,
    /// `(max - min) / 2` per coordinate, mm.
    pub per_coordinate_mm: [Real; 3],
    /// 2 sigma per coordinate, mm.
    pub two_sigma_per_coordinate_mm: [Real; 3],
    /// Index of the centre farthest from the mean.
    pub worst_row: usize,
}

/// The figures of one location's ball centres (mm).
pub fn location_figures(pts: &[[Real; 3]]) -> LocationFigures {
    let n = pts.len().max(1) as Real;
    let m = pts
        .iter()
        .fold(Vector3::zeros(), |s, p| s + Vector3::from(*p))
        / n;
    let d: Vec<Real> = pts.iter().map(|p| (Vector3::from(*p) - m).norm()).collect();
    let mut half = [0.0; 3];
    let mut two = [0.0; 3];
    for (k, t2) in two.iter_mut().enumerate() {
        let dev: Vec<Real> = pts.iter().map(|p| p[k] - m[k]).collect();
        *t2 = two_sigma(&dev);
    }
    for (k, h) in half.iter_mut().enumerate() {
        let (lo, hi) = pts
            .iter()
            .fold((Real::INFINITY, Real::NEG_INFINITY), |(a, b), p| {
                (a.min(p[k]), b.max(p[k]))
            });
        *h = 0.5 * (hi - lo);
    }
    LocationFigures {
        max_mm: d.iter().copied().fold(0.0, Real::max),
        two_sigma_mm: two_sigma(&d),
        per_coordinate_mm: half,
        two_sigma_per_coordinate_mm: two,
        worst_row: d
            .iter()
            .enumerate()
            .fold(
                (0, Real::NEG_INFINITY),
                |b, (i, v)| if *v > b.1 { (i, *v) } else { b },
            )
            .0,
    }
}

/// SPAT.
#[derive(Debug, Clone, PartialEq)]
pub struct SpatResult {
    /// Per location.
    pub positions: Vec<SpatPosition>,
    /// The largest `max` over locations, mm.
    pub max_mm: Real,
    /// The largest 2 sigma over locations, mm.
    pub two_sigma_mm: Real,
    /// The largest per-coordinate half range over locations and coordinates, mm (FARO's
    /// reading).
    pub per_coordinate_mm: Real,
    /// The largest per-coordinate 2 sigma over locations and coordinates, mm.
    pub two_sigma_per_coordinate_mm: Real,
}

/// Two seatings are in different postures when some joint differs by more than this, deg:
/// the articulation test moves the arm through postures tens of degrees apart, and a log
/// whose rows all lie within it was recorded in one posture (it would give a zero figure
/// that says nothing about the arm).
pub const SAME_POSTURE_DEG: Real = 1.0;

/// Distinct postures among `joints_rad` rows (greedy: a row counts when it differs from every
/// counted one by more than [`SAME_POSTURE_DEG`] in some joint).
pub fn distinct_postures<'a>(rows: impl IntoIterator<Item = &'a [Real]>) -> usize {
    let tol = crate::conventions::deg_to_rad(SAME_POSTURE_DEG);
    let mut kept: Vec<&[Real]> = Vec::new();
    for q in rows {
        let new = kept
            .iter()
            .all(|k| k.iter().zip(q).any(|(a, b)| (a - b).abs() > tol));
        if new {
            kept.push(q);
        }
    }
    kept.len()
}

/// Evaluate the `spat` rows.
///
/// # Errors
/// [`StandardsError::BadData`] (fewer than 2 points at a location, a sphere, mixed targets).
pub fn evaluate(
    machine: &Machine,
    artefacts: &Artefacts,
    rows: &[TestRow],
) -> Result<SpatResult, StandardsError> {
    let chain = Chain::new(machine);
    let mut positions = Vec::new();
    for (position, centres) in by_position(&chain, rows, TestKind::Spat)? {
        let what = format!("spat position {position}");
        let t = centres.first().map_or(0, |c| c.target);
        if centres.iter().any(|c| c.target != t) {
            return Err(StandardsError::BadData(format!(
                "{what}: the rows of one location name more than one target"
            )));
        }
        if let Some(tg) = artefacts.targets.get(t) {
            if tg.kind != TargetKind::Nest {
                return Err(StandardsError::BadData(format!(
                    "{what}: target `{}` is a sphere, the test needs a nest",
                    tg.name
                )));
            }
        }
        if centres.len() < 2 {
            return Err(StandardsError::BadData(format!(
                "{what}: the test needs at least 2 points, the rows have {}",
                centres.len()
            )));
        }
        let postures = distinct_postures(
            rows.iter()
                .filter(|r| r.test == TestKind::Spat && r.position == position)
                .map(|r| r.joints_rad.as_slice()),
        );
        if postures < 2 {
            return Err(StandardsError::BadData(format!(
                "{what}: the {} rows are all in one posture (every joint within {SAME_POSTURE_DEG} \
                 deg of the first row's): the single-point articulation test needs the arm \
                 moved through different postures with the probe kept in the nest",
                centres.len()
            )));
        }
        let pts: Vec<[Real; 3]> = centres.iter().map(|c| c.p).collect();
        let l = location_figures(&pts);
        positions.push(SpatPosition {
            position,
            target: t,
            points: centres.len(),
            max_mm: l.max_mm,
            two_sigma_mm: l.two_sigma_mm,
            per_coordinate_mm: l.per_coordinate_mm,
            two_sigma_per_coordinate_mm: l.two_sigma_per_coordinate_mm,
            worst_row: l.worst_row,
            centres_mm: pts,
        });
    }
    Ok(SpatResult {
        max_mm: positions.iter().map(|p| p.max_mm).fold(0.0, Real::max),
        two_sigma_mm: positions
            .iter()
            .map(|p| p.two_sigma_mm)
            .fold(0.0, Real::max),
        per_coordinate_mm: positions
            .iter()
            .flat_map(|p| p.per_coordinate_mm)
            .fold(0.0, Real::max),
        two_sigma_per_coordinate_mm: positions
            .iter()
            .flat_map(|p| p.two_sigma_per_coordinate_mm)
            .fold(0.0, Real::max),
        positions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::Target;
    use crate::test_machines::arm7_like;

    /// IK and forward kinematics round-off on the virtual arm, mm.
    const IK_ROUND_OFF_MM: Real = 1e-7;

    /// Rows whose ball centres are four known points (reached by inverse kinematics).
    #[test]
    fn per_coordinate_half_ranges_and_radial_figures_in_closed_form() {
        use crate::kinematics::{solve_position, IkOptions};
        let m = arm7_like();
        let a = Artefacts {
            targets: vec![Target {
                name: "n".into(),
                kind: TargetKind::Nest,
                position_mm: None,
            }],
            lengths: vec![],
            instrument_is_base: false,
        };
        let (r, sh) = super::super::layout::reach_and_shoulder(&m);
        let c = sh + Vector3::new(0.5 * r, 0.0, 0.0);
        // offsets, mm: x range 0.4, y range 0.2, z range 0.06; mean (0, 0, 0)
        let offs = [
            [0.2, 0.0, 0.03],
            [-0.2, 0.0, 0.03],
            [0.0, 0.1, -0.03],
            [0.0, -0.1, -0.03],
        ];
        // each seating from its own start, so that the postures differ (the test refuses one
        // posture)
        let rows: Vec<TestRow> = offs
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let p = c + Vector3::from(*o);
                let start: Vec<Real> = (0..m.dof())
                    .map(|j| if (i + j) % 2 == 0 { 0.5 } else { -0.3 })
                    .collect();
                let q = solve_position(&m, [p.x, p.y, p.z], &start, &IkOptions::default())
                    .expect("reachable")
                    .joints_rad;
                TestRow {
                    test: TestKind::Spat,
                    position: 1,
                    articulation: 1,
                    target: 0,
                    joints_rad: q,
                }
            })
            .collect();
        let s = evaluate(&m, &a, &rows).expect("spat");
        let p = &s.positions[0];
        for (got, want) in p.per_coordinate_mm.iter().zip([0.2, 0.1, 0.03]) {
            assert!((got - want).abs() < IK_ROUND_OFF_MM, "{got} vs {want}");
        }
        assert!((s.per_coordinate_mm - 0.2).abs() < IK_ROUND_OFF_MM);
        // radial deviations from the mean (0, 0, 0): |o|
        let d: Vec<Real> = offs.iter().map(|o| Vector3::from(*o).norm()).collect();
        let max = d.iter().copied().fold(0.0, Real::max);
        assert!((p.max_mm - max).abs() < IK_ROUND_OFF_MM);
        let two = 2.0 * (d.iter().map(|x| x * x).sum::<Real>() / 3.0).sqrt();
        assert!((p.two_sigma_mm - two).abs() < IK_ROUND_OFF_MM);
        // per axis: 2 sqrt(sum x^2 / 3) of each column of the offsets
        for (k, got) in p.two_sigma_per_coordinate_mm.iter().enumerate() {
            let want = 2.0 * (offs.iter().map(|o| o[k] * o[k]).sum::<Real>() / 3.0).sqrt();
            assert!(
                (got - want).abs() < IK_ROUND_OFF_MM,
                "axis {k}: {got} vs {want}"
            );
        }
        // the worst row is one farthest from the mean (the first two tie)
        assert!(
            (d[p.worst_row] - max).abs() < IK_ROUND_OFF_MM,
            "{}",
            p.worst_row
        );
        // every row in one posture: refused, not a zero figure
        let one: Vec<TestRow> = (0..10).map(|_| rows[0].clone()).collect();
        let e = evaluate(&m, &a, &one).unwrap_err().to_string();
        assert!(e.contains("all in one posture"), "{e}");
    }
}
