//! The paper's figures from run folders: per task, the evaluation metric against environment
//! steps, mean ± sd over seeds, one line per method (Figures 2–4, left); the same against all
//! physics steps spent (`sim_steps_total`, so the planner's cost shows) — both with the
//! teacher's and the free output's level, where the runs measured them; and GuRO's training
//! loss against iteration, one line per update rule (right).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use guro_log::plot::{BandPoint, BandSeries};
use guro_train::Algo;

use crate::compare::Summary;
use crate::error::Result;
use crate::runs::{RunRecord, by_task, per_seed};

/// Curves of several seeds on a common x: at every x of any seed inside the range all seeds
/// cover, each seed's value interpolated linearly; returns (x, mean, sd). One seed gives its
/// own points with sd 0.
///
/// ```
/// let a = vec![(0.0, 0.0), (10.0, 10.0)];
/// let b = vec![(0.0, 2.0), (5.0, 2.0), (10.0, 2.0)];
/// let m = guro_stats::figures::mean_curve(&[a, b]);
/// assert_eq!(m.iter().map(|p| p.0).collect::<Vec<_>>(), vec![0.0, 5.0, 10.0]);
/// assert_eq!(m[1].1, 3.5); // (5 + 2) / 2
/// ```
#[must_use]
pub fn mean_curve(curves: &[Vec<(f64, f64)>]) -> Vec<BandPoint> {
    let curves: Vec<&Vec<(f64, f64)>> = curves.iter().filter(|c| !c.is_empty()).collect();
    let Some(lo) = curves.iter().map(|c| c[0].0).reduce(f64::max) else { return Vec::new() };
    let hi = curves.iter().map(|c| c[c.len() - 1].0).fold(f64::INFINITY, f64::min);
    let xs: BTreeSet<u64> =
        curves.iter().flat_map(|c| c.iter().map(|p| p.0)).filter(|x| *x >= lo && *x <= hi).map(f64::to_bits).collect();
    let mut xs: Vec<f64> = xs.into_iter().map(f64::from_bits).collect();
    xs.sort_by(f64::total_cmp);
    xs.into_iter()
        .map(|x| {
            let ys: Vec<f64> = curves.iter().map(|c| interpolate(c, x)).collect();
            let s = Summary::of(&ys);
            (x, s.mean, if s.sd.is_finite() { s.sd } else { 0.0 })
        })
        .collect()
}

/// The value of the piecewise-linear curve `c` (x increasing) at `x` inside its range.
fn interpolate(c: &[(f64, f64)], x: f64) -> f64 {
    let i = c.partition_point(|p| p.0 < x);
    if i == 0 {
        return c[0].1;
    }
    if i >= c.len() {
        return c[c.len() - 1].1;
    }
    let (a, b) = (c[i - 1], c[i]);
    if b.0 == x || b.0 == a.0 { b.1 } else { a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0) }
}

/// Draws the figures of `runs` (finished or not) into `out`; returns the files written.
///
/// # Errors
/// Drawing or writing a PNG.
pub fn draw(runs: &[RunRecord], metric: &str, out: &Path) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for (task, by_method) in by_task(runs) {
        for (x, file, label) in [
            ("env_steps", format!("{task}-{metric}.png"), "environment (control) steps"),
            ("sim_steps_total", format!("{task}-{metric}-vs-sim-steps.png"), "physics steps spent (planner included)"),
        ] {
            let mut series: Vec<BandSeries> = by_method
                .iter()
                .map(|(m, rs)| (*m, mean_curve(&rs.iter().map(|r| r.curve(x, metric)).collect::<Vec<_>>())))
                .filter(|s| !s.1.is_empty())
                .collect();
            if series.is_empty() {
                continue;
            }
            if metric == "eval_mean_reward" {
                // the references as level lines across the plot, mean ± sd over seeds
                let (lo, hi) = series
                    .iter()
                    .flat_map(|s| s.1.iter().map(|p| p.0))
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
                let all: Vec<&RunRecord> = by_method.values().flatten().copied().collect();
                for (column, name) in crate::report::REFERENCES {
                    let per_seed = per_seed(&all, column);
                    if !per_seed.is_empty() {
                        let s = Summary::of(&per_seed.values().copied().collect::<Vec<_>>());
                        let sd = if s.sd.is_finite() { s.sd } else { 0.0 };
                        series.push((name, vec![(lo, s.mean, sd), (hi, s.mean, sd)]));
                    }
                }
            }
            let p = out.join(file);
            guro_log::plot::band_chart(&p, &format!("{task}: {metric}, mean ± sd over seeds"), label, metric, &series)?;
            written.push(p);
        }
        let losses: Vec<BandSeries> = by_method
            .iter()
            .filter(|(_, rs)| rs.iter().all(|r| r.algo == Algo::Guro))
            .map(|(m, rs)| (*m, mean_curve(&rs.iter().map(|r| r.curve("iteration", "loss")).collect::<Vec<_>>())))
            .filter(|s| !s.1.is_empty())
            .collect();
        if !losses.is_empty() {
            let p = out.join(format!("{task}-training-loss.png"));
            guro_log::plot::band_chart(
                &p,
                &format!("{task}: GuRO's training loss per update rule, mean ± sd over seeds"),
                "iteration",
                "loss",
                &losses,
            )?;
            written.push(p);
        }
    }
    Ok(written)
}
