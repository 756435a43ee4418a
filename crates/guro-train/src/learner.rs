//! The seam between a learning algorithm and its run: [`Algorithm`] is what the run loop
//! ([`crate::run::run_loop`]) drives — GuRO's [`Trainer`](crate::Trainer) and the baselines
//! ([`crate::baselines::sac::Sac`], [`crate::baselines::trpo::Trpo`]) — and [`Report`] is what
//! the loop reads from one iteration's record.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use serde::Serialize;

use crate::algorithm::{Progress, Timers};
use crate::error::Result;
use crate::eval::{EvalLog, EvalSummary};

/// A learner: it collects experience, updates its policy, evaluates it and saves everything an
/// exact resume needs. The run loop owns the run folder, the log, the CSV and the schedule of
/// checkpoints.
pub trait Algorithm {
    /// One iteration's record: a row of `metrics.csv` and a `/train/scalars` message.
    type Record: Report;

    /// Runs the next iteration (`progress().iteration + 1`): collect, update and, when due,
    /// evaluate (logging evaluation episodes to `log`). Returns `None`, with nothing changed,
    /// when `stop` was raised before the iteration could finish (GuRO looks at it during its
    /// rollouts; the baselines, whose iterations interleave collecting and learning, before
    /// they start one, and the run loop after each).
    ///
    /// # Errors
    /// Whatever stops the iteration (planner, simulation or log errors).
    fn iteration(&mut self, stop: &AtomicBool, log: Option<EvalLog<'_>>) -> Result<Option<Self::Record>>;

    /// The counters of the run so far.
    fn progress(&self) -> &Progress;

    /// The counters, for the run loop's bookkeeping (wall time, log clock).
    fn progress_mut(&mut self) -> &mut Progress;

    /// Writes everything needed to resume exactly into the (new, empty) folder `dir`; returns
    /// the file of the policy there (what `guro eval --checkpoint` reads).
    ///
    /// # Errors
    /// I/O errors naming the file.
    fn save(&self, dir: &Path) -> Result<PathBuf>;

    /// Restores the state saved by [`Algorithm::save`] in `dir`.
    ///
    /// # Errors
    /// Missing, corrupt or foreign files, naming them.
    fn restore(&mut self, dir: &Path) -> Result<()>;

    /// Whether a spent budget may end the run after the current iteration (default: yes).
    /// Online-DT says no while it pretrains: its dataset's steps are spent before its first
    /// update, and a budget of the dataset's size means "pretrain, then stop".
    fn budget_may_end(&self) -> bool {
        true
    }
}

/// What the run loop reads from an iteration's record. The record's serialised fields are the
/// columns of `metrics.csv` (see [`guro_log::CsvTable`]).
pub trait Report: Serialize {
    /// The `metrics.csv` column drawn in `loss.png`.
    const LOSS_COLUMN: &'static str;
    /// The column of the behaviour episodes' mean return, drawn beside the evaluation's.
    const BEHAVIOUR_COLUMN: &'static str;
    /// What the behaviour episodes are, for the plot's legend.
    const BEHAVIOUR_LABEL: &'static str;

    /// A record with every optional part present, so that its fields name every column.
    fn template() -> Self;

    /// The evaluation of the policy acting alone, if one ran this iteration.
    fn evaluation(&self) -> Option<EvalSummary>;

    /// The training loss, for progress displays.
    fn loss(&self) -> f64;

    /// Mean reward per step of this iteration's behaviour episodes.
    fn behaviour_mean_reward(&self) -> f64;

    /// Sets the cumulative time split (the loop adds the wall time of checkpoints and logs).
    fn set_timers(&mut self, timers: Timers);
}
