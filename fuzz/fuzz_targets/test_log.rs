//! Standards test logs (CSV `test,position,articulation,target,theta1_deg..`):
//! `Table::parse` + `test_log::parse_test_log` against the ROMER and the 7-axis arm with
//! their artefacts; and, on the same input, test specifications (TOML): `parse_spec`.
//! Rows that parse have one finite angle per joint within one turn and targets that
//! exist, and the log written back (`test_log_to_csv`) reads as the same; limits that parse
//! are finite and > 0.
#![no_main]
#[path = "common.rs"]
mod common;
use armcal_io::table::Table;
use armcal_io::test_log::{parse_spec, parse_test_log, test_log_to_csv};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some(text) = common::text(data) else {
        return;
    };
    match parse_spec(Path::new("fuzz.toml"), text) {
        Ok(s) => {
            for (k, v) in &s.limits {
                assert!(v.is_finite() && *v > 0.0, "{k} = {v}");
                assert!(armcal::standards::FIGURE_NAMES.contains(&k.as_str()));
            }
            if let Some(b) = common::with_bom(text) {
                let back = parse_spec(Path::new("fuzz.toml"), &b)
                    .unwrap_or_else(|e| panic!("a byte-order mark makes it fail: {e}"));
                assert_eq!(back.limits, s.limits);
            }
        }
        Err(e) => common::check_error(&e, "fuzz.toml"),
    }
    let path = Path::new("fuzz.csv");
    let t = match Table::parse(path, text) {
        Ok(t) => t,
        Err(e) => return common::check_error(&e, "fuzz.csv"),
    };
    for (m, a) in [
        (common::romer(), common::romer_artefacts()),
        (common::arm7(), common::arm7_artefacts()),
    ] {
        match parse_test_log(&t, m, a) {
            Ok(log) => {
                assert_eq!(log.lines.len(), log.rows.len());
                common::rows(log.rows.len());
                if !log.rows.is_empty() {
                    // written back (`test_log_to_csv`, as `armcal simulate-test` writes) it
                    // reads as the same, up to the last bit of the degree/radian conversion
                    let out = test_log_to_csv(Path::new("rt.csv"), &log.rows, &a.artefacts, "fuzz")
                        .unwrap_or_else(|e| panic!("a log read cannot be written: {e}"));
                    let out = String::from_utf8(out).expect("CSV is UTF-8");
                    let back = Table::parse(Path::new("rt.csv"), &out)
                        .and_then(|t| parse_test_log(&t, m, a))
                        .unwrap_or_else(|e| panic!("written log does not read back: {e}\n{out}"));
                    assert_eq!(back.rows.len(), log.rows.len(), "{out}");
                    for (x, y) in log.rows.iter().zip(&back.rows) {
                        assert_eq!(
                            (x.test, x.position, x.articulation, x.target),
                            (y.test, y.position, y.articulation, y.target)
                        );
                        for (p, q) in x.joints_rad.iter().zip(&y.joints_rad) {
                            assert!((p - q).abs() <= 1e-15 * p.abs().max(1.0), "{p} {q}");
                        }
                    }
                }
                for r in &log.rows {
                    assert!(r.target < a.artefacts.targets.len());
                    assert_eq!(r.joints_rad.len(), m.dof());
                    // finite and within one turn (beyond the declared range: a range note)
                    for (k, (q, l)) in r.joints_rad.iter().zip(m.links()).enumerate() {
                        let turn = armcal::conventions::deg_to_rad(360.0000001);
                        assert!(q.is_finite() && q.abs() <= turn);
                        let tol = armcal::conventions::deg_to_rad(0.0100001);
                        if *q < l.min_rad - tol || *q > l.max_rad + tol {
                            assert!(log.range_notes.iter().any(|n| n.joint == k + 1), "{q}");
                        }
                    }
                }
            }
            Err(e) => common::check_error(&e, "fuzz.csv"),
        }
    }
});
