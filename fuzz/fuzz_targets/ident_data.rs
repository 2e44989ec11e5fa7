//! Identification data (CSV `kind,target,theta1_deg..,x_mm,y_mm,z_mm`, or a measurement
//! file read as point rows): `Table::parse` + `ident_data::add_table`, against the ROMER
//! (6 joints) with its nests and the 7-axis arm with its. Rows that are added have one
//! finite angle per joint within one turn, finite coordinates within the limit, targets
//! that exist, one source per row.
#![no_main]
#[path = "common.rs"]
mod common;
use armcal::identify::ObsKind;
use armcal_io::ident_data::{add_table, IdentData};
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
    for (m, a) in [
        (common::romer(), common::romer_artefacts()),
        (common::arm7(), common::arm7_artefacts()),
    ] {
        let mut d = IdentData::default();
        match add_table(&mut d, &t, m, a) {
            Ok(()) => {
                assert!(!d.observations.is_empty());
                common::rows(d.observations.len());
                assert_eq!(d.sources.len(), d.observations.len());
                assert_eq!(d.files.len(), 1);
                assert_eq!(d.formats.len(), 1);
                for o in &d.observations {
                    assert_eq!(o.joints_rad.len(), m.dof());
                    // the joint-angle rule: finite and within one turn (beyond the declared
                    // range is accepted with a note, `d.range_notes`)
                    for (k, (q, l)) in o.joints_rad.iter().zip(m.links()).enumerate() {
                        assert!(q.is_finite());
                        let turn = armcal::conventions::deg_to_rad(360.0000001);
                        assert!(q.abs() <= turn, "{q}");
                        let tol = armcal::conventions::deg_to_rad(0.0100001);
                        if *q < l.min_rad - tol || *q > l.max_rad + tol {
                            assert!(d.range_notes.iter().any(|n| n.joint == k + 1), "{q}");
                        }
                    }
                    match &o.kind {
                        ObsKind::Point { point_mm } => {
                            point_mm.iter().for_each(|v| common::coordinate(*v))
                        }
                        ObsKind::Nest { target } | ObsKind::Sphere { target } => {
                            assert!(*target < a.artefacts.targets.len())
                        }
                    }
                }
                let _ = d.count_by_kind();
                let _ = d.count_by_target(&a.artefacts);
                let _ = d.file_of(0);
            }
            Err(e) => common::check_error(&e, "fuzz.csv"),
        }
    }
});
