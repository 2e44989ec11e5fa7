//! `armcal import urdf` end to end (issue 7): the real Franka Panda URDF of
//! `shared/realdata/mukca` becomes a machine file whose forward kinematics gives the
//! README's check figure, and bad input gets exit code 2 and a message that names the
//! problem.

use super::common::{armcal, root, s};
use std::io::Write as _;
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armcal-import-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `<repo>/../shared/realdata/mukca`, if it is there.
fn mukca() -> Option<PathBuf> {
    let d = root().join("../shared/realdata/mukca");
    if d.join("urdf/panda.urdf").is_file() {
        Some(d)
    } else {
        // the test harness captures println! and eprintln! of a passing test: write to
        // the real standard error, so that the skip shows in the normal output
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED (real data absent): {} is absent: the import of the real Franka Panda is not tested (the MUKCa recordings live outside this repository: see the README, Real data)",
            d.display()
        );
        None
    }
}

const FIXTURES: &str = "crates/armcal-io/tests/fixtures";

/// Runs a command that must fail with exit code 2; returns stderr.
fn bad_input(args: &[&str]) -> String {
    let o = armcal(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "armcal {args:?}: {err}");
    assert!(o.stdout.is_empty() || !err.is_empty());
    err
}

#[test]
fn panda_urdf_becomes_a_machine_file() {
    let Some(d) = mukca() else { return };
    let dir = tmp("panda");
    let out = dir.join("panda.toml");
    let urdf = d.join("urdf/panda.urdf");
    let o = armcal(&[
        "import",
        "urdf",
        s(&urdf),
        "--base",
        "panda_link0",
        "--tip",
        "ball_link",
        "--ball-diameter-mm",
        "10",
        "--output",
        s(&out),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("7 joints"), "{stdout}");
    assert!(stdout.contains("panda_joint7"), "{stdout}");
    assert!(
        stdout.contains("fixed joints folded in: panda_joint8, panda_hand_joint"),
        "{stdout}"
    );

    // read back through the library and compare with the README's figure
    let m = armcal_io::machine_toml::read_machine(&out).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.dof(), 7);
    assert_eq!(m.probe().ball_diameter_mm, 10.0);
    let q =
        armcal_io::poses::read_headerless_rad(&d.join("data/panda_7/front/hole_0.csv"), 7).unwrap();
    let p = armcal::kinematics::Chain::new(&m).fk(&q[0]);
    let readme = [570.793, -24.763, 23.189];
    for (a, b) in p.iter().zip(readme) {
        assert!((a - b).abs() < 5e-4, "{p:?} vs {readme:?}");
    }
    // and it is the machine the library imports, to the last bit of the text round trip
    let lib = armcal_io::urdf::read_urdf(&urdf, "panda_link0", "ball_link", 10.0).unwrap();
    let c = armcal::kinematics::Chain::new(&lib.machine);
    for row in &q {
        let a = armcal::kinematics::Chain::new(&m).fk(row);
        let b = c.fk(row);
        let diff = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        assert!(diff < 1e-9, "{diff}");
    }

    // `armcal fk` takes the written file with degrees in a pose file
    let poses = dir.join("poses.csv");
    let mut text = String::from(
        "id,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,theta7_deg\nrow1",
    );
    for v in &q[0] {
        text.push_str(&format!(",{}", v.to_degrees()));
    }
    text.push('\n');
    std::fs::write(&poses, text).unwrap();
    let o = armcal(&["fk", "--machine", s(&out), "--angles", s(&poses)]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("570.793") && stdout.contains("-24.763") && stdout.contains("23.18"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn fixture_import_round_trips() {
    let dir = tmp("fixture");
    let out = dir.join("m.toml");
    let urdf = format!("{FIXTURES}/issue7_fixed_between.urdf");
    let o = armcal(&[
        "import",
        "urdf",
        &urdf,
        "--base",
        "world",
        "--tip",
        "tip",
        "--output",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("# Imported by `armcal import urdf` from issue7_fixed_between.urdf"));
    assert!(
        text.contains("joint `l3_to_l3a` (line 50): fixed, folded"),
        "{text}"
    );
    let m = armcal_io::machine_toml::read_machine(&out).unwrap();
    assert_eq!(m.dof(), 6);
    assert_eq!(m.probe().ball_diameter_mm, 0.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_urdf_input_exits_2_with_a_message() {
    let dir = tmp("bad");
    let out = dir.join("m.toml");
    let o = s(&out);
    let fx = |name: &str| format!("{FIXTURES}/{name}");

    let e = bad_input(&[
        "import",
        "urdf",
        &fx("issue7_prismatic.urdf"),
        "--base",
        "base",
        "--tip",
        "tip",
        "--output",
        o,
    ]);
    assert!(
        e.contains("issue7_prismatic.urdf, line 28")
            && e.contains("joint `slide` on the chain from `base` to `tip` is prismatic"),
        "{e}"
    );
    let e = bad_input(&[
        "import",
        "urdf",
        &fx("issue7_five_joints.urdf"),
        "--base",
        "base",
        "--tip",
        "tip",
        "--output",
        o,
    ]);
    assert!(e.contains("has 5 moving joints"), "{e}");
    let e = bad_input(&[
        "import",
        "urdf",
        &fx("issue7_negative_axes.urdf"),
        "--base",
        "base",
        "--tip",
        "no_such_link",
        "--output",
        o,
    ]);
    assert!(e.contains("no link named `no_such_link`"), "{e}");
    let e = bad_input(&[
        "import",
        "urdf",
        &fx("issue7_malformed.urdf"),
        "--base",
        "base",
        "--tip",
        "l1",
        "--output",
        o,
    ]);
    assert!(
        e.contains("issue7_malformed.urdf, line 14") && e.contains("not well-formed XML"),
        "{e}"
    );
    let e = bad_input(&[
        "import",
        "urdf",
        &fx("issue7_mimic.urdf"),
        "--base",
        "base",
        "--tip",
        "l6",
        "--output",
        o,
    ]);
    assert!(e.contains("mimics joint `j5`"), "{e}");
    let e = bad_input(&[
        "import",
        "urdf",
        &fx("missing.urdf"),
        "--base",
        "a",
        "--tip",
        "b",
        "--output",
        o,
    ]);
    assert!(e.contains("missing.urdf"), "{e}");
    let e = bad_input(&[
        "import",
        "urdf",
        &fx("issue7_branch.urdf"),
        "--base",
        "base",
        "--tip",
        "tip",
        "--ball-diameter-mm=-1",
        "--output",
        o,
    ]);
    assert!(e.contains("not a finite number >= 0"), "{e}");
    // nothing was written by any of them
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).ok();
}
