//! What the benches share: the ROMER geometry of `machines/romer-infinite-2.0.toml`, inlined
//! because benches do no IO.

use armcal::identify::simulate::{simulate_artefacts, ArtefactSimOptions};
use armcal::identify::{Artefacts, Length, Observation, Target, TargetKind};
use armcal::machine::{Link, Machine, Pose, Probe};

#[allow(dead_code)]
/// The ROMER Infinite 2.0 file's geometry with perpendicularity errors `dalpha_deg`, placed at
/// `base`.
pub fn romer(dalpha_deg: [f64; 6], base: Pose) -> Machine {
    let d = dalpha_deg;
    let links = [
        Link::from_deg(0.0, 150.0, 0.0, 0.0, -90.0, d[0], -180.0, 180.0),
        Link::from_deg(180.0, 0.0, 747.489, 0.0, -90.0, d[1], -100.0, 100.0),
        Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, d[2], -180.0, 180.0),
        Link::from_deg(
            186.2918862122354,
            0.0,
            531.88,
            78.312,
            -90.0,
            d[3],
            -150.0,
            150.0,
        ),
        Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, d[4], -180.0, 180.0),
        Link::from_deg(
            188.3685778807178,
            0.0,
            0.0,
            0.0,
            -90.0,
            d[5],
            -88.02,
            124.38,
        ),
    ];
    let probe = Probe {
        tip_mm: [25.962, 0.0, 176.484],
        ball_diameter_mm: 6.0,
    };
    Machine::new("bench", base, links, probe)
        .and_then(|m| {
            m.with_sweeps_deg(&[
                None,
                Some([18.54, 94.68]),
                None,
                Some([-70.92, 72.54]),
                None,
                Some([-88.02, 124.38]),
            ])
        })
        .expect("valid machine")
}

/// A 7-axis arm CMM of the 2.5 m class, the geometry of `machines/arm7-2.5m.toml` without its
/// assumed small errors: shoulder, arm 1, elbow, arm 2, wrist and a probe-handle axis.
#[allow(dead_code)]
pub fn arm7() -> Machine {
    let links = [
        Link::from_deg(0.0, 180.0, 0.0, 0.0, -90.0, 0.0, -180.0, 180.0),
        Link::from_deg(180.0, 0.0, 620.0, 0.0, -90.0, 0.0, -100.0, 100.0),
        Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, 0.0, -180.0, 180.0),
        Link::from_deg(180.0, 0.0, 600.0, 60.0, -90.0, 0.0, -150.0, 150.0),
        Link::from_deg(0.0, 0.0, 0.0, 0.0, -90.0, 0.0, -180.0, 180.0),
        Link::from_deg(180.0, 0.0, 120.0, 0.0, -90.0, 0.0, -120.0, 120.0),
        Link::from_deg(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -180.0, 180.0),
    ];
    let probe = Probe {
        tip_mm: [20.0, 0.0, 150.0],
        ball_diameter_mm: 6.0,
    };
    Machine::new("bench-7", Pose::IDENTITY, links, probe).expect("valid machine")
}

/// A copy of `m` with errors in every parameter: lengths off by 0.1 to 0.5 mm, angles by 0.01
/// to 0.1 deg, mixed signs (a fixed pattern, so every bench sees the same arm).
#[allow(dead_code)]
pub fn with_errors(m: &Machine) -> Machine {
    use armcal::identify::ParamSelection;
    use armcal::kinematics::{param_value, with_param};
    let mut out = m.clone();
    for (i, p) in ParamSelection::all(m.dof()).params().iter().enumerate() {
        let v = param_value(&out, *p);
        let d = if p.is_angle() {
            (0.01 + 0.015 * (i % 7) as f64).to_radians()
        } else {
            0.1 + 0.05 * (i % 9) as f64
        };
        let s = if i % 3 == 0 { -1.0 } else { 1.0 };
        out = with_param(&out, *p, v + s * d).expect("valid");
    }
    out
}

/// The identification benchmark's artefacts: four nests, a 25 mm sphere and two calibrated
/// lengths (mm); their positions only `with_positions` (the simulation's truth).
#[allow(dead_code)]
pub fn artefacts(with_positions: bool) -> Artefacts {
    let pos = |p: [f64; 3]| with_positions.then_some(p);
    let nests = [
        [800.0, 200.0, 100.0],
        [700.0, -400.0, -50.0],
        [1000.0, 300.0, 350.0],
        [500.0, 500.0, 0.0],
    ];
    let mut targets: Vec<Target> = nests
        .iter()
        .enumerate()
        .map(|(i, p)| Target {
            name: format!("n{i}"),
            kind: TargetKind::Nest,
            position_mm: pos(*p),
        })
        .collect();
    targets.push(Target {
        name: "s".into(),
        kind: TargetKind::Sphere { diameter_mm: 25.0 },
        position_mm: pos([900.0, -100.0, 200.0]),
    });
    let d = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    Artefacts {
        targets,
        lengths: vec![
            Length {
                between: [0, 1],
                length_mm: d(nests[0], nests[1]),
                std_mm: 0.001,
            },
            Length {
                between: [2, 3],
                length_mm: d(nests[2], nests[3]),
                std_mm: 0.001,
            },
        ],
        instrument_is_base: false,
    }
}

/// `rows` rows of the benchmark's artefacts measured by `truth` (`rows / 5` postures per
/// target, 2 arcsec encoder and 5 um probing noise, seed 7).
#[allow(dead_code)]
pub fn data(truth: &Machine, rows: usize) -> Vec<Observation> {
    let opts = ArtefactSimOptions {
        postures: rows / 5,
        encoder_noise_arcsec: 2.0,
        probing_noise_mm: 0.005,
        seed: 7,
        ..ArtefactSimOptions::default()
    };
    simulate_artefacts(truth, &artefacts(true), &opts).expect("simulation")
}
