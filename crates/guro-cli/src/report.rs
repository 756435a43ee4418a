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

static MUJOCO_MESSAGES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

fn mujoco_handler(message: &guro_sim::mujoco_rs::prelude::MjLogMessage) {
    if (message.level() as i32) < guro_sim::mujoco_rs::prelude::MjtLogLevel::mjLOG_WARNING as i32 {
        return; // debug and info (e.g. compile times) stay quiet
    }
    let n = MUJOCO_MESSAGES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    if n < 3 {
        eprintln!("warning: MuJoCo: {}", message.subject().trim());
    } else if n == 3 {
        eprintln!("warning: MuJoCo: further messages suppressed (unstable planner rollouts are discarded)");
    }
}

/// Routes MuJoCo's messages to stderr (the first few only) instead of MuJoCo's default, which
/// prints every one and appends it to `MUJOCO_LOG.TXT` in the working directory.
pub fn route_mujoco_messages() {
    // SAFETY: called first thing in main, before any thread uses MuJoCo.
    unsafe { guro_sim::mujoco_rs::prelude::set_log_handler(mujoco_handler) };
}
