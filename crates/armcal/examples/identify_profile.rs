//! The 7-axis identification of `benches/identify.rs` once (or `ARMCAL_REPEAT` times), for
//! profiling under callgrind or perf, and a dump of every result that must not change
//! (values, uncertainties, singular values) with all their bits, to compare two builds.
//!
//! `cargo run --release -p armcal --example identify_profile -- 3000 [dump.txt]`

#[path = "../benches/common/mod.rs"]
mod common;

use armcal::identify::{identify, IdentifyOptions};
use std::io::Write;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rows: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(3000);
    let repeat: usize = std::env::var("ARMCAL_REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let nominal = common::arm7();
    let truth = common::with_errors(&nominal);
    let data = common::data(&truth, rows);
    let art = common::artefacts(false);
    // `ARMCAL_NOISE_MM`: weight the rows by a stated noise model (that probing noise, 2 arcsec)
    let opts = match std::env::var("ARMCAL_NOISE_MM")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        Some(mm) => IdentifyOptions {
            noise: Some(armcal::identify::NoiseModel {
                instrument_mm: mm,
                encoder_arcsec: 2.0,
            }),
            ..IdentifyOptions::all(7)
        },
        None => IdentifyOptions::all(7),
    };
    // one thread unless `ARMCAL_THREADS` says otherwise
    let threads: usize = std::env::var("ARMCAL_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let mut best = f64::INFINITY;
    let mut id = None;
    for _ in 0..repeat {
        let t = Instant::now();
        let r = one.install(|| identify(&nominal, &art, &data, &opts).expect("identify"));
        best = best.min(t.elapsed().as_secs_f64());
        id = Some(r);
    }
    let id = id.expect("at least one run");
    println!(
        "{} rows, {} residual rows: best {:.3} ms; solver {} iterations, {} evaluations, {}",
        data.len(),
        id.row_residuals_mm.len(),
        best * 1e3,
        id.solver.iterations,
        id.solver.evaluations,
        id.solver.reason
    );
    let free = id.params.iter().filter(|p| !p.held).count();
    println!(
        "{free} free of {} candidates, rms {:.6e} mm, cond {:.6e}",
        id.params.len(),
        id.residual_rms_mm,
        id.condition_number
    );
    if let Some(path) = args.get(2) {
        let mut f = std::fs::File::create(path).expect("dump file");
        for p in &id.params {
            writeln!(
                f,
                "{} held={} value={:e} std={:?}",
                p.name, p.held, p.value, p.std
            )
            .expect("write");
        }
        writeln!(f, "sv={:?}", id.singular_values).expect("write");
        writeln!(f, "cand_sv={:?}", id.candidate_singular_values).expect("write");
        writeln!(
            f,
            "cond={:e} obs={:e}",
            id.condition_number, id.observability_index
        )
        .expect("write");
        writeln!(f, "rms={:e} dof={}", id.residual_rms_mm, id.dof).expect("write");
        writeln!(
            f,
            "point_std={:e} len_std={:e}",
            id.point_std_mm, id.length_500_std_mm
        )
        .expect("write");
        for h in &id.held {
            writeln!(f, "held {:?}: {:?}", h.unknown, h.partners).expect("write");
        }
        writeln!(f, "unidentifiable={:?}", id.unidentifiable).expect("write");
        writeln!(f, "warnings={:?}", id.warnings).expect("write");
        writeln!(f, "rows={:?}", id.row_residuals_mm).expect("write");
    }
}
