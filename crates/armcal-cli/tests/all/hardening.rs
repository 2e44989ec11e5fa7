//! Issue 6 (hardening), class by class, across the subcommands: each test checks the exit
//! code, the message and the files left behind. Fixtures: `tests/fixtures/issue6_*`.

use super::common::{root, s};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const ROMER: &str = "machines/romer-infinite-2.0.toml";
const TRUTH: &str = "examples/truth/romer-paper-errors.toml";
const POSES: &str = "examples/data/poses.csv";
const FIX: &str = "crates/armcal-cli/tests/fixtures";

fn fixture(name: &str) -> String {
    format!("{FIX}/{name}")
}

/// What a run gave.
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
    assert!(
        !r.stderr.contains("panicked"),
        "armcal {args:?} panicked:\n{}",
        r.stderr
    );
    r
}

fn ok(args: &[&str]) -> Run {
    let r = run(args);
    assert_eq!(r.code, 0, "armcal {args:?} failed:\n{}", r.stderr);
    r
}

/// Runs a command that must fail with `code`; returns its standard error.
fn fails(code: i32, args: &[&str]) -> String {
    let r = run(args);
    assert_eq!(r.code, code, "armcal {args:?}: stderr:\n{}", r.stderr);
    assert!(
        r.stderr.starts_with("armcal: error: "),
        "armcal {args:?}: {}",
        r.stderr
    );
    r.stderr
}

fn dir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// armcal's temporary files (and any other hidden file) left in `d`.
fn hidden_files(d: &Path) -> Vec<String> {
    fs::read_dir(d)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

/// A noise-free measurement file of the ROMER in `d`.
fn cal_file(d: &Path) -> PathBuf {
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
    cal
}

fn json(p: &Path) -> serde_json::Value {
    let text = fs::read_to_string(p).unwrap();
    serde_json::from_str(text.trim_start_matches('\u{feff}')).expect("valid JSON")
}

// ---------------------------------------------------------------------------------------
// Printing before writing, and a closed or full standard output

/// Every subcommand, with the files it writes (in `d`; `cal.csv`, `r.json` and `s.csv`
/// are inputs of the later ones).
fn every_subcommand(d: &Path) -> Vec<(Vec<String>, Vec<PathBuf>)> {
    let p = |n: &str| d.join(n).to_str().unwrap().to_string();
    let v = |a: &[&str]| a.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    vec![
        (
            v(&[
                "simulate",
                "--machine",
                ROMER,
                "--truth",
                TRUTH,
                "--output",
                &p("cal.csv"),
            ]),
            vec![d.join("cal.csv")],
        ),
        (
            v(&[
                "calibrate",
                "--machine",
                ROMER,
                "--data",
                &p("cal.csv"),
                "--output",
                &p("r.json"),
                "--write-machine",
                &p("c.toml"),
            ]),
            vec![d.join("r.json"), d.join("c.toml")],
        ),
        (
            v(&[
                "simulate-sphere",
                "--truth",
                TRUTH,
                "--points",
                "6",
                "--output",
                &p("s.csv"),
            ]),
            vec![d.join("s.csv")],
        ),
        (
            v(&[
                "fk",
                "--machine",
                ROMER,
                "--angles",
                POSES,
                "--output",
                &p("fk.csv"),
            ]),
            vec![d.join("fk.csv")],
        ),
        (v(&["fk", "--machine", ROMER, "--angles", POSES]), vec![]),
        (
            v(&[
                "plan",
                "--machine",
                ROMER,
                "--output",
                &p("p.md"),
                "--poses",
                &p("p.csv"),
            ]),
            vec![d.join("p.md"), d.join("p.csv")],
        ),
        (
            v(&[
                "fit",
                "sphere",
                "--points",
                "examples/data/nist-sph16.csv",
                "--json",
            ]),
            vec![],
        ),
        (
            v(&[
                "verify",
                "--machine",
                ROMER,
                "--calibration",
                &p("r.json"),
                "--points",
                &p("s.csv"),
            ]),
            vec![],
        ),
        (v(&["paper-check"]), vec![]),
    ]
}

/// Run with standard output `out` (`None`: a pipe whose reading end is closed before armcal
/// writes); returns (exit code, stderr).
fn run_with_stdout(args: &[String], out: Option<fs::File>) -> (i32, String) {
    let closed = out.is_none();
    let mut child = Command::new(env!("CARGO_BIN_EXE_armcal"))
        .args(args)
        .current_dir(root())
        .stdout(match out {
            Some(f) => Stdio::from(f),
            None => Stdio::piped(),
        })
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    if closed {
        drop(child.stdout.take());
    }
    let o = child.wait_with_output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_closed_pipe_is_a_quiet_stop_and_the_files_are_written_first() {
    let d = dir();
    for (args, files) in every_subcommand(d.path()) {
        for f in &files {
            let _ = fs::remove_file(f);
        }
        let (code, err) = run_with_stdout(&args, None);
        assert_eq!(code, 0, "{args:?} with stdout closed: {err}");
        assert!(
            !err.contains("panicked") && !err.contains("error"),
            "{args:?}: {err}"
        );
        for f in &files {
            assert!(f.exists(), "{args:?}: {} not written", f.display());
        }
    }
    let r = json(&d.path().join("r.json"));
    assert_eq!(r["method"], "model");
    let m = fs::read_to_string(d.path().join("c.toml")).unwrap();
    assert!(m.contains("dalpha_deg") && m.contains("[probe]"), "{m}");
    assert!(
        hidden_files(d.path()).is_empty(),
        "{:?}",
        hidden_files(d.path())
    );
}

#[test]
fn a_full_disk_on_stdout_is_an_error_after_the_files_are_written() {
    let d = dir();
    for (args, files) in every_subcommand(d.path()) {
        for f in &files {
            let _ = fs::remove_file(f);
        }
        let full = fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let (code, err) = run_with_stdout(&args, Some(full));
        assert_eq!(code, 1, "{args:?} with stdout /dev/full: {err}");
        assert!(
            err.contains("armcal: error: cannot write the report to standard output\n")
                && err.contains("No space left on device"),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        for f in &files {
            assert!(
                fs::metadata(f).unwrap().len() > 0,
                "{args:?}: {}",
                f.display()
            );
        }
    }
    assert!(hidden_files(d.path()).is_empty());
    // the help, under the same rule
    let full = fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let (code, err) = run_with_stdout(&["calibrate".into(), "--help".into()], Some(full));
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("cannot write the help to standard output"),
        "{err}"
    );
    let (code, err) = run_with_stdout(&["--help".into()], None);
    assert_eq!(code, 0, "{err}");
}

// ---------------------------------------------------------------------------------------
// The atomic write: symbolic links, devices and FIFOs, read-only files, long names

#[test]
fn a_symbolic_link_is_followed_and_kept() {
    let d = dir();
    let cal = cal_file(d.path());
    let real = d.path().join("real.json");
    fs::write(&real, "old").unwrap();
    let link = d.path().join("out.json");
    std::os::unix::fs::symlink("real.json", &link).unwrap();
    ok(&[
        "calibrate",
        "--machine",
        ROMER,
        "--data",
        s(&cal),
        "--output",
        s(&link),
    ]);
    assert!(fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(json(&real)["method"], "model");
    assert!(hidden_files(d.path()).is_empty());

    // a link to nothing is refused, and nothing is created where it points
    let dangling = d.path().join("dangling.json");
    std::os::unix::fs::symlink("missing.json", &dangling).unwrap();
    let err = fails(
        2,
        &[
            "calibrate",
            "--machine",
            ROMER,
            "--data",
            s(&cal),
            "--output",
            s(&dangling),
        ],
    );
    assert!(
        err.contains("dangling.json: a symbolic link to a missing file (`missing.json`)"),
        "{err}"
    );
    assert!(!d.path().join("missing.json").exists());
}

#[test]
fn a_fifo_is_written_through_never_replaced() {
    use std::os::unix::fs::FileTypeExt;
    let d = dir();
    let fifo = d.path().join("pipe.csv");
    let st = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(st.success());
    let f2 = fifo.clone();
    let reader = std::thread::spawn(move || fs::read_to_string(f2).unwrap());
    ok(&[
        "fk",
        "--machine",
        ROMER,
        "--angles",
        POSES,
        "--output",
        s(&fifo),
    ]);
    let text = reader.join().unwrap();
    assert!(text.starts_with("pose,theta1_deg"), "{text}");
    assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo());
    assert!(hidden_files(d.path()).is_empty());
}

#[test]
fn read_only_files_directories_and_missing_directories_are_refused() {
    use std::os::unix::fs::PermissionsExt;
    let d = dir();
    let ro = d.path().join("ro.csv");
    fs::write(&ro, "previous\n").unwrap();
    fs::set_permissions(&ro, fs::Permissions::from_mode(0o444)).unwrap();
    let err = fails(
        2,
        &[
            "fk",
            "--machine",
            ROMER,
            "--angles",
            POSES,
            "--output",
            s(&ro),
        ],
    );
    assert!(err.contains("ro.csv: the file is read-only"), "{err}");
    assert_eq!(fs::read_to_string(&ro).unwrap(), "previous\n");
    assert_eq!(
        fs::metadata(&ro).unwrap().permissions().mode() & 0o777,
        0o444
    );

    let err = fails(
        2,
        &[
            "fk",
            "--machine",
            ROMER,
            "--angles",
            POSES,
            "--output",
            s(d.path()),
        ],
    );
    assert!(err.contains("a directory, not a file"), "{err}");

    let missing = d.path().join("no/such/dir/out.csv");
    let err = fails(
        2,
        &[
            "fk",
            "--machine",
            ROMER,
            "--angles",
            POSES,
            "--output",
            s(&missing),
        ],
    );
    assert!(
        err.contains("the directory") && err.contains("does not exist"),
        "{err}"
    );
    assert!(hidden_files(d.path()).is_empty());
}

#[test]
fn a_long_target_name_works_and_a_replaced_file_keeps_its_mode() {
    use std::os::unix::fs::PermissionsExt;
    let d = dir();
    // 255 bytes, the longest name: the old `.name.tmpPID` did not fit
    let long = d.path().join(format!("{}.csv", "n".repeat(251)));
    ok(&[
        "simulate",
        "--machine",
        ROMER,
        "--truth",
        TRUTH,
        "--output",
        s(&long),
    ]);
    assert!(fs::read_to_string(&long)
        .unwrap()
        .contains("experiment,posture"));
    fs::set_permissions(&long, fs::Permissions::from_mode(0o640)).unwrap();
    ok(&[
        "simulate",
        "--machine",
        ROMER,
        "--truth",
        TRUTH,
        "--seed",
        "2",
        "--output",
        s(&long),
    ]);
    assert_eq!(
        fs::metadata(&long).unwrap().permissions().mode() & 0o777,
        0o640
    );
    assert!(hidden_files(d.path()).is_empty());
}

// ---------------------------------------------------------------------------------------
// An output may not overwrite an input

#[test]
fn an_output_that_is_an_input_is_refused_whatever_its_spelling() {
    let d = dir();
    let cal = cal_file(d.path());
    let before = fs::read(&cal).unwrap();
    fs::create_dir(d.path().join("sub")).unwrap();
    let other_spelling = d.path().join("sub/../cal.csv");
    let link = d.path().join("link.csv");
    std::os::unix::fs::symlink("cal.csv", &link).unwrap();
    let hard = d.path().join("hard.csv");
    fs::hard_link(&cal, &hard).unwrap();
    for out in [&cal, &other_spelling, &link, &hard] {
        let err = fails(
            2,
            &[
                "calibrate",
                "--machine",
                ROMER,
                "--data",
                s(&cal),
                "--output",
                s(out),
            ],
        );
        assert!(
            err.contains("`--output` is the same file as the input `--data`")
                && err.contains("--overwrite"),
            "{err}"
        );
        assert_eq!(
            fs::read(&cal).unwrap(),
            before,
            "the measurements are untouched"
        );
    }

    // --write-machine over --machine: refused, then allowed with --overwrite
    let m = d.path().join("m.toml");
    fs::copy(root().join(ROMER), &m).unwrap();
    let original = fs::read_to_string(&m).unwrap();
    let args = [
        "calibrate",
        "--machine",
        s(&m),
        "--data",
        s(&cal),
        "--write-machine",
        s(&m),
    ];
    let err = fails(2, &args);
    assert!(
        err.contains("`--write-machine` is the same file as the input `--machine`"),
        "{err}"
    );
    assert_eq!(fs::read_to_string(&m).unwrap(), original);
    let mut forced = args.to_vec();
    forced.push("--overwrite");
    ok(&forced);
    let replaced = fs::read_to_string(&m).unwrap();
    assert!(replaced.contains("(calibrated)"), "{replaced}");

    // two outputs that are one file: refused even with --overwrite, nothing written
    let x = d.path().join("x.out");
    for extra in [None, Some("--overwrite")] {
        let mut a = vec![
            "calibrate",
            "--machine",
            ROMER,
            "--data",
            s(&cal),
            "--output",
            s(&x),
            "--write-machine",
            s(&x),
        ];
        a.extend(extra);
        let err = fails(2, &a);
        assert!(
            err.contains("`--write-machine` and `--output` name the same file"),
            "{err}"
        );
        assert!(!x.exists());
    }

    // the other subcommands, by the same rule
    let poses = d.path().join("poses.csv");
    fs::copy(root().join(POSES), &poses).unwrap();
    let truth = d.path().join("truth.toml");
    fs::copy(root().join(TRUTH), &truth).unwrap();
    let p = d.path().join("p.out");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "fk",
                "--machine",
                ROMER,
                "--angles",
                s(&poses),
                "--output",
                s(&poses),
            ],
            "`--output` is the same file as the input `--angles`",
        ),
        (
            vec![
                "simulate",
                "--machine",
                ROMER,
                "--truth",
                s(&truth),
                "--output",
                s(&truth),
            ],
            "`--output` is the same file as the input `--truth`",
        ),
        (
            vec![
                "simulate-sphere",
                "--truth",
                s(&truth),
                "--output",
                s(&truth),
            ],
            "`--output` is the same file as the input `--truth`",
        ),
        (
            vec!["plan", "--machine", s(&truth), "--output", s(&truth)],
            "`--output` is the same file as the input `--machine`",
        ),
        (
            vec![
                "plan",
                "--machine",
                ROMER,
                "--output",
                s(&p),
                "--poses",
                s(&p),
            ],
            "`--poses` and `--output` name the same file",
        ),
    ];
    for (args, msg) in cases {
        let err = fails(2, &args);
        assert!(err.contains(msg), "{args:?}: {err}");
    }
    assert_eq!(
        fs::read(&poses).unwrap(),
        fs::read(root().join(POSES)).unwrap()
    );
    assert_eq!(
        fs::read(&truth).unwrap(),
        fs::read(root().join(TRUTH)).unwrap()
    );
    assert!(!p.exists());
    assert!(hidden_files(d.path()).is_empty());
}

#[test]
fn when_one_output_cannot_be_written_none_is() {
    use std::os::unix::fs::PermissionsExt;
    let d = dir();
    let cal = cal_file(d.path());
    let r = d.path().join("r.json");
    let err = fails(
        2,
        &[
            "calibrate",
            "--machine",
            ROMER,
            "--data",
            s(&cal),
            "--output",
            s(&r),
            "--write-machine",
            s(&d.path().join("nodir/c.toml")),
        ],
    );
    assert!(err.contains("does not exist"), "{err}");
    assert!(!r.exists(), "the result is not left behind");

    let ro = d.path().join("ro.toml");
    fs::write(&ro, "keep").unwrap();
    fs::set_permissions(&ro, fs::Permissions::from_mode(0o444)).unwrap();
    fails(
        2,
        &[
            "calibrate",
            "--machine",
            ROMER,
            "--data",
            s(&cal),
            "--output",
            s(&r),
            "--write-machine",
            s(&ro),
        ],
    );
    assert!(!r.exists());
    assert_eq!(fs::read_to_string(&ro).unwrap(), "keep");

    let md = d.path().join("p.md");
    fails(
        2,
        &[
            "plan",
            "--machine",
            ROMER,
            "--output",
            s(&md),
            "--poses",
            s(d.path()),
        ],
    );
    assert!(!md.exists());
    assert!(hidden_files(d.path()).is_empty());
}

// ---------------------------------------------------------------------------------------
// Garbage in: no confident numbers out

#[test]
fn garbage_measurements_and_the_wrong_machine_fail_with_exit_1_and_write_nothing() {
    let d = dir();
    let cal = cal_file(d.path());
    let good = fs::read_to_string(&cal).unwrap();
    let rewrite = |f: &dyn Fn(usize) -> [f64; 3]| -> String {
        let mut out = String::new();
        for (i, l) in good.lines().enumerate() {
            if l.starts_with('#') || l.starts_with("experiment") {
                out.push_str(l);
            } else {
                let mut v: Vec<String> = l.split(',').map(String::from).collect();
                let p = f(i);
                for k in 0..3 {
                    v[8 + k] = p[k].to_string();
                }
                out.push_str(&v.join(","));
            }
            out.push('\n');
        }
        out
    };
    let same = d.path().join("same.csv");
    fs::write(&same, rewrite(&|_| [100.0, 200.0, 300.0])).unwrap();
    let random = d.path().join("random.csv");
    // a fixed pseudo-random sequence
    fs::write(
        &random,
        rewrite(&|i| {
            let h = |k: usize| ((i * 7919 + k * 104_729) % 1000) as f64;
            [h(1), h(2), h(3)]
        }),
    )
    .unwrap();
    let r = d.path().join("r.json");
    let c = d.path().join("c.toml");
    let cases = [
        (same.as_path(), ROMER, "model"),
        (random.as_path(), ROMER, "model"),
        (random.as_path(), ROMER, "paper"),
        (cal.as_path(), &*fixture("issue6_wrong_arm.toml"), "model"),
        (cal.as_path(), &*fixture("issue6_wrong_arm.toml"), "paper"),
    ];
    for (data, machine, method) in cases {
        let err = fails(
            1,
            &[
                "calibrate",
                "--machine",
                machine,
                "--data",
                s(data),
                "--method",
                method,
                "--output",
                s(&r),
                "--write-machine",
                s(&c),
            ],
        );
        assert!(
            err.contains("cannot calibrate") && err.contains("implausible calibration"),
            "{method} on {}: {err}",
            data.display()
        );
        assert!(!r.exists() && !c.exists(), "nothing written");
    }
    // identical points with the paper's method: its plane fits see no plane
    let err = fails(
        2,
        &[
            "calibrate",
            "--machine",
            ROMER,
            "--data",
            s(&same),
            "--method",
            "paper",
        ],
    );
    assert!(err.contains("coincident points"), "{err}");
    assert!(hidden_files(d.path()).is_empty());
}

#[test]
fn absurd_machines_noise_and_coordinates_are_refused_before_any_work() {
    let d = dir();
    let out = d.path().join("o.csv");
    let err = fails(
        2,
        &[
            "fk",
            "--machine",
            &fixture("issue6_huge_length.toml"),
            "--angles",
            POSES,
        ],
    );
    assert!(
        err.contains(
            "issue6_huge_length.toml, line 21, column 8: `b_mm` of link 2 is 1e308 mm, \
                      beyond the limit of +-100000 mm"
        ),
        "{err}"
    );
    for (flag, value, msg) in [
        (
            "--instrument-noise-mm",
            "1e300",
            "beyond the limit of 10 mm",
        ),
        (
            "--encoder-noise-arcsec",
            "1e300",
            "beyond the limit of 3600 arcsec",
        ),
    ] {
        let r = run(&[
            "simulate",
            "--machine",
            ROMER,
            "--truth",
            TRUTH,
            flag,
            value,
            "--output",
            s(&out),
        ]);
        assert_eq!(r.code, 2, "{}", r.stderr);
        assert!(r.stderr.contains(msg), "{}", r.stderr);
        assert!(!out.exists());
    }
    let r = run(&[
        "simulate-sphere",
        "--truth",
        TRUTH,
        "--centre-mm=1e300,0,0",
        "--output",
        s(&out),
    ]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("beyond the limit of +-100000 mm"),
        "{}",
        r.stderr
    );

    let pts = d.path().join("far.csv");
    fs::write(
        &pts,
        "x_mm,y_mm,z_mm\n1e160,0,0\n0,1e160,0\n0,0,1e160\n-1e160,0,0\n0,0,-1e160\n",
    )
    .unwrap();
    let err = fails(2, &["fit", "sphere", "--points", s(&pts), "--json"]);
    assert!(
        err.contains(
            "far.csv, line 2, column x_mm: 1.000000e160 mm is beyond the limit of +-1000000 mm"
        ),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------
// Line numbers

#[test]
fn line_numbers_are_right_in_crlf_files_after_comments_blank_lines_and_quoted_newlines() {
    let err = fails(
        2,
        &[
            "fit",
            "sphere",
            "--points",
            &fixture("issue6_crlf_points.csv"),
        ],
    );
    assert!(
        err.contains("issue6_crlf_points.csv, line 9, column y_mm: `five` is not a number"),
        "{err}"
    );
    // the fixture's 160 deg is beyond joint 4's range: accepted with a warning since the
    // joint-limit policy (issue 18); turned into 400 deg (beyond one turn) it is refused
    let d = dir();
    let crlf = d.path().join("issue6_crlf_poses.csv");
    let text = fs::read_to_string(root().join(fixture("issue6_crlf_poses.csv"))).unwrap();
    assert!(text.contains("\r\n2,0,0,0,160,0,0\r\n"));
    fs::write(&crlf, text.replace("\r\n2,0,0,0,160,", "\r\n2,0,0,0,400,")).unwrap();
    for cmd in ["fk", "verify"] {
        let flag = if cmd == "fk" { "--angles" } else { "--points" };
        let err = fails(2, &[cmd, "--machine", ROMER, flag, s(&crlf)]);
        assert!(
            err.contains(
                "issue6_crlf_poses.csv, line 7, column theta4_deg: joint 4 at 400 deg \
                          is outside the range [-150, 150] deg"
            ),
            "{cmd}: {err}"
        );
    }
    let r = ok(&[
        "fk",
        "--machine",
        ROMER,
        "--angles",
        &fixture("issue6_crlf_poses.csv"),
    ]);
    assert!(
        r.stderr.contains(
            "issue6_crlf_poses.csv: joint 4 recorded 0.00..160.00 deg, beyond its declared \
             range [-150, 150] deg"
        ),
        "{}",
        r.stderr
    );
    // a measurement file turned into CRLF with a blank line and a comment inserted
    let d = dir();
    let cal = cal_file(d.path());
    let mut lines: Vec<String> = fs::read_to_string(&cal)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    lines.insert(4, String::new());
    lines.insert(5, "# inserted".into());
    lines[7] = lines[7].replacen("da6", "da9", 1); // line 8 of the file
    let bad = d.path().join("crlf.csv");
    fs::write(&bad, lines.join("\r\n") + "\r\n").unwrap();
    let err = fails(2, &["calibrate", "--machine", ROMER, "--data", s(&bad)]);
    assert!(
        err.contains("crlf.csv, line 8, column experiment: unknown experiment `da9`"),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------
// Unbounded counts

#[test]
fn counts_are_bounded_with_clear_errors() {
    for (f, n) in [
        ("issue6_count_2pow64.ds", "18446744073709551615"),
        ("issue6_count_2e9.ds", "2000000000"),
    ] {
        let err = fails(2, &["fit", "sphere", "--points", &fixture(f)]);
        assert!(
            err.contains(&format!(
                "{f}, line 1, column 1: the first line announces {n} points, more than the \
                 1000000 armcal reads from one file"
            )),
            "{err}"
        );
    }
    let d = dir();
    let out = d.path().join("o.csv");
    for (args, msg) in [
        (
            vec![
                "plan",
                "--machine",
                ROMER,
                "--repeats",
                "18446744073709551615",
            ],
            "from 1 to 1000",
        ),
        (
            vec!["plan", "--machine", ROMER, "--repeats", "0"],
            "from 1 to 1000",
        ),
        (
            vec!["plan", "--machine", ROMER, "--sweep-points", "100000"],
            "from 3 to 1000",
        ),
        (
            vec![
                "simulate",
                "--machine",
                ROMER,
                "--truth",
                TRUTH,
                "--repeats",
                "2000000000",
                "--output",
                s(&out),
            ],
            "from 1 to 1000",
        ),
        (
            vec![
                "simulate-sphere",
                "--truth",
                TRUTH,
                "--points",
                "1000000000",
                "--output",
                s(&out),
            ],
            "from 4 to 10000",
        ),
    ] {
        let r = run(&args);
        assert_eq!(r.code, 2, "{args:?}: {}", r.stderr);
        assert!(r.stderr.contains(msg), "{args:?}: {}", r.stderr);
    }
    assert!(!out.exists());
}

// ---------------------------------------------------------------------------------------
// One rule for joint angles, verify checks its calibration, fk reads its own output

#[test]
fn every_subcommand_checks_joint_angles_against_the_machine() {
    let d = dir();
    let log = d.path().join("log.csv");
    fs::write(
        &log,
        "point,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n\
         1,0,0,0,0,0,0\n2,10,0,0,0,0,0\n3,20,0,0,0,0,0\n4,373,0,0,0,0,0\n5,0,10,0,0,0,0\n",
    )
    .unwrap();
    let err = fails(2, &["verify", "--machine", ROMER, "--points", s(&log)]);
    assert!(
        err.contains("log.csv, line 5, column theta1_deg: joint 1 at 373 deg is outside the range [-180, 180]"),
        "{err}"
    );
    let cal = cal_file(d.path());
    let mut lines: Vec<String> = fs::read_to_string(&cal)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    let mut f: Vec<String> = lines[10].split(',').map(String::from).collect();
    f[5] = "-361".into(); // theta4 of the ROMER: [-150, 150], and beyond one turn
    lines[10] = f.join(",");
    let bad = d.path().join("bad.csv");
    fs::write(&bad, lines.join("\n")).unwrap();
    let err = fails(2, &["calibrate", "--machine", ROMER, "--data", s(&bad)]);
    assert!(
        err.contains(
            "bad.csv, line 11, column theta4_deg: angle -361 deg is out of range (|angle| <= 360"
        ),
        "{err}"
    );
    // encoder noise at a limit is not a range error: joint 5 at 180 deg plus 2 arcsec
    let noisy = d.path().join("noisy.csv");
    ok(&[
        "simulate",
        "--machine",
        ROMER,
        "--truth",
        TRUTH,
        "--encoder-noise-arcsec",
        "2",
        "--output",
        s(&noisy),
    ]);
    assert!(fs::read_to_string(&noisy).unwrap().contains(",180.0"));
    let r = ok(&["calibrate", "--machine", ROMER, "--data", s(&noisy)]);
    assert!(!r.stderr.contains("warning"), "{}", r.stderr);
}

#[test]
fn angles_beyond_the_declared_range_are_accepted_with_one_warning_per_joint_and_file() {
    let d = dir();
    // the ROMER's joint 4 is declared [-150, 150] deg and joint 6 [-88.02, 124.38] deg
    let log = d.path().join("log.csv");
    fs::write(
        &log,
        "point,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n\
         1,0,10,0,151,0,0\n2,10,0,0,-20,0,0\n3,20,0,0,160.5,0,-100\n4,0,0,10,155,0,0\n\
         5,0,10,0,0,10,0\n",
    )
    .unwrap();
    let want = [
        format!(
            "warning: {}: joint 4 recorded -20.00..160.50 deg, beyond its declared range \
             [-150, 150] deg (the machine file's limits are not the robot's?): accepted",
            s(&log)
        ),
        format!(
            "warning: {}: joint 6 recorded -100.00..0.00 deg, beyond its declared range \
             [-88.02, 124.38] deg (the machine file's limits are not the robot's?): accepted",
            s(&log)
        ),
    ];
    for (cmd, flag) in [("fk", "--angles"), ("verify", "--points")] {
        let r = ok(&[cmd, "--machine", ROMER, flag, s(&log)]);
        let warnings: Vec<&str> = r.stderr.lines().filter(|l| l.contains("warning")).collect();
        assert_eq!(warnings, want, "{cmd}: {}", r.stderr);
        assert!(!r.stdout.contains("warning"), "{cmd}: stdout {}", r.stdout);
    }
    // streamed to a file: the span is the whole file's, across blocks
    let out = d.path().join("out.csv");
    let r = ok(&[
        "fk",
        "--machine",
        ROMER,
        "--angles",
        s(&log),
        "--output",
        s(&out),
    ]);
    let warnings: Vec<&str> = r.stderr.lines().filter(|l| l.contains("warning")).collect();
    assert_eq!(warnings, want, "{}", r.stderr);
    // 400 deg (beyond one turn) and NaN stay errors, at their line and column
    for (value, line, message) in [
        (
            "400",
            4,
            "joint 4 at 400 deg is outside the range [-150, 150] deg",
        ),
        ("-400.5", 4, "joint 4 at -400.5 deg is outside the range"),
        ("NaN", 4, "not a finite number"),
        ("inf", 4, "not a finite number"),
    ] {
        let bad = d.path().join("bad.csv");
        let text = fs::read_to_string(&log)
            .unwrap()
            .replacen("160.5", value, 1);
        fs::write(&bad, text).unwrap();
        for (cmd, flag) in [("fk", "--angles"), ("verify", "--points")] {
            let err = fails(2, &[cmd, "--machine", ROMER, flag, s(&bad)]);
            assert!(
                err.contains(&format!("bad.csv, line {line}, column theta4_deg: "))
                    && err.contains(message),
                "{cmd} {value}: {err}"
            );
        }
    }
}

#[test]
fn verify_checks_the_calibrations_machine_method_and_errors() {
    let d = dir();
    let cal = cal_file(d.path());
    let r = d.path().join("r.json");
    ok(&[
        "calibrate",
        "--machine",
        ROMER,
        "--data",
        s(&cal),
        "--output",
        s(&r),
    ]);
    let log = d.path().join("s.csv");
    ok(&[
        "simulate-sphere",
        "--truth",
        TRUTH,
        "--points",
        "6",
        "--output",
        s(&log),
    ]);
    let base = fs::read_to_string(&r).unwrap();
    let edited = |from: &str, to: &str| {
        let p = d.path().join("edited.json");
        assert!(base.contains(from), "{from}");
        fs::write(&p, base.replacen(from, to, 1)).unwrap();
        p
    };
    let other = edited(
        "\"machine\": \"ROMER Infinite 2.0 (paper geometry)\"",
        "\"machine\": \"demo 2.5 m-class arm\"",
    );
    let args = |c: &Path| {
        vec![
            "verify".to_string(),
            "--machine".into(),
            ROMER.into(),
            "--calibration".into(),
            s(c).into(),
            "--points".into(),
            s(&log).into(),
        ]
    };
    let a = args(&other);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let err = fails(2, &a);
    // the key's line in the file, found as the error must find it (issue 19, class 1: a key
    // checked after the JSON is parsed is named with its line too)
    let line_of = |p: &Path, key: &str| {
        fs::read_to_string(p)
            .unwrap()
            .lines()
            .position(|l| l.trim_start().starts_with(&format!("\"{key}\":")))
            .unwrap()
            + 1
    };
    assert!(
        err.contains(&format!(
            "edited.json, line {}, column machine: the calibration was made for machine \
             `demo 2.5 m-class arm`, not `ROMER Infinite 2.0 (paper geometry)`",
            line_of(&other, "machine")
        )) && err.contains("--force"),
        "{err}"
    );
    let mut forced = a.clone();
    forced.push("--force");
    ok(&forced);

    let magic = edited("\"method\": \"model\"", "\"method\": \"magic\"");
    let a = args(&magic);
    let err = fails(2, &a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        err.contains(&format!(
            "line {}, column method: unknown method `magic`",
            line_of(&magic, "method")
        )),
        "{err}"
    );

    let v = json(&r);
    let da1 = v["delta_alpha_rad"][0].as_f64().unwrap();
    let huge = edited(&format!("{da1:?}"), "1.0");
    let a = args(&huge);
    let err = fails(2, &a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        err.contains(&format!(
            "line {}, column delta_alpha_rad: da1 = 1.0 rad is beyond the plausible",
            line_of(&huge, "delta_alpha_rad")
        )),
        "{err}"
    );

    // a byte-order mark is accepted in JSON, as in CSV and TOML
    let bom = d.path().join("bom.json");
    fs::write(&bom, format!("\u{feff}{base}")).unwrap();
    let a = args(&bom);
    ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let bom_toml = d.path().join("bom.toml");
    fs::write(
        &bom_toml,
        format!(
            "\u{feff}{}",
            fs::read_to_string(root().join(ROMER)).unwrap()
        ),
    )
    .unwrap();
    let bom_csv = d.path().join("bom.csv");
    fs::write(
        &bom_csv,
        format!(
            "\u{feff}{}",
            fs::read_to_string(root().join(POSES)).unwrap()
        ),
    )
    .unwrap();
    let out = ok(&["fk", "--machine", s(&bom_toml), "--angles", s(&bom_csv)]);
    assert!(out.stdout.contains("arm1-horizontal"), "{}", out.stdout);
}

#[test]
fn fk_output_reads_back_with_its_coordinates_replaced() {
    let d = dir();
    let a = d.path().join("a.csv");
    let b = d.path().join("b.csv");
    ok(&[
        "fk",
        "--machine",
        ROMER,
        "--angles",
        POSES,
        "--output",
        s(&a),
    ]);
    let r = ok(&[
        "fk",
        "--machine",
        TRUTH,
        "--angles",
        s(&a),
        "--output",
        s(&b),
    ]);
    assert!(
        r.stdout
            .contains("the input's own x_mm, y_mm, z_mm replaced by the computed x_mm, y_mm, z_mm"),
        "{}",
        r.stdout
    );
    let text = fs::read_to_string(&b).unwrap();
    let header = text.lines().next().unwrap();
    assert_eq!(
        header,
        "pose,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,x_mm,y_mm,z_mm"
    );
    // the values are the truth machine's, not the copied nominal ones
    assert_ne!(fs::read_to_string(&a).unwrap(), text);
    let direct = d.path().join("c.csv");
    ok(&[
        "fk",
        "--machine",
        TRUTH,
        "--angles",
        POSES,
        "--output",
        s(&direct),
    ]);
    assert_eq!(fs::read_to_string(&direct).unwrap(), text);
}

// ---------------------------------------------------------------------------------------
// Smaller ones

#[test]
fn a_missing_experiment_names_the_file() {
    let d = dir();
    let cal = cal_file(d.path());
    let text = fs::read_to_string(&cal).unwrap();
    let kept: Vec<&str> = text.lines().filter(|l| !l.starts_with("da3,B")).collect();
    let bad = d.path().join("no-da3b.csv");
    fs::write(&bad, kept.join("\n")).unwrap();
    let err = fails(2, &["calibrate", "--machine", ROMER, "--data", s(&bad)]);
    assert!(
        err.contains("no-da3b.csv: cannot calibrate")
            && err.contains("experiment da3 posture B: 0 point(s), at least 3 needed"),
        "{err}"
    );
}

#[test]
fn control_characters_are_escaped_and_long_values_cut() {
    let r = ok(&[
        "fk",
        "--machine",
        &fixture("issue6_escape_name.toml"),
        "--angles",
        POSES,
    ]);
    assert!(
        !r.stdout.contains('\u{1b}') && !r.stdout.contains('\u{7}'),
        "{:?}",
        r.stdout
    );
    assert!(
        r.stdout
            .starts_with("machine `evil\\u{1b}[31m red\\nsecond line\\u{7}`: probe-ball centre"),
        "{}",
        r.stdout
    );
    let d = dir();
    let cal = cal_file(d.path());
    let text = fs::read_to_string(&cal).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[3] = lines[3].replacen("da6", "\u{1b}]0;pwned\u{7}", 1);
    let bad = d.path().join("esc.csv");
    fs::write(&bad, lines.join("\n")).unwrap();
    let err = fails(2, &["calibrate", "--machine", ROMER, "--data", s(&bad)]);
    assert!(!err.contains('\u{1b}') && !err.contains('\u{7}'), "{err:?}");
    assert!(
        err.contains("unknown experiment `\\u{1b}]0;pwned\\u{7}`"),
        "{err}"
    );
    // a 1 MB field: the message shows 40 characters of it
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[3] = lines[3].replacen("da6", &"x".repeat(1 << 20), 1);
    fs::write(&bad, lines.join("\n")).unwrap();
    let err = fails(2, &["calibrate", "--machine", ROMER, "--data", s(&bad)]);
    assert!(err.len() < 400, "{} bytes", err.len());
    assert!(
        err.contains(&format!("unknown experiment `{}…`", "x".repeat(40))),
        "{err}"
    );
    // a file name with control characters
    let odd = d.path().join("a\u{1b}[2Jb.csv");
    let err = fails(2, &["fit", "sphere", "--points", s(&odd)]);
    assert!(
        err.contains("a\\u{1b}[2Jb.csv") && !err.contains('\u{1b}'),
        "{err:?}"
    );
}

#[test]
fn a_probe_ball_larger_than_the_sphere_is_an_error_not_a_negative_diameter() {
    let d = dir();
    let log = d.path().join("s.csv");
    ok(&[
        "simulate-sphere",
        "--truth",
        TRUTH,
        "--points",
        "6",
        "--output",
        s(&log),
    ]);
    let err = fails(
        1,
        &[
            "verify",
            "--machine",
            &fixture("issue6_big_ball.toml"),
            "--points",
            s(&log),
        ],
    );
    assert!(
        err.contains("s.csv: with the nominal model the probe-ball centres lie on a sphere of")
            && err.contains("not larger than the probe ball (50 mm"),
        "{err}"
    );
    let r = run(&[
        "verify",
        "--machine",
        &fixture("issue6_big_ball.toml"),
        "--points",
        s(&log),
        "--json",
    ]);
    assert_eq!(r.code, 1);
    assert!(r.stdout.is_empty(), "no numbers reported: {}", r.stdout);
}

/// Issue 19, defect class 6: the paper's six-axis commands given a 7-axis machine are bad
/// input (exit 2, nothing written), and the message points to what handles any arm.
#[test]
fn the_paper_commands_refuse_a_seven_axis_machine_as_bad_input() {
    let d = dir();
    let arm7 = "machines/arm7-2.5m.toml";
    let out = d.path().join("out.csv");
    for args in [
        vec!["plan", "--machine", arm7, "--output", s(&out)],
        vec![
            "simulate",
            "--machine",
            arm7,
            "--truth",
            arm7,
            "--output",
            s(&out),
        ],
        vec!["paper-check", "--sensitivities", "--machine", arm7],
    ] {
        let err = fails(2, &args);
        assert!(
            err.contains("defined for 6-axis arms")
                && err.contains("7 joints")
                && err.contains("armcal identify")
                && err.contains("armcal design"),
            "{args:?}: {err}"
        );
        assert!(!out.exists(), "{args:?}");
    }
}
