//! `armcal fit`: least-squares plane, line, circle or sphere through a point file.

use crate::args::{FitArgs, Shape};
use crate::report::{e, f, v3, TextTable};
use crate::term::Term;
use armcal::fit;
use armcal_io::output::Outputs;
use armcal_io::points;
use serde_json::{json, Value};

fn opt(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |x| json!(x))
}

/// Whether a fit's JSON holds a non-finite number: `json!` turns NaN and infinities into
/// `null`, which only a whole uncertainty (a top-level `std_*` key) may be, where the fit
/// gives none.
fn has_non_finite(obj: &Value) -> bool {
    fn any_null(v: &Value) -> bool {
        match v {
            Value::Null => true,
            Value::Number(n) => !n.as_f64().is_some_and(f64::is_finite),
            Value::Array(a) => a.iter().any(any_null),
            Value::Object(o) => o.values().any(any_null),
            _ => false,
        }
    }
    match obj {
        Value::Object(o) => o
            .iter()
            .any(|(k, v)| !(k.starts_with("std_") && v.is_null()) && any_null(v)),
        other => any_null(other),
    }
}

pub fn run(a: FitArgs, t: &mut Term) -> anyhow::Result<()> {
    let mut outs = Outputs::new(a.out.overwrite);
    outs.input("--points", &a.points);
    let (to_stdout, json_file) = super::json_target(a.json.as_deref());
    let slot = outs.optional("--json", json_file)?;
    let is_ds = a.points.extension().is_some_and(|x| x == "ds");
    let pts = if is_ds {
        points::read_nist_ds(&a.points)?
    } else {
        points::read_points(&a.points)?
    };
    if a.fixed_diameter_mm.is_some() && !matches!(a.shape, Shape::Sphere) {
        return Err(crate::args::UsageError(
            "--fixed-diameter-mm applies to `fit sphere` only".into(),
        )
        .into());
    }
    let src = super::shown(&a.points);
    let ctx = |e: fit::FitError| anyhow::Error::new(e).context(format!("fitting {src}"));
    // (json object, table rows (name, value, std))
    let (obj, rows, title): (Value, Vec<(String, String, String)>, String) = match a.shape {
        Shape::Sphere => {
            let s = match a.fixed_diameter_mm {
                Some(d) => fit::sphere_fixed_diameter(&pts, d),
                None => fit::sphere(&pts),
            }
            .map_err(ctx)?;
            let sc = s.std_centre_mm;
            (
                json!({
                    "shape": "sphere",
                    "fixed_diameter": a.fixed_diameter_mm.is_some(),
                    "centre_mm": s.centre_mm,
                    "diameter_mm": s.diameter_mm,
                    "std_centre_mm": sc,
                    "std_diameter_mm": opt(s.std_diameter_mm),
                    "rms_mm": s.stats.rms_mm,
                    "form_mm": s.stats.form_mm,
                    "n_points": s.stats.n_points,
                }),
                vec![
                    (
                        "centre_mm".into(),
                        v3(&s.centre_mm, 6),
                        sc.map_or("-".into(), |c| v3(&c, 6)),
                    ),
                    (
                        "diameter_mm".into(),
                        f(s.diameter_mm, 6),
                        s.std_diameter_mm.map_or("-".into(), |v| f(v, 6)),
                    ),
                    ("rms_mm".into(), e(s.stats.rms_mm, 3), String::new()),
                    ("form_mm".into(), e(s.stats.form_mm, 3), String::new()),
                ],
                if a.fixed_diameter_mm.is_some() {
                    "sphere (fixed diameter)"
                } else {
                    "sphere"
                }
                .into(),
            )
        }
        Shape::Plane => {
            let p = fit::plane(&pts).map_err(ctx)?;
            (
                json!({
                    "shape": "plane",
                    "point_mm": p.point_mm,
                    "normal": p.normal,
                    "std_offset_mm": opt(p.std_offset_mm),
                    "std_tilt_rad": p.std_tilt_rad,
                    "std_tilt_deg": p.std_tilt_rad.map(|t| t.map(f64::to_degrees)),
                    "rms_mm": p.stats.rms_mm,
                    "form_mm": p.stats.form_mm,
                    "n_points": p.stats.n_points,
                }),
                vec![
                    (
                        "point_mm".into(),
                        v3(&p.point_mm, 6),
                        p.std_offset_mm
                            .map_or("-".into(), |v| format!("{} (along normal)", f(v, 6))),
                    ),
                    (
                        "normal".into(),
                        v3(&p.normal, 9),
                        p.std_tilt_rad.map_or("-".into(), |t| {
                            format!(
                                "tilt [{}, {}] deg",
                                e(t[0].to_degrees(), 2),
                                e(t[1].to_degrees(), 2)
                            )
                        }),
                    ),
                    ("rms_mm".into(), e(p.stats.rms_mm, 3), String::new()),
                    ("form_mm".into(), e(p.stats.form_mm, 3), String::new()),
                ],
                "plane".into(),
            )
        }
        Shape::Circle => {
            let c = fit::circle(&pts).map_err(ctx)?;
            (
                json!({
                    "shape": "circle",
                    "method": "least-squares plane, then least-squares circle in that plane (NIST Circle3d)",
                    "centre_mm": c.centre_mm,
                    "normal": c.normal,
                    "diameter_mm": c.diameter_mm,
                    "std_centre_mm": c.std_centre_mm,
                    "std_diameter_mm": opt(c.std_diameter_mm),
                    "rms_mm": c.stats.rms_mm,
                    "form_mm": c.stats.form_mm,
                    "n_points": c.stats.n_points,
                }),
                vec![
                    (
                        "centre_mm".into(),
                        v3(&c.centre_mm, 6),
                        c.std_centre_mm.map_or("-".into(), |s| v3(&s, 6)),
                    ),
                    ("normal".into(), v3(&c.normal, 9), String::new()),
                    (
                        "diameter_mm".into(),
                        f(c.diameter_mm, 6),
                        c.std_diameter_mm.map_or("-".into(), |v| f(v, 6)),
                    ),
                    ("rms_mm".into(), e(c.stats.rms_mm, 3), String::new()),
                    ("form_mm".into(), e(c.stats.form_mm, 3), String::new()),
                ],
                "circle (plane, then circle in the plane: NIST's method)".into(),
            )
        }
        Shape::Line => {
            let l = fit::line(&pts).map_err(ctx)?;
            (
                json!({
                    "shape": "line",
                    "point_mm": l.point_mm,
                    "direction": l.direction,
                    "std_offset_mm": l.std_offset_mm,
                    "std_tilt_rad": l.std_tilt_rad,
                    "std_tilt_deg": l.std_tilt_rad.map(|t| t.map(f64::to_degrees)),
                    "rms_mm": l.stats.rms_mm,
                    "form_mm": l.stats.form_mm,
                    "n_points": l.stats.n_points,
                }),
                vec![
                    (
                        "point_mm".into(),
                        v3(&l.point_mm, 6),
                        l.std_offset_mm.map_or("-".into(), |s| {
                            format!("[{}, {}] (across)", f(s[0], 6), f(s[1], 6))
                        }),
                    ),
                    (
                        "direction".into(),
                        v3(&l.direction, 9),
                        l.std_tilt_rad.map_or("-".into(), |t| {
                            format!(
                                "tilt [{}, {}] deg",
                                e(t[0].to_degrees(), 2),
                                e(t[1].to_degrees(), 2)
                            )
                        }),
                    ),
                    ("rms_mm".into(), e(l.stats.rms_mm, 3), String::new()),
                    ("form_mm".into(), e(l.stats.form_mm, 3), String::new()),
                ],
                "line".into(),
            )
        }
    };
    if has_non_finite(&obj) {
        return Err(anyhow::anyhow!(
            "the {title} fit of {src} gave a number that is not finite (NaN or infinite): \
             nothing is reported"
        ));
    }
    if to_stdout {
        t.line(serde_json::to_string(&obj)?);
    } else {
        if let Some(slot) = slot {
            let mut bytes = serde_json::to_vec_pretty(&obj)?;
            bytes.push(b'\n');
            outs.set(slot, bytes);
        }
        // the file is written before the terminal hears of it
        outs.commit()?;
        t.line(format!(
            "{title} fit of {} points from {src} (orthogonal least squares)",
            pts.len()
        ));
        let mut tt = TextTable::new(&["quantity", "value", "standard uncertainty"]);
        for (n, v, s) in rows {
            tt.row(vec![n, v, s]);
        }
        t.text(&tt.render());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_numbers_are_found_but_missing_uncertainties_are_not() {
        assert!(!has_non_finite(
            &json!({"rms_mm": 1.0, "std_diameter_mm": null})
        ));
        assert!(has_non_finite(&json!({"rms_mm": f64::NAN})));
        assert!(has_non_finite(
            &json!({"centre_mm": [1.0, f64::INFINITY, 2.0]})
        ));
        assert!(has_non_finite(
            &json!({"std_centre_mm": [1.0, f64::NAN, 2.0]})
        ));
    }
}
