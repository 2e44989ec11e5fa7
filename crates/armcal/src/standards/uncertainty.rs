//! Each figure's standard uncertainty and the ISO 14253-1 decision against a limit.
//!
//! A figure's standard uncertainty `u` is the **measurement's**: the arm's noise (probing or
//! seating and encoders) propagated through the figure's own computation, and the artefacts'
//! calibration uncertainties (a sphere's `diameter_std_mm`, a length's `std_mm`). It is not
//! the scatter of the log's residuals: those hold the model's systematic error, which is what
//! the test measures, and a wrong model would get a huge `u` and never fail.
//!
//! The noise comes from what measures it without the model's error: repeated seatings of a
//! nest in nearly the same posture ([`REPEAT_POSTURE_DEG`]), where the log has them; else the
//! noise a spec states ([`StatedNoise`], `[uncertainty]`), the encoder part carried to each
//! test's postures by the joint Jacobian; else it is not counted, and the basis says so.
//! Every formula is **our reading** (`docs/standards.md` gives the reasoning); the standards'
//! own uncertainty budgets (ISO/TS 23165 for CMMs) are not public.
//!
//! The decision is ISO 14253-1's default rule with the expanded uncertainty `U = k u`,
//! `k = `[`COVERAGE_K`]: conformance is proven when `|figure| + U <= limit` (pass),
//! non-conformance when `|figure| - U > limit` (fail); in between neither is proven (not
//! decidable).

use super::{largest_magnitude, two_sigma, Figures, TestKind, TestRow};
use crate::conventions::{deg_to_rad, Real};
use crate::identify::{Artefacts, TargetKind};
use crate::kinematics::Chain;
use crate::machine::Machine;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::BTreeMap;

/// The coverage factor of the expanded uncertainty (about 95 % for a normal distribution).
pub const COVERAGE_K: Real = 2.0;

/// Standard deviation of the range of 25 normal deviates, in units of their standard
/// deviation (`d3(25)` of the control-chart tables): the scatter of a form error (a range of
/// residuals) from the probing noise alone.
pub const RANGE_SD_PER_SIGMA: Real = 0.708;

/// The name of the rule, as reports print it.
pub const DECISION_RULE: &str =
    "ISO 14253-1 default rule: pass when |figure| + U <= limit, fail when |figure| - U > limit, \
     otherwise not decidable; U = 2 u (k = 2)";

/// The outcome of a figure against its limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Conformance proven: `|figure| + U <= limit`.
    Pass,
    /// Non-conformance proven: `|figure| - U > limit`.
    Fail,
    /// Neither: the limit lies within the figure's uncertainty.
    NotDecidable,
}

impl Decision {
    /// `pass`, `fail`, `not decidable` (the JSON's and the reports' word).
    pub fn word(self) -> &'static str {
        match self {
            Decision::Pass => "pass",
            Decision::Fail => "fail",
            Decision::NotDecidable => "not decidable",
        }
    }

    /// The decision of a word [`Decision::word`] gives.
    pub fn from_word(s: &str) -> Option<Decision> {
        [Decision::Pass, Decision::Fail, Decision::NotDecidable]
            .into_iter()
            .find(|d| d.word() == s)
    }
}

/// The decision for `|value| ` against `limit` with standard uncertainty `u` (all mm).
/// A non-finite input decides nothing.
pub fn decide(value_mm: Real, u_mm: Real, limit_mm: Real) -> Decision {
    if !(value_mm.is_finite() && u_mm.is_finite() && limit_mm.is_finite()) {
        return Decision::NotDecidable;
    }
    let big_u = COVERAGE_K * u_mm.abs();
    if value_mm.abs() + big_u <= limit_mm {
        Decision::Pass
    } else if value_mm.abs() - big_u > limit_mm {
        Decision::Fail
    } else {
        Decision::NotDecidable
    }
}

/// Expected range of 25 normal deviates, in units of their standard deviation (`d2(25)` of
/// the control-chart tables): the form error the probing noise alone gives.
pub const RANGE_MEAN_PER_SIGMA: Real = 3.931;

/// Two seatings of one nest at one placement are a **repeat** (they measure the arm's noise
/// without its model error) when every joint is within this of the other's, deg. A model
/// error changes with the posture; within 0.1 deg it changes by at most 0.0017 rad times its
/// rate of change with the joints (about 2 um per mm/rad of that rate).
pub const REPEAT_POSTURE_DEG: Real = 0.1;

/// Fewest degrees of freedom of a repeatability estimated from repeats (two pairs of
/// seatings: 6 coordinates' differences) before it is used.
pub const MIN_REPEAT_DOF: usize = 6;

/// Monte Carlo draws of a figure's noise propagation (the standard deviation of a standard
/// deviation from 400 draws is 3.5 % of it).
pub const MC_DRAWS: usize = 400;

/// Seed of the propagation: the same figures give the same uncertainties.
const MC_SEED: u64 = 0x1436_0253;

/// The arm's noise as a spec states it (`[uncertainty]`: a type B evaluation), for logs that
/// cannot measure it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StatedNoise {
    /// Probing or seating noise of one ball centre, mm (one standard deviation per axis).
    pub probing_mm: Real,
    /// Encoder noise, arcsec per joint (one standard deviation).
    pub encoder_arcsec: Real,
}

/// The arm's repeatability as the log measures it: repeated seatings of a nest in nearly the
/// same posture ([`REPEAT_POSTURE_DEG`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Repeatability {
    /// Standard deviation of one ball centre per axis, mm (pooled over the sets).
    pub sigma_mm: Real,
    /// Degrees of freedom (3 per seating beyond the first of its set).
    pub dof: usize,
    /// Sets of repeated seatings.
    pub sets: usize,
    /// Seatings in those sets.
    pub seatings: usize,
}

/// What the rows tell of the arm's noise, computed with the figures.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NoiseGeometry {
    /// Per test, the mean over its rows of `trace(J J^T) / 3`, mm^2/rad^2 (`J` the ball
    /// centre's derivatives by the joint angles): a ball centre's variance per axis per
    /// rad^2 of encoder variance on every joint.
    pub encoder_gain_mm2_per_rad2: BTreeMap<TestKind, Real>,
    /// The repeatability from repeated seatings, when the log has enough.
    pub repeat: Option<Repeatability>,
}

/// The noise geometry of the rows of `tests` with `machine` (rows of another joint count are
/// skipped: [`super::evaluate`] refuses them).
pub fn noise_geometry(
    machine: &Machine,
    artefacts: &Artefacts,
    rows: &[TestRow],
    tests: &[TestKind],
) -> NoiseGeometry {
    let chain = Chain::new(machine);
    let used = |r: &&TestRow| tests.contains(&r.test) && r.joints_rad.len() == chain.dof();
    let mut sums: BTreeMap<TestKind, (Real, usize)> = BTreeMap::new();
    let mut groups: BTreeMap<(TestKind, u32, usize), Vec<&TestRow>> = BTreeMap::new();
    for r in rows.iter().filter(used) {
        let (_, j) = chain.joint_jacobian(&r.joints_rad);
        let e = sums.entry(r.test).or_insert((0.0, 0));
        e.0 += j.norm_squared() / 3.0;
        e.1 += 1;
        let nest = artefacts
            .targets
            .get(r.target)
            .is_some_and(|t| t.kind == TargetKind::Nest);
        if nest {
            groups
                .entry((r.test, r.position, r.target))
                .or_default()
                .push(r);
        }
    }
    let tol = deg_to_rad(REPEAT_POSTURE_DEG);
    let (mut ss, mut dof, mut sets, mut seatings) = (0.0, 0usize, 0usize, 0usize);
    for g in groups.values() {
        // greedy sets: a row joins the first set whose first row it is within tol of
        let mut clusters: Vec<(&[Real], Vec<Vector3<Real>>)> = Vec::new();
        for r in g {
            let p = Vector3::from(chain.fk(&r.joints_rad));
            let near = |q: &[Real]| {
                q.iter()
                    .zip(&r.joints_rad)
                    .all(|(a, b)| (a - b).abs() <= tol)
            };
            match clusters.iter_mut().find(|c| near(c.0)) {
                Some(c) => c.1.push(p),
                None => clusters.push((r.joints_rad.as_slice(), vec![p])),
            }
        }
        for (_, pts) in clusters.iter().filter(|c| c.1.len() > 1) {
            let m = pts.iter().sum::<Vector3<Real>>() / pts.len() as Real;
            ss += pts.iter().map(|p| (p - m).norm_squared()).sum::<Real>();
            dof += 3 * (pts.len() - 1);
            sets += 1;
            seatings += pts.len();
        }
    }
    NoiseGeometry {
        encoder_gain_mm2_per_rad2: sums
            .into_iter()
            .map(|(k, (s, n))| (k, s / n.max(1) as Real))
            .collect(),
        repeat: (dof >= MIN_REPEAT_DOF).then(|| Repeatability {
            sigma_mm: (ss / dof as Real).sqrt(),
            dof,
            sets,
            seatings,
        }),
    }
}

/// Per unit of point noise (one standard deviation along each point's normal), the
/// covariance of a least-squares sphere's centre (dimensionless, mm^2 per mm^2) and, for a
/// free diameter, the standard deviation of the diameter (mm per mm), from the points'
/// geometry alone (`(J^T J)^-1` at the fitted centre). `None` for a singular geometry.
pub(crate) fn sphere_gains(
    points: &[[Real; 3]],
    centre_mm: [Real; 3],
    free_diameter: bool,
) -> Option<(Matrix3<Real>, Real)> {
    let c = Vector3::from(centre_mm);
    let mut n = Matrix4::<Real>::zeros();
    for p in points {
        let w = Vector3::from(*p) - c;
        let r = w.norm();
        if r.is_nan() || r <= 0.0 {
            return None;
        }
        let u = w / r;
        let j = Vector4::new(u.x, u.y, u.z, 1.0);
        n += j * j.transpose();
    }
    if free_diameter {
        let inv = n.try_inverse()?;
        Some((
            inv.fixed_view::<3, 3>(0, 0).into_owned(),
            2.0 * inv[(3, 3)].max(0.0).sqrt(),
        ))
    } else {
        let inv = n.fixed_view::<3, 3>(0, 0).into_owned().try_inverse()?;
        Some((inv, 0.0))
    }
}

/// A figure's standard uncertainty and what it is made of.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureUncertainty {
    /// Standard uncertainty, mm.
    pub u_mm: Real,
    /// What went into it, in words (for the report).
    pub basis: String,
}

/// Where the noise of a point comes from, for a figure's test.
struct PointNoise<'a> {
    f: &'a Figures,
    stated: Option<&'a StatedNoise>,
}

impl PointNoise<'_> {
    /// One ball centre's noise per axis at the postures of test `k`, mm.
    fn sigma_mm(&self, k: TestKind) -> Real {
        if let Some(r) = &self.f.noise.repeat {
            return r.sigma_mm;
        }
        match self.stated {
            Some(s) => {
                let e = deg_to_rad(s.encoder_arcsec / 3600.0);
                let g = self
                    .f
                    .noise
                    .encoder_gain_mm2_per_rad2
                    .get(&k)
                    .copied()
                    .unwrap_or(0.0);
                (s.probing_mm * s.probing_mm + e * e * g).sqrt()
            }
            None => 0.0,
        }
    }

    /// The noise of test `k` in words.
    fn words(&self, k: TestKind) -> String {
        let s = self.sigma_mm(k) * 1e3;
        if let Some(r) = &self.f.noise.repeat {
            return format!(
                "noise {s:.2} um per axis measured by the log ({} repeated seatings in {} sets \
                 within {REPEAT_POSTURE_DEG} deg of one posture, {} degrees of freedom)",
                r.seatings, r.sets, r.dof
            );
        }
        match self.stated {
            Some(st) => format!(
                "noise {s:.2} um per axis as the spec states it (probing {:.2} um, encoder {} \
                 arcsec at this test's postures; the log has no repeated seatings that \
                 separate the arm's noise from its model error)",
                st.probing_mm * 1e3,
                st.encoder_arcsec
            ),
            None => "the arm's noise NOT counted (the log has no repeated seatings and the \
                     spec states none: [uncertainty] probing_mm, encoder_arcsec)"
                .into(),
        }
    }
}

/// How the arm's noise was found, in words (`armcal test` prints it): the log's repeated
/// seatings, the spec's statement, or neither.
pub fn noise_summary(f: &Figures, stated: Option<&StatedNoise>) -> String {
    let pn = PointNoise { f, stated };
    let tests: Vec<TestKind> = f.noise.encoder_gain_mm2_per_rad2.keys().copied().collect();
    match (&f.noise.repeat, stated, tests.first()) {
        (Some(_), _, Some(k)) => pn.words(*k),
        (None, Some(_), Some(_)) => {
            let per: Vec<String> = tests
                .iter()
                .map(|k| format!("{} {:.2} um", k.code(), pn.sigma_mm(*k) * 1e3))
                .collect();
            format!(
                "{} (per test: {})",
                pn.words(tests[0])
                    .split(" at this test's postures")
                    .collect::<Vec<_>>()
                    .join(""),
                per.join(", ")
            )
        }
        _ => pn.words(TestKind::PSize),
    }
}

fn mean_sq(v: impl IntoIterator<Item = Real>) -> Real {
    let (s, n) = v
        .into_iter()
        .fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        0.0
    } else {
        s / n as Real
    }
}

/// The factor that takes the noise's share out of deviations whose mean square is `ms` when
/// the noise alone gives `noise_var` (`sqrt(1 - noise_var / ms)`, 0 when the noise explains
/// all of it): the propagation draws fresh noise about what is left, so the figure's noise is
/// not counted twice.
fn shrink(ms: Real, noise_var: Real) -> Real {
    if ms > 0.0 {
        (1.0 - noise_var / ms).max(0.0).sqrt()
    } else {
        0.0
    }
}

/// Standard normal deviates for the propagation.
struct Mc {
    rng: ChaCha8Rng,
}

impl Mc {
    fn z(&mut self) -> Real {
        StandardNormal.sample(&mut self.rng)
    }
    fn z3(&mut self) -> Vector3<Real> {
        Vector3::new(self.z(), self.z(), self.z())
    }
}

/// The standard deviations of `N` figures over [`MC_DRAWS`] draws.
fn sd_of_draws<const N: usize>(mut draw: impl FnMut(&mut Mc) -> [Real; N]) -> [Real; N] {
    let mut mc = Mc {
        rng: ChaCha8Rng::seed_from_u64(MC_SEED),
    };
    let v: Vec<[Real; N]> = (0..MC_DRAWS).map(|_| draw(&mut mc)).collect();
    let n = v.len() as Real;
    std::array::from_fn(|k| {
        if v.iter().all(|x| x[k] == v[0][k]) {
            return 0.0; // nothing drawn: no noise, no calibration uncertainty
        }
        let m = v.iter().map(|x| x[k]).sum::<Real>() / n;
        (v.iter().map(|x| (x[k] - m) * (x[k] - m)).sum::<Real>() / (n - 1.0)).sqrt()
    })
}

fn max_pairwise(pts: &[Vector3<Real>]) -> Real {
    let mut l: Real = 0.0;
    for (i, a) in pts.iter().enumerate() {
        for b in &pts[i + 1..] {
            l = l.max((a - b).norm());
        }
    }
    l
}

/// A sphere position's fitted centres for the propagation: their mean, their deviations
/// with the noise's share taken out, and each centre's noise gain.
type CentreSet = (Vector3<Real>, Vec<Vector3<Real>>, Vec<Real>);

const THROUGH: &str = "propagated through the figure's computation by Monte Carlo";

/// Every headline figure's standard uncertainty, by figure name: the arm's noise (the log's
/// repeated seatings, else `stated`, else not counted and said) propagated through the
/// figure's own computation, and the artefacts' calibration. `sphere_diameter_std_mm[t]` is
/// the calibration uncertainty of target `t`'s diameter (`None`: not given, taken as 0 and
/// said in the basis).
///
/// The propagation draws fresh noise about the log's values with the noise's own share of
/// their scatter taken out ([`shrink`]): what is left is the arm's systematic error, which
/// the test measures and which is not an uncertainty of the figure. `u` is the standard
/// deviation of the figure over the draws; of its magnitude for the signed figures (P_Size,
/// E_Uni, the effective diameter), which the decision compares by magnitude (a noise that
/// flips the sign of a near-zero figure is no uncertainty of `|figure|`).
pub fn uncertainties(
    f: &Figures,
    a: &Artefacts,
    sphere_diameter_std_mm: &[Option<Real>],
    stated: Option<&StatedNoise>,
) -> BTreeMap<&'static str, FigureUncertainty> {
    let pn = PointNoise { f, stated };
    let mut out = BTreeMap::new();
    let cal = |t: usize| sphere_diameter_std_mm.get(t).copied().flatten();
    let cal_words = |ts: &[usize]| {
        let mut ts = ts.to_vec();
        ts.sort_unstable();
        ts.dedup();
        ts.iter()
            .map(|t| match cal(*t) {
                Some(u) => format!("the sphere's calibration {:.2} um", u * 1e3),
                None => "the sphere's calibration not given (taken as 0)".to_string(),
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    // size-like figures: signed values per position, their noise gains, their spheres
    let sizes = |vals: &[(Real, Real, usize)], s: Real| -> Real {
        let e: Vec<Real> = vals.iter().map(|v| v.0).collect();
        let k = shrink(
            mean_sq(e.iter().copied()),
            mean_sq(vals.iter().map(|v| s * v.1)),
        );
        let [u] = sd_of_draws(|mc| {
            let mut dt: BTreeMap<usize, Real> = BTreeMap::new();
            let drawn: Vec<Real> = vals
                .iter()
                .map(|(e, g, t)| {
                    let d = *dt
                        .entry(*t)
                        .or_insert_with(|| cal(*t).unwrap_or(0.0) * mc.z());
                    k * e + s * g * mc.z() + d
                })
                .collect();
            // compared by its magnitude: a sign that the noise flips is no uncertainty of
            // |figure|
            [largest_magnitude(drawn).unwrap_or(0.0).abs()]
        });
        u
    };
    if let Some(r) = &f.p_size {
        let s = pn.sigma_mm(TestKind::PSize);
        let vals: Vec<(Real, Real, usize)> = r
            .positions
            .iter()
            .map(|p| (p.size_error_mm, p.diameter_noise_gain, p.target))
            .collect();
        let ts: Vec<usize> = vals.iter().map(|v| v.2).collect();
        out.insert(
            "p_size_mm",
            FigureUncertainty {
                u_mm: sizes(&vals, s),
                basis: format!(
                    "{}, {THROUGH} (the fitted diameters of {} positions); {}",
                    pn.words(TestKind::PSize),
                    vals.len(),
                    cal_words(&ts)
                ),
            },
        );
        if let Some(p) = r.positions.iter().find(|p| p.form_mm == r.p_form_mm) {
            // residuals of a fit of 4 unknowns to n points scatter by sqrt((n - 4) / n) of
            // the noise
            let fitted = ((p.points.max(5) - 4) as Real / p.points.max(5) as Real).sqrt();
            let lowest = RANGE_SD_PER_SIGMA * fitted;
            let ratio = if s > 0.0 {
                (lowest * p.form_mm / (RANGE_MEAN_PER_SIGMA * fitted * s))
                    .clamp(lowest, std::f64::consts::SQRT_2)
            } else {
                0.0
            };
            out.insert(
                "p_form_mm",
                FigureUncertainty {
                    u_mm: ratio * s,
                    basis: format!(
                        "{}; {ratio:.2} x it: the scatter of a range of {} residuals, from \
                         {lowest:.2} (a form of noise alone: {RANGE_SD_PER_SIGMA} sqrt((n - 4) \
                         / n)) to sqrt 2 (a form of systematic error, both extremes moved by \
                         the noise); the sphere's form not given (taken as 0)",
                        pn.words(TestKind::PSize),
                        p.points
                    ),
                },
            );
        }
    }
    if let Some(r) = &f.effective_diameter {
        let s = pn.sigma_mm(TestKind::EffectiveDiameter);
        let vals: Vec<(Real, Real, usize)> = r
            .positions
            .iter()
            .map(|p| (p.deviation_mm, p.diameter_noise_gain, p.target))
            .collect();
        let ts: Vec<usize> = vals.iter().map(|v| v.2).collect();
        out.insert(
            "effective_diameter_mm",
            FigureUncertainty {
                u_mm: sizes(&vals, s),
                basis: format!(
                    "{}, {THROUGH} (the fitted diameters); {}",
                    pn.words(TestKind::EffectiveDiameter),
                    cal_words(&ts)
                ),
            },
        );
    }
    if let Some(r) = &f.l_dia {
        let s = pn.sigma_mm(TestKind::LDia);
        // per position: mean, deviations kept, noise gains
        let sets: Vec<CentreSet> = r
            .positions
            .iter()
            .map(|p| {
                let c: Vec<Vector3<Real>> =
                    p.centres_mm.iter().map(|c| Vector3::from(*c)).collect();
                let n = c.len().max(1) as Real;
                let m = c.iter().sum::<Vector3<Real>>() / n;
                let ms = c.iter().map(|x| (x - m).norm_squared()).sum::<Real>()
                    / (3.0 * (n - 1.0).max(1.0));
                let nv = mean_sq(p.centre_noise_gain.iter().map(|g| s * g));
                let k = shrink(ms, nv);
                (
                    m,
                    c.iter().map(|x| (x - m) * k).collect(),
                    p.centre_noise_gain.clone(),
                )
            })
            .collect();
        let [u] = sd_of_draws(|mc| {
            let mut worst: Real = 0.0;
            for (m, dev, g) in &sets {
                let pts: Vec<Vector3<Real>> = dev
                    .iter()
                    .zip(g)
                    .map(|(d, g)| m + d + mc.z3() * (s * g))
                    .collect();
                worst = worst.max(max_pairwise(&pts));
            }
            [worst]
        });
        out.insert(
            "l_dia_mm",
            FigureUncertainty {
                u_mm: u,
                basis: format!(
                    "{}, {THROUGH} (the fitted centres of the articulations)",
                    pn.words(TestKind::LDia)
                ),
            },
        );
    }
    let lengths = |ms: &[super::LengthMeasurement], s: Real, two: bool| -> [Real; 2] {
        let k = shrink(
            mean_sq(ms.iter().map(|m| m.error_mm)),
            mean_sq(ms.iter().map(|m| s * m.noise_gain)),
        );
        sd_of_draws(|mc| {
            let mut dl: BTreeMap<usize, Real> = BTreeMap::new();
            let e: Vec<Real> = ms
                .iter()
                .map(|m| {
                    let d = *dl.entry(m.length).or_insert_with(|| {
                        a.lengths.get(m.length).map_or(0.0, |l| l.std_mm) * mc.z()
                    });
                    k * m.error_mm + s * m.noise_gain * mc.z() + d
                })
                .collect();
            if two {
                [
                    e.iter().map(|v| v.abs()).fold(0.0, Real::max),
                    two_sigma(&e),
                ]
            } else {
                [largest_magnitude(e).unwrap_or(0.0).abs(), 0.0]
            }
        })
    };
    let len_words = |ms: &[super::LengthMeasurement]| {
        let mut ls: Vec<usize> = ms.iter().map(|m| m.length).collect();
        ls.sort_unstable();
        ls.dedup();
        ls.iter()
            .map(|l| {
                format!(
                    "length {}'s calibration {:.2} um",
                    l + 1,
                    a.lengths.get(*l).map_or(0.0, |l| l.std_mm) * 1e3
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Some(r) = &f.e_uni {
        let s = pn.sigma_mm(TestKind::EUni);
        let [u, _] = lengths(&r.measurements, s, false);
        out.insert(
            "e_uni_mm",
            FigureUncertainty {
                u_mm: u,
                basis: format!(
                    "{}, {THROUGH} (the {} measured lengths); {}",
                    pn.words(TestKind::EUni),
                    r.measurements.len(),
                    len_words(&r.measurements)
                ),
            },
        );
    }
    if let Some(r) = &f.volumetric {
        let s = pn.sigma_mm(TestKind::Volumetric);
        let [u_max, u_two] = lengths(&r.measurements, s, true);
        for (key, u) in [
            ("volumetric_max_mm", u_max),
            ("volumetric_2sigma_mm", u_two),
        ] {
            out.insert(
                key,
                FigureUncertainty {
                    u_mm: u,
                    basis: format!(
                        "{}, {THROUGH} (the {} measured lengths); {}",
                        pn.words(TestKind::Volumetric),
                        r.measurements.len(),
                        len_words(&r.measurements)
                    ),
                },
            );
        }
    }
    if let Some(r) = &f.spat {
        let s = pn.sigma_mm(TestKind::Spat);
        let locs: Vec<(Vector3<Real>, Vec<Vector3<Real>>)> = r
            .positions
            .iter()
            .map(|p| {
                let c: Vec<Vector3<Real>> =
                    p.centres_mm.iter().map(|c| Vector3::from(*c)).collect();
                let n = c.len().max(1) as Real;
                let m = c.iter().sum::<Vector3<Real>>() / n;
                let k: [Real; 3] = std::array::from_fn(|ax| {
                    let ms = c.iter().map(|x| (x[ax] - m[ax]).powi(2)).sum::<Real>()
                        / (n - 1.0).max(1.0);
                    shrink(ms, s * s)
                });
                let dev = c
                    .iter()
                    .map(|x| (x - m).component_mul(&Vector3::from(k)))
                    .collect();
                (m, dev)
            })
            .collect();
        let us = sd_of_draws(|mc| {
            let mut w = [0.0; 4];
            for (m, dev) in &locs {
                let pts: Vec<[Real; 3]> = dev
                    .iter()
                    .map(|d| {
                        let p = m + d + mc.z3() * s;
                        [p.x, p.y, p.z]
                    })
                    .collect();
                let l = super::spat::location_figures(&pts);
                w[0] = Real::max(w[0], l.max_mm);
                w[1] = Real::max(w[1], l.two_sigma_mm);
                w[2] = l.per_coordinate_mm.iter().copied().fold(w[2], Real::max);
                w[3] = l
                    .two_sigma_per_coordinate_mm
                    .iter()
                    .copied()
                    .fold(w[3], Real::max);
            }
            w
        });
        let n = r.positions.iter().map(|p| p.points).min().unwrap_or(0);
        for (key, u) in [
            "spat_max_mm",
            "spat_2sigma_mm",
            "spat_per_coordinate_mm",
            "spat_2sigma_per_coordinate_mm",
        ]
        .into_iter()
        .zip(us)
        {
            out.insert(
                key,
                FigureUncertainty {
                    u_mm: u,
                    basis: format!(
                        "{}, {THROUGH} (the seatings, {n} or more per location); the nest's \
                         own repeatability is in the noise",
                        pn.words(TestKind::Spat)
                    ),
                },
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_decision_rule_in_closed_form() {
        // limit 20 um, u 2 um: U = 4 um
        assert_eq!(decide(0.015, 0.002, 0.020), Decision::Pass);
        assert_eq!(decide(-0.016, 0.002, 0.020), Decision::Pass);
        assert_eq!(decide(0.017, 0.002, 0.020), Decision::NotDecidable);
        assert_eq!(decide(0.024, 0.002, 0.020), Decision::NotDecidable);
        assert_eq!(decide(-0.025, 0.002, 0.020), Decision::Fail);
        // without uncertainty the rule is |figure| <= limit
        assert_eq!(decide(0.020, 0.0, 0.020), Decision::Pass);
        assert_eq!(decide(0.0201, 0.0, 0.020), Decision::Fail);
        assert_eq!(decide(Real::NAN, 0.0, 0.020), Decision::NotDecidable);
        for d in [Decision::Pass, Decision::Fail, Decision::NotDecidable] {
            assert_eq!(Decision::from_word(d.word()), Some(d));
        }
    }
}
