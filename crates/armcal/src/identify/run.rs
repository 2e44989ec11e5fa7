//! The identification from start to end: checks, start values, the choice of unknowns, the
//! solution, the statistics.

use super::model::{kind_index, ParamSelection, Problem, State, Unknown, Whiten};
use super::observe::{self, describe};
use super::prior::{Prior, PriorOptions};
use super::solve::{
    levenberg_marquardt_normal_from, r_from_normal, singular_values, spd_inverse, svd_square,
    LmNormalResult, LmOptions, NormalEquations,
};
use super::uncertainty::{
    monte_carlo, point_and_length_std_at, posture_pairs, summarise, PosturePair,
};
use super::{
    Artefacts, BadRow, DataKind, DownWeighted, Identification, IdentifyError, KindNoise,
    NoiseModel, NoiseReport, ObsKind, Observation, ParamReport, ResidualGroup, RowResidual,
    SolverReport, TargetKind,
};
use crate::calib::model::rigid_alignment;
use crate::conventions::{rad_to_deg, Real};
use crate::fit;
use crate::kinematics::{Chain, LinkParam, Param};
use crate::machine::{Machine, Pose};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use std::collections::BTreeMap;

/// Plausibility limits of an identification (exceeding one is an error, not a result).
pub mod limits {
    use crate::conventions::Real;
    /// Largest believable residual RMS, mm: an arm that misses by more than this after a full
    /// identification is the wrong machine or the data are garbage (real arms reach
    /// micrometres to a few tenths of a millimetre; a robot held by hand, about 0.5 mm).
    pub const RESIDUAL_RMS_MM: Real = 5.0;
    /// Largest believable change of a length parameter, mm.
    pub const LENGTH_CHANGE_MM: Real = 50.0;
    /// Largest believable change of an angle parameter, deg.
    pub const ANGLE_CHANGE_DEG: Real = 10.0;
    /// A nest seated in fewer postures than this is weak: warn.
    pub const NEST_ROWS_WARN: usize = 10;
    /// A joint moved less than this over all the data is barely seen: warn, deg.
    pub const JOINT_MOTION_WARN_DEG: Real = 10.0;
    /// With a noise model, chi2/dof above this means the residuals exceed the noise model.
    pub const CHI2_WARN: Real = 2.0;
    /// Covariance and Monte Carlo standard uncertainties differing by more than this fraction
    /// are reported.
    pub const MC_DISAGREE: Real = 0.2;
    /// A free angle whose standard uncertainty would exceed this (1 deg) is not seen by the
    /// data in any useful sense (a ball almost on the last joint's axis leaves that joint's
    /// zero offset to the noise): it is held and named, rad.
    pub const WEAK_ANGLE_STD_RAD: Real = 1.0 * std::f64::consts::PI / 180.0;
    /// The same for a length, mm.
    pub const WEAK_LENGTH_STD_MM: Real = 5.0;
    /// The most Monte Carlo trials accepted.
    pub const MAX_MONTE_CARLO: usize = 100_000;
}

/// Options of [`identify`].
#[derive(Clone)]
pub struct IdentifyOptions<'a> {
    /// Which machine parameters may change.
    pub params: ParamSelection,
    /// The noise model (weights the rows; needed for Monte Carlo). `None`: each data kind's
    /// noise is estimated from its residuals.
    pub noise: Option<NoiseModel>,
    /// The prior: every machine parameter's tolerance about its nominal value.
    pub prior: PriorOptions,
    /// Down-weight rows beyond the screening threshold (Huber) instead of refusing the run.
    pub robust: bool,
    /// Monte Carlo trials (0: none).
    pub monte_carlo: usize,
    /// Seed of the Monte Carlo and of the posture sampling.
    pub seed: u64,
    /// Called once per Monte Carlo trial.
    pub progress: Option<&'a (dyn Fn() + Sync)>,
}

impl<'a> IdentifyOptions<'a> {
    /// Every parameter, unweighted, no Monte Carlo.
    pub fn all(dof: usize) -> Self {
        IdentifyOptions {
            params: ParamSelection::all(dof),
            noise: None,
            prior: PriorOptions::default(),
            robust: false,
            monte_carlo: 0,
            seed: 1,
            progress: None,
        }
    }
}

fn bad(msg: impl Into<String>) -> IdentifyError {
    IdentifyError::BadData(msg.into())
}

/// Distinct postures per target (a repeated row counts once), and checks that every row fits
/// the artefacts.
fn check(
    nominal: &Machine,
    artefacts: &Artefacts,
    data: &[Observation],
) -> Result<(Vec<usize>, usize), IdentifyError> {
    if data.is_empty() {
        return Err(bad("no identification data"));
    }
    let dof = nominal.dof();
    // distinct postures per target: a row repeated (the same encoder readings, bit for bit)
    // is one posture; each target's readings are sorted by their bits and the runs counted
    let mut readings: Vec<Vec<&[Real]>> = vec![Vec::new(); artefacts.targets.len()];
    for (i, o) in data.iter().enumerate() {
        if let Some(t) = super::check_row(i, o, dof, artefacts)? {
            readings[t].push(&o.joints_rad);
        }
    }
    let mut rows = vec![0usize; artefacts.targets.len()];
    let mut repeated = 0usize;
    for (t, qs) in readings.iter_mut().enumerate() {
        let by_bits = |a: &&[Real], b: &&[Real]| {
            a.iter()
                .map(|v| v.to_bits())
                .cmp(b.iter().map(|v| v.to_bits()))
        };
        qs.sort_unstable_by(by_bits);
        let distinct = match qs.first() {
            Some(_) => {
                1 + qs
                    .windows(2)
                    .filter(|w| by_bits(&w[0], &w[1]).is_ne())
                    .count()
            }
            None => 0,
        };
        rows[t] = distinct;
        repeated += qs.len() - distinct;
    }
    for (t, tg) in artefacts.targets.iter().enumerate() {
        if tg.position_mm.is_some() {
            continue;
        }
        let needed = match tg.kind {
            TargetKind::Nest => 2,
            TargetKind::Sphere { .. } => 4,
        };
        let used = rows[t] > 0 || artefacts.lengths.iter().any(|l| l.between.contains(&t));
        if used && rows[t] < needed {
            return Err(bad(format!(
                "target `{}` has {} distinct posture(s) (a repeated row counts once): a {} of \
                 unknown position needs at least {needed} to say anything about the arm",
                tg.name,
                rows[t],
                match tg.kind {
                    TargetKind::Nest => "nest",
                    TargetKind::Sphere { .. } => "sphere",
                }
            )));
        }
    }
    for l in &artefacts.lengths {
        for t in l.between {
            if t >= artefacts.targets.len() {
                return Err(bad(format!("a length refers to unknown target {t}")));
            }
        }
        if !(l.length_mm.is_finite() && l.length_mm > 0.0) {
            return Err(bad(format!(
                "a calibrated length must be a positive number of mm, got {}",
                l.length_mm
            )));
        }
    }
    Ok((rows, repeated))
}

/// The start: the state, the instrument's start rotation, and the probe points of the rows at
/// the machine the start was made from (mm).
type Start = (State, Matrix3<Real>, Vec<Vector3<Real>>);

/// Start values: nest centres as the mean of the nominal points, sphere centres by a fit of
/// known diameter, the instrument by rigid alignment.
fn start_state(
    nominal: &Machine,
    artefacts: &Artefacts,
    data: &[Observation],
    has_instrument: bool,
) -> Result<Start, IdentifyError> {
    let chain = Chain::new(nominal);
    let pts: Vec<Vector3<Real>> = super::model::probe_points(&chain, data)
        .into_iter()
        .map(Vector3::from)
        .collect();
    let mut centres = Vec::with_capacity(artefacts.targets.len());
    for (t, tg) in artefacts.targets.iter().enumerate() {
        if let Some(p) = tg.position_mm {
            centres.push(Vector3::from(p));
            continue;
        }
        let mine: Vec<[Real; 3]> = data
            .iter()
            .zip(&pts)
            .filter(|(o, _)| {
                matches!(o.kind, ObsKind::Nest { target } | ObsKind::Sphere { target } if target == t)
            })
            .map(|(_, p)| [p.x, p.y, p.z])
            .collect();
        if mine.is_empty() {
            // a target without rows only matters through a length to a known target; start
            // it anywhere, its length pins only its distance
            centres.push(Vector3::zeros());
            continue;
        }
        let mean = mine
            .iter()
            .fold(Vector3::zeros(), |a, p| a + Vector3::from(*p))
            / mine.len() as Real;
        let c = match tg.kind {
            TargetKind::Nest => mean,
            TargetKind::Sphere { diameter_mm } => {
                let d = diameter_mm + nominal.probe().ball_diameter_mm;
                match fit::sphere_fixed_diameter(&mine, d) {
                    Ok(f) => Vector3::from(f.centre_mm),
                    Err(_) => mean,
                }
            }
        };
        centres.push(c);
    }
    let (r0, t0) = if has_instrument {
        let (a, b): (Vec<Vector3<Real>>, Vec<Vector3<Real>>) = data
            .iter()
            .zip(&pts)
            .filter_map(|(o, p)| match o.kind {
                ObsKind::Point { point_mm } => Some((*p, Vector3::from(point_mm))),
                _ => None,
            })
            .unzip();
        rigid_alignment(&a, &b).ok_or_else(|| {
            bad(
                "the reference points do not fix the instrument's frame: at least three \
                 points, not all on one line, are needed",
            )
        })?
    } else {
        (Matrix3::identity(), Vector3::zeros())
    };
    Ok((
        State {
            machine: nominal.clone(),
            centres_mm: centres,
            inst_t: t0,
            inst_w: [0.0; 3],
        },
        r0,
        pts,
    ))
}

/// Identify the machine's geometry from the data.
///
/// `nominal` is the start and the centre of the prior (and the value of the few unknowns an
/// exact gauge holds); `artefacts` names the targets the rows refer to. The stages, each a
/// function below: [`setup`] (checks, start values, the candidates and the exact gauge),
/// [`weighted_solution`] (the noise, given or estimated, and the posterior mode by
/// [`solve_stage`]), then side by side [`what_the_data_see`] and [`judge`] ([`screen`] for
/// bad rows, [`statistics`], the residuals, the point and length uncertainty), then
/// [`words_and_warnings`] and [`report`].
pub fn identify(
    nominal: &Machine,
    artefacts: &Artefacts,
    data: &[Observation],
    opts: &IdentifyOptions<'_>,
) -> Result<Identification, IdentifyError> {
    check_options(opts)?;
    // the posture pairs of the point and length uncertainty, on the nominal arm while the
    // first stage runs (mostly one thread's work)
    let (setup, pairs) = rayon::join(
        || setup(nominal, artefacts, data, opts),
        || {
            posture_pairs(
                nominal,
                UNCERTAINTY_LENGTH_MM,
                UNCERTAINTY_SAMPLES,
                opts.seed,
            )
        },
    );
    let setup = setup?;
    let weighted = weighted_solution(&setup, opts)?;
    // what the data alone see at the weighted solution (the words' choice and the singular
    // values), side by side with the screening, the statistics and the uncertainty they
    // leave on a point and a length: neither needs the other
    let data_normal = data_normal_matrix(&weighted.solved)?;
    let free_w = weighted.solved.problem.free.clone();
    let x_w = weighted.solved.sol.x.clone();
    let (seen, judged) = rayon::join(
        || {
            let (selection, data_sv) = what_the_data_see(&data_normal, &free_w, x_w.as_slice());
            let described = describe(&selection, artefacts, data);
            (selection, data_sv, described)
        },
        || judge(&setup, weighted, &pairs, opts),
    );
    let mut j = judged?;
    let (selection, data_sv, described) = seen;
    j.stats.set_conditioning(data_sv, j.problem.n_residuals());
    let (words, mut warnings) = words_and_warnings(
        &setup,
        described,
        &j.stats,
        &j.prior,
        &j.noise,
        j.residual_rms_mm,
    );
    if !j.flagged.is_empty() {
        warnings.push(format!(
            "{} row(s) down-weighted by the robust weights (Huber, {HUBER_K} sigma): see \
             down_weighted",
            j.flagged.len()
        ));
    }
    let mc = monte_carlo_stage(
        &j.problem,
        &j.sol,
        &j.prior,
        &j.stats,
        &setup,
        opts,
        &mut warnings,
    )?;
    Ok(report(
        &setup,
        Reported {
            problem: &j.problem,
            sol: j.sol,
            selection,
            prior: &j.prior,
            state: j.state,
            stats: j.stats,
            noise: j.noise,
            mc,
            blocks_groups: j.groups,
            residual_rms_mm: j.residual_rms_mm,
            point_std_mm: j.point_std_mm,
            length_500_std_mm: j.length_500_std_mm,
            words,
            warnings,
            down_weighted: j.flagged,
        },
    ))
}

/// A weighted solution judged: its rows screened, its statistics, its residuals in groups,
/// and the uncertainty it leaves on a measured point and a 500 mm length.
struct Judged<'a> {
    problem: Problem<'a>,
    sol: LmNormalResult,
    prior: Prior,
    state: State,
    stats: Stats,
    noise: NoiseReport,
    flagged: Vec<(usize, Real)>,
    residual_rms_mm: Real,
    point_std_mm: Real,
    length_500_std_mm: Real,
    /// The residuals by kind, by target, the worst rows and every row's.
    groups: Groups,
}

/// The third stage: the screening ([`screen`]), the statistics, the residuals (a solution
/// that did not converge, or is implausible, is refused here), then the point and length
/// uncertainty.
fn judge<'a>(
    setup: &'a Setup<'a>,
    weighted: Weighted<'a>,
    pairs: &[PosturePair],
    opts: &IdentifyOptions<'_>,
) -> Result<Judged<'a>, IdentifyError> {
    let Screened {
        solved,
        noise,
        flagged,
        h_inv,
    } = screen(setup, weighted, opts)?;
    let Solved {
        problem,
        sol,
        prior,
    } = solved;
    let free = problem.free.clone();
    let state = whole_turns_removed(problem.state(&sol.x)?, &setup.start, &free)?;
    // the residuals of every row, and the statistics, side by side
    let (blocks, stats) = rayon::join(
        || {
            problem
                .residual_blocks(&state)
                .ok_or_else(|| bad("the residuals are not finite at the solution"))
        },
        || statistics(&problem, &sol, &prior, free.clone(), &noise, h_inv.as_ref()),
    );
    let (blocks, stats) = (blocks?, stats?);
    let residual_rms_mm = rms_of_blocks(&blocks, &problem.layout.sizes);
    if !sol.converged {
        return Err(IdentifyError::NotConverged {
            iterations: sol.iterations,
            residual_rms_mm,
            reason: sol.reason,
        });
    }
    // judged without the rows the robust weights took down (they are the outliers)
    let judged_rms_mm = if flagged.is_empty() {
        residual_rms_mm
    } else {
        let kept: Vec<(Vector3<Real>, usize)> = blocks
            .iter()
            .zip(&problem.layout.sizes)
            .enumerate()
            .filter(|(i, _)| !flagged.iter().any(|(k, w)| k == i && *w < 0.5))
            .map(|(_, (b, s))| (*b, *s))
            .collect();
        let (b, s): (Vec<Vector3<Real>>, Vec<usize>) = kept.into_iter().unzip();
        rms_of_blocks(&b, &s)
    };
    plausible(setup.nominal, &state.machine, &free, judged_rms_mm)?;
    let ((point_std_mm, length_500_std_mm), groups) = rayon::join(
        || point_and_length_std_at(&state.machine, &free, &stats.cov, pairs),
        || residual_groups(setup.artefacts, setup.data, &blocks),
    );
    Ok(Judged {
        problem,
        sol,
        prior,
        state,
        stats,
        noise,
        flagged,
        residual_rms_mm,
        point_std_mm,
        length_500_std_mm,
        groups,
    })
}

/// The length whose uncertainty an identification reports (`length_500_std_mm`), mm.
const UNCERTAINTY_LENGTH_MM: Real = 500.0;
/// The random postures (and pairs) the point and length uncertainty are the largest over.
const UNCERTAINTY_SAMPLES: usize = 100;

/// The options' own checks.
fn check_options(opts: &IdentifyOptions<'_>) -> Result<(), IdentifyError> {
    if opts.monte_carlo > limits::MAX_MONTE_CARLO {
        return Err(IdentifyError::InvalidOption(format!(
            "at most {} Monte Carlo trials",
            limits::MAX_MONTE_CARLO
        )));
    }
    if opts.monte_carlo > 0 && opts.noise.is_none() {
        return Err(IdentifyError::InvalidOption(
            "Monte Carlo re-simulates the data with the stated noise: give a noise model \
             (instrument and encoder noise)"
                .into(),
        ));
    }
    opts.prior.validate().map_err(IdentifyError::InvalidOption)
}

/// What every stage shares: the data, the start, the candidates and the exact gauge.
struct Setup<'a> {
    /// The nominal machine.
    nominal: &'a Machine,
    artefacts: &'a Artefacts,
    data: &'a [Observation],
    rows_per_target: Vec<usize>,
    /// Nest and sphere rows that repeat an earlier posture of their target exactly.
    repeated_rows: usize,
    n_points: usize,
    has_instrument: bool,
    /// The nominal machine with the artefacts' and the instrument's start values: the prior's
    /// centre, and what held unknowns are held at.
    start: State,
    /// Where the solver starts (the start, or after a solution without the sphere rows).
    init: State,
    r0: Matrix3<Real>,
    /// Every candidate, in order of preference (the gauge-held ones included).
    all_candidates: Vec<Unknown>,
    /// The candidates the solver may free (the gauge-held ones left out).
    candidates: Vec<Unknown>,
    /// The rigid motion held when no row refers to a known place.
    rigid: Vec<Unknown>,
    /// The length held when nothing fixes the overall scale.
    scale_gauge: Option<Unknown>,
}

/// The first stage: checks, start values, the candidates in order of preference, the exact
/// gauge (from the data's make-up, never from the numbers of a start).
fn setup<'a>(
    nominal: &'a Machine,
    artefacts: &'a Artefacts,
    data: &'a [Observation],
    opts: &IdentifyOptions<'_>,
) -> Result<Setup<'a>, IdentifyError> {
    let (rows_per_target, repeated_rows) = check(nominal, artefacts, data)?;
    let n_points = data
        .iter()
        .filter(|o| matches!(o.kind, ObsKind::Point { .. }))
        .count();
    let has_instrument = n_points > 0 && !artefacts.instrument_is_base;
    let (mut start, r0_nominal, nominal_points) =
        start_state(nominal, artefacts, data, has_instrument)?;
    // Sphere rows are the least forgiving of a poor start (a model off by more than the
    // sphere's radius puts its points anywhere around it): with other rows to lean on, solve
    // without the spheres first and start from there.
    let sphere_rows = data
        .iter()
        .filter(|o| matches!(o.kind, ObsKind::Sphere { .. }))
        .count();
    let presolved = if sphere_rows > 0
        && sphere_rows < data.len()
        && spheres_off_at_start(nominal, artefacts, data, &start, &nominal_points)
    {
        presolve_without_spheres(nominal, artefacts, data, opts)
    } else {
        None
    };
    let (init, r0) = match &presolved {
        Some(m) => {
            let (s, r, _) = start_state(m, artefacts, data, has_instrument)?;
            (s, r)
        }
        None => (start.clone(), r0_nominal),
    };
    // the artefacts' and the instrument's start values are the ones found there; the machine's
    // nominal values stay the nominal machine's (the prior's centre)
    start.centres_mm = init.centres_mm.clone();
    start.inst_t = init.inst_t;
    let all_candidates =
        ordered_candidates(nominal, artefacts, &rows_per_target, has_instrument, opts);
    let rigid = rigid_gauge(artefacts, &rows_per_target, n_points, &all_candidates);
    let scale_fixed = !artefacts.lengths.is_empty()
        || n_points > 0
        || artefacts.targets.iter().enumerate().any(|(t, tg)| {
            rows_per_target[t] > 0
                && (tg.position_mm.is_some() || matches!(tg.kind, TargetKind::Sphere { .. }))
        });
    let mut candidates: Vec<Unknown> = all_candidates
        .iter()
        .copied()
        .filter(|u| !rigid.contains(u))
        .collect();
    let scale_gauge = if scale_fixed {
        None
    } else {
        scale_gauge_of(artefacts, data, &candidates, &start, r0, has_instrument)?
    };
    candidates.retain(|u| Some(*u) != scale_gauge);
    Ok(Setup {
        nominal,
        artefacts,
        data,
        rows_per_target,
        repeated_rows,
        n_points,
        has_instrument,
        start,
        init,
        r0,
        all_candidates,
        candidates,
        rigid,
        scale_gauge,
    })
}

/// The candidates in order of preference: the artefact centres and the instrument pose, the
/// links from joint 1 outwards, the probe vector before the last link (a point's Cartesian
/// place in the probe frame has no polar singularity when the ball is near the last axis),
/// the base pose.
fn ordered_candidates(
    nominal: &Machine,
    artefacts: &Artefacts,
    rows_per_target: &[usize],
    has_instrument: bool,
    opts: &IdentifyOptions<'_>,
) -> Vec<Unknown> {
    let mut candidates: Vec<Unknown> = Vec::new();
    for (t, tg) in artefacts.targets.iter().enumerate() {
        let used =
            rows_per_target[t] > 0 || artefacts.lengths.iter().any(|l| l.between.contains(&t));
        if tg.position_mm.is_none() && used {
            candidates.extend((0..3).map(|axis| Unknown::TargetCentre { target: t, axis }));
        }
    }
    if has_instrument {
        candidates.extend((0..3).map(Unknown::InstrumentTranslation));
        candidates.extend((0..3).map(Unknown::InstrumentRotation));
    }
    let last = nominal.dof() - 1;
    let is_tip = |p: &Param| matches!(p, Param::Tip(_));
    let is_last = |p: &Param| matches!(p, Param::Link(k, _) if *k == last);
    let sel = opts.params.params();
    let ordered = sel
        .iter()
        .filter(|p| !is_tip(p) && !is_last(p) && p.is_link())
        .chain(sel.iter().filter(|p| is_tip(p)))
        .chain(sel.iter().filter(|p| is_last(p)))
        .chain(sel.iter().filter(|p| !p.is_link() && !is_tip(p)));
    candidates.extend(ordered.map(|p| Unknown::Machine(*p)));
    candidates
}

/// No absolute frame: when no row refers to a known place (a target of given position, or
/// instrument readings in the arm's own frame), every rigid motion of the arm is taken up by
/// the unknown centres or the instrument pose. The unknowns that are rigid motions of all
/// probed points are the base pose, joint 1's zero offset (a turn about axis 1) and d_1 (a
/// shift along it): they are held, exactly, whatever the start.
fn rigid_gauge(
    artefacts: &Artefacts,
    rows_per_target: &[usize],
    n_points: usize,
    candidates: &[Unknown],
) -> Vec<Unknown> {
    let absolute_frame = (n_points > 0 && artefacts.instrument_is_base)
        || artefacts
            .targets
            .iter()
            .enumerate()
            .any(|(t, tg)| tg.position_mm.is_some() && rows_per_target[t] > 0);
    if absolute_frame {
        return Vec::new();
    }
    (0..3)
        .map(Param::BaseTranslation)
        .chain((0..3).map(Param::BaseRotation))
        .chain([
            Param::Link(0, LinkParam::ThetaOffset),
            Param::Link(0, LinkParam::D),
        ])
        .map(Unknown::Machine)
        .filter(|u| candidates.contains(u))
        .collect()
}

/// The length held when nothing fixes the overall scale (no calibrated length, no sphere, no
/// known nest position, no instrument): every length could grow in proportion. It is the
/// longest machine length that is not one of a few parameters that only the prior could tell
/// apart (a pair `b_k`, `d_(k+1)` on one line: holding one would leave its partner free to
/// carry the scale). Which lengths are such pairs is structure, the same at any start near
/// the answer.
fn scale_gauge_of(
    artefacts: &Artefacts,
    data: &[Observation],
    candidates: &[Unknown],
    start: &State,
    r0: Matrix3<Real>,
    has_instrument: bool,
) -> Result<Option<Unknown>, IdentifyError> {
    let full = Problem::new(
        artefacts,
        data,
        candidates.to_vec(),
        start.clone(),
        r0,
        has_instrument,
    );
    let x = full.x0();
    let (_, ne) = full
        .normal_equations(&x)
        .ok_or_else(|| bad("the model cannot be evaluated at the start"))?;
    let r = r_from_normal(&ne.a);
    let kept = observe::free_columns(&r);
    let sel = observe::select_given(&r, candidates, x.as_slice(), kept);
    let mut paired: Vec<Unknown> = Vec::new();
    for h in &sel.held {
        let machine: Vec<Unknown> = h
            .named_partners()
            .iter()
            .map(|(u, _)| *u)
            .filter(Unknown::is_machine)
            .collect();
        if machine.len() <= 3 {
            paired.push(h.unknown);
            paired.extend(machine);
        }
    }
    let longest = |pool: &mut dyn Iterator<Item = &Unknown>| {
        pool.filter(|u| u.is_machine() && !u.is_angle())
            .max_by(|a, b| start.get(**a).abs().total_cmp(&start.get(**b).abs()))
            .copied()
    };
    Ok(
        longest(&mut candidates.iter().filter(|u| !paired.contains(u)))
            .or_else(|| longest(&mut candidates.iter())),
    )
}

/// A solution: the problem over its free unknowns, the solver's end, the choice of what the
/// data alone see (for the words), the prior of the free unknowns.
struct Solved<'a> {
    problem: Problem<'a>,
    sol: LmNormalResult,
    prior: Prior,
}

/// The posterior mode for given row weights, from `init`.
///
/// Every machine candidate is free: its prior keeps the problem well posed where the data do
/// not see it. Of the artefacts' and the instrument's unknowns (which have no prior), those
/// the data cannot resolve are held at their start values. That choice is made on the data's
/// own normal factor, at the start and again at the solution, until it stands; the same
/// choice of the data alone (with the machine's columns in it) says in words what only the
/// prior decides.
fn solve_stage<'a>(
    setup: &'a Setup<'a>,
    init: &State,
    weights: &Option<Vec<Whiten>>,
    prior_opts: &PriorOptions,
) -> Result<Solved<'a>, IdentifyError> {
    let candidates = &setup.candidates;
    let start = &setup.start;
    let lm = lm_options();
    let mut full = Problem::new(
        setup.artefacts,
        setup.data,
        candidates.clone(),
        start.clone(),
        setup.r0,
        setup.has_instrument,
    );
    full.weights = weights.clone();
    let mut current = init.clone();
    let mut chosen: Option<Vec<Unknown>> = None;
    let mut outcome: Option<Solved<'a>> = None;
    // every candidate's normal equations where the solver last evaluated in Gauss-Newton's
    // tail (at the unknowns `x` of that solution), to choose again there without another
    // pass over the rows
    let mut tail: Option<(DVector<Real>, DVector<Real>, NormalEquations)> = None;
    let cannot = || {
        bad("the model cannot be evaluated (a probe ball at a sphere's centre, or non-finite values)")
    };
    for _round in 0..3 {
        full.base = current.clone();
        let x_all = full.x0();
        let at_solution = match (tail.take(), &outcome) {
            (Some((x, res, ne)), Some(s)) if x == s.sol.x => Some((res, ne)),
            _ => None,
        };
        let (res_all, ne_all) = match at_solution {
            Some(e) => e,
            None => full.normal_equations(&x_all).ok_or_else(cannot)?,
        };
        let r_all = r_from_normal(&ne_all.a);
        let mut at_start = chosen.is_none().then_some((res_all, ne_all));
        let kept = observe::free_columns(&r_all);
        // every machine candidate, and the artefacts' unknowns the data see
        let free: Vec<Unknown> = candidates
            .iter()
            .enumerate()
            .filter(|(i, u)| u.is_machine() || kept.contains(i))
            .map(|(_, u)| *u)
            .collect();
        if chosen.as_ref() == Some(&free) {
            // the choice stands (the words' choice is made at the final solution:
            // `with_final_selection`)
            break;
        }
        if !free.iter().any(Unknown::is_machine) {
            let sel = observe::select_given(&r_all, candidates, x_all.as_slice(), kept);
            return Err(IdentifyError::NothingIdentifiable(
                describe(&sel, setup.artefacts, setup.data).join(" "),
            ));
        }
        let only_drops = chosen
            .as_ref()
            .is_some_and(|c| free.iter().all(|u| c.contains(u)));
        // held unknowns go back to their start values
        let mut moved = false;
        for u in candidates.iter().filter(|u| !free.contains(u)) {
            moved |= current.get(*u).to_bits() != start.get(*u).to_bits();
            current = set_unknown(&current, *u, start.get(*u))?;
        }
        let idx: Vec<usize> = free
            .iter()
            .filter_map(|u| candidates.iter().position(|c| c == u))
            .collect();
        let within = idx.len() == free.len();
        let prior = Prior::new(&free, |u| start.get(u), prior_opts);
        let mut problem = Problem::new(
            setup.artefacts,
            setup.data,
            free.clone(),
            current.clone(),
            setup.r0,
            setup.has_instrument,
        );
        problem.weights = weights.clone();
        let x0 = problem.x0();
        // where nothing moved, the free unknowns' normal equations at the start are a part of
        // all the candidates'
        let first = match at_start.take() {
            Some((res, ne)) if !moved && within => {
                let ne = prior.add_to(ne.select(&idx), &x0);
                Some((prior.extend(res, &x0), ne))
            }
            _ => None,
        };
        drop(outcome.take());
        let solve = || {
            let last_wide = std::cell::RefCell::new(None);
            let eval = |x: &DVector<Real>, near_end: bool| {
                let (res, ne) = if near_end && within {
                    // in Gauss-Newton's tail the point is likely the solution: every
                    // candidate's normal equations there, kept for the next choice
                    let s = problem.state(x).ok()?;
                    let xf = DVector::from_iterator(
                        candidates.len(),
                        candidates.iter().map(|u| s.get(*u)),
                    );
                    let (res, ne) = full.normal_equations(&xf)?;
                    let part = ne.select(&idx);
                    *last_wide.borrow_mut() = Some((x.clone(), res.clone(), ne));
                    (res, part)
                } else {
                    problem.normal_equations(x)?
                };
                Some((prior.extend(res, x), prior.add_to(ne, x)))
            };
            let residuals = |x: &DVector<Real>| Some(prior.extend(problem.residuals(x)?, x));
            let sol = levenberg_marquardt_normal_from(eval, residuals, x0, first, &lm);
            (sol, last_wide.into_inner())
        };
        let (sol, last) = solve();
        let sol = sol.ok_or_else(|| bad("the model cannot be evaluated at the start"))?;
        tail = last;
        current = problem.state(&sol.x)?;
        chosen = Some(free);
        outcome = Some(Solved {
            problem,
            sol,
            prior,
        });
        if only_drops {
            break;
        }
    }
    outcome.ok_or_else(|| bad("no unknowns to solve for"))
}

/// The singular values of the columns `kept` of a factor, each column scaled to unit length.
fn kept_singular_values(r: &DMatrix<Real>, kept: &[usize]) -> Vec<Real> {
    let m = DMatrix::from_fn(r.nrows(), kept.len(), |i, c| {
        let n = r.column(kept[c]).norm();
        if n > 0.0 {
            r[(i, kept[c])] / n
        } else {
            0.0
        }
    });
    singular_values(&m)
}

/// The most rounds of the noise estimation (each a solution from the last one).
const NOISE_ROUNDS: usize = 12;
/// The solver stops when its next Gauss-Newton step would move the unknowns by less than
/// this many standard deviations (the residuals' own; in the posterior's metric, so in no
/// direction by more): a point that close to the mode differs from it by a twentieth of its
/// uncertainty, which changes no reported figure beyond its rounding (the combined
/// uncertainty by 0.13 %), while each step after it (the solutions converge linearly, at
/// about 1e-3 per step, near a small sphere whose radial residuals are curved) costs a pass
/// over every row. See `LmOptions::step_sigma`.
const STEP_SIGMA: Real = 0.05;

/// The solver's options in identification.
pub(crate) fn lm_options() -> LmOptions {
    LmOptions {
        step_sigma: Some(STEP_SIGMA),
        ..LmOptions::default()
    }
}
/// The noise estimate stands when no data kind's changes by more than this fraction.
const NOISE_REL_TOL: Real = 0.01;
/// The least noise a data kind is estimated at, mm: 1e-8 mm, far below any probing.
/// Noise-free data (round-off residuals) then weigh 1e16 per mm^2 against a prior of about
/// 1 per mm^2: what the data see, even at a millionth of a column, is theirs, and the prior
/// decides only what they do not see at all.
const NOISE_FLOOR_MM: Real = 1e-8;
/// The prior's estimated scale is at most this many times the stated one.
const PRIOR_SCALE_RANGE: Real = 10.0;
/// The noise the estimate starts from, mm.
const NOISE_START_MM: Real = 0.01;
/// A data kind with less redundancy than this (its rows barely outnumber what they alone
/// determine) takes the pooled noise of the others.
const MIN_REDUNDANCY: Real = 0.5;

/// The data kinds' groups of rows: point, nest, sphere (the [`kind_index`] order), lengths.
const GROUP_KINDS: [DataKind; 4] = [
    DataKind::Point,
    DataKind::Nest,
    DataKind::Sphere,
    DataKind::Length,
];

/// Per group of rows at a solution: the residual components, the whitened sum of squares,
/// and the trace `tr(H^-1 N_g)` (the unknowns' worth the group determines; the groups' and
/// the prior's add up to the number of free unknowns). `n = 0` for a group without rows.
#[derive(Debug, Clone, Copy, Default)]
struct GroupFit {
    n: usize,
    ss: Real,
    trace: Real,
}

impl GroupFit {
    /// The group's redundancy: its residual components less what it determines.
    fn redundancy(&self) -> Real {
        self.n as Real - self.trace
    }
}

/// The groups' fits at a solution, and every row's leverage, taken as its group's average
/// (`tr(H^-1 N_g)` over the group's rows: what a row determines of the unknowns, so that its
/// residual's expected whitened square is its dimension less this).
///
/// The traces: the prior's is `tr(H^-1 P)`, the groups' add up to the number of free unknowns
/// less it; the largest group's is found so, by difference, and each other's from its own
/// normal matrix, which the solution's normal equations carry (no pass of its own).
fn group_fits(solved: &Solved<'_>) -> Result<GroupFits, IdentifyError> {
    let p = &solved.problem;
    let x = &solved.sol.x;
    let cannot = || bad("the model cannot be evaluated at the solution");
    let evaluated;
    let ne = match &solved.sol.normal_at_x {
        Some(ne) => ne,
        None => {
            evaluated = solved
                .prior
                .add_to(p.normal_equations(x).ok_or_else(cannot)?.1, x);
            &evaluated
        }
    };
    let h = &ne.a;
    let n = h.nrows();
    let inverse = spd_inverse(h);
    let pseudo;
    let h_inv = match &inverse {
        Some(i) => i,
        None => {
            let (sv, v) = svd_square(h);
            let smax = sv.first().copied().unwrap_or(0.0);
            let mut out = DMatrix::zeros(n, n);
            for (k, s) in sv.iter().enumerate() {
                if *s > 1e-12 * smax {
                    let c = v.column(k);
                    out += c * c.transpose() / *s;
                }
            }
            pseudo = out;
            &pseudo
        }
    };
    let group_of = |i: usize| {
        if i < p.data.len() {
            kind_index(&p.data[i].kind)
        } else {
            3
        }
    };
    let mut out = [GroupFit::default(); 4];
    let mut rows_in = [0usize; 4];
    for (i, (off, size)) in p.layout.offsets.iter().zip(&p.layout.sizes).enumerate() {
        let g = group_of(i);
        out[g].n += size;
        rows_in[g] += 1;
        out[g].ss += (0..*size)
            .map(|k| solved.sol.residuals[off + k].powi(2))
            .sum::<Real>();
    }
    let tr_prior: Real = solved
        .prior
        .inv_tol
        .iter()
        .enumerate()
        .map(|(k, w)| w * w * h_inv[(k, k)])
        .sum();
    let largest = (0..4).max_by_key(|g| out[*g].n).unwrap_or(1);
    // each group's normal matrix comes with the solution's (`Problem::normal_equations` sums
    // them in its pass whenever more than one group is present); tr(H^-1 N_g) is the sum of
    // the entrywise products (both symmetric)
    let split;
    let groups = if ne.groups.is_empty() && (0..4).filter(|g| out[*g].n > 0).count() > 1 {
        split = p.normal_equations(x).ok_or_else(cannot)?.1.groups;
        &split
    } else {
        &ne.groups
    };
    let mut tr_others = 0.0;
    for (g, m, _) in groups {
        if *g != largest {
            let t = h_inv.component_mul(m).sum();
            out[*g].trace = t;
            tr_others += t;
        }
    }
    out[largest].trace = (n as Real - tr_prior - tr_others).max(0.0);
    let rows = (0..p.layout.sizes.len())
        .map(|i| {
            let g = group_of(i);
            out[g].trace / rows_in[g].max(1) as Real
        })
        .collect();
    Ok(GroupFits {
        fits: out,
        leverage: rows,
        h_inv: inverse,
    })
}

/// What [`group_fits`] finds at a solution.
struct GroupFits {
    /// Each group's fit.
    fits: [GroupFit; 4],
    /// Every row's leverage.
    leverage: Vec<Real>,
    /// The inverse of the posterior normal matrix `H` (prior included) by its Cholesky
    /// factor, where it has one: the statistics' covariance before any scaling.
    h_inv: Option<DMatrix<Real>>,
}

/// Weights of 1 on every row.
fn unit_weights(p: &Problem<'_>) -> Vec<Whiten> {
    p.layout
        .sizes
        .iter()
        .map(|s| {
            if *s == 3 {
                Whiten::M(Matrix3::identity())
            } else {
                Whiten::S(1.0)
            }
        })
        .collect()
}

/// The second stage: the posterior mode with each row weighted by its noise. A given noise
/// model is used as given (its chi2/dof is checked against the residuals). Without one, each
/// data kind's probing noise is estimated from its own residuals (variance components:
/// `sigma_k^2 = |r_k|^2 / (n_k - tr(H^-1 N_k))`, Helmert's and Foerstner's estimate, which
/// is unbiased for a linear model with a prior), solving again with the new weights until
/// the estimate stands; a calibrated length is always weighted by its `std_mm`.
fn weighted_solution<'a>(
    setup: &'a Setup<'a>,
    opts: &IdentifyOptions<'_>,
) -> Result<Weighted<'a>, IdentifyError> {
    let mut base = Problem::new(
        setup.artefacts,
        setup.data,
        setup.candidates.clone(),
        setup.start.clone(),
        setup.r0,
        setup.has_instrument,
    );
    // from a small noise: the first solution follows the data (the prior only decides what
    // they do not see), and the estimate then grows to what the residuals show (from a large
    // one, a kind whose rows the first solution fits badly would be judged noisy and
    // down-weighted for good)
    let mut sigma = match &opts.noise {
        Some(n) => [n.instrument_mm; 3],
        None => [NOISE_START_MM; 3],
    };
    let mut prior = opts.prior.clone();
    let init = setup.init.clone();
    let mut previous: Option<Solved<'a>> = None;
    // the noise the previous round was weighted by
    let mut used = sigma;
    let mut round = 0;
    loop {
        round += 1;
        match &opts.noise {
            Some(n) => base.set_noise(n)?,
            None => base.set_kind_noise(sigma, 0.0)?,
        }
        // the first round chooses the unknowns and solves from the start; the next ones
        // solve again from the last solution with the new weights (the choice of what the data
        // see does not depend on the rows' weights)
        let solved = match previous.take() {
            None => solve_stage(setup, &init, &base.weights, &prior)?,
            Some(prev) => {
                let c = (opts.noise.is_none()).then(|| {
                    let mut c = [1.0; 4];
                    for k in 0..3 {
                        c[k] = used[k] / sigma[k];
                    }
                    c
                });
                resolve(setup, prev, &base.weights, &prior, c)?
            }
        };
        let GroupFits {
            fits,
            leverage,
            h_inv,
        } = group_fits(&solved)?;
        let next = if opts.noise.is_some() {
            sigma
        } else {
            next_noise(&fits, sigma)
        };
        let noise_stands = (0..3).all(|k| {
            fits[k].n == 0
                || (next[k] - sigma[k]).abs() <= NOISE_REL_TOL * sigma[k]
                || (next[k] <= NOISE_FLOOR_MM && sigma[k] <= NOISE_FLOOR_MM)
        });
        let next_scale = if opts.prior.estimate_scale {
            next_prior_scale(&solved, &fits, prior.scale, opts.prior.scale)
        } else {
            prior.scale
        };
        let prior_stands = (next_scale - prior.scale).abs() <= NOISE_REL_TOL * prior.scale;
        if (noise_stands && prior_stands) || round >= NOISE_ROUNDS {
            let mut report = noise_report(
                opts.noise.is_some(),
                sigma,
                opts.noise.map_or(0.0, |n| n.encoder_arcsec),
                &fits,
                round,
            );
            report.prior_scale = prior.scale;
            return Ok(Weighted {
                solved,
                noise: report,
                leverage,
                h_inv,
            });
        }
        used = sigma;
        sigma = next;
        prior.scale = next_scale;
        previous = Some(solved);
    }
}

/// The second stage's outcome: the solution, the noise it was weighted by, and what its last
/// round's [`group_fits`] found (the rows' leverages, the posterior's inverse).
struct Weighted<'a> {
    solved: Solved<'a>,
    noise: NoiseReport,
    leverage: Vec<Real>,
    h_inv: Option<DMatrix<Real>>,
}

/// The data's part of the normal matrix at a solution (the prior's precision taken off).
fn data_normal_matrix(s: &Solved<'_>) -> Result<DMatrix<Real>, IdentifyError> {
    let a_post = match &s.sol.normal_at_x {
        Some(ne) => ne.a.clone(),
        None => {
            let x = &s.sol.x;
            let (_, ne) = s
                .problem
                .normal_equations(x)
                .ok_or_else(|| bad("the model cannot be evaluated at the solution"))?;
            s.prior.add_to(ne, x).a
        }
    };
    let mut a = a_post;
    for (k, w) in s.prior.inv_tol.iter().enumerate() {
        a[(k, k)] -= w * w;
    }
    Ok(a)
}

/// The words' choice and the data's singular values at the final solution, from the data's
/// normal matrix `a` over the free unknowns `free` at `x` (in the candidates' order: the
/// candidates that are not free were left out because the data do not see them). The
/// singular values are those of the data's own column-scaled Jacobian over the unknowns the
/// data see (the selection's free ones), largest first.
fn what_the_data_see(
    a: &DMatrix<Real>,
    free: &[Unknown],
    x: &[Real],
) -> (observe::Selection, Vec<Real>) {
    let r = r_from_normal(a);
    let kept = observe::free_columns(&r);
    // where the data see every free unknown, their singular values are the selection's
    // (the same scaled columns); else both, side by side
    if kept.len() == free.len() {
        let sel = observe::select_given(&r, free, x, kept);
        let sv = sel.singular_values.clone();
        (sel, sv)
    } else {
        rayon::join(
            || observe::select_given(&r, free, x, kept.clone()),
            || kept_singular_values(&r, &kept),
        )
    }
}

/// A solution solved again from where it ended, with new row weights and prior (the same
/// free unknowns; the words' choice and the data's singular values are kept).
///
/// Where the new weights only scale each group of rows (a data kind's noise re-estimated:
/// `reweight` gives each group's factor on its whitened residuals), the normal equations at
/// the old solution are those of the groups scaled, with no pass over the rows: the solver
/// starts from them, and ends there at once when the step they promise is negligible.
fn resolve<'a>(
    setup: &'a Setup<'a>,
    prev: Solved<'a>,
    weights: &Option<Vec<Whiten>>,
    prior_opts: &PriorOptions,
    reweight: Option<[Real; 4]>,
) -> Result<Solved<'a>, IdentifyError> {
    let state = prev.problem.state(&prev.sol.x)?;
    let free = prev.problem.free.clone();
    let mut problem = Problem::new(
        setup.artefacts,
        setup.data,
        free.clone(),
        state,
        setup.r0,
        setup.has_instrument,
    );
    problem.weights = weights.clone();
    let prior = Prior::new(&free, |u| setup.start.get(u), prior_opts);
    let x0 = problem.x0();
    let at_x0 = match (reweight, &prev.sol.normal_at_x) {
        (Some(c), Some(ne)) => reweighted(&prev, ne, c, &prior, &x0),
        _ => None,
    };
    let sol = levenberg_marquardt_normal_from(
        |x, _| {
            let (res, ne) = problem.normal_equations(x)?;
            Some((prior.extend(res, x), prior.add_to(ne, x)))
        },
        |x| Some(prior.extend(problem.residuals(x)?, x)),
        x0,
        at_x0,
        &lm_options(),
    )
    .ok_or_else(|| bad("the model cannot be evaluated at the solution"))?;
    Ok(Solved {
        problem,
        sol,
        prior,
    })
}

/// The residuals and the normal equations (prior included) at a solution's point with each
/// group's whitened rows scaled by `c[g]`, from its groups' normal equations (`None` where
/// they are not at hand).
fn reweighted(
    prev: &Solved<'_>,
    ne: &NormalEquations,
    c: [Real; 4],
    prior: &Prior,
    x: &DVector<Real>,
) -> Option<(DVector<Real>, NormalEquations)> {
    let p = &prev.problem;
    let n = x.len();
    let group_of = |i: usize| {
        if i < p.data.len() {
            kind_index(&p.data[i].kind)
        } else {
            3
        }
    };
    let m = p.layout.n_residuals;
    let mut res = DVector::zeros(m);
    for (i, (off, size)) in p.layout.offsets.iter().zip(&p.layout.sizes).enumerate() {
        let k = c[group_of(i)];
        for j in 0..*size {
            res[off + j] = prev.sol.residuals[off + j] * k;
        }
    }
    let (a, g) = if ne.groups.is_empty() {
        // one group: every row scaled alike (the prior's part taken off first)
        let present: Vec<usize> = (0..4)
            .filter(|g| (0..p.layout.sizes.len()).any(|i| group_of(i) == *g))
            .collect();
        let [only] = present.as_slice() else {
            return None;
        };
        let k2 = c[*only] * c[*only];
        let mut a = ne.a.clone();
        let mut g = ne.g.clone();
        for (j, w) in prev.prior.inv_tol.iter().enumerate() {
            let pw = w * w;
            a[(j, j)] -= pw;
            g[j] -= pw * (x[j] - prev.prior.mean[j]);
        }
        (a * k2, g * k2)
    } else {
        let mut a = DMatrix::zeros(n, n);
        let mut g = DVector::zeros(n);
        for (grp, ag, gg) in &ne.groups {
            let k2 = c[*grp] * c[*grp];
            a += ag * k2;
            g += gg * k2;
        }
        (a, g)
    };
    let col_norms = (0..n).map(|k| a[(k, k)].max(0.0).sqrt()).collect();
    let groups = ne
        .groups
        .iter()
        .map(|(grp, ag, gg)| {
            let k2 = c[*grp] * c[*grp];
            (*grp, ag * k2, gg * k2)
        })
        .collect();
    let data = NormalEquations {
        a,
        g,
        col_norms,
        groups,
    };
    Some((prior.extend(res, x), prior.add_to(data, x)))
}

/// The next noise estimate of each data kind: its own, or the pooled one where it has too
/// little redundancy of its own.
fn next_noise(fits: &[GroupFit; 4], sigma: [Real; 3]) -> [Real; 3] {
    let (mut ss_all, mut red_all) = (0.0, 0.0);
    for k in 0..3 {
        if fits[k].n > 0 && fits[k].redundancy() >= MIN_REDUNDANCY {
            ss_all += fits[k].ss * sigma[k].powi(2);
            red_all += fits[k].redundancy();
        }
    }
    let pooled = (red_all > 0.0).then(|| (ss_all / red_all).sqrt());
    let mut next = sigma;
    for k in 0..3 {
        if fits[k].n == 0 {
            continue;
        }
        let own = (fits[k].redundancy() >= MIN_REDUNDANCY)
            .then(|| (fits[k].ss * sigma[k].powi(2) / fits[k].redundancy()).sqrt());
        if let Some(s) = own.or(pooled) {
            next[k] = s.max(NOISE_FLOOR_MM);
        }
    }
    next
}

/// The prior's strength from the data (evidence maximisation, MacKay 1992): the tolerances'
/// common scale `s` such that `s^2 = sum ((x_p - nominal_p) / tol_p)^2 / gamma`, where
/// `gamma = n_p - tr(H^-1 P)` counts the parameters the data determine (each counts by how
/// far the data narrow it). The parameters the data see well say how far a built arm departs
/// from its drawing; the prior of those they barely see is widened to match. Never narrowed
/// below the stated tolerances (a set of well-made seen parameters says little of the unseen
/// ones, and a narrowed prior would freeze them), at most [`PRIOR_SCALE_RANGE`] times wider,
/// and unchanged when the data determine fewer than two parameters.
fn next_prior_scale(solved: &Solved<'_>, fits: &[GroupFit; 4], scale: Real, stated: Real) -> Real {
    let n_free = solved.problem.free.len() as Real;
    let n_prior = solved.prior.inv_tol.iter().filter(|w| **w > 0.0).count() as Real;
    let tr_data: Real = fits.iter().map(|f| f.trace).sum();
    let tr_prior = n_free - tr_data;
    let gamma = n_prior - tr_prior;
    let m = solved.sol.residuals.len() - n_prior as usize;
    let ss: Real = solved
        .sol
        .residuals
        .rows(m, n_prior as usize)
        .norm_squared();
    if gamma < 2.0 || !ss.is_finite() {
        return scale;
    }
    let next = scale * (ss / gamma).sqrt();
    next.clamp(stated, stated * PRIOR_SCALE_RANGE)
}

/// The noise report of a solution weighted by `sigma` (per kind, mm).
fn noise_report(
    given: bool,
    sigma: [Real; 3],
    encoder_arcsec: Real,
    fits: &[GroupFit; 4],
    rounds: usize,
) -> NoiseReport {
    let (ss, red): (Real, Real) = fits
        .iter()
        .filter(|f| f.n > 0)
        .fold((0.0, 0.0), |(a, b), f| (a + f.ss, b + f.redundancy()));
    let chi2_per_dof = if red > 0.0 { ss / red } else { Real::NAN };
    let far = chi2_per_dof.is_finite()
        && !(1.0 / limits::CHI2_WARN..=limits::CHI2_WARN).contains(&chi2_per_dof);
    let kinds = (0..4)
        .filter(|g| fits[*g].n > 0)
        .map(|g| KindNoise {
            kind: GROUP_KINDS[g],
            components: fits[g].n,
            sigma_mm: if g < 3 { Some(sigma[g]) } else { None },
            redundancy: fits[g].redundancy(),
            chi2_per_dof: if fits[g].redundancy() > 0.0 {
                fits[g].ss / fits[g].redundancy()
            } else {
                Real::NAN
            },
        })
        .collect();
    NoiseReport {
        given,
        kinds,
        encoder_arcsec,
        chi2_per_dof,
        covariance_scale: if given && far { chi2_per_dof } else { 1.0 },
        rounds,
        prior_scale: 1.0,
    }
}

/// A solution after the screening of its rows.
struct Screened<'a> {
    solved: Solved<'a>,
    noise: NoiseReport,
    /// The rows the robust weights down-weighted (`robust`): index and weight.
    flagged: Vec<(usize, Real)>,
    /// The inverse of the posterior normal matrix at `solved`, where [`group_fits`] found
    /// it there.
    h_inv: Option<DMatrix<Real>>,
}

/// A singular value of the scaled posterior factor below this fraction of the largest is a
/// direction the covariance leaves out (none, in practice: the prior bounds every direction).
const RANK_TOL: Real = 1e-12;

/// The statistics at a solution: the posterior covariance of the free unknowns `H^-1` (the
/// data's normal matrix with the prior's precision added; scaled by chi2/dof where a given
/// noise model disagrees with the residuals), the singular values of the column-scaled
/// factor of `H`, its condition number, the observability index.
fn statistics(
    problem: &Problem<'_>,
    sol: &LmNormalResult,
    prior: &Prior,
    free: Vec<Unknown>,
    noise: &NoiseReport,
    h_inv: Option<&DMatrix<Real>>,
) -> Result<Stats, IdentifyError> {
    let m_res = problem.n_residuals();
    let n_free = free.len();
    let dof = m_res.saturating_sub(n_free);
    let cannot = || bad("the model cannot be evaluated at the solution");
    let h = match &sol.normal_at_x {
        Some(ne) => ne.a.clone(),
        None => {
            prior
                .add_to(
                    problem.normal_equations(&sol.x).ok_or_else(cannot)?.1,
                    &sol.x,
                )
                .a
        }
    };
    let norms: Vec<Real> = (0..n_free)
        .map(|k| h[(k, k)].max(0.0).sqrt().max(Real::MIN_POSITIVE))
        .collect();
    let hs = DMatrix::from_fn(n_free, n_free, |i, k| h[(i, k)] / (norms[i] * norms[k]));
    // full rank (every singular value of R, R^T R = Hs, above RANK_TOL of the largest) is
    // proved without an SVD: sigma_max / sigma_min <= |R|_F |R^-1|_F, the Frobenius norms
    // bounding the 2-norms (and cond(R)^2 = cond(Hs) <= |Hs|_F |Hs^-1|_F)
    let given = h_inv.and_then(|hi| {
        let hs_inv = DMatrix::from_fn(n_free, n_free, |i, k| {
            0.5 * (hi[(i, k)] + hi[(k, i)]) * norms[i] * norms[k]
        });
        let bound = (hs.norm() * hs_inv.norm()).sqrt();
        (bound.is_finite() && bound * RANK_TOL < 1.0).then_some(hs_inv)
    });
    let mut cov = match given {
        Some(c) => c,
        None => scaled_covariance(&hs),
    };
    let factor = noise.covariance_scale;
    for i in 0..n_free {
        for k in 0..n_free {
            cov[(i, k)] *= factor / (norms[i] * norms[k]);
        }
    }
    Ok(Stats {
        free,
        cov,
        sv: Vec::new(),
        condition_number: Real::INFINITY,
        observability_index: 0.0,
        chi2_per_dof: Some(noise.chi2_per_dof),
        dof,
    })
}

/// `Hs^-1` of a scaled posterior normal matrix (unit diagonal), by its Cholesky factor `R`
/// (`R^T R = Hs`: its singular values are the scaled Jacobian's, the prior's rows stacked
/// under the data's); where `R` is not of full rank (below [`RANK_TOL`]), the
/// pseudo-inverse over its range.
fn scaled_covariance(hs: &DMatrix<Real>) -> DMatrix<Real> {
    let n_free = hs.nrows();
    let rs = match hs.clone().cholesky() {
        Some(c) => c.l().transpose(),
        None => r_from_normal(hs),
    };
    let inverse = rs
        .solve_upper_triangular(&DMatrix::identity(n_free, n_free))
        .filter(|ri| {
            let bound = rs.norm() * ri.norm();
            bound.is_finite() && bound * RANK_TOL < 1.0
        });
    match inverse {
        Some(ri) => &ri * ri.transpose(),
        None => {
            let (sv, v) = svd_square(&rs);
            let smax = sv.first().copied().unwrap_or(0.0);
            let kept = sv.iter().filter(|s| **s > RANK_TOL * smax).count();
            let w = DMatrix::from_fn(n_free, kept, |i, k| v[(i, k)] / sv[k]);
            &w * w.transpose()
        }
    }
}

/// The statistics of a solution.
struct Stats {
    free: Vec<Unknown>,
    cov: DMatrix<Real>,
    /// The data's own singular values (see [`what_the_data_see`]), and what they give:
    /// [`Stats::set_conditioning`].
    sv: Vec<Real>,
    condition_number: Real,
    observability_index: Real,
    chi2_per_dof: Option<Real>,
    dof: usize,
}

impl Stats {
    /// The data's own singular values `sv` over what they see, with the condition number and
    /// the observability index they give for `m_res` residual components (the prior makes
    /// every posterior well-conditioned; that says nothing of the data).
    fn set_conditioning(&mut self, sv: Vec<Real>, m_res: usize) {
        self.condition_number = match (sv.first(), sv.last()) {
            (Some(a), Some(b)) if *b > 0.0 => a / b,
            _ => Real::INFINITY,
        };
        self.observability_index = if !sv.is_empty() && sv.iter().all(|s| *s > 0.0) {
            (sv.iter().map(|s| s.ln()).sum::<Real>() / sv.len() as Real).exp()
                / (m_res as Real).sqrt()
        } else {
            0.0
        };
        self.sv = sv;
    }
}

/// RMS of the residual components of per-row blocks, mm.
fn rms_of_blocks(blocks: &[Vector3<Real>], sizes: &[usize]) -> Real {
    let (ss, n) = blocks
        .iter()
        .zip(sizes)
        .fold((0.0, 0usize), |(ss, n), (b, s)| {
            (ss + (0..*s).map(|k| b[k] * b[k]).sum::<Real>(), n + s)
        });
    (ss / n.max(1) as Real).sqrt()
}

/// A free machine parameter whose posterior standard uncertainty is at least this fraction
/// of its prior's is seen only through its prior (the data narrowed it by less than 10 %).
const PRIOR_ONLY: Real = 0.9;

/// The words (what the data cannot see, what only the prior decides) and the warnings.
fn words_and_warnings(
    setup: &Setup<'_>,
    described: Vec<String>,
    stats: &Stats,
    prior: &Prior,
    noise: &NoiseReport,
    residual_rms_mm: Real,
) -> (Vec<String>, Vec<String>) {
    let artefacts = setup.artefacts;
    let data = setup.data;
    let mut words = described;
    for w in words.iter_mut() {
        *w = w.replace("held at nominal", "kept near nominal by its prior");
    }
    for (k, w) in gauge_words(setup).into_iter().enumerate() {
        words.insert(k, w);
    }
    // parameters the data barely narrowed: their value and uncertainty are the prior's
    let prior_only: Vec<String> = stats
        .free
        .iter()
        .enumerate()
        .filter(|(k, u)| {
            let w = prior.inv_tol[*k];
            u.is_machine() && w > 0.0 && stats.cov[(*k, *k)].max(0.0).sqrt() * w >= PRIOR_ONLY
        })
        .map(|(_, u)| u.name(artefacts))
        .collect();
    if !prior_only.is_empty() {
        words.push(format!(
            "Seen only through the prior (the data narrow them by less than {:.0} %): {}: each \
             stays within its tolerance of nominal, and its uncertainty is the tolerance's.",
            100.0 * (1.0 - PRIOR_ONLY),
            prior_only.join(", ")
        ));
    }
    let mut warnings = Vec::new();
    if stats.condition_number > 1e6 {
        warnings.push(format!(
            "the identification is ill-conditioned (condition number {:.3e}): some parameters \
             are barely determined; add postures that move every joint",
            stats.condition_number
        ));
    }
    if noise.given && noise.covariance_scale != 1.0 {
        warnings.push(format!(
            "chi2/dof = {:.2}: the residuals ({residual_rms_mm:.4} mm RMS) disagree with the \
             given noise model ({} noise than stated, geometry the model lacks, or bad \
             seatings); the uncertainties are scaled by chi2/dof (their standard \
             uncertainties by {:.2})",
            noise.chi2_per_dof,
            if noise.chi2_per_dof > 1.0 {
                "more"
            } else {
                "less"
            },
            noise.chi2_per_dof.sqrt()
        ));
    }
    let tiny = artefacts
        .lengths
        .iter()
        .filter(|l| l.std_mm < super::model::LENGTH_STD_FLOOR_MM)
        .count();
    if tiny > 0 {
        warnings.push(format!(
            "{tiny} calibrated length(s) state a std_mm below {} mm: they are weighted as if \
             known to {} mm (no calibration is better)",
            super::model::LENGTH_STD_FLOOR_MM,
            super::model::LENGTH_STD_FLOOR_MM
        ));
    }
    if setup.repeated_rows > 0 {
        warnings.push(format!(
            "{} nest or sphere row(s) repeat an earlier posture of their target exactly (the \
             same encoder readings): a repeated row adds no information and counts once in \
             every check of how many postures there are",
            setup.repeated_rows
        ));
    }
    for (t, tg) in artefacts.targets.iter().enumerate() {
        let rows = setup.rows_per_target[t];
        if matches!(tg.kind, TargetKind::Nest) && rows > 0 && rows < limits::NEST_ROWS_WARN {
            warnings.push(format!(
                "nest `{}` is seated in only {rows} distinct postures: record at least {} (20 to \
                 30 is usual), turning every joint",
                tg.name,
                limits::NEST_ROWS_WARN
            ));
        }
    }
    for (k, m) in observe::joint_motion_deg(data).iter().enumerate() {
        if *m < limits::JOINT_MOTION_WARN_DEG {
            warnings.push(format!(
                "joint {} moves only {m:.2} deg over all the data: its zero offset and the \
                 lengths beyond it are weakly seen; add postures with joint {} turned across \
                 its range",
                k + 1,
                k + 1
            ));
        }
    }
    (words, warnings)
}

/// A Monte Carlo's figures of one unknown: standard uncertainty, 2.5 and 97.5 percentiles.
type McFigures = (Real, Real, Real);

/// Monte Carlo, when asked for: the data re-simulated at the solution with the stated noise
/// (and the prior's pseudo-observations redrawn), identified again.
fn monte_carlo_stage(
    problem: &Problem<'_>,
    sol: &LmNormalResult,
    prior: &Prior,
    stats: &Stats,
    setup: &Setup<'_>,
    opts: &IdentifyOptions<'_>,
    warnings: &mut Vec<String>,
) -> Result<Option<Vec<McFigures>>, IdentifyError> {
    let (Some(noise), n) = (&opts.noise, opts.monte_carlo) else {
        return Ok(None);
    };
    if n == 0 {
        return Ok(None);
    }
    let noop = || {};
    let progress: &(dyn Fn() + Sync) = opts.progress.unwrap_or(&noop);
    let trials = monte_carlo(problem, &sol.x, prior, noise, n, opts.seed, progress)?;
    if trials.len() < n {
        warnings.push(format!(
            "{} of {n} Monte Carlo trials did not converge and are left out",
            n - trials.len()
        ));
    }
    let mc = summarise(&trials, stats.free.len());
    let off: Vec<String> = stats
        .free
        .iter()
        .enumerate()
        .filter(|(k, _)| {
            let c = stats.cov[(*k, *k)].max(0.0).sqrt();
            c > 0.0 && ((mc[*k].0 - c) / c).abs() > limits::MC_DISAGREE
        })
        .map(|(_, u)| u.name(setup.artefacts))
        .collect();
    if !off.is_empty() {
        warnings.push(format!(
            "covariance and Monte Carlo disagree by more than {:.0} % for {}: the problem is \
             not linear over the noise (trust the Monte Carlo)",
            100.0 * limits::MC_DISAGREE,
            off.join(", ")
        ));
    }
    Ok(Some(mc))
}

/// What the report is made of.
struct Reported<'p, 'a> {
    problem: &'p Problem<'a>,
    sol: LmNormalResult,
    selection: observe::Selection,
    prior: &'p Prior,
    state: State,
    stats: Stats,
    noise: NoiseReport,
    mc: Option<Vec<McFigures>>,
    blocks_groups: Groups,
    residual_rms_mm: Real,
    point_std_mm: Real,
    length_500_std_mm: Real,
    words: Vec<String>,
    warnings: Vec<String>,
    down_weighted: Vec<(usize, Real)>,
}

/// The last stage: the identification's report.
fn report(setup: &Setup<'_>, r: Reported<'_, '_>) -> Identification {
    let artefacts = setup.artefacts;
    let Stats {
        free,
        cov,
        sv,
        condition_number,
        observability_index,
        chi2_per_dof,
        dof,
    } = r.stats;
    let mut params = Vec::with_capacity(setup.all_candidates.len());
    for u in &setup.all_candidates {
        let k = free.iter().position(|f| f == u);
        params.push(ParamReport {
            unknown: *u,
            name: u.name(artefacts),
            nominal: setup.start.get(*u),
            value: r.state.get(*u),
            std: k.map(|k| cov[(k, k)].max(0.0).sqrt()),
            held: k.is_none(),
            prior_std: k
                .map(|k| r.prior.inv_tol[k])
                .filter(|w| *w > 0.0)
                .map(|w| 1.0 / w),
            monte_carlo: match (k, &r.mc) {
                (Some(k), Some(mc)) => Some(mc[k]),
                _ => None,
            },
        });
    }
    let (by_kind, by_target, worst, row_residuals_mm) = r.blocks_groups;
    let (r_inst, _) = r.problem.instrument_rotation(&r.state.inst_w);
    Identification {
        machine: r.state.machine.clone(),
        params,
        instrument: setup
            .has_instrument
            .then(|| Pose::from_matrix(&r_inst, &r.state.inst_t)),
        target_centres_mm: r.state.centres_mm.iter().map(|c| [c.x, c.y, c.z]).collect(),
        unidentifiable: r.words,
        held: r.selection.held.clone(),
        singular_values: sv,
        candidate_singular_values: r.selection.singular_values,
        condition_number,
        observability_index,
        solver: SolverReport {
            iterations: r.sol.iterations,
            evaluations: r.sol.evaluations,
            converged: r.sol.converged,
            reason: r.sol.reason,
        },
        residuals_by_kind: by_kind,
        residuals_by_target: by_target,
        worst_rows: worst,
        row_residuals_mm,
        residual_rms_mm: r.residual_rms_mm,
        chi2_per_dof,
        dof,
        point_std_mm: r.point_std_mm,
        length_500_std_mm: r.length_500_std_mm,
        warnings: r.warnings,
        down_weighted: r
            .down_weighted
            .iter()
            .map(|(i, w)| DownWeighted {
                index: *i,
                weight: *w,
                sigma: HUBER_K / w,
            })
            .collect(),
        noise: r.noise,
        free,
        covariance: cov,
    }
}

/// The family-wise false-alarm rate of the screening: under the noise model, a clean data
/// set has a row flagged with about this probability (Bonferroni over the rows): one run in
/// ten thousand, so that a user is never sent hunting for a bad row that is only noise.
const SCREEN_ALPHA: Real = 1e-4;
/// A row is never flagged below this many standard deviations per axis (of the bulk of its
/// kind): real seatings have heavier tails than Gaussian noise (hand-guided robots show
/// isolated rows of up to 9 that are no mistake: a ball pressed into a socket at a stretched
/// posture), while a mislabelled row or a dropped ball is hundreds off (a 5 mm outlier in data
/// that scatter by 0.1 mm is 29).
const SCREEN_MIN_SIGMA: Real = 15.0;
/// A row whose residual is below this is round-off, whatever its standardized size, mm.
const SCREEN_FLOOR_MM: Real = 1e-6;
/// Huber's constant (per-axis standardized residual): 2 keeps 95 % efficiency and bounds
/// an outlier's pull to that of a 2-sigma row.
const HUBER_K: Real = 2.0;
/// Rounds of the robust reweighting at most.
const ROBUST_ROUNDS: usize = 10;

/// Median of `chi2(nu)` for 1 and 3 degrees of freedom.
fn chi2_median(nu: usize) -> Real {
    if nu == 1 {
        0.454_936_423_119_572_8
    } else {
        2.365_973_884_375_338
    }
}

/// The upper `p` quantile of the standard normal (Abramowitz and Stegun 26.2.23, error below
/// 4.5e-4), for `0 < p <= 0.5`.
fn normal_upper_quantile(p: Real) -> Real {
    let t = (-2.0 * p.ln()).sqrt();
    t - (2.515_517 + 0.802_853 * t + 0.010_328 * t * t)
        / (1.0 + 1.432_788 * t + 0.189_269 * t * t + 0.001_308 * t * t * t)
}

/// The upper `p` quantile of `chi2(nu)` (Wilson and Hilferty's cube-root normal form).
fn chi2_upper_quantile(nu: usize, p: Real) -> Real {
    let nu = nu as Real;
    let z = normal_upper_quantile(p);
    let c = 2.0 / (9.0 * nu);
    nu * (1.0 - c + z * c.sqrt()).powi(3)
}

/// Every data row's standardized squared residual, with its dimension: the whitened squared
/// residual over its expected value (the dimension less the row's leverage), times the
/// dimension, over what the bulk of its group's rows shows where that exceeds the weights'
/// noise (the median over the median of chi2: an outlier cannot hide by inflating it):
/// chi2-distributed with that many degrees of freedom for a clean row.
fn standardized_rows(solved: &Solved<'_>, leverage: &[Real], given: bool) -> Vec<(Real, usize)> {
    let p = &solved.problem;
    let r = &solved.sol.residuals;
    let rows: Vec<(Real, usize, usize)> = p
        .data
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let (off, size) = (p.layout.offsets[i], p.layout.sizes[i]);
            let t = (0..size).map(|k| r[off + k].powi(2)).sum::<Real>();
            // a row the unknowns follow almost entirely says nothing of itself
            let expected = (size as Real - leverage[i]).max(0.05 * size as Real);
            (t * size as Real / expected, size, kind_index(&o.kind))
        })
        .collect();
    let mut scale = [1.0; 3];
    for (g, s) in scale.iter_mut().enumerate() {
        let mut ts: Vec<Real> = rows
            .iter()
            .filter(|(_, _, k)| *k == g)
            .map(|(t, _, _)| *t)
            .collect();
        if ts.is_empty() {
            continue;
        }
        let dim = rows.iter().find(|(_, _, k)| *k == g).map_or(3, |r| r.1);
        // the middle value (the element a sort would put there, without sorting)
        let mid = ts.len() / 2;
        let med = *ts.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1;
        // judged against the bulk of the rows. With a given noise model, never against a
        // bulk tighter than the weights say (a model that overstates some rows' noise would
        // make the others look like outliers); an estimated noise came from these residuals,
        // outliers included, so the bulk is the measure
        let robust = med / chi2_median(dim);
        *s = if given {
            robust.max(1.0)
        } else {
            robust.max(Real::MIN_POSITIVE)
        };
    }
    rows.iter()
        .map(|(t, size, g)| (t / scale[*g], *size))
        .collect()
}

/// The rows beyond the screening threshold, with what they fit better.
fn bad_rows(
    solved: &Solved<'_>,
    leverage: &[Real],
    given: bool,
) -> Result<Vec<BadRow>, IdentifyError> {
    let p = &solved.problem;
    let u = standardized_rows(solved, leverage, given);
    let n_rows = u.len().max(1) as Real;
    let beyond: Vec<usize> = u
        .iter()
        .enumerate()
        .filter(|(_, (ui, dim))| {
            let threshold = chi2_upper_quantile(*dim, SCREEN_ALPHA / n_rows)
                .max(SCREEN_MIN_SIGMA.powi(2) * *dim as Real);
            *ui > threshold
        })
        .map(|(i, _)| i)
        .collect();
    if beyond.is_empty() {
        return Ok(Vec::new());
    }
    // the rows' residuals in mm (not whitened), for the rows beyond the threshold
    let state = p.state(&solved.sol.x)?;
    let blocks = p
        .residual_blocks(&state)
        .ok_or_else(|| bad("the residuals are not finite at the solution"))?;
    let mut out = Vec::new();
    for i in beyond {
        let (ui, dim) = &u[i];
        let o = &p.data[i];
        let b = blocks[i];
        let (target, residual_mm) = match o.kind {
            ObsKind::Nest { target } => (Some(target), b.norm()),
            ObsKind::Sphere { target } => (Some(target), b[0].abs()),
            ObsKind::Point { .. } => (None, b.norm()),
        };
        if residual_mm < SCREEN_FLOOR_MM {
            continue;
        }
        // a nest row that sits far better in another nest: mislabelled?
        let mut better = None;
        if let ObsKind::Nest { target } = o.kind {
            let point = b + state.centres_mm[target];
            for (t, tg) in p.artefacts.targets.iter().enumerate() {
                if t == target || !matches!(tg.kind, TargetKind::Nest) {
                    continue;
                }
                let d = (point - state.centres_mm[t]).norm();
                if d < residual_mm / 3.0 && better.map_or(true, |(_, bd)| d < bd) {
                    better = Some((t, d));
                }
            }
        }
        out.push(BadRow {
            index: i,
            target,
            residual_mm,
            standardized: (ui / *dim as Real).sqrt(),
            better_target: better.map(|b| b.0),
            better_mm: better.map(|b| b.1),
        });
    }
    Ok(out)
}

/// The screening stage: rows beyond a robust threshold are named and the run refused, unless
/// robust weights are asked for, which down-weight them by iterative reweighting (Huber's
/// weights: a convex cost, so the solution does not depend on the start, and an outlier
/// pulls no harder than a row at `HUBER_K` sigma).
fn screen<'a>(
    setup: &'a Setup<'a>,
    weighted: Weighted<'a>,
    opts: &IdentifyOptions<'_>,
) -> Result<Screened<'a>, IdentifyError> {
    let Weighted {
        solved,
        noise,
        leverage,
        h_inv,
    } = weighted;
    let bad = bad_rows(&solved, &leverage, noise.given)?;
    if !opts.robust {
        if !bad.is_empty() {
            return Err(IdentifyError::BadRows(bad));
        }
        return Ok(Screened {
            solved,
            noise,
            flagged: Vec::new(),
            h_inv,
        });
    }
    let base = solved
        .problem
        .weights
        .clone()
        .unwrap_or_else(|| unit_weights(&solved.problem));
    let mut current = solved;
    let mut w_prev: Vec<Real> = vec![1.0; setup.data.len()];
    let mut at_current = Some((leverage, h_inv));
    // the posterior's inverse at `current` (none after a solution without its fits)
    let mut inverse = None;
    for _ in 0..ROBUST_ROUNDS {
        let (leverage, h_inv) = match at_current.take() {
            Some(l) => l,
            None => {
                let f = group_fits(&current)?;
                (f.leverage, f.h_inv)
            }
        };
        inverse = h_inv;
        let u = standardized_rows(&current, &leverage, noise.given);
        let w: Vec<Real> = u
            .iter()
            .map(|(ui, dim)| {
                let a = (ui / *dim as Real).sqrt();
                if a <= HUBER_K {
                    1.0
                } else {
                    HUBER_K / a
                }
            })
            .collect();
        let change = w
            .iter()
            .zip(&w_prev)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, Real::max);
        if change < 1e-3 {
            break;
        }
        let weights: Vec<Whiten> = base
            .iter()
            .enumerate()
            .map(|(i, wi)| {
                let s = w.get(i).map_or(1.0, |v| v.sqrt());
                match wi {
                    Whiten::M(l) => Whiten::M(l * s),
                    Whiten::S(k) => Whiten::S(k * s),
                }
            })
            .collect();
        current = resolve(setup, current, &Some(weights), &opts.prior, None)?;
        inverse = None;
        w_prev = w;
    }
    let flagged = w_prev
        .iter()
        .enumerate()
        .filter(|(_, w)| **w < 1.0)
        .map(|(i, w)| (i, *w))
        .collect();
    Ok(Screened {
        solved: current,
        noise,
        flagged,
        h_inv: inverse,
    })
}

/// Zero offsets are periodic: a change of whole turns (the solver may wander by one where
/// the data see a joint's offset weakly) is taken off, leaving the change in (-180, 180] deg.
fn whole_turns_removed(s: State, start: &State, free: &[Unknown]) -> Result<State, IdentifyError> {
    let mut out = s;
    for u in free {
        if let Unknown::Machine(p @ Param::Link(_, LinkParam::ThetaOffset)) = u {
            let v0 = start.get(*u);
            let d = out.get(*u) - v0;
            let turns = (d / std::f64::consts::TAU).round();
            if turns != 0.0 {
                out = set_unknown(
                    &out,
                    Unknown::Machine(*p),
                    v0 + d - turns * std::f64::consts::TAU,
                )?;
            }
        }
    }
    Ok(out)
}

/// A copy of a state with one unknown set.
fn set_unknown(s: &State, u: Unknown, v: Real) -> Result<State, IdentifyError> {
    let mut out = s.clone();
    match u {
        Unknown::Machine(p) => out.machine = crate::kinematics::with_param(&s.machine, p, v)?,
        Unknown::TargetCentre { target, axis } => out.centres_mm[target][axis] = v,
        Unknown::InstrumentTranslation(i) => out.inst_t[i] = v,
        Unknown::InstrumentRotation(i) => out.inst_w[i] = v,
    }
    Ok(out)
}

/// Whether the nominal model misses any sphere by more than half its radius (after fitting
/// the sphere's centre): then the sphere rows are too far from the answer to start with.
fn spheres_off_at_start(
    nominal: &Machine,
    artefacts: &Artefacts,
    data: &[Observation],
    start: &State,
    probe_points_mm: &[Vector3<Real>],
) -> bool {
    data.iter().zip(probe_points_mm).any(|(o, p)| match o.kind {
        ObsKind::Sphere { target } => match artefacts.targets[target].kind {
            TargetKind::Sphere { diameter_mm } => {
                let rho = 0.5 * (diameter_mm + nominal.probe().ball_diameter_mm);
                ((p - start.centres_mm[target]).norm() - rho).abs() > 0.5 * rho
            }
            TargetKind::Nest => false,
        },
        _ => false,
    })
}

/// The identification of the rows other than sphere rows (and of the lengths between other
/// targets), for a start: `None` when it cannot be done.
fn presolve_without_spheres(
    nominal: &Machine,
    artefacts: &Artefacts,
    data: &[Observation],
    opts: &IdentifyOptions<'_>,
) -> Option<Machine> {
    let is_sphere = |t: usize| {
        matches!(
            artefacts.targets.get(t).map(|t| t.kind),
            Some(TargetKind::Sphere { .. })
        )
    };
    let rows: Vec<Observation> = data
        .iter()
        .filter(|o| !matches!(o.kind, ObsKind::Sphere { .. }))
        .cloned()
        .collect();
    let mut reduced = artefacts.clone();
    reduced
        .lengths
        .retain(|l| !is_sphere(l.between[0]) && !is_sphere(l.between[1]));
    let sub = IdentifyOptions {
        monte_carlo: 0,
        progress: None,
        ..opts.clone()
    };
    identify(nominal, &reduced, &rows, &sub)
        .ok()
        .map(|id| id.machine)
}

/// Refuse results nobody should believe.
fn plausible(
    nominal: &Machine,
    identified: &Machine,
    free: &[Unknown],
    residual_rms_mm: Real,
) -> Result<(), IdentifyError> {
    let fail = |what: String| IdentifyError::Implausible {
        what,
        residual_rms_mm,
    };
    if !residual_rms_mm.is_finite() || residual_rms_mm > limits::RESIDUAL_RMS_MM {
        return Err(fail(format!(
            "the residual RMS exceeds {} mm",
            limits::RESIDUAL_RMS_MM
        )));
    }
    for u in free {
        if let Unknown::Machine(p) = u {
            let d = crate::kinematics::param_value(identified, *p)
                - crate::kinematics::param_value(nominal, *p);
            if !d.is_finite() {
                return Err(fail(format!("{} is not finite", p.name())));
            }
            if p.is_angle() {
                if rad_to_deg(d).abs() > limits::ANGLE_CHANGE_DEG {
                    return Err(fail(format!(
                        "{} changed by {:.3} deg (more than {} deg)",
                        p.name(),
                        rad_to_deg(d),
                        limits::ANGLE_CHANGE_DEG
                    )));
                }
            } else if d.abs() > limits::LENGTH_CHANGE_MM {
                return Err(fail(format!(
                    "{} changed by {d:.3} mm (more than {} mm)",
                    p.name(),
                    limits::LENGTH_CHANGE_MM
                )));
            }
        }
    }
    Ok(())
}

type Groups = (
    Vec<ResidualGroup>,
    Vec<ResidualGroup>,
    Vec<RowResidual>,
    Vec<Real>,
);

/// Residual statistics per kind and per target, the worst rows, and every row's residual
/// (data order, then the lengths).
/// How many of the worst rows an identification reports.
const WORST_ROWS: usize = 10;

fn residual_groups(
    artefacts: &Artefacts,
    data: &[Observation],
    blocks: &[Vector3<Real>],
) -> Groups {
    let mut rows: Vec<RowResidual> = Vec::with_capacity(blocks.len());
    let mut by_kind: BTreeMap<DataKind, Vec<Real>> = BTreeMap::new();
    // per target (the instrument last), named once at the end
    let nt = artefacts.targets.len();
    let mut per_target: Vec<Vec<Real>> = vec![Vec::new(); nt + 1];
    for (i, (o, b)) in data.iter().zip(blocks).enumerate() {
        let (kind, at, len) = match o.kind {
            ObsKind::Point { .. } => (DataKind::Point, nt, b.norm()),
            ObsKind::Nest { target } => (DataKind::Nest, target, b.norm()),
            ObsKind::Sphere { target } => (DataKind::Sphere, target, b[0].abs()),
        };
        rows.push(RowResidual {
            index: i,
            kind,
            residual_mm: len,
        });
        by_kind.entry(kind).or_default().push(len);
        per_target[at].push(len);
    }
    let mut by_target: BTreeMap<String, Vec<Real>> = BTreeMap::new();
    for (at, v) in per_target.into_iter().enumerate() {
        if v.is_empty() {
            continue;
        }
        let name = match artefacts.targets.get(at) {
            Some(t) => t.name.clone(),
            None => "instrument".to_string(),
        };
        by_target.entry(name).or_default().extend(v);
    }
    for (li, l) in artefacts.lengths.iter().enumerate() {
        let b = blocks[data.len() + li];
        rows.push(RowResidual {
            index: data.len() + li,
            kind: DataKind::Length,
            residual_mm: b[0].abs(),
        });
        by_kind
            .entry(DataKind::Length)
            .or_default()
            .push(b[0].abs());
        let name = format!(
            "length {}-{}",
            artefacts.targets[l.between[0]].name, artefacts.targets[l.between[1]].name
        );
        by_target.entry(name).or_default().push(b[0].abs());
    }
    let group = |name: String, v: &[Real]| ResidualGroup {
        name,
        rows: v.len(),
        rms_mm: (v.iter().map(|x| x * x).sum::<Real>() / v.len().max(1) as Real).sqrt(),
        max_mm: v.iter().cloned().fold(0.0, Real::max),
    };
    let kinds = by_kind
        .iter()
        .map(|(k, v)| group(k.code().to_string(), v))
        .collect();
    let targets = by_target.iter().map(|(k, v)| group(k.clone(), v)).collect();
    let every: Vec<Real> = rows.iter().map(|r| r.residual_mm).collect();
    // the ten largest, largest first (ties in row order, as a stable sort would give them),
    // without sorting every row
    let order = |a: &RowResidual, b: &RowResidual| {
        b.residual_mm
            .total_cmp(&a.residual_mm)
            .then(a.index.cmp(&b.index))
    };
    if rows.len() > WORST_ROWS {
        rows.select_nth_unstable_by(WORST_ROWS - 1, order);
        rows.truncate(WORST_ROWS);
    }
    rows.sort_by(order);
    (kinds, targets, rows, every)
}

/// What the exact gauge holds, in words: the overall scale (when nothing fixes it) and the
/// arm's placement (when no row refers to a known place).
fn gauge_words(setup: &Setup<'_>) -> Vec<String> {
    let artefacts = setup.artefacts;
    let mut words = Vec::new();
    if let Some(g) = setup.scale_gauge {
        words.push(format!(
            "The overall scale is not seen: the data hold no calibrated length, sphere, \
             known nest position or instrument reading, so every length could grow in \
             proportion; {} is held at nominal to fix it. Add a calibrated length \
             ([[length]] in the artefacts file).",
            g.name(artefacts)
        ));
    }
    if !setup.rigid.is_empty() {
        let names: Vec<String> = setup.rigid.iter().map(|u| u.name(artefacts)).collect();
        words.push(format!(
            "The arm's placement is not seen: no row refers to a known place (a nest or \
             sphere of given position, or instrument readings in the arm's own frame), so \
             every rigid motion of the arm is taken up by the unknown {}. {} are held at \
             nominal.",
            if setup.n_points > 0 && !artefacts.instrument_is_base {
                "target centres and instrument pose"
            } else {
                "target centres"
            },
            names.join(", ")
        ));
    }
    words
}

/// What a design needs of an identification's first stage ([`setup`]) over the rows it may
/// end with: the unknowns the solver may free (the exact gauge left out), the start state
/// (the prior's centre) and the instrument's start rotation, and the gauge in words.
pub(crate) struct DesignSetup {
    pub candidates: Vec<Unknown>,
    pub start: State,
    pub r0: Matrix3<Real>,
    pub has_instrument: bool,
    pub gauge_words: Vec<String>,
}

/// [`setup`] for a design: the same checks, start values, candidates and exact gauge that
/// `identify` would find for these rows.
pub(crate) fn design_setup(
    nominal: &Machine,
    artefacts: &Artefacts,
    data: &[Observation],
    opts: &IdentifyOptions<'_>,
) -> Result<DesignSetup, IdentifyError> {
    check_options(opts)?;
    let s = setup(nominal, artefacts, data, opts)?;
    Ok(DesignSetup {
        gauge_words: gauge_words(&s),
        candidates: s.candidates.clone(),
        start: s.start.clone(),
        r0: s.r0,
        has_instrument: s.has_instrument,
    })
}
