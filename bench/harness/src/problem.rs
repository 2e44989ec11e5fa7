//! The identification problem of `crates/armcal/benches/identify.rs`: its arm, truth,
//! artefacts and rows come from the bench's own `common` module (compiled in here from its
//! file, as the profiling example does, so that both always time the same problem), and its
//! export as JSON for the scipy reference.

#[path = "../../../crates/armcal/benches/common/mod.rs"]
mod common;

use armcal::identify::simulate::{simulate_artefacts, ArtefactSimOptions};
use armcal::identify::{Artefacts, Identification, NoiseModel, ObsKind, Observation, TargetKind};
use armcal::machine::Machine;
use common::{arm7, artefacts, with_errors};
use serde_json::{json, Value};
use std::error::Error;

type Res<T> = Result<T, Box<dyn Error>>;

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
        let nominal = arm7();
        let truth = with_errors(&nominal);
        let data = common::data(&truth, rows);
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
        let nominal = arm7();
        let truth = with_errors(&nominal);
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
