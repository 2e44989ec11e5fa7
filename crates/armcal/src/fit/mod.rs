//! Geometric fits.
