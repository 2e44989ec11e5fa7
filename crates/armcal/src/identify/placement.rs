//! Where to put the artefacts, when the artefacts file does not say: a few candidate
//! placements of the nests, spheres and bars within the arm's reach, each scored by the
//! design's own criterion, the best one proposed with the words why.
//!
//! **The candidates.** The arm's size `R` and its shoulder are those of the standards'
//! layouts ([`reach_and_shoulder`]); a place is given as a fraction `f` of `R` in front of
//! the shoulder at an azimuth about the vertical and a height `h R` above the shoulder. The
//! targets fall into groups: a target alone, or the targets joined by calibrated lengths
//! (a bar and its nests). Each group gets an anchor (the middle of its targets) and a
//! direction (a bar's axis); the ends of a length are put exactly the length apart along
//! it (a second length from the same target turns the direction by 90 deg about the
//! vertical), so the calibrated lengths stay what their certificates say. The candidate
//! layouts are a fixed few, then seeded random ones:
//!
//! * `compact`: every group near the volume centre (`0.55 R`, within +-12 deg and
//!   +-0.1 R), bars across the arm's front;
//! * `spread in azimuth`: the groups at `0.55 R` over +-55 deg, bars across;
//! * `spread in azimuth and height`: the same azimuths, the groups in turn 0.2 R above
//!   and below the shoulder, bars across and along the reach in turn;
//! * `near and far`: from `0.35 R` to `0.75 R`, over +-30 deg, from high to low, bars along
//!   the reach;
//! * `diagonal`: over +-45 deg, from low to high, bars along a diagonal of the volume;
//! * `random k`: `f` in 0.35 to 0.75, azimuth within +-60 deg, `h` within +-0.25, a random
//!   bar direction within 30 deg of the horizontal.
//!
//! A layout is kept only when every target it places stands at least
//! [`MIN_SHOULDER_FRACTION`] of `R` from the shoulder (nearer, the arm's own base stands)
//! and is reached, from random operator-like starts, by at least [`MIN_REACH_FRACTION`] of
//! them in postures clear of the end stops (a place reached only in a few ways gives few
//! distinct postures to choose from); a layout that
//! fails is drawn in towards the volume centre (its offsets times 0.7, up to three times),
//! then given up. Targets closer than [`MIN_SEPARATION_MM`] (two nests on one spot) give the
//! layout up too. Targets whose positions are given stay where they are, and a bar with one
//! end given is placed from that end.
//!
//! **The criterion, and why.** Each kept layout is scored by what it is for: the design
//! ([`design`], with the caller's options: the task, the noise, the prior, usually a small
//! pool and the number of postures the procedure will have), and the figure is the task's
//! predicted standard uncertainty after the design, `curve_mm`'s last value. The lowest
//! wins. Rules of thumb (spread the artefacts over the volume, put bars in several
//! directions) are what the layouts try; which of them helps this arm, with these
//! artefacts and this task, is the design's prediction to say, in the task's units. The
//! task's postures (the working volume the uncertainty is averaged over) depend only on the
//! machine and the seed, not on the layout, so the figures of the layouts are comparable.

use super::design::{design, DesignError, DesignOptions, Stop};
use super::Artefacts;
use crate::conventions::{deg_to_rad, Real};
use crate::kinematics::{solve_position, IkOptions};
use crate::machine::Machine;
use crate::standards::layout::{reach_and_shoulder, CENTRE_REACH_FRACTION};
use crate::standards::simulate::clear_of_end_stops;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use thiserror::Error;

/// The fraction of random operator-like starts from which a target must be reached in a
/// posture clear of the end stops (see the module's documentation).
pub const MIN_REACH_FRACTION: Real = 0.25;

/// Random starts per target in the reach check.
pub const REACH_STARTS: usize = 24;

/// The least distance between two targets, mm (a nest plate, a sphere on its stem).
pub const MIN_SEPARATION_MM: Real = 60.0;

/// The least distance of a target from the shoulder, as a fraction of the arm's size `R`:
/// nearer, the arm's own base and first links stand there (reachable by the kinematics, not
/// by a real arm around its column).
pub const MIN_SHOULDER_FRACTION: Real = 0.25;

/// The fixed layouts (before the random ones).
pub const FIXED_LAYOUTS: usize = 5;

/// The most layouts scored.
pub const MAX_LAYOUTS: usize = 64;

/// The most postures a layout is scored with (a target uncertainty's `max_postures` is cut
/// to this).
pub const MAX_SCORE_POSTURES: usize = 120;

/// Times a layout out of reach is drawn in towards the volume centre before it is given up.
const SHRINK_TRIES: usize = 3;

/// The factor a layout's offsets from the volume centre are drawn in by.
const SHRINK: Real = 0.7;

/// Options of [`propose_placement`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlacementOptions {
    /// Layouts to score: the [`FIXED_LAYOUTS`] fixed ones first, then random ones (1 to
    /// [`MAX_LAYOUTS`]).
    pub layouts: usize,
    /// The design each layout is scored by (a target uncertainty is scored as its most
    /// postures, at most [`MAX_SCORE_POSTURES`]). Its seed also draws the random layouts.
    pub design: DesignOptions,
}

impl Default for PlacementOptions {
    fn default() -> Self {
        PlacementOptions {
            layouts: 8,
            design: DesignOptions {
                pool_per_target: 300,
                ..DesignOptions::default()
            },
        }
    }
}

/// Why no placement could be proposed.
#[derive(Debug, Error)]
pub enum PlacementError {
    /// An option is invalid.
    #[error("invalid option: {0}")]
    InvalidOption(String),
    /// The artefacts cannot be placed (lengths in a loop, a bar longer than the reach, every
    /// layout out of reach).
    #[error("{0}")]
    Unplaceable(String),
    /// From the scoring design.
    #[error(transparent)]
    Design(#[from] DesignError),
}

/// One candidate layout.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Its name (`compact`, `spread in azimuth`, `random 2`, ...).
    pub name: String,
    /// The artefacts with every position filled in (the given ones kept).
    pub artefacts: Artefacts,
    /// The task's predicted standard uncertainty of the scoring design, mm; `None` when the
    /// layout was given up.
    pub figure_mm: Option<Real>,
    /// Why it was given up.
    pub refused: Option<String>,
    /// How many times it was drawn in towards the volume centre.
    pub drawn_in: usize,
}

/// A proposal.
#[derive(Debug, Clone)]
pub struct Proposal {
    /// The chosen artefacts, every position filled in, mm in the arm's frame.
    pub artefacts: Artefacts,
    /// The chosen layout, an index into `layouts`.
    pub chosen: usize,
    /// Every layout tried, in order, with its figure or why it was given up.
    pub layouts: Vec<Layout>,
    /// The arm's size `R`, mm, and its shoulder, mm.
    pub reach_mm: Real,
    /// See `reach_mm`.
    pub shoulder_mm: [Real; 3],
    /// Why this placement, in words.
    pub why: Vec<String>,
}

/// A group of targets joined by lengths: the targets, and the tree of lengths from its root
/// (`(parent, child, length_mm)` in the order they are placed).
#[derive(Debug, Clone)]
struct Group {
    targets: Vec<usize>,
    root: usize,
    edges: Vec<(usize, usize, Real)>,
}

/// The groups of targets (artefact order of their first target).
fn groups(a: &Artefacts) -> Result<Vec<Group>, PlacementError> {
    let n = a.targets.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], i: usize) -> usize {
        let mut r = i;
        while p[r] != r {
            r = p[r];
        }
        let mut k = i;
        while p[k] != r {
            let next = p[k];
            p[k] = r;
            k = next;
        }
        r
    }
    for l in &a.lengths {
        let (x, y) = (
            find(&mut parent, l.between[0]),
            find(&mut parent, l.between[1]),
        );
        if x != y {
            parent[x] = y;
        }
    }
    let mut out: Vec<Group> = Vec::new();
    let mut of_root: Vec<Option<usize>> = vec![None; n];
    for t in 0..n {
        let r = find(&mut parent, t);
        match of_root[r] {
            Some(g) => out[g].targets.push(t),
            None => {
                of_root[r] = Some(out.len());
                out.push(Group {
                    targets: vec![t],
                    root: t,
                    edges: Vec::new(),
                });
            }
        }
    }
    let name = |t: usize| a.targets[t].name.as_str();
    for g in &mut out {
        let known: Vec<usize> = g
            .targets
            .iter()
            .copied()
            .filter(|&t| a.targets[t].position_mm.is_some())
            .collect();
        let all_known = known.len() == g.targets.len();
        if known.len() > 1 && !all_known {
            return Err(PlacementError::Unplaceable(format!(
                "the targets joined by lengths with `{}` have some positions given ({}) and \
                 some not: give all of them or only one",
                name(g.targets[0]),
                known
                    .iter()
                    .map(|&t| format!("`{}`", name(t)))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        if let Some(&k) = known.first() {
            g.root = k;
        }
        let mine: Vec<(usize, usize, Real)> = a
            .lengths
            .iter()
            .filter(|l| g.targets.contains(&l.between[0]))
            .map(|l| (l.between[0], l.between[1], l.length_mm))
            .collect();
        if all_known {
            continue;
        }
        // a tree from the root, breadth first: a length that closes a loop cannot be placed
        // by directions alone
        let mut placed = vec![g.root];
        let mut queue = std::collections::VecDeque::from([g.root]);
        let mut used = vec![false; mine.len()];
        while let Some(u) = queue.pop_front() {
            for (k, &(x, y, l)) in mine.iter().enumerate() {
                if used[k] || (x != u && y != u) {
                    continue;
                }
                used[k] = true;
                let v = if x == u { y } else { x };
                if placed.contains(&v) {
                    return Err(PlacementError::Unplaceable(format!(
                        "the calibrated lengths between `{}`, ... close a loop (at `{}`): a \
                         placement cannot be proposed for them; give the targets' positions",
                        name(g.targets[0]),
                        name(v)
                    )));
                }
                placed.push(v);
                queue.push_back(v);
                g.edges.push((u, v, l));
            }
        }
    }
    Ok(out)
}

/// The fraction of [`REACH_STARTS`] random starts from which `p` is reached in a posture
/// clear of the end stops.
pub fn reach_fraction(m: &Machine, p: [Real; 3], seed: u64) -> Real {
    let ik = IkOptions {
        tolerance_mm: 1e-6,
        max_iterations: 200,
        give_up_after: Some(15),
        ..IkOptions::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x91AC);
    let ok = (0..REACH_STARTS)
        .filter(|_| {
            let s = super::simulate::random_start(m, &mut rng);
            solve_position(m, p, &s, &ik).is_ok_and(|sol| clear_of_end_stops(m, &sol.joints_rad))
        })
        .count();
    ok as Real / REACH_STARTS as Real
}

/// Where one group goes: its anchor `(f, azimuth_deg, h)` and its bars' first direction.
#[derive(Debug, Clone, Copy)]
struct Spot {
    f: Real,
    azimuth_deg: Real,
    h: Real,
    direction: Vector3<Real>,
}

/// The spots of `n` groups in layout `k` (`rng` draws the random layouts).
fn spots(k: usize, n: usize, rng: &mut ChaCha8Rng) -> (String, Vec<Spot>) {
    let lerp = |a: Real, b: Real, t: Real| a + (b - a) * t;
    let tangential = |az: Real| {
        let a = deg_to_rad(az);
        Vector3::new(-a.sin(), a.cos(), 0.0)
    };
    let radial = |az: Real| {
        let a = deg_to_rad(az);
        Vector3::new(a.cos(), a.sin(), 0.0)
    };
    let c = CENTRE_REACH_FRACTION;
    let name = match k {
        0 => "compact".to_string(),
        1 => "spread in azimuth".into(),
        2 => "spread in azimuth and height".into(),
        3 => "near and far".into(),
        4 => "diagonal".into(),
        _ => format!("random {}", k + 1 - FIXED_LAYOUTS),
    };
    let spots = (0..n)
        .map(|g| {
            let t = if n > 1 {
                g as Real / (n - 1) as Real
            } else {
                0.5
            };
            let even = g % 2 == 0;
            match k {
                0 => {
                    let az = lerp(-12.0, 12.0, t);
                    Spot {
                        f: c,
                        azimuth_deg: az,
                        h: lerp(-0.1, 0.1, t),
                        direction: tangential(az),
                    }
                }
                1 => {
                    let az = lerp(-55.0, 55.0, t);
                    Spot {
                        f: c,
                        azimuth_deg: az,
                        h: 0.0,
                        direction: tangential(az),
                    }
                }
                2 => {
                    let az = lerp(-55.0, 55.0, t);
                    Spot {
                        f: c,
                        azimuth_deg: az,
                        h: if even { 0.2 } else { -0.2 },
                        direction: if even { tangential(az) } else { radial(az) },
                    }
                }
                3 => {
                    let az = lerp(-30.0, 30.0, t);
                    Spot {
                        f: lerp(0.35, 0.75, t),
                        azimuth_deg: az,
                        h: lerp(0.15, -0.15, t),
                        direction: radial(az),
                    }
                }
                4 => {
                    let az = lerp(-45.0, 45.0, t);
                    Spot {
                        f: c,
                        azimuth_deg: az,
                        h: lerp(-0.2, 0.2, t),
                        direction: (radial(az) + tangential(az) + Vector3::z()).normalize(),
                    }
                }
                _ => {
                    let direction = loop {
                        let v: Vector3<Real> = Vector3::from_fn(|_, _| rng.sample(StandardNormal));
                        let nv = v.norm();
                        if nv > 1e-9 && (v.z / nv).abs() <= 0.5 {
                            break v / nv;
                        }
                    };
                    Spot {
                        f: rng.random_range(0.35..=0.75),
                        azimuth_deg: rng.random_range(-60.0..=60.0),
                        h: rng.random_range(-0.25..=0.25),
                        direction,
                    }
                }
            }
        })
        .collect();
    (name, spots)
}

/// `d` turned by `quarters` times 90 deg about the vertical (about X when `d` is vertical).
fn turned(d: Vector3<Real>, quarters: usize) -> Vector3<Real> {
    let axis = if d.z.abs() > 0.9 {
        Vector3::x()
    } else {
        Vector3::z()
    };
    let mut v = d;
    for _ in 0..quarters % 4 {
        v = axis.cross(&v) + axis * axis.dot(&v);
    }
    v.normalize()
}

/// The artefacts with the groups at `spots` (drawn in `shrink` times towards the volume
/// centre).
fn place(
    a: &Artefacts,
    groups: &[Group],
    spots: &[Spot],
    shrink: usize,
    reach_mm: Real,
    shoulder: Vector3<Real>,
) -> Artefacts {
    let s = SHRINK.powi(shrink as i32);
    let c = CENTRE_REACH_FRACTION;
    let mut out = a.clone();
    for (g, sp) in groups.iter().zip(spots) {
        if g.targets
            .iter()
            .all(|&t| a.targets[t].position_mm.is_some())
        {
            continue;
        }
        let f = c + (sp.f - c) * s;
        let az = deg_to_rad(sp.azimuth_deg * s);
        let h = sp.h * s;
        let anchor = shoulder + reach_mm * Vector3::new(f * az.cos(), f * az.sin(), h);
        // positions relative to the root along the tree
        let mut rel: Vec<(usize, Vector3<Real>)> = vec![(g.root, Vector3::zeros())];
        for (k, &(u, v, l)) in g.edges.iter().enumerate() {
            let pu = rel
                .iter()
                .find(|(t, _)| *t == u)
                .map_or(Vector3::zeros(), |(_, p)| *p);
            rel.push((v, pu + turned(sp.direction, k) * l));
        }
        let origin = match a.targets[g.root].position_mm {
            Some(p) => Vector3::from(p),
            None => {
                let mean = rel.iter().map(|(_, p)| *p).sum::<Vector3<Real>>() / rel.len() as Real;
                anchor - mean
            }
        };
        for (t, p) in rel {
            if out.targets[t].position_mm.is_none() {
                let q = origin + p;
                out.targets[t].position_mm = Some([q.x, q.y, q.z]);
            }
        }
    }
    out
}

/// Why a placed layout is refused before scoring, if it is (the targets given are not
/// judged: they stand where they stand).
fn refusal(
    m: &Machine,
    a: &Artefacts,
    given: &Artefacts,
    seed: u64,
    reach_mm: Real,
    shoulder: Vector3<Real>,
) -> Option<String> {
    let pos: Vec<Vector3<Real>> = a
        .targets
        .iter()
        .map(|t| t.position_mm.map_or(Vector3::zeros(), Vector3::from))
        .collect();
    for (i, t) in a.targets.iter().enumerate() {
        if given
            .targets
            .get(i)
            .is_some_and(|g| g.position_mm.is_some())
        {
            continue;
        }
        let p = pos[i];
        let from_shoulder = (p - shoulder).norm();
        if from_shoulder < MIN_SHOULDER_FRACTION * reach_mm {
            return Some(format!(
                "`{}` at [{:.0}, {:.0}, {:.0}] mm is {from_shoulder:.0} mm from the shoulder \
                 (at least {MIN_SHOULDER_FRACTION} R = {:.0} mm wanted: the arm's base stands \
                 nearer)",
                t.name,
                p.x,
                p.y,
                p.z,
                MIN_SHOULDER_FRACTION * reach_mm
            ));
        }
        let fr = reach_fraction(m, [p.x, p.y, p.z], seed ^ i as u64);
        if fr < MIN_REACH_FRACTION {
            return Some(format!(
                "`{}` at [{:.0}, {:.0}, {:.0}] mm is reached clear of the end stops from {:.0} % \
                 of random starts (at least {:.0} % wanted)",
                t.name,
                p.x,
                p.y,
                p.z,
                100.0 * fr,
                100.0 * MIN_REACH_FRACTION
            ));
        }
    }
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let d = (pos[i] - pos[j]).norm();
            if d < MIN_SEPARATION_MM {
                return Some(format!(
                    "`{}` and `{}` are {d:.0} mm apart (at least {MIN_SEPARATION_MM} mm wanted)",
                    a.targets[i].name, a.targets[j].name
                ));
            }
        }
    }
    None
}

fn axis_word(d: Vector3<Real>) -> String {
    let names = ["X", "Y", "Z"];
    let mut parts: Vec<String> = Vec::new();
    for (k, nm) in names.iter().enumerate() {
        if d[k].abs() >= 0.2 {
            parts.push(format!("{}{nm}", if d[k] < 0.0 { "-" } else { "+" }));
        }
    }
    if parts.len() == 1 {
        format!("along {}", parts[0])
    } else {
        format!(
            "along [{:.2}, {:.2}, {:.2}] ({})",
            d.x,
            d.y,
            d.z,
            parts.join("")
        )
    }
}

/// The words why the chosen layout.
fn words(
    p: &Proposal,
    opts: &DesignOptions,
    score_postures: usize,
    given: &Artefacts,
) -> Vec<String> {
    let mut w = Vec::new();
    let l = &p.layouts[p.chosen];
    let fig = l.figure_mm.unwrap_or(Real::NAN);
    let scored: Vec<&Layout> = p.layouts.iter().filter(|l| l.figure_mm.is_some()).collect();
    let worst = scored
        .iter()
        .filter_map(|l| l.figure_mm)
        .fold(Real::NEG_INFINITY, Real::max);
    w.push(format!(
        "Layout `{}`, the best of {} scored ({} given up) by the design's own criterion: the \
         task's predicted standard uncertainty after {score_postures} designed postures from \
         {} candidates per target is {fig:.4e} mm here, {worst:.4e} mm in the worst layout.",
        l.name,
        scored.len(),
        p.layouts.len() - scored.len(),
        opts.pool_per_target
    ));
    if let Some(c) = p
        .layouts
        .iter()
        .find(|l| l.name == "compact")
        .and_then(|l| l.figure_mm)
    {
        if l.name != "compact" && c > 0.0 {
            w.push(format!(
                "Against all artefacts kept together near the middle of the volume (`compact`, \
                 {c:.4e} mm) it lowers the figure by {:.0} %: artefacts spread over the volume \
                 are reached in postures that differ more from one target to the next, so \
                 their rows see more of the arm the task uses across the volume.",
                100.0 * (1.0 - fig / c)
            ));
        } else if l.name == "compact" {
            w.push(
                "Kept together near the middle of the volume (`compact`) gave the lowest \
                 figure: spreading them (the other layouts) gave none lower with this arm, \
                 these artefacts and this task."
                    .into(),
            );
        }
    }
    let pos: Vec<Vector3<Real>> = p
        .artefacts
        .targets
        .iter()
        .map(|t| t.position_mm.map_or(Vector3::zeros(), Vector3::from))
        .collect();
    if pos.len() > 1 {
        let span = |k: usize| {
            let (lo, hi) = pos
                .iter()
                .fold((Real::INFINITY, Real::NEG_INFINITY), |(a, b), p| {
                    (a.min(p[k]), b.max(p[k]))
                });
            hi - lo
        };
        w.push(format!(
            "The targets spread over {:.0} mm in x, {:.0} mm in y and {:.0} mm in height.",
            span(0),
            span(1),
            span(2)
        ));
    }
    let sh = Vector3::from(p.shoulder_mm);
    let fr: Vec<Real> = pos.iter().map(|q| (q - sh).norm() / p.reach_mm).collect();
    if let (Some(lo), Some(hi)) = (
        fr.iter().copied().reduce(Real::min),
        fr.iter().copied().reduce(Real::max),
    ) {
        w.push(format!(
            "They stand {:.2} to {:.2} of the arm's size R = {:.0} mm from the shoulder, each \
             reached clear of the end stops from at least {:.0} % of random starts.",
            lo,
            hi,
            p.reach_mm,
            100.0 * MIN_REACH_FRACTION
        ));
    }
    for len in &p.artefacts.lengths {
        let (a, b) = (pos[len.between[0]], pos[len.between[1]]);
        let mid = (a + b) / 2.0;
        let placed = given.targets[len.between[0]].position_mm.is_none()
            || given.targets[len.between[1]].position_mm.is_none();
        if !placed {
            continue;
        }
        w.push(format!(
            "The calibrated length {} mm between `{}` and `{}` lies {} with its middle at \
             [{:.0}, {:.0}, {:.0}] mm: its two targets are placed exactly that far apart, so \
             the bar fits.",
            len.length_mm,
            p.artefacts.targets[len.between[0]].name,
            p.artefacts.targets[len.between[1]].name,
            axis_word((b - a).normalize()),
            mid.x,
            mid.y,
            mid.z
        ));
    }
    w
}

/// Propose where the targets without `position_mm` go: see the module's documentation.
///
/// # Errors
/// [`PlacementError::InvalidOption`] (no layouts, too many), [`PlacementError::Unplaceable`]
/// (lengths in a loop, part of a group given, every layout given up or out of the design's
/// reach), the scoring design's errors other than a target out of reach.
pub fn propose_placement(
    nominal: &Machine,
    artefacts: &Artefacts,
    opts: &PlacementOptions,
) -> Result<Proposal, PlacementError> {
    if opts.layouts == 0 || opts.layouts > MAX_LAYOUTS {
        return Err(PlacementError::InvalidOption(format!(
            "1 to {MAX_LAYOUTS} layouts, got {}",
            opts.layouts
        )));
    }
    if artefacts.targets.is_empty() {
        return Err(PlacementError::Unplaceable(
            "the artefacts define no nest or sphere to place".into(),
        ));
    }
    let (reach_mm, shoulder) = reach_and_shoulder(nominal);
    if let Some(l) = artefacts
        .lengths
        .iter()
        .find(|l| l.length_mm > 1.5 * reach_mm)
    {
        return Err(PlacementError::Unplaceable(format!(
            "the calibrated length {} mm between `{}` and `{}` is longer than 1.5 times the \
             arm's size ({reach_mm:.0} mm): both ends cannot be in reach",
            l.length_mm, artefacts.targets[l.between[0]].name, artefacts.targets[l.between[1]].name
        )));
    }
    let gs = groups(artefacts)?;
    let mut score = opts.design.clone();
    let score_postures = match score.stop {
        Stop::Postures(n) => n,
        Stop::TargetStd { max_postures, .. } => max_postures.min(MAX_SCORE_POSTURES),
    };
    score.stop = Stop::Postures(score_postures);
    let seed = opts.design.seed;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9A7E);
    let mut layouts = Vec::with_capacity(opts.layouts);
    for k in 0..opts.layouts {
        let (name, sp) = spots(k, gs.len(), &mut rng);
        let mut why = None;
        let mut placed = artefacts.clone();
        let mut drawn_in = 0;
        for shrink in 0..=SHRINK_TRIES {
            placed = place(artefacts, &gs, &sp, shrink, reach_mm, shoulder);
            drawn_in = shrink;
            why = refusal(nominal, &placed, artefacts, seed, reach_mm, shoulder);
            if why.is_none() {
                break;
            }
        }
        let (figure_mm, refused) = match why {
            Some(w) => (None, Some(w)),
            None => match design(nominal, &placed, &[], &score) {
                Ok(d) => (d.curve_mm.last().copied().filter(|v| v.is_finite()), None),
                Err(DesignError::BadArtefacts(m) | DesignError::Singular(m)) => (None, Some(m)),
                Err(e) => return Err(e.into()),
            },
        };
        layouts.push(Layout {
            name,
            artefacts: placed,
            figure_mm,
            refused,
            drawn_in,
        });
    }
    let chosen = layouts
        .iter()
        .enumerate()
        .filter_map(|(i, l)| l.figure_mm.map(|f| (i, f)))
        .fold(None, |b: Option<(usize, Real)>, (i, f)| match b {
            Some((_, bf)) if bf <= f => b,
            _ => Some((i, f)),
        })
        .map(|(i, _)| i);
    let Some(chosen) = chosen else {
        let reasons: Vec<String> = layouts
            .iter()
            .map(|l| {
                format!(
                    "{}: {}",
                    l.name,
                    l.refused.as_deref().unwrap_or("no finite figure")
                )
            })
            .collect();
        return Err(PlacementError::Unplaceable(format!(
            "no layout of the artefacts is in the arm's reach ({}); give the positions",
            reasons.join("; ")
        )));
    };
    let mut p = Proposal {
        artefacts: layouts[chosen].artefacts.clone(),
        chosen,
        layouts,
        reach_mm,
        shoulder_mm: [shoulder.x, shoulder.y, shoulder.z],
        why: Vec::new(),
    };
    p.why = words(&p, &score, score_postures, artefacts);
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::{Length, Target, TargetKind};

    fn art(lengths: &[(usize, usize, Real)], n: usize) -> Artefacts {
        Artefacts {
            targets: (0..n)
                .map(|i| Target {
                    name: format!("t{i}"),
                    kind: TargetKind::Nest,
                    position_mm: None,
                })
                .collect(),
            lengths: lengths
                .iter()
                .map(|&(a, b, l)| Length {
                    between: [a, b],
                    length_mm: l,
                    std_mm: 0.001,
                })
                .collect(),
            instrument_is_base: false,
        }
    }

    #[test]
    fn groups_follow_the_lengths_and_refuse_loops() {
        let g = groups(&art(&[(0, 1, 500.0), (2, 3, 400.0), (1, 4, 300.0)], 6)).unwrap();
        assert_eq!(g.len(), 3);
        assert_eq!(g[0].targets, vec![0, 1, 4]);
        assert_eq!(g[0].edges.len(), 2);
        assert_eq!(g[2].targets, vec![5]);
        let e = groups(&art(&[(0, 1, 500.0), (1, 2, 400.0), (2, 0, 300.0)], 3)).unwrap_err();
        assert!(e.to_string().contains("loop"), "{e}");
    }

    #[test]
    fn turned_keeps_unit_length_and_turns_a_quarter() {
        let d = Vector3::new(1.0, 0.0, 0.0);
        let t = turned(d, 1);
        assert!((t - Vector3::y()).norm() < 1e-12, "{t}");
        let v = turned(Vector3::z(), 1);
        assert!((v.norm() - 1.0).abs() < 1e-12 && v.dot(&Vector3::z()).abs() < 1e-12);
    }
}
