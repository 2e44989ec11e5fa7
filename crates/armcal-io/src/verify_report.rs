//! The standard-sphere verification (`armcal verify`) as JSON, and the one check its figures
//! get before they are shown: one place for the CLI and the Python package, so that the
//! keys, the figures and the message cannot drift apart.

use crate::error::escape_path;
use armcal::calib::verify::{SphereResult, VerifyReport};
use armcal::conventions::Real;
use serde_json::{json, Value};
use std::path::Path;

/// The probe-ball centres lie on a sphere not larger than the probe ball itself: no artefact
/// probed from outside with this ball gives such points (a failed computation, the CLI's exit
/// code 1: the data or the machine file's ball are not what they claim).
#[derive(Debug, thiserror::Error)]
#[error(
    "{log}: with the {model} model the probe-ball centres lie on a sphere of \
     {centres_diameter_mm:.4} mm, not larger than the probe ball ({ball_diameter_mm} mm, from \
     the machine file): the artefact would have a diameter of {diameter_mm:.4} mm; is the \
     machine file's [probe] ball_diameter_mm the ball that probed this sphere?"
)]
pub struct NotLargerThanBall {
    /// The log, as shown.
    pub log: String,
    /// `nominal` or `corrected`.
    pub model: &'static str,
    /// The fitted sphere of the ball centres, mm.
    pub centres_diameter_mm: Real,
    /// The probe ball, mm.
    pub ball_diameter_mm: Real,
    /// The artefact's diameter that gives, mm.
    pub diameter_mm: Real,
}

/// Check that every model's artefact diameter is positive (see [`NotLargerThanBall`]).
///
/// # Errors
/// [`NotLargerThanBall`] for the first model (nominal, then corrected) whose is not.
pub fn check_verify_report(rep: &VerifyReport, log: &Path) -> Result<(), NotLargerThanBall> {
    let models = std::iter::once(("nominal", &rep.nominal))
        .chain(rep.corrected.as_ref().map(|c| ("corrected", c)));
    for (model, r) in models {
        if r.diameter_mm.is_nan() || r.diameter_mm <= 0.0 {
            return Err(NotLargerThanBall {
                log: escape_path(log),
                model,
                centres_diameter_mm: r.centres_diameter_mm,
                ball_diameter_mm: rep.ball_diameter_mm,
                diameter_mm: r.diameter_mm,
            });
        }
    }
    Ok(())
}

/// Every number [`verify_to_json`] holds, for a finiteness check before it is shown.
pub fn verify_values(rep: &VerifyReport) -> Vec<Real> {
    let mut values = Vec::new();
    for r in std::iter::once(&rep.nominal).chain(rep.corrected.as_ref()) {
        values.extend([
            r.diameter_mm,
            r.centres_diameter_mm,
            r.error_mm,
            r.relative_error_pct,
        ]);
        values.extend(r.centre_mm);
        values.extend(r.form_mm.into_iter().chain(r.std_diameter_mm));
    }
    values
}

fn sphere_json(r: &SphereResult) -> Value {
    json!({
        "diameter_mm": r.diameter_mm,
        "centres_diameter_mm": r.centres_diameter_mm,
        "error_mm": r.error_mm,
        "relative_error_pct": r.relative_error_pct,
        "centre_mm": r.centre_mm,
        "form_mm": r.form_mm,
        "std_diameter_mm": r.std_diameter_mm,
    })
}

/// The verification as `armcal verify --json` prints it: nominal_diameter_mm,
/// ball_diameter_mm, n_points, and per model (`nominal`, `corrected` or null) diameter_mm,
/// centres_diameter_mm, error_mm, relative_error_pct, centre_mm, form_mm, std_diameter_mm.
pub fn verify_to_json(rep: &VerifyReport) -> Value {
    json!({
        "nominal_diameter_mm": rep.nominal_diameter_mm,
        "ball_diameter_mm": rep.ball_diameter_mm,
        "n_points": rep.n_points,
        "nominal": sphere_json(&rep.nominal),
        "corrected": rep.corrected.as_ref().map(sphere_json),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(diameter_mm: Real) -> SphereResult {
        SphereResult {
            centres_diameter_mm: diameter_mm + 6.0,
            diameter_mm,
            error_mm: diameter_mm - 15.0,
            relative_error_pct: (diameter_mm - 15.0).abs() / 15.0 * 100.0,
            centre_mm: [1.0, 2.0, 3.0],
            form_mm: None,
            std_diameter_mm: Some(0.001),
        }
    }

    fn report(nominal: Real, corrected: Option<Real>) -> VerifyReport {
        VerifyReport {
            nominal_diameter_mm: 15.0,
            ball_diameter_mm: 6.0,
            n_points: 4,
            nominal: sphere(nominal),
            corrected: corrected.map(sphere),
        }
    }

    #[test]
    fn json_keys_and_the_ball_check() {
        let v = verify_to_json(&report(15.01, Some(14.99)));
        assert_eq!(v["n_points"], 4);
        assert_eq!(v["nominal"]["diameter_mm"], 15.01);
        assert_eq!(v["corrected"]["form_mm"], Value::Null);
        assert_eq!(
            verify_to_json(&report(15.0, None))["corrected"],
            Value::Null
        );
        assert_eq!(verify_values(&report(15.0, Some(15.0))).len(), 2 * 8);
        assert!(check_verify_report(&report(15.0, Some(15.0)), Path::new("l.csv")).is_ok());
        let e = check_verify_report(&report(15.0, Some(-1.0)), Path::new("l.csv"))
            .expect_err("a negative diameter")
            .to_string();
        assert!(
            e.starts_with("l.csv: with the corrected model")
                && e.contains("sphere of 5.0000 mm")
                && e.contains("probe ball (6 mm"),
            "{e}"
        );
        let e = check_verify_report(&report(Real::NAN, None), Path::new("l.csv"));
        assert!(e.is_err_and(|e| e.model == "nominal"));
    }
}
