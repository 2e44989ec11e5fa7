//! Issue 19 (hardening, round two), classes 1 and 3 across the subcommands: every file
//! error names its file, line and column; an input given twice (under any spelling, a
//! symbolic or a hard link) is refused by one rule for every command with repeated inputs.
//! Each test checks the message, the exit code and the files left behind.

use super::common::{root, s};
use std::fs;
use std::path::Path;
use std::process::Command;

const ARM7: &str = "machines/arm7-2.5m.toml";
const ARM7_ART: &str = "examples/artefacts/arm7-nests.toml";

/// Runs a command that must fail with `code`; returns its standard error.
fn fails(code: i32, args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_armcal"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("the armcal binary runs");
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    assert_eq!(o.status.code(), Some(code), "armcal {args:?}: {stderr}");
    assert!(stderr.starts_with("armcal: error: "), "{stderr}");
    stderr
}

/// The names of the files in `d`, sorted.
fn files_in(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

// ------------------------------------------------------------ class 1: errors with a place

/// A spec value on line 4, after comments and a blank line, is refused at its line and
/// column; an unknown figure at its key; a syntax error at its place. No figures JSON.
#[test]
fn a_bad_spec_value_names_its_line_and_column() {
    let d = tempfile::tempdir().unwrap();
    let log = d.path().join("log.csv");
    fs::write(
        &log,
        "test,position,articulation,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,\
         theta5_deg,theta6_deg,theta7_deg\nspat,1,1,hole_0,0,10,20,30,40,50,60\n",
    )
    .unwrap();
    let spec = d.path().join("spec.toml");
    let json = d.path().join("figures.json");
    let cases = [
        (
            "# limits\n# mm\n\np_form_mm = -1\n",
            "line 4, column 13",
            "`p_form_mm` must be a number of mm > 0, found -1",
        ),
        (
            "p_size_mm = 0.01\n  p_frm_mm = 0.02\n",
            "line 2, column 3",
            "unknown figure `p_frm_mm`",
        ),
        (
            "# x\np_size_mm = \"a\"\n",
            "line 2, column 13",
            "found a string",
        ),
        (
            "p_size_mm = 0.01\np_size_mm = 0.02\n",
            "line 2, column 1",
            "duplicate key",
        ),
    ];
    for (text, at, what) in cases {
        fs::write(&spec, text).unwrap();
        let e = fails(
            2,
            &[
                "test",
                "b89.4.22",
                "--machine",
                ARM7,
                "--log",
                s(&log),
                "--artefacts",
                ARM7_ART,
                "--spec",
                s(&spec),
                "--json",
                s(&json),
            ],
        );
        assert!(e.contains(&format!("spec.toml, {at}")), "{text:?}: {e}");
        assert!(e.contains(what), "{text:?}: {e}");
        assert!(!json.exists());
    }
    assert_eq!(files_in(d.path()), ["log.csv", "spec.toml"]);
}

/// "The machine has 6 joints" names the header's real line when comments precede it, and
/// the column of the extra angle.
#[test]
fn a_pose_header_after_comments_is_named_at_its_own_line() {
    let d = tempfile::tempdir().unwrap();
    let poses = d.path().join("poses.csv");
    fs::write(
        &poses,
        "# poses\n# of an arm\n\ntheta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,\
         theta6_deg,theta7_deg\n0,0,0,0,0,0,0\n",
    )
    .unwrap();
    let out = d.path().join("out.csv");
    let e = fails(
        2,
        &[
            "fk",
            "--machine",
            "machines/romer-infinite-2.0.toml",
            "--angles",
            s(&poses),
            "--output",
            s(&out),
        ],
    );
    assert!(
        e.contains("poses.csv, line 4, column theta7_deg: ")
            && e.contains("the machine has 6 joints"),
        "{e}"
    );
    assert_eq!(files_in(d.path()), ["poses.csv"]);
    // a header and no rows: at the header's line
    fs::write(
        &poses,
        "# none\ntheta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg\n",
    )
    .unwrap();
    let e = fails(
        2,
        &[
            "fk",
            "--machine",
            "machines/romer-infinite-2.0.toml",
            "--angles",
            s(&poses),
        ],
    );
    assert!(
        e.contains("poses.csv, line 2: the file has a header but no poses"),
        "{e}"
    );
}

// ------------------------------------------------------ class 3: the same file twice

/// `report --data d --data <hard link>` and `--test t --test <link>` are refused as
/// `identify` refuses them, by device and inode; nothing is written.
#[test]
fn report_and_validate_refuse_the_same_input_twice_through_links() {
    let d = tempfile::tempdir().unwrap();
    let data = d.path().join("d.csv");
    fs::write(
        &data,
        "kind,target,theta1_deg,theta2_deg,theta3_deg,theta4_deg,theta5_deg,theta6_deg,theta7_deg\n\
         nest,hole_0,1,2,3,4,5,6,7\n",
    )
    .unwrap();
    let hard = d.path().join("hard.csv");
    fs::hard_link(&data, &hard).unwrap();
    let figures = d.path().join("t.json");
    fs::write(&figures, "{}\n").unwrap();
    let sym = d.path().join("sym.json");
    #[cfg(unix)]
    std::os::unix::fs::symlink(&figures, &sym).unwrap();
    #[cfg(not(unix))]
    fs::copy(&figures, &sym).unwrap();
    let result = d.path().join("result.json");
    fs::write(&result, "{}\n").unwrap();
    let html = d.path().join("report.html");
    let e = fails(
        2,
        &[
            "report",
            "--result",
            s(&result),
            "--data",
            s(&data),
            "--data",
            s(&hard),
            "--output",
            s(&html),
        ],
    );
    assert!(
        e.contains(&format!(
            "--data {} is the same file as --data {}: its rows would count twice",
            s(&hard),
            s(&data)
        )),
        "{e}"
    );
    #[cfg(unix)]
    {
        let e = fails(
            2,
            &[
                "report",
                "--result",
                s(&result),
                "--test",
                s(&figures),
                "--test",
                s(&sym),
                "--output",
                s(&html),
            ],
        );
        assert!(
            e.contains(&format!(
                "--test {} is the same file as --test {}: its figures would be shown twice",
                s(&sym),
                s(&figures)
            )),
            "{e}"
        );
    }
    let json = d.path().join("v.json");
    let e = fails(
        2,
        &[
            "validate",
            "--machine",
            ARM7,
            "--artefacts",
            ARM7_ART,
            "--data",
            s(&data),
            "--data",
            s(&hard),
            "--json",
            s(&json),
        ],
    );
    assert!(e.contains("is the same file as --data"), "{e}");
    assert!(!html.exists() && !json.exists());
    let mut want = vec!["d.csv", "hard.csv", "result.json", "sym.json", "t.json"];
    want.sort();
    assert_eq!(files_in(d.path()), want);
}
