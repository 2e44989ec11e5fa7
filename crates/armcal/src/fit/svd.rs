//! A small, accurate singular value decomposition for the fits: one-sided Jacobi
//! (Hestenes' method) on the columns of an `m x p` matrix with few columns (`p <= 6` here).
//!
//! Why not nalgebra's SVD: nalgebra 0.34's Golub-Kahan SVD, called with `eps =
//! f64::EPSILON`, returned wrong singular values and vectors for the rank-deficient `2 x 3`
//! matrix of a two-point line (NIST's `lin2d9`), and its loss of accuracy for small singular
//! values is a known open issue (dimforge/nalgebra#1172). The fits need exactly those small
//! singular values: they decide collinear / coplanar / singular. One-sided Jacobi is short,
//! has no such special cases, and computes even the small singular values to high relative
//! accuracy; for the tiny matrices here its cost is negligible.

use nalgebra::{DMatrix, DVector};

/// `A = W V^T` with `W = U S` having orthogonal columns: the SVD of `A` without normalising
/// `U`.
#[derive(Debug, Clone)]
pub(crate) struct Svd {
    /// `A V`, `m x p`, orthogonal columns of norms `sigma`.
    pub w: DMatrix<f64>,
    /// The right singular vectors (columns), `p x p` orthogonal.
    pub v: DMatrix<f64>,
    /// The singular values (column norms of `w`), in no particular order.
    pub sigma: Vec<f64>,
}

/// Maximum number of sweeps; convergence takes well under ten for these sizes.
const MAX_SWEEPS: usize = 60;

/// The SVD of `a` (finite entries), or `None` if it failed to converge.
pub(crate) fn svd(a: &DMatrix<f64>) -> Option<Svd> {
    let (m, p) = a.shape();
    let mut w = a.clone();
    let mut v = DMatrix::<f64>::identity(p, p);
    let tol = f64::EPSILON * (m.max(1) as f64).sqrt();
    // A column this small is round-off from a zero singular value: leave it alone (it has
    // no meaningful direction to orthogonalise).
    let negligible = (f64::EPSILON * a.norm()).powi(2);
    let mut converged = false;
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for j in 0..p {
            for k in (j + 1)..p {
                let alpha = w.column(j).norm_squared();
                let beta = w.column(k).norm_squared();
                let gamma = w.column(j).dot(&w.column(k));
                if gamma == 0.0
                    || alpha <= negligible
                    || beta <= negligible
                    || gamma.abs() <= tol * (alpha * beta).sqrt()
                {
                    continue;
                }
                rotated = true;
                // The rotation that makes columns j and k orthogonal.
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + zeta.hypot(1.0));
                let c = 1.0 / t.hypot(1.0);
                let s = c * t;
                rotate(&mut w, j, k, c, s);
                rotate(&mut v, j, k, c, s);
            }
        }
        if !rotated {
            converged = true;
            break;
        }
    }
    if !converged || !w.iter().all(|x| x.is_finite()) {
        return None;
    }
    let sigma = (0..p).map(|k| w.column(k).norm()).collect();
    Some(Svd { w, v, sigma })
}

/// Columns `(j, k) <- (c x_j - s x_k, s x_j + c x_k)`.
fn rotate(x: &mut DMatrix<f64>, j: usize, k: usize, c: f64, s: f64) {
    for i in 0..x.nrows() {
        let (a, b) = (x[(i, j)], x[(i, k)]);
        x[(i, j)] = c * a - s * b;
        x[(i, k)] = s * a + c * b;
    }
}

impl Svd {
    /// Largest and smallest singular value.
    pub fn extremes(&self) -> (f64, f64) {
        let max = self.sigma.iter().fold(0.0_f64, |m, &s| m.max(s));
        let min = self.sigma.iter().fold(f64::INFINITY, |m, &s| m.min(s));
        (max, min)
    }

    /// The least-squares solution of `A x = b` (all singular values must be non-zero):
    /// `x = sum_k v_k (w_k . b) / sigma_k^2`.
    pub fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let p = self.v.ncols();
        let mut x = DVector::zeros(p);
        for k in 0..p {
            let coef = self.w.column(k).dot(b) / (self.sigma[k] * self.sigma[k]);
            x += self.v.column(k) * coef;
        }
        x
    }

    /// `(A^T A)^-1 = V S^-2 V^T` (all singular values must be non-zero).
    pub fn ata_inverse(&self) -> DMatrix<f64> {
        let p = self.v.ncols();
        let mut out = DMatrix::zeros(p, p);
        for k in 0..p {
            let vk = self.v.column(k);
            out += vk * vk.transpose() / (self.sigma[k] * self.sigma[k]);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn check(a: &DMatrix<f64>) -> Svd {
        let s = svd(a).unwrap();
        let p = a.ncols();
        // A = W V^T, V orthogonal, W's columns orthogonal
        let scale = a.norm().max(1e-300);
        assert!((&s.w * s.v.transpose() - a).norm() <= 1e-14 * scale);
        assert!((s.v.transpose() * &s.v - DMatrix::identity(p, p)).norm() < 1e-14);
        let wtw = s.w.transpose() * &s.w;
        for j in 0..p {
            for k in 0..p {
                if j != k {
                    assert!(wtw[(j, k)].abs() <= 1e-14 * scale * scale, "{wtw}");
                }
            }
        }
        s
    }

    fn sorted(mut v: Vec<f64>) -> Vec<f64> {
        v.sort_by(|a, b| b.total_cmp(a));
        v
    }

    #[test]
    fn random_matrices_reconstruct() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for &(m, p) in &[(3, 3), (10, 3), (50, 4), (7, 6), (2, 3), (1, 3), (5, 1)] {
            for _ in 0..20 {
                let a = DMatrix::from_fn(m, p, |_, _| rng.random_range(-100.0..100.0));
                check(&a);
            }
        }
    }

    #[test]
    fn known_singular_values_and_rank_deficiency() {
        // two opposite points: rank 1, the 2-point line of NIST lin2d9
        let d = [-13.595925000000001, -15.881, 0.0];
        let a = DMatrix::from_fn(2, 3, |i, j| if i == 0 { d[j] } else { -d[j] });
        let s = check(&a);
        let sv = sorted(s.sigma.clone());
        let expect = 2f64.sqrt() * (d[0] * d[0] + d[1] * d[1]).sqrt();
        assert!((sv[0] - expect).abs() < 1e-13 * expect, "{sv:?}");
        assert!(sv[1] < 1e-14 && sv[2] < 1e-14);
        // a diagonal-like matrix with a tiny singular value, found to relative accuracy
        let a = DMatrix::from_row_slice(
            4,
            3,
            &[
                1.0, 0.0, 0.0, //
                0.0, 1e-12, 0.0, //
                0.0, 0.0, 3.0, //
                0.0, 0.0, 0.0,
            ],
        );
        let sv = sorted(check(&a).sigma);
        assert!((sv[2] - 1e-12).abs() < 1e-26, "{sv:?}");
        assert_eq!(check(&DMatrix::zeros(3, 2)).sigma, vec![0.0, 0.0]);
    }

    #[test]
    fn solve_least_squares() {
        // overdetermined: the normal equations hold at the solution
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let a = DMatrix::from_fn(12, 4, |_, _| rng.random_range(-1.0..1.0));
        let b = DVector::from_fn(12, |_, _| rng.random_range(-1.0..1.0));
        let s = svd(&a).unwrap();
        let x = s.solve(&b);
        let g = a.transpose() * (&a * &x - &b);
        assert!(g.norm() < 1e-13, "{g}");
        let ata = a.transpose() * &a;
        assert!((s.ata_inverse() * ata - DMatrix::identity(4, 4)).norm() < 1e-12);
    }
}
