//! The shipped machine files (`machines/*.toml`) and the example files (`examples/**/*.toml`):
//! they parse, the nominal tip of the 6-axis files comes back to the same place in the
//! paper's two-point postures, the ROMER file holds the paper's numbers, and the 7-axis file
//! (`machines/arm7-2.5m.toml`) holds its nominal geometry and behaves as the conventions say;
//! the example artefacts files (`examples/artefacts/`) parse, in pairs with and without positions.

use armcal::conventions::{deg_to_rad, rad_to_deg};
use armcal::kinematics::Chain;
use armcal::machine::Machine;
use armcal_io::artefacts::{read_artefacts, without_positions};
use armcal_io::machine_toml::{machine_to_toml, parse_machine, read_machine};
use std::path::{Path, PathBuf};

fn repo_dir(sub: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(sub)
}

/// Every file under `dir` (recursively) whose name ends in `.toml`, sorted.
fn toml_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries {
            let p = e.expect("directory entry").path();
            if p.is_dir() {
                todo.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn machines() -> Vec<(PathBuf, Machine)> {
    let files = toml_files(&repo_dir("machines"));
    assert!(
        files.len() >= 2,
        "expected the shipped machine files, found {files:?}"
    );
    files
        .into_iter()
        .map(|p| {
            let m = read_machine(&p).unwrap_or_else(|e| panic!("{e}"));
            (p, m)
        })
        .collect()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The paper's two-point postures (degrees): (section, first posture, second posture).
fn flip_postures() -> Vec<(&'static str, [f64; 6], [f64; 6])> {
    vec![
        // 3.1: joints 5, 6 at 0, joints 1-4 anywhere; joint 5 turned by 180
        (
            "3.1 (a)",
            [20.0, 30.0, -40.0, 25.0, 0.0, 0.0],
            [20.0, 30.0, -40.0, 25.0, 180.0, 0.0],
        ),
        (
            "3.1 (b)",
            [-135.0, -50.0, 110.0, -60.0, 0.0, 0.0],
            [-135.0, -50.0, 110.0, -60.0, 180.0, 0.0],
        ),
        // 3.3: (0, 90, 0, 0, 0, 0); joints 3 and 5 turned by 180
        (
            "3.3",
            [0.0, 90.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 90.0, 180.0, 0.0, 180.0, 0.0],
        ),
        // 3.5: all zero; joints 1 and 5 turned by 180
        ("3.5", [0.0; 6], [180.0, 0.0, 0.0, 0.0, 180.0, 0.0]),
    ]
}

/// The 6-axis machine files: the paper's procedure is for them.
fn machines6() -> Vec<(PathBuf, Machine)> {
    let m: Vec<_> = machines()
        .into_iter()
        .filter(|(_, m)| m.dof() == 6)
        .collect();
    assert!(m.len() >= 2, "expected the two 6-axis machine files");
    m
}

#[test]
fn nominal_tip_returns_in_the_flip_postures() {
    for (path, m) in machines6() {
        let chain = Chain::new(&m);
        for (section, q1, q2) in flip_postures() {
            for q in [q1, q2] {
                if let Err((j, a, lo, hi)) = m.check_range(&q.map(deg_to_rad)) {
                    panic!(
                        "{}: posture {section} puts joint {j} at {a} deg, outside [{lo}, {hi}]",
                        path.display()
                    );
                }
            }
            let (p1, p2) = (chain.fk_deg(&q1), chain.fk_deg(&q2));
            let d = dist(p1, p2);
            assert!(
                d < 1e-9,
                "{}: posture {section}: the nominal tip moves by {d} mm ({p1:?} -> {p2:?})",
                path.display()
            );
        }
    }
}

#[test]
fn flip_postures_see_perpendicularity_errors() {
    // not a vacuous check: the perpendicularity error each posture is for (the paper's da6,
    // da4 and da2), alone, does move the tip in the same flips
    for (path, m) in machines6() {
        for (section, q1, q2) in flip_postures() {
            let k = match section {
                "3.3" => 4,
                "3.5" => 2,
                _ => 6,
            };
            let mut dalpha = [0.0; 6];
            dalpha[k - 1] = 1e-4;
            let chain = Chain::new(&m.with_dalpha_rad(&dalpha).unwrap());
            let d = dist(chain.fk_deg(&q1), chain.fk_deg(&q2));
            assert!(
                d > 1e-2,
                "{}: posture {section}, dalpha_{k} = 1e-4 rad: {d} mm",
                path.display()
            );
        }
    }
}

#[test]
fn machine_files_round_trip() {
    for (path, m) in machines() {
        let text = machine_to_toml(&m, "round trip");
        let back = parse_machine(&path, &text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        let rel = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
        for (a, b) in m.links().iter().zip(back.links()) {
            assert!(
                rel(a.theta_offset_rad, b.theta_offset_rad),
                "{}",
                path.display()
            );
            assert_eq!((a.d_mm, a.b_mm, a.a_mm), (b.d_mm, b.b_mm, b.a_mm));
        }
        assert_eq!(m.probe(), back.probe());
        assert_eq!(text, machine_to_toml(&back, "round trip"));
    }
}

#[test]
fn romer_file_holds_the_paper_values() {
    let path = repo_dir("machines/romer-infinite-2.0.toml");
    let m = read_machine(&path).unwrap_or_else(|e| panic!("{e}"));
    let l = m.links();
    // the paper's structure parameters (mm), mapped to armcal's indices
    let (b3, b5, b7, a5, a7) = (747.489, 531.880, 176.484, 78.312, 25.962);
    assert_eq!(l[1].b_mm, b3, "paper b3 -> link 2 b_mm");
    assert_eq!(l[3].b_mm, b5, "paper b5 -> link 4 b_mm");
    assert_eq!(l[3].a_mm, a5, "paper a5 -> link 4 a_mm");
    assert_eq!(
        m.probe().tip_mm,
        [a7, 0.0, b7],
        "paper [a7, 0, b7] -> tip_mm"
    );
    assert_eq!(
        (l[5].d_mm, l[5].b_mm, l[5].a_mm),
        (0.0, 0.0, 0.0),
        "link 6 translation"
    );
    assert_eq!(m.probe().ball_diameter_mm, 6.0);
    assert_eq!(*m.base(), armcal::machine::Pose::IDENTITY);

    // the whole geometry equals armcal's test machine `romer_like()`
    let l6 = a7.hypot(b7);
    let th4 = 180.0 + (a5 / (b5 + l6)).atan().to_degrees();
    let th6 = 180.0 + (a7 / b7).atan().to_degrees();
    #[rustfmt::skip]
    let expected: [[f64; 7]; 6] = [
        // theta_offset, d, b, a, alpha, min, max (degrees and mm)
        [0.0, 150.0, 0.0, 0.0, -90.0, -180.0, 180.0],
        [180.0, 0.0, b3, 0.0, -90.0, -100.0, 100.0],
        [0.0, 0.0, 0.0, 0.0, -90.0, -180.0, 180.0],
        [th4, 0.0, b5, a5, -90.0, -150.0, 150.0],
        [0.0, 0.0, 0.0, 0.0, -90.0, -180.0, 180.0],
        [th6, 0.0, 0.0, 0.0, -90.0, -88.02, 124.38],
    ];
    for (k, (link, e)) in l.iter().zip(expected).enumerate() {
        let (lo, hi) = link.range_deg();
        let got = [
            rad_to_deg(link.theta_offset_rad),
            link.d_mm,
            link.b_mm,
            link.a_mm,
            rad_to_deg(link.alpha_rad),
            lo,
            hi,
        ];
        for (g, x) in got.iter().zip(e) {
            assert!(
                (g - x).abs() <= 1e-12 * x.abs().max(1.0),
                "link {}: {got:?} vs {e:?}",
                k + 1
            );
        }
        assert_eq!(link.dalpha_rad, 0.0);
        // the file's angles read to the same doubles as the test machine's
        assert_eq!(link.theta_offset_rad, deg_to_rad(e[0]), "link {}", k + 1);
    }
    // issue 8: the paper's printed ranges read as the spans of its sweeps (joint 2 with its
    // zero at arm 1 horizontal: printed 4.68..-71.46 -> 94.68..18.54 here)
    let spans = [
        None,
        Some([18.54, 94.68]),
        None,
        Some([-70.92, 72.54]),
        None,
        Some([-88.02, 124.38]),
    ];
    for (k, s) in spans.iter().enumerate() {
        let got = m.sweep_deg(k + 1);
        match (got, s) {
            (None, None) => {}
            (Some(g), Some(e)) => {
                assert!(
                    (g[0] - e[0]).abs() < 1e-12 && (g[1] - e[1]).abs() < 1e-12,
                    "{g:?}"
                )
            }
            _ => panic!("link {}: sweep {got:?}, expected {s:?}", k + 1),
        }
    }
    // the reading: no zero of joint 2 holds both of the paper's joint-2 postures (0 in 3.5,
    // 90 in 3.3 and 3.6) inside a 76.14 deg span; the span read holds 90 (3.6 starts there)
    let printed = (-71.46_f64, 4.68_f64);
    assert!(printed.1 - printed.0 < 90.0);
    let span = m.sweep_deg(2).unwrap();
    assert!(span[0] <= 90.0 && 90.0 <= span[1]);
    // and the truth file of the paper's errors is the same arm with the same spans
    let truth = read_machine(&repo_dir("examples/truth/romer-paper-errors.toml")).unwrap();
    for k in 1..=6 {
        assert_eq!(truth.sweep_rad(k), m.sweep_rad(k), "link {k}");
        assert_eq!(
            truth.links()[k - 1].range_deg(),
            m.links()[k - 1].range_deg()
        );
    }
}

#[test]
fn example_machine_files_parse() {
    // every example file ending in .toml is a machine file (there may be none yet), except
    // the artefacts files of examples/artefacts
    let artefacts = repo_dir("examples/artefacts");
    for p in toml_files(&repo_dir("examples")) {
        if p.starts_with(&artefacts) {
            continue;
        }
        if let Err(e) = read_machine(&p) {
            panic!("{e}");
        }
    }
}

#[test]
fn example_artefacts_files_parse_in_pairs() {
    // each `X-truth.toml` (true positions, for simulation) has its `X.toml`: the same
    // artefacts without positions (for identification)
    let files = toml_files(&repo_dir("examples/artefacts"));
    let truths: Vec<&PathBuf> = files
        .iter()
        .filter(|p| p.to_string_lossy().ends_with("-truth.toml"))
        .collect();
    assert!(truths.len() >= 2, "{files:?}");
    for t in truths {
        let truth = read_artefacts(t).unwrap_or_else(|e| panic!("{e}"));
        truth.require_positions().unwrap_or_else(|e| panic!("{e}"));
        let plain_path = PathBuf::from(t.to_string_lossy().replace("-truth.toml", ".toml"));
        let plain = read_artefacts(&plain_path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            plain.artefacts,
            without_positions(&truth.artefacts),
            "{}",
            plain_path.display()
        );
        // the calibrated lengths are the distances between the true centres
        for l in &truth.artefacts.lengths {
            let [a, b] = l
                .between
                .map(|i| truth.artefacts.targets[i].position_mm.unwrap());
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            assert!(
                (d - l.length_mm).abs() < 1e-9,
                "{}: {d} vs {}",
                t.display(),
                l.length_mm
            );
        }
    }
}

// ---------------------------------------------------------------- the 7-axis arm

const ARM7: &str = "machines/arm7-2.5m.toml";
const ARM7_TRUTH: &str = "examples/truth/arm7-errors.toml";

/// The nominal geometry of the 7-axis file: (theta_offset_deg, d_mm, b_mm, a_mm, alpha_deg,
/// min_deg, max_deg) per link, the numbers of armcal's test machine `arm7_like()`.
#[rustfmt::skip]
const ARM7_LINKS: [[f64; 7]; 7] = [
    [0.0, 180.0, 0.0, 0.0, -90.0, -180.0, 180.0],
    [180.0, 0.0, 620.0, 0.0, -90.0, -100.0, 100.0],
    [0.0, 0.0, 0.0, 0.0, -90.0, -180.0, 180.0],
    [180.0, 0.0, 600.0, 60.0, -90.0, -150.0, 150.0],
    [0.0, 0.0, 0.0, 0.0, -90.0, -180.0, 180.0],
    [180.0, 0.0, 120.0, 0.0, -90.0, -120.0, 120.0],
    [0.0, 0.0, 0.0, 0.0, 0.0, -180.0, 180.0],
];

fn arm7() -> Machine {
    read_machine(&repo_dir(ARM7)).unwrap_or_else(|e| panic!("{e}"))
}

/// xorshift64*, uniform in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A posture inside the machine's ranges, rad.
    fn posture(&mut self, m: &Machine) -> Vec<f64> {
        m.links()
            .iter()
            .map(|l| l.min_rad + (l.max_rad - l.min_rad) * self.next())
            .collect()
    }
}

#[test]
fn arm7_file_holds_its_nominal_geometry() {
    let m = arm7();
    assert_eq!(m.dof(), 7);
    assert_eq!(*m.base(), armcal::machine::Pose::IDENTITY);
    assert_eq!(m.probe().tip_mm, [20.0, 0.0, 150.0]);
    assert_eq!(m.probe().ball_diameter_mm, 6.0);
    for (k, (l, e)) in m.links().iter().zip(ARM7_LINKS).enumerate() {
        let (lo, hi) = l.range_deg();
        assert_eq!(l.theta_offset_rad, deg_to_rad(e[0]), "link {}", k + 1);
        assert_eq!(
            (l.d_mm, l.b_mm, l.a_mm),
            (e[1], e[2], e[3]),
            "link {}",
            k + 1
        );
        assert_eq!(l.alpha_rad, deg_to_rad(e[4]), "link {}", k + 1);
        assert_eq!(
            (l.min_rad, l.max_rad),
            (deg_to_rad(e[5]), deg_to_rad(e[6])),
            "link {}",
            k + 1
        );
        assert!((lo - e[5]).abs() < 1e-12 && (hi - e[6]).abs() < 1e-12);
        assert_eq!(
            l.dalpha_rad,
            0.0,
            "link {}: the nominal file has no errors",
            k + 1
        );
    }
    // straight up at theta = 0: 180 + 620 + 600 + 120 + 150 mm high, the elbow offset (60)
    // and the probe's (20) against each other along X1
    let p = Chain::new(&m).fk(&[0.0; 7]);
    assert!(dist(p, [40.0, 0.0, 1670.0]) < 1e-9, "{p:?}");
}

#[test]
fn arm7_half_turn_of_a_joint_mirrors_the_tip_through_its_axis() {
    // turning joint k by 180 deg turns everything after it half round axis k: the tip goes to
    // its mirror image through the axis line (the geometric fact the paper's two-point method
    // rests on), for every joint and any posture
    let m = arm7();
    let chain = Chain::new(&m);
    let mut g = Rng(17);
    let mut checked = [0usize; 7];
    for _ in 0..200 {
        let q = g.posture(&m);
        let fr = chain.frames(&q);
        let p = nalgebra::Vector3::from(chain.fk(&q));
        for k in 0..7 {
            let l = &m.links()[k];
            let half = std::f64::consts::PI;
            let Some(qk) = [q[k] + half, q[k] - half]
                .into_iter()
                .find(|v| l.in_range(*v))
            else {
                continue;
            };
            let mut q2 = q.clone();
            q2[k] = qk;
            // axis k: Z_k through the origin of frame k (index k - 1)
            let (o, z) = (fr.origin[k], fr.rot[k].column(2).into_owned());
            let u = p - o;
            let mirror = o + 2.0 * u.dot(&z) * z - u;
            let p2 = nalgebra::Vector3::from(chain.fk(&q2));
            assert!(
                (p2 - mirror).norm() < 1e-9,
                "joint {}: {}",
                k + 1,
                (p2 - mirror).norm()
            );
            checked[k] += 1;
        }
    }
    assert!(checked.iter().all(|c| *c > 20), "{checked:?}");
}

#[test]
fn arm7_coaxial_flips_bring_the_tip_back_and_see_the_errors() {
    // at theta2 = 0 the joint-3 axis is the joint-1 axis; at theta6 = 0 the joint-7 axis is
    // the joint-5 axis. Half turns of both joints of such a pair cancel on the nominal arm; a
    // tilt of the second axis (dalpha_2, dalpha_6) shows.
    let m = arm7();
    let flips: [(&str, [f64; 7], [f64; 7], usize); 4] = [
        (
            "1 & 3",
            [0.0; 7],
            [180.0, 0.0, 180.0, 0.0, 0.0, 0.0, 0.0],
            2,
        ),
        (
            "1 & 3 (bent elbow)",
            [30.0, 0.0, -40.0, 70.0, 20.0, -50.0, 10.0],
            [-150.0, 0.0, 140.0, 70.0, 20.0, -50.0, 10.0],
            2,
        ),
        (
            "5 & 7",
            [0.0; 7],
            [0.0, 0.0, 0.0, 0.0, 180.0, 0.0, 180.0],
            6,
        ),
        (
            "5 & 7 (any arm posture)",
            [25.0, 60.0, -30.0, -80.0, -20.0, 0.0, 35.0],
            [25.0, 60.0, -30.0, -80.0, 160.0, 0.0, -145.0],
            6,
        ),
    ];
    for (what, q1, q2, k) in flips {
        for q in [q1, q2] {
            assert!(m.check_range(&q.map(deg_to_rad)).is_ok(), "{what}: {q:?}");
        }
        let chain = Chain::new(&m);
        let d = dist(chain.fk_deg(&q1), chain.fk_deg(&q2));
        assert!(d < 1e-9, "{what}: the nominal tip moves by {d} mm");
        let mut da = [0.0; 7];
        da[k - 1] = 1e-4;
        let chain = Chain::new(&m.with_dalpha_rad(&da).unwrap());
        let d = dist(chain.fk_deg(&q1), chain.fk_deg(&q2));
        assert!(
            d > 1e-2,
            "{what}: dalpha_{k} = 1e-4 rad moves the tip by only {d} mm"
        );
    }
}

#[test]
fn arm7_small_dalpha_moves_the_tip_as_the_convention_says() {
    // docs/conventions.md: to first order dP = dalpha_k X_(k+1) x (P - O_(k+1)), the
    // rotation about the line through frame k+1's origin along its X axis; for all 7 joints
    let m = arm7();
    let mut g = Rng(23);
    for _ in 0..20 {
        let q = g.posture(&m);
        let fr = Chain::new(&m).frames(&q);
        for k in 0..7 {
            let h = 1e-6;
            let mut da = [0.0; 7];
            da[k] = h;
            let plus = Chain::new(&m.with_dalpha_rad(&da).unwrap()).fk(&q);
            da[k] = -h;
            let minus = Chain::new(&m.with_dalpha_rad(&da).unwrap()).fk(&q);
            let numeric =
                (nalgebra::Vector3::from(plus) - nalgebra::Vector3::from(minus)) / (2.0 * h);
            let x = fr.rot[k + 1].column(0).into_owned();
            let predicted = x.cross(&(fr.tip - fr.origin[k + 1]));
            assert!(
                (numeric - predicted).norm() < 1e-5 * predicted.norm().max(1.0),
                "dalpha_{}: {numeric} vs {predicted}",
                k + 1
            );
            // and a positive dalpha_k turns Z_(k+1) from Y_k' towards Z_k (alpha = -90 deg)
            if ARM7_LINKS[k][4] == -90.0 {
                let mut da = [0.0; 7];
                da[k] = 1e-3;
                let f2 = Chain::new(&m.with_dalpha_rad(&da).unwrap()).frames(&q);
                let z_next = f2.rot[k + 1].column(2).into_owned();
                let z_k = fr.rot_theta[k].column(2).into_owned();
                assert!(
                    (z_next.dot(&z_k) - 1e-3_f64.sin()).abs() < 1e-12,
                    "dalpha_{}",
                    k + 1
                );
            }
        }
    }
}

#[test]
fn arm7_truth_file_has_an_error_in_every_parameter() {
    let nominal = arm7();
    let truth = read_machine(&repo_dir(ARM7_TRUTH)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(truth.dof(), 7);
    let within = |what: &str, d: f64, lo: f64, hi: f64| {
        assert!(
            (lo - 1e-9..=hi + 1e-9).contains(&d.abs()),
            "{what}: error {d} outside {lo}..{hi}"
        );
    };
    let (mut pos, mut neg) = (0, 0);
    let mut sign = |d: f64| {
        if d > 0.0 {
            pos += 1
        } else {
            neg += 1
        }
    };
    for (k, (t, n)) in truth.links().iter().zip(nominal.links()).enumerate() {
        let j = k + 1;
        let dt = rad_to_deg(t.theta_offset_rad - n.theta_offset_rad);
        within(&format!("link {j} theta_offset_deg"), dt, 0.01, 0.1);
        sign(dt);
        for (key, a, b) in [
            ("d_mm", t.d_mm, n.d_mm),
            ("b_mm", t.b_mm, n.b_mm),
            ("a_mm", t.a_mm, n.a_mm),
        ] {
            within(&format!("link {j} {key}"), a - b, 0.1, 0.5);
            sign(a - b);
        }
        assert_eq!(
            t.alpha_rad, n.alpha_rad,
            "link {j}: the twist error is in dalpha_deg"
        );
        within(
            &format!("link {j} dalpha_deg"),
            rad_to_deg(t.dalpha_rad),
            0.01,
            0.1,
        );
        sign(t.dalpha_rad);
        assert_eq!(t.range_deg(), n.range_deg(), "link {j}");
    }
    for i in 0..3 {
        let d = truth.probe().tip_mm[i] - nominal.probe().tip_mm[i];
        within(&format!("tip_mm[{i}]"), d, 0.1, 0.5);
        sign(d);
        within(
            &format!("base translation_mm[{i}]"),
            truth.base().translation_mm[i],
            0.1,
            0.5,
        );
        within(
            &format!("base rotation_deg[{i}]"),
            rad_to_deg(truth.base().rotation_rad[i]),
            0.01,
            0.1,
        );
    }
    assert_eq!(
        truth.probe().ball_diameter_mm,
        nominal.probe().ball_diameter_mm
    );
    assert!(
        pos >= 10 && neg >= 10,
        "mixed signs: {pos} positive, {neg} negative"
    );
    // the errors matter: the tip moves by millimetres, not micrometres
    let q = [10.0, 40.0, -20.0, 60.0, 15.0, -30.0, 45.0];
    let d = dist(
        Chain::new(&truth).fk_deg(&q),
        Chain::new(&nominal).fk_deg(&q),
    );
    assert!(d > 0.5 && d < 10.0, "{d} mm");
}
