//! The Unitree AlienGo: its MJCF, joint order, standing pose and the indices a task needs.
//!
//! The model lives in `assets/aliengo/aliengo.xml` (embedded in the crate as [`ALIENGO_XML`]);
//! its numbers come from Unitree's published URDF, see the comment at the top of that file.

use mujoco_rs::prelude::*;

use crate::{Result, SimError};

/// The AlienGo MJCF, embedded at build time from `assets/aliengo/aliengo.xml`.
pub const ALIENGO_XML: &str = include_str!("../../../assets/aliengo/aliengo.xml");

/// Number of actuated joints, i.e. the action dimension.
pub const NUM_JOINTS: usize = 12;

/// The four legs in action order.
pub const LEGS: [&str; 4] = ["FR", "FL", "RR", "RL"];

/// Joint names in action order: for each leg in [`LEGS`], hip, thigh, calf.
pub const JOINT_NAMES: [&str; NUM_JOINTS] = [
    "FR_hip_joint",
    "FR_thigh_joint",
    "FR_calf_joint",
    "FL_hip_joint",
    "FL_thigh_joint",
    "FL_calf_joint",
    "RR_hip_joint",
    "RR_thigh_joint",
    "RR_calf_joint",
    "RL_hip_joint",
    "RL_thigh_joint",
    "RL_calf_joint",
];

/// Unitree's standing pose (hip 0, thigh 0.67, calf −1.3 rad) in action order; the action
/// origin: `q* = HOME_POSE + action_scale · a`.
pub const HOME_POSE: [f64; NUM_JOINTS] = [0.0, 0.67, -1.3, 0.0, 0.67, -1.3, 0.0, 0.67, -1.3, 0.0, 0.67, -1.3];

/// Height of the trunk origin above flat ground in the `home` keyframe (m).
pub const HOME_HEIGHT: f64 = 0.425;

/// Model indices of everything a locomotion task reads, resolved once by name.
///
/// # Example
/// ```
/// use guro_sim::Task;
/// let task = guro_sim::make_task("flat", 0).unwrap();
/// let idx = guro_sim::robot::RobotIndex::resolve(task.model(), "scene").unwrap();
/// assert_eq!(idx.joint_qpos.len(), 12);
/// ```
#[derive(Debug, Clone)]
pub struct RobotIndex {
    /// Body id of the trunk.
    pub trunk_body: usize,
    /// qpos address of each actuated joint, action order.
    pub joint_qpos: [usize; NUM_JOINTS],
    /// qvel (dof) address of each actuated joint, action order.
    pub joint_dof: [usize; NUM_JOINTS],
    /// Actuator id of each joint's servo, action order.
    pub actuator: [usize; NUM_JOINTS],
    /// Force limit of each servo (N·m), action order.
    pub effort_limit: [f64; NUM_JOINTS],
    /// Control range of each servo (rad), action order.
    pub ctrl_range: [[f64; 2]; NUM_JOINTS],
    /// Geom id of each foot sphere, [`LEGS`] order.
    pub foot_geoms: [usize; 4],
    /// Radius of the foot spheres (m).
    pub foot_radius: f64,
    /// `true` for geoms whose contact with the terrain ends an episode (trunk, hips, thighs).
    pub forbidden_contact: Vec<bool>,
    /// `true` for geoms that belong to the robot.
    pub robot_geom: Vec<bool>,
    /// Index of the `home` keyframe.
    pub home_key: usize,
}

fn id_of(model: &MjModel, kind: MjtObjBase, kind_name: &'static str, name: &str, file: &str) -> Result<usize> {
    model.name_to_id(kind, name).ok_or_else(|| SimError::MissingElement {
        file: file.to_string(),
        kind: kind_name,
        name: name.to_string(),
    })
}

impl RobotIndex {
    /// Looks up every AlienGo element by name in `model` (compiled from `file`).
    ///
    /// # Errors
    /// [`SimError::MissingElement`] naming the first body, joint, geom, actuator or keyframe
    /// that the model lacks.
    pub fn resolve(model: &MjModel, file: &str) -> Result<Self> {
        let trunk_body = id_of(model, MjtObjBase::mjOBJ_BODY, "body", "trunk", file)?;
        let jnt_qposadr = model.jnt_qposadr();
        let jnt_dofadr = model.jnt_dofadr();
        let mut joint_qpos = [0; NUM_JOINTS];
        let mut joint_dof = [0; NUM_JOINTS];
        let mut actuator = [0; NUM_JOINTS];
        let mut effort_limit = [0.0; NUM_JOINTS];
        let mut ctrl_range = [[0.0; 2]; NUM_JOINTS];
        for (i, jname) in JOINT_NAMES.iter().enumerate() {
            let j = id_of(model, MjtObjBase::mjOBJ_JOINT, "joint", jname, file)?;
            joint_qpos[i] = jnt_qposadr[j] as usize;
            joint_dof[i] = jnt_dofadr[j] as usize;
            let aname = jname.trim_end_matches("_joint");
            let a = id_of(model, MjtObjBase::mjOBJ_ACTUATOR, "actuator", aname, file)?;
            actuator[i] = a;
            let fr = model.actuator_forcerange()[a];
            effort_limit[i] = fr[0].abs().max(fr[1].abs()).max(1e-9);
            ctrl_range[i] = model.actuator_ctrlrange()[a];
        }
        let mut foot_geoms = [0; 4];
        for (k, leg) in LEGS.iter().enumerate() {
            foot_geoms[k] = id_of(model, MjtObjBase::mjOBJ_GEOM, "geom", &format!("{leg}_foot"), file)?;
        }
        let foot_radius = model.geom_size()[foot_geoms[0]][0];
        let ngeom = model.ngeom() as usize;
        let mut forbidden_contact = vec![false; ngeom];
        forbidden_contact[id_of(model, MjtObjBase::mjOBJ_GEOM, "geom", "trunk", file)?] = true;
        for leg in LEGS {
            for part in ["hip", "thigh"] {
                forbidden_contact[id_of(model, MjtObjBase::mjOBJ_GEOM, "geom", &format!("{leg}_{part}"), file)?] = true;
            }
        }
        // A geom is the robot's when its body descends from the trunk.
        let geom_body = model.geom_bodyid();
        let body_root = model.body_rootid();
        let trunk_root = body_root[trunk_body];
        let robot_geom =
            (0..ngeom).map(|g| body_root[geom_body[g] as usize] == trunk_root && geom_body[g] != 0).collect();
        let home_key = id_of(model, MjtObjBase::mjOBJ_KEY, "keyframe", "home", file)?;
        Ok(Self {
            trunk_body,
            joint_qpos,
            joint_dof,
            actuator,
            effort_limit,
            ctrl_range,
            foot_geoms,
            foot_radius,
            forbidden_contact,
            robot_geom,
            home_key,
        })
    }
}
