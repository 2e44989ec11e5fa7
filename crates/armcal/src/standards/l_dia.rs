//! ISO 10360-12:2016 L_Dia.5x5:Art:Tact.AArm (articulated location value).
//!
//! Source: the standard's public summaries and vendors' test descriptions (see
//! `docs/standards.md`): one calibrated sphere measured with 5 points in each of 5
//! articulations (postures that reach the sphere differently); a sphere is fitted per
//! articulation, and the figure is the spread of the 5 fitted centres.
//!
//! Implemented here, per sphere position (`test = l_dia`, `articulation` numbering the
//! posture families): each articulation's probe-ball centres (at least 4) are fitted with a
//! least-squares sphere of the known diameter `calibrated + ball` (**our reading**: the
//! standard's text fits each 5-point sphere; a free diameter from 5 points on a cap is
//! dominated by noise); **L_Dia is the largest distance between any two of the fitted centres**
//! (**our reading** of "the spread"; the largest of the ranges of the centres' x, y and z
//! coordinates, the ISO 10360-5 form, is given per position as `xyz_range_mm`). The worst
//! position counts.

use super::{by_position, one_sphere, StandardsError, TestKind, TestRow};
use crate::conventions::Real;
use crate::identify::Artefacts;
use crate::kinematics::Chain;
use crate::machine::Machine;
use nalgebra::Vector3;
use std::collections::BTreeMap;

/// One sphere position.
#[derive(Debug, Clone, PartialEq)]
pub struct LDiaPosition {
    /// The log's position number.
    pub position: u32,
    /// The sphere.
    pub target: usize,
    /// Articulations.
    pub articulations: usize,
    /// The fitted centre per articulation, mm, in articulation order.
    pub centres_mm: Vec<[Real; 3]>,
    /// The largest distance between two fitted centres, mm.
    pub l_dia_mm: Real,
    /// The largest of the ranges of the centres' x, y and z coordinates, mm.
    pub xyz_range_mm: Real,
    /// The largest over articulations of a fitted centre's RMS coordinate standard
    /// uncertainty, mm (from the residuals' scatter; 0 without redundancy).
    pub std_centre_mm: Real,
    /// Per articulation, the RMS coordinate standard deviation of the fitted centre per unit
    /// of point noise (mm per mm), from the points' geometry alone.
    pub centre_noise_gain: Vec<Real>,
}

/// L_Dia.
#[derive(Debug, Clone, PartialEq)]
pub struct LDiaResult {
    /// Per position.
    pub positions: Vec<LDiaPosition>,
    /// The largest over positions, mm.
    pub l_dia_mm: Real,
}

/// Evaluate the `l_dia` rows.
///
/// # Errors
/// [`StandardsError::BadData`] (fewer than 2 articulations at a position, a nest),
/// [`StandardsError::Fit`] (an articulation with fewer than 4 points or degenerate points).
pub fn evaluate(
    machine: &Machine,
    artefacts: &Artefacts,
    rows: &[TestRow],
) -> Result<LDiaResult, StandardsError> {
    let chain = Chain::new(machine);
    let mut positions = Vec::new();
    for (position, centres) in by_position(&chain, rows, TestKind::LDia)? {
        let what = format!("l_dia position {position}");
        let (target, _, d_centres) = one_sphere(artefacts, machine, &centres, &what)?;
        let mut arts: BTreeMap<u32, Vec<[Real; 3]>> = BTreeMap::new();
        for c in &centres {
            arts.entry(c.articulation).or_default().push(c.p);
        }
        if arts.len() < 2 {
            return Err(StandardsError::BadData(format!(
                "{what}: L_Dia needs at least 2 articulations (the standard: 5), the rows \
                 have {}",
                arts.len()
            )));
        }
        let mut fitted = Vec::with_capacity(arts.len());
        let mut std_centre_mm: Real = 0.0;
        let mut centre_noise_gain = Vec::with_capacity(arts.len());
        for (k, pts) in &arts {
            let f = crate::fit::sphere_fixed_diameter(pts, d_centres).map_err(|source| {
                StandardsError::Fit {
                    what: format!("{what}, articulation {k}"),
                    source,
                }
            })?;
            if let Some(s) = f.std_centre_mm {
                std_centre_mm =
                    std_centre_mm.max((s.iter().map(|v| v * v).sum::<Real>() / 3.0).sqrt());
            }
            centre_noise_gain.push(
                super::uncertainty::sphere_gains(pts, f.centre_mm, false)
                    .map_or(0.0, |(c, _)| (c.trace().max(0.0) / 3.0).sqrt()),
            );
            fitted.push(f.centre_mm);
        }
        let mut l = 0.0;
        for (i, a) in fitted.iter().enumerate() {
            for b in &fitted[i + 1..] {
                l = Real::max(l, (Vector3::from(*a) - Vector3::from(*b)).norm());
            }
        }
        let xyz = (0..3)
            .map(|k| {
                let (lo, hi) = fitted
                    .iter()
                    .fold((Real::INFINITY, Real::NEG_INFINITY), |s, c| {
                        (s.0.min(c[k]), s.1.max(c[k]))
                    });
                hi - lo
            })
            .fold(0.0, Real::max);
        positions.push(LDiaPosition {
            position,
            target,
            articulations: fitted.len(),
            centres_mm: fitted,
            l_dia_mm: l,
            xyz_range_mm: xyz,
            std_centre_mm,
            centre_noise_gain,
        });
    }
    let l_dia_mm = positions.iter().map(|p| p.l_dia_mm).fold(0.0, Real::max);
    Ok(LDiaResult {
        positions,
        l_dia_mm,
    })
}
