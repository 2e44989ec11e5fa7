//! File-format adapters.
