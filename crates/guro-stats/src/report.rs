//! The comparison `guro stats` prints: Table I (mean ± sd per method and task, with the
//! teacher and the free output as reference rows) and the chosen method against every other
//! (Welch's t, Cohen's d, bootstrap interval), in Markdown, CSV and JSON.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::compare::{Summary, Welch, bootstrap_mean_difference, cohens_d, welch};
use crate::error::{Result, StatsError};
use crate::runs::{RunRecord, by_task, check_comparable, per_seed};

/// The method compared against the others when none is named and it is present.
pub const DEFAULT_BASELINE: &str = "ours-riemannian";

/// How to compare.
#[derive(Debug, Clone)]
pub struct StatsOptions {
    /// The `metrics.csv` column: each run's last value of it (higher is better).
    pub metric: String,
    /// The method compared against every other (default [`DEFAULT_BASELINE`], else the first).
    pub baseline: Option<String>,
    /// Bootstrap resamples.
    pub resamples: usize,
    /// Bootstrap seed.
    pub seed: u64,
}

impl Default for StatsOptions {
    fn default() -> Self {
        Self { metric: "eval_mean_reward".into(), baseline: None, resamples: 10_000, seed: 0 }
    }
}

/// One cell of Table I: a method (or reference) on a task.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Cell {
    /// Method (or reference) name.
    pub method: String,
    /// Task.
    pub task: String,
    /// Mean, sample sd and n over seeds.
    pub summary: Summary,
    /// (seed, value) of each run (empty for published summaries).
    pub values: Vec<(u64, f64)>,
    /// Mean environment steps the runs ended at (NaN where unknown).
    pub env_steps: f64,
    /// The best learner on its task (highest mean).
    pub best: bool,
    /// A reference row (the teacher, the free output), not a learner.
    pub reference: bool,
}

/// The chosen method against another on one task.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TestRow {
    /// Task.
    pub task: String,
    /// The chosen method.
    pub baseline: String,
    /// The method it is compared with.
    pub other: String,
    /// mean(baseline) − mean(other).
    pub mean_difference: f64,
    /// Welch's t-test (None when undefined: n < 2 or no spread).
    pub welch: Option<Welch>,
    /// Cohen's d (NaN when undefined).
    pub cohens_d: f64,
    /// 95 % percentile-bootstrap interval of the mean difference (run folders of at least 2
    /// seeds on each side only).
    pub ci95: Option<(f64, f64)>,
}

/// Everything `guro stats` reports.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StatsReport {
    /// The column compared.
    pub metric: String,
    /// The method compared against the others.
    pub baseline: String,
    /// Tasks (columns of Table I).
    pub tasks: Vec<String>,
    /// Learners (rows of Table I), in order of first appearance.
    pub methods: Vec<String>,
    /// Table I's learner cells.
    pub cells: Vec<Cell>,
    /// Its reference rows.
    pub references: Vec<Cell>,
    /// The tests.
    pub tests: Vec<TestRow>,
    /// What was left out and why (unfinished runs, runs without the metric).
    pub notes: Vec<String>,
}

/// The reference rows' columns in GuRO's `metrics.csv` and their names in Table I.
pub(crate) const REFERENCES: [(&str, &str); 2] = [
    ("eval_teacher_mean_reward", "teacher (MPPI)"),
    ("eval_free_mean_reward", "free (zero output of the action space)"),
];

impl StatsReport {
    /// Compares finished runs: each run's last value of the metric, grouped by task and method.
    /// Unfinished runs are left out (noted). The reference rows come from the runs that
    /// measured them (GuRO's `eval_teacher_mean_reward`, `eval_free_mean_reward`: the same
    /// held-out episodes of the same seed), one value per seed; only for `eval_mean_reward`.
    ///
    /// # Errors
    /// No finished run, a metric no run has, runs of one task that differ in anything but
    /// method and seed, an unknown baseline.
    pub fn from_runs(runs: &[RunRecord], opts: &StatsOptions) -> Result<Self> {
        let mut notes = Vec::new();
        let finished: Vec<RunRecord> = runs
            .iter()
            .filter(|r| {
                if !r.finished {
                    notes.push(format!("{} ('{}') is not finished and is left out", r.id(), r.dir.display()));
                }
                r.finished
            })
            .cloned()
            .collect();
        if finished.is_empty() {
            return Err(StatsError::msg(format!("no finished run to compare ({} found, none finished)", runs.len())));
        }
        if !finished.iter().any(|r| r.column(&opts.metric).is_some()) {
            return Err(StatsError::msg(format!(
                "no run has a column '{}' in its metrics.csv (e.g. eval_mean_reward, eval_mean_return, eval_success_rate)",
                opts.metric
            )));
        }
        let mut cells = Vec::new();
        let mut references = Vec::new();
        let mut methods: Vec<String> = Vec::new();
        for (task, by_method) in by_task(&finished) {
            let all: Vec<&RunRecord> = by_method.values().flatten().copied().collect();
            check_comparable(&all)?;
            for (method, rs) in &by_method {
                if !methods.iter().any(|m| m == method) {
                    methods.push((*method).to_string());
                }
                let mut seeds = BTreeSet::new();
                let mut values = Vec::new();
                let mut steps = Vec::new();
                for r in rs {
                    if !seeds.insert(r.seed) {
                        return Err(StatsError::msg(format!(
                            "two runs of {} with seed {} (one is '{}'); a comparison takes one run per seed",
                            r.id(),
                            r.seed,
                            r.dir.display()
                        )));
                    }
                    match r.last(&opts.metric) {
                        Some(v) => {
                            values.push((r.seed, v));
                            steps.push(r.last("env_steps").unwrap_or(f64::NAN));
                        }
                        None => notes.push(format!("{} has no value of '{}' and is left out", r.id(), opts.metric)),
                    }
                }
                if values.is_empty() {
                    continue;
                }
                let xs: Vec<f64> = values.iter().map(|v| v.1).collect();
                cells.push(Cell {
                    method: (*method).to_string(),
                    task: task.to_string(),
                    summary: Summary::of(&xs),
                    values,
                    env_steps: steps.iter().sum::<f64>() / steps.len() as f64,
                    best: false,
                    reference: false,
                });
            }
            if opts.metric == "eval_mean_reward" {
                for (column, name) in REFERENCES {
                    let per_seed = per_seed(&all, column);
                    if per_seed.is_empty() {
                        continue;
                    }
                    let xs: Vec<f64> = per_seed.values().copied().collect();
                    references.push(Cell {
                        method: name.into(),
                        task: task.to_string(),
                        summary: Summary::of(&xs),
                        values: per_seed.into_iter().collect(),
                        env_steps: f64::NAN,
                        best: false,
                        reference: true,
                    });
                }
            }
        }
        let tasks: Vec<String> = by_task(&finished).keys().map(|t| (*t).to_string()).collect();
        let samples = |c: &Cell| c.values.iter().map(|v| v.1).collect::<Vec<f64>>();
        Self::assemble(opts, tasks, methods, cells, references, notes, |a, b, seed| {
            // as Welch's test: a sample of one says nothing of its spread
            (a.values.len() >= 2 && b.values.len() >= 2)
                .then(|| bootstrap_mean_difference(&samples(a), &samples(b), opts.resamples, 0.95, seed))
                .flatten()
        })
    }

    /// Compares published summary rows: a CSV with the header `method,task,mean,sd,n` (any
    /// column order), e.g. a paper's own Table I, with the same tests (no bootstrap interval:
    /// it needs the samples).
    ///
    /// # Errors
    /// An unreadable file, a missing column, a bad number (naming the line), an unknown baseline.
    pub fn from_summary_csv(path: &Path, opts: &StatsOptions) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| StatsError::io(path, e))?;
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<String> =
            lines.next().unwrap_or_default().split(',').map(|h| h.trim().to_lowercase()).collect();
        let col = |name: &str| {
            header.iter().position(|h| h == name).ok_or_else(|| {
                StatsError::msg(format!("'{}' has no column '{name}' (expected method,task,mean,sd,n)", path.display()))
            })
        };
        let (cm, ct, cmean, csd, cn) = (col("method")?, col("task")?, col("mean")?, col("sd")?, col("n")?);
        let (mut cells, mut methods, mut tasks) = (Vec::new(), Vec::<String>::new(), Vec::<String>::new());
        for (i, line) in lines.enumerate() {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let bad = |what: &str| StatsError::msg(format!("'{}' line {}: {what}", path.display(), i + 2));
            let get = |c: usize| f.get(c).copied().ok_or_else(|| bad("too few cells"));
            let num = |c: usize| -> Result<f64> {
                let v: f64 = get(c)?.parse().map_err(|_| bad(&format!("'{}' is not a number", f[c])))?;
                if v.is_finite() { Ok(v) } else { Err(bad("a value is not finite")) }
            };
            let (method, task) = (get(cm)?.to_string(), get(ct)?.to_string());
            let sd = num(csd)?;
            let n: usize = get(cn)?.parse().map_err(|_| bad("n is not a whole number"))?;
            if sd < 0.0 || n == 0 {
                return Err(bad("sd must be ≥ 0 and n ≥ 1"));
            }
            if !methods.contains(&method) {
                methods.push(method.clone());
            }
            if !tasks.contains(&task) {
                tasks.push(task.clone());
            }
            cells.push(Cell {
                method,
                task,
                summary: Summary { mean: num(cmean)?, sd, n },
                values: Vec::new(),
                env_steps: f64::NAN,
                best: false,
                reference: false,
            });
        }
        if cells.is_empty() {
            return Err(StatsError::msg(format!("'{}' has no summary rows", path.display())));
        }
        Self::assemble(opts, tasks, methods, cells, Vec::new(), Vec::new(), |_, _, _| None)
    }

    /// Marks the best cells and runs the tests.
    fn assemble(
        opts: &StatsOptions,
        tasks: Vec<String>,
        methods: Vec<String>,
        mut cells: Vec<Cell>,
        references: Vec<Cell>,
        notes: Vec<String>,
        interval: impl Fn(&Cell, &Cell, u64) -> Option<(f64, f64)>,
    ) -> Result<Self> {
        let baseline = match &opts.baseline {
            Some(b) if methods.contains(b) => b.clone(),
            Some(b) => {
                return Err(StatsError::msg(format!(
                    "--baseline '{b}' is not one of the methods: {}",
                    methods.join(", ")
                )));
            }
            None => methods.iter().find(|m| *m == DEFAULT_BASELINE).unwrap_or(&methods[0]).clone(),
        };
        for t in &tasks {
            let best = cells
                .iter()
                .filter(|c| &c.task == t && c.summary.mean.is_finite())
                .map(|c| c.summary.mean)
                .fold(f64::NEG_INFINITY, f64::max);
            for c in cells.iter_mut().filter(|c| &c.task == t) {
                c.best = c.summary.mean == best;
            }
        }
        let mut tests = Vec::new();
        for (ti, t) in tasks.iter().enumerate() {
            let Some(b) = cells.iter().find(|c| &c.task == t && c.method == baseline) else { continue };
            for (mi, o) in cells.iter().filter(|c| &c.task == t && c.method != baseline).enumerate() {
                tests.push(TestRow {
                    task: t.clone(),
                    baseline: baseline.clone(),
                    other: o.method.clone(),
                    mean_difference: b.summary.mean - o.summary.mean,
                    welch: welch(&b.summary, &o.summary),
                    cohens_d: cohens_d(&b.summary, &o.summary),
                    ci95: interval(b, o, opts.seed.wrapping_add((ti * 1000 + mi) as u64)),
                });
            }
        }
        Ok(Self { metric: opts.metric.clone(), baseline, tasks, methods, cells, references, tests, notes })
    }

    /// The cell of `method` on `task`.
    #[must_use]
    pub fn cell(&self, method: &str, task: &str) -> Option<&Cell> {
        self.cells.iter().chain(&self.references).find(|c| c.method == method && c.task == task)
    }

    /// Table I and the tests as Markdown.
    #[must_use]
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "Table I — `{}`, mean ± sd over seeds (n), each run's last value; **best** per task (higher is better)\n",
            self.metric
        );
        let _ = writeln!(s, "| method | {} |", self.tasks.join(" | "));
        let _ = writeln!(s, "|---|{}", "---|".repeat(self.tasks.len()));
        let row = |s: &mut String, name: &str, reference: bool| {
            let cells: Vec<String> = self
                .tasks
                .iter()
                .map(|t| match self.cell(name, t) {
                    Some(c) => {
                        let v = format!("{} ({})", pm(&c.summary), c.summary.n);
                        if c.best { format!("**{v}**") } else { v }
                    }
                    None => "–".into(),
                })
                .collect();
            let label = if reference { format!("_{name}_") } else { name.to_string() };
            let _ = writeln!(s, "| {label} | {} |", cells.join(" | "));
        };
        for m in &self.methods {
            row(&mut s, m, false);
        }
        let refs: BTreeSet<&str> = self.references.iter().map(|c| c.method.as_str()).collect();
        for r in refs {
            row(&mut s, r, true);
        }
        if !self.tests.is_empty() {
            let _ = writeln!(
                s,
                "\n`{}` against each method — Δ = mean({0}) − mean(other); Welch's t (Welch–Satterthwaite df), two-sided p; Cohen's d (pooled sd √((s₁² + s₂²)/2)); 95 % bootstrap interval of Δ\n",
                self.baseline
            );
            let _ = writeln!(s, "| task | against | Δ | t | df | p | d | 95 % CI of Δ |");
            let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
            for t in &self.tests {
                let (tt, df, p) = t.welch.map_or(("–".into(), "–".into(), "–".into()), |w| {
                    (
                        format!("{:.2}", w.t),
                        format!("{:.1}", w.df),
                        if w.p < 0.001 { format!("{:.0e}", w.p) } else { format!("{:.3}", w.p) },
                    )
                });
                let ci = t.ci95.map_or("–".into(), |(lo, hi)| format!("[{}, {}]", num(lo), num(hi)));
                let d = if t.cohens_d.is_finite() { format!("{:.2}", t.cohens_d) } else { "–".into() };
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {tt} | {df} | {p} | {d} | {ci} |",
                    t.task,
                    t.other,
                    num(t.mean_difference)
                );
            }
        }
        for n in &self.notes {
            let _ = writeln!(s, "\nNote: {n}");
        }
        s
    }

    /// Table I as CSV: `method,task,mean,sd,n,best,reference` (the format `--summary` reads).
    #[must_use]
    pub fn table_csv(&self) -> String {
        let mut s = String::from("method,task,mean,sd,n,best,reference\n");
        for c in self.cells.iter().chain(&self.references) {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{}",
                c.method, c.task, c.summary.mean, c.summary.sd, c.summary.n, c.best, c.reference
            );
        }
        s
    }

    /// The tests as CSV.
    #[must_use]
    pub fn tests_csv(&self) -> String {
        let mut s = String::from("task,baseline,other,mean_difference,t,df,p,cohens_d,ci95_low,ci95_high\n");
        let o = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        for t in &self.tests {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{}",
                t.task,
                t.baseline,
                t.other,
                t.mean_difference,
                o(t.welch.map(|w| w.t)),
                o(t.welch.map(|w| w.df)),
                o(t.welch.map(|w| w.p)),
                if t.cohens_d.is_finite() { t.cohens_d.to_string() } else { String::new() },
                o(t.ci95.map(|c| c.0)),
                o(t.ci95.map(|c| c.1)),
            );
        }
        s
    }
}

/// A number with 3 decimals (4 below 0.1 in magnitude).
fn num(v: f64) -> String {
    if !v.is_finite() {
        "–".into()
    } else if v.abs() < 0.1 && v != 0.0 {
        format!("{v:.4}")
    } else {
        format!("{v:.3}")
    }
}

/// "mean ± sd".
fn pm(s: &Summary) -> String {
    if s.sd.is_finite() { format!("{} ± {}", num(s.mean), num(s.sd)) } else { num(s.mean) }
}
