//! `armcal fit`: least-squares plane, line, circle or sphere through a point file.

use crate::args::{FitArgs, Shape};
use crate::report::{e, f, v3, TextTable};
use armcal::fit;
use armcal_io::points;
use serde_json::{json, Value};

fn opt(v: Option<f64>) -> Value {
    v.map_or(Value::Null, |x| json!(x))
}

pub fn run(a: FitArgs) -> anyhow::Result<()> {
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
    let src = a.points.display().to_string();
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
                            format!("tilt [{}, {}] rad", e(t[0], 2), e(t[1], 2))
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
                            format!("tilt [{}, {}] rad", e(t[0], 2), e(t[1], 2))
                        }),
                    ),
                    ("rms_mm".into(), e(l.stats.rms_mm, 3), String::new()),
                    ("form_mm".into(), e(l.stats.form_mm, 3), String::new()),
                ],
                "line".into(),
            )
        }
    };
    if a.json {
        println!("{}", serde_json::to_string(&obj)?);
    } else {
        println!(
            "{title} fit of {} points from {src} (orthogonal least squares)",
            pts.len()
        );
        let mut t = TextTable::new(&["quantity", "value", "standard uncertainty"]);
        for (n, v, s) in rows {
            t.row(vec![n, v, s]);
        }
        print!("{}", t.render());
    }
    Ok(())
}
