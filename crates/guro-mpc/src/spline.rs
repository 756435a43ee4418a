//! Knot-parameterised noise sequences and the exact warm-start shift.

use crate::Interpolation;

/// Interpolates `knots` (`n_knots × dim`, row-major) at `horizon` evenly spaced control steps
/// into `out` (`horizon × dim`). Knot `i` sits at step `i·(horizon−1)/(n_knots−1)`.
///
/// # Example
/// ```
/// use guro_mpc::{spline::interpolate, Interpolation};
/// let knots = [0.0, 1.0]; // 2 knots, dim 1
/// let mut out = [0.0; 5];
/// interpolate(&knots, 1, Interpolation::Linear, &mut out);
/// assert_eq!(out, [0.0, 0.25, 0.5, 0.75, 1.0]);
/// ```
pub fn interpolate(knots: &[f64], dim: usize, kind: Interpolation, out: &mut [f64]) {
    let n = knots.len() / dim;
    let horizon = out.len() / dim;
    if n == 1 || horizon == 1 {
        for t in 0..horizon {
            out[t * dim..(t + 1) * dim].copy_from_slice(&knots[..dim]);
        }
        return;
    }
    let span = (horizon - 1) as f64 / (n - 1) as f64;
    let k = |i: usize, d: usize| knots[i * dim + d];
    for t in 0..horizon {
        let u = t as f64 / span;
        let i = (u.floor() as usize).min(n - 2);
        let s = u - i as f64;
        for d in 0..dim {
            out[t * dim + d] = match kind {
                Interpolation::Zero => {
                    if s >= 1.0 - 1e-12 {
                        k(i + 1, d)
                    } else {
                        k(i, d)
                    }
                }
                Interpolation::Linear => k(i, d) + s * (k(i + 1, d) - k(i, d)),
                Interpolation::Cubic => {
                    // Catmull–Rom tangents (one-sided at the ends), in knot units.
                    let p0 = k(i, d);
                    let p1 = k(i + 1, d);
                    let m0 = if i == 0 { p1 - p0 } else { 0.5 * (p1 - k(i - 1, d)) };
                    let m1 = if i + 2 >= n { p1 - p0 } else { 0.5 * (k(i + 2, d) - p0) };
                    let (s2, s3) = (s * s, s * s * s);
                    (2.0 * s3 - 3.0 * s2 + 1.0) * p0
                        + (s3 - 2.0 * s2 + s) * m0
                        + (-2.0 * s3 + 3.0 * s2) * p1
                        + (s3 - s2) * m1
                }
            };
        }
    }
}

/// Shifts a plan (`horizon × dim`) one control step forward in place: step `t` takes the
/// value of step `t + 1`, and the last step repeats. This is the warm start between control
/// steps; it is exact (no re-interpolation).
///
/// # Example
/// ```
/// let mut plan = [1.0, 2.0, 3.0];
/// guro_mpc::spline::shift(&mut plan, 1);
/// assert_eq!(plan, [2.0, 3.0, 3.0]);
/// ```
pub fn shift(plan: &mut [f64], dim: usize) {
    let n = plan.len();
    if n <= dim {
        return;
    }
    plan.copy_within(dim.., 0);
    let (head, last) = plan.split_at_mut(n - dim);
    last.copy_from_slice(&head[n - 2 * dim..n - dim]);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_passes_through_the_knots() {
        let knots = [0.0, 10.0, 3.0, -2.0, 5.0, 1.0]; // 3 knots × dim 2
        for kind in [Interpolation::Zero, Interpolation::Linear, Interpolation::Cubic] {
            let mut out = [0.0; 9 * 2];
            interpolate(&knots, 2, kind, &mut out);
            // knots at steps 0, 4, 8
            for (i, t) in [0usize, 4, 8].iter().enumerate() {
                assert!((out[t * 2] - knots[i * 2]).abs() < 1e-12, "{kind:?}");
                assert!((out[t * 2 + 1] - knots[i * 2 + 1]).abs() < 1e-12, "{kind:?}");
            }
        }
    }

    #[test]
    fn shift_is_exact() {
        let mut plan: Vec<f64> = (0..12).map(f64::from).collect(); // 4 steps × dim 3
        let before = plan.clone();
        shift(&mut plan, 3);
        assert_eq!(&plan[..9], &before[3..]);
        assert_eq!(&plan[9..], &before[9..]);
    }
}
