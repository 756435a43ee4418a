//! The data of a locomotion task: terrain, command, cost weights, gait, termination, reset,
//! and the presets of the four tasks with their validation.

use serde::{Deserialize, Serialize};

use crate::terrain::{TerrainConfig, TerrainKind};
use crate::{Result, SimError};

/// The names of the built-in tasks.
pub const TASK_NAMES: [&str; 5] = ["flat", "uneven", "stairs", "incline", "incline-steep"];

/// Terrain samples along [`GaitConfig::clearance_lookahead`], evenly spaced: 2 cm apart at the
/// stairs' 0.08 m, so no riser is skipped for lookaheads up to four times the shortest tread.
pub(super) const LOOKAHEAD_POINTS: usize = 4;
/// Height-scan grid (in the trunk's yaw frame), x.
pub(super) const SCAN_X: [f64; 7] = [-0.3, -0.15, 0.0, 0.15, 0.3, 0.45, 0.6];
/// Height-scan grid, y.
pub(super) const SCAN_Y: [f64; 3] = [-0.15, 0.0, 0.15];
/// Number of height-scan values.
pub const SCAN_POINTS: usize = SCAN_X.len() * SCAN_Y.len();
/// The fixed scale (m) learners divide the height scan by ([`Task::fixed_obs_scales`](crate::Task::fixed_obs_scales)),
/// the one legged_gym uses for its height measurements (×5).
pub const SCAN_SCALE: f64 = 0.2;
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

/// Weights of the stage cost ℓ (see [`CostTerms`](crate::CostTerms) for the terms).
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
    /// w_slip, horizontal speed of feet touching the ground (stance feet should not skate).
    /// Default 0 (off).
    pub foot_slip: f64,
    /// w_gait, foot-height tracking of the trot pattern. Default 60: a sampling planner with
    /// tens of samples walks only with strong gait shaping.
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
            gait: 60.0,
            fall: 50.0,
        }
    }
}

/// The periodic foot pattern: the clock and phases the gait term tracks (and the feedforward
/// follows), the swing clearance and where it is measured from.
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
    /// within this distance ([`LocomotionTask::gait_clearance`](crate::LocomotionTask::gait_clearance)). Default 0 (the terrain under
    /// the foot); `stairs` uses 0.08, so a foot in front of a riser is asked to clear the
    /// tread above it instead of being held down to the tread it is on.
    pub clearance_lookahead: f64,
}

impl Default for GaitConfig {
    fn default() -> Self {
        Self { frequency: 2.0, duty: 0.75, offsets: [0.0, 0.5, 0.5, 0.0], amplitude: 0.03, clearance_lookahead: 0.0 }
    }
}

/// The feedforward stepping pattern (`Task::prior_action`) that a planner adds its corrections
/// to. It follows the clock and phases of [`GaitConfig`]; it is not part of the observation or
/// the reward.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeedforwardConfig {
    /// Which pattern. Default `trot`: MPPI walks faster and steadier with it on every task.
    pub pattern: FeedforwardPattern,
    /// `joint`: calf flexion at mid-swing, in action units (× action_scale rad). Default 0.6.
    pub calf: f64,
    /// `joint`: thigh flexion at mid-swing, in action units. Default 0.3.
    pub thigh: f64,
    /// `trot`: foot lift at mid-swing in the hip frame (m). Default 0.06 (the servos lag, so
    /// the real clearance is about half).
    pub swing_height: f64,
    /// `trot`: factor on the stance sweep, which is otherwise exactly the commanded speed times
    /// the stance time. Default 1 (the servos lag, so the feet travel less than commanded;
    /// `stairs` and `incline` use 1.5).
    pub stride_scale: f64,
    /// `trot`: fraction of the swing spent rising to full height (and, mirrored, descending):
    /// the lift is `swing_height · min(1, sin(πs) / sin(π·rise))` over the swing phase
    /// s ∈ [0, 1]. Default 0.5 (a plain half-sine); smaller values give a flat-topped swing that
    /// clears a step before moving over it.
    pub swing_rise: f64,
}

impl Default for FeedforwardConfig {
    fn default() -> Self {
        Self {
            pattern: FeedforwardPattern::Trot,
            calf: 0.6,
            thigh: 0.3,
            swing_height: 0.06,
            stride_scale: 1.0,
            swing_rise: 0.5,
        }
    }
}

/// The stepping patterns of [`FeedforwardConfig::pattern`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FeedforwardPattern {
    /// No feedforward: MPPI plans the joint targets from zero (the standing pose).
    None,
    /// Joint space: each swing leg flexes thigh and calf by `thigh`, `calf` × the swing
    /// profile.
    Joint,
    /// Cartesian trot: in each hip's sagittal plane the stance foot sweeps backwards by one
    /// stride (command v_x × stance time) while the swing foot returns on a raised arc; joint
    /// targets by two-link inverse kinematics.
    Trot,
}

/// What the height scan's entries are measured from ([`LocomotionConfig::scan_reference`]).
///
/// Both give 21 entries in metres, clipped to ±1; they differ by the trunk height over the
/// ground under it, which [`ScanReference::Trunk`] adds to every entry and
/// [`ScanReference::Ground`] keeps in the one entry under the trunk.
///
/// # Example
/// ```
/// use guro_sim::{LocomotionConfig, ScanReference};
/// assert_eq!(LocomotionConfig::preset("uneven", 0).unwrap().scan_reference, ScanReference::Ground);
/// assert_eq!(LocomotionConfig::preset("incline", 0).unwrap().scan_reference, ScanReference::Trunk);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScanReference {
    /// Every entry is the trunk's height over the point, less the standing height:
    /// `base_z − h(point) − 0.425`. The trunk's bobbing moves all entries together.
    #[default]
    Trunk,
    /// The entry under the trunk (x = y = 0) is the trunk's height over the ground there, less
    /// the standing height, `base_z − h(0) − 0.425`; every other entry is the ground under the
    /// trunk less the ground at the point, `h(0) − h(point)`: the terrain's shape alone.
    Ground,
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
    /// What the scan's entries are measured from. Default `trunk`; `uneven` uses `ground`.
    pub scan_reference: ScanReference,
    /// Stage cost weights.
    pub cost: CostWeights,
    /// The foot pattern: its clock and phases for the gait term and the feedforward.
    pub gait: GaitConfig,
    /// The feedforward stepping pattern planners add their corrections to.
    pub feedforward: FeedforwardConfig,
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
            scan_reference: ScanReference::Trunk,
            cost: CostWeights::default(),
            gait: GaitConfig::default(),
            feedforward: FeedforwardConfig::default(),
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
    /// assert_eq!((c.terrain.slope_deg, c.terrain.friction), (15.0, 0.5));
    /// assert_eq!(guro_sim::LocomotionConfig::preset("incline-steep", 0).unwrap().terrain.friction, 0.3);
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
                // with the trunk's height in every entry, the DT falls in more held-out episodes
                // than without a scan at 2-4 cm of relief (BENCHMARKS.md, session 36)
                scan_reference: ScanReference::Ground,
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
                    // stubs its toes on the risers
                    gait: GaitConfig { clearance_lookahead: 0.08, amplitude: 0.06, ..base.gait },
                    feedforward: FeedforwardConfig { swing_height: 0.12, stride_scale: 1.5, ..base.feedforward },
                    ..base
                }
            }
            "incline" => Self {
                name: "incline".into(),
                description: "plane pitched 15°, friction 0.5 (floor and feet), 0.4 m/s up-slope".into(),
                terrain: TerrainConfig { kind: TerrainKind::Incline, friction: 0.5, ..Default::default() },
                command: Command { vx: 0.4, ..Default::default() },
                success_distance: 2.0,
                height_scan: true,
                // the trot feedforward and the cost of every other task: tan 15° / 0.5 = 0.54 of
                // the friction is needed to stand, which leaves room to step. The servos lag
                // further under the slope's load, so the prior's stride is longer (as on
                // `stairs`): with the plain stride MPPI climbs μ 0.4 in 1 of 3 seeds, with 1.5×
                // in 5 of 5 (BENCHMARKS.md)
                feedforward: FeedforwardConfig { stride_scale: 1.5, ..base.feedforward },
                ..base
            },
            "incline-steep" => Self {
                name: "incline-steep".into(),
                description: "plane pitched 15°, friction 0.3 (floor and feet), 0.4 m/s up-slope (hard reference)"
                    .into(),
                terrain: TerrainConfig { kind: TerrainKind::Incline, friction: 0.3, ..Default::default() },
                command: Command { vx: 0.4, ..Default::default() },
                success_distance: 2.0,
                height_scan: true,
                // 0.89 of the friction is needed to stand: every open-loop stepping pattern
                // slides, and only the force-controlled crawl (guro_mpc::crawl) steps without
                // sliding. So: no trot feedforward, and a stance-foot slip cost that makes MPPI
                // hold its ground instead of pushing its feet into a slide.
                cost: CostWeights { foot_slip: 5.0, ..base.cost },
                feedforward: FeedforwardConfig { pattern: FeedforwardPattern::None, ..base.feedforward },
                ..base
            },
            other => return Err(SimError::UnknownTask { name: other.to_string() }),
        };
        Ok(cfg)
    }

    /// The observation encoding's name where it is not the one its size has always had
    /// ([`crate::Task::obs_encoding`]): `scan-from-ground` for a height scan measured from the
    /// ground ([`ScanReference::Ground`]), `None` otherwise.
    ///
    /// # Example
    /// ```
    /// use guro_sim::LocomotionConfig;
    /// assert_eq!(LocomotionConfig::preset("uneven", 0).unwrap().obs_encoding(), Some("scan-from-ground"));
    /// assert_eq!(LocomotionConfig::preset("stairs", 0).unwrap().obs_encoding(), None);
    /// ```
    #[must_use]
    pub fn obs_encoding(&self) -> Option<&'static str> {
        (self.height_scan && self.scan_reference == ScanReference::Ground).then_some("scan-from-ground")
    }

    pub(super) fn validate(&self) -> Result<usize> {
        let bad = |key: &str, message: &str| SimError::InvalidConfig { key: key.into(), message: message.into() };
        let pos = |key: &str, v: f64| crate::check::positive(v).map_err(|e| bad(key, e));
        let nonneg = |key: &str, v: f64| crate::check::non_negative(v).map_err(|e| bad(key, e));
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
            crate::check::finite(v).map_err(|e| bad(k, e))?;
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
            ("cost.gait", c.gait),
            ("cost.fall", c.fall),
            ("gait.amplitude", self.gait.amplitude),
            ("gait.clearance_lookahead", self.gait.clearance_lookahead),
            ("feedforward.calf", self.feedforward.calf),
            ("feedforward.thigh", self.feedforward.thigh),
            ("feedforward.swing_height", self.feedforward.swing_height),
            ("reset.joint_noise", self.reset.joint_noise),
            ("reset.joint_vel_noise", self.reset.joint_vel_noise),
            ("reset.yaw_noise", self.reset.yaw_noise),
            ("termination.min_height", self.termination.min_height),
        ] {
            nonneg(k, v)?;
        }
        pos("gait.frequency", self.gait.frequency)?;
        pos("feedforward.stride_scale", self.feedforward.stride_scale)?;
        if !(self.feedforward.swing_rise > 0.0 && self.feedforward.swing_rise <= 0.5) {
            return Err(bad("feedforward.swing_rise", "a fraction in (0, 0.5]"));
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
