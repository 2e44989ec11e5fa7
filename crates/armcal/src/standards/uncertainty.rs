//! Each figure's standard uncertainty and the ISO 14253-1 decision against a limit.
//!
//! A figure's standard uncertainty `u` combines the test's own scatter, estimated from the log
//! where the log holds the redundancy to do it, with the artefacts' calibration uncertainties
//! (a sphere's `diameter_std_mm`, a length's `std_mm`). Every formula is **our reading**
//! (`docs/standards.md` lists them); the standards' own uncertainty budgets (ISO/TS 23165 for
//! CMMs) are not public.
//!
//! The decision is ISO 14253-1's default rule with the expanded uncertainty `U = k u`,
//! `k = `[`COVERAGE_K`]: conformance is proven when `|figure| + U <= limit` (pass),
//! non-conformance when `|figure| - U > limit` (fail); in between neither is proven (not
//! decidable).

use super::Figures;
use crate::conventions::Real;
use crate::identify::Artefacts;

/// What the pooled repeatability needs of a length measurement.
trait LengthMeasurementLike {
    fn position(&self) -> u32;
    fn length(&self) -> usize;
    fn measured_mm(&self) -> Real;
}

impl LengthMeasurementLike for super::LengthMeasurement {
    fn position(&self) -> u32 {
        self.position
    }
    fn length(&self) -> usize {
        self.length
    }
    fn measured_mm(&self) -> Real {
        self.measured_mm
    }
}
use std::collections::BTreeMap;

/// The coverage factor of the expanded uncertainty (about 95 % for a normal distribution).
pub const COVERAGE_K: Real = 2.0;

/// Standard deviation of the range of 25 normal deviates, in units of their standard
/// deviation (`d3(25)` of the control-chart tables): the scatter of a form error (a range of
/// residuals) from the probing noise alone.
pub const RANGE_SD_PER_SIGMA: Real = 0.708;

/// The name of the rule, as reports print it.
pub const DECISION_RULE: &str =
    "ISO 14253-1 default rule: pass when |figure| + U <= limit, fail when |figure| - U > limit, \
     otherwise not decidable; U = 2 u (k = 2)";

/// The outcome of a figure against its limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Conformance proven: `|figure| + U <= limit`.
    Pass,
    /// Non-conformance proven: `|figure| - U > limit`.
    Fail,
    /// Neither: the limit lies within the figure's uncertainty.
    NotDecidable,
}

impl Decision {
    /// `pass`, `fail`, `not decidable` (the JSON's and the reports' word).
    pub fn word(self) -> &'static str {
        match self {
            Decision::Pass => "pass",
            Decision::Fail => "fail",
            Decision::NotDecidable => "not decidable",
        }
    }

    /// The decision of a word [`Decision::word`] gives.
    pub fn from_word(s: &str) -> Option<Decision> {
        [Decision::Pass, Decision::Fail, Decision::NotDecidable]
            .into_iter()
            .find(|d| d.word() == s)
    }
}

/// The decision for `|value| ` against `limit` with standard uncertainty `u` (all mm).
/// A non-finite input decides nothing.
pub fn decide(value_mm: Real, u_mm: Real, limit_mm: Real) -> Decision {
    if !(value_mm.is_finite() && u_mm.is_finite() && limit_mm.is_finite()) {
        return Decision::NotDecidable;
    }
    let big_u = COVERAGE_K * u_mm.abs();
    if value_mm.abs() + big_u <= limit_mm {
        Decision::Pass
    } else if value_mm.abs() - big_u > limit_mm {
        Decision::Fail
    } else {
        Decision::NotDecidable
    }
}

/// A figure's standard uncertainty and what it is made of.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureUncertainty {
    /// Standard uncertainty, mm.
    pub u_mm: Real,
    /// What went into it, in words (for the report).
    pub basis: String,
}

fn rss(parts: &[Real]) -> Real {
    parts.iter().map(|v| v * v).sum::<Real>().sqrt()
}

/// Relative standard deviation of a standard deviation estimated from `n` values (normal
/// values: `1 / sqrt(2 (n - 1))`).
fn rel_sd_of_sd(n: usize) -> Real {
    1.0 / (2.0 * (n.max(2) - 1) as Real).sqrt()
}

/// Pooled repeatability of length measurements repeated at a position, mm, and its degrees of
/// freedom (`None` without a repeat).
fn pooled_repeat<M: LengthMeasurementLike>(ms: &[M]) -> Option<(Real, usize)> {
    let mut groups: BTreeMap<(u32, usize), Vec<Real>> = BTreeMap::new();
    for m in ms {
        groups
            .entry((m.position(), m.length()))
            .or_default()
            .push(m.measured_mm());
    }
    let (mut ss, mut dof) = (0.0, 0usize);
    for g in groups.values().filter(|g| g.len() > 1) {
        let mean = g.iter().sum::<Real>() / g.len() as Real;
        ss += g.iter().map(|v| (v - mean) * (v - mean)).sum::<Real>();
        dof += g.len() - 1;
    }
    (dof > 0).then(|| ((ss / dof as Real).sqrt(), dof))
}

/// Every headline figure's standard uncertainty, by figure name. `sphere_diameter_std_mm[t]`
/// is the calibration uncertainty of target `t`'s diameter (`None`: not given, taken as 0 and
/// said in the basis).
pub fn uncertainties(
    f: &Figures,
    a: &Artefacts,
    sphere_diameter_std_mm: &[Option<Real>],
) -> BTreeMap<&'static str, FigureUncertainty> {
    let mut out = BTreeMap::new();
    let cal = |t: usize| sphere_diameter_std_mm.get(t).copied().flatten();
    let cal_words = |t: usize| match cal(t) {
        Some(u) => format!("the sphere's calibration {:.2} um", u * 1e3),
        None => "the sphere's calibration not given (taken as 0)".to_string(),
    };
    if let Some(r) = &f.p_size {
        if let Some(p) = r.positions.iter().find(|p| p.size_error_mm == r.p_size_mm) {
            out.insert(
                "p_size_mm",
                FigureUncertainty {
                    u_mm: rss(&[p.std_diameter_mm, cal(p.target).unwrap_or(0.0)]),
                    basis: format!(
                        "fitted diameter {:.2} um (from the residuals), {}",
                        p.std_diameter_mm * 1e3,
                        cal_words(p.target)
                    ),
                },
            );
        }
        if let Some(p) = r.positions.iter().find(|p| p.form_mm == r.p_form_mm) {
            out.insert(
                "p_form_mm",
                FigureUncertainty {
                    u_mm: RANGE_SD_PER_SIGMA * p.rms_mm,
                    basis: format!(
                        "scatter of a range of {} residuals, {RANGE_SD_PER_SIGMA} x their RMS \
                         {:.2} um; the sphere's form not given (taken as 0)",
                        p.points,
                        p.rms_mm * 1e3
                    ),
                },
            );
        }
    }
    if let Some(r) = &f.l_dia {
        let s = r
            .positions
            .iter()
            .map(|p| p.std_centre_mm)
            .fold(0.0, Real::max);
        out.insert(
            "l_dia_mm",
            FigureUncertainty {
                u_mm: std::f64::consts::SQRT_2 * s,
                basis: format!(
                    "sqrt 2 x the largest fitted centre's uncertainty {:.2} um (from the \
                     residuals)",
                    s * 1e3
                ),
            },
        );
    }
    let length_u = |ms: &[super::LengthMeasurement], worst: Option<&super::LengthMeasurement>| {
        let rep = pooled_repeat(ms);
        let std_l = worst
            .and_then(|m| a.lengths.get(m.length))
            .map_or(0.0, |l| l.std_mm);
        let words = match rep {
            Some((s, dof)) => format!(
                "repeatability {:.2} um (pooled over the repeats, {dof} degrees of freedom)",
                s * 1e3
            ),
            None => "repeatability not estimable (no repeated position; taken as 0)".into(),
        };
        (rep.map_or(0.0, |r| r.0), std_l, words)
    };
    if let Some(r) = &f.e_uni {
        let worst = r.measurements.iter().find(|m| m.error_mm == r.e_uni_mm);
        let (s, std_l, words) = length_u(&r.measurements, worst);
        out.insert(
            "e_uni_mm",
            FigureUncertainty {
                u_mm: rss(&[s, std_l]),
                basis: format!("{words}, the length's calibration {:.2} um", std_l * 1e3),
            },
        );
    }
    if let Some(r) = &f.spat {
        let n = r.positions.iter().map(|p| p.points).min().unwrap_or(2);
        let rel = rel_sd_of_sd(n);
        for (k, v) in [
            ("spat_max_mm", r.max_mm),
            ("spat_2sigma_mm", r.two_sigma_mm),
            ("spat_per_coordinate_mm", r.per_coordinate_mm),
            (
                "spat_2sigma_per_coordinate_mm",
                r.two_sigma_per_coordinate_mm,
            ),
        ] {
            out.insert(
                k,
                FigureUncertainty {
                    u_mm: rel * v,
                    basis: format!(
                        "sampling scatter of a spread estimated from {n} seatings, 1 / sqrt(2 \
                         (n - 1)) = {:.0} % of the figure",
                        rel * 100.0
                    ),
                },
            );
        }
    }
    if let Some(r) = &f.effective_diameter {
        if let Some(p) = r
            .positions
            .iter()
            .find(|p| p.deviation_mm == r.deviation_mm)
        {
            out.insert(
                "effective_diameter_mm",
                FigureUncertainty {
                    u_mm: rss(&[p.std_diameter_mm, cal(p.target).unwrap_or(0.0)]),
                    basis: format!(
                        "fitted diameter {:.2} um (from the residuals), {}",
                        p.std_diameter_mm * 1e3,
                        cal_words(p.target)
                    ),
                },
            );
        }
    }
    if let Some(r) = &f.volumetric {
        let worst = r.measurements.iter().find(|m| m.error_mm.abs() == r.max_mm);
        let (s, std_l, words) = length_u(&r.measurements, worst);
        out.insert(
            "volumetric_max_mm",
            FigureUncertainty {
                u_mm: rss(&[s, std_l]),
                basis: format!("{words}, the length's calibration {:.2} um", std_l * 1e3),
            },
        );
        let n = r.measurements.len();
        let rel = rel_sd_of_sd(n);
        out.insert(
            "volumetric_2sigma_mm",
            FigureUncertainty {
                u_mm: rss(&[rel * r.two_sigma_mm, 2.0 * std_l]),
                basis: format!(
                    "sampling scatter from {n} measurements ({:.0} %), 2 x the length's \
                     calibration {:.2} um",
                    rel * 100.0,
                    std_l * 1e3
                ),
            },
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_decision_rule_in_closed_form() {
        // limit 20 um, u 2 um: U = 4 um
        assert_eq!(decide(0.015, 0.002, 0.020), Decision::Pass);
        assert_eq!(decide(-0.016, 0.002, 0.020), Decision::Pass);
        assert_eq!(decide(0.017, 0.002, 0.020), Decision::NotDecidable);
        assert_eq!(decide(0.024, 0.002, 0.020), Decision::NotDecidable);
        assert_eq!(decide(-0.025, 0.002, 0.020), Decision::Fail);
        // without uncertainty the rule is |figure| <= limit
        assert_eq!(decide(0.020, 0.0, 0.020), Decision::Pass);
        assert_eq!(decide(0.0201, 0.0, 0.020), Decision::Fail);
        assert_eq!(decide(Real::NAN, 0.0, 0.020), Decision::NotDecidable);
        for d in [Decision::Pass, Decision::Fail, Decision::NotDecidable] {
            assert_eq!(Decision::from_word(d.word()), Some(d));
        }
    }

    #[test]
    fn pooled_repeatability_in_closed_form() {
        struct M(u32, usize, Real);
        impl LengthMeasurementLike for M {
            fn position(&self) -> u32 {
                self.0
            }
            fn length(&self) -> usize {
                self.1
            }
            fn measured_mm(&self) -> Real {
                self.2
            }
        }
        // two positions of 3 repeats: deviations (-1, 0, 1) and (-2, 0, 2) um; ss = 2 + 8,
        // dof 4
        let ms = [
            M(1, 0, 1.000),
            M(1, 0, 1.001),
            M(1, 0, 1.002),
            M(2, 0, 0.998),
            M(2, 0, 1.000),
            M(2, 0, 1.002),
        ];
        let (s, dof) = pooled_repeat(&ms).expect("repeats");
        assert_eq!(dof, 4);
        assert!((s - (10e-6 / 4.0 as Real).sqrt()).abs() < 1e-12, "{s}");
        assert!(pooled_repeat(&ms[..1]).is_none());
    }
}
