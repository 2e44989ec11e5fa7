//! Identification results (JSON): `parse_ident_result`. A result that parses and is finite
//! writes back (`to_json`) to JSON that reads as the same result.
#![no_main]
#[path = "common.rs"]
mod common;
use armcal_io::ident_result::parse_ident_result;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some(text) = common::text(data) else {
        return;
    };
    match parse_ident_result(Path::new("fuzz.json"), text) {
        Ok(r) => {
            let _ = r.param("d1");
            if let Ok(json) = r.to_json(Path::new("rt.json")) {
                let json = String::from_utf8(json).expect("JSON is UTF-8");
                let back = parse_ident_result(Path::new("rt.json"), &json)
                    .unwrap_or_else(|e| panic!("written result does not read back: {e}\n{json}"));
                if back != r {
                    // name the values that changed (the JSON of both, line by line)
                    let again = back.to_json(Path::new("rt.json")).map(String::from_utf8);
                    let again = again.ok().and_then(Result::ok).unwrap_or_default();
                    let diff: Vec<String> = json
                        .lines()
                        .zip(again.lines())
                        .filter(|(a, b)| a != b)
                        .map(|(a, b)| format!("{a} -> {b}"))
                        .take(10)
                        .collect();
                    panic!("the result changes when written and read back: {diff:#?}");
                }
            }
        }
        Err(e) => common::check_error(&e, "fuzz.json"),
    }
});
