//! Calibration measurement files (CSV `experiment,posture,theta1_deg..theta6_deg,x_mm..`):
//! `Table::parse` + `measurements::parse_table`, then the joint-range rule as
//! `read_measurements_for` applies it. Measurements that parse are finite, coordinates
//! within the limit, angles within `MAX_ABS_ANGLE_DEG`.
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
