//! The one integration-test binary of `armcal-io` (one binary per crate: each extra one costs
//! minutes of a cold build). Each module is one former test file.

mod fuzz_regressions;
mod linear_time;
mod machines;
mod urdf;
mod urdf_export;
