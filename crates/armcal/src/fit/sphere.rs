//! Least-squares sphere (orthogonal distances), with a free or a known diameter.
//!
//! The start values come from the algebraic (linear) fit `|q|^2 = 2 c . q + k`; the
//! geometric fit then minimises `sum (|p_i - c| - R)^2` by Gauss-Newton. With a known
//! diameter (a probe ball or a calibrated sphere) only the centre is fitted.

use super::{
    arr, check_points, gauss_newton, linear_ls, FitError, FitStats, GnSolution, Point3, Spread,
};
use nalgebra::{DMatrix, DVector, Vector3};

/// A fitted sphere.
#[derive(Debug, Clone, PartialEq)]
pub struct SphereFit {
    /// Centre, mm.
    pub centre_mm: [f64; 3],
    /// Diameter, mm (the given one for [`sphere_fixed_diameter()`]).
    pub diameter_mm: f64,
    /// Residuals: signed radial deviations `|p_i - c| - D/2`, positive outside, mm
    /// (`form_mm` is the sphericity).
    pub stats: FitStats,
    /// Standard uncertainty of each centre coordinate (x, y, z), mm. `None` when the points
    /// leave no degrees of freedom (four points on a free sphere).
    pub std_centre_mm: Option<[f64; 3]>,
    /// Standard uncertainty of the diameter, mm. `None` for a fixed diameter (it is not
    /// fitted) or without degrees of freedom.
    pub std_diameter_mm: Option<f64>,
    /// Covariance of the centre, mm^2 (row-major), `None` as `std_centre_mm`. Partial caps
    /// correlate the centre's coordinates strongly with each other and with the diameter.
    pub cov_centre_mm2: Option<[[f64; 3]; 3]>,
}

impl SphereFit {
    /// Signed distance of `p` from the sphere's surface, mm, positive outside.
    pub fn signed_distance_mm(&self, p: &Point3) -> f64 {
        (Vector3::from(*p) - Vector3::from(self.centre_mm)).norm() - self.diameter_mm / 2.0
    }
}

/// Fit a sphere with free centre and diameter to `points` (mm) by least squares on
/// orthogonal (radial) distances.
///
/// Needs at least 4 points, not coplanar. Four points define the sphere exactly: the fit is
/// returned with zero residuals and the uncertainties `None`. Otherwise
/// `s^2 = sum(r^2) / (n - 4)` and the covariance of (centre, radius) is `s^2 (J^T J)^-1`.
///
/// # Errors
/// [`FitError::TooFewPoints`] (fewer than 4), [`FitError::NonFinite`],
/// [`FitError::Degenerate`] (coincident, collinear or coplanar points), and for badly
/// conditioned sets (a tiny cap of a huge sphere) [`FitError::Singular`] or
/// [`FitError::NotConverged`].
///
/// ```
/// use armcal::fit::sphere;
/// // the six poles of a sphere of diameter 25.4 mm about (100, 200, 300), plus one more
/// let r = 12.7;
/// let c = [100.0, 200.0, 300.0];
/// let mut pts = vec![];
/// for k in 0..3 {
///     for s in [-1.0, 1.0] {
///         let mut p = c;
///         p[k] += s * r;
///         pts.push(p);
///     }
/// }
/// let h = r / 3f64.sqrt();
/// pts.push([c[0] + h, c[1] + h, c[2] + h]);
/// let f = sphere(&pts)?;
/// assert!((f.diameter_mm - 25.4).abs() < 1e-12);
/// assert!((f.centre_mm[2] - 300.0).abs() < 1e-12);
/// assert!(f.stats.rms_mm < 1e-12);
/// assert!(f.std_diameter_mm.is_some_and(|s| s < 1e-12));
/// # Ok::<(), armcal::fit::FitError>(())
/// ```
pub fn sphere(points: &[Point3]) -> Result<SphereFit, FitError> {
    check_points(points, 4)?;
    let sp = Spread::new(points)?;
    check_spread(&sp, points, "coplanar points: no unique sphere")?;
    let (c0, r0) = algebraic(&sp)?;
    let q = &sp.centred;
    let n = q.len();
    let x0 = DVector::from_vec(vec![c0.x, c0.y, c0.z, r0]);
    let sol = gauss_newton(x0, sp.size, |x| {
        let c = Vector3::new(x[0], x[1], x[2]);
        let mut r = DVector::zeros(n);
        let mut j = DMatrix::zeros(n, 4);
        for (i, qi) in q.iter().enumerate() {
            let w = qi - c;
            let rho = w.norm();
            r[i] = rho - x[3];
            for k in 0..3 {
                j[(i, k)] = -w[k] / rho;
            }
            j[(i, 3)] = -1.0;
        }
        (r, j)
    })?;
    let radius = sol.x[3];
    if radius.is_nan() || radius <= 0.0 {
        return Err(FitError::NotConverged {
            iterations: 0,
            residual_rms_mm: (sol.r.norm_squared() / n as f64).sqrt(),
        });
    }
    let cov = sol.covariance();
    Ok(finish(
        &sp,
        &sol,
        2.0 * radius,
        cov.as_ref(),
        cov.as_ref().map(|c| 2.0 * c[(3, 3)].max(0.0).sqrt()),
    ))
}

/// Fit a sphere of **known diameter** `diameter_mm` (a probe ball, a calibrated sphere) to
/// `points` (mm): only the centre is fitted, by least squares on radial distances.
///
/// Needs at least 4 points, not coplanar: points in one plane leave the centre ambiguous
/// between two mirror-image positions, one on each side of the plane. The standard
/// uncertainty of the centre uses `s^2 = sum(r^2) / (n - 3)` and `s^2 (J^T J)^-1`; it
/// treats the given diameter as exact (its own uncertainty is not propagated), and
/// `std_diameter_mm` is `None`.
///
/// # Errors
/// [`FitError::InvalidParameter`] for a diameter that is not finite and positive, and the
/// errors of [`sphere()`].
///
/// ```
/// use armcal::fit::sphere_fixed_diameter;
/// // a few points on a 6 mm probe ball at (1, 2, 3), all on its upper half
/// let c = [1.0, 2.0, 3.0];
/// let pts: Vec<[f64; 3]> = [(0.0, 1.5), (2.0, 0.9), (4.0, 0.4), (1.0, 0.3), (5.0, 1.1)]
///     .iter()
///     .map(|&(az, el): &(f64, f64)| {
///         [c[0] + 3.0 * el.cos() * az.cos(), c[1] + 3.0 * el.cos() * az.sin(), c[2] + 3.0 * el.sin()]
///     })
///     .collect();
/// let f = sphere_fixed_diameter(&pts, 6.0)?;
/// assert!(f.centre_mm.iter().zip(&c).all(|(a, b)| (a - b).abs() < 1e-12));
/// assert_eq!(f.diameter_mm, 6.0);
/// assert!(f.std_diameter_mm.is_none());
/// # Ok::<(), armcal::fit::FitError>(())
/// ```
pub fn sphere_fixed_diameter(points: &[Point3], diameter_mm: f64) -> Result<SphereFit, FitError> {
    if !(diameter_mm.is_finite() && diameter_mm > 0.0) {
        return Err(FitError::InvalidParameter {
            what: "diameter_mm (must be finite and positive)",
            value: diameter_mm,
        });
    }
    check_points(points, 4)?;
    let sp = Spread::new(points)?;
    check_spread(
        &sp,
        points,
        "coplanar points: the centre of a sphere of known diameter is ambiguous (two mirror-image solutions)",
    )?;
    let (c0, _) = algebraic(&sp)?;
    let radius = diameter_mm / 2.0;
    let q = &sp.centred;
    let n = q.len();
    let x0 = DVector::from_vec(vec![c0.x, c0.y, c0.z]);
    let sol = gauss_newton(x0, sp.size.max(radius), |x| {
        let c = Vector3::new(x[0], x[1], x[2]);
        let mut r = DVector::zeros(n);
        let mut j = DMatrix::zeros(n, 3);
        for (i, qi) in q.iter().enumerate() {
            let w = qi - c;
            let rho = w.norm();
            r[i] = rho - radius;
            for k in 0..3 {
                j[(i, k)] = -w[k] / rho;
            }
        }
        (r, j)
    })?;
    let cov = sol.covariance();
    Ok(finish(&sp, &sol, diameter_mm, cov.as_ref(), None))
}

fn check_spread(sp: &Spread, points: &[Point3], coplanar: &'static str) -> Result<(), FitError> {
    sp.check_not_coincident(points)?;
    sp.check_axis(1, "collinear points: no unique sphere")?;
    sp.check_axis(2, coplanar)
}

/// Algebraic sphere of the centred points: `(centre, radius)`, centred coordinates.
fn algebraic(sp: &Spread) -> Result<(Vector3<f64>, f64), FitError> {
    let q = &sp.centred;
    let s = sp.size;
    let a = DMatrix::from_fn(q.len(), 4, |i, j| if j < 3 { q[i][j] / s } else { 1.0 });
    let b = DVector::from_fn(q.len(), |i, _| q[i].norm_squared() / (s * s));
    let x = linear_ls(&a, &b)?;
    let c = Vector3::new(x[0], x[1], x[2]) / 2.0;
    let r = (x[3] + c.norm_squared()).sqrt();
    if !(r.is_finite() && r > 0.0) {
        return Err(FitError::Degenerate {
            what: "no sphere through the points (algebraic fit failed)",
            relative_spread: 0.0,
            limit: crate::conventions::tol::DEGENERATE_REL,
        });
    }
    Ok((c * s, r * s))
}

fn finish(
    sp: &Spread,
    sol: &GnSolution,
    diameter_mm: f64,
    cov: Option<&DMatrix<f64>>,
    std_diameter_mm: Option<f64>,
) -> SphereFit {
    let centre = Vector3::new(sol.x[0], sol.x[1], sol.x[2]) + sp.centroid;
    let cov3 = cov.map(|c| {
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = c[(i, j)];
            }
        }
        m
    });
    SphereFit {
        centre_mm: arr(&centre),
        diameter_mm,
        stats: FitStats::signed(sol.r.iter().copied().collect()),
        std_centre_mm: cov3.map(|m| [0, 1, 2].map(|k| m[k][k].max(0.0).sqrt())),
        std_diameter_mm,
        cov_centre_mm2: cov3,
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::*;
    use rand::Rng;
    use rand_chacha::ChaCha8Rng;

    /// `n` points on a sphere of radius `r` about `c`, polar angle up to `cap` (pi: full).
    fn on_sphere(
        rng: &mut ChaCha8Rng,
        c: Vector3<f64>,
        r: f64,
        n: usize,
        cap: f64,
    ) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|_| {
                let z = rng.random_range(cap.cos()..1.0);
                let az = rng.random_range(0.0..std::f64::consts::TAU);
                let s = (1.0 - z * z).sqrt();
                c + Vector3::new(s * az.cos(), s * az.sin(), z) * r
            })
            .collect()
    }

    #[test]
    fn exact_sphere_random_motions() {
        let mut rng = rng(4);
        for case in 0..60 {
            let (rot, t) = random_motion(&mut rng);
            let r = rng.random_range(0.5..250.0);
            let cap = [std::f64::consts::PI, 1.6, 0.5][case % 3];
            let n = 4 + case % 20;
            let pts: Vec<Point3> = on_sphere(&mut rng, Vector3::zeros(), r, n, cap)
                .into_iter()
                .map(|p| apply(&rot, &t, p))
                .collect();
            let f = sphere(&pts).unwrap();
            assert!(
                (f.diameter_mm - 2.0 * r).abs() < 1e-9 * r,
                "{case}: {}",
                f.diameter_mm
            );
            assert!(dist(&f.centre_mm, &arr(&t)) < 1e-9 * r, "{case}");
            assert!(f.stats.rms_mm < 1e-9 * r);
            if n == 4 {
                assert!(f.std_centre_mm.is_none() && f.std_diameter_mm.is_none());
            }
            let g = sphere_fixed_diameter(&pts, 2.0 * r).unwrap();
            assert!(dist(&g.centre_mm, &arr(&t)) < 1e-9 * r, "{case}");
            assert!(g.std_centre_mm.is_some() && g.std_diameter_mm.is_none());
        }
    }

    #[test]
    fn residual_sign_and_wrong_fixed_diameter() {
        // a symmetric set (6 poles, 8 cube corners) on a sphere of radius 5 mm
        let c = Vector3::new(10.0, -20.0, 30.0);
        let mut dirs: Vec<Vector3<f64>> = vec![];
        for k in 0..3 {
            for s in [-1.0, 1.0] {
                let mut v = Vector3::zeros();
                v[k] = s;
                dirs.push(v);
            }
        }
        for i in 0..8 {
            let v = Vector3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            dirs.push(v.normalize());
        }
        let pts: Vec<Point3> = dirs.iter().map(|d| arr(&(c + d * 5.0))).collect();
        // a ball assumed too small: every point lies 0.5 mm outside it
        let f = sphere_fixed_diameter(&pts, 9.0).unwrap();
        assert!(dist(&f.centre_mm, &arr(&c)) < 1e-12);
        assert!(f
            .stats
            .residuals_mm
            .iter()
            .all(|&r| (r - 0.5).abs() < 1e-12));
        for (p, r) in pts.iter().zip(&f.stats.residuals_mm) {
            assert!((f.signed_distance_mm(p) - r).abs() < 1e-12);
        }
        // and too large: inside by 0.5 mm
        let g = sphere_fixed_diameter(&pts, 11.0).unwrap();
        assert!(g
            .stats
            .residuals_mm
            .iter()
            .all(|&r| (r + 0.5).abs() < 1e-12));
        assert!(g.stats.form_mm < 1e-12);
    }

    #[test]
    fn degenerate_inputs() {
        // coplanar: points on a circle
        let coplanar: Vec<Point3> = (0..8)
            .map(|k| {
                let a = k as f64 * 0.7;
                [5.0 * a.cos() + 100.0, 5.0 * a.sin(), 42.0]
            })
            .collect();
        match sphere(&coplanar) {
            Err(FitError::Degenerate { what, .. }) => assert!(what.contains("coplanar")),
            other => panic!("{other:?}"),
        }
        match sphere_fixed_diameter(&coplanar, 12.0) {
            Err(FitError::Degenerate { what, .. }) => assert!(what.contains("ambiguous")),
            other => panic!("{other:?}"),
        }
        let collinear: Vec<Point3> = (0..5).map(|i| [i as f64, 0.0, 0.0]).collect();
        match sphere(&collinear) {
            Err(FitError::Degenerate { what, .. }) => assert!(what.contains("collinear")),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            sphere(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
            Err(FitError::TooFewPoints { needed: 4, got: 3 })
        );
        let tetra = [
            [0.0; 3],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, f64::NAN],
        ];
        assert_eq!(sphere(&tetra), Err(FitError::NonFinite { index: 3 }));
        let tetra = [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        for d in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                sphere_fixed_diameter(&tetra, d),
                Err(FitError::InvalidParameter { .. })
            ));
        }
        // four points define a sphere exactly
        let f = sphere(&tetra).unwrap();
        assert!((f.diameter_mm - 3f64.sqrt()).abs() < 1e-14);
        assert!(f.std_centre_mm.is_none() && f.cov_centre_mm2.is_none());
    }

    /// Small caps are ill-conditioned (the centre slides along the axis with the radius) but
    /// still converge, with large reported uncertainties.
    #[test]
    fn small_caps_converge() {
        let mut rng = rng(21);
        for cap in [0.03, 0.01, 1e-3] {
            let pts: Vec<Point3> =
                on_sphere(&mut rng, Vector3::new(100.0, 0.0, -30.0), 10.0, 40, cap)
                    .into_iter()
                    .map(|p| {
                        arr(
                            &(p + Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng))
                                * 5e-6),
                        )
                    })
                    .collect();
            let f = sphere(&pts).unwrap_or_else(|e| panic!("cap {cap}: {e}"));
            let sd = f.std_diameter_mm.unwrap();
            assert!(
                (f.diameter_mm - 20.0).abs() < 6.0 * sd,
                "cap {cap}: {} +- {sd}",
                f.diameter_mm
            );
            let g = sphere_fixed_diameter(&pts, 20.0).unwrap_or_else(|e| panic!("cap {cap}: {e}"));
            let sc = g.std_centre_mm.unwrap();
            for k in 0..3 {
                let c_true = [100.0, 0.0, -30.0][k];
                assert!(
                    (g.centre_mm[k] - c_true).abs() < 6.0 * sc[k] + 1e-9,
                    "cap {cap} axis {k}"
                );
            }
        }
    }

    /// Monte Carlo over 400 noise realisations on a hemisphere: the reported standard
    /// uncertainties of the centre coordinates and the diameter agree with the spread of the
    /// fits within 15 %, for free and fixed diameter.
    #[test]
    fn uncertainty_monte_carlo() {
        let mut rng = rng(17);
        let (rot, t) = random_motion(&mut rng);
        let r = 12.7;
        let sigma = 0.002;
        let base = on_sphere(&mut rng, Vector3::zeros(), r, 25, 1.6);
        let mut obs: [[Vec<f64>; 4]; 2] = Default::default();
        let mut rep: [[Vec<f64>; 4]; 2] = Default::default();
        for _ in 0..400 {
            let pts: Vec<Point3> = base
                .iter()
                .map(|p| apply(&rot, &t, p + p.normalize() * sigma * gauss(&mut rng)))
                .collect();
            let f = sphere(&pts).unwrap();
            let g = sphere_fixed_diameter(&pts, 2.0 * r).unwrap();
            for (m, fit) in [f, g].into_iter().enumerate() {
                let sc = fit.std_centre_mm.unwrap();
                let cov = fit.cov_centre_mm2.unwrap();
                for k in 0..3 {
                    obs[m][k].push(fit.centre_mm[k]);
                    rep[m][k].push(sc[k]);
                    assert_eq!(cov[k][k].sqrt(), sc[k]);
                }
                if let Some(sd) = fit.std_diameter_mm {
                    obs[m][3].push(fit.diameter_mm);
                    rep[m][3].push(sd);
                }
            }
        }
        assert!(obs[1][3].is_empty());
        for m in 0..2 {
            for k in 0..(4 - m) {
                let ratio = rms(&rep[m][k]) / std(&obs[m][k]);
                assert!(
                    (0.85..1.15).contains(&ratio),
                    "fit {m}, quantity {k}: ratio {ratio}"
                );
            }
        }
    }
}
