//! Property tests of the core invariants (issue 10, section 2), over random arms, poses and
//! point sets (proptest):
//!
//! * the fast forward kinematics equals the literal product of the paper's 4x4 link matrices
//!   (Eq. 7) for random 6- and 7-axis machines;
//! * turning and shifting the base moves every probed point by that rigid motion;
//! * a sphere fit does not depend on the order of the points and moves with them under a rigid
//!   motion;
//! * identify(simulate(truth)) gives back the truth's predictions on random arms.

use armcal::fit;
use armcal::identify::simulate::{simulate_artefacts, ArtefactSimOptions};
use armcal::identify::{identify, Artefacts, IdentifyOptions, Length, Target, TargetKind};
use armcal::kinematics::{param_value, with_param, Chain};
use armcal::machine::{Link, Machine, Pose, Probe};
use nalgebra::{Matrix4, Vector3, Vector4};
use proptest::prelude::*;

/// The literal product of Eq. 7's matrices (independent of `Chain`).
fn fk_product(m: &Machine, q: &[f64]) -> Vector3<f64> {
    let rz = |t: f64| {
        let (s, c) = t.sin_cos();
        Matrix4::new(c, -s, 0., 0., s, c, 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.)
    };
    let rx = |t: f64| {
        let (s, c) = t.sin_cos();
        Matrix4::new(1., 0., 0., 0., 0., c, -s, 0., 0., s, c, 0., 0., 0., 0., 1.)
    };
    let tr = |x: f64, y: f64, z: f64| {
        Matrix4::new(1., 0., 0., x, 0., 1., 0., y, 0., 0., 1., z, 0., 0., 0., 1.)
    };
    let b = m.base();
    let mut t = Matrix4::identity();
    t.fixed_view_mut::<3, 3>(0, 0).copy_from(&b.rotation());
    for i in 0..3 {
        t[(i, 3)] = b.translation_mm[i];
    }
    for (l, th) in m.links().iter().zip(q) {
        t = t
            * rz(th + l.theta_offset_rad)
            * tr(0., 0., l.d_mm)
            * tr(0., l.b_mm, 0.)
            * tr(l.a_mm, 0., 0.)
            * rx(l.alpha_rad + l.dalpha_rad);
    }
    let p = m.probe().tip_mm;
    let v = t * Vector4::new(p[0], p[1], p[2], 1.0);
    Vector3::new(v.x, v.y, v.z)
}

/// A random arm: 6 or 7 links of up to 800 mm, twists of +-90 deg or 0 plus small errors,
/// any zero offsets, a probe of up to 200 mm, any base pose.
fn arm() -> impl Strategy<Value = Machine> {
    let link = (
        -3.0..3.0f64,
        -200.0..200.0f64,
        -800.0..800.0f64,
        -100.0..100.0f64,
        prop_oneof![Just(-90.0), Just(90.0), Just(0.0)],
        -0.1..0.1f64,
    )
        .prop_map(|(th, d, b, a, alpha, da)| {
            Link::from_deg(th.to_degrees(), d, b, a, alpha, da, -180.0, 180.0)
        });
    (
        prop::collection::vec(link, 6..=7),
        prop::array::uniform3(-200.0..200.0f64),
        prop::array::uniform3(-500.0..500.0f64),
        prop::array::uniform3(-180.0..180.0f64),
    )
        .prop_map(|(links, tip, t, r)| {
            Machine::new(
                "random",
                Pose::from_deg(t, r),
                links,
                Probe {
                    tip_mm: tip,
                    ball_diameter_mm: 6.0,
                },
            )
            .expect("valid random machine")
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Lengths up to ~3 m and a dozen products: 1e-9 mm is about 1e-13 relative.
    #[test]
    fn fast_fk_is_the_matrix_product(m in arm(), q in prop::collection::vec(-3.2..3.2f64, 7)) {
        let q = &q[..m.dof()];
        let a = Vector3::from(Chain::new(&m).fk(q));
        let b = fk_product(&m, q);
        prop_assert!((a - b).norm() < 1e-9, "{} vs {}", a, b);
        let mut out = [[0.0; 3]];
        Chain::new(&m).fk_batch(q, &mut out);
        prop_assert_eq!(out[0], Chain::new(&m).fk(q));
    }

    #[test]
    fn moving_the_base_moves_every_point_rigidly(
        m in arm(),
        t in prop::array::uniform3(-1000.0..1000.0f64),
        r in prop::array::uniform3(-180.0..180.0f64),
        qs in prop::collection::vec(prop::collection::vec(-3.2..3.2f64, 7), 5),
    ) {
        let motion = Pose::from_deg(t, r).isometry();
        let placed = m.base().isometry();
        let moved_base = motion * placed;
        let rot = moved_base.rotation.to_rotation_matrix();
        let m2 = m
            .with_base(Pose::from_matrix(rot.matrix(), &moved_base.translation.vector))
            .expect("valid");
        let (c1, c2) = (Chain::new(&m), Chain::new(&m2));
        for q in &qs {
            let q = &q[..m.dof()];
            let p = nalgebra::Point3::from(c1.fk(q));
            let expect = motion * p;
            let got = nalgebra::Point3::from(c2.fk(q));
            // the pose goes through Euler angles and back: 1e-9 mm on metres
            prop_assert!((expect - got).norm() < 1e-9, "{} vs {}", expect, got);
        }
    }

    #[test]
    fn sphere_fit_is_order_free_and_moves_with_the_points(
        c in prop::array::uniform3(-500.0..500.0f64),
        radius in 5.0..200.0f64,
        dirs in prop::collection::vec(prop::array::uniform3(-1.0..1.0f64), 8..30),
        noise in prop::collection::vec(-0.01..0.01f64, 30),
        t in prop::array::uniform3(-1000.0..1000.0f64),
        r in prop::array::uniform3(-180.0..180.0f64),
    ) {
        let pts: Vec<[f64; 3]> = dirs
            .iter()
            .zip(&noise)
            .filter_map(|(d, e)| {
                let v = Vector3::from(*d);
                (v.norm() > 0.2 && v.z > 0.0).then(|| {
                    let p = Vector3::from(c) + v.normalize() * (radius + e);
                    [p.x, p.y, p.z]
                })
            })
            .collect();
        prop_assume!(pts.len() >= 6);
        let Ok(f) = fit::sphere(&pts) else {
            // a degenerate draw (all points nearly in a plane) is refused, never a panic
            return Ok(());
        };
        let mut rev = pts.clone();
        rev.reverse();
        let g = fit::sphere(&rev).expect("the same points, reversed");
        let scale = radius.max(1.0);
        prop_assert!((f.diameter_mm - g.diameter_mm).abs() < 1e-9 * scale);
        prop_assert!((Vector3::from(f.centre_mm) - Vector3::from(g.centre_mm)).norm() < 1e-9 * scale);
        let iso = Pose::from_deg(t, r).isometry();
        let moved: Vec<[f64; 3]> = pts
            .iter()
            .map(|p| {
                let q = iso * nalgebra::Point3::from(*p);
                [q.x, q.y, q.z]
            })
            .collect();
        let h = fit::sphere(&moved).expect("moved points");
        let expect = iso * nalgebra::Point3::from(f.centre_mm);
        prop_assert!((h.diameter_mm - f.diameter_mm).abs() < 1e-8 * scale);
        prop_assert!((nalgebra::Point3::from(h.centre_mm) - expect).norm() < 1e-8 * scale.max(1000.0));
    }
}

/// The 7-axis arm CMM geometry with random small errors in every parameter.
fn random_truth(nominal: &Machine, seed: u64) -> Machine {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out = nominal.clone();
    for p in armcal::identify::ParamSelection::all(nominal.dof()).params() {
        let v = param_value(&out, *p);
        let d = if p.is_angle() {
            rng.random_range(-0.1..0.1f64).to_radians()
        } else {
            rng.random_range(-0.5..0.5)
        };
        out = with_param(&out, *p, v + d).expect("valid");
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(6))]

    /// identify(simulate(truth)) predicts the truth on random arms (up to the unseen rigid
    /// placement: compared through distances between probed points).
    #[test]
    fn identify_recovers_random_truths(seed in 0u64..1_000_000) {
        let links = vec![
            Link::from_deg(0.0, 180.0, 0.0, 0.0, -90.0, 0.0, -180.0, 180.0),
            Link::from_deg(180.0, 0.0, 620.0, 0.0, -90.0, 0.0, -180.0, 180.0),
            Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, 0.0, -180.0, 180.0),
            Link::from_deg(180.0, 0.0, 600.0, 60.0, -90.0, 0.0, -180.0, 180.0),
            Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, 0.0, -180.0, 180.0),
            Link::from_deg(180.0, 0.0, 120.0, 0.0, -90.0, 0.0, -180.0, 180.0),
            Link::from_deg(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -180.0, 180.0),
        ];
        let nominal = Machine::new("arm7", Pose::IDENTITY, links, Probe { tip_mm: [20.0, 0.0, 150.0], ball_diameter_mm: 6.0 }).expect("valid");
        let truth = random_truth(&nominal, seed);
        let nests = [[1000.0, 200.0, 300.0], [800.0, -650.0, 150.0], [1050.0, 300.0, 650.0]];
        let art = Artefacts {
            targets: nests.iter().enumerate().map(|(i, p)| Target { name: format!("n{i}"), kind: TargetKind::Nest, position_mm: Some(*p) }).collect(),
            lengths: vec![Length { between: [0, 1], length_mm: (Vector3::from(nests[0]) - Vector3::from(nests[1])).norm(), std_mm: 0.001 }],
            instrument_is_base: false,
        };
        let data = simulate_artefacts(&truth, &art, &ArtefactSimOptions { postures: 20, seed, ..ArtefactSimOptions::default() }).expect("simulate");
        let mut unknown = art.clone();
        for t in unknown.targets.iter_mut() { t.position_mm = None; }
        let id = identify(&nominal, &unknown, &data, &IdentifyOptions::all(7)).expect("identify");
        let (ci, ct) = (Chain::new(&id.machine), Chain::new(&truth));
        let mut worst: f64 = 0.0;
        for k in 0..50 {
            let q1: Vec<f64> = (0..7).map(|j| ((k * 7 + j) as f64 * 0.77).sin() * 2.5).collect();
            let q2: Vec<f64> = (0..7).map(|j| ((k * 5 + j) as f64 * 1.31).cos() * 2.5).collect();
            let di = (Vector3::from(ci.fk(&q1)) - Vector3::from(ci.fk(&q2))).norm();
            let dt = (Vector3::from(ct.fk(&q1)) - Vector3::from(ct.fk(&q2))).norm();
            worst = worst.max((di - dt).abs());
        }
        // the simulator's inverse kinematics is exact to 1e-9 mm; a direction the nests see at
        // a millionth of a column's length (a near-dependency of the random geometry) carries
        // that to about 1e-6 mm at postures far from the data, and its prior (noise-free data
        // weigh 1e16 per mm^2 against the prior's 1) adds less: 1e-5 mm, 1e-8 of a metre-sized
        // arm, as in tests/identify.rs
        prop_assert!(worst < 1e-5, "seed {}: a length is off by {} mm", seed, worst);
    }
}
