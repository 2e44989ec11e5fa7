//! ASME B89.4.22-2004 effective diameter test.
//!
//! Source: the standard's public summaries and vendors' test descriptions (see
//! `docs/standards.md`): a calibrated sphere probed from many directions and in varied arm
//! postures; the effective diameter is the diameter of the sphere fitted to the probed points,
//! and the reported figure its deviation from the calibrated diameter.
//!
//! Implemented here, per position (`test = effective_diameter`): the least-squares sphere of
//! free diameter of the probe-ball centres; `effective diameter = fitted - ball` and
//! `deviation = effective - calibrated` (the probe ball at its nominal size: **our reading**).
//! The figure is the signed deviation of largest magnitude over positions; the range of the
//! radial residuals is given per position as well.

use super::{by_position, largest_magnitude, one_sphere, StandardsError, TestKind, TestRow};
use crate::conventions::Real;
use crate::identify::Artefacts;
use crate::kinematics::Chain;
use crate::machine::Machine;

/// One sphere position.
#[derive(Debug, Clone, PartialEq)]
pub struct EffectiveDiameterPosition {
    /// The log's position number.
    pub position: u32,
    /// The sphere.
    pub target: usize,
    /// Points.
    pub points: usize,
    /// Fitted diameter of the ball centres minus the ball's diameter, mm.
    pub effective_diameter_mm: Real,
    /// `effective - calibrated`, mm.
    pub deviation_mm: Real,
    /// Range of the radial residuals, mm.
    pub form_mm: Real,
    /// Standard uncertainty of the fitted diameter from the residuals' scatter, mm.
    pub std_diameter_mm: Real,
    /// Standard deviation of the fitted diameter per unit of point noise (mm per mm), from
    /// the points' geometry alone (the uncertainty's propagation).
    pub diameter_noise_gain: Real,
}

/// Fewest points per position: a free sphere has 4 unknowns, and 4 points fit it exactly.
pub const MIN_POINTS: usize = 5;

/// The effective-diameter test.
#[derive(Debug, Clone, PartialEq)]
pub struct EffectiveDiameterResult {
    /// Per position.
    pub positions: Vec<EffectiveDiameterPosition>,
    /// The signed deviation of largest magnitude, mm.
    pub deviation_mm: Real,
}

/// Evaluate the `effective_diameter` rows.
///
/// # Errors
/// As [`super::p_size::evaluate`].
pub fn evaluate(
    machine: &Machine,
    artefacts: &Artefacts,
    rows: &[TestRow],
) -> Result<EffectiveDiameterResult, StandardsError> {
    let chain = Chain::new(machine);
    let mut positions = Vec::new();
    for (position, centres) in by_position(&chain, rows, TestKind::EffectiveDiameter)? {
        let what = format!("effective_diameter position {position}");
        let (target, calibrated, _) = one_sphere(artefacts, machine, &centres, &what)?;
        let pts: Vec<[Real; 3]> = centres.iter().map(|c| c.p).collect();
        if pts.len() < MIN_POINTS {
            return Err(StandardsError::BadData(format!(
                "{what}: the effective diameter needs at least {MIN_POINTS} points per \
                 position (the simulator writes 25), the rows have {}: 4 points fit a sphere \
                 exactly and say nothing of the probing",
                pts.len()
            )));
        }
        let f = crate::fit::sphere(&pts).map_err(|source| StandardsError::Fit {
            what: what.clone(),
            source,
        })?;
        let eff = f.diameter_mm - machine.probe().ball_diameter_mm;
        positions.push(EffectiveDiameterPosition {
            position,
            target,
            points: pts.len(),
            effective_diameter_mm: eff,
            deviation_mm: eff - calibrated,
            form_mm: f.stats.form_mm,
            std_diameter_mm: f.std_diameter_mm.unwrap_or(0.0),
            diameter_noise_gain: super::uncertainty::sphere_gains(&pts, f.centre_mm, true)
                .map_or(0.0, |g| g.1),
        });
    }
    let deviation_mm = largest_magnitude(positions.iter().map(|p| p.deviation_mm))
        .ok_or_else(|| StandardsError::BadData("no effective_diameter rows".into()))?;
    Ok(EffectiveDiameterResult {
        positions,
        deviation_mm,
    })
}
