//! File-format adapters for armcal: the library's kinematics and fits never touch files;
//! this crate turns files into validated library values and back, with errors that say
//! which file, line and column were wrong.
//!
//! * [`error`]: [`FormatError`] and [`Location`]; escaping what messages echo.
//! * [`output`]: writing output files safely (atomic, all or none, never over an input).
//! * [`limits`]: the limits on what armcal reads, in one place.
//! * [`table`]: a CSV reader with named columns and line-numbered errors.
//! * [`machine_toml`]: machine files (TOML).
//! * [`points`]: point files (`x_mm,y_mm,z_mm`) and NIST `.ds` files.
//! * [`poses`]: pose files (`theta1_deg..thetaN_deg`) and headerless joint logs in radians.
//! * [`measurements`]: calibration measurement files.
//! * [`calib_result`]: calibration results (JSON).
//! * [`artefacts`]: artefacts files (TOML): nests, spheres, calibrated lengths.
//! * [`ident_data`]: identification data (CSV): point, nest and sphere rows.
//! * [`ident_result`]: identification results (JSON).
//! * [`design_summary`]: what `armcal design` predicted (JSON), for `armcal report --design`.
//! * [`report_html`]: the self-contained HTML report (inline SVG plots by plotters).
//! * [`test_log`]: ISO 10360-12 / B89.4.22 test logs (CSV), specifications (TOML), figures (JSON).
//! * [`urdf`]: a serial chain of a URDF robot description imported as a machine.
//! * [`urdf_export`]: a calibrated machine written back into its URDF (only joint origins).
//! * [`dh_table`]: a machine's parameters per link as CSV or JSON.
//! * [`verify_report`]: the standard-sphere verification as JSON, and its check.
//! * [`validate_report`]: the judgement of an identified machine on held-out data (JSON).
#![deny(missing_docs)]

pub mod artefacts;
pub mod calib_result;
pub mod design_plot;
pub mod design_summary;
pub mod dh_table;
pub mod error;
pub mod ident_data;
pub mod ident_result;
pub mod limits;
pub mod machine_toml;
pub mod measurements;
pub mod output;
pub mod points;
pub mod poses;
pub mod report_html;
pub mod table;
pub mod test_log;
pub mod urdf;
pub mod urdf_export;
pub mod validate_report;
pub mod verify_report;

pub use error::{FormatError, Location};
