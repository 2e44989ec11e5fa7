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
//!
//! The identification never holds its Jacobian (8 bytes x residuals x unknowns): the model
//! hands its rows over in blocks ([`super::model::Problem::normal_equations`],
//! [`super::model::Problem::r_factor`]), and [`NormalAccumulator`] sums `J^T J` and `J^T r`
//! over them while [`RowQr`] folds them into `R` by Householder reflections of the stacked
//! `[R; B]` (backward stable like any Householder QR: the triangular factor is as accurate as
//! the dense one's, without squaring the condition number). The solver works on the normal
//! equations alone ([`levenberg_marquardt_normal`]); [`levenberg_marquardt`] is the same
//! iteration on a dense Jacobian.

use crate::conventions::Real;
use nalgebra::{DMatrix, DVector};

/// Options of the solver.
#[derive(Debug, Clone, Copy)]
pub struct LmOptions {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Stop when the scaled step is below this, relative to the scaled unknowns.
    pub step_tol: Real,
    /// Stop when the relative decrease of the cost in an accepted step, or the decrease the
    /// linear model predicted for it, is below this.
    pub cost_tol: Real,
    /// A statistical tolerance: stop when the Gauss-Newton step from the current point moves
    /// the unknowns by less than this many standard deviations (the residuals' own, `cost /
    /// dof` per row), i.e. when it promises a decrease below `step_sigma^2 * cost / dof`.
    /// Applied only while the residuals are at least as large as their weights say (`cost /
    /// dof >= 1/2`); with smaller ones (noise-free data, an overstated noise) the cost is the
    /// error still to remove, or a prior's share, and only `cost_tol` counts. `None`: only
    /// the numerical tolerances above.
    pub step_sigma: Option<Real>,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 200,
            step_tol: 1e-11,
            cost_tol: 1e-13,
            step_sigma: None,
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

/// The normal equations of a Jacobian `J` and residuals `r` at a point: `J^T J`, `J^T r` and
/// the column norms of `J` (what the solver needs of them; the Jacobian itself need not be
/// held).
#[derive(Debug, Clone)]
pub struct NormalEquations {
    /// `J^T J`, n x n.
    pub a: DMatrix<Real>,
    /// `J^T r`, n.
    pub g: DVector<Real>,
    /// `|J_k|` for every column k.
    pub col_norms: Vec<Real>,
    /// Where the rows fall in groups (data kinds, lengths) and more than one is present: each
    /// group's index with its own `J_g^T J_g` and `J_g^T r_g` (they add up to `a` and `g`);
    /// else empty.
    pub groups: Vec<(usize, DMatrix<Real>, DVector<Real>)>,
}

impl NormalEquations {
    /// The normal equations of a dense Jacobian (the arithmetic of the dense solver:
    /// [`normal_matrix`], `J^T r` and nalgebra's column norms).
    pub fn from_dense(j: &DMatrix<Real>, r: &DVector<Real>) -> Self {
        NormalEquations {
            a: normal_matrix(j),
            g: j.tr_mul(r),
            col_norms: (0..j.ncols()).map(|k| j.column(k).norm()).collect(),
            groups: Vec::new(),
        }
    }
}

impl NormalEquations {
    /// The normal equations of the columns `idx` of the same Jacobian (its rows and columns
    /// `idx` of `J^T J`, entries `idx` of `J^T r`).
    pub fn select(&self, idx: &[usize]) -> Self {
        NormalEquations {
            a: DMatrix::from_fn(idx.len(), idx.len(), |i, k| self.a[(idx[i], idx[k])]),
            g: DVector::from_iterator(idx.len(), idx.iter().map(|i| self.g[*i])),
            col_norms: idx.iter().map(|i| self.col_norms[*i]).collect(),
            groups: self
                .groups
                .iter()
                .map(|(g, m, v)| {
                    (
                        *g,
                        DMatrix::from_fn(idx.len(), idx.len(), |i, k| m[(idx[i], idx[k])]),
                        DVector::from_iterator(idx.len(), idx.iter().map(|i| v[*i])),
                    )
                })
                .collect(),
        }
    }
}

/// The end of a minimisation on normal equations ([`levenberg_marquardt_normal`]).
#[derive(Debug, Clone)]
pub struct LmNormalResult {
    /// The unknowns.
    pub x: DVector<Real>,
    /// Residuals at `x`.
    pub residuals: DVector<Real>,
    /// Iterations (accepted or not).
    pub iterations: usize,
    /// Evaluations of the model.
    pub evaluations: usize,
    /// Whether a convergence criterion was met.
    pub converged: bool,
    /// Why it stopped.
    pub reason: String,
    /// The normal equations at `x`, when they were evaluated there (the usual end: the
    /// Gauss-Newton step from `x` promised nothing worth taking), or carried over a last step
    /// that was negligible before it was tried (see [`LmNormalResult::normal_carried`]);
    /// `None` when the last step was taken without them.
    pub normal_at_x: Option<NormalEquations>,
    /// Whether `normal_at_x` is the previous point's, carried over the last step: a step the
    /// linear model promised less than the cost tolerance for (in identification, less than
    /// `step_sigma` standard deviations in any direction) is tried with the residuals alone,
    /// and the normal equations it would end with are the previous point's with the gradient
    /// moved along the step (`g + A dx`, exact for a linear model). The normal matrix then
    /// differs from the one at `x` by the change of the Jacobian over that step, a relative
    /// change of the order of the step over the model's curvature radius (micrometres over
    /// metres, ~1e-6): far below any figure the covariance gives.
    pub normal_carried: bool,
}

/// The relative decrease below which the step just taken is in Gauss-Newton's quadratic
/// tail: the next point is likely the last, and [`levenberg_marquardt_normal_from`] tells
/// `eval` so (a caller that needs more there, such as every candidate's normal equations at
/// the solution, computes them in the same pass over the rows).
pub const NEAR_END_REL: Real = 1e-4;

/// The ratio of actual to predicted decrease above which the step just taken shows the
/// linear model right: the next trial is then evaluated with its normal equations (one pass
/// over the rows instead of two when it is taken, a wasted pass when it is not). The first
/// trial is evaluated so too (identification starts near the answer, where the first
/// Gauss-Newton step is taken); a trial that fails ends the trust until a step earns it.
pub const TRUSTED_RATIO: Real = 0.5;

/// Minimise `|r(x)|^2`; `eval` gives residuals and Jacobian, `residuals` the residuals alone
/// (what a trial step needs; the Jacobian is evaluated only where a step is accepted). Either
/// returns `None` where the model cannot be evaluated (the step is then rejected). Returns
/// `None` if it cannot be evaluated at `x0` (or, after a step, no longer at the current
/// point, which a deterministic model never does).
///
/// This is [`levenberg_marquardt_normal`] on the normal equations of the dense Jacobian, with
/// the Jacobian evaluated once more at the end for [`LmResult::jacobian`].
pub fn levenberg_marquardt(
    eval: impl Fn(&DVector<Real>) -> Option<(DVector<Real>, DMatrix<Real>)>,
    residuals: impl Fn(&DVector<Real>) -> Option<DVector<Real>>,
    x0: DVector<Real>,
    opts: &LmOptions,
) -> Option<LmResult> {
    let s = levenberg_marquardt_normal(
        |x| {
            eval(x).map(|(r, j)| {
                let ne = NormalEquations::from_dense(&j, &r);
                (r, ne)
            })
        },
        residuals,
        x0,
        opts,
    )?;
    let (r, j) = eval(&s.x)?;
    Some(LmResult {
        x: s.x,
        residuals: r,
        jacobian: j,
        iterations: s.iterations,
        evaluations: s.evaluations,
        converged: s.converged,
        reason: s.reason,
    })
}

/// Minimise `|r(x)|^2` with the normal equations `J^T J`, `J^T r` that `eval` gives (with
/// the residuals); `residuals` gives the residuals alone, for trial steps. Neither needs to
/// hold the Jacobian. The normal equations are evaluated where a step is accepted and the
/// iteration goes on (not at the last point, where nothing uses them). Returns `None` if the
/// model cannot be evaluated at `x0` (or, after a step, no longer at the current point,
/// which a deterministic model never does).
pub fn levenberg_marquardt_normal(
    eval: impl Fn(&DVector<Real>) -> Option<(DVector<Real>, NormalEquations)>,
    residuals: impl Fn(&DVector<Real>) -> Option<DVector<Real>>,
    x0: DVector<Real>,
    opts: &LmOptions,
) -> Option<LmNormalResult> {
    levenberg_marquardt_normal_from(|x, _| eval(x), residuals, x0, None, opts)
}

/// [`levenberg_marquardt_normal`] with, optionally, the residuals and normal equations at
/// `x0` already at hand (what `eval(x0)` would give), so that they are not evaluated again.
///
/// `eval(x, near_end)` is told whether the step that led to `x` decreased the cost by less
/// than [`NEAR_END_REL`] of it (the point is then likely the last one evaluated).
///
/// The iteration ends, among other tests, when the Gauss-Newton step from the current point
/// (the undamped step of its normal equations) promises a decrease of at most
/// `cost_tol` of the cost: nothing is then worth a trial (whose actual change would be
/// round-off), and the point ends with its normal equations at hand
/// ([`LmNormalResult::normal_at_x`]).
pub fn levenberg_marquardt_normal_from(
    eval: impl Fn(&DVector<Real>, bool) -> Option<(DVector<Real>, NormalEquations)>,
    residuals: impl Fn(&DVector<Real>) -> Option<DVector<Real>>,
    x0: DVector<Real>,
    at_x0: Option<(DVector<Real>, NormalEquations)>,
    opts: &LmOptions,
) -> Option<LmNormalResult> {
    let n = x0.len();
    let (mut r, mut ne) = match at_x0 {
        Some(e) => e,
        None => eval(&x0, false)?,
    };
    // whether `ne` is at `x`
    let mut ne_at_x = true;
    // whether `ne` was carried over the last (negligible) step
    let mut carried = false;
    // whether the next trial comes with its normal equations (see `TRUSTED_RATIO`)
    let mut trusted = true;
    let mut evaluations = 1;
    let mut x = x0;
    let mut cost = r.norm_squared();
    // column scales: the largest column norm seen (MINPACK's rule), so scaling never shrinks
    let mut scale: Vec<Real> = ne.col_norms.clone();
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
        return Some(LmNormalResult {
            x,
            residuals: r,
            iterations: 0,
            evaluations,
            converged: true,
            reason: "nothing to solve".into(),
            normal_at_x: Some(ne),
            normal_carried: false,
        });
    }
    let tiny_cost = 1e-30 * r.len().max(1) as Real;
    // the decrease (relative to the cost) below which a step is not worth taking: the
    // statistical tolerance where the residuals are as large as their weights say (cost / dof
    // at least 1/2) or larger, the numerical one where they are smaller (noise-free data, or a
    // noise overstated: the cost is then the error still to remove, or a prior's share)
    let dof = r.len().saturating_sub(n).max(1) as Real;
    let negligible_rel = |cost: Real| match opts.step_sigma {
        Some(k) if cost / dof >= 0.5 => opts.cost_tol.max(k * k / dof),
        _ => opts.cost_tol,
    };
    while iterations < opts.max_iterations {
        iterations += 1;
        if cost <= tiny_cost {
            converged = true;
            reason = "the residuals vanished (noise-free data)".into();
            break;
        }
        for (s, c) in scale.iter_mut().zip(&ne.col_norms) {
            if *c > *s {
                *s = *c;
            }
        }
        let mut a = ne.a.clone();
        let mut g = ne.g.clone();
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
        // the most any step can promise is the Gauss-Newton step's decrease, g^T A^-1 g:
        // below the cost tolerance, this point is the minimum (a trial would only measure
        // round-off)
        if let Some(ch) = a.clone().cholesky() {
            let promised = g.dot(&ch.solve(&g));
            if promised <= negligible_rel(cost) * cost {
                converged = true;
                reason = "the Gauss-Newton step promises less than the cost tolerance".into();
                break;
            }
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
            // predicted decrease of the linear model: dy^T (lambda dy - g)
            let predicted = dy.dot(&(dy.scale(lambda) - &g));
            let near_end = predicted <= NEAR_END_REL * cost;
            // a step that promises less than the cost tolerance is the last if it is taken:
            // nothing needs the normal equations at its end beyond what the ones here give
            // (see `LmNormalResult::normal_carried`), so it is tried with the residuals alone
            let negligible = ne_at_x && predicted <= negligible_rel(cost) * cost;
            // where the linear model has just proved right, the step is as good as taken:
            // the normal equations come with the trial's residuals in one pass (else the
            // residuals alone, and the normal equations only once the step is taken)
            let trial = if trusted && !negligible {
                eval(&x_new, near_end).map(|(r, ne)| (r, Some(ne)))
            } else {
                residuals(&x_new).map(|r| (r, None))
            };
            evaluations += 1;
            let Some((r_new, ne_trial)) = trial else {
                trusted = false;
                lambda *= nu;
                nu *= 2.0;
                continue;
            };
            let cost_new = r_new.norm_squared();
            if cost_new < cost {
                let rel = (cost - cost_new) / cost;
                let small_step = dy.norm() <= opts.step_tol * (y_norm + opts.step_tol);
                // the linear model promised no more than the cost tolerance: the next step,
                // from the normal equations here, would promise less still (Gauss-Newton
                // converges), so they are not worth a pass over the rows (MINPACK's test on
                // the predicted reduction; the actual one is round-off at this level)
                let flat = predicted <= negligible_rel(cost) * cost;
                let last = small_step || rel <= opts.cost_tol || flat;
                // the step is taken; the normal equations are needed at the new point only if
                // the iteration goes on
                let (r_new, ne_new) = if ne_trial.is_some() {
                    (r_new, ne_trial)
                } else if negligible {
                    carried = true;
                    (r_new, Some(carry_over(&ne, &dx)))
                } else if last {
                    (r_new, None)
                } else {
                    match eval(&x_new, near_end) {
                        Some((r_e, ne_e)) => (r_e, Some(ne_e)),
                        None => {
                            // rare: the new point cannot be differentiated; stay
                            lambda *= nu;
                            nu *= 2.0;
                            continue;
                        }
                    }
                };
                let rho = if predicted > 0.0 {
                    (cost - cost_new) / predicted
                } else {
                    1.0
                };
                trusted = rho > TRUSTED_RATIO;
                lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 10.0);
                lambda = lambda.max(1e-15);
                nu = 2.0;
                x = x_new;
                r = r_new;
                ne_at_x = ne_new.is_some();
                if let Some(ne_new) = ne_new {
                    ne = ne_new;
                }
                cost = cost_new;
                accepted = true;
                if small_step {
                    converged = true;
                    reason = "the step became negligible".into();
                } else if rel <= opts.cost_tol {
                    converged = true;
                    reason = "the cost stopped decreasing".into();
                } else if flat {
                    converged = true;
                    reason = "the predicted decrease fell below the cost tolerance".into();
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
            // the linear model was wrong here: trials go back to the residuals alone
            trusted = false;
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
    Some(LmNormalResult {
        x,
        residuals: r,
        iterations,
        evaluations,
        converged,
        reason,
        normal_at_x: ne_at_x.then_some(ne),
        normal_carried: carried && ne_at_x,
    })
}

/// The normal equations at `x` carried to `x + dx` by the linear model: the same normal
/// matrices, each gradient moved by its matrix times the step (`J^T (r + J dx)`).
fn carry_over(ne: &NormalEquations, dx: &DVector<Real>) -> NormalEquations {
    NormalEquations {
        a: ne.a.clone(),
        g: &ne.g + &ne.a * dx,
        col_norms: ne.col_norms.clone(),
        groups: ne
            .groups
            .iter()
            .map(|(k, a, g)| (*k, a.clone(), g + a * dx))
            .collect(),
    }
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

/// `J^T J` and `J^T r` summed over blocks of rows of `J` (row-major, `n` columns each), so
/// that the Jacobian is never held whole. `J^T J` squares the condition number; that is
/// harmless for the solver's steps (see the module documentation), and the choice of
/// unknowns and the statistics use [`RowQr`] instead.
///
/// The first `n_sparse` columns may be *sparse* (an artefact centre: a row touches at most
/// the three of its own target): the dense rest of each block adds the upper triangle of
/// `B_d^T B_d` in register tiles of 6 x 8 entries (half the work of a general matrix product,
/// and no packing; 12 sums, 2 loads and a broadcast fill the 16 AVX registers), and each
/// non-zero entry of a sparse column adds its row's products to its row and column of
/// `J^T J` (the model says which of a row's sparse columns may be non-zero: its span). The zeros left out add exact zeros, so the sums are those of
/// the dense product, up to the order of the additions (and, on a CPU with FMA, fused
/// rounding).
#[derive(Debug, Clone)]
pub struct NormalAccumulator {
    n: usize,
    n_sparse: usize,
    g: Vec<Real>,
    /// Rows `0..n_sparse` of `J^T J`, row-major.
    sparse_rows: Vec<Real>,
    /// The dense columns' block of `J^T J`, row-major (`n - n_sparse` square; the upper
    /// triangle and the diagonal tiles are summed, the rest is mirrored at the end).
    dense_upper: Vec<Real>,
}

/// The sparse columns (of a [`NormalAccumulator`]'s first `n_sparse`) one row may be non-zero
/// in: `start..end` (empty where it touches none). A nest's or a sphere's row touches its own
/// target's three centre columns, a length's the six of its two targets.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SparseSpan {
    /// The first column that may be non-zero.
    pub start: usize,
    /// One past the last.
    pub end: usize,
}

impl SparseSpan {
    /// The span of the non-zero entries of a row's first `ns` values (found by a scan).
    pub fn of_row(row: &[Real], ns: usize) -> Self {
        let sparse = &row[..ns.min(row.len())];
        match sparse.iter().position(|v| *v != 0.0) {
            Some(start) => {
                let end = sparse.iter().rposition(|v| *v != 0.0).map_or(start, |e| e) + 1;
                SparseSpan { start, end }
            }
            None => SparseSpan::default(),
        }
    }
}

impl NormalAccumulator {
    /// Zero sums for `n` unknowns of which the first `n_sparse` (at most `n`) are sparse.
    pub fn new(n: usize, n_sparse: usize) -> Self {
        NormalAccumulator {
            n,
            n_sparse: n_sparse.min(n),
            g: vec![0.0; n],
            sparse_rows: vec![0.0; n_sparse.min(n) * n],
            dense_upper: vec![0.0; (n - n_sparse.min(n)).pow(2)],
        }
    }

    /// Add the sums of `other` (of the same shape: the rows it was given are then as if
    /// given to `self`, up to the order of the additions).
    pub fn merge(&mut self, other: &NormalAccumulator) {
        debug_assert_eq!((self.n, self.n_sparse), (other.n, other.n_sparse));
        for (a, b) in self.g.iter_mut().zip(&other.g) {
            *a += b;
        }
        for (a, b) in self.sparse_rows.iter_mut().zip(&other.sparse_rows) {
            *a += b;
        }
        for (a, b) in self.dense_upper.iter_mut().zip(&other.dense_upper) {
            *a += b;
        }
    }

    /// Add a block of `rows` rows: `jac` holds them row-major (`rows * n` values), `res` their
    /// residuals. Where each row's sparse columns are non-zero is found by a scan; a caller
    /// that knows it says so to [`NormalAccumulator::add_rows_spanned`].
    pub fn add_rows(&mut self, jac: &[Real], res: &[Real], rows: usize) {
        let n = self.n;
        if rows == 0 || n == 0 {
            return;
        }
        let spans: Vec<SparseSpan> = jac[..rows * n]
            .chunks_exact(n)
            .map(|row| SparseSpan::of_row(row, self.n_sparse))
            .collect();
        self.add_rows_spanned(jac, res, &spans);
    }

    /// Add a block of rows, one per entry of `spans`: `jac` holds them row-major (`n` values
    /// a row), `res` their residuals, and `spans` where each row's sparse columns may be
    /// non-zero (they must be zero outside it; inside, zeros are skipped).
    pub fn add_rows_spanned(&mut self, jac: &[Real], res: &[Real], spans: &[SparseSpan]) {
        let (n, rows) = (self.n, spans.len());
        if rows == 0 || n == 0 {
            return;
        }
        let jac = &jac[..rows * n];
        let res = &res[..rows];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: `add_rows_fma` only needs AVX2 and FMA, which the CPU was just seen to
            // have.
            unsafe { self.add_rows_fma(jac, res, spans) };
            return;
        }
        self.add_rows_portable::<false>(jac, res, spans);
    }

    /// [`NormalAccumulator::add_rows_spanned`] compiled for AVX2 with fused multiply-adds.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn add_rows_fma(&mut self, jac: &[Real], res: &[Real], spans: &[SparseSpan]) {
        self.add_rows_portable::<true>(jac, res, spans);
    }

    #[inline(always)]
    fn add_rows_portable<const FUSED: bool>(
        &mut self,
        jac: &[Real],
        res: &[Real],
        spans: &[SparseSpan],
    ) {
        let (n, ns) = (self.n, self.n_sparse);
        // the dense columns' upper triangle, 6 rows by 8 columns of `J^T J` at a time with the
        // sums in registers while the rows go by
        dense_upper::<FUSED>(&mut self.dense_upper, jac, n, ns, spans.len());
        self.sparse_and_gradient::<FUSED>(jac, res, spans);
    }

    /// `J^T r` and the sparse columns' rows of `J^T J` of a block, each row over its sparse
    /// span and the dense columns only (the products left out are exact zeros). Every sum
    /// takes the rows' products in order, one fused (or not) multiply-add each: the bits of a
    /// plain loop over the rows.
    #[inline(always)]
    fn sparse_and_gradient<const FUSED: bool>(
        &mut self,
        jac: &[Real],
        res: &[Real],
        spans: &[SparseSpan],
    ) {
        let (n, ns) = (self.n, self.n_sparse);
        // the dense columns of J^T r, a tile of them in registers while the rows go by
        gradient_tiles::<FUSED>(&mut self.g[ns..], jac, res, n, ns);
        for ((row, rp), span) in jac.chunks_exact(n).zip(res).zip(spans) {
            let lo = span.start.min(ns);
            let hi = span.end.min(ns).max(lo);
            // (a target's three centre columns, the usual span, by a loop of a known length)
            match <&[Real; 3]>::try_from(&row[lo..hi]) {
                Ok(sparse) => self.sparse_span::<FUSED, 3>(sparse, &row[ns..], *rp, lo),
                Err(_) => self.sparse_span::<FUSED, 0>(&row[lo..hi], &row[ns..], *rp, lo),
            }
        }
    }

    /// One row's part of [`NormalAccumulator::sparse_and_gradient`] in its sparse columns
    /// `lo..lo + sparse.len()` (`W` of them, or any number for `W = 0`): their entries of
    /// `J^T r`, and of their rows of `J^T J` (contiguous; mirrored into their columns at the
    /// end) those in the span and the dense columns `dense`.
    #[inline(always)]
    fn sparse_span<const FUSED: bool, const W: usize>(
        &mut self,
        sparse: &[Real],
        dense: &[Real],
        rp: Real,
        lo: usize,
    ) {
        let (n, ns) = (self.n, self.n_sparse);
        let w = if W > 0 { W } else { sparse.len() };
        let sparse = &sparse[..w];
        axpy::<FUSED>(&mut self.g[lo..lo + w], rp, sparse);
        for (s, bs) in (lo..lo + w).zip(sparse) {
            if *bs == 0.0 {
                continue;
            }
            let sr = &mut self.sparse_rows[s * n..(s + 1) * n];
            axpy::<FUSED>(&mut sr[lo..lo + w], *bs, sparse);
            axpy::<FUSED>(&mut sr[ns..], *bs, dense);
        }
    }

    /// The normal equations (column norms from the diagonal of `J^T J`).
    pub fn finish(self) -> NormalEquations {
        let (n, ns) = (self.n, self.n_sparse);
        let mut a = DMatrix::<Real>::zeros(n, n);
        let nd = n - ns;
        for i in 0..nd {
            for k in i..nd {
                let v = self.dense_upper[i * nd + k];
                a[(ns + i, ns + k)] = v;
                a[(ns + k, ns + i)] = v;
            }
        }
        for s in 0..ns {
            for k in 0..n {
                let v = self.sparse_rows[s * n + k];
                a[(s, k)] = v;
                if k >= ns {
                    a[(k, s)] = v;
                }
            }
        }
        let col_norms = (0..n).map(|k| a[(k, k)].max(0.0).sqrt()).collect();
        NormalEquations {
            a,
            g: DVector::from_vec(self.g),
            col_norms,
            groups: Vec::new(),
        }
    }
}

/// `acc[k] += b * src[k]` (fused or not), four at a time.
#[inline(always)]
fn axpy<const FUSED: bool>(acc: &mut [Real], b: Real, src: &[Real]) {
    let mut a4 = acc.chunks_exact_mut(4);
    let mut s4 = src.chunks_exact(4);
    for (a, s) in (&mut a4).zip(&mut s4) {
        for l in 0..4 {
            a[l] = fma::<FUSED>(b, s[l], a[l]);
        }
    }
    for (a, s) in a4.into_remainder().iter_mut().zip(s4.remainder()) {
        *a = fma::<FUSED>(b, *s, *a);
    }
}

/// Add to `g` (the dense columns' entries of `J^T r`) the products of a block's rows (`jac`
/// row-major, `n` values a row, the dense ones from `ns` on) with their residuals, in the
/// rows' order, the sums held in registers 8, 4 or 1 columns at a time.
#[inline(always)]
fn gradient_tiles<const FUSED: bool>(
    g: &mut [Real],
    jac: &[Real],
    res: &[Real],
    n: usize,
    ns: usize,
) {
    let mut k = 0;
    while k < g.len() {
        k += match g.len() - k {
            8.. => gradient_tile::<8, FUSED>(&mut g[k..k + 8], jac, res, n, ns + k),
            4.. => gradient_tile::<4, FUSED>(&mut g[k..k + 4], jac, res, n, ns + k),
            _ => gradient_tile::<1, FUSED>(&mut g[k..k + 1], jac, res, n, ns + k),
        };
    }
}

/// One tile of [`gradient_tiles`]: columns `col..col + W`; returns `W`.
#[inline(always)]
fn gradient_tile<const W: usize, const FUSED: bool>(
    g: &mut [Real],
    jac: &[Real],
    res: &[Real],
    n: usize,
    col: usize,
) -> usize {
    assert!(g.len() == W && col + W <= n, "a tile within the row");
    let mut acc = [0.0; W];
    acc.copy_from_slice(g);
    for (row, rp) in jac.chunks_exact(n).zip(res) {
        let Ok(src) = <&[Real; W]>::try_from(&row[col..col + W]) else {
            continue;
        };
        for l in 0..W {
            acc[l] = fma::<FUSED>(src[l], *rp, acc[l]);
        }
    }
    g.copy_from_slice(&acc);
    W
}

/// Add the products of the dense columns of `rows` rows (`jac` row-major, `n` values a row,
/// the dense ones from `ns` on) to the upper triangle (and the diagonal tiles) of the dense
/// block `dd` of `J^T J` (row-major, `n - ns` square), tile by tile.
#[inline(always)]
fn dense_upper<const FUSED: bool>(dd: &mut [Real], jac: &[Real], n: usize, ns: usize, rows: usize) {
    let nd = n - ns;
    let mut i = 0;
    while i < nd {
        let h = match nd - i {
            6.. => 6,
            4.. => 4,
            _ => 1,
        };
        // the tiles of rows i..i+h start at the first column of the diagonal's 4-group
        let mut k = i - i % 4;
        while k < nd {
            let w = nd - k;
            match (h, w) {
                (6, 8..) => dense_tile::<6, 8, FUSED>(dd, jac, n, ns, rows, i, k),
                (6, 4..) => dense_tile::<6, 4, FUSED>(dd, jac, n, ns, rows, i, k),
                (6, _) => dense_tile::<6, 1, FUSED>(dd, jac, n, ns, rows, i, k),
                (4, 8..) => dense_tile::<4, 8, FUSED>(dd, jac, n, ns, rows, i, k),
                (4, 4..) => dense_tile::<4, 4, FUSED>(dd, jac, n, ns, rows, i, k),
                (4, _) => dense_tile::<4, 1, FUSED>(dd, jac, n, ns, rows, i, k),
                (_, 8..) => dense_tile::<1, 8, FUSED>(dd, jac, n, ns, rows, i, k),
                (_, 4..) => dense_tile::<1, 4, FUSED>(dd, jac, n, ns, rows, i, k),
                _ => dense_tile::<1, 1, FUSED>(dd, jac, n, ns, rows, i, k),
            }
            k += match w {
                8.. => 8,
                4.. => 4,
                _ => 1,
            };
        }
        i += h;
    }
}

/// Add to rows `i..i + H`, columns `k..k + W` of the dense block `dd` (row-major, `nd`
/// square) of `J^T J` the products of a block's dense columns (`jac` row-major, `n` values a
/// row, the dense ones from `ns` on): the sums stay in registers while the rows go by.
#[inline(always)]
fn dense_tile<const H: usize, const W: usize, const FUSED: bool>(
    dd: &mut [Real],
    jac: &[Real],
    n: usize,
    ns: usize,
    rows: usize,
    i: usize,
    k: usize,
) {
    let nd = n - ns;
    // (checked once here, so that the loop over the rows needs no checks of its own)
    assert!(i + H <= nd && k + W <= nd, "a tile within the dense block");
    let mut acc = [[0.0; W]; H];
    for row in jac[..rows * n].chunks_exact(n) {
        let (Ok(bi), Ok(bk)) = (
            <&[Real; H]>::try_from(&row[ns + i..ns + i + H]),
            <&[Real; W]>::try_from(&row[ns + k..ns + k + W]),
        ) else {
            continue;
        };
        for r in 0..H {
            let bi = bi[r];
            for l in 0..W {
                acc[r][l] = if FUSED {
                    bi.mul_add(bk[l], acc[r][l])
                } else {
                    acc[r][l] + bi * bk[l]
                };
            }
        }
    }
    for r in 0..H {
        let out = &mut dd[(i + r) * nd + k..(i + r) * nd + k + W];
        for l in 0..W {
            out[l] += acc[r][l];
        }
    }
}

/// Columns whose reflections [`RowQr`] gathers into one blocked update (LAPACK's `ib` in
/// `dtpqrt`): the update of the other columns is then two register-tiled products over the
/// block's rows instead of a pass of each reflection, reading and writing the block a quarter
/// as often.
const QR_PANEL: usize = 4;

/// The upper-triangular factor `R` of `J = Q R` updated block of rows by block of rows
/// (row-major, `n` columns each), so that the Jacobian is never held whole.
///
/// Each block `B` is annihilated into `R` by Householder reflections of the stacked
/// `[R; B]`, one per column, each touching row `j` of `R` and the block only (`R` is already
/// triangular: the "triangular-pentagonal" QR of LAPACK's `dtpqrt`). The reflections of
/// [`QR_PANEL`] columns are applied to the columns after them together, as
/// `I - V T^T V^T` (the compact WY form of LAPACK's `dlarft`). Orthogonal transformations
/// only, so it is backward stable like any Householder QR (no squaring of the condition
/// number), and `R^T R = J^T J` to round-off. Rows that are zero in all of a panel's columns
/// are skipped by its update (a nest's rows are zero in every other target's columns), which
/// keeps the zeros.
#[derive(Debug, Clone)]
pub struct RowQr {
    n: usize,
    /// `R`, row-major, n x n.
    r: Vec<Real>,
    /// The block parts of a panel's Householder vectors, row by row (`QR_PANEL` values a
    /// row), and the rows where they are not all zero.
    v: Vec<[Real; QR_PANEL]>,
    live: Vec<usize>,
}

impl RowQr {
    /// `R = 0` for `n` unknowns.
    pub fn new(n: usize) -> Self {
        RowQr {
            n,
            r: vec![0.0; n * n],
            v: Vec::new(),
            live: Vec::new(),
        }
    }

    /// Fold in a block of `rows` rows held row-major in `block` (`rows * n` values, which are
    /// overwritten).
    pub fn add_rows(&mut self, block: &mut [Real], rows: usize) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: `add_rows_fma` only needs AVX2 and FMA, which the CPU was just seen to
            // have.
            unsafe { self.add_rows_fma(block, rows) };
            return;
        }
        self.add_rows_portable::<false>(block, rows);
    }

    /// [`RowQr::add_rows`] compiled for AVX2 with fused multiply-adds (the products and sums
    /// fuse: a different rounding from the portable build, no less accurate).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn add_rows_fma(&mut self, block: &mut [Real], rows: usize) {
        self.add_rows_portable::<true>(block, rows);
    }

    #[inline(always)]
    fn add_rows_portable<const FUSED: bool>(&mut self, block: &mut [Real], rows: usize) {
        let n = self.n;
        let b = &mut block[..rows * n];
        self.v.clear();
        self.v.resize(rows, [0.0; QR_PANEL]);
        let mut j0 = 0;
        while j0 < n {
            let nb = QR_PANEL.min(n - j0);
            // the panel, copied out (its columns are next to each other in a row, far apart
            // in the block), one reflection at a time
            for (p, vp) in self.v.iter_mut().enumerate() {
                let at = p * n + j0;
                vp[..nb].copy_from_slice(&b[at..at + nb]);
                vp[nb..].iter_mut().for_each(|x| *x = 0.0);
            }
            let mut tau = [0.0; QR_PANEL];
            for jj in 0..nb {
                let j = j0 + jj;
                let v = &mut self.v;
                let xnorm2 = panel_dot::<FUSED>(v, jj, jj);
                if xnorm2 == 0.0 {
                    // nothing to annihilate: the reflection is the identity (and v is zero)
                    continue;
                }
                // LAPACK's dlarfg
                let alpha = self.r[j * n + j];
                let norm = alpha.hypot(xnorm2.sqrt());
                let beta = if alpha >= 0.0 { -norm } else { norm };
                tau[jj] = (beta - alpha) / beta;
                let scal = 1.0 / (alpha - beta);
                for vp in v.iter_mut() {
                    vp[jj] *= scal;
                }
                self.r[j * n + j] = beta;
                for kk in jj + 1..nb {
                    let k = j0 + kk;
                    let w = self.r[j * n + k] + panel_dot::<FUSED>(v, jj, kk);
                    let tw = tau[jj] * w;
                    self.r[j * n + k] -= tw;
                    for vp in v.iter_mut() {
                        vp[kk] = fma::<FUSED>(-tw, vp[jj], vp[kk]);
                    }
                }
            }
            // the panel's own columns of the block now hold the vectors' entries (in `v`);
            // the block keeps its old values there, which nothing reads again
            let first = j0 + nb;
            if first < n && tau[..nb].iter().any(|t| *t != 0.0) {
                // T of H_0 H_1 ... = I - V T V^T (forward, by columns: LAPACK's dlarft); the
                // vectors' parts in R are distinct unit vectors, so their products are the
                // block parts' alone
                // the vectors' products v_h . v_i (h < i) in one pass over the rows, each
                // with its own sum (six independent chains, not three passes of one)
                let mut gram = [[0.0; QR_PANEL]; QR_PANEL];
                for vp in &self.v {
                    for i in 1..QR_PANEL {
                        for h in 0..i {
                            gram[h][i] = fma::<FUSED>(vp[h], vp[i], gram[h][i]);
                        }
                    }
                }
                let mut t = [[0.0; QR_PANEL]; QR_PANEL];
                for i in 0..nb {
                    t[i][i] = tau[i];
                    let mut z = [0.0; QR_PANEL];
                    for h in 0..i {
                        z[h] = gram[h][i];
                    }
                    // (index loops: T is written where it is read)
                    #[allow(clippy::needless_range_loop)]
                    for h in 0..i {
                        let mut acc = 0.0;
                        for (g, zg) in z.iter().enumerate().take(i).skip(h) {
                            acc = fma::<FUSED>(t[h][g], *zg, acc);
                        }
                        t[h][i] = -tau[i] * acc;
                    }
                }
                self.live.clear();
                self.live.extend(
                    self.v
                        .iter()
                        .enumerate()
                        .filter(|(_, vp)| vp.iter().any(|x| *x != 0.0))
                        .map(|(p, _)| p),
                );
                // the columns after the panel, a group at a time
                let mut k = first;
                while k < n {
                    let w = n - k;
                    let r = &mut self.r;
                    let (v, live) = (&self.v, &self.live);
                    match w {
                        8.. => panel_update::<8, FUSED>(r, b, n, v, live, &t, j0, nb, k),
                        4.. => panel_update::<4, FUSED>(r, b, n, v, live, &t, j0, nb, k),
                        _ => panel_update::<1, FUSED>(r, b, n, v, live, &t, j0, nb, k),
                    }
                    k += match w {
                        8.. => 8,
                        4.. => 4,
                        _ => 1,
                    };
                }
            }
            j0 += nb;
        }
    }

    /// `R` (n x n, upper triangular).
    pub fn finish(&self) -> DMatrix<Real> {
        DMatrix::from_row_slice(self.n, self.n, &self.r)
    }
}

/// `sum_p v[p][a] v[p][c]` over a panel's rows, with four partial sums (one running sum
/// would wait an addition's latency on each row).
#[inline(always)]
fn panel_dot<const FUSED: bool>(v: &[[Real; QR_PANEL]], a: usize, c: usize) -> Real {
    let mut part = [0.0; 4];
    let mut quads = v.chunks_exact(4);
    for q in &mut quads {
        for (pl, vp) in part.iter_mut().zip(q) {
            *pl = fma::<FUSED>(vp[a], vp[c], *pl);
        }
    }
    for vp in quads.remainder() {
        part[0] = fma::<FUSED>(vp[a], vp[c], part[0]);
    }
    (part[0] + part[1]) + (part[2] + part[3])
}

/// `a * b + c`, fused where `FUSED`.
#[inline(always)]
fn fma<const FUSED: bool>(a: Real, b: Real, c: Real) -> Real {
    if FUSED {
        a.mul_add(b, c)
    } else {
        c + a * b
    }
}

/// Apply a panel's reflections, `I - V T^T V^T`, to columns `k..k + W` of the stacked
/// `[R; B]`: `W_ = T^T (R[j0.., k..] + V^T B[:, k..])`, then `R[j0.., k..] -= W_` and
/// `B[:, k..] -= V W_`, with `W_` in registers while the live rows go by.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn panel_update<const W: usize, const FUSED: bool>(
    r: &mut [Real],
    b: &mut [Real],
    n: usize,
    v: &[[Real; QR_PANEL]],
    live: &[usize],
    t: &[[Real; QR_PANEL]; QR_PANEL],
    j0: usize,
    nb: usize,
    k: usize,
) {
    let mut acc = [[0.0; W]; QR_PANEL];
    for i in 0..nb {
        acc[i].copy_from_slice(&r[(j0 + i) * n + k..(j0 + i) * n + k + W]);
    }
    for &p in live {
        let row = &b[p * n + k..p * n + k + W];
        let vp = &v[p];
        for i in 0..QR_PANEL {
            for l in 0..W {
                acc[i][l] = fma::<FUSED>(vp[i], row[l], acc[i][l]);
            }
        }
    }
    // W_ = T^T acc (T upper triangular: row i of W_ takes rows h <= i of acc)
    let mut wt = [[0.0; W]; QR_PANEL];
    for i in 0..nb {
        for h in 0..=i {
            for l in 0..W {
                wt[i][l] = fma::<FUSED>(t[h][i], acc[h][l], wt[i][l]);
            }
        }
    }
    for i in 0..nb {
        let out = &mut r[(j0 + i) * n + k..(j0 + i) * n + k + W];
        for l in 0..W {
            out[l] -= wt[i][l];
        }
    }
    for &p in live {
        let row = &mut b[p * n + k..p * n + k + W];
        let vp = &v[p];
        for i in 0..QR_PANEL {
            for l in 0..W {
                row[l] = fma::<FUSED>(-vp[i], wt[i][l], row[l]);
            }
        }
    }
}

/// An upper-triangular `R` with `R^T R = A` for a symmetric positive semi-definite `A` (the
/// normal matrix `J^T J`), by Cholesky in column order: a column whose pivot falls below
/// `1e-14` of its diagonal (a dependency, to the precision `J^T J` carries) gets a zero row.
/// Its columns have the lengths and angles of the Jacobian's to about 1e-8, which is enough
/// for the choice of unknowns: [`super::observe::IDENT_TOL`] is 1e-6, and the part of a
/// column that the ones before it cannot produce comes out with a relative error of about
/// `n eps / (2 * 1e-12)`, under 1 % at the threshold for up to 90 columns (a dependency
/// exactly at the threshold is a coin toss for any factor).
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

/// The inverse of a symmetric positive definite matrix by its Cholesky factor `L` (nalgebra's;
/// `None` if there is none): the columns of `M = L^-1` by forward substitution, then
/// `A^-1 = M^T M` as dot products of those columns, each over the triangles alone and on
/// contiguous memory (a third of the arithmetic of solving against the identity, and
/// symmetric to the bit).
pub fn spd_inverse(a: &DMatrix<Real>) -> Option<DMatrix<Real>> {
    let n = a.nrows();
    let chol = a.clone().cholesky()?;
    let l = chol.l_dirty();
    // L row by row (the lower triangle)
    let mut lr = vec![0.0; n * n];
    for i in 0..n {
        for k in 0..=i {
            lr[i * n + k] = l[(i, k)];
        }
    }
    // column j of M (rows j..n) at m[j * n + j..(j + 1) * n]
    let mut m = vec![0.0; n * n];
    for j in 0..n {
        let col = &mut m[j * n..(j + 1) * n];
        col[j] = 1.0 / lr[j * n + j];
        for i in j + 1..n {
            let row = &lr[i * n + j..i * n + i];
            let s: Real = row.iter().zip(&col[j..i]).map(|(x, y)| x * y).sum();
            col[i] = -s / lr[i * n + i];
        }
    }
    let mut out = DMatrix::zeros(n, n);
    for a_ in 0..n {
        for b in 0..=a_ {
            // (M^T M)_ab = sum over k >= a of M_ka M_kb (M_ka is zero for k < a)
            let ca = &m[a_ * n + a_..(a_ + 1) * n];
            let cb = &m[b * n + a_..(b + 1) * n];
            let v: Real = ca.iter().zip(cb).map(|(x, y)| x * y).sum();
            out[(a_, b)] = v;
            out[(b, a_)] = v;
        }
    }
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// The singular values of a matrix, largest first (no singular vectors are computed).
pub fn singular_values(r: &DMatrix<Real>) -> Vec<Real> {
    let mut s: Vec<Real> = r
        .clone()
        .svd(false, false)
        .singular_values
        .iter()
        .copied()
        .collect();
    s.sort_by(|a, b| b.total_cmp(a));
    s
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

    /// A linear least-squares problem (noisy, so the minimum cost is not zero): the stopping
    /// tests, the one on the predicted decrease included, do not stop the solver before the
    /// exact solution (the normal equations solved directly, to 1e-9 relative), and it gets
    /// there with the normal equations at three points: the start, after the step that
    /// solves the problem up to the small first damping, and after the step that finds no
    /// more to gain.
    #[test]
    fn linear_problem_solved_without_waste() {
        let m = 40;
        let a = DMatrix::from_fn(m, 3, |i, k| {
            ((i * 7 + k * 5) % 13) as Real - 6.0 + k as Real
        });
        let truth = DVector::from_vec(vec![1.5, -2.0, 0.25]);
        let noise = DVector::from_fn(m, |i, _| (((i * 37) % 11) as Real - 5.0) * 1e-3);
        let b = &a * &truth + noise;
        let calls = std::cell::Cell::new(0);
        let s = levenberg_marquardt_normal(
            |x| {
                calls.set(calls.get() + 1);
                let r = &a * x - &b;
                Some((r.clone(), NormalEquations::from_dense(&a, &r)))
            },
            |x| Some(&a * x - &b),
            DVector::zeros(3),
            &LmOptions::default(),
        )
        .unwrap();
        assert!(s.converged, "{}", s.reason);
        let exact = (a.transpose() * &a)
            .cholesky()
            .unwrap()
            .solve(&(a.transpose() * &b));
        for k in 0..3 {
            assert!(
                (s.x[k] - exact[k]).abs() <= 1e-9 * exact[k].abs(),
                "{} {}",
                s.x,
                exact
            );
        }
        assert!(
            calls.get() <= 3,
            "{} evaluations: {}",
            calls.get(),
            s.reason
        );
    }

    /// The statistical stopping rule (`step_sigma`) on a problem whose Gauss-Newton iteration
    /// converges linearly (an exponential decay fitted to noisy samples: the residuals times
    /// the model's curvature do not cancel): it stops at most `k` standard deviations from
    /// the exact minimum in the posterior's metric (what it promises), with fewer
    /// evaluations; on noise-free samples it asks for round-off, as the numerical tolerances
    /// do (the residuals are then all error still to remove).
    #[test]
    fn the_statistical_stop_is_within_its_sigmas_and_exact_without_noise() {
        let m = 40;
        let (amp, rate) = (2.0, 0.7);
        let t = |i: usize| 4.0 * i as Real / (m - 1) as Real;
        let samples = |noise: Real| -> Vec<Real> {
            (0..m)
                .map(|i| {
                    amp * (-rate * t(i)).exp() + noise * ((((i * 37) % 11) as Real - 5.0) / 3.0)
                })
                .collect()
        };
        // the rows whitened by the noise they were made with (as identification whitens
        // them: the statistical rule applies where cost / dof is about 1)
        let sigma = 0.15;
        let solve = |y: &[Real], k: Option<Real>| {
            let res = |x: &DVector<Real>| {
                DVector::from_fn(m, |i, _| (x[0] * (-x[1] * t(i)).exp() - y[i]) / sigma)
            };
            let jac = |x: &DVector<Real>| {
                DMatrix::from_fn(m, 2, |i, c| {
                    let e = (-x[1] * t(i)).exp();
                    if c == 0 {
                        e / sigma
                    } else {
                        -x[0] * t(i) * e / sigma
                    }
                })
            };
            let calls = std::cell::Cell::new(0);
            let opts = LmOptions {
                step_sigma: k,
                ..LmOptions::default()
            };
            let s = levenberg_marquardt_normal(
                |x| {
                    calls.set(calls.get() + 1);
                    let r = res(x);
                    Some((r.clone(), NormalEquations::from_dense(&jac(x), &r)))
                },
                |x| Some(res(x)),
                DVector::from_vec(vec![1.0, 0.3]),
                &opts,
            )
            .unwrap();
            let j = jac(&s.x);
            (s, calls.get(), j)
        };
        let k = 0.05;
        let noisy = samples(sigma);
        let (exact, n_exact, j) = solve(&noisy, None);
        let (quick, n_quick, _) = solve(&noisy, Some(k));
        assert!(exact.converged && quick.converged);
        // the distance to the minimum in the posterior's metric, in the residuals' own sigmas
        let s2 = exact.residuals.norm_squared() / (m - 2) as Real;
        let d = &quick.x - &exact.x;
        let sigmas = (d.dot(&(j.transpose() * &j * &d)) / s2).sqrt();
        assert!(
            sigmas <= k,
            "{sigmas} sigma from the minimum (the rule: {k})"
        );
        assert!(
            n_quick < n_exact,
            "{n_quick} evaluations against {n_exact}: {} / {}",
            quick.reason,
            exact.reason
        );
        // noise-free: the rule does not apply, the minimum is found to round-off
        let (a, _, _) = solve(&samples(0.0), Some(k));
        assert!(
            (a.x[0] - amp).abs() < 1e-12 && (a.x[1] - rate).abs() < 1e-12,
            "{}",
            a.x
        );
    }

    /// The inverse of a symmetric positive definite matrix (a 37-column normal matrix) agrees
    /// with nalgebra's (Cholesky, solved against the identity) to 1e-12 of its largest entry
    /// (both are backward stable: they differ by round-off times the condition number), is
    /// symmetric to the bit, and a matrix with no Cholesky factor has none.
    #[test]
    fn spd_inverse_matches_nalgebra() {
        let n = 37;
        let j = DMatrix::from_fn(2 * n, n, |i, k| {
            ((i * 13 + k * 7) as Real * 0.61).sin() + if i == k { 2.0 } else { 0.0 }
        });
        let a = j.transpose() * &j;
        let mine = spd_inverse(&a).unwrap();
        let theirs = a.clone().cholesky().unwrap().inverse();
        let err = (&mine - &theirs).amax() / theirs.amax();
        assert!(err < 1e-12, "{err:e}");
        assert_eq!(mine, mine.transpose());
        let identity = &a * &mine;
        assert!((identity - DMatrix::identity(n, n)).amax() < 1e-9);
        let mut not_spd = a.clone();
        not_spd[(3, 3)] = -1.0;
        assert!(spd_inverse(&not_spd).is_none());
    }

    /// A step the damped linear model promises less than the statistical tolerance for (while
    /// the undamped Gauss-Newton step promises more) is the last: it is tried with the
    /// residuals alone, and the normal equations the solver ends with are the previous
    /// point's carried over it. This is the case of a direction the data barely see (in
    /// identification, one the prior decides): a linear problem whose two unit columns are
    /// 4.5e-5 rad apart (scaled normal matrix eigenvalues 2 and 1e-9, far below the first
    /// damping of 1e-6), started off its minimum along that direction alone by a decrease
    /// of 1e-3 of the cost, with a tolerance of 1e-4 of it. For a linear model the carried
    /// normal equations are exact: the matrix to the bit, the gradient to round-off (1e-9 of
    /// its scale); the residuals are those at the end point; and one evaluation of the
    /// normal equations (at the start) served two points.
    #[test]
    fn a_negligible_last_step_carries_the_normal_equations() {
        let m = 40;
        let theta: Real = 4.5e-5;
        // two orthonormal directions, and the columns `u` and `u cos(theta) + w sin(theta)`
        let u = DVector::from_fn(m, |i, _| ((i * 7 + 3) as Real * 0.37).sin()).normalize();
        let w0 = DVector::from_fn(m, |i, _| ((i * 5 + 1) as Real * 0.71).cos());
        let w = (&w0 - &u * u.dot(&w0)).normalize();
        let a = DMatrix::from_fn(m, 2, |i, k| {
            if k == 0 {
                u[i]
            } else {
                u[i] * theta.cos() + w[i] * theta.sin()
            }
        });
        // whitened noise: the minimum cost is about the degrees of freedom
        let noise = DVector::from_fn(m, |i, _| ((((i * 37) % 11) as Real) - 5.0) / 3.2);
        let b = &a * DVector::from_vec(vec![1.0, 2.0]) + noise;
        let ata = a.transpose() * &a;
        let x_min = ata.clone().cholesky().unwrap().solve(&(a.transpose() * &b));
        let cost_min = (&a * &x_min - &b).norm_squared();
        let dof = (m - 2) as Real;
        // off the minimum along the barely seen direction, by 1e-3 of the cost
        let small = 1.0 - theta.cos();
        let delta = (1e-3 * cost_min / (1.0 - 1e-3) / small).sqrt();
        let x0 = &x_min + DVector::from_vec(vec![delta, -delta]) / 2.0_f64.sqrt();
        // a tolerance of 1e-4 of the cost: k^2 / dof = 1e-4
        let opts = LmOptions {
            step_sigma: Some((1e-4 * dof).sqrt()),
            ..LmOptions::default()
        };
        let normal_calls = std::cell::Cell::new(0);
        let s = levenberg_marquardt_normal(
            |x| {
                normal_calls.set(normal_calls.get() + 1);
                let r = &a * x - &b;
                Some((r.clone(), NormalEquations::from_dense(&a, &r)))
            },
            |x| Some(&a * x - &b),
            x0.clone(),
            &opts,
        )
        .unwrap();
        assert!(s.converged, "{}", s.reason);
        assert!(
            s.normal_carried,
            "{}: {} evaluations",
            s.reason, s.evaluations
        );
        assert_ne!(s.x, x0, "the step was taken");
        assert_eq!(s.residuals, &a * &s.x - &b);
        let ne = s.normal_at_x.as_ref().unwrap();
        let exact = NormalEquations::from_dense(&a, &s.residuals);
        assert_eq!(ne.a, exact.a);
        let g_scale = exact.a.amax().sqrt() * s.residuals.norm();
        assert!(
            (&ne.g - &exact.g).amax() <= 1e-9 * g_scale,
            "{} {}",
            ne.g,
            exact.g
        );
        assert_eq!((normal_calls.get(), s.evaluations), (1, 2));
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

    /// The choice of unknowns from the normal matrix's factor is the Householder factor's,
    /// near the threshold too: a column whose new part is `k * IDENT_TOL` of its length (of
    /// `k` from 0.5 to 2, 40 columns of very different scales, 3,000 rows) is held by both
    /// below 1 and kept by both above; and the new part each reports agrees to 1 % at the
    /// threshold (the precision `r_from_normal` claims).
    #[test]
    fn normal_factor_chooses_as_householder_does_at_the_threshold() {
        use super::super::model::Unknown;
        use super::super::observe::{select, IDENT_TOL};
        use crate::kinematics::{LinkParam, Param};
        let (m, n) = (3000, 40);
        let mut j = DMatrix::from_fn(m, n, |i, k| {
            let t = (i as Real + 1.0) * (k as Real + 1.0);
            (t * 0.618_033_988_749).fract() - 0.5 + 0.1 * ((i * 7 + k * 3) % 5) as Real
        });
        for k in 0..n {
            let scale = (10.0 as Real).powi((k % 7) as i32 - 3);
            for i in 0..m {
                j[(i, k)] *= scale;
            }
        }
        // the part of the last column that the others cannot produce, of unit length
        let others = j.columns(0, n - 1).into_owned();
        let qr = others.clone().qr();
        let probe = DVector::from_fn(m, |i, _| ((i * 13 % 17) as Real) - 8.0);
        let mut new_part = &probe - qr.q() * qr.q().tr_mul(&probe);
        new_part /= new_part.norm();
        let combination = &others * DVector::from_fn(n - 1, |k, _| 1.0 / (1.0 + k as Real));
        let cands: Vec<Unknown> = (0..n)
            .map(|k| Unknown::Machine(Param::Link(k % 7, LinkParam::A)))
            .collect();
        let values = vec![0.0; n];
        for k in [0.5, 0.8, 0.95, 1.05, 1.25, 2.0] {
            let len = combination.norm();
            let col = &combination + &new_part * (k * IDENT_TOL * len);
            let mut jk = j.clone();
            jk.set_column(n - 1, &col);
            let house = select(&r_factor(&jk), &cands, &values);
            let normal = select(&r_from_normal(&normal_matrix(&jk)), &cands, &values);
            assert_eq!(house.free, normal.free, "k = {k}");
            let kept = house.free.contains(&(n - 1));
            assert_eq!(kept, k > 1.0, "k = {k}");
            let rh = r_factor(&jk);
            let rn = r_from_normal(&normal_matrix(&jk));
            let part = |r: &DMatrix<Real>| r[(n - 1, n - 1)].abs() / r.column(n - 1).norm();
            let (ph, pn) = (part(&rh), part(&rn));
            assert!((ph / (k * IDENT_TOL) - 1.0).abs() < 1e-3, "k = {k}: {ph:e}");
            assert!(
                (pn / ph - 1.0).abs() < 1e-2,
                "k = {k}: {pn:e} against {ph:e}"
            );
        }
    }

    /// The blocked row-by-row factor against nalgebra's dense QR, on 11 columns (two full
    /// panels and a partial one) fed in blocks of 1 to 128 rows, with a column that is zero
    /// in some blocks and not others (a reflection that is the identity inside a panel), an
    /// exactly dependent column and a column of zeros: `R^T R = J^T J` to round-off
    /// (`2e-14 |J|^2`: sums of 600 products), the diagonal equals the dense factor's up to
    /// sign up to the dependent column (`1e-12` relative; after it `R` is unique only
    /// through `R^T R`), the dependent and zero columns get a zero pivot (below `1e-12 |J|`),
    /// and `R` is upper triangular.
    #[test]
    fn blocked_row_qr_matches_the_dense_qr() {
        let (m, n) = (600, 11);
        let mut j = DMatrix::from_fn(m, n, |i, k| {
            (((i * 31 + k * 17) % 23) as Real - 11.0) * (1.0 + k as Real) + (i % 7) as Real
        });
        for i in 0..m {
            if (i / 50) % 2 == 0 {
                j[(i, 5)] = 0.0;
            }
            j[(i, 10)] = 0.0;
        }
        let dep = j.column(1) * 0.5 - j.column(3) * 2.0;
        j.set_column(7, &dep);
        // the build this CPU runs (fused where it has FMA) and the portable one (unfused),
        // which runs where there is no FMA
        let factor = |portable: bool| {
            let mut qr = RowQr::new(n);
            let sizes = [1, 5, 128, 3, 64, 127, 128, 2, 100];
            let mut start = 0;
            for s in sizes.iter().cycle() {
                if start >= m {
                    break;
                }
                let rows = (*s).min(m - start);
                let mut block: Vec<Real> = (start..start + rows)
                    .flat_map(|i| (0..n).map(move |k| (i, k)))
                    .map(|(i, k)| j[(i, k)])
                    .collect();
                if portable {
                    qr.add_rows_portable::<false>(&mut block, rows);
                } else {
                    qr.add_rows(&mut block, rows);
                }
                start += rows;
            }
            qr.finish()
        };
        let (r, r_portable) = (factor(false), factor(true));
        let scale = j.norm_squared();
        let rtr = r_portable.tr_mul(&r_portable);
        assert!((rtr - j.tr_mul(&j)).amax() <= 2e-14 * scale);
        assert!((r.tr_mul(&r) - j.tr_mul(&j)).amax() <= 2e-14 * scale);
        let dense = j.clone().qr().r();
        for k in 0..n {
            for i in k + 1..n {
                assert_eq!(r[(i, k)], 0.0, "R[{i}][{k}]");
            }
            if k == 7 || k == 10 {
                assert!(
                    r[(k, k)].abs() <= 1e-12 * scale.sqrt(),
                    "pivot {k}: {}",
                    r[(k, k)]
                );
            } else if k < 7 {
                // (after a dependent column the factor is unique only through R^T R)
                let (a, b) = (r[(k, k)].abs(), dense[(k, k)].abs());
                assert!((a - b).abs() <= 1e-12 * b, "pivot {k}: {a} vs {b}");
            }
        }
    }

    /// The normal equations summed in register tiles (the build this CPU runs, and the
    /// portable one), against nalgebra's product: 13 columns of which 3 sparse (tiles 8 and 1
    /// wide in a row group of 6, 4 and 1 wide in one of 4), 51 of which 15 sparse (the
    /// identification's shape), 8 of which 1 sparse (a last row group of 1), blocks of 1 to
    /// 128 rows. Sums of 600 products agree to `1e-14` of the sum of their magnitudes.
    #[test]
    fn tiled_normal_equations_match_the_product() {
        for (n, ns) in [(13, 3), (51, 15), (8, 1)] {
            tiled_normal_equations_match_the_product_for(n, ns);
        }
    }

    fn tiled_normal_equations_match_the_product_for(n: usize, ns: usize) {
        let m = 600;
        let j = DMatrix::from_fn(m, n, |i, k| {
            if k < ns {
                if i % ns == k {
                    -1.0
                } else {
                    0.0
                }
            } else {
                (((i * 29 + k * 13) % 19) as Real - 9.0) * (1.0 + 0.1 * k as Real)
            }
        });
        let r = DVector::from_fn(m, |i, _| ((i * 7) % 5) as Real - 2.0);
        let dense = NormalEquations::from_dense(&j, &r);
        let bound_a = j.abs().tr_mul(&j.abs());
        let bound_g = j.abs().tr_mul(&r.abs());
        for portable in [false, true] {
            let mut acc = NormalAccumulator::new(n, ns);
            let mut start = 0;
            for s in [1, 128, 7, 64, 128, 3].iter().cycle() {
                if start >= m {
                    break;
                }
                let rows = (*s).min(m - start);
                let block: Vec<Real> = (start..start + rows)
                    .flat_map(|i| (0..n).map(move |k| (i, k)))
                    .map(|(i, k)| j[(i, k)])
                    .collect();
                let res = &r.as_slice()[start..start + rows];
                if portable {
                    // (a span wider than the row's non-zeros, as the model may give)
                    let spans = vec![SparseSpan { start: 0, end: ns }; rows];
                    acc.add_rows_portable::<false>(&block, res, &spans);
                } else {
                    acc.add_rows(&block, res, rows);
                }
                start += rows;
            }
            let ne = acc.finish();
            for i in 0..n {
                assert!((ne.g[i] - dense.g[i]).abs() <= 1e-14 * bound_g[i], "g[{i}]");
                for k in 0..n {
                    let d = (ne.a[(i, k)] - dense.a[(i, k)]).abs();
                    assert!(
                        d <= 1e-14 * bound_a[(i, k)],
                        "a[{i}, {k}] ({portable}): {d:e}"
                    );
                    assert_eq!(ne.a[(i, k)].to_bits(), ne.a[(k, i)].to_bits());
                }
            }
        }
    }

    /// A non-finite Jacobian value, in a dense or a sparse column, makes that column's sum of
    /// squares non-finite (what `Problem::normal_equations` checks instead of every value).
    #[test]
    fn a_non_finite_value_shows_in_its_sum_of_squares() {
        let (n, ns) = (13, 3);
        for bad in [Real::NAN, Real::INFINITY, Real::NEG_INFINITY] {
            for col in [1, 7] {
                let mut acc = NormalAccumulator::new(n, ns);
                let mut block = vec![0.0; 4 * n];
                for (i, v) in block.iter_mut().enumerate() {
                    if i % n >= ns || i % n == (i / n) % ns {
                        *v = 1.0 - 0.1 * (i % 7) as Real;
                    }
                }
                block[2 * n + col] = bad;
                let spans = vec![SparseSpan { start: 0, end: ns }; 4];
                acc.add_rows_spanned(&block, &[0.5, -0.25, 1.0, 2.0], &spans);
                let ne = acc.finish();
                assert!(!ne.a[(col, col)].is_finite(), "{bad} in column {col}");
            }
        }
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
