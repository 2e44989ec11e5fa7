//! Identification of the 7-axis problem (errors in every parameter; four nests, two
//! calibrated lengths and a sphere) from 3,000 and 30,000 rows, and a 1,000-trial Monte Carlo.
//!
//! Run with `cargo bench -p armcal --bench identify`. Issue 7's floors: under 50 ms at 3,000
//! rows on one core; the Monte Carlo under 2 s on the 2-core machine. The one-core figures run
//! in a one-thread rayon pool, the `_all_threads` ones on rayon's default pool.

mod common;
use armcal::identify::{identify, IdentifyOptions, NoiseModel};
use criterion::{criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    let nominal = common::arm7();
    let truth = common::with_errors(&nominal);
    let art = common::artefacts(false);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    for rows in [3_000, 30_000] {
        let d = common::data(&truth, rows);
        let opts = IdentifyOptions::all(7);
        c.bench_function(&format!("identify_7axis_{rows}_rows"), |b| {
            b.iter(|| one.install(|| identify(&nominal, &art, &d, &opts).expect("identify")))
        });
        c.bench_function(&format!("identify_7axis_{rows}_rows_all_threads"), |b| {
            b.iter(|| identify(&nominal, &art, &d, &opts).expect("identify"))
        });
    }
    let d = common::data(&truth, 300);
    let opts = IdentifyOptions {
        noise: Some(NoiseModel {
            instrument_mm: 0.005,
            encoder_arcsec: 2.0,
        }),
        monte_carlo: 1000,
        ..IdentifyOptions::all(7)
    };
    let mut g = c.benchmark_group("monte_carlo");
    g.sample_size(10);
    g.bench_function("identify_7axis_300_rows_1000_trials", |b| {
        b.iter(|| identify(&nominal, &art, &d, &opts).expect("identify"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
