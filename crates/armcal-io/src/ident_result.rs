//! Identification results as JSON (`armcal identify --output result.json`): one document,
//! read back by [`read_ident_result`] (issue 9's report reads it).
//!
//! Keys (lengths mm, angles rad unless the key says `_deg`; every number finite, `null`
//! only where said):
//!
//! * `machine`: the nominal machine's name; `dof`: its joint count.
//! * `data`: `files` (the `--data` files), `rows`, `by_kind` (`{"nest": 120, ...}`),
//!   `by_target` (`[{name, kind, rows}]`, point rows as `instrument`).
//! * `params`: every unknown, free and held, in the library's order: `name` (with unit, e.g.
//!   `b_2_mm`, `theta_offset_3_rad`, `nest_hole_0_x_mm`), `group` (`machine`, `target`,
//!   `instrument`), `unit` (`mm` or `rad`), `nominal`, `value`, `change` (value - nominal),
//!   `std` (`null` if held), `held`, `monte_carlo` (`{std, lo95, hi95}`, `null` if not run
//!   or held); for angles also `nominal_deg`, `value_deg`, `change_deg`, `std_deg` (`null`
//!   for lengths, and `std_deg` for held angles).
//! * `targets`: `[{name, kind, diameter_mm (null for nests), given (position held known),
//!   centre_mm}]`.
//! * `instrument`: `{translation_mm, rotation_deg}`, the arm's reference frame in the
//!   instrument's frame, `R = RotZ(rz) RotY(ry) RotX(rx)`; `null` when not solved for (no
//!   point rows, or `[instrument] frame = "base"`).
//! * `unidentifiable`: what the data cannot see, in plain words; `held_combinations`: the
//!   same as numbers, `[{name, partners: [{name, coefficient, scaled}]}]` (the held
//!   unknown's effect equals `sum coefficient * partner`; `scaled`: the coefficient in
//!   column-scaled units, how much of the effect each partner takes up).
//! * `singular_values`, `candidate_singular_values`, `condition_number`,
//!   `observability_index`: the column-scaled Jacobian of the free unknowns at the solution
//!   (and of all candidates at the start).
//! * `solver`: `{iterations, evaluations, converged, reason}`.
//! * `residual_rms_mm`; `residuals_by_kind`, `residuals_by_target`: `[{name, rows, rms_mm,
//!   max_mm}]`; `worst_rows`: `[{file, line, kind, target, residual_mm}]` (a length's row is
//!   its `[[length]]` table in the artefacts file); `row_residuals_mm`: every row's residual
//!   length in the data's order (the files in order, rows in file order), then one per
//!   calibrated length.
//! * `chi2_per_dof` (the data's whitened sum of squares over their redundancy: 1 by
//!   construction when the noise is estimated), `dof_residual` (residuals minus free unknowns),
//!   `point_std_mm`, `length_500_std_mm`.
//! * `noise`: the given noise model `{instrument_mm, encoder_arcsec}`, or `null` (the noise
//!   was estimated); `monte_carlo_trials` (0: none).
//! * `down_weighted` (only with `--robust`, when any): `[{file, line, target, weight, sigma}]`,
//!   the rows Huber's weights took down, and how far out each was.
//! * `noise_estimate`: what the rows were weighted by: `{given, kinds: [{kind, components,
//!   sigma_mm, redundancy, chi2_per_dof}], encoder_arcsec, chi2_per_dof, covariance_scale,
//!   rounds, prior_scale}` (each data kind's probing noise per axis, mm, estimated from its
//!   residuals unless given; the lengths by their `std_mm`); `params[].prior_std` (and
//!   `prior_std_deg`): each free machine parameter's prior tolerance.
//! * `warnings`; `corrected_machine`: the identified machine as a machine file (TOML text).
//! * `covariance`: `{names, matrix_mm_rad}`, the covariance of the free unknowns (mm and
//!   rad), `names` in the matrix's order (the `params` names of the unknowns not held:
//!   machine parameters, target centres, instrument pose), `matrix_mm_rad` its rows; what a
//!   lab propagates to its own task (`armcal validate` takes the machine parameters' block).
//!   Absent in results written before this key existed. A document whose covariance is not
//!   square, finite and symmetric, or names an unknown twice or one that is not a free
//!   unknown of `params`, is refused when read.

use crate::artefacts::{kind_word, ArtefactsFile};
use crate::calib_result::PoseJson;
use crate::error::{FormatError, Location};
use crate::ident_data::IdentData;
use crate::output::ensure_finite;
use armcal::conventions::rad_to_deg;
use armcal::identify::validate::ParamCovariance;
use armcal::identify::{DataKind, Identification, NoiseModel, TargetKind, Unknown};
use armcal::kinematics::Param;
use armcal::machine::Machine;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The data summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataJson {
    /// The data files.
    pub files: Vec<String>,
    /// Rows over all files.
    pub rows: usize,
    /// Rows per kind.
    pub by_kind: BTreeMap<String, usize>,
    /// Rows per target.
    pub by_target: Vec<TargetRowsJson>,
}

/// Rows of one target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetRowsJson {
    /// Target name (`instrument` for point rows).
    pub name: String,
    /// `nest`, `sphere` or `point`.
    pub kind: String,
    /// Rows.
    pub rows: usize,
}

/// Monte Carlo figures of one unknown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MonteCarloJson {
    /// Standard deviation over the trials, mm or rad.
    pub std: f64,
    /// 2.5 percentile.
    pub lo95: f64,
    /// 97.5 percentile.
    pub hi95: f64,
}

/// One unknown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamJson {
    /// Name with unit.
    pub name: String,
    /// `machine`, `target` or `instrument`.
    pub group: String,
    /// `mm` or `rad`.
    pub unit: String,
    /// Nominal (start) value.
    pub nominal: f64,
    /// Identified value.
    pub value: f64,
    /// `value - nominal`.
    pub change: f64,
    /// Standard uncertainty; `null` if held.
    pub std: Option<f64>,
    /// Held at nominal (the data cannot see it).
    pub held: bool,
    /// Monte Carlo figures, if run.
    pub monte_carlo: Option<MonteCarloJson>,
    /// Angles: nominal, deg.
    pub nominal_deg: Option<f64>,
    /// Angles: value, deg.
    pub value_deg: Option<f64>,
    /// Angles: change, deg.
    pub change_deg: Option<f64>,
    /// Angles: std, deg.
    pub std_deg: Option<f64>,
    /// The prior's tolerance (one standard deviation) of a free machine parameter, mm or rad.
    #[serde(default)]
    pub prior_std: Option<f64>,
    /// Angles: the prior's tolerance, deg.
    #[serde(default)]
    pub prior_std_deg: Option<f64>,
}

/// One target's fitted (or given) centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetJson {
    /// Name.
    pub name: String,
    /// `nest` or `sphere`.
    pub kind: String,
    /// Sphere diameter, mm; `null` for nests.
    pub diameter_mm: Option<f64>,
    /// Whether the position was given (held known).
    pub given: bool,
    /// Centre in the arm's reference frame, mm.
    pub centre_mm: [f64; 3],
}

/// Why the solver stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverJson {
    /// Iterations.
    pub iterations: usize,
    /// Evaluations.
    pub evaluations: usize,
    /// Converged.
    pub converged: bool,
    /// For a person.
    pub reason: String,
}

/// Residual statistics of a group of rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResidualJson {
    /// Kind code or target name.
    pub name: String,
    /// Rows.
    pub rows: usize,
    /// RMS of the per-row residual length, mm.
    pub rms_mm: f64,
    /// Largest, mm.
    pub max_mm: f64,
}

/// One of the worst rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorstRowJson {
    /// The file it is in (a data file, or the artefacts file for a length).
    pub file: String,
    /// Its 1-based line.
    pub line: usize,
    /// `point`, `nest`, `sphere` or `length`.
    pub kind: String,
    /// Its target (a point row's label; `a-b` for a length).
    pub target: String,
    /// Length of its residual, mm.
    pub residual_mm: f64,
}

/// A kept unknown that a held one combines with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartnerJson {
    /// The kept unknown.
    pub name: String,
    /// Physical coefficient (unit of the partner per unit of the held unknown).
    pub coefficient: f64,
    /// The coefficient in column-scaled units.
    pub scaled: f64,
}

/// A held unknown and the kept ones with the same effect.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldJson {
    /// The held unknown.
    pub name: String,
    /// Its partners (empty: it has no effect at all).
    pub partners: Vec<PartnerJson>,
}

/// The noise model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseJson {
    /// Instrument and probing noise per axis, mm.
    pub instrument_mm: f64,
    /// Encoder noise, arcsec.
    pub encoder_arcsec: f64,
}

/// A row the robust weights down-weighted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DownWeightedJson {
    /// Its file.
    pub file: String,
    /// Its 1-based line there.
    pub line: usize,
    /// Its target (a point row's label).
    pub target: String,
    /// Its weight on the squared residual (1: full).
    pub weight: f64,
    /// How far out it was, standard deviations per axis of its kind's bulk.
    pub sigma: f64,
}

/// The noise of one group of rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KindNoiseJson {
    /// `point`, `nest`, `sphere` or `length`.
    pub kind: String,
    /// Residual components of the group.
    pub components: usize,
    /// The per-axis probing noise its rows were weighted by, mm (`null` for the lengths,
    /// weighted by their own `std_mm`).
    pub sigma_mm: Option<f64>,
    /// Components less the unknowns' worth the group determines.
    pub redundancy: f64,
    /// Its whitened sum of squares over its redundancy (`null` without redundancy).
    pub chi2_per_dof: Option<f64>,
}

/// The noise the rows were weighted by, and the prior's scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseEstimateJson {
    /// Whether a noise model was given (`false`: estimated from the residuals).
    pub given: bool,
    /// Each group of rows present.
    pub kinds: Vec<KindNoiseJson>,
    /// The encoder noise the rows were weighted by, arcsec.
    pub encoder_arcsec: f64,
    /// The data's whitened sum of squares over their redundancy (`null` without redundancy).
    pub chi2_per_dof: Option<f64>,
    /// What the covariance was multiplied by (chi2/dof where a given noise model disagrees
    /// with the residuals; else 1).
    pub covariance_scale: f64,
    /// Solutions made to estimate the noise.
    pub rounds: usize,
    /// The scale of the prior's tolerances used (estimated from the data unless fixed).
    pub prior_scale: f64,
}

/// The covariance of the free unknowns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CovarianceJson {
    /// The unknowns' names, in the matrix's order.
    pub names: Vec<String>,
    /// The matrix, row by row, mm and rad.
    pub matrix_mm_rad: Vec<Vec<f64>>,
}

/// An identification result; see the module documentation for the keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IdentResult {
    /// Nominal machine name.
    pub machine: String,
    /// Joint count.
    pub dof: usize,
    /// The data.
    pub data: DataJson,
    /// Every unknown.
    pub params: Vec<ParamJson>,
    /// The targets.
    pub targets: Vec<TargetJson>,
    /// The instrument pose, if solved for.
    pub instrument: Option<PoseJson>,
    /// What the data cannot see.
    pub unidentifiable: Vec<String>,
    /// The same, as numbers.
    #[serde(default)]
    pub held_combinations: Vec<HeldJson>,
    /// Singular values at the solution.
    pub singular_values: Vec<f64>,
    /// Singular values of all candidates at the start.
    pub candidate_singular_values: Vec<f64>,
    /// Condition number.
    pub condition_number: f64,
    /// Observability index O1.
    pub observability_index: f64,
    /// The solver.
    pub solver: SolverJson,
    /// RMS of all residual components, mm.
    pub residual_rms_mm: f64,
    /// Per kind.
    pub residuals_by_kind: Vec<ResidualJson>,
    /// Per target.
    pub residuals_by_target: Vec<ResidualJson>,
    /// The worst rows, largest first.
    pub worst_rows: Vec<WorstRowJson>,
    /// Every row's residual length, mm, data order then the lengths (empty in results
    /// written before this key existed).
    #[serde(default)]
    pub row_residuals_mm: Vec<f64>,
    /// Weighted: chi2 per degree of freedom.
    pub chi2_per_dof: Option<f64>,
    /// Residuals minus free unknowns.
    pub dof_residual: usize,
    /// Largest point uncertainty, mm.
    pub point_std_mm: f64,
    /// Largest 500 mm length uncertainty, mm.
    pub length_500_std_mm: f64,
    /// The noise model.
    pub noise: Option<NoiseJson>,
    /// Monte Carlo trials run.
    pub monte_carlo_trials: usize,
    /// Warnings.
    pub warnings: Vec<String>,
    /// The identified machine (TOML text).
    pub corrected_machine: String,
    /// The covariance of the free unknowns (`None` in results written before it existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<CovarianceJson>,
    /// The rows `--robust` down-weighted, by file and line.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub down_weighted: Vec<DownWeightedJson>,
    /// The noise the rows were weighted by (given or estimated) and the prior's scale
    /// (`None` in results written before it existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_estimate: Option<NoiseEstimateJson>,
}

/// What an identification result is made from.
pub struct IdentInputs<'a> {
    /// The nominal machine.
    pub nominal: &'a Machine,
    /// The artefacts file.
    pub artefacts: &'a ArtefactsFile,
    /// The data.
    pub data: &'a IdentData,
    /// The identification.
    pub id: &'a Identification,
    /// The noise model used.
    pub noise: Option<NoiseModel>,
    /// Monte Carlo trials asked for.
    pub monte_carlo_trials: usize,
    /// The corrected machine file's text.
    pub corrected_machine: String,
}

fn group(u: &Unknown) -> &'static str {
    match u {
        Unknown::Machine(_) => "machine",
        Unknown::TargetCentre { .. } => "target",
        Unknown::InstrumentTranslation(_) | Unknown::InstrumentRotation(_) => "instrument",
    }
}

/// A data row's file, line and target name (a point row's label); `None` for an index
/// beyond the data.
fn row_place(
    d: &IdentData,
    a: &armcal::identify::Artefacts,
    index: usize,
) -> Option<(String, usize, String)> {
    let src = d.sources.get(index)?;
    let target = match d.observations.get(index)?.kind {
        armcal::identify::ObsKind::Nest { target }
        | armcal::identify::ObsKind::Sphere { target } => a
            .targets
            .get(target)
            .map_or(String::new(), |t| t.name.clone()),
        armcal::identify::ObsKind::Point { .. } => src.label.clone(),
    };
    let file = d
        .files
        .get(src.file)
        .map_or(String::new(), |p| p.to_string_lossy().into_owned());
    Some((file, src.line, target))
}

impl IdentResult {
    /// The result of an identification.
    pub fn new(i: IdentInputs<'_>) -> IdentResult {
        let a = &i.artefacts.artefacts;
        let id = i.id;
        let d = i.data;
        let params = id
            .params
            .iter()
            .map(|p| {
                let angle = p.unknown.is_angle();
                let deg = |v: f64| angle.then(|| rad_to_deg(v));
                let change = p.value - p.nominal;
                ParamJson {
                    name: p.name.clone(),
                    group: group(&p.unknown).into(),
                    unit: if angle { "rad" } else { "mm" }.into(),
                    nominal: p.nominal,
                    value: p.value,
                    change,
                    std: p.std,
                    held: p.held,
                    monte_carlo: p.monte_carlo.map(|(std, lo95, hi95)| MonteCarloJson {
                        std,
                        lo95,
                        hi95,
                    }),
                    nominal_deg: deg(p.nominal),
                    value_deg: deg(p.value),
                    change_deg: deg(change),
                    std_deg: p.std.and_then(deg),
                    prior_std: p.prior_std,
                    prior_std_deg: p.prior_std.and_then(deg),
                }
            })
            .collect();
        let targets = a
            .targets
            .iter()
            .zip(&id.target_centres_mm)
            .map(|(t, c)| TargetJson {
                name: t.name.clone(),
                kind: kind_word(&t.kind).into(),
                diameter_mm: match t.kind {
                    TargetKind::Sphere { diameter_mm } => Some(diameter_mm),
                    TargetKind::Nest => None,
                },
                given: t.position_mm.is_some(),
                centre_mm: *c,
            })
            .collect();
        let n_obs = d.observations.len();
        let worst_rows = id
            .worst_rows
            .iter()
            .map(|w| {
                if w.kind == DataKind::Length || w.index >= n_obs {
                    let li = w.index.saturating_sub(n_obs);
                    let name = |k: usize| {
                        a.lengths
                            .get(li)
                            .and_then(|l| a.targets.get(l.between[k]))
                            .map_or(String::new(), |t| t.name.clone())
                    };
                    WorstRowJson {
                        file: i.artefacts.path.to_string_lossy().into_owned(),
                        line: i.artefacts.length_lines.get(li).copied().unwrap_or(0),
                        kind: DataKind::Length.code().into(),
                        target: format!("{}-{}", name(0), name(1)),
                        residual_mm: w.residual_mm,
                    }
                } else {
                    let (file, line, target) = row_place(d, a, w.index).unwrap_or_default();
                    WorstRowJson {
                        file,
                        line,
                        kind: w.kind.code().into(),
                        target,
                        residual_mm: w.residual_mm,
                    }
                }
            })
            .collect();
        let group_json = |g: &armcal::identify::ResidualGroup| ResidualJson {
            name: g.name.clone(),
            rows: g.rows,
            rms_mm: g.rms_mm,
            max_mm: g.max_mm,
        };
        IdentResult {
            machine: i.nominal.name().into(),
            dof: i.nominal.dof(),
            data: DataJson {
                files: d
                    .files
                    .iter()
                    .map(|p| p.to_string_lossy().into_owned())
                    .collect(),
                rows: n_obs,
                by_kind: d.count_by_kind(),
                by_target: d
                    .count_by_target(a)
                    .into_iter()
                    .map(|c| TargetRowsJson {
                        name: c.name,
                        kind: c.kind,
                        rows: c.rows,
                    })
                    .collect(),
            },
            params,
            targets,
            instrument: id.instrument.as_ref().map(|p| PoseJson {
                translation_mm: p.translation_mm,
                rotation_deg: p.rotation_deg(),
            }),
            unidentifiable: id.unidentifiable.clone(),
            held_combinations: id
                .held
                .iter()
                .map(|h| HeldJson {
                    name: h.unknown.name(a),
                    partners: h
                        .partners
                        .iter()
                        .zip(h.scaled.iter().chain(std::iter::repeat(&0.0)))
                        .map(|((u, k), sc)| PartnerJson {
                            name: u.name(a),
                            coefficient: *k,
                            scaled: *sc,
                        })
                        .collect(),
                })
                .collect(),
            singular_values: id.singular_values.clone(),
            candidate_singular_values: id.candidate_singular_values.clone(),
            condition_number: id.condition_number,
            observability_index: id.observability_index,
            solver: SolverJson {
                iterations: id.solver.iterations,
                evaluations: id.solver.evaluations,
                converged: id.solver.converged,
                reason: id.solver.reason.clone(),
            },
            residual_rms_mm: id.residual_rms_mm,
            residuals_by_kind: id.residuals_by_kind.iter().map(group_json).collect(),
            residuals_by_target: id.residuals_by_target.iter().map(group_json).collect(),
            worst_rows,
            row_residuals_mm: id.row_residuals_mm.clone(),
            chi2_per_dof: id.chi2_per_dof.filter(|c| c.is_finite()),
            dof_residual: id.dof,
            point_std_mm: id.point_std_mm,
            length_500_std_mm: id.length_500_std_mm,
            noise: i.noise.map(|n| NoiseJson {
                instrument_mm: n.instrument_mm,
                encoder_arcsec: n.encoder_arcsec,
            }),
            monte_carlo_trials: i.monte_carlo_trials,
            warnings: id.warnings.clone(),
            corrected_machine: i.corrected_machine,
            covariance: Some(CovarianceJson {
                names: id.free.iter().map(|u| u.name(a)).collect(),
                matrix_mm_rad: (0..id.covariance.nrows())
                    .map(|r| id.covariance.row(r).iter().copied().collect())
                    .collect(),
            }),
            down_weighted: id
                .down_weighted
                .iter()
                .filter_map(|w| {
                    let (file, line, target) = row_place(d, a, w.index)?;
                    Some(DownWeightedJson {
                        file,
                        line,
                        target,
                        weight: w.weight,
                        sigma: w.sigma,
                    })
                })
                .collect(),
            noise_estimate: Some(NoiseEstimateJson {
                given: id.noise.given,
                kinds: id
                    .noise
                    .kinds
                    .iter()
                    .map(|k| KindNoiseJson {
                        kind: k.kind.code().to_string(),
                        components: k.components,
                        sigma_mm: k.sigma_mm,
                        redundancy: k.redundancy,
                        chi2_per_dof: k.chi2_per_dof.is_finite().then_some(k.chi2_per_dof),
                    })
                    .collect(),
                encoder_arcsec: id.noise.encoder_arcsec,
                chi2_per_dof: id
                    .noise
                    .chi2_per_dof
                    .is_finite()
                    .then_some(id.noise.chi2_per_dof),
                covariance_scale: id.noise.covariance_scale,
                rounds: id.noise.rounds,
                prior_scale: id.noise.prior_scale,
            }),
        }
    }

    /// Check that every number is finite (JSON would write NaN and infinities as `null`).
    ///
    /// # Errors
    /// [`FormatError::NotFinite`] (at `path`) naming the first value that is not.
    pub fn ensure_finite(&self, path: &Path) -> Result<(), FormatError> {
        let check = |what: &str, v: &[f64]| ensure_finite(path, what, v.iter().copied());
        for p in &self.params {
            let what = format!("parameter {}", p.name);
            let mut v = vec![p.nominal, p.value, p.change];
            v.extend(p.std);
            v.extend(p.nominal_deg);
            v.extend(p.value_deg);
            v.extend(p.change_deg);
            v.extend(p.std_deg);
            if let Some(m) = &p.monte_carlo {
                v.extend([m.std, m.lo95, m.hi95]);
            }
            check(&what, &v)?;
        }
        for t in &self.targets {
            check(&format!("the centre of target {}", t.name), &t.centre_mm)?;
            check("a sphere diameter", t.diameter_mm.as_slice())?;
        }
        if let Some(p) = &self.instrument {
            check("instrument.translation_mm", &p.translation_mm)?;
            check("instrument.rotation_deg", &p.rotation_deg)?;
        }
        for h in &self.held_combinations {
            for p in &h.partners {
                check(
                    &format!("the combination of {} with {}", h.name, p.name),
                    &[p.coefficient, p.scaled],
                )?;
            }
        }
        check("singular_values", &self.singular_values)?;
        check("candidate_singular_values", &self.candidate_singular_values)?;
        check("condition_number", &[self.condition_number])?;
        check("observability_index", &[self.observability_index])?;
        check("residual_rms_mm", &[self.residual_rms_mm])?;
        for g in self
            .residuals_by_kind
            .iter()
            .chain(&self.residuals_by_target)
        {
            check(
                &format!("the residuals of {}", g.name),
                &[g.rms_mm, g.max_mm],
            )?;
        }
        for w in &self.worst_rows {
            check("worst_rows.residual_mm", &[w.residual_mm])?;
        }
        check("row_residuals_mm", &self.row_residuals_mm)?;
        check("chi2_per_dof", self.chi2_per_dof.as_slice())?;
        check("point_std_mm", &[self.point_std_mm])?;
        check("length_500_std_mm", &[self.length_500_std_mm])?;
        if let Some(n) = &self.noise {
            check("noise", &[n.instrument_mm, n.encoder_arcsec])?;
        }
        if let Some(n) = &self.noise_estimate {
            check(
                "noise_estimate",
                &[n.encoder_arcsec, n.covariance_scale, n.prior_scale],
            )?;
            for k in &n.kinds {
                check(
                    &format!("noise_estimate of {}", k.kind),
                    &[k.sigma_mm.unwrap_or(0.0), k.redundancy],
                )?;
            }
        }
        if let Some(c) = &self.covariance {
            for (r, row) in c.matrix_mm_rad.iter().enumerate() {
                let name = c.names.get(r).map_or("?", String::as_str);
                check(&format!("the covariance row of {name}"), row)?;
            }
        }
        Ok(())
    }

    /// The covariance's block of the machine parameters of a `dof`-joint machine, in its
    /// order (target-centre and instrument unknowns left out: their marginal is the block);
    /// `None` for a result without a covariance. `path` is used only in messages.
    ///
    /// # Errors
    /// [`FormatError::Invalid`] (exit code 2) when the result was made for a machine of
    /// another joint count, when the covariance names an unknown that is neither a parameter
    /// of such a machine nor a target or instrument unknown of the result, or when it is not
    /// a covariance ([`check_covariance`]).
    pub fn machine_covariance(
        &self,
        path: &Path,
        dof: usize,
    ) -> Result<Option<ParamCovariance>, FormatError> {
        let Some(c) = &self.covariance else {
            return Ok(None);
        };
        let loc = || crate::error::json_key_location(path, "covariance");
        let dof_at = || crate::error::json_key_location(path, "dof");
        if self.dof != dof {
            return Err(FormatError::invalid(
                dof_at(),
                format!(
                    "the result is of a {}-joint machine, the machine judged has {dof} joints",
                    self.dof
                ),
            ));
        }
        self.check_covariance(path)?;
        let all = Param::all(dof);
        let mut idx = Vec::new();
        let mut params = Vec::new();
        for (i, n) in c.names.iter().enumerate() {
            if let Some(p) = all.iter().find(|p| p.name() == *n) {
                idx.push(i);
                params.push(*p);
                continue;
            }
            let other = self
                .params
                .iter()
                .any(|p| p.name == *n && p.group != "machine");
            if !other {
                return Err(FormatError::invalid(
                    loc(),
                    format!(
                        "covariance: `{}` is not a parameter of a {dof}-joint machine (such as \
                         theta_offset_1_rad, d_1_mm, dalpha_1_rad, tip_x_mm, base_tx_mm) nor a \
                         target or instrument unknown of the result",
                        crate::error::echo(n)
                    ),
                ));
            }
        }
        let m = &c.matrix_mm_rad;
        let block = DMatrix::from_fn(idx.len(), idx.len(), |a, b| m[idx[a]][idx[b]]);
        ParamCovariance::new(params, block)
            .map(Some)
            .map_err(|e| FormatError::invalid(loc(), format!("covariance: {e}")))
    }

    /// Check the covariance's form: as many names as rows, each row as long, every entry
    /// finite, the matrix symmetric (to [`armcal::identify::validate::SYMMETRY_TOL`] of
    /// `sqrt(C_ii C_jj)`) with a non-negative diagonal, each name once and the name of a free
    /// unknown of `params`. `path` is used only in messages.
    ///
    /// # Errors
    /// [`FormatError::Invalid`] (exit code 2) naming the rule and the entry.
    pub fn check_covariance(&self, path: &Path) -> Result<(), FormatError> {
        self.check_covariance_at(&crate::error::json_key_location(path, "covariance"))
    }

    fn check_covariance_at(&self, loc: &Location) -> Result<(), FormatError> {
        let Some(c) = &self.covariance else {
            return Ok(());
        };
        let err = |m: String| FormatError::invalid(loc.clone(), format!("covariance: {m}"));
        let n = c.names.len();
        if c.matrix_mm_rad.len() != n {
            return Err(err(format!(
                "{} names but {} rows in matrix_mm_rad: the matrix must be square, one row and \
                 column per name",
                n,
                c.matrix_mm_rad.len()
            )));
        }
        for (r, row) in c.matrix_mm_rad.iter().enumerate() {
            if row.len() != n {
                return Err(err(format!(
                    "row {} ({}) of matrix_mm_rad has {} values for {n} names: the matrix must \
                     be square",
                    r + 1,
                    crate::error::echo(&c.names[r]),
                    row.len()
                )));
            }
        }
        for (i, name) in c.names.iter().enumerate() {
            if c.names[..i].contains(name) {
                return Err(err(format!(
                    "`{}` is named twice",
                    crate::error::echo(name)
                )));
            }
            if !self.params.iter().any(|p| p.name == *name && !p.held) {
                return Err(err(format!(
                    "`{}` is not a free unknown of the result's params",
                    crate::error::echo(name)
                )));
            }
        }
        let m = &c.matrix_mm_rad;
        let tol = armcal::identify::validate::SYMMETRY_TOL;
        for (i, row) in m.iter().enumerate() {
            if let Some(j) = row.iter().position(|v| !v.is_finite()) {
                return Err(err(format!(
                    "the entry of {} and {} is not finite",
                    crate::error::echo(&c.names[i]),
                    crate::error::echo(&c.names[j])
                )));
            }
            if row[i] < 0.0 {
                return Err(err(format!(
                    "the variance of {} is negative ({})",
                    crate::error::echo(&c.names[i]),
                    row[i]
                )));
            }
        }
        for i in 0..n {
            for j in 0..i {
                if (m[i][j] - m[j][i]).abs() > tol * (m[i][i] * m[j][j]).sqrt() {
                    return Err(err(format!(
                        "the matrix is not symmetric: the entry of {} and {} is {} one way and \
                         {} the other",
                        crate::error::echo(&c.names[i]),
                        crate::error::echo(&c.names[j]),
                        m[i][j],
                        m[j][i]
                    )));
                }
            }
        }
        Ok(())
    }

    /// The result as pretty JSON for `path` (used only in messages), once every number in it
    /// is checked to be finite.
    ///
    /// # Errors
    /// [`FormatError::NotFinite`] naming the first value that is not finite.
    pub fn to_json(&self, path: &Path) -> Result<Vec<u8>, FormatError> {
        self.ensure_finite(path)?;
        let text = serde_json::to_string_pretty(self).map_err(|e| {
            FormatError::invalid(Location::file(path), format!("cannot serialise: {e}"))
        })?;
        Ok(format!("{text}\n").into_bytes())
    }

    /// The report of a parameter by name.
    pub fn param(&self, name: &str) -> Option<&ParamJson> {
        self.params.iter().find(|p| p.name == name)
    }
}

/// Read an identification result (a UTF-8 byte-order mark at the start is accepted).
///
/// # Errors
/// [`FormatError`] naming the file, line and column where the JSON is not such a result.
pub fn read_ident_result(path: &Path) -> Result<IdentResult, FormatError> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
    parse_ident_result(path, &text)
}

/// [`read_ident_result`] on text; `path` is used only in messages. The covariance's form is
/// checked ([`IdentResult::check_covariance`]; an error names the line of its key).
pub fn parse_ident_result(path: &Path, text: &str) -> Result<IdentResult, FormatError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let r: IdentResult = serde_json::from_str(text).map_err(|e| {
        FormatError::invalid(
            Location::file(path)
                .at_line(e.line())
                .at_column(e.column().to_string()),
            format!("not an identification result: {e}"),
        )
    })?;
    // the key is the document's last (a warning's text may hold the word too)
    let mut loc = Location::file(path);
    if let Some(at) = text.rfind("\"covariance\"") {
        loc = loc.at_line(text[..at].matches('\n').count() + 1);
    }
    r.check_covariance_at(&loc)?;
    Ok(r)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn sample() -> IdentResult {
        IdentResult {
            machine: "arm".into(),
            dof: 6,
            data: DataJson {
                files: vec!["d.csv".into()],
                rows: 3,
                by_kind: [("nest".to_string(), 3)].into_iter().collect(),
                by_target: vec![TargetRowsJson {
                    name: "h".into(),
                    kind: "nest".into(),
                    rows: 3,
                }],
            },
            params: vec![
                ParamJson {
                    name: "theta_offset_1_rad".into(),
                    group: "machine".into(),
                    unit: "rad".into(),
                    nominal: 0.0,
                    value: 1.0 / 3.0,
                    change: 1.0 / 3.0,
                    std: Some(1e-6),
                    held: false,
                    monte_carlo: Some(MonteCarloJson {
                        std: 1.1e-6,
                        lo95: 0.3,
                        hi95: 0.4,
                    }),
                    nominal_deg: Some(0.0),
                    value_deg: Some(rad_to_deg(1.0 / 3.0)),
                    change_deg: Some(rad_to_deg(1.0 / 3.0)),
                    std_deg: Some(rad_to_deg(1e-6)),
                    prior_std: None,
                    prior_std_deg: None,
                },
                ParamJson {
                    name: "d_1_mm".into(),
                    group: "machine".into(),
                    unit: "mm".into(),
                    nominal: 180.0,
                    value: 180.0,
                    change: 0.0,
                    std: None,
                    held: true,
                    monte_carlo: None,
                    nominal_deg: None,
                    value_deg: None,
                    change_deg: None,
                    std_deg: None,
                    prior_std: None,
                    prior_std_deg: None,
                },
                ParamJson {
                    name: "nest_h_x_mm".into(),
                    group: "target".into(),
                    unit: "mm".into(),
                    nominal: 1.0,
                    value: 1.0,
                    change: 0.0,
                    std: Some(1e-3),
                    held: false,
                    monte_carlo: None,
                    nominal_deg: None,
                    value_deg: None,
                    change_deg: None,
                    std_deg: None,
                    prior_std: None,
                    prior_std_deg: None,
                },
            ],
            targets: vec![TargetJson {
                name: "h".into(),
                kind: "nest".into(),
                diameter_mm: None,
                given: false,
                centre_mm: [1.0, 2.0, 0.1 + 0.2],
            }],
            instrument: None,
            unidentifiable: vec!["d_1_mm is seen only with base_tz_mm.".into()],
            held_combinations: vec![HeldJson {
                name: "d_1_mm".into(),
                partners: vec![PartnerJson {
                    name: "base_tz_mm".into(),
                    coefficient: -1.0,
                    scaled: -0.5,
                }],
            }],
            singular_values: vec![3.0, 1.0],
            candidate_singular_values: vec![3.0, 1.0, 0.0],
            condition_number: 3.0,
            observability_index: 0.1,
            solver: SolverJson {
                iterations: 5,
                evaluations: 6,
                converged: true,
                reason: "small step".into(),
            },
            residual_rms_mm: 1e-12,
            residuals_by_kind: vec![ResidualJson {
                name: "nest".into(),
                rows: 3,
                rms_mm: 1e-12,
                max_mm: 2e-12,
            }],
            residuals_by_target: vec![],
            worst_rows: vec![WorstRowJson {
                file: "d.csv".into(),
                line: 4,
                kind: "nest".into(),
                target: "h".into(),
                residual_mm: 2e-12,
            }],
            row_residuals_mm: vec![2e-12, 1e-12, 1e-12],
            chi2_per_dof: None,
            dof_residual: 7,
            point_std_mm: 0.001,
            length_500_std_mm: 0.002,
            noise: None,
            monte_carlo_trials: 0,
            warnings: vec![],
            corrected_machine: "name = \"arm\"\n".into(),
            covariance: Some(CovarianceJson {
                names: vec!["theta_offset_1_rad".into(), "nest_h_x_mm".into()],
                matrix_mm_rad: vec![vec![1e-12, 1e-10], vec![1e-10, 1e-6]],
            }),
            noise_estimate: None,
            down_weighted: Vec::new(),
        }
    }

    #[test]
    fn covariance_round_trip_and_machine_block() {
        let r = sample();
        let p = Path::new("r.json");
        let text = String::from_utf8(r.to_json(p).unwrap()).unwrap();
        let back = parse_ident_result(p, &text).unwrap();
        assert_eq!(back, r);
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["covariance"]["names"][1], "nest_h_x_mm");
        assert_eq!(v["covariance"]["matrix_mm_rad"][1][1], 1e-6);
        // the machine block: the target's row and column left out
        let c = back.machine_covariance(p, 6).unwrap().unwrap();
        assert_eq!(
            c.params(),
            &[Param::Link(0, armcal::kinematics::LinkParam::ThetaOffset)]
        );
        assert_eq!(c.matrix()[(0, 0)], 1e-12);
        // a result without a covariance (written before the key existed) reads, without one
        let mut old = v.clone();
        old.as_object_mut().unwrap().remove("covariance");
        let old = parse_ident_result(p, &old.to_string()).unwrap();
        assert!(old.covariance.is_none());
        assert!(old.machine_covariance(p, 6).unwrap().is_none());
        // another machine's joint count
        let e = back.machine_covariance(p, 7).unwrap_err().to_string();
        assert!(
            e.contains("6-joint machine") && e.contains("7 joints"),
            "{e}"
        );
    }

    #[test]
    fn a_malformed_covariance_is_refused() {
        let p = Path::new("r.json");
        let refused = |f: &dyn Fn(&mut CovarianceJson), want: &str| {
            let mut r = sample();
            f(r.covariance.as_mut().unwrap());
            let text = serde_json::to_string_pretty(&r).unwrap();
            let e = parse_ident_result(p, &text).unwrap_err();
            assert!(matches!(e, FormatError::Invalid { .. }), "{e:?}");
            let e = e.to_string();
            assert!(e.contains(want) && e.contains("covariance"), "{want}: {e}");
            // the line of the key
            let line = text[..text.rfind("\"covariance\"").unwrap()]
                .matches('\n')
                .count()
                + 1;
            assert!(e.contains(&format!("r.json, line {line}")), "{e}");
        };
        refused(
            &|c| {
                c.matrix_mm_rad.pop();
            },
            "square",
        );
        refused(&|c| c.matrix_mm_rad[1].push(0.0), "square");
        refused(&|c| c.matrix_mm_rad[0][1] = 3e-10, "not symmetric");
        refused(&|c| c.matrix_mm_rad[1][1] = -1e-6, "negative");
        refused(&|c| c.names[1] = "theta_offset_1_rad".into(), "named twice");
        refused(&|c| c.names[1] = "d_1_mm".into(), "not a free unknown");
        // JSON has no NaN: a non-finite entry is refused by the writer (exit 1) and by the
        // form check of a document built in memory
        let mut r = sample();
        r.covariance.as_mut().unwrap().matrix_mm_rad[0][0] = f64::NAN;
        assert!(matches!(r.to_json(p), Err(FormatError::NotFinite { .. })));
        let e = r.check_covariance(p).unwrap_err().to_string();
        assert!(e.contains("not finite"), "{e}");
        // a name that is neither the machine's nor the result's: not this machine's result
        let mut r = sample();
        r.covariance.as_mut().unwrap().names[0] = "theta_offset_9_rad".into();
        r.params[0].name = "theta_offset_9_rad".into();
        let e = r.machine_covariance(p, 6).unwrap_err().to_string();
        assert!(
            e.contains("`theta_offset_9_rad` is not a parameter of a 6-joint machine"),
            "{e}"
        );
        // a correlation beyond 1
        let mut r = sample();
        let c = r.covariance.as_mut().unwrap();
        c.matrix_mm_rad[0][1] = 1e-8;
        c.matrix_mm_rad[1][0] = 1e-8;
        r.params[2].group = "machine".into();
        r.params[2].name = "d_2_mm".into();
        c.names[1] = "d_2_mm".into();
        let e = r.machine_covariance(p, 6).unwrap_err().to_string();
        assert!(e.contains("exceeds the product"), "{e}");
    }

    #[test]
    fn round_trip_keys_and_finiteness() {
        let r = sample();
        let p = Path::new("r.json");
        let bytes = r.to_json(p).unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert_eq!(parse_ident_result(p, &text).unwrap(), r);
        let mut bom = "\u{feff}".to_string();
        bom.push_str(&text);
        assert_eq!(parse_ident_result(p, &bom).unwrap(), r);
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        for key in [
            "machine",
            "dof",
            "data",
            "params",
            "targets",
            "instrument",
            "unidentifiable",
            "held_combinations",
            "singular_values",
            "candidate_singular_values",
            "condition_number",
            "observability_index",
            "solver",
            "residual_rms_mm",
            "residuals_by_kind",
            "residuals_by_target",
            "worst_rows",
            "chi2_per_dof",
            "dof_residual",
            "point_std_mm",
            "length_500_std_mm",
            "noise",
            "monte_carlo_trials",
            "warnings",
            "corrected_machine",
        ] {
            assert!(v.get(key).is_some(), "{key}");
        }
        assert!(v["params"][1]["std"].is_null() && v["params"][1]["value_deg"].is_null());
        assert_eq!(v["params"][0]["monte_carlo"]["lo95"], 0.3);
        let mut bad = r.clone();
        bad.params[0].monte_carlo = Some(MonteCarloJson {
            std: f64::NAN,
            lo95: 0.0,
            hi95: 0.0,
        });
        let e = bad.to_json(p).unwrap_err();
        assert!(matches!(e, FormatError::NotFinite { .. }));
        assert!(e.to_string().contains("theta_offset_1_rad"), "{e}");
        let mut bad = r.clone();
        bad.condition_number = f64::INFINITY;
        assert!(bad
            .to_json(p)
            .unwrap_err()
            .to_string()
            .contains("condition_number"));
        let e = parse_ident_result(p, "{\n\"machine\": 3}")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("r.json, line 2") && e.contains("not an identification result"),
            "{e}"
        );
    }
}
