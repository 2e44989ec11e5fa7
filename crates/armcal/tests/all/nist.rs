//! Conformance with the NIST least-squares reference pairs (`tests/fixtures/nist/`, see its
//! README for provenance and formats): every pair of the Sphere, Plane, Circle3d, Line3d and
//! Line2d sets is fitted and compared with NIST's certified fit.
//!
//! Metrics (all dimensionless, required `<= 1e-9`):
//! * diameter: `|D - D_ref| / D_ref`;
//! * centre: `|c - c_ref| / D_ref`;
//! * direction / normal: the angle between the axes, ignoring the sign, rad;
//! * point on a plane or line: the larger of the distance of the reference point from the
//!   fitted feature and of the fitted point from the reference feature, over the size of
//!   the point set (largest distance of a point from the centroid).
//!
//! `cargo test -p armcal --test nist -- --nocapture` prints the worst figure per shape and
//! quantity.

use armcal::fit::{circle, line, plane, sphere, Point3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Required agreement.
const TOLERANCE: f64 = 1e-9;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/nist")
}

fn read_ds(path: &Path) -> Vec<Point3> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let n: usize = lines
        .next()
        .and_then(|l| l.trim().parse().ok())
        .unwrap_or_else(|| panic!("{}: no point count", path.display()));
    let pts: Vec<Point3> = lines
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|t| {
                    t.parse()
                        .unwrap_or_else(|_| panic!("{}: `{t}`", path.display()))
                })
                .collect();
            assert_eq!(v.len(), 3, "{}: `{l}`", path.display());
            [v[0], v[1], v[2]]
        })
        .collect();
    assert_eq!(pts.len(), n, "{}: point count", path.display());
    pts
}

fn read_fit(path: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.split_whitespace()
        .map(|t| {
            t.parse()
                .unwrap_or_else(|_| panic!("{}: `{t}`", path.display()))
        })
        .collect()
}

/// Every `(name, points, reference fit)` of a shape folder, sorted by name.
fn pairs(shape: &str) -> Vec<(String, Vec<Point3>, Vec<f64>)> {
    let dir = fixtures().join(shape);
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let p = e.path();
            if p.extension()? != "ds" {
                return None;
            }
            Some(p.file_stem()?.to_string_lossy().into_owned())
        })
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|name| {
            let pts = read_ds(&dir.join(format!("{name}.ds")));
            let fit = read_fit(&dir.join(format!("{name}.fit")));
            (name, pts, fit)
        })
        .collect()
}

fn v(a: &[f64]) -> [f64; 3] {
    [a[0], a[1], a[2]]
}
fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: &[f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
fn unit(a: &[f64; 3]) -> [f64; 3] {
    let n = norm(a);
    [a[0] / n, a[1] / n, a[2] / n]
}
/// Angle between two axes, ignoring their sign, rad.
fn axis_angle(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (a, b) = (unit(a), unit(b));
    norm(&cross(&a, &b)).atan2(dot(&a, &b).abs())
}
/// Distance of `p` from the plane through `o` with normal `n`.
fn plane_distance(p: &[f64; 3], o: &[f64; 3], n: &[f64; 3]) -> f64 {
    dot(&sub(p, o), &unit(n)).abs()
}
/// Distance of `p` from the line through `o` along `d`.
fn line_distance(p: &[f64; 3], o: &[f64; 3], d: &[f64; 3]) -> f64 {
    norm(&cross(&sub(p, o), &unit(d)))
}
/// Largest distance of a point from the centroid.
fn size(pts: &[Point3]) -> f64 {
    let n = pts.len() as f64;
    let c = pts
        .iter()
        .fold([0.0; 3], |s, p| [s[0] + p[0], s[1] + p[1], s[2] + p[2]]);
    let c = [c[0] / n, c[1] / n, c[2] / n];
    pts.iter().map(|p| norm(&sub(p, &c))).fold(0.0, f64::max)
}

/// The worst figure of each (shape, quantity), with the pair it came from.
#[derive(Default)]
struct Worst(BTreeMap<(usize, &'static str, &'static str), (f64, String)>);

impl Worst {
    fn record(
        &mut self,
        order: usize,
        shape: &'static str,
        quantity: &'static str,
        value: f64,
        pair: &str,
    ) {
        let e = self
            .0
            .entry((order, shape, quantity))
            .or_insert((f64::NEG_INFINITY, String::new()));
        // NaN counts as the worst possible value
        if value.is_nan() || value > e.0 {
            *e = (value, pair.to_string());
        }
    }
}

#[test]
fn nist_reference_pairs() {
    let mut worst = Worst::default();
    let mut counts = BTreeMap::new();

    for (name, pts, r) in pairs("Sphere") {
        assert_eq!(r.len(), 4, "{name}");
        let f = sphere(&pts).unwrap_or_else(|e| panic!("{name}: {e}"));
        let d_ref = r[3];
        worst.record(
            0,
            "Sphere",
            "diameter",
            ((f.diameter_mm - d_ref) / d_ref).abs(),
            &name,
        );
        worst.record(
            0,
            "Sphere",
            "centre",
            norm(&sub(&f.centre_mm, &v(&r))) / d_ref,
            &name,
        );
        *counts.entry("Sphere").or_insert(0) += 1;
    }

    for (name, pts, r) in pairs("Plane") {
        assert_eq!(r.len(), 6, "{name}");
        let f = plane(&pts).unwrap_or_else(|e| panic!("{name}: {e}"));
        let s = size(&pts);
        let (o_ref, n_ref) = (v(&r), v(&r[3..]));
        let d = plane_distance(&o_ref, &f.point_mm, &f.normal).max(plane_distance(
            &f.point_mm,
            &o_ref,
            &n_ref,
        ));
        worst.record(1, "Plane", "point (distance / size)", d / s, &name);
        worst.record(
            1,
            "Plane",
            "normal angle (rad)",
            axis_angle(&f.normal, &n_ref),
            &name,
        );
        *counts.entry("Plane").or_insert(0) += 1;
    }

    for (name, pts, r) in pairs("Circle3d") {
        assert_eq!(r.len(), 7, "{name}");
        let f = circle(&pts).unwrap_or_else(|e| panic!("{name}: {e}"));
        let d_ref = r[6];
        worst.record(
            2,
            "Circle3d",
            "diameter",
            ((f.diameter_mm - d_ref) / d_ref).abs(),
            &name,
        );
        worst.record(
            2,
            "Circle3d",
            "centre",
            norm(&sub(&f.centre_mm, &v(&r))) / d_ref,
            &name,
        );
        worst.record(
            2,
            "Circle3d",
            "normal angle (rad)",
            axis_angle(&f.normal, &v(&r[3..])),
            &name,
        );
        *counts.entry("Circle3d").or_insert(0) += 1;
    }

    for (shape, order) in [("Line3d", 3), ("Line2d", 4)] {
        for (name, pts, r) in pairs(shape) {
            assert_eq!(r.len(), 6, "{name}");
            let f = line(&pts).unwrap_or_else(|e| panic!("{name}: {e}"));
            let s = size(&pts);
            let (o_ref, d_ref) = (v(&r), v(&r[3..]));
            let d = line_distance(&o_ref, &f.point_mm, &f.direction).max(line_distance(
                &f.point_mm,
                &o_ref,
                &d_ref,
            ));
            worst.record(order, shape, "point (distance / size)", d / s, &name);
            worst.record(
                order,
                shape,
                "direction angle (rad)",
                axis_angle(&f.direction, &d_ref),
                &name,
            );
            *counts.entry(shape).or_insert(0) += 1;
        }
    }

    println!();
    println!("NIST reference pairs: worst agreement per shape (limit {TOLERANCE:.0e})");
    println!("{:<9} {:<26} {:>10}  pair", "shape", "quantity", "worst");
    let mut failures = vec![];
    for ((_, shape, quantity), (value, pair)) in &worst.0 {
        println!("{shape:<9} {quantity:<26} {value:>10.2e}  {pair}");
        if value.is_nan() || *value > TOLERANCE {
            failures.push(format!("{shape} {quantity}: {value:e} ({pair})"));
        }
    }
    println!();

    // every pair present was fitted (a lost fixture must not pass silently)
    let expected = [
        ("Sphere", 4),
        ("Plane", 2),
        ("Circle3d", 4),
        ("Line3d", 3),
        ("Line2d", 12),
    ];
    for (shape, n) in expected {
        assert_eq!(
            counts.get(shape).copied().unwrap_or(0),
            n,
            "number of {shape} pairs"
        );
    }
    assert!(failures.is_empty(), "beyond {TOLERANCE:e}: {failures:#?}");
}
