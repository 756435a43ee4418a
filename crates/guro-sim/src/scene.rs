//! Scene assembly: robot MJCF + terrain → one compiled [`MjModel`].

use std::path::Path;

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::MjVfs;

use crate::terrain::Terrain;
use crate::{Result, SimError};

/// Where the robot's MJCF comes from.
#[derive(Debug, Clone, Default)]
pub enum RobotSource {
    /// The AlienGo embedded in this crate ([`crate::robot::ALIENGO_XML`]).
    #[default]
    Embedded,
    /// An MJCF file on disk (same element names as the embedded AlienGo).
    File(std::path::PathBuf),
}

impl RobotSource {
    /// Human-readable name of the source, used in error messages.
    #[must_use]
    pub fn label(&self) -> String {
        match self {
            RobotSource::Embedded => "assets/aliengo/aliengo.xml (embedded)".into(),
            RobotSource::File(p) => p.display().to_string(),
        }
    }

    fn read(&self) -> Result<String> {
        match self {
            RobotSource::Embedded => Ok(crate::robot::ALIENGO_XML.to_string()),
            RobotSource::File(p) => {
                std::fs::read_to_string(p).map_err(|source| SimError::ReadAsset { path: p.clone(), source })
            }
        }
    }
}

/// A compiled scene and the MJCF it came from.
#[derive(Debug)]
pub struct Scene {
    /// The compiled model.
    pub model: MjModel,
    /// The top-level scene MJCF (it includes `robot.xml`).
    pub scene_xml: String,
    /// The robot MJCF that `scene_xml` includes.
    pub robot_xml: String,
}

/// Builds the scene `name`: the robot (included as `robot.xml`), a light, and the terrain.
///
/// # Errors
/// [`SimError::ReadAsset`] when the robot file cannot be read, [`SimError::Compile`] with
/// MuJoCo's own message when the MJCF is malformed.
///
/// # Example
/// ```
/// use guro_sim::{scene::{compile, RobotSource}, terrain::{Terrain, TerrainConfig}};
/// let terrain = Terrain::new(TerrainConfig::default()).unwrap();
/// let scene = compile("flat", &RobotSource::Embedded, &terrain).unwrap();
/// assert_eq!(scene.model.nu(), 12);
/// ```
pub fn compile(name: &str, robot: &RobotSource, terrain: &Terrain) -> Result<Scene> {
    let robot_xml = robot.read()?;
    let (asset, body) = terrain.mjcf();
    let scene_xml = format!(
        r#"<mujoco model="aliengo-{name}">
  <include file="robot.xml"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <asset>
{asset}  </asset>
  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
{body}  </worldbody>
</mujoco>
"#
    );
    // The robot file alone first: MuJoCo's message then names the robot file, not the scene.
    if let RobotSource::File(path) = robot {
        check_robot_file(path, &robot_xml)?;
    }
    let mut vfs = MjVfs::new();
    let vfs_err = |e: MjVfsError| SimError::Compile { file: "scene.xml".into(), message: e.to_string() };
    vfs.add_from_buffer("robot.xml", robot_xml.as_bytes()).map_err(vfs_err)?;
    vfs.add_from_buffer("scene.xml", scene_xml.as_bytes()).map_err(vfs_err)?;
    let model = MjModel::from_xml_vfs("scene.xml", &vfs).map_err(|e| SimError::Compile {
        file: format!("scene '{name}' with robot {}", robot.label()),
        message: mujoco_message(e),
    })?;
    Ok(Scene { model, scene_xml, robot_xml })
}

fn check_robot_file(path: &Path, xml: &str) -> Result<()> {
    MjModel::from_xml_string(xml)
        .map(drop)
        .map_err(|e| SimError::Compile { file: path.display().to_string(), message: mujoco_message(e) })
}

fn mujoco_message(e: MjModelError) -> String {
    match e {
        MjModelError::LoadFailed(m) => m,
        other => other.to_string(),
    }
}
