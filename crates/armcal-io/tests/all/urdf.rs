//! `armcal_io::urdf` (issue 7): URDF chains imported as machines agree with the URDF's own
//! forward kinematics to 1e-9 mm, on hand-written fixtures (`tests/fixtures/issue7_*.urdf`)
//! and on the real Franka Panda of `shared/realdata/mukca`; bad chains are refused with
//! messages that name the joint and the line.
//!
//! The reference forward kinematics here is written independently of the conversion: its
//! own XML walk, 4x4 matrices in metres, `Rz(yaw) Ry(pitch) Rx(roll)` written out and
//! Rodrigues' formula for the joint rotations. Figures are printed with `--nocapture`.

use armcal::kinematics::Chain;
use armcal::machine::Machine;
use armcal_io::machine_toml::{read_machine, write_machine};
use armcal_io::poses::read_headerless_rad;
use armcal_io::urdf::{parse_urdf, read_urdf, PathJointKind, UrdfImport};
use armcal_io::FormatError;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use std::f64::consts::PI;
use std::io::Write as _;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// `<repo>/../shared/realdata/mukca`, if it is there.
pub(crate) fn mukca() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/realdata/mukca");
    if d.join("urdf/panda.urdf").is_file() {
        Some(d)
    } else {
        // the test harness captures println! and eprintln! of a passing test: write to
        // the real standard error, so that the skip shows in the normal output
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED (real data absent): {} is absent: the tests on the real Franka Panda are skipped (the MUKCa recordings live outside this repository: see the README, Real data)",
            d.display()
        );
        None
    }
}

// ---------------------------------------------------------------- reference kinematics

pub(crate) struct RefJoint {
    moving: bool,
    xyz_m: [f64; 3],
    rpy: [f64; 3],
    axis: [f64; 3],
}

fn nums(s: Option<&str>, default: [f64; 3]) -> [f64; 3] {
    match s {
        None => default,
        Some(s) => {
            let v: Vec<f64> = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        }
    }
}

type Attrs<'a> = (Option<&'a str>, Option<&'a str>, Option<&'a str>);

/// The `link`, `xyz` and `rpy` attributes of the first `tag` child of joint `j`.
fn el<'a>(j: &roxmltree::Node<'a, '_>, tag: &str) -> Option<Attrs<'a>> {
    j.children()
        .find(|c| c.has_tag_name(tag))
        .map(|c| (c.attribute("link"), c.attribute("xyz"), c.attribute("rpy")))
}

/// The joints from `base` to `tip`, base first, read directly from the XML.
pub(crate) fn ref_chain(text: &str, base: &str, tip: &str) -> Vec<RefJoint> {
    let doc = roxmltree::Document::parse(text).unwrap();
    let joints: Vec<roxmltree::Node> = doc
        .root_element()
        .children()
        .filter(|n| n.has_tag_name("joint"))
        .collect();
    let mut out = Vec::new();
    let mut cur = tip.to_string();
    while cur != base {
        let j = joints
            .iter()
            .find(|j| el(j, "child").unwrap().0 == Some(cur.as_str()))
            .unwrap();
        let (xyz, rpy) = el(j, "origin").map_or((None, None), |o| (o.1, o.2));
        out.push(RefJoint {
            moving: j.attribute("type") != Some("fixed"),
            xyz_m: nums(xyz, [0.0; 3]),
            rpy: nums(rpy, [0.0; 3]),
            axis: nums(el(j, "axis").and_then(|a| a.1), [1.0, 0.0, 0.0]),
        });
        cur = el(j, "parent").unwrap().0.unwrap().to_string();
    }
    out.reverse();
    out
}

fn homogeneous(r: Matrix3<f64>, t: [f64; 3]) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    m[(0, 3)] = t[0];
    m[(1, 3)] = t[1];
    m[(2, 3)] = t[2];
    m
}

fn rpy_matrix([r, p, y]: [f64; 3]) -> Matrix3<f64> {
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

fn rodrigues(axis: [f64; 3], q: f64) -> Matrix3<f64> {
    let k = Vector3::from(axis).normalize();
    let kx = Matrix3::new(0.0, -k.z, k.y, k.z, 0.0, -k.x, -k.y, k.x, 0.0);
    let (s, c) = q.sin_cos();
    Matrix3::identity() * c + kx * s + k * k.transpose() * (1.0 - c)
}

/// The tip link's origin in the base link's frame, mm.
pub(crate) fn ref_fk(chain: &[RefJoint], q: &[f64]) -> Vector3<f64> {
    let mut t = Matrix4::identity();
    let mut k = 0;
    for j in chain {
        t *= homogeneous(rpy_matrix(j.rpy), j.xyz_m);
        if j.moving {
            t *= homogeneous(rodrigues(j.axis, q[k]), [0.0; 3]);
            k += 1;
        }
    }
    assert_eq!(k, q.len());
    (t * Vector4::new(0.0, 0.0, 0.0, 1.0)).xyz() * 1000.0
}

/// xorshift64*, uniform in [0, 1).
pub(crate) struct Rng(pub(crate) u64);
impl Rng {
    pub(crate) fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    pub(crate) fn pose(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| (2.0 * self.next() - 1.0) * PI).collect()
    }
}

/// The largest distance between the machine's and the URDF's tip over `n` random poses.
fn worst_difference(m: &Machine, chain: &[RefJoint], n: usize, seed: u64) -> f64 {
    let c = Chain::new(m);
    let mut g = Rng(seed);
    let mut worst: f64 = 0.0;
    for _ in 0..n {
        let q = g.pose(m.dof());
        let p = Vector3::from(c.fk(&q));
        worst = worst.max((p - ref_fk(chain, &q)).norm());
    }
    worst
}

fn import(name: &str, base: &str, tip: &str) -> UrdfImport {
    read_urdf(&fixture(name), base, tip, 6.0).unwrap_or_else(|e| panic!("{e}"))
}

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armcal-io-urdf-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

// ---------------------------------------------------------------- exact conversion

const GOOD: [(&str, &str, &str, usize); 5] = [
    ("issue7_negative_axes.urdf", "base", "tip", 6),
    ("issue7_xy_axes.urdf", "base", "tip", 7),
    ("issue7_fixed_between.urdf", "world", "tip", 6),
    ("issue7_parallel.urdf", "base", "tip", 6),
    ("issue7_branch.urdf", "base", "tip", 6),
];

#[test]
fn fixtures_agree_with_the_urdf_chain() {
    let dir = tmp_dir("fixtures");
    for (seed, (name, base, tip, dof)) in GOOD.into_iter().enumerate() {
        let imp = import(name, base, tip);
        assert_eq!(imp.machine.dof(), dof, "{name}");
        assert_eq!(imp.machine.probe().ball_diameter_mm, 6.0);
        let text = std::fs::read_to_string(fixture(name)).unwrap();
        let chain = ref_chain(&text, base, tip);
        let worst = worst_difference(&imp.machine, &chain, 1000, seed as u64 + 1);
        // through the machine file: written, read back, the same
        let file = dir.join(name.replace(".urdf", ".toml"));
        write_machine(&file, &imp.machine, &imp.header_comment()).unwrap();
        let back = read_machine(&file).unwrap_or_else(|e| panic!("{e}"));
        let worst_file = worst_difference(&back, &chain, 1000, seed as u64 + 1);
        println!(
            "{name}: {dof} joints, worst tip difference over 1000 random poses {worst:.2e} mm \
             (from the written machine file {worst_file:.2e} mm)"
        );
        assert!(worst < 1e-9, "{name}: {worst} mm");
        assert!(worst_file < 1e-9, "{name}: {worst_file} mm");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn negative_axes_measure_the_angle_the_other_way() {
    // flipping every axis of the file is the same arm with every angle negated
    let text = std::fs::read_to_string(fixture("issue7_negative_axes.urdf")).unwrap();
    let flipped = text
        .lines()
        .map(|l| match l.trim().strip_prefix("<axis xyz=\"") {
            Some(rest) => {
                let v: Vec<String> = rest
                    .trim_end_matches("\"/>")
                    .split_whitespace()
                    .map(|x| format!("{}", -x.parse::<f64>().unwrap()))
                    .collect();
                format!("    <axis xyz=\"{}\"/>", v.join(" "))
            }
            None => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert_ne!(text, flipped);
    let p = Path::new("flipped.urdf");
    let a = parse_urdf(p, &text, "base", "tip", 0.0).unwrap().machine;
    let b = parse_urdf(p, &flipped, "base", "tip", 0.0).unwrap().machine;
    let (ca, cb) = (Chain::new(&a), Chain::new(&b));
    let mut g = Rng(5);
    for _ in 0..100 {
        let q = g.pose(6);
        let neg: Vec<f64> = q.iter().map(|x| -x).collect();
        let d = (Vector3::from(ca.fk(&q)) - Vector3::from(cb.fk(&neg))).norm();
        assert!(d < 1e-9, "{d}");
    }
}

#[test]
fn parallel_axes_have_no_twist_and_antiparallel_a_half_turn() {
    let m = import("issue7_parallel.urdf", "base", "tip").machine;
    let alpha: Vec<f64> = m.links().iter().map(|l| l.alpha_rad.to_degrees()).collect();
    // joints 2, 3, 4 parallel; 4 -> 5 perpendicular; 5 -> 6 antiparallel; the last link 0
    assert_eq!(alpha[1], 0.0, "{alpha:?}");
    assert_eq!(alpha[2], 0.0, "{alpha:?}");
    assert!((alpha[3].abs() - 90.0).abs() < 1e-12, "{alpha:?}");
    assert_eq!(alpha[4], 180.0, "{alpha:?}");
    assert_eq!(alpha[5], 0.0, "{alpha:?}");
    // the UR-like arm lengths between parallel axes, 425 and 392.2 mm, lie in the plane
    // perpendicular to the axes (psi = 0 leaves them along X or Y of the turned frame)
    let l = m.links();
    assert!(
        (l[1].a_mm.hypot(l[1].b_mm) - 425.0).abs() < 1e-9,
        "{:?}",
        l[1]
    );
    assert!(
        (l[2].a_mm.hypot(l[2].b_mm) - 392.2).abs() < 1e-9,
        "{:?}",
        l[2]
    );
    // the antiparallel pair: joint 6 turns about -Z5 through the point 100 mm along it
    assert_eq!(l[4].d_mm, 100.0);
}

#[test]
fn fixed_joints_fold_into_base_links_and_tip() {
    let imp = import("issue7_fixed_between.urdf", "world", "tip");
    let kinds: Vec<(&str, PathJointKind, Option<usize>)> = imp
        .path_joints
        .iter()
        .map(|j| (j.name.as_str(), j.kind, j.link))
        .collect();
    use PathJointKind::{Fixed, Revolute};
    assert_eq!(
        kinds,
        vec![
            ("world_to_stand", Fixed, None),
            ("stand_to_l0", Fixed, None),
            ("j1", Revolute, Some(1)),
            ("j2", Revolute, Some(2)),
            ("j3", Revolute, Some(3)),
            ("l3_to_l3a", Fixed, None),
            ("l3a_to_l3b", Fixed, None),
            ("j4", Revolute, Some(4)),
            ("j5", Revolute, Some(5)),
            ("j6", Revolute, Some(6)),
            ("l6_to_flange", Fixed, None),
            ("flange_to_tip", Fixed, None),
        ]
    );
    assert_eq!(imp.joint_names(), ["j1", "j2", "j3", "j4", "j5", "j6"]);
    // the base pose is frame 1: joint 1's frame in the world, two fixed joints up
    let text = std::fs::read_to_string(fixture("issue7_fixed_between.urdf")).unwrap();
    let chain = ref_chain(&text, "world", "l0");
    let mut t = Matrix4::identity();
    for j in &chain {
        t *= homogeneous(rpy_matrix(j.rpy), j.xyz_m);
    }
    let o1 = (t * Vector4::new(0.0, 0.0, 0.15, 1.0)).xyz() * 1000.0;
    let b = imp.machine.base();
    assert!(
        (Vector3::from(b.translation_mm) - o1).norm() < 1e-9,
        "{b:?}"
    );
    let z1 = t.fixed_view::<3, 3>(0, 0) * Vector3::z();
    let bz = b.rotation() * Vector3::z();
    assert!((bz - z1).norm() < 1e-14);
    let h = imp.header_comment();
    assert!(
        h.contains("joint `l3a_to_l3b` (line 55): fixed, folded"),
        "{h}"
    );
    assert!(h.contains("joint `j4` (line 60): link 4 (revolute)"), "{h}");
}

#[test]
fn branches_off_the_path_are_ignored() {
    let imp = import("issue7_branch.urdf", "base", "tip");
    let names: Vec<&str> = imp.path_joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["j1", "j2", "j3", "j4", "j5", "j6", "to_tip"]);
    assert_eq!(imp.path_joints[0].kind, PathJointKind::Continuous);
    let (lo, hi) = imp.machine.links()[0].range_deg();
    assert_eq!((lo, hi), (-180.0, 180.0));
    let (lo, hi) = imp.machine.links()[1].range_deg();
    assert!((lo + 2f64.to_degrees()).abs() < 1e-12 && (hi - 2f64.to_degrees()).abs() < 1e-12);
    assert!(imp
        .header_comment()
        .contains("continuous: range -180..180 deg"));
    // the name says where the chain runs
    assert_eq!(imp.machine.name(), "branch: base -> tip");
    // a chain from an intermediate link works too (the camera branch is off it)
    let text = std::fs::read_to_string(fixture("issue7_branch.urdf")).unwrap();
    let e = parse_urdf(Path::new("b.urdf"), &text, "l2", "tip", 0.0).unwrap_err();
    assert!(e.to_string().contains("has 4 moving joints"), "{e}");
}

// ---------------------------------------------------------------- the real Panda

#[test]
fn panda_matches_its_urdf_and_the_readme_figure() {
    let Some(d) = mukca() else { return };
    let urdf = d.join("urdf/panda.urdf");
    let imp = read_urdf(&urdf, "panda_link0", "ball_link", 0.0).unwrap_or_else(|e| panic!("{e}"));
    let m = &imp.machine;
    assert_eq!(m.dof(), 7);
    assert_eq!(
        imp.joint_names(),
        (1..=7)
            .map(|k| format!("panda_joint{k}"))
            .collect::<Vec<_>>()
    );
    // the Panda's well-known geometry comes out exactly: the twists are quarter turns, the
    // lengths the URDF's to the last digit (333, 316, 82.5, 384, 88 mm)
    let alpha: Vec<f64> = m.links().iter().map(|l| l.alpha_rad).collect();
    let h = std::f64::consts::FRAC_PI_2;
    assert_eq!(alpha, [-h, h, h, -h, h, h, 0.0]);
    assert_eq!(m.base().translation_mm, [0.0, 0.0, 333.0]);
    assert_eq!(m.base().rotation_rad, [0.0; 3]);
    let l = m.links();
    assert_eq!(
        (l[1].b_mm, l[2].a_mm, l[3].b_mm, l[3].a_mm, l[5].a_mm),
        (-316.0, 82.5, 384.0, -82.5, 88.0)
    );
    // joint limits, radians -> degrees exactly
    let l4 = m.links()[3];
    assert_eq!((l4.min_rad, l4.max_rad), (-3.0718, -0.0698));
    let text = std::fs::read_to_string(&urdf).unwrap();
    let chain = ref_chain(&text, "panda_link0", "ball_link");
    let worst = worst_difference(m, &chain, 2000, 77);
    // the README's check: the first row of front/hole_0.csv
    let q = read_headerless_rad(&d.join("data/panda_7/front/hole_0.csv"), 7).unwrap();
    let p = Chain::new(m).fk(&q[0]);
    println!(
        "panda.urdf panda_link0 -> ball_link: worst tip difference over 2000 random poses \
         {worst:.2e} mm; front/hole_0.csv row 1 -> ({:.4}, {:.4}, {:.4}) mm (README: 570.793, \
         -24.763, 23.189)",
        p[0], p[1], p[2]
    );
    assert!(worst < 1e-9, "{worst} mm");
    let readme = [570.793, -24.763, 23.189];
    for (a, b) in p.iter().zip(readme) {
        assert!((a - b).abs() < 5e-4, "{p:?} vs {readme:?}");
    }
    // and every recorded row agrees with the URDF chain
    for (file, rows) in [
        ("front/hole_0.csv", 31),
        ("front/hole_1.csv", 30),
        ("right/hole_0.csv", 29),
        ("right/hole_1.csv", 30),
    ] {
        let q = read_headerless_rad(&d.join("data/panda_7").join(file), 7).unwrap();
        assert_eq!(q.len(), rows, "{file}");
        let c = Chain::new(m);
        for row in &q {
            let diff = (Vector3::from(c.fk(row)) - ref_fk(&chain, row)).norm();
            assert!(diff < 1e-9, "{file}: {diff}");
        }
    }
    let e = read_headerless_rad(&d.join("data/panda_7/front/hole_0.csv"), 6).unwrap_err();
    assert!(e.to_string().contains("expected 6 joint angles"), "{e}");
    assert_eq!(e.location().unwrap().line, Some(1));
}

// ---------------------------------------------------------------- refusals

fn refused(name: &str, base: &str, tip: &str) -> (String, Option<usize>, Option<String>) {
    let e = read_urdf(&fixture(name), base, tip, 0.0).unwrap_err();
    located(e)
}

fn refused_text(text: &str, base: &str, tip: &str) -> (String, Option<usize>, Option<String>) {
    located(parse_urdf(Path::new("x.urdf"), text, base, tip, 0.0).unwrap_err())
}

fn located(e: FormatError) -> (String, Option<usize>, Option<String>) {
    let loc = e.location().cloned().unwrap_or_default();
    (e.to_string(), loc.line, loc.column)
}

#[test]
fn prismatic_floating_planar_are_refused_by_name() {
    let (e, line, _) = refused("issue7_prismatic.urdf", "base", "tip");
    assert!(
        e.contains("joint `slide` on the chain from `base` to `tip` is prismatic")
            && e.contains("revolute"),
        "{e}"
    );
    assert_eq!(line, Some(28), "{e}");
    assert!(e.contains("issue7_prismatic.urdf, line 28"), "{e}");
    let text = std::fs::read_to_string(fixture("issue7_prismatic.urdf")).unwrap();
    for kind in ["floating", "planar"] {
        let t = text.replace("type=\"prismatic\"", &format!("type=\"{kind}\""));
        let (e, line, _) = refused_text(&t, "base", "tip");
        assert!(
            e.contains(&format!(
                "joint `slide` on the chain from `base` to `tip` is {kind}"
            )),
            "{e}"
        );
        assert_eq!(line, Some(28));
    }
    let t = text.replace("type=\"prismatic\"", "type=\"screw\"");
    let (e, _, _) = refused_text(&t, "base", "tip");
    assert!(
        e.contains("joint `slide` has the unknown type `screw`"),
        "{e}"
    );
    // the same joint off the path does not matter: the chain up to l2 has only 2 joints
    let (e, _, _) = refused("issue7_prismatic.urdf", "base", "l2");
    assert!(e.contains("has 2 moving joints (`j1`, `j2`)"), "{e}");
}

#[test]
fn joint_count_must_be_six_or_seven() {
    let (e, line, _) = refused("issue7_five_joints.urdf", "base", "tip");
    assert!(
        e.contains(
            "the chain from `base` to `tip` has 5 moving joints (`j1`, `j2`, `j3`, `j4`, `j5`): \
             an armcal machine has 6 or 7"
        ),
        "{e}"
    );
    assert_eq!(line, None);
    let (e, _, _) = refused("issue7_five_joints.urdf", "base", "base");
    assert!(e.contains("has 0 moving joints: "), "{e}");
}

#[test]
fn unknown_links_are_named() {
    let (e, _, _) = refused("issue7_negative_axes.urdf", "base", "nosuch");
    assert!(
        e.contains("--tip: the file has no link named `nosuch`") && e.contains("`l3`"),
        "{e}"
    );
    let (e, _, _) = refused("issue7_negative_axes.urdf", "world", "tip");
    assert!(
        e.contains("--base: the file has no link named `world`"),
        "{e}"
    );
    // a base that is not above the tip
    let (e, _, _) = refused("issue7_branch.urdf", "camera", "tip");
    assert!(
        e.contains("link `camera` (--base) is not on the way from link `tip` (--tip) to the root")
            && e.contains("`tip` <- `l6` <- `l5` <- `l4` <- `l3` <- `l2` <- `l1` <- `base`"),
        "{e}"
    );
}

#[test]
fn malformed_xml_is_located() {
    let (e, line, col) = refused("issue7_malformed.urdf", "base", "l1");
    assert!(e.contains("not well-formed XML"), "{e}");
    assert!(e.contains("origin") && e.contains("joint"), "{e}");
    assert_eq!(line, Some(14), "{e}");
    assert!(col.is_some());
    let (e, line, _) = refused_text("<robot>\n<link name=\"a\">\n</robot>", "a", "a");
    assert!(e.contains("not well-formed XML") && line == Some(3), "{e}");
    let (e, line, _) = refused_text("\n<model name=\"x\"/>", "a", "b");
    assert!(e.contains("the root element is <model>"), "{e}");
    assert_eq!(line, Some(2));
}

#[test]
fn mimic_is_refused() {
    let (e, line, _) = refused("issue7_mimic.urdf", "base", "l6");
    assert!(
        e.contains("joint `j6` on the chain from `base` to `l6` mimics joint `j5`"),
        "{e}"
    );
    assert_eq!(line, Some(52));
}

#[test]
fn bad_values_are_located() {
    let text = std::fs::read_to_string(fixture("issue7_negative_axes.urdf")).unwrap();
    // line 21: <origin xyz="0.05 0 0.1" rpy="-1.57... 0 0"/> of j2
    let t = text.replace("xyz=\"0.05 0 0.1\"", "xyz=\"0.05 zero 0.1\"");
    let (e, line, col) = refused_text(&t, "base", "tip");
    assert!(
        e.contains("joint `j2`: <origin xyz>: `zero` is not a finite number"),
        "{e}"
    );
    assert_eq!((line, col.as_deref()), (Some(21), Some("18")), "{e}");
    let t = text.replace("xyz=\"0.05 0 0.1\"", "xyz=\"0.05 0\"");
    let (e, _, _) = refused_text(&t, "base", "tip");
    assert!(e.contains("must be three numbers (metres)"), "{e}");
    let t = text.replace("<axis xyz=\"0 -1 0\"/>", "<axis xyz=\"0 0 0\"/>");
    let (e, line, _) = refused_text(&t, "base", "tip");
    assert!(e.contains("joint `j2`: the axis is zero"), "{e}");
    assert_eq!(line, Some(24));
    let t = text.replace(
        "<limit lower=\"-2\" upper=\"2\" effort=\"1\" velocity=\"1\"/>",
        "<limit lower=\"2\" upper=\"-2\"/>",
    );
    let (e, line, _) = refused_text(&t, "base", "tip");
    assert!(
        e.contains("joint `j2`: <limit> lower = 2 is greater than upper = -2"),
        "{e}"
    );
    assert_eq!(line, Some(25));
    let t = text.replace(
        "<limit lower=\"-2\" upper=\"2\" effort=\"1\" velocity=\"1\"/>",
        "",
    );
    let (e, line, _) = refused_text(&t, "base", "tip");
    assert!(e.contains("revolute joint `j2` has no <limit"), "{e}");
    assert_eq!(line, Some(20));
    // beyond the +-360 deg of the machine file the import writes: refused at the attribute
    // (issue 10; before, only the library's ten-turn limit applied, at the joint)
    let t = text.replace("upper=\"2\"", "upper=\"1e9\"");
    let (e, line, _) = refused_text(&t, "base", "tip");
    assert!(
        e.contains("joint `j2`: <limit upper> 1000000000 rad") && e.contains("+-360 deg"),
        "{e}"
    );
    assert_eq!(line, Some(25));
    // a link defined twice, a joint without a child
    let t = text.replace("<link name=\"l2\"/>", "<link name=\"l1\"/>");
    let (e, line, _) = refused_text(&t, "base", "tip");
    assert!(
        e.contains("link `l1` is defined twice (first at line 6)"),
        "{e}"
    );
    assert_eq!(line, Some(7));
    let t = text.replace("<child link=\"l3\"/>", "");
    let (e, _, _) = refused_text(&t, "base", "tip");
    assert!(e.contains("joint `j3` has no <child> element"), "{e}");
    // two parents of one link
    let t = text.replace(
        "</robot>",
        "<joint name=\"extra\" type=\"fixed\"><parent link=\"base\"/><child link=\"l4\"/></joint>\n</robot>",
    );
    let (e, _, _) = refused_text(&t, "base", "tip");
    assert!(
        e.contains("link `l4` is the child of two joints, `j4` (line 34) and `extra`"),
        "{e}"
    );
}
