//! `armcal export urdf` (a machine back into the URDF it was imported from) and `armcal
//! export dh` (its parameters per link).

use super::{name, shown};
use crate::args::{DhFormat, ExportDhArgs, ExportUrdfArgs};
use crate::report::{f, TextTable};
use crate::term::Term;
use armcal_io::dh_table::{dh_csv, dh_json};
use armcal_io::machine_toml::read_machine;
use armcal_io::output::Outputs;
use armcal_io::urdf_export::{changes_csv, changes_xacro, export_urdf_files, OriginRole};

pub fn urdf(a: ExportUrdfArgs, term: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--machine", &a.machine);
    outs.input("--urdf", &a.urdf);
    let slot = outs.output("--output", &a.output)?;
    let table = outs.optional("--table", a.table.as_deref())?;
    let e = export_urdf_files(&a.machine, &a.urdf, &a.base, &a.tip)?;
    outs.set(slot, e.text.clone().into_bytes());
    if let Some(t) = table {
        outs.set(t, changes_csv(&e.changes));
    }
    outs.commit()?;
    term.line(format!(
        "armcal export urdf: robot `{}`, chain `{}` -> `{}`: {} joint origin{} rewritten -> {}",
        name(&e.robot_name),
        name(&a.base),
        name(&a.tip),
        e.changes.len(),
        if e.changes.len() == 1 { "" } else { "s" },
        shown(&a.output)
    ));
    term.line(format!(
        "read back: its forward kinematics equal the machine's to {:.1e} mm over {} random poses; \
         everything else is the original file byte for byte",
        e.check_mm, e.check_poses
    ));
    if e.changes.is_empty() {
        term.line("nothing changed: the machine is the URDF's own");
        return Ok(());
    }
    let mut t = TextTable::new(&["joint", "role", "line", "moved_mm", "turned_deg"]);
    for c in &e.changes {
        let role = match c.role {
            OriginRole::Link(k) => format!("link {k}"),
            OriginRole::Tool => "tool".into(),
            OriginRole::Mount => "mount".into(),
        };
        t.row(vec![
            name(&c.joint),
            role,
            c.line.to_string(),
            f(c.moved_mm, 4),
            f(c.turned_deg, 4),
        ]);
    }
    term.text(&t.render());
    term.line("the new origins, to paste into a xacro (full precision; xyz m, rpy rad):");
    term.text(&changes_xacro(&e.changes));
    if let Some(p) = &a.table {
        term.line(format!("change table: {}", shown(p)));
    }
    Ok(())
}

pub fn dh(a: ExportDhArgs, term: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--machine", &a.machine);
    let slot = outs.output("--output", &a.output)?;
    let m = read_machine(&a.machine)?;
    let bytes = match a.format {
        DhFormat::Csv => dh_csv(&m),
        DhFormat::Json => dh_json(&m).into_bytes(),
    };
    outs.set(slot, bytes);
    outs.commit()?;
    term.line(format!(
        "armcal export dh: machine `{}`, {} links -> {} ({}; full precision{})",
        name(m.name()),
        m.dof(),
        shown(&a.output),
        match a.format {
            DhFormat::Csv => "csv",
            DhFormat::Json => "json",
        },
        match a.format {
            DhFormat::Csv => "; the base pose and the probe: --format json",
            DhFormat::Json => "",
        }
    ));
    Ok(())
}
