//! Inputs the fuzz targets (`fuzz/`, issue 10) found wrong, kept as regression tests: each
//! fixture `tests/fixtures/issue10_fuzz_*` is the (minimised) input, and the test states what
//! the reader must do with it now.

use armcal_io::calib_result::{parse_result, result_to_json, CalibrationResult, PoseJson};
use armcal_io::ident_result::parse_ident_result;
use armcal_io::machine_toml::{machine_to_toml, parse_machine};
use armcal_io::poses::{
    parse_headerless_rad, parse_poses, poses_to_csv, read_headerless_rad, read_poses,
};
use armcal_io::urdf::{parse_urdf, read_urdf};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn text(name: &str) -> String {
    std::fs::read_to_string(fixture(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// urdf target: a joint limit of -31.4 rad (-1799 deg) was imported, and the machine file
/// the import writes was then refused by the machine reader (+-360 deg). Now the import
/// refuses it, naming the joint, the attribute, its line and column.
#[test]
fn urdf_limit_beyond_a_machine_files_range_is_refused_where_it_is() {
    let name = "issue10_fuzz_urdf_limit_beyond_360.urdf";
    let e = read_urdf(&fixture(name), "base", "tip", 6.0)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_else(|| panic!("{name} was imported"));
    assert!(e.contains(name) && e.contains("line 19"), "{e}");
    assert!(
        e.contains("joint `j6`") && e.contains("<limit lower> -31.4 rad"),
        "{e}"
    );
    assert!(e.contains("+-360 deg"), "{e}");
    // the same chain with the limit inside a turn imports, and its machine file reads back
    let ok = text(name).replace("-31.4", "-6.283185307179586");
    let m = parse_urdf(Path::new(name), &ok, "base", "tip", 6.0)
        .unwrap_or_else(|e| panic!("{e}"))
        .machine;
    let back = parse_machine(Path::new("m.toml"), &machine_to_toml(&m, ""))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back.dof(), 6);
    assert!((back.links()[5].min_rad + std::f64::consts::TAU).abs() < 1e-12);
}

/// headerless_rad target: a joint log starting with a UTF-8 byte-order mark was refused
/// (`\u{feff}0.1` is not a number), though every text format accepts one.
#[test]
fn headerless_joint_log_with_a_byte_order_mark_reads() {
    let name = "issue10_fuzz_headerless_bom.csv";
    let q = read_headerless_rad(&fixture(name), 6).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        q,
        vec![vec![0.1, -0.2, 0.3, -1.5, 0.0, 2.0], vec![0.0; 6]],
        "the same as without the mark"
    );
    let plain = text(name).trim_start_matches('\u{feff}').to_string();
    assert_eq!(
        parse_headerless_rad(Path::new(name), &plain, 6).unwrap_or_else(|e| panic!("{e}")),
        q
    );
}

/// Found reading the code the headerless target exercises: a joint log had no row limit
/// (every other CSV reader stops at `MAX_ROWS`).
#[test]
fn headerless_joint_log_has_the_row_limit() {
    let n = armcal_io::limits::MAX_ROWS + 1;
    let text = "0,0,0,0,0,0\n".repeat(n);
    let e = parse_headerless_rad(Path::new("big.csv"), &text, 6)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_else(|| panic!("{n} rows were read"));
    assert!(
        e.contains(&format!("line {n}")) && e.contains("1000000"),
        "{e}"
    );
    // exactly the limit is fine
    let text = "0,0,0,0,0,0\n".repeat(n - 1);
    assert_eq!(
        parse_headerless_rad(Path::new("big.csv"), &text, 6)
            .map(|q| q.len())
            .ok(),
        Some(n - 1)
    );
}

/// ident_result target: numbers such as 8.883908431651115e-10 came back one unit in the
/// last place off (serde_json's default float parser is best-effort), so a result written
/// and read back was not the result.
#[test]
fn identification_result_reads_every_number_exactly_and_round_trips() {
    let name = "issue10_fuzz_ident_result_float.json";
    let r = parse_ident_result(Path::new(name), &text(name)).unwrap_or_else(|e| panic!("{e}"));
    let w = r.worst_rows.first().map(|w| w.residual_mm);
    assert_eq!(
        w.map(f64::to_bits),
        Some(8.883908431651115e-10_f64.to_bits())
    );
    let json = r
        .to_json(Path::new("rt.json"))
        .unwrap_or_else(|e| panic!("{e}"));
    let json = String::from_utf8(json).unwrap_or_else(|e| panic!("{e}"));
    let back = parse_ident_result(Path::new("rt.json"), &json).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back, r);
}

/// The same for calibration results (the calib_result target's round trip).
#[test]
fn calibration_result_round_trips_exactly() {
    let v = 8.883908431651115e-10;
    let r = CalibrationResult {
        method: "model".into(),
        machine: "m".into(),
        delta_alpha_rad: [
            v,
            3.4929600408874745e-10,
            7.684397026157706e-10,
            0.0,
            1.0,
            -v,
        ],
        delta_alpha_std_rad: [Some(v), None, None, None, None, None],
        delta_alpha_deg: [v; 6],
        delta_alpha_arcsec: [v; 6],
        residual_rms_mm: 8.584106797691813e-10,
        n_points: 1,
        condition_number: Some(v),
        delta_alpha_correlation: None,
        base_in_instrument: PoseJson {
            translation_mm: [v; 3],
            rotation_deg: [v; 3],
        },
        warnings: vec![],
        chi2_per_dof: None,
        corrected_machine: String::new(),
    };
    let json = result_to_json(Path::new("r.json"), &r).unwrap_or_else(|e| panic!("{e}"));
    let json = String::from_utf8(json).unwrap_or_else(|e| panic!("{e}"));
    let back = parse_result(Path::new("r.json"), &json).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back, r, "{json}");
}

/// poses_csv target's round trip: a pass-through value starting with `#` (a quoted label in
/// the first column) was written unquoted by `poses_to_csv` (`armcal fk --output`), so the
/// row read back as a comment and the written file had no poses.
#[test]
fn a_value_starting_with_a_hash_is_quoted_when_written() {
    let name = "issue10_fuzz_poses_hash_label.csv";
    let p = read_poses(&fixture(name), 6).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.extra_values, vec![vec!["#1 home".to_string()]]);
    let out = String::from_utf8(poses_to_csv(&p, &["x_mm"], &[vec![1.0]]))
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(out.contains("\"#1 home\",0.0"), "{out}");
    let back = parse_poses(Path::new("out.csv"), &out, 6).unwrap_or_else(|e| panic!("{e}\n{out}"));
    assert_eq!(back.joints_deg, p.joints_deg);
    assert_eq!(
        back.extra_values,
        vec![vec!["#1 home".to_string(), "1.0".to_string()]]
    );
}

/// poses_csv target (minimised): a U+FEFF after a comment line (not a byte-order mark there,
/// so part of the first column's name) was written first in the output, where reading back
/// took it for a byte-order mark and the column's name changed.
#[test]
fn a_name_starting_with_u_feff_survives_writing() {
    let name = "issue10_fuzz_poses_bom_in_header.csv";
    let p = read_poses(&fixture(name), 6).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        p.extra_headers.first().map(String::as_str),
        Some("\u{feff}d")
    );
    let out = String::from_utf8(poses_to_csv(&p, &[], &[])).unwrap_or_else(|e| panic!("{e}"));
    let back = parse_poses(Path::new("out.csv"), &out, 6).unwrap_or_else(|e| panic!("{e}\n{out}"));
    assert_eq!(back.extra_headers, p.extra_headers);
    assert_eq!(back.extra_values, p.extra_values);
    assert_eq!(back.joints_deg, p.joints_deg);
}
