//! The one integration-test binary of `armcal` (one binary per crate: each extra one costs
//! minutes of a cold build). Each module is one former test file.

mod design;
mod identify;
mod nist;
mod placement;
mod properties;
mod realdata;
mod sphere_statistics;
mod standards;
mod standards_uncertainty;
mod virtual_arm;
mod volume;
