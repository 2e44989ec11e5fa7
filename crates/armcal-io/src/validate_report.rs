//! The judgement of an identified machine on held-out data (`armcal validate --json`) as
//! JSON, and what an identification result gives it ([`training_of`]).
//!
//! Keys (lengths mm; every number finite, `null` only where said):
//!
//! * `machine` (the judged machine's name), `machine_file`, `dof`, `result` (the `--result`
//!   file, `null` without), `artefacts` (the file).
//! * `data`: `files` (the `--data` files and `--joint-log` recordings), `rows`, `judged_rows`
//!   (nest and sphere rows), `point_rows` (not judged).
//! * `uncertainty`: what the predicted standard uncertainties are made of: `basis` (`result`
//!   or `own_scatter`), `covariance_params` (machine parameters whose covariance entered;
//!   0 without), `covariance_scale` (the factor it was multiplied by), `row_scatter_scale`
//!   (`k = max(1, chi2/dof)` of a noise model), `misfit_beyond_noise` (the excess of
//!   chi2/dof over noise, a multiple of the noise's variance), `noise` (`{nest_mm,
//!   sphere_mm, encoder_arcsec, chi2_per_dof}` of the result's noise model, or `null`),
//!   `note` (in words).
//! * `targets`: per target with rows, in the artefacts' order: `name`, `kind`, `rows`,
//!   `centre_mm` (the predicted centre: the rows' mean, a sphere's fitted centre),
//!   `centre_std_mm` (per-axis standard uncertainty, all parts), `centre_std_params_mm`
//!   (the parameters' part), `centre_std_scatter_mm` (the rows' scatter),
//!   `centre_systematic_mm` (the systematic displacement per axis), `position_mm`,
//!   `centre_error_mm`, `centre_z` (with a given `position_mm`, else `null`; a `z` is `null`
//!   where its std is zero), `row_scatter_mm` and `row_scatter_from` (`noise_model`,
//!   `training_residuals` or `own_spread`), `spread_rms_mm`, `spread_max_mm` (nest: the
//!   rows' distance from the centre; sphere: their radial deviation), `spread_rms_std_mm`
//!   (the RMS spread the uncertainty model predicts: `sqrt(3 (n-1)/n) s_row` for equal
//!   scatter, plus the parameters' part), `spread_rms_z` (the spread's departure from it in
//!   its sampling standard deviations), `spread_max_std_mm` and `spread_max_z` (the same
//!   for the largest deviation); the four predictions `null` without a result.
//! * `lengths`: per calibrated length whose two targets have rows: `between` `[a, b]`,
//!   `line` (its `[[length]]` in the artefacts file), `length_mm`, `length_std_mm` (the
//!   certificate's), `measured_mm` (the distance of the two predicted centres), `error_mm`
//!   (measured - length), `std_mm` (its predicted standard uncertainty) with its parts
//!   `std_params_mm`, `std_scatter_mm`, `std_systematic_mm`, and `z` (error / std, `null`
//!   where std is zero). `skipped_lengths`: `[{between, line}]`, a target without rows.
//! * `summary`: `lengths`, `within_1_std`, `within_2_std` (counts of |z| <= 1, 2),
//!   `mean_z`, `rms_z` (`null` without a z), `median_abs_error_mm`, `median_std_mm` (`null`
//!   without lengths), `spread_rms_mean_mm` (over the targets).
//! * `against`: `null`, or the same figures for another machine (`--against`, judged by the
//!   data's own scatter, without covariance): `machine`, `machine_file`, `targets`,
//!   `lengths`, `summary`.
//! * `notes`: what a reader must know (no result, point rows left out, lengths skipped).

use crate::artefacts::{kind_word, ArtefactsFile};
use crate::error::{FormatError, Location};
use crate::ident_result::IdentResult;
use crate::output::ensure_finite;
use armcal::identify::validate::{
    LengthValidation, ScatterSource, TargetValidation, Training, TrainingNoise, Validation,
};
use armcal::identify::{limits, DataKind, NoiseModel};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What an identification result says of its fit, for `armcal validate`: the covariance's
/// block of the machine parameters ([`IdentResult::machine_covariance`]), the noise model
/// and chi2/dof, the residual statistics per kind. `path` is used only in messages.
///
/// The noise model is the stated one (`noise_estimate.given`, each kind's `sigma_mm`); a
/// noise estimated from the residuals is not taken as one (it is the misfit itself). The
/// covariance carries the residuals' scale where the noise was estimated or where the
/// identification scaled it (`noise_estimate.covariance_scale`; in results written before
/// that key, a stated noise model whose chi2/dof is beyond [`limits::CHI2_WARN`] or below its
/// inverse).
///
/// # Errors
/// [`FormatError::Invalid`] (exit code 2) from [`IdentResult::machine_covariance`].
pub fn training_of(r: &IdentResult, path: &Path, dof: usize) -> Result<Training, FormatError> {
    let covariance = r.machine_covariance(path, dof)?;
    let chi2 = r.chi2_per_dof.filter(|c| c.is_finite());
    let stated = r.noise.map(|n| {
        TrainingNoise::of_model(
            &NoiseModel {
                instrument_mm: n.instrument_mm,
                encoder_arcsec: n.encoder_arcsec,
            },
            chi2.unwrap_or(1.0),
        )
    });
    let (noise, covariance_scaled) = match &r.noise_estimate {
        // what the rows were weighted by, and whether the covariance was scaled: said
        Some(ne) => {
            let noise = ne.given.then(|| {
                let sigma = |k: DataKind| {
                    ne.kinds
                        .iter()
                        .find(|g| g.kind == k.code())
                        .and_then(|g| g.sigma_mm)
                };
                let probe = sigma(DataKind::Nest)
                    .or(sigma(DataKind::Sphere))
                    .or(sigma(DataKind::Point))
                    .or(stated.map(|n| n.nest_mm))
                    .unwrap_or(0.0);
                TrainingNoise {
                    nest_mm: sigma(DataKind::Nest).unwrap_or(probe),
                    sphere_mm: sigma(DataKind::Sphere).unwrap_or(probe),
                    encoder_arcsec: ne.encoder_arcsec,
                    chi2_per_dof: ne.chi2_per_dof.or(chi2).unwrap_or(1.0),
                }
            });
            (noise, !ne.given || ne.covariance_scale != 1.0)
        }
        // a result written before `noise_estimate`: inferred from the identification's rule
        None => {
            let scaled = match (&stated, chi2) {
                (Some(_), Some(c)) => !(1.0 / limits::CHI2_WARN..=limits::CHI2_WARN).contains(&c),
                (Some(_), None) => false,
                (None, _) => true,
            };
            (stated, scaled)
        }
    };
    let kind = |k: DataKind| {
        r.residuals_by_kind
            .iter()
            .find(|g| g.name == k.code() && g.rows > 0)
            .map(|g| g.rms_mm)
    };
    let free = r.params.iter().filter(|p| !p.held).count();
    Ok(Training {
        covariance,
        covariance_scaled,
        noise,
        nest_rms_mm: kind(DataKind::Nest),
        sphere_rms_mm: kind(DataKind::Sphere),
        residual_rms_mm: r.residual_rms_mm,
        dof: r.dof_residual,
        free,
    })
}

/// The data of a validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataJson {
    /// The data files and joint logs.
    pub files: Vec<String>,
    /// Rows over all files.
    pub rows: usize,
    /// Nest and sphere rows.
    pub judged_rows: usize,
    /// Point rows (not judged).
    pub point_rows: usize,
}

/// A noise model as the uncertainty saw it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseJson {
    /// Per-axis probing noise of a nest row, mm.
    pub nest_mm: f64,
    /// Of a sphere row, mm.
    pub sphere_mm: f64,
    /// Encoder noise, arcsec.
    pub encoder_arcsec: f64,
    /// The training's chi2/dof against it.
    pub chi2_per_dof: f64,
}

/// What the predicted uncertainties are made of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UncertaintyJson {
    /// `result` or `own_scatter`.
    pub basis: String,
    /// Machine parameters whose covariance entered.
    pub covariance_params: usize,
    /// The factor the covariance was multiplied by.
    pub covariance_scale: f64,
    /// `k = max(1, chi2/dof)` of a noise model.
    pub row_scatter_scale: f64,
    /// The misfit beyond noise, a multiple of the noise's variance.
    pub misfit_beyond_noise: f64,
    /// The result's noise model.
    pub noise: Option<NoiseJson>,
    /// In words.
    pub note: String,
}

/// One target's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetJson {
    /// Name.
    pub name: String,
    /// `nest` or `sphere`.
    pub kind: String,
    /// Rows.
    pub rows: usize,
    /// The predicted centre, mm.
    pub centre_mm: [f64; 3],
    /// Its per-axis standard uncertainty, mm.
    pub centre_std_mm: [f64; 3],
    /// The parameters' part, mm.
    pub centre_std_params_mm: [f64; 3],
    /// The rows' scatter's part, mm.
    pub centre_std_scatter_mm: [f64; 3],
    /// The systematic displacement per axis, mm.
    pub centre_systematic_mm: f64,
    /// The artefacts file's position, if given, mm.
    pub position_mm: Option<[f64; 3]>,
    /// The centre minus it, mm.
    pub centre_error_mm: Option<[f64; 3]>,
    /// Per-axis z of that error.
    pub centre_z: Option<[Option<f64>; 3]>,
    /// The rows' scatter per axis, mm.
    pub row_scatter_mm: f64,
    /// `noise_model`, `training_residuals` or `own_spread`.
    pub row_scatter_from: String,
    /// RMS deviation of the rows, mm.
    pub spread_rms_mm: f64,
    /// Largest deviation, mm.
    pub spread_max_mm: f64,
    /// The predicted RMS deviation, mm.
    pub spread_rms_std_mm: Option<f64>,
    /// Its z.
    pub spread_rms_z: Option<f64>,
    /// The expected largest deviation, mm.
    pub spread_max_std_mm: Option<f64>,
    /// Its z.
    pub spread_max_z: Option<f64>,
}

/// One calibrated length's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LengthJson {
    /// The two targets.
    pub between: [String; 2],
    /// Its `[[length]]` line in the artefacts file.
    pub line: usize,
    /// The certificate's length, mm.
    pub length_mm: f64,
    /// The certificate's standard uncertainty, mm.
    pub length_std_mm: f64,
    /// The distance of the predicted centres, mm.
    pub measured_mm: f64,
    /// Measured - length, mm.
    pub error_mm: f64,
    /// Predicted standard uncertainty of the error, mm.
    pub std_mm: f64,
    /// The parameters' part, mm.
    pub std_params_mm: f64,
    /// The rows' scatter's part, mm.
    pub std_scatter_mm: f64,
    /// The systematic part, mm.
    pub std_systematic_mm: f64,
    /// Error / std.
    pub z: Option<f64>,
}

/// A length left out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkippedJson {
    /// The two targets.
    pub between: [String; 2],
    /// Its `[[length]]` line.
    pub line: usize,
}

/// The figures in few numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryJson {
    /// Lengths judged.
    pub lengths: usize,
    /// Of them, |z| <= 1.
    pub within_1_std: usize,
    /// Of them, |z| <= 2.
    pub within_2_std: usize,
    /// Mean z.
    pub mean_z: Option<f64>,
    /// RMS z.
    pub rms_z: Option<f64>,
    /// Median |error|, mm.
    pub median_abs_error_mm: Option<f64>,
    /// Median std, mm.
    pub median_std_mm: Option<f64>,
    /// Mean RMS spread over the targets, mm.
    pub spread_rms_mean_mm: f64,
}

/// Another machine's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgainstJson {
    /// Its name.
    pub machine: String,
    /// Its file.
    pub machine_file: String,
    /// Per target.
    pub targets: Vec<TargetJson>,
    /// Per length.
    pub lengths: Vec<LengthJson>,
    /// In few numbers.
    pub summary: SummaryJson,
}

/// `armcal validate --json`; see the module documentation for the keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidateReport {
    /// The judged machine's name.
    pub machine: String,
    /// Its file.
    pub machine_file: String,
    /// Joint count.
    pub dof: usize,
    /// The result file, if any.
    pub result: Option<String>,
    /// The artefacts file.
    pub artefacts: String,
    /// The data.
    pub data: DataJson,
    /// What the predicted uncertainties are made of.
    pub uncertainty: UncertaintyJson,
    /// Per target.
    pub targets: Vec<TargetJson>,
    /// Per length.
    pub lengths: Vec<LengthJson>,
    /// Lengths left out.
    pub skipped_lengths: Vec<SkippedJson>,
    /// In few numbers.
    pub summary: SummaryJson,
    /// Another machine's figures.
    pub against: Option<AgainstJson>,
    /// What a reader must know.
    pub notes: Vec<String>,
}

/// A judged machine and its file.
pub struct Judged<'a> {
    /// The machine's name.
    pub name: &'a str,
    /// Its file.
    pub file: &'a Path,
    /// What [`armcal::identify::validate::validate`] found.
    pub validation: &'a Validation,
}

/// What a report is made from.
pub struct ReportInputs<'a> {
    /// The judged machine.
    pub judged: Judged<'a>,
    /// Its joint count.
    pub dof: usize,
    /// The result file and what it gave, if any.
    pub result: Option<(&'a Path, &'a Training)>,
    /// The artefacts file.
    pub artefacts: &'a ArtefactsFile,
    /// The data files.
    pub files: Vec<String>,
    /// Rows over all files.
    pub rows: usize,
    /// Another machine, if any.
    pub against: Option<Judged<'a>>,
}

fn path_text(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

fn target_json(t: &TargetValidation, a: &ArtefactsFile) -> TargetJson {
    let tg = &a.artefacts.targets[t.target];
    TargetJson {
        name: tg.name.clone(),
        kind: kind_word(&tg.kind).into(),
        rows: t.rows,
        centre_mm: t.centre_mm,
        centre_std_mm: t.centre_std_mm(),
        centre_std_params_mm: t.centre_std_params_mm,
        centre_std_scatter_mm: t.centre_std_scatter_mm,
        centre_systematic_mm: t.systematic_mm,
        position_mm: tg.position_mm,
        centre_error_mm: t.position_error.map(|(e, _)| e),
        centre_z: t.position_error.map(|(_, z)| z),
        row_scatter_mm: t.row_scatter_mm,
        row_scatter_from: match t.scatter_source {
            ScatterSource::NoiseModel => "noise_model",
            ScatterSource::TrainingResiduals => "training_residuals",
            ScatterSource::OwnSpread => "own_spread",
        }
        .into(),
        spread_rms_mm: t.spread_rms_mm,
        spread_max_mm: t.spread_max_mm,
        spread_rms_std_mm: t.spread_rms_pred_mm,
        spread_rms_z: t.spread_rms_z,
        spread_max_std_mm: t.spread_max_pred_mm,
        spread_max_z: t.spread_max_z,
    }
}

fn names(a: &ArtefactsFile, between: [usize; 2]) -> [String; 2] {
    between.map(|t| {
        a.artefacts
            .targets
            .get(t)
            .map_or(String::new(), |x| x.name.clone())
    })
}

fn length_json(l: &LengthValidation, a: &ArtefactsFile) -> LengthJson {
    LengthJson {
        between: names(a, l.between),
        line: a.length_lines.get(l.length).copied().unwrap_or(0),
        length_mm: l.length_mm,
        length_std_mm: l.std_artefact_mm,
        measured_mm: l.measured_mm,
        error_mm: l.error_mm,
        std_mm: l.std_mm,
        std_params_mm: l.std_params_mm,
        std_scatter_mm: l.std_scatter_mm,
        std_systematic_mm: l.std_systematic_mm,
        z: l.z,
    }
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

fn summary(v: &Validation) -> SummaryJson {
    let z: Vec<f64> = v.lengths.iter().filter_map(|l| l.z).collect();
    let nz = z.len() as f64;
    SummaryJson {
        lengths: v.lengths.len(),
        within_1_std: z.iter().filter(|z| z.abs() <= 1.0).count(),
        within_2_std: z.iter().filter(|z| z.abs() <= 2.0).count(),
        mean_z: (!z.is_empty()).then(|| z.iter().sum::<f64>() / nz),
        rms_z: (!z.is_empty()).then(|| (z.iter().map(|v| v * v).sum::<f64>() / nz).sqrt()),
        median_abs_error_mm: median(v.lengths.iter().map(|l| l.error_mm.abs()).collect()),
        median_std_mm: median(v.lengths.iter().map(|l| l.std_mm).collect()),
        spread_rms_mean_mm: if v.targets.is_empty() {
            0.0
        } else {
            v.targets.iter().map(|t| t.spread_rms_mm).sum::<f64>() / v.targets.len() as f64
        },
    }
}

/// The note on what the uncertainty is made of.
fn uncertainty_json(v: &Validation, result: Option<(&Path, &Training)>) -> UncertaintyJson {
    let Some((path, tr)) = result else {
        return UncertaintyJson {
            basis: "own_scatter".into(),
            covariance_params: 0,
            covariance_scale: 1.0,
            row_scatter_scale: 1.0,
            misfit_beyond_noise: 0.0,
            noise: None,
            note: "no --result: the standard uncertainties are the data's own scatter only \
                   (each target's rows about their centre, s^2/n per axis); what the \
                   identification's parameters carry over to this position and any misfit \
                   beyond noise are not known, so they are lower bounds, and no spread is \
                   predicted"
                .into(),
        };
    };
    let mut note = format!(
        "from {}: (a) the covariance of {} machine parameters through the forward \
         kinematics' parameter Jacobian at these rows{}; (b) ",
        crate::error::escape_path(path),
        v.covariance_params,
        if v.covariance_params == 0 {
            " (the result holds no covariance: left out)"
        } else {
            ""
        }
    );
    match tr.noise {
        Some(_) => note.push_str(&format!(
            "the rows' scatter from the result's noise model at each posture times {:.3} \
             (chi2/dof, at least 1), and a systematic displacement per centre of {:.3} times \
             the noise's variance (the misfit beyond noise)",
            v.inflation, v.excess
        )),
        None => note.push_str(
            "the rows' scatter from the training's residuals per row of their kind; the \
             result states no noise model (unweighted, or the noise estimated from the \
             residuals, which is the misfit itself), so how much of that misfit is noise and \
             how much a misfit of the geometry cannot be told: it is taken as a possible \
             systematic displacement of each centre too, of its size per axis (the cautious \
             side; identify with a stated noise model to separate them)",
        ),
    }
    UncertaintyJson {
        basis: "result".into(),
        covariance_params: v.covariance_params,
        covariance_scale: v.covariance_scale,
        row_scatter_scale: v.inflation,
        misfit_beyond_noise: v.excess,
        noise: tr.noise.map(|n| NoiseJson {
            nest_mm: n.nest_mm,
            sphere_mm: n.sphere_mm,
            encoder_arcsec: n.encoder_arcsec,
            chi2_per_dof: n.chi2_per_dof,
        }),
        note,
    }
}

impl ValidateReport {
    /// The report of a validation.
    pub fn new(i: ReportInputs<'_>) -> ValidateReport {
        let a = i.artefacts;
        let v = i.judged.validation;
        let mut notes = Vec::new();
        if i.result.is_none() {
            notes.push(
                "no --result: the figures and the data's own scatter only; the parameters' \
                 part and the training's misfit of the uncertainty are unknown"
                    .to_string(),
            );
        }
        if v.point_rows > 0 {
            notes.push(format!(
                "{} point row(s) left out: validate judges nests, spheres and the lengths \
                 between them",
                v.point_rows
            ));
        }
        let skipped: Vec<SkippedJson> = v
            .skipped_lengths
            .iter()
            .filter_map(|li| a.artefacts.lengths.get(*li).map(|l| (li, l)))
            .map(|(li, l)| SkippedJson {
                between: names(a, l.between),
                line: a.length_lines.get(*li).copied().unwrap_or(0),
            })
            .collect();
        for s in &skipped {
            notes.push(format!(
                "the length {} - {} (line {}) is left out: a target without rows",
                s.between[0], s.between[1], s.line
            ));
        }
        ValidateReport {
            machine: i.judged.name.into(),
            machine_file: path_text(i.judged.file),
            dof: i.dof,
            result: i.result.map(|(p, _)| path_text(p)),
            artefacts: path_text(&a.path),
            data: DataJson {
                files: i.files,
                rows: i.rows,
                judged_rows: v.targets.iter().map(|t| t.rows).sum(),
                point_rows: v.point_rows,
            },
            uncertainty: uncertainty_json(v, i.result),
            targets: v.targets.iter().map(|t| target_json(t, a)).collect(),
            lengths: v.lengths.iter().map(|l| length_json(l, a)).collect(),
            skipped_lengths: skipped,
            summary: summary(v),
            against: i.against.map(|j| AgainstJson {
                machine: j.name.into(),
                machine_file: path_text(j.file),
                targets: j
                    .validation
                    .targets
                    .iter()
                    .map(|t| target_json(t, a))
                    .collect(),
                lengths: j
                    .validation
                    .lengths
                    .iter()
                    .map(|l| length_json(l, a))
                    .collect(),
                summary: summary(j.validation),
            }),
            notes,
        }
    }

    /// Check that every number is finite (JSON would write NaN and infinities as `null`).
    ///
    /// # Errors
    /// [`FormatError::NotFinite`] (at `path`) naming the first value that is not.
    pub fn ensure_finite(&self, path: &Path) -> Result<(), FormatError> {
        let check = |what: &str, v: Vec<f64>| ensure_finite(path, what, v);
        let targets = |who: &str, ts: &[TargetJson]| -> Result<(), FormatError> {
            for t in ts {
                let mut v: Vec<f64> = t.centre_mm.to_vec();
                v.extend(t.centre_std_mm);
                v.extend(t.centre_std_params_mm);
                v.extend(t.centre_std_scatter_mm);
                v.push(t.centre_systematic_mm);
                v.extend(t.position_mm.into_iter().flatten());
                v.extend(t.centre_error_mm.into_iter().flatten());
                v.extend(t.centre_z.into_iter().flatten().flatten());
                v.extend([t.row_scatter_mm, t.spread_rms_mm, t.spread_max_mm]);
                v.extend(
                    [
                        t.spread_rms_std_mm,
                        t.spread_rms_z,
                        t.spread_max_std_mm,
                        t.spread_max_z,
                    ]
                    .into_iter()
                    .flatten(),
                );
                check(&format!("{who}the figures of target {}", t.name), v)?;
            }
            Ok(())
        };
        let lengths = |who: &str, ls: &[LengthJson]| -> Result<(), FormatError> {
            for l in ls {
                let mut v = vec![
                    l.length_mm,
                    l.length_std_mm,
                    l.measured_mm,
                    l.error_mm,
                    l.std_mm,
                    l.std_params_mm,
                    l.std_scatter_mm,
                    l.std_systematic_mm,
                ];
                v.extend(l.z);
                check(
                    &format!("{who}the length {} - {}", l.between[0], l.between[1]),
                    v,
                )?;
            }
            Ok(())
        };
        let summ = |who: &str, s: &SummaryJson| {
            let mut v = vec![s.spread_rms_mean_mm];
            v.extend(
                [s.mean_z, s.rms_z, s.median_abs_error_mm, s.median_std_mm]
                    .into_iter()
                    .flatten(),
            );
            check(&format!("{who}summary"), v)
        };
        targets("", &self.targets)?;
        lengths("", &self.lengths)?;
        summ("", &self.summary)?;
        let u = &self.uncertainty;
        let mut v = vec![
            u.covariance_scale,
            u.row_scatter_scale,
            u.misfit_beyond_noise,
        ];
        if let Some(n) = &u.noise {
            v.extend([n.nest_mm, n.sphere_mm, n.encoder_arcsec, n.chi2_per_dof]);
        }
        check("uncertainty", v)?;
        if let Some(a) = &self.against {
            let who = format!("against {}: ", a.machine);
            targets(&who, &a.targets)?;
            lengths(&who, &a.lengths)?;
            summ(&who, &a.summary)?;
        }
        Ok(())
    }

    /// The report as pretty JSON for `path` (used only in messages), once every number in it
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
}

/// Read a validation report (`path` only in messages).
///
/// # Errors
/// [`FormatError`] naming the line and column where the JSON is not such a report.
pub fn parse_validate_report(path: &Path, text: &str) -> Result<ValidateReport, FormatError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    serde_json::from_str(text).map_err(|e| {
        FormatError::invalid(
            Location::file(path)
                .at_line(e.line())
                .at_column(e.column().to_string()),
            format!("not a validation report: {e}"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::artefacts::parse_artefacts;
    use armcal::identify::validate::{validate, Basis};
    use armcal::identify::{ObsKind, Observation};
    use armcal::machine::{Link, Machine, Pose, Probe};

    /// A planar 6-axis toy whose every row sees the same centre.
    fn machine() -> Machine {
        let links = [
            Link::from_deg(0.0, 100.0, 0.0, 0.0, -90.0, 0.0, -180.0, 180.0),
            Link::from_deg(0.0, 0.0, 300.0, 0.0, 0.0, 0.0, -180.0, 180.0),
            Link::from_deg(0.0, 0.0, 300.0, 0.0, 0.0, 0.0, -180.0, 180.0),
            Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, 0.0, -180.0, 180.0),
            Link::from_deg(0.0, 100.0, 0.0, 0.0, 90.0, 0.0, -180.0, 180.0),
            Link::from_deg(0.0, 50.0, 0.0, 0.0, 0.0, 0.0, -180.0, 180.0),
        ];
        let probe = Probe {
            tip_mm: [0.0, 0.0, 50.0],
            ball_diameter_mm: 6.0,
        };
        Machine::new("toy", Pose::IDENTITY, links, probe).expect("valid")
    }

    #[test]
    fn keys_round_trip_and_finiteness() {
        let art = parse_artefacts(
            Path::new("a.toml"),
            "[[nest]]\nname = \"h0\"\n\n[[nest]]\nname = \"h1\"\n\n[[nest]]\nname = \"h2\"\n\n\
             [[length]]\nbetween = [\"h0\", \"h1\"]\nlength_mm = 50.0\nstd_mm = 0.01\n\n\
             [[length]]\nbetween = [\"h0\", \"h2\"]\nlength_mm = 60.0\nstd_mm = 0.01\n",
        )
        .expect("artefacts");
        let rows = |t: usize, q0: f64| {
            (0..5).map(move |k| Observation {
                kind: ObsKind::Nest { target: t },
                joints_rad: vec![q0 + 0.01 * k as f64, 0.3, -0.2, 0.1, 0.2, 0.1 * k as f64],
            })
        };
        let data: Vec<Observation> = rows(0, 0.0).chain(rows(1, 0.2)).collect();
        let m = machine();
        let v = validate(&m, &art.artefacts, &data, &Basis::OwnScatter).expect("validated");
        let rep = ValidateReport::new(ReportInputs {
            judged: Judged {
                name: m.name(),
                file: Path::new("m.toml"),
                validation: &v,
            },
            dof: 6,
            result: None,
            artefacts: &art,
            files: vec!["d.csv".into()],
            rows: data.len(),
            against: Some(Judged {
                name: "other",
                file: Path::new("n.toml"),
                validation: &v,
            }),
        });
        let p = Path::new("out.json");
        let text = String::from_utf8(rep.to_json(p).expect("finite")).expect("utf-8");
        assert_eq!(parse_validate_report(p, &text).expect("reads"), rep);
        let j: serde_json::Value = serde_json::from_str(&text).expect("json");
        for key in [
            "targets",
            "lengths",
            "summary",
            "against",
            "uncertainty",
            "notes",
        ] {
            assert!(j.get(key).is_some(), "{key}");
        }
        for key in [
            "name",
            "rows",
            "spread_rms_mm",
            "spread_max_mm",
            "spread_rms_std_mm",
        ] {
            assert!(j["targets"][0].get(key).is_some(), "{key}");
        }
        for key in [
            "between",
            "length_mm",
            "measured_mm",
            "error_mm",
            "std_mm",
            "z",
        ] {
            assert!(j["lengths"][0].get(key).is_some(), "{key}");
        }
        assert_eq!(j["lengths"][0]["between"][1], "h1");
        assert_eq!(j["lengths"][0]["line"], 10);
        assert_eq!(j["skipped_lengths"][0]["between"][1], "h2");
        assert!(j["targets"][0]["spread_rms_std_mm"].is_null());
        assert_eq!(j["uncertainty"]["basis"], "own_scatter");
        assert!(rep.notes.iter().any(|n| n.contains("no --result")));
        assert!(rep.notes.iter().any(|n| n.contains("left out")));
        let mut bad = rep.clone();
        bad.lengths[0].std_mm = f64::NAN;
        let e = bad.to_json(p).unwrap_err();
        assert!(matches!(e, FormatError::NotFinite { .. }));
        assert!(e.to_string().contains("the length h0 - h1"), "{e}");
    }

    /// What a result gives validate: the machine block, the stated noise or none, whether
    /// the covariance carries the residuals' scale.
    #[test]
    fn training_of_a_result() {
        use crate::ident_result::{KindNoiseJson, NoiseEstimateJson};
        let p = Path::new("r.json");
        let mut r = crate::ident_result::tests::sample();
        // estimated noise (or a result before noise_estimate, unweighted): no noise model, the
        // covariance as it is, the nest rows' RMS
        r.residuals_by_kind[0].rms_mm = 0.3;
        let t = training_of(&r, p, 6).expect("training");
        assert!(t.noise.is_none() && t.covariance_scaled);
        assert_eq!(t.covariance.as_ref().map(|c| c.params().len()), Some(1));
        assert_eq!(t.nest_rms_mm, Some(0.3));
        assert_eq!((t.dof, t.free), (7, 2));
        // a stated noise model the identification did not scale: scaled here by chi2/dof
        let estimate = |given: bool, scale: f64| NoiseEstimateJson {
            given,
            kinds: vec![KindNoiseJson {
                kind: "nest".into(),
                components: 9,
                sigma_mm: Some(0.02),
                redundancy: 7.0,
                chi2_per_dof: Some(1.5),
            }],
            encoder_arcsec: 2.0,
            chi2_per_dof: Some(1.5),
            covariance_scale: scale,
            rounds: 1,
            prior_scale: 1.0,
        };
        r.noise_estimate = Some(estimate(true, 1.0));
        let t = training_of(&r, p, 6).expect("training");
        let n = t.noise.expect("stated");
        assert_eq!(
            (n.nest_mm, n.sphere_mm, n.encoder_arcsec),
            (0.02, 0.02, 2.0)
        );
        assert_eq!(n.chi2_per_dof, 1.5);
        assert!(!t.covariance_scaled);
        r.noise_estimate = Some(estimate(true, 3.0));
        assert!(training_of(&r, p, 6).expect("training").covariance_scaled);
        r.noise_estimate = Some(estimate(false, 1.0));
        let t = training_of(&r, p, 6).expect("training");
        assert!(t.noise.is_none() && t.covariance_scaled);
        // another machine's joint count
        assert!(training_of(&r, p, 7).is_err());
    }
}
