//! The crawl's stepping pattern: which foot swings when, and where the trunk sways to.

use nalgebra::Vector3;

use super::CRAWL_ORDER;

/// Swing phase in [0, 1) of each leg (in [`LEGS`](guro_sim::robot::LEGS) order) at time `t` after the crawl started,
/// `None` for a foot in stance. Leg `CRAWL_ORDER[i]` swings at the end of the i-th quarter of
/// the period, for `swing_share` of the period.
///
/// # Example
/// ```
/// use guro_mpc::crawl::crawl_swing_phase;
/// // RL (index 3) swings first, from 0.25 − 0.06 = 0.19 to 0.25 of the period
/// assert!(crawl_swing_phase(0.2 * 4.0, 4.0, 0.06)[3].is_some());
/// assert!(crawl_swing_phase(0.1 * 4.0, 4.0, 0.06).iter().all(Option::is_none));
/// ```
#[must_use]
pub fn crawl_swing_phase(t: f64, period: f64, swing_share: f64) -> [Option<f64>; 4] {
    let mut out = [None; 4];
    if t < 0.0 {
        return out;
    }
    let phase = (t / period).fract();
    for (slot, &k) in CRAWL_ORDER.iter().enumerate() {
        let lift = (slot + 1) as f64 / 4.0 - swing_share;
        let p = phase - lift;
        if (0.0..swing_share).contains(&p) {
            out[k] = Some(p / swing_share);
        }
    }
    out
}

/// Sideways (y) target for the centre of mass while foot `lifted` is, or is about to be, in the
/// air. It is the middle of the support triangle of the other three feet, cut at the centre of
/// mass's `x` (moved into the triangle's x range when it lies outside), in the horizontal
/// plane. There the vertical projection of the centre of mass has the most margin. Only the
/// edges the cut crosses bound it. [`ForceCrawl`](crate::ForceCrawl) sways [`CrawlConfig::sway`](crate::CrawlConfig::sway) of the way there.
///
/// # Example
/// ```
/// use guro_mpc::crawl::sway_target;
/// use nalgebra::Vector3;
/// // feet FR, FL, RR, RL of a 0.48 × 0.28 m stance; RL lifted: sway towards the right (−y)
/// let feet = [
///     Vector3::new(0.24, -0.14, 0.0), Vector3::new(0.24, 0.14, 0.0),
///     Vector3::new(-0.24, -0.14, 0.0), Vector3::new(-0.24, 0.14, 0.0),
/// ];
/// let y = sway_target(&feet, 3, 0.0);
/// assert!((y + 0.07).abs() < 1e-12);
/// ```
#[must_use]
pub fn sway_target(feet: &[Vector3<f64>; 4], lifted: usize, x: f64) -> f64 {
    let tri: Vec<[f64; 2]> = (0..4).filter(|&k| k != lifted).map(|k| [feet[k][0], feet[k][1]]).collect();
    let (x_lo, x_hi) = tri.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v[0]), hi.max(v[0])));
    let x = x.clamp(x_lo, x_hi);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..3 {
        let (a, b) = (tri[i], tri[(i + 1) % 3]);
        // only the edges that the line at x crosses bound the cut
        if x < a[0].min(b[0]) || x > a[0].max(b[0]) {
            continue;
        }
        let ys = if (b[0] - a[0]).abs() < 1e-9 {
            [a[1], b[1]]
        } else {
            [a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0]); 2]
        };
        for y in ys {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    0.5 * (lo + hi)
}
