//! `armcal design`: what to measure. The library chooses the postures
//! (`armcal::identify::design`) and, where the artefacts file gives no positions, where to
//! put the artefacts (`armcal::identify::placement`); this writes the operator's procedure
//! (Markdown), the curve (SVG) and the figures for `armcal report --design` (JSON) beside
//! it, the proposed artefacts file beside it when a placement was proposed, and the postures
//! as identification rows (`--poses`).

use super::{name, shown};
use crate::args::{DesignArgs, DesignTask};
use crate::term::Term;
use armcal::conventions::{rad_to_deg, Real};
use armcal::identify::design::{design, Design, DesignOptions, Stop, Task};
use armcal::identify::placement::{propose_placement, PlacementOptions, Proposal};
use armcal::identify::{Artefacts, NoiseModel, ObsKind, Observation, PriorOptions, TargetKind};
use armcal::kinematics::Chain;
use armcal_io::artefacts::{artefacts_to_toml_with, read_artefacts};
use armcal_io::design_plot::curve_svg;
use armcal_io::design_summary::{DesignSummary, DESIGN_FORMAT, DESIGN_VERSION};
use armcal_io::ident_data::{ident_data_to_csv, read_ident_data};
use armcal_io::machine_toml::{read_machine, read_prior};
use armcal_io::output::{ensure_finite, Outputs};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Candidates per target of the design that scores each placement (fewer than the
/// command's default 2,000: the layouts are compared, not the postures chosen; 300 per
/// target are more varied than any procedure's postures at one target).
const PLACEMENT_POOL: usize = 300;

/// A joint move smaller than this is not worth saying, deg.
const SAY_MOVE_DEG: Real = 15.0;

/// `<stem><suffix>` beside the procedure.
fn beside(output: &Path, suffix: &str) -> PathBuf {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "design".into());
    output.with_file_name(format!("{stem}{suffix}"))
}

/// The curve's path: `<stem>-curve.svg` beside the procedure.
pub fn curve_path(output: &Path) -> PathBuf {
    beside(output, "-curve.svg")
}

/// The design summary's path (for `armcal report --design`): `<stem>-design.json`.
pub fn summary_path(output: &Path) -> PathBuf {
    beside(output, "-design.json")
}

/// The proposed artefacts file's path: `<stem>-artefacts.toml` beside the procedure.
pub fn proposed_artefacts_path(output: &Path) -> PathBuf {
    beside(output, "-artefacts.toml")
}

fn target_of(o: &Observation) -> Option<usize> {
    match o.kind {
        ObsKind::Nest { target } | ObsKind::Sphere { target } => Some(target),
        ObsKind::Point { .. } => None,
    }
}

fn task_words(t: Task) -> String {
    match t {
        Task::Point => {
            "a measured point: the RMS over the working volume (random postures clear of the \
             end stops) of its per-axis standard uncertainty"
                .into()
        }
        Task::Length { length_mm } => format!(
            "a measured length of {length_mm} mm: the RMS over the working volume of its \
             standard uncertainty"
        ),
    }
}

/// A joint whose axis is within this of the vertical (cosine) is said to turn "seen from
/// above".
const VERTICAL_AXIS_COS: Real = 0.8;

/// A joint's move that raises or lowers the probe by at least this is said to go up or
/// down, mm; one that moves it less in height rolls about its own axis.
const SAY_HEIGHT_MM: Real = 20.0;

/// Which joints to turn which way, in words, from the previous posture (or from zero): the
/// three largest moves of at least [`SAY_MOVE_DEG`], each said by what it does at the
/// posture before: a joint about a vertical axis turns clockwise or counter-clockwise seen
/// from above, one that raises or lowers the probe (moved alone) goes up or down, the others
/// roll about their own axis (right-hand rule). A joint that turns without end (`endless`:
/// its range spans a full turn, as [`clear_of_end_stops`](armcal::standards::simulate::clear_of_end_stops) reads it) turns the short way, at
/// most half a turn: -180 deg and 180 deg are the same posture of it.
fn plain(chain: &Chain, endless: &[bool], prev: Option<&[Real]>, q: &[Real]) -> String {
    let from_rad: Vec<Real> = match prev {
        Some(p) => p.to_vec(),
        None => vec![0.0; q.len()],
    };
    let short_way = |k: usize, d: Real| {
        if endless.get(k).copied().unwrap_or(false) {
            (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        } else {
            d
        }
    };
    let mut moves: Vec<(usize, Real)> = q
        .iter()
        .zip(&from_rad)
        .enumerate()
        .map(|(k, (a, b))| (k, rad_to_deg(short_way(k, a - b))))
        .filter(|(_, d)| d.abs() >= SAY_MOVE_DEG)
        .collect();
    moves.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
    if moves.is_empty() {
        return "hold the arm as in the step before, seat again".into();
    }
    let frames = chain.frames(&from_rad);
    let tip0 = chain.fk(&from_rad);
    let said: Vec<String> = moves
        .iter()
        .take(3)
        .map(|&(k, d)| {
            let axis = frames.rot[k].column(2);
            let by = d.abs();
            let turn = |positive: bool| {
                if positive {
                    "counter-clockwise"
                } else {
                    "clockwise"
                }
            };
            let up = axis[2];
            if up.abs() >= VERTICAL_AXIS_COS {
                let who = if k == 0 {
                    "the base (joint 1)".to_string()
                } else {
                    format!("joint {}", k + 1)
                };
                return format!(
                    "{who} turned {} seen from above by {by:.0} deg",
                    turn(d * up > 0.0)
                );
            }
            let mut alone = from_rad.clone();
            alone[k] += armcal::conventions::deg_to_rad(d);
            let dz = chain.fk(&alone)[2] - tip0[2];
            if dz.abs() >= SAY_HEIGHT_MM {
                format!(
                    "joint {} {} by {by:.0} deg (the probe {} {:.0} mm)",
                    k + 1,
                    if dz > 0.0 { "up" } else { "down" },
                    if dz > 0.0 { "rises" } else { "drops" },
                    dz.abs()
                )
            } else {
                format!(
                    "joint {} rolled {} about its own axis by {by:.0} deg",
                    k + 1,
                    turn(d > 0.0)
                )
            }
        })
        .collect();
    format!(
        "{}: {}",
        if prev.is_some() {
            "from the step before"
        } else {
            "from the zero posture"
        },
        said.join(", ")
    )
}

/// Whether a joint turns without end: its range spans a full turn (the reading of
/// [`clear_of_end_stops`](armcal::standards::simulate::clear_of_end_stops), which keeps such a joint's postures at +-180 deg).
fn turns_without_end(l: &armcal::machine::Link) -> bool {
    l.max_rad - l.min_rad >= std::f64::consts::TAU - 1e-9
}

fn target_line(a: &Artefacts, t: usize) -> String {
    let tg = &a.targets[t];
    let at = tg
        .position_mm
        .map(|p| format!(" at [{:.1}, {:.1}, {:.1}] mm", p[0], p[1], p[2]))
        .unwrap_or_default();
    match tg.kind {
        TargetKind::Nest => format!("nest `{}`{at}", name(&tg.name)),
        TargetKind::Sphere { diameter_mm } => {
            format!("sphere `{}` ({diameter_mm} mm){at}", name(&tg.name))
        }
    }
}

/// The designed postures in the procedure's order: blocks of `block` in the order chosen,
/// each block's steps grouped by target (artefact order), the order chosen within a target.
pub fn procedure_order(d: &Design, block: usize) -> Vec<(usize, Observation)> {
    let mut out = Vec::with_capacity(d.postures.len());
    for (b, block) in d.postures.chunks(block.max(1)).enumerate() {
        let mut rows: Vec<(usize, &Observation)> = block.iter().enumerate().collect();
        rows.sort_by_key(|(k, o)| (target_of(o), *k));
        out.extend(rows.into_iter().map(|(_, o)| (b, o.clone())));
    }
    out
}

/// The procedure's section on the proposed placement.
fn placement_section(s: &mut String, a: &DesignArgs, given: &Artefacts, p: &Proposal) {
    let file = proposed_artefacts_path(&a.output);
    let file = file
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let _ = writeln!(s, "## Where to put the artefacts\n");
    let _ = writeln!(
        s,
        "{} gives no position for some targets, so `armcal design` proposes where to put \
         them: {} candidate layouts within the arm's reach were each scored by the design \
         itself (the task's predicted uncertainty), and the postures below are designed for \
         the best. Positions are the centres in mm, in the arm's reference frame; `{}` beside \
         this procedure is the artefacts file with them filled in (for `armcal design` and \
         `armcal simulate-artefacts`; for `armcal identify` keep the file without positions, \
         since a position given is held known). The joint angles below reach these centres \
         on the nominal machine: if a target has to stand elsewhere, write where into the \
         artefacts file and design again.\n",
        shown(&a.artefacts),
        p.layouts.len(),
        name(&file)
    );
    let _ = writeln!(
        s,
        "| target | x_mm | y_mm | z_mm | from the shoulder, mm |\n|---|---:|---:|---:|---:|"
    );
    let sh = p.shoulder_mm;
    for (t, tg) in p.artefacts.targets.iter().enumerate() {
        let Some(c) = tg.position_mm else { continue };
        let given = given
            .targets
            .get(t)
            .is_some_and(|g| g.position_mm.is_some());
        let r = ((c[0] - sh[0]).powi(2) + (c[1] - sh[1]).powi(2) + (c[2] - sh[2]).powi(2)).sqrt();
        let _ = writeln!(
            s,
            "| {} `{}`{} | {:.1} | {:.1} | {:.1} | {r:.0} |",
            armcal_io::artefacts::kind_word(&tg.kind),
            name(&tg.name),
            if given { " (given)" } else { "" },
            c[0],
            c[1],
            c[2]
        );
    }
    let _ = writeln!(s, "\nWhy this placement:\n");
    for w in &p.why {
        let _ = writeln!(s, "* {}", name(w));
    }
    let _ = writeln!(
        s,
        "\nThe layouts scored (the shoulder at [{:.0}, {:.0}, {:.0}] mm, the arm's size R = \
         {:.0} mm):\n\n| layout | predicted task uncertainty, mm | note |\n|---|---:|---|",
        sh[0], sh[1], sh[2], p.reach_mm
    );
    for (i, l) in p.layouts.iter().enumerate() {
        let times = |k: usize| {
            if k == 1 {
                "once".to_string()
            } else {
                format!("{k} times")
            }
        };
        let note = match (&l.refused, i == p.chosen, l.drawn_in) {
            (Some(why), _, _) => format!("given up: {}", name(why)),
            (None, true, 0) => "chosen".into(),
            (None, true, k) => format!("chosen (drawn in towards the middle {})", times(k)),
            (None, false, 0) => String::new(),
            (None, false, k) => format!("drawn in towards the middle {}", times(k)),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {note} |",
            name(&l.name),
            l.figure_mm.map_or("-".into(), |f| format!("{f:.4e}"))
        );
    }
    let _ = writeln!(s);
}

#[allow(clippy::too_many_arguments)]
fn procedure(
    a: &DesignArgs,
    machine_name: &str,
    art: &Artefacts,
    d: &Design,
    measured: usize,
    opts: &DesignOptions,
    curve: &Path,
    chain: &Chain,
    endless: &[bool],
    proposal: Option<(&Proposal, &Artefacts)>,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# What to measure: `{}`\n", name(machine_name));
    let _ = writeln!(
        s,
        "Written by `armcal design` from {} and {} (seed {}). The postures were chosen from \
         {} candidate postures per target (reached by inverse kinematics on the nominal \
         machine, every joint at least 2 deg from its end stops) to minimise the predicted \
         uncertainty of the task, {}. The prediction assumes {} mm seating and probing noise \
         per axis and {} arcsec encoder noise, the machine's prior at its stated tolerances, \
         and the targets' centres {} by the identification.\n",
        shown(&a.machine),
        shown(&a.artefacts),
        a.seed,
        a.candidates,
        task_words(opts.task),
        opts.noise.instrument_mm,
        opts.noise.encoder_arcsec,
        if opts.positions_known {
            "known (the positions of the artefacts file)"
        } else {
            "solved for"
        },
    );
    let n = d.postures.len();
    let end = d.curve_mm.last().copied().unwrap_or(Real::NAN);
    let _ = writeln!(s, "## Summary\n");
    if measured > 0 {
        let _ = writeln!(
            s,
            "* {measured} rows already measured (`--data`): the task's predicted standard \
             uncertainty with them is {:.4e} mm; the postures below are the next that help \
             most.",
            d.curve_mm[0]
        );
    }
    let _ = writeln!(
        s,
        "* {n} postures: the task's predicted standard uncertainty {end:.4e} mm."
    );
    if let Some(floor) = d.floor_mm {
        let _ = writeln!(
            s,
            "* No {n} postures from these candidates can do better than {floor:.4e} mm (a \
             bound on every such set, from the design's continuous relaxation); this design \
             is {:.1} % above it: another choice of as many could gain at most that. Fewer postures \
             for the same figure need other artefacts or placements (more nests, another \
             length; `design` with artefacts without positions proposes a placement) or less \
             noise.",
            100.0 * (end / floor - 1.0)
        );
    }
    let rnd_at = |k: usize| d.random_curve_mm.get(k).copied();
    if let Some(r) = rnd_at(n) {
        let _ = writeln!(
            s,
            "* The same number of random operator-like postures (the targets in turn): \
             {r:.4e} mm."
        );
    }
    let reach = d.random_curve_mm.iter().position(|v| *v <= end);
    let _ = writeln!(
        s,
        "* Random operator-like postures reach the design's figure {}.",
        match reach {
            Some(k) => format!("after {k} postures"),
            None => format!("not within {}", d.random_curve_mm.len() - 1),
        }
    );
    if let Some(r) = rnd_at(120) {
        let k = d.curve_mm.iter().position(|v| *v <= r);
        let _ = writeln!(
            s,
            "* 120 random postures give {r:.4e} mm; the design {}.",
            match k {
                Some(k) => format!("reaches that with {k} postures"),
                None => format!("does not reach that within its {n} postures"),
            }
        );
    }
    let _ = writeln!(
        s,
        "* As `armcal identify` reports it: the largest standard uncertainty of a point over \
         postures spread across the joint ranges {:.4e} mm, of a 500 mm length {:.4e} mm.",
        d.point_std_max_mm, d.length_500_std_max_mm
    );
    let _ = writeln!(
        s,
        "* The curve (designed and random against the number of postures): `{}`.\n",
        curve
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default()
    );
    if let Some((p, given)) = proposal {
        placement_section(&mut s, a, given, p);
    }
    let _ = writeln!(s, "## Where the artefacts stand\n");
    for t in 0..art.targets.len() {
        let k = d
            .postures
            .iter()
            .filter(|o| target_of(o) == Some(t))
            .count();
        let _ = writeln!(
            s,
            "* {}: {k} postures ({} candidates were in reach)",
            target_line(art, t),
            d.pool_sizes[t]
        );
    }
    for l in &art.lengths {
        let _ = writeln!(
            s,
            "* calibrated length {} mm between `{}` and `{}`",
            l.length_mm,
            name(&art.targets[l.between[0]].name),
            name(&art.targets[l.between[1]].name)
        );
    }
    let _ = writeln!(
        s,
        "\n## The procedure\n\nThe first steps give every target the rows the identification \
         needs of it (two per nest, four per sphere) before any figure means much. Seat the \
         probe ball in the nest (touch the sphere) in each \
         posture in turn and record one row; the joint angles are those of the nominal \
         machine, so hold the arm close to them, not exactly. Positive turns are \
         counter-clockwise about the joint's axis (right-hand rule). After each block the \
         predicted uncertainty is what the rows so far give: stop when it is small enough.\n"
    );
    let block = a.block.max(1);
    let ordered = procedure_order(d, block);
    let mut step = 0;
    let mut prev: Option<Vec<Real>> = None;
    let mut current_block = usize::MAX;
    for (b, o) in &ordered {
        if *b != current_block {
            current_block = *b;
            let last = ((b + 1) * block).min(n);
            let _ = writeln!(
                s,
                "\n### Block {} (postures {}-{last}): predicted task uncertainty after it \
                 {:.4e} mm\n",
                b + 1,
                b * block + 1,
                d.curve_mm[last]
            );
        }
        step += 1;
        let t = target_of(o).unwrap_or(0);
        let deg: Vec<String> = o
            .joints_rad
            .iter()
            .map(|v| format!("{:.1}", rad_to_deg(*v)))
            .collect();
        // a sphere's contact: where on it the ball touches (azimuth and elevation of the
        // ball centre from the sphere's centre)
        let from_where = match (&o.kind, art.targets[t].position_mm) {
            (ObsKind::Sphere { .. }, Some(c)) => {
                let p = chain.fk(&o.joints_rad);
                let u = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
                format!(
                    ", touching at azimuth {:.0} deg, elevation {:.0} deg",
                    rad_to_deg(u[1].atan2(u[0])),
                    rad_to_deg(u[2].atan2(u[0].hypot(u[1])))
                )
            }
            _ => String::new(),
        };
        let _ = writeln!(
            s,
            "{step}. {}{from_where}: joints [{}] deg; {}",
            target_line(art, t),
            deg.join(", "),
            plain(chain, endless, prev.as_deref(), &o.joints_rad)
        );
        prev = Some(o.joints_rad.clone());
    }
    let _ = writeln!(s, "\n## What stays unseen with these artefacts\n");
    if d.unseen.is_empty() {
        let _ = writeln!(s, "Nothing: the design sees every free parameter.");
    }
    for w in &d.unseen {
        let _ = writeln!(s, "* {w}");
    }
    s
}

/// A calibrated length between two targets whose positions are both given may differ from
/// their distance by at most this fraction of the length: more is a typing error of the
/// length or of a position (a bar of that length cannot join them), not a placement
/// measured roughly.
const LENGTH_POSITION_MISMATCH: Real = 0.1;

/// Refuse a calibrated length that the given positions of its two targets contradict (see
/// [`LENGTH_POSITION_MISMATCH`]), at the length's line.
fn refuse_lengths_against_positions(
    path: &Path,
    art: &armcal_io::artefacts::ArtefactsFile,
) -> Result<(), armcal_io::FormatError> {
    let a = &art.artefacts;
    for (k, l) in a.lengths.iter().enumerate() {
        let (Some(p), Some(q)) = (
            a.targets[l.between[0]].position_mm,
            a.targets[l.between[1]].position_mm,
        ) else {
            continue;
        };
        let apart = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
        if (apart - l.length_mm).abs() > LENGTH_POSITION_MISMATCH * l.length_mm {
            let mut at = armcal_io::error::Location::file(path);
            if let Some(line) = art.length_lines.get(k) {
                at = at.at_line(*line);
            }
            return Err(armcal_io::FormatError::invalid(
                at,
                format!(
                    "the calibrated length {} mm between `{}` and `{}`, but their position_mm \
                     are {apart:.1} mm apart: a bar of that length cannot join them (correct \
                     the length or a position)",
                    l.length_mm,
                    name(&a.targets[l.between[0]].name),
                    name(&a.targets[l.between[1]].name)
                ),
            ));
        }
    }
    Ok(())
}

pub fn run(a: DesignArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--machine", &a.machine);
    outs.input("--artefacts", &a.artefacts);
    for d in &a.data {
        outs.input("--data", d);
    }
    // a file given twice would count its rows twice (as `identify` refuses it)
    let data: Vec<(&str, &Path)> = a.data.iter().map(|p| ("--data", p.as_path())).collect();
    armcal_io::output::refuse_repeated_inputs(&data, "its rows would count twice")?;
    let text_slot = outs.output("--output", &a.output)?;
    let curve = curve_path(&a.output);
    let curve_slot = outs.output("--output (its curve)", &curve)?;
    let summary_slot = outs.output("--output (its figures)", &summary_path(&a.output))?;
    let poses_slot = outs.optional("--poses", a.poses.as_deref())?;
    let m = read_machine(&a.machine)?;
    let prior = PriorOptions {
        estimate_scale: false,
        ..read_prior(&a.machine, m.dof())?.unwrap_or_default()
    };
    let art = read_artefacts(&a.artefacts)?;
    refuse_lengths_against_positions(&a.artefacts, &art)?;
    let unplaced = art
        .artefacts
        .targets
        .iter()
        .zip(&art.target_lines)
        .find(|(tg, _)| tg.position_mm.is_none());
    if let (Some((tg, line)), false) = (unplaced, a.data.is_empty()) {
        return Err(armcal_io::FormatError::invalid(
            armcal_io::error::Location::file(&a.artefacts).at_line(*line),
            format!(
                "{} `{}` has no position_mm: with --data the targets stand where the data were \
                 measured, so give their positions (position_mm = [x, y, z] in the arm's \
                 reference frame, e.g. the centres `armcal identify` found); without --data a \
                 placement is proposed",
                armcal_io::artefacts::kind_word(&tg.kind),
                name(&tg.name)
            ),
        )
        .into());
    }
    let proposed_slot = if unplaced.is_some() {
        Some(outs.output(
            "--output (the proposed artefacts)",
            &proposed_artefacts_path(&a.output),
        )?)
    } else {
        None
    };
    let measured = if a.data.is_empty() {
        Vec::new()
    } else {
        let d = read_ident_data(&a.data, &m, &art)?;
        super::ident_input::range_warnings(t, &d.range_notes);
        d.observations
    };
    let stop = match (a.postures, a.target_std_mm) {
        (_, Some(s)) => Stop::TargetStd {
            std_mm: s,
            max_postures: a.max_postures,
        },
        (n, None) => Stop::Postures(n.unwrap_or(60)),
    };
    let task = match a.task {
        DesignTask::Point => Task::Point,
        DesignTask::Length(l) => Task::Length { length_mm: l },
    };
    let n_max = match stop {
        Stop::Postures(n) => n,
        Stop::TargetStd { max_postures, .. } => max_postures,
    };
    let opts = DesignOptions {
        stop,
        task,
        noise: NoiseModel {
            instrument_mm: a.instrument_noise_mm,
            encoder_arcsec: a.encoder_noise_arcsec,
        },
        prior,
        pool_per_target: a.candidates,
        random_postures: 120.max(n_max.min(600)),
        positions_known: a.positions_known,
        seed: a.seed,
        ..DesignOptions::default()
    };
    if opts.noise.instrument_mm == 0.0 {
        return Err(crate::args::UsageError(
            "--instrument-noise-mm must be > 0: a design weighs every posture by it".into(),
        )
        .into());
    }
    let proposal = if unplaced.is_some() {
        let popts = PlacementOptions {
            layouts: a.layouts,
            design: DesignOptions {
                pool_per_target: a.candidates.min(PLACEMENT_POOL),
                ..opts.clone()
            },
        };
        let p = propose_placement(&m, &art.artefacts, &popts).map_err(|e| {
            anyhow::Error::new(e).context(format!(
                "cannot propose where to put the artefacts of {} for `{}`",
                shown(&a.artefacts),
                name(m.name())
            ))
        })?;
        Some(p)
    } else {
        None
    };
    let placed = proposal.as_ref().map_or(&art.artefacts, |p| &p.artefacts);
    let d = design(&m, placed, &measured, &opts).map_err(|e| {
        anyhow::Error::new(e).context(format!(
            "cannot design the measurements of `{}` with {}",
            name(m.name()),
            shown(&a.artefacts)
        ))
    })?;
    ensure_finite(
        &a.output,
        "a predicted uncertainty",
        d.curve_mm.iter().chain(&d.random_curve_mm).copied(),
    )?;
    let chain = Chain::new(&m);
    let endless: Vec<bool> = m.links().iter().map(turns_without_end).collect();
    let text = procedure(
        &a,
        m.name(),
        placed,
        &d,
        measured.len(),
        &opts,
        &curve,
        &chain,
        &endless,
        proposal.as_ref().map(|p| (p, &art.artefacts)),
    );
    outs.set(text_slot, text.into_bytes());
    let axis = match task {
        Task::Point => "point std per axis, mm (RMS over the volume)".to_string(),
        Task::Length { length_mm } => format!("{length_mm} mm length std, mm (RMS)"),
    };
    let svg = curve_svg(&d.curve_mm, &d.random_curve_mm, &axis).map_err(anyhow::Error::msg)?;
    outs.set(curve_slot, svg.into_bytes());
    let summary = DesignSummary {
        format: DESIGN_FORMAT.into(),
        version: DESIGN_VERSION,
        machine: m.name().into(),
        artefacts: shown(&a.artefacts),
        task: match task {
            Task::Point => "point".into(),
            Task::Length { .. } => "length".into(),
        },
        task_length_mm: match task {
            Task::Point => None,
            Task::Length { length_mm } => Some(length_mm),
        },
        seed: a.seed,
        postures: d.postures.len(),
        curve_mm: d.curve_mm.clone(),
        random_curve_mm: d.random_curve_mm.clone(),
    };
    outs.set(
        summary_slot,
        summary.to_json().map_err(anyhow::Error::msg)?.into_bytes(),
    );
    if let (Some(p), Some(slot)) = (&proposal, proposed_slot) {
        let header = format!(
            "armcal design: where to put the artefacts of {} for `{}` (seed {}): the \n\
             layout `{}` of {} scored by the design's predicted task uncertainty. The \n\
             positions (mm, in the arm's reference frame) are where the procedure's postures \n\
             reach on the nominal machine: for `armcal design` and `armcal simulate-artefacts`. \n\
             For `armcal identify` use the file without positions (a position given is held \n\
             known).",
            shown(&a.artefacts),
            name(m.name()),
            a.seed,
            p.layouts[p.chosen].name,
            p.layouts.len()
        );
        outs.set(
            slot,
            artefacts_to_toml_with(&p.artefacts, &art.diameter_std_mm, &header).into_bytes(),
        );
    }
    if let (Some(p), Some(slot)) = (&a.poses, poses_slot) {
        let rows: Vec<Observation> = procedure_order(&d, a.block)
            .into_iter()
            .map(|(_, o)| o)
            .collect();
        let comment = format!(
            "armcal design: the nominal machine `{}`'s postures of {} in the procedure's step \
             order (noise-free; seed {}); `armcal simulate-artefacts --poses` turns them into a \
             virtual arm's data",
            name(m.name()),
            shown(&a.artefacts),
            a.seed
        );
        outs.set(slot, ident_data_to_csv(p, &rows, placed, &[], &comment)?);
    }
    outs.commit()?;
    let end = d.curve_mm.last().copied().unwrap_or(Real::NAN);
    t.line(format!(
        "armcal design: {} postures, predicted task uncertainty {end:.4e} mm (random \
         operator-like: {}) -> {}",
        d.postures.len(),
        d.random_curve_mm
            .get(d.postures.len())
            .map_or("-".into(), |v| format!("{v:.4e} mm")),
        shown(&a.output)
    ));
    t.line(format!("curve -> {}", shown(&curve)));
    if let Some(p) = &proposal {
        t.line(format!(
            "placement `{}` of {} layouts -> {}",
            p.layouts[p.chosen].name,
            p.layouts.len(),
            shown(&proposed_artefacts_path(&a.output))
        ));
    }
    if let Some(p) = &a.poses {
        t.line(format!("postures -> {}", shown(p)));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use armcal::conventions::deg_to_rad;

    fn romer() -> armcal::machine::Machine {
        let p =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../machines/romer-infinite-2.0.toml");
        armcal_io::machine_toml::read_machine(&p).expect("shipped machine")
    }

    /// The base of the ROMER turns about the vertical: a positive turn is counter-clockwise
    /// seen from above. A joint that lifts the probe is said to go up or down by what the
    /// probe does (the sign of its height change, checked here by the forward kinematics),
    /// small moves are not said, and the largest three come first.
    #[test]
    fn plain_says_which_joint_turns_which_way() {
        let m = romer();
        let chain = Chain::new(&m);
        let zero = vec![0.0; m.dof()];
        let mut q = zero.clone();
        q[0] = deg_to_rad(40.0);
        let w = plain(&chain, &[], None, &q);
        assert_eq!(
            w,
            "from the zero posture: the base (joint 1) turned counter-clockwise seen from above \
             by 40 deg"
        );
        q[0] = deg_to_rad(-40.0);
        assert!(plain(&chain, &[], Some(&zero), &q).contains("clockwise seen from above by 40 deg"));
        assert!(!plain(&chain, &[], Some(&zero), &q).contains("counter-clockwise"));
        // the shoulder: up or down as the probe's height says
        let mut s = zero.clone();
        s[1] = deg_to_rad(30.0);
        let dz = chain.fk(&s)[2] - chain.fk(&zero)[2];
        let w = plain(&chain, &[], Some(&zero), &s);
        let want = if dz > 0.0 {
            "joint 2 up by 30 deg"
        } else {
            "joint 2 down by 30 deg"
        };
        assert!(w.contains(want), "{w} (dz {dz} mm)");
        // below SAY_MOVE_DEG nothing is said
        let mut t = zero.clone();
        t[3] = deg_to_rad(SAY_MOVE_DEG * 0.5);
        assert!(plain(&chain, &[], Some(&zero), &t).starts_with("hold the arm"));
        // the three largest, largest first
        let q5: Vec<Real> = [20.0, 90.0, 30.0, 60.0, 50.0, 0.0]
            .iter()
            .map(|d| deg_to_rad(*d))
            .collect();
        let w = plain(&chain, &[], None, &q5);
        let at = |j: &str| w.find(j).unwrap_or(usize::MAX);
        assert!(
            at("joint 2 ") < at("joint 4 ") && at("joint 4 ") < at("joint 5 "),
            "{w}"
        );
        assert!(!w.contains("joint 1") && !w.contains("joint 3 "), "{w}");
    }

    /// A joint that turns without end (the ROMER's joints 1, 3 and 5 span a full turn) is
    /// turned the short way: from -180 deg to 180 deg is no move at all, from 170 deg to
    /// -170 deg a turn of 20 deg (not 340 deg back); a joint with end stops (joint 2) turns
    /// the way its stops allow.
    #[test]
    fn plain_turns_an_endless_joint_the_short_way() {
        let m = romer();
        let chain = Chain::new(&m);
        let endless: Vec<bool> = m.links().iter().map(turns_without_end).collect();
        assert_eq!(
            endless,
            vec![true, false, true, false, true, false],
            "the shipped ROMER's ranges"
        );
        let deg = |v: [Real; 6]| -> Vec<Real> { v.iter().map(|d| deg_to_rad(*d)).collect() };
        let a = deg([-180.0, 30.0, -180.0, 40.0, 10.0, 20.0]);
        let b = deg([180.0, 30.0, 180.0, 40.0, 10.0, 20.0]);
        assert!(
            plain(&chain, &endless, Some(&a), &b).starts_with("hold the arm"),
            "{}",
            plain(&chain, &endless, Some(&a), &b)
        );
        let a = deg([170.0, 30.0, 0.0, 40.0, 10.0, 20.0]);
        let b = deg([-170.0, 30.0, 0.0, 40.0, 10.0, 20.0]);
        let w = plain(&chain, &endless, Some(&a), &b);
        assert!(
            w.contains("the base (joint 1) turned counter-clockwise seen from above by 20 deg"),
            "{w}"
        );
        // without the ranges, the long way round (what the procedure said before)
        assert!(plain(&chain, &[], Some(&a), &b).contains("by 340 deg"));
        // joint 2 has end stops: its move is never wrapped
        let a = deg([0.0, -90.0, 0.0, 40.0, 10.0, 20.0]);
        let b = deg([0.0, 95.0, 0.0, 40.0, 10.0, 20.0]);
        assert!(plain(&chain, &endless, Some(&a), &b).contains("by 185 deg"));
    }
}
