//! The AlienGo locomotion tasks of the paper: `flat`, `uneven`, `stairs`, `incline`.
//!
//! One struct, [`LocomotionTask`], plays all four: they differ only in data
//! ([`LocomotionConfig`]: terrain, command, success distance, cost weights).
//!
//! # Observation layout (stable; `obs_dim` = 50, or 71 with the height scan)
//!
//! | index | content | unit |
//! |---|---|---|
//! | 0..3 | base linear velocity, body frame | m/s |
//! | 3..6 | base angular velocity, body frame | rad/s |
//! | 6..9 | gravity direction in the body frame (projected gravity) | 1 |
//! | 9..12 | command: vx, vy, yaw rate | m/s, m/s, rad/s |
//! | 12..24 | q − q_home, action order | rad |
//! | 24..36 | q̇, action order | rad/s |
//! | 36..48 | last action | 1 |
//! | 48..50 | gait clock: sin and cos of 2π · (t · `gait.frequency`) — the phase of the gait the cost and the feedforward follow | 1 |
//! | 50..71 | height scan (terrain tasks): for 7 × 3 points ahead of / around the trunk in its yaw frame (x ∈ {−0.3 … 0.6} step 0.15 m, y ∈ {−0.15, 0, 0.15} m), `base_z − h(point) − 0.425`, clipped to ±1 | m |
//!
//! # Stage cost ℓ (reward r = −ℓ)
//!
//! ℓ = w_vx (v_x − v_x*)² + w_vy (v_y − v_y*)² + w_yaw (ω_z − ω_z*)² + w_ψ · 2(1 − cos ψ)
//!   + w_h (h − h*)² + w_up (g_x² + g_y²) + w_q ‖q − q_home‖²
//!   + w_τ Σ (τ_i / τ_max,i)² + w_Δa ‖a_t − a_{t−1}‖² + w_slip Σ_stance feet ‖v_f,xy‖²
//!   + w_bal ‖c_xy + v_xy √(h/g) − mean foot_xy‖²
//!   + w_gait Σ_feet (z_f − z_f*(t))²
//!   + w_fall · 1\[terminated\]
//!
//! with body-frame velocities v, ω; ψ the trunk's heading (yaw) away from the task direction
//! (+x: up the slope, towards the stairs); h the trunk height over the terrain under it; g the
//! projected gravity; z_f the clearance of each foot over the terrain (over the highest point
//! within `gait.clearance_lookahead` ahead of it, [`LocomotionTask::gait_clearance`]) and z_f* a periodic
//! pattern ([`GaitConfig`]; default a trot: feet FR+RL and FL+RR alternate, each foot rises by
//! `gait.amplitude` in a half-sine during the swing part of each cycle). Weights are in
//! [`CostWeights`].
//!
//! # Feedforward gait
//!
//! [`Task::prior_action`] is the stepping pattern a planner adds its corrections to
//! ([`GaitPrior`]; default the Cartesian trot of [`LocomotionTask::trot_feet`], on the same
//! clock and phases as z_f*). It is not part of the observation or the reward.

use std::sync::Arc;

use mujoco_rs::prelude::*;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::leg;
use crate::robot::{HOME_HEIGHT, HOME_POSE, NUM_JOINTS, RobotIndex};
use crate::scene::{self, RobotSource};
use crate::task::{Data, SimRng, Task};
use crate::terrain::{Terrain, TerrainConfig, TerrainKind};
use crate::{Result, SimError};

/// The names of the built-in tasks.
pub const TASK_NAMES: [&str; 4] = ["flat", "uneven", "stairs", "incline"];

/// Height-scan grid (in the trunk's yaw frame).
/// Terrain samples along [`GaitConfig::clearance_lookahead`], evenly spaced: 2 cm apart at the
/// stairs' 0.08 m, so no riser is skipped for lookaheads up to four times the shortest tread.
const LOOKAHEAD_POINTS: usize = 4;
const SCAN_X: [f64; 7] = [-0.3, -0.15, 0.0, 0.15, 0.3, 0.45, 0.6];
const SCAN_Y: [f64; 3] = [-0.15, 0.0, 0.15];
/// Number of height-scan values.
pub const SCAN_POINTS: usize = SCAN_X.len() * SCAN_Y.len();
/// Observation size without the height scan.
pub const PROPRIO_DIM: usize = 50;

/// Velocity command (body frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Command {
    /// Forward velocity (m/s).
    pub vx: f64,
    /// Lateral velocity (m/s).
    pub vy: f64,
    /// Yaw rate (rad/s).
    pub yaw_rate: f64,
}

impl Default for Command {
    fn default() -> Self {
        Self { vx: 0.5, vy: 0.0, yaw_rate: 0.0 }
    }
}

/// Weights of the stage cost ℓ (see the [module docs](self) for the formula).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CostWeights {
    /// w_vx, forward-velocity tracking. Default 5.0.
    pub forward_velocity: f64,
    /// w_vy, lateral velocity. Default 1.0.
    pub lateral_velocity: f64,
    /// w_yaw, yaw-rate tracking. Default 0.5.
    pub yaw_rate: f64,
    /// w_ψ, heading: 2(1 − cos ψ) ≈ ψ² for the trunk's yaw ψ away from the task direction
    /// (without it a planner may turn round and walk *down* the incline at the commanded
    /// body-frame speed). Default 2.
    pub heading: f64,
    /// w_h, trunk height over terrain. Default 20.
    pub height: f64,
    /// h*, target trunk height over terrain (m). Default 0.40.
    pub target_height: f64,
    /// w_up, uprightness. Default 5.
    pub upright: f64,
    /// w_q, posture (joint angles near the standing pose). Default 0.05.
    pub posture: f64,
    /// w_τ, joint effort. Default 0.02.
    pub effort: f64,
    /// w_Δa, action rate. Default 0.05.
    pub action_rate: f64,
    /// w_bal, balance (MJPC): squared horizontal distance between the capture point
    /// (trunk position + velocity·√(h/g)) and the mean foot position. Default 0 (off).
    pub balance: f64,
    /// w_slip, horizontal speed of feet touching the ground (stance feet should not skate).
    /// Default 0 (off): in a first sweep it made MPPI faster on flat ground but less stable,
    /// see BENCHMARKS.md.
    pub foot_slip: f64,
    /// w_gait, foot-height tracking of the trot pattern. Default 60 (weaker gait shaping
    /// leaves MPPI with 64 samples shuffling in place; see BENCHMARKS.md).
    pub gait: f64,
    /// w_fall, paid in every step that ends in a failure state. Default 50.
    pub fall: f64,
}

impl Default for CostWeights {
    fn default() -> Self {
        Self {
            forward_velocity: 5.0,
            lateral_velocity: 1.0,
            yaw_rate: 0.5,
            heading: 2.0,
            height: 20.0,
            target_height: 0.40,
            upright: 5.0,
            posture: 0.05,
            effort: 0.02,
            action_rate: 0.05,
            foot_slip: 0.0,
            balance: 0.0,
            gait: 60.0,
            fall: 50.0,
        }
    }
}

/// The trot pattern the gait term tracks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaitConfig {
    /// Cycles per second. Default 2.0.
    pub frequency: f64,
    /// Fraction of a cycle a foot is on the ground (MJPC's duty ratio). Default 0.75: each
    /// diagonal pair is down three quarters of the cycle, so all four feet are down half the time
    /// (MJPC's 0.45 has flight phases, which the open-loop trot prior cannot stabilise).
    pub duty: f64,
    /// Phase offset of each foot in the cycle, [`crate::robot::LEGS`] order (FR, FL, RR, RL).
    /// Default `[0, 0.5, 0.5, 0]`: a trot (diagonal pairs); with a duty above 0.75,
    /// `[0.75, 0.25, 0.5, 0]` lifts one foot at a time (FR, RR, FL, RL).
    pub offsets: [f64; 4],
    /// Swing foot clearance at mid-swing (m). Default 0.03.
    pub amplitude: f64,
    /// How far ahead of each foot, along the task's forward direction, the gait term looks for
    /// the terrain its clearance is measured from (m): the clearance is over the highest point
    /// within this distance ([`LocomotionTask::gait_clearance`]). Default 0 (the terrain under
    /// the foot); `stairs` uses 0.08, so a foot in front of a riser is asked to clear the
    /// tread above it instead of being held down to the tread it is on (BENCHMARKS.md).
    pub clearance_lookahead: f64,
    /// Feedforward stepping pattern ([`Task::prior_action`]) that MPPI plans corrections to.
    /// Default `trot`: with it MPPI walks faster and steadier on every task (BENCHMARKS.md).
    pub prior: GaitPrior,
    /// `joint` prior: calf flexion at mid-swing, in action units (× action_scale rad). Default 0.6.
    pub prior_calf: f64,
    /// `joint` prior: thigh flexion at mid-swing, in action units. Default 0.3.
    pub prior_thigh: f64,
    /// `trot` prior: foot lift at mid-swing in the hip frame (m). Default 0.06 (the servos lag,
    /// so the real clearance is about half).
    pub prior_swing_height: f64,
    /// `trot` prior: factor on the stance sweep, which is otherwise exactly the commanded
    /// speed times the stance time. Default 1; `stairs` uses 1.5: the servos lag, so the feet
    /// travel less than they are commanded to, and on the stairs the gait fell behind the
    /// 0.4 m/s that success needs (BENCHMARKS.md).
    pub prior_stride_scale: f64,
    /// `trot` prior: fraction of the swing spent rising to full height (and, mirrored,
    /// descending): the lift is `prior_swing_height · min(1, sin(πs) / sin(π·rise))` over the
    /// swing phase s ∈ [0, 1]. Default 0.5 (a plain half-sine); smaller values give a flat-topped
    /// swing that clears a step before moving over it.
    pub prior_swing_rise: f64,
}

impl Default for GaitConfig {
    fn default() -> Self {
        Self {
            frequency: 2.0,
            duty: 0.75,
            offsets: [0.0, 0.5, 0.5, 0.0],
            amplitude: 0.03,
            clearance_lookahead: 0.0,
            prior: GaitPrior::Trot,
            prior_calf: 0.6,
            prior_thigh: 0.3,
            prior_swing_height: 0.06,
            prior_stride_scale: 1.0,
            prior_swing_rise: 0.5,
        }
    }
}

/// The feedforward stepping pattern of [`GaitConfig::prior`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GaitPrior {
    /// No feedforward: MPPI plans the joint targets from zero (the standing pose).
    None,
    /// Joint space: each swing leg flexes thigh and calf by `prior_thigh`, `prior_calf` ×
    /// the swing profile.
    Joint,
    /// Cartesian trot: in each hip's sagittal plane the stance foot sweeps backwards by one
    /// stride (command v_x × stance time) while the swing foot returns on a raised arc; joint
    /// targets by two-link inverse kinematics.
    Trot,
}

/// Failure conditions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerminationConfig {
    /// Largest trunk tilt from vertical (degrees). Default 60.
    pub max_tilt_deg: f64,
    /// Lowest trunk height over the terrain (m). Default 0.2.
    pub min_height: f64,
    /// End the episode when the trunk, a hip or a thigh touches the ground. Default true.
    pub body_contact: bool,
}

impl Default for TerminationConfig {
    fn default() -> Self {
        Self { max_tilt_deg: 60.0, min_height: 0.2, body_contact: true }
    }
}

/// Reset distribution around the `home` keyframe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ResetConfig {
    /// Joint angles are home + U(−joint_noise, joint_noise) (rad). Default 0.05.
    pub joint_noise: f64,
    /// Joint velocities are U(−joint_vel_noise, joint_vel_noise) (rad/s). Default 0.1.
    pub joint_vel_noise: f64,
    /// Initial yaw is U(−yaw_noise, yaw_noise) (rad). Default 0.05.
    pub yaw_noise: f64,
}

impl Default for ResetConfig {
    fn default() -> Self {
        Self { joint_noise: 0.05, joint_vel_noise: 0.1, yaw_noise: 0.05 }
    }
}

/// Everything that defines a locomotion task. Defaults are the `flat` task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocomotionConfig {
    /// Task name (used in logs and run names).
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Terrain.
    pub terrain: TerrainConfig,
    /// Velocity command.
    pub command: Command,
    /// Episode length (s). Default 10.
    pub episode_seconds: f64,
    /// Control period (s). Default 0.02 (50 Hz).
    pub ctrl_dt: f64,
    /// Physics timestep (s). Default 0.004 (5 substeps).
    pub sim_dt: f64,
    /// Joint target offset per unit action (rad): q* = q_home + action_scale · a. Default 0.5.
    pub action_scale: f64,
    /// Distance along the task direction that counts as success (m). Default 3.
    pub success_distance: f64,
    /// Append the height scan to the observation. Default false (flat).
    pub height_scan: bool,
    /// Stage cost weights.
    pub cost: CostWeights,
    /// Trot pattern for the gait term.
    pub gait: GaitConfig,
    /// Failure conditions.
    pub termination: TerminationConfig,
    /// Reset distribution.
    pub reset: ResetConfig,
}

impl Default for LocomotionConfig {
    fn default() -> Self {
        Self {
            name: "flat".into(),
            description: "flat ground, friction 1.0, walk forward at 0.5 m/s (sanity task)".into(),
            terrain: TerrainConfig::default(),
            command: Command::default(),
            episode_seconds: 10.0,
            ctrl_dt: 0.02,
            sim_dt: 0.004,
            action_scale: 0.5,
            success_distance: 3.0,
            height_scan: false,
            cost: CostWeights::default(),
            gait: GaitConfig::default(),
            termination: TerminationConfig::default(),
            reset: ResetConfig::default(),
        }
    }
}

impl LocomotionConfig {
    /// The preset of a built-in task (see [`TASK_NAMES`]); `seed` seeds random terrain.
    ///
    /// # Errors
    /// [`SimError::UnknownTask`] listing the valid names.
    ///
    /// # Example
    /// ```
    /// let c = guro_sim::LocomotionConfig::preset("incline", 0).unwrap();
    /// assert_eq!(c.terrain.friction, 0.3);
    /// assert!(guro_sim::LocomotionConfig::preset("moon", 0).is_err());
    /// ```
    pub fn preset(name: &str, seed: u64) -> Result<Self> {
        let base = Self::default();
        let cfg = match name {
            "flat" => base,
            "uneven" => Self {
                name: "uneven".into(),
                description: "seeded heightfield, relief up to 6 cm at 0.2 m scale, friction 1.0, 0.5 m/s".into(),
                terrain: TerrainConfig { kind: TerrainKind::Heightfield, seed, ..Default::default() },
                height_scan: true,
                ..base
            },
            "stairs" => {
                let terrain = TerrainConfig { kind: TerrainKind::Stairs, ..Default::default() };
                Self {
                    name: "stairs".into(),
                    description: "8 steps, tread 0.30 m, riser 0.10 m, platform on top; 0.4 m/s".into(),
                    success_distance: terrain.first_step + terrain.steps as f64 * terrain.tread,
                    terrain,
                    command: Command { vx: 0.4, ..Default::default() },
                    height_scan: true,
                    // the gait term measures clearance from the tread ahead, the feet swing
                    // higher and the prior's stride is longer: the blind 6 cm / 3 cm trot
                    // stubs its toes on the risers (BENCHMARKS.md, "stairs")
                    gait: GaitConfig {
                        clearance_lookahead: 0.08,
                        amplitude: 0.06,
                        prior_swing_height: 0.12,
                        prior_stride_scale: 1.5,
                        ..base.gait
                    },
                    ..base
                }
            }
            "incline" => Self {
                name: "incline".into(),
                description: "plane pitched 15°, friction 0.3 (floor and feet), 0.4 m/s up-slope".into(),
                terrain: TerrainConfig { kind: TerrainKind::Incline, friction: 0.3, ..Default::default() },
                command: Command { vx: 0.4, ..Default::default() },
                success_distance: 2.0,
                height_scan: true,
                // On μ 0.3 every open-loop stepping pattern slides (the margin over tan 15° is
                // 12 %); only a force-controlled crawl (guro_mpc::crawl) steps without sliding.
                // So: no trot prior, and a stance-foot slip penalty that makes MPPI hold its
                // ground instead of pushing its feet into a slide (BENCHMARKS.md).
                cost: CostWeights { foot_slip: 5.0, ..base.cost },
                gait: GaitConfig { prior: GaitPrior::None, ..base.gait },
                ..base
            },
            other => return Err(SimError::UnknownTask { name: other.to_string() }),
        };
        Ok(cfg)
    }

    fn validate(&self) -> Result<usize> {
        let bad = |key: &str, message: &str| SimError::InvalidConfig { key: key.into(), message: message.into() };
        let pos =
            |key: &str, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { Err(bad(key, "a finite value > 0")) };
        let nonneg =
            |key: &str, v: f64| if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(bad(key, "a finite value ≥ 0")) };
        pos("episode_seconds", self.episode_seconds)?;
        pos("ctrl_dt", self.ctrl_dt)?;
        pos("sim_dt", self.sim_dt)?;
        pos("action_scale", self.action_scale)?;
        nonneg("success_distance", self.success_distance)?;
        let ratio = self.ctrl_dt / self.sim_dt;
        let substeps = ratio.round();
        if substeps < 1.0 || (ratio - substeps).abs() > 1e-9 * ratio {
            return Err(bad("ctrl_dt", "a whole multiple of sim_dt"));
        }
        for (k, v) in [
            ("command.vx", self.command.vx),
            ("command.vy", self.command.vy),
            ("command.yaw_rate", self.command.yaw_rate),
        ] {
            if !v.is_finite() {
                return Err(bad(k, "a finite number"));
            }
        }
        let c = &self.cost;
        for (k, v) in [
            ("cost.forward_velocity", c.forward_velocity),
            ("cost.lateral_velocity", c.lateral_velocity),
            ("cost.yaw_rate", c.yaw_rate),
            ("cost.heading", c.heading),
            ("cost.height", c.height),
            ("cost.target_height", c.target_height),
            ("cost.upright", c.upright),
            ("cost.posture", c.posture),
            ("cost.effort", c.effort),
            ("cost.action_rate", c.action_rate),
            ("cost.foot_slip", c.foot_slip),
            ("cost.balance", c.balance),
            ("cost.gait", c.gait),
            ("cost.fall", c.fall),
            ("gait.amplitude", self.gait.amplitude),
            ("gait.clearance_lookahead", self.gait.clearance_lookahead),
            ("gait.prior_calf", self.gait.prior_calf),
            ("gait.prior_thigh", self.gait.prior_thigh),
            ("gait.prior_swing_height", self.gait.prior_swing_height),
            ("reset.joint_noise", self.reset.joint_noise),
            ("reset.joint_vel_noise", self.reset.joint_vel_noise),
            ("reset.yaw_noise", self.reset.yaw_noise),
            ("termination.min_height", self.termination.min_height),
        ] {
            nonneg(k, v)?;
        }
        pos("gait.frequency", self.gait.frequency)?;
        pos("gait.prior_stride_scale", self.gait.prior_stride_scale)?;
        if !(self.gait.prior_swing_rise > 0.0 && self.gait.prior_swing_rise <= 0.5) {
            return Err(bad("gait.prior_swing_rise", "a fraction in (0, 0.5]"));
        }
        if !(self.gait.duty > 0.0 && self.gait.duty < 1.0) {
            return Err(bad("gait.duty", "a fraction in (0, 1)"));
        }
        if !(self.termination.max_tilt_deg > 0.0 && self.termination.max_tilt_deg <= 180.0) {
            return Err(bad("termination.max_tilt_deg", "an angle in (0, 180] degrees"));
        }
        Ok(substeps as usize)
    }
}

/// The terms of ℓ for one state, before weighting (useful for tuning and logs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CostTerms {
    /// (v_x − v_x*)².
    pub forward_velocity: f64,
    /// (v_y − v_y*)².
    pub lateral_velocity: f64,
    /// (ω_z − ω_z*)².
    pub yaw_rate: f64,
    /// 2(1 − cos ψ), ψ the heading error.
    pub heading: f64,
    /// (h − h*)².
    pub height: f64,
    /// g_x² + g_y².
    pub upright: f64,
    /// ‖q − q_home‖².
    pub posture: f64,
    /// Σ (τ/τ_max)².
    pub effort: f64,
    /// ‖a_t − a_{t−1}‖².
    pub action_rate: f64,
    /// Σ over feet within 1 cm of the ground of their horizontal speed².
    pub foot_slip: f64,
    /// ‖capture point − mean foot position‖² (horizontal).
    pub balance: f64,
    /// Σ_feet (z_f − z_f*)².
    pub gait: f64,
    /// 1 if the state is a failure state.
    pub fall: f64,
}

impl CostTerms {
    /// Each term's name and weighted value w_i · term_i, in declaration order (the order of
    /// the sum ℓ).
    #[must_use]
    pub fn contributions(&self, w: &CostWeights) -> [(&'static str, f64); 13] {
        [
            ("forward_velocity", w.forward_velocity * self.forward_velocity),
            ("lateral_velocity", w.lateral_velocity * self.lateral_velocity),
            ("yaw_rate", w.yaw_rate * self.yaw_rate),
            ("heading", w.heading * self.heading),
            ("height", w.height * self.height),
            ("upright", w.upright * self.upright),
            ("posture", w.posture * self.posture),
            ("effort", w.effort * self.effort),
            ("action_rate", w.action_rate * self.action_rate),
            ("foot_slip", w.foot_slip * self.foot_slip),
            ("balance", w.balance * self.balance),
            ("gait", w.gait * self.gait),
            ("fall", w.fall * self.fall),
        ]
    }

    /// The weighted sum ℓ = Σ_i w_i · term_i.
    ///
    /// # Example
    /// ```
    /// use guro_sim::{CostTerms, CostWeights};
    /// let t = CostTerms { forward_velocity: 0.25, fall: 1.0, ..CostTerms::default() };
    /// let w = CostWeights::default();
    /// assert_eq!(t.weighted(&w), w.forward_velocity * 0.25 + w.fall);
    /// ```
    #[must_use]
    pub fn weighted(&self, w: &CostWeights) -> f64 {
        self.contributions(w).iter().map(|(_, c)| *c).reduce(|sum, c| sum + c).unwrap_or(0.0)
    }
}

/// Base quantities read off the free joint.
struct Base {
    pos: Vector3<f64>,
    rot: UnitQuaternion<f64>,
    /// Linear velocity, body frame.
    vel: Vector3<f64>,
    /// Angular velocity, body frame.
    ang: Vector3<f64>,
    /// Gravity direction, body frame.
    gravity: Vector3<f64>,
}

/// A locomotion task on the AlienGo (see the [module docs](self)).
pub struct LocomotionTask {
    config: LocomotionConfig,
    terrain: Terrain,
    model: Arc<MjModel>,
    scene_xml: String,
    robot_xml: String,
    idx: RobotIndex,
    substeps: usize,
    max_steps: usize,
    cos_max_tilt: f64,
}

impl std::fmt::Debug for LocomotionTask {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocomotionTask").field("config", &self.config).finish_non_exhaustive()
    }
}

impl LocomotionTask {
    /// Builds the task: validates the config, generates the terrain, compiles the scene.
    ///
    /// # Errors
    /// [`SimError::InvalidConfig`] naming the bad key, [`SimError::Compile`] /
    /// [`SimError::ReadAsset`] for model problems, [`SimError::MissingElement`] when a custom
    /// robot lacks an AlienGo element.
    ///
    /// # Example
    /// ```
    /// use guro_sim::{LocomotionConfig, LocomotionTask, Task, scene::RobotSource};
    /// let task = LocomotionTask::new(LocomotionConfig::preset("stairs", 0).unwrap(), &RobotSource::Embedded).unwrap();
    /// assert_eq!(task.obs_dim(), 71);
    /// ```
    pub fn new(config: LocomotionConfig, robot: &RobotSource) -> Result<Self> {
        let substeps = config.validate()?;
        let terrain = Terrain::new(config.terrain.clone())?;
        let scene = scene::compile(&config.name, robot, &terrain)?;
        let mut model = scene.model;
        let idx = RobotIndex::resolve(&model, &robot.label())?;
        model.opt_mut().timestep = config.sim_dt;
        if terrain.config().kind == TerrainKind::Incline {
            // DESIGN §6: the low friction applies to the feet too (the floor's priority already
            // makes it the contact friction; this keeps the model's own numbers honest).
            let mu = terrain.config().friction;
            for &g in &idx.foot_geoms {
                model.geom_friction_mut()[g][0] = mu;
            }
        }
        let max_steps = (config.episode_seconds / config.ctrl_dt).round().max(1.0) as usize;
        let cos_max_tilt = config.termination.max_tilt_deg.to_radians().cos();
        Ok(Self {
            config,
            terrain,
            model: Arc::new(model),
            scene_xml: scene.scene_xml,
            robot_xml: scene.robot_xml,
            idx,
            substeps,
            max_steps,
            cos_max_tilt,
        })
    }

    /// The configuration this task was built from.
    #[must_use]
    pub fn config(&self) -> &LocomotionConfig {
        &self.config
    }

    /// Mutable access to the compiled model while no world shares it yet (e.g. to change
    /// `opt` flags before building worlds); `None` once it is shared.
    pub fn model_mut(&mut self) -> Option<&mut MjModel> {
        Arc::get_mut(&mut self.model)
    }

    /// The terrain.
    #[must_use]
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// The model indices of the robot.
    #[must_use]
    pub fn robot(&self) -> &RobotIndex {
        &self.idx
    }

    fn base(&self, data: &Data) -> Base {
        let q = data.qpos();
        let v = data.qvel();
        let pos = Vector3::new(q[0], q[1], q[2]);
        let rot = UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[4], q[5], q[6]));
        let vel = rot.inverse_transform_vector(&Vector3::new(v[0], v[1], v[2]));
        let ang = Vector3::new(v[3], v[4], v[5]);
        let gravity = rot.inverse_transform_vector(&Vector3::new(0.0, 0.0, -1.0));
        Base { pos, rot, vel, ang, gravity }
    }

    /// Swing profile of each foot at time `t`, in [0, 1]: 0 in stance, sin(π·s) over the
    /// swing part s ∈ [0, 1] of the cycle (trot: FR+RL, then FL+RR).
    #[must_use]
    pub fn swing_profile(&self, t: f64) -> [f64; 4] {
        let mut out = [0.0; 4];
        for (k, o) in out.iter_mut().enumerate() {
            if let (_, Some(s)) = self.cycle(t, k) {
                *o = (std::f64::consts::PI * s).sin();
            }
        }
        out
    }

    /// Where foot `k` ([`crate::robot::LEGS`] order) is in the gait cycle at time `t`: its
    /// phase in [0, 1) and, in the swing part (phase ≥ duty), the swing fraction s ∈ [0, 1).
    /// The gait term and both priors use it (the observation's gait clock is the same phase
    /// without the offset).
    fn cycle(&self, t: f64, k: usize) -> (f64, Option<f64>) {
        let g = &self.config.gait;
        let phase = (t * g.frequency + g.offsets[k]).rem_euclid(1.0);
        (phase, (phase >= g.duty).then(|| (phase - g.duty) / (1.0 - g.duty)))
    }

    /// Foot targets (x, z) of the `trot` prior in each thigh-joint frame at time `t` (m),
    /// [`crate::robot::LEGS`] order: around the standing pose's foot position (moved under the
    /// hip along gravity on a slope), the stance foot moves back linearly over one stride
    /// L = v_x* · duty / frequency · `prior_stride_scale` and the swing foot returns on a smooth arc
    /// `prior_swing_height` high. The pattern is blind: it ignores the terrain's relief
    /// (MPPI's corrections handle it).
    #[must_use]
    pub fn trot_feet(&self, t: f64) -> [(f64, f64); 4] {
        use std::f64::consts::PI;
        let g = &self.config.gait;
        let stride = self.config.command.vx * g.duty / g.frequency * g.prior_stride_scale;
        // On a slope (trunk parallel to it) the neutral feet sit under the hips along gravity,
        // so that the legs push vertically: back by the leg length × tan(slope).
        let f = self.terrain.forward();
        let tan_slope = f[2] / f[0].hypot(f[1]);
        let mut out = [(0.0, 0.0); 4];
        for (k, o) in out.iter_mut().enumerate() {
            let (x0, z0) = leg::foot_position(HOME_POSE[3 * k + 1], HOME_POSE[3 * k + 2]);
            let x0 = x0 + z0 * tan_slope;
            *o = match self.cycle(t, k) {
                (phase, None) => (x0 + stride * (0.5 - phase / g.duty), z0),
                (_, Some(s)) => {
                    let blend = 0.5 * (1.0 - (PI * s).cos());
                    let lift = ((PI * s).sin() / (PI * g.prior_swing_rise).sin()).min(1.0);
                    (x0 + stride * (blend - 0.5), z0 + g.prior_swing_height * lift)
                }
            };
        }
        out
    }

    /// Target clearance of each foot at time `t` (m): `gait.amplitude ×` [`Self::swing_profile`].
    #[must_use]
    pub fn gait_targets(&self, t: f64) -> [f64; 4] {
        self.swing_profile(t).map(|s| s * self.config.gait.amplitude)
    }

    /// Clearance of each foot sphere over the terrain under it (m), [`crate::robot::LEGS`] order.
    #[must_use]
    pub fn foot_clearance(&self, data: &Data) -> [f64; 4] {
        self.clearance_over_terrain(data, 0.0)
    }

    /// Clearance of each foot sphere over the highest terrain between the point under it and
    /// `gait.clearance_lookahead` ahead of it along the task's forward direction (m),
    /// [`crate::robot::LEGS`] order; the gait term tracks it. With no lookahead it is
    /// [`Self::foot_clearance`].
    ///
    /// # Example
    /// ```
    /// use guro_sim::{make_task, World};
    /// let task = make_task("stairs", 0)?; // looks 8 cm ahead
    /// let world = World::new(task.as_ref(), 0, 0);
    /// let (under, ahead) = (task.foot_clearance(world.data()), task.gait_clearance(world.data()));
    /// // a metre before the first riser the two agree
    /// assert!(under.iter().zip(&ahead).all(|(u, a)| (u - a).abs() < 1e-12));
    /// # Ok::<(), guro_sim::SimError>(())
    /// ```
    #[must_use]
    pub fn gait_clearance(&self, data: &Data) -> [f64; 4] {
        self.clearance_over_terrain(data, self.config.gait.clearance_lookahead)
    }

    /// Each foot sphere's clearance over the highest terrain from under it to `look` ahead.
    fn clearance_over_terrain(&self, data: &Data, look: f64) -> [f64; 4] {
        let (xpos, f) = (data.geom_xpos(), self.terrain.forward());
        let n = f[0].hypot(f[1]).max(1e-12);
        let (fx, fy) = (f[0] / n, f[1] / n);
        let points = if look > 0.0 { LOOKAHEAD_POINTS } else { 0 };
        let mut out = [0.0; 4];
        for (k, &g) in self.idx.foot_geoms.iter().enumerate() {
            let p = xpos[g];
            let highest = (1..=points)
                .map(|i| look * i as f64 / LOOKAHEAD_POINTS as f64)
                .map(|d| self.terrain.height(p[0] + d * fx, p[1] + d * fy))
                .fold(self.terrain.height(p[0], p[1]), f64::max);
            out[k] = p[2] - highest - self.idx.foot_radius;
        }
        out
    }

    /// Contact force on each foot, [`crate::robot::LEGS`] order: (normal N, tangential |F_t|)
    /// in newtons, summed over the foot's contacts. A foot slides when |F_t| / N reaches the
    /// friction coefficient.
    ///
    /// # Example
    /// ```
    /// use guro_sim::{make_task, Task, World};
    /// let task = make_task("flat", 0)?;
    /// let mut world = World::new(task.as_ref(), 0, 0);
    /// for _ in 0..25 {
    ///     world.step_no_reset(task.as_ref(), &[0.0; 12]);
    /// }
    /// let forces = task.foot_contact_forces(world.data());
    /// let weight: f64 = forces.iter().map(|(n, _)| n).sum();
    /// assert!(weight > 150.0 && weight < 320.0, "{weight}"); // ≈ 23 kg standing
    /// # Ok::<(), guro_sim::SimError>(())
    /// ```
    #[must_use]
    pub fn foot_contact_forces(&self, data: &Data) -> [(f64, f64); 4] {
        let mut out = [(0.0, 0.0); 4];
        for (k, &g) in self.idx.foot_geoms.iter().enumerate() {
            for (i, c) in data.contact().iter().enumerate() {
                if c.geom[0] as usize == g || c.geom[1] as usize == g {
                    let f = data.contact_force(i);
                    out[k].0 += f[0];
                    out[k].1 += (f[1] * f[1] + f[2] * f[2]).sqrt();
                }
            }
        }
        out
    }

    /// Σ over feet within 1 cm of the ground of their horizontal speed² ((m/s)²).
    #[must_use]
    pub fn foot_slip(&self, data: &Data) -> f64 {
        let clearance = self.foot_clearance(data);
        let mut total = 0.0;
        for (k, &g) in self.idx.foot_geoms.iter().enumerate() {
            if clearance[k] < 0.01 {
                // [rot; lin] in the world frame
                let v = data.object_velocity(MjtObjBase::mjOBJ_GEOM, g, false);
                total += v[3] * v[3] + v[4] * v[4];
            }
        }
        total
    }

    /// Trunk height over the terrain directly under it (m).
    #[must_use]
    pub fn height_over_terrain(&self, data: &Data) -> f64 {
        let q = data.qpos();
        q[2] - self.terrain.height(q[0], q[1])
    }

    fn body_contact(&self, data: &Data) -> bool {
        let forbidden = &self.idx.forbidden_contact;
        let robot = &self.idx.robot_geom;
        data.contact().iter().any(|c| {
            let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
            (forbidden[g1] && !robot[g2]) || (forbidden[g2] && !robot[g1])
        })
    }

    fn failed(&self, data: &Data, base: &Base) -> bool {
        // tilt: angle between body z and world z is acos(−g_z)
        -base.gravity.z < self.cos_max_tilt
            || base.pos.z - self.terrain.height(base.pos.x, base.pos.y) < self.config.termination.min_height
            || (self.config.termination.body_contact && self.body_contact(data))
    }

    /// The unweighted terms of ℓ (see [`CostTerms`]); [`Task::stage_cost`] is their weighted sum.
    #[must_use]
    pub fn cost_terms(&self, data: &Data, action: &[f64], last_action: &[f64]) -> CostTerms {
        let b = self.base(data);
        let cmd = &self.config.command;
        let q = data.qpos();
        let force = data.actuator_force();
        let mut posture = 0.0;
        let mut effort = 0.0;
        for i in 0..NUM_JOINTS {
            posture += (q[self.idx.joint_qpos[i]] - HOME_POSE[i]).powi(2);
            effort += (force[self.idx.actuator[i]] / self.idx.effort_limit[i]).powi(2);
        }
        let action_rate = action.iter().zip(last_action).map(|(a, b)| (a - b).powi(2)).sum();
        let gait = if self.config.cost.gait > 0.0 {
            let target = self.gait_targets(data.time());
            let clearance = self.gait_clearance(data);
            (0..4).map(|k| (clearance[k] - target[k]).powi(2)).sum()
        } else {
            0.0
        };
        let foot_slip = if self.config.cost.foot_slip > 0.0 { self.foot_slip(data) } else { 0.0 };
        let height = b.pos.z - self.terrain.height(b.pos.x, b.pos.y);
        let balance = if self.config.cost.balance > 0.0 {
            let feet = data.geom_xpos();
            let (mut fx, mut fy) = (0.0, 0.0);
            for &g in &self.idx.foot_geoms {
                fx += feet[g][0] / 4.0;
                fy += feet[g][1] / 4.0;
            }
            let v = data.qvel();
            let tc = (height.max(0.05) / 9.81).sqrt();
            (b.pos.x + v[0] * tc - fx).powi(2) + (b.pos.y + v[1] * tc - fy).powi(2)
        } else {
            0.0
        };
        CostTerms {
            forward_velocity: (b.vel.x - cmd.vx).powi(2),
            lateral_velocity: (b.vel.y - cmd.vy).powi(2),
            yaw_rate: (b.ang.z - cmd.yaw_rate).powi(2),
            heading: {
                // cos ψ from the trunk's x axis projected on the ground plane
                let x = b.rot * Vector3::x();
                let n = x.x.hypot(x.y);
                if n > 1e-9 { 2.0 * (1.0 - x.x / n) } else { 0.0 }
            },
            height: (height - self.config.cost.target_height).powi(2),
            upright: b.gravity.x.powi(2) + b.gravity.y.powi(2),
            posture,
            effort,
            action_rate,
            foot_slip,
            balance,
            gait,
            fall: if self.failed(data, &b) { 1.0 } else { 0.0 },
        }
    }
}

impl Task for LocomotionTask {
    fn name(&self) -> &str {
        &self.config.name
    }

    fn description(&self) -> &str {
        &self.config.description
    }

    fn model(&self) -> &Arc<MjModel> {
        &self.model
    }

    fn scene_xml(&self) -> &str {
        &self.scene_xml
    }

    fn included_files(&self) -> Vec<(String, String)> {
        vec![("robot.xml".into(), self.robot_xml.clone())]
    }

    fn act_dim(&self) -> usize {
        NUM_JOINTS
    }

    fn obs_dim(&self) -> usize {
        PROPRIO_DIM + if self.config.height_scan { SCAN_POINTS } else { 0 }
    }

    fn substeps(&self) -> usize {
        self.substeps
    }

    fn max_steps(&self) -> usize {
        self.max_steps
    }

    fn reset(&self, data: &mut Data, rng: &mut SimRng) {
        // The keyframe always exists: RobotIndex::resolve checked it.
        let _ = data.reset_keyframe(self.idx.home_key);
        let r = &self.config.reset;
        let mut u = |a: f64| if a > 0.0 { rng.random_range(-a..=a) } else { 0.0 };
        let yaw = u(r.yaw_noise);
        let jq: Vec<f64> = (0..NUM_JOINTS).map(|_| u(r.joint_noise)).collect();
        let jv: Vec<f64> = (0..NUM_JOINTS).map(|_| u(r.joint_vel_noise)).collect();
        // Stand on the terrain along its normal, trunk parallel to the surface.
        let n = self.terrain.start_normal();
        let ground = self.terrain.height(0.0, 0.0);
        let pitch = n[0].atan2(n[2]); // nose up the slope
        let rot = UnitQuaternion::from_euler_angles(0.0, pitch, 0.0) * UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        let qpos = data.qpos_mut();
        qpos[0] = n[0] * HOME_HEIGHT;
        qpos[1] = n[1] * HOME_HEIGHT;
        qpos[2] = ground + n[2] * HOME_HEIGHT;
        let quat = rot.quaternion();
        qpos[3] = quat.w;
        qpos[4] = quat.i;
        qpos[5] = quat.j;
        qpos[6] = quat.k;
        for i in 0..NUM_JOINTS {
            qpos[self.idx.joint_qpos[i]] = HOME_POSE[i] + jq[i];
        }
        let qvel = data.qvel_mut();
        for i in 0..NUM_JOINTS {
            qvel[self.idx.joint_dof[i]] = jv[i];
        }
        self.apply_action(data, &[0.0; NUM_JOINTS]);
        data.forward();
    }

    fn apply_action(&self, data: &mut Data, action: &[f64]) {
        let scale = self.config.action_scale;
        let ctrl = data.ctrl_mut();
        for i in 0..NUM_JOINTS {
            let a = action.get(i).copied().unwrap_or(0.0);
            let a = if a.is_finite() { a.clamp(-1.0, 1.0) } else { 0.0 };
            let [lo, hi] = self.idx.ctrl_range[i];
            ctrl[self.idx.actuator[i]] = (HOME_POSE[i] + scale * a).clamp(lo, hi);
        }
    }

    fn observe(&self, data: &Data, last_action: &[f64], out: &mut [f64]) {
        let b = self.base(data);
        let cmd = &self.config.command;
        let q = data.qpos();
        let v = data.qvel();
        out[0..3].copy_from_slice(b.vel.as_slice());
        out[3..6].copy_from_slice(b.ang.as_slice());
        out[6..9].copy_from_slice(b.gravity.as_slice());
        out[9..12].copy_from_slice(&[cmd.vx, cmd.vy, cmd.yaw_rate]);
        for i in 0..NUM_JOINTS {
            out[12 + i] = q[self.idx.joint_qpos[i]] - HOME_POSE[i];
            out[24 + i] = v[self.idx.joint_dof[i]];
            out[36 + i] = last_action.get(i).copied().unwrap_or(0.0);
        }
        // the gait clock: the feedforward and the gait term are functions of time, so a policy
        // that imitates MPPI needs the phase
        let (s, c) = (std::f64::consts::TAU * data.time() * self.config.gait.frequency).sin_cos();
        out[48] = s;
        out[49] = c;
        if self.config.height_scan {
            let (_, _, yaw) = b.rot.euler_angles();
            let (s, c) = yaw.sin_cos();
            let mut k = PROPRIO_DIM;
            for dx in SCAN_X {
                for dy in SCAN_Y {
                    let x = b.pos.x + c * dx - s * dy;
                    let y = b.pos.y + s * dx + c * dy;
                    out[k] = (b.pos.z - self.terrain.height(x, y) - HOME_HEIGHT).clamp(-1.0, 1.0);
                    k += 1;
                }
            }
        }
    }

    fn stage_cost(&self, data: &Data, action: &[f64], last_action: &[f64]) -> f64 {
        self.cost_terms(data, action, last_action).weighted(&self.config.cost)
    }

    fn prior_action(&self, time: f64, out: &mut [f64]) {
        let g = &self.config.gait;
        match g.prior {
            GaitPrior::None => out.iter_mut().for_each(|a| *a = 0.0),
            GaitPrior::Joint => {
                for (leg, s) in self.swing_profile(time).iter().enumerate() {
                    out[3 * leg] = 0.0;
                    out[3 * leg + 1] = g.prior_thigh * s;
                    out[3 * leg + 2] = -g.prior_calf * s;
                }
            }
            GaitPrior::Trot => {
                let scale = self.config.action_scale;
                for (leg, (x, z)) in self.trot_feet(time).iter().enumerate() {
                    let (thigh, calf) = leg::joint_angles(*x, *z);
                    out[3 * leg] = 0.0;
                    out[3 * leg + 1] = (thigh - HOME_POSE[3 * leg + 1]) / scale;
                    out[3 * leg + 2] = (calf - HOME_POSE[3 * leg + 2]) / scale;
                }
            }
        }
    }

    fn terminal_cost(&self, data: &Data) -> f64 {
        // The state part of ℓ, without action terms.
        let zeros = [0.0; NUM_JOINTS];
        let mut t = self.cost_terms(data, &zeros, &zeros);
        t.action_rate = 0.0;
        t.weighted(&self.config.cost)
    }

    fn terminated(&self, data: &Data) -> bool {
        self.failed(data, &self.base(data))
    }

    fn progress(&self, data: &Data) -> f64 {
        let q = data.qpos();
        let f = self.terrain.forward();
        q[0] * f[0] + q[1] * f[1] + q[2] * f[2]
    }

    fn success(&self, progress_m: f64, fell: bool) -> bool {
        !fell && progress_m >= self.config.success_distance
    }
}

/// Builds a built-in task by name with its preset and the embedded AlienGo; `seed` seeds random
/// terrain.
///
/// # Errors
/// [`SimError::UnknownTask`] listing the valid names.
///
/// # Example
/// ```
/// use guro_sim::Task;
/// let task = guro_sim::make_task("uneven", 7).unwrap();
/// assert_eq!(task.name(), "uneven");
/// let err = guro_sim::make_task("moon", 0).unwrap_err();
/// assert!(err.to_string().contains("flat, uneven, stairs, incline"));
/// ```
pub fn make_task(name: &str, seed: u64) -> Result<Arc<LocomotionTask>> {
    let config = LocomotionConfig::preset(name, seed)?;
    Ok(Arc::new(LocomotionTask::new(config, &RobotSource::Embedded)?))
}
