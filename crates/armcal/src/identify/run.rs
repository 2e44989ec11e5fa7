//! The identification from start to end: checks, start values, the choice of unknowns, the
//! solution, the statistics.

use super::model::{ParamSelection, Problem, State, Unknown};
use super::observe::{self, describe};
use super::solve::{
    levenberg_marquardt_normal_from, r_from_normal, singular_values, svd_square, LmNormalResult,
    LmOptions, NormalEquations,
};
use super::uncertainty::{monte_carlo, point_and_length_std, summarise};
use super::{
    Artefacts, DataKind, Identification, IdentifyError, NoiseModel, ObsKind, Observation,
    ParamReport, ResidualGroup, RowResidual, SolverReport, TargetKind,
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
    /// The noise model (weights the rows; needed for Monte Carlo).
    pub noise: Option<NoiseModel>,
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
            monte_carlo: 0,
            seed: 1,
            progress: None,
        }
    }
}

fn bad(msg: impl Into<String>) -> IdentifyError {
    IdentifyError::BadData(msg.into())
}

/// Rows per target, and checks that every row fits the artefacts.
fn check(
    nominal: &Machine,
    artefacts: &Artefacts,
    data: &[Observation],
) -> Result<Vec<usize>, IdentifyError> {
    if data.is_empty() {
        return Err(bad("no identification data"));
    }
    let dof = nominal.dof();
    let mut rows = vec![0usize; artefacts.targets.len()];
    for (i, o) in data.iter().enumerate() {
        if o.joints_rad.len() != dof {
            return Err(bad(format!(
                "row {}: {} joint angles for a {dof}-joint machine",
                i + 1,
                o.joints_rad.len()
            )));
        }
        if o.joints_rad.iter().any(|v| !v.is_finite()) {
            return Err(bad(format!("row {}: a joint angle is not finite", i + 1)));
        }
        let (t, want_nest) = match o.kind {
            ObsKind::Point { point_mm } => {
                if point_mm.iter().any(|v| !v.is_finite()) {
                    return Err(bad(format!("row {}: the point is not finite", i + 1)));
                }
                continue;
            }
            ObsKind::Nest { target } => (target, true),
            ObsKind::Sphere { target } => (target, false),
        };
        let Some(tg) = artefacts.targets.get(t) else {
            return Err(bad(format!("row {}: unknown target {t}", i + 1)));
        };
        let is_nest = matches!(tg.kind, TargetKind::Nest);
        if is_nest != want_nest {
            return Err(bad(format!(
                "row {}: target `{}` is a {} but the row says {}",
                i + 1,
                tg.name,
                if is_nest { "nest" } else { "sphere" },
                if want_nest { "nest" } else { "sphere" }
            )));
        }
        rows[t] += 1;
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
                "target `{}` has {} row(s): a {} of unknown position needs at least {needed} to \
                 say anything about the arm",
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
    Ok(rows)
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
/// `nominal` is the start and the value of every held parameter; `artefacts` names the
/// targets the rows refer to. See the module documentation for the model.
pub fn identify(
    nominal: &Machine,
    artefacts: &Artefacts,
    data: &[Observation],
    opts: &IdentifyOptions<'_>,
) -> Result<Identification, IdentifyError> {
    let rows_per_target = check(nominal, artefacts, data)?;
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
    // from the nominal machine, the start values are the ones just found
    let (init, r0) = match &presolved {
        Some(m) => {
            let (s, r, _) = start_state(m, artefacts, data, has_instrument)?;
            (s, r)
        }
        None => (start.clone(), r0_nominal),
    };
    // the artefacts' and the instrument's start values are the ones found there; the machine's
    // nominal values stay the nominal machine's (what held parameters are held at)
    start.centres_mm = init.centres_mm.clone();
    start.inst_t = init.inst_t;

    // candidates, in order of preference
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
    // the machine's parameters in their canonical order, except that the probe vector comes
    // before the last link: the ball is a point, and its Cartesian place in the probe frame
    // describes it without the singularity of the last link's polar offsets (a ball near the
    // last axis would otherwise put its direction into theta_offset_N)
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

    // The overall scale: nothing in data of nests alone fixes it (every length may grow in
    // proportion, even down to an arm of no size, where every nest coincides). This is known
    // from the data's make-up, before any numbers: hold the longest length at nominal.
    let scale_fixed = !artefacts.lengths.is_empty()
        || n_points > 0
        || artefacts.targets.iter().enumerate().any(|(t, tg)| {
            rows_per_target[t] > 0
                && (tg.position_mm.is_some() || matches!(tg.kind, TargetKind::Sphere { .. }))
        });
    let mut gauge: Option<Unknown> = None;
    // No absolute frame: when no row refers to a known place (a target of given position, or
    // instrument readings in the arm's own frame), every rigid motion of the arm is taken up by
    // the unknown centres or the instrument pose. The unknowns that are rigid motions of all
    // probed points are the base pose, joint 1's zero offset (a turn about axis 1) and d_1 (a
    // shift along it): they are held from the start, because at the nominal start the rows of
    // one nest do not yet coincide and a turn of the whole set is only nearly absorbed there.
    let absolute_frame = (n_points > 0 && artefacts.instrument_is_base)
        || artefacts
            .targets
            .iter()
            .enumerate()
            .any(|(t, tg)| tg.position_mm.is_some() && rows_per_target[t] > 0);
    let rigid: Vec<Unknown> = if absolute_frame {
        Vec::new()
    } else {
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
    };
    // Unknowns the data see so weakly that their standard uncertainty would exceed
    // `limits::WEAK_*` are held too (found after a solution, then solved again without them).
    let mut weak: Vec<(Unknown, Real)> = Vec::new();
    let all_candidates = candidates;
    let (problem, sol, selection, state, blocks, residual_rms_mm, stats) = loop {
        let candidates: Vec<Unknown> = all_candidates
            .iter()
            .copied()
            .filter(|u| !weak.iter().any(|(w, _)| w == u) && !rigid.contains(u))
            .collect();
        let mut full = Problem::new(
            artefacts,
            data,
            candidates.clone(),
            start.clone(),
            r0,
            has_instrument,
        );
        if let Some(n) = &opts.noise {
            full.set_noise(n)?;
        }
        let weights = full.weights.clone();
        let lm = LmOptions::default();
        // Choose the free unknowns where the rows agree: at the start they do not (the nominal
        // model puts one nest's rows at different places, so a rotation of the whole set is not
        // yet exactly absorbed by the nest centres). Choose, solve, and choose again at the
        // solution until the choice stands (twice is the rule, three times the limit).
        let mut current = init.clone();
        let mut chosen: Option<Vec<Unknown>> = None;
        let mut outcome: Option<(Problem, LmNormalResult, observe::Selection)> = None;
        // every candidate's normal equations where the solver last evaluated in Gauss-Newton's
        // tail (at the unknowns `x` of that solution), to choose again there without another
        // pass over the rows
        let mut tail: Option<(DVector<Real>, DVector<Real>, NormalEquations)> = None;
        for _round in 0..3 {
            full.base = current.clone();
            let x_all = full.x0();
            let cannot = || {
                bad(
                    "the model cannot be evaluated (a probe ball at a sphere's centre, or \
                     non-finite values)",
                )
            };
            // the choice is made on the factor of every candidate's normal matrix, summed
            // block of rows by block of rows (the Jacobian is never held whole; its accuracy is
            // `r_from_normal`'s), at the start and again at the solution. At the start the
            // solver's first evaluation is a part of them when it starts from this state; at
            // the solution they are those of the solver's last evaluation, when that was at the
            // solution (the usual case), else one more pass.
            let at_solution = match (tail.take(), &outcome) {
                (Some((x, res, ne)), Some((_, sol, _))) if x == sol.x => Some((res, ne)),
                _ => None,
            };
            let (res_all, ne_all) = match at_solution {
                Some(e) => e,
                None => full.normal_equations(&x_all).ok_or_else(cannot)?,
            };
            let r_all = r_from_normal(&ne_all.a);
            let mut at_start = chosen.is_none().then_some((res_all, ne_all));
            // the free unknowns of a choice (candidate indices) and, when nothing fixes the
            // scale, the length held for it: the longest length the data do see (of a pair
            // b_k, d_(k+1) the kept one: holding the other would leave its partner free to
            // carry the scale)
            let free_of = |idx: &[usize]| {
                let mut free: Vec<Unknown> = idx.iter().map(|i| candidates[*i]).collect();
                let mut g = None;
                if !scale_fixed {
                    g = free
                        .iter()
                        .filter(|u| u.is_machine() && !u.is_angle())
                        .max_by(|a, b| start.get(**a).abs().total_cmp(&start.get(**b).abs()))
                        .copied();
                    free.retain(|u| Some(*u) != g);
                }
                (free, g)
            };
            // the free unknowns first: a choice that stands needs no more, and the rest of a
            // new choice (what is held, in which combinations; the singular values) is for
            // the report, made while the solver runs
            let kept = observe::free_columns(&r_all);
            let (free, g) = free_of(&kept);
            if !scale_fixed {
                gauge = g;
            }
            if chosen.as_ref() == Some(&free) {
                break;
            }
            let choice = || observe::select_given(&r_all, &candidates, x_all.as_slice(), kept);
            // holding more unknowns cannot make the rest dependent: a choice that only drops
            // unknowns stands without another look once solved
            let only_drops = chosen
                .as_ref()
                .is_some_and(|c| free.iter().all(|u| c.contains(u)));
            if !free.iter().any(Unknown::is_machine) {
                return Err(IdentifyError::NothingIdentifiable(
                    describe(&choice(), artefacts, data).join(" "),
                ));
            }
            // held unknowns go back to their nominal values
            let mut moved = false;
            for u in candidates.iter().filter(|u| !free.contains(u)) {
                moved |= current.get(*u).to_bits() != start.get(*u).to_bits();
                current = set_unknown(&current, *u, start.get(*u))?;
            }
            // the free unknowns' places among the candidates
            let idx: Vec<usize> = free
                .iter()
                .filter_map(|u| candidates.iter().position(|c| c == u))
                .collect();
            let within = idx.len() == free.len();
            // where nothing moved, the free unknowns' normal equations at the start are a
            // part of all the candidates'
            let first = match at_start.take() {
                Some((res, ne)) if !moved && within => Some((res, ne.select(&idx))),
                _ => None,
            };
            let mut problem = Problem::new(
                artefacts,
                data,
                free.clone(),
                current.clone(),
                r0,
                has_instrument,
            );
            problem.weights = weights.clone();
            let x0 = problem.x0();
            // the solver works on the normal equations summed over blocks of rows: the
            // Jacobian (8 bytes x residuals x unknowns) is never held whole
            drop(outcome.take());
            // in Gauss-Newton's tail the point is likely the solution: every candidate's
            // normal equations there (the free unknowns' are a part of them), kept for the
            // next choice
            let solve = || {
                let last_wide = std::cell::RefCell::new(None);
                let eval = |x: &DVector<Real>, near_end: bool| {
                    if !(near_end && within) {
                        return problem.normal_equations(x);
                    }
                    let s = problem.state(x).ok()?;
                    let xf = DVector::from_iterator(
                        candidates.len(),
                        candidates.iter().map(|u| s.get(*u)),
                    );
                    let (res, ne) = full.normal_equations(&xf)?;
                    let part = ne.select(&idx);
                    *last_wide.borrow_mut() = Some((x.clone(), res.clone(), ne));
                    Some((res, part))
                };
                let sol =
                    levenberg_marquardt_normal_from(eval, |x| problem.residuals(x), x0, first, &lm);
                (sol, last_wide.into_inner())
            };
            let (selection, (sol, last)) = rayon::join(choice, solve);
            let sol = sol.ok_or_else(|| bad("the model cannot be evaluated at the start"))?;
            tail = last;
            current = problem.state(&sol.x)?;
            chosen = Some(free);
            outcome = Some((problem, sol, selection));
            if only_drops {
                break;
            }
        }
        let Some((problem, sol, selection)) = outcome else {
            return Err(bad("no unknowns to solve for"));
        };
        let free = problem.free.clone();
        let state = whole_turns_removed(problem.state(&sol.x)?, &start, &free)?;
        // the residuals of every row, and the statistics, side by side
        let (blocks, stats) = rayon::join(
            || {
                problem
                    .residual_blocks(&state)
                    .ok_or_else(|| bad("the residuals are not finite at the solution"))
            },
            || statistics(&problem, &sol, free.clone(), opts.noise.is_some()),
        );
        let (blocks, stats) = (blocks?, stats?);
        let comps: Vec<Real> = blocks
            .iter()
            .zip(&problem.layout.sizes)
            .flat_map(|(b, s)| (0..*s).map(move |k| b[k]))
            .collect();
        let residual_rms_mm =
            (comps.iter().map(|v| v * v).sum::<Real>() / comps.len().max(1) as Real).sqrt();
        let cov = &stats.cov;
        let newly: Vec<(Unknown, Real)> = free
            .iter()
            .enumerate()
            .filter_map(|(k, u)| {
                let sd = cov[(k, k)].max(0.0).sqrt();
                let limit = if u.is_angle() {
                    limits::WEAK_ANGLE_STD_RAD
                } else {
                    limits::WEAK_LENGTH_STD_MM
                };
                (u.is_machine() && sd > limit).then_some((*u, sd))
            })
            .collect();
        if newly.is_empty() || weak.len() > all_candidates.len() {
            break (
                problem,
                sol,
                selection,
                state,
                blocks,
                residual_rms_mm,
                stats,
            );
        }
        weak.extend(newly);
    };
    if !sol.converged {
        return Err(IdentifyError::NotConverged {
            iterations: sol.iterations,
            residual_rms_mm,
            reason: sol.reason,
        });
    }
    let Stats {
        free,
        cov,
        sv,
        condition_number,
        observability_index,
        chi2_per_dof,
        dof,
    } = stats;
    plausible(nominal, &state.machine, &free, residual_rms_mm)?;
    let candidates = all_candidates;
    // the words, the warnings and the residual groups while the point and length uncertainty
    // is sampled (independent: each is the same whatever the order)
    let ((point_std_mm, length_500_std_mm), (words, mut warnings, groups)) = rayon::join(
        || point_and_length_std(&state.machine, &free, &cov, 500.0, 100, opts.seed),
        || {
            let mut words = describe(&selection, artefacts, data);
            if !rigid.is_empty() {
                let names: Vec<String> = rigid.iter().map(|u| u.name(artefacts)).collect();
                words.insert(
                    0,
                    format!(
                        "The arm's placement is not seen: no row refers to a known place (a nest or \
                         sphere of given position, or instrument readings in the arm's own frame), so \
                         every rigid motion of the arm is taken up by the unknown {}. {} are held at \
                         nominal.",
                        if n_points > 0 && !artefacts.instrument_is_base {
                            "target centres and instrument pose"
                        } else {
                            "target centres"
                        },
                        names.join(", ")
                    ),
                );
            }
            if let Some(g) = gauge {
                words.insert(
                    0,
                    format!(
                        "The overall scale is not seen: the data hold no calibrated length, sphere, \
                         known nest position or instrument reading, so every length could grow in \
                         proportion; {} is held at nominal to fix it. Add a calibrated length \
                         ([[length]] in the artefacts file).",
                        g.name(artefacts)
                    ),
                );
            }
            for (u, sd) in &weak {
                let (v, unit) = if u.is_angle() {
                    (rad_to_deg(*sd), "deg")
                } else {
                    (*sd, "mm")
                };
                words.push(format!(
                    "{} is barely seen by these data: its standard uncertainty would be {v:.3} {unit}, \
                     so it is held at nominal.",
                    u.name(artefacts)
                ));
            }
            let mut warnings = Vec::new();
            if condition_number > 1e6 {
                warnings.push(format!(
                    "the identification is ill-conditioned (condition number {condition_number:.3e}): \
                     some parameters are barely determined; add postures that move every joint"
                ));
            }
            if let Some(c) = chi2_per_dof.filter(|c| *c > limits::CHI2_WARN) {
                warnings.push(format!(
                    "chi2/dof = {c:.2}: the residuals ({residual_rms_mm:.4} mm RMS) are larger than the \
                     noise model explains (geometry the model lacks, bad seatings, or more noise than \
                     stated); the uncertainties assume the noise model"
                ));
            }
            for (t, tg) in artefacts.targets.iter().enumerate() {
                if matches!(tg.kind, TargetKind::Nest)
                    && rows_per_target[t] > 0
                    && rows_per_target[t] < limits::NEST_ROWS_WARN
                {
                    warnings.push(format!(
                        "nest `{}` is seated in only {} postures: record at least {} (20 to 30 is \
                         usual), turning every joint",
                        tg.name,
                        rows_per_target[t],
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

            // Monte Carlo
            let groups = residual_groups(artefacts, data, &blocks);
            (words, warnings, groups)
        },
    );

    let mc = match (&opts.noise, opts.monte_carlo) {
        (Some(noise), n) if n > 0 => {
            let noop = || {};
            let progress: &(dyn Fn() + Sync) = opts.progress.unwrap_or(&noop);
            let trials = monte_carlo(&problem, &sol.x, noise, n, opts.seed, progress)?;
            if trials.len() < n {
                warnings.push(format!(
                    "{} of {n} Monte Carlo trials did not converge and are left out",
                    n - trials.len()
                ));
            }
            Some(summarise(&trials, free.len()))
        }
        _ => None,
    };
    if let Some(mc) = &mc {
        let off: Vec<String> = free
            .iter()
            .enumerate()
            .filter(|(k, _)| {
                let c = cov[(*k, *k)].max(0.0).sqrt();
                c > 0.0 && ((mc[*k].0 - c) / c).abs() > limits::MC_DISAGREE
            })
            .map(|(_, u)| u.name(artefacts))
            .collect();
        if !off.is_empty() {
            warnings.push(format!(
                "covariance and Monte Carlo disagree by more than {:.0} % for {}: the problem \
                 is not linear over the noise (trust the Monte Carlo)",
                100.0 * limits::MC_DISAGREE,
                off.join(", ")
            ));
        }
    }

    // reports
    let mut params = Vec::with_capacity(candidates.len());
    for u in &candidates {
        let k = free.iter().position(|f| f == u);
        params.push(ParamReport {
            unknown: *u,
            name: u.name(artefacts),
            nominal: start.get(*u),
            value: state.get(*u),
            std: k.map(|k| cov[(k, k)].max(0.0).sqrt()),
            held: k.is_none(),
            monte_carlo: match (k, &mc) {
                (Some(k), Some(mc)) => Some(mc[k]),
                _ => None,
            },
        });
    }
    // (the residuals at the solution are the ones its RMS came from)
    let (by_kind, by_target, worst, row_residuals_mm) = groups;
    let (r_inst, _) = problem.instrument_rotation(&state.inst_w);
    Ok(Identification {
        machine: state.machine.clone(),
        params,
        instrument: has_instrument.then(|| Pose::from_matrix(&r_inst, &state.inst_t)),
        target_centres_mm: state.centres_mm.iter().map(|c| [c.x, c.y, c.z]).collect(),
        unidentifiable: words,
        held: selection.held.clone(),
        singular_values: sv,
        candidate_singular_values: selection.singular_values,
        condition_number,
        observability_index,
        solver: SolverReport {
            iterations: sol.iterations,
            evaluations: sol.evaluations,
            converged: sol.converged,
            reason: sol.reason,
        },
        residuals_by_kind: by_kind,
        residuals_by_target: by_target,
        worst_rows: worst,
        row_residuals_mm,
        residual_rms_mm,
        chi2_per_dof,
        dof,
        point_std_mm,
        length_500_std_mm,
        warnings,
        free,
        covariance: cov,
    })
}

/// The statistics at a solution: the covariance of the free unknowns (scaled by the residuals'
/// variance unless a noise model whitened them), the singular values of the scaled factor,
/// the condition number, the observability index.
fn statistics(
    problem: &Problem<'_>,
    sol: &LmNormalResult,
    free: Vec<Unknown>,
    whitened: bool,
) -> Result<Stats, IdentifyError> {
    let m_res = problem.n_residuals();
    let n_free = free.len();
    let dof = m_res.saturating_sub(n_free);
    // R of the free columns: the Cholesky factor of J^T J at the solution (the solver's
    // last evaluation, as a rule): the free unknowns are independent (the dependent ones
    // are held), so squaring their condition number costs nothing that matters for
    // uncertainties; the Householder factor if Cholesky fails
    let r = {
        let cannot = || bad("the model cannot be evaluated at the solution");
        let ne = match &sol.normal_at_x {
            Some(ne) => ne.clone(),
            None => problem.normal_equations(&sol.x).ok_or_else(cannot)?.1,
        };
        match ne.a.cholesky() {
            Some(c) => c.l().transpose(),
            None => problem.r_factor(&sol.x).ok_or_else(cannot)?,
        }
    };
    let norms: Vec<Real> = (0..n_free)
        .map(|k| r.column(k).norm().max(Real::MIN_POSITIVE))
        .collect();
    let rs = DMatrix::from_fn(n_free, n_free, |i, k| r[(i, k)] / norms[k]);
    debug_assert!((0..n_free).all(|k| (k + 1..n_free).all(|i| rs[(i, k)] == 0.0)));
    let sv = singular_values(&rs);
    let smax = sv.first().copied().unwrap_or(0.0);
    let smin = sv.last().copied().unwrap_or(0.0);
    let condition_number = if smin > 0.0 {
        smax / smin
    } else {
        Real::INFINITY
    };
    let rank = sv.iter().filter(|s| **s > 1e-12 * smax).count();
    let observability_index = if rank > 0 {
        (sv.iter().take(rank).map(|s| s.ln()).sum::<Real>() / rank as Real).exp()
            / (m_res as Real).sqrt()
    } else {
        0.0
    };
    let ss = sol.residuals.norm_squared();
    let s2 = if dof > 0 { ss / dof as Real } else { 0.0 };
    let chi2_per_dof = whitened.then_some(s2);
    let factor = if whitened { 1.0 } else { s2 };
    // (R^T R)^-1 of the scaled factor: R^-1 R^-T where every singular value counts (R is
    // upper triangular, from Cholesky or Householder), else the sum over the singular
    // values that do (a pseudo-inverse)
    let inverse = (rank == n_free)
        .then(|| rs.solve_upper_triangular(&DMatrix::identity(n_free, n_free)))
        .flatten();
    let mut cov = match inverse {
        Some(ri) => &ri * ri.transpose(),
        None => {
            let (sv, v) = svd_square(&rs);
            let kept = sv.iter().filter(|s| **s > 1e-12 * smax).count();
            let w = DMatrix::from_fn(n_free, kept, |i, k| v[(i, k)] / sv[k]);
            &w * w.transpose()
        }
    };
    for i in 0..n_free {
        for k in 0..n_free {
            cov[(i, k)] *= factor / (norms[i] * norms[k]);
        }
    }
    Ok(Stats {
        free,
        cov,
        sv,
        condition_number,
        observability_index,
        chi2_per_dof,
        dof,
    })
}

/// The statistics of a solution.
struct Stats {
    free: Vec<Unknown>,
    cov: DMatrix<Real>,
    sv: Vec<Real>,
    condition_number: Real,
    observability_index: Real,
    chi2_per_dof: Option<Real>,
    dof: usize,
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
