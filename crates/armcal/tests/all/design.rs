//! `armcal design`'s core (issue 22) on the virtual ROMER and the 7-axis arm with the shipped
//! artefacts: the designed set against random operator-like postures, the sequential design,
//! the re-seating of designed postures on a true arm, and the prediction against what an
//! identification from simulated data at the designed postures shows.
//!
//! Figures: `cargo test -p armcal --test all design:: -- --nocapture`.

use armcal::identify::design::{design, Design, DesignOptions, Stop, Task};
use armcal::identify::simulate::{simulate_at_postures, ArtefactSimOptions};
use armcal::identify::{identify, Artefacts, IdentifyOptions, NoiseModel, ObsKind, PriorOptions};
use armcal::kinematics::{param_value, solve_position, with_param, Chain, IkOptions};
use armcal::machine::Machine;
use armcal::standards::simulate::clear_of_end_stops;
use armcal_io::artefacts::read_artefacts;
use armcal_io::machine_toml::read_machine;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn machine(file: &str) -> Machine {
    read_machine(&root().join(file)).expect("shipped machine file")
}

fn artefacts(file: &str) -> Artefacts {
    read_artefacts(&root().join(file))
        .expect("shipped artefacts")
        .artefacts
}

/// The machine with an error in every parameter: lengths 0.1 to 0.5 mm, angles 0.01 to
/// 0.1 deg, mixed signs, in a fixed pattern (as the identification tests).
pub(super) fn with_errors(m: &Machine) -> Machine {
    let mut out = m.clone();
    for (i, p) in armcal::identify::ParamSelection::all(m.dof())
        .params()
        .iter()
        .enumerate()
    {
        let v = param_value(&out, *p);
        let d = if p.is_angle() {
            (0.01 + 0.015 * (i % 7) as f64).to_radians()
        } else {
            0.1 + 0.05 * (i % 9) as f64
        };
        let s = if i % 3 == 0 { -1.0 } else { 1.0 };
        out = with_param(&out, *p, v + s * d).expect("valid");
    }
    out
}

struct Case {
    name: &'static str,
    machine: &'static str,
    artefacts: &'static str,
}

const CASES: [Case; 2] = [
    Case {
        name: "ROMER",
        machine: "machines/romer-infinite-2.0.toml",
        artefacts: "examples/artefacts/romer-nests-truth.toml",
    },
    Case {
        name: "7-axis",
        machine: "machines/arm7-2.5m.toml",
        artefacts: "examples/artefacts/arm7-nests-truth.toml",
    },
];

/// Candidates per target in the tests: fewer than the command's 2,000 for the tests' time;
/// the claim is about the choice, and 1,000 operator-like candidates per target are more
/// varied than any 60-posture set.
const POOL: usize = 1_000;

fn run(m: &Machine, a: &Artefacts, task: Task, n: usize, seed: u64) -> Design {
    let opts = DesignOptions {
        stop: Stop::Postures(n),
        task,
        pool_per_target: POOL,
        random_postures: 120,
        seed,
        ..DesignOptions::default()
    };
    design(m, a, &[], &opts).expect("design")
}

/// The comparison: designed postures against 120 random operator-like ones (their
/// own postures, the targets in turn), for a point and for a 500 mm length, on both arms.
/// The issue asked for the random-120 figure with at most half as many (60). What is
/// shown, and asserted:
///
/// - **No 60 postures of the pool reach it**: the relaxation's floor at 60 (a bound on
///   every set of 60 candidates, `Design::floor_mm`) is above the random-120 figure on
///   every case (by 3 to 8 %). The pool holds 1,000 candidates per target from three start
///   families (uniform, arcsine, near the ends); the shortfall is the artefacts' and the
///   noise's, not the choice's.
/// - **The design is near that floor**: within 6 % of it at 60 (measured 3.5 to 4.7 %).
/// - At 60, a figure at least 20 % lower than 60 random postures (measured 24 to 28 %), and
///   80 designed postures (two thirds of 120) reach the random-120 figure (measured: 69 to
///   77 are enough).
///
/// The curve falls as postures are added, every designed posture is clear of the end stops
/// and reaches its target on the nominal machine, and every target gets the rows
/// `identify` needs of it.
#[test]
fn the_design_reaches_120_random_postures_with_fewer() {
    for c in &CASES {
        let m = machine(c.machine);
        let a = artefacts(c.artefacts);
        let chain = Chain::new(&m);
        for task in [Task::Point, Task::Length { length_mm: 500.0 }] {
            let d = run(&m, &a, task, 60, 1);
            assert_eq!(d.postures.len(), 60);
            let designed = d.curve_mm[60];
            let random_60 = d.random_curve_mm[60];
            let random_120 = d.random_curve_mm[120];
            let floor = d.floor_mm.expect("the relaxation ran");
            let d80 = run(&m, &a, task, 80, 1);
            println!(
                "{} {task:?}: designed 60 {designed:.4e} mm (floor {floor:.4e} mm), random 60 \
                 {random_60:.4e} mm, random 120 {random_120:.4e} mm, designed 80 {:.4e} mm",
                c.name, d80.curve_mm[80]
            );
            assert!(
                floor <= designed * (1.0 + 1e-9),
                "{}: {floor} > {designed}",
                c.name
            );
            assert!(
                designed <= 1.06 * floor,
                "{}: {designed} vs floor {floor}",
                c.name
            );
            assert!(
                floor > random_120,
                "{}: the floor {floor} <= {random_120}",
                c.name
            );
            assert!(designed <= 0.80 * random_60, "{}", c.name);
            assert!(d80.curve_mm[80] <= random_120, "{}", c.name);
            // a posture never adds uncertainty (to the round-off of the rank updates)
            for w in d.curve_mm.windows(2) {
                assert!(w[1] <= w[0] * (1.0 + 1e-9), "{w:?}");
            }
            for o in &d.postures {
                assert!(clear_of_end_stops(&m, &o.joints_rad));
                if let ObsKind::Nest { target } = o.kind {
                    let p = Vector3::from(chain.fk(&o.joints_rad));
                    let cpos = Vector3::from(a.targets[target].position_mm.unwrap());
                    assert!((p - cpos).norm() < 1e-6, "{}", (p - cpos).norm());
                }
            }
            // every target gets the rows identify needs of it
            for (t, tg) in a.targets.iter().enumerate() {
                let rows = d
                    .postures
                    .iter()
                    .filter(|o| {
                        matches!(o.kind, ObsKind::Nest { target } | ObsKind::Sphere { target } if target == t)
                    })
                    .count();
                let need = match tg.kind {
                    armcal::identify::TargetKind::Nest => 2,
                    armcal::identify::TargetKind::Sphere { .. } => 4,
                };
                assert!(rows >= need, "{} {}: {rows}", c.name, tg.name);
            }
        }
    }
}

/// Sequential design: after a first block of 20 random operator-like postures (measured),
/// the 10 postures the design proposes reduce the predicted uncertainty more than the next
/// 10 random ones.
#[test]
fn sequential_design_beats_random_for_the_next_block() {
    for c in &CASES {
        let m = machine(c.machine);
        let a = artefacts(c.artefacts);
        let first = run(&m, &a, Task::Point, 20, 3);
        let measured: Vec<_> = first.random_postures[..20].to_vec();
        let opts = DesignOptions {
            stop: Stop::Postures(10),
            pool_per_target: POOL,
            random_postures: 10,
            seed: 4,
            ..DesignOptions::default()
        };
        let next = design(&m, &a, &measured, &opts).expect("design");
        let (start, designed, random) = (
            next.curve_mm[0],
            next.curve_mm[10],
            next.random_curve_mm[10],
        );
        println!(
            "{}: after 20 random postures {start:.4e} mm; 10 more designed {designed:.4e} mm, \
             10 more random {random:.4e} mm",
            c.name
        );
        assert!(designed < random, "{}: {designed} >= {random}", c.name);
        assert!(designed < start);
    }
}

/// `simulate_at_postures` seats the true arm's ball in the true nest from each designed
/// posture (noise-free: to 1e-8 mm), in a posture near the designed one (the truth differs
/// from nominal by tenths of a mm and hundredths of a degree, so within a few degrees),
/// and touches the true sphere on its surface.
#[test]
fn designed_postures_are_reseated_on_the_true_arm() {
    let m = machine(CASES[1].machine);
    let a = artefacts(CASES[1].artefacts);
    let truth = with_errors(&m);
    let d = run(&m, &a, Task::Point, 30, 5);
    let sim = simulate_at_postures(&truth, &a, &d.postures, &ArtefactSimOptions::default())
        .expect("simulate");
    let chain = Chain::new(&truth);
    for (o, s) in d.postures.iter().zip(&sim) {
        assert_eq!(o.kind, s.kind);
        let p = Vector3::from(chain.fk(&s.joints_rad));
        match s.kind {
            ObsKind::Nest { target } => {
                let c = Vector3::from(a.targets[target].position_mm.unwrap());
                assert!((p - c).norm() < 1e-8, "{}", (p - c).norm());
            }
            ObsKind::Sphere { target } => {
                let c = Vector3::from(a.targets[target].position_mm.unwrap());
                let rho = 0.5 * (25.0 + truth.probe().ball_diameter_mm);
                assert!(((p - c).norm() - rho).abs() < 1e-8);
            }
            ObsKind::Point { .. } => unreachable!(),
        }
        let moved = o
            .joints_rad
            .iter()
            .zip(&s.joints_rad)
            .map(|(x, y)| (x - y).abs().to_degrees())
            .fold(0.0, f64::max);
        assert!(moved < 5.0, "{moved} deg");
    }
}

/// The prediction against what identifications show: data simulated at the designed
/// postures on a truth with an error in every parameter (5 um probing, 2 arcsec encoders:
/// the design's noise), identified with that noise stated and the prior at its stated
/// scale (as the design assumes), over 40 seeds; the observed RMS error of a 500 mm length
/// over fresh working-volume pairs (held out: not the design's task postures) over the
/// predicted RMS standard uncertainty; the same for the 120 random operator-like postures
/// of the comparison.
#[test]
fn the_prediction_agrees_with_identifications_over_seeds() {
    const SEEDS: u64 = 40;
    for c in &CASES {
        let m = machine(c.machine);
        let a = artefacts(c.artefacts);
        let truth = with_errors(&m);
        let d = run(&m, &a, Task::Length { length_mm: 500.0 }, 60, 7);
        let predicted = d.curve_mm[60];
        let id_art = armcal_io::artefacts::without_positions(&a);
        let opts = IdentifyOptions {
            noise: Some(NoiseModel {
                instrument_mm: 0.005,
                encoder_arcsec: 2.0,
            }),
            prior: PriorOptions {
                estimate_scale: false,
                ..PriorOptions::default()
            },
            ..IdentifyOptions::all(m.dof())
        };
        // held-out pairs: random postures clear of the stops, the second 500 mm away
        let tc = Chain::new(&truth);
        let pairs = held_out_pairs(&m, &truth, 200, 500.0, 99);
        // the designed 60 and the 120 random operator-like postures of the same design run
        let sets = [
            ("designed 60", &d.postures[..], predicted),
            (
                "random 120",
                &d.random_postures[..120],
                d.random_curve_mm[120],
            ),
        ];
        for (what, postures, predicted) in sets {
            let mut ss = 0.0;
            let mut count = 0usize;
            for seed in 0..SEEDS {
                let sim_opts = ArtefactSimOptions {
                    encoder_noise_arcsec: 2.0,
                    probing_noise_mm: 0.005,
                    seed: 1000 + seed,
                    ..ArtefactSimOptions::default()
                };
                let data = simulate_at_postures(&truth, &a, postures, &sim_opts).expect("sim");
                let r = identify(&m, &id_art, &data, &opts).expect("identify");
                let ic = Chain::new(&r.machine);
                for (qa, qb) in &pairs {
                    let li = (Vector3::from(ic.fk(qa)) - Vector3::from(ic.fk(qb))).norm();
                    let lt = (Vector3::from(tc.fk(qa)) - Vector3::from(tc.fk(qb))).norm();
                    ss += (li - lt).powi(2);
                    count += 1;
                }
            }
            let observed = (ss / count as f64).sqrt();
            let ratio = observed / predicted;
            println!(
                "{} {what}: 500 mm length, predicted {predicted:.4e} mm, observed \
                 {observed:.4e} mm over {SEEDS} seeds: ratio {ratio:.3}",
                c.name
            );
            assert!((0.8..=1.25).contains(&ratio), "{} {what}: {ratio}", c.name);
        }
    }
}

/// Held-out working-volume pairs for a length's observed error: `n` random postures clear
/// of the nominal machine's end stops (joints within +-170 deg), each with a second posture
/// `length_mm` away on the true arm in a random direction, also clear (seeded).
pub(crate) fn held_out_pairs(
    m: &Machine,
    truth: &Machine,
    n: usize,
    length_mm: f64,
    seed: u64,
) -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let tc = Chain::new(truth);
    let mut pairs = Vec::new();
    while pairs.len() < n {
        let qa: Vec<f64> = m
            .links()
            .iter()
            .map(|l| {
                let lim = 170f64.to_radians();
                rng.random_range(l.min_rad.max(-lim)..=l.max_rad.min(lim))
            })
            .collect();
        if !clear_of_end_stops(m, &qa) {
            continue;
        }
        let e = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if e.norm() < 0.1 || e.norm() > 1.0 {
            continue;
        }
        let pa = Vector3::from(tc.fk(&qa));
        let t = pa + e.normalize() * length_mm;
        let Ok(s) = solve_position(truth, [t.x, t.y, t.z], &qa, &IkOptions::default()) else {
            continue;
        };
        if clear_of_end_stops(m, &s.joints_rad) {
            pairs.push((qa, s.joints_rad));
        }
    }
    pairs
}

#[test]
#[ignore]
fn curves_for_inspection() {
    for c in &CASES {
        let m = machine(c.machine);
        let a = artefacts(c.artefacts);
        for task in [Task::Point, Task::Length { length_mm: 500.0 }] {
            let opts = DesignOptions {
                stop: Stop::Postures(240),
                task,
                pool_per_target: POOL,
                random_postures: 480,
                ..DesignOptions::default()
            };
            let d = design(&m, &a, &[], &opts).expect("design");
            let at = |v: &[f64], k: usize| v.get(k).copied().unwrap_or(f64::NAN);
            println!("{} {task:?}", c.name);
            for k in [10, 20, 30, 40, 60, 90, 120, 180, 240, 360, 480] {
                println!(
                    "  {k:4}: designed {:.4e} random {:.4e}",
                    at(&d.curve_mm, k),
                    at(&d.random_curve_mm, k)
                );
            }
            println!("  unseen: {:?}", d.unseen);
        }
    }
}

/// Every designed posture is one of the pool's candidates (`candidate_pool`, as many per
/// target as asked), never one of the random operator-like comparison's own postures: with
/// 4 candidates per target no target gets more than 4 postures. More postures than the
/// pool holds are refused, not silently fewer.
#[test]
fn designed_postures_come_from_the_pool_only() {
    use armcal::identify::design::candidate_pool;
    let m = machine("machines/arm7-2.5m.toml");
    let a = artefacts("examples/artefacts/arm7-nests-truth.toml");
    let opts = |n: usize| DesignOptions {
        stop: Stop::Postures(n),
        pool_per_target: 4,
        random_postures: 120,
        seed: 3,
        ..DesignOptions::default()
    };
    let d = design(&m, &a, &[], &opts(16)).expect("design");
    let pool = candidate_pool(&m, &a, 4, 3).expect("pool");
    assert_eq!(d.postures.len(), 16);
    for o in &d.postures {
        let t = match o.kind {
            ObsKind::Nest { target } | ObsKind::Sphere { target } => target,
            ObsKind::Point { .. } => unreachable!(),
        };
        assert!(
            pool[t].iter().any(|c| c.joints_rad == o.joints_rad),
            "a designed posture of target {t} is not among its {} candidates",
            pool[t].len()
        );
    }
    let in_pool: usize = pool.iter().map(Vec::len).sum();
    let e = design(&m, &a, &[], &opts(in_pool + 1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("candidates in reach"), "{e}");
}

/// Many targets with many candidates each would need a dense Jacobian larger than memory
/// (300 nests with the default 2,000 candidates: 13 GB): refused at once as an invalid
/// option naming the memory and what to lower, not an abort on the allocation.
#[test]
fn a_design_too_large_for_memory_is_refused() {
    let m = machine("machines/arm7-2.5m.toml");
    let mut text = String::new();
    for i in 0..300 {
        let a = std::f64::consts::TAU * i as f64 / 300.0;
        text += &format!(
            "[[nest]]\nname = \"n{i}\"\nposition_mm = [{:.1}, {:.1}, 200.0]\n",
            700.0 * a.cos(),
            700.0 * a.sin()
        );
    }
    let a = armcal_io::artefacts::parse_artefacts(Path::new("many.toml"), &text)
        .expect("300 nests")
        .artefacts;
    let opts = DesignOptions {
        stop: Stop::Postures(600),
        pool_per_target: 2000,
        ..DesignOptions::default()
    };
    let t0 = std::time::Instant::now();
    let e = design(&m, &a, &[], &opts).unwrap_err().to_string();
    assert!(
        e.contains("GB of memory") && e.contains("fewer candidates per target"),
        "{e}"
    );
    assert!(
        t0.elapsed().as_secs_f64() < 2.0,
        "refused before the candidates' IK"
    );
}
