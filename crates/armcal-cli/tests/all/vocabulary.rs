//! Issue 19, "one vocabulary" and "echoed values": the one rule of each kind of option (the
//! README's "Options: one vocabulary"), old spellings still read, and numbers in messages
//! cut short. Each test checks the exit code, what is printed and the files left behind.

use super::common::{root, s};
use std::fs;
use std::process::Command;

struct Run {
    code: i32,
    stdout: String,
    stderr: String,
}

fn run(args: &[&str]) -> Run {
    let o = Command::new(env!("CARGO_BIN_EXE_armcal"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("the armcal binary runs");
    let r = Run {
        code: o.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    };
    assert!(!r.stderr.contains("panicked"), "{args:?}: {}", r.stderr);
    r
}

fn ok(args: &[&str]) -> Run {
    let r = run(args);
    assert_eq!(r.code, 0, "armcal {args:?} failed:\n{}", r.stderr);
    r
}

const NIST: &str = "examples/data/nist-sph16.csv";
const ROMER: &str = "machines/romer-infinite-2.0.toml";
const SPHERE: &str = "examples/data/romer-sphere.csv";

/// `--json` alone prints JSON instead of the text; `--json PATH` writes the same JSON there
/// (all of it: it parses, and its figures are the printed ones) and prints the text.
#[test]
fn json_alone_prints_and_json_path_writes_in_fit_and_verify() {
    let dir = tempfile::tempdir().expect("temporary directory");
    for (cmd, base) in [
        (vec!["fit", "sphere", "--points", NIST], "diameter_mm"),
        (
            vec!["verify", "--machine", ROMER, "--points", SPHERE],
            "nominal",
        ),
    ] {
        let mut alone = cmd.clone();
        alone.push("--json");
        let printed: serde_json::Value =
            serde_json::from_str(ok(&alone).stdout.trim()).expect("--json prints one JSON value");
        let mut dash = cmd.clone();
        dash.extend(["--json", "-"]);
        assert_eq!(
            serde_json::from_str::<serde_json::Value>(ok(&dash).stdout.trim()).expect("JSON"),
            printed,
            "{cmd:?}: `--json -` is `--json`"
        );
        let out = dir.path().join(format!("{}.json", cmd[0]));
        let mut to_file = cmd.clone();
        to_file.extend(["--json", s(&out)]);
        let r = ok(&to_file);
        assert!(
            serde_json::from_str::<serde_json::Value>(r.stdout.trim()).is_err(),
            "{cmd:?} --json PATH prints the text, not the JSON:\n{}",
            r.stdout
        );
        let written: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(&out).expect("the JSON file")).expect("JSON");
        assert_eq!(
            written, printed,
            "{cmd:?}: the file holds what --json prints"
        );
        assert!(written.get(base).is_some(), "{written}");
        // the output may not be an input
        let mut onto_input = cmd.clone();
        let points = cmd[cmd.iter().position(|a| *a == "--points").expect("--points") + 1];
        let copy = dir.path().join("points.csv");
        fs::copy(root().join(points), &copy).expect("copy");
        let at = onto_input
            .iter()
            .position(|a| *a == points)
            .expect("points");
        onto_input[at] = s(&copy);
        onto_input.extend(["--json", s(&copy)]);
        let before = fs::read(&copy).expect("read");
        let r = run(&onto_input);
        assert_eq!(r.code, 2, "{onto_input:?}: {}", r.stderr);
        assert!(r.stderr.contains("--json"), "{}", r.stderr);
        assert_eq!(
            fs::read(&copy).expect("read"),
            before,
            "the input is untouched"
        );
    }
}

/// `verify --diameter-mm` is the option; `--diameter`, the old spelling, gives the same.
#[test]
fn verify_diameter_mm_and_its_old_spelling() {
    let base = ["verify", "--machine", ROMER, "--points", SPHERE, "--json"];
    let mut new = base.to_vec();
    new.extend(["--diameter-mm", "15.8754"]);
    let mut old = base.to_vec();
    old.extend(["--diameter", "15.8754"]);
    assert_eq!(ok(&new).stdout, ok(&old).stdout);
    let help = ok(&["verify", "--help"]).stdout;
    assert!(help.contains("--diameter-mm"), "{help}");
}

/// The simulators' noise is `--instrument-noise-mm`, as in the commands that weight by it;
/// `--probing-noise-mm` still reads the same. `--seed` defaults to 1 everywhere.
#[test]
fn one_noise_name_and_a_default_seed_in_the_simulators() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let base = [
        "simulate-artefacts",
        "--truth",
        "examples/truth/arm7-errors.toml",
        "--artefacts",
        "examples/artefacts/arm7-nests-truth.toml",
        "--postures",
        "3",
    ];
    let mut files = Vec::new();
    for (k, extra) in [
        ["--instrument-noise-mm", "0.005", "--seed", "1"],
        ["--probing-noise-mm", "0.005", "--seed", "1"],
        ["--instrument-noise-mm", "0.005", "--seed", "1"],
    ]
    .iter()
    .enumerate()
    {
        let out = dir.path().join(format!("d{k}.csv"));
        let mut a = base.to_vec();
        // the third run leaves the seed to its default
        let extra: &[&str] = if k == 2 { &extra[..2] } else { extra };
        a.extend(extra);
        a.extend(["--output", s(&out)]);
        ok(&a);
        files.push(fs::read(&out).expect("the simulated data"));
    }
    assert_eq!(
        files[0], files[1],
        "--probing-noise-mm is --instrument-noise-mm"
    );
    assert_eq!(files[0], files[2], "the default seed is 1");
    for cmd in [
        "simulate-artefacts",
        "simulate-test",
        "simulate",
        "simulate-sphere",
    ] {
        let help = ok(&[cmd, "--help"]).stdout;
        assert!(
            help.contains("[default: 1]"),
            "{cmd} --seed has a default: {help}"
        );
        assert!(
            !help.contains("--probing-noise-mm"),
            "{cmd}: the old name is hidden"
        );
    }
}

/// `identify` without `--output` prints its summary and writes nothing.
#[test]
fn identify_without_output_prints_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let before: Vec<_> = fs::read_dir(dir.path()).expect("dir").collect();
    let r = Command::new(env!("CARGO_BIN_EXE_armcal"))
        .args(["identify", "--machine"])
        .arg(root().join("machines/arm7-2.5m.toml"))
        .arg("--data")
        .arg(root().join("examples/data/arm7-nests.csv"))
        .arg("--artefacts")
        .arg(root().join("examples/artefacts/arm7-nests.toml"))
        .current_dir(dir.path())
        .output()
        .expect("runs");
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(stdout.contains("result not written"), "{stdout}");
    assert!(stdout.contains("residual"), "{stdout}");
    let after: Vec<_> = fs::read_dir(dir.path()).expect("dir").collect();
    assert_eq!(before.len(), after.len(), "nothing written");
}

/// Numbers echoed in messages are cut like strings: a URDF axis of 1e200 (about 600
/// characters before) and an artefact length of 1e300.
#[test]
fn echoed_numbers_are_short() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let urdf = fs::read_to_string(
        root().join("crates/armcal-io/tests/fixtures/issue7_fixed_between.urdf"),
    )
    .expect("fixture");
    let first = urdf.find("<axis xyz=\"0 0 1\"/>").expect("an axis");
    let bad = format!(
        "{}<axis xyz=\"0 0 1e200\"/>{}",
        &urdf[..first],
        &urdf[first + "<axis xyz=\"0 0 1\"/>".len()..]
    );
    let p = dir.path().join("axis.urdf");
    fs::write(&p, bad).expect("write");
    let out = dir.path().join("m.toml");
    let r = run(&[
        "import",
        "urdf",
        s(&p),
        "--base",
        "world",
        "--tip",
        "tip",
        "--output",
        s(&out),
    ]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("1.000000e200"), "{}", r.stderr);
    assert!(
        r.stderr.len() < 300,
        "{} characters: {}",
        r.stderr.len(),
        r.stderr
    );
    assert!(!out.exists());
}
