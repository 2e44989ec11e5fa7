//! URDF (roxmltree): `parse_urdf`. The first line may name the base and tip links
//! (`base tip`, when it does not start with `<`); else `base` and `tip`. An import that
//! succeeds gives a machine within the library's limits whose machine file reads back
//! (what `armcal import urdf` writes).
#![no_main]
#[path = "common.rs"]
mod common;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some(text) = common::text(data) else {
        return;
    };
    let (base, tip, xml) = match text.split_once('\n') {
        Some((first, rest)) if !first.trim_start().starts_with('<') => {
            let mut w = first.split_whitespace();
            (w.next().unwrap_or("base"), w.next().unwrap_or("tip"), rest)
        }
        _ => ("base", "tip", text),
    };
    match armcal_io::urdf::parse_urdf(Path::new("fuzz.urdf"), xml, base, tip, 6.0) {
        Ok(u) => {
            common::check_machine(&u.machine, armcal::machine::limits::ANGLE_DEG);
            assert_eq!(u.joint_names().len(), u.machine.dof());
            let _ = u.header_comment();
            common::machine_round_trip(&u.machine);
            if let Some(b) = common::with_bom(xml) {
                let back = armcal_io::urdf::parse_urdf(Path::new("fuzz.urdf"), &b, base, tip, 6.0)
                    .unwrap_or_else(|e| panic!("a byte-order mark makes it fail: {e}"));
                assert_eq!(back.machine, u.machine);
            }
        }
        Err(e) => common::check_error(&e, "fuzz.urdf"),
    }
});
