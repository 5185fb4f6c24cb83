//! The range checks every config section shares: an out-of-range value is an error that names
//! its dotted key, the value and what is allowed. They know no section, so that each section's
//! own validation (the schema's, the scenario families') can use them without importing another.

use crate::error::{Error, Result};

/// The error for `key` holding `value` where `allowed` says what may stand there.
pub(crate) fn out_of_range(key: &str, value: &str, allowed: &str) -> Error {
    Error::OutOfRange {
        key: key.to_string(),
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}

/// `value` within `lo..=hi`.
pub(crate) fn int_range(key: &str, value: u64, lo: u64, hi: u64) -> Result<()> {
    if value < lo || value > hi {
        return Err(out_of_range(
            key,
            &value.to_string(),
            &format!("allowed {lo}..={hi}"),
        ));
    }
    Ok(())
}

/// `value` finite and within `[lo, hi]`.
pub(crate) fn float_range(key: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if !value.is_finite() || value < lo || value > hi {
        return Err(out_of_range(
            key,
            &value.to_string(),
            &format!("allowed [{lo}, {hi}]"),
        ));
    }
    Ok(())
}
