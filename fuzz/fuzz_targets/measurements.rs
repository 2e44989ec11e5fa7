//! Calibration measurement files (CSV `experiment,posture,theta1_deg..theta6_deg,x_mm..`):
//! `Table::parse` + `measurements::parse_table`, then the joint-range rule as
//! `read_measurements_for` applies it. Measurements that parse are finite, coordinates
//! within the limit, angles within `MAX_ABS_ANGLE_DEG`; written back
//! (`measurements_to_csv`) they read as the same.
#![no_main]
#[path = "common.rs"]
mod common;
use armcal::conventions::rad_to_deg;
use armcal_io::measurements::{parse_table, MAX_ABS_ANGLE_DEG};
use armcal_io::poses::{angles_of, check_joint_ranges};
use armcal_io::table::Table;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some(text) = common::text(data) else {
        return;
    };
    let path = Path::new("fuzz.csv");
    let t = match Table::parse(path, text) {
        Ok(t) => t,
        Err(e) => return common::check_error(&e, "fuzz.csv"),
    };
    common::rows(t.records().len());
    match parse_table(&t) {
        Ok(ms) => {
            assert_eq!(ms.len(), t.records().len());
            for m in &ms {
                m.point_mm.iter().for_each(|v| common::coordinate(*v));
                for q in m.joints_rad {
                    common::within("angle", rad_to_deg(q), MAX_ABS_ANGLE_DEG * (1.0 + 1e-12));
                }
            }
            // written back (`measurements_to_csv`, as `armcal simulate` writes) they read as
            // the same, up to the last bit of the degree/radian conversion
            let out = armcal_io::measurements::measurements_to_csv(&ms, "fuzz");
            let out = String::from_utf8(out).expect("CSV is UTF-8");
            let back = Table::parse(Path::new("rt.csv"), &out)
                .and_then(|t| parse_table(&t))
                .unwrap_or_else(|e| panic!("written measurements do not read back: {e}\n{out}"));
            assert_eq!(back.len(), ms.len());
            for (a, b) in ms.iter().zip(&back) {
                assert_eq!(a.experiment, b.experiment);
                assert_eq!(a.posture, b.posture);
                assert_eq!(a.point_mm, b.point_mm);
                for (x, y) in a.joints_rad.iter().zip(b.joints_rad) {
                    assert!((x - y).abs() <= 1e-15 * x.abs().max(1.0), "{x} {y}");
                }
            }
            let rows = angles_of(&t, 6).expect("parse_table read these angles");
            let _ = check_joint_ranges(
                path,
                common::romer(),
                rows.iter().map(|(q, line)| (q.as_slice(), *line)),
            );
        }
        Err(e) => common::check_error(&e, "fuzz.csv"),
    }
});
