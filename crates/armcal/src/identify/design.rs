//! What to measure: the postures that identify an arm best for a task, chosen before anything
//! is measured, with the task's predicted uncertainty after each posture.
//!
//! **The pool.** For every nest and sphere (at its nominal position in the artefacts file),
//! `pool_per_target` candidate postures are reached by inverse kinematics on the nominal
//! machine from random starts over the joint ranges (each limited to +-170 deg, as
//! [`super::simulate`] does), so that elbow up and down and the wrist turned either way all
//! occur; a third of the starts are uniform (an operator's habit), a third follow the
//! arcsine law (more often near the ends of each range) and a third lie within 15 % of an
//! end, so that the pool also holds the postures an operator takes only when told to. A
//! posture is kept only when every joint is at least [`END_STOP_CLEARANCE_DEG`] from its end
//! stops. A sphere's candidates touch it in random directions that keep the stylus above its
//! stem (`u_z >= -0.5`). The random comparison has postures of its own, all from uniform
//! starts (what `simulate-artefacts` seats).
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
//! the greedy runs over all candidates until `postures` or the target uncertainty.
//!
//! **Refined by the relaxation and by exchange, and bounded** ([`super::design_relax`]).
//! Greedy is also myopic later: it takes the posture that helps most now and is left with
//! postures that repeat each other's information. Up to 600 postures, the design then
//! (1) solves the continuous relaxation (how much of each candidate an optimal design would
//! measure, by the multiplicative algorithm over the candidates that matter most at the
//! greedy design, with the pool's others added while any would help more), (2) rounds it
//! to its heaviest candidates (every target's first rows among its own heaviest) and keeps
//! that set if it is better than the greedy's, (3) exchanges (Fedorov's: each chosen
//! posture taken out and replaced by the candidate that helps most then among those the
//! relaxation ran over, a target's first rows only by its own) until a pass changes nothing,
//! and (4) orders the set by the greedy among its own postures, so the curve is good at
//! every count. Steps (2) to (4) keep rank updates only for the candidates they look at,
//! so they cost a fraction of the greedy's own sweep over the pool. On the virtual ROMER and
//! 7-axis arm this lowers the figure at 60 postures by 2 to 3.5 % against the greedy alone.
//! The relaxation also proves a **floor** ([`Design::floor_mm`]): no set of as many
//! postures from the pool does better (every set is one of the relaxation's weightings;
//! convexity bounds them all from any weighting). The designs come within 3 to 5 % of it.
//!
//! The same reductions drawn for random operator-like postures (the pool in random order,
//! the targets in turn, as `simulate-artefacts` seats its nests) give the comparison curve.

use super::design_relax::{floor_over_pool, relax, Candidates};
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
    /// The floor: no set of as many postures from this pool (with the rows measured) has a
    /// lower predicted figure than this, mm (the continuous relaxation's bound, see
    /// [`crate::identify::design`]'s documentation); `None` when the relaxation was not
    /// run (more than 600 postures) or failed.
    pub floor_mm: Option<Real>,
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

/// How a candidate's inverse kinematics is started: the pool mixes the three, so that it
/// holds the postures an operator takes by habit and the ones at the far ends of the joint
/// ranges that an operator reaches only when told to (which are the informative ones: a
/// joint seen over its whole range separates its errors from the others').
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StartFamily {
    /// Every joint uniform over its range (limited to +-170 deg), as `simulate-artefacts`
    /// seats its nests: the random operator-like postures of the comparison.
    Operator,
    /// Every joint by the arcsine law over its range: more often near either end.
    Spread,
    /// Every joint within [`EXTREME_FRACTION`] of its range from one end or the other.
    Extreme,
}

/// The fraction of a joint's range next to either end that [`StartFamily::Extreme`] starts
/// in.
const EXTREME_FRACTION: Real = 0.15;

/// The pool's start families, candidate `i` from `POOL_FAMILIES[i % 3]`.
const POOL_FAMILIES: [StartFamily; 3] = [
    StartFamily::Operator,
    StartFamily::Spread,
    StartFamily::Extreme,
];

/// Joint-range-limited random start of a family (each joint within +-170 deg).
fn random_start(m: &Machine, rng: &mut ChaCha8Rng, family: StartFamily) -> Vec<Real> {
    let lim = deg_to_rad(170.0);
    m.links()
        .iter()
        .map(|l| {
            let lo = l.min_rad.max(-lim);
            let hi = l.max_rad.min(lim);
            if hi <= lo {
                return lo;
            }
            let u: Real = rng.random_range(0.0..=1.0);
            let f = match family {
                StartFamily::Operator => u,
                StartFamily::Spread => 0.5 * (1.0 - (std::f64::consts::PI * u).cos()),
                StartFamily::Extreme => {
                    let v = EXTREME_FRACTION * u;
                    if rng.random_bool(0.5) {
                        v
                    } else {
                        1.0 - v
                    }
                }
            };
            lo + (hi - lo) * f
        })
        .collect()
}

/// A random start clear of the end stops (the working volume's postures).
fn clear_start(m: &Machine, rng: &mut ChaCha8Rng) -> Vec<Real> {
    let mut q = random_start(m, rng, StartFamily::Operator);
    for _ in 0..100 {
        if clear_of_end_stops(m, &q) {
            break;
        }
        q = random_start(m, rng, StartFamily::Operator);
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

/// One candidate posture reaching `p` from random starts of a family, clear of the stops.
fn reach(
    m: &Machine,
    p: Vector3<Real>,
    rng: &mut ChaCha8Rng,
    family: StartFamily,
) -> Option<Vec<Real>> {
    let ik = ik_options();
    for _ in 0..IK_TRIES {
        let s = random_start(m, rng, family);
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
/// candidate from its own random stream, so the pool does not depend on the threads), the
/// start families of [`POOL_FAMILIES`] in turn.
///
/// # Errors
/// [`DesignError::BadArtefacts`]: a target without a position, or out of reach.
pub fn candidate_pool(
    m: &Machine,
    artefacts: &Artefacts,
    per_target: usize,
    seed: u64,
) -> Result<Vec<Vec<Observation>>, DesignError> {
    pool_of(m, artefacts, per_target, seed, &POOL_FAMILIES, 0)
}

/// Random operator-like postures of every target (`per_target` each, fewer where some are
/// not reached): the comparison's, from their own random streams.
fn operator_postures(
    m: &Machine,
    artefacts: &Artefacts,
    per_target: usize,
    seed: u64,
) -> Result<Vec<Vec<Observation>>, DesignError> {
    pool_of(
        m,
        artefacts,
        per_target,
        seed,
        &[StartFamily::Operator],
        OPERATOR_STREAM,
    )
}

/// The random streams of [`operator_postures`] are the pool's with this bit set.
const OPERATOR_STREAM: u64 = 1 << 31;

/// `per_target` postures per target, candidate `i` started from `families[i % len]` with
/// the random stream `(t << 32) | stream | i`.
fn pool_of(
    m: &Machine,
    artefacts: &Artefacts,
    per_target: usize,
    seed: u64,
    families: &[StartFamily],
    stream: u64,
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
                rng.set_stream(((t as u64) << 32) | stream | i as u64);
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
                reach(m, p, &mut rng, families[i % families.len()]).map(|q| Observation {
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

    /// Add row `r`'s information `j j^T` to `a`.
    fn add_info(&self, a: &mut DMatrix<Real>, r: usize) {
        let row = self.row(r);
        for p in 0..self.n {
            if row[p] == 0.0 {
                continue;
            }
            for q in 0..self.n {
                a[(p, q)] += row[p] * row[q];
            }
        }
    }

    /// Add observation `i`'s rows.
    fn add_observation(&self, a: &mut DMatrix<Real>, i: usize) {
        let (r0, s) = self.at[i];
        for r in r0..r0 + s {
            self.add_info(a, r);
        }
    }
}

/// `tr(C M)`.
fn trace_product(c: &DMatrix<Real>, m: &DMatrix<Real>) -> Real {
    c.iter().zip(m.iter()).map(|(a, b)| a * b).sum()
}

fn dot(a: &[Real], b: &[Real]) -> Real {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn inverse(h: &DMatrix<Real>, what: &str) -> Result<DMatrix<Real>, DesignError> {
    Ok(h.clone()
        .cholesky()
        .ok_or_else(|| DesignError::Singular(what.into()))?
        .inverse())
}

/// The validated stop: the most postures, and the target uncertainty if one was asked.
fn check_options(
    artefacts: &Artefacts,
    opts: &DesignOptions,
) -> Result<(usize, Option<Real>), DesignError> {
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
    Ok((n_post, target))
}

/// Everything the choice works on: every row (measured, the pool's, the comparison's) at
/// the nominal machine, the unknowns, and the information before any designed posture.
struct Stage {
    /// Measured rows, then the pool's target by target, then the comparison's.
    all: Vec<Observation>,
    /// Index in `all` of the first comparison posture.
    first_operator: usize,
    /// The comparison's postures per target (counts).
    operator_sizes: Vec<usize>,
    /// Candidates found per target.
    pool_sizes: Vec<usize>,
    /// The artefacts as the identification sees them (positions left out unless known).
    model_art: Artefacts,
    setup: super::run::DesignSetup,
    free: Vec<Unknown>,
    prior: Prior,
    rows: Rows,
    x0: Vec<Real>,
    /// The prior's and the centres' information (diagonal).
    h0: DMatrix<Real>,
    /// The lengths' and the measured rows' information.
    a_data: DMatrix<Real>,
}

/// Refuse a design whose dense Jacobian (`rows` x `unknowns`, every candidate's rows) would
/// take more than [`MAX_JACOBIAN_BYTES`], rather than abort on the allocation.
fn check_jacobian_memory(
    artefacts: &Artefacts,
    opts: &DesignOptions,
    rows: usize,
    unknowns: usize,
) -> Result<(), DesignError> {
    let bytes = (rows as u128) * (unknowns as u128) * 8;
    if bytes <= MAX_JACOBIAN_BYTES {
        return Ok(());
    }
    Err(DesignError::InvalidOption(format!(
        "{} targets with {} candidate postures each: the design's Jacobian ({rows} rows of \
         {unknowns} unknowns) would need {:.1} GB of memory, more than the {:.1} GB it may \
         take; give fewer candidates per target (--candidates) or fewer targets",
        artefacts.targets.len(),
        opts.pool_per_target,
        bytes as Real / 1e9,
        MAX_JACOBIAN_BYTES as Real / 1e9
    )))
}

fn prepare(
    nominal: &Machine,
    artefacts: &Artefacts,
    measured: &[Observation],
    opts: &DesignOptions,
    n_post: usize,
) -> Result<Stage, DesignError> {
    // the random operator-like comparison: its own postures, enough for the targets in turn
    let n_rand = opts.random_postures.max(n_post);
    let per_target_rand = n_rand.div_ceil(artefacts.targets.len()) + 2;
    // before any inverse kinematics: at most 3 rows per posture, at least a centre per
    // target (unless known) and a parameter per joint as unknowns
    let most_rows = 3
        * (measured.len() + artefacts.targets.len() * (opts.pool_per_target + per_target_rand))
        + artefacts.lengths.len();
    let least_unknowns = nominal.dof()
        + if opts.positions_known {
            0
        } else {
            3 * artefacts.targets.len()
        };
    check_jacobian_memory(artefacts, opts, most_rows, least_unknowns)?;
    let pool = candidate_pool(nominal, artefacts, opts.pool_per_target, opts.seed)?;
    let pool_sizes: Vec<usize> = pool.iter().map(Vec::len).collect();
    let operator = operator_postures(nominal, artefacts, per_target_rand, opts.seed)?;
    let model_art = if opts.positions_known {
        artefacts.clone()
    } else {
        let mut a = artefacts.clone();
        for t in &mut a.targets {
            t.position_mm = None;
        }
        a
    };
    let mut all: Vec<Observation> = measured.to_vec();
    for p in &pool {
        all.extend(p.iter().cloned());
    }
    let first_operator = all.len();
    for p in &operator {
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
    check_jacobian_memory(artefacts, opts, problem.layout.n_residuals, n)?;
    problem.set_kind_noise([opts.noise.instrument_mm; 3], opts.noise.encoder_arcsec)?;
    let x0 = problem.x0();
    let (_, j) = problem
        .eval(&x0)
        .ok_or_else(|| DesignError::Singular("the model cannot be evaluated".into()))?;
    let rows = Rows {
        n,
        jt: j.transpose(),
        at: (0..all.len())
            .map(|i| (problem.layout.offsets[i], problem.layout.sizes[i]))
            .collect(),
    };
    let length_rows: Vec<usize> = (all.len()..problem.layout.sizes.len())
        .map(|i| problem.layout.offsets[i])
        .collect();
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
    for &r in &length_rows {
        rows.add_info(&mut a_data, r);
    }
    for i in 0..measured.len() {
        rows.add_observation(&mut a_data, i);
    }
    Ok(Stage {
        all,
        first_operator,
        operator_sizes: operator.iter().map(Vec::len).collect(),
        pool_sizes,
        model_art,
        setup,
        free,
        prior,
        rows,
        x0: x0.as_slice().to_vec(),
        h0,
        a_data,
    })
}

/// The greedy choice's state over a set of candidates: for every candidate row (columns of
/// `jc`), `P^T = C J^T` and `Q^T = M P^T` at the current covariance `C`, kept by rank
/// updates.
struct Greedy<'a> {
    rows: &'a Rows,
    /// The candidates (indices into the rows' observations).
    cands: Vec<usize>,
    /// The candidate rows' `J^T` (n x candidate rows).
    jc: DMatrix<Real>,
    /// Per observation: its first column in `jc` and its rows (`(0, 0)`: not a candidate
    /// here).
    slots: Vec<(usize, usize)>,
    mm: &'a DMatrix<Real>,
    pt: DMatrix<Real>,
    qt: DMatrix<Real>,
    /// The information before any designed posture.
    h0: DMatrix<Real>,
    /// The information of everything chosen so far.
    h: DMatrix<Real>,
    used: Vec<bool>,
    chosen: Vec<usize>,
    curve: Vec<Real>,
}

impl<'a> Greedy<'a> {
    /// The state before any designed posture: information `base`, covariance `c0`, the
    /// observations `cands` the candidates.
    fn over(
        rows: &'a Rows,
        cands: &[usize],
        mm: &'a DMatrix<Real>,
        base: &DMatrix<Real>,
        c0: &DMatrix<Real>,
    ) -> Self {
        let mut slots = vec![(0, 0); rows.at.len()];
        let cols: usize = cands.iter().map(|&i| rows.at[i].1).sum();
        let mut jc = DMatrix::<Real>::zeros(rows.n, cols);
        let mut at = 0;
        for &i in cands {
            let (r0, s) = rows.at[i];
            slots[i] = (at, s);
            for r in r0..r0 + s {
                jc.set_column(at, &rows.jt.column(r));
                at += 1;
            }
        }
        let pt = c0 * &jc;
        let qt = mm * &pt;
        Greedy {
            rows,
            cands: cands.to_vec(),
            jc,
            slots,
            mm,
            pt,
            qt,
            h0: base.clone(),
            h: base.clone(),
            used: vec![false; rows.at.len()],
            chosen: Vec::new(),
            curve: vec![trace_product(c0, mm).max(0.0).sqrt()],
        }
    }

    fn slot(&self, i: usize) -> (usize, usize) {
        self.slots[i]
    }

    /// The reduction of `tr(C M)` candidate `i` brings: `tr(S^-1 P M P^T)`.
    fn gain(&self, i: usize) -> Real {
        let n = self.rows.n;
        let (r0, s) = self.slot(i);
        let p = |r: usize| &self.pt.as_slice()[(r0 + r) * n..(r0 + r + 1) * n];
        let q = |r: usize| &self.qt.as_slice()[(r0 + r) * n..(r0 + r + 1) * n];
        let jr = |r: usize| &self.jc.as_slice()[(r0 + r) * n..(r0 + r + 1) * n];
        if s == 1 {
            return dot(p(0), q(0)) / (1.0 + dot(p(0), jr(0)));
        }
        let mut sm: Matrix3<Real> = Matrix3::identity();
        let mut v: Matrix3<Real> = Matrix3::zeros();
        for a in 0..s.min(3) {
            for b in 0..s.min(3) {
                sm[(a, b)] += dot(p(a), jr(b));
                v[(a, b)] = dot(p(a), q(b));
            }
        }
        match sm.try_inverse() {
            Some(si) => (si * v).trace(),
            None => 0.0,
        }
    }

    /// `tr(C M C F_i)`: the derivative of the criterion in candidate `i`'s weight.
    fn derivative(&self, i: usize) -> Real {
        let n = self.rows.n;
        let (r0, s) = self.slot(i);
        (r0..r0 + s)
            .map(|r| {
                dot(
                    &self.pt.as_slice()[r * n..(r + 1) * n],
                    &self.qt.as_slice()[r * n..(r + 1) * n],
                )
            })
            .sum()
    }

    /// Update every candidate's `P` and `Q` for candidate `i`'s rows added to the
    /// information: `C' = C - U^T S^-1 U`, `U = J_i C`, `S = I + U J_i^T`.
    fn take(&mut self, i: usize) {
        self.update(i, 1.0);
    }

    /// [`Self::take`] with the rows added (`sign` 1) or taken out again (`sign` -1):
    /// `C' = C - sign U^T S^-1 U`, `S = I + sign U J_i^T`.
    fn update(&mut self, i: usize, sign: Real) {
        let n = self.rows.n;
        let (r0, s) = self.slot(i);
        let col = |m: &DMatrix<Real>, r: usize| -> Vec<Real> {
            m.as_slice()[(r0 + r) * n..(r0 + r + 1) * n].to_vec()
        };
        let u: Vec<Vec<Real>> = (0..s).map(|r| col(&self.pt, r)).collect();
        let um: Vec<Vec<Real>> = (0..s).map(|r| col(&self.qt, r)).collect();
        let js: Vec<Vec<Real>> = (0..s).map(|r| col(&self.jc, r)).collect();
        let mut sm = DMatrix::<Real>::identity(s, s);
        for a in 0..s {
            for b in 0..s {
                sm[(a, b)] += sign * dot(&u[a], &js[b]);
            }
        }
        let Some(si) = sm.try_inverse() else { return };
        self.pt
            .as_mut_slice()
            .par_chunks_mut(n)
            .zip(self.qt.as_mut_slice().par_chunks_mut(n))
            .for_each(|(p, q)| {
                // a = (P_row J_i^T) S^-1
                let pj: Vec<Real> = js.iter().map(|j| dot(p, j)).collect();
                for b in 0..s {
                    let a: Real = sign * (0..s).map(|k| pj[k] * si[(k, b)]).sum::<Real>();
                    if a == 0.0 {
                        continue;
                    }
                    for (x, y) in p.iter_mut().zip(&u[b]) {
                        *x -= a * y;
                    }
                    for (x, y) in q.iter_mut().zip(&um[b]) {
                        *x -= a * y;
                    }
                }
            });
    }

    /// Choose candidate `i`: the rank update, its information, the curve's next figure
    /// from the exact inverse; `P` and `Q` afresh from it every [`REFRESH_EVERY`] postures
    /// (or when `refresh`).
    fn pick(&mut self, i: usize, refresh: bool) -> Result<(), DesignError> {
        self.take(i);
        self.used[i] = true;
        self.chosen.push(i);
        self.rows.add_observation(&mut self.h, i);
        let c = inverse(&self.h, "the chosen rows")?;
        self.curve.push(trace_product(&c, self.mm).max(0.0).sqrt());
        if refresh || self.chosen.len() % REFRESH_EVERY == 0 {
            self.pt = &c * &self.jc;
            self.qt = self.mm * &self.pt;
        }
        Ok(())
    }

    /// Fedorov's exchange: each chosen posture taken out and replaced by the candidate that
    /// helps most then, when that helps more than the posture itself (the first `fixed`,
    /// every target's first rows, only by a candidate of the same target, `target_of`);
    /// passes until one changes nothing (at most `passes`). Whether any changed.
    fn exchange(
        &mut self,
        target_of: &[Option<usize>],
        fixed: usize,
        passes: usize,
    ) -> Result<bool, DesignError> {
        let mut changed = false;
        for _ in 0..passes {
            let mut this_pass = false;
            for at in 0..self.chosen.len() {
                let i = self.chosen[at];
                self.update(i, -1.0);
                self.used[i] = false;
                let back = self.gain(i);
                let own = target_of[i];
                let best = if at < fixed {
                    self.best(&|j| target_of[j] == own)
                } else {
                    self.best(&|_| true)
                };
                let (j, g) = match best {
                    Some(j) => (j, self.gain(j)),
                    None => (i, back),
                };
                let keep = if g > back * (1.0 + 1e-9) { j } else { i };
                self.update(keep, 1.0);
                self.used[keep] = true;
                if keep != i {
                    self.chosen[at] = keep;
                    this_pass = true;
                }
            }
            // exact again: the information, the covariance, P and Q
            self.h = self.h0.clone();
            for &i in &self.chosen {
                self.rows.add_observation(&mut self.h, i);
            }
            let c = inverse(&self.h, "the exchanged rows")?;
            self.pt = &c * &self.jc;
            self.qt = self.mm * &self.pt;
            changed |= this_pass;
            if !this_pass {
                break;
            }
        }
        Ok(changed)
    }

    /// The unused candidate with the largest gain among those `allowed`.
    fn best(&self, allowed: &(dyn Fn(usize) -> bool + Sync)) -> Option<usize> {
        self.cands
            .par_iter()
            .filter(|&&i| !self.used[i] && allowed(i))
            .map(|&i| (i, self.gain(i)))
            .filter(|(_, g)| g.is_finite())
            .reduce_with(|a, b| {
                if b.1 > a.1 || (b.1 == a.1 && b.0 < a.0) {
                    b
                } else {
                    a
                }
            })
            .map(|(i, _)| i)
    }
}

/// What the choice needs of the targets and when it stops.
#[derive(Clone, Copy)]
struct Plan<'a> {
    /// Candidates: indices into `all`.
    cands: &'a [usize],
    /// The target of each observation of `all`.
    target_of: &'a [Option<usize>],
    /// First rows each target still needs.
    needs: &'a [usize],
    n_post: usize,
    target_std_mm: Option<Real>,
}

impl Plan<'_> {
    fn done(&self, g: &Greedy<'_>) -> bool {
        g.chosen.len() >= self.n_post
            || self
                .target_std_mm
                .is_some_and(|s| g.curve.last().is_some_and(|v| *v <= s))
    }
}

/// The greedy choice among the candidates `allowed`: every target's first rows (all but
/// one as they come, then the one that helps most among its own), then the posture that
/// helps most until the plan stops.
fn choose(
    g: &mut Greedy<'_>,
    plan: &Plan<'_>,
    allowed: &(dyn Fn(usize) -> bool + Sync),
) -> Result<(), DesignError> {
    for (t, &k) in plan.needs.iter().enumerate() {
        if k == 0 {
            continue;
        }
        let mine: Vec<usize> = plan
            .cands
            .iter()
            .copied()
            .filter(|&i| plan.target_of[i] == Some(t) && allowed(i))
            .take(k - 1)
            .collect();
        for i in mine {
            g.pick(i, true)?;
        }
        let own = |i: usize| plan.target_of[i] == Some(t) && allowed(i);
        if let Some(i) = g.best(&own) {
            g.pick(i, true)?;
        }
    }
    while !plan.done(g) {
        let Some(i) = g.best(allowed) else {
            break;
        };
        g.pick(i, false)?;
    }
    Ok(())
}

/// The most memory the design's dense Jacobian of every candidate's rows may take, bytes
/// (2 GB; it is held twice, as is and transposed). The shipped artefacts with 50,000
/// candidates per target take 0.4 GB; 300 nests with the default 2,000 would take 13 GB.
const MAX_JACOBIAN_BYTES: u128 = 2_000_000_000;

/// The most postures the relaxation refines (beyond, the greedy choice stands: the
/// relaxation's cost grows with the screened candidates, and the greedy's loss to the
/// optimum shrinks as postures outnumber the unknowns).
const MAX_REFINED_POSTURES: usize = 600;

/// Candidates screened into the relaxation per designed posture (at least
/// [`MIN_SCREENED`], at most [`MAX_SCREENED`]).
const SCREENED_PER_POSTURE: usize = 20;
const MIN_SCREENED: usize = 1_000;
const MAX_SCREENED: usize = 4_000;

/// Rounds of the relaxation that add the pool's candidates that would help more, and how
/// many each adds at most.
const COLUMN_ROUNDS: usize = 4;
const ADDED_PER_ROUND: usize = 300;

/// The relaxation's steps, and the duality gap (of `tr(C M)`) it may stop at.
const RELAX_ITERATIONS: usize = 300;
const RELAX_GAP: Real = 2e-3;

/// The refined choice: the relaxation over the candidates that matter most at the greedy
/// design, rounded to its `N` heaviest candidates (every target's first rows among its own
/// heaviest), ordered by the greedy among them. Returns the floor (mm^2), the rounded
/// set and the candidates the relaxation ran over (the screened ones and those added),
/// `None` when the relaxation fails.
fn relaxed_set(
    g: &Greedy<'_>,
    plan: &Plan<'_>,
    base: &DMatrix<Real>,
    postures: usize,
) -> Option<(Real, Vec<bool>, Vec<usize>)> {
    // the screening: the candidates that matter most at the greedy design (and its own),
    // as positions in `plan.cands`
    let mut scored: Vec<(usize, Real)> = plan
        .cands
        .par_iter()
        .enumerate()
        .map(|(k, &i)| (k, g.derivative(i)))
        .collect();
    scored.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let screened = (SCREENED_PER_POSTURE * postures).clamp(MIN_SCREENED, MAX_SCREENED);
    let mut own: Vec<usize> = scored.iter().take(screened).map(|(k, _)| *k).collect();
    let position: std::collections::HashMap<usize, usize> = plan
        .cands
        .iter()
        .enumerate()
        .map(|(k, &i)| (i, k))
        .collect();
    for i in &g.chosen {
        if let Some(&k) = position.get(i) {
            if !own.contains(&k) {
                own.push(k);
            }
        }
    }
    let pool_slots: Vec<(usize, usize)> = plan.cands.iter().map(|&i| g.slot(i)).collect();
    let pool = Candidates::gather(&g.jc, &pool_slots);
    let nn = postures as Real;
    // the relaxation, with the pool's candidates that would help more added (column
    // generation) until none would or the rounds run out; every round's floor holds
    let mut start: Option<Vec<Real>> = None;
    let mut floor = Real::NEG_INFINITY;
    let mut relaxed = None;
    for round in 0..COLUMN_ROUNDS {
        let r = relax(
            base,
            &pool.subset(&own),
            g.mm,
            nn,
            start.as_deref(),
            RELAX_ITERATIONS,
            RELAX_GAP,
        )?;
        let (f, d) = floor_over_pool(&r, g.mm, &pool, &own, nn);
        floor = floor.max(f);
        let own_max = own.iter().map(|&k| d[k]).fold(0.0, Real::max);
        let mut more: Vec<(usize, Real)> = d
            .iter()
            .enumerate()
            .filter(|(_, v)| **v > own_max)
            .map(|(k, v)| (k, *v))
            .collect();
        more.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        more.truncate(ADDED_PER_ROUND);
        let mut w = r.weights.clone();
        relaxed = Some(r);
        if more.is_empty() || round + 1 == COLUMN_ROUNDS {
            break;
        }
        let fresh_weight = 1.0 / (own.len() + more.len()) as Real;
        for (k, _) in more {
            own.push(k);
            w.push(fresh_weight);
        }
        start = Some(w);
    }
    let r = relaxed?;
    let keep: Vec<usize> = own.iter().map(|&k| plan.cands[k]).collect();
    // rounding: every target's first rows among its heaviest, then the heaviest overall
    let mut order: Vec<usize> = (0..keep.len()).collect();
    order.sort_by(|a, b| r.weights[*b].total_cmp(&r.weights[*a]).then(a.cmp(b)));
    let mut set = vec![false; g.used.len()];
    let mut count = 0;
    for (t, &need) in plan.needs.iter().enumerate() {
        for &o in order
            .iter()
            .filter(|&&o| plan.target_of[keep[o]] == Some(t))
            .take(need)
        {
            set[keep[o]] = true;
            count += 1;
        }
    }
    for &o in &order {
        if count >= postures {
            break;
        }
        if !set[keep[o]] {
            set[keep[o]] = true;
            count += 1;
        }
    }
    Some((floor, set, keep))
}

/// Exchange passes after the greedy choice or the relaxation's rounding, whichever is
/// better (at most this many).
const EXCHANGE_PASSES: usize = 3;

/// The refined choice: the postures (indices into the rows), the curve, the floor (mm).
struct Refined {
    chosen: Vec<usize>,
    curve: Vec<Real>,
    floor_mm: Option<Real>,
}

/// The refinement of the greedy choice `greedy` (as many postures): the relaxation's
/// rounding when it is better, then Fedorov's exchange, then the chosen set in the
/// greedy's order (so that the curve is the best among these postures at every count).
fn refine<'a>(
    greedy: Greedy<'a>,
    plan: &Plan<'_>,
    base: &DMatrix<Real>,
    fresh: &dyn Fn(&[usize]) -> Greedy<'a>,
) -> Result<Refined, DesignError> {
    let count = greedy.chosen.len();
    let fixed: usize = plan.needs.iter().sum();
    let same_count = Plan {
        n_post: count,
        ..*plan
    };
    let last = |g: &Greedy<'_>| g.curve.last().copied().unwrap_or(Real::INFINITY);
    let better = |a: &Greedy<'_>, b: &Greedy<'_>| {
        a.chosen.len() < b.chosen.len() || (a.chosen.len() == b.chosen.len() && last(a) < last(b))
    };
    let members = |set: &[bool]| -> Vec<usize> { (0..set.len()).filter(|&i| set[i]).collect() };
    // the set in the greedy's order, over its own postures alone (cheap: no other candidate)
    let ordered = |set: &[bool]| -> Result<Greedy<'a>, DesignError> {
        let mut g = fresh(&members(set));
        choose(&mut g, &same_count, &|i| set[i])?;
        Ok(g)
    };
    let mut floor_mm = None;
    let mut best = greedy;
    // the exchange looks among the candidates the relaxation ran over (those that matter
    // at these designs) or, without it, among all
    let mut exchange_pool: Vec<usize> = plan.cands.to_vec();
    if let Some((floor_mm2, set, keep)) = relaxed_set(&best, plan, base, count) {
        floor_mm = Some(floor_mm2.max(0.0).sqrt());
        let rounded = ordered(&set)?;
        if better(&rounded, &best) {
            best = rounded;
        }
        exchange_pool = keep;
    }
    let mut in_best = vec![false; best.used.len()];
    for &i in &best.chosen {
        in_best[i] = true;
    }
    let mut pool_set = vec![false; best.used.len()];
    for &i in exchange_pool.iter().chain(&best.chosen) {
        pool_set[i] = true;
    }
    let mut ex = fresh(&members(&pool_set));
    choose(&mut ex, &same_count, &|i| in_best[i])?;
    if ex.exchange(plan.target_of, fixed, EXCHANGE_PASSES)? {
        let mut set = vec![false; best.used.len()];
        for &i in &ex.chosen {
            set[i] = true;
        }
        let exchanged = ordered(&set)?;
        if better(&exchanged, &best) {
            best = exchanged;
        }
    }
    Ok(Refined {
        chosen: best.chosen,
        curve: best.curve,
        floor_mm,
    })
}

/// The random operator-like comparison: the comparison's postures, the targets in turn
/// (each its postures in order), and the curve they give.
fn random_comparison(
    stage: &Stage,
    base: &DMatrix<Real>,
    c0: &DMatrix<Real>,
    mm: &DMatrix<Real>,
    count: usize,
) -> Result<(Vec<usize>, Vec<Real>), DesignError> {
    let mut orders: Vec<std::ops::Range<usize>> = Vec::new();
    let mut at = stage.first_operator;
    for &s in &stage.operator_sizes {
        orders.push(at..at + s);
        at += s;
    }
    let mut idx = Vec::with_capacity(count);
    while idx.len() < count {
        let before = idx.len();
        for o in &mut orders {
            if idx.len() < count {
                idx.extend(o.next());
            }
        }
        if idx.len() == before {
            break;
        }
    }
    let mut h = base.clone();
    let mut curve = vec![trace_product(c0, mm).max(0.0).sqrt()];
    for &i in &idx {
        stage.rows.add_observation(&mut h, i);
        curve.push(
            trace_product(&inverse(&h, "the random rows")?, mm)
                .max(0.0)
                .sqrt(),
        );
    }
    Ok((idx, curve))
}

/// What the design leaves unseen, in words: the exact gauge, the data's own normal matrix
/// (identify's words), and the parameters seen only through the prior.
fn unseen_words(
    stage: &Stage,
    measured: &[Observation],
    chosen: &[usize],
    a_design: &DMatrix<Real>,
    cov: &DMatrix<Real>,
) -> Vec<String> {
    let design_rows: Vec<Observation> = measured
        .iter()
        .cloned()
        .chain(chosen.iter().map(|&i| stage.all[i].clone()))
        .collect();
    let r = r_from_normal(a_design);
    let sel = observe::select(&r, &stage.free, &stage.x0);
    let mut unseen = stage.setup.gauge_words.clone();
    unseen.extend(
        describe(&sel, &stage.model_art, &design_rows)
            .into_iter()
            .map(|w| w.replace("held at nominal", "kept near nominal by its prior")),
    );
    let prior_only: Vec<String> = stage
        .free
        .iter()
        .enumerate()
        .filter(|(k, u)| {
            let w = stage.prior.inv_tol[*k];
            u.is_machine() && w > 0.0 && cov[(*k, *k)].max(0.0).sqrt() * w >= 0.9
        })
        .map(|(_, u)| u.name(&stage.model_art))
        .collect();
    if !prior_only.is_empty() {
        unseen.push(format!(
            "Seen only through the prior (the design narrows them by less than 10 %): {}.",
            prior_only.join(", ")
        ));
    }
    unseen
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
    let (n_post, target_std_mm) = check_options(artefacts, opts)?;
    let stage = prepare(nominal, artefacts, measured, opts, n_post)?;
    let base = &stage.h0 + &stage.a_data;
    let c0 = inverse(&base, "prior and measured rows")?;
    let mm = task_matrix(
        nominal,
        &stage.free,
        opts.task,
        opts.task_postures,
        opts.seed,
    );
    let target_of: Vec<Option<usize>> = stage
        .all
        .iter()
        .map(|o| match o.kind {
            ObsKind::Nest { target } | ObsKind::Sphere { target } => Some(target),
            ObsKind::Point { .. } => None,
        })
        .collect();
    let needs: Vec<usize> = (0..artefacts.targets.len())
        .map(|t| {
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
        })
        .collect();
    let seeds_needed: usize = needs.iter().sum();
    if seeds_needed > n_post {
        return Err(DesignError::InvalidOption(format!(
            "{n_post} postures are too few: every target needs its first rows (2 per nest, 4 per \
             sphere of unknown position), {seeds_needed} here"
        )));
    }
    // the pool's candidates only: the comparison's postures (after `first_operator`) are
    // the random operator-like ones the design is compared with, not candidates of it
    let cands: Vec<usize> = (measured.len()..stage.first_operator).collect();
    if matches!(opts.stop, Stop::Postures(_)) && n_post > cands.len() {
        return Err(DesignError::InvalidOption(format!(
            "{n_post} postures from {} candidates in reach ({} per target asked): a posture is \
             chosen once, so ask for more candidates per target or fewer postures",
            cands.len(),
            opts.pool_per_target
        )));
    }
    let plan = Plan {
        cands: &cands,
        target_of: &target_of,
        needs: &needs,
        n_post,
        target_std_mm,
    };
    let fresh = |obs: &[usize]| Greedy::over(&stage.rows, obs, &mm, &base, &c0);
    // the greedy choice over every candidate
    let mut greedy = fresh(&cands);
    choose(&mut greedy, &plan, &|_| true)?;
    let Refined {
        chosen,
        mut curve,
        floor_mm,
    } = if greedy.chosen.len() <= MAX_REFINED_POSTURES {
        refine(greedy, &plan, &base, &fresh)?
    } else {
        Refined {
            chosen: greedy.chosen,
            curve: greedy.curve,
            floor_mm: None,
        }
    };
    let reached = target_std_mm.is_some_and(|s| curve.last().is_some_and(|v| *v <= s));
    if let (Some(s), false) = (target_std_mm, reached) {
        return Err(DesignError::NotReached {
            target_mm: s,
            reached_mm: curve.last().copied().unwrap_or(Real::INFINITY),
            postures: chosen.len(),
        });
    }
    // the exact posterior of the design (no drift of the rank updates)
    let mut a_design = stage.a_data.clone();
    for &i in &chosen {
        stage.rows.add_observation(&mut a_design, i);
    }
    let cov = inverse(&(&stage.h0 + &a_design), "the designed rows")?;
    if let Some(last) = curve.last_mut() {
        *last = trace_product(&cov, &mm).max(0.0).sqrt();
    }
    let n_rand = opts.random_postures.max(chosen.len());
    let (random_idx, random_curve) = random_comparison(&stage, &base, &c0, &mm, n_rand)?;
    let unseen = unseen_words(&stage, measured, &chosen, &a_design, &cov);
    let (point_std_max_mm, length_500_std_max_mm) =
        point_and_length_std(nominal, &stage.free, &cov, 500.0, 100, opts.seed);
    Ok(Design {
        postures: chosen.iter().map(|&i| stage.all[i].clone()).collect(),
        curve_mm: curve,
        random_curve_mm: random_curve,
        random_postures: random_idx.iter().map(|&i| stage.all[i].clone()).collect(),
        reached,
        pool_sizes: stage.pool_sizes,
        floor_mm,
        unseen,
        free: stage.free,
        covariance: cov,
        point_std_max_mm,
        length_500_std_max_mm,
    })
}
