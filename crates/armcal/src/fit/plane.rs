//! Least-squares plane (orthogonal distances).
//!
//! The plane through the centroid whose normal is the direction of least spread of the
//! centred points (their smallest right singular vector). This minimises the sum of squared
//! orthogonal distances exactly, with no iteration.

use super::{arr, canonical_sign, check_points, FitError, FitStats, Point3, Spread};
use nalgebra::Vector3;

/// A fitted plane.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneFit {
    /// A point on the plane: the centroid of the points, mm.
    pub point_mm: [f64; 3],
    /// Unit normal; the sign makes its largest-magnitude component positive.
    pub normal: [f64; 3],
    /// Two unit axes in the plane, the direction of largest spread of the points first, with
    /// `in_plane_axes[0] x in_plane_axes[1] = normal` (right-handed). The tilt
    /// uncertainties refer to them.
    pub in_plane_axes: [[f64; 3]; 2],
    /// Residuals: signed distances of the points from the plane, positive on the side the
    /// normal points to, mm.
    pub stats: FitStats,
    /// Standard uncertainty of the plane's position along its normal at `point_mm`, mm:
    /// `s / sqrt(n)`. `None` with three points (no degrees of freedom).
    pub std_offset_mm: Option<f64>,
    /// Standard uncertainty of the normal's tilt towards `in_plane_axes[k]`, rad:
    /// `s / sigma_k`, `sigma_k^2` the sum of squared point coordinates along that axis.
    /// `None` with three points.
    pub std_tilt_rad: Option<[f64; 2]>,
}

impl PlaneFit {
    /// Signed distance of `p` from the plane, mm, positive on the normal's side.
    pub fn signed_distance_mm(&self, p: &Point3) -> f64 {
        (Vector3::from(*p) - Vector3::from(self.point_mm)).dot(&Vector3::from(self.normal))
    }
}

/// Fit a plane to `points` (mm) by least squares on orthogonal distances.
///
/// Needs at least 3 points that are not collinear. The standard uncertainties use
/// `s^2 = sum(r^2) / (n - 3)` and `s^2 (J^T J)^-1` for the parameters (offset along the
/// normal, two tilts), which here is diagonal: `s^2 / n` and `s^2 / sigma_k^2`.
///
/// # Errors
/// [`FitError::TooFewPoints`] (fewer than 3), [`FitError::NonFinite`], and
/// [`FitError::Degenerate`] for coincident or collinear points.
///
/// ```
/// use armcal::fit::plane;
/// let pts = [[0.0, 0.0, 5.0], [10.0, 0.0, 5.0], [0.0, 10.0, 5.0], [10.0, 10.0, 5.0]];
/// let f = plane(&pts)?;
/// assert_eq!(f.point_mm, [5.0, 5.0, 5.0]);
/// assert!((f.normal[2] - 1.0).abs() < 1e-15);
/// assert!(f.stats.rms_mm < 1e-14);
/// assert!(f.std_offset_mm.is_some_and(|s| s < 1e-14));
/// # Ok::<(), armcal::fit::FitError>(())
/// ```
pub fn plane(points: &[Point3]) -> Result<PlaneFit, FitError> {
    check_points(points, 3)?;
    let sp = Spread::new(points)?;
    sp.check_not_coincident(points)?;
    sp.check_axis(1, "collinear points: no unique plane")?;
    Ok(plane_from_spread(&sp))
}

/// The plane of an analysed, non-degenerate point set.
pub(crate) fn plane_from_spread(sp: &Spread) -> PlaneFit {
    let n = sp.centred.len();
    let normal = canonical_sign(sp.axes[2]);
    let u1 = canonical_sign(sp.axes[0]);
    let u2 = normal.cross(&u1);
    let residuals: Vec<f64> = sp.centred.iter().map(|q| q.dot(&normal)).collect();
    let stats = FitStats::signed(residuals);
    let (std_offset_mm, std_tilt_rad) = if n > 3 {
        let ss: f64 = stats.residuals_mm.iter().map(|r| r * r).sum();
        let s = (ss / (n - 3) as f64).sqrt();
        (
            Some(s / (n as f64).sqrt()),
            Some([s / sp.sigma[0], s / sp.sigma[1]]),
        )
    } else {
        (None, None)
    };
    PlaneFit {
        point_mm: arr(&sp.centroid),
        normal: arr(&normal),
        in_plane_axes: [arr(&u1), arr(&u2)],
        stats,
        std_offset_mm,
        std_tilt_rad,
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::*;
    use rand::Rng;

    #[test]
    fn exact_plane_random_motions() {
        let mut rng = rng(1);
        for _ in 0..50 {
            let (rot, t) = random_motion(&mut rng);
            let pts: Vec<Point3> = (0..20)
                .map(|_| {
                    let p = Vector3::new(
                        rng.random_range(-80.0..80.0),
                        rng.random_range(-10.0..10.0),
                        0.0,
                    );
                    apply(&rot, &t, p)
                })
                .collect();
            let f = plane(&pts).unwrap();
            let n_true = rot * Vector3::z();
            assert!(axis_angle(&f.normal, &arr(&n_true)) < 1e-13);
            assert!(f.signed_distance_mm(&arr(&t)).abs() < 1e-10);
            assert!(f.stats.rms_mm < 1e-10, "{}", f.stats.rms_mm);
            assert!((Vector3::from(f.normal).norm() - 1.0).abs() < 1e-15);
            let a = Vector3::from(f.in_plane_axes[0]);
            let b = Vector3::from(f.in_plane_axes[1]);
            assert!((a.cross(&b) - Vector3::from(f.normal)).norm() < 1e-14);
            // the long axis is the first in-plane axis
            assert!(axis_angle(&f.in_plane_axes[0], &arr(&(rot * Vector3::x()))) < 0.3);
        }
    }

    #[test]
    fn residual_sign_and_form() {
        let pts = [
            [0.0, 0.0, 1.0],
            [10.0, 0.0, -1.0],
            [0.0, 10.0, -1.0],
            [10.0, 10.0, 1.0],
        ];
        let f = plane(&pts).unwrap();
        assert!(axis_angle(&f.normal, &[0.0, 0.0, 1.0]) < 1e-15 && f.normal[2] > 0.0);
        for (r, e) in f.stats.residuals_mm.iter().zip([1.0, -1.0, -1.0, 1.0]) {
            assert!((r - e).abs() < 1e-14);
        }
        assert!((f.stats.form_mm - 2.0).abs() < 1e-14);
        assert!((f.stats.rms_mm - 1.0).abs() < 1e-14);
        // s^2 = 4 / 1
        assert!((f.std_offset_mm.unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn three_points_exact_without_uncertainty() {
        let f = plane(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]).unwrap();
        assert!(f.std_offset_mm.is_none() && f.std_tilt_rad.is_none());
        assert!(f.stats.rms_mm == 0.0);
    }

    #[test]
    fn degenerate_inputs() {
        let collinear: Vec<Point3> = (0..10)
            .map(|i| [100.0 + i as f64, 200.0 + 2.0 * i as f64, -3.0 * i as f64])
            .collect();
        match plane(&collinear) {
            Err(FitError::Degenerate { what, .. }) => assert!(what.contains("collinear")),
            other => panic!("{other:?}"),
        }
        let same = [[1.0, 2.0, 3.0]; 5];
        match plane(&same) {
            Err(FitError::Degenerate { what, .. }) => assert!(what.contains("coincident")),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            plane(&[[0.0; 3], [1.0, 0.0, 0.0]]),
            Err(FitError::TooFewPoints { needed: 3, got: 2 })
        );
        assert_eq!(
            plane(&[[0.0; 3], [1.0, 0.0, 0.0], [0.0, f64::NAN, 0.0], [1.0; 3]]),
            Err(FitError::NonFinite { index: 2 })
        );
        assert_eq!(
            plane(&[[0.0; 3], [f64::INFINITY, 0.0, 0.0], [0.0, 1.0, 0.0]]),
            Err(FitError::NonFinite { index: 1 })
        );
    }

    /// Monte Carlo: the reported standard uncertainties agree with the spread of the fits
    /// over 400 noise realisations to within 15 % (statistical error of the check ~4 %).
    #[test]
    fn uncertainty_monte_carlo() {
        let mut rng = rng(7);
        let (rot, t) = random_motion(&mut rng);
        let base: Vec<Vector3<f64>> = (0..25)
            .map(|_| {
                Vector3::new(
                    rng.random_range(-100.0..100.0),
                    rng.random_range(-25.0..25.0),
                    0.0,
                )
            })
            .collect();
        let sigma = 0.005;
        let n_true = rot * Vector3::z();
        let g_true = rot * (base.iter().sum::<Vector3<f64>>() / base.len() as f64) + t;
        let (ax, ay) = (rot * Vector3::x(), rot * Vector3::y());
        let (mut off, mut t1, mut t2) = (vec![], vec![], vec![]);
        let (mut s_off, mut s_t1, mut s_t2) = (vec![], vec![], vec![]);
        for _ in 0..400 {
            let pts: Vec<Point3> = base
                .iter()
                .map(|p| apply(&rot, &t, p + Vector3::z() * sigma * gauss(&mut rng)))
                .collect();
            let f = plane(&pts).unwrap();
            let mut n = Vector3::from(f.normal);
            if n.dot(&n_true) < 0.0 {
                n = -n;
            }
            off.push((Vector3::from(f.point_mm) - g_true).dot(&n_true));
            t1.push(n.dot(&ax));
            t2.push(n.dot(&ay));
            s_off.push(f.std_offset_mm.unwrap());
            let st = f.std_tilt_rad.unwrap();
            // in-plane axis 0 is the long (x) axis
            assert!(axis_angle(&f.in_plane_axes[0], &arr(&ax)) < 0.1);
            s_t1.push(st[0]);
            s_t2.push(st[1]);
        }
        for (name, emp, rep) in [
            ("offset", std(&off), rms(&s_off)),
            ("tilt x", std(&t1), rms(&s_t1)),
            ("tilt y", std(&t2), rms(&s_t2)),
        ] {
            let ratio = rep / emp;
            assert!(
                (0.85..1.15).contains(&ratio),
                "{name}: reported {rep}, spread {emp}"
            );
        }
    }
}
