//! The identification's solver: Levenberg-Marquardt on the normal equations with column
//! scaling, and the triangular factor of a tall Jacobian for the statistics.
//!
//! The problem is tall and narrow (tens of thousands of residuals, about fifty unknowns), so
//! each step solves the n x n system `(A + lambda I) dy = -g` with `A = S J^T J S`,
//! `g = S J^T r` (`S` the inverse column norms: mm and rad columns become comparable) by
//! Cholesky, instead of factoring the whole Jacobian as MINPACK's `lmder` does. The damping
//! follows Nielsen's rule. Squaring the condition number is harmless here: the unknowns the
//! data cannot resolve are held before solving ([`super::observe`]), so the scaled condition
//! number stays below about 1e4, and every step is evaluated on the true residuals, so the
//! solution is as accurate as the residuals themselves.
//!
//! [`r_factor`] computes the triangular factor of a Jacobian block by block (TSQR: each block
//! of rows is stacked under the current factor and re-factored by Householder QR), which is
//! accurate where `J^T J` is not: the identifiability decision and the singular values come
//! from it.

use crate::conventions::Real;
use nalgebra::{DMatrix, DVector};

/// Options of the solver.
#[derive(Debug, Clone, Copy)]
pub struct LmOptions {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Stop when the scaled step is below this, relative to the scaled unknowns.
    pub step_tol: Real,
    /// Stop when the relative decrease of the cost in an accepted step is below this.
    pub cost_tol: Real,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 200,
            step_tol: 1e-11,
            cost_tol: 1e-13,
        }
    }
}

/// The end of a minimisation.
#[derive(Debug, Clone)]
pub struct LmResult {
    /// The unknowns.
    pub x: DVector<Real>,
    /// Residuals at `x`.
    pub residuals: DVector<Real>,
    /// Jacobian at `x`.
    pub jacobian: DMatrix<Real>,
    /// Iterations (accepted or not).
    pub iterations: usize,
    /// Evaluations of the model.
    pub evaluations: usize,
    /// Whether a convergence criterion was met.
    pub converged: bool,
    /// Why it stopped.
    pub reason: String,
}

/// Minimise `|r(x)|^2`; `eval` gives residuals and Jacobian, `residuals` the residuals alone
/// (what a trial step needs; the Jacobian is evaluated only where a step is accepted). Either
/// returns `None` where the model cannot be evaluated (the step is then rejected). Returns
/// `None` if it cannot be evaluated at `x0` (or, after a step, no longer at the current
/// point, which a deterministic model never does).
pub fn levenberg_marquardt(
    eval: impl Fn(&DVector<Real>) -> Option<(DVector<Real>, DMatrix<Real>)>,
    residuals: impl Fn(&DVector<Real>) -> Option<DVector<Real>>,
    x0: DVector<Real>,
    opts: &LmOptions,
) -> Option<LmResult> {
    let n = x0.len();
    let (mut r, mut j) = eval(&x0)?;
    let mut evaluations = 1;
    let mut x = x0;
    let mut cost = r.norm_squared();
    // column scales: the largest column norm seen (MINPACK's rule), so scaling never shrinks
    let mut scale: Vec<Real> = (0..n).map(|k| j.column(k).norm()).collect();
    for s in scale.iter_mut() {
        if *s == 0.0 {
            *s = 1.0;
        }
    }
    // the scaled normal matrix has a unit diagonal: a small damping first (the problems are
    // mildly nonlinear and start near the answer); it grows as soon as a step fails
    let mut lambda = 1e-6;
    let mut nu = 2.0;
    let mut reason = "the iteration limit was reached".to_string();
    let mut converged = false;
    let mut iterations = 0;
    if n == 0 {
        return Some(LmResult {
            x,
            residuals: r,
            jacobian: j,
            iterations: 0,
            evaluations,
            converged: true,
            reason: "nothing to solve".into(),
        });
    }
    let tiny_cost = 1e-30 * r.len().max(1) as Real;
    while iterations < opts.max_iterations {
        iterations += 1;
        if cost <= tiny_cost {
            converged = true;
            reason = "the residuals vanished (noise-free data)".into();
            break;
        }
        for (k, s) in scale.iter_mut().enumerate() {
            let c = j.column(k).norm();
            if c > *s {
                *s = c;
            }
        }
        let mut a = normal_matrix(&j);
        let mut g = j.tr_mul(&r);
        for i in 0..n {
            g[i] /= scale[i];
            for k in 0..n {
                a[(i, k)] /= scale[i] * scale[k];
            }
        }
        if g.amax() <= 1e-300 {
            converged = true;
            reason = "the gradient vanished".into();
            break;
        }
        let mut accepted = false;
        // inner loop: raise the damping until a step lowers the cost
        for _ in 0..60 {
            let mut m = a.clone();
            for k in 0..n {
                m[(k, k)] += lambda;
            }
            let Some(ch) = m.cholesky() else {
                lambda *= nu;
                nu *= 2.0;
                continue;
            };
            let dy = -ch.solve(&g);
            let dx = DVector::from_iterator(n, (0..n).map(|k| dy[k] / scale[k]));
            let y_norm = (0..n)
                .map(|k| (x[k] * scale[k]).powi(2))
                .sum::<Real>()
                .sqrt();
            let x_new = &x + &dx;
            let trial = residuals(&x_new);
            evaluations += 1;
            let Some(r_new) = trial else {
                lambda *= nu;
                nu *= 2.0;
                continue;
            };
            let cost_new = r_new.norm_squared();
            // predicted decrease of the linear model: dy^T (lambda dy - g)
            let predicted = dy.dot(&(dy.scale(lambda) - &g));
            if cost_new < cost {
                // the step is taken: free the old Jacobian before the new one is built, so
                // that a large problem holds one, not two
                drop(std::mem::replace(&mut j, DMatrix::zeros(0, 0)));
                let Some((r_new, j_new)) = eval(&x_new) else {
                    // rare: the new point cannot be differentiated; stay, rebuild the old one
                    let (_, j_old) = eval(&x)?;
                    j = j_old;
                    lambda *= nu;
                    nu *= 2.0;
                    continue;
                };
                let rho = if predicted > 0.0 {
                    (cost - cost_new) / predicted
                } else {
                    1.0
                };
                lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 10.0);
                lambda = lambda.max(1e-15);
                nu = 2.0;
                let rel = (cost - cost_new) / cost;
                let small_step = dy.norm() <= opts.step_tol * (y_norm + opts.step_tol);
                x = x_new;
                r = r_new;
                j = j_new;
                cost = cost_new;
                accepted = true;
                if small_step {
                    converged = true;
                    reason = "the step became negligible".into();
                } else if rel <= opts.cost_tol {
                    converged = true;
                    reason = "the cost stopped decreasing".into();
                }
                break;
            }
            // a rejected step that is already negligible: we are at the minimum
            if dy.norm() <= opts.step_tol * (y_norm + opts.step_tol)
                || (cost - cost_new).abs() <= 4.0 * Real::EPSILON * cost
            {
                converged = true;
                reason = "no step lowers the cost any further (at the minimum)".into();
                break;
            }
            lambda *= nu;
            nu *= 2.0;
        }
        if converged {
            break;
        }
        if !accepted {
            reason = "no step lowers the cost (the damping grew without bound)".into();
            break;
        }
    }
    Some(LmResult {
        x,
        residuals: r,
        jacobian: j,
        iterations,
        evaluations,
        converged,
        reason,
    })
}

/// `J^T J`, block of rows by block of rows, each block multiplied by the cache-blocked matrix
/// product (a tall Jacobian does not fit in the cache; a column-by-column product would read
/// it once per pair of columns).
pub fn normal_matrix(j: &DMatrix<Real>) -> DMatrix<Real> {
    const BLOCK: usize = 512;
    let (m, n) = j.shape();
    let mut a = DMatrix::<Real>::zeros(n, n);
    let mut start = 0;
    while start < m {
        let rows = BLOCK.min(m - start);
        let blk = j.rows(start, rows);
        let bt = blk.transpose();
        a.gemm(1.0, &bt, &blk, 1.0);
        start += rows;
    }
    a
}

/// The upper-triangular factor `R` (n x n) of `J = Q R`, computed block by block so that only
/// a block of rows is in the cache at once. `R^T R = J^T J` without forming `J^T J`.
pub fn r_factor(j: &DMatrix<Real>) -> DMatrix<Real> {
    const BLOCK: usize = 256;
    let (m, n) = j.shape();
    let mut r = DMatrix::<Real>::zeros(0, n);
    let mut start = 0;
    while start < m {
        let rows = BLOCK.min(m - start);
        let mut stacked = DMatrix::<Real>::zeros(r.nrows() + rows, n);
        stacked.rows_mut(0, r.nrows()).copy_from(&r);
        stacked
            .rows_mut(r.nrows(), rows)
            .copy_from(&j.rows(start, rows));
        let qr = stacked.qr();
        r = qr.r();
        start += rows;
    }
    if r.nrows() < n {
        let mut full = DMatrix::zeros(n, n);
        full.rows_mut(0, r.nrows()).copy_from(&r);
        r = full;
    }
    r
}

/// An upper-triangular `R` with `R^T R = A` for a symmetric positive semi-definite `A` (the
/// normal matrix `J^T J`), by Cholesky in column order: a column whose pivot falls below
/// `1e-14` of its diagonal (a dependency, to the precision `J^T J` carries) gets a zero row.
/// Its columns have the lengths and angles of the Jacobian's to about 1e-8, which is enough
/// for a first choice of unknowns ([`super::observe::IDENT_TOL`] is 1e-6); the final choice
/// uses [`r_factor`].
pub fn r_from_normal(a: &DMatrix<Real>) -> DMatrix<Real> {
    let n = a.ncols();
    let mut r = DMatrix::<Real>::zeros(n, n);
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= r[(k, j)] * r[(k, j)];
        }
        if d.is_nan() || d <= 1e-14 * a[(j, j)] || d <= 0.0 {
            continue;
        }
        let rjj = d.sqrt();
        r[(j, j)] = rjj;
        for i in j + 1..n {
            let mut v = a[(j, i)];
            for k in 0..j {
                v -= r[(k, j)] * r[(k, i)];
            }
            r[(j, i)] = v / rjj;
        }
    }
    r
}

/// The singular values (largest first) and right singular vectors (columns of `v`) of a
/// square matrix.
pub fn svd_square(r: &DMatrix<Real>) -> (Vec<Real>, DMatrix<Real>) {
    let n = r.ncols();
    let svd = r.clone().svd(false, true);
    let mut idx: Vec<usize> = (0..svd.singular_values.len()).collect();
    idx.sort_by(|a, b| svd.singular_values[*b].total_cmp(&svd.singular_values[*a]));
    let vt = svd.v_t.unwrap_or_else(|| DMatrix::identity(n, n));
    let mut v = DMatrix::zeros(n, idx.len());
    let mut s = Vec::with_capacity(idx.len());
    for (c, i) in idx.iter().enumerate() {
        s.push(svd.singular_values[*i]);
        v.set_column(c, &vt.row(*i).transpose());
    }
    (s, v)
}

/// Column norms of a matrix (1 for a zero column, so dividing by them is safe).
pub fn column_norms(j: &DMatrix<Real>) -> Vec<Real> {
    (0..j.ncols())
        .map(|k| {
            let c = j.column(k).norm();
            if c > 0.0 {
                c
            } else {
                1.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as least squares, r = (10 (y - x^2), 1 - x): the minimum (1, 1) from the
    /// classic start (-1.2, 1), a poor start for Gauss-Newton.
    #[test]
    fn rosenbrock_from_a_poor_start() {
        let eval = |x: &DVector<Real>| {
            let r = DVector::from_vec(vec![10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]]);
            let j = DMatrix::from_row_slice(2, 2, &[-20.0 * x[0], 10.0, -1.0, 0.0]);
            Some((r, j))
        };
        let s = levenberg_marquardt(
            eval,
            |x| eval(x).map(|e| e.0),
            DVector::from_vec(vec![-1.2, 1.0]),
            &LmOptions::default(),
        )
        .unwrap();
        assert!(s.converged, "{}", s.reason);
        assert!(
            (s.x[0] - 1.0).abs() < 1e-10 && (s.x[1] - 1.0).abs() < 1e-10,
            "{}",
            s.x
        );
    }

    /// The normal-matrix factor equals the QR factor up to signs of its rows, and gives a zero
    /// row for a dependent column.
    #[test]
    fn r_from_normal_matches_qr_and_skips_dependencies() {
        let m = 50;
        let mut j = DMatrix::from_fn(m, 4, |i, k| {
            ((i * 3 + k * 7) % 11) as Real - 5.0 + (k * k) as Real
        });
        let dep = j.column(0) * 2.0 - j.column(1);
        j.set_column(2, &dep);
        let r = r_from_normal(&normal_matrix(&j));
        assert_eq!(r.row(2).iter().filter(|v| **v != 0.0).count(), 0);
        let a = j.tr_mul(&j);
        assert!((r.tr_mul(&r) - a).norm() / j.norm_squared() < 1e-12);
    }

    /// TSQR gives the same R^T R as the product, across block boundaries.
    #[test]
    fn r_factor_matches_normal_matrix() {
        let m = 700;
        let j = DMatrix::from_fn(m, 5, |i, k| {
            ((i * 7 + k * 13) % 17) as Real - 8.0 + k as Real
        });
        let r = r_factor(&j);
        let a = j.tr_mul(&j);
        let b = r.tr_mul(&r);
        assert!((a - b).norm() / j.norm_squared() < 1e-14);
        for i in 0..5 {
            for k in 0..i {
                assert_eq!(r[(i, k)], 0.0);
            }
        }
    }
}
