//! Range checks for configuration values, shared by every configuration in the workspace: each
//! returns `Err` with what was expected, and the caller's typed error adds the key.
//!
//! # Example
//! ```
//! use guro_sim::check;
//! assert!(check::positive(0.5).is_ok());
//! assert_eq!(check::positive(f64::NAN), Err("a finite number > 0"));
//! assert_eq!(check::count(0), Err("an integer ≥ 1"));
//! ```

/// What a failed check expected.
pub type Expected = &'static str;

/// A finite number > 0.
///
/// # Errors
/// Zero, negative or not finite.
pub fn positive(v: f64) -> Result<(), Expected> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err("a finite number > 0") }
}

/// A finite number ≥ 0.
///
/// # Errors
/// Negative or not finite.
pub fn non_negative(v: f64) -> Result<(), Expected> {
    if v.is_finite() && v >= 0.0 { Ok(()) } else { Err("a finite number ≥ 0") }
}

/// A finite number.
///
/// # Errors
/// NaN or infinite.
pub fn finite(v: f64) -> Result<(), Expected> {
    if v.is_finite() { Ok(()) } else { Err("a finite number") }
}

/// A number strictly between 0 and 1.
///
/// # Errors
/// Outside (0, 1) or not finite.
pub fn open_unit(v: f64) -> Result<(), Expected> {
    if v.is_finite() && v > 0.0 && v < 1.0 { Ok(()) } else { Err("a number in (0, 1)") }
}

/// A finite number in `lo ..= hi`; `expected` says so in the caller's words.
///
/// # Errors
/// Outside the interval or not finite.
pub fn within(v: f64, lo: f64, hi: f64, expected: Expected) -> Result<(), Expected> {
    if v.is_finite() && (lo..=hi).contains(&v) { Ok(()) } else { Err(expected) }
}

/// A count of at least one.
///
/// # Errors
/// Zero.
pub fn count(n: usize) -> Result<(), Expected> {
    if n > 0 { Ok(()) } else { Err("an integer ≥ 1") }
}
