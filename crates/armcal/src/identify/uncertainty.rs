//! How well the identification knows the arm: the covariance of the unknowns, what it leaves
//! on a measured point and a measured length, and Monte Carlo in the manner of GUM
//! Supplement 1.
//!
//! * Covariance: `C = (J^T J)^-1` of the whitened Jacobian with a noise model (the noise model
//!   is the statement of the noise); without one, `s^2 (J^T J)^-1` with `s^2` the residual
//!   variance per degree of freedom.
//! * A measured point: `u(P) = sqrt(lambda_max(J_P C J_P^T))` over the machine's free
//!   unknowns, the largest over postures drawn uniformly across the joint ranges.
//! * A measured 500 mm length between two postures a and b: `u(L) = sqrt(g^T C g)` with
//!   `g = e^T (J_a - J_b)`, `e` the unit vector from b to a; the largest over such pairs.
//! * Monte Carlo: the same postures and artefacts are re-simulated at the solution with the
//!   stated noise and identified again, `N` times in parallel; each unknown's standard
//!   deviation and 95 % interval (2.5 and 97.5 percentiles) are reported.

use super::model::{Problem, State, Unknown};
use super::prior::Prior;
use super::solve::{levenberg_marquardt_normal, LmOptions};
use super::{IdentifyError, NoiseModel, ObsKind, Observation};
use crate::conventions::{arcsec_to_rad, Real};
use crate::kinematics::{solve_position, Chain, IkOptions, ParamColumns};
use crate::machine::Machine;
use nalgebra::{DMatrix, DVector, Matrix3, SymmetricEigen, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// The machine-parameter rows and columns of a covariance of the free unknowns.
fn machine_block(
    free: &[Unknown],
    cov: &DMatrix<Real>,
) -> (Vec<crate::kinematics::Param>, DMatrix<Real>) {
    let idx: Vec<usize> = free
        .iter()
        .enumerate()
        .filter(|(_, u)| u.is_machine())
        .map(|(i, _)| i)
        .collect();
    let params = idx
        .iter()
        .filter_map(|i| match free[*i] {
            Unknown::Machine(p) => Some(p),
            _ => None,
        })
        .collect();
    let c = DMatrix::from_fn(idx.len(), idx.len(), |a, b| cov[(idx[a], idx[b])]);
    (params, c)
}

/// A factor `F` of a covariance matrix, `C = F F^T` (row-major in `f`).
struct Factor {
    f: Vec<Real>,
    /// Whether `F` is lower triangular (the Cholesky factor).
    lower: bool,
}

/// The Cholesky factor of `c`, or where `c` is only semi-definite (a pseudo-inverse's
/// covariance), `V sqrt(D)` of its eigen-decomposition (negative round-off taken as zero).
fn factor(c: &DMatrix<Real>) -> Factor {
    let n = c.nrows();
    match c.clone().cholesky() {
        Some(ch) => {
            let l = ch.l();
            Factor {
                f: (0..n * n).map(|i| l[(i / n, i % n)]).collect(),
                lower: true,
            }
        }
        None => {
            let e = SymmetricEigen::new(c.clone());
            Factor {
                f: (0..n * n)
                    .map(|i| e.eigenvectors[(i / n, i % n)] * e.eigenvalues[i % n].max(0.0).sqrt())
                    .collect(),
                lower: false,
            }
        }
    }
}

/// Random postures spread uniformly over the joint ranges (each limited to +-180 deg).
fn random_posture(m: &Machine, rng: &mut ChaCha8Rng) -> Vec<Real> {
    m.links()
        .iter()
        .map(|l| {
            let lo = l.min_rad.max(-std::f64::consts::PI);
            let hi = l.max_rad.min(std::f64::consts::PI);
            if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            }
        })
        .collect()
}

/// The largest standard uncertainty of a measured point (mm) and of a measured length of
/// `length_mm` (mm) that the covariance leaves, over `n` random postures (and pairs), the
/// pairs chosen on `m` itself ([`posture_pairs`], [`point_and_length_std_at`]).
pub fn point_and_length_std(
    m: &Machine,
    free: &[Unknown],
    cov: &DMatrix<Real>,
    length_mm: Real,
    n: usize,
    seed: u64,
) -> (Real, Real) {
    if free.iter().all(|u| !u.is_machine()) {
        return (0.0, 0.0);
    }
    point_and_length_std_at(m, free, cov, &posture_pairs(m, length_mm, n, seed))
}

/// A posture of the uncertainty's samples, and a second one a length away (none where that
/// length, in the drawn direction, is out of reach).
#[derive(Debug, Clone)]
pub struct PosturePair {
    /// The first posture, rad.
    pub a_rad: Vec<Real>,
    /// The second, rad.
    pub b_rad: Option<Vec<Real>>,
}

/// `n` random postures spread uniformly over the joint ranges of `m`, each with a second
/// posture `length_mm` away from it in a random direction, reached from the first by the
/// arm's own motion, as an operator carries the probe from one end of a bar to the other
/// (and a few times faster to solve than from a random posture). The draws come first, in
/// the order of one draw after the other (a posture, then a direction), then the inverse
/// kinematics on rayon's threads.
///
/// Chosen on the nominal arm, the pairs serve any identified one: there the two postures
/// lie `length_mm` apart to within the arm's departure from nominal (a millimetre or less,
/// which changes no uncertainty of a length by a measurable amount), so the pairs can be
/// found while the identification runs.
pub fn posture_pairs(m: &Machine, length_mm: Real, n: usize, seed: u64) -> Vec<PosturePair> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let samples: Vec<(Vec<Real>, Vector3<Real>)> = (0..n)
        .map(|_| {
            let qa = random_posture(m, &mut rng);
            let dir: Vector3<Real> = Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng));
            (qa, dir)
        })
        .collect();
    // the tip alone, with the bits of the columns' kernel
    let tip = ParamColumns::new(m, &[]);
    let (base_mm, reach_bound_mm) = Chain::new(m).reach_bound_mm();
    // a length of 500 mm to within a micrometre is plenty for its uncertainty; unreachable
    // targets are given up early
    let ik = IkOptions {
        tolerance_mm: 1e-3,
        max_iterations: 60,
        give_up_after: Some(10),
        ..IkOptions::default()
    };
    samples
        .into_par_iter()
        .map(|(qa, dir)| {
            let pa = tip.eval(&qa, &mut []);
            let b_rad = (dir.norm() > 0.0)
                .then(|| pa + dir.normalize() * length_mm)
                // beyond any posture's reach, the solver would give up: not tried
                .filter(|t| (t - base_mm).norm() <= reach_bound_mm)
                .and_then(|t| solve_position(m, [t.x, t.y, t.z], &qa, &ik).ok())
                .map(|sol| sol.joints_rad);
            PosturePair { a_rad: qa, b_rad }
        })
        .collect()
}

/// The largest standard uncertainty of a measured point (mm) at the first postures of
/// `pairs`, and of a measured length between the two of each pair (mm), that the covariance
/// of the free unknowns leaves on machine `m`.
pub fn point_and_length_std_at(
    m: &Machine,
    free: &[Unknown],
    cov: &DMatrix<Real>,
    pairs: &[PosturePair],
) -> (Real, Real) {
    let (params, c) = machine_block(free, cov);
    if params.is_empty() {
        return (0.0, 0.0);
    }
    // the columns of the machine's free parameters in one pass (the bits of `frames` and
    // `param_column`)
    let kernel = ParamColumns::new(m, &params);
    // C = F F^T: the variance of a point is then |(J F)^T e|^2 for a unit direction e, and
    // that of a length |F^T g|^2, without the products with C itself
    let np = params.len();
    let f = factor(&c);
    let first = |l: usize| if f.lower { l } else { 0 };
    pairs
        .par_iter()
        .map(|pair| {
            let mut ja = vec![Vector3::zeros(); np];
            let mut jb = vec![Vector3::zeros(); np];
            let pa = kernel.eval(&pair.a_rad, &mut ja);
            // S = (J F)(J F)^T, 3 x 3
            let mut s3 = Matrix3::zeros();
            for l in 0..np {
                let mut m_l = Vector3::zeros();
                for (k, col) in ja.iter().enumerate().skip(first(l)) {
                    m_l += col * f.f[k * np + l];
                }
                s3 += m_l * m_l.transpose();
            }
            let lmax = SymmetricEigen::new(s3)
                .eigenvalues
                .iter()
                .cloned()
                .fold(0.0, Real::max);
            let point = lmax.max(0.0).sqrt();
            let Some(qb) = &pair.b_rad else {
                return (point, 0.0);
            };
            let pb = kernel.eval(qb, &mut jb);
            let u = (pa - pb).normalize();
            let g: Vec<Real> = ja.iter().zip(&jb).map(|(a, b)| (a - b).dot(&u)).collect();
            // |F^T g|^2
            let var: Real = (0..np)
                .map(|l| {
                    let v: Real = (first(l)..np).map(|k| g[k] * f.f[k * np + l]).sum();
                    v * v
                })
                .sum();
            (point, var.max(0.0).sqrt())
        })
        .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)))
}

/// What a Monte Carlo trial re-simulates for each row: the true joints at the solution and
/// how seating/probing noise moves them.
struct RowTruth {
    q_true: Vec<Real>,
    /// Minimum-norm joint change per mm of ball displacement (N x 3); for spheres, the
    /// displacement is radial.
    jpinv: DMatrix<Real>,
    /// For point rows: the instrument's noise-free reading.
    point_mm: Option<Vector3<Real>>,
    radial: Option<Vector3<Real>>,
}

/// Monte Carlo of the identification: `n` trials, each re-simulating the data at the solution
/// `x_hat` with `noise` and solving again from `x_hat` with the same free unknowns. Returns one
/// solution vector per trial that converged. `progress` is called after each trial.
pub(crate) fn monte_carlo(
    problem: &Problem<'_>,
    x_hat: &DVector<Real>,
    prior: &Prior,
    noise: &NoiseModel,
    n: usize,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<DVector<Real>>, IdentifyError> {
    let s_hat: State = problem.state(x_hat)?;
    let m = &s_hat.machine;
    let chain = Chain::new(m);
    let (r_inst, _) = problem.instrument_rotation(&s_hat.inst_w);
    let ik = IkOptions::default();
    let truths: Vec<RowTruth> = problem
        .data
        .iter()
        .map(|o| -> Result<RowTruth, IdentifyError> {
            let (target, radial) = match o.kind {
                ObsKind::Point { .. } => (None, None),
                ObsKind::Nest { target } => (Some(s_hat.centres_mm[target]), None),
                ObsKind::Sphere { target } => {
                    let c = s_hat.centres_mm[target];
                    let p = Vector3::from(chain.fk(&o.joints_rad));
                    let u = (p - c).normalize();
                    let rho = match problem.artefacts.targets[target].kind {
                        super::TargetKind::Sphere { diameter_mm } => {
                            0.5 * (diameter_mm + m.probe().ball_diameter_mm)
                        }
                        super::TargetKind::Nest => 0.0,
                    };
                    (Some(c + u * rho), Some(u))
                }
            };
            let q_true = match target {
                Some(t) => solve_position(m, [t.x, t.y, t.z], &o.joints_rad, &ik)?.joints_rad,
                None => o.joints_rad.clone(),
            };
            let (p, j) = chain.joint_jacobian(&q_true);
            let jjt = &j * j.transpose();
            let jpinv: DMatrix<Real> = match jjt.try_inverse() {
                Some(inv) => {
                    let p = j.transpose() * inv;
                    DMatrix::from_fn(p.nrows(), 3, |a, b| p[(a, b)])
                }
                None => DMatrix::zeros(q_true.len(), 3),
            };
            let point_mm = match o.kind {
                ObsKind::Point { .. } => Some(if problem.has_instrument {
                    r_inst * p + s_hat.inst_t
                } else {
                    p
                }),
                _ => None,
            };
            Ok(RowTruth {
                q_true,
                jpinv,
                point_mm,
                radial,
            })
        })
        .collect::<Result<_, _>>()?;
    let s_enc = arcsec_to_rad(noise.encoder_arcsec);
    let s_probe = noise.instrument_mm;
    // each trial stops as the identification does, within `step_sigma` of its own minimum
    // (which adds 0.125 % in quadrature to the spread at 0.05 sigma: nothing measurable over
    // any number of trials one would run)
    let lm = LmOptions {
        max_iterations: 30,
        ..super::run::lm_options()
    };
    let results: Vec<Option<DVector<Real>>> = (0..n)
        .into_par_iter()
        .map(|trial| {
            let mut rng =
                ChaCha8Rng::seed_from_u64(seed.wrapping_add(0x9E37_79B9 * trial as u64 + 1));
            let mut gauss = |s: Real| -> Real {
                if s > 0.0 {
                    let z: Real = StandardNormal.sample(&mut rng);
                    z * s
                } else {
                    0.0
                }
            };
            let data: Vec<Observation> = problem
                .data
                .iter()
                .zip(&truths)
                .map(|(o, t)| {
                    let mut q = t.q_true.clone();
                    let kind = match (&o.kind, t.point_mm) {
                        (ObsKind::Point { .. }, Some(p)) => ObsKind::Point {
                            point_mm: [
                                p.x + gauss(s_probe),
                                p.y + gauss(s_probe),
                                p.z + gauss(s_probe),
                            ],
                        },
                        (k, _) => {
                            let d = match t.radial {
                                Some(u) => u * gauss(s_probe),
                                None => {
                                    Vector3::new(gauss(s_probe), gauss(s_probe), gauss(s_probe))
                                }
                            };
                            let dq = &t.jpinv * d;
                            for (qi, dqi) in q.iter_mut().zip(dq.iter()) {
                                *qi += dqi;
                            }
                            k.clone()
                        }
                    };
                    for qi in q.iter_mut() {
                        *qi += gauss(s_enc);
                    }
                    Observation {
                        kind,
                        joints_rad: q,
                    }
                })
                .collect();
            let mut artefacts = problem.artefacts.clone();
            for l in artefacts.lengths.iter_mut() {
                let d = (s_hat.centres_mm[l.between[0]] - s_hat.centres_mm[l.between[1]]).norm();
                l.length_mm = d + gauss(l.std_mm);
            }
            let trial_problem = Problem {
                artefacts: &artefacts,
                data: &data,
                free: problem.free.clone(),
                base: problem.base.clone(),
                r0: problem.r0,
                has_instrument: problem.has_instrument,
                layout: problem.layout.clone(),
                weights: problem.weights.clone(),
            };
            // the prior is a set of pseudo-observations of the truth (here the solution):
            // redrawn with their tolerances, so the trials' spread is the posterior's
            let trial_prior = Prior {
                mean: prior
                    .mean
                    .iter()
                    .zip(&prior.inv_tol)
                    .enumerate()
                    .map(|(k, (m, w))| {
                        if *w > 0.0 {
                            x_hat[k] + gauss(1.0 / w)
                        } else {
                            *m
                        }
                    })
                    .collect(),
                inv_tol: prior.inv_tol.clone(),
            };
            let out = levenberg_marquardt_normal(
                |x| {
                    let (r, ne) = trial_problem.normal_equations(x)?;
                    Some((trial_prior.extend(r, x), trial_prior.add_to(ne, x)))
                },
                |x| Some(trial_prior.extend(trial_problem.residuals(x)?, x)),
                x_hat.clone(),
                &lm,
            )
            .filter(|s| s.converged)
            .map(|s| s.x);
            progress();
            out
        })
        .collect();
    Ok(results.into_iter().flatten().collect())
}

/// Standard deviation and the 2.5 and 97.5 percentiles of each unknown over the trials.
pub fn summarise(trials: &[DVector<Real>], n: usize) -> Vec<(Real, Real, Real)> {
    (0..n)
        .map(|k| {
            let mut v: Vec<Real> = trials.iter().map(|x| x[k]).collect();
            let len = v.len().max(1) as Real;
            let mean = v.iter().sum::<Real>() / len;
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<Real>() / (len - 1.0).max(1.0);
            v.sort_by(|a, b| a.total_cmp(b));
            let pick = |p: Real| -> Real {
                if v.is_empty() {
                    return Real::NAN;
                }
                let i = ((v.len() - 1) as Real * p).round() as usize;
                v[i.min(v.len() - 1)]
            };
            (var.sqrt(), pick(0.025), pick(0.975))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{LinkParam, Param};
    use crate::test_machines::romer_like;

    /// A covariance of `n` unknowns of rank `rank` (a random `n x rank` factor squared), with
    /// standard uncertainties of about `scale`.
    fn covariance(n: usize, rank: usize, scale: Real, seed: u64) -> DMatrix<Real> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let g = DMatrix::from_fn(n, rank, |_, _| {
            let v: Real = StandardNormal.sample(&mut rng);
            scale * v
        });
        &g * g.transpose()
    }

    /// `F F^T = C` for a definite covariance (Cholesky, lower triangular) and for a
    /// semi-definite one (the eigen route), to round-off (`1e-12` of the largest entry).
    #[test]
    fn factor_reproduces_the_covariance() {
        for (rank, lower) in [(12, true), (7, false)] {
            let c = covariance(12, rank, 1e-3, 5);
            let f = factor(&c);
            assert_eq!(f.lower, lower, "rank {rank}");
            let fm = DMatrix::from_row_slice(12, 12, &f.f);
            let err = (&fm * fm.transpose() - &c).amax();
            assert!(err <= 1e-12 * c.amax(), "rank {rank}: {err:e}");
        }
    }

    /// The point and length uncertainties equal their definition computed the plain way
    /// (`max sqrt(eig(J C J^T))` over the sampled postures, `max sqrt(g^T C g)` over the
    /// lengths, with the same samples and the same IK), to `1e-10` relative, for a definite
    /// and a semi-definite covariance.
    #[test]
    fn point_and_length_match_the_plain_products() {
        let m = romer_like();
        let params: Vec<Param> = (0..m.dof())
            .flat_map(|k| {
                [
                    Param::Link(k, LinkParam::A),
                    Param::Link(k, LinkParam::DAlpha),
                ]
            })
            .collect();
        let free: Vec<Unknown> = params.iter().map(|p| Unknown::Machine(*p)).collect();
        let n = free.len();
        for rank in [n, n - 4] {
            let cov = covariance(n, rank, 2e-3, 11);
            let (samples, length_mm, seed) = (40, 500.0, 9);
            let (point, length) = point_and_length_std(&m, &free, &cov, length_mm, samples, seed);
            // the plain way
            let chain = Chain::new(&m);
            let jac = |q: &[Real]| {
                let (tip, cols) = crate::kinematics::param_jacobian(&m, &chain, q, &params);
                (tip, DMatrix::from_fn(3, n, |i, k| cols[k][i]))
            };
            let ik = IkOptions {
                tolerance_mm: 1e-3,
                max_iterations: 60,
                give_up_after: Some(10),
                ..IkOptions::default()
            };
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let (mut p_ref, mut l_ref): (Real, Real) = (0.0, 0.0);
            let mut reached = 0;
            for _ in 0..samples {
                let qa = random_posture(&m, &mut rng);
                let dir: Vector3<Real> = Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng));
                let (pa, ja) = jac(&qa);
                let s = &ja * &cov * ja.transpose();
                let s3 = Matrix3::from_fn(|i, k| s[(i, k)]);
                let lmax = SymmetricEigen::new(s3).eigenvalues.max();
                p_ref = p_ref.max(lmax.max(0.0).sqrt());
                let target = pa + dir.normalize() * length_mm;
                let Ok(sol) = solve_position(&m, [target.x, target.y, target.z], &qa, &ik) else {
                    continue;
                };
                reached += 1;
                let (pb, jb) = jac(&sol.joints_rad);
                let u = (pa - pb).normalize();
                let g = (ja - jb).transpose() * u;
                l_ref = l_ref.max((g.transpose() * &cov * &g)[0].max(0.0).sqrt());
            }
            assert!(
                reached > samples / 2,
                "{reached} of {samples} lengths reached"
            );
            assert!(point > 0.0 && length > 0.0);
            assert!(
                (point / p_ref - 1.0).abs() < 1e-10,
                "{point:e} against {p_ref:e}"
            );
            assert!(
                (length / l_ref - 1.0).abs() < 1e-10,
                "{length:e} against {l_ref:e}"
            );
        }
    }
}
