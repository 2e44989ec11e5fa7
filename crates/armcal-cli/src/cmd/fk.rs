//! `armcal fk`: probe-ball centres of a pose file.

use super::{name, shown};
use crate::args::FkArgs;
use crate::report::{f, TextTable};
use crate::term::Term;
use armcal::kinematics::Chain;
use armcal::machine::Machine;
use armcal_io::error::{echo, FormatError, Location};
use armcal_io::output::{ensure_finite, Outputs, Slot};
use armcal_io::table::CsvOut;
use armcal_io::{machine_toml::read_machine, points::COLUMNS, poses};
use std::io::Write;
use std::path::Path;

/// Poses per block of the streaming path: large enough for the batch kernel, small enough
/// that memory does not grow with the file.
const BLOCK_POSES: usize = 4096;

pub fn run(a: FkArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--machine", &a.machine);
    outs.input("--angles", &a.angles);
    let slot = outs.optional("--output", a.output.as_deref())?;
    let m = read_machine(&a.machine)?;
    match (&a.output, slot) {
        (Some(out), Some(slot)) => stream_to_file(&a.angles, out, &m, outs, slot, t),
        _ => table_to_terminal(&a.angles, &m, t),
    }
}

/// `--output`: the pose file is read, computed and written a block at a time, so a log of
/// millions of poses takes memory for one block (issue 10). Any error stops the run before
/// the output gets its name, so nothing half-written is left.
fn stream_to_file(
    angles: &Path,
    out: &Path,
    m: &Machine,
    mut outs: Outputs,
    slot: Slot,
    t: &mut Term,
) -> anyhow::Result<()> {
    let chain = Chain::new(m);
    let dof = m.dof();
    let mut reader = poses::PoseReader::open(angles, dof)?;
    // an input that already has x_mm, y_mm, z_mm: the computed ones replace them
    let headers = reader.extra_headers();
    let keep: Vec<usize> = (0..headers.len())
        .filter(|i| !COLUMNS.contains(&headers[*i].as_str()))
        .collect();
    let replaced: Vec<&String> = headers
        .iter()
        .filter(|h| COLUMNS.contains(&h.as_str()))
        .collect();
    let kept: Vec<String> = keep.iter().map(|i| headers[*i].clone()).collect();
    let mut stream = outs.stream(slot)?;
    let io_err = |e: std::io::Error| FormatError::io(out, e);
    stream
        .write_all(&poses::pose_csv_header(&kept, dof, &COLUMNS).into_bytes())
        .map_err(io_err)?;
    let mut block: Vec<poses::PoseRow> = Vec::with_capacity(BLOCK_POSES);
    let mut q_rad: Vec<f64> = Vec::with_capacity(BLOCK_POSES * dof);
    let mut pts = vec![[0.0; 3]; BLOCK_POSES];
    let mut count = 0usize;
    let mut ranges = poses::JointRangeCheck::new(angles, m);
    loop {
        block.clear();
        while block.len() < BLOCK_POSES {
            match reader.next_pose()? {
                Some(p) => block.push(p),
                None => break,
            }
        }
        if block.is_empty() {
            break;
        }
        for p in &block {
            ranges.row(&p.joints_deg, p.line)?;
        }
        q_rad.clear();
        q_rad.extend(
            block
                .iter()
                .flat_map(|p| p.joints_deg.iter().map(|v| v.to_radians())),
        );
        let pts = &mut pts[..block.len()];
        chain.fk_batch(&q_rad, pts);
        let mut w = CsvOut::default();
        for (p, x) in block.iter().zip(pts.iter()) {
            if let Some(bad) = x.iter().find(|v| !v.is_finite()) {
                return Err(FormatError::NotFinite {
                    path: out.to_path_buf(),
                    what: format!("x_mm, y_mm, z_mm of the pose on line {}", p.line),
                    value: *bad,
                }
                .into());
            }
            let extra: Vec<String> = keep.iter().map(|i| p.extra[*i].clone()).collect();
            poses::pose_csv_row(&mut w, &extra, &p.joints_deg, x);
        }
        stream.write_all(&w.into_bytes()).map_err(io_err)?;
        count += block.len();
    }
    if count == 0 {
        return Err(FormatError::invalid(
            Location::file(angles),
            "the file has a header but no poses",
        )
        .into());
    }
    outs.set_stream(stream)?;
    outs.commit()?;
    super::ident_input::range_warnings(t, &ranges.notes());
    t.line(format!(
        "armcal fk: {count} poses of `{}` -> {} (full precision)",
        name(m.name()),
        shown(out)
    ));
    if !replaced.is_empty() {
        let names: Vec<&str> = replaced.iter().map(|s| s.as_str()).collect();
        t.line(format!(
            "  the input's own {} replaced by the computed x_mm, y_mm, z_mm",
            names.join(", ")
        ));
    }
    Ok(())
}

/// No `--output`: a table on the terminal (the whole file in memory, as a table is only
/// read by a person when it is short).
fn table_to_terminal(angles: &Path, m: &Machine, t: &mut Term) -> anyhow::Result<()> {
    let file = poses::read_poses(angles, m.dof())?;
    let range_notes = file.check_ranges(angles, m)?;
    super::ident_input::range_warnings(t, &range_notes);
    let chain = Chain::new(m);
    let q_rad: Vec<f64> = file
        .joints_deg
        .iter()
        .flatten()
        .map(|v| v.to_radians())
        .collect();
    let mut pts = vec![[0.0; 3]; file.joints_deg.len()];
    chain.fk_batch(&q_rad, &mut pts);
    ensure_finite(
        Path::new("standard output"),
        "x_mm, y_mm, z_mm",
        pts.iter().flatten().copied(),
    )?;
    // label rows by the file's first other column if it has one, else by line
    let label = file
        .extra_headers
        .first()
        .map(|h| echo(h))
        .unwrap_or_else(|| "line".into());
    let mut tt = TextTable::new(&[label.as_str(), "x_mm", "y_mm", "z_mm"]);
    for (i, (p, line)) in pts.iter().zip(&file.lines).enumerate() {
        let label = match file.extra_values.get(i).and_then(|v| v.first()) {
            Some(v) => echo(v),
            None => line.to_string(),
        };
        tt.row(vec![label, f(p[0], 4), f(p[1], 4), f(p[2], 4)]);
    }
    t.line(format!(
        "machine `{}`: probe-ball centre in the reference frame",
        name(m.name())
    ));
    t.text(&tt.render());
    Ok(())
}
