//! The `armcal` program end to end: the chain plan -> simulate -> calibrate -> verify, the
//! JSON keys other tools rely on, and what bad input gets (message, location, exit code, no
//! damage to existing outputs).

use super::common::{armcal, root, s};
use std::path::{Path, PathBuf};

fn ok(args: &[&str]) -> String {
    let o = armcal(args);
    assert!(
        o.status.success(),
        "armcal {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs a command that must fail; returns (exit code, stderr).
fn fails(args: &[&str]) -> (i32, String) {
    let o = armcal(args);
    assert!(!o.status.success(), "armcal {args:?} should have failed");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armcal-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text.trim()).expect("valid JSON")
}

const ROMER: &str = "machines/romer-infinite-2.0.toml";
const TRUTH: &str = "examples/truth/romer-paper-errors.toml";

#[test]
fn plan_simulate_calibrate_verify_chain() {
    let d = tmp("chain");
    let cal = d.join("cal.csv");
    let res = d.join("model.json");
    let corrected = d.join("corrected.toml");
    let log = d.join("sphere.csv");
    let text = ok(&["plan", "--machine", ROMER, "--repeats", "3"]);
    assert!(text.contains("Step 6. da1 (section 3.6)"), "{text}");
    ok(&[
        "simulate",
        "--machine",
        ROMER,
        "--truth",
        TRUTH,
        "--seed",
        "3",
        "--instrument-pose=900,-400,50,10,20,-150",
        "--repeats",
        "3",
        "--output",
        s(&cal),
    ]);
    ok(&[
        "calibrate",
        "--machine",
        ROMER,
        "--data",
        s(&cal),
        "--method",
        "model",
        "--output",
        s(&res),
        "--write-machine",
        s(&corrected),
    ]);
    let r = json(&std::fs::read_to_string(&res).unwrap());
    assert_eq!(r["method"], "model");
    let truth_deg: [f64; 6] = [0.0885, 0.0332, 0.0346, 0.0294, 0.0344, 0.0874];
    for (k, t) in truth_deg.iter().enumerate() {
        let est = r["delta_alpha_rad"][k].as_f64().unwrap();
        // noise-free: the 1e-9 rad
        assert!((est - t.to_radians()).abs() < 1e-9, "da{}: {est}", k + 1);
        assert!(r["delta_alpha_std_rad"][k].is_number());
    }
    assert!(r["residual_rms_mm"].as_f64().unwrap() < 1e-8);
    assert!(r["corrected_machine"]
        .as_str()
        .unwrap()
        .contains("dalpha_deg"));
    // the corrected machine file is a machine file, with the errors in it
    let fk_in = d.join("one.csv");
    std::fs::write(
        &fk_in,
        "theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n10,20,30,40,50,60\n",
    )
    .unwrap();
    let a = ok(&["fk", "--machine", s(&corrected), "--angles", s(&fk_in)]);
    let b = ok(&["fk", "--machine", TRUTH, "--angles", s(&fk_in)]);
    assert_eq!(a.lines().last(), b.lines().last());

    ok(&[
        "simulate-sphere",
        "--truth",
        TRUTH,
        "--points",
        "6",
        "--output",
        s(&log),
    ]);
    let v = json(&ok(&[
        "verify",
        "--machine",
        ROMER,
        "--calibration",
        s(&res),
        "--points",
        s(&log),
        "--json",
    ]));
    let nominal = v["nominal"]["error_mm"].as_f64().unwrap();
    let fixed = v["corrected"]["error_mm"].as_f64().unwrap();
    assert!(fixed.abs() < 1e-6, "corrected sphere error {fixed} mm");
    assert!(
        nominal.abs() > 100.0 * fixed.abs().max(1e-9),
        "{nominal} vs {fixed}"
    );
    assert!(
        v["corrected"]["form_mm"].is_number(),
        "6 points: form is reported"
    );
    // the paper's method runs on the same file
    let p = ok(&[
        "calibrate",
        "--machine",
        ROMER,
        "--data",
        s(&cal),
        "--method",
        "paper",
    ]);
    assert!(p.contains("da6") && p.contains("warning"), "{p}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn simulate_is_reproducible() {
    let d = tmp("seed");
    let a = d.join("a.csv");
    let b = d.join("b.csv");
    let c = d.join("c.csv");
    let run = |seed: &str, out: &Path| {
        ok(&[
            "simulate",
            "--machine",
            ROMER,
            "--truth",
            TRUTH,
            "--seed",
            seed,
            "--instrument-noise-mm",
            "0.005",
            "--encoder-noise-arcsec",
            "2",
            "--output",
            s(out),
        ]);
        std::fs::read(out).unwrap()
    };
    assert_eq!(run("7", &a), run("7", &b));
    assert_ne!(run("7", &a), run("8", &c));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn fk_writes_full_precision() {
    let d = tmp("fk");
    let out = d.join("fk.csv");
    ok(&[
        "fk",
        "--machine",
        ROMER,
        "--angles",
        "examples/data/poses.csv",
        "--output",
        s(&out),
    ]);
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "pose,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,x_mm,y_mm,z_mm"
    );
    // arm 1 horizontal: x = b3 + b5-ish, z = shoulder height 150 mm exactly (to round-off)
    let row: Vec<&str> = lines.nth(1).unwrap().split(',').collect();
    assert_eq!(row[0], "arm1-horizontal");
    let z: f64 = row[9].parse().unwrap();
    assert!((z - 150.0).abs() < 1e-9);
    assert!(row[7].len() > 10, "full precision, not rounded: {}", row[7]);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn fit_json_keys_on_nist_data() {
    let nist = "crates/armcal/tests/fixtures/nist";
    let cases = [
        (
            "sphere",
            "Sphere/sph16.ds",
            vec!["centre_mm", "diameter_mm"],
        ),
        ("plane", "Plane/pla26.ds", vec!["point_mm", "normal"]),
        (
            "circle",
            "Circle3d/cir10.ds",
            vec!["centre_mm", "normal", "diameter_mm"],
        ),
        ("line", "Line3d/lin8.ds", vec!["point_mm", "direction"]),
    ];
    for (shape, file, keys) in cases {
        let path = format!("{nist}/{file}");
        let v = json(&ok(&["fit", shape, "--points", &path, "--json"]));
        for k in keys.iter().chain(&["rms_mm", "form_mm", "n_points"]) {
            assert!(v.get(*k).is_some(), "{shape}: key {k} missing in {v}");
        }
    }
    // the certified sph16 diameter, to the digits the table prints
    let v = json(&ok(&[
        "fit",
        "sphere",
        "--points",
        "examples/data/nist-sph16.csv",
        "--json",
    ]));
    let d = v["diameter_mm"].as_f64().unwrap();
    let cert: f64 = std::fs::read_to_string(root().join(nist).join("Sphere/sph16.fit"))
        .unwrap()
        .lines()
        .nth(3)
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!((d - cert).abs() / cert < 1e-9, "{d} vs {cert}");
}

#[test]
fn bad_measurement_file_names_line_and_column_and_exits_2() {
    let d = tmp("badcal");
    let cal = d.join("cal.csv");
    ok(&[
        "simulate",
        "--machine",
        ROMER,
        "--truth",
        TRUTH,
        "--output",
        s(&cal),
    ]);
    let good = std::fs::read_to_string(&cal).unwrap();
    // line 5 of the file (2 comment lines + header + 2 data lines before it)
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[4] = lines[4].replacen("da6", "da9", 1);
    let bad = d.join("bad.csv");
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let res = d.join("result.json");
    std::fs::write(&res, "previous result\n").unwrap();
    let (code, err) = fails(&[
        "calibrate",
        "--machine",
        ROMER,
        "--data",
        s(&bad),
        "--output",
        s(&res),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("line 5, column experiment") && err.contains("da9"),
        "{err}"
    );
    // nothing already written is corrupted
    assert_eq!(std::fs::read_to_string(&res).unwrap(), "previous result\n");

    // too few points in one experiment: named with its count
    let few: Vec<&str> = good.lines().filter(|l| !l.starts_with("da3,B")).collect();
    std::fs::write(&bad, few.join("\n")).unwrap();
    let (code, err) = fails(&["calibrate", "--machine", ROMER, "--data", s(&bad)]);
    assert_eq!(code, 2);
    assert!(
        err.contains("da3") && err.contains("posture B") && err.contains("0 point"),
        "{err}"
    );

    // a non-finite number
    let mut l: Vec<String> = good.lines().map(String::from).collect();
    let mut f: Vec<String> = l[3].split(',').map(String::from).collect();
    f[9] = "NaN".into();
    l[3] = f.join(",");
    std::fs::write(&bad, l.join("\n")).unwrap();
    let (code, err) = fails(&["calibrate", "--machine", ROMER, "--data", s(&bad)]);
    assert_eq!(code, 2);
    assert!(
        err.contains("line 4, column y_mm") && err.contains("finite"),
        "{err}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn bad_machine_file_and_bad_points_exit_2_with_location() {
    let d = tmp("badmachine");
    let m = d.join("m.toml");
    let text = std::fs::read_to_string(root().join(ROMER)).unwrap();
    std::fs::write(
        &m,
        text.replacen("d_mm = 150", "d_mm = 150\nlength_mm = 3", 1),
    )
    .unwrap();
    let (code, err) = fails(&["plan", "--machine", s(&m)]);
    assert_eq!(code, 2);
    assert!(err.contains("length_mm") && err.contains("line"), "{err}");

    // collinear points for a plane
    let p = d.join("pts.csv");
    std::fs::write(&p, "x_mm,y_mm,z_mm\n0,0,0\n1,1,1\n2,2,2\n3,3,3\n").unwrap();
    let (code, err) = fails(&["fit", "plane", "--points", s(&p)]);
    assert_eq!(code, 2);
    assert!(err.to_lowercase().contains("collinear"), "{err}");
    // coplanar points for a sphere
    std::fs::write(
        &p,
        "x_mm,y_mm,z_mm\n1,0,0\n0,1,0\n-1,0,0\n0,-1,0\n0.5,0.5,0\n",
    )
    .unwrap();
    let (code, err) = fails(&["fit", "sphere", "--points", s(&p)]);
    assert_eq!(code, 2);
    assert!(err.to_lowercase().contains("coplanar"), "{err}");
    // a wrong column
    std::fs::write(&p, "x,y,z\n1,2,3\n").unwrap();
    let (code, err) = fails(&["fit", "sphere", "--points", s(&p)]);
    assert_eq!(code, 2);
    assert!(err.contains("missing column `x_mm`"), "{err}");
    // an angle out of the machine's range in a pose file: accepted with a warning; beyond
    // one turn, refused
    let q = d.join("q.csv");
    std::fs::write(
        &q,
        "theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n0,0,0,160,0,0\n",
    )
    .unwrap();
    let o = armcal(&["fk", "--machine", ROMER, "--angles", s(&q)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(
        err.contains("joint 4 recorded 160.00..160.00 deg, beyond its declared range [-150, 150]"),
        "{err}"
    );
    std::fs::write(
        &q,
        "theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n0,0,0,460,0,0\n",
    )
    .unwrap();
    let (code, err) = fails(&["fk", "--machine", ROMER, "--angles", s(&q)]);
    assert_eq!(code, 2);
    assert!(
        err.contains("line 2, column theta4_deg") && err.contains("outside the range"),
        "{err}"
    );
    // a bad option value is refused before any work
    let (code, err) = fails(&[
        "simulate",
        "--machine",
        ROMER,
        "--truth",
        TRUTH,
        "--instrument-pose=1,2,3",
        "--output",
        s(&q),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("six comma-separated numbers"), "{err}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn paper_check_shows_the_unit_slip() {
    let out = ok(&["paper-check"]);
    // da6: printed 0.0874 "deg" is 100 x the radian value of Eq. (4); in SI it is 0.0501 deg
    let row = out
        .lines()
        .find(|l| l.starts_with("da6"))
        .expect("a da6 row");
    let cells: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(cells[1], "0.0874");
    assert_eq!(cells[2], "0.08744");
    assert_eq!(cells[5], "0.05010");
}

#[test]
fn weighted_calibration_reports_chi2_and_refuses_weights_for_the_paper_method() {
    let d = tmp("weighted");
    let cal = d.join("cal.csv");
    let res = d.join("r.json");
    ok(&[
        "simulate",
        "--machine",
        ROMER,
        "--truth",
        TRUTH,
        "--seed",
        "5",
        "--instrument-noise-mm",
        "0.005",
        "--encoder-noise-arcsec",
        "2",
        "--output",
        s(&cal),
    ]);
    let out = ok(&[
        "calibrate",
        "--machine",
        ROMER,
        "--data",
        s(&cal),
        "--instrument-noise-mm",
        "0.005",
        "--encoder-noise-arcsec",
        "2",
        "--output",
        s(&res),
    ]);
    assert!(out.contains("chi2/dof"), "{out}");
    let chi2 = json(&std::fs::read_to_string(&res).unwrap())["chi2_per_dof"]
        .as_f64()
        .unwrap();
    // one data set of ~350 degrees of freedom: chi2/dof within 0.6..1.4 of a true noise model
    assert!((0.6..1.4).contains(&chi2), "{chi2}");
    let (code, err) = fails(&[
        "calibrate",
        "--machine",
        ROMER,
        "--data",
        s(&cal),
        "--method",
        "paper",
        "--encoder-noise-arcsec",
        "2",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("model only"), "{err}");
    std::fs::remove_dir_all(&d).ok();
}

/// Issue 8: `plan --instrument-volume-mm 900,1500,800` gives a procedure inside the paper's
/// CMM, says where the base stands and what the volume costs; `simulate` with the same flags
/// writes points inside the volume (its frame by default); bad volume requests exit 2 with
/// the experiment or the option named.
#[test]
fn plan_and_simulate_in_the_papers_cmm() {
    let vol = ["--instrument-volume-mm", "900,1500,800"];
    let mut args = vec!["plan", "--machine", ROMER];
    args.extend(vol);
    let text = ok(&args);
    assert!(
        text.contains("Measuring volume 900 x 1500 x 800 mm"),
        "{text}"
    );
    assert!(text.contains("base stands at (450, 187.5, 0) mm"), "{text}");
    assert!(text.contains("What the volume costs"), "{text}");
    assert!(
        text.contains("model method's standard uncertainties"),
        "{text}"
    );
    let d = tmp("volume");
    let cal = d.join("cal.csv");
    let mut args = vec![
        "simulate",
        "--machine",
        ROMER,
        "--truth",
        TRUTH,
        "--output",
        s(&cal),
    ];
    args.extend(vol);
    ok(&args);
    let csv = std::fs::read_to_string(&cal).unwrap();
    let mut rows = 0;
    for line in csv
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("experiment"))
    {
        let f: Vec<f64> = line
            .split(',')
            .skip(8)
            .map(|v| v.parse().unwrap())
            .collect();
        // the truth differs from the nominal model by hundredths of a degree: well inside the
        // 20 mm margin
        for (v, size) in f.iter().zip([900.0, 1500.0, 800.0]) {
            assert!(*v > 0.0 && *v < size, "{line}");
        }
        rows += 1;
    }
    assert_eq!(rows, 120);
    ok(&["calibrate", "--machine", ROMER, "--data", s(&cal)]);
    // a base in the middle of the table cannot give 3.3
    let (code, err) = fails(&[
        "plan",
        "--machine",
        ROMER,
        "--instrument-volume-mm",
        "900,1500,800",
        "--base-in-volume-mm",
        "450,750,0",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("experiment da4 (section 3.3)"), "{err}");
    // the planner chooses the free joints
    let (code, err) = fails(&[
        "plan",
        "--machine",
        ROMER,
        "--instrument-volume-mm",
        "900,1500,800",
        "--free-joints-deg",
        "0,90,0,0",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("do not go together"), "{err}");
    for bad in ["900,0,800", "900,1500", "900,nan,800", "-1,2,3"] {
        let (code, err) = fails(&["plan", "--machine", ROMER, "--instrument-volume-mm", bad]);
        assert_eq!(code, 2, "{bad}: {err}");
    }
    let (code, _) = fails(&["plan", "--machine", ROMER, "--base-in-volume-mm", "1,2,3"]);
    assert_eq!(code, 2);
    let (code, err) = fails(&[
        "plan",
        "--machine",
        ROMER,
        "--instrument-volume-mm",
        "30,1500,800",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("twice the margin"), "{err}");
}

/// Issue 8: `paper-check --sensitivities` derives what Eq. 5 and 6 measure.
#[test]
fn paper_check_sensitivities() {
    let out = ok(&["paper-check", "--sensitivities"]);
    assert!(
        out.contains("Eq. 5 term: dY(P5,P6) / (2 (b5 + b7)) = + 1.009 da3 - 0.252 da4"),
        "{out}"
    );
    assert!(
        out.contains(
            "Eq. 6 term: dY(P9,P10) / (2 (b3 + b5 + b7)) = - 1.004 da1 + 0.491 da2 + 0.491 da3 \
             - 0.123 da4"
        ),
        "{out}"
    );
    assert!(out.contains("100 random instrument poses"), "{out}");
    // the same from the shipped file
    let again = ok(&["paper-check", "--sensitivities", "--machine", ROMER]);
    assert!(again.contains("+ 1.009 da3 - 0.252 da4"), "{again}");
    let (code, _) = fails(&["paper-check", "--machine", ROMER]);
    assert_eq!(code, 2);
}
