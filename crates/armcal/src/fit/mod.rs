//! Least-squares geometric fits: plane, line, circle and sphere.
//!
//! These fits turn probed points into features: the centre of a probe ball or a calibration
//! sphere, the axis of a rotation (a circle traced by a point), a reference plane or line.
//! Every fit minimises the sum of squared **orthogonal (geometric) distances** from the points
//! to the feature (a "Gaussian" or L2 fit, as in ISO 10360-6 and the NIST Algorithm Testing
//! System), never an algebraic surrogate; algebraic fits only provide start values.
//!
//! | feature | function | parameters | residual |
//! |---|---|---|---|
//! | plane | [`plane()`] | point (centroid), unit normal | signed distance along the normal |
//! | line | [`line()`] | point (centroid), unit direction | distance to the line (unsigned) |
//! | circle | [`circle()`] | centre, unit normal, diameter | in-plane radial deviation (signed) |
//! | circle (3-D) | [`circle_orthogonal()`] | centre, unit normal, diameter | 3-D distance to the circle (unsigned) |
//! | sphere | [`sphere()`], [`sphere_fixed_diameter()`] | centre, diameter | radial deviation (signed) |
//!
//! [`circle()`] is the "plane then circle" method that NIST's Circle3d reference fits use
//! (least-squares plane, projection onto it, least-squares circle in that plane; "by far the
//! most commonly used", NIST says); [`circle_orthogonal()`] minimises true 3-D distances to
//! the circle instead, with centre, normal and diameter free together. The two agree on
//! points exactly on a circle and differ when the points scatter out of plane.
//!
//! # Units and conventions
//! Coordinates are millimetres ([`Point3`] = `[x_mm, y_mm, z_mm]`), angles radians (see
//! [`crate::conventions`]). Sizes are reported as **diameters** (what a calibration
//! certificate states), not radii. Unit vectors (normals, directions) have an inherent sign
//! ambiguity; armcal makes the component of largest magnitude positive (the first such
//! component on a tie), so the same points always give the same sign.
//!
//! # Standard uncertainties
//! Every fit reports the standard uncertainty of its parameters as estimated from its own
//! residuals: with `m` residuals and `p` parameters, `s^2 = sum(r_i^2) / (m - p)` and the
//! covariance of the parameters is `s^2 (J^T J)^-1`, `J` being the Jacobian of the residuals
//! at the solution. This is the usual first-order (Gauss-Markov) estimate: it assumes
//! independent, equal-variance errors normal to the feature and it does not contain
//! systematic errors (probe lobing, form of the artefact). When `m == p` (e.g. four points on a
//! free sphere, three on a plane) the points define the feature exactly, `s` is undefined and
//! the uncertainties are `None` — never a made-up zero or NaN.
//!
//! # Solver
//! The linear fits (plane, line) are exact: a singular value decomposition (SVD) of the
//! centred points. The nonlinear fits (circle, sphere) start from an algebraic (linear) fit
//! and are refined by a **Gauss-Newton iteration with SVD-solved steps**, rather than
//! the `levenberg-marquardt` crate, because: the problems are tiny (3 to 6 parameters) and
//! the algebraic start values already lie in the quadratic basin, so Levenberg-Marquardt's
//! damping buys nothing (a step-halving line search guards against overshoot instead); the
//! same SVD gives the rank test ([`FitError::Singular`] with its condition number) and the
//! covariance `V S^-2 V^T` at the solution; and we control the convergence test, which must
//! drive the step to round-off level (the NIST reference fits agree to ~1e-13). Points are
//! centred on their centroid first so that far-from-origin data lose no precision. The SVD
//! is a small one-sided Jacobi SVD (`fit/svd.rs`), not nalgebra's, which returned a wrong
//! decomposition for a rank-deficient two-point line (the module explains).
//!
//! # Errors
//! No fit panics or silently returns a wrong answer: too few points, non-finite
//! coordinates, degenerate geometry (collinear points for a plane or circle, coplanar points
//! for a sphere), a singular problem or a failed convergence are all a [`FitError`].
//! Degeneracy is judged relative to the size of the point set with
//! [`crate::conventions::tol::DEGENERATE_REL`].

mod circle;
mod line;
mod plane;
mod sphere;
mod svd;

pub use circle::{circle, circle_orthogonal, CircleFit, OrthogonalCircleFit};
pub use line::{line, LineFit};
pub use plane::{plane, PlaneFit};
pub use sphere::{sphere, sphere_fixed_diameter, SphereFit};

use crate::conventions::tol;
use nalgebra::{DMatrix, DVector, Vector3};
use thiserror::Error;

/// A measured point, `[x_mm, y_mm, z_mm]`. Fits take slices `&[Point3]`.
pub type Point3 = [f64; 3];

/// Residual statistics of a fit, shared by all features.
#[derive(Debug, Clone, PartialEq)]
pub struct FitStats {
    /// Number of points fitted.
    pub n_points: usize,
    /// One residual per point, mm, in input order: the orthogonal distance from the point to
    /// the fitted feature, signed where the feature has an outside (positive along a plane's
    /// normal, outside a sphere or circle), unsigned for a line or a 3-D circle distance.
    pub residuals_mm: Vec<f64>,
    /// Root mean square of the residuals, mm: `sqrt(sum(r^2) / n)`.
    pub rms_mm: f64,
    /// Form deviation, mm: `max - min` of the signed residuals (flatness, roundness,
    /// sphericity). For unsigned residuals (line, 3-D circle) it is `2 * max`: the diameter of
    /// the cylinder (or torus tube) about the fitted feature that holds every point.
    pub form_mm: f64,
}

impl FitStats {
    /// Statistics of signed residuals.
    pub(crate) fn signed(residuals_mm: Vec<f64>) -> FitStats {
        let (lo, hi) = min_max(&residuals_mm);
        FitStats {
            n_points: residuals_mm.len(),
            rms_mm: rms(&residuals_mm),
            form_mm: hi - lo,
            residuals_mm,
        }
    }

    /// Statistics of unsigned distances.
    pub(crate) fn unsigned(distances_mm: Vec<f64>) -> FitStats {
        let (_, hi) = min_max(&distances_mm);
        FitStats {
            n_points: distances_mm.len(),
            rms_mm: rms(&distances_mm),
            form_mm: 2.0 * hi,
            residuals_mm: distances_mm,
        }
    }
}

fn rms(r: &[f64]) -> f64 {
    if r.is_empty() {
        return 0.0;
    }
    (r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64).sqrt()
}

fn min_max(r: &[f64]) -> (f64, f64) {
    if r.is_empty() {
        return (0.0, 0.0);
    }
    r.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

/// Why a fit failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FitError {
    /// Fewer points than the feature has parameters (or than it needs to be unique).
    #[error("too few points: the fit needs at least {needed}, got {got}")]
    TooFewPoints {
        /// Minimum number of points.
        needed: usize,
        /// Number given.
        got: usize,
    },
    /// A coordinate of point `index` (0-based, input order) is NaN or infinite.
    #[error("point {index} (0-based) has a non-finite coordinate")]
    NonFinite {
        /// 0-based index of the first bad point.
        index: usize,
    },
    /// The points do not determine the feature (collinear, coplanar, coincident).
    #[error(
        "degenerate point set: {what} (relative spread {relative_spread:.3e}, limit {limit:.0e})"
    )]
    Degenerate {
        /// What is wrong, e.g. "collinear points: no unique plane".
        what: &'static str,
        /// The spread of the points along the missing direction relative to their size
        /// (a ratio of singular values of the centred points; 0 for exact degeneracy).
        relative_spread: f64,
        /// The limit it fell below, [`tol::DEGENERATE_REL`].
        limit: f64,
    },
    /// The iteration did not converge.
    #[error("the fit did not converge after {iterations} iterations (residual RMS {residual_rms_mm:.3e} mm)")]
    NotConverged {
        /// Iterations performed.
        iterations: usize,
        /// RMS of the residuals at the last iterate, mm.
        residual_rms_mm: f64,
    },
    /// The linearised least-squares problem is (numerically) rank deficient.
    #[error("singular least-squares problem (condition number {condition_number:.3e})")]
    Singular {
        /// Ratio of the largest to the smallest singular value of the Jacobian (infinite if
        /// the smallest is zero).
        condition_number: f64,
    },
    /// A parameter given to the fit is invalid (e.g. a non-positive fixed diameter).
    #[error("invalid {what}: {}", crate::conventions::echo_num(*value))]
    InvalidParameter {
        /// Which parameter, with its unit, e.g. "diameter_mm".
        what: &'static str,
        /// The value given.
        value: f64,
    },
}

/// Check the count and finiteness of the points.
pub(crate) fn check_points(points: &[Point3], needed: usize) -> Result<(), FitError> {
    if let Some(index) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(FitError::NonFinite { index });
    }
    if points.len() < needed {
        return Err(FitError::TooFewPoints {
            needed,
            got: points.len(),
        });
    }
    Ok(())
}

/// The principal axes of a point set: the SVD of the centred points.
#[derive(Debug, Clone)]
pub(crate) struct Spread {
    /// The centroid, mm.
    pub centroid: Vector3<f64>,
    /// The points minus the centroid, mm.
    pub centred: Vec<Vector3<f64>>,
    /// Singular values of the centred `n x 3` matrix, largest first (`sqrt(n)` times the
    /// RMS spread along each axis), mm.
    pub sigma: [f64; 3],
    /// The matching unit axes, largest spread first (a right-handed frame).
    pub axes: [Vector3<f64>; 3],
    /// Largest distance of a point from the centroid, mm.
    pub size: f64,
}

impl Spread {
    /// Analyse `points` (already checked: finite, at least one).
    pub fn new(points: &[Point3]) -> Result<Spread, FitError> {
        let n = points.len();
        let sum = points
            .iter()
            .fold(Vector3::zeros(), |s, p| s + Vector3::from(*p));
        let centroid = sum / n as f64;
        let centred: Vec<Vector3<f64>> = points
            .iter()
            .map(|p| Vector3::from(*p) - centroid)
            .collect();
        let size = centred.iter().map(|q| q.norm()).fold(0.0, f64::max);
        let m = DMatrix::from_fn(n, 3, |i, j| centred[i][j]);
        let svd = svd::svd(&m).ok_or(FitError::Singular {
            condition_number: f64::INFINITY,
        })?;
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| svd.sigma[b].total_cmp(&svd.sigma[a]));
        let sigma = order.map(|i| svd.sigma[i]);
        let mut axes = order.map(|i| {
            let c = svd.v.column(i);
            Vector3::new(c[0], c[1], c[2]).normalize()
        });
        // Make the frame exactly orthonormal and right-handed.
        axes[1] = (axes[1] - axes[0] * axes[0].dot(&axes[1])).normalize();
        axes[2] = axes[0].cross(&axes[1]);
        Ok(Spread {
            centroid,
            centred,
            sigma,
            axes,
            size,
        })
    }

    /// Reject a point set with (numerically) no extent.
    pub fn check_not_coincident(&self, points: &[Point3]) -> Result<(), FitError> {
        let coord = points
            .iter()
            .flat_map(|p| p.iter())
            .fold(0.0_f64, |m, c| m.max(c.abs()));
        let rms0 = self.sigma[0] / (self.centred.len() as f64).sqrt();
        if rms0.is_nan() || rms0 <= tol::DEGENERATE_REL * coord || rms0 == 0.0 {
            return Err(FitError::Degenerate {
                what: "coincident points: the points have no extent",
                relative_spread: if coord > 0.0 { rms0 / coord } else { 0.0 },
                limit: tol::DEGENERATE_REL,
            });
        }
        Ok(())
    }

    /// Reject a point set whose spread along axis `k` (1: collinear, 2: coplanar) is below
    /// [`tol::DEGENERATE_REL`] times its largest spread.
    pub fn check_axis(&self, k: usize, what: &'static str) -> Result<(), FitError> {
        let ratio = self.sigma[k] / self.sigma[0];
        if ratio.is_nan() || ratio <= tol::DEGENERATE_REL {
            return Err(FitError::Degenerate {
                what,
                relative_spread: if ratio.is_finite() { ratio } else { 0.0 },
                limit: tol::DEGENERATE_REL,
            });
        }
        Ok(())
    }
}

/// Flip `v` so that its component of largest magnitude is positive (first one on a tie).
pub(crate) fn canonical_sign(v: Vector3<f64>) -> Vector3<f64> {
    let mut k = 0;
    for i in 1..3 {
        if v[i].abs() > v[k].abs() {
            k = i;
        }
    }
    if v[k] < 0.0 {
        -v
    } else {
        v
    }
}

pub(crate) fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// The result of [`gauss_newton`].
#[derive(Debug, Clone)]
pub(crate) struct GnSolution {
    /// The parameters at the solution.
    pub x: DVector<f64>,
    /// The residuals at the solution.
    pub r: DVector<f64>,
    /// `(J^T J)^-1` at the solution (multiply by `s^2` for the covariance).
    pub jtj_inv: DMatrix<f64>,
}

impl GnSolution {
    /// The covariance `s^2 (J^T J)^-1`, `s^2 = |r|^2 / (m - p)`; `None` without degrees of
    /// freedom.
    pub fn covariance(&self) -> Option<DMatrix<f64>> {
        let m = self.r.len();
        let p = self.x.len();
        if m <= p {
            return None;
        }
        let s2 = self.r.norm_squared() / (m - p) as f64;
        Some(&self.jtj_inv * s2)
    }
}

/// Maximum number of Gauss-Newton iterations.
const MAX_ITERATIONS: usize = 100;

/// Minimise `|r(x)|^2` by Gauss-Newton with SVD steps and step halving.
///
/// `eval(x)` returns the residuals and their Jacobian (`m x p`). The scale of the problem is
/// the larger of `size` (mm, the extent of the points) and the largest parameter (a small
/// cap of a large sphere has a centre far outside the points). The iteration has converged
/// when the step is below `1e-13 * scale`; or when the line search had to shorten the step
/// and the decrease of the cost the full step predicts, `|J delta|^2`, is below
/// `1e-10 s^2` (`s^2 = |r|^2 / (m - p)`): the remaining error is then below 1e-5 standard
/// uncertainties (in the metric of the covariance) and drowned in the round-off of the cost
/// (flat valleys of ill-conditioned fits, e.g. small caps); or when a step below
/// `1e-9 * scale` no longer shrinks (the round-off floor of an ill-conditioned problem).
pub(crate) fn gauss_newton<F>(
    x0: DVector<f64>,
    size: f64,
    mut eval: F,
) -> Result<GnSolution, FitError>
where
    F: FnMut(&DVector<f64>) -> (DVector<f64>, DMatrix<f64>),
{
    let mut x = x0;
    let (mut r, mut j) = eval(&x);
    let rms_of = |r: &DVector<f64>| (r.norm_squared() / r.len().max(1) as f64).sqrt();
    if !finite(&r, &j) {
        return Err(FitError::NotConverged {
            iterations: 0,
            residual_rms_mm: rms_of(&r),
        });
    }
    let mut cost = r.norm_squared();
    let mut prev_step = f64::INFINITY;
    for iteration in 1..=MAX_ITERATIONS {
        let delta = -solve_ls(&j, &r)?;
        let step = delta.norm();
        // The decrease of |r|^2 the linearised model predicts for the full step.
        let predicted = (&j * &delta).norm_squared();
        let dof = r.len().saturating_sub(x.len()).max(1) as f64;
        let cost_before = cost;
        let mut accepted = false;
        let mut t = 1.0;
        for _ in 0..40 {
            let xt = &x + &delta * t;
            let (rt, jt) = eval(&xt);
            let ct = rt.norm_squared();
            if finite(&rt, &jt) && ct <= cost * (1.0 + 1e-12) {
                x = xt;
                r = rt;
                j = jt;
                cost = ct;
                accepted = true;
                break;
            }
            t *= 0.5;
        }
        let scale = x.iter().fold(size, |m, v| m.max(v.abs()));
        let converged = step <= 1e-13 * scale
            || (t < 1.0 && predicted <= 1e-10 * cost_before / dof)
            || (step <= 1e-9 * scale && step >= 0.5 * prev_step)
            || (!accepted && step <= 1e-8 * scale);
        if converged {
            let jtj_inv = jtj_inverse(&j)?;
            return Ok(GnSolution { x, r, jtj_inv });
        }
        if !accepted {
            return Err(FitError::NotConverged {
                iterations: iteration,
                residual_rms_mm: rms_of(&r),
            });
        }
        prev_step = step;
    }
    Err(FitError::NotConverged {
        iterations: MAX_ITERATIONS,
        residual_rms_mm: rms_of(&r),
    })
}

fn finite(r: &DVector<f64>, j: &DMatrix<f64>) -> bool {
    r.iter().all(|v| v.is_finite()) && j.iter().all(|v| v.is_finite())
}

/// The SVD of `j`, with the rank test of [`tol::RANK_REL`].
fn checked_svd(j: &DMatrix<f64>) -> Result<svd::Svd, FitError> {
    if j.nrows() < j.ncols() {
        return Err(FitError::Singular {
            condition_number: f64::INFINITY,
        });
    }
    let svd = svd::svd(j).ok_or(FitError::Singular {
        condition_number: f64::INFINITY,
    })?;
    let (smax, smin) = svd.extremes();
    if smin.is_nan() || smin <= tol::RANK_REL * smax {
        return Err(FitError::Singular {
            condition_number: if smin > 0.0 {
                smax / smin
            } else {
                f64::INFINITY
            },
        });
    }
    Ok(svd)
}

/// The least-squares solution of `j x = r`.
fn solve_ls(j: &DMatrix<f64>, r: &DVector<f64>) -> Result<DVector<f64>, FitError> {
    Ok(checked_svd(j)?.solve(r))
}

/// `(J^T J)^-1 = V S^-2 V^T`.
fn jtj_inverse(j: &DMatrix<f64>) -> Result<DMatrix<f64>, FitError> {
    Ok(checked_svd(j)?.ata_inverse())
}

/// Solve the linear least-squares problem `a x = b` with the rank test (algebraic start
/// values).
pub(crate) fn linear_ls(a: &DMatrix<f64>, b: &DVector<f64>) -> Result<DVector<f64>, FitError> {
    solve_ls(a, b)
}

#[cfg(test)]
pub(crate) mod test_util {
    //! Helpers shared by the fit tests: a deterministic RNG, random rigid motions.
    use nalgebra::{Rotation3, Unit, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    pub fn rng(seed: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(seed)
    }

    pub fn gauss(rng: &mut ChaCha8Rng) -> f64 {
        StandardNormal.sample(rng)
    }

    /// A random rotation and a translation of up to 1000 mm per axis.
    pub fn random_motion(rng: &mut ChaCha8Rng) -> (Rotation3<f64>, Vector3<f64>) {
        let axis = Vector3::new(gauss(rng), gauss(rng), gauss(rng));
        let angle = rng.random_range(0.0..std::f64::consts::PI);
        let rot = Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle);
        let t = Vector3::new(
            rng.random_range(-1000.0..1000.0),
            rng.random_range(-1000.0..1000.0),
            rng.random_range(-1000.0..1000.0),
        );
        (rot, t)
    }

    pub fn apply(rot: &Rotation3<f64>, t: &Vector3<f64>, p: Vector3<f64>) -> [f64; 3] {
        let q = rot * p + t;
        [q.x, q.y, q.z]
    }

    /// `|a - b|` for arrays.
    pub fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
        (Vector3::from(*a) - Vector3::from(*b)).norm()
    }

    /// Angle between two unit vectors up to sign, rad.
    pub fn axis_angle(a: &[f64; 3], b: &[f64; 3]) -> f64 {
        let a = Vector3::from(*a);
        let b = Vector3::from(*b);
        a.cross(&b).norm().atan2(a.dot(&b).abs())
    }

    /// Sample standard deviation.
    pub fn std(xs: &[f64]) -> f64 {
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    }

    /// Root mean square (for averaging reported standard deviations as variances).
    pub fn rms(xs: &[f64]) -> f64 {
        (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_signed_and_unsigned() {
        let s = FitStats::signed(vec![0.1, -0.2, 0.05]);
        assert_eq!(s.n_points, 3);
        assert!((s.form_mm - 0.3).abs() < 1e-15);
        assert!((s.rms_mm - ((0.01 + 0.04 + 0.0025) / 3.0_f64).sqrt()).abs() < 1e-15);
        let u = FitStats::unsigned(vec![0.1, 0.3]);
        assert!((u.form_mm - 0.6).abs() < 1e-15);
    }

    #[test]
    fn canonical_sign_is_deterministic() {
        let v = canonical_sign(Vector3::new(0.1, -0.9, 0.3));
        assert!(v.y > 0.0 && v.x < 0.0);
        let w = canonical_sign(Vector3::new(-0.5, 0.5, 0.0));
        assert!(w.x > 0.0);
    }

    #[test]
    fn errors_display() {
        let e = FitError::Degenerate {
            what: "collinear points: no unique plane",
            relative_spread: 0.0,
            limit: tol::DEGENERATE_REL,
        };
        assert!(e.to_string().contains("collinear points"));
        let e = FitError::TooFewPoints { needed: 4, got: 2 };
        assert_eq!(
            e.to_string(),
            "too few points: the fit needs at least 4, got 2"
        );
    }
}
