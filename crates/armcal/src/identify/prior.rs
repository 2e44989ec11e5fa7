//! The prior of the identification: what is known of every machine parameter before any data.
//!
//! A machine file gives each parameter's nominal value: a maker's drawing, a URDF. The built
//! arm departs from it by the tolerances of machining and assembly. The identification is the
//! posterior mode of the parameters (regularised least squares):
//!
//! ```text
//! minimise   sum_rows |W_i r_i(x)|^2  +  sum_params ((x_p - nominal_p) / tol_p)^2
//! ```
//!
//! so a parameter the data barely see moves as far as the data support and no further, instead
//! of being frozen at nominal (and the others bending to make up for it), and one the data
//! see well is not measurably changed by its prior (its data weight is many times the prior's).
//! The artefacts' unknowns (nest and sphere centres, the instrument pose) have no prior: they
//! are wherever the user put them.
//!
//! The default tolerances, one standard deviation each ([`PriorOptions::default`]):
//!
//! | kind | default | why |
//! |---|---|---|
//! | link lengths `d`, `b`, `a` | 1 mm | machined and assembled links of arm CMMs and robots are within a few tenths of a mm of the drawing; a robot's URDF is its maker's drawing, and its joints' bearings and the link castings add up to about 1 mm |
//! | zero offsets `theta_offset` | 0.5 deg | the encoders' zero is set at assembly or by the maker's referencing: robots are off by 0.1-0.5 deg, an arm CMM's zero is calibrated to better |
//! | twists `dalpha` (and `alpha`) | 0.2 deg | perpendicularity and parallelism of machined bores are within about 0.05 deg; play and a robot's printed or cast links make it more |
//! | probe vector `tip` | 2 mm | a probe or a ball on a printed or hand-mounted tool: its mount is the least known part |
//! | base pose | 100 mm, 10 deg | where the arm stands is measured, not made: the prior only keeps the problem well posed |
//!
//! The tolerances scale with [`PriorOptions::scale`] (1 by default) and each can be overridden.
//! Exact gauge freedoms (the rigid motion of the whole arm when nothing fixes a place, the
//! scale when nothing fixes a length) are not left to the prior: they are removed exactly by
//! the identification (`run.rs`) and said in words.

use super::model::Unknown;
use super::solve::NormalEquations;
use crate::conventions::{deg_to_rad, Real};
use crate::kinematics::{LinkParam, Param};
use nalgebra::DVector;

/// What is known of the machine before any data: a tolerance (one standard deviation, mm or
/// deg) per kind of parameter, a common scale, and per-parameter overrides.
#[derive(Debug, Clone, PartialEq)]
pub struct PriorOptions {
    /// Link lengths `d`, `b`, `a`, mm.
    pub link_length_mm: Real,
    /// Zero offsets, deg.
    pub zero_offset_deg: Real,
    /// Twists (`dalpha`, `alpha`), deg.
    pub twist_deg: Real,
    /// Probe vector components, mm.
    pub tip_mm: Real,
    /// Base translations, mm.
    pub base_mm: Real,
    /// Base rotations, deg.
    pub base_deg: Real,
    /// Every tolerance is multiplied by this (1: the defaults as stated).
    pub scale: Real,
    /// Estimate the scale from the data (evidence maximisation), starting from `scale`.
    pub estimate_scale: bool,
    /// Tolerances of single parameters (mm for lengths, deg for angles), before `scale`.
    pub overrides: Vec<(Param, Real)>,
}

impl Default for PriorOptions {
    fn default() -> Self {
        PriorOptions {
            link_length_mm: 1.0,
            zero_offset_deg: 0.5,
            twist_deg: 0.2,
            tip_mm: 2.0,
            base_mm: 100.0,
            base_deg: 10.0,
            scale: 1.0,
            estimate_scale: true,
            overrides: Vec::new(),
        }
    }
}

impl PriorOptions {
    /// Check that every tolerance is a positive finite number.
    pub fn validate(&self) -> Result<(), String> {
        let named = [
            ("link length", self.link_length_mm),
            ("zero offset", self.zero_offset_deg),
            ("twist", self.twist_deg),
            ("probe", self.tip_mm),
            ("base translation", self.base_mm),
            ("base rotation", self.base_deg),
            ("scale", self.scale),
        ];
        for (what, v) in named {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "the prior's {what} tolerance must be a positive number, got {v}"
                ));
            }
        }
        for (p, v) in &self.overrides {
            if !(v.is_finite() && *v > 0.0) {
                return Err(format!(
                    "the prior tolerance of {} must be a positive number, got {v}",
                    p.name()
                ));
            }
        }
        Ok(())
    }

    /// The tolerance of one machine parameter, mm or rad (one standard deviation).
    pub fn tolerance(&self, p: Param) -> Real {
        let as_unit = |v: Real| if p.is_angle() { deg_to_rad(v) } else { v };
        if let Some((_, v)) = self.overrides.iter().rev().find(|(q, _)| *q == p) {
            return as_unit(*v) * self.scale;
        }
        let v = match p {
            Param::Link(_, LinkParam::D | LinkParam::B | LinkParam::A) => self.link_length_mm,
            Param::Link(_, LinkParam::ThetaOffset) => self.zero_offset_deg,
            Param::Link(_, LinkParam::Alpha | LinkParam::DAlpha) => self.twist_deg,
            Param::Tip(_) => self.tip_mm,
            Param::BaseTranslation(_) => self.base_mm,
            Param::BaseRotation(_) => self.base_deg,
        };
        as_unit(v) * self.scale
    }
}

/// The prior of a problem's free unknowns: for each, its nominal value and the inverse of its
/// tolerance (0 for an unknown without a prior: the artefacts' and the instrument's).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Prior {
    pub mean: Vec<Real>,
    pub inv_tol: Vec<Real>,
}

impl Prior {
    /// The prior of `free`, centred on the values of `nominal` (one per unknown).
    pub fn new(free: &[Unknown], nominal: impl Fn(Unknown) -> Real, opts: &PriorOptions) -> Self {
        let mut mean = Vec::with_capacity(free.len());
        let mut inv_tol = Vec::with_capacity(free.len());
        for u in free {
            mean.push(nominal(*u));
            inv_tol.push(match u {
                Unknown::Machine(p) => 1.0 / opts.tolerance(*p),
                _ => 0.0,
            });
        }
        Prior { mean, inv_tol }
    }

    /// The prior's own residuals `(x_p - nominal_p) / tol_p` of the unknowns with a prior.
    pub fn residuals(&self, x: &DVector<Real>) -> impl Iterator<Item = Real> + '_ {
        let x: Vec<Real> = x.iter().copied().collect();
        self.inv_tol
            .iter()
            .zip(&self.mean)
            .zip(x)
            .filter(|((w, _), _)| **w > 0.0)
            .map(|((w, m), v)| (v - m) * w)
    }

    /// The data's residuals with the prior's appended.
    pub fn extend(&self, r: DVector<Real>, x: &DVector<Real>) -> DVector<Real> {
        let extra: Vec<Real> = self.residuals(x).collect();
        if extra.is_empty() {
            return r;
        }
        let m = r.len();
        let mut out = DVector::zeros(m + extra.len());
        out.rows_mut(0, m).copy_from(&r);
        for (k, v) in extra.into_iter().enumerate() {
            out[m + k] = v;
        }
        out
    }

    /// The data's normal equations with the prior's added: `A + P`, `g + P (x - nominal)`,
    /// and the column norms of the stacked Jacobian.
    pub fn add_to(&self, mut ne: NormalEquations, x: &DVector<Real>) -> NormalEquations {
        for (k, w) in self.inv_tol.iter().enumerate() {
            if *w > 0.0 {
                let p = w * w;
                ne.a[(k, k)] += p;
                ne.g[k] += p * (x[k] - self.mean[k]);
                ne.col_norms[k] = (ne.col_norms[k].powi(2) + p).sqrt();
            }
        }
        ne
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// The prior's rows stacked under a dense Jacobian give the same normal equations as
    /// `add_to` (to round-off): the prior is a block of pseudo-observations.
    #[test]
    fn prior_is_a_block_of_pseudo_observations() {
        let j = DMatrix::from_fn(7, 3, |i, k| ((i * 3 + k) as Real * 0.37).sin());
        let r = DVector::from_fn(7, |i, _| (i as Real * 0.9).cos());
        let x = DVector::from_vec(vec![1.0, 2.0, -0.5]);
        let prior = Prior {
            mean: vec![0.5, 0.0, 0.0],
            inv_tol: vec![2.0, 0.0, 0.25],
        };
        let ne = prior.add_to(NormalEquations::from_dense(&j, &r), &x);
        // the stacked system: rows of the prior are unit rows scaled by 1/tol
        let mut js = DMatrix::zeros(9, 3);
        js.rows_mut(0, 7).copy_from(&j);
        js[(7, 0)] = 2.0;
        js[(8, 2)] = 0.25;
        let rs = prior.extend(r.clone(), &x);
        assert_eq!(rs.len(), 9);
        assert!((rs[7] - 1.0).abs() < 1e-15 && (rs[8] + 0.125).abs() < 1e-15);
        let dense = NormalEquations::from_dense(&js, &rs);
        assert!((&dense.a - &ne.a).amax() < 1e-12);
        assert!((&dense.g - &ne.g).amax() < 1e-12);
        for k in 0..3 {
            assert!((dense.col_norms[k] - ne.col_norms[k]).abs() < 1e-12);
        }
    }

    /// Defaults by kind, the scale, an override (in degrees for an angle), and the refusal
    /// of a non-positive tolerance.
    #[test]
    fn tolerances_by_kind_scale_and_override() {
        let mut o = PriorOptions::default();
        assert_eq!(o.tolerance(Param::Link(2, LinkParam::B)), 1.0);
        assert!(
            (o.tolerance(Param::Link(0, LinkParam::ThetaOffset)) - deg_to_rad(0.5)).abs() < 1e-18
        );
        assert_eq!(o.tolerance(Param::Tip(1)), 2.0);
        o.scale = 2.0;
        o.overrides.push((Param::Link(3, LinkParam::DAlpha), 0.05));
        assert_eq!(o.tolerance(Param::Link(2, LinkParam::A)), 2.0);
        assert!((o.tolerance(Param::Link(3, LinkParam::DAlpha)) - deg_to_rad(0.1)).abs() < 1e-18);
        assert!(o.validate().is_ok());
        o.twist_deg = 0.0;
        assert!(o.validate().unwrap_err().contains("twist"));
    }
}
