//! Machine files (TOML): `parse_machine`. A file that parses has every number finite and
//! within the machine-file limits, and writes back to a file that reads as the same machine.
#![no_main]
#[path = "common.rs"]
mod common;
use armcal_io::limits::MAX_MACHINE_ANGLE_DEG;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some(text) = common::text(data) else {
        return;
    };
    match armcal_io::machine_toml::parse_machine(Path::new("fuzz.toml"), text) {
        Ok(m) => {
            common::check_machine(&m, MAX_MACHINE_ANGLE_DEG);
            common::machine_round_trip(&m);
            if let Some(b) = common::with_bom(text) {
                let back = armcal_io::machine_toml::parse_machine(Path::new("fuzz.toml"), &b)
                    .unwrap_or_else(|e| panic!("a byte-order mark makes it fail: {e}"));
                assert_eq!(back, m);
            }
        }
        Err(e) => common::check_error(&e, "fuzz.toml"),
    }
});
