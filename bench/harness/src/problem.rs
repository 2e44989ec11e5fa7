//! The identification problem of `crates/armcal/benches/identify.rs` (its `common::artefacts` and
//! `common::data`, with `common::arm7` and `common::with_errors`: the same arm, artefacts, simulation
//! and seed, repeated here because benches are not a library), and its export as JSON for the
//! scipy reference.

use armcal::identify::simulate::{simulate_artefacts, ArtefactSimOptions};
use armcal::identify::{
    Artefacts, Identification, Length, NoiseModel, ObsKind, Observation, ParamSelection, Target,
    TargetKind,
};
use armcal::kinematics::{param_value, with_param};
use armcal::machine::{Link, Machine, Pose, Probe};
use serde_json::{json, Value};
use std::error::Error;

type Res<T> = Result<T, Box<dyn Error>>;

/// The nests of the bench, mm.
const NESTS_MM: [[f64; 3]; 4] = [
    [800.0, 200.0, 100.0],
    [700.0, -400.0, -50.0],
    [1000.0, 300.0, 350.0],
    [500.0, 500.0, 0.0],
];
const SPHERE_MM: [f64; 3] = [900.0, -100.0, 200.0];
const SPHERE_DIAMETER_MM: f64 = 25.0;

/// The bench's 7-axis arm of the 2.5 m class (`common::arm7`).
pub fn arm7() -> Res<Machine> {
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
    Ok(Machine::new("bench-7", Pose::IDENTITY, links, probe)?)
}

/// The bench's truth: every parameter off by a fixed pattern (`common::with_errors`).
pub fn with_errors(m: &Machine) -> Res<Machine> {
    let mut out = m.clone();
    for (i, p) in ParamSelection::all(m.dof()).params().iter().enumerate() {
        let v = param_value(&out, *p);
        let d = if p.is_angle() {
            (0.01 + 0.015 * (i % 7) as f64).to_radians()
        } else {
            0.1 + 0.05 * (i % 9) as f64
        };
        let s = if i % 3 == 0 { -1.0 } else { 1.0 };
        out = with_param(&out, *p, v + s * d)?;
    }
    Ok(out)
}

fn distance_mm(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Four nests, one sphere, two calibrated lengths; positions only for the simulation.
pub fn artefacts(with_positions: bool) -> Artefacts {
    let pos = |p: [f64; 3]| with_positions.then_some(p);
    let mut targets: Vec<Target> = NESTS_MM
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
        kind: TargetKind::Sphere {
            diameter_mm: SPHERE_DIAMETER_MM,
        },
        position_mm: pos(SPHERE_MM),
    });
    Artefacts {
        targets,
        lengths: vec![
            Length {
                between: [0, 1],
                length_mm: distance_mm(NESTS_MM[0], NESTS_MM[1]),
                std_mm: 0.001,
            },
            Length {
                between: [2, 3],
                length_mm: distance_mm(NESTS_MM[2], NESTS_MM[3]),
                std_mm: 0.001,
            },
        ],
        instrument_is_base: false,
    }
}

/// The Monte Carlo bench's noise model.
pub fn noise() -> NoiseModel {
    NoiseModel {
        instrument_mm: 0.005,
        encoder_arcsec: 2.0,
    }
}

/// The problem of one row count.
pub struct Problem {
    pub nominal: Machine,
    pub truth: Machine,
    pub artefacts: Artefacts,
    pub data: Vec<Observation>,
}

impl Problem {
    /// `rows` rows: `rows / 5` postures at each of the five targets, the bench's noise and seed.
    pub fn new(rows: usize) -> Res<Self> {
        let nominal = arm7()?;
        let truth = with_errors(&nominal)?;
        let opts = ArtefactSimOptions {
            postures: rows / 5,
            encoder_noise_arcsec: 2.0,
            probing_noise_mm: 0.005,
            seed: 7,
            ..ArtefactSimOptions::default()
        };
        let data = simulate_artefacts(&truth, &artefacts(true), &opts)?;
        Ok(Problem {
            nominal,
            truth,
            artefacts: artefacts(false),
            data,
        })
    }

    /// Reference-instrument points only, in the arm's own frame (the problem pybotics'
    /// calibration can take: measured tool positions): `rows` points of the same truth, the
    /// bench's noise and seed.
    pub fn points(rows: usize) -> Res<Self> {
        let nominal = arm7()?;
        let truth = with_errors(&nominal)?;
        let opts = ArtefactSimOptions {
            postures: 0,
            reference_points: rows,
            encoder_noise_arcsec: 2.0,
            probing_noise_mm: 0.005,
            seed: 7,
            ..ArtefactSimOptions::default()
        };
        let artefacts = Artefacts {
            targets: Vec::new(),
            lengths: Vec::new(),
            instrument_is_base: true,
        };
        let data = simulate_artefacts(&truth, &artefacts, &opts)?;
        Ok(Problem {
            nominal,
            truth,
            artefacts,
            data,
        })
    }

    /// The problem and armcal's solution: the nominal machine, the artefacts, every row, and
    /// every unknown with its start value, its identified value and whether it was held.
    pub fn to_json(&self, r: &Identification) -> Value {
        let machine = |m: &Machine| {
            json!({
                "links": m.links().iter().map(|l| json!({
                    "theta_offset_rad": l.theta_offset_rad, "d_mm": l.d_mm, "b_mm": l.b_mm,
                    "a_mm": l.a_mm, "alpha_rad": l.alpha_rad, "dalpha_rad": l.dalpha_rad,
                })).collect::<Vec<_>>(),
                "tip_mm": m.probe().tip_mm,
                "ball_diameter_mm": m.probe().ball_diameter_mm,
                "base_translation_mm": m.base().translation_mm,
                "base_rotation_rad": m.base().rotation_rad,
            })
        };
        let targets: Vec<Value> = self
            .artefacts
            .targets
            .iter()
            .map(|t| match t.kind {
                TargetKind::Nest => json!({ "name": t.name, "kind": "nest" }),
                TargetKind::Sphere { diameter_mm } => {
                    json!({ "name": t.name, "kind": "sphere", "diameter_mm": diameter_mm })
                }
            })
            .collect();
        let lengths: Vec<Value> = self
            .artefacts
            .lengths
            .iter()
            .map(|l| json!({ "between": l.between, "length_mm": l.length_mm }))
            .collect();
        let mut kind = Vec::with_capacity(self.data.len());
        let mut target = Vec::with_capacity(self.data.len());
        let mut joints_rad = Vec::with_capacity(self.data.len());
        let mut point_mm = Vec::with_capacity(self.data.len());
        for o in &self.data {
            let (k, t, p) = match o.kind {
                ObsKind::Nest { target } => ("nest", target as i64, None),
                ObsKind::Sphere { target } => ("sphere", target as i64, None),
                ObsKind::Point { point_mm } => ("point", -1, Some(point_mm)),
            };
            kind.push(k);
            target.push(t);
            joints_rad.push(o.joints_rad.clone());
            point_mm.push(p);
        }
        let params: Vec<Value> = r
            .params
            .iter()
            .map(|p| {
                json!({ "name": p.name, "start": p.nominal, "value": p.value, "held": p.held,
                        "std": p.std })
            })
            .collect();
        json!({
            "rows": self.data.len(),
            "nominal": machine(&self.nominal),
            "truth": machine(&self.truth),
            "targets": targets,
            "lengths": lengths,
            "data": { "kind": kind, "target": target, "joints_rad": joints_rad,
                      "point_mm": point_mm },
            "armcal": {
                "params": params,
                "residual_rms_mm": r.residual_rms_mm,
                "iterations": r.solver.iterations,
                "evaluations": r.solver.evaluations,
                "converged": r.solver.converged,
                "target_centres_mm": r.target_centres_mm,
                "monte_carlo": r.params.iter().filter(|p| !p.held)
                    .map(|p| json!({ "name": p.name, "mc": p.monte_carlo.map(|(s, _, _)| s) }))
                    .collect::<Vec<_>>(),
            },
        })
    }
}
