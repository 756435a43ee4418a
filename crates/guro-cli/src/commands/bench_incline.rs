//! `guro bench incline-map`: the teacher (MPPI with its default settings) on the `incline`
//! preset over a grid of slopes and frictions — where climbing stops.
//!
//! Every cell runs one episode per seed; a cell reports the successes (2 m up-slope without a
//! fall), the falls, the mean progress, speed and reward per step. With `--png` the success
//! rates are drawn as a heat map.

use std::path::Path;
use std::sync::Arc;

use anyhow::Result;
use guro_mpc::MppiConfig;
use guro_sim::{LocomotionConfig, LocomotionTask, Task};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::cli::BenchInclineArgs;
use crate::report;

/// One (slope, friction) cell of the map.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// Slope (degrees).
    pub slope_deg: f64,
    /// Friction of floor and feet.
    pub friction: f64,
    /// tan(slope) / friction: the share of the friction that standing still uses.
    pub friction_use: f64,
    /// Episodes (one per seed).
    pub episodes: usize,
    /// Successful episodes.
    pub successes: usize,
    /// Episodes that ended in a fall.
    pub falls: usize,
    /// Mean progress up the slope (m).
    pub mean_progress_m: f64,
    /// Mean speed up the slope (m/s).
    pub mean_vx: f64,
    /// Mean reward per step.
    pub mean_reward: f64,
}

/// What `guro bench incline-map --json` prints.
#[derive(Debug, Serialize)]
pub struct InclineMapReport {
    /// Seeds of every cell.
    pub seeds: Vec<u64>,
    /// Episode length (s).
    pub seconds: f64,
    /// The cells, slope-major.
    pub cells: Vec<Cell>,
    /// The heat map, if drawn.
    pub png: Option<String>,
}

/// Runs `guro bench incline-map`.
///
/// # Errors
/// A slope or friction the task refuses, planner errors, an unwritable PNG path.
pub fn run(args: &BenchInclineArgs) -> Result<()> {
    if let Some(p) = &args.png {
        // an unwritable path fails now, not after the episodes
        let (tmp, file) = guro_log::open_atomic(p)?;
        drop(file);
        let _ = std::fs::remove_file(tmp);
    }
    let (slopes, frictions, seeds) = (&args.slopes, &args.frictions, &args.seeds);
    let bar = ProgressBar::new((slopes.len() * frictions.len() * seeds.len()) as u64);
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} episodes  {msg}  ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut cells = Vec::new();
    for &slope in slopes {
        for &friction in frictions {
            bar.set_message(format!("{slope}°, μ {friction}"));
            let mut cell = Cell {
                slope_deg: slope,
                friction,
                friction_use: slope.to_radians().tan() / friction,
                episodes: seeds.len(),
                successes: 0,
                falls: 0,
                mean_progress_m: 0.0,
                mean_vx: 0.0,
                mean_reward: 0.0,
            };
            for &seed in seeds {
                let mut cfg = LocomotionConfig::preset("incline", seed)?;
                cfg.terrain.slope_deg = slope;
                cfg.terrain.friction = friction;
                cfg.episode_seconds = args.seconds;
                let task = Arc::new(LocomotionTask::new(cfg, &guro_train::robot_source(None))?);
                let mppi = MppiConfig { seed, ..MppiConfig::default() };
                let (m, _, _) = crate::commands::mpc::drive(&task, mppi, seed, None)?;
                let n = seeds.len() as f64;
                cell.successes += usize::from(m.success);
                cell.falls += usize::from(m.fell);
                cell.mean_progress_m += m.progress_m / n;
                cell.mean_vx += m.progress_m / (m.length as f64 * task.ctrl_dt()).max(1e-9) / n;
                cell.mean_reward += m.mean_reward / n;
                bar.inc(1);
            }
            cells.push(cell);
        }
    }
    bar.finish_and_clear();
    let png = match &args.png {
        Some(p) => {
            draw(p, args, &cells)?;
            Some(p.display().to_string())
        }
        None => None,
    };
    let mut human = format!(
        "incline map | MPPI defaults | {} s | seeds {:?}\nslope  μ     use   success  falls  progress  vx     reward\n",
        args.seconds, seeds
    );
    for c in &cells {
        human.push_str(&format!(
            "{:>4}°  {:<5} {:.2}  {}/{}      {}      {:>6.2}    {:.3}  {:.3}\n",
            c.slope_deg,
            c.friction,
            c.friction_use,
            c.successes,
            c.episodes,
            c.falls,
            c.mean_progress_m,
            c.mean_vx,
            c.mean_reward
        ));
    }
    if let Some(p) = &png {
        human.push_str(&format!("heat map: {p}"));
    }
    let report = InclineMapReport { seeds: seeds.clone(), seconds: args.seconds, cells, png };
    report::emit(human.trim_end(), &report, args.json)
}

/// The success rates as a heat map (frictions along x, slopes along y).
fn draw(path: &Path, args: &BenchInclineArgs, cells: &[Cell]) -> Result<()> {
    let columns: Vec<String> = args.frictions.iter().map(|f| format!("μ {f}")).collect();
    let rows: Vec<String> = args.slopes.iter().map(|s| format!("{s}°")).collect();
    let values: Vec<Vec<f64>> = cells
        .chunks(args.frictions.len())
        .map(|row| row.iter().map(|c| c.successes as f64 / c.episodes.max(1) as f64).collect())
        .collect();
    let n = args.seeds.len();
    guro_log::plot::heat_map(
        path,
        &format!("MPPI successes on the incline ({} s, {n} seeds)", args.seconds),
        "friction of floor and feet",
        "slope",
        &columns,
        &rows,
        &values,
        (0.0, 1.0),
        &|v| format!("{:.0}/{n}", v * n as f64),
    )?;
    Ok(())
}
