//! `armcal report`: the self-contained HTML report of an identification and the standards'
//! figures, and a plain-text summary on the terminal.

use super::{name, shown};
use crate::args::ReportArgs;
use crate::term::Term;
use armcal_io::design_summary::read_design_summary;
use armcal_io::error::{FormatError, Location};
use armcal_io::ident_result::read_ident_result;
use armcal_io::machine_toml::parse_machine;
use armcal_io::output::{refuse_repeated_inputs, Outputs};
use armcal_io::poses::{angles_of, check_joint_ranges};
use armcal_io::report_html::{render_report, utc_date_time, Coverage, ReportMeta, TestDoc};
use armcal_io::table::Table;

pub fn run(a: ReportArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--result", &a.result);
    for p in &a.test {
        outs.input("--test", p);
    }
    for p in &a.data {
        outs.input("--data", p);
    }
    if let Some(p) = &a.design {
        outs.input("--design", p);
    }
    // a file given twice would be shown (and its rows counted) twice
    let tests: Vec<(&str, &std::path::Path)> =
        a.test.iter().map(|p| ("--test", p.as_path())).collect();
    refuse_repeated_inputs(&tests, "its figures would be shown twice")?;
    let data: Vec<(&str, &std::path::Path)> =
        a.data.iter().map(|p| ("--data", p.as_path())).collect();
    refuse_repeated_inputs(&data, "its rows would count twice")?;
    let slot = outs.output("--output", &a.output)?;
    let r = read_ident_result(&a.result)?;
    if let Some(why) = armcal_io::report_html::implausible_in_result(&r) {
        return Err(FormatError::invalid(Location::file(&a.result), why).into());
    }
    let unix_s = |t: std::time::SystemTime| {
        t.duration_since(std::time::UNIX_EPOCH)
            .ok()
            .and_then(|d| i64::try_from(d.as_secs()).ok())
    };
    let mut meta = ReportMeta {
        written_utc: unix_s(std::time::SystemTime::now())
            .map_or_else(|| "(unknown time)".to_string(), utc_date_time),
        result_modified_utc: std::fs::metadata(&a.result)
            .and_then(|m| m.modified())
            .ok()
            .and_then(unix_s)
            .map(utc_date_time),
        inputs: vec![(
            "--result".into(),
            shown(&a.result),
            format!(
                "identification of `{}` from {} rows ({})",
                name(&r.machine),
                r.data.rows,
                r.data
                    .by_kind
                    .iter()
                    .map(|(k, n)| format!("{n} {k}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )],
    };
    let design = match &a.design {
        None => None,
        Some(p) => {
            let d = read_design_summary(p)?;
            if d.machine != r.machine {
                return Err(FormatError::invalid(
                    Location::file(p),
                    format!(
                        "the design is of machine `{}`, the result of `{}`: not the design the \
                         data came from",
                        name(&d.machine),
                        name(&r.machine)
                    ),
                )
                .into());
            }
            meta.inputs.push((
                "--design".into(),
                shown(p),
                format!(
                    "a design of {} postures for the task `{}`",
                    d.postures,
                    match d.task_length_mm {
                        Some(l) => format!("length:{l}"),
                        None => "point".into(),
                    }
                ),
            ));
            Some(d)
        }
    };
    let coverage = if a.data.is_empty() {
        None
    } else {
        // the joint ranges of the identified machine the result carries
        let m = parse_machine(&a.result, &r.corrected_machine)?;
        let mut joints: Vec<((f64, f64), Vec<f64>)> = m
            .links()
            .iter()
            .map(|l| (l.range_deg(), Vec::new()))
            .collect();
        for p in &a.data {
            let table = Table::read(p)?;
            meta.inputs.push((
                "--data".into(),
                shown(p),
                format!("{} rows", table.records().len()),
            ));
            // the joint-angle rule: beyond one turn refused, beyond the range a warning
            let rows = angles_of(&table, m.dof())?;
            let notes =
                check_joint_ranges(p, &m, rows.iter().map(|(q, line)| (q.as_slice(), *line)))?;
            super::ident_input::range_warnings(t, &notes);
            for (q, _) in rows {
                for (j, v) in joints.iter_mut().zip(q) {
                    j.1.push(v);
                }
            }
        }
        Some(Coverage {
            files: a.data.iter().map(|p| shown(p)).collect(),
            joints,
        })
    };
    let mut tests = Vec::new();
    for p in &a.test {
        let text = std::fs::read_to_string(p).map_err(|e| FormatError::io(p, e))?;
        // a byte-order mark is accepted, as in --result
        let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
        let json: serde_json::Value = serde_json::from_str(text).map_err(|e| {
            FormatError::invalid(Location::file(p).at_line(e.line()), e.to_string())
        })?;
        if json.get("suite").and_then(|s| s.as_str()).is_none() {
            return Err(FormatError::invalid(
                Location::file(p),
                "not a figures file of `armcal test --json` (no `suite` key)",
            )
            .into());
        }
        armcal_io::report_html::check_test_json(&json)
            .map_err(|why| FormatError::invalid(Location::file(p), why))?;
        let figures = armcal::standards::FIGURE_NAMES
            .iter()
            .filter(|k| json[**k].is_number())
            .count();
        meta.inputs.push((
            "--test".into(),
            shown(p),
            format!(
                "{} figures of {} with machine `{}`",
                figures,
                name(json["suite"].as_str().unwrap_or("")),
                name(json["machine"].as_str().unwrap_or(""))
            ),
        ));
        tests.push(TestDoc {
            label: p
                .file_name()
                .map_or_else(|| shown(p), |f| f.to_string_lossy().into_owned()),
            json,
        });
    }
    let label = a
        .result
        .file_name()
        .map_or_else(|| shown(&a.result), |f| f.to_string_lossy().into_owned());
    let html = render_report(
        &r,
        &label,
        &tests,
        coverage.as_ref(),
        design.as_ref(),
        &meta,
    )
    .map_err(anyhow::Error::msg)?;
    outs.set(slot, html.into_bytes());
    outs.commit()?;

    let held = r.params.iter().filter(|p| p.held).count();
    t.line(format!(
        "armcal report: `{}`, {} rows, {} parameters ({} held), residual RMS {:.4e} mm",
        name(&r.machine),
        r.data.rows,
        r.params.len(),
        held,
        r.residual_rms_mm
    ));
    for d in &tests {
        let figs: Vec<String> = armcal::standards::FIGURE_NAMES
            .iter()
            .filter_map(|k| d.json[*k].as_f64().map(|v| format!("{k} {v:+.4}")))
            .collect();
        t.line(format!("  {}: {}", name(&d.label), figs.join(", ")));
    }
    t.line(format!("report -> {}", shown(&a.output)));
    Ok(())
}
