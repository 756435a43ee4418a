//! The AlienGo locomotion tasks: `flat`, `uneven`, `stairs`, `incline` and `incline-steep`.
//!
//! One struct, [`LocomotionTask`], plays all five: they differ only in data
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
//! | 50..71 | height scan (terrain tasks): for 7 × 3 points ahead of / around the trunk in its yaw frame (x ∈ {−0.3 … 0.6} step 0.15 m, y ∈ {−0.15, 0, 0.15} m; x-major, so the point under the trunk is entry 50 + 7), by [`ScanReference`]: `base_z − h(point) − 0.425` (`trunk`: `stairs`, `incline`), or the terrain's shape `h(0) − h(point)` with the trunk's height `base_z − h(0) − 0.425` in the entry under it (`ground`: `uneven`); clipped to ±1; learners divide it by the fixed [`SCAN_SCALE`] rather than by its spread in the data ([`Task::fixed_obs_scales`]) | m |
//!
//! # Stage cost ℓ (reward r = −ℓ)
//!
//! ℓ = w_vx (v_x − v_x*)² + w_vy (v_y − v_y*)² + w_yaw (ω_z − ω_z*)² + w_ψ · 2(1 − cos ψ)
//!   + w_h (h − h*)² + w_up (g_x² + g_y²) + w_q ‖q − q_home‖²
//!   + w_τ Σ (τ_i / τ_max,i)² + w_Δa ‖a_t − a_{t−1}‖² + w_slip Σ_stance feet ‖v_f,xy‖²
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
//! ([`FeedforwardConfig`]; default the Cartesian trot of [`LocomotionTask::trot_feet`], on the same
//! clock and phases as z_f*). It is not part of the observation or the reward.

mod config;
mod cost;

pub use config::{
    Command, CostWeights, FeedforwardConfig, FeedforwardPattern, GaitConfig, LocomotionConfig, PROPRIO_DIM,
    ResetConfig, SCAN_POINTS, SCAN_SCALE, ScanReference, TASK_NAMES, TerminationConfig,
};
use config::{LOOKAHEAD_POINTS, SCAN_X, SCAN_Y};
pub use cost::CostTerms;

use std::sync::Arc;

use mujoco_rs::prelude::*;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::RngExt;

use crate::Result;
use crate::leg;
use crate::robot::{HOME_HEIGHT, HOME_POSE, NUM_JOINTS, RobotIndex};
use crate::scene::{self, RobotSource};
use crate::task::{Data, SimRng, Task};
use crate::terrain::{Terrain, TerrainKind};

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
    /// [`SimError::InvalidConfig`](crate::SimError::InvalidConfig) naming the bad key, [`SimError::Compile`](crate::SimError::Compile) /
    /// [`SimError::ReadAsset`](crate::SimError::ReadAsset) for model problems, [`SimError::MissingElement`](crate::SimError::MissingElement) when a custom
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
    /// L = v_x* · duty / frequency · `feedforward.stride_scale` and the swing foot returns on a
    /// smooth arc `feedforward.swing_height` high. The pattern is blind: it ignores the terrain's relief
    /// (MPPI's corrections handle it).
    #[must_use]
    pub fn trot_feet(&self, t: f64) -> [(f64, f64); 4] {
        use std::f64::consts::PI;
        let (g, ff) = (&self.config.gait, &self.config.feedforward);
        let stride = self.config.command.vx * g.duty / g.frequency * ff.stride_scale;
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
                    let lift = ((PI * s).sin() / (PI * ff.swing_rise).sin()).min(1.0);
                    (x0 + stride * (blend - 0.5), z0 + ff.swing_height * lift)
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

    fn obs_encoding(&self) -> Option<&'static str> {
        self.config.obs_encoding()
    }

    fn fixed_obs_scales(&self) -> Vec<(std::ops::Range<usize>, f64)> {
        if self.config.height_scan { vec![(PROPRIO_DIM..PROPRIO_DIM + SCAN_POINTS, SCAN_SCALE)] } else { Vec::new() }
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
            let under = self.terrain.height(b.pos.x, b.pos.y);
            let mut k = PROPRIO_DIM;
            for dx in SCAN_X {
                for dy in SCAN_Y {
                    let x = b.pos.x + c * dx - s * dy;
                    let y = b.pos.y + s * dx + c * dy;
                    let h = self.terrain.height(x, y);
                    let trunk_over_point = b.pos.z - h - HOME_HEIGHT;
                    out[k] = match self.config.scan_reference {
                        ScanReference::Trunk => trunk_over_point,
                        ScanReference::Ground if dx == 0.0 && dy == 0.0 => trunk_over_point,
                        ScanReference::Ground => under - h,
                    }
                    .clamp(-1.0, 1.0);
                    k += 1;
                }
            }
        }
    }

    fn stage_cost(&self, data: &Data, action: &[f64], last_action: &[f64]) -> f64 {
        self.cost_terms(data, action, last_action).weighted(&self.config.cost)
    }

    fn prior_action(&self, time: f64, out: &mut [f64]) {
        let ff = &self.config.feedforward;
        match ff.pattern {
            FeedforwardPattern::None => out.iter_mut().for_each(|a| *a = 0.0),
            FeedforwardPattern::Joint => {
                for (leg, s) in self.swing_profile(time).iter().enumerate() {
                    out[3 * leg] = 0.0;
                    out[3 * leg + 1] = ff.thigh * s;
                    out[3 * leg + 2] = -ff.calf * s;
                }
            }
            FeedforwardPattern::Trot => {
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
/// [`SimError::UnknownTask`](crate::SimError::UnknownTask) listing the valid names.
///
/// # Example
/// ```
/// use guro_sim::Task;
/// let task = guro_sim::make_task("uneven", 7).unwrap();
/// assert_eq!(task.name(), "uneven");
/// let err = guro_sim::make_task("moon", 0).unwrap_err();
/// assert!(err.to_string().contains("flat, uneven, stairs, incline, incline-steep"));
/// ```
pub fn make_task(name: &str, seed: u64) -> Result<Arc<LocomotionTask>> {
    let config = LocomotionConfig::preset(name, seed)?;
    Ok(Arc::new(LocomotionTask::new(config, &RobotSource::Embedded)?))
}
