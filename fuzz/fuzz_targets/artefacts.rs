//! Artefacts files (TOML): `parse_artefacts`. A file that parses has finite positions and
//! lengths within the limits, one line per target and length, lengths between distinct
//! known targets, and writes back (`artefacts_to_toml`) to a file that reads as the same.
#![no_main]
#[path = "common.rs"]
mod common;
use armcal_io::artefacts::{artefacts_to_toml, parse_artefacts};
use armcal_io::limits::MAX_LENGTH_MM;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some(text) = common::text(data) else {
        return;
    };
    match parse_artefacts(Path::new("fuzz.toml"), text) {
        Ok(f) => {
            let a = &f.artefacts;
            assert_eq!(f.target_lines.len(), a.targets.len());
            assert_eq!(f.length_lines.len(), a.lengths.len());
            for (i, t) in a.targets.iter().enumerate() {
                assert!(
                    a.targets[..i].iter().all(|u| u.name != t.name),
                    "duplicate name"
                );
                if let Some(p) = t.position_mm {
                    for v in p {
                        common::within("position", v, MAX_LENGTH_MM);
                    }
                }
            }
            for l in &a.lengths {
                assert!(l.between[0] < a.targets.len() && l.between[1] < a.targets.len());
                common::within("length", l.length_mm, MAX_LENGTH_MM);
                common::within("std", l.std_mm, MAX_LENGTH_MM);
            }
            let back_text = artefacts_to_toml(a, "fuzz");
            let back = parse_artefacts(Path::new("rt.toml"), &back_text)
                .unwrap_or_else(|e| panic!("written artefacts do not read back: {e}\n{back_text}"));
            assert_eq!(&back.artefacts, a, "{back_text}");
        }
        Err(e) => common::check_error(&e, "fuzz.toml"),
    }
});
