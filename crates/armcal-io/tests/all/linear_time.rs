//! Readers in linear time (issue 19, class 5): a URDF of 30,000 fixed joints and an
//! artefacts file of 40,000 nests are read in well under a generous bound (they took 21 s
//! and 63 s when every table's or joint's line was counted from the start of the file), and
//! the locations of their errors are still exact at the end of such a file. The figures are
//! printed with `--nocapture`.

use armcal_io::artefacts::parse_artefacts;
use armcal_io::urdf::parse_urdf;
use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

/// The generous bound on reading one large generated file: the quadratic readers took
/// 21 s and 63 s (release), the linear ones well under a second; 5 s leaves room for a
/// loaded 2-core machine and an unoptimised build.
const LARGE_FILE_BOUND: Duration = Duration::from_secs(5);

/// A URDF of a six-joint arm whose chain to the tip passes `fixed` fixed joints after the
/// sixth, each on its own lines; returns the text and the line of the last joint's start.
fn long_urdf(fixed: usize) -> (String, usize) {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<robot name=\"long\">\n");
    s.push_str("  <link name=\"base\"/>\n");
    for k in 1..=6 {
        let _ = writeln!(s, "  <link name=\"l{k}\"/>");
    }
    for k in 0..fixed {
        let _ = writeln!(s, "  <link name=\"f{k}\"/>");
    }
    let mut parent = "base".to_string();
    for k in 1..=6 {
        let _ = write!(
            s,
            "  <joint name=\"j{k}\" type=\"revolute\">\n    <origin xyz=\"0 0 0.1\" rpy=\"{} 0 0\"/>\n    \
             <parent link=\"{parent}\"/>\n    <child link=\"l{k}\"/>\n    <axis xyz=\"0 0 1\"/>\n    \
             <limit lower=\"-2\" upper=\"2\"/>\n  </joint>\n",
            if k % 2 == 0 { "1.5707963267948966" } else { "0" }
        );
        parent = format!("l{k}");
    }
    // each fixed joint takes five lines
    let mut line = s.matches('\n').count() + 1;
    let mut last_line = line;
    for k in 0..fixed {
        last_line = line;
        line += 5;
        let _ = write!(
            s,
            "  <joint name=\"fj{k}\" type=\"fixed\">\n    <origin xyz=\"0 0 0\"/>\n    \
             <parent link=\"{parent}\"/>\n    <child link=\"f{k}\"/>\n  </joint>\n"
        );
        parent = format!("f{k}");
    }
    s.push_str("</robot>\n");
    (s, last_line)
}

#[test]
fn a_urdf_of_30000_fixed_joints_imports_in_linear_time() {
    let fixed = 30_000;
    let (text, _) = long_urdf(fixed);
    let tip = format!("f{}", fixed - 1);
    let t0 = Instant::now();
    let imp = parse_urdf(Path::new("long.urdf"), &text, "base", &tip, 0.0).unwrap();
    let took = t0.elapsed();
    println!(
        "URDF of {fixed} fixed joints ({} MB): imported in {:.3} s",
        text.len() / 1_000_000,
        took.as_secs_f64()
    );
    assert_eq!(imp.machine.dof(), 6);
    assert!(took < LARGE_FILE_BOUND, "took {took:?}");
}

#[test]
fn an_error_at_the_end_of_a_long_urdf_names_its_line_and_column() {
    let fixed = 20_000;
    let (text, last_line) = long_urdf(fixed);
    // the last joint made prismatic: refused at its `type` attribute
    let last = format!("<joint name=\"fj{}\" type=\"fixed\">", fixed - 1);
    let bad = text.replace(
        &last,
        &format!("<joint name=\"fj{}\" type=\"prismatic\">", fixed - 1),
    );
    let tip = format!("f{}", fixed - 1);
    let t0 = Instant::now();
    let e = parse_urdf(Path::new("long.urdf"), &bad, "base", &tip, 0.0)
        .err()
        .unwrap()
        .to_string();
    assert!(t0.elapsed() < LARGE_FILE_BOUND);
    // `  <joint name="fjN" type="` : the value starts after the quote
    let col = format!("  <joint name=\"fj{}\" type=\"", fixed - 1)
        .chars()
        .count()
        + 1;
    assert!(
        e.starts_with(&format!("long.urdf, line {last_line}, column {col}: ")),
        "{e}"
    );
    assert!(e.contains("prismatic"), "{e}");
}

/// An artefacts file of `n` nests, each table on its own three lines after a comment line,
/// and a calibrated length between the first and the last.
fn many_nests(n: usize) -> String {
    let mut s = String::from("# generated: many nests\n");
    for k in 0..n {
        let _ = write!(s, "# nest {k}\n[[nest]]\nname = \"n{k}\"\n");
    }
    let _ = write!(
        s,
        "[[length]]\nbetween = [\"n0\", \"n{}\"]\nlength_mm = 600.0\nstd_mm = 0.001\n",
        n - 1
    );
    s
}

#[test]
fn an_artefacts_file_of_40000_nests_reads_in_linear_time() {
    let n = 40_000;
    let text = many_nests(n);
    let t0 = Instant::now();
    let a = parse_artefacts(Path::new("many.toml"), &text).unwrap();
    let took = t0.elapsed();
    println!(
        "artefacts of {n} nests ({} kB): read in {:.3} s",
        text.len() / 1000,
        took.as_secs_f64()
    );
    assert_eq!(a.artefacts.targets.len(), n);
    // each table's line: the comment line, then `[[nest]]`
    assert_eq!(a.target_lines[0], 3);
    assert_eq!(a.target_lines[n - 1], 3 * n);
    assert_eq!(a.length_lines, [3 * n + 2]);
    assert!(took < LARGE_FILE_BOUND, "took {took:?}");
}

#[test]
fn a_name_used_twice_at_the_end_of_many_nests_names_both_lines() {
    let n = 40_000;
    let mut text = many_nests(n);
    // the last nest named like the first
    text = text.replace(&format!("name = \"n{}\"\n", n - 1), "name = \"n0\"\n");
    text = text.replace(&format!("\"n{}\"]", n - 1), "\"n1\"]");
    let t0 = Instant::now();
    let e = parse_artefacts(Path::new("many.toml"), &text)
        .err()
        .unwrap()
        .to_string();
    assert!(t0.elapsed() < LARGE_FILE_BOUND);
    // the name of the last nest is on line 3n + 1, its value from column 8
    assert!(
        e.starts_with(&format!("many.toml, line {}, column 8: ", 3 * n + 1)),
        "{e}"
    );
    assert!(e.contains("already used by the nest at line 3"), "{e}");
}
