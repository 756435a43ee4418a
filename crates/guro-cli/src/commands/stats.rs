//! `guro stats`: Table I, the tests and the figures from run folders (`guro_stats`), or the
//! tests from published summary rows.

use anyhow::{Context, Result};
use guro_stats::{StatsOptions, StatsReport};

use crate::cli::StatsArgs;
use crate::report;

/// Runs `guro stats`.
///
/// # Errors
/// Unreadable or incomparable runs, a bad summary file, an unwritable report folder.
pub fn run(args: &StatsArgs) -> Result<()> {
    let opts = StatsOptions {
        metric: args.metric.clone(),
        baseline: args.baseline.clone(),
        resamples: args.resamples as usize,
        seed: args.seed,
    };
    let (report, runs) = match &args.summary {
        Some(csv) => (StatsReport::from_summary_csv(csv, &opts)?, Vec::new()),
        None => {
            let runs = guro_stats::find_runs(&args.dirs)?;
            if runs.is_empty() {
                anyhow::bail!(
                    "no run folders (folders with run.json and metrics.csv) under {}",
                    args.dirs.iter().map(|d| format!("'{}'", d.display())).collect::<Vec<_>>().join(", ")
                );
            }
            (StatsReport::from_runs(&runs, &opts)?, runs)
        }
    };
    let md = report.markdown();
    let mut written = Vec::new();
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("cannot create the report folder '{}'", out.display()))?;
        for (name, text) in [
            ("table.md", md.clone()),
            ("table.csv", report.table_csv()),
            ("tests.csv", report.tests_csv()),
            ("stats.json", serde_json::to_string_pretty(&report)?),
        ] {
            let p = out.join(name);
            guro_log::write_atomic(&p, text.as_bytes())?;
            written.push(p);
        }
        if !runs.is_empty() {
            written.extend(guro_stats::figures::draw(&runs, &opts.metric, out)?);
        }
    }
    let human = if written.is_empty() {
        md
    } else {
        format!("{md}\nwrote {}", written.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))
    };
    report::emit(&human, &report, args.json)
}
