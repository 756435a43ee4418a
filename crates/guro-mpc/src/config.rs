//! MPPI settings, with their defaults and validation.

use serde::{Deserialize, Serialize};

use crate::MpcError;

/// How the exploration noise is interpolated between knots over the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// Piecewise constant (each knot holds until the next).
    Zero,
    /// Piecewise linear.
    Linear,
    /// Cubic Hermite (Catmull–Rom tangents), as MJPC's cubic splines.
    Cubic,
}

/// MPPI configuration, with each field's default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MppiConfig {
    /// Sampled control sequences per iteration, the nominal included (default 64).
    pub samples: usize,
    /// Horizon in control steps (default 25, the paper's value).
    pub horizon: usize,
    /// Spline knots of the exploration noise over the horizon (default 6); capped at the horizon.
    pub knots: usize,
    /// Interpolation between knots (default cubic).
    pub interpolation: Interpolation,
    /// Exploration noise standard deviation σ, in action units (default 0.3, i.e. 0.15 rad on
    /// the joint targets).
    pub noise_std: f64,
    /// Temperature λ of the importance weights exp(−(S − S_min)/λ) (default 0.1).
    pub temperature: f64,
    /// Multiply λ by the spread of the sample costs, median − best (a scale-free temperature,
    /// robust to a few catastrophic samples) (default true).
    pub normalize_temperature: bool,
    /// Refinement iterations per control step (default 1); iteration i uses σ·anneal^i (DIAL-MPC).
    pub iterations: usize,
    /// Noise factor between refinement iterations (default 0.5).
    pub anneal: f64,
    /// Standard deviation of the process noise added to every qvel dimension of the planning
    /// model after each control step (default 0.01, the paper's model uncertainty; 0 = off).
    pub process_noise: f64,
    /// Physics timestep of the planning model in s (default 0.01: two physics steps per control
    /// step; 0.02 is unstable with the AlienGo servos); `None` = the simulation's own timestep.
    pub planner_dt: Option<f64>,
    /// Constraint-solver iterations of the planning model (default 10; `None`: the model's own).
    /// Fewer leave the contact forces unconverged, and MPPI then optimises the planning
    /// model's errors.
    pub planner_solver_iterations: Option<usize>,
    /// Ratio of frictional to normal constraint impedance in the planning model (MuJoCo's
    /// `opt.impratio`; default 1, MuJoCo's own default; `None`: the model's own, 100 for the
    /// AlienGo). With 1 the planner's friction is softer than the simulation's and its contact
    /// solve converges in fewer iterations, so a plan is cheaper.
    pub planner_impratio: Option<f64>,
    /// Weight w_r of a cost on the planned correction to the task's feedforward:
    /// w_r · Σ_t mean_j r_{t,j}² is added to every sample's cost when ranking the samples (not
    /// to the reported stage costs). Default 10; 0 turns it off. Without it the nominal
    /// correction random-walks under the sampling noise, and the teacher's actions are not a
    /// function of the state. It is the control-cost term of information-theoretic MPPI
    /// (Williams et al. 2017) with the feedforward as the mean.
    pub residual_cost: f64,
    /// Seed of the sampling and process noise (default 0).
    pub seed: u64,
}

impl Default for MppiConfig {
    fn default() -> Self {
        Self {
            samples: 64,
            horizon: 25,
            knots: 6,
            interpolation: Interpolation::Cubic,
            noise_std: 0.3,
            temperature: 0.1,
            normalize_temperature: true,
            iterations: 1,
            anneal: 0.5,
            process_noise: 0.01,
            planner_dt: Some(0.01),
            planner_solver_iterations: Some(10),
            planner_impratio: Some(1.0),
            residual_cost: 10.0,
            seed: 0,
        }
    }
}

impl MppiConfig {
    /// Checks every value.
    ///
    /// # Errors
    /// [`MpcError::InvalidConfig`] naming the field and what was expected.
    ///
    /// # Example
    /// ```
    /// let mut c = guro_mpc::MppiConfig::default();
    /// assert!(c.validate().is_ok());
    /// c.samples = 0;
    /// assert!(c.validate().unwrap_err().to_string().contains("samples"));
    /// ```
    pub fn validate(&self) -> Result<(), MpcError> {
        use guro_sim::check;
        let key = |field: &str, r: Result<(), check::Expected>| {
            r.map_err(|expected| MpcError::InvalidConfig { field: field.into(), expected: expected.into() })
        };
        key("samples", check::count(self.samples))?;
        key("horizon", check::count(self.horizon))?;
        key("knots", check::count(self.knots))?;
        key("noise_std", check::non_negative(self.noise_std))?;
        key("temperature", check::positive(self.temperature))?;
        key("iterations", check::count(self.iterations))?;
        key("anneal", check::positive(self.anneal))?;
        key("anneal", check::within(self.anneal, 0.0, 1.0, "a factor in (0, 1]"))?;
        key("process_noise", check::non_negative(self.process_noise))?;
        if let Some(dt) = self.planner_dt {
            key("planner_dt", check::positive(dt))?;
        }
        key("residual_cost", check::non_negative(self.residual_cost))?;
        if let Some(n) = self.planner_solver_iterations {
            key("planner_solver_iterations", check::count(n))?;
        }
        if let Some(r) = self.planner_impratio {
            key("planner_impratio", check::positive(r))?;
        }
        Ok(())
    }
}
