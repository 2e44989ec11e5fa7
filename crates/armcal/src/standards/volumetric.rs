//! ASME B89.4.22-2004 volumetric performance test (ball bar).
//!
//! Source: the standard's public summaries and vendors' test descriptions (see
//! `docs/standards.md`): a ball bar measured at many prescribed positions and orientations
//! throughout the volume; the reported figures are the largest length deviation and the
//! 2-sigma value of the deviations.
//!
//! Implemented here (`test = volumetric`; rows as for [`super::e_uni`]): the length errors
//! `e_i = measured - calibrated`; `max = max |e_i|` and `2 sigma = 2 sqrt(sum e_i^2 / (n - 1))`
//! (deviations from the calibrated length, not from their mean: **our reading**).

use super::{measure_lengths, two_sigma, LengthMeasurement, StandardsError, TestKind, TestRow};
use crate::conventions::Real;
use crate::identify::Artefacts;
use crate::machine::Machine;

/// Volumetric performance.
#[derive(Debug, Clone, PartialEq)]
pub struct VolumetricResult {
    /// Every measurement.
    pub measurements: Vec<LengthMeasurement>,
    /// The largest |error|, mm.
    pub max_mm: Real,
    /// `2 sqrt(sum e^2 / (n - 1))`, mm.
    pub two_sigma_mm: Real,
}

/// Evaluate the `volumetric` rows.
///
/// # Errors
/// As [`super::e_uni::evaluate`].
pub fn evaluate(
    machine: &Machine,
    artefacts: &Artefacts,
    rows: &[TestRow],
) -> Result<VolumetricResult, StandardsError> {
    let measurements = measure_lengths(machine, artefacts, rows, TestKind::Volumetric)?;
    if measurements.len() < 2 {
        return Err(StandardsError::BadData(format!(
            "volumetric: the 2-sigma figure needs at least 2 length measurements, the rows \
             have {} (B89.4.22 places the ball bar at many positions; the simulator at 20)",
            measurements.len()
        )));
    }
    let e: Vec<Real> = measurements.iter().map(|m| m.error_mm).collect();
    Ok(VolumetricResult {
        max_mm: e.iter().map(|v| v.abs()).fold(0.0, Real::max),
        two_sigma_mm: two_sigma(&e),
        measurements,
    })
}
