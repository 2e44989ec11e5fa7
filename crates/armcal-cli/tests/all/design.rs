//! `armcal design` end to end (issue 22): the procedure, its curve and its postures are
//! written together; `simulate-artefacts --poses` turns the postures into a virtual arm's
//! data, which `identify` takes; a sequential design proposes the next postures from data
//! already measured; bad input exits 2 with a message, a target uncertainty out of reach 1.

use super::common::{armcal, s};
use std::process::Output;

fn tmp() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("armcal-design-")
        .tempdir()
        .unwrap()
}

fn ok(o: &Output, what: &str) -> String {
    assert!(
        o.status.success(),
        "{what}: exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

const ROMER: &str = "machines/romer-infinite-2.0.toml";
const ROMER_TRUTH: &str = "examples/truth/romer-paper-errors.toml";
const ROMER_ART: &str = "examples/artefacts/romer-nests.toml";
const ROMER_ART_TRUTH: &str = "examples/artefacts/romer-nests-truth.toml";
const ARM7: &str = "machines/arm7-2.5m.toml";
const ARM7_ART_TRUTH: &str = "examples/artefacts/arm7-nests-truth.toml";

/// The design of 30 postures on the ROMER: the procedure (steps numbered, blocks with their
/// predicted uncertainty, what stays unseen), the SVG curve beside it and the postures as
/// identification rows; the postures simulated on the true arm and identified.
#[test]
fn design_simulate_identify() {
    let d = tmp();
    let proc_ = d.path().join("procedure.md");
    let poses = d.path().join("poses.csv");
    let out = ok(
        &armcal(&[
            "design",
            "--machine",
            ROMER,
            "--artefacts",
            ROMER_ART_TRUTH,
            "--postures",
            "30",
            "--candidates",
            "300",
            "--output",
            s(&proc_),
            "--poses",
            s(&poses),
        ]),
        "design",
    );
    assert!(out.contains("30 postures"), "{out}");
    let text = std::fs::read_to_string(&proc_).unwrap();
    for want in [
        "# What to measure",
        "### Block 1 (postures 1-10)",
        "### Block 3 (postures 21-30)",
        "30. ",
        "## What stays unseen",
        "The arm's placement is not seen",
        "nest `hole_0`",
        "sphere `sphere_25`",
        "counter-clockwise",
        "seen from above",
    ] {
        assert!(text.contains(want), "{want}:\n{text}");
    }
    // the summary's words: the floor bounds what another choice could gain, and the
    // random-120 figure is reached, or not, in a sentence that reads
    assert!(
        text.contains("another choice of as many could gain at most that"),
        "{text}"
    );
    assert!(
        text.contains("the design reaches that with")
            || text.contains("the design does not reach that within its 30 postures"),
        "{text}"
    );
    // the ROMER's joints 1, 3 and 5 turn without end: the procedure turns them the short
    // way, never more than half a turn (-180 and 180 deg are one posture)
    let mut said = 0;
    for step in text.lines().filter(|l| l.contains(": joints [")) {
        for part in step.split(", ") {
            let endless = ["the base (joint 1) ", "joint 3 ", "joint 5 "]
                .iter()
                .any(|j| part.starts_with(j) || part.contains(&format!(": {j}")));
            let Some(by) = part.split(" by ").nth(1) else {
                continue;
            };
            let deg: f64 = by.split(' ').next().unwrap().parse().unwrap();
            if endless {
                said += 1;
                assert!(deg <= 180.0, "{part}: {step}");
            }
        }
    }
    assert!(said > 0, "{text}");
    let svg = std::fs::read_to_string(d.path().join("procedure-curve.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("designed"));
    let csv = std::fs::read_to_string(&poses).unwrap();
    let rows = csv
        .lines()
        .filter(|l| l.starts_with("nest,") || l.starts_with("sphere,"))
        .count();
    assert_eq!(rows, 30);
    let data = d.path().join("data.csv");
    ok(
        &armcal(&[
            "simulate-artefacts",
            "--truth",
            ROMER_TRUTH,
            "--artefacts",
            ROMER_ART_TRUTH,
            "--poses",
            s(&poses),
            "--instrument-noise-mm",
            "0.005",
            "--encoder-noise-arcsec",
            "2",
            "--output",
            s(&data),
        ]),
        "simulate-artefacts --poses",
    );
    let text = std::fs::read_to_string(&data).unwrap();
    assert!(text.contains("at the postures of"), "{text}");
    ok(
        &armcal(&[
            "identify",
            "--machine",
            ROMER,
            "--data",
            s(&data),
            "--artefacts",
            ROMER_ART,
        ]),
        "identify the designed data",
    );
}

/// Sequential: `--data` with measured rows proposes the next postures and says so.
#[test]
fn sequential_design_from_measured_rows() {
    let d = tmp();
    let data = d.path().join("first.csv");
    ok(
        &armcal(&[
            "simulate-artefacts",
            "--truth",
            ARM7,
            "--artefacts",
            ARM7_ART_TRUTH,
            "--postures",
            "4",
            "--output",
            s(&data),
        ]),
        "simulate",
    );
    let proc_ = d.path().join("next.md");
    ok(
        &armcal(&[
            "design",
            "--machine",
            ARM7,
            "--artefacts",
            ARM7_ART_TRUTH,
            "--data",
            s(&data),
            "--postures",
            "10",
            "--candidates",
            "200",
            "--task",
            "length:500",
            "--output",
            s(&proc_),
        ]),
        "design --data",
    );
    let text = std::fs::read_to_string(&proc_).unwrap();
    assert!(text.contains("20 rows already measured"), "{text}");
    assert!(text.contains("a measured length of 500 mm"), "{text}");
}

/// Bad input exits 2 with a message and writes nothing: a target without a position, a bad
/// task; a target uncertainty the artefacts cannot reach exits 1, nothing written.
#[test]
fn bad_input_and_unreachable_targets() {
    let d = tmp();
    let proc_ = d.path().join("p.md");
    // with --data the targets stand where the data were measured: no placement is proposed
    let o = armcal(&[
        "design",
        "--machine",
        ROMER,
        "--artefacts",
        ROMER_ART,
        "--data",
        "examples/data/romer-sphere.csv",
        "--output",
        s(&proc_),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("position_mm") && err.contains("line 6"),
        "{err}"
    );
    // a bar the arm cannot span: no placement, exit 2 with the words
    let long = d.path().join("long.toml");
    std::fs::write(
        &long,
        "[[nest]]\nname = \"a\"\n[[nest]]\nname = \"b\"\n[[length]]\nbetween = [\"a\", \"b\"]\n\
         length_mm = 5000\nstd_mm = 0.001\n",
    )
    .unwrap();
    let o = armcal(&[
        "design",
        "--machine",
        ROMER,
        "--artefacts",
        s(&long),
        "--output",
        s(&proc_),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("longer than 1.5 times"), "{err}");
    assert!(!d.path().join("p-artefacts.toml").exists());
    for (flag, v) in [("--block", "0"), ("--layouts", "65")] {
        let o = armcal(&[
            "design",
            "--machine",
            ROMER,
            "--artefacts",
            ROMER_ART_TRUTH,
            flag,
            v,
            "--output",
            s(&proc_),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{flag} {v}: {err}");
        assert!(err.contains(flag), "{err}");
    }
    let o = armcal(&[
        "design",
        "--machine",
        ROMER,
        "--artefacts",
        ROMER_ART_TRUTH,
        "--task",
        "area:5",
        "--output",
        s(&proc_),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("length:L_MM"));
    let o = armcal(&[
        "design",
        "--machine",
        ROMER,
        "--artefacts",
        ROMER_ART_TRUTH,
        "--target-std-mm",
        "1e-9",
        "--max-postures",
        "20",
        "--candidates",
        "100",
        "--output",
        s(&proc_),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("above the target"), "{err}");
    assert!(!proc_.exists());
    assert!(!d.path().join("p-curve.svg").exists());
    assert!(!d.path().join("p-design.json").exists());
}

/// The task's predicted uncertainty from the command's line on the terminal.
fn figure(out: &str) -> f64 {
    let rest = out
        .split("predicted task uncertainty ")
        .nth(1)
        .unwrap_or_else(|| panic!("no figure in {out}"));
    rest.split(' ').next().unwrap().parse().unwrap()
}

/// Artefacts without positions: the command proposes where to put them (a section of the
/// procedure with the centres in mm and why, the filled-in artefacts file beside it), and
/// designs for that placement. The artefacts file reads back with every position and the
/// bars' lengths kept; `design` on it gives the same figure (the same bits of the
/// positions, the same seed: the same design), and proposes nothing.
#[test]
fn a_placement_is_proposed_when_the_artefacts_give_no_positions() {
    let d = tmp();
    let proc_ = d.path().join("placed.md");
    let args = |art: &str, out: &str| -> Vec<String> {
        [
            "design",
            "--machine",
            ROMER,
            "--artefacts",
            art,
            "--postures",
            "20",
            "--candidates",
            "150",
            "--layouts",
            "3",
            "--block",
            "7",
            "--output",
            out,
        ]
        .iter()
        .map(|x| x.to_string())
        .collect()
    };
    let run = |v: Vec<String>| armcal(&v.iter().map(String::as_str).collect::<Vec<_>>());
    let out = ok(&run(args(ROMER_ART, s(&proc_))), "design without positions");
    assert!(out.contains("placement `"), "{out}");
    let text = std::fs::read_to_string(&proc_).unwrap();
    for want in [
        "## Where to put the artefacts",
        "| nest `hole_0` | ",
        "| sphere `sphere_25` | ",
        "Why this placement",
        "the best of 3 scored",
        "The calibrated length 600 mm between `hole_0` and `hole_1`",
        "| chosen |",
        "placed-artefacts.toml",
        "### Block 1 (postures 1-7)",
        "### Block 3 (postures 15-20)",
    ] {
        assert!(text.contains(want), "{want}:\n{text}");
    }
    let art = d.path().join("placed-artefacts.toml");
    let f = armcal_io::artefacts::read_artefacts(&art).expect("the proposed artefacts read");
    let a = &f.artefacts;
    assert_eq!(a.targets.len(), 5);
    assert!(a.targets.iter().all(|t| t.position_mm.is_some()));
    // the two nests of a bar are the bar's length apart (shortest round-trip numbers keep
    // the bits; 1e-6 mm is far below any certificate)
    for l in &a.lengths {
        let p = |i: usize| nalgebra::Vector3::from(a.targets[l.between[i]].position_mm.unwrap());
        assert!(((p(0) - p(1)).norm() - l.length_mm).abs() < 1e-6);
    }
    let again = d.path().join("again.md");
    let out2 = ok(
        &run(args(s(&art), s(&again))),
        "design at the proposed placement",
    );
    assert_eq!(figure(&out), figure(&out2), "{out}\n{out2}");
    assert!(!out2.contains("placement `"), "{out2}");
    assert!(!d.path().join("again-artefacts.toml").exists());
    assert!(!std::fs::read_to_string(&again)
        .unwrap()
        .contains("## Where to put the artefacts"));
}

/// The same measured file given twice to `--data` (by another spelling or a hard link) would
/// count its rows twice: refused with exit 2 before anything is designed or written, as
/// `identify` refuses it.
#[test]
fn design_refuses_the_same_data_twice() {
    let d = tmp();
    let data = d.path().join("first.csv");
    ok(
        &armcal(&[
            "simulate-artefacts",
            "--truth",
            ARM7,
            "--artefacts",
            ARM7_ART_TRUTH,
            "--postures",
            "2",
            "--output",
            s(&data),
        ]),
        "simulate",
    );
    let link = d.path().join("again.csv");
    std::fs::hard_link(&data, &link).unwrap();
    let proc_ = d.path().join("next.md");
    for second in [&data, &link] {
        let o = armcal(&[
            "design",
            "--machine",
            ARM7,
            "--artefacts",
            ARM7_ART_TRUTH,
            "--data",
            s(&data),
            "--data",
            s(second),
            "--postures",
            "4",
            "--candidates",
            "50",
            "--output",
            s(&proc_),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("its rows would count twice"), "{err}");
        assert!(!proc_.exists());
    }
}

/// A calibrated length that the given positions of its two nests contradict (a 6000 mm bar
/// between nests 600 mm apart: a typing error) is refused at the length's line with exit 2,
/// nothing written; the shipped `-truth.toml` files, whose lengths are their nests' distances,
/// are taken.
#[test]
fn design_refuses_a_length_the_positions_contradict() {
    let d = tmp();
    let art = d.path().join("bar.toml");
    std::fs::write(
        &art,
        "[[nest]]\nname = \"a\"\nposition_mm = [800.0, 200.0, 100.0]\n\
         [[nest]]\nname = \"b\"\nposition_mm = [800.0, -400.0, 100.0]\n\
         [[length]]\nbetween = [\"a\", \"b\"]\nlength_mm = 6000.0\nstd_mm = 0.001\n",
    )
    .unwrap();
    let proc_ = d.path().join("p.md");
    let o = armcal(&[
        "design",
        "--machine",
        ARM7,
        "--artefacts",
        s(&art),
        "--postures",
        "6",
        "--candidates",
        "50",
        "--output",
        s(&proc_),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("line 7") && err.contains("6000 mm") && err.contains("600.0 mm apart"),
        "{err}"
    );
    assert!(!proc_.exists());
    std::fs::write(
        &art,
        std::fs::read_to_string(&art)
            .unwrap()
            .replace("6000.0", "600.0"),
    )
    .unwrap();
    ok(
        &armcal(&[
            "design",
            "--machine",
            ARM7,
            "--artefacts",
            s(&art),
            "--postures",
            "6",
            "--candidates",
            "50",
            "--output",
            s(&proc_),
        ]),
        "the length agrees with the positions",
    );
}
