//! Machine files (TOML).
