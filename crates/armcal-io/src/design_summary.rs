//! The design's summary (JSON): what `armcal design` predicted, for `armcal report --design`
//! to show beside a result that came from the designed postures. `armcal design` writes it
//! as `<stem>-design.json` beside the procedure.
//!
//! ```json
//! {
//!   "format": "armcal-design",
//!   "version": 1,
//!   "machine": "ROMER Infinite 2.0 (nominal)",
//!   "artefacts": "examples/artefacts/romer-nests-truth.toml",
//!   "task": "point",
//!   "task_length_mm": null,
//!   "seed": 1,
//!   "postures": 30,
//!   "curve_mm": [0.12, 0.05, ...],
//!   "random_curve_mm": [0.12, 0.07, ...]
//! }
//! ```
//!
//! `curve_mm[k]` is the task's predicted standard uncertainty after the first `k` designed
//! postures (index 0: before any), so it holds `postures + 1` values; `random_curve_mm` the
//! same for random operator-like postures (at least as many). `task` is `point` or
//! `length`, with the length in `task_length_mm`. Reading checks all of it and names the
//! file, line and column of a syntax error: unknown keys, another `format` or `version`,
//! a curve of the wrong length, a value that is not a positive finite number.

use crate::error::{FormatError, Location};
use crate::limits::MAX_LENGTH_MM;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The `format` key's value.
pub const DESIGN_FORMAT: &str = "armcal-design";

/// The `version` key's value.
pub const DESIGN_VERSION: u32 = 1;

/// The most values a curve may hold (the design's most postures, 5,000, and the random
/// comparison's, with room).
pub const MAX_CURVE_VALUES: usize = 100_001;

/// The summary; see the module documentation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSummary {
    /// Always [`DESIGN_FORMAT`].
    pub format: String,
    /// Always [`DESIGN_VERSION`].
    pub version: u32,
    /// The nominal machine's name.
    pub machine: String,
    /// The artefacts file the design read (as given on the command line).
    pub artefacts: String,
    /// `point` or `length`.
    pub task: String,
    /// The task's length, mm (`length` only).
    pub task_length_mm: Option<f64>,
    /// The design's seed.
    pub seed: u64,
    /// Postures designed.
    pub postures: usize,
    /// Predicted standard uncertainty after `k` designed postures, mm.
    pub curve_mm: Vec<f64>,
    /// The same for random operator-like postures, mm.
    pub random_curve_mm: Vec<f64>,
}

impl DesignSummary {
    /// The task in words for a plot's axis, e.g. `point std per axis, mm (RMS over the
    /// volume)`.
    pub fn task_axis(&self) -> String {
        match self.task_length_mm {
            Some(l) if self.task == "length" => format!("{l} mm length std, mm (RMS)"),
            _ => "point std per axis, mm (RMS over the volume)".into(),
        }
    }

    /// What is wrong with the summary, if anything.
    pub fn check(&self) -> Result<(), String> {
        if self.format != DESIGN_FORMAT {
            return Err(format!(
                "`format` is `{}`, not `{DESIGN_FORMAT}`: not a design summary of `armcal \
                 design`",
                crate::error::echo(&self.format)
            ));
        }
        if self.version != DESIGN_VERSION {
            return Err(format!(
                "`version` is {}; this armcal reads version {DESIGN_VERSION}",
                self.version
            ));
        }
        match (self.task.as_str(), self.task_length_mm) {
            ("point", None) => {}
            ("length", Some(l)) if l.is_finite() && l > 0.0 && l <= MAX_LENGTH_MM => {}
            ("length", _) => {
                return Err(format!(
                    "`task` is `length`: `task_length_mm` must be a positive number of mm, at \
                     most {MAX_LENGTH_MM} (as `armcal design --task length:L_MM` takes it)"
                ))
            }
            ("point", Some(_)) => {
                return Err("`task` is `point`: `task_length_mm` must be null".into())
            }
            (t, _) => {
                return Err(format!(
                    "`task` is `{}`: expected `point` or `length`",
                    crate::error::echo(t)
                ))
            }
        }
        if self.postures == 0 || self.curve_mm.len() != self.postures + 1 {
            return Err(format!(
                "`curve_mm` holds {} values for {} postures (one more than the postures \
                 wanted)",
                self.curve_mm.len(),
                self.postures
            ));
        }
        if self.random_curve_mm.len() < self.curve_mm.len()
            || self.random_curve_mm.len() > MAX_CURVE_VALUES
        {
            return Err(format!(
                "`random_curve_mm` holds {} values: {} to {MAX_CURVE_VALUES} wanted",
                self.random_curve_mm.len(),
                self.curve_mm.len()
            ));
        }
        for (key, c) in [
            ("curve_mm", &self.curve_mm),
            ("random_curve_mm", &self.random_curve_mm),
        ] {
            if let Some((k, v)) = c
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && **v > 0.0))
            {
                return Err(format!(
                    "`{key}`[{k}] is {v}: a standard uncertainty is a positive number"
                ));
            }
            if let Some((k, v)) = c.iter().enumerate().find(|(_, v)| **v > MAX_LENGTH_MM) {
                return Err(format!(
                    "`{key}`[{k}] is {v:e} mm, beyond the limit of {MAX_LENGTH_MM} mm: not a \
                     predicted standard uncertainty of an arm"
                ));
            }
        }
        Ok(())
    }

    /// The summary as JSON text (pretty, a newline at the end).
    ///
    /// # Errors
    /// A message if serde cannot write it (it does not for finite values).
    pub fn to_json(&self) -> Result<String, String> {
        serde_json::to_string_pretty(self)
            .map(|s| s + "\n")
            .map_err(|e| e.to_string())
    }
}

/// Parse a design summary's text.
///
/// # Errors
/// [`FormatError::Invalid`] at the line and column of a syntax error or an unknown key, or
/// naming the file for a check that fails (see [`DesignSummary::check`]).
pub fn parse_design_summary(path: &Path, text: &str) -> Result<DesignSummary, FormatError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let s: DesignSummary = serde_json::from_str(text).map_err(|e| {
        FormatError::invalid(
            Location::file(path)
                .at_line(e.line())
                .at_column(e.column().to_string()),
            format!("not a design summary of `armcal design`: {e}"),
        )
    })?;
    s.check()
        .map_err(|why| FormatError::invalid(Location::file(path), why))?;
    Ok(s)
}

/// Read and parse a design summary.
///
/// # Errors
/// See [`parse_design_summary`]; [`FormatError::Io`] if the file cannot be read.
pub fn read_design_summary(path: &Path) -> Result<DesignSummary, FormatError> {
    let text = crate::error::read_text(path)?;
    parse_design_summary(path, &text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> DesignSummary {
        DesignSummary {
            format: DESIGN_FORMAT.into(),
            version: DESIGN_VERSION,
            machine: "arm".into(),
            artefacts: "a.toml".into(),
            task: "length".into(),
            task_length_mm: Some(500.0),
            seed: 1,
            postures: 2,
            curve_mm: vec![0.1, 0.05, 0.01 / 3.0],
            random_curve_mm: vec![0.1, 0.07, 0.06, 0.05],
        }
    }

    #[test]
    fn round_trip_and_checks() {
        let p = Path::new("d.json");
        let s = good();
        let text = s.to_json().unwrap();
        assert_eq!(parse_design_summary(p, &text).unwrap(), s);
        assert!(s.task_axis().contains("500 mm length"));
        let bad = text.replace("\"seed\"", "\"sede\"");
        let e = parse_design_summary(p, &bad).unwrap_err().to_string();
        assert!(e.contains("line") && e.contains("sede"), "{e}");
        for (edit, want) in [
            (
                Box::new(|s: &mut DesignSummary| s.curve_mm.push(0.001))
                    as Box<dyn Fn(&mut DesignSummary)>,
                "4 values",
            ),
            (
                Box::new(|s| s.random_curve_mm[1] = -1.0),
                "random_curve_mm`[1]",
            ),
            (Box::new(|s| s.task = "area".into()), "expected `point`"),
            (Box::new(|s| s.format = "x".into()), "not a design summary"),
            (Box::new(|s| s.version = 2), "version"),
            // implausible, though finite and positive: refused, not shown as fine
            (
                Box::new(|s| s.curve_mm[1] = 1e300),
                "`curve_mm`[1] is 1e300 mm",
            ),
            (
                Box::new(|s| s.random_curve_mm[2] = 2e5),
                "`random_curve_mm`[2] is 2e5 mm",
            ),
            (
                Box::new(|s| s.task_length_mm = Some(1e300)),
                "`task_length_mm` must be",
            ),
        ] {
            let mut t = good();
            edit(&mut t);
            let e = parse_design_summary(p, &t.to_json().unwrap())
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{want}: {e}");
        }
    }
}
