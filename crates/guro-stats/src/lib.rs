//! # guro-stats — the paper's evaluation over run folders
//!
//! GuRO's result is a comparison (the paper's Table I, its t-tests and Figures 2–4). This
//! crate reads the run folders that `guro train` and `guro experiment run` write, wherever
//! they were written, and produces it:
//!
//! - [`runs`]: finds run folders at any depth, with their method, task, seed, the conditions
//!   they ran under (refusing to compare runs that differ in anything but method and seed)
//!   and their `metrics.csv` curves;
//! - [`compare`]: [`welch`] (Welch's t, Welch–Satterthwaite df, two-sided p from statrs'
//!   Student t), [`cohens_d`] (pooled sd √((s₁² + s₂²)/2)) and a seeded percentile
//!   [`bootstrap_mean_difference`];
//! - [`report`]: Table I with the teacher and the free output as reference rows, the tests
//!   of one method against every other, as Markdown, CSV and JSON ([`StatsReport`]), also
//!   from published summary rows (`method,task,mean,sd,n`);
//! - [`figures`]: learning curves with ± sd bands over seeds.
//!
//! # Example
//! ```
//! use guro_stats::{StatsOptions, StatsReport};
//! let dir = tempfile::tempdir()?;
//! let csv = dir.path().join("table.csv");
//! std::fs::write(&csv, "method,task,mean,sd,n\nours,incline,-0.30,0.02,5\nsac,incline,-1.10,0.40,5\n")?;
//! let opts = StatsOptions { baseline: Some("ours".into()), ..StatsOptions::default() };
//! let report = StatsReport::from_summary_csv(&csv, &opts)?;
//! let t = &report.tests[0];
//! assert!(t.welch.unwrap().p < 0.05 && t.cohens_d > 2.0);
//! println!("{}", report.markdown());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod compare;
mod error;
pub mod figures;
pub mod report;
pub mod runs;

pub use compare::{Summary, Welch, bootstrap_mean_difference, cohens_d, welch};
pub use error::{Result, StatsError};
pub use report::{Cell, StatsOptions, StatsReport, TestRow};
pub use runs::{RunRecord, find_runs};
