//! Printing results: a human-readable summary, then (with `--json`) one JSON line last.

use serde::Serialize;

/// Prints `human` and, when `json` is set, `value` as the last line of stdout.
///
/// # Errors
/// When `value` cannot be serialised.
pub fn emit<T: Serialize>(human: &str, value: &T, json: bool) -> anyhow::Result<()> {
    if !human.is_empty() {
        println!("{human}");
    }
    if json {
        println!("{}", serde_json::to_string(value)?);
    }
    Ok(())
}

/// Median of `xs` (statrs); NaN for an empty slice.
#[must_use]
pub fn median(xs: &[f64]) -> f64 {
    use statrs::statistics::{Data, OrderStatistics};
    if xs.is_empty() {
        return f64::NAN;
    }
    Data::new(xs.to_vec()).median()
}

/// The `p`-th percentile (0–100) of `xs` (statrs); NaN for an empty slice.
#[must_use]
pub fn percentile(xs: &[f64], p: usize) -> f64 {
    use statrs::statistics::{Data, OrderStatistics};
    if xs.is_empty() {
        return f64::NAN;
    }
    Data::new(xs.to_vec()).percentile(p)
}
