//! A machine's parameters per link, in armcal's convention (docs/conventions.md:
//! `L_k = RotZ(theta_k + theta0_k) TransZ(d_k) TransY(b_k) TransX(a_k) RotX(alpha_k + dalpha_k)`),
//! for an arm maker's firmware or a spreadsheet: CSV (one row per link, the unit in every
//! column name) or JSON (the links, the base pose and the probe). Numbers in full precision
//! (shortest round-trip text); angles in degrees, as in machine files.

use crate::table::CsvOut;
use armcal::conventions::rad_to_deg;
use armcal::machine::Machine;
use serde_json::json;

/// The CSV's columns.
pub const DH_COLUMNS: [&str; 10] = [
    "link",
    "theta_offset_deg",
    "d_mm",
    "b_mm",
    "a_mm",
    "alpha_deg",
    "dalpha_deg",
    "alpha_total_deg",
    "min_deg",
    "max_deg",
];

fn num(v: f64) -> String {
    format!("{}", v + 0.0)
}

/// The links as CSV (see [`DH_COLUMNS`]; `alpha_total_deg` = `alpha_deg + dalpha_deg`, the
/// twist the link applies). The base pose and the probe are not links: they are in the JSON
/// form and the machine file.
pub fn dh_csv(m: &Machine) -> Vec<u8> {
    let mut w = CsvOut::new(&DH_COLUMNS);
    for (k, l) in m.links().iter().enumerate() {
        let row = [
            (k + 1).to_string(),
            num(rad_to_deg(l.theta_offset_rad)),
            num(l.d_mm),
            num(l.b_mm),
            num(l.a_mm),
            num(rad_to_deg(l.alpha_rad)),
            num(rad_to_deg(l.dalpha_rad)),
            num(rad_to_deg(l.alpha_rad + l.dalpha_rad)),
            num(rad_to_deg(l.min_rad)),
            num(rad_to_deg(l.max_rad)),
        ];
        w.row_str(row.iter().map(String::as_str));
    }
    w.into_bytes()
}

/// The whole machine as JSON: `name`, `convention`, `base` (`translation_mm`,
/// `rotation_deg` = `[rx, ry, rz]`, `R = RotZ(rz) RotY(ry) RotX(rx)`), `links` (the CSV's
/// columns as keys) and `probe` (`tip_mm` in the last frame, `ball_diameter_mm`).
pub fn dh_json(m: &Machine) -> String {
    let links: Vec<serde_json::Value> = m
        .links()
        .iter()
        .enumerate()
        .map(|(k, l)| {
            json!({
                "link": k + 1,
                "theta_offset_deg": rad_to_deg(l.theta_offset_rad),
                "d_mm": l.d_mm,
                "b_mm": l.b_mm,
                "a_mm": l.a_mm,
                "alpha_deg": rad_to_deg(l.alpha_rad),
                "dalpha_deg": rad_to_deg(l.dalpha_rad),
                "alpha_total_deg": rad_to_deg(l.alpha_rad + l.dalpha_rad),
                "min_deg": rad_to_deg(l.min_rad),
                "max_deg": rad_to_deg(l.max_rad),
            })
        })
        .collect();
    let b = m.base();
    let p = m.probe();
    let doc = json!({
        "name": m.name(),
        "convention": "L_k = RotZ(theta_k + theta_offset_k) TransZ(d_k) TransY(b_k) TransX(a_k) RotX(alpha_k + dalpha_k); P = T_base L_1 ... L_N [tip; 1] (docs/conventions.md)",
        "base": {
            "translation_mm": b.translation_mm,
            "rotation_deg": b.rotation_deg(),
            "rotation_convention": "R = RotZ(rz) RotY(ry) RotX(rx), rotation_deg = [rx, ry, rz]",
        },
        "links": links,
        "probe": {"tip_mm": p.tip_mm, "ball_diameter_mm": p.ball_diameter_mm},
    });
    let mut s = serde_json::to_string_pretty(&doc).unwrap_or_default();
    s.push('\n');
    s
}
