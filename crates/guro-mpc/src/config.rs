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

/// Friction cone of the planning model's contacts (MuJoCo's `opt.cone`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Cone {
    /// Pyramidal: four edges per contact, |f_t1| + |f_t2| ≤ μ f_n; the cheaper solve.
    Pyramidal,
    /// Elliptic: |f_t| ≤ μ f_n exactly (the simulation's own cone).
    Elliptic,
}

impl Cone {
    /// MuJoCo's value of `mjOption::cone` for this cone.
    ///
    /// # Example
    /// ```
    /// assert_eq!(guro_mpc::Cone::Pyramidal.mj_value(), 0);
    /// assert_eq!(guro_mpc::Cone::Elliptic.mj_value(), 1);
    /// ```
    #[must_use]
    pub fn mj_value(self) -> i32 {
        match self {
            Self::Pyramidal => 0,
            Self::Elliptic => 1,
        }
    }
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
    /// Also perturb every qpos dimension (integrated on the manifold) (default false: with 0.01
    /// per control step on positions the samples drift by centimetres over the horizon and the
    /// planner stops walking — see BENCHMARKS.md).
    pub process_noise_on_qpos: bool,
    /// Physics timestep of the planning model in s (default 0.01: two physics steps per control
    /// step; 0.02 is unstable with the AlienGo servos); `None` = the simulation's own timestep.
    pub planner_dt: Option<f64>,
    /// Constraint-solver iterations of the planning model (default 10; `None`: the model's own).
    /// With 4 the contact forces are unconverged and MPPI optimises the planning model's errors
    /// (flat: mean reward −0.92 at 4, −0.39 at 10; BENCHMARKS.md).
    pub planner_solver_iterations: Option<usize>,
    /// Friction cone of the planning model (default `None`: the model's own, elliptic for the
    /// AlienGo). A pyramidal cone makes a plan about 1.25× cheaper again on flat ground and
    /// plans about as well there and on uneven ground, but on the μ 0.3 incline every episode
    /// falls: its |f_t1| + |f_t2| ≤ μ f_n is a square inside the friction circle, and standing
    /// on the slope already takes 0.268 of the 0.3 (BENCHMARKS.md).
    pub planner_cone: Option<Cone>,
    /// Ratio of frictional to normal constraint impedance in the planning model (MuJoCo's
    /// `opt.impratio`; default 1, MuJoCo's own default; `None`: the model's own, 100 for the
    /// AlienGo). With 1 the planner's friction is softer than the simulation's, its contact
    /// solve converges in fewer iterations, and a plan costs about 1.5× less on flat ground
    /// (2× on uneven). Flat plans as well (mean reward per step −0.206 against −0.227 over
    /// seeds 0–4, −0.227 against −0.217 on five held-out seeds), uneven better (−0.34 against
    /// −0.44), and the incline holds as often (3 of 5 seeds; BENCHMARKS.md).
    pub planner_impratio: Option<f64>,
    /// Weight w_r of a cost on the planned correction to the task's feedforward:
    /// w_r · Σ_t mean_j r_{t,j}² is added to every sample's cost when ranking the samples (not
    /// to the reported stage costs). Default 10; 0 turns it off. Without it the nominal
    /// correction random-walks under the sampling noise — a teacher whose actions are not a
    /// function of the state (flat: 0.42 RMS away from the trot feedforward, mean reward
    /// −0.46; with 10: 0.12 and −0.21; BENCHMARKS.md). It is the control-cost term of
    /// information-theoretic MPPI (Williams et al. 2017) with the feedforward as the mean.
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
            process_noise_on_qpos: false,
            planner_dt: Some(0.01),
            planner_solver_iterations: Some(10),
            planner_cone: None,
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
        let bad = |field: &str, expected: &str| {
            Err(MpcError::InvalidConfig { field: field.into(), expected: expected.into() })
        };
        if self.samples < 1 {
            return bad("samples", "at least 1");
        }
        if self.horizon < 1 {
            return bad("horizon", "at least 1 control step");
        }
        if self.knots < 1 {
            return bad("knots", "at least 1");
        }
        if !(self.noise_std.is_finite() && self.noise_std >= 0.0) {
            return bad("noise_std", "a finite value ≥ 0");
        }
        if !(self.temperature.is_finite() && self.temperature > 0.0) {
            return bad("temperature", "a finite value > 0");
        }
        if self.iterations < 1 {
            return bad("iterations", "at least 1");
        }
        if !(self.anneal.is_finite() && self.anneal > 0.0 && self.anneal <= 1.0) {
            return bad("anneal", "a factor in (0, 1]");
        }
        if !(self.process_noise.is_finite() && self.process_noise >= 0.0) {
            return bad("process_noise", "a finite value ≥ 0");
        }
        if let Some(dt) = self.planner_dt
            && !(dt.is_finite() && dt > 0.0)
        {
            return bad("planner_dt", "a finite timestep > 0 s");
        }
        if !(self.residual_cost.is_finite() && self.residual_cost >= 0.0) {
            return bad("residual_cost", "a finite value ≥ 0");
        }
        if self.planner_solver_iterations == Some(0) {
            return bad("planner_solver_iterations", "at least 1");
        }
        if let Some(r) = self.planner_impratio
            && !(r.is_finite() && r > 0.0)
        {
            return bad("planner_impratio", "a finite ratio > 0");
        }
        Ok(())
    }
}
