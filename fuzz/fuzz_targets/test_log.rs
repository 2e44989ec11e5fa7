//! Standards test logs (CSV `test,position,articulation,target,theta1_deg..`):
//! `Table::parse` + `test_log::parse_test_log` against the ROMER and the 7-axis arm with
//! their artefacts; and, on the same input, test specifications (TOML): `parse_spec`.
//! Rows that parse have one finite angle per joint inside the ranges and targets that
//! exist; limits that parse are finite and > 0.
#![no_main]
#[path = "common.rs"]
mod common;
use armcal_io::table::Table;
use armcal_io::test_log::{parse_spec, parse_test_log};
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
                for r in &log.rows {
                    assert!(r.target < a.artefacts.targets.len());
                    assert_eq!(r.joints_rad.len(), m.dof());
                    for (q, l) in r.joints_rad.iter().zip(m.links()) {
                        let tol = armcal::conventions::deg_to_rad(0.0100001);
                        assert!(q.is_finite() && *q >= l.min_rad - tol && *q <= l.max_rad + tol);
                    }
                }
            }
            Err(e) => common::check_error(&e, "fuzz.csv"),
        }
    }
});
