//! What the Decision Transformer's output means: the full action (Algorithm 1 as written) or a
//! residual over the task's feedforward stepping pattern, the way MPPI plans it.

use guro_sim::Task;
use serde::{Deserialize, Serialize};

/// The DT's action space.
///
/// MPPI plans corrections to the task's feedforward ([`Task::prior_action`], the trot pattern on
/// flat, uneven and stairs; zero on the incline preset). With [`ActionSpace::Residual`] the DT
/// does the same: it learns MPPI's action minus the feedforward at that time, and what is
/// executed is feedforward + DT output (clamped to [−1, 1]). On a task without a feedforward
/// both spaces are the same. Not in the paper (residual policy learning, Silver et al. 2018).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionSpace {
    /// The DT outputs the joint-target action itself (default; the paper).
    #[default]
    Full,
    /// The DT outputs a correction to the task's feedforward.
    Residual,
}

impl ActionSpace {
    /// Turns `action`, applied at episode time `time` (s), into the DT's label in place.
    ///
    /// # Example
    /// ```
    /// use guro_train::ActionSpace;
    /// use guro_sim::Task;
    /// let task = guro_sim::make_task("flat", 0).unwrap();
    /// let mut prior = vec![0.0; 12];
    /// task.prior_action(0.3, &mut prior);
    /// let mut a = prior.clone();
    /// ActionSpace::Residual.label(task.as_ref(), 0.3, &mut a);
    /// assert!(a.iter().all(|v| v.abs() < 1e-12));
    /// ActionSpace::Residual.execute(task.as_ref(), 0.3, &mut a);
    /// assert_eq!(a, prior.iter().map(|p| p.clamp(-1.0, 1.0)).collect::<Vec<_>>());
    /// ```
    pub fn label(self, task: &dyn Task, time: f64, action: &mut [f64]) {
        if self == Self::Residual {
            let prior = prior(task, time);
            action.iter_mut().zip(&prior).for_each(|(a, p)| *a -= p);
        }
    }

    /// The action space a checkpoint was trained in, from its metadata (`full` when the
    /// checkpoint predates the setting).
    ///
    /// # Errors
    /// An `action_space` entry that is neither `full` nor `residual`.
    pub fn of_checkpoint(meta: &guro_dt::CheckpointMeta) -> Result<Self, serde_json::Error> {
        meta.extra.get("action_space").map_or(Ok(Self::Full), |v| serde_json::from_value(v.clone()))
    }

    /// Turns the DT's `output` at episode time `time` (s) into the action to execute, in place.
    pub fn execute(self, task: &dyn Task, time: f64, output: &mut [f64]) {
        if self == Self::Residual {
            let prior = prior(task, time);
            output.iter_mut().zip(&prior).for_each(|(a, p)| *a = (*a + p).clamp(-1.0, 1.0));
        }
    }
}

fn prior(task: &dyn Task, time: f64) -> Vec<f64> {
    let mut p = vec![0.0; task.act_dim()];
    task.prior_action(time, &mut p);
    p
}
