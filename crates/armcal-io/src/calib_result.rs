//! Calibration results as JSON (`armcal calibrate --output result.json`).
//!
//! Keys other tools rely on (keep them): `method`, `delta_alpha_rad` (6 numbers, da1..da6),
//! `delta_alpha_std_rad` (6 numbers, or `null` where the method gives no uncertainty: the
//! paper's method), `residual_rms_mm`, and `corrected_machine` (the machine file's content as
//! TOML text; `armcal calibrate --write-machine` writes it as a file).

use crate::error::{escape, write_atomic, FormatError, Location};
use crate::output::ensure_finite;
use armcal::conventions::limits::MAX_DALPHA_RAD;
use armcal::machine::Machine;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The methods a result may name.
pub const METHODS: [&str; 2] = ["paper", "model"];

/// The pose of the arm's base in the instrument's frame, as estimated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseJson {
    /// mm.
    pub translation_mm: [f64; 3],
    /// `[rx, ry, rz]`, deg, `R = RotZ(rz) RotY(ry) RotX(rx)`.
    pub rotation_deg: [f64; 3],
}

/// A calibration result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationResult {
    /// `paper` or `model`.
    pub method: String,
    /// Name of the nominal machine.
    pub machine: String,
    /// The six errors, rad.
    pub delta_alpha_rad: [f64; 6],
    /// Their standard uncertainties, rad (`null` for the paper's method).
    pub delta_alpha_std_rad: [Option<f64>; 6],
    /// The six errors, deg (for people).
    pub delta_alpha_deg: [f64; 6],
    /// The six errors, arcsec (for people).
    pub delta_alpha_arcsec: [f64; 6],
    /// RMS per coordinate of measured minus predicted points with these errors and the
    /// best-fitting instrument pose, mm.
    pub residual_rms_mm: f64,
    /// Points used.
    pub n_points: usize,
    /// Condition number of the column-scaled Jacobian (model method only).
    pub condition_number: Option<f64>,
    /// Correlations of the six errors (model method only).
    pub delta_alpha_correlation: Option<[[f64; 6]; 6]>,
    /// The instrument pose found (model method) or used for the residual (paper method).
    pub base_in_instrument: PoseJson,
    /// Warnings for the person.
    pub warnings: Vec<String>,
    /// Weighted model method: whitened sum of squares per degree of freedom.
    #[serde(default)]
    pub chi2_per_dof: Option<f64>,
    /// The corrected machine file (TOML text).
    pub corrected_machine: String,
}

/// A result as pretty JSON for `path` (used only in messages), once every number in it is
/// checked to be finite (JSON would write NaN and infinities as `null`).
///
/// # Errors
/// [`FormatError::NotFinite`] naming the first value that is not finite.
pub fn result_to_json(path: &Path, r: &CalibrationResult) -> Result<Vec<u8>, FormatError> {
    let check = |what: &str, v: &[f64]| ensure_finite(path, what, v.iter().copied());
    check("delta_alpha_rad", &r.delta_alpha_rad)?;
    check(
        "delta_alpha_std_rad",
        &r.delta_alpha_std_rad
            .iter()
            .flatten()
            .copied()
            .collect::<Vec<_>>(),
    )?;
    check("delta_alpha_deg", &r.delta_alpha_deg)?;
    check("delta_alpha_arcsec", &r.delta_alpha_arcsec)?;
    check("residual_rms_mm", &[r.residual_rms_mm])?;
    check("condition_number", r.condition_number.as_slice())?;
    if let Some(c) = &r.delta_alpha_correlation {
        check("delta_alpha_correlation", c.as_flattened())?;
    }
    check(
        "base_in_instrument.translation_mm",
        &r.base_in_instrument.translation_mm,
    )?;
    check(
        "base_in_instrument.rotation_deg",
        &r.base_in_instrument.rotation_deg,
    )?;
    check("chi2_per_dof", r.chi2_per_dof.as_slice())?;
    let text = serde_json::to_string_pretty(r).map_err(|e| {
        FormatError::invalid(Location::file(path), format!("cannot serialise: {e}"))
    })?;
    Ok(format!("{text}\n").into_bytes())
}

/// Write a result as pretty JSON, atomically ([`result_to_json`], [`crate::output`]).
pub fn write_result(path: &Path, r: &CalibrationResult) -> Result<(), FormatError> {
    write_atomic(path, &result_to_json(path, r)?)
}

impl CalibrationResult {
    /// Check that this result (read from `path`) may be applied to machine `m`: a method
    /// armcal knows, errors within the plausibility limit, and the same machine name unless
    /// `any_machine`.
    ///
    /// # Errors
    /// [`FormatError::Invalid`] naming the file and the key.
    pub fn check_use(
        &self,
        path: &Path,
        m: &Machine,
        any_machine: bool,
    ) -> Result<(), FormatError> {
        let at = |key: &str| crate::error::json_key_location(path, key);
        if !METHODS.contains(&self.method.as_str()) {
            return Err(FormatError::invalid(
                at("method"),
                format!(
                    "unknown method `{}` (expected paper or model): not a result of armcal \
                     calibrate",
                    crate::error::echo(&self.method)
                ),
            ));
        }
        for (k, d) in self.delta_alpha_rad.iter().enumerate() {
            if d.is_nan() || d.abs() > MAX_DALPHA_RAD {
                return Err(FormatError::invalid(
                    at("delta_alpha_rad"),
                    format!(
                        "da{} = {d:?} rad is beyond the plausible {MAX_DALPHA_RAD:.6} rad \
                         (5 deg)",
                        k + 1
                    ),
                ));
            }
        }
        if !any_machine && self.machine != m.name() {
            return Err(FormatError::invalid(
                at("machine"),
                format!(
                    "the calibration was made for machine `{}`, not `{}` (the --machine file): \
                     give the machine it was made for, or --force to apply it anyway",
                    escape(&self.machine),
                    escape(m.name())
                ),
            ));
        }
        Ok(())
    }
}

/// Read a result file (a UTF-8 byte-order mark at the start is accepted).
pub fn read_result(path: &Path) -> Result<CalibrationResult, FormatError> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
    parse_result(path, &text)
}

/// [`read_result`] on text; `path` is used only in messages.
///
/// # Errors
/// [`FormatError::Invalid`] naming the line and column where the JSON is not such a result.
pub fn parse_result(path: &Path, text: &str) -> Result<CalibrationResult, FormatError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    serde_json::from_str(text).map_err(|e| {
        FormatError::invalid(
            Location::file(path)
                .at_line(e.line())
                .at_column(e.column().to_string()),
            format!("not a calibration result: {e}"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let r = CalibrationResult {
            method: "model".into(),
            machine: "m".into(),
            delta_alpha_rad: [1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 1.0 / 3.0],
            delta_alpha_std_rad: [Some(1e-6), None, Some(1e-6), None, Some(1e-6), None],
            delta_alpha_deg: [0.0; 6],
            delta_alpha_arcsec: [0.0; 6],
            residual_rms_mm: 0.004,
            n_points: 120,
            condition_number: Some(123.0),
            delta_alpha_correlation: None,
            base_in_instrument: PoseJson {
                translation_mm: [1.0, 2.0, 3.0],
                rotation_deg: [0.0, 0.0, 90.0],
            },
            warnings: vec![],
            chi2_per_dof: Some(1.02),
            corrected_machine: "name = \"m\"\n".into(),
        };
        let dir = std::env::temp_dir().join(format!("armcal-res-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("r.json");
        write_result(&p, &r).unwrap();
        assert_eq!(read_result(&p).unwrap(), r);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        for key in [
            "method",
            "delta_alpha_rad",
            "delta_alpha_std_rad",
            "residual_rms_mm",
        ] {
            assert!(v.get(key).is_some(), "{key}");
        }
        std::fs::write(&p, "{\"method\": 3}").unwrap();
        let e = read_result(&p).unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
        // a byte-order mark is accepted
        let mut bom = "\u{feff}".as_bytes().to_vec();
        bom.extend(result_to_json(&p, &r).unwrap());
        std::fs::write(&p, bom).unwrap();
        assert_eq!(read_result(&p).unwrap(), r);
        // nothing non-finite is written
        let mut bad = r.clone();
        bad.residual_rms_mm = f64::NAN;
        let e = write_result(&p, &bad).unwrap_err().to_string();
        assert!(
            e.contains("residual_rms_mm") && e.contains("not a finite number"),
            "{e}"
        );
        assert_eq!(read_result(&p).unwrap(), r, "the file is left as it was");
        std::fs::remove_dir_all(&dir).ok();
    }
}
