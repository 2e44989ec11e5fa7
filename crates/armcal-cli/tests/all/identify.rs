//! `armcal simulate-artefacts` and `armcal identify` end to end (issue 7, sections 2, 4, 5):
//! a virtual 7-axis arm with an error in every parameter seats its probe in four nests and
//! touches a sphere; the identification from the nominal machine recovers an arm that
//! measures like the truth, writes a result and a machine file that read back, and bad input
//! gets exit code 2 and a message that names the file, line and column.

use super::common::{armcal, root, s};
use armcal::conventions::rad_to_deg;
use armcal::kinematics::Chain;
use armcal_io::ident_result::read_ident_result;
use armcal_io::machine_toml::read_machine;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Output;

fn tmp() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("armcal-identify-")
        .tempdir()
        .unwrap()
}

const ARM7: &str = "machines/arm7-2.5m.toml";
const ARM7_TRUTH: &str = "examples/truth/arm7-errors.toml";
const ARM7_ART: &str = "examples/artefacts/arm7-nests.toml";
const ARM7_ART_TRUTH: &str = "examples/artefacts/arm7-nests-truth.toml";
const ROMER: &str = "machines/romer-infinite-2.0.toml";
const ROMER_TRUTH: &str = "examples/truth/romer-paper-errors.toml";

fn ok(o: &Output, what: &str) -> String {
    assert!(
        o.status.success(),
        "{what}: exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs a command that must fail with `code`; returns stderr.
fn fails(code: i32, args: &[&str]) -> String {
    let o = armcal(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(code), "armcal {args:?}: {err}");
    assert!(o.stdout.is_empty(), "nothing on stdout after an error");
    err
}

/// Simulated data of the 7-axis arm: 30 postures per nest and sphere.
fn simulate_arm7(dir: &Path, file: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(file);
    let mut args = vec![
        "simulate-artefacts",
        "--truth",
        ARM7_TRUTH,
        "--artefacts",
        ARM7_ART_TRUTH,
        "--postures",
        "30",
        "--seed",
        "7",
        "--output",
        s(&out),
    ];
    args.extend_from_slice(extra);
    let stdout = ok(&armcal(&args), "simulate-artefacts");
    assert!(
        stdout.contains("150 rows (120 nest, 30 sphere, 0 point)"),
        "{stdout}"
    );
    out
}

/// No file of the directory but the inputs named (no output, no temporary file).
fn only(dir: &Path, names: &[&str]) {
    let mut left: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    let mut want: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(left, want);
}

#[test]
fn noise_free_identification_recovers_the_arm() {
    let dir = tmp();
    let data = simulate_arm7(dir.path(), "d.csv", &[]);
    let text = std::fs::read_to_string(&data).unwrap();
    assert!(
        text.starts_with("# armcal simulate-artefacts: virtual arm"),
        "{text}"
    );
    assert!(text.contains(
        "\nkind,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,\
         theta7_deg,x_mm,y_mm,z_mm\nnest,hole_0,"
    ));
    let result = dir.path().join("r.json");
    let machine = dir.path().join("m.toml");
    let stdout = ok(
        &armcal(&[
            "identify",
            "--machine",
            ARM7,
            "--data",
            s(&data),
            "--artefacts",
            ARM7_ART,
            "--output",
            s(&result),
            "--write-machine",
            s(&machine),
        ]),
        "identify",
    );
    println!("{stdout}");
    for want in [
        "(7 joints), 150 rows from 1 file",
        "rows: 120 nest, 30 sphere",
        "nominal_mm  identified_mm  change_mm",
        "nominal_deg  identified_deg  change_deg",
        "what the data cannot see (held at nominal):",
        "condition number",
        "observability index",
        "residuals by kind",
        "residuals by target",
        "the 5 worst rows:",
        ", line ",
        "a measured 500 mm length",
        "result -> ",
        "identified machine -> ",
    ] {
        assert!(stdout.contains(want), "`{want}` in\n{stdout}");
    }
    assert!(
        stdout.contains(&format!("{}, line ", data.display())),
        "{stdout}"
    );

    // the JSON: every key, and numbers that say the identification is exact
    let raw: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
    for key in [
        "machine",
        "dof",
        "data",
        "params",
        "targets",
        "instrument",
        "unidentifiable",
        "held_combinations",
        "singular_values",
        "candidate_singular_values",
        "condition_number",
        "observability_index",
        "solver",
        "residual_rms_mm",
        "residuals_by_kind",
        "residuals_by_target",
        "worst_rows",
        "chi2_per_dof",
        "dof_residual",
        "point_std_mm",
        "length_500_std_mm",
        "noise",
        "monte_carlo_trials",
        "warnings",
        "corrected_machine",
    ] {
        assert!(raw.get(key).is_some(), "key {key}");
    }
    // no noise model given: the noise is estimated, so chi2/dof is 1 by construction
    assert!(raw["instrument"].is_null() && raw["noise"].is_null());
    assert!(raw["chi2_per_dof"].as_f64().is_some_and(f64::is_finite));
    let r = read_ident_result(&result).unwrap();
    assert_eq!(r.dof, 7);
    assert_eq!(r.data.rows, 150);
    assert_eq!(r.data.by_kind["nest"], 120);
    assert!(r.solver.converged);
    assert!(r.residual_rms_mm < 1e-6, "{}", r.residual_rms_mm);
    assert!(r.condition_number.is_finite() && r.condition_number > 1.0);
    assert_eq!(r.worst_rows[0].file, s(&data));
    assert!(r.worst_rows[0].line >= 5);
    assert_eq!(r.targets.len(), 5);
    assert!(r.targets.iter().all(|t| !t.given));
    // held parameters (the exact gauge: the placement) listed, without a std; what the data
    // see only as a sum (b_1 + d_2) is free under its prior, with its prior's tolerance, and
    // explained in words
    let held: Vec<&str> = r
        .params
        .iter()
        .filter(|p| p.held && p.group == "machine")
        .map(|p| p.name.as_str())
        .collect();
    assert!(
        held.contains(&"base_tx_mm") && !held.contains(&"d_2_mm"),
        "{held:?}"
    );
    let d2 = r.param("d_2_mm").unwrap();
    assert_eq!(d2.prior_std, Some(1.0));
    assert!(
        r.held_combinations.iter().any(|h| h.name == "d_2_mm"),
        "{:?}",
        r.held_combinations
    );
    assert!(r.params.iter().filter(|p| p.held).all(|p| p.std.is_none()));
    assert!(r.params.iter().filter(|p| !p.held).all(|p| p.std.is_some()));
    let dalpha2 = r.param("dalpha_2_rad").unwrap();
    assert_eq!(dalpha2.unit, "rad");
    assert!((dalpha2.value_deg.unwrap() - dalpha2.value.to_degrees()).abs() < 1e-12);
    assert!(
        r.unidentifiable.iter().any(|w| w.contains("d_2")),
        "{:?}",
        r.unidentifiable
    );

    // the corrected machine reads back, is the JSON's, and measures like the truth: the
    // distance between two probed points (which no rigid placement of the arm changes)
    assert_eq!(
        std::fs::read_to_string(&machine).unwrap(),
        r.corrected_machine
    );
    let m = read_machine(&machine).unwrap();
    assert!(m.name().ends_with("(identified)"));
    let header = std::fs::read_to_string(&machine).unwrap();
    assert!(
        header.starts_with("# Identified by `armcal identify`"),
        "{header}"
    );
    assert!(
        header.contains(s(&data)) && header.contains(ARM7_ART),
        "{header}"
    );
    let truth = read_machine(&root().join(ARM7_TRUTH)).unwrap();
    let nominal = read_machine(&root().join(ARM7)).unwrap();
    let (ci, ct, cn) = (Chain::new(&m), Chain::new(&truth), Chain::new(&nominal));
    let mut worst: f64 = 0.0;
    let mut worst_nominal: f64 = 0.0;
    let mut q = [0.3, -0.4, 0.5, 0.9, -0.7, 0.6, 1.1];
    for k in 0..200 {
        let mut q2 = q;
        for (i, v) in q2.iter_mut().enumerate() {
            *v = ((k * 7 + i * 13) as f64 * 0.731).sin() * 1.5;
        }
        let d = |c: &Chain| {
            let (a, b) = (c.fk(&q), c.fk(&q2));
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        worst = worst.max((d(&ci) - d(&ct)).abs());
        worst_nominal = worst_nominal.max((d(&cn) - d(&ct)).abs());
        q = q2;
    }
    println!(
        "length error over 200 posture pairs: nominal {worst_nominal:.3e} mm, identified \
         {worst:.3e} mm"
    );
    assert!(worst_nominal > 0.5, "{worst_nominal}");
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn noisy_identification_with_monte_carlo() {
    let dir = tmp();
    // 5 um seating and probing noise; weighted by that noise model, with 50 Monte Carlo
    // trials (see `weighted_with_encoder_noise` for encoder noise)
    let data = simulate_arm7(dir.path(), "d.csv", &["--probing-noise-mm", "0.005"]);
    let result = dir.path().join("r.json");
    let stdout = ok(
        &armcal(&[
            "identify",
            "--machine",
            ARM7,
            "--data",
            s(&data),
            "--artefacts",
            ARM7_ART,
            "--instrument-noise-mm",
            "0.005",
            "--monte-carlo",
            "50",
            "--seed",
            "3",
            "--output",
            s(&result),
        ]),
        "identify with noise",
    );
    println!("{stdout}");
    assert!(stdout.contains("chi2/dof"), "{stdout}");
    assert!(stdout.contains("Monte Carlo: 50 trials"), "{stdout}");
    assert!(
        stdout.contains("mc_std_mm") && stdout.contains("mc_lo95_deg"),
        "{stdout}"
    );
    let r = read_ident_result(&result).unwrap();
    assert_eq!(r.monte_carlo_trials, 50);
    let n = r.noise.unwrap();
    assert_eq!((n.instrument_mm, n.encoder_arcsec), (0.005, 0.0));
    let chi2 = r.chi2_per_dof.unwrap();
    assert!((0.7..1.4).contains(&chi2), "chi2/dof {chi2}");
    assert!(
        r.residual_rms_mm > 1e-3 && r.residual_rms_mm < 0.02,
        "{}",
        r.residual_rms_mm
    );
    for p in r.params.iter().filter(|p| !p.held) {
        let mc = p
            .monte_carlo
            .unwrap_or_else(|| panic!("{} has no Monte Carlo", p.name));
        assert!(mc.std > 0.0 && mc.lo95 < mc.hi95, "{}: {mc:?}", p.name);
    }
    assert!(r
        .params
        .iter()
        .filter(|p| p.held)
        .all(|p| p.monte_carlo.is_none()));
    assert!(r.point_std_mm > 0.0 && r.length_500_std_mm > 0.0);
    // the README quotes these figures (issue 19, stale text: it said 3.5 um for the length
    // after the code gave 1.86 um): they are the ones this run gives, to its rounding
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let quoted = format!(
        "a measured point known\n  to {:.1} um and a 500 mm length to {:.1} um",
        r.point_std_mm * 1e3,
        r.length_500_std_mm * 1e3
    );
    assert!(
        readme.contains(&quoted),
        "README.md does not quote this run's figures: `{quoted}`"
    );
}

/// Encoder noise in the data and in the noise model (2 arcsec and 5 um, weighted, 50 Monte
/// Carlo trials).
#[test]
fn weighted_with_encoder_noise() {
    let dir = tmp();
    let data = simulate_arm7(
        dir.path(),
        "d.csv",
        &["--probing-noise-mm", "0.005", "--encoder-noise-arcsec", "2"],
    );
    let result = dir.path().join("r.json");
    ok(
        &armcal(&[
            "identify",
            "--machine",
            ARM7,
            "--data",
            s(&data),
            "--artefacts",
            ARM7_ART,
            "--instrument-noise-mm",
            "0.005",
            "--encoder-noise-arcsec",
            "2",
            "--monte-carlo",
            "50",
            "--output",
            s(&result),
        ]),
        "weighted identify with encoder noise",
    );
    let r = read_ident_result(&result).unwrap();
    let chi2 = r.chi2_per_dof.unwrap();
    println!(
        "encoder and probing noise: chi2/dof {chi2:.3}, residual RMS {:.4} mm, point std \
         {:.4} mm, 500 mm length std {:.4} mm, condition number {:.3e}",
        r.residual_rms_mm, r.point_std_mm, r.length_500_std_mm, r.condition_number
    );
    assert!((0.7..1.4).contains(&chi2), "chi2/dof {chi2}");
    assert_eq!(r.noise.unwrap().encoder_arcsec, 2.0);
}

#[test]
fn reference_points_and_measurement_files() {
    let dir = tmp();
    // the ROMER with reference-instrument points: the instrument pose is found
    let data = dir.path().join("d.csv");
    ok(
        &armcal(&[
            "simulate-artefacts",
            "--truth",
            ROMER_TRUTH,
            "--artefacts",
            "examples/artefacts/romer-nests-truth.toml",
            "--postures",
            "30",
            "--seed",
            "7",
            "--reference-points",
            "50",
            "--instrument-pose",
            "1000,200,-50,0,0,30",
            "--output",
            s(&data),
        ]),
        "simulate the ROMER",
    );
    let result = dir.path().join("r.json");
    ok(
        &armcal(&[
            "identify",
            "--machine",
            ROMER,
            "--data",
            s(&data),
            "--artefacts",
            "examples/artefacts/romer-nests.toml",
            "--output",
            s(&result),
        ]),
        "identify the ROMER",
    );
    let r = read_ident_result(&result).unwrap();
    assert_eq!(r.data.by_kind["point"], 50);
    assert!(r.residual_rms_mm < 1e-6, "{}", r.residual_rms_mm);
    let p = r.instrument.unwrap();
    for (a, b) in p.translation_mm.iter().zip([1000.0, 200.0, -50.0]) {
        assert!((a - b).abs() < 1e-6, "{:?}", p.translation_mm);
    }
    assert!(
        (p.rotation_deg[2] - 30.0).abs() < 1e-9,
        "{:?}",
        p.rotation_deg
    );

    // a calibration measurement file of the paper's procedure (the same instrument) reads
    // as point rows
    let cal = dir.path().join("cal.csv");
    ok(
        &armcal(&[
            "simulate",
            "--machine",
            ROMER,
            "--truth",
            ROMER_TRUTH,
            "--instrument-pose",
            "1000,200,-50,0,0,30",
            "--output",
            s(&cal),
        ]),
        "simulate the paper's procedure",
    );
    let empty = dir.path().join("none.toml");
    std::fs::write(&empty, "# no artefacts: reference points only\n").unwrap();
    let stdout = ok(
        &armcal(&[
            "identify",
            "--machine",
            ROMER,
            "--data",
            s(&cal),
            "--artefacts",
            s(&empty),
            "--params",
            "dalpha",
            "--output",
            s(&result),
        ]),
        "identify from a measurement file",
    );
    assert!(stdout.contains("point `da"), "{stdout}");
    let r = read_ident_result(&result).unwrap();
    let truth = read_machine(&root().join(ROMER_TRUTH)).unwrap();
    for (k, t) in truth.dalpha_rad().iter().enumerate() {
        let p = r.param(&format!("dalpha_{}_rad", k + 1)).unwrap();
        assert!(
            (p.value - t).abs() < 1e-12,
            "dalpha_{}: {} vs {t}",
            k + 1,
            p.value
        );
    }
    // measurement rows and artefact rows together: two files
    ok(
        &armcal(&[
            "identify",
            "--machine",
            ROMER,
            "--data",
            s(&data),
            "--data",
            s(&cal),
            "--artefacts",
            "examples/artefacts/romer-nests.toml",
            "--output",
            s(&result),
        ]),
        "identify from two files",
    );
    let r = read_ident_result(&result).unwrap();
    assert_eq!(r.data.files.len(), 2);
    assert_eq!(r.data.rows, 200 + 120);
}

#[test]
fn data_errors_name_file_line_and_column() {
    let dir = tmp();
    let data = simulate_arm7(dir.path(), "d.csv", &[]);
    let text = std::fs::read_to_string(&data).unwrap();
    let out = dir.path().join("r.json");
    let identify = |d: &Path, machine: &str| {
        vec![
            "identify".to_string(),
            "--machine".into(),
            machine.into(),
            "--data".into(),
            s(d).into(),
            "--artefacts".into(),
            ARM7_ART.into(),
            "--output".into(),
            s(&out).into(),
        ]
    };
    let run = |code: i32, args: Vec<String>| {
        let v: Vec<&str> = args.iter().map(String::as_str).collect();
        fails(code, &v)
    };
    // seven angle columns for a 6-joint machine: at the header's own line, after the
    // simulator's comment lines (issue 19, class 1)
    let header_line = text.lines().position(|l| l.starts_with("kind,")).unwrap() + 1;
    assert!(header_line > 1);
    let e = run(2, identify(&data, ROMER));
    assert!(
        e.contains(&format!(
            "{}, line {header_line}, column theta7_deg",
            data.display()
        )) && e.contains("the machine has 6 joints"),
        "{e}"
    );
    // six for a 7-joint one
    let six = dir.path().join("six.csv");
    let cut: String = text
        .lines()
        .map(|l| {
            if l.starts_with('#') {
                return format!("{l}\n");
            }
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(8);
            format!("{}\n", f.join(","))
        })
        .collect();
    std::fs::write(&six, cut).unwrap();
    let e = run(2, identify(&six, ARM7));
    assert!(
        e.contains(&six.display().to_string()) && e.contains("missing column `theta7_deg`"),
        "{e}"
    );
    // an unknown target: file, line and the names the artefacts define
    let lines: Vec<&str> = text.lines().collect();
    let edit = |line: usize, new: &str| -> PathBuf {
        let mut v = lines.clone();
        v[line - 1] = new;
        let p = dir.path().join(format!("edit{line}.csv"));
        std::fs::write(&p, v.join("\n") + "\n").unwrap();
        p
    };
    let row10 = lines[9].replacen("nest,hole_0,", "nest,foo,", 1);
    let bad = edit(10, &row10);
    let e = run(2, identify(&bad, ARM7));
    assert!(
        e.contains(&format!(
            "{}, line 10, column target: unknown target `foo`",
            bad.display()
        )) && e.contains("defines the nests: hole_0, hole_1, hole_2, hole_3"),
        "{e}"
    );
    // x_mm on a nest row
    let row12 = lines[11].replacen(",,,", ",1.5,,", 1);
    let bad = edit(12, &row12);
    let e = run(2, identify(&bad, ARM7));
    assert!(
        e.contains("line 12, column x_mm") && e.contains("a nest row takes no x_mm"),
        "{e}"
    );
    // a nest row naming the sphere
    let row7 = lines[6].replacen("nest,hole_0,", "nest,sphere_25,", 1);
    let bad = edit(7, &row7);
    let e = run(2, identify(&bad, ARM7));
    assert!(
        e.contains("line 7, column kind") && e.contains("is a sphere"),
        "{e}"
    );
    // an angle beyond one turn (beyond its joint's range only, it is accepted: see
    // joint_logs_of_a_real_kinova_are_read_as_recorded), and a NaN
    let mut f: Vec<String> = lines[5].split(',').map(String::from).collect();
    f[3] = "400".into(); // theta2_deg, range +-100
    let bad = edit(6, &f.join(","));
    let e = run(2, identify(&bad, ARM7));
    assert!(
        e.contains("line 6, column theta2_deg: joint 2 at 400 deg is outside the range"),
        "{e}"
    );
    f[3] = "NaN".into();
    let bad = edit(6, &f.join(","));
    let e = run(2, identify(&bad, ARM7));
    assert!(
        e.contains("line 6, column theta2_deg") && e.contains("not a finite number"),
        "{e}"
    );
    assert!(!out.exists(), "nothing written");
}

/// `<repo>/../shared/realdata/mukca`, relative to the repository (the directory the tests
/// run armcal in), if it is there.
fn mukca() -> Option<&'static str> {
    const D: &str = "../shared/realdata/mukca";
    if root().join(D).join("urdf/gen3lite.urdf").is_file() {
        Some(D)
    } else {
        // the test harness captures println! and eprintln! of a passing test: write to
        // the real standard error, so that the skip shows in the normal output
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED (real data absent): {D} is absent beside the repository: the tests on the real Kinova are skipped (the MUKCa recordings live outside this repository: see the README, Real data)"
        );
        None
    }
}

/// The `warning:` lines of a run's standard error.
fn warnings(o: &Output) -> Vec<String> {
    String::from_utf8_lossy(&o.stderr)
        .lines()
        .filter(|l| l.starts_with("warning:"))
        .map(String::from)
        .collect()
}

#[test]
fn joint_logs_of_a_real_kinova_are_read_as_recorded() {
    let Some(mukca) = mukca() else { return };
    let dir = tmp();
    let kinova = dir.path().join("kinova.toml");
    ok(
        &armcal(&[
            "import",
            "urdf",
            &format!("{mukca}/urdf/gen3lite.urdf"),
            "--base",
            "kinova_base_link",
            "--tip",
            "ball_link",
            "--output",
            s(&kinova),
        ]),
        "import urdf",
    );
    let art = dir.path().join("sockets.toml");
    std::fs::write(
        &art,
        "[[nest]]\nname = \"front/hole_0\"\n[[nest]]\nname = \"front/hole_1\"\n\
         [[length]]\nbetween = [\"front/hole_0\", \"front/hole_1\"]\nlength_mm = 50.0\n\
         std_mm = 0.05\n",
    )
    .unwrap();
    let logs: Vec<String> = (0..2)
        .map(|k| format!("{mukca}/data/dinova_1/front/hole_{k}.csv"))
        .collect();
    // the recorded angles, read here independently: joint 6 beyond the URDF's +-119.75 deg
    let m = read_machine(&kinova).unwrap();
    let rows: Vec<Vec<Vec<f64>>> = logs
        .iter()
        .map(|p| {
            std::fs::read_to_string(root().join(p))
                .unwrap()
                .lines()
                .filter(|l| !l.trim().is_empty())
                .map(|l| l.split(',').map(|v| v.trim().parse().unwrap()).collect())
                .collect()
        })
        .collect();
    let mut want = Vec::new();
    for (p, q) in logs.iter().zip(&rows) {
        for (k, link) in m.links().iter().enumerate() {
            let deg: Vec<f64> = q.iter().map(|r| rad_to_deg(r[k])).collect();
            let lo = deg.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = deg.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let (dlo, dhi) = link.range_deg();
            if lo < dlo - 0.01 || hi > dhi + 0.01 {
                assert_eq!(k, 5, "only joint 6 is beyond its range in {p}");
                want.push(format!(
                    "warning: {p}: joint 6 recorded {lo:.2}..{hi:.2} deg, beyond its declared \
                     range [-119.75, 119.75] deg (the machine file's limits are not the \
                     robot's?): accepted"
                ));
            }
        }
    }
    assert_eq!(want.len(), 2, "joint 6 is beyond its range in both files");
    let identify = |data: &[&str], out: &Path| {
        let mut args: Vec<&str> = vec!["identify", "--machine", s(&kinova), "--artefacts", s(&art)];
        args.extend_from_slice(data);
        args.extend(["--output", s(out)]);
        armcal(&args)
    };
    let from_logs = dir.path().join("logs.json");
    let spec: Vec<String> = logs
        .iter()
        .enumerate()
        .map(|(k, p)| format!("front/hole_{k}={p}"))
        .collect();
    let o = identify(
        &[
            "--joint-log",
            &spec[0],
            "--joint-log",
            &format!("nest:{}", spec[1]),
        ],
        &from_logs,
    );
    ok(&o, "identify --joint-log");
    assert_eq!(
        warnings(&o),
        want,
        "one warning per joint and file, on standard error"
    );
    assert!(!String::from_utf8_lossy(&o.stdout).contains("recorded"));
    let r = read_ident_result(&from_logs).unwrap();
    for w in &want {
        assert!(
            r.warnings.iter().any(|x| w.ends_with(x.as_str())),
            "{w} not in the result's warnings {:?}",
            r.warnings
        );
    }
    // the same angles as a headered degree CSV give the same rows, so the same result
    let mut csv = String::from("kind,target");
    for k in 1..=6 {
        csv.push_str(&format!(",theta{k}_deg"));
    }
    csv.push('\n');
    for (k, q) in rows.iter().enumerate() {
        for r in q {
            let deg: Vec<String> = r.iter().map(|v| rad_to_deg(*v).to_string()).collect();
            csv.push_str(&format!("nest,front/hole_{k},{}\n", deg.join(",")));
        }
    }
    let deg_file = dir.path().join("front-deg.csv");
    std::fs::write(&deg_file, csv).unwrap();
    let from_deg = dir.path().join("deg.json");
    let o = identify(&["--data", s(&deg_file)], &from_deg);
    ok(&o, "identify --data");
    // one file now: one warning, over the span of both recordings
    let six: Vec<f64> = rows.iter().flatten().map(|r| rad_to_deg(r[5])).collect();
    let (lo, hi) = six
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    assert_eq!(
        warnings(&o),
        [format!(
            "warning: {}: joint 6 recorded {lo:.2}..{hi:.2} deg, beyond its declared range \
             [-119.75, 119.75] deg (the machine file's limits are not the robot's?): accepted",
            s(&deg_file)
        )]
    );
    let d = read_ident_result(&from_deg).unwrap();
    assert_eq!((r.data.rows, d.data.rows), (40, 40));
    assert_eq!(r.data.by_target, d.data.by_target);
    assert_eq!(r.params.len(), d.params.len());
    for (x, y) in r.params.iter().zip(&d.params) {
        assert_eq!((&x.name, x.held), (&y.name, y.held));
        assert!(
            (x.value - y.value).abs() < 1e-9,
            "{}: {} {}",
            x.name,
            x.value,
            y.value
        );
    }
    assert!((r.residual_rms_mm - d.residual_rms_mm).abs() < 1e-9 * d.residual_rms_mm);
}

#[test]
fn joint_log_errors_name_the_place() {
    let dir = tmp();
    let out = dir.path().join("r.json");
    let log = |name: &str, text: &str| -> PathBuf {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let run = |code: i32, joint_logs: &[String]| {
        let mut args: Vec<&str> = vec!["identify", "--machine", ARM7, "--artefacts", ARM7_ART];
        for j in joint_logs {
            args.extend(["--joint-log", j.as_str()]);
        }
        args.extend(["--output", s(&out)]);
        fails(code, &args)
    };
    let row = "0.1, 0.2,0.3,0.4,0.5,0.6,0.7\n";
    let good = log("good.csv", &row.repeat(3));
    // a target the artefacts file does not define: named, with the ones it does
    let e = run(2, &[format!("hole_9={}", s(&good))]);
    assert!(
        e.contains(&format!("--joint-log hole_9={}", s(&good)))
            && e.contains(&format!(
                "{}: the joint log's target `hole_9` is not in the artefacts file {ARM7_ART} \
                 (it defines the nests: hole_0, hole_1, hole_2, hole_3)",
                s(&good)
            )),
        "{e}"
    );
    let e = run(2, &[format!("sphere:hole_0={}", s(&good))]);
    assert!(
        e.contains("`hole_0` is a nest in the artefacts file") && e.contains("as sphere rows"),
        "{e}"
    );
    let e = run(2, &[format!("cone:hole_0={}", s(&good))]);
    assert!(
        e.contains("`cone:hole_0` is not in the artefacts file"),
        "{e}"
    );
    // a wrong column count, a value beyond one turn, a NaN, a header: file, line, column
    let cases = [
        ("six.csv", format!("{row}\n0.1,0.2,0.3,0.4,0.5,0.6\n"), "line 3, column 7: expected 7 joint angles in radians separated by commas, found 6 fields"),
        ("eight.csv", format!("{row}0,0,0,0,0,0,0,0\n"), "line 2, column 8: expected 7 joint angles in radians separated by commas, found 8 fields"),
        ("far.csv", format!("{row}0,6.981317007977318,0,0,0,0,0\n"), "line 2, column 2: joint 2 at 6.98131700797731"),
        ("nan.csv", format!("{row}{row}0,0,0,nan,0,0,0\n"), "line 3, column 4: joint 4: `nan` is not a finite number (radians)"),
        ("header.csv", format!("q1,q2,q3,q4,q5,q6,q7\n{row}"), "line 1: expected 7 joint angles in radians separated by commas (a joint log has no header row)"),
    ];
    for (name, text, want) in cases {
        let p = log(name, &text);
        let e = run(
            2,
            &[format!("hole_0={}", s(&good)), format!("hole_1={}", s(&p))],
        );
        assert!(e.contains(&format!("{}, {want}", s(&p))), "{name}: {e}");
    }
    let e = run(
        2,
        &[format!("hole_0={}", s(&dir.path().join("missing.csv")))],
    );
    assert!(e.contains("missing.csv"), "{e}");
    // the option's own form, and no data at all
    let e = run(2, &[s(&good).to_string()]);
    assert!(e.contains("[KIND:]TARGET=PATH"), "{e}");
    let e = fails(
        2,
        &[
            "identify",
            "--machine",
            ARM7,
            "--artefacts",
            ARM7_ART,
            "--output",
            s(&out),
        ],
    );
    assert!(e.contains("--data"), "{e}");
    only(
        dir.path(),
        &[
            "good.csv",
            "six.csv",
            "eight.csv",
            "far.csv",
            "nan.csv",
            "header.csv",
        ],
    );
}

#[test]
fn the_same_file_twice_is_refused_through_a_hard_link_or_a_symbolic_link() {
    let dir = tmp();
    let out = dir.path().join("r.json");
    let data = dir.path().join("d.csv");
    std::fs::write(
        &data,
        "kind,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,theta7_deg\n\
         nest,hole_0,1,2,3,4,5,6,7\n",
    )
    .unwrap();
    let hard = dir.path().join("hard.csv");
    std::fs::hard_link(&data, &hard).unwrap();
    let log = dir.path().join("log.csv");
    std::fs::write(&log, "0.1,0.2,0.3,0.4,0.5,0.6,0.7\n").unwrap();
    let log_hard = dir.path().join("log-hard.csv");
    std::fs::hard_link(&log, &log_hard).unwrap();
    let link = dir.path().join("link.csv");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&log, &link).unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["identify", "--machine", ARM7, "--artefacts", ARM7_ART];
        args.extend_from_slice(extra);
        args.extend(["--output", s(&out)]);
        fails(2, &args)
    };
    let e = run(&["--data", s(&data), "--data", s(&hard)]);
    assert!(
        e.contains(&format!(
            "--data {} is the same file as --data {}: its rows would count twice",
            s(&hard),
            s(&data)
        )),
        "{e}"
    );
    let j0 = format!("hole_0={}", s(&log));
    let j1 = format!("hole_1={}", s(&log_hard));
    let e = run(&["--joint-log", &j0, "--joint-log", &j1]);
    assert!(
        e.contains(&format!(
            "--joint-log {} is the same file as --joint-log {}",
            s(&log_hard),
            s(&log)
        )),
        "{e}"
    );
    let j1 = format!("sphere:sphere_25={}", s(&hard));
    let e = run(&["--data", s(&data), "--joint-log", &j1]);
    assert!(
        e.contains(&format!(
            "--joint-log {} is the same file as --data {}",
            s(&hard),
            s(&data)
        )),
        "{e}"
    );
    #[cfg(unix)]
    {
        let j1 = format!("hole_1={}", s(&link));
        let e = run(&["--joint-log", &j0, "--joint-log", &j1]);
        assert!(e.contains("is the same file as --joint-log"), "{e}");
    }
    assert!(!out.exists(), "nothing written");
}

#[test]
fn option_errors() {
    let dir = tmp();
    let data = simulate_arm7(dir.path(), "d.csv", &[]);
    let before = std::fs::read(&data).unwrap();
    let base = |extra: &[&str], output: &Path| -> Vec<String> {
        let mut v: Vec<String> = [
            "identify",
            "--machine",
            ARM7,
            "--data",
            s(&data),
            "--artefacts",
            ARM7_ART,
            "--output",
            s(output),
        ]
        .iter()
        .map(|x| x.to_string())
        .collect();
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    let run = |code: i32, args: Vec<String>| {
        let v: Vec<&str> = args.iter().map(String::as_str).collect();
        fails(code, &v)
    };
    let out = dir.path().join("r.json");
    // --output equal to --data
    let e = run(2, base(&[], &data));
    assert!(e.contains("--data"), "{e}");
    assert_eq!(
        std::fs::read(&data).unwrap(),
        before,
        "the data are untouched"
    );
    // --write-machine equal to --machine
    let e = run(2, base(&["--write-machine", ARM7], &out));
    assert!(e.contains("--machine"), "{e}");
    // a parameter selection the machine does not have
    let e = run(2, base(&["--params", "link9.a"], &out));
    assert!(
        e.contains("--params") && e.contains("link1 .. link7"),
        "{e}"
    );
    let e = run(2, base(&["--params", "dalpha,phase"], &out));
    assert!(e.contains("unknown parameter selection `phase`"), "{e}");
    // Monte Carlo without a noise model; too many trials (the library's limit)
    let e = run(2, base(&["--monte-carlo", "50"], &out));
    assert!(
        e.contains("--monte-carlo") && e.contains("noise model"),
        "{e}"
    );
    let e = run(
        2,
        base(
            &[
                "--monte-carlo",
                "100000000",
                "--instrument-noise-mm",
                "0.005",
            ],
            &out,
        ),
    );
    assert!(e.contains("Monte Carlo trials"), "{e}");
    // a noise model needs instrument noise (the library's rule)
    let e = run(2, base(&["--encoder-noise-arcsec", "2"], &out));
    assert!(e.contains("instrument"), "{e}");
    // noise options beyond the limits
    let e = run(2, base(&["--instrument-noise-mm", "11"], &out));
    assert!(e.contains("limit of 10 mm"), "{e}");
    let e = run(2, base(&["--encoder-noise-arcsec", "-1"], &out));
    assert!(e.contains("-1"), "{e}");
    // the same data file twice
    let mut twice = base(&[], &out);
    twice.extend(["--data".to_string(), s(&data).to_string()]);
    let e = run(2, twice);
    assert!(e.contains("same file"), "{e}");
    only(dir.path(), &["d.csv"]);
}

/// Random joint angles within the 7-axis arm's ranges, all said to be seated in `hole_0`.
fn garbage_rows() -> String {
    let mut text = String::from(
        "kind,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,theta7_deg\n",
    );
    let ranges = [180.0, 100.0, 180.0, 150.0, 180.0, 120.0, 180.0];
    for k in 0..40 {
        let q: Vec<String> = ranges
            .iter()
            .enumerate()
            .map(|(i, r)| format!("{:.6}", r * ((k * 31 + i * 17) as f64 * 1.618).sin()))
            .collect();
        text.push_str(&format!("nest,hole_0,{}\n", q.join(",")));
    }
    text
}

#[test]
fn garbage_data_fail_and_write_nothing() {
    let dir = tmp();
    let data = dir.path().join("g.csv");
    std::fs::write(&data, garbage_rows()).unwrap();
    let art = dir.path().join("a.toml");
    std::fs::write(&art, "[[nest]]\nname = \"hole_0\"\n").unwrap();
    let out = dir.path().join("r.json");
    let m = dir.path().join("m.toml");
    let e = fails(
        1,
        &[
            "identify",
            "--machine",
            ARM7,
            "--data",
            s(&data),
            "--artefacts",
            s(&art),
            "--output",
            s(&out),
            "--write-machine",
            s(&m),
        ],
    );
    // the library refuses such a result as implausible, or finds it does not converge, or
    // that the rows determine nothing: a failed computation in each case
    assert!(
        e.contains("implausible") || e.contains("did not converge") || e.contains("determine none"),
        "{e}"
    );
    assert!(e.contains("cannot identify"), "{e}");
    only(dir.path(), &["g.csv", "a.toml"]);
}

/// The same garbage seated in a nest whose position is given: refused as a failed
/// computation (it once panicked on an empty selection in `observe::select`).
#[test]
fn garbage_data_in_a_known_nest() {
    let dir = tmp();
    let data = dir.path().join("g.csv");
    std::fs::write(&data, garbage_rows()).unwrap();
    let art = dir.path().join("a.toml");
    std::fs::write(
        &art,
        "[[nest]]\nname = \"hole_0\"\nposition_mm = [800, 200, 100]\n",
    )
    .unwrap();
    let out = dir.path().join("r.json");
    fails(
        1,
        &[
            "identify",
            "--machine",
            ARM7,
            "--data",
            s(&data),
            "--artefacts",
            s(&art),
            "--output",
            s(&out),
        ],
    );
    only(dir.path(), &["g.csv", "a.toml"]);
}

#[test]
fn simulate_artefacts_errors() {
    let dir = tmp();
    let out = dir.path().join("d.csv");
    let sim = |art: &str, extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = [
            "simulate-artefacts",
            "--truth",
            ARM7_TRUTH,
            "--artefacts",
            art,
            "--seed",
            "1",
            "--output",
            s(&out),
        ]
        .iter()
        .map(|x| x.to_string())
        .collect();
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    let run = |code: i32, args: Vec<String>| {
        let v: Vec<&str> = args.iter().map(String::as_str).collect();
        fails(code, &v)
    };
    // the identification file has no positions: the first nest is named, with its line
    let e = run(2, sim(ARM7_ART, &["--postures", "5"]));
    assert!(
        e.contains(&format!("{ARM7_ART}, line 6"))
            && e.contains("nest `hole_0` has no position_mm"),
        "{e}"
    );
    // bounded counts
    let e = run(2, sim(ARM7_ART_TRUTH, &["--postures", "10001"]));
    assert!(e.contains("from 1 to 10000"), "{e}");
    let e = run(2, sim(ARM7_ART_TRUTH, &["--postures", "0"]));
    assert!(e.contains("from 1 to 10000"), "{e}");
    let e = run(
        2,
        sim(
            ARM7_ART_TRUTH,
            &["--postures", "5", "--reference-points", "100001"],
        ),
    );
    assert!(e.contains("from 0 to 100000"), "{e}");
    // a nest out of reach
    let far = dir.path().join("far.toml");
    std::fs::write(
        &far,
        "[[nest]]\nname = \"moon\"\nposition_mm = [9000, 0, 0]\n",
    )
    .unwrap();
    let e = run(2, sim(s(&far), &["--postures", "2"]));
    assert!(
        e.contains("nest `moon`") && e.contains("out of the arm's reach"),
        "{e}"
    );
    // an instrument frame said to be the base, and an instrument pose
    let base = dir.path().join("base.toml");
    std::fs::write(&base, "[instrument]\nframe = \"base\"\n").unwrap();
    let e = run(
        2,
        sim(
            s(&base),
            &[
                "--postures",
                "2",
                "--reference-points",
                "10",
                "--instrument-pose",
                "1,0,0,0,0,0",
            ],
        ),
    );
    assert!(e.contains("--instrument-pose"), "{e}");
    // an artefacts file error is located
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[[sphere]]\nname = \"s\"\ndiameter_mm = -1\n").unwrap();
    let e = run(2, sim(s(&bad), &["--postures", "2"]));
    assert!(
        e.contains(&format!("{}, line 3", bad.display())) && e.contains("positive"),
        "{e}"
    );
    assert!(!out.exists());
    // reference points only, in the base frame
    ok(
        &armcal(
            &sim(s(&base), &["--postures", "1", "--reference-points", "10"])
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
        ),
        "points only",
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().filter(|l| l.starts_with("point,")).count(), 10);
}

// ---------------------------------------------------------------------------------------
// `armcal validate` (issue 18, items 6 and 7): an identified machine judged at nests it
// never saw, with the predicted uncertainty of its result's covariance and misfit.
// ---------------------------------------------------------------------------------------

/// Four held-out nests of the 7-axis arm on two bars (600 and 500 mm), away from the
/// training's: `(truth, unknown)` artefacts files in `dir`.
fn held_out_artefacts(dir: &Path) -> (PathBuf, PathBuf) {
    let nests = [
        ("v0", [-200.0, 900.0, 300.0]),
        ("v1", [400.0, 900.0, 300.0]),
        ("v2", [700.0, -500.0, 600.0]),
        ("v3", [700.0, -500.0, 100.0]),
    ];
    let lengths = "[[length]]\nbetween = [\"v0\", \"v1\"]\nlength_mm = 600.0\nstd_mm = 1e-9\n\n\
                   [[length]]\nbetween = [\"v2\", \"v3\"]\nlength_mm = 500.0\nstd_mm = 1e-9\n";
    let mut truth = String::new();
    let mut unknown = String::new();
    for (n, p) in nests {
        truth.push_str(&format!(
            "[[nest]]\nname = \"{n}\"\nposition_mm = [{}, {}, {}]\n\n",
            p[0], p[1], p[2]
        ));
        unknown.push_str(&format!("[[nest]]\nname = \"{n}\"\n\n"));
    }
    truth.push_str(lengths);
    unknown.push_str(lengths);
    let (t, u) = (dir.join("held-truth.toml"), dir.join("held.toml"));
    std::fs::write(&t, truth).unwrap();
    std::fs::write(&u, unknown).unwrap();
    (t, u)
}

/// `simulate-artefacts` of the 7-axis arm's truth at `artefacts` with 5 um and 2 arcsec.
fn simulate_noisy(dir: &Path, artefacts: &Path, file: &str, postures: &str, seed: u64) -> PathBuf {
    let out = dir.join(file);
    let seed = seed.to_string();
    let mut args = vec![
        "simulate-artefacts",
        "--truth",
        ARM7_TRUTH,
        "--artefacts",
        s(artefacts),
        "--postures",
        postures,
        "--seed",
        &seed,
        "--output",
        s(&out),
        "--overwrite",
    ];
    if !file.contains("noise-free") {
        args.extend(["--probing-noise-mm", "0.005", "--encoder-noise-arcsec", "2"]);
    }
    ok(&armcal(&args), "simulate-artefacts");
    out
}

/// Identify the 7-axis arm from its four example nests (noise stated), writing `r.json` and
/// `m.toml` in `dir`.
fn identify_arm7(dir: &Path, data: &Path) -> (PathBuf, PathBuf) {
    let (result, machine) = (dir.join("r.json"), dir.join("m.toml"));
    ok(
        &armcal(&[
            "identify",
            "--machine",
            ARM7,
            "--data",
            s(data),
            "--artefacts",
            ARM7_ART,
            "--instrument-noise-mm",
            "0.005",
            "--encoder-noise-arcsec",
            "2",
            "--output",
            s(&result),
            "--write-machine",
            s(&machine),
            "--overwrite",
        ]),
        "identify",
    );
    (result, machine)
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn validate_judges_held_out_nests_beside_the_nominal() {
    let dir = tmp();
    let d = dir.path();
    let train = simulate_noisy(d, Path::new(ARM7_ART_TRUTH), "train.csv", "20", 21);
    let (result, machine) = identify_arm7(d, &train);
    // the result carries the covariance of its free unknowns, and it reads back
    let r = read_ident_result(&result).unwrap();
    let c = r.covariance.as_ref().expect("a covariance");
    let free: Vec<&str> = r
        .params
        .iter()
        .filter(|p| !p.held)
        .map(|p| p.name.as_str())
        .collect();
    assert_eq!(c.names.iter().map(String::as_str).collect::<Vec<_>>(), free);
    assert!(c.names.iter().any(|n| n == "b_2_mm"), "{:?}", c.names);
    let block = r.machine_covariance(&result, 7).unwrap().expect("a block");
    assert!(block.params().len() > 10 && block.params().len() < c.names.len());

    let (held_truth, held) = held_out_artefacts(d);
    let data = simulate_noisy(d, &held_truth, "held.csv", "30", 22);
    let out = d.join("v.json");
    let stdout = ok(
        &armcal(&[
            "validate",
            "--machine",
            s(&machine),
            "--result",
            s(&result),
            "--data",
            s(&data),
            "--artefacts",
            s(&held),
            "--against",
            ARM7,
            "--json",
            s(&out),
        ]),
        "validate",
    );
    println!("{stdout}");
    for want in [
        "armcal validate: machine `",
        "judged on 120 rows",
        "uncertainty: from ",
        "the covariance of ",
        "spread_rms_mm",
        "centre_std_mm",
        "spread_max_mm",
        "against_rms_mm",
        "length_mm  measured_mm  error_mm  std_mm",
        "against_error_mm",
        "v0 - v1",
        "v2 - v3",
        "summary: 2 lengths judged",
        "figures -> ",
    ] {
        assert!(stdout.contains(want), "`{want}` in\n{stdout}");
    }
    let v = json(&out);
    for key in ["targets", "lengths", "summary", "uncertainty", "against"] {
        assert!(v.get(key).is_some(), "{key}");
    }
    assert_eq!(v["uncertainty"]["basis"], "result");
    assert!(v["uncertainty"]["covariance_params"].as_u64().unwrap() > 10);
    assert_eq!(v["targets"].as_array().unwrap().len(), 4);
    for t in v["targets"].as_array().unwrap() {
        assert_eq!(t["rows"], 30);
        assert_eq!(t["row_scatter_from"], "noise_model");
        let (rms, pred) = (
            t["spread_rms_mm"].as_f64().unwrap(),
            t["spread_rms_std_mm"].as_f64().unwrap(),
        );
        // 30 rows of 5 um and 2 arcsec: about 0.02 to 0.03 mm, as predicted within 30 %
        assert!(
            rms > 0.005 && rms < 0.1 && (rms / pred - 1.0).abs() < 0.3,
            "{t}"
        );
        assert!(t["spread_max_mm"].as_f64().unwrap() >= rms);
    }
    for (i, l) in v["lengths"].as_array().unwrap().iter().enumerate() {
        let (err, std, z) = (
            l["error_mm"].as_f64().unwrap(),
            l["std_mm"].as_f64().unwrap(),
            l["z"].as_f64().unwrap(),
        );
        assert!((z - err / std).abs() < 1e-12);
        // one seed: within 4 standard uncertainties (a 1-in-16000 chance of failing if right)
        assert!(z.abs() < 4.0, "{l}");
        assert!(std > 1e-4 && std < 0.05, "{l}");
        assert!(l["std_params_mm"].as_f64().unwrap() > 0.0);
        assert_eq!(l["length_mm"], [600.0, 500.0][i]);
        // the nominal is far worse on the same rows
        let a = &v["against"]["lengths"][i];
        assert_eq!(a["between"], l["between"]);
        assert!(
            a["error_mm"].as_f64().unwrap().abs() > 10.0 * err.abs().max(0.01),
            "{a}"
        );
    }
    for (t, a) in v["targets"]
        .as_array()
        .unwrap()
        .iter()
        .zip(v["against"]["targets"].as_array().unwrap())
    {
        assert_eq!(t["name"], a["name"]);
        assert!(
            a["spread_rms_mm"].as_f64().unwrap() > 10.0 * t["spread_rms_mm"].as_f64().unwrap(),
            "{a}"
        );
        // the other machine has no result: no prediction of its spread
        assert!(a["spread_rms_std_mm"].is_null());
    }
    assert!(
        v["against"]["summary"]["median_abs_error_mm"]
            .as_f64()
            .unwrap()
            > 0.1
    );
    let rep = armcal_io::validate_report::parse_validate_report(
        &out,
        &std::fs::read_to_string(&out).unwrap(),
    )
    .unwrap();
    assert_eq!(rep.lengths.len(), 2);

    // the truth on its own noise-free rows, without a result: no spread, no error
    let clean = simulate_noisy(d, &held_truth, "held-noise-free.csv", "12", 23);
    let out2 = d.join("truth.json");
    let stdout = ok(
        &armcal(&[
            "validate",
            "--machine",
            ARM7_TRUTH,
            "--data",
            s(&clean),
            "--artefacts",
            s(&held_truth),
            "--json",
            s(&out2),
        ]),
        "validate the truth",
    );
    assert!(stdout.contains("no --result"), "{stdout}");
    let v = json(&out2);
    assert_eq!(v["uncertainty"]["basis"], "own_scatter");
    for t in v["targets"].as_array().unwrap() {
        assert!(t["spread_rms_mm"].as_f64().unwrap() < 1e-6, "{t}");
        assert!(t["spread_max_mm"].as_f64().unwrap() < 1e-6, "{t}");
        // the given positions are the true centres: the data's frame is the truth's
        for e in t["centre_error_mm"].as_array().unwrap() {
            assert!(e.as_f64().unwrap().abs() < 1e-6, "{t}");
        }
    }
    for l in v["lengths"].as_array().unwrap() {
        assert!(l["error_mm"].as_f64().unwrap().abs() < 1e-6, "{l}");
    }
}

#[test]
fn validate_refuses_a_malformed_covariance_and_bad_input() {
    let dir = tmp();
    let d = dir.path();
    let train = simulate_noisy(d, Path::new(ARM7_ART_TRUTH), "train.csv", "12", 31);
    let (result, machine) = identify_arm7(d, &train);
    let (held_truth, held) = held_out_artefacts(d);
    let data = simulate_noisy(d, &held_truth, "held.csv", "8", 32);
    let text = std::fs::read_to_string(&result).unwrap();
    let out = d.join("v.json");
    let validate = |r: &Path| {
        vec![
            "validate".to_string(),
            "--machine".into(),
            s(&machine).into(),
            "--result".into(),
            s(r).into(),
            "--data".into(),
            s(&data).into(),
            "--artefacts".into(),
            s(&held).into(),
            "--json".into(),
            s(&out).into(),
        ]
    };
    let run = |code: i32, args: &[String]| {
        fails(code, &args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let bad = d.join("bad.json");
    let refused = |v: &serde_json::Value, want: &str| {
        std::fs::write(&bad, serde_json::to_string_pretty(v).unwrap()).unwrap();
        let e = run(2, &validate(&bad));
        assert!(
            e.contains(&bad.display().to_string()) && e.contains("covariance") && e.contains(want),
            "{want}: {e}"
        );
        assert!(!out.exists(), "nothing written");
    };
    // not square: a row short, a row too many
    let row = v["covariance"]["matrix_mm_rad"][0].clone();
    v["covariance"]["matrix_mm_rad"][1]
        .as_array_mut()
        .unwrap()
        .pop();
    refused(&v, "must be square");
    v["covariance"]["matrix_mm_rad"]
        .as_array_mut()
        .unwrap()
        .push(row);
    refused(&v, "must be square");
    // not symmetric
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let m = &mut v["covariance"]["matrix_mm_rad"];
    let x = m[0][1].as_f64().unwrap();
    m[0][1] = serde_json::json!(x + 1e-3 * (m[0][0].as_f64().unwrap() + 1e-6));
    refused(&v, "not symmetric");
    // not finite: JSON has no NaN, and a null is refused where it stands
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["covariance"]["matrix_mm_rad"][0][0] = serde_json::Value::Null;
    std::fs::write(&bad, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let e = run(2, &validate(&bad));
    assert!(
        e.contains(&format!("{}, line ", bad.display())) && e.contains("expected f64"),
        "{e}"
    );
    // a name that is not the machine's nor the result's
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let k = v["covariance"]["names"]
        .as_array()
        .unwrap()
        .iter()
        .position(|n| n == "b_2_mm")
        .unwrap();
    v["covariance"]["names"][k] = serde_json::json!("b_9_mm");
    refused(&v, "`b_9_mm`");
    // a result of a machine of another joint count
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["dof"] = serde_json::json!(6);
    std::fs::write(&bad, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let e = run(2, &validate(&bad));
    assert!(
        e.contains("the result is of a 6-joint machine, the machine judged has 7"),
        "{e}"
    );
    // a result written before the covariance existed is judged without part (a)
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v.as_object_mut().unwrap().remove("covariance");
    std::fs::write(&bad, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let stdout = ok(
        &armcal(
            &validate(&bad)
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
        ),
        "old result",
    );
    assert!(stdout.contains("holds no covariance"), "{stdout}");
    std::fs::remove_file(&out).unwrap();

    // the output may not replace an input
    let mut args = validate(&result);
    let n = args.len();
    args[n - 1] = s(&data).into();
    let e = run(2, &args);
    assert!(e.contains("--json") && e.contains("--data"), "{e}");
    // a target with one row
    let one = d.join("one.csv");
    let full = std::fs::read_to_string(&data).unwrap();
    let lines: Vec<&str> = full
        .lines()
        .filter(|l| !l.starts_with("nest,v1,"))
        .collect();
    let v1 = full.lines().find(|l| l.starts_with("nest,v1,")).unwrap();
    std::fs::write(&one, format!("{}\n{v1}\n", lines.join("\n"))).unwrap();
    let mut args = validate(&result);
    args[6] = s(&one).into();
    let e = run(2, &args);
    assert!(
        e.contains("`v1` has 1 row(s)") && e.contains("cannot judge"),
        "{e}"
    );
    // no data
    let e = run(
        2,
        &[
            "validate".to_string(),
            "--machine".into(),
            s(&machine).into(),
            "--artefacts".into(),
            s(&held).into(),
        ],
    );
    assert!(e.contains("--data"), "{e}");
    // another machine of another joint count
    let mut args = validate(&result);
    args.extend(["--against".to_string(), ROMER.into()]);
    let e = run(2, &args);
    assert!(e.contains("--against") && e.contains("6 joints"), "{e}");
    assert!(!out.exists(), "nothing written");
}

/// Issue 18, item 1: the prior's tolerances from the machine file's `[prior]` table and from
/// the command line (which wins); a bad table is refused at its line (exit 2); the result
/// carries each parameter's prior_std and the noise estimate.
#[test]
fn the_prior_from_the_machine_file_and_the_command_line() {
    let dir = tmp();
    let data = simulate_arm7(dir.path(), "d.csv", &["--probing-noise-mm", "0.005"]);
    let text = std::fs::read_to_string(root().join(ARM7)).unwrap();
    let machine = dir.path().join("m.toml");
    std::fs::write(
        &machine,
        format!("{text}\n[prior]\nlink_length_mm = 0.5\n[prior.params]\nb_4 = 5\n"),
    )
    .unwrap();
    let out = dir.path().join("r.json");
    let stdout = ok(
        &armcal(&[
            "identify",
            "--machine",
            s(&machine),
            "--data",
            s(&data),
            "--artefacts",
            ARM7_ART,
            "--prior",
            "a_3=0.25",
            "--prior-scale",
            "1",
            "--output",
            s(&out),
        ]),
        "identify with a [prior]",
    );
    assert!(
        stdout.contains("noise estimated from the residuals"),
        "{stdout}"
    );
    assert!(stdout.contains("link lengths 0.500 mm"), "{stdout}");
    let r = read_ident_result(&out).unwrap();
    let prior = |n: &str| r.param(n).and_then(|p| p.prior_std);
    assert_eq!(prior("d_3_mm"), Some(0.5));
    assert_eq!(prior("b_4_mm"), Some(5.0));
    assert_eq!(prior("a_3_mm"), Some(0.25));
    let ne = r.noise_estimate.as_ref().expect("noise_estimate");
    assert!(!ne.given && ne.prior_scale == 1.0);
    let nest = ne.kinds.iter().find(|k| k.kind == "nest").expect("nest");
    // simulated with 5 um: the estimate within 20 % (about 120 rows)
    let sigma = nest.sigma_mm.expect("sigma");
    assert!((sigma / 0.005 - 1.0).abs() < 0.2, "{sigma}");
    // a bad [prior] is refused at its line, nothing written
    std::fs::write(&machine, format!("{text}\n[prior]\ntwist_deg = -1\n")).unwrap();
    let out2 = dir.path().join("r2.json");
    let lines = text.lines().count();
    let err = fails(
        2,
        &[
            "identify",
            "--machine",
            s(&machine),
            "--data",
            s(&data),
            "--artefacts",
            ARM7_ART,
            "--output",
            s(&out2),
        ],
    );
    assert!(
        err.contains("twist_deg") && err.contains(&format!("line {}", lines + 3)),
        "{err}"
    );
    assert!(!out2.exists());
    // a bad --prior
    let err = fails(
        2,
        &[
            "identify",
            "--machine",
            ARM7,
            "--data",
            s(&data),
            "--artefacts",
            ARM7_ART,
            "--prior",
            "b_9=1",
            "--output",
            s(&out2),
        ],
    );
    assert!(err.contains("no parameter `b_9`"), "{err}");
}

/// Issue 18, item 4, end to end: a row labelled with the wrong nest is refused (exit 1)
/// naming its file and line and the nest it fits, nothing written; `--robust` down-weights
/// it and the result names it by file and line.
#[test]
fn a_mislabelled_row_is_named_by_file_and_line() {
    let dir = tmp();
    let data = simulate_arm7(dir.path(), "d.csv", &["--probing-noise-mm", "0.005"]);
    let text = std::fs::read_to_string(&data).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // the first row of the second nest, relabelled as the first nest
    let header = lines.iter().position(|l| l.starts_with("kind,")).unwrap();
    let first = lines[header + 1].split(',').nth(1).unwrap().to_string();
    let k = lines
        .iter()
        .position(|l| l.starts_with("nest,") && l.split(',').nth(1) != Some(&first))
        .unwrap();
    let other = lines[k].split(',').nth(1).unwrap().to_string();
    let mut out_lines: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    out_lines[k] = lines[k].replacen(&format!("nest,{other},"), &format!("nest,{first},"), 1);
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, out_lines.join("\n") + "\n").unwrap();
    let out = dir.path().join("r.json");
    let args = [
        "identify",
        "--machine",
        ARM7,
        "--data",
        s(&bad),
        "--artefacts",
        ARM7_ART,
        "--output",
        s(&out),
    ];
    let err = fails(1, &args);
    assert!(
        err.contains(&format!("line {} of {}", k + 1, s(&bad)))
            && err.contains(&format!("it fits {other}"))
            && err.contains("mislabelled?"),
        "{err}"
    );
    assert!(!out.exists());
    let mut robust = args.to_vec();
    robust.push("--robust");
    let stdout = ok(&armcal(&robust), "identify --robust");
    assert!(
        stdout.contains(&format!(
            "{}, line {}: `{first}` down-weighted",
            s(&bad),
            k + 1
        )),
        "{stdout}"
    );
    let r = read_ident_result(&out).unwrap();
    assert!(r
        .down_weighted
        .iter()
        .any(|w| w.line == k + 1 && w.sigma > 15.0));
}
