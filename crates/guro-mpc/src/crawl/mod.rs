//! A contact-force crawl for the AlienGo: a hand-written controller that climbs the 15°,
//! μ 0.3 incline, where sampling joint targets (MPPI) only holds its ground.
//!
//! On a slope of angle s, a foot whose force is vertical has |F_t| / N = tan s, the least any
//! foot can have. On the `incline-steep` task that is 0.268, 89 % of μ = 0.3. What is left allows
//! g(μ cos s − sin s) ≈ 0.3 m/s² of uphill acceleration, and only a little more sideways. The
//! controller is built around that margin.
//!
//! * **Gait.** A crawl lifts one foot at a time, in the order RL, FL, RR, FR. Each foot owns a
//!   quarter of the period and swings at its end, for [`CrawlConfig::swing_share`] of the
//!   period. Before each lift the centre of mass sways sideways, part of the way
//!   ([`CrawlConfig::sway`]) to the middle of the three feet that stay down ([`sway_target`]).
//!   A full sway is more than the cone allows: moving about 0.13 m sideways between two
//!   swings, in under half a second, takes about 2 m/s², and the cone leaves about 1.2 m/s²
//!   with no uphill acceleration at all. The short three-foot phases lean on the diagonal
//!   pair instead. Along the slope the body keeps moving at the commanded speed, because
//!   accelerating uphill is what the cone forbids.
//! * **Stance feet.** A PD law on the centre of mass and on the trunk orientation, plus
//!   gravity, gives the wrench the feet must apply. Its accelerations are capped to what the
//!   cone allows. [`ForceDistribution`] splits the wrench over the stance feet, keeping each
//!   foot inside a pyramid inscribed in its cone. The foot forces f become joint torques
//!   τ = bias − Jᵀf, with J the contact-point Jacobian, plus what cancels the joints' passive
//!   damping and friction. The torques are realised through the position servos the action
//!   space drives: target = q + (τ + kv q̇) / kp.
//! * **Swing feet.** A lifted path to a foothold vertically under the hip, half a stride
//!   ahead, followed through the leg's inverse kinematics ([`guro_sim::leg`]).
//!
//! The controller acts in the same action space as MPPI and the DT: one action in [−1, 1]¹²
//! per control step. It is AlienGo-specific in its leg lengths and leg order; gains, joint
//! friction and thigh offsets are read from the model. It climbs the μ 0.3 incline slowly
//! (about 0.09 m/s, where the task commands 0.4 m/s): on stiff servos the swing legs' reaction
//! and touchdown ask for more than the few newtons the friction cone leaves.
//!
//! # Example
//! ```
//! use guro_mpc::crawl::{CrawlConfig, ForceCrawl};
//! use guro_sim::{make_task, Task, World};
//!
//! let task = make_task("incline-steep", 0)?;
//! let mut crawl = ForceCrawl::new(task.clone(), CrawlConfig::default())?;
//! let mut world = World::new(task.as_ref(), 0, 0);
//! let mut action = vec![0.0; task.act_dim()];
//! for _ in 0..10 {
//!     crawl.act(world.data_mut(), &mut action);
//!     world.step_no_reset(task.as_ref(), &action);
//! }
//! assert!(action.iter().all(|a| a.abs() <= 1.0));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::sync::Arc;

use guro_sim::mujoco_rs::prelude::*;
use guro_sim::robot::{HOME_POSE, LEGS, NUM_JOINTS};
use guro_sim::{Data, LocomotionTask, Task, leg};
use nalgebra::{DVector, UnitQuaternion, Vector3};

use crate::MpcError;

mod config;
mod force;
mod pattern;

pub use config::CrawlConfig;
pub use force::ForceDistribution;
pub use pattern::{crawl_swing_phase, sway_target};

/// Order in which the crawl lifts its feet: RL, FL, RR, FR (indices into [`LEGS`]).
pub const CRAWL_ORDER: [usize; 4] = [3, 1, 2, 0];

/// PD gains on the centre of mass (along the slope and sideways: 1/s², 1/s; along the normal)
/// and on the trunk orientation (N m / rad, N m s / rad).
const KP_TANGENT: f64 = 40.0;
const KD_TANGENT: f64 = 12.0;
const KP_NORMAL: f64 = 200.0;
const KD_NORMAL: f64 = 25.0;
const KP_TILT: f64 = 200.0;
const KD_TILT: f64 = 15.0;
/// Largest downhill acceleration asked for (m/s²).
const MAX_ACCEL_DOWN: f64 = 0.3;
/// Time constant of the sideways sway target (s).
const SWAY_TAU: f64 = 0.1;

/// The crawl controller, with the little state it keeps between commands. See the
/// [module documentation](self).
#[derive(Debug, Clone)]
pub struct ForceCrawl {
    task: Arc<LocomotionTask>,
    config: CrawlConfig,
    /// Servo stiffness and damping of each actuator.
    kp: [f64; NUM_JOINTS],
    kv: [f64; NUM_JOINTS],
    /// Thigh-joint positions in the trunk frame, at hip angle 0.
    thigh_offset: [Vector3<f64>; 4],
    mass: f64,
    /// Up the slope, the surface normal, and n × u (to the left).
    up: Vector3<f64>,
    normal: Vector3<f64>,
    side: Vector3<f64>,
    split: ForceDistribution,
    state: CrawlState,
}

/// What the controller remembers: its targets and the swing it is in.
#[derive(Debug, Clone, Default)]
struct CrawlState {
    /// Time of the first command, and of the last one.
    start: Option<f64>,
    last: f64,
    /// Centre of mass and orientation at the first command: the targets start there (the
    /// reset's random yaw is kept, since turning would cost friction).
    com0: Vector3<f64>,
    quat0: UnitQuaternion<f64>,
    along: f64,
    sideways: f64,
    lift_from: [Vector3<f64>; 4],
    touch_at: [Vector3<f64>; 4],
    in_swing: [bool; 4],
}

impl ForceCrawl {
    /// A crawl for `task` (a locomotion task on the embedded AlienGo or a robot with the same
    /// element names).
    ///
    /// # Errors
    /// [`MpcError::InvalidConfig`] for a bad setting, [`MpcError::Robot`] when the model lacks
    /// a hip or thigh body or its actuators are not position servos.
    pub fn new(task: Arc<LocomotionTask>, config: CrawlConfig) -> Result<Self, MpcError> {
        config.validate()?;
        let model = task.model();
        let idx = task.robot();
        let mut kp = [0.0; NUM_JOINTS];
        let mut kv = [0.0; NUM_JOINTS];
        for i in 0..NUM_JOINTS {
            let a = idx.actuator[i];
            kp[i] = model.actuator_gainprm()[a][0];
            kv[i] = -model.actuator_biasprm()[a][2];
            if !(kp[i] > 0.0 && (model.actuator_biasprm()[a][1] + kp[i]).abs() < 1e-9) {
                return Err(MpcError::Robot(format!(
                    "actuator {i} is not a position servo (gain {}, bias {:?})",
                    kp[i],
                    model.actuator_biasprm()[a]
                )));
            }
        }
        let body = |name: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_BODY, name)
                .ok_or_else(|| MpcError::Robot(format!("the model has no body named {name}")))
        };
        let mut thigh_offset = [Vector3::zeros(); 4];
        for (k, leg) in LEGS.iter().enumerate() {
            let hip = Vector3::from(model.body_pos()[body(&format!("{leg}_hip"))?]);
            let thigh = Vector3::from(model.body_pos()[body(&format!("{leg}_thigh"))?]);
            thigh_offset[k] = hip + thigh;
        }
        let up = Vector3::from(task.terrain().forward());
        let normal = Vector3::from(task.terrain().start_normal());
        Ok(Self {
            mass: model.body_mass().iter().sum(),
            kp,
            kv,
            thigh_offset,
            up,
            normal,
            side: normal.cross(&up),
            split: ForceDistribution::new(task.config().terrain.friction * config.friction_margin, config.cone_edges),
            task,
            config,
            state: CrawlState::default(),
        })
    }

    /// Torque that cancels the joint's passive damping and dry friction at its current
    /// velocity (−qfrc_passive, plus the friction loss with a 0.05 rad/s smoothing), so the stance
    /// legs do not lose the thin uphill margin to the model's joint friction.
    fn passive_compensation(model: &MjModel, d: &Data, dof: usize) -> f64 {
        -d.qfrc_passive()[dof] + model.dof_frictionloss()[dof] * (d.qvel()[dof] / 0.05).tanh()
    }

    /// The settings.
    #[must_use]
    pub fn config(&self) -> &CrawlConfig {
        &self.config
    }

    /// Starts over: the next command becomes the first (new targets, no swing in progress).
    pub fn reset(&mut self) {
        self.state = CrawlState::default();
        self.split = ForceDistribution::new(self.split.mu, self.split.edges);
    }

    /// Writes the action for the state in `data` into `out` (12 values in [−1, 1]): the servo
    /// targets of [`ForceCrawl::targets`] in the task's action scale, clipped to the action
    /// space.
    pub fn act(&mut self, data: &mut Data, out: &mut [f64]) {
        let targets = self.targets(data);
        let scale = self.task.config().action_scale;
        for (o, (t, home)) in out.iter_mut().zip(targets.iter().zip(HOME_POSE)) {
            *o = ((t - home) / scale).clamp(-1.0, 1.0);
        }
    }

    /// Servo targets (rad, in joint order) for the state in `data` at its time `data.time()`.
    ///
    /// It runs `mj_forward` on `data` first, which changes no state, so that positions,
    /// contacts and Jacobians match `qpos`. It can be called every physics step or every
    /// control step; the torques it encodes assume the target is applied at once.
    pub fn targets(&mut self, data: &mut Data) -> [f64; NUM_JOINTS] {
        data.forward();
        let d: &Data = data;
        let cfg = &self.config;
        let (up, normal, side) = (self.up, self.normal, self.side);
        let task = self.task.as_ref();
        let idx = task.robot();
        let model = task.model();
        let nv = model.nv() as usize;
        let t = d.time();
        let st = &mut self.state;
        let first = st.start.is_none();
        let t0 = *st.start.get_or_insert(t);
        let dt = if first { 0.0 } else { t - st.last };
        st.last = t;

        let (qpos, qvel) = (d.qpos(), d.qvel());
        let p = Vector3::new(qpos[0], qpos[1], qpos[2]);
        let quat = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qpos[3], qpos[4], qpos[5], qpos[6]));
        let rot = quat.to_rotation_matrix();
        let v = Vector3::new(qvel[0], qvel[1], qvel[2]);
        let omega = rot * Vector3::new(qvel[3], qvel[4], qvel[5]);
        let com = Vector3::from(d.subtree_com()[idx.trunk_body]);
        let feet: [Vector3<f64>; 4] = std::array::from_fn(|k| Vector3::from(d.geom_xpos()[idx.foot_geoms[k]]));
        if first {
            st.com0 = com;
            st.quat0 = quat;
        }
        let walking = t - t0 - cfg.start_delay;
        let swing = crawl_swing_phase(walking, cfg.period, cfg.swing_share);

        // desired motion: along the slope at the commanded speed (ramped over 1 s), sideways
        // over the support triangle of the current quarter period
        let v_cmd = if walking > 0.0 { cfg.speed * walking.min(1.0) } else { 0.0 };
        st.along += v_cmd * dt;
        if walking > 0.0 {
            let slot = (((walking / cfg.period).fract() * 4.0).floor() as usize).min(3);
            let target = cfg.sway * (sway_target(&feet, CRAWL_ORDER[slot], com[0]) - st.com0.dot(&side));
            st.sideways += (target - st.sideways) * (1.0 - (-dt / SWAY_TAU).exp());
        }
        let e = st.com0 + up * st.along + side * st.sideways - com;
        let ev = up * v_cmd - v;
        let accel = up * (KP_TANGENT * e.dot(&up) + KD_TANGENT * ev.dot(&up)).clamp(-MAX_ACCEL_DOWN, cfg.max_accel_up)
            + side
                * (KP_TANGENT * e.dot(&side) + KD_TANGENT * ev.dot(&side))
                    .clamp(-cfg.max_accel_side, cfg.max_accel_side)
            + normal * (KP_NORMAL * e.dot(&normal) + KD_NORMAL * ev.dot(&normal));
        let gravity = -model.opt().gravity[2];
        let force = self.mass * (Vector3::new(0.0, 0.0, gravity) + accel);
        let moment = KP_TILT * (st.quat0 * quat.inverse()).scaled_axis() - KD_TILT * omega;
        let wrench = DVector::from_iterator(6, force.iter().chain(moment.iter()).copied());

        let stance: Vec<usize> = (0..4).filter(|&k| swing[k].is_none()).collect();
        let stance_feet: Vec<(usize, Vector3<f64>)> = stance.iter().map(|&k| (k, feet[k])).collect();
        let forces = self.split.solve(&wrench, &stance_feet, &com, &normal);

        let mut targets = [0.0; NUM_JOINTS];
        let bias = d.qfrc_bias();
        for k in 0..4 {
            if let Some(j) = stance.iter().position(|&x| x == k) {
                // τ = bias − Jᵀ f, J at the contact point (the bottom of the foot sphere)
                let contact = feet[k] - normal * idx.foot_radius;
                let body = model.geom_bodyid()[idx.foot_geoms[k]] as usize;
                let (jac, _) = d.jac(true, false, &[contact[0], contact[1], contact[2]], body);
                for i in 0..3 {
                    let joint = 3 * k + i;
                    let dof = idx.joint_dof[joint];
                    let jt_f: f64 = (0..3).map(|r| jac[r * nv + dof] * forces[j][r]).sum();
                    let tau = bias[dof] - jt_f + Self::passive_compensation(model, d, dof);
                    targets[joint] = qpos[idx.joint_qpos[joint]] + (tau + self.kv[joint] * qvel[dof]) / self.kp[joint];
                }
                st.in_swing[k] = false;
            } else {
                let phase = swing[k].unwrap_or(0.0);
                if !st.in_swing[k] {
                    let hip = p + rot * self.thigh_offset[k];
                    let mut foothold = hip + up * (0.5 * cfg.speed * cfg.period + 0.03 * (v.dot(&up) - v_cmd));
                    foothold[2] = task.terrain().height(foothold[0], foothold[1]) + idx.foot_radius / normal[2] - 0.01;
                    st.lift_from[k] = feet[k];
                    st.touch_at[k] = foothold;
                    st.in_swing[k] = true;
                }
                let smooth = phase * phase * (3.0 - 2.0 * phase);
                let pos = st.lift_from[k]
                    + (st.touch_at[k] - st.lift_from[k]) * smooth
                    + normal * (cfg.swing_height * 4.0 * phase * (1.0 - phase));
                let local = rot.inverse() * (pos - p) - self.thigh_offset[k];
                let (thigh, calf) = leg::joint_angles(local[0], local[2]);
                targets[3 * k..3 * k + 3].copy_from_slice(&[0.0, thigh, calf]);
            }
        }
        for (i, t) in targets.iter_mut().enumerate() {
            let [lo, hi] = idx.ctrl_range[i];
            *t = t.clamp(lo, hi);
        }
        targets
    }
}

/// The crawl drives an episode like any controller.
impl guro_sim::Controller for ForceCrawl {
    fn act(
        &mut self,
        _task: &dyn guro_sim::Task,
        world: &mut guro_sim::World,
        action: &mut [f64],
    ) -> Result<(), guro_sim::BoxError> {
        ForceCrawl::act(self, world.data_mut(), action);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use guro_sim::{World, make_task};

    #[test]
    fn the_crawl_lifts_one_foot_at_a_time_and_each_once_per_period() {
        let (period, share) = (4.0, 0.06);
        let mut lifts = [0usize; 4];
        let mut was = [false; 4];
        for i in 0..4000 {
            let t = i as f64 * 0.002;
            let s = crawl_swing_phase(t, period, share);
            assert!(s.iter().filter(|x| x.is_some()).count() <= 1, "two feet up at t = {t}");
            for k in 0..4 {
                if s[k].is_some() && !was[k] {
                    lifts[k] += 1;
                }
                was[k] = s[k].is_some();
            }
        }
        assert_eq!(lifts, [2, 2, 2, 2]);
        assert!(crawl_swing_phase(-0.1, period, share).iter().all(Option::is_none));
    }

    #[test]
    fn distributed_forces_stay_in_the_cone_even_when_the_wrench_asks_for_more() {
        let n = Vector3::new(-(15f64.to_radians().sin()), 0.0, 15f64.to_radians().cos());
        let feet = [
            Vector3::new(0.24, -0.14, 0.0),
            Vector3::new(0.24, 0.14, 0.0),
            Vector3::new(-0.24, -0.14, 0.0),
            Vector3::new(-0.24, 0.14, 0.0),
        ];
        let com = Vector3::new(0.0, 0.0, 0.4);
        // weight plus a large sideways push: the cone cannot deliver it all
        let wrench = DVector::from_vec(vec![0.0, 80.0, 230.0, 0.0, 0.0, 0.0]);
        let mu = 0.3;
        let feet: Vec<(usize, Vector3<f64>)> = feet.into_iter().enumerate().collect();
        let f = ForceDistribution::new(mu, 16).solve(&wrench, &feet, &com, &n);
        for fk in &f {
            let fn_ = fk.dot(&n);
            let ft = (fk - n * fn_).norm();
            assert!(fn_ >= 0.0 && ft <= mu * fn_ + 1e-9, "force {fk:?} leaves the cone");
        }
        let total_z: f64 = f.iter().map(|f| f.z).sum();
        assert!((total_z - 230.0).abs() < 10.0, "weight not carried: {total_z}");
        // and a wrench the cone can deliver is delivered
        let weight = DVector::from_vec(vec![0.0, 0.0, 230.0, 0.0, 0.0, 0.0]);
        let f = ForceDistribution::new(mu, 16).solve(&weight, &feet, &com, &n);
        let total: Vector3<f64> = f.iter().sum();
        assert!((total - Vector3::new(0.0, 0.0, 230.0)).norm() < 1.0, "{total:?}");
    }

    #[test]
    fn the_sway_target_lies_inside_the_support_triangle() {
        // a square stance, and the skewed one of a long stride (the front feet ahead of the
        // centre of mass, where the front edge does not cross the cut)
        let stances = [
            [
                Vector3::new(0.3, -0.14, 0.0),
                Vector3::new(0.2, 0.15, 0.0),
                Vector3::new(-0.25, -0.13, 0.0),
                Vector3::new(-0.2, 0.14, 0.0),
            ],
            [
                Vector3::new(0.21, -0.13, 0.0),
                Vector3::new(0.36, 0.12, 0.0),
                Vector3::new(-0.26, -0.12, 0.0),
                Vector3::new(-0.15, 0.11, 0.0),
            ],
        ];
        // twice the signed area of (a, b, p): positive when p is left of a → b
        let side =
            |a: &Vector3<f64>, b: &Vector3<f64>, x: f64, y: f64| (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x);
        for feet in &stances {
            for lifted in 0..4 {
                let tri: Vec<&Vector3<f64>> = (0..4).filter(|&k| k != lifted).map(|k| &feet[k]).collect();
                for x in [-0.1, -0.015, 0.0, 0.1] {
                    let y = sway_target(feet, lifted, x);
                    let s: Vec<f64> = (0..3).map(|i| side(tri[i], tri[(i + 1) % 3], x, y)).collect();
                    let inside = s.iter().all(|&v| v > 0.0) || s.iter().all(|&v| v < 0.0);
                    assert!(inside, "lifted {lifted} x {x}: y {y} is outside the triangle {tri:?}");
                }
            }
        }
        // the skewed stance, RR lifted, cut at x = −0.015: between the FR–RL diagonal and the
        // FL–RL edge, not at FR's y (the front edge FR–FL lies ahead of the cut)
        let feet = &stances[1];
        let on = |a: &Vector3<f64>, b: &Vector3<f64>, x: f64| a.y + (b.y - a.y) * (x - a.x) / (b.x - a.x);
        let want = 0.5 * (on(&feet[0], &feet[3], -0.015) + on(&feet[1], &feet[3], -0.015));
        assert!((sway_target(feet, 2, -0.015) - want).abs() < 1e-12);
    }

    #[test]
    fn bad_settings_and_robots_are_refused() {
        let task = make_task("incline", 0).unwrap();
        for bad in [
            CrawlConfig { speed: f64::NAN, ..CrawlConfig::default() },
            CrawlConfig { swing_share: 0.3, ..CrawlConfig::default() },
            CrawlConfig { cone_edges: 2, ..CrawlConfig::default() },
            CrawlConfig { sway: 1.5, ..CrawlConfig::default() },
        ] {
            let err = ForceCrawl::new(task.clone(), bad).unwrap_err().to_string();
            assert!(err.contains("crawl."), "{err}");
        }
        let cfg: Result<CrawlConfig, _> = toml::from_str("speeed = 0.1");
        assert!(cfg.is_err());

        // a robot whose thigh body is named differently: the task builds, the crawl refuses it
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("robot.xml");
        let xml = guro_sim::robot::ALIENGO_XML.replace(r#"<body name="FR_thigh""#, r#"<body name="FR_upper""#);
        std::fs::write(&path, xml).unwrap();
        let cfg = guro_sim::LocomotionConfig::preset("incline", 0).unwrap();
        let task = Arc::new(LocomotionTask::new(cfg, &guro_sim::scene::RobotSource::File(path)).unwrap());
        let err = ForceCrawl::new(task, CrawlConfig::default()).unwrap_err().to_string();
        assert!(err.contains("FR_thigh"), "{err}");
    }

    /// The claim of this module, on the real task: the crawl climbs the μ 0.3 incline (a
    /// standing robot slides down it), acting through the same action space as MPPI.
    #[test]
    fn the_crawl_climbs_the_low_friction_incline() {
        let task = make_task("incline-steep", 0).unwrap();
        let mut crawl = ForceCrawl::new(task.clone(), CrawlConfig::default()).unwrap();
        let mut world = World::new(task.as_ref(), 0, 0);
        let start = task.progress(world.data());
        let mut action = vec![0.0; task.act_dim()];
        for step in 0..300 {
            crawl.act(world.data_mut(), &mut action);
            let out = world.step_no_reset(task.as_ref(), &action);
            assert!(!out.done || out.truncated, "fell at control step {step}");
        }
        let climbed = task.progress(world.data()) - start;
        // 5.5 s of walking at 0.1 m/s is 0.55 m
        assert!(climbed > 0.3, "climbed only {climbed:.3} m");
    }
}
