//! The one integration-test binary of `armcal-cli` (one binary per crate: each extra one costs
//! minutes of a cold build). Each module is one former test file.

mod cli;
mod common;
mod design;
mod hardening;
mod identify;
mod import;
mod report;
mod round_two;
mod standards;
mod urdf_export;
mod vocabulary;
