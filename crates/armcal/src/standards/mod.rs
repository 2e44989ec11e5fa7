//! Acceptance and verification tests of arm CMMs as the market quotes them: ISO 10360-12
//! (P_Size/P_Form, L_Dia, E_Uni) and ASME B89.4.22 (single-point articulation, effective
//! diameter, volumetric ball-bar performance), computed from joint-angle rows, a machine and
//! the artefacts' calibrated values.
//!
//! Every row is one probe-ball centre the machine computes by forward kinematics from the
//! encoder angles. Each test is one file; what it implements, and which parts are this
//! project's reading rather than the standards' text, is in its module documentation and in
//! `docs/standards.md`. [`simulate`] writes such rows from a virtual arm.
//!
//! Files are the business of `armcal-io`; everything here takes and returns values.

pub mod e_uni;
pub mod effective_diameter;
pub mod l_dia;
pub mod layout;
pub mod p_size;
pub mod simulate;
pub mod spat;
pub mod uncertainty;
pub mod volumetric;

use crate::conventions::Real;
use crate::fit::FitError;
use crate::identify::{Artefacts, TargetKind};
use crate::kinematics::Chain;
use crate::machine::Machine;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use thiserror::Error;

/// Which test a row belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TestKind {
    /// ISO 10360-12 P_Size.Sph.1x25 / P_Form.Sph.1x25: points on a calibrated sphere.
    PSize,
    /// ISO 10360-12 L_Dia.5x5: one sphere, five points in each of five articulations.
    LDia,
    /// ISO 10360-12 E_Uni: a calibrated length at several positions.
    EUni,
    /// B89.4.22 single-point articulation test: one nest, many postures.
    Spat,
    /// B89.4.22 effective diameter: a sphere probed from many directions.
    EffectiveDiameter,
    /// B89.4.22 volumetric performance: a ball bar at many positions.
    Volumetric,
}

impl TestKind {
    /// Every test, in the order reports list them.
    pub const ALL: [TestKind; 6] = [
        TestKind::PSize,
        TestKind::LDia,
        TestKind::EUni,
        TestKind::Spat,
        TestKind::EffectiveDiameter,
        TestKind::Volumetric,
    ];

    /// The code in a log's `test` column.
    pub fn code(self) -> &'static str {
        match self {
            TestKind::PSize => "p_size",
            TestKind::LDia => "l_dia",
            TestKind::EUni => "e_uni",
            TestKind::Spat => "spat",
            TestKind::EffectiveDiameter => "effective_diameter",
            TestKind::Volumetric => "volumetric",
        }
    }

    /// The test of a code.
    pub fn from_code(s: &str) -> Option<TestKind> {
        TestKind::ALL.into_iter().find(|k| k.code() == s)
    }

    /// The standard the test belongs to.
    pub fn suite(self) -> Suite {
        match self {
            TestKind::PSize | TestKind::LDia | TestKind::EUni => Suite::Iso10360_12,
            _ => Suite::B89_4_22,
        }
    }
}

/// A standard: the tests it holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Suite {
    /// ISO 10360-12:2016 (arm CMMs).
    Iso10360_12,
    /// ASME B89.4.22-2004 (articulated arm CMMs).
    B89_4_22,
}

impl Suite {
    /// `iso10360-12` or `b89.4.22`.
    pub fn code(self) -> &'static str {
        match self {
            Suite::Iso10360_12 => "iso10360-12",
            Suite::B89_4_22 => "b89.4.22",
        }
    }

    /// The suite of a code (`iso10360-12`, `b89.4.22`), as [`Suite::code`] gives it.
    pub fn from_code(s: &str) -> Option<Suite> {
        Suite::ALL.into_iter().find(|k| k.code() == s)
    }

    /// Every suite.
    pub const ALL: [Suite; 2] = [Suite::Iso10360_12, Suite::B89_4_22];

    /// The tests of the suite.
    pub fn tests(self) -> Vec<TestKind> {
        TestKind::ALL
            .into_iter()
            .filter(|k| k.suite() == self)
            .collect()
    }
}

/// One row of a test log: which test, the artefact's placement (`position`), the arm's
/// posture family or the repeat (`articulation`), the target touched or seated, and the
/// encoder angles.
#[derive(Debug, Clone, PartialEq)]
pub struct TestRow {
    /// The test.
    pub test: TestKind,
    /// The artefact's placement in the volume (numbered by the log).
    pub position: u32,
    /// The posture family (L_Dia) or the repeat (E_Uni, volumetric); free elsewhere.
    pub articulation: u32,
    /// Index of the target in [`Artefacts::targets`].
    pub target: usize,
    /// Encoder readings, rad, one per joint.
    pub joints_rad: Vec<Real>,
}

/// Why a test cannot be evaluated.
#[derive(Debug, Error)]
pub enum StandardsError {
    /// The rows do not make the test (too few points, a target of the wrong kind, a
    /// measurement of a length whose ends are not a calibrated length).
    #[error("{0}")]
    BadData(String),
    /// A sphere fit failed.
    #[error("{what}: {source}")]
    Fit {
        /// Which fit.
        what: String,
        /// Why.
        #[source]
        source: FitError,
    },
    /// A virtual arm cannot reach a prescribed position (simulation).
    #[error("{0}")]
    Unreachable(String),
    /// An option is invalid (simulation).
    #[error("invalid option: {0}")]
    InvalidOption(String),
}

/// A row's probe-ball centre, mm, and its target.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Centre {
    pub target: usize,
    pub articulation: u32,
    pub p: [Real; 3],
}

/// The rows of one test grouped by position (sorted), each with its centres.
pub(crate) fn by_position(
    chain: &Chain,
    rows: &[TestRow],
    test: TestKind,
) -> Result<BTreeMap<u32, Vec<Centre>>, StandardsError> {
    let mut out: BTreeMap<u32, Vec<Centre>> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.test == test) {
        if r.joints_rad.len() != chain.dof() {
            return Err(StandardsError::BadData(format!(
                "a {} row has {} joint angles, the machine has {} joints",
                test.code(),
                r.joints_rad.len(),
                chain.dof()
            )));
        }
        out.entry(r.position).or_default().push(Centre {
            target: r.target,
            articulation: r.articulation,
            p: chain.fk(&r.joints_rad),
        });
    }
    Ok(out)
}

/// The one target of a position's rows, which must be a sphere: its index and the diameter
/// the ball centres lie on, `calibrated + ball`, mm.
pub(crate) fn one_sphere(
    artefacts: &Artefacts,
    machine: &Machine,
    centres: &[Centre],
    what: &str,
) -> Result<(usize, Real, Real), StandardsError> {
    let t = centres.first().map(|c| c.target).unwrap_or(0);
    if centres.iter().any(|c| c.target != t) {
        return Err(StandardsError::BadData(format!(
            "{what}: the rows of one position name more than one target"
        )));
    }
    let tg = artefacts
        .targets
        .get(t)
        .ok_or_else(|| StandardsError::BadData(format!("{what}: target {t} does not exist")))?;
    match tg.kind {
        TargetKind::Sphere { diameter_mm } => Ok((
            t,
            diameter_mm,
            diameter_mm + machine.probe().ball_diameter_mm,
        )),
        TargetKind::Nest => Err(StandardsError::BadData(format!(
            "{what}: target `{}` is a nest, the test needs a calibrated sphere",
            tg.name
        ))),
    }
}

/// The signed value of largest magnitude (`None` for none).
pub fn largest_magnitude(values: impl IntoIterator<Item = Real>) -> Option<Real> {
    values
        .into_iter()
        .fold(None, |best: Option<Real>, v| match best {
            Some(b) if b.abs() >= v.abs() => Some(b),
            _ => Some(v),
        })
}

/// `2 sqrt(sum x_i^2 / (n - 1))`: twice the sample standard deviation of values whose
/// reference (mean or calibrated value) is not estimated from them, the way B89.4.22's 2-sigma
/// figures are read here (0 for fewer than two values).
pub fn two_sigma(values: &[Real]) -> Real {
    if values.len() < 2 {
        return 0.0;
    }
    2.0 * (values.iter().map(|v| v * v).sum::<Real>() / (values.len() - 1) as Real).sqrt()
}

/// One measured length: position, repeat, the two ends, measured and calibrated length.
#[derive(Debug, Clone, PartialEq)]
pub struct LengthMeasurement {
    /// The length's placement.
    pub position: u32,
    /// The repeat (the log's `articulation`).
    pub repeat: u32,
    /// Index of the length in [`Artefacts::lengths`].
    pub length: usize,
    /// Measured distance between the two measured centres, mm.
    pub measured_mm: Real,
    /// Calibrated length, mm.
    pub calibrated_mm: Real,
    /// `measured - calibrated`, mm.
    pub error_mm: Real,
    /// Standard deviation of the measured length per unit of point noise (mm per mm), from
    /// the ends' geometry alone (a nest end of `m` seatings: `1 / m` in variance).
    pub noise_gain: Real,
}

/// Measure lengths: the rows of one test grouped by (position, articulation); each group
/// names the two ends of one calibrated length. An end that is a nest is the mean of its
/// rows' ball centres; an end that is a sphere is the centre of the least-squares sphere of
/// its rows' ball centres with the diameter `calibrated + ball` (at least 4 rows).
pub(crate) fn measure_lengths(
    machine: &Machine,
    artefacts: &Artefacts,
    rows: &[TestRow],
    test: TestKind,
) -> Result<Vec<LengthMeasurement>, StandardsError> {
    let chain = Chain::new(machine);
    let mut out = Vec::new();
    for (position, centres) in by_position(&chain, rows, test)? {
        let mut groups: BTreeMap<u32, BTreeMap<usize, Vec<[Real; 3]>>> = BTreeMap::new();
        for c in &centres {
            groups
                .entry(c.articulation)
                .or_default()
                .entry(c.target)
                .or_default()
                .push(c.p);
        }
        for (repeat, ends) in groups {
            let what = format!("{} position {position}, articulation {repeat}", test.code());
            let names: Vec<usize> = ends.keys().copied().collect();
            if names.len() != 2 {
                return Err(StandardsError::BadData(format!(
                    "{what}: a length measurement names two targets (its ends), these rows \
                     name {}",
                    names.len()
                )));
            }
            let (a, b) = (names[0], names[1]);
            let l = artefacts
                .lengths
                .iter()
                .position(|l| l.between == [a, b] || l.between == [b, a])
                .ok_or_else(|| {
                    StandardsError::BadData(format!(
                        "{what}: no calibrated length between `{}` and `{}` in the artefacts",
                        target_name(artefacts, a),
                        target_name(artefacts, b)
                    ))
                })?;
            let (ca, va) = end_centre(machine, artefacts, a, &ends[&a], &what)?;
            let (cb, vb) = end_centre(machine, artefacts, b, &ends[&b], &what)?;
            let measured_mm = (ca - cb).norm();
            let dir = if measured_mm > 0.0 {
                (ca - cb) / measured_mm
            } else {
                Vector3::x()
            };
            let noise_gain = (dir.transpose() * (va + vb) * dir)[(0, 0)].max(0.0).sqrt();
            let calibrated_mm = artefacts.lengths[l].length_mm;
            out.push(LengthMeasurement {
                position,
                repeat,
                length: l,
                measured_mm,
                calibrated_mm,
                error_mm: measured_mm - calibrated_mm,
                noise_gain,
            });
        }
    }
    Ok(out)
}

pub(crate) fn target_name(a: &Artefacts, t: usize) -> String {
    a.targets
        .get(t)
        .map_or_else(|| format!("#{t}"), |t| t.name.clone())
}

/// An end's centre and its covariance per unit of point noise (dimensionless).
fn end_centre(
    machine: &Machine,
    artefacts: &Artefacts,
    t: usize,
    pts: &[[Real; 3]],
    what: &str,
) -> Result<(Vector3<Real>, nalgebra::Matrix3<Real>), StandardsError> {
    let tg = artefacts
        .targets
        .get(t)
        .ok_or_else(|| StandardsError::BadData(format!("{what}: target {t} does not exist")))?;
    match tg.kind {
        TargetKind::Nest => {
            let n = pts.len() as Real;
            Ok((
                pts.iter()
                    .fold(Vector3::zeros(), |s, p| s + Vector3::from(*p))
                    / n,
                nalgebra::Matrix3::identity() / n,
            ))
        }
        TargetKind::Sphere { diameter_mm } => {
            let d = diameter_mm + machine.probe().ball_diameter_mm;
            let f = crate::fit::sphere_fixed_diameter(pts, d).map_err(|source| {
                StandardsError::Fit {
                    what: format!("{what}: sphere `{}`", tg.name),
                    source,
                }
            })?;
            let v = uncertainty::sphere_gains(pts, f.centre_mm, false)
                .map_or_else(nalgebra::Matrix3::zeros, |g| g.0);
            Ok((Vector3::from(f.centre_mm), v))
        }
    }
}

/// The figures of every test the rows hold data for.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Figures {
    /// P_Size and P_Form per sphere position.
    pub p_size: Option<p_size::PSizeResult>,
    /// L_Dia per sphere position.
    pub l_dia: Option<l_dia::LDiaResult>,
    /// E_Uni.
    pub e_uni: Option<e_uni::EUniResult>,
    /// Single-point articulation per location.
    pub spat: Option<spat::SpatResult>,
    /// Effective diameter per sphere position.
    pub effective_diameter: Option<effective_diameter::EffectiveDiameterResult>,
    /// Volumetric ball-bar performance.
    pub volumetric: Option<volumetric::VolumetricResult>,
    /// What the rows tell of the arm's noise (for the uncertainties).
    pub noise: uncertainty::NoiseGeometry,
}

impl Figures {
    /// The headline figures, mm, by their report names (`p_size_mm`, ...), those with data.
    pub fn headline(&self) -> Vec<(&'static str, Real)> {
        let mut v = Vec::new();
        if let Some(r) = &self.p_size {
            v.push(("p_size_mm", r.p_size_mm));
            v.push(("p_form_mm", r.p_form_mm));
        }
        if let Some(r) = &self.l_dia {
            v.push(("l_dia_mm", r.l_dia_mm));
        }
        if let Some(r) = &self.e_uni {
            v.push(("e_uni_mm", r.e_uni_mm));
        }
        if let Some(r) = &self.spat {
            v.push(("spat_max_mm", r.max_mm));
            v.push(("spat_2sigma_mm", r.two_sigma_mm));
            v.push(("spat_per_coordinate_mm", r.per_coordinate_mm));
            v.push((
                "spat_2sigma_per_coordinate_mm",
                r.two_sigma_per_coordinate_mm,
            ));
        }
        if let Some(r) = &self.effective_diameter {
            v.push(("effective_diameter_mm", r.deviation_mm));
        }
        if let Some(r) = &self.volumetric {
            v.push(("volumetric_max_mm", r.max_mm));
            v.push(("volumetric_2sigma_mm", r.two_sigma_mm));
        }
        v
    }
}

/// The test a figure name belongs to.
pub fn figure_test(name: &str) -> Option<TestKind> {
    Some(match name {
        "p_size_mm" | "p_form_mm" => TestKind::PSize,
        "l_dia_mm" => TestKind::LDia,
        "e_uni_mm" => TestKind::EUni,
        "spat_max_mm"
        | "spat_2sigma_mm"
        | "spat_per_coordinate_mm"
        | "spat_2sigma_per_coordinate_mm" => TestKind::Spat,
        "effective_diameter_mm" => TestKind::EffectiveDiameter,
        "volumetric_max_mm" | "volumetric_2sigma_mm" => TestKind::Volumetric,
        _ => return None,
    })
}

/// Every figure name [`Figures::headline`] may give.
pub const FIGURE_NAMES: [&str; 11] = [
    "p_size_mm",
    "p_form_mm",
    "l_dia_mm",
    "e_uni_mm",
    "spat_max_mm",
    "spat_2sigma_mm",
    "spat_per_coordinate_mm",
    "spat_2sigma_per_coordinate_mm",
    "effective_diameter_mm",
    "volumetric_max_mm",
    "volumetric_2sigma_mm",
];

/// Evaluate the tests of `tests` that the rows hold data for, with `machine`.
///
/// # Errors
/// [`StandardsError::BadData`] when a test's rows do not make the test, [`StandardsError::Fit`]
/// when a sphere fit fails.
pub fn evaluate(
    machine: &Machine,
    artefacts: &Artefacts,
    rows: &[TestRow],
    tests: &[TestKind],
) -> Result<Figures, StandardsError> {
    let has = |k: TestKind| tests.contains(&k) && rows.iter().any(|r| r.test == k);
    let mut f = Figures::default();
    if has(TestKind::PSize) {
        f.p_size = Some(p_size::evaluate(machine, artefacts, rows)?);
    }
    if has(TestKind::LDia) {
        f.l_dia = Some(l_dia::evaluate(machine, artefacts, rows)?);
    }
    if has(TestKind::EUni) {
        f.e_uni = Some(e_uni::evaluate(machine, artefacts, rows)?);
    }
    if has(TestKind::Spat) {
        f.spat = Some(spat::evaluate(machine, artefacts, rows)?);
    }
    if has(TestKind::EffectiveDiameter) {
        f.effective_diameter = Some(effective_diameter::evaluate(machine, artefacts, rows)?);
    }
    if has(TestKind::Volumetric) {
        f.volumetric = Some(volumetric::evaluate(machine, artefacts, rows)?);
    }
    f.noise = uncertainty::noise_geometry(machine, artefacts, rows, tests);
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::simulate::{simulate_suite, TestSimOptions};
    use super::*;
    use crate::identify::{Length, Target};
    use crate::machine::Pose;
    use crate::test_machines::arm7_like;

    /// Round-off of a perfect arm's figures, mm (IK converges to 1e-9 mm).
    const ROUND_OFF_MM: Real = 1e-6;

    fn artefacts() -> Artefacts {
        Artefacts {
            targets: vec![
                Target {
                    name: "a".into(),
                    kind: TargetKind::Nest,
                    position_mm: None,
                },
                Target {
                    name: "b".into(),
                    kind: TargetKind::Nest,
                    position_mm: None,
                },
                Target {
                    name: "s25".into(),
                    kind: TargetKind::Sphere { diameter_mm: 25.0 },
                    position_mm: None,
                },
            ],
            lengths: vec![Length {
                between: [0, 1],
                length_mm: 600.0,
                std_mm: 0.001,
            }],
            instrument_is_base: false,
        }
    }

    fn rows(m: &Machine) -> Vec<TestRow> {
        let a = artefacts();
        let o = TestSimOptions::default();
        let mut r = simulate_suite(m, &a, Suite::Iso10360_12, &o).expect("iso");
        r.extend(simulate_suite(m, &a, Suite::B89_4_22, &o).expect("b89"));
        r
    }

    fn scaled(m: &Machine, s: Real) -> Machine {
        let t = m.base().translation_mm;
        m.modified(|links, probe| {
            for l in links.iter_mut() {
                l.d_mm *= s;
                l.a_mm *= s;
                l.b_mm *= s;
            }
            probe.tip_mm = probe.tip_mm.map(|v| v * s);
        })
        .and_then(|m| {
            m.with_base(Pose {
                translation_mm: t.map(|v| v * s),
                ..*m.base()
            })
        })
        .expect("valid")
    }

    #[test]
    fn a_perfect_arm_has_zero_errors_to_round_off() {
        let m = arm7_like();
        let rows = rows(&m);
        let f = evaluate(&m, &artefacts(), &rows, &TestKind::ALL).expect("evaluates");
        let h = f.headline();
        assert_eq!(h.len(), FIGURE_NAMES.len(), "{h:?}");
        for (name, v) in h {
            assert!(v.abs() < ROUND_OFF_MM, "{name} = {v:e}");
        }
        let p = f.p_size.expect("p_size");
        assert_eq!(p.positions.len(), 2);
        assert!(p.positions.iter().all(|p| p.points == 25));
        assert_eq!(f.l_dia.expect("l_dia").positions[0].articulations, 5);
        assert_eq!(f.e_uni.expect("e_uni").measurements.len(), 21);
        assert_eq!(f.volumetric.expect("vol").measurements.len(), 20);
        assert_eq!(f.spat.expect("spat").positions.len(), 3);
        // every posture at least 2 deg from every joint's end stop, the simulator's and the
        // procedure's
        let lay = layout::layout(&m, &artefacts(), Suite::Iso10360_12).expect("layout");
        let proc = simulate::procedure_postures(&m, &lay, 3).expect("procedure");
        for r in rows.iter().chain(&proc) {
            assert!(
                simulate::clear_of_end_stops(&m, &r.joints_rad),
                "{:?} {:?}",
                r.test,
                r.joints_rad
            );
        }
        // one 600 mm length for an arm of range 2 R: said
        assert!(
            lay.notes.iter().any(|n| n.contains("1 calibrated length")),
            "{:?}",
            lay.notes
        );
    }

    #[test]
    fn degenerate_logs_are_refused_with_their_reason() {
        let m = arm7_like();
        let a = artefacts();
        let rows = rows(&m);
        // 4 points per P_Size sphere position
        let four: Vec<TestRow> = rows
            .iter()
            .filter(|r| r.test == TestKind::PSize)
            .take(4)
            .cloned()
            .collect();
        let e = p_size::evaluate(&m, &a, &four).unwrap_err().to_string();
        assert!(
            e.contains("need 25 points per position, the rows have 4"),
            "{e}"
        );
        let four: Vec<TestRow> = rows
            .iter()
            .filter(|r| r.test == TestKind::EffectiveDiameter)
            .take(4)
            .cloned()
            .collect();
        let e = effective_diameter::evaluate(&m, &a, &four)
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least 5 points"), "{e}");
        // one volumetric measurement: no 2 sigma
        let one: Vec<TestRow> = rows
            .iter()
            .filter(|r| r.test == TestKind::Volumetric && r.position == 1)
            .cloned()
            .collect();
        assert_eq!(one.len(), 2, "the two ends of one measurement");
        let e = volumetric::evaluate(&m, &a, &one).unwrap_err().to_string();
        assert!(
            e.contains("at least 2 length measurements, the rows have 1"),
            "{e}"
        );
        // SPAT rows all in one posture (a copy of the first seating)
        let first = rows
            .iter()
            .find(|r| r.test == TestKind::Spat)
            .cloned()
            .expect("spat");
        let same = vec![first; 10];
        let e = spat::evaluate(&m, &a, &same).unwrap_err().to_string();
        assert!(e.contains("all in one posture"), "{e}");
    }

    #[test]
    fn a_length_scale_error_gives_the_predicted_figures() {
        // data of the true arm read with a model whose every length is (1 + k) times too
        // long: every ball centre is (1 + k) times its true vector from the origin, so every
        // distance and diameter of centres grows by the factor
        let k = 50e-6;
        let truth = arm7_like();
        let model = scaled(&truth, 1.0 + k);
        let rows = rows(&truth);
        let a = artefacts();
        let f = evaluate(&model, &a, &rows, &TestKind::ALL).expect("evaluates");
        let ball = truth.probe().ball_diameter_mm;
        let tol = 1e-6;
        let e = f.e_uni.expect("e_uni").e_uni_mm;
        assert!((e - k * 600.0).abs() < tol, "E_Uni {e} vs {}", k * 600.0);
        let v = f.volumetric.expect("vol");
        assert!((v.max_mm - k * 600.0).abs() < tol);
        // every error equal: 2 sqrt(n e^2 / (n - 1))
        let n: Real = 20.0;
        assert!((v.two_sigma_mm - 2.0 * k * 600.0 * (n / (n - 1.0)).sqrt()).abs() < tol);
        let p = f.p_size.expect("p_size");
        // the model's ball is ball (not scaled), the fitted centre sphere (1 + k)(D + ball)
        assert!(
            (p.p_size_mm - k * (25.0 + ball)).abs() < tol,
            "{}",
            p.p_size_mm
        );
        assert!(p.p_form_mm < tol);
        let d = f.effective_diameter.expect("eff").deviation_mm;
        assert!((d - k * (25.0 + ball)).abs() < tol);
        let s = f.spat.expect("spat");
        assert!(s.max_mm < tol && s.two_sigma_mm < tol);
        assert!(f.l_dia.expect("l_dia").l_dia_mm < tol);
    }

    #[test]
    fn statistics_closed_forms() {
        assert_eq!(largest_magnitude([0.1, -0.3, 0.2]), Some(-0.3));
        assert_eq!(largest_magnitude([]), None);
        // 2 sqrt((9 + 16) / 1)
        assert!((two_sigma(&[3.0, 4.0]) - 10.0).abs() < 1e-15);
        assert_eq!(two_sigma(&[1.0]), 0.0);
    }

    #[test]
    fn bad_rows_are_named() {
        let m = arm7_like();
        let a = artefacts();
        let mut rows = rows(&m);
        // one articulation of L_Dia only
        let l: Vec<TestRow> = rows
            .iter()
            .filter(|r| r.test == TestKind::LDia && r.articulation == 1)
            .cloned()
            .collect();
        let e = l_dia::evaluate(&m, &a, &l).unwrap_err().to_string();
        assert!(e.contains("at least 2 articulations"), "{e}");
        // a nest as the P_Size sphere
        for r in rows.iter_mut().filter(|r| r.test == TestKind::PSize) {
            r.target = 0;
        }
        let e = p_size::evaluate(&m, &a, &rows).unwrap_err().to_string();
        assert!(e.contains("is a nest"), "{e}");
        // an E_Uni measurement whose ends are not a calibrated length
        let mut rows = self::rows(&m);
        if let Some(r) = rows.iter_mut().find(|r| r.test == TestKind::EUni) {
            r.target = 2;
        }
        let e = e_uni::evaluate(&m, &a, &rows).unwrap_err().to_string();
        assert!(e.contains("e_uni position 1, articulation 1"), "{e}");
    }
}
