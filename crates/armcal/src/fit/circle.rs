//! Least-squares circle in 3-D.
//!
//! Two methods, as NIST's explanation of its reference fits describes them:
//!
//! 1. [`circle()`] — **plane, then circle** (the method of NIST's Circle3d reference fits,
//!    "by far the most commonly used"): fit the least-squares plane ([`super::plane()`]),
//!    project the points onto it, then fit the least-squares (orthogonal, geometric) circle
//!    to the projected points in that plane. The circle's normal is the plane's normal and
//!    its centre lies in the plane. The circle's residuals are the in-plane radial
//!    deviations; the out-of-plane ones are the plane fit's.
//! 2. [`circle_orthogonal()`] — a **full 3-D orthogonal fit**: minimises the sum of squared
//!    3-D distances from the points to the circle (a curve in space), with centre, normal and
//!    diameter free together. It starts from method 1. Its answer differs from method 1's
//!    when the points scatter out of plane; both agree on points exactly on a circle.
//!
//! The in-plane circle starts from the algebraic (Kasa) fit, `x^2 + y^2 = A x + B y + C`
//! solved linearly, and is refined by Gauss-Newton on the geometric residuals
//! `|q_i - c| - R`.

use super::plane::plane_from_spread;
use super::{
    arr, canonical_sign, check_points, gauss_newton, linear_ls, FitError, FitStats, PlaneFit,
    Point3, Spread,
};
use nalgebra::{DMatrix, DVector, Matrix3, Vector2, Vector3};

/// A circle fitted by the plane-then-circle method ([`circle()`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CircleFit {
    /// Centre, mm (in the fitted plane).
    pub centre_mm: [f64; 3],
    /// Unit normal of the circle's plane (the plane fit's, same sign convention).
    pub normal: [f64; 3],
    /// Diameter, mm.
    pub diameter_mm: f64,
    /// Residuals of the circle fit: signed in-plane radial deviations of the projected
    /// points, positive outside the circle, mm (`form_mm` is the roundness).
    pub stats: FitStats,
    /// The plane fit of the first step: its residuals are the out-of-plane deviations
    /// (`plane.stats.form_mm` is the flatness), its uncertainties those of the normal.
    pub plane: PlaneFit,
    /// Standard uncertainty of each coordinate of the centre (x, y, z), mm. In the plane from
    /// the circle fit; along the normal from the plane fit (its offset and tilts, at the
    /// centre's distance from the centroid). `None` with three points.
    pub std_centre_mm: Option<[f64; 3]>,
    /// Standard uncertainty of the diameter, mm. `None` with three points.
    pub std_diameter_mm: Option<f64>,
}

/// A circle fitted by the full 3-D orthogonal-distance method ([`circle_orthogonal()`]).
#[derive(Debug, Clone, PartialEq)]
pub struct OrthogonalCircleFit {
    /// Centre, mm.
    pub centre_mm: [f64; 3],
    /// Unit normal of the circle's plane; the sign makes its largest-magnitude component
    /// positive.
    pub normal: [f64; 3],
    /// Diameter, mm.
    pub diameter_mm: f64,
    /// Two unit axes in the circle's plane with `tilt_axes[0] x tilt_axes[1] = normal`; the
    /// tilt uncertainties refer to them.
    pub tilt_axes: [[f64; 3]; 2],
    /// Residuals: 3-D distances from the points to the circle (unsigned), mm.
    pub stats: FitStats,
    /// Standard uncertainty of each coordinate of the centre (x, y, z), mm. `None` with
    /// three points.
    pub std_centre_mm: Option<[f64; 3]>,
    /// Standard uncertainty of the diameter, mm. `None` with three points.
    pub std_diameter_mm: Option<f64>,
    /// Standard uncertainty of the normal's tilt towards `tilt_axes[k]`, rad. `None` with
    /// three points.
    pub std_tilt_rad: Option<[f64; 2]>,
}

/// Fit a circle in 3-D to `points` (mm) by NIST's **plane-then-circle** method: the
/// least-squares plane, the points projected onto it, then the least-squares geometric
/// circle of the projected points in that plane. The circle's normal is the plane's normal,
/// its centre lies in the plane, and its residuals are the in-plane radial deviations (the
/// out-of-plane ones are in [`CircleFit::plane`]). The circle starts from the algebraic
/// (Kasa) fit `x^2 + y^2 = A x + B y + C` and is refined by Gauss-Newton on the geometric
/// residuals `|q_i - c| - R`.
///
/// Needs at least 3 points, not collinear. Uncertainties: the in-plane circle fit's
/// `s^2 = sum(r^2) / (n - 3)` and `s^2 (J^T J)^-1` for centre and radius, combined with the
/// plane fit's for the centre's out-of-plane coordinate (the two fits use orthogonal
/// components of the residuals and are treated as independent).
///
/// # Errors
/// [`FitError::TooFewPoints`] (fewer than 3), [`FitError::NonFinite`],
/// [`FitError::Degenerate`] (coincident or collinear points), and, for badly conditioned
/// point sets (a tiny arc of a huge circle), [`FitError::Singular`] or
/// [`FitError::NotConverged`].
///
/// ```
/// use armcal::fit::circle;
/// // five points on a circle of diameter 20 mm about (1, 2, 3) in the plane z = 3
/// let pts: Vec<[f64; 3]> = (0..5)
///     .map(|k| {
///         let a = k as f64 * 1.2;
///         [1.0 + 10.0 * a.cos(), 2.0 + 10.0 * a.sin(), 3.0]
///     })
///     .collect();
/// let f = circle(&pts)?;
/// assert!((f.diameter_mm - 20.0).abs() < 1e-12);
/// assert!((f.centre_mm[0] - 1.0).abs() < 1e-12 && (f.centre_mm[1] - 2.0).abs() < 1e-12);
/// assert!((f.normal[2] - 1.0).abs() < 1e-15);
/// assert!(f.stats.rms_mm < 1e-12);
/// # Ok::<(), armcal::fit::FitError>(())
/// ```
pub fn circle(points: &[Point3]) -> Result<CircleFit, FitError> {
    check_points(points, 3)?;
    let sp = Spread::new(points)?;
    sp.check_not_coincident(points)?;
    sp.check_axis(1, "collinear points: no unique circle")?;
    let plane = plane_from_spread(&sp);
    let u1 = Vector3::from(plane.in_plane_axes[0]);
    let u2 = Vector3::from(plane.in_plane_axes[1]);
    let normal = Vector3::from(plane.normal);
    let q: Vec<Vector2<f64>> = sp
        .centred
        .iter()
        .map(|c| Vector2::new(c.dot(&u1), c.dot(&u2)))
        .collect();
    let c2 = circle_2d(&q, sp.size)?;
    let (a, b, r) = (c2.x[0], c2.x[1], c2.x[2]);
    let centre = sp.centroid + u1 * a + u2 * b;
    let residuals: Vec<f64> = c2.r.iter().copied().collect();
    let (std_centre_mm, std_diameter_mm) =
        match (c2.covariance(), plane.std_offset_mm, plane.std_tilt_rad) {
            (Some(cov), Some(so), Some(st)) => {
                let var_h = so * so + (a * st[0]).powi(2) + (b * st[1]).powi(2);
                let basis = [u1, u2];
                let mut cov3 = normal * normal.transpose() * var_h;
                for i in 0..2 {
                    for j in 0..2 {
                        cov3 += basis[i] * basis[j].transpose() * cov[(i, j)];
                    }
                }
                (
                    Some([0, 1, 2].map(|k| cov3[(k, k)].max(0.0).sqrt())),
                    Some(2.0 * cov[(2, 2)].max(0.0).sqrt()),
                )
            }
            _ => (None, None),
        };
    Ok(CircleFit {
        centre_mm: arr(&centre),
        normal: plane.normal,
        diameter_mm: 2.0 * r,
        stats: FitStats::signed(residuals),
        plane,
        std_centre_mm,
        std_diameter_mm,
    })
}

/// The geometric circle through 2-D points `q` (centred), `size` their extent: parameters
/// `(a, b, R)`, residuals `|q_i - (a, b)| - R`.
fn circle_2d(q: &[Vector2<f64>], size: f64) -> Result<super::GnSolution, FitError> {
    let n = q.len();
    // Algebraic start (Kasa), scaled by the size for conditioning.
    let a_mat = DMatrix::from_fn(n, 3, |i, j| match j {
        0 => q[i].x / size,
        1 => q[i].y / size,
        _ => 1.0,
    });
    let rhs = DVector::from_fn(n, |i, _| q[i].norm_squared() / (size * size));
    let sol = linear_ls(&a_mat, &rhs)?;
    let (a0, b0) = (sol[0] / 2.0, sol[1] / 2.0);
    let r0 = (sol[2] + a0 * a0 + b0 * b0).sqrt();
    if !(r0.is_finite() && r0 > 0.0) {
        return Err(FitError::Degenerate {
            what: "no circle through the points (algebraic fit failed)",
            relative_spread: 0.0,
            limit: crate::conventions::tol::DEGENERATE_REL,
        });
    }
    let x0 = DVector::from_vec(vec![a0 * size, b0 * size, r0 * size]);
    let sol = gauss_newton(x0, size, |x| {
        let c = Vector2::new(x[0], x[1]);
        let mut r = DVector::zeros(n);
        let mut j = DMatrix::zeros(n, 3);
        for (i, qi) in q.iter().enumerate() {
            let w = qi - c;
            let rho = w.norm();
            r[i] = rho - x[2];
            j[(i, 0)] = -w.x / rho;
            j[(i, 1)] = -w.y / rho;
            j[(i, 2)] = -1.0;
        }
        (r, j)
    })?;
    if sol.x[2].is_nan() || sol.x[2] <= 0.0 {
        return Err(FitError::NotConverged {
            iterations: 0,
            residual_rms_mm: (sol.r.norm_squared() / n as f64).sqrt(),
        });
    }
    Ok(sol)
}

/// Fit a circle in 3-D to `points` (mm) by minimising the sum of squared **3-D orthogonal
/// distances** to the circle (centre, normal and diameter together), starting from the
/// plane-then-circle fit of [`circle()`]. Prefer [`circle()`] to compare with NIST's Circle3d
/// reference fits or most CMM software.
///
/// The residual of a point is the pair (height above the circle's plane, in-plane radial
/// deviation); its distance to the circle is their norm. Uncertainties: `m = 2n` residual
/// components, `p = 6` parameters, `s^2 = sum(d^2) / (2n - 6)`, covariance `s^2 (J^T J)^-1`.
///
/// # Errors
/// As [`circle()`].
///
/// ```
/// use armcal::fit::circle_orthogonal;
/// let pts: Vec<[f64; 3]> = (0..6)
///     .map(|k| {
///         let a = k as f64;
///         [10.0 * a.cos(), 5.0, 10.0 * a.sin()]
///     })
///     .collect();
/// let f = circle_orthogonal(&pts)?;
/// assert!((f.diameter_mm - 20.0).abs() < 1e-12);
/// assert!((f.centre_mm[1] - 5.0).abs() < 1e-12);
/// assert!((f.normal[1] - 1.0).abs() < 1e-12);
/// # Ok::<(), armcal::fit::FitError>(())
/// ```
pub fn circle_orthogonal(points: &[Point3]) -> Result<OrthogonalCircleFit, FitError> {
    let start = circle(points)?;
    let centroid = Vector3::from(start.plane.point_mm);
    let q: Vec<Vector3<f64>> = points
        .iter()
        .map(|p| Vector3::from(*p) - centroid)
        .collect();
    let size = q.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let c0 = Vector3::from(start.centre_mm) - centroid;
    let r0 = start.diameter_mm / 2.0;
    let n0 = Vector3::from(start.normal);
    let frame = |n: &Vector3<f64>| {
        let u1 = canonical_sign(any_in_plane(n));
        let u2 = n.cross(&u1);
        (u1, u2)
    };
    let solve = |n0: Vector3<f64>, c: Vector3<f64>, r: f64| {
        let (u1, u2) = frame(&n0);
        let x0 = DVector::from_vec(vec![c.x, c.y, c.z, 0.0, 0.0, r]);
        let sol = gauss_newton(x0, size, |x| ortho_residuals(&q, &n0, &u1, &u2, x))?;
        let n = normal_of(&n0, &u1, &u2, sol.x[3], sol.x[4]);
        Ok::<_, FitError>((sol, n, u1, u2))
    };
    let (sol, n1, _, _) = solve(n0, c0, r0)?;
    // Re-anchor the normal's parametrisation at the solution so that the tilt covariance
    // refers to axes perpendicular to the fitted normal (converges in one step).
    let c1 = Vector3::new(sol.x[0], sol.x[1], sol.x[2]);
    let (sol, n, u1, u2) = solve(n1, c1, sol.x[5])?;
    let r = sol.x[5];
    if r.is_nan() || r <= 0.0 {
        return Err(FitError::NotConverged {
            iterations: 0,
            residual_rms_mm: (sol.r.norm_squared() / points.len() as f64).sqrt(),
        });
    }
    let centre = Vector3::new(sol.x[0], sol.x[1], sol.x[2]) + centroid;
    let distances: Vec<f64> = (0..points.len())
        .map(|i| sol.r[2 * i].hypot(sol.r[2 * i + 1]))
        .collect();
    let cov = sol.covariance();
    let sign = canonical_sign(n).dot(&n).signum();
    let (u1, u2) = (u1 * sign, u2); // keeps u1 x u2 = normal after a flip of the normal
    Ok(OrthogonalCircleFit {
        centre_mm: arr(&centre),
        normal: arr(&(n * sign)),
        diameter_mm: 2.0 * r,
        tilt_axes: [arr(&u1), arr(&u2)],
        stats: FitStats::unsigned(distances),
        std_centre_mm: cov
            .as_ref()
            .map(|c| [0, 1, 2].map(|k| c[(k, k)].max(0.0).sqrt())),
        std_diameter_mm: cov.as_ref().map(|c| 2.0 * c[(5, 5)].max(0.0).sqrt()),
        std_tilt_rad: cov
            .as_ref()
            .map(|c| [3, 4].map(|k| c[(k, k)].max(0.0).sqrt())),
    })
}

/// A unit vector perpendicular to the unit vector `n`.
fn any_in_plane(n: &Vector3<f64>) -> Vector3<f64> {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    n.cross(&a).normalize()
}

/// `normalize(n0 + alpha u1 + beta u2)`.
fn normal_of(
    n0: &Vector3<f64>,
    u1: &Vector3<f64>,
    u2: &Vector3<f64>,
    alpha: f64,
    beta: f64,
) -> Vector3<f64> {
    (n0 + u1 * alpha + u2 * beta).normalize()
}

/// Residuals `(h_i, rho_i - R)` and Jacobian of the 3-D circle; parameters
/// `x = (c_x, c_y, c_z, alpha, beta, R)`.
fn ortho_residuals(
    q: &[Vector3<f64>],
    n0: &Vector3<f64>,
    u1: &Vector3<f64>,
    u2: &Vector3<f64>,
    x: &DVector<f64>,
) -> (DVector<f64>, DMatrix<f64>) {
    let m = q.len();
    let c = Vector3::new(x[0], x[1], x[2]);
    let raw = n0 + u1 * x[3] + u2 * x[4];
    let len = raw.norm();
    let n = raw / len;
    let proj = (Matrix3::identity() - n * n.transpose()) / len;
    let dn = [proj * u1, proj * u2];
    let mut r = DVector::zeros(2 * m);
    let mut j = DMatrix::zeros(2 * m, 6);
    for (i, qi) in q.iter().enumerate() {
        let w = qi - c;
        let h = w.dot(&n);
        let perp = w - n * h;
        let rho = perp.norm();
        let e = perp / rho;
        r[2 * i] = h;
        r[2 * i + 1] = rho - x[5];
        for k in 0..3 {
            j[(2 * i, k)] = -n[k];
            j[(2 * i + 1, k)] = -e[k];
        }
        for (k, d) in dn.iter().enumerate() {
            j[(2 * i, 3 + k)] = w.dot(d);
            j[(2 * i + 1, 3 + k)] = -h * e.dot(d);
        }
        j[(2 * i + 1, 5)] = -1.0;
    }
    (r, j)
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::*;
    use nalgebra::Rotation3;
    use rand::Rng;

    fn on_circle(
        rot: &Rotation3<f64>,
        t: &Vector3<f64>,
        r: f64,
        angles: impl Iterator<Item = f64>,
    ) -> Vec<Point3> {
        angles
            .map(|a| apply(rot, t, Vector3::new(r * a.cos(), r * a.sin(), 0.0)))
            .collect()
    }

    #[test]
    fn exact_circle_random_motions() {
        let mut rng = rng(3);
        for case in 0..60 {
            let (rot, t) = random_motion(&mut rng);
            let r = rng.random_range(1.0..300.0);
            // full circles, half circles and 60-degree arcs
            let span = [6.0, 3.0, 1.0][case % 3];
            let n = 3 + case % 10;
            let a0 = rng.random_range(0.0..6.0);
            let pts = on_circle(&rot, &t, r, (0..n).map(|k| a0 + span * k as f64 / n as f64));
            let f = circle(&pts).unwrap();
            assert!((f.diameter_mm - 2.0 * r).abs() < 1e-9 * r, "{case}");
            assert!(dist(&f.centre_mm, &arr(&t)) < 1e-9 * r, "{case}");
            assert!(axis_angle(&f.normal, &arr(&(rot * Vector3::z()))) < 1e-10);
            assert!(f.stats.rms_mm < 1e-9 * r);
            let g = circle_orthogonal(&pts).unwrap();
            assert!((g.diameter_mm - 2.0 * r).abs() < 1e-9 * r, "{case}");
            assert!(dist(&g.centre_mm, &arr(&t)) < 1e-9 * r, "{case}");
            assert!(axis_angle(&g.normal, &f.normal) < 1e-10);
            assert!(g.normal == arr(&canonical_sign(Vector3::from(g.normal))));
            if n == 3 {
                assert!(f.std_centre_mm.is_none() && f.std_diameter_mm.is_none());
                assert!(g.std_centre_mm.is_none() && g.std_tilt_rad.is_none());
            }
        }
    }

    #[test]
    fn residuals_signed_outside_positive() {
        let pts = [
            [11.0, 0.0, 0.0],
            [0.0, 9.0, 0.0],
            [-11.0, 0.0, 0.0],
            [0.0, -9.0, 0.0],
        ];
        let f = circle(&pts).unwrap();
        assert!((f.diameter_mm - 20.0).abs() < 1e-12);
        let r = &f.stats.residuals_mm;
        assert!((r[0] - 1.0).abs() < 1e-12 && (r[1] + 1.0).abs() < 1e-12);
        assert!((f.stats.form_mm - 2.0).abs() < 1e-12);
    }

    #[test]
    fn orthogonal_fit_is_at_least_as_good_in_3d() {
        let mut rng = rng(5);
        let (rot, t) = random_motion(&mut rng);
        let pts: Vec<Point3> = (0..12)
            .map(|k| {
                let a = k as f64 * 0.4;
                let p = Vector3::new(20.0 * a.cos(), 20.0 * a.sin(), 0.0)
                    + Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)) * 0.05;
                apply(&rot, &t, p)
            })
            .collect();
        let f = circle(&pts).unwrap();
        let g = circle_orthogonal(&pts).unwrap();
        // 3-D distances of the points to the plane-then-circle result
        let d2_f: f64 = f
            .stats
            .residuals_mm
            .iter()
            .zip(&f.plane.stats.residuals_mm)
            .map(|(e, h)| e * e + h * h)
            .sum();
        let d2_g: f64 = g.stats.residuals_mm.iter().map(|d| d * d).sum();
        assert!(d2_g <= d2_f * (1.0 + 1e-12), "{d2_g} > {d2_f}");
        assert!(dist(&f.centre_mm, &g.centre_mm) < 0.1);
        // residuals of the orthogonal fit are the 3-D distances
        let c = Vector3::from(g.centre_mm);
        let n = Vector3::from(g.normal);
        for (p, d) in pts.iter().zip(&g.stats.residuals_mm) {
            let w = Vector3::from(*p) - c;
            let h = w.dot(&n);
            let rho = (w - n * h).norm();
            assert!((h.hypot(rho - g.diameter_mm / 2.0) - d).abs() < 1e-12);
        }
    }

    #[test]
    fn degenerate_inputs() {
        let collinear: Vec<Point3> = (0..6).map(|i| [i as f64, 2.0 * i as f64, 7.0]).collect();
        for res in [
            circle(&collinear).map(|_| ()),
            circle_orthogonal(&collinear).map(|_| ()),
        ] {
            match res {
                Err(FitError::Degenerate { what, .. }) => assert!(what.contains("collinear")),
                other => panic!("{other:?}"),
            }
        }
        assert_eq!(
            circle(&[[0.0; 3], [1.0; 3]]),
            Err(FitError::TooFewPoints { needed: 3, got: 2 })
        );
        assert_eq!(
            circle(&[[0.0; 3], [1.0, 0.0, 0.0], [f64::NAN, 1.0, 0.0]]),
            Err(FitError::NonFinite { index: 2 })
        );
        match circle(&[[3.0; 3]; 4]) {
            Err(FitError::Degenerate { what, .. }) => assert!(what.contains("coincident")),
            other => panic!("{other:?}"),
        }
    }

    /// Short arcs of large circles are ill-conditioned: they converge while they can be
    /// resolved, and are reported as singular, not answered wrongly, beyond that.
    #[test]
    fn short_arcs_converge_or_fail_loudly() {
        let pts_for = |span: f64| -> Vec<Point3> {
            (0..7)
                .map(|k| {
                    let a = span * k as f64 / 6.0;
                    let wobble = 1e-6 * ((k * 7919) % 13) as f64 / 13.0;
                    [
                        100.0 * a.cos() + 300.0,
                        100.0 * a.sin() - 200.0,
                        50.0 + wobble,
                    ]
                })
                .collect()
        };
        for span in [1e-1, 1e-2, 1e-3] {
            let f = circle(&pts_for(span)).unwrap_or_else(|e| panic!("span {span}: {e}"));
            let sd = f.std_diameter_mm.unwrap();
            assert!(
                (f.diameter_mm - 200.0).abs() < 1e-6 + 6.0 * sd,
                "span {span}"
            );
            circle_orthogonal(&pts_for(span)).unwrap_or_else(|e| panic!("span {span}: {e}"));
        }
        assert!(matches!(
            circle(&pts_for(1e-6)),
            Err(FitError::Singular { .. })
        ));
    }

    /// Monte Carlo over 400 noise realisations (isotropic 3-D noise, a 270-degree arc): the
    /// reported standard uncertainties of centre (x, y, z) and diameter agree with the spread
    /// of the fits within 15 %, for both methods.
    #[test]
    fn uncertainty_monte_carlo() {
        let mut rng = rng(13);
        let (rot, t) = random_motion(&mut rng);
        let r = 25.0;
        let sigma = 0.003;
        let base: Vec<Vector3<f64>> = (0..24)
            .map(|k| {
                let a = 4.7 * k as f64 / 23.0;
                Vector3::new(r * a.cos(), r * a.sin(), 0.0)
            })
            .collect();
        let mut obs: [[Vec<f64>; 4]; 2] = Default::default();
        let mut rep: [[Vec<f64>; 4]; 2] = Default::default();
        for _ in 0..400 {
            let pts: Vec<Point3> = base
                .iter()
                .map(|p| {
                    let noise =
                        Vector3::new(gauss(&mut rng), gauss(&mut rng), gauss(&mut rng)) * sigma;
                    apply(&rot, &t, p + noise)
                })
                .collect();
            let f = circle(&pts).unwrap();
            let g = circle_orthogonal(&pts).unwrap();
            let fits = [
                (
                    f.centre_mm,
                    f.diameter_mm,
                    f.std_centre_mm,
                    f.std_diameter_mm,
                ),
                (
                    g.centre_mm,
                    g.diameter_mm,
                    g.std_centre_mm,
                    g.std_diameter_mm,
                ),
            ];
            for (m, (c, d, sc, sd)) in fits.into_iter().enumerate() {
                let (sc, sd) = (sc.unwrap(), sd.unwrap());
                for k in 0..3 {
                    obs[m][k].push(c[k]);
                    rep[m][k].push(sc[k]);
                }
                obs[m][3].push(d);
                rep[m][3].push(sd);
            }
        }
        for m in 0..2 {
            for k in 0..4 {
                let ratio = rms(&rep[m][k]) / std(&obs[m][k]);
                assert!(
                    (0.85..1.15).contains(&ratio),
                    "method {m}, quantity {k}: ratio {ratio}"
                );
            }
        }
    }
}
