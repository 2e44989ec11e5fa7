//! Calibration results (JSON): `parse_result`. A result that parses and is finite writes
//! back (`result_to_json`) to JSON that reads as the same result.
#![no_main]
#[path = "common.rs"]
mod common;
use armcal_io::calib_result::{parse_result, result_to_json};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some(text) = common::text(data) else {
        return;
    };
    match parse_result(Path::new("fuzz.json"), text) {
        Ok(r) => {
            let m = common::romer();
            let _ = r.check_use(Path::new("fuzz.json"), m, false);
            if let Ok(json) = result_to_json(Path::new("rt.json"), &r) {
                let json = String::from_utf8(json).expect("JSON is UTF-8");
                let back = parse_result(Path::new("rt.json"), &json)
                    .unwrap_or_else(|e| panic!("written result does not read back: {e}\n{json}"));
                assert_eq!(back, r, "{json}");
            }
        }
        Err(e) => common::check_error(&e, "fuzz.json"),
    }
});
