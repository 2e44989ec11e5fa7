//! ISO 10360-12:2016 P_Size.Sph.1x25::Tact.AArm and P_Form.Sph.1x25::Tact.AArm.
//!
//! Source: the standard's public summaries and vendors' test descriptions (see
//! `docs/standards.md`): 25 points on a calibrated test sphere, the sphere at (usually) two
//! positions in the volume; the size error is the least-squares diameter minus the calibrated
//! diameter, the form error the range of the radial distances; the worse position counts.
//!
//! Implemented here, per position of the rows (`test = p_size`): the probe-ball centres are
//! fitted with a least-squares sphere of free diameter ([`crate::fit::sphere`]); the ball
//! centres lie on a sphere of diameter `calibrated + ball`, so
//! `size error = fitted - (calibrated + ball)` (the artefact's measured diameter minus its
//! calibrated one, the probe ball taken as its nominal size: **our reading**, the standard
//! measures the surface with the compensated probe), and `form = max - min` of the radial
//! residuals. The reported P_Size is the signed size error of largest magnitude, P_Form the
//! largest form error.

use super::{by_position, largest_magnitude, one_sphere, StandardsError, TestKind, TestRow};
use crate::conventions::Real;
use crate::identify::Artefacts;
use crate::kinematics::Chain;
use crate::machine::Machine;

/// One sphere position.
#[derive(Debug, Clone, PartialEq)]
pub struct PSizePosition {
    /// The log's position number.
    pub position: u32,
    /// The sphere (index into the artefacts' targets).
    pub target: usize,
    /// Points.
    pub points: usize,
    /// Fitted diameter of the ball centres minus `calibrated + ball`, mm.
    pub size_error_mm: Real,
    /// Range of the radial residuals, mm.
    pub form_mm: Real,
    /// Standard uncertainty of the fitted diameter from the residuals' scatter, mm.
    pub std_diameter_mm: Real,
    /// RMS of the radial residuals, mm.
    pub rms_mm: Real,
    /// Standard deviation of the fitted diameter per unit of point noise (mm per mm), from
    /// the points' geometry alone (the uncertainty's propagation).
    pub diameter_noise_gain: Real,
}

/// Points per position the test's name fixes (`P_Size.Sph.1x25`).
pub const POINTS_PER_POSITION: usize = 25;

/// P_Size and P_Form.
#[derive(Debug, Clone, PartialEq)]
pub struct PSizeResult {
    /// Per position, in position order.
    pub positions: Vec<PSizePosition>,
    /// The signed size error of largest magnitude, mm.
    pub p_size_mm: Real,
    /// The largest form error, mm.
    pub p_form_mm: Real,
}

/// Evaluate the `p_size` rows.
///
/// # Errors
/// [`StandardsError::BadData`] (no rows, a nest, mixed targets in a position, fewer than
/// [`POINTS_PER_POSITION`] points at a position),
/// [`StandardsError::Fit`] (fewer than 4 points, degenerate points).
pub fn evaluate(
    machine: &Machine,
    artefacts: &Artefacts,
    rows: &[TestRow],
) -> Result<PSizeResult, StandardsError> {
    let chain = Chain::new(machine);
    let mut positions = Vec::new();
    for (position, centres) in by_position(&chain, rows, TestKind::PSize)? {
        let what = format!("p_size position {position}");
        let (target, _, d_centres) = one_sphere(artefacts, machine, &centres, &what)?;
        let pts: Vec<[Real; 3]> = centres.iter().map(|c| c.p).collect();
        if pts.len() < POINTS_PER_POSITION {
            return Err(StandardsError::BadData(format!(
                "{what}: P_Size.Sph.1x25 and P_Form.Sph.1x25 need {POINTS_PER_POSITION} points \
                 per position, the rows have {} (with 4 a sphere passes through every point \
                 and the form error is 0 whatever the arm)",
                pts.len()
            )));
        }
        let f = crate::fit::sphere(&pts).map_err(|source| StandardsError::Fit {
            what: what.clone(),
            source,
        })?;
        positions.push(PSizePosition {
            position,
            target,
            points: pts.len(),
            size_error_mm: f.diameter_mm - d_centres,
            form_mm: f.stats.form_mm,
            std_diameter_mm: f.std_diameter_mm.unwrap_or(0.0),
            rms_mm: f.stats.rms_mm,
            diameter_noise_gain: super::uncertainty::sphere_gains(&pts, f.centre_mm, true)
                .map_or(0.0, |g| g.1),
        });
    }
    let p_size_mm = largest_magnitude(positions.iter().map(|p| p.size_error_mm))
        .ok_or_else(|| StandardsError::BadData("no p_size rows".into()))?;
    let p_form_mm = positions.iter().map(|p| p.form_mm).fold(0.0, Real::max);
    Ok(PSizeResult {
        positions,
        p_size_mm,
        p_form_mm,
    })
}
