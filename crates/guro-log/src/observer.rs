//! A [`RunLog`] as an episode observer: plug [`EpisodeLog`] into [`guro_sim::run_episode`].

use guro_sim::{BoxError, EpisodeMetrics, Observer, Task, World};
use serde_json::Value;

use crate::writer::{Level, RunLog};

/// Logs one episode into a [`RunLog`] while it runs: `/sim/state` and `/tf` at every control
/// step, then the final state, `/episode` (the metrics with `extra` merged in) and a `/log`
/// line at the end, and flushes the log ([`RunLog::flush`]) so the episode survives a kill.
///
/// # Example
/// ```
/// use guro_log::{EpisodeLog, RunLog, RunMeta};
/// use guro_sim::Task;
///
/// let task = guro_sim::make_task("flat", 0)?;
/// let mut mppi = guro_mpc::Mppi::new(task.clone(), guro_mpc::MppiConfig { samples: 4, horizon: 3, ..Default::default() })?;
/// let dir = tempfile::tempdir()?;
/// let meta = RunMeta { command: "example".into(), task: "flat".into(), seed: 0, config: serde_json::json!({}) };
/// let mut log = RunLog::create(&dir.path().join("mppi.mcap"), task.as_ref(), &meta)?;
/// let mut task_short = guro_sim::LocomotionConfig::preset("flat", 0)?;
/// task_short.episode_seconds = 0.1;
/// let short = guro_sim::LocomotionTask::new(task_short, &guro_sim::scene::RobotSource::Embedded)?;
/// let mut observer = EpisodeLog::new(&mut log, 0, serde_json::json!({ "controller": "mppi" }));
/// let run = guro_sim::run_episode(&short, 0, &mut mppi, &mut [&mut observer])?;
/// assert_eq!(run.metrics.length, 5);
/// log.finish()?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct EpisodeLog<'a> {
    log: &'a mut RunLog,
    episode: u64,
    extra: Value,
    scratch: Vec<f64>,
    end_ns: Option<u64>,
}

impl<'a> EpisodeLog<'a> {
    /// Logs episode number `episode` into `log`; `extra` (a JSON object) is added to its
    /// `/episode` message.
    #[must_use]
    pub fn new(log: &'a mut RunLog, episode: u64, extra: Value) -> Self {
        Self { log, episode, extra, scratch: Vec::new(), end_ns: None }
    }

    /// The log, e.g. to write a topic of one's own between steps.
    pub fn log(&mut self) -> &mut RunLog {
        self.log
    }

    /// Log time (ns, before the log's time offset) of the episode's final state, once it ended.
    #[must_use]
    pub fn end_ns(&self) -> Option<u64> {
        self.end_ns
    }
}

impl<C: ?Sized> Observer<C> for EpisodeLog<'_> {
    fn before_step(&mut self, task: &dyn Task, world: &mut World, _: &C, action: &[f64]) -> Result<(), BoxError> {
        self.log.control_step(task, world, action, &mut self.scratch, self.episode)?;
        Ok(())
    }

    fn episode_end(&mut self, _: &dyn Task, world: &World, metrics: &EpisodeMetrics) -> Result<(), BoxError> {
        let t_ns = self.log.final_state(world, &mut self.scratch, self.episode)?;
        self.log.episode(t_ns, self.episode, metrics, self.extra.clone())?;
        let level = if metrics.fell { Level::Warning } else { Level::Info };
        self.log.log(t_ns, level, &format!("episode {} ended: {metrics:?}", self.episode))?;
        self.log.flush()?;
        self.end_ns = Some(t_ns);
        Ok(())
    }
}
