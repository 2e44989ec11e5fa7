//! Least-squares 3-D line (orthogonal distances).
//!
//! The line through the centroid along the direction of largest spread of the centred points
//! (their largest right singular vector): this minimises the sum of squared orthogonal
//! distances exactly, with no iteration. A 2-D line (points in a plane) is the same fit.

use super::{arr, canonical_sign, check_points, FitError, FitStats, Point3, Spread};
use nalgebra::Vector3;

/// A fitted line.
#[derive(Debug, Clone, PartialEq)]
pub struct LineFit {
    /// A point on the line: the centroid of the points, mm.
    pub point_mm: [f64; 3],
    /// Unit direction; the sign makes its largest-magnitude component positive.
    pub direction: [f64; 3],
    /// Two unit axes perpendicular to the line, the direction of larger scatter of the
    /// points about the line first, with `direction x perp_axes[0] = perp_axes[1]`. The
    /// uncertainties refer to them. (For 2-D data `perp_axes[1]` is the data's plane
    /// normal; for isotropic scatter the two axes are arbitrary and their two figures
    /// scatter about a common value.)
    pub perp_axes: [[f64; 3]; 2],
    /// Residuals: distances of the points from the line (unsigned), mm.
    pub stats: FitStats,
    /// Standard uncertainty of the line's position at `point_mm` along `perp_axes[k]`, mm:
    /// `s_k / sqrt(n)`. (At a distance `t` along the line from `point_mm` it grows to
    /// `sqrt(s_k^2 / n + t^2 std_tilt_rad[k]^2)`.) `None` with two points.
    pub std_offset_mm: Option<[f64; 2]>,
    /// Standard uncertainty of the direction's tilt towards `perp_axes[k]`, rad:
    /// `s_k / sigma_t`, `sigma_t^2` the sum of squared point coordinates along the line.
    /// `None` with two points.
    pub std_tilt_rad: Option<[f64; 2]>,
}

impl LineFit {
    /// Distance of `p` from the line, mm.
    pub fn distance_mm(&self, p: &Point3) -> f64 {
        let q = Vector3::from(*p) - Vector3::from(self.point_mm);
        let d = Vector3::from(self.direction);
        (q - d * q.dot(&d)).norm()
    }
}

/// Fit a line to `points` (mm) by least squares on orthogonal distances.
///
/// Needs at least 2 distinct points. The residuals are the (unsigned) distances to the line.
///
/// Uncertainties: each point's deviation from the line has two components, along
/// `perp_axes[0]` and `perp_axes[1]`; each component is its own linear least-squares problem
/// with two parameters (offset and tilt), so `s_k^2 = sum(e_k^2) / (n - 2)` and
/// `s_k^2 (J^T J)^-1` is diagonal: `s_k^2 / n` and `s_k^2 / sigma_t^2`. Treating the
/// components separately (rather than pooling them) keeps the figures right for unequal
/// scatter — above all for 2-D data, which has none out of its plane.
///
/// # Errors
/// [`FitError::TooFewPoints`] (fewer than 2), [`FitError::NonFinite`], and
/// [`FitError::Degenerate`] for coincident points.
///
/// ```
/// use armcal::fit::line;
/// let pts = [[0.0, 1.0, 2.0], [10.0, 1.0, 2.0], [20.0, 1.0, 2.0]];
/// let f = line(&pts)?;
/// assert_eq!(f.point_mm, [10.0, 1.0, 2.0]);
/// assert!((f.direction[0] - 1.0).abs() < 1e-15);
/// assert!((f.distance_mm(&[5.0, 1.0, 5.0]) - 3.0).abs() < 1e-12);
/// assert!(f.stats.form_mm < 1e-12);
/// # Ok::<(), armcal::fit::FitError>(())
/// ```
pub fn line(points: &[Point3]) -> Result<LineFit, FitError> {
    check_points(points, 2)?;
    let sp = Spread::new(points)?;
    sp.check_not_coincident(points)?;
    let n = points.len();
    let d = canonical_sign(sp.axes[0]);
    let v1 = canonical_sign(sp.axes[1]);
    let v2 = d.cross(&v1);
    let mut sum_e2 = [0.0; 2];
    let distances: Vec<f64> = sp
        .centred
        .iter()
        .map(|q| {
            let (e1, e2) = (q.dot(&v1), q.dot(&v2));
            sum_e2[0] += e1 * e1;
            sum_e2[1] += e2 * e2;
            e1.hypot(e2)
        })
        .collect();
    let (std_offset_mm, std_tilt_rad) = if n > 2 {
        let s = sum_e2.map(|ss| (ss / (n - 2) as f64).sqrt());
        (
            Some(s.map(|sk| sk / (n as f64).sqrt())),
            Some(s.map(|sk| sk / sp.sigma[0])),
        )
    } else {
        (None, None)
    };
    Ok(LineFit {
        point_mm: arr(&sp.centroid),
        direction: arr(&d),
        perp_axes: [arr(&v1), arr(&v2)],
        stats: FitStats::unsigned(distances),
        std_offset_mm,
        std_tilt_rad,
    })
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::*;
    use rand::Rng;

    #[test]
    fn exact_line_random_motions() {
        let mut rng = rng(2);
        for _ in 0..50 {
            let (rot, t) = random_motion(&mut rng);
            let pts: Vec<Point3> = (0..15)
                .map(|_| apply(&rot, &t, Vector3::x() * rng.random_range(-300.0..300.0)))
                .collect();
            let f = line(&pts).unwrap();
            assert!(axis_angle(&f.direction, &arr(&(rot * Vector3::x()))) < 1e-13);
            assert!(f.distance_mm(&arr(&t)) < 1e-10);
            assert!(f.stats.rms_mm < 1e-10);
            let d = Vector3::from(f.direction);
            let (a, b) = (Vector3::from(f.perp_axes[0]), Vector3::from(f.perp_axes[1]));
            assert!((d.cross(&a) - b).norm() < 1e-14);
            assert!(d.dot(&a).abs() < 1e-14);
        }
    }

    #[test]
    fn residuals_are_distances() {
        let pts = [
            [0.0, 1.0, 0.0],
            [10.0, -1.0, 0.0],
            [20.0, 0.0, 2.0],
            [30.0, 0.0, -2.0],
        ];
        let f = line(&pts).unwrap();
        assert!(f.stats.residuals_mm.iter().all(|&r| r >= 0.0));
        for (p, r) in pts.iter().zip(&f.stats.residuals_mm) {
            assert!((f.distance_mm(p) - r).abs() < 1e-12);
        }
        let max = f.stats.residuals_mm.iter().cloned().fold(0.0, f64::max);
        assert_eq!(f.stats.form_mm, 2.0 * max);
    }

    #[test]
    fn two_points_and_planar_data() {
        let f = line(&[[1.0, 2.0, 3.0], [4.0, 6.0, 3.0]]).unwrap();
        assert!(f.std_offset_mm.is_none() && f.std_tilt_rad.is_none());
        assert!(axis_angle(&f.direction, &[0.6, 0.8, 0.0]) < 1e-15);
        // 2-D data: no scatter out of the plane z = 3
        let g = line(&[
            [0.0, 0.0, 3.0],
            [1.0, 0.1, 3.0],
            [2.0, -0.1, 3.0],
            [3.0, 0.0, 3.0],
        ])
        .unwrap();
        let so = g.std_offset_mm.unwrap();
        assert!(so[0] > 0.0 && so[1] < 1e-15, "{so:?}");
        assert!(axis_angle(&g.perp_axes[1], &[0.0, 0.0, 1.0]) < 1e-12);
    }

    #[test]
    fn degenerate_inputs() {
        match line(&[[5.0, 5.0, 5.0]; 4]) {
            Err(FitError::Degenerate { what, .. }) => assert!(what.contains("coincident")),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            line(&[[1.0; 3]]),
            Err(FitError::TooFewPoints { needed: 2, got: 1 })
        );
        assert_eq!(line(&[]), Err(FitError::TooFewPoints { needed: 2, got: 0 }));
        assert_eq!(
            line(&[[0.0; 3], [1.0, 0.0, f64::NAN]]),
            Err(FitError::NonFinite { index: 1 })
        );
    }

    /// Monte Carlo over 400 noise realisations: reported standard uncertainties agree with
    /// the spread of the fitted offset and tilt to within 15 %.
    #[test]
    fn uncertainty_monte_carlo() {
        let mut rng = rng(11);
        let (rot, t) = random_motion(&mut rng);
        let xs: Vec<f64> = (0..30).map(|_| rng.random_range(-50.0..50.0)).collect();
        let (sy, sz) = (0.005, 0.001);
        let (ax, ay, az) = (rot * Vector3::x(), rot * Vector3::y(), rot * Vector3::z());
        let g_true = rot * (Vector3::x() * (xs.iter().sum::<f64>() / xs.len() as f64)) + t;
        let mut obs: [Vec<f64>; 4] = Default::default();
        let mut rep: [Vec<f64>; 4] = Default::default();
        for _ in 0..400 {
            let pts: Vec<Point3> = xs
                .iter()
                .map(|&x| {
                    let p = Vector3::new(x, sy * gauss(&mut rng), sz * gauss(&mut rng));
                    apply(&rot, &t, p)
                })
                .collect();
            let f = line(&pts).unwrap();
            let mut d = Vector3::from(f.direction);
            if d.dot(&ax) < 0.0 {
                d = -d;
            }
            let dg = Vector3::from(f.point_mm) - g_true;
            obs[0].push(dg.dot(&ay));
            obs[1].push(dg.dot(&az));
            obs[2].push(d.dot(&ay));
            obs[3].push(d.dot(&az));
            assert!(axis_angle(&f.perp_axes[0], &arr(&ay)) < 0.2);
            let (so, st) = (f.std_offset_mm.unwrap(), f.std_tilt_rad.unwrap());
            for (k, v) in [so[0], so[1], st[0], st[1]].into_iter().enumerate() {
                rep[k].push(v);
            }
        }
        for k in 0..4 {
            let ratio = rms(&rep[k]) / std(&obs[k]);
            assert!((0.85..1.15).contains(&ratio), "quantity {k}: ratio {ratio}");
        }
    }
}
