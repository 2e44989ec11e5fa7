//! Pose files (CSV `theta1_deg..thetaN_deg` and pass-through columns): `parse_poses` for a
//! 6- and a 7-joint machine, then the joint-range rule (`check_ranges`). Poses that parse
//! have one finite angle per joint, one line per row (increasing), the pass-through values
//! one per extra column; poses that pass the joint-angle rule lie within one turn, and every joint beyond its declared
//! range is named once with its recorded span; poses written
//! back (`poses_to_csv`) read as the same.
#![no_main]
#[path = "common.rs"]
mod common;
use armcal_io::limits::{JOINT_RANGE_TOLERANCE_DEG, MAX_JOINT_ANGLE_DEG};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some(text) = common::text(data) else {
        return;
    };
    for m in [common::romer(), common::arm7()] {
        let path = Path::new("fuzz.csv");
        match armcal_io::poses::parse_poses(path, text, m.dof()) {
            Ok(p) => {
                assert!(!p.joints_deg.is_empty());
                common::rows(p.joints_deg.len());
                assert_eq!(p.lines.len(), p.joints_deg.len());
                assert!(
                    p.lines.windows(2).all(|w| w[0] < w[1]),
                    "lines {:?}",
                    p.lines
                );
                assert_eq!(p.extra_values.len(), p.joints_deg.len());
                for (q, extra) in p.joints_deg.iter().zip(&p.extra_values) {
                    assert_eq!(q.len(), m.dof());
                    assert!(q.iter().all(|v| v.is_finite()), "{q:?}");
                    assert_eq!(extra.len(), p.extra_headers.len());
                }
                // the joint-angle rule: within one turn, and every joint recorded beyond its
                // declared range is named once with the recorded span
                if let Ok(notes) = p.check_ranges(path, m) {
                    for q in &p.joints_deg {
                        for (k, (v, l)) in q.iter().zip(m.links()).enumerate() {
                            assert!(v.abs() <= MAX_JOINT_ANGLE_DEG, "{v} beyond one turn");
                            let (lo, hi) = l.range_deg();
                            let tol = JOINT_RANGE_TOLERANCE_DEG;
                            if *v < lo - tol || *v > hi + tol {
                                let note = notes.iter().find(|n| n.joint == k + 1);
                                assert!(
                                    note.is_some_and(|n| n.min_deg <= *v && *v <= n.max_deg),
                                    "{v} outside [{lo}, {hi}] without a note: {notes:?}"
                                );
                            }
                        }
                    }
                    let mut joints: Vec<usize> = notes.iter().map(|n| n.joint).collect();
                    joints.dedup();
                    assert_eq!(joints.len(), notes.len(), "one note per joint: {notes:?}");
                }
                if let Some(b) = common::with_bom(text) {
                    let back = armcal_io::poses::parse_poses(path, &b, m.dof())
                        .unwrap_or_else(|e| panic!("a byte-order mark makes it fail: {e}"));
                    assert_eq!(back.joints_deg, p.joints_deg);
                    assert_eq!(back.lines, p.lines);
                }
                // written back (`poses_to_csv`, as `armcal fk` writes) it reads as the same
                let out = armcal_io::poses::poses_to_csv(&p, &[], &[]);
                let out = String::from_utf8(out).expect("CSV is UTF-8");
                let back = armcal_io::poses::parse_poses(Path::new("rt.csv"), &out, m.dof())
                    .unwrap_or_else(|e| panic!("written poses do not read back: {e}\n{out}"));
                assert_eq!(back.joints_deg, p.joints_deg, "{out}");
                assert_eq!(back.extra_headers, p.extra_headers, "{out}");
                assert_eq!(back.extra_values, p.extra_values, "{out}");
                let (_, _) = p.without_columns(&["x_mm", "y_mm", "z_mm"]);
            }
            Err(e) => common::check_error(&e, "fuzz.csv"),
        }
    }
});
