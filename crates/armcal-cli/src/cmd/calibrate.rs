//! `armcal calibrate`: the six perpendicularity errors from a measurement file.

use super::{name, shown};
use crate::args::{CalibrateArgs, Method};
use crate::report::{e, f, TextTable};
use crate::term::Term;
use armcal::calib::{check_plausible, model, paper, CalibError, Experiment};
use armcal::conventions::{rad_to_arcsec, rad_to_deg};
use armcal_io::calib_result::{result_to_json, CalibrationResult, PoseJson};
use armcal_io::machine_toml::{machine_to_toml, read_machine};
use armcal_io::measurements::read_measurements_for;
use armcal_io::output::Outputs;

pub fn run(a: CalibrateArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--machine", &a.machine);
    outs.input("--data", &a.data);
    if let Some(p) = &a.truth {
        outs.input("--truth", p);
    }
    let result_slot = outs.optional("--output", a.output.as_deref())?;
    let machine_slot = outs.optional("--write-machine", a.write_machine.as_deref())?;
    let noise = match (a.instrument_noise_mm, a.encoder_noise_arcsec) {
        (None, None) => None,
        (i, e) => Some(model::NoiseModel {
            instrument_mm: i.unwrap_or(0.0),
            encoder_arcsec: e.unwrap_or(0.0),
        }),
    };
    if noise.is_some() && a.method == Method::Paper {
        return Err(
            crate::args::UsageError("noise weights apply to --method model only".into()).into(),
        );
    }
    let nominal = read_machine(&a.machine)?;
    let truth = a.truth.as_ref().map(|t| read_machine(t)).transpose()?;
    let (data, range_notes) = read_measurements_for(&a.data, &nominal)?;
    super::ident_input::range_warnings(t, &range_notes);
    let from_data = |e: CalibError| {
        anyhow::Error::new(e).context(format!(
            "{}: cannot calibrate `{}` from these measurements",
            shown(&a.data),
            name(nominal.name())
        ))
    };
    let mut chi2 = None;
    let (method, da, std, cond, corr, pose, rms, warnings) = match a.method {
        Method::Model => {
            let r = model::estimate_weighted(&nominal, &data, noise.as_ref()).map_err(from_data)?;
            chi2 = r.chi2_per_dof;
            (
                "model",
                r.delta_alpha_rad,
                r.delta_alpha_std_rad.map(Some),
                Some(r.condition_number),
                Some(r.delta_alpha_correlation),
                r.base_in_instrument,
                r.residual_rms_mm,
                r.warnings,
            )
        }
        Method::Paper => {
            let r = paper::estimate(&nominal, &data).map_err(from_data)?;
            let (rms, pose) =
                model::residual_rms_with(&nominal, r.delta_alpha_rad, &data).map_err(from_data)?;
            // the paper's first-order formulas leave a residual of their own (0.4 mm on the
            // ROMER, over 1 mm on a 2.5 m arm), so its RMS says little about the data: whether
            // the data fit the arm at all is judged by the exact model's residual
            check_plausible(&r.delta_alpha_rad, None).map_err(from_data)?;
            if let Err(e @ CalibError::Implausible { .. }) = model::estimate(&nominal, &data) {
                return Err(from_data(e));
            }
            let mut w = vec![
                "the paper's formulas are first-order, tied to the ideal geometry, take dY in the \
                 instrument's own Y axis, and give no sign for da1, da3, da5; compare with \
                 --method model"
                    .to_string(),
            ];
            if rms > 0.05 {
                w.push(format!(
                    "these errors leave {rms:.3} mm RMS between the model and the measurements"
                ));
            }
            (
                "paper",
                r.delta_alpha_rad,
                [None; 6],
                None,
                None,
                pose,
                rms,
                w,
            )
        }
    };
    let corrected = nominal
        .with_dalpha_rad(&da)?
        .with_name(format!("{} (calibrated)", nominal.name()));
    let header = format!(
        "Corrected by `armcal calibrate --method {method}` from {}; dalpha_deg filled in.",
        shown(&a.data)
    );
    let toml = machine_to_toml(&corrected, &header);
    if let (Some(out), Some(slot)) = (&a.output, result_slot) {
        let r = CalibrationResult {
            method: method.into(),
            machine: nominal.name().into(),
            delta_alpha_rad: da,
            delta_alpha_std_rad: std,
            delta_alpha_deg: da.map(rad_to_deg),
            delta_alpha_arcsec: da.map(rad_to_arcsec),
            residual_rms_mm: rms,
            n_points: data.len(),
            condition_number: cond,
            delta_alpha_correlation: corr,
            base_in_instrument: PoseJson {
                translation_mm: pose.translation_mm,
                rotation_deg: pose.rotation_deg(),
            },
            warnings: warnings.clone(),
            chi2_per_dof: chi2,
            corrected_machine: toml.clone(),
        };
        outs.set(slot, result_to_json(out, &r)?);
    }
    outs.set_optional(machine_slot, || toml.into_bytes());
    // every file is written before the terminal hears of it
    outs.commit()?;

    // the table a person reads at a glance
    t.line(format!(
        "armcal calibrate: method `{method}`{}, {} points, machine `{}`",
        if method == "model" {
            " (exact nonlinear least squares)"
        } else {
            " (the paper's Eq. 4-6, as published)"
        },
        data.len(),
        name(nominal.name())
    ));
    let mut headers = vec!["error", "section", "rad", "deg", "arcsec", "std_arcsec"];
    if truth.is_some() {
        headers.extend(["truth_arcsec", "error_arcsec"]);
    }
    let mut tt = TextTable::new(&headers);
    for x in Experiment::ALL {
        let k = x.index();
        let mut row = vec![
            x.code().to_string(),
            x.section().to_string(),
            e(da[k], 4),
            f(rad_to_deg(da[k]), 5),
            f(rad_to_arcsec(da[k]), 2),
            std[k].map_or("-".into(), |s| f(rad_to_arcsec(s), 2)),
        ];
        if let Some(tr) = &truth {
            let tv = tr.dalpha_rad()[k];
            row.push(f(rad_to_arcsec(tv), 2));
            row.push(f(rad_to_arcsec(da[k] - tv), 2));
        }
        tt.row(row);
    }
    t.text(&tt.render());
    t.line(format!(
        "residual RMS {} mm per coordinate{}{}",
        f(rms, 5),
        cond.map_or(String::new(), |c| format!(", condition number {}", e(c, 2))),
        chi2.map_or(String::new(), |c| format!(
            ", weighted: chi2/dof {} (about 1 if the noise model fits)",
            f(c, 3)
        ))
    ));
    for w in &warnings {
        t.line(format!("warning: {w}"));
    }
    if let Some(out) = &a.output {
        t.line(format!("result -> {}", shown(out)));
    }
    if let Some(out) = &a.write_machine {
        t.line(format!("corrected machine -> {}", shown(out)));
    }
    Ok(())
}
