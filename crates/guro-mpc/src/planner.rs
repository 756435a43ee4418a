//! The planner interface (MJPC's `Planner`, cut to what GuRO uses): from a state, the action
//! to apply now and the predicted trajectory behind it. A planner sees its task only as
//! `&dyn Task`; Algorithm 1 only needs a [`Plan`], so any planner that returns one can be
//! GuRO's teacher. [`Mppi`](crate::Mppi) is the planner built here.

use guro_sim::Data;

use crate::{MpcError, Plan};

/// A model predictive planner.
///
/// # Example
/// ```
/// use guro_mpc::{Mppi, MppiConfig, Planner};
/// use guro_sim::{Task, World};
///
/// fn first_action(planner: &mut dyn Planner, world: &World) -> Result<Vec<f64>, guro_mpc::MpcError> {
///     Ok(planner.plan(world.data(), world.last_action())?.action.clone())
/// }
/// let task = guro_sim::make_task("flat", 0)?;
/// let mut mppi = Mppi::new(task.clone(), MppiConfig { samples: 8, horizon: 5, ..Default::default() })?;
/// let world = World::new(task.as_ref(), 0, 0);
/// assert_eq!(first_action(&mut mppi, &world)?.len(), task.act_dim());
/// assert_eq!(mppi.last_plan().costs.len(), 5);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub trait Planner {
    /// Plans from the state in `data`; `last_action` is the action applied in the previous
    /// control step. Called once per executed control step (a planner may warm-start from its
    /// previous plan).
    ///
    /// # Errors
    /// Inputs of the wrong size, or whatever stops the planner.
    fn plan(&mut self, data: &Data, last_action: &[f64]) -> Result<&Plan, MpcError>;

    /// Plans from `data` when `steps` control steps have passed since the last call (more
    /// than one when the planner runs beside a world that does not wait for it, as in
    /// [`RealtimePlanner`](crate::RealtimePlanner)); a planner that warm-starts shifts its
    /// previous plan by that much. The default ignores `steps` and calls [`Planner::plan`].
    ///
    /// # Errors
    /// As [`Planner::plan`].
    fn plan_after(&mut self, data: &Data, last_action: &[f64], steps: usize) -> Result<&Plan, MpcError> {
        let _ = steps;
        self.plan(data, last_action)
    }

    /// The plan of the last call to [`Planner::plan`].
    fn last_plan(&self) -> &Plan;

    /// Forgets the warm start, e.g. before a new episode.
    fn reset(&mut self);
}
