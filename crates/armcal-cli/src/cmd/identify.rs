//! `armcal identify` (every geometric parameter from nest, sphere, length and reference-point
//! data) and `armcal simulate-artefacts` (such data from a virtual arm).

use super::{ident_input, name, shown};
use crate::args::{IdentifyArgs, SimulateArtefactsArgs, UsageError};
use crate::report::{e, f, v3, TextTable};
use crate::term::Term;
use armcal::conventions::rad_to_deg;
use armcal::identify::simulate::{simulate_artefacts, simulate_at_postures, ArtefactSimOptions};
use armcal::identify::{
    identify, IdentifyError, IdentifyOptions, NoiseModel, ObsKind, ParamSelection, PriorOptions,
};
use armcal::kinematics::Param;
use armcal_io::artefacts::read_artefacts;
use armcal_io::ident_data::{ident_data_to_csv, read_ident_data};
use armcal_io::ident_result::{IdentInputs, IdentResult, ParamJson};
use armcal_io::machine_toml::{machine_to_toml, read_machine, read_prior};
use armcal_io::output::{ensure_finite, Outputs};
use armcal_io::poses::check_joint_ranges;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Monte Carlo runs at least this long get a progress bar (on a terminal).
const PROGRESS_MIN_TRIALS: usize = 50;

/// How many of the worst rows the terminal shows.
const WORST_SHOWN: usize = 5;

/// The files of a list, escaped, comma-separated.
fn file_list(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| shown(p))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The prior: the machine file's `[prior]` table (or the defaults), then `--prior-scale` and
/// `--prior NAME=TOL` (which win over the file's).
fn prior_options(
    a: &IdentifyArgs,
    dof: usize,
    file: Option<PriorOptions>,
) -> Result<PriorOptions, UsageError> {
    let mut p = PriorOptions {
        scale: a.prior_scale.unwrap_or(1.0),
        estimate_scale: a.prior_scale.is_none(),
        ..file.unwrap_or_default()
    };
    for spec in &a.prior {
        let shown_spec: String = spec.chars().take(60).collect();
        let (name, tol) = spec.split_once('=').ok_or_else(|| {
            UsageError(format!(
                "--prior `{shown_spec}`: expected NAME=TOL, e.g. b_4=5"
            ))
        })?;
        let name = name.trim();
        let param = Param::from_name(name, dof).ok_or_else(|| {
            UsageError(format!(
                "--prior `{shown_spec}`: no parameter `{name}` on a {dof}-joint machine \
                     (names as in the result: b_4, dalpha_2, theta_offset_3, tip_x, base_tz)"
            ))
        })?;
        let tol: f64 = tol.trim().parse().map_err(|_| {
            UsageError(format!(
                "--prior `{shown_spec}`: the tolerance is not a number"
            ))
        })?;
        let limit = if param.is_angle() { 180.0 } else { 1000.0 };
        if !(tol.is_finite() && tol > 0.0 && tol <= limit) {
            return Err(UsageError(format!(
                "--prior `{shown_spec}`: the tolerance must be a positive number of {} (at \
                 most {limit})",
                if param.is_angle() { "deg" } else { "mm" }
            )));
        }
        p.overrides.push((param, tol));
    }
    Ok(p)
}

/// The screening's refusal, each row by its file and line.
fn bad_rows_message(
    rows: &[armcal::identify::BadRow],
    data: &armcal_io::ident_data::IdentData,
    art: &armcal::identify::Artefacts,
) -> String {
    let target_name = |t: usize| art.targets.get(t).map_or("?", |t| t.name.as_str());
    let mut lines = Vec::new();
    for b in rows.iter().take(10) {
        let at = match data.sources.get(b.index) {
            Some(s) => format!(
                "line {} of {}",
                s.line,
                data.files.get(s.file).map_or("?".to_string(), |p| shown(p))
            ),
            None => format!("row {}", b.index + 1),
        };
        let mut s = format!(
            "{at}: residual {:.3} mm ({:.1} sigma of its kind)",
            b.residual_mm, b.standardized
        );
        if let (Some(own), Some(t), Some(d)) = (b.target, b.better_target, b.better_mm) {
            s.push_str(&format!(
                "; it fits {} to {d:.3} mm and {} to {:.3} mm (mislabelled?)",
                name(target_name(t)),
                name(target_name(own)),
                b.residual_mm
            ));
        }
        lines.push(s);
    }
    if rows.len() > 10 {
        lines.push(format!("... and {} more", rows.len() - 10));
    }
    format!(
        "{} row(s) lie beyond the screening threshold (outliers or mislabelled rows): {}. \
         Check them and remove them, or give --robust to down-weight them",
        rows.len(),
        lines.join("; ")
    )
}

pub fn run(a: IdentifyArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--machine", &a.machine);
    outs.input("--artefacts", &a.artefacts);
    ident_input::declare(&mut outs, &a.input);
    let result_slot = outs.optional("--output", a.output.as_deref())?;
    let machine_slot = outs.optional("--write-machine", a.write_machine.as_deref())?;
    let noise = match (a.instrument_noise_mm, a.encoder_noise_arcsec) {
        (None, None) => None,
        (i, e) => Some(NoiseModel {
            instrument_mm: i.unwrap_or(0.0),
            encoder_arcsec: e.unwrap_or(0.0),
        }),
    };
    if a.monte_carlo > 0 && noise.is_none() {
        return Err(UsageError(
            "--monte-carlo re-simulates the data with the stated noise: give the noise model \
             (--instrument-noise-mm and --encoder-noise-arcsec)"
                .into(),
        )
        .into());
    }

    let nominal = read_machine(&a.machine)?;
    let params = ParamSelection::parse(&a.params, nominal.dof())
        .map_err(|m| UsageError(format!("--params: {m}")))?;
    let art = read_artefacts(&a.artefacts)?;
    let data = ident_input::load(&a.input, &nominal, &art, t)?;

    let bar =
        (a.monte_carlo >= PROGRESS_MIN_TRIALS && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(a.monte_carlo as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "Monte Carlo {bar:40} {pos}/{len} trials, {eta} left",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
    let tick = || {
        if let Some(b) = &bar {
            b.inc(1);
        }
    };
    let opts = IdentifyOptions {
        params,
        noise,
        prior: prior_options(&a, nominal.dof(), read_prior(&a.machine, nominal.dof())?)?,
        robust: a.robust,
        monte_carlo: a.monte_carlo,
        seed: a.seed,
        progress: bar.as_ref().map(|_| &tick as &(dyn Fn() + Sync)),
    };
    let outcome = identify(&nominal, &art.artefacts, &data.observations, &opts);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let id = outcome.map_err(|err: IdentifyError| {
        let err = match err {
            IdentifyError::BadRows(rows) => {
                anyhow::anyhow!(bad_rows_message(&rows, &data, &art.artefacts))
            }
            other => anyhow::Error::new(other),
        };
        err.context(format!(
            "cannot identify `{}` from {} (artefacts {})",
            name(nominal.name()),
            file_list(&data.files),
            shown(&a.artefacts)
        ))
    })?;

    // a Monte Carlo none of whose trials converged has no figures to report
    if a.monte_carlo > 0
        && id.params.iter().any(|p| {
            p.monte_carlo
                .is_some_and(|m| !(m.1.is_finite() && m.2.is_finite()))
        })
    {
        anyhow::bail!(
            "cannot identify `{}`: none of the {} Monte Carlo trials converged, so the \
             identification's uncertainty cannot be checked (nothing written){}",
            name(nominal.name()),
            a.monte_carlo,
            id.warnings
                .iter()
                .find(|w| w.contains("Monte Carlo"))
                .map_or(String::new(), |w| format!(": {w}"))
        );
    }
    let corrected = id
        .machine
        .with_name(format!("{} (identified)", nominal.name()));
    let held: Vec<&str> = id
        .params
        .iter()
        .filter(|p| p.held && p.unknown.is_machine())
        .map(|p| p.name.as_str())
        .collect();
    let free = id
        .params
        .iter()
        .filter(|p| !p.held && p.unknown.is_machine())
        .count();
    let mut header = format!(
        "Identified by `armcal identify` from the nominal machine {} (`{}`),\n\
         the data {} ({} rows) and the artefacts {}.\n\
         --params {}: {free} machine parameters identified, {} held at nominal.\n\
         Residual RMS {:.3e} mm; uncertainties in the result file {}.",
        shown(&a.machine),
        name(nominal.name()),
        file_list(&data.files),
        data.observations.len(),
        shown(&a.artefacts),
        name(&a.params),
        held.len(),
        id.residual_rms_mm,
        a.output
            .as_deref()
            .map_or_else(|| "no result file".to_string(), shown),
    );
    if !held.is_empty() {
        header.push_str("\nHeld (the data do not see them):");
        for chunk in held.chunks(8) {
            header.push_str(&format!("\n  {}", chunk.join(", ")));
        }
    }
    let toml = machine_to_toml(&corrected, &header);
    let mut result = IdentResult::new(IdentInputs {
        nominal: &nominal,
        artefacts: &art,
        data: &data,
        id: &id,
        noise,
        monte_carlo_trials: a.monte_carlo,
        corrected_machine: toml.clone(),
    });
    // the joint ranges' warnings in the result too (the terminal has them on standard error)
    let own_warnings = result.warnings.len();
    result
        .warnings
        .extend(data.range_notes.iter().map(ToString::to_string));
    // (the JSON is made, and checked, whether or not it is kept)
    let json = result.to_json(a.output.as_deref().unwrap_or(Path::new("the result")))?;
    outs.set_optional(result_slot, || json);
    result.warnings.truncate(own_warnings);
    outs.set_optional(machine_slot, || toml.into_bytes());
    // every file is written before the terminal hears of it
    outs.commit()?;

    report(&a, &nominal, &result, t);
    Ok(())
}

/// A parameter's short name: without its unit suffix.
fn short(n: &str) -> &str {
    n.strip_suffix("_mm")
        .or_else(|| n.strip_suffix("_rad"))
        .unwrap_or(n)
}

fn param_table(ps: &[&ParamJson], angle: bool, mc: bool) -> String {
    let u = if angle { "deg" } else { "mm" };
    let heads: Vec<String> = ["nominal", "identified", "change", "std"]
        .iter()
        .map(|h| format!("{h}_{u}"))
        .chain(
            mc.then(|| ["mc_std", "mc_lo95", "mc_hi95"].map(|h| format!("{h}_{u}")))
                .into_iter()
                .flatten(),
        )
        .collect();
    let mut hs: Vec<&str> = vec!["parameter"];
    hs.extend(heads.iter().map(String::as_str));
    let mut tt = TextTable::new(&hs);
    let conv = |v: f64| if angle { rad_to_deg(v) } else { v };
    let d = if angle { 6 } else { 4 };
    for p in ps {
        let mut row = vec![
            short(&p.name).to_string(),
            f(conv(p.nominal), d),
            f(conv(p.value), d),
            f(conv(p.change), d + 1),
            p.std.map_or("held".into(), |s| e(conv(s), 2)),
        ];
        if mc {
            match &p.monte_carlo {
                Some(m) => row.extend([e(conv(m.std), 2), f(conv(m.lo95), d), f(conv(m.hi95), d)]),
                None => row.extend(["-".to_string(), "-".into(), "-".into()]),
            }
        }
        tt.row(row);
    }
    tt.render()
}

fn report(a: &IdentifyArgs, nominal: &armcal::machine::Machine, r: &IdentResult, t: &mut Term) {
    t.line(format!(
        "armcal identify: machine `{}` ({} joints), {} rows from {} file{}, artefacts {}",
        name(nominal.name()),
        r.dof,
        r.data.rows,
        r.data.files.len(),
        if r.data.files.len() == 1 { "" } else { "s" },
        shown(&a.artefacts)
    ));
    let kinds: Vec<String> = r
        .data
        .by_kind
        .iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect();
    t.line(format!("rows: {}", kinds.join(", ")));
    let mut tt = TextTable::new(&["target", "kind", "rows", "centre_mm", "position"]);
    for c in &r.data.by_target {
        let (centre, given) = match r.targets.iter().find(|x| x.name == c.name) {
            Some(x) => (
                v3(&x.centre_mm, 4),
                if x.given { "given (held)" } else { "fitted" },
            ),
            None => ("-".into(), "-"),
        };
        tt.row(vec![
            name(&c.name),
            c.kind.clone(),
            c.rows.to_string(),
            centre,
            given.into(),
        ]);
    }
    t.text(&tt.render());
    if let Some(p) = &r.instrument {
        t.line(format!(
            "instrument pose (arm frame in the instrument's): translation_mm {}, rotation_deg {}",
            v3(&p.translation_mm, 4),
            v3(&p.rotation_deg, 6)
        ));
    }

    let machine: Vec<&ParamJson> = r.params.iter().filter(|p| p.group == "machine").collect();
    let held = machine.iter().filter(|p| p.held).count();
    let mc = r.monte_carlo_trials > 0;
    t.line(format!(
        "machine parameters: {} identified, {held} held at nominal (std `held`)",
        machine.len() - held
    ));
    let lengths: Vec<&ParamJson> = machine.iter().copied().filter(|p| p.unit == "mm").collect();
    let angles: Vec<&ParamJson> = machine
        .iter()
        .copied()
        .filter(|p| p.unit == "rad")
        .collect();
    if !lengths.is_empty() {
        t.text(&param_table(&lengths, false, mc));
    }
    if !angles.is_empty() {
        t.text(&param_table(&angles, true, mc));
    }
    if !r.unidentifiable.is_empty() {
        t.line("what the data cannot see (held at nominal):");
        for w in &r.unidentifiable {
            t.line(format!("  - {w}"));
        }
    }
    t.line(format!(
        "condition number {}, observability index {}; solver: {} iterations, {}",
        e(r.condition_number, 3),
        e(r.observability_index, 3),
        r.solver.iterations,
        r.solver.reason
    ));
    t.line(format!(
        "residual RMS {} mm over all residual components",
        e(r.residual_rms_mm, 3)
    ));
    for (head, groups) in [
        ("residuals by kind", &r.residuals_by_kind),
        ("residuals by target", &r.residuals_by_target),
    ] {
        let mut tt = TextTable::new(&[head, "rows", "rms_mm", "max_mm"]);
        for g in groups {
            tt.row(vec![
                name(&g.name),
                g.rows.to_string(),
                e(g.rms_mm, 3),
                e(g.max_mm, 3),
            ]);
        }
        t.text(&tt.render());
    }
    if !r.worst_rows.is_empty() {
        t.line(format!(
            "the {} worst rows:",
            WORST_SHOWN.min(r.worst_rows.len())
        ));
        for w in r.worst_rows.iter().take(WORST_SHOWN) {
            t.line(format!(
                "  {}, line {}: {} {}, residual {} mm",
                name(&w.file),
                w.line,
                w.kind,
                if w.target.is_empty() {
                    "-".to_string()
                } else {
                    format!("`{}`", name(&w.target))
                },
                e(w.residual_mm, 3)
            ));
        }
    }
    t.line(format!(
        "uncertainty left by the identification (largest over postures across the joint \
         ranges): a measured point {} mm, a measured 500 mm length {} mm",
        e(r.point_std_mm, 3),
        e(r.length_500_std_mm, 3)
    ));
    if let (Some(c), Some(n)) = (r.chi2_per_dof, &r.noise) {
        t.line(format!(
            "weighted by the noise model ({} mm, {} arcsec): chi2/dof {} over {} degrees of \
             freedom (about 1 if the noise model fits)",
            n.instrument_mm,
            n.encoder_arcsec,
            f(c, 3),
            r.dof_residual
        ));
    }
    if let Some(ne) = &r.noise_estimate {
        let kinds: Vec<String> = ne
            .kinds
            .iter()
            .map(|k| match k.sigma_mm {
                Some(s) => format!(
                    "{} {} mm per axis ({} residuals, redundancy {})",
                    k.kind,
                    e(s, 3),
                    k.components,
                    f(k.redundancy, 1)
                ),
                None => format!("{} by their std_mm", k.kind),
            })
            .collect();
        if !ne.given {
            t.line(format!(
                "noise estimated from the residuals (variance components, {} solutions): {}",
                ne.rounds,
                kinds.join("; ")
            ));
        }
        let d = read_prior(&a.machine, nominal.dof())
            .ok()
            .flatten()
            .unwrap_or_default();
        let s = ne.prior_scale;
        t.line(format!(
            "prior: each parameter within its tolerance of nominal (one standard deviation: \
             link lengths {} mm, zero offsets {} deg, twists {} deg, probe {} mm, base {} mm \
             and {} deg{}){}",
            f(d.link_length_mm * s, 3),
            f(d.zero_offset_deg * s, 3),
            f(d.twist_deg * s, 3),
            f(d.tip_mm * s, 3),
            f(d.base_mm * s, 1),
            f(d.base_deg * s, 2),
            if a.prior.is_empty() {
                String::new()
            } else {
                format!("; set by --prior: {}", a.prior.join(", "))
            },
            if a.prior_scale.is_some() {
                format!(" , scaled by --prior-scale {}", f(ne.prior_scale, 3))
            } else {
                format!(
                    ", scale {} estimated from the data (evidence maximisation; --prior-scale fixes it)",
                    f(ne.prior_scale, 3)
                )
            }
        ));
    }
    if mc {
        t.line(format!(
            "Monte Carlo: {} trials (mc_std and the 95 % interval mc_lo95..mc_hi95 above)",
            r.monte_carlo_trials
        ));
    }
    for w in &r.warnings {
        t.line(format!("warning: {w}"));
    }
    for w in &r.down_weighted {
        t.line(format!(
            "warning: {}, line {}: `{}` down-weighted to {} by --robust ({} sigma out)",
            w.file,
            w.line,
            name(&w.target),
            f(w.weight, 3),
            f(w.sigma, 1)
        ));
    }
    match &a.output {
        Some(p) => t.line(format!("result -> {}", shown(p))),
        None => t.line("result not written (--output PATH keeps it for `report` and `validate`)"),
    }
    if let Some(p) = &a.write_machine {
        t.line(format!("identified machine -> {}", shown(p)));
    }
}

pub fn simulate(a: SimulateArtefactsArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--truth", &a.truth);
    outs.input("--artefacts", &a.artefacts);
    if let Some(p) = &a.poses {
        outs.input("--poses", p);
    }
    let slot = outs.output("--output", &a.output)?;
    let truth = read_machine(&a.truth)?;
    let art = read_artefacts(&a.artefacts)?;
    art.require_positions()?;
    let pose = a.instrument_pose;
    if art.artefacts.instrument_is_base && pose != armcal::machine::Pose::IDENTITY {
        return Err(UsageError(format!(
            "{} says the instrument frame is the arm's reference frame ([instrument] frame = \
             \"base\"), so --instrument-pose must be 0,0,0,0,0,0",
            shown(&a.artefacts)
        ))
        .into());
    }
    if art.artefacts.targets.is_empty() && a.reference_points == 0 {
        return Err(UsageError(format!(
            "nothing to simulate: {} defines no nest or sphere, and --reference-points is 0",
            shown(&a.artefacts)
        ))
        .into());
    }
    let opts = ArtefactSimOptions {
        postures: a.postures.unwrap_or(0),
        reference_points: a.reference_points,
        instrument_pose: pose,
        encoder_noise_arcsec: a.encoder_noise_arcsec,
        probing_noise_mm: a.probing_noise_mm,
        seed: a.seed,
    };
    let designed = match &a.poses {
        Some(p) => Some(read_ident_data(std::slice::from_ref(p), &truth, &art)?.observations),
        None => None,
    };
    let data = match &designed {
        Some(rows) => simulate_at_postures(&truth, &art.artefacts, rows, &opts),
        None => simulate_artefacts(&truth, &art.artefacts, &opts),
    }
    .map_err(|err| {
        anyhow::Error::new(err).context(format!(
            "cannot simulate {} with the virtual arm `{}`",
            shown(&a.artefacts),
            name(truth.name())
        ))
    })?;
    ensure_finite(
        &a.output,
        "a simulated encoder reading",
        data.iter().flat_map(|o| o.joints_rad.iter().copied()),
    )?;
    ensure_finite(
        &a.output,
        "a simulated point (x_mm, y_mm, z_mm)",
        data.iter().flat_map(|o| match o.kind {
            ObsKind::Point { point_mm } => point_mm.to_vec(),
            _ => Vec::new(),
        }),
    )?;
    let [rx, ry, rz] = pose.rotation_deg();
    let [tx, ty, tz] = pose.translation_mm;
    let comment = format!(
        "armcal simulate-artefacts: virtual arm `{}` (truth {}), artefacts {}\n\
         seed {}, {}, {} reference points, encoder noise {} \
         arcsec, probing and instrument noise {} mm\n\
         instrument pose t_mm = [{tx}, {ty}, {tz}] r_deg = [{rx}, {ry}, {rz}]",
        name(truth.name()),
        shown(&a.truth),
        shown(&a.artefacts),
        a.seed,
        match (&a.poses, a.postures) {
            (Some(p), _) => format!("at the postures of {}", shown(p)),
            (None, n) => format!("{} postures per nest and sphere", n.unwrap_or(0)),
        },
        a.reference_points,
        a.encoder_noise_arcsec,
        a.probing_noise_mm,
    );
    let bytes = ident_data_to_csv(&a.output, &data, &art.artefacts, &[], &comment)?;
    outs.set(slot, bytes);
    outs.commit()?;

    let count = |k: &str| {
        data.iter()
            .filter(|o| armcal_io::ident_data::obs_kind_word(&o.kind) == k)
            .count()
    };
    t.line(format!(
        "armcal simulate-artefacts: {} rows ({} nest, {} sphere, {} point) -> {}",
        data.len(),
        count("nest"),
        count("sphere"),
        count("point"),
        shown(&a.output)
    ));
    // the joint-angle rule the data will meet when read: say so now if noise breaks it
    let deg: Vec<Vec<f64>> = data
        .iter()
        .map(|o| o.joints_rad.iter().map(|q| rad_to_deg(*q)).collect())
        .collect();
    match check_joint_ranges(
        Path::new(&a.output),
        &truth,
        // the rows follow the comment and the header
        deg.iter()
            .map(Vec::as_slice)
            .zip(comment.lines().count() + 2..),
    ) {
        Ok(notes) => {
            for n in notes {
                t.line(format!(
                    "warning: the encoder noise takes a reading beyond its joint's range, so \
                     reading this file will warn: {n}"
                ));
            }
        }
        Err(err) => t.line(format!(
            "warning: an encoder reading is beyond one turn, so reading this file will refuse \
             it: {err}"
        )),
    }
    Ok(())
}
