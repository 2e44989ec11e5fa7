//! FK of 1e6 poses of the shipped 7-axis arm through the Rust batch calls, best of 5: the
//! reference for `examples/python/fk_speed.py` (the same poses, from Python).
//!
//! `cargo run --release -p armcal --example fk_timing`

use armcal::kinematics::Chain;
use std::time::Instant;

fn main() {
    let text = include_str!("../../../machines/arm7-2.5m.toml");
    let m = armcal_io::machine_toml::parse_machine(std::path::Path::new("arm7-2.5m.toml"), text)
        .expect("the shipped machine reads");
    let chain = Chain::new(&m);
    let (n, dof) = (1_000_000, m.dof());
    let mut s: u64 = 1;
    let q: Vec<f64> = (0..n * dof)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64 * 340.0 - 170.0).to_radians()
        })
        .collect();
    let mut out = vec![[0.0; 3]; n];
    let best = |f: &mut dyn FnMut()| {
        (0..5)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let one = best(&mut || chain.fk_batch(&q, &mut out));
    let portable = best(&mut || chain.fk_batch_portable(&q, &mut out));
    let single = best(&mut || {
        for (p, o) in q.chunks_exact(dof).zip(out.iter_mut()) {
            *o = chain.fk(p);
        }
    });
    let par = best(&mut || {
        std::hint::black_box(chain.fk_batch_par(&q));
    });
    println!("fk_batch     1e6 poses: {:.1} ms (one core)", one * 1e3);
    println!("fk_batch_par 1e6 poses: {:.1} ms (rayon)", par * 1e3);
    println!(
        "fk_batch_portable (one pose at a time) 1e6 poses: {:.1} ms",
        portable * 1e3
    );
    println!("fk one pose at a time, 1e6 poses: {:.1} ms", single * 1e3);
}
