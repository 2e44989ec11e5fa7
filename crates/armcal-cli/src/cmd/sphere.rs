//! `armcal simulate-sphere` and `armcal verify`: the standard-sphere check of section 4.2.

use super::{name, shown};
use crate::args::{SphereArgs, VerifyArgs};
use crate::report::{f, TextTable};
use crate::term::Term;
use armcal::calib::verify::{
    simulate_sphere, verify as verify_sphere, SphereResult, SphereSimOptions,
};
use armcal_io::calib_result::read_result;
use armcal_io::machine_toml::read_machine;
use armcal_io::output::{ensure_finite, Outputs};
use armcal_io::poses::{poses_to_csv, read_poses, PoseFile};
use armcal_io::verify_report::{check_verify_report, verify_to_json, verify_values};
use std::path::Path;

pub fn simulate(a: SphereArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--truth", &a.truth);
    let slot = outs.output("--output", &a.output)?;
    let truth = read_machine(&a.truth)?;
    let opts = SphereSimOptions {
        centre_mm: a.centre_mm,
        diameter_mm: a.diameter_mm,
        n_points: a.points,
        encoder_noise_arcsec: a.encoder_noise_arcsec,
        posture_spread_deg: a.posture_spread_deg,
        seed: a.seed,
    };
    let q = simulate_sphere(&truth, &opts)?;
    let file = PoseFile {
        joints_deg: q
            .iter()
            .map(|v| v.iter().map(|x| x.to_degrees()).collect())
            .collect(),
        extra_headers: vec!["point".into()],
        extra_values: (1..=q.len()).map(|i| vec![i.to_string()]).collect(),
        lines: vec![],
    };
    ensure_finite(
        &a.output,
        "a simulated encoder reading",
        file.joints_deg.iter().flatten().copied(),
    )?;
    outs.set(slot, poses_to_csv(&file, &[], &[]));
    outs.commit()?;
    t.line(format!(
        "armcal simulate-sphere: {} points on a {} mm sphere at [{}, {}, {}] mm probed by `{}` \
         with a {} mm ball -> {}",
        q.len(),
        a.diameter_mm,
        a.centre_mm[0],
        a.centre_mm[1],
        a.centre_mm[2],
        name(truth.name()),
        truth.probe().ball_diameter_mm,
        shown(&a.output)
    ));
    Ok(())
}

fn row(name: &str, r: &SphereResult) -> Vec<String> {
    vec![
        name.into(),
        f(r.diameter_mm, 4),
        f(r.error_mm, 4),
        f(r.relative_error_pct, 3),
        r.form_mm.map_or("-".into(), |v| f(v, 4)),
        r.std_diameter_mm.map_or("-".into(), |v| f(v, 4)),
    ]
}

pub fn verify(a: VerifyArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--machine", &a.machine);
    if let Some(c) = &a.calibration {
        outs.input("--calibration", c);
    }
    outs.input("--points", &a.points);
    let (to_stdout, json_file) = super::json_target(a.json.as_deref());
    let slot = outs.optional("--json", json_file)?;
    let nominal = read_machine(&a.machine)?;
    let corrected = match &a.calibration {
        Some(p) => {
            let r = read_result(p)?;
            r.check_use(p, &nominal, a.force)?;
            Some((nominal.with_dalpha_rad(&r.delta_alpha_rad)?, r.method))
        }
        None => None,
    };
    let log = read_poses(&a.points, nominal.dof())?;
    let range_notes = log.check_ranges(&a.points, &nominal)?;
    super::ident_input::range_warnings(t, &range_notes);
    let q: Vec<Vec<f64>> = log
        .joints_deg
        .iter()
        .map(|v| v.iter().map(|x| x.to_radians()).collect())
        .collect();
    let rep = verify_sphere(
        &nominal,
        corrected.as_ref().map(|c| &c.0),
        &q,
        a.diameter_mm,
    )
    .map_err(|e| {
        anyhow::Error::new(e).context(format!("fitting the sphere of {}", shown(&a.points)))
    })?;
    check_verify_report(&rep, &a.points)?;
    ensure_finite(
        Path::new("standard output"),
        "a sphere diameter or centre",
        verify_values(&rep),
    )?;
    if to_stdout {
        let v = verify_to_json(&rep);
        t.line(serde_json::to_string(&v)?);
        return Ok(());
    }
    if let Some(slot) = slot {
        let mut bytes = serde_json::to_vec_pretty(&verify_to_json(&rep))?;
        bytes.push(b'\n');
        outs.set(slot, bytes);
    }
    // the file is written before the terminal hears of it
    outs.commit()?;
    t.line(format!(
        "armcal verify: {} points, standard sphere {} mm, machine `{}`",
        rep.n_points,
        a.diameter_mm,
        name(nominal.name())
    ));
    t.line(format!(
        "  the log holds probe-ball centres: the fitted sphere's diameter less the probe ball \
         ({} mm, from the machine file) is the artefact's",
        rep.ball_diameter_mm
    ));
    if rep.n_points == 4 {
        t.line("  4 points define a sphere exactly: no form error, no uncertainty");
    }
    let mut tt = TextTable::new(&[
        "model",
        "diameter_mm",
        "error_mm",
        "relative_error_%",
        "form_mm",
        "std_diameter_mm",
    ]);
    tt.row(row("nominal", &rep.nominal));
    if let (Some(c), Some((_, method))) = (&rep.corrected, &corrected) {
        tt.row(row(&format!("corrected ({method})"), c));
    }
    t.text(&tt.render());
    Ok(())
}
