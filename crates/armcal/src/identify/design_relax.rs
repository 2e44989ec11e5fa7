//! The continuous relaxation of a design: how much of each candidate posture an optimal
//! design would measure if postures could be taken in fractions, and the bound it proves.
//!
//! [`super::design`] chooses whole postures. Its criterion, the task's mean variance
//! `phi(w) = tr(C(w) M)` with `C(w) = (H_0 + N sum_k w_k F_k)^-1` (`F_k` a candidate's
//! whitened information, `w_k >= 0`, `sum w_k = 1`, `N` postures), is convex in the weights
//! `w`. So:
//!
//! - **The optimum over weights is found by the multiplicative algorithm** (Silvey,
//!   Titterington and Torsney, 1978; the A-optimal form with exponent 1/2): each step
//!   `w_k <- w_k sqrt(d_k / sum_j w_j d_j)`, `d_k = tr(F_k C M C)` (minus the derivative of
//!   `phi` in `w_k`, over `N`). It needs no step size, keeps the weights a design, lowers
//!   `phi` at every step for this exponent (Yu, 2010, Ann. Statist. 38) and converges to the
//!   optimum, where `d_k` takes its largest value on the optimum's support (the general
//!   equivalence theorem).
//! - **Every exact design of `N` postures is one of these weightings** (weight `1/N` on each
//!   posture), so the relaxed optimum is a floor no choice of `N` postures from the
//!   candidates can go under. Convexity gives it without reaching the optimum: at any `w`,
//!   `phi* >= phi(w) - N (max_k d_k - sum_k w_k d_k)` (the first-order bound, the duality
//!   gap). That bound is [`floor_over_pool`]'s: the design reports it
//!   ([`super::design::Design::floor_mm`]), and the tests use it to show what no selection
//!   can reach.
//! - **Rounding:** the `N` candidates of largest weight are a near-optimal exact design
//!   (within about 2 % of the floor on the virtual arms, where greedy choice alone was 5 to
//!   7 % above it: greedy takes the posture that helps most now, and is left with postures
//!   that duplicate each other's information later).
//!
//! The algorithm runs on a screened subset of the pool (the candidates with the largest
//! `d_k` at the greedy design, which holds the optimum's support in practice); the floor is
//! then checked against every candidate of the pool, so it holds for the whole pool.

use crate::conventions::Real;
use nalgebra::DMatrix;
use rayon::prelude::*;

/// The relaxed design.
#[derive(Debug, Clone)]
pub(crate) struct Relaxation {
    /// Weight of each candidate (summing to 1), in the order of the candidates given.
    pub weights: Vec<Real>,
    /// `tr(C M)` of the relaxed design, mm^2.
    pub value_mm2: Real,
    /// The relaxed design's covariance (for the bound over a larger pool).
    pub covariance: DMatrix<Real>,
}

/// The candidates' rows: `jt` holds one whitened row per column (`n x rows`); candidate
/// `k` is the columns `slots[k].0 .. slots[k].0 + slots[k].1`.
pub(crate) struct Candidates {
    jt: DMatrix<Real>,
    slots: Vec<(usize, usize)>,
}

impl Candidates {
    /// The candidates `slots` (first column, column count) of `jt`, gathered.
    pub(crate) fn gather(jt: &DMatrix<Real>, slots: &[(usize, usize)]) -> Self {
        let n = jt.nrows();
        let cols: usize = slots.iter().map(|s| s.1).sum();
        let mut out = DMatrix::<Real>::zeros(n, cols);
        let mut own = Vec::with_capacity(slots.len());
        let mut at = 0;
        for &(r0, s) in slots {
            own.push((at, s));
            for r in r0..r0 + s {
                out.set_column(at, &jt.column(r));
                at += 1;
            }
        }
        Candidates {
            jt: out,
            slots: own,
        }
    }

    /// The candidates `ks` of these, gathered.
    pub(crate) fn subset(&self, ks: &[usize]) -> Self {
        let slots: Vec<(usize, usize)> = ks.iter().map(|&k| self.slots[k]).collect();
        Candidates::gather(&self.jt, &slots)
    }

    /// `d_k = tr(F_k G)` for every candidate, `G = C M C`.
    pub(crate) fn derivatives(&self, g: &DMatrix<Real>) -> Vec<Real> {
        let y = g * &self.jt;
        let n = self.jt.nrows();
        self.slots
            .par_iter()
            .map(|&(r0, s)| {
                (r0..r0 + s)
                    .map(|r| {
                        let a = &self.jt.as_slice()[r * n..(r + 1) * n];
                        let b = &y.as_slice()[r * n..(r + 1) * n];
                        a.iter().zip(b).map(|(x, z)| x * z).sum::<Real>()
                    })
                    .sum()
            })
            .collect()
    }

    /// `base + N sum_k w_k F_k`.
    fn information(&self, base: &DMatrix<Real>, weights: &[Real], postures: Real) -> DMatrix<Real> {
        let mut scaled = self.jt.clone();
        for (&(r0, s), w) in self.slots.iter().zip(weights) {
            let f = (postures * w).sqrt();
            for r in r0..r0 + s {
                scaled.column_mut(r).scale_mut(f);
            }
        }
        base + &scaled * scaled.transpose()
    }
}

/// `tr(A B)` for symmetric `B` (the sum of the elementwise product).
fn trace_product(a: &DMatrix<Real>, b: &DMatrix<Real>) -> Real {
    a.iter().zip(b.iter()).map(|(x, y)| x * y).sum()
}

/// The relaxed optimum of `postures` postures over `cands` added to the information
/// `base`, for the task matrix `task`, from the weights `start` (uniform if `None`): at
/// most `max_iterations` steps, fewer when the duality gap is below `rel_gap` of the value.
/// `None` when an information matrix is not positive definite.
pub(crate) fn relax(
    base: &DMatrix<Real>,
    cands: &Candidates,
    task: &DMatrix<Real>,
    postures: Real,
    start: Option<&[Real]>,
    max_iterations: usize,
    rel_gap: Real,
) -> Option<Relaxation> {
    let k = cands.slots.len();
    if k == 0 || postures <= 0.0 {
        return None;
    }
    let mut w = match start {
        Some(s) if s.len() == k && s.iter().sum::<Real>() > 0.0 => {
            let sum: Real = s.iter().sum();
            s.iter().map(|v| v.max(0.0) / sum).collect()
        }
        _ => vec![1.0 / k as Real; k],
    };
    let mut lower_max = Real::NEG_INFINITY;
    let mut iteration = 0;
    loop {
        let c = cands.information(base, &w, postures).cholesky()?.inverse();
        let value = trace_product(&c, task);
        let g = &c * task * &c;
        let d = cands.derivatives(&g);
        let wd: Real = w.iter().zip(&d).map(|(a, b)| a * b).sum();
        let d_max = d.iter().copied().fold(0.0, Real::max);
        // every iterate's bound holds; the best of them is kept
        lower_max = lower_max.max(value - postures * (d_max - wd));
        iteration += 1;
        if value - lower_max <= rel_gap * value || iteration >= max_iterations || wd <= 0.0 {
            return Some(Relaxation {
                weights: w,
                value_mm2: value,
                covariance: c,
            });
        }
        for (wk, dk) in w.iter_mut().zip(&d) {
            *wk *= (dk.max(0.0) / wd).sqrt();
        }
        let sum: Real = w.iter().sum();
        for wk in &mut w {
            *wk /= sum;
        }
    }
}

/// The first-order floor over every candidate of `pool` at the relaxed design `r` (whose
/// candidates are `pool`'s `own`): `phi(w) - N (max_k d_k - sum_j w_j d_j)`, the maximum
/// over the pool, the sum over the relaxation's own; and the pool's derivatives.
pub(crate) fn floor_over_pool(
    r: &Relaxation,
    task: &DMatrix<Real>,
    pool: &Candidates,
    own: &[usize],
    postures: Real,
) -> (Real, Vec<Real>) {
    let g = &r.covariance * task * &r.covariance;
    let d = pool.derivatives(&g);
    let wd: Real = own.iter().zip(&r.weights).map(|(&i, w)| w * d[i]).sum();
    let d_max = d.iter().copied().fold(0.0, Real::max);
    (r.value_mm2 - postures * (d_max - wd), d)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed form: estimating one mean `theta` (task `M = 1`) from candidates that each
    /// measure it with information `f_k`: the optimum puts every posture on the best
    /// candidate, `phi* = 1 / (h0 + N f_max)`; the relaxation finds it, and its floor is
    /// at or below it.
    #[test]
    fn one_unknown_goes_to_the_best_candidate() {
        let jt = DMatrix::from_row_slice(1, 3, &[1.0, 2.0, 0.5]);
        let slots = [(0, 1), (1, 1), (2, 1)];
        let c = Candidates::gather(&jt, &slots);
        let base = DMatrix::from_element(1, 1, 0.1);
        let task = DMatrix::from_element(1, 1, 1.0);
        let r = relax(&base, &c, &task, 10.0, None, 2000, 1e-9).expect("relax");
        let exact = 1.0 / (0.1 + 10.0 * 4.0);
        assert!(
            (r.value_mm2 - exact).abs() < 1e-6 * exact,
            "{}",
            r.value_mm2
        );
        let (floor, _) = floor_over_pool(&r, &task, &c, &[0, 1, 2], 10.0);
        assert!(floor <= exact * (1.0 + 1e-12));
        assert!(r.weights[1] > 0.999);
    }

    /// Two unknowns, each seen by one candidate alone (information 1 each), task `M = I`:
    /// the optimum splits the postures evenly, `phi* = 2 / (N / 2)`; a third candidate that
    /// sees both at half the information is never better.
    #[test]
    fn two_unknowns_split_the_postures() {
        let jt = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.5, 0.0, 1.0, 0.5]);
        let slots = [(0, 1), (1, 1), (2, 1)];
        let c = Candidates::gather(&jt, &slots);
        let base = DMatrix::<Real>::identity(2, 2) * 1e-9;
        let task = DMatrix::<Real>::identity(2, 2);
        let n = 20.0;
        let r = relax(&base, &c, &task, n, None, 5000, 1e-10).expect("relax");
        let exact = 2.0 / (n / 2.0);
        assert!(
            (r.value_mm2 - exact).abs() < 1e-5 * exact,
            "{}",
            r.value_mm2
        );
        assert!((r.weights[0] - 0.5).abs() < 1e-3 && (r.weights[1] - 0.5).abs() < 1e-3);
        let (floor, _) = floor_over_pool(&r, &task, &c, &[0, 1, 2], n);
        assert!(
            floor <= exact * (1.0 + 1e-12) && floor > 0.99 * exact,
            "{floor}"
        );
    }
}
