//! Real data (issue 7): the MUKCa recordings of a Franka Panda (`shared/realdata/mukca`, read
//! its README): a ball on the flange seated in two sockets 50 mm apart, about 30 postures per
//! socket, at two placements of the tool (`front`, `right`). The arm is identified from
//! `front` alone (two nests of unknown position and the 50 mm length) and judged at `right`,
//! which it has not seen: the spread of the predicted ball centre per socket (RMS distance
//! from the mean, mm) and the error of the distance between the two mean centres (mm), next to
//! the nominal URDF and MUKCa's own calibrated URDF.
//!
//! `cargo test -p armcal --test realdata -- --nocapture` prints the table (README, Results).

use armcal::identify::{identify, Artefacts, IdentifyOptions, Length, ObsKind, Observation};
use armcal::identify::{Target, TargetKind};
use armcal::kinematics::Chain;
use armcal::machine::Machine;
use armcal_io::poses::read_headerless_rad;
use armcal_io::urdf::read_urdf;
use nalgebra::Vector3;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// `<repo>/../shared/realdata/mukca`, if it is there.
fn mukca() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/realdata/mukca");
    if d.join("urdf/panda.urdf").is_file() {
        Some(d)
    } else {
        // the test harness captures println! and eprintln! of a passing test: write to
        // the real standard error, so that the skip shows in the normal output
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED (real data absent): {} is absent: the real-data identification is skipped (the MUKCa recordings live outside this repository: see the README, Real data)",
            d.display()
        );
        None
    }
}

fn machine(urdf: &Path) -> Machine {
    read_urdf(urdf, "panda_link0", "ball_link", 0.0)
        .expect("the URDF imports")
        .machine
}

/// Spread per socket (RMS distance from the socket's mean predicted centre, mm) and the
/// distance error of the two means (mm).
fn judge(m: &Machine, holes: &[Vec<Vec<f64>>; 2]) -> ([f64; 2], f64) {
    let chain = Chain::new(m);
    let mut means = [Vector3::zeros(); 2];
    let mut spread = [0.0; 2];
    for (k, rows) in holes.iter().enumerate() {
        let pts: Vec<Vector3<f64>> = rows.iter().map(|q| Vector3::from(chain.fk(q))).collect();
        let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
        spread[k] =
            (pts.iter().map(|p| (p - mean).norm_squared()).sum::<f64>() / pts.len() as f64).sqrt();
        means[k] = mean;
    }
    (spread, (means[0] - means[1]).norm() - 50.0)
}

#[test]
fn panda_identified_from_front_predicts_right() {
    let Some(d) = mukca() else { return };
    let nominal = machine(&d.join("urdf/panda.urdf"));
    let mukca_cal = machine(&d.join("calibrated_urdf/panda_7/panda_calibrated.urdf"));
    let read = |pos: &str| -> [Vec<Vec<f64>>; 2] {
        [0, 1].map(|k| {
            read_headerless_rad(&d.join(format!("data/panda_7/{pos}/hole_{k}.csv")), 7)
                .expect("the recordings read")
        })
    };
    let front = read("front");
    let right = read("right");
    let artefacts = Artefacts {
        targets: (0..2)
            .map(|k| Target {
                name: format!("hole_{k}"),
                kind: TargetKind::Nest,
                position_mm: None,
            })
            .collect(),
        // the printed tool's nominal; no certificate, so a generous 0.05 mm
        lengths: vec![Length {
            between: [0, 1],
            length_mm: 50.0,
            std_mm: 0.05,
        }],
        instrument_is_base: false,
    };
    let data: Vec<Observation> = front
        .iter()
        .enumerate()
        .flat_map(|(k, rows)| {
            rows.iter().map(move |q| Observation {
                kind: ObsKind::Nest { target: k },
                joints_rad: q.clone(),
            })
        })
        .collect();
    let id = identify(&nominal, &artefacts, &data, &IdentifyOptions::all(7))
        .unwrap_or_else(|e| panic!("identification failed: {e}"));
    println!(
        "identified from front: {} rows, residual RMS {:.4} mm, condition number {:.1}, {} \
         iterations ({})",
        data.len(),
        id.residual_rms_mm,
        id.condition_number,
        id.solver.iterations,
        id.solver.reason
    );
    for w in &id.unidentifiable {
        println!("  not seen: {w}");
    }
    for w in &id.warnings {
        println!("  warning: {w}");
    }
    println!("| model | position | spread hole_0 / hole_1 (mm) | distance error (mm) |");
    println!("|---|---|---|---|");
    let mut table = Vec::new();
    for (name, m) in [
        ("nominal panda.urdf", &nominal),
        ("MUKCa calibrated (from front)", &mukca_cal),
        ("armcal identify (from front)", &id.machine),
    ] {
        for (pos, holes) in [("front", &front), ("right", &right)] {
            let (s, e) = judge(m, holes);
            println!("| {name} | {pos} | {:.3} / {:.3} | {:+.3} |", s[0], s[1], e);
            table.push((name, pos, s, e));
        }
    }
    // B89.4.22's single-point articulation statistics at `right`, each socket a location
    // (issue 9): the largest deviation from the mean and 2 sigma
    let rows: Vec<armcal::standards::TestRow> = right
        .iter()
        .enumerate()
        .flat_map(|(k, rows)| {
            rows.iter().map(move |q| armcal::standards::TestRow {
                test: armcal::standards::TestKind::Spat,
                position: k as u32,
                articulation: 0,
                target: k,
                joints_rad: q.clone(),
            })
        })
        .collect();
    println!("| model | SPAT at right: max hole_0 / hole_1 (mm) | 2 sigma hole_0 / hole_1 (mm) |");
    println!("|---|---|---|");
    let mut spat_max = Vec::new();
    for (name, m) in [
        ("nominal panda.urdf", &nominal),
        ("MUKCa calibrated (from front)", &mukca_cal),
        ("armcal identify (from front)", &id.machine),
    ] {
        let r = armcal::standards::spat::evaluate(m, &artefacts, &rows).expect("SPAT");
        let p = &r.positions;
        println!(
            "| {name} | {:.3} / {:.3} | {:.3} / {:.3} |",
            p[0].max_mm, p[1].max_mm, p[0].two_sigma_mm, p[1].two_sigma_mm
        );
        spat_max.push(r.max_mm);
    }
    // identification from front makes the unseen placement's SPAT at least 10 times better
    assert!(spat_max[2] < spat_max[0] / 10.0, "{spat_max:?}");

    // the README's independent figures for the nominal model reproduce (Pinocchio, 2 digits)
    let (s, e) = judge(&nominal, &front);
    assert!(
        (s[0] - 8.60).abs() < 0.01 && (s[1] - 8.97).abs() < 0.01,
        "{s:?}"
    );
    assert!((e - 7.13).abs() < 0.01, "{e}");
    let (s, e) = judge(&mukca_cal, &right);
    assert!(
        (s[0] - 0.358).abs() < 0.001 && (s[1] - 0.290).abs() < 0.001,
        "{s:?}"
    );
    assert!((e - 0.090).abs() < 0.001, "{e}");
    // Honest thresholds: on data it has not seen, the identified model must do at least as
    // well as MUKCa's calibration does there (0.36 / 0.29 mm spread, +0.09 mm length) with a
    // margin for a hand-guided robot: spread below 0.45 mm per socket and the distance within
    // 0.15 mm; and it must be 10 times better than the nominal model.
    let (s, e) = judge(&id.machine, &right);
    let (s0, e0) = judge(&nominal, &right);
    for k in 0..2 {
        assert!(s[k] < 0.45, "hole_{k} spread {} mm at right", s[k]);
        assert!(s[k] < s0[k] / 10.0);
    }
    assert!(e.abs() < 0.15, "distance error {e} mm at right");
    assert!(e.abs() < e0.abs());
}
