//! Forward-kinematics throughput: one pose, and the batch API over 100 000 poses on one core.
//!
//! Run with `cargo bench -p armcal --bench fk`. The goal is >= 10 million poses per
//! second on one core for the batch API.

use armcal::kinematics::Chain;
use armcal::machine::{Machine, Pose};

mod common;
use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion, Throughput};

fn machine() -> Machine {
    common::romer(
        [0.01, 0.02, 0.03, 0.04, 0.05, 0.06],
        Pose::from_deg([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]),
    )
}

fn poses(n: usize) -> Vec<[f64; 6]> {
    // a deterministic spread of poses (a simple LCG; no RNG dependency in the bench)
    let mut s: u64 = 0x9E3779B97F4A7C15;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 * std::f64::consts::PI - std::f64::consts::PI
    };
    (0..n)
        .map(|_| [next(), next(), next(), next(), next(), next()])
        .collect()
}

fn bench(c: &mut Criterion) {
    let chain = Chain::new(&machine());
    let q = poses(1)[0];
    c.bench_function("fk_single", |b| b.iter(|| chain.fk(black_box(&q))));

    let n = 100_000;
    let qs = poses(n);
    let mut out = vec![[0.0; 3]; n];
    let mut g = c.benchmark_group("fk_batch");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("one_core_100k", |b| {
        b.iter(|| chain.fk_batch(black_box(&qs), black_box(&mut out)))
    });
    g.bench_function("rayon_100k", |b| {
        b.iter_batched(
            || (),
            |_| chain.fk_batch_par(black_box(&qs)),
            BatchSize::SmallInput,
        )
    });
    g.finish();

    c.bench_function("frames_single", |b| b.iter(|| chain.frames(black_box(&q))));
    c.bench_function("joint_jacobian", |b| {
        b.iter(|| chain.joint_jacobian(black_box(&q)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
