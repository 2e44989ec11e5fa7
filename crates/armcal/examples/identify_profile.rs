//! The 7-axis identification of `benches/identify.rs` once (or `ARMCAL_REPEAT` times), for
//! profiling under callgrind or perf, and a dump of every result that must not change
//! (values, uncertainties, singular values) with all their bits, to compare two builds.
//!
//! `cargo run --release -p armcal --example identify_profile -- 3000 [dump.txt]`

#[path = "../benches/common/mod.rs"]
mod common;

use armcal::identify::simulate::{simulate_artefacts, ArtefactSimOptions};
use armcal::identify::{identify, Artefacts, IdentifyOptions, Length, Target, TargetKind};
use std::io::Write;
use std::time::Instant;

fn artefacts(with_positions: bool) -> Artefacts {
    let pos = |p: [f64; 3]| with_positions.then_some(p);
    let nests = [
        [800.0, 200.0, 100.0],
        [700.0, -400.0, -50.0],
        [1000.0, 300.0, 350.0],
        [500.0, 500.0, 0.0],
    ];
    let mut targets: Vec<Target> = nests
        .iter()
        .enumerate()
        .map(|(i, p)| Target {
            name: format!("n{i}"),
            kind: TargetKind::Nest,
            position_mm: pos(*p),
        })
        .collect();
    targets.push(Target {
        name: "s".into(),
        kind: TargetKind::Sphere { diameter_mm: 25.0 },
        position_mm: pos([900.0, -100.0, 200.0]),
    });
    let d = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    Artefacts {
        targets,
        lengths: vec![
            Length {
                between: [0, 1],
                length_mm: d(nests[0], nests[1]),
                std_mm: 0.001,
            },
            Length {
                between: [2, 3],
                length_mm: d(nests[2], nests[3]),
                std_mm: 0.001,
            },
        ],
        instrument_is_base: false,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rows: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(3000);
    let repeat: usize = std::env::var("ARMCAL_REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let nominal = common::arm7();
    let truth = common::with_errors(&nominal);
    let opts_sim = ArtefactSimOptions {
        postures: rows / 5,
        encoder_noise_arcsec: 2.0,
        probing_noise_mm: 0.005,
        seed: 7,
        ..ArtefactSimOptions::default()
    };
    let data = simulate_artefacts(&truth, &artefacts(true), &opts_sim).expect("simulation");
    let art = artefacts(false);
    let opts = IdentifyOptions::all(7);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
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
        writeln!(f, "unidentifiable={:?}", id.unidentifiable).expect("write");
        writeln!(f, "warnings={:?}", id.warnings).expect("write");
        writeln!(f, "rows={:?}", id.row_residuals_mm).expect("write");
    }
}
