//! Two-sample comparisons: Welch's t-test, Cohen's d and a bootstrap interval of the mean
//! difference — what the paper reports for GuRO against each baseline.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};
use statrs::statistics::Statistics;

/// Mean, sample standard deviation (n − 1 in the denominator) and size of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (NaN for n < 2).
    pub sd: f64,
    /// Size.
    pub n: usize,
}

impl Summary {
    /// The summary of `xs` (statrs).
    ///
    /// ```
    /// let s = guro_stats::Summary::of(&[1.0, 2.0, 3.0]);
    /// assert_eq!((s.mean, s.sd, s.n), (2.0, 1.0, 3));
    /// ```
    #[must_use]
    pub fn of(xs: &[f64]) -> Self {
        let sd = if xs.len() < 2 { f64::NAN } else { xs.std_dev() };
        Self { mean: if xs.is_empty() { f64::NAN } else { xs.mean() }, sd, n: xs.len() }
    }
}

/// Welch's unequal-variance t-test of two means.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Welch {
    /// t = (m₁ − m₂) / √(s₁²/n₁ + s₂²/n₂).
    pub t: f64,
    /// Welch–Satterthwaite degrees of freedom.
    pub df: f64,
    /// Two-sided p from the Student t distribution with `df` degrees of freedom.
    pub p: f64,
}

/// Welch's t-test of `a` against `b`: t = (m₁ − m₂)/√(v₁ + v₂) with vᵢ = sᵢ²/nᵢ,
/// df = (v₁ + v₂)² / (v₁²/(n₁ − 1) + v₂²/(n₂ − 1)), p = 2 (1 − F_df(|t|)). `None` when a
/// sample has fewer than 2 values or both have no spread (t undefined).
///
/// ```
/// use guro_stats::{Summary, welch};
/// let a = Summary::of(&[1.0, 2.0, 3.0]);
/// let b = Summary::of(&[4.0, 5.0, 6.0, 7.0]);
/// let w = welch(&a, &b).unwrap();
/// assert!((w.t - (-3.5 / (1.0_f64 / 3.0 + 5.0 / 12.0).sqrt())).abs() < 1e-12);
/// assert!(w.p > 0.0 && w.p < 0.05);
/// ```
#[must_use]
pub fn welch(a: &Summary, b: &Summary) -> Option<Welch> {
    if a.n < 2 || b.n < 2 {
        return None;
    }
    let (va, vb) = (a.sd * a.sd / a.n as f64, b.sd * b.sd / b.n as f64);
    let se2 = va + vb;
    if se2 <= 0.0 || !se2.is_finite() {
        return None;
    }
    let t = (a.mean - b.mean) / se2.sqrt();
    let df = se2 * se2 / (va * va / (a.n - 1) as f64 + vb * vb / (b.n - 1) as f64);
    let dist = StudentsT::new(0.0, 1.0, df).ok()?;
    let p = (2.0 * (1.0 - dist.cdf(t.abs()))).clamp(0.0, 1.0);
    Some(Welch { t, df, p })
}

/// Cohen's d of `a` against `b` with the pooled sd √((s₁² + s₂²)/2) (the paper's form, which
/// weighs the two samples equally): (m₁ − m₂) / √((s₁² + s₂²)/2). NaN when undefined.
///
/// ```
/// use guro_stats::{Summary, cohens_d};
/// let d = cohens_d(&Summary::of(&[1.0, 2.0, 3.0]), &Summary::of(&[3.0, 4.0, 5.0]));
/// assert!((d + 2.0).abs() < 1e-12);
/// ```
#[must_use]
pub fn cohens_d(a: &Summary, b: &Summary) -> f64 {
    let pooled = ((a.sd * a.sd + b.sd * b.sd) / 2.0).sqrt();
    if pooled > 0.0 { (a.mean - b.mean) / pooled } else { f64::NAN }
}

/// The percentile bootstrap interval at `level` (e.g. 0.95) of mean(a) − mean(b): `resamples`
/// times, each sample is redrawn with replacement (ChaCha8 seeded by `seed`, so the interval
/// is reproducible) and the difference of the means taken; the interval is the
/// (1 − level)/2 and (1 + level)/2 quantiles of those differences. `None` for an empty sample.
///
/// ```
/// let a = [1.0, 2.0, 3.0, 4.0];
/// let b = [2.0, 3.0, 4.0, 5.0];
/// let ci = guro_stats::bootstrap_mean_difference(&a, &b, 2000, 0.95, 7).unwrap();
/// assert!(ci.0 < -1.0 && ci.1 > -1.0);
/// assert_eq!(ci, guro_stats::bootstrap_mean_difference(&a, &b, 2000, 0.95, 7).unwrap());
/// ```
#[must_use]
pub fn bootstrap_mean_difference(a: &[f64], b: &[f64], resamples: usize, level: f64, seed: u64) -> Option<(f64, f64)> {
    if a.is_empty() || b.is_empty() || resamples == 0 {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mean_of = |xs: &[f64], rng: &mut ChaCha8Rng| {
        (0..xs.len()).map(|_| xs[rng.random_range(0..xs.len())]).sum::<f64>() / xs.len() as f64
    };
    let mut diffs: Vec<f64> = (0..resamples).map(|_| mean_of(a, &mut rng) - mean_of(b, &mut rng)).collect();
    diffs.sort_by(f64::total_cmp);
    let q = |p: f64| {
        // the linear-interpolation quantile (type 7, R's and NumPy's default)
        let h = p * (diffs.len() - 1) as f64;
        let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
        diffs[lo] + (h - h.floor()) * (diffs[hi] - diffs[lo])
    };
    Some((q((1.0 - level) / 2.0), q(f64::midpoint(1.0, level))))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values computed by hand (and with scipy.stats.ttest_ind(equal_var=False), 1.16).
    #[test]
    fn welch_matches_hand_computed_values() {
        // a = [1, 2, 3, 4] (mean 2.5, s² 5/3), b = [2, 4, 6, 8, 10] (mean 6, s² 10)
        let a = Summary::of(&[1.0, 2.0, 3.0, 4.0]);
        let b = Summary::of(&[2.0, 4.0, 6.0, 8.0, 10.0]);
        assert!((a.sd * a.sd - 5.0 / 3.0).abs() < 1e-12 && (b.sd * b.sd - 10.0).abs() < 1e-12);
        let w = welch(&a, &b).unwrap();
        // v1 = 5/12, v2 = 2: t = -3.5 / sqrt(29/12); df = (29/12)^2 / ((5/12)^2/3 + 4/4)
        let t = -3.5 / (29.0_f64 / 12.0).sqrt();
        let df = (29.0_f64 / 12.0).powi(2) / ((5.0_f64 / 12.0).powi(2) / 3.0 + 1.0);
        assert!((w.t - t).abs() < 1e-12, "{}", w.t);
        assert!((w.df - df).abs() < 1e-12, "{}", w.df);
        assert!((w.t - -2.25144).abs() < 1e-4 && (w.df - 5.52079).abs() < 1e-4);
        // two-sided p of t = -2.2514 with 5.521 df (scipy: 0.069134)
        assert!((w.p - 0.069134).abs() < 1e-5, "{}", w.p);
        // symmetric
        let r = welch(&b, &a).unwrap();
        assert!((r.t + w.t).abs() < 1e-12 && (r.p - w.p).abs() < 1e-12);
    }

    #[test]
    fn welch_with_equal_sizes_and_variances_is_students_t() {
        // n = 3 each, s = 1: t = (0 - 3)/sqrt(2/3), df = 4, p = 0.0240 (t table: t_4 = 3.674)
        let w = welch(&Summary::of(&[-1.0, 0.0, 1.0]), &Summary::of(&[2.0, 3.0, 4.0])).unwrap();
        assert!((w.df - 4.0).abs() < 1e-12);
        assert!((w.t + 3.0 / (2.0_f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((w.p - 0.021312).abs() < 1e-5, "{}", w.p);
    }

    #[test]
    fn undefined_tests_are_none_not_nan() {
        assert!(welch(&Summary::of(&[1.0]), &Summary::of(&[1.0, 2.0])).is_none());
        assert!(welch(&Summary::of(&[1.0, 1.0]), &Summary::of(&[2.0, 2.0])).is_none());
        assert!(cohens_d(&Summary::of(&[1.0, 1.0]), &Summary::of(&[2.0, 2.0])).is_nan());
        assert!(bootstrap_mean_difference(&[], &[1.0], 10, 0.95, 0).is_none());
    }

    #[test]
    fn cohens_d_uses_the_mean_of_the_variances() {
        // s1² = 1, s2² = 4: pooled sd sqrt(2.5)
        let a = Summary::of(&[0.0, 1.0, 2.0]);
        let b = Summary::of(&[0.0, 2.0, 4.0]);
        assert!((cohens_d(&a, &b) - (1.0 - 2.0) / 2.5_f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn bootstrap_is_reproducible_from_its_seed_and_covers_the_difference() {
        let a = [0.9, 1.1, 1.0, 1.2, 0.8];
        let b = [0.1, -0.1, 0.0, 0.2, -0.2];
        let ci = bootstrap_mean_difference(&a, &b, 5000, 0.95, 3).unwrap();
        assert_eq!(ci, bootstrap_mean_difference(&a, &b, 5000, 0.95, 3).unwrap());
        assert_ne!(ci, bootstrap_mean_difference(&a, &b, 5000, 0.95, 4).unwrap());
        assert!(ci.0 < 1.0 && 1.0 < ci.1, "{ci:?}");
        assert!(ci.0 > 0.7 && ci.1 < 1.3, "{ci:?}");
        // a constant difference has a zero-width interval
        assert_eq!(bootstrap_mean_difference(&[2.0; 3], &[1.0; 4], 100, 0.95, 0), Some((1.0, 1.0)));
    }
}
