//! `armcal test` (ISO 10360-12 / ASME B89.4.22 figures from a test log) and
//! `armcal simulate-test` (such logs from a virtual arm).

use super::{name, shown};
use crate::args::{SimulateTestArgs, TestArgs, UsageError};
use crate::report::TextTable;
use crate::term::Term;
use armcal::standards::layout::layout;
use armcal::standards::simulate::{simulate_layout, TestSimOptions};
use armcal::standards::uncertainty::{Decision, COVERAGE_K, DECISION_RULE};
use armcal::standards::TestKind;
use armcal_io::artefacts::read_artefacts;
use armcal_io::machine_toml::read_machine;
use armcal_io::output::{ensure_finite, Outputs};
use armcal_io::test_log::{
    evaluate_log, figure_noise_summary, figure_uncertainties, figure_values, figures_to_json_u,
    limits_not_measured, read_spec, read_test_log, suite_rows, test_log_to_csv,
};

/// `armcal test`'s exit code when a figure fails its limit (ISO 14253-1: non-conformance
/// proven).
pub const EXIT_FAIL: u8 = 3;
/// `armcal test`'s exit code when no figure fails but one is not decidable within its
/// uncertainty, or the spec limits a figure the log has no data for.
pub const EXIT_UNDECIDED: u8 = 4;

/// What a figure is, for the table.
fn describe(figure: &str) -> &'static str {
    match figure {
        "p_size_mm" => "P_Size.Sph.1x25 (signed, worst position)",
        "p_form_mm" => "P_Form.Sph.1x25 (worst position)",
        "l_dia_mm" => "L_Dia.5x5 (largest centre distance)",
        "e_uni_mm" => "E_Uni (signed, largest magnitude)",
        "spat_max_mm" => "SPAT radial max deviation (ours; worst location)",
        "spat_2sigma_mm" => "SPAT radial 2 sigma (ours; worst location)",
        "spat_per_coordinate_mm" => "SPAT (max - min)/2 per axis (vendors'; worst)",
        "spat_2sigma_per_coordinate_mm" => "SPAT 2 sigma per axis (vendors'; worst)",
        "effective_diameter_mm" => "effective diameter deviation",
        "volumetric_max_mm" => "volumetric max |length error|",
        "volumetric_2sigma_mm" => "volumetric 2 sigma",
        _ => "",
    }
}

pub fn run(a: TestArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--machine", &a.machine);
    outs.input("--log", &a.log);
    outs.input("--artefacts", &a.artefacts);
    if let Some(s) = &a.spec {
        outs.input("--spec", s);
    }
    let slot = outs.optional("--json", a.json.as_deref())?;
    let m = read_machine(&a.machine)?;
    let art = read_artefacts(&a.artefacts)?;
    let spec = a.spec.as_deref().map(read_spec).transpose()?;
    let log = read_test_log(&a.log, &m, &art)?;
    super::ident_input::range_warnings(t, &log.range_notes);
    let suite = a.suite.suite();
    let used = suite_rows(&log, &a.log, suite)?;
    let f = evaluate_log(&m, &art, &log, &a.log, suite)?;
    let what = a.json.clone().unwrap_or_else(|| a.log.clone());
    ensure_finite(&what, "a test figure", figure_values(&f))?;
    let v = figures_to_json_u(
        &f,
        &art.artefacts,
        &art.diameter_std_mm,
        m.name(),
        suite.code(),
        spec.as_ref(),
    );
    let us = figure_uncertainties(&f, &art.artefacts, &art.diameter_std_mm, spec.as_ref());
    outs.set_optional(slot, || {
        let mut b = serde_json::to_vec_pretty(&v).unwrap_or_default();
        b.push(b'\n');
        b
    });
    outs.commit()?;

    t.line(format!(
        "armcal test {}: machine `{}`, log {} ({} rows used of {})",
        suite.code(),
        name(m.name()),
        shown(&a.log),
        used,
        log.rows.len()
    ));
    let mut tab = TextTable::new(&["figure", "value_mm", "U_mm", "limit_mm", "decision", "what"]);
    let (mut failed, mut undecided) = (0, 0);
    for (k, val) in f.headline() {
        let u = us.get(k).map_or(0.0, |u| u.u_mm);
        let (lim, res) = match spec
            .as_ref()
            .and_then(|s| s.limits.get(k).map(|l| (*l, s.decision(k, val, u))))
        {
            Some((l, Some(d))) => {
                match d {
                    Decision::Fail => failed += 1,
                    Decision::NotDecidable => undecided += 1,
                    Decision::Pass => {}
                }
                let word = if d == Decision::Fail {
                    "FAIL"
                } else {
                    d.word()
                };
                (format!("{l:.4}"), word.to_string())
            }
            _ => ("-".into(), "-".into()),
        };
        tab.row(vec![
            k.to_string(),
            format!("{val:+.4}"),
            format!("{:.4}", COVERAGE_K * u),
            lim,
            res,
            describe(k).into(),
        ]);
    }
    let unmeasured = spec
        .as_ref()
        .map(|s| limits_not_measured(&f, s, suite.code()))
        .unwrap_or_default();
    t.text(&tab.render());
    let skipped = log.rows.len() - used;
    if skipped > 0 {
        t.note(format!(
            "note: {skipped} rows of other tests than {}'s were not used",
            suite.code()
        ));
    }
    t.line(format!(
        "uncertainty U = {COVERAGE_K} u: {}",
        figure_noise_summary(&f, spec.as_ref())
    ));
    if spec.is_some() {
        t.line(format!("decision: {DECISION_RULE}"));
        for k in &unmeasured {
            t.line(format!(
                "NOT MEASURED: the spec limits `{k}` but the log has no {} rows",
                armcal::standards::figure_test(k).map_or("", |t| t.code())
            ));
        }
        let limited = f
            .headline()
            .iter()
            .filter(|(k, _)| spec.as_ref().is_some_and(|s| s.limits.contains_key(*k)))
            .count();
        if failed > 0 {
            t.line(format!(
                "{failed} figure(s) FAIL their limit (exit code {EXIT_FAIL})"
            ));
            t.set_verdict(EXIT_FAIL);
        } else if undecided > 0 || !unmeasured.is_empty() {
            t.line(format!(
                "no figure fails, but {undecided} not decidable within its uncertainty and {} \
                 limited but not measured (exit code {EXIT_UNDECIDED})",
                unmeasured.len()
            ));
            t.set_verdict(EXIT_UNDECIDED);
        } else if limited == 0 {
            t.line(format!(
                "the spec limits none of the figures this log measured (exit code \
                 {EXIT_UNDECIDED})"
            ));
            t.set_verdict(EXIT_UNDECIDED);
        } else {
            t.line(format!("all {limited} figure(s) with a limit pass"));
        }
    }
    if let Some(p) = &a.json {
        t.line(format!("figures -> {}", shown(p)));
    }
    Ok(())
}

pub fn simulate(a: SimulateTestArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--truth", &a.truth);
    outs.input("--artefacts", &a.artefacts);
    if let Some(m) = &a.machine {
        outs.input("--machine", m);
    }
    let slot = outs.output("--output", &a.output)?;
    let truth = read_machine(&a.truth)?;
    let art = read_artefacts(&a.artefacts)?;
    let sizer = a.machine.as_deref().map(read_machine).transpose()?;
    let suite = a.suite.suite();
    let opts = TestSimOptions {
        encoder_noise_arcsec: a.encoder_noise_arcsec,
        probing_noise_mm: a.probing_noise_mm,
        seed: a.seed,
    };
    if let (Some(s), Some(path)) = (&sizer, &a.machine) {
        if s.dof() != truth.dof() {
            return Err(UsageError(format!(
                "--machine {} has {} joints, --truth {} has {}",
                shown(path),
                s.dof(),
                shown(&a.truth),
                truth.dof()
            ))
            .into());
        }
    }
    let rows = layout(sizer.as_ref().unwrap_or(&truth), &art.artefacts, suite)
        .and_then(|lay| simulate_layout(&truth, &lay, &opts))
        .map_err(|e| {
            anyhow::Error::new(e).context(format!(
                "cannot simulate the {} tests with the virtual arm `{}` and {}",
                suite.code(),
                name(truth.name()),
                shown(&a.artefacts)
            ))
        })?;
    ensure_finite(
        &a.output,
        "a simulated encoder reading",
        rows.iter().flat_map(|r| r.joints_rad.iter().copied()),
    )?;
    let comment = format!(
        "armcal simulate-test {}: virtual arm `{}` (truth {}), artefacts {}\n\
         seed {}, encoder noise {} arcsec, probing noise {} mm",
        suite.code(),
        name(truth.name()),
        shown(&a.truth),
        shown(&a.artefacts),
        a.seed,
        a.encoder_noise_arcsec,
        a.probing_noise_mm
    );
    let bytes = test_log_to_csv(&a.output, &rows, &art.artefacts, &comment)?;
    outs.set(slot, bytes);
    outs.commit()?;
    let counts: Vec<String> = TestKind::ALL
        .iter()
        .filter_map(|k| {
            let n = rows.iter().filter(|r| r.test == *k).count();
            (n > 0).then(|| format!("{n} {}", k.code()))
        })
        .collect();
    t.line(format!(
        "armcal simulate-test {}: {} rows ({}) -> {}",
        suite.code(),
        rows.len(),
        counts.join(", "),
        shown(&a.output)
    ));
    Ok(())
}
