//! One episode loop for every controller: [`run_episode`] steps a [`World`] under a
//! [`Controller`] until the episode ends, and tells each [`Observer`] (logs, recorders,
//! progress) what happened. Loggers and recorders plug in; they are not written into the loop.

use std::time::Instant;

use crate::task::{EpisodeMetrics, Task};
use crate::world::{StepOutcome, World};

/// A boxed error from a controller or an observer.
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Whatever chooses the actions of an episode: a scripted policy, a planner, a learned policy.
///
/// # Example
/// ```
/// use guro_sim::{BoxError, Controller, Task, World};
///
/// /// Holds the standing pose.
/// struct Stand;
/// impl Controller for Stand {
///     fn act(&mut self, _task: &dyn Task, _world: &mut World, action: &mut [f64]) -> Result<(), BoxError> {
///         action.fill(0.0);
///         Ok(())
///     }
/// }
/// let task = guro_sim::make_task("flat", 0)?;
/// let run = guro_sim::run_episode(task.as_ref(), 3, &mut Stand, &mut [])?;
/// assert!(!run.metrics.fell);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub trait Controller {
    /// Writes the action for the current state of `world` into `action` (`act_dim` values).
    /// `world` is mutable so that a controller may run `mj_forward` on it (which changes no
    /// state); it must not step it.
    ///
    /// # Errors
    /// Whatever stops the controller (e.g. a planner error); the episode ends with it.
    fn act(&mut self, task: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), BoxError>;

    /// Told the outcome of the step just taken with the last action (e.g. its reward, for a
    /// return-conditioned policy). Does nothing by default.
    fn after_step(&mut self, _outcome: &StepOutcome) {}
}

/// Watches an episode: logs, recorders, progress. `C` is the controller type, so an observer
/// may read what a particular controller exposes (e.g. a planner's last plan); observers that
/// need nothing from it implement `Observer<C>` for every `C: ?Sized`. Every method does
/// nothing by default.
pub trait Observer<C: ?Sized = dyn Controller> {
    /// The controller chose `action` for the current state of `world`; the step follows.
    ///
    /// # Errors
    /// Whatever stops the observer (e.g. a log write); the episode ends with it.
    fn before_step(
        &mut self,
        _task: &dyn Task,
        _world: &mut World,
        _controller: &C,
        _action: &[f64],
    ) -> Result<(), BoxError> {
        Ok(())
    }

    /// The episode ended with `metrics`; `world` holds its final state.
    ///
    /// # Errors
    /// Whatever stops the observer.
    fn episode_end(&mut self, _task: &dyn Task, _world: &World, _metrics: &EpisodeMetrics) -> Result<(), BoxError> {
        Ok(())
    }
}

/// What [`run_episode`] reports.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRun {
    /// The episode's metrics.
    pub metrics: EpisodeMetrics,
    /// Wall-clock time of each call to [`Controller::act`] (s).
    pub act_s: Vec<f64>,
    /// Wall-clock time spent stepping the simulation (s).
    pub step_s: f64,
}

/// Why an episode stopped before its end.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// The controller failed.
    #[error("the controller failed at step {step}")]
    Controller {
        /// Control step.
        step: usize,
        /// The controller's error.
        #[source]
        source: BoxError,
    },
    /// An observer failed.
    #[error("an episode observer failed at step {step}")]
    Observer {
        /// Control step.
        step: usize,
        /// The observer's error.
        #[source]
        source: BoxError,
    },
}

impl EpisodeError {
    /// The underlying error of the controller or observer.
    #[must_use]
    pub fn into_source(self) -> BoxError {
        match self {
            Self::Controller { source, .. } | Self::Observer { source, .. } => source,
        }
    }
}

/// Runs one episode of `task` from the start state of world seed `seed` (stream 0) under
/// `controller`, until a failure or the time limit, telling every observer of each step and
/// of the end. The world is not reset at the end, so observers see the final state.
///
/// # Errors
/// The first error of the controller or of an observer, with the step it happened at.
pub fn run_episode<C: Controller + ?Sized>(
    task: &dyn Task,
    seed: u64,
    controller: &mut C,
    observers: &mut [&mut dyn Observer<C>],
) -> Result<EpisodeRun, EpisodeError> {
    let mut world = World::new(task, seed, 0);
    let mut action = vec![0.0; task.act_dim()];
    let mut act_s = Vec::with_capacity(task.max_steps());
    let mut step_s = 0.0;
    loop {
        let step = world.episode_step();
        let t0 = Instant::now();
        controller.act(task, &mut world, &mut action).map_err(|source| EpisodeError::Controller { step, source })?;
        act_s.push(t0.elapsed().as_secs_f64());
        for o in observers.iter_mut() {
            o.before_step(task, &mut world, controller, &action)
                .map_err(|source| EpisodeError::Observer { step, source })?;
        }
        let t1 = Instant::now();
        let outcome = world.step_no_reset(task, &action);
        step_s += t1.elapsed().as_secs_f64();
        controller.after_step(&outcome);
        if let Some(metrics) = outcome.finished {
            for o in observers.iter_mut() {
                o.episode_end(task, &world, &metrics).map_err(|source| EpisodeError::Observer { step, source })?;
            }
            return Ok(EpisodeRun { metrics, act_s, step_s });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counts what it is told.
    #[derive(Default)]
    struct Count {
        steps: usize,
        ends: usize,
    }

    impl<C: ?Sized> Observer<C> for Count {
        fn before_step(&mut self, _: &dyn Task, _: &mut World, _: &C, _: &[f64]) -> Result<(), BoxError> {
            self.steps += 1;
            Ok(())
        }
        fn episode_end(&mut self, _: &dyn Task, _: &World, _: &EpisodeMetrics) -> Result<(), BoxError> {
            self.ends += 1;
            Ok(())
        }
    }

    /// Random actions from a seed, failing at step `fail_at`.
    struct Noisy {
        rng: crate::SimRng,
        fail_at: Option<usize>,
        rewards: Vec<f64>,
    }

    impl Controller for Noisy {
        fn act(&mut self, _: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), BoxError> {
            use rand::RngExt;
            if self.fail_at == Some(world.episode_step()) {
                return Err("broken".into());
            }
            action.iter_mut().for_each(|a| *a = self.rng.random_range(-0.3..=0.3));
            Ok(())
        }
        fn after_step(&mut self, outcome: &StepOutcome) {
            self.rewards.push(outcome.reward);
        }
    }

    fn noisy(fail_at: Option<usize>) -> Noisy {
        use rand::SeedableRng;
        Noisy { rng: crate::SimRng::seed_from_u64(9), fail_at, rewards: Vec::new() }
    }

    #[test]
    fn the_loop_matches_stepping_by_hand_and_tells_every_observer() {
        let mut cfg = crate::LocomotionConfig::preset("uneven", 0).unwrap();
        cfg.episode_seconds = 0.4;
        let task = crate::LocomotionTask::new(cfg, &crate::scene::RobotSource::Embedded).unwrap();
        let (mut a, mut b) = (Count::default(), Count::default());
        let mut c = noisy(None);
        let run = run_episode(&task, 5, &mut c, &mut [&mut a, &mut b]).unwrap();
        assert_eq!(run.metrics.length, 20);
        assert_eq!((a.steps, a.ends, b.steps, b.ends), (20, 1, 20, 1));
        assert_eq!(run.act_s.len(), 20);
        assert_eq!(c.rewards.len(), 20);
        assert!((c.rewards.iter().sum::<f64>() - run.metrics.return_).abs() < 1e-12);

        let mut by_hand = noisy(None);
        let mut world = World::new(&task, 5, 0);
        let mut action = vec![0.0; task.act_dim()];
        let metrics = loop {
            by_hand.act(&task, &mut world, &mut action).unwrap();
            if let Some(m) = world.step_no_reset(&task, &action).finished {
                break m;
            }
        };
        assert_eq!(metrics, run.metrics);
    }

    #[test]
    fn a_failing_controller_names_the_step() {
        let task = crate::make_task("flat", 0).unwrap();
        let e = run_episode(task.as_ref(), 0, &mut noisy(Some(3)), &mut []).unwrap_err();
        assert!(matches!(e, EpisodeError::Controller { step: 3, .. }), "{e}");
        assert_eq!(e.into_source().to_string(), "broken");
    }
}
