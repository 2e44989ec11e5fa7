//! Nonlinear least squares shared by the estimators: a Levenberg-Marquardt driver over
//! closures, and the statistics of a solution (covariance, condition number, rank).
//!
//! The minimisation itself is the `levenberg-marquardt` crate (a port of MINPACK's `lmder`,
//! with its trust region and column scaling); this module only adapts closures to its
//! trait and computes, from the Jacobian at the solution and by SVD,
//!
//! * the covariance `s^2 (J^T J)^-1` with `s^2 = |r|^2 / (m - n)`,
//! * the condition number of the column-equilibrated Jacobian (each column scaled to unit
//!   norm, so mm and rad columns are comparable), and
//! * the least-determined direction when that condition number is too large.

use crate::conventions::{tol, Real};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn};

/// A residual function with its Jacobian: `f(x) -> (r, J)`, or `None` when `x` is invalid.
pub trait Model {
    /// Residuals (length m) and Jacobian (m x n) at `x`.
    fn eval(&self, x: &DVector<Real>) -> Option<(DVector<Real>, DMatrix<Real>)>;
}

struct Adapter<'a, M: Model> {
    model: &'a M,
    x: DVector<Real>,
    cache: Option<(DVector<Real>, DMatrix<Real>)>,
}

impl<M: Model> LeastSquaresProblem<Real, Dyn, Dyn> for Adapter<'_, M> {
    type ResidualStorage = Owned<Real, Dyn>;
    type JacobianStorage = Owned<Real, Dyn, Dyn>;
    type ParameterStorage = Owned<Real, Dyn>;
    fn set_params(&mut self, x: &DVector<Real>) {
        self.x.copy_from(x);
        self.cache = self.model.eval(x);
    }
    fn params(&self) -> DVector<Real> {
        self.x.clone()
    }
    fn residuals(&self) -> Option<DVector<Real>> {
        self.cache.as_ref().map(|c| c.0.clone())
    }
    fn jacobian(&self) -> Option<DMatrix<Real>> {
        self.cache.as_ref().map(|c| c.1.clone())
    }
}

/// The result of a minimisation.
#[derive(Debug, Clone)]
pub struct Solution {
    /// The parameters at the end.
    pub x: DVector<Real>,
    /// Residuals at `x`.
    pub residuals: DVector<Real>,
    /// Jacobian at `x`.
    pub jacobian: DMatrix<Real>,
    /// Residual evaluations used.
    pub evaluations: usize,
    /// Whether the solver reported success.
    pub converged: bool,
    /// The solver's reason for stopping, for messages.
    pub reason: String,
}

/// Minimise `|r(x)|^2` from `x0` by Levenberg-Marquardt. Returns `None` if the model cannot be
/// evaluated at `x0`.
pub fn minimize<M: Model>(model: &M, x0: DVector<Real>) -> Option<Solution> {
    let cache = model.eval(&x0);
    cache.as_ref()?;
    let problem = Adapter {
        model,
        x: x0,
        cache,
    };
    let (p, report) = LevenbergMarquardt::new()
        .with_patience(200)
        .minimize(problem);
    let (residuals, jacobian) = model.eval(&p.x)?;
    Some(Solution {
        x: p.x,
        residuals,
        jacobian,
        evaluations: report.number_of_evaluations,
        converged: report.termination.was_successful(),
        reason: format!("{:?}", report.termination),
    })
}

/// Statistics of a least-squares solution.
#[derive(Debug, Clone)]
pub struct Statistics {
    /// Observations m.
    pub m: usize,
    /// Unknowns n.
    pub n: usize,
    /// `sqrt(|r|^2 / m)`, in the residuals' unit.
    pub rms: Real,
    /// `s = sqrt(|r|^2 / (m - n))` (0 when m = n).
    pub sigma: Real,
    /// `s^2 (J^T J)^-1` (pseudo-inverse when rank deficient), n x n.
    pub covariance: DMatrix<Real>,
    /// Condition number of the column-equilibrated Jacobian (`inf` when singular).
    pub condition_number: Real,
    /// Numerical rank (singular values above `tol::RANK_REL * sigma_max`).
    pub rank: usize,
    /// The right singular vector of the smallest singular value, in equilibrated units: the
    /// combination of unknowns the data determine worst.
    pub weakest_direction: DVector<Real>,
}

impl Statistics {
    /// Standard uncertainty of unknown `i`.
    pub fn std(&self, i: usize) -> Real {
        self.covariance[(i, i)].max(0.0).sqrt()
    }
    /// Correlation coefficient of unknowns `i` and `j`.
    pub fn correlation(&self, i: usize, j: usize) -> Real {
        let d = self.std(i) * self.std(j);
        if d > 0.0 {
            self.covariance[(i, j)] / d
        } else {
            0.0
        }
    }
}

/// Compute the statistics of a solution from its residuals and Jacobian.
pub fn statistics(residuals: &DVector<Real>, jacobian: &DMatrix<Real>) -> Statistics {
    let m = jacobian.nrows();
    let n = jacobian.ncols();
    let ss = residuals.norm_squared();
    let rms = (ss / m.max(1) as Real).sqrt();
    let sigma = if m > n {
        (ss / (m - n) as Real).sqrt()
    } else {
        0.0
    };
    // equilibrate columns
    let scale: Vec<Real> = (0..n)
        .map(|j| {
            let c = jacobian.column(j).norm();
            if c > 0.0 {
                1.0 / c
            } else {
                1.0
            }
        })
        .collect();
    let mut js = jacobian.clone();
    for (j, s) in scale.iter().enumerate() {
        js.column_mut(j).scale_mut(*s);
    }
    let svd = js.svd(false, true);
    let sv = &svd.singular_values;
    let smax = sv.iter().cloned().fold(0.0, Real::max);
    let (imin, smin) =
        sv.iter().cloned().enumerate().fold(
            (0, Real::INFINITY),
            |a, (i, s)| if s < a.1 { (i, s) } else { a },
        );
    let rank = sv.iter().filter(|s| **s > tol::RANK_REL * smax).count();
    let condition_number = if smin > 0.0 {
        smax / smin
    } else {
        Real::INFINITY
    };
    let mut cov = DMatrix::zeros(n, n);
    let mut weakest = DVector::zeros(n);
    if let Some(vt) = &svd.v_t {
        for (k, s) in sv.iter().enumerate() {
            if *s > tol::RANK_REL * smax {
                let v = vt.row(k).transpose();
                cov += &v * v.transpose() / (s * s);
            }
        }
        if n > 0 {
            weakest = vt.row(imin).transpose();
        }
    }
    // back to the unknowns' own units: C = S Cs S
    for i in 0..n {
        for j in 0..n {
            cov[(i, j)] *= scale[i] * scale[j] * sigma * sigma;
        }
    }
    Statistics {
        m,
        n,
        rms,
        sigma,
        covariance: cov,
        condition_number,
        rank,
        weakest_direction: weakest,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Straight-line fit y = a + b x: LM reaches the closed-form solution and the covariance
    /// equals the textbook s^2 (X^T X)^-1.
    struct Line {
        x: Vec<Real>,
        y: Vec<Real>,
    }
    impl Model for Line {
        fn eval(&self, p: &DVector<Real>) -> Option<(DVector<Real>, DMatrix<Real>)> {
            let m = self.x.len();
            let r = DVector::from_iterator(
                m,
                self.x.iter().zip(&self.y).map(|(x, y)| p[0] + p[1] * x - y),
            );
            let mut j = DMatrix::zeros(m, 2);
            for (i, x) in self.x.iter().enumerate() {
                j[(i, 0)] = 1.0;
                j[(i, 1)] = *x;
            }
            Some((r, j))
        }
    }

    #[test]
    fn line_fit_matches_closed_form() {
        let x: Vec<Real> = (0..10).map(|i| i as Real).collect();
        let noise = [0.1, -0.2, 0.05, 0.0, 0.3, -0.1, -0.05, 0.2, -0.3, 0.1];
        let y: Vec<Real> = x
            .iter()
            .zip(noise)
            .map(|(x, e)| 2.0 + 0.5 * x + e)
            .collect();
        let model = Line {
            x: x.clone(),
            y: y.clone(),
        };
        let s = minimize(&model, DVector::from_vec(vec![0.0, 0.0])).unwrap();
        assert!(s.converged);
        // closed form
        let n = x.len() as Real;
        let (sx, sy) = (x.iter().sum::<Real>(), y.iter().sum::<Real>());
        let sxx: Real = x.iter().map(|v| v * v).sum();
        let sxy: Real = x.iter().zip(&y).map(|(a, b)| a * b).sum();
        let b = (n * sxy - sx * sy) / (n * sxx - sx * sx);
        let a = (sy - b * sx) / n;
        assert!((s.x[0] - a).abs() < 1e-10 && (s.x[1] - b).abs() < 1e-10);
        let st = statistics(&s.residuals, &s.jacobian);
        let s2 = s.residuals.norm_squared() / (n - 2.0);
        let det = n * sxx - sx * sx;
        assert!((st.covariance[(1, 1)] - s2 * n / det).abs() < 1e-12);
        assert!((st.covariance[(0, 0)] - s2 * sxx / det).abs() < 1e-12);
        assert_eq!(st.rank, 2);
    }

    #[test]
    fn rank_deficiency_is_detected() {
        // two identical columns
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 1.0, 2.0, 2.0, 3.0, 3.0]);
        let r = DVector::from_vec(vec![0.1, -0.1, 0.0]);
        let st = statistics(&r, &j);
        assert_eq!(st.rank, 1);
        assert!(st.condition_number > 1e12);
        // the weakest direction is the difference of the two unknowns
        let w = &st.weakest_direction;
        assert!((w[0] + w[1]).abs() < 1e-8);
    }
}
