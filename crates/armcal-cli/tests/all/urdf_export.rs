//! `armcal export urdf` and `armcal export dh` end to end (issue 20): the real Franka Panda
//! imported, identified from its `front` recordings, exported into its own URDF, imported
//! again: the same forward kinematics on the recorded postures; refusals exit 2 with the
//! place; an output that is an input is refused and nothing is written.

use super::common::{armcal, root, s};
use std::path::{Path, PathBuf};
use std::process::Output;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armcal-export-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn fails(o: &Output, code: i32) -> String {
    assert_eq!(
        o.status.code(),
        Some(code),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn mukca() -> Option<PathBuf> {
    let d = root().join("../shared/realdata/mukca");
    if d.join("urdf/panda.urdf").is_file() {
        Some(d)
    } else {
        println!(
            "NOTICE: {} is absent: the export of the real Franka Panda is not tested",
            d.display()
        );
        None
    }
}

/// The `x_mm,y_mm,z_mm` of an `armcal fk` output.
fn xyz(csv: &Path) -> Vec<[f64; 3]> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (x, y, z) = (col("x_mm"), col("y_mm"), col("z_mm"));
    lines
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|c| c.parse().unwrap_or(f64::NAN))
                .collect();
            [v[x], v[y], v[z]]
        })
        .collect()
}

/// The recorded postures (rad, headerless) as a pose file in degrees.
fn poses_deg(log: &Path, out: &Path) {
    let text = std::fs::read_to_string(log).unwrap();
    let mut s = String::new();
    let mut n = 0;
    for l in text.lines().filter(|l| !l.trim().is_empty()) {
        let v: Vec<f64> = l.split(',').map(|c| c.trim().parse().unwrap()).collect();
        if n == 0 {
            n = v.len();
            let h: Vec<String> = (1..=n).map(|k| format!("theta{k}_deg")).collect();
            s.push_str(&h.join(","));
            s.push('\n');
        }
        let d: Vec<String> = v.iter().map(|r| format!("{}", r.to_degrees())).collect();
        s.push_str(&d.join(","));
        s.push('\n');
    }
    std::fs::write(out, s).unwrap();
}

#[test]
fn panda_identify_export_import_gives_the_same_fk() {
    let Some(m) = mukca() else { return };
    let d = tmp("panda");
    let urdf = m.join("urdf/panda.urdf");
    let (nominal, ident, calibrated) = (
        d.join("panda.toml"),
        d.join("front.toml"),
        d.join("panda_calibrated.urdf"),
    );
    ok(&armcal(&[
        "import",
        "urdf",
        s(&urdf),
        "--base",
        "panda_link0",
        "--tip",
        "ball_link",
        "--output",
        s(&nominal),
    ]));
    let art = d.join("sockets.toml");
    std::fs::write(
        &art,
        "[[nest]]\nname = \"hole_0\"\n[[nest]]\nname = \"hole_1\"\n[[length]]\nbetween = [\"hole_0\", \"hole_1\"]\nlength_mm = 50.0\nstd_mm = 0.05\n",
    )
    .unwrap();
    let j0 = format!("hole_0={}", s(&m.join("data/panda_7/front/hole_0.csv")));
    let j1 = format!("hole_1={}", s(&m.join("data/panda_7/front/hole_1.csv")));
    ok(&armcal(&[
        "identify",
        "--machine",
        s(&nominal),
        "--artefacts",
        s(&art),
        "--joint-log",
        &j0,
        "--joint-log",
        &j1,
        "--output",
        s(&d.join("front.json")),
        "--write-machine",
        s(&ident),
    ]));
    let table = d.join("changes.csv");
    let out = ok(&armcal(&[
        "export",
        "urdf",
        "--machine",
        s(&ident),
        "--urdf",
        s(&urdf),
        "--base",
        "panda_link0",
        "--tip",
        "ball_link",
        "--output",
        s(&calibrated),
        "--table",
        s(&table),
    ]));
    assert!(out.contains("joint origins rewritten"), "{out}");
    assert!(out.contains("<origin xyz=\""), "{out}");
    let t = std::fs::read_to_string(&table).unwrap();
    assert!(t.starts_with("joint,line,role,old_x_m"), "{t}");
    // import the export again, and compare FK on every recorded posture of both positions
    let back = d.join("back.toml");
    ok(&armcal(&[
        "import",
        "urdf",
        s(&calibrated),
        "--base",
        "panda_link0",
        "--tip",
        "ball_link",
        "--output",
        s(&back),
    ]));
    let mut worst: f64 = 0.0;
    let mut rows = 0;
    for pos in ["front", "right"] {
        for hole in ["hole_0", "hole_1"] {
            let poses = d.join(format!("{pos}-{hole}.csv"));
            poses_deg(&m.join(format!("data/panda_7/{pos}/{hole}.csv")), &poses);
            let (a, b) = (d.join("a.csv"), d.join("b.csv"));
            ok(&armcal(&[
                "fk",
                "--machine",
                s(&ident),
                "--angles",
                s(&poses),
                "--output",
                s(&a),
            ]));
            ok(&armcal(&[
                "fk",
                "--machine",
                s(&back),
                "--angles",
                s(&poses),
                "--output",
                s(&b),
            ]));
            for (p, q) in xyz(&a).iter().zip(xyz(&b)) {
                let e =
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                worst = worst.max(if e.is_finite() { e } else { f64::INFINITY });
                rows += 1;
            }
        }
    }
    println!(
        "export urdf: Panda identified from front, exported, imported again: {rows} recorded \
         postures, worst FK difference {worst:.3e} mm"
    );
    assert!(rows > 100);
    // 1e-9 mm: the bound (the machine files and the URDF carry full precision)
    assert!(worst < 1e-9, "{worst}");

    // the DH table, both formats
    let csv = d.join("dh.csv");
    ok(&armcal(&[
        "export",
        "dh",
        "--machine",
        s(&ident),
        "--output",
        s(&csv),
    ]));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("link,theta_offset_deg,d_mm,b_mm,a_mm,alpha_deg,dalpha_deg"));
    assert_eq!(text.lines().count(), 8);
    let json = d.join("dh.json");
    ok(&armcal(&[
        "export",
        "dh",
        "--machine",
        s(&ident),
        "--output",
        s(&json),
        "--format",
        "json",
    ]));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(j["links"].as_array().map(|a| a.len()), Some(7));

    // refusals: the 7-axis arm CMM is not this chain (exit 2, the machine file's line)
    let e = fails(
        &armcal(&[
            "export",
            "urdf",
            "--machine",
            "machines/arm7-2.5m.toml",
            "--urdf",
            s(&urdf),
            "--base",
            "panda_link0",
            "--tip",
            "ball_link",
            "--output",
            s(&d.join("x.urdf")),
        ]),
        2,
    );
    assert!(e.contains("machines/arm7-2.5m.toml, line "), "{e}");
    assert!(e.contains("not imported from this chain"), "{e}");
    assert!(e.contains("`panda: panda_link0 -> ball_link`"), "{e}");
    assert!(!d.join("x.urdf").exists());
    // a 6-axis machine: the joint count
    let e = fails(
        &armcal(&[
            "export",
            "urdf",
            "--machine",
            "machines/romer-infinite-2.0.toml",
            "--urdf",
            s(&urdf),
            "--base",
            "panda_link0",
            "--tip",
            "ball_link",
            "--output",
            s(&d.join("x.urdf")),
        ]),
        2,
    );
    assert!(e.contains("has 6 joints"), "{e}");
    // output safety: the output may not be the URDF read, nor the table the machine (a
    // writable copy: the shared data are read-only, which is refused for another reason)
    let urdf = d.join("original.urdf");
    std::fs::write(&urdf, std::fs::read(m.join("urdf/panda.urdf")).unwrap()).unwrap();
    let before = std::fs::read(&urdf).unwrap();
    let e = fails(
        &armcal(&[
            "export",
            "urdf",
            "--machine",
            s(&ident),
            "--urdf",
            s(&urdf),
            "--base",
            "panda_link0",
            "--tip",
            "ball_link",
            "--output",
            s(&urdf),
        ]),
        2,
    );
    assert!(e.contains("--urdf") || e.contains("input"), "{e}");
    assert_eq!(std::fs::read(&urdf).unwrap(), before);
    let mbefore = std::fs::read(&ident).unwrap();
    let e = fails(
        &armcal(&[
            "export",
            "urdf",
            "--machine",
            s(&ident),
            "--urdf",
            s(&urdf),
            "--base",
            "panda_link0",
            "--tip",
            "ball_link",
            "--output",
            s(&d.join("y.urdf")),
            "--table",
            s(&ident),
        ]),
        2,
    );
    assert!(e.contains("input"), "{e}");
    assert_eq!(std::fs::read(&ident).unwrap(), mbefore);
    assert!(!d.join("y.urdf").exists(), "all or none");
}

#[test]
fn a_base_change_at_the_root_is_refused_with_exit_2() {
    // a machine file whose base pose is moved: the fixture chain's base link is its root
    let d = tmp("base");
    let urdf = root().join("crates/armcal-io/tests/fixtures/issue7_xy_axes.urdf");
    let m = d.join("m.toml");
    ok(&armcal(&[
        "import",
        "urdf",
        s(&urdf),
        "--base",
        "base",
        "--tip",
        "tip",
        "--output",
        s(&m),
    ]));
    let text = std::fs::read_to_string(&m).unwrap();
    // the base's translation line replaced (the import writes one, under [base])
    let moved: String = text
        .lines()
        .map(|l| {
            if l.starts_with("translation_mm = ") {
                "translation_mm = [12.5, -3.0, 7.0]".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&m, moved).unwrap();
    let e = fails(
        &armcal(&[
            "export",
            "urdf",
            "--machine",
            s(&m),
            "--urdf",
            s(&urdf),
            "--base",
            "base",
            "--tip",
            "tip",
            "--output",
            s(&d.join("out.urdf")),
        ]),
        2,
    );
    assert!(e.contains("issue7_xy_axes.urdf, line "), "{e}");
    assert!(
        e.contains("is this file's root") && e.contains("world-to-base"),
        "{e}"
    );
    assert!(!d.join("out.urdf").exists());
}
