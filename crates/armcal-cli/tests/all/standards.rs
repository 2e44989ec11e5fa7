//! `armcal simulate-test` and `armcal test` end to end: a perfect arm's figures are zero to
//! round-off, a spec gives pass/fail, the JSON has the figures' keys, and bad input gets a
//! located message and exit code 2.

use super::common::{armcal, root, s};
use std::path::{Path, PathBuf};

/// A perfect arm's figures, mm: round-off of IK (1e-9 mm) and of the fits.
const ROUND_OFF_MM: f64 = 1e-6;

fn ok(args: &[&str]) -> String {
    let o = armcal(args);
    assert!(
        o.status.success(),
        "armcal {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn fails(args: &[&str]) -> (i32, String) {
    let o = armcal(args);
    assert!(!o.status.success(), "armcal {args:?} should have failed");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armcal-std-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

const ARM7: &str = "machines/arm7-2.5m.toml";
const ART: &str = "examples/artefacts/arm7-nests.toml";

#[test]
fn a_perfect_arm_passes_every_figure_and_the_json_has_them() {
    let d = tmp("perfect");
    let spec = d.join("spec.toml");
    std::fs::write(
        &spec,
        "p_size_mm = 0.01\np_form_mm = 0.02\nl_dia_mm = 0.02\ne_uni_mm = 0.03\n\
         spat_max_mm = 0.02\nspat_2sigma_mm = 0.02\nspat_per_coordinate_mm = 0.02\n\
         spat_2sigma_per_coordinate_mm = 0.02\neffective_diameter_mm = 0.01\n\
         volumetric_max_mm = 0.03\nvolumetric_2sigma_mm = 0.03\n",
    )
    .expect("spec");
    for (suite, keys) in [
        (
            "iso10360-12",
            &["p_size_mm", "p_form_mm", "l_dia_mm", "e_uni_mm"][..],
        ),
        (
            "b89.4.22",
            &[
                "spat_max_mm",
                "spat_2sigma_mm",
                "spat_per_coordinate_mm",
                "spat_2sigma_per_coordinate_mm",
                "effective_diameter_mm",
                "volumetric_max_mm",
                "volumetric_2sigma_mm",
            ][..],
        ),
    ] {
        let log = d.join(format!("{suite}.csv"));
        let json = d.join(format!("{suite}.json"));
        let out = ok(&[
            "simulate-test",
            suite,
            "--truth",
            ARM7,
            "--artefacts",
            ART,
            "--seed",
            "3",
            "--output",
            s(&log),
        ]);
        assert!(out.contains("rows"), "{out}");
        let out = ok(&[
            "test",
            suite,
            "--machine",
            ARM7,
            "--log",
            s(&log),
            "--artefacts",
            ART,
            "--spec",
            s(&spec),
            "--json",
            s(&json),
        ]);
        assert!(
            out.contains(&format!("all {} figure(s) with a limit pass", keys.len())),
            "{out}"
        );
        assert!(
            !out.contains("FAIL") && !out.contains("NOT MEASURED"),
            "{out}"
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("valid");
        for k in keys {
            let x = v[*k].as_f64().unwrap_or(f64::NAN);
            assert!(x.abs() < ROUND_OFF_MM, "{suite} {k} = {x}");
            assert_eq!(v["spec"][*k]["pass"], serde_json::Value::Bool(true), "{k}");
            assert_eq!(v["spec"][*k]["decision"], "pass", "{k}");
            // no noise stated and no repeated seatings: the arm's noise is not counted (and
            // said); the length figures carry the lengths' 1 um calibration (std_mm),
            // propagated through the figure (a common offset of a length's measurements)
            let u = v["uncertainty"][*k]["u_mm"].as_f64().unwrap_or(f64::NAN);
            match *k {
                "e_uni_mm" | "volumetric_max_mm" | "volumetric_2sigma_mm" => {
                    assert!((0.0005..0.0015).contains(&u), "{k}: u = {u}")
                }
                _ => assert_eq!(u, 0.0, "{k}"),
            }
            assert!(
                v["noise_basis"]
                    .as_str()
                    .is_some_and(|b| b.contains("NOT counted")),
                "{}",
                v["noise_basis"]
            );
            assert!(out.contains(*k), "{out}");
        }
        assert!(v["per_position"].as_object().is_some_and(|o| !o.is_empty()));
    }
}

#[test]
fn the_nominal_model_of_an_erroneous_arm_fails_a_tight_spec() {
    let d = tmp("fail");
    let log = d.join("b89.csv");
    let spec = d.join("spec.toml");
    std::fs::write(&spec, "spat_max_mm = 0.02\n").expect("spec");
    ok(&[
        "simulate-test",
        "b89.4.22",
        "--truth",
        "examples/truth/arm7-errors.toml",
        "--artefacts",
        ART,
        "--seed",
        "1",
        "--output",
        s(&log),
    ]);
    let o = armcal(&[
        "test",
        "b89.4.22",
        "--machine",
        ARM7,
        "--log",
        s(&log),
        "--artefacts",
        ART,
        "--spec",
        s(&spec),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    // the documented exit code of a failed figure, the table printed all the same
    assert_eq!(o.status.code(), Some(3), "{out}");
    assert!(
        out.contains("FAIL") && out.contains("1 figure(s) FAIL") && out.contains("exit code 3"),
        "{out}"
    );
}

/// The degenerate logs and specs of issue 21: each said, none a silent pass.
#[test]
fn degenerate_logs_and_specs_are_said_not_passed() {
    let d = tmp("degenerate");
    let log = d.join("iso.csv");
    ok(&[
        "simulate-test",
        "iso10360-12",
        "--truth",
        ARM7,
        "--artefacts",
        ART,
        "--seed",
        "4",
        "--encoder-noise-arcsec",
        "1",
        "--probing-noise-mm",
        "0.002",
        "--output",
        s(&log),
    ]);
    let text = std::fs::read_to_string(&log).expect("log");
    let run = |log: &Path, spec: &str| {
        let sp = d.join("spec.toml");
        std::fs::write(&sp, spec).expect("spec");
        let o = armcal(&[
            "test",
            "iso10360-12",
            "--machine",
            ARM7,
            "--log",
            s(log),
            "--artefacts",
            ART,
            "--spec",
            s(&sp),
        ]);
        (
            o.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // a limit for a figure the log never measured (no l_dia rows): said, exit 4
    let no_l_dia: String = text
        .lines()
        .filter(|l| !l.starts_with("l_dia,"))
        .map(|l| format!("{l}\n"))
        .collect();
    let part = d.join("no-l-dia.csv");
    std::fs::write(&part, &no_l_dia).expect("log");
    let (code, out, _) = run(&part, "p_form_mm = 1.0\nl_dia_mm = 1.0\n");
    assert_eq!(code, 4, "{out}");
    assert!(
        out.contains("NOT MEASURED: the spec limits `l_dia_mm` but the log has no l_dia rows"),
        "{out}"
    );
    // a limit inside the figure's uncertainty: not decidable, exit 4 (the noise the log was
    // made with stated in the spec: the log has no repeated seatings to measure it)
    const NOISE: &str = "[uncertainty]\nprobing_mm = 0.002\nencoder_arcsec = 1\n";
    let sp = d.join("loose.toml");
    std::fs::write(&sp, format!("p_form_mm = 1.0\n{NOISE}")).expect("spec");
    let o = armcal(&[
        "test",
        "iso10360-12",
        "--machine",
        ARM7,
        "--log",
        s(&log),
        "--artefacts",
        ART,
        "--spec",
        s(&sp),
        "--json",
        s(&d.join("f.json")),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("as the spec states it"),
        "the noise's source said"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("f.json")).expect("json"))
            .expect("valid");
    let form = v["p_form_mm"].as_f64().expect("p_form");
    let big_u = v["uncertainty"]["p_form_mm"]["expanded_mm"]
        .as_f64()
        .expect("U");
    assert!(big_u > 0.0, "the noise gives P_Form an uncertainty");
    let (code, out, _) = run(
        &log,
        &format!("p_form_mm = {}\n{NOISE}", form + 0.5 * big_u),
    );
    assert_eq!(code, 4, "{out}");
    assert!(out.contains("not decidable"), "{out}");
    // 4 points per P_Size position: refused, not P_Form 0
    let mut kept = 0;
    let four: String = text
        .lines()
        .filter(|l| {
            if l.starts_with("p_size,") {
                kept += 1;
                kept <= 4
            } else {
                !l.starts_with("l_dia,") && !l.starts_with("e_uni,")
            }
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let p4 = d.join("four.csv");
    std::fs::write(&p4, four).expect("log");
    let (code, _, err) = run(&p4, "p_form_mm = 1.0\n");
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("need 25 points per position, the rows have 4"),
        "{err}"
    );
}

#[test]
fn bad_input_is_refused_with_its_place_and_exit_code_2() {
    let d = tmp("bad");
    let log = d.join("log.csv");
    let head = "test,position,articulation,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,\
                theta5_deg,theta6_deg,theta7_deg\n";
    std::fs::write(&log, format!("{head}p_sise,1,1,sphere_25,0,0,0,0,0,0,0\n")).expect("log");
    let args = [
        "test",
        "iso10360-12",
        "--machine",
        ARM7,
        "--log",
        s(&log),
        "--artefacts",
        ART,
    ];
    let (code, err) = fails(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("line 2") && err.contains("unknown test `p_sise`"),
        "{err}"
    );
    // rows of the other standard only
    std::fs::write(&log, format!("{head}spat,1,1,hole_0,0,0,0,0,0,0,0\n")).expect("log");
    let (code, err) = fails(&args);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no rows of the iso10360-12 tests"), "{err}");
    // an E_Uni measurement between two nests that are no calibrated length
    std::fs::write(
        &log,
        format!("{head}e_uni,1,1,hole_0,0,0,0,0,0,0,0\ne_uni,1,1,hole_2,10,0,0,0,0,0,0\n"),
    )
    .expect("log");
    let (code, err) = fails(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("no calibrated length between `hole_0` and `hole_2`"),
        "{err}"
    );
    // too few points for a sphere: a fit that cannot be made from the input
    std::fs::write(&log, format!("{head}p_size,1,1,sphere_25,0,0,0,0,0,0,0\n")).expect("log");
    let (code, err) = fails(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("p_size position 1") && err.contains("need 25 points per position"),
        "{err}"
    );
    // a spec with an unknown figure
    let spec = d.join("spec.toml");
    std::fs::write(&spec, "p_forn_mm = 0.02\n").expect("spec");
    let (code, err) = fails(&[
        "test",
        "iso10360-12",
        "--machine",
        ARM7,
        "--log",
        s(&log),
        "--artefacts",
        ART,
        "--spec",
        s(&spec),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("unknown figure `p_forn_mm`"), "{err}");
    // an unknown suite is a usage error
    let (code, _) = fails(&[
        "test",
        "iso10360-2",
        "--machine",
        ARM7,
        "--log",
        s(&log),
        "--artefacts",
        ART,
    ]);
    assert_eq!(code, 2);
}

/// Every placement must lie this far from the shoulder, in units of the arm's size `R`: out
/// of the folded arm's dead zone and short of the stretched arm (the far volumetric end is at
/// 0.86 R).
const MIN_REACH: f64 = 0.2;
const MAX_REACH: f64 = 0.9;

/// IK round-off of a noise-free virtual arm, mm (IK converges to 1e-9 mm).
const IK_ROUND_OFF_MM: f64 = 1e-6;
/// The procedure prints positions to 0.1 mm: a printed value is within 0.05 mm of the
/// layout's (plus float slack).
const PRINTED_MM: f64 = 0.051;

/// Every `(x, y, z) mm` centre a procedure's steps place an artefact at, in order.
fn placed_centres(md: &str) -> Vec<[f64; 3]> {
    md.lines()
        .filter_map(|l| {
            let rest = l.split("with its centre at (").nth(1)?;
            let inner = rest.split(") mm").next()?;
            let v: Vec<f64> = inner
                .split(',')
                .map(|x| x.trim().parse::<f64>().expect("a number"))
                .collect();
            Some([v[0], v[1], v[2]])
        })
        .collect()
}

#[test]
fn plan_test_writes_the_positions_simulate_test_simulates() {
    use armcal::kinematics::Chain;
    use armcal::standards::layout::{layout, reach_and_shoulder, Contact};
    use armcal::standards::Suite;
    let d = tmp("plan");
    let nominal = armcal_io::machine_toml::read_machine(&root().join(ARM7)).expect("machine");
    let truth_file = "examples/truth/arm7-errors.toml";
    let truth = armcal_io::machine_toml::read_machine(&root().join(truth_file)).expect("truth");
    let art = armcal_io::artefacts::read_artefacts(&root().join(ART)).expect("artefacts");
    let (reach_mm, shoulder) = reach_and_shoulder(&nominal);
    for (suite, code) in [
        (Suite::Iso10360_12, "iso10360-12"),
        (Suite::B89_4_22, "b89.4.22"),
    ] {
        let md = d.join(format!("{code}.md"));
        let poses = d.join(format!("{code}-poses.csv"));
        let term = ok(&[
            "plan-test",
            code,
            "--machine",
            ARM7,
            "--artefacts",
            ART,
            "--output",
            s(&md),
            "--poses",
            s(&poses),
        ]);
        assert!(term.contains("placements"), "{term}");
        let text = std::fs::read_to_string(&md).expect("procedure written");
        assert!(text.contains("## Step 1.") && text.contains("test,position,articulation,target"));
        let lay = layout(&nominal, &art.artefacts, suite).expect("layout");
        // the procedure's centres are the layout's, in order; all in the arm's reach
        let printed = placed_centres(&text);
        assert_eq!(
            printed.len(),
            lay.placements.len(),
            "{code}: one line per placement"
        );
        for (p, q) in lay.placements.iter().zip(&printed) {
            for k in 0..3 {
                assert!(
                    (p.centre_mm[k] - q[k]).abs() < PRINTED_MM,
                    "{code}: {p:?} vs {q:?}"
                );
            }
            let r = (nalgebra::Vector3::from(p.centre_mm) - shoulder).norm();
            assert!(
                r > MIN_REACH * reach_mm && r < MAX_REACH * reach_mm,
                "{code}: {:?} at {r:.0} mm from the shoulder, reach {reach_mm:.0} mm",
                p.centre_mm
            );
        }
        match suite {
            Suite::Iso10360_12 => {
                // 2 P_Size positions, 5 L_Dia articulations, 2 lengths x 7 orientations x 3
                // repeats x 2 ends
                assert_eq!(lay.placements.len(), 2 + 5 + 2 * 7 * 3 * 2);
                assert!(text.contains("along +X-Y+Z (azimuth -45.0 deg, elevation 35.3 deg)"));
            }
            Suite::B89_4_22 => {
                // 3 SPAT locations, 1 sphere, 20 ball-bar placements x 2 ends
                assert_eq!(lay.placements.len(), 3 + 1 + 20 * 2);
                for loc in [
                    "near reach, 0.30 R",
                    "middle reach, 0.50 R",
                    "far reach, 0.70 R",
                ] {
                    assert!(text.contains(loc), "{loc}");
                }
            }
        }
        // the postures reach the points on the nominal machine: zero figures
        let json = d.join(format!("{code}-poses.json"));
        ok(&[
            "test",
            code,
            "--machine",
            ARM7,
            "--log",
            s(&poses),
            "--artefacts",
            ART,
            "--json",
            s(&json),
        ]);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("json");
        for k in armcal::standards::FIGURE_NAMES {
            if let Some(x) = v[k].as_f64() {
                assert!(
                    x.abs() < ROUND_OFF_MM,
                    "{code} {k} = {x:e} on the planned postures"
                );
            }
        }
        // the virtual arm placed by the nominal machine's size runs exactly this layout
        let log = d.join(format!("{code}-sim.csv"));
        ok(&[
            "simulate-test",
            code,
            "--truth",
            truth_file,
            "--machine",
            ARM7,
            "--artefacts",
            ART,
            "--seed",
            "3",
            "--output",
            s(&log),
        ]);
        let rows = armcal_io::test_log::read_test_log(&log, &truth, &art)
            .expect("log")
            .rows;
        let chain = Chain::new(&truth);
        let mut k = 0;
        for p in &lay.placements {
            for _ in 0..p.rows() {
                let r = &rows[k];
                k += 1;
                assert_eq!(
                    (r.test, r.position, r.articulation, r.target),
                    (p.test, p.position, p.articulation, p.target)
                );
                let dist = (nalgebra::Vector3::from(chain.fk(&r.joints_rad))
                    - nalgebra::Vector3::from(p.centre_mm))
                .norm();
                let want = match &p.contact {
                    Contact::Seat { .. } => 0.0,
                    Contact::Touch { radius_mm, .. } => *radius_mm,
                };
                assert!(
                    (dist - want).abs() < IK_ROUND_OFF_MM,
                    "{code} row {k}: {dist} vs {want}"
                );
            }
        }
        assert_eq!(k, rows.len());
    }
}

#[test]
fn plan_test_refuses_bad_arguments_with_exit_2() {
    let d = tmp("plan-bad");
    let out = d.join("p.md");
    let empty = d.join("empty.toml");
    std::fs::write(&empty, "# no artefacts\n").expect("file");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "plan-test",
                "iso9999",
                "--machine",
                ARM7,
                "--artefacts",
                ART,
                "--output",
                s(&out),
            ],
            "iso9999",
        ),
        (
            vec![
                "plan-test",
                "iso10360-12",
                "--machine",
                ARM7,
                "--artefacts",
                ART,
            ],
            "--output",
        ),
        (
            vec![
                "plan-test",
                "b89.4.22",
                "--machine",
                "nope.toml",
                "--artefacts",
                ART,
                "--output",
                s(&out),
            ],
            "nope.toml",
        ),
        (
            vec![
                "plan-test",
                "b89.4.22",
                "--machine",
                ARM7,
                "--artefacts",
                s(&empty),
                "--output",
                s(&out),
            ],
            "nothing to place",
        ),
        (
            vec![
                "plan-test",
                "b89.4.22",
                "--machine",
                ARM7,
                "--artefacts",
                ART,
                "--output",
                ARM7,
            ],
            "--machine",
        ),
        (
            vec![
                "plan-test",
                "b89.4.22",
                "--machine",
                ARM7,
                "--artefacts",
                ART,
                "--output",
                s(&out),
                "--seed",
                "-1",
            ],
            "-1",
        ),
    ];
    for (args, needle) in cases {
        let (code, err) = fails(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote nothing");
    }
    // simulate-test's --machine must have the truth's joint count
    let (code, err) = fails(&[
        "simulate-test",
        "b89.4.22",
        "--truth",
        "examples/truth/arm7-errors.toml",
        "--machine",
        "machines/romer-infinite-2.0.toml",
        "--artefacts",
        ART,
        "--seed",
        "1",
        "--output",
        s(&d.join("x.csv")),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("joints"), "{err}");
}
