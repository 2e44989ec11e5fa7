//! What to measure: the postures that identify an arm best for a task, chosen before anything
//! is measured, with the task's predicted uncertainty after each posture.
//!
//! **The pool.** For every nest and sphere (at its nominal position in the artefacts file),
//! `pool_per_target` candidate postures are reached by inverse kinematics on the nominal
//! machine from random operator-like starts over the joint ranges (each limited to
//! +-170 deg, as [`super::simulate`] does), so that elbow up and down and the wrist turned
//! either way all occur; a posture is kept only when every joint is at least
//! [`END_STOP_CLEARANCE_DEG`] from its end stops. A sphere's candidates touch it in random
//! directions that keep the stylus above its stem (`u_z >= -0.5`).
//!
//! **The information.** The information of a set of postures is what `identify` would have
//! at the nominal machine: every row's whitened Jacobian ([`Problem`], the same columns, the
//! same noise model: probing noise plus the encoders' through the joint Jacobian), summed as
//! `J^T J`, plus the calibrated lengths' rows, plus the prior's information on every machine
//! parameter ([`PriorOptions`] at its stated scale), plus the rows already measured
//! (sequential design). The unknowns are `identify`'s for these rows: the same candidates
//! and exact gauge ([`super::run`]'s setup), the target centres unknown (as in
//! `identify` with positions left out of the artefacts file, unless `positions_known`).
//! The centres carry a regularisation of [`CENTRE_PRIOR_MM`] so that the inverse exists
//! before a target has rows; it is 1e10 times weaker than one seated posture. The curve's
//! figures are from the exact inverse of the information after each posture; only the
//! choice uses the rank updates (refreshed every [`REFRESH_EVERY`] postures).
//!
//! **The criterion: the task's mean variance over the working volume (an A-optimal
//! criterion weighted by the task), not D-optimality.** A point's variance at a posture `q`
//! is `tr(A_q C A_q^T)` with `A_q` the parameter Jacobian of the forward kinematics and `C`
//! the posterior covariance; its mean over `task_postures` random operator-like postures is
//! `tr(C M)`, `M = mean A_q^T A_q / 3` (per axis). A length of `L` between two postures (the
//! second reached from the first, as an operator carries the probe along a bar) has
//! variance `g^T C g`, and the mean is again `tr(C M)` with `M = mean g g^T`. Why this and
//! not D-optimality (`det H`, FIGAROH's choice): D-optimality rewards information on every
//! unknown alike, the nest centres and the parameters a task never feels (a probe component
//! along the last axis, a twist the task's postures barely turn) as much as the ones it
//! does, and it is not in the task's units, so it cannot say when to stop. `tr(C M)` is
//! what the user asks for, in mm^2; and it is linear in `C`, so the reduction a candidate
//! brings has a closed form: for whitened rows `J` (1 or 3 of them), with `P = J C`,
//! `S = I + P J^T`, the reduction is `tr(S^-1 P M P^T)`. The mean rather than the largest
//! value over the volume: the largest is not linear in `C` (it would need the whole volume
//! evaluated per candidate) and is dominated by a few postures at the edge of reach; the
//! mean is the typical measurement's. The largest, `identify`'s figures, are reported too.
//!
//! **Greedy with rank updates.** Each step chooses the candidate with the largest reduction
//! and updates, for every candidate, `P = J C` and `Q = P M` by the chosen one's rank-1 or
//! rank-3 change of `C` (`C' = C - U^T S^-1 U`, `U = J* C`): `O(n)` per candidate and step
//! instead of `O(n^2)`, so 60 postures from 5,000 candidates per target take seconds.
//! Greedy is myopic where a posture alone says nothing: a nest's first posture only fixes
//! its centre, a sphere's first three only its centre. So every target without rows first
//! gets one (nest) or three (sphere) of its candidates, then the one that helps most among
//! its own, which also gives every target the rows `identify` needs of it (2 and 4); then
//! the greedy runs over all candidates until `postures` or the target uncertainty. An
//! exchange pass after it (Fedorov's: each chosen posture taken out and replaced by the
//! candidate that helps most then) was tried and improved the figure by less than 1 % on
//! both virtual arms: greedy is near the optimum of this criterion, and the exchange is not
//! run.
//!
//! The same reductions drawn for random operator-like postures (the pool in random order,
//! the targets in turn, as `simulate-artefacts` seats its nests) give the comparison curve.

use super::model::{Problem, Unknown};
use super::observe::{self, describe};
use super::prior::{Prior, PriorOptions};
use super::run::{design_setup, IdentifyOptions};
use super::solve::r_from_normal;
use super::uncertainty::point_and_length_std;
use super::{Artefacts, IdentifyError, NoiseModel, ObsKind, Observation, TargetKind};
use crate::conventions::{deg_to_rad, Real};
use crate::kinematics::{solve_position, IkOptions, Param, ParamColumns};
use crate::machine::Machine;
use crate::standards::simulate::{clear_of_end_stops, END_STOP_CLEARANCE_DEG};
use nalgebra::{DMatrix, Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use thiserror::Error;

/// The regularisation of an unknown target centre before it has rows, mm (one standard
/// deviation): 1 m, 1e10 times weaker (in information) than one posture seated with 10 um
/// noise, so it changes no prediction once the target has rows (and mild enough that the
/// rank updates of the first postures at a target lose no digits that matter).
pub const CENTRE_PRIOR_MM: Real = 1e3;

/// The greedy's `J C` and `J C M` of every candidate are computed afresh from the exact
/// covariance after this many rank updates (and after the first rows of the targets), so
/// that no round-off accumulates.
const REFRESH_EVERY: usize = 10;

/// The most postures a design chooses.
pub const MAX_DESIGN_POSTURES: usize = 5_000;

/// The most candidates per target.
pub const MAX_POOL_PER_TARGET: usize = 50_000;

/// Random starts tried per candidate before it is given up (a posture out of reach from
/// them, or only near an end stop).
const IK_TRIES: usize = 12;

/// A target whose pool holds fewer than this fraction of the candidates asked for is
/// barely in reach: the design refuses it rather than measure at the edge of reach.
const MIN_POOL_FRACTION: Real = 0.05;

/// The task whose uncertainty is minimised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Task {
    /// A measured point: the mean per-axis variance over the working volume.
    Point,
    /// A measured length of `length_mm` between two postures.
    Length {
        /// The length, mm.
        length_mm: Real,
    },
}

/// When the design stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stop {
    /// After this many postures (the ones already measured not counted).
    Postures(usize),
    /// When the task's predicted standard uncertainty reaches `std_mm`, or after
    /// `max_postures`.
    TargetStd {
        /// The target, mm.
        std_mm: Real,
        /// The most postures.
        max_postures: usize,
    },
}

/// Options of [`design`].
#[derive(Debug, Clone, PartialEq)]
pub struct DesignOptions {
    /// When to stop.
    pub stop: Stop,
    /// The task.
    pub task: Task,
    /// The noise model the rows are weighted by (as `identify` with this noise stated).
    pub noise: NoiseModel,
    /// The prior of the machine parameters (at its stated scale: a design cannot know the
    /// scale the data will show).
    pub prior: PriorOptions,
    /// Candidate postures per target.
    pub pool_per_target: usize,
    /// Postures of the working volume the task is averaged over.
    pub task_postures: usize,
    /// Random operator-like postures of the comparison curve (at least as many as designed).
    pub random_postures: usize,
    /// Treat the targets' positions as known in the identification (`identify` with the
    /// positions in the artefacts file), rather than solved for.
    pub positions_known: bool,
    /// Seed of the pool, the task's postures and the random comparison.
    pub seed: u64,
}

impl Default for DesignOptions {
    fn default() -> Self {
        DesignOptions {
            stop: Stop::Postures(60),
            task: Task::Point,
            noise: NoiseModel {
                instrument_mm: 0.005,
                encoder_arcsec: 2.0,
            },
            prior: PriorOptions {
                estimate_scale: false,
                ..PriorOptions::default()
            },
            pool_per_target: 2_000,
            task_postures: 200,
            random_postures: 120,
            positions_known: false,
            seed: 1,
        }
    }
}

/// Why a design failed.
#[derive(Debug, Error)]
pub enum DesignError {
    /// An option is invalid.
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// The artefacts cannot be designed for (a target without a position, out of reach).
    #[error("{0}")]
    BadArtefacts(String),
    /// The target uncertainty is not reached within the most postures.
    #[error(
        "the task's predicted standard uncertainty is {reached_mm:.4e} mm after {postures} \
         postures, above the target {target_mm:.4e} mm: these artefacts and this noise do not \
         reach it (what they leave unseen sets a floor); add artefacts or accept more"
    )]
    NotReached {
        /// The target, mm.
        target_mm: Real,
        /// What was reached, mm.
        reached_mm: Real,
        /// Postures chosen.
        postures: usize,
    },
    /// The information matrix is not positive definite (a computation failed).
    #[error("the design's information matrix is not positive definite ({0})")]
    Singular(String),
    /// From the identification's setup.
    #[error(transparent)]
    Identify(#[from] IdentifyError),
}

/// A design.
#[derive(Debug, Clone)]
pub struct Design {
    /// The chosen postures in the order chosen (nominal joint angles, rad): nest rows reach
    /// the nest's nominal centre, sphere rows touch the nominal sphere.
    pub postures: Vec<Observation>,
    /// The task's predicted standard uncertainty, mm, with the first `k` chosen postures
    /// (index `k`; index 0: the rows already measured and the prior alone).
    pub curve_mm: Vec<Real>,
    /// The same for random operator-like postures from the same pool, the targets in turn.
    pub random_curve_mm: Vec<Real>,
    /// The random postures, in order (for `simulate-artefacts` and the tests).
    pub random_postures: Vec<Observation>,
    /// Whether a target uncertainty was asked for and reached.
    pub reached: bool,
    /// Candidates found per target (artefact order).
    pub pool_sizes: Vec<usize>,
    /// What the designed rows (with those measured) leave unseen, in words.
    pub unseen: Vec<String>,
    /// The free unknowns, in the order of `covariance`.
    pub free: Vec<Unknown>,
    /// The predicted posterior covariance after the whole design (mm, rad).
    pub covariance: DMatrix<Real>,
    /// `identify`'s figures of that covariance: the largest point and 500 mm length standard
    /// uncertainty over postures spread across the joint ranges, mm.
    pub point_std_max_mm: Real,
    /// See `point_std_max_mm`.
    pub length_500_std_max_mm: Real,
}

/// Joint-range-limited random start, as an operator holds the arm.
fn random_start(m: &Machine, rng: &mut ChaCha8Rng) -> Vec<Real> {
    let lim = deg_to_rad(170.0);
    m.links()
        .iter()
        .map(|l| {
            let lo = l.min_rad.max(-lim);
            let hi = l.max_rad.min(lim);
            if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            }
        })
        .collect()
}

/// A random start clear of the end stops (the working volume's postures).
fn clear_start(m: &Machine, rng: &mut ChaCha8Rng) -> Vec<Real> {
    let mut q = random_start(m, rng);
    for _ in 0..100 {
        if clear_of_end_stops(m, &q) {
            break;
        }
        q = random_start(m, rng);
    }
    q
}

fn ik_options() -> IkOptions {
    IkOptions {
        tolerance_mm: 1e-9,
        max_iterations: 300,
        give_up_after: Some(20),
        ..IkOptions::default()
    }
}

/// One candidate posture reaching `p` from operator-like random starts, clear of the stops.
fn reach(m: &Machine, p: Vector3<Real>, rng: &mut ChaCha8Rng) -> Option<Vec<Real>> {
    let ik = ik_options();
    for _ in 0..IK_TRIES {
        let s = random_start(m, rng);
        if let Ok(sol) = solve_position(m, [p.x, p.y, p.z], &s, &ik) {
            if clear_of_end_stops(m, &sol.joints_rad) {
                return Some(sol.joints_rad);
            }
        }
    }
    None
}

/// A random touch direction on a sphere on a stem below it (`u_z >= -0.5`).
fn touch_direction(rng: &mut ChaCha8Rng) -> Vector3<Real> {
    loop {
        let v: Vector3<Real> = Vector3::from_fn(|_, _| rng.sample(StandardNormal));
        let n = v.norm();
        if n > 1e-9 && v.z / n >= -0.5 {
            return v / n;
        }
    }
}

/// The candidate postures of every target: `per_target` each, in a fixed order (each
/// candidate from its own random stream, so the pool does not depend on the threads).
pub fn candidate_pool(
    m: &Machine,
    artefacts: &Artefacts,
    per_target: usize,
    seed: u64,
) -> Result<Vec<Vec<Observation>>, DesignError> {
    let mut out = Vec::with_capacity(artefacts.targets.len());
    for (t, tg) in artefacts.targets.iter().enumerate() {
        let Some(c) = tg.position_mm.map(Vector3::from) else {
            return Err(DesignError::BadArtefacts(format!(
                "target `{}` has no position_mm: a design reaches every target by inverse \
                 kinematics, so give where it will stand (mm, in the arm's frame)",
                tg.name
            )));
        };
        let found: Vec<Option<Observation>> = (0..per_target)
            .into_par_iter()
            .map(|i| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(((t as u64) << 32) | i as u64);
                let (p, kind) = match tg.kind {
                    TargetKind::Nest => (c, ObsKind::Nest { target: t }),
                    TargetKind::Sphere { diameter_mm } => {
                        let rho = 0.5 * (diameter_mm + m.probe().ball_diameter_mm);
                        (
                            c + touch_direction(&mut rng) * rho,
                            ObsKind::Sphere { target: t },
                        )
                    }
                };
                reach(m, p, &mut rng).map(|q| Observation {
                    kind,
                    joints_rad: q,
                })
            })
            .collect();
        let found: Vec<Observation> = found.into_iter().flatten().collect();
        let least = ((per_target as Real * MIN_POOL_FRACTION).ceil() as usize).max(4);
        if found.len() < least {
            return Err(DesignError::BadArtefacts(format!(
                "target `{}` at [{:.1}, {:.1}, {:.1}] mm is out of the arm's reach, or reachable \
                 only within {END_STOP_CLEARANCE_DEG} deg of an end stop ({} of {per_target} \
                 candidate postures found)",
                tg.name,
                c.x,
                c.y,
                c.z,
                found.len()
            )));
        }
        out.push(found);
    }
    Ok(out)
}

/// The task's matrix `M` over the free unknowns (zero outside the machine's columns): the
/// task's mean variance is `tr(C M)`.
pub(crate) fn task_matrix(
    m: &Machine,
    free: &[Unknown],
    task: Task,
    n: usize,
    seed: u64,
) -> DMatrix<Real> {
    let cols: Vec<(usize, Param)> = free
        .iter()
        .enumerate()
        .filter_map(|(j, u)| match u {
            Unknown::Machine(p) => Some((j, *p)),
            _ => None,
        })
        .collect();
    let nf = free.len();
    let params: Vec<Param> = cols.iter().map(|(_, p)| *p).collect();
    let kernel = ParamColumns::new(m, &params);
    let np = params.len();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7A5C);
    let starts: Vec<(Vec<Real>, Vector3<Real>)> = (0..n)
        .map(|_| {
            let q = clear_start(m, &mut rng);
            let d: Vector3<Real> = Vector3::from_fn(|_, _| rng.sample(StandardNormal));
            (q, d)
        })
        .collect();
    let ik = IkOptions {
        tolerance_mm: 1e-3,
        max_iterations: 60,
        give_up_after: Some(10),
        ..IkOptions::default()
    };
    // each sample's vectors g (rows of the task's Jacobian), weighted
    let rows: Vec<Vec<(Real, Vec<Real>)>> = starts
        .par_iter()
        .map(|(qa, dir)| -> Vec<(Real, Vec<Real>)> {
            let mut ja = vec![Vector3::zeros(); np];
            let pa = kernel.eval(qa, &mut ja);
            match task {
                Task::Point => (0..3)
                    .map(|ax| (1.0 / 3.0, ja.iter().map(|c| c[ax]).collect()))
                    .collect(),
                Task::Length { length_mm } => {
                    let e = if dir.norm() > 0.0 {
                        dir.normalize()
                    } else {
                        Vector3::x()
                    };
                    let t = pa + e * length_mm;
                    let Ok(sol) = solve_position(m, [t.x, t.y, t.z], qa, &ik) else {
                        return Vec::new();
                    };
                    if !clear_of_end_stops(m, &sol.joints_rad) {
                        return Vec::new();
                    }
                    let mut jb = vec![Vector3::zeros(); np];
                    let pb = kernel.eval(&sol.joints_rad, &mut jb);
                    let u = (pa - pb).normalize();
                    vec![(
                        1.0,
                        ja.iter().zip(&jb).map(|(a, b)| (a - b).dot(&u)).collect(),
                    )]
                }
            }
        })
        .collect();
    let used = rows.iter().filter(|r| !r.is_empty()).count().max(1) as Real;
    let mut mm = DMatrix::zeros(nf, nf);
    for (w, g) in rows.iter().flatten() {
        for (a, (ja, _)) in cols.iter().enumerate() {
            for (b, (jb, _)) in cols.iter().enumerate() {
                mm[(*ja, *jb)] += w * g[a] * g[b] / used;
            }
        }
    }
    mm
}

/// The rows of every candidate and measured posture, whitened, at the nominal machine.
struct Rows {
    /// Free unknowns.
    n: usize,
    /// `J^T`, one column per residual row (n x rows), column-major: a row is contiguous.
    jt: DMatrix<Real>,
    /// Per observation: its first row and row count.
    at: Vec<(usize, usize)>,
}

impl Rows {
    fn row(&self, r: usize) -> &[Real] {
        &self.jt.as_slice()[r * self.n..(r + 1) * self.n]
    }
}

/// `tr(C M)`.
fn trace_product(c: &DMatrix<Real>, m: &DMatrix<Real>) -> Real {
    c.iter().zip(m.iter()).map(|(a, b)| a * b).sum()
}

fn dot(a: &[Real], b: &[Real]) -> Real {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Design the postures: see the module's documentation. `measured` are rows already
/// measured (sequential design; empty: none).
///
/// # Errors
/// [`DesignError::InvalidOption`], [`DesignError::BadArtefacts`] (a target without position
/// or out of reach), [`DesignError::NotReached`] (a target uncertainty beyond the most
/// postures), [`DesignError::Singular`], the identification setup's errors.
pub fn design(
    nominal: &Machine,
    artefacts: &Artefacts,
    measured: &[Observation],
    opts: &DesignOptions,
) -> Result<Design, DesignError> {
    let bad = |m: String| DesignError::InvalidOption(m);
    let (n_post, target) = match opts.stop {
        Stop::Postures(n) => (n, None),
        Stop::TargetStd {
            std_mm,
            max_postures,
        } => {
            if !(std_mm.is_finite() && std_mm > 0.0) {
                return Err(bad(format!(
                    "the target uncertainty must be a positive number of mm, got {std_mm}"
                )));
            }
            (max_postures, Some(std_mm))
        }
    };
    if n_post == 0 || n_post > MAX_DESIGN_POSTURES {
        return Err(bad(format!(
            "a design chooses 1 to {MAX_DESIGN_POSTURES} postures, got {n_post}"
        )));
    }
    if opts.pool_per_target < 4 || opts.pool_per_target > MAX_POOL_PER_TARGET {
        return Err(bad(format!(
            "4 to {MAX_POOL_PER_TARGET} candidates per target, got {}",
            opts.pool_per_target
        )));
    }
    if opts.task_postures == 0 {
        return Err(bad(
            "the task needs at least one posture of the volume".into()
        ));
    }
    if let Task::Length { length_mm } = opts.task {
        if !(length_mm.is_finite() && length_mm > 0.0) {
            return Err(bad(format!(
                "the task's length must be a positive number of mm, got {length_mm}"
            )));
        }
    }
    if artefacts.targets.is_empty() {
        return Err(DesignError::BadArtefacts(
            "the artefacts define no nest or sphere to measure".into(),
        ));
    }
    let pool = candidate_pool(nominal, artefacts, opts.pool_per_target, opts.seed)?;
    let pool_sizes: Vec<usize> = pool.iter().map(Vec::len).collect();
    let model_art = if opts.positions_known {
        artefacts.clone()
    } else {
        let mut a = artefacts.clone();
        for t in &mut a.targets {
            t.position_mm = None;
        }
        a
    };
    // every row: the measured ones, then the pool's, target by target
    let mut all: Vec<Observation> = measured.to_vec();
    for p in &pool {
        all.extend(p.iter().cloned());
    }
    let id_opts = IdentifyOptions {
        prior: opts.prior.clone(),
        noise: Some(opts.noise),
        ..IdentifyOptions::all(nominal.dof())
    };
    let setup = design_setup(nominal, &model_art, &all, &id_opts)?;
    let free = setup.candidates.clone();
    let n = free.len();
    let mut problem = Problem::new(
        &model_art,
        &all,
        free.clone(),
        setup.start.clone(),
        setup.r0,
        setup.has_instrument,
    );
    problem.set_kind_noise([opts.noise.instrument_mm; 3], opts.noise.encoder_arcsec)?;
    let x0 = problem.x0();
    let (_, j) = problem
        .eval(&x0)
        .ok_or_else(|| DesignError::Singular("the model cannot be evaluated".into()))?;
    let jt = j.transpose();
    let at: Vec<(usize, usize)> = (0..all.len())
        .map(|i| (problem.layout.offsets[i], problem.layout.sizes[i]))
        .collect();
    let length_rows: Vec<usize> = (all.len()..problem.layout.sizes.len())
        .map(|i| problem.layout.offsets[i])
        .collect();
    let rows = Rows { n, jt, at };
    // the information before any designed posture: prior, centre regularisation, lengths,
    // measured rows
    let prior = Prior::new(&free, |u| setup.start.get(u), &opts.prior);
    let mut h0 = DMatrix::<Real>::zeros(n, n);
    for (k, u) in free.iter().enumerate() {
        let w = prior.inv_tol[k];
        h0[(k, k)] += match u {
            Unknown::Machine(_) => w * w,
            _ => CENTRE_PRIOR_MM.powi(-2),
        };
    }
    let mut a_data = DMatrix::<Real>::zeros(n, n);
    let add_info = |a: &mut DMatrix<Real>, r: usize| {
        let row = rows.row(r);
        for p in 0..n {
            if row[p] == 0.0 {
                continue;
            }
            for q in 0..n {
                a[(p, q)] += row[p] * row[q];
            }
        }
    };
    for &r in &length_rows {
        add_info(&mut a_data, r);
    }
    for i in 0..measured.len() {
        let (r0, s) = rows.at[i];
        for r in r0..r0 + s {
            add_info(&mut a_data, r);
        }
    }
    let base_info = &h0 + &a_data;
    let c0 = base_info
        .clone()
        .cholesky()
        .ok_or_else(|| DesignError::Singular("prior and measured rows".into()))?
        .inverse();
    let mm = task_matrix(nominal, &free, opts.task, opts.task_postures, opts.seed);
    // candidates: index into `all` (after the measured rows)
    let cands: Vec<usize> = (measured.len()..all.len()).collect();
    let target_of = |i: usize| match all[i].kind {
        ObsKind::Nest { target } | ObsKind::Sphere { target } => Some(target),
        ObsKind::Point { .. } => None,
    };
    // the greedy state: P^T = C J^T and Q^T = M P^T per candidate row (n x rows)
    let first_row = rows.at[measured.len()].0;
    let cand_rows = rows.jt.ncols() - first_row - length_rows.len();
    let jc = rows.jt.columns(first_row, cand_rows).into_owned();
    let mut pt = &c0 * &jc;
    let mut qt = &mm * &pt;
    let mut h = base_info.clone();
    let mut used = vec![false; all.len()];
    let mut chosen: Vec<usize> = Vec::new();
    let mut curve = vec![trace_product(&c0, &mm).max(0.0).sqrt()];
    let inverse = |h: &DMatrix<Real>| -> Result<DMatrix<Real>, DesignError> {
        Ok(h.clone()
            .cholesky()
            .ok_or_else(|| DesignError::Singular("the chosen rows".into()))?
            .inverse())
    };
    let slot = |i: usize| (rows.at[i].0 - first_row, rows.at[i].1);
    let gain = |pt: &DMatrix<Real>, qt: &DMatrix<Real>, i: usize| -> Real {
        let (r0, s) = slot(i);
        let p = |r: usize| &pt.as_slice()[(r0 + r) * n..(r0 + r + 1) * n];
        let q = |r: usize| &qt.as_slice()[(r0 + r) * n..(r0 + r + 1) * n];
        let jr = |r: usize| &jc.as_slice()[(r0 + r) * n..(r0 + r + 1) * n];
        if s == 1 {
            let sden = 1.0 + dot(p(0), jr(0));
            dot(p(0), q(0)) / sden
        } else {
            let mut sm: Matrix3<Real> = Matrix3::identity();
            let mut v: Matrix3<Real> = Matrix3::zeros();
            for a in 0..3 {
                for b in 0..3 {
                    sm[(a, b)] += dot(p(a), jr(b));
                    v[(a, b)] = dot(p(a), q(b));
                }
            }
            match sm.try_inverse() {
                Some(si) => (si * v).trace(),
                None => 0.0,
            }
        }
    };
    // take candidate i: update every candidate's P and Q, and C
    // sign +1: add candidate i's rows to the information (-1 would take them out again)
    let take = |i: usize, pt: &mut DMatrix<Real>, qt: &mut DMatrix<Real>, sign: Real| {
        let (r0, s) = slot(i);
        let u: Vec<Vec<Real>> = (0..s)
            .map(|r| pt.column(r0 + r).iter().copied().collect())
            .collect();
        let um: Vec<Vec<Real>> = (0..s)
            .map(|r| qt.column(r0 + r).iter().copied().collect())
            .collect();
        let js: Vec<Vec<Real>> = (0..s)
            .map(|r| jc.column(r0 + r).iter().copied().collect())
            .collect();
        let mut sm = DMatrix::<Real>::identity(s, s);
        for a in 0..s {
            for b in 0..s {
                sm[(a, b)] += sign * dot(&u[a], &js[b]);
            }
        }
        let Some(si) = sm.try_inverse() else { return };
        pt.as_mut_slice()
            .par_chunks_mut(n)
            .zip(qt.as_mut_slice().par_chunks_mut(n))
            .for_each(|(p, q)| {
                // a = (P_row J*^T) S^-1
                let mut pj = [0.0; 3];
                for b in 0..s {
                    pj[b] = dot(p, &js[b]);
                }
                let mut a = [0.0; 3];
                for b in 0..s {
                    for k in 0..s {
                        a[b] += sign * pj[k] * si[(k, b)];
                    }
                }
                for b in 0..s {
                    if a[b] == 0.0 {
                        continue;
                    }
                    for (x, y) in p.iter_mut().zip(&u[b]) {
                        *x -= a[b] * y;
                    }
                    for (x, y) in q.iter_mut().zip(&um[b]) {
                        *x -= a[b] * y;
                    }
                }
            });
    };
    let needs = |t: usize| -> usize {
        if opts.positions_known {
            return 0;
        }
        let have = measured
            .iter()
            .filter(|o| matches!(o.kind, ObsKind::Nest { target } | ObsKind::Sphere { target } if target == t))
            .count();
        let need: usize = match artefacts.targets[t].kind {
            TargetKind::Nest => 2,
            TargetKind::Sphere { .. } => 4,
        };
        need.saturating_sub(have)
    };
    let seeds_needed: usize = (0..artefacts.targets.len()).map(needs).sum();
    if seeds_needed > n_post {
        return Err(bad(format!(
            "{n_post} postures are too few: every target needs its first rows (2 per nest, 4 per \
             sphere of unknown position), {seeds_needed} here"
        )));
    }
    let pick = |i: usize,
                pt: &mut DMatrix<Real>,
                qt: &mut DMatrix<Real>,
                h: &mut DMatrix<Real>,
                used: &mut Vec<bool>,
                chosen: &mut Vec<usize>,
                curve: &mut Vec<Real>,
                refresh: bool|
     -> Result<(), DesignError> {
        take(i, pt, qt, 1.0);
        used[i] = true;
        chosen.push(i);
        let (r0, s) = rows.at[i];
        for r in r0..r0 + s {
            add_info(h, r);
        }
        let c = inverse(h)?;
        curve.push(trace_product(&c, &mm).max(0.0).sqrt());
        if refresh || chosen.len() % REFRESH_EVERY == 0 {
            *pt = &c * &jc;
            *qt = &mm * &*pt;
        }
        Ok(())
    };
    let best = |pt: &DMatrix<Real>,
                qt: &DMatrix<Real>,
                used: &[bool],
                only: Option<usize>|
     -> Option<usize> {
        let scored: Vec<(usize, Real)> = cands
            .par_iter()
            .filter(|&&i| !used[i] && only.map_or(true, |t| target_of(i) == Some(t)))
            .map(|&i| (i, gain(pt, qt, i)))
            .collect();
        scored
            .into_iter()
            .filter(|(_, g)| g.is_finite())
            .fold(None, |b: Option<(usize, Real)>, (i, g)| match b {
                Some((_, bg)) if bg >= g => b,
                _ => Some((i, g)),
            })
            .map(|(i, _)| i)
    };
    // the first rows of each target: the first pool candidates but the last, then the best
    // of its own
    for t in 0..artefacts.targets.len() {
        let k = needs(t);
        if k == 0 {
            continue;
        }
        let mine: Vec<usize> = cands
            .iter()
            .copied()
            .filter(|&i| target_of(i) == Some(t))
            .take(k - 1)
            .collect();
        for i in mine {
            pick(
                i,
                &mut pt,
                &mut qt,
                &mut h,
                &mut used,
                &mut chosen,
                &mut curve,
                true,
            )?;
        }
        if let Some(i) = best(&pt, &qt, &used, Some(t)) {
            pick(
                i,
                &mut pt,
                &mut qt,
                &mut h,
                &mut used,
                &mut chosen,
                &mut curve,
                true,
            )?;
        }
    }
    let done = |curve: &[Real], k: usize| match target {
        Some(s) => curve.last().is_some_and(|v| *v <= s) || k >= n_post,
        None => k >= n_post,
    };
    while !done(&curve, chosen.len()) {
        let Some(i) = best(&pt, &qt, &used, None) else {
            break;
        };
        pick(
            i,
            &mut pt,
            &mut qt,
            &mut h,
            &mut used,
            &mut chosen,
            &mut curve,
            false,
        )?;
    }
    let reached = target.is_some_and(|s| curve.last().is_some_and(|v| *v <= s));
    if let (Some(s), false) = (target, reached) {
        return Err(DesignError::NotReached {
            target_mm: s,
            reached_mm: curve.last().copied().unwrap_or(Real::INFINITY),
            postures: chosen.len(),
        });
    }
    // the exact posterior of the design (no drift of the rank updates)
    let mut a_design = a_data.clone();
    for &i in &chosen {
        let (r0, s) = rows.at[i];
        for r in r0..r0 + s {
            add_info(&mut a_design, r);
        }
    }
    let h = &h0 + &a_design;
    let cov = h
        .clone()
        .cholesky()
        .ok_or_else(|| DesignError::Singular("the designed rows".into()))?
        .inverse();
    if let Some(last) = curve.last_mut() {
        *last = trace_product(&cov, &mm).max(0.0).sqrt();
    }
    // the random operator-like comparison: the pool in random order, the targets in turn
    let n_rand = opts.random_postures.max(chosen.len());
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x0BE2);
    let mut orders: Vec<Vec<usize>> = (0..artefacts.targets.len())
        .map(|t| {
            let mut v: Vec<usize> = cands
                .iter()
                .copied()
                .filter(|&i| target_of(i) == Some(t))
                .collect();
            for k in (1..v.len()).rev() {
                let j = rng.random_range(0..=k);
                v.swap(k, j);
            }
            v
        })
        .collect();
    let mut random_idx = Vec::with_capacity(n_rand);
    let mut t = 0;
    while random_idx.len() < n_rand && orders.iter().any(|o| !o.is_empty()) {
        if let Some(i) = orders[t].pop() {
            random_idx.push(i);
        }
        t = (t + 1) % orders.len();
    }
    let mut hr = base_info.clone();
    let mut random_curve = vec![trace_product(&c0, &mm).max(0.0).sqrt()];
    for &i in &random_idx {
        let (r0, s) = rows.at[i];
        for r in r0..r0 + s {
            add_info(&mut hr, r);
        }
        random_curve.push(trace_product(&inverse(&hr)?, &mm).max(0.0).sqrt());
    }
    // what the design leaves unseen: the data's own normal matrix, identify's words
    let design_rows: Vec<Observation> = measured
        .iter()
        .cloned()
        .chain(chosen.iter().map(|&i| all[i].clone()))
        .collect();
    let r = r_from_normal(&a_design);
    let sel = observe::select(&r, &free, x0.as_slice());
    let mut unseen = setup.gauge_words.clone();
    unseen.extend(
        describe(&sel, &model_art, &design_rows)
            .into_iter()
            .map(|w| w.replace("held at nominal", "kept near nominal by its prior")),
    );
    let prior_only: Vec<String> = free
        .iter()
        .enumerate()
        .filter(|(k, u)| {
            let w = prior.inv_tol[*k];
            u.is_machine() && w > 0.0 && cov[(*k, *k)].max(0.0).sqrt() * w >= 0.9
        })
        .map(|(_, u)| u.name(&model_art))
        .collect();
    if !prior_only.is_empty() {
        unseen.push(format!(
            "Seen only through the prior (the design narrows them by less than 10 %): {}.",
            prior_only.join(", ")
        ));
    }
    let (point_std_max_mm, length_500_std_max_mm) =
        point_and_length_std(nominal, &free, &cov, 500.0, 100, opts.seed);
    Ok(Design {
        postures: chosen.iter().map(|&i| all[i].clone()).collect(),
        curve_mm: curve,
        random_curve_mm: random_curve,
        random_postures: random_idx.iter().map(|&i| all[i].clone()).collect(),
        reached,
        pool_sizes,
        unseen,
        free,
        covariance: cov,
        point_std_max_mm,
        length_500_std_max_mm,
    })
}
