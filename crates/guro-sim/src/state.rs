//! Full-state snapshots (`mjSTATE_INTEGRATION`) for planners and logs.
//!
//! `mjSTATE_INTEGRATION` holds everything `mj_step` reads: time, qpos, qvel, act, the
//! warm-start accelerations, controls, applied forces, mocap poses and user data. Restoring it
//! and stepping reproduces a trajectory bit for bit.

use mujoco_rs::prelude::*;

use crate::{Data, Result, SimError};

/// The state specification used everywhere in GuRO-rs.
pub const STATE_SPEC: u32 = MjtState::mjSTATE_INTEGRATION as u32;

/// Number of `f64` in a full integration state of `model`.
///
/// # Example
/// ```
/// use guro_sim::Task;
/// let task = guro_sim::make_task("flat", 0).unwrap();
/// assert!(guro_sim::state::state_size(task.model()) > 37);
/// ```
#[must_use]
pub fn state_size(model: &MjModel) -> usize {
    model.state_size(STATE_SPEC)
}

/// Copies the full integration state of `data` into `out` (resized to fit, no allocation once
/// `out` has the capacity).
///
/// # Example
/// ```
/// use guro_sim::Task;
/// let task = guro_sim::make_task("flat", 0).unwrap();
/// let data = guro_sim::new_data(task.model());
/// let mut s = Vec::new();
/// guro_sim::state::capture(&data, &mut s);
/// assert_eq!(s.len(), guro_sim::state::state_size(task.model()));
/// ```
pub fn capture(data: &Data, out: &mut Vec<f64>) {
    let n = state_size(data.model());
    out.resize(n, 0.0);
    data.read_state_into(STATE_SPEC, out);
}

/// Restores a state captured by [`capture`]; errors if its length does not fit the model.
///
/// # Example
/// ```
/// use guro_sim::Task;
/// let task = guro_sim::make_task("flat", 0).unwrap();
/// let mut data = guro_sim::new_data(task.model());
/// let mut s = Vec::new();
/// guro_sim::state::capture(&data, &mut s);
/// data.step();
/// guro_sim::state::restore(&mut data, &s).unwrap();
/// assert_eq!(data.time(), 0.0);
/// ```
pub fn restore(data: &mut Data, state: &[f64]) -> Result<()> {
    let expected = state_size(data.model());
    if state.len() != expected {
        return Err(SimError::StateSize { expected, got: state.len() });
    }
    data.set_state(state, STATE_SPEC).map_err(|_| SimError::StateSize { expected, got: state.len() })
}

/// How many times MuJoCo has flagged this `MjData` as numerically unstable (NaN/Inf/huge
/// accelerations, `mjWARN_BADQACC`). MuJoCo resets an unstable `MjData` to the model's
/// reference pose, so a change in this count means the trajectory broke off.
///
/// # Example
/// ```
/// use guro_sim::Task;
/// let task = guro_sim::make_task("flat", 0).unwrap();
/// let data = guro_sim::new_data(task.model());
/// assert_eq!(guro_sim::state::instabilities(&data), 0);
/// ```
#[must_use]
pub fn instabilities(data: &Data) -> i32 {
    data.warning()[MjtWarning::mjWARN_BADQACC as usize].number
}
