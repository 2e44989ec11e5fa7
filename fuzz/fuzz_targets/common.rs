//! Shared checks of the fuzz targets: what a successful parse promises beyond "no panic".
#![allow(dead_code)]

use armcal::conventions::{rad_to_deg, Real};
use armcal::machine::{self, Machine};
use armcal_io::limits::{MAX_COORDINATE_MM, MAX_LENGTH_MM, MAX_ROWS};
use std::path::Path;

/// The input as text, as `read_text` would give it (invalid UTF-8 is an error there, so
/// there is nothing more to fuzz).
pub fn text(data: &[u8]) -> Option<&str> {
    std::str::from_utf8(data).ok()
}

/// The text with a UTF-8 byte-order mark in front (accepted in every text format: the
/// README's "Messages" rule); `None` when it has one already.
pub fn with_bom(text: &str) -> Option<String> {
    (!text.starts_with('\u{feff}')).then(|| format!("\u{feff}{text}"))
}

/// A finite number of magnitude at most `limit`.
pub fn within(what: &str, v: Real, limit: Real) {
    assert!(
        v.is_finite() && v.abs() <= limit,
        "{what} = {v} (limit {limit})"
    );
}

/// A measured coordinate.
pub fn coordinate(v: Real) {
    within("coordinate", v, MAX_COORDINATE_MM);
}

/// At most `MAX_ROWS` rows.
pub fn rows(n: usize) {
    assert!(n <= MAX_ROWS, "{n} rows");
}

/// Every number of a machine finite and within `max_angle_deg` / `MAX_LENGTH_MM`, every
/// range ordered, the ball not negative.
pub fn check_machine(m: &Machine, max_angle_deg: Real) {
    // degrees -> radians -> degrees may add a last-bit rounding
    let angle =
        |what: &str, v_rad: Real| within(what, rad_to_deg(v_rad), max_angle_deg * (1.0 + 1e-12));
    let length = |what: &str, v: Real| within(what, v, MAX_LENGTH_MM);
    assert!((6..=7).contains(&m.dof()), "dof {}", m.dof());
    assert_eq!(m.links().len(), m.dof());
    for t in m.base().translation_mm {
        length("base translation", t);
    }
    for r in m.base().rotation_rad {
        angle("base rotation", r);
    }
    for (k, l) in m.links().iter().enumerate() {
        for v in [l.d_mm, l.b_mm, l.a_mm] {
            length("link length", v);
        }
        for v in [
            l.theta_offset_rad,
            l.alpha_rad,
            l.dalpha_rad,
            l.min_rad,
            l.max_rad,
        ] {
            angle("link angle", v);
        }
        assert!(l.min_rad <= l.max_rad, "link {}: inverted range", k + 1);
        if let Some([lo, hi]) = m.sweep_rad(k + 1) {
            angle("sweep", lo);
            angle("sweep", hi);
            assert!(lo <= hi, "link {}: inverted sweep", k + 1);
        }
    }
    for t in m.probe().tip_mm {
        length("probe tip", t);
    }
    length("ball", m.probe().ball_diameter_mm);
    assert!(m.probe().ball_diameter_mm >= 0.0);
    let _ = machine::limits::LENGTH_MM;
}

fn close(a: Real, b: Real) -> bool {
    a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
}

fn close_angle(a: Real, b: Real) -> bool {
    // the file holds degrees: equal up to the last bits of the conversion
    a == b || (a - b).abs() <= 1e-14 * a.abs().max(b.abs()).max(1.0)
}

/// Two machines equal up to the last bits of the degree/radian conversion.
pub fn assert_same_machine(a: &Machine, b: &Machine) {
    assert_eq!(a.name(), b.name());
    assert_eq!(a.dof(), b.dof());
    let (pa, pb) = (a.base(), b.base());
    for i in 0..3 {
        assert!(
            close(pa.translation_mm[i], pb.translation_mm[i]),
            "base t {pa:?} {pb:?}"
        );
        assert!(
            close_angle(pa.rotation_rad[i], pb.rotation_rad[i]),
            "base r {pa:?} {pb:?}"
        );
    }
    for (k, (la, lb)) in a.links().iter().zip(b.links()).enumerate() {
        let ok = close(la.d_mm, lb.d_mm)
            && close(la.b_mm, lb.b_mm)
            && close(la.a_mm, lb.a_mm)
            && close_angle(la.theta_offset_rad, lb.theta_offset_rad)
            && close_angle(la.alpha_rad, lb.alpha_rad)
            && close_angle(la.dalpha_rad, lb.dalpha_rad)
            && close_angle(la.min_rad, lb.min_rad)
            && close_angle(la.max_rad, lb.max_rad);
        assert!(ok, "link {}: {la:?} != {lb:?}", k + 1);
        match (a.sweep_rad(k + 1), b.sweep_rad(k + 1)) {
            (None, None) => {}
            (Some(x), Some(y)) => {
                assert!(
                    close_angle(x[0], y[0]) && close_angle(x[1], y[1]),
                    "sweep {x:?} {y:?}"
                )
            }
            (x, y) => panic!("link {}: sweep {x:?} != {y:?}", k + 1),
        }
    }
    let (qa, qb) = (a.probe(), b.probe());
    for i in 0..3 {
        assert!(close(qa.tip_mm[i], qb.tip_mm[i]), "tip {qa:?} {qb:?}");
    }
    assert!(close(qa.ball_diameter_mm, qb.ball_diameter_mm));
}

/// A machine written as a machine file reads back as the same machine.
pub fn machine_round_trip(m: &Machine) {
    let text = armcal_io::machine_toml::machine_to_toml(m, "fuzz\nround trip");
    let back = armcal_io::machine_toml::parse_machine(Path::new("rt.toml"), &text)
        .unwrap_or_else(|e| panic!("written machine does not read back: {e}\n{text}"));
    assert_same_machine(m, &back);
}

/// Fixed machines and artefacts the CSV targets read their rows against.
pub fn romer() -> &'static Machine {
    static CELL: std::sync::OnceLock<Machine> = std::sync::OnceLock::new();
    CELL.get_or_init(|| {
        armcal_io::machine_toml::parse_machine(
            Path::new("romer.toml"),
            include_str!("../../machines/romer-infinite-2.0.toml"),
        )
        .expect("shipped machine")
    })
}

/// The 7-axis arm.
pub fn arm7() -> &'static Machine {
    static CELL: std::sync::OnceLock<Machine> = std::sync::OnceLock::new();
    CELL.get_or_init(|| {
        armcal_io::machine_toml::parse_machine(
            Path::new("arm7.toml"),
            include_str!("../../machines/arm7-2.5m.toml"),
        )
        .expect("shipped machine")
    })
}

/// The ROMER's artefacts (no positions).
pub fn romer_artefacts() -> &'static armcal_io::artefacts::ArtefactsFile {
    static CELL: std::sync::OnceLock<armcal_io::artefacts::ArtefactsFile> =
        std::sync::OnceLock::new();
    CELL.get_or_init(|| {
        armcal_io::artefacts::parse_artefacts(
            Path::new("romer-nests.toml"),
            include_str!("../../examples/artefacts/romer-nests.toml"),
        )
        .expect("shipped artefacts")
    })
}

/// The 7-axis arm's artefacts (no positions).
pub fn arm7_artefacts() -> &'static armcal_io::artefacts::ArtefactsFile {
    static CELL: std::sync::OnceLock<armcal_io::artefacts::ArtefactsFile> =
        std::sync::OnceLock::new();
    CELL.get_or_init(|| {
        armcal_io::artefacts::parse_artefacts(
            Path::new("arm7-nests.toml"),
            include_str!("../../examples/artefacts/arm7-nests.toml"),
        )
        .expect("shipped artefacts")
    })
}

/// An error's message must say something and name the file.
pub fn check_error(e: &armcal_io::FormatError, file: &str) {
    let s = e.to_string();
    assert!(s.contains(file), "message does not name the file: {s}");
}
