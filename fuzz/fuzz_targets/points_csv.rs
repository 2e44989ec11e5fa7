//! Point files (CSV `x_mm,y_mm,z_mm`): `parse_points`. Points that parse are finite and
//! within the coordinate limit; at least one, at most `MAX_ROWS`.
#![no_main]
#[path = "common.rs"]
mod common;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some(text) = common::text(data) else {
        return;
    };
    match armcal_io::points::parse_points(Path::new("fuzz.csv"), text) {
        Ok(p) => {
            assert!(!p.is_empty());
            common::rows(p.len());
            p.iter().flatten().for_each(|v| common::coordinate(*v));
            if let Some(b) = common::with_bom(text) {
                let back = armcal_io::points::parse_points(Path::new("fuzz.csv"), &b);
                assert_eq!(
                    back.ok().as_ref(),
                    Some(&p),
                    "a byte-order mark changes the points"
                );
            }
        }
        Err(e) => common::check_error(&e, "fuzz.csv"),
    }
});
