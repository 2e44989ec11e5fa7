//! Headerless joint logs (CSV, radians, no header): `parse_headerless_rad` for 6 and 7
//! joints. Rows that parse have one finite angle per joint; at least one, at most
//! `MAX_ROWS`.
#![no_main]
#[path = "common.rs"]
mod common;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some(text) = common::text(data) else {
        return;
    };
    for dof in [6, 7] {
        match armcal_io::poses::parse_headerless_rad(Path::new("fuzz.csv"), text, dof) {
            Ok(rows) => {
                assert!(!rows.is_empty());
                common::rows(rows.len());
                for q in &rows {
                    assert_eq!(q.len(), dof);
                    assert!(q.iter().all(|v| v.is_finite()), "{q:?}");
                }
                if let Some(b) = common::with_bom(text) {
                    let back =
                        armcal_io::poses::parse_headerless_rad(Path::new("fuzz.csv"), &b, dof);
                    assert_eq!(
                        back.ok().as_ref(),
                        Some(&rows),
                        "a byte-order mark changes the log"
                    );
                }
            }
            Err(e) => common::check_error(&e, "fuzz.csv"),
        }
    }
});
