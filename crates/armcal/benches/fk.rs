//! Forward-kinematics throughput: one pose, and the batch API over 100 000 poses on one core.
//!
//! Run with `cargo bench -p armcal --bench fk`. The goal is >= 10 million poses per
//! second on one core for the batch API.

use armcal::kinematics::Chain;
use armcal::machine::{Link, Machine, Pose, Probe};
use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion, Throughput};

fn machine() -> Machine {
    // the ROMER geometry of machines/romer-infinite-2.0.toml (values inlined: benches do no IO)
    let links = [
        Link::from_deg(0.0, 150.0, 0.0, 0.0, -90.0, 0.01, -180.0, 180.0),
        Link::from_deg(180.0, 0.0, 747.489, 0.0, -90.0, 0.02, -71.46, 95.0),
        Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, 0.03, -180.0, 180.0),
        Link::from_deg(186.29, 0.0, 531.88, 78.312, -90.0, 0.04, -70.92, 72.54),
        Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, 0.05, -180.0, 180.0),
        Link::from_deg(188.37, 0.0, 0.0, 0.0, -90.0, 0.06, -88.02, 124.38),
    ];
    let probe = Probe {
        tip_mm: [25.962, 0.0, 176.484],
        ball_diameter_mm: 6.0,
    };
    Machine::new(
        "bench",
        Pose::from_deg([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]),
        links,
        probe,
    )
    .expect("valid machine")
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
