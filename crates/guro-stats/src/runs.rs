//! Run folders as `guro stats` reads them: found at any depth under a folder, each with its
//! method, task, seed, the conditions it ran under, and its `metrics.csv` curve.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use guro_train::experiment::{ExperimentTag, TAG_FILE};
use guro_train::{Algo, RunFile, SUMMARY_FILE};

use crate::error::{Result, StatsError};

/// What must be equal for two runs to be compared: everything but the method and the seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Conditions {
    /// guro-rs version that wrote the run.
    pub version: String,
    /// The task's configuration (`task.toml`), without its seed.
    pub task_config: toml::Value,
    /// Budget: environment steps and wall seconds (0: none).
    pub budget: (u64, f64),
    /// Episode length (s).
    pub episode_seconds: f64,
    /// Evaluation episodes per evaluation.
    pub eval_episodes: i64,
}

/// One run folder.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// The folder.
    pub dir: PathBuf,
    /// Method: the experiment's name for it (`experiment.json`), else the learner's (`sac`,
    /// `trpo`, `guro-<optimizer>`).
    pub method: String,
    /// The learner.
    pub algo: Algo,
    /// Task.
    pub task: String,
    /// Seed.
    pub seed: u64,
    /// Whether the run finished (has `summary.json`).
    pub finished: bool,
    /// What it ran under.
    pub conditions: Conditions,
    /// The columns of `metrics.csv`.
    pub header: Vec<String>,
    /// Its rows (NaN where a cell is empty).
    pub rows: Vec<Vec<f64>>,
}

impl RunRecord {
    /// The values of `column` as (x, value) against the column `x`, where both are numbers.
    #[must_use]
    pub fn curve(&self, x: &str, column: &str) -> Vec<(f64, f64)> {
        let (Some(i), Some(j)) = (self.column(x), self.column(column)) else { return Vec::new() };
        self.rows.iter().map(|r| (r[i], r[j])).filter(|(a, b)| a.is_finite() && b.is_finite()).collect()
    }

    /// The last value of `column` (the run's final evaluation for an `eval_*` column).
    #[must_use]
    pub fn last(&self, column: &str) -> Option<f64> {
        let j = self.column(column)?;
        self.rows.iter().rev().map(|r| r[j]).find(|v| v.is_finite())
    }

    /// Index of a column.
    #[must_use]
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// `<task>/<method>/seed-<n>`, for messages.
    #[must_use]
    pub fn id(&self) -> String {
        format!("{}/{}/seed-{}", self.task, self.method, self.seed)
    }
}

/// Every run folder (a folder with `run.json` and `metrics.csv`) under `roots`, sorted by
/// task, method and seed.
///
/// # Errors
/// An unreadable root, or a run folder with a corrupt `run.json`, `config.toml`,
/// `task.toml` or `metrics.csv` (naming the file).
pub fn find_runs(roots: &[PathBuf]) -> Result<Vec<RunRecord>> {
    let mut dirs = Vec::new();
    for r in roots {
        if !r.is_dir() {
            return Err(StatsError::msg(format!("'{}' is not a folder of runs", r.display())));
        }
        walk(r, &mut dirs)?;
    }
    let mut runs = dirs.iter().map(|d| read_run(d)).collect::<Result<Vec<_>>>()?;
    runs.sort_by(|a, b| (&a.task, &a.method, a.seed).cmp(&(&b.task, &b.method, b.seed)));
    Ok(runs)
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    if dir.join("run.json").is_file() && dir.join("metrics.csv").is_file() {
        out.push(dir.to_path_buf());
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).map_err(|e| StatsError::io(dir, e))?;
    let mut subs: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()).collect();
    subs.sort();
    for s in subs {
        walk(&s, out)?;
    }
    Ok(())
}

fn read_text(p: &Path) -> Result<String> {
    std::fs::read_to_string(p).map_err(|e| StatsError::io(p, e))
}

fn read_toml(p: &Path) -> Result<toml::Value> {
    toml::from_str(&read_text(p)?).map_err(|e| StatsError::msg(format!("'{}' is not valid TOML: {e}", p.display())))
}

/// A value at `path` (dot-separated) of a TOML table.
fn at<'a>(v: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    path.split('.').try_fold(v, |v, k| v.get(k))
}

/// Reads one run folder.
///
/// # Errors
/// As [`find_runs`].
pub fn read_run(dir: &Path) -> Result<RunRecord> {
    let rp = dir.join("run.json");
    let run: RunFile = serde_json::from_str(&read_text(&rp)?)
        .map_err(|e| StatsError::msg(format!("'{}' is not a valid run file: {e}", rp.display())))?;
    let config = read_toml(&dir.join("config.toml"))?;
    let mut task_config = read_toml(&dir.join("task.toml"))?;
    if let Some(t) = task_config.get_mut("terrain").and_then(toml::Value::as_table_mut) {
        t.remove("seed"); // seeds differ between runs by design
    }
    // GuRO's keys sit at the top; a baseline's schedule under [run]
    let pick = |key: &str| at(&config, key).or_else(|| at(&config, &format!("run.{key}")));
    let num = |key: &str| pick(key).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)));
    let conditions = Conditions {
        version: run.version.clone(),
        task_config,
        budget: (
            pick("budget.env_steps").and_then(toml::Value::as_integer).unwrap_or(0) as u64,
            num("budget.wall_s").unwrap_or(0.0),
        ),
        episode_seconds: num("episode_seconds").unwrap_or(f64::NAN),
        eval_episodes: pick("eval_episodes").and_then(toml::Value::as_integer).unwrap_or(0),
    };
    let tag_path = dir.join(TAG_FILE);
    let method = if tag_path.is_file() {
        let tag: ExperimentTag = serde_json::from_str(&read_text(&tag_path)?)
            .map_err(|e| StatsError::msg(format!("'{}' is not a valid experiment tag: {e}", tag_path.display())))?;
        tag.method
    } else if run.algo == Algo::Guro {
        format!("guro-{}", config.get("optimizer").and_then(toml::Value::as_str).unwrap_or("riemannian"))
    } else {
        run.algo.to_string()
    };
    let csv = dir.join("metrics.csv");
    let text = read_text(&csv)?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap_or_default().split(',').map(str::to_string).collect();
    let mut rows = Vec::new();
    for (i, l) in lines.enumerate() {
        let cells: Vec<&str> = l.split(',').collect();
        if cells.len() != header.len() {
            return Err(StatsError::msg(format!(
                "'{}' line {}: {} cells where the header has {}",
                csv.display(),
                i + 2,
                cells.len(),
                header.len()
            )));
        }
        rows.push(cells.iter().map(|c| c.parse::<f64>().unwrap_or(f64::NAN)).collect());
    }
    Ok(RunRecord {
        dir: dir.to_path_buf(),
        method,
        algo: run.algo,
        task: run.task,
        seed: run.seed,
        finished: dir.join(SUMMARY_FILE).is_file(),
        conditions,
        header,
        rows,
    })
}

/// Refuses to compare runs of one task that differ in anything but method and seed: the
/// message names the two runs and the first difference.
///
/// # Errors
/// The first pair of runs (the first run against a later one) whose conditions differ.
pub fn check_comparable(runs: &[&RunRecord]) -> Result<()> {
    let Some(first) = runs.first() else { return Ok(()) };
    let a = &first.conditions;
    for r in &runs[1..] {
        let b = &r.conditions;
        let diff = if a.version != b.version {
            Some(format!("guro-rs version {} against {}", a.version, b.version))
        } else if let Some(d) = guro_train::overlay::difference(&a.task_config, &b.task_config) {
            Some(format!("task configuration: {d}"))
        } else if a.budget != b.budget {
            Some(format!(
                "budget: {} env steps / {} s against {} env steps / {} s",
                a.budget.0, a.budget.1, b.budget.0, b.budget.1
            ))
        } else if a.episode_seconds.to_bits() != b.episode_seconds.to_bits() {
            Some(format!("episode length: {} s against {} s", a.episode_seconds, b.episode_seconds))
        } else if a.eval_episodes != b.eval_episodes {
            Some(format!("evaluation episodes: {} against {}", a.eval_episodes, b.eval_episodes))
        } else {
            None
        };
        if let Some(d) = diff {
            return Err(StatsError::msg(format!(
                "cannot compare {} ('{}') with {} ('{}'): they differ in more than method and seed — {d}",
                first.id(),
                first.dir.display(),
                r.id(),
                r.dir.display()
            )));
        }
    }
    Ok(())
}

/// One value per seed of `column`'s last value among `runs` (the first run of each seed that
/// has it): how a reference measured alike by several runs of a seed is counted once.
#[must_use]
pub fn per_seed(runs: &[&RunRecord], column: &str) -> BTreeMap<u64, f64> {
    let mut m = BTreeMap::new();
    for r in runs {
        if let Some(v) = r.last(column) {
            m.entry(r.seed).or_insert(v);
        }
    }
    m
}

/// The runs grouped by task, then method (both sorted).
#[must_use]
pub fn by_task(runs: &[RunRecord]) -> BTreeMap<&str, BTreeMap<&str, Vec<&RunRecord>>> {
    let mut m: BTreeMap<&str, BTreeMap<&str, Vec<&RunRecord>>> = BTreeMap::new();
    for r in runs {
        m.entry(r.task.as_str()).or_default().entry(r.method.as_str()).or_default().push(r);
    }
    m
}
