//! `armcal design`'s core: 60 postures chosen from a pool of 5,000 candidates per target (the
//! 7-axis arm, four nests, a sphere, two calibrated lengths: 25,000 candidates), the point
//! task over 200 postures of the working volume, and a 120-posture random comparison.
//!
//! Run with `cargo bench -p armcal --bench design`. Issue 22's floor: seconds, not minutes,
//! on the 2-core machine (rayon's default pool).

mod common;
use armcal::identify::design::{design, DesignOptions, Stop};
use criterion::{criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    let nominal = common::arm7();
    let art = common::artefacts(true);
    let opts = DesignOptions {
        stop: Stop::Postures(60),
        pool_per_target: 5_000,
        ..DesignOptions::default()
    };
    let mut g = c.benchmark_group("design");
    g.sample_size(10);
    g.bench_function("design_7axis_60_of_5000_per_target", |b| {
        b.iter(|| design(&nominal, &art, &[], &opts).expect("design"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
