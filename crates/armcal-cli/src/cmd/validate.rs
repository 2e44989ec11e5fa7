//! `armcal validate`: an identified machine judged on data it did not see (held-out nests,
//! spheres and the calibrated lengths between them), with the predicted standard uncertainty
//! of every figure (`armcal::identify::validate`), optionally beside another machine.

use super::{ident_input, name, shown};
use crate::args::{UsageError, ValidateArgs};
use crate::report::{f, TextTable};
use crate::term::Term;
use armcal::identify::validate::{validate, Basis};
use armcal::identify::IdentifyError;
use armcal_io::artefacts::read_artefacts;
use armcal_io::ident_result::read_ident_result;
use armcal_io::machine_toml::read_machine;
use armcal_io::output::Outputs;
use armcal_io::validate_report::{
    training_of, Judged, LengthJson, ReportInputs, SummaryJson, TargetJson, ValidateReport,
};

pub fn run(a: ValidateArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--machine", &a.machine);
    if let Some(r) = &a.result {
        outs.input("--result", r);
    }
    outs.input("--artefacts", &a.artefacts);
    if let Some(n) = &a.against {
        outs.input("--against", n);
    }
    ident_input::declare(&mut outs, &a.input);
    let slot = outs.optional("--json", a.json.as_deref())?;

    let machine = read_machine(&a.machine)?;
    let against = match &a.against {
        Some(p) => {
            let m = read_machine(p)?;
            if m.dof() != machine.dof() {
                return Err(UsageError(format!(
                    "--against {} has {} joints, --machine {} has {}: the same rows cannot \
                     be judged by both",
                    shown(p),
                    m.dof(),
                    shown(&a.machine),
                    machine.dof()
                ))
                .into());
            }
            Some(m)
        }
        None => None,
    };
    let training = match &a.result {
        Some(p) => {
            let r = read_ident_result(p)?;
            Some(training_of(&r, p, machine.dof())?)
        }
        None => None,
    };
    let art = read_artefacts(&a.artefacts)?;
    let data = ident_input::load(&a.input, &machine, &art, t)?;
    let files: Vec<String> = data
        .files
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let context = |m: &armcal::machine::Machine| {
        let list = data
            .files
            .iter()
            .map(|p| shown(p))
            .collect::<Vec<_>>()
            .join(", ");
        let who = name(m.name());
        let art = shown(&a.artefacts);
        move |e: IdentifyError| {
            anyhow::Error::new(e)
                .context(format!("cannot judge `{who}` on {list} (artefacts {art})"))
        }
    };
    let basis = match &training {
        Some(tr) => Basis::Training(tr.clone()),
        None => Basis::OwnScatter,
    };
    let v = validate(&machine, &art.artefacts, &data.observations, &basis)
        .map_err(context(&machine))?;
    let av = match &against {
        Some(m) => Some(
            validate(m, &art.artefacts, &data.observations, &Basis::OwnScatter)
                .map_err(context(m))?,
        ),
        None => None,
    };
    let report = ValidateReport::new(ReportInputs {
        judged: Judged {
            name: machine.name(),
            file: &a.machine,
            validation: &v,
        },
        dof: machine.dof(),
        result: a.result.as_deref().zip(training.as_ref()),
        artefacts: &art,
        files,
        rows: data.observations.len(),
        against: match (&against, &av, &a.against) {
            (Some(m), Some(v), Some(p)) => Some(Judged {
                name: m.name(),
                file: p,
                validation: v,
            }),
            _ => None,
        },
    });
    if let (Some(slot), Some(p)) = (slot, &a.json) {
        outs.set(slot, report.to_json(p)?);
    } else {
        // the figures are checked as a file's would be before they are shown
        report.ensure_finite(std::path::Path::new("the report"))?;
    }
    outs.commit()?;
    terminal(&a, &report, t);
    Ok(())
}

/// A z for the table (`-` where there is none).
fn z(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| f(v, 2))
}

/// A figure for the table (`-` where there is none).
fn mm(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| f(v, 4))
}

/// The largest of three, for a per-axis figure in one column.
fn max3(v: &[f64; 3]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(*x))
}

fn summary_line(s: &SummaryJson) -> String {
    let mut line = format!(
        "{} length{} judged",
        s.lengths,
        if s.lengths == 1 { "" } else { "s" }
    );
    if let Some(rz) = s.rms_z {
        line.push_str(&format!(
            ": |z| <= 1 in {}, |z| <= 2 in {}; RMS z {}",
            s.within_1_std,
            s.within_2_std,
            f(rz, 2)
        ));
    }
    if let (Some(e), Some(sd)) = (s.median_abs_error_mm, s.median_std_mm) {
        line.push_str(&format!(
            "; median |error| {} mm, median std {} mm",
            f(e, 4),
            f(sd, 4)
        ));
    }
    line.push_str(&format!(
        "; mean RMS spread {} mm",
        f(s.spread_rms_mean_mm, 4)
    ));
    line
}

fn terminal(a: &ValidateArgs, r: &ValidateReport, t: &mut Term) {
    t.line(format!(
        "armcal validate: machine `{}` ({} joints, {}) judged on {} rows ({} nest and sphere) \
         from {} file{}, artefacts {}",
        name(&r.machine),
        r.dof,
        shown(&a.machine),
        r.data.rows,
        r.data.judged_rows,
        r.data.files.len(),
        if r.data.files.len() == 1 { "" } else { "s" },
        shown(&a.artefacts)
    ));
    t.line(format!("uncertainty: {}", r.uncertainty.note));
    let ag = r.against.as_ref();
    if let Some(ag) = ag {
        t.line(format!(
            "against: `{}` ({}), judged by the data's own scatter (no covariance)",
            name(&ag.machine),
            name(&ag.machine_file)
        ));
    }
    // the targets
    let mut heads = vec![
        "target",
        "kind",
        "rows",
        "centre_mm",
        "centre_std_mm",
        "spread_rms_mm",
        "predicted_mm",
        "z",
        "spread_max_mm",
        "predicted_mm",
        "z",
    ];
    if ag.is_some() {
        heads.extend(["against_rms_mm", "against_max_mm"]);
    }
    let mut tt = TextTable::new(&heads);
    for x in &r.targets {
        let mut row = vec![
            name(&x.name),
            x.kind.clone(),
            x.rows.to_string(),
            crate::report::v3(&x.centre_mm, 3),
            f(max3(&x.centre_std_mm), 4),
            f(x.spread_rms_mm, 4),
            mm(x.spread_rms_std_mm),
            z(x.spread_rms_z),
            f(x.spread_max_mm, 4),
            mm(x.spread_max_std_mm),
            z(x.spread_max_z),
        ];
        if let Some(ag) = ag {
            match ag.targets.iter().find(|y: &&TargetJson| y.name == x.name) {
                Some(y) => row.extend([f(y.spread_rms_mm, 4), f(y.spread_max_mm, 4)]),
                None => row.extend(["-".to_string(), "-".into()]),
            }
        }
        tt.row(row);
    }
    t.line("targets (centre_std_mm: the largest per axis; predicted: what the uncertainty model expects):");
    t.text(&tt.render());
    // the lengths
    if r.lengths.is_empty() {
        t.line("no calibrated length between two targets with rows");
    } else {
        let mut heads = vec![
            "between",
            "length_mm",
            "measured_mm",
            "error_mm",
            "std_mm",
            "z",
            "params_mm",
            "scatter_mm",
            "systematic_mm",
        ];
        if ag.is_some() {
            heads.extend(["against_error_mm", "against_std_mm", "against_z"]);
        }
        let mut tt = TextTable::new(&heads);
        for l in &r.lengths {
            let mut row = vec![
                format!("{} - {}", name(&l.between[0]), name(&l.between[1])),
                f(l.length_mm, 4),
                f(l.measured_mm, 4),
                format!("{:+.4}", l.error_mm),
                f(l.std_mm, 4),
                z(l.z),
                f(l.std_params_mm, 4),
                f(l.std_scatter_mm, 4),
                f(l.std_systematic_mm, 4),
            ];
            if let Some(ag) = ag {
                match ag
                    .lengths
                    .iter()
                    .find(|y: &&LengthJson| y.between == l.between && y.line == l.line)
                {
                    Some(y) => row.extend([format!("{:+.4}", y.error_mm), f(y.std_mm, 4), z(y.z)]),
                    None => row.extend(["-".to_string(), "-".into(), "-".into()]),
                }
            }
            tt.row(row);
        }
        t.line("lengths (std_mm = the root sum of squares of params, scatter, systematic and the certificate's std):");
        t.text(&tt.render());
    }
    t.line(format!("summary: {}", summary_line(&r.summary)));
    if let Some(ag) = ag {
        t.line(format!(
            "against `{}`: {}",
            name(&ag.machine),
            summary_line(&ag.summary)
        ));
    }
    for n in &r.notes {
        t.line(format!("note: {n}"));
    }
    if let Some(p) = &a.json {
        t.line(format!("figures -> {}", shown(p)));
    }
}
