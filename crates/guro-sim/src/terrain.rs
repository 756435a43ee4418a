//! Terrain: the ground a task is played on, as MJCF and as an exact height function.
//!
//! Every terrain knows its own height `h(x, y)` in closed form (the same numbers MuJoCo
//! collides with), so costs, observations and success checks need no ray casts.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::{Result, SimError};

/// Terrain settings; `kind` selects the shape and the other fields its parameters.
///
/// Defaults are the values of DESIGN §6; a task preset overrides `kind` and `friction`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainConfig {
    /// Which terrain to build.
    pub kind: TerrainKind,
    /// Sliding friction of the ground (and, on the incline, of the feet). Default 1.0.
    pub friction: f64,
    /// Heightfield: largest relief (m). Default 0.06.
    pub relief: f64,
    /// Heightfield: spatial scale of the bumps (m). Default 0.2.
    pub bump_scale: f64,
    /// Heightfield: seed of the relief; the same seed gives the same ground. Default 0.
    pub seed: u64,
    /// Stairs: number of steps. Default 8.
    pub steps: usize,
    /// Stairs: tread depth (m). Default 0.30.
    pub tread: f64,
    /// Stairs: riser height (m). Default 0.10.
    pub riser: f64,
    /// Stairs: distance from the start position to the first step (m). Default 1.0.
    pub first_step: f64,
    /// Incline: slope angle (degrees). Default 15.
    pub slope_deg: f64,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            kind: TerrainKind::Flat,
            friction: 1.0,
            relief: 0.06,
            bump_scale: 0.2,
            seed: 0,
            steps: 8,
            tread: 0.30,
            riser: 0.10,
            first_step: 1.0,
            slope_deg: 15.0,
        }
    }
}

/// The shape of the ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TerrainKind {
    /// A horizontal plane.
    Flat,
    /// A seeded heightfield with a flat start pad.
    Heightfield,
    /// A flight of stairs with a platform on top.
    Stairs,
    /// A plane pitched up along +x.
    Incline,
}

/// Extent of the heightfield (m): x from −2 to 14, y from −2 to 2, vertices every 5 cm.
const HF_X: (f64, f64) = (-2.0, 14.0);
const HF_Y: (f64, f64) = (-2.0, 2.0);
const HF_RES: f64 = 0.05;
/// The heightfield is flat (zero) for x ≤ `PAD_END − PAD_RAMP` and full relief from `PAD_END`.
const PAD_END: f64 = 0.8;
const PAD_RAMP: f64 = 0.5;
/// Width of the stairs (m), centred on y = 0.
const STAIR_WIDTH: f64 = 2.0;
/// Length of the top platform (m).
const PLATFORM_LEN: f64 = 3.0;

/// A built terrain: its parameters plus, for a heightfield, the elevation grid.
#[derive(Debug, Clone)]
pub struct Terrain {
    config: TerrainConfig,
    /// Heightfield vertices, row-major: row `r` is y = y0 + r·res, column `c` is x = x0 + c·res.
    /// Normalised to [0, 1] and rounded to f32 (MuJoCo's storage); the height is `relief · value`.
    grid: Vec<f64>,
    nrow: usize,
    ncol: usize,
}

fn check(key: &str, ok: bool, message: &str) -> Result<()> {
    if ok { Ok(()) } else { Err(SimError::InvalidConfig { key: key.into(), message: message.into() }) }
}

impl Terrain {
    /// Builds the terrain described by `config` (generates the heightfield from its seed).
    ///
    /// # Errors
    /// [`SimError::InvalidConfig`] when a parameter is not finite or out of range.
    ///
    /// # Example
    /// ```
    /// use guro_sim::terrain::{Terrain, TerrainConfig, TerrainKind};
    /// let t = Terrain::new(TerrainConfig { kind: TerrainKind::Stairs, ..Default::default() }).unwrap();
    /// assert_eq!(t.height(0.0, 0.0), 0.0);
    /// assert!((t.height(1.15, 0.0) - 0.10).abs() < 1e-12);
    /// ```
    pub fn new(config: TerrainConfig) -> Result<Self> {
        let c = &config;
        check("terrain.friction", c.friction.is_finite() && c.friction > 0.0, "a finite friction > 0")?;
        check("terrain.relief", c.relief.is_finite() && c.relief > 0.0 && c.relief < 1.0, "a relief in (0, 1) m")?;
        check("terrain.bump_scale", c.bump_scale.is_finite() && c.bump_scale >= HF_RES, "a bump scale ≥ 0.05 m")?;
        check("terrain.steps", (1..=50).contains(&c.steps), "between 1 and 50 steps")?;
        check("terrain.tread", c.tread.is_finite() && c.tread >= 0.1 && c.tread <= 2.0, "a tread in [0.1, 2] m")?;
        check("terrain.riser", c.riser.is_finite() && c.riser > 0.0 && c.riser <= 0.3, "a riser in (0, 0.3] m")?;
        check("terrain.first_step", c.first_step.is_finite() && c.first_step >= 0.5, "a distance ≥ 0.5 m")?;
        check("terrain.slope_deg", c.slope_deg.is_finite() && c.slope_deg.abs() < 45.0, "a slope within ±45°")?;
        let (grid, nrow, ncol) =
            if config.kind == TerrainKind::Heightfield { generate_heightfield(&config) } else { (Vec::new(), 0, 0) };
        Ok(Self { config, grid, nrow, ncol })
    }

    /// The parameters this terrain was built from.
    #[must_use]
    pub fn config(&self) -> &TerrainConfig {
        &self.config
    }

    /// Ground height (m) under the point (x, y).
    ///
    /// # Example
    /// ```
    /// use guro_sim::terrain::{Terrain, TerrainConfig, TerrainKind};
    /// let t = Terrain::new(TerrainConfig { kind: TerrainKind::Incline, ..Default::default() }).unwrap();
    /// assert!((t.height(1.0, 0.3) - 15f64.to_radians().tan()).abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let c = &self.config;
        match c.kind {
            TerrainKind::Flat => 0.0,
            TerrainKind::Incline => x * c.slope_deg.to_radians().tan(),
            TerrainKind::Stairs => {
                if y.abs() > STAIR_WIDTH / 2.0 || x < c.first_step {
                    return 0.0;
                }
                let top = c.first_step + c.steps as f64 * c.tread;
                if x >= top + PLATFORM_LEN {
                    0.0
                } else if x >= top {
                    c.steps as f64 * c.riser
                } else {
                    (((x - c.first_step) / c.tread).floor() + 1.0) * c.riser
                }
            }
            TerrainKind::Heightfield => self.heightfield_height(x, y),
        }
    }

    /// Distance to travel along [`Terrain::forward`] from the start to reach the stairs' top
    /// platform; `None` for other terrains.
    #[must_use]
    pub fn platform_start(&self) -> Option<f64> {
        (self.config.kind == TerrainKind::Stairs)
            .then_some(self.config.first_step + self.config.steps as f64 * self.config.tread)
    }

    /// Unit vector of "forward" for progress: +x, or up the slope on the incline.
    #[must_use]
    pub fn forward(&self) -> [f64; 3] {
        match self.config.kind {
            TerrainKind::Incline => {
                let a = self.config.slope_deg.to_radians();
                [a.cos(), 0.0, a.sin()]
            }
            _ => [1.0, 0.0, 0.0],
        }
    }

    /// Unit surface normal at the start position (the robot is placed along it on reset).
    #[must_use]
    pub fn start_normal(&self) -> [f64; 3] {
        match self.config.kind {
            TerrainKind::Incline => {
                let a = self.config.slope_deg.to_radians();
                [-a.sin(), 0.0, a.cos()]
            }
            _ => [0.0, 0.0, 1.0],
        }
    }

    fn heightfield_height(&self, x: f64, y: f64) -> f64 {
        // Same triangulation as MuJoCo's heightfield collider: each cell is split along the
        // diagonal from (c, r) to (c+1, r+1).
        let u = ((x - HF_X.0) / HF_RES).clamp(0.0, (self.ncol - 1) as f64);
        let v = ((y - HF_Y.0) / HF_RES).clamp(0.0, (self.nrow - 1) as f64);
        let c = (u.floor() as usize).min(self.ncol - 2);
        let r = (v.floor() as usize).min(self.nrow - 2);
        let (fu, fv) = (u - c as f64, v - r as f64);
        let z = |rr: usize, cc: usize| self.grid[rr * self.ncol + cc];
        let (z00, z10, z01, z11) = (z(r, c), z(r, c + 1), z(r + 1, c), z(r + 1, c + 1));
        let h = if fu >= fv {
            z00 + fu * (z10 - z00) + fv * (z11 - z10)
        } else {
            z00 + fv * (z01 - z00) + fu * (z11 - z01)
        };
        h * self.config.relief
    }

    /// The terrain as MJCF: `<asset>` children and `<worldbody>` children.
    ///
    /// Terrain geoms have contype 0 / conaffinity 1 (they collide with the robot only) and
    /// priority 1, so their friction is the one used at every contact with the robot.
    #[must_use]
    pub fn mjcf(&self) -> (String, String) {
        let c = &self.config;
        let mu = c.friction;
        let common = format!(r#"contype="0" conaffinity="1" condim="3" priority="1" friction="{mu} 0.005 0.0001""#);
        let mut asset = String::from(
            r#"    <texture name="grid" type="2d" builtin="checker" rgb1="0.32 0.36 0.40" rgb2="0.24 0.27 0.30" width="512" height="512" mark="edge" markrgb="0.5 0.5 0.5"/>
    <material name="ground" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0.05"/>
"#,
        );
        let mut body = String::new();
        match c.kind {
            TerrainKind::Flat => {
                body += &format!(
                    r#"    <geom name="floor" type="plane" size="0 0 0.05" material="ground" {common}/>
"#
                );
            }
            TerrainKind::Incline => {
                let a = c.slope_deg.to_radians();
                body += &format!(
                    r#"    <geom name="floor" type="plane" size="30 6 0.05" euler="0 {:.17} 0" material="ground" {common}/>
"#,
                    -a
                );
            }
            TerrainKind::Stairs => {
                body += &format!(
                    r#"    <geom name="floor" type="plane" size="0 0 0.05" material="ground" {common}/>
"#
                );
                let w = STAIR_WIDTH / 2.0;
                for i in 0..c.steps {
                    let x0 = c.first_step + i as f64 * c.tread;
                    let h = (i + 1) as f64 * c.riser;
                    body += &format!(
                        r#"    <geom name="step{i}" type="box" size="{} {w} {}" pos="{} 0 {}" rgba="0.45 0.42 0.38 1" {common}/>
"#,
                        c.tread / 2.0,
                        h / 2.0,
                        x0 + c.tread / 2.0,
                        h / 2.0
                    );
                }
                let top = c.first_step + c.steps as f64 * c.tread;
                let h = c.steps as f64 * c.riser;
                body += &format!(
                    r#"    <geom name="platform" type="box" size="{} {w} {}" pos="{} 0 {}" rgba="0.5 0.47 0.42 1" {common}/>
"#,
                    PLATFORM_LEN / 2.0,
                    h / 2.0,
                    top + PLATFORM_LEN / 2.0,
                    h / 2.0
                );
            }
            TerrainKind::Heightfield => {
                // MJCF lists elevation rows from +y down to −y; MuJoCo stores them flipped.
                let values: Vec<String> =
                    self.grid.chunks(self.ncol).rev().flatten().map(|&v| format!("{}", v as f32)).collect();
                asset += &format!(
                    "    <hfield name=\"terrain\" nrow=\"{}\" ncol=\"{}\" size=\"{} {} {} 0.1\" elevation=\"{}\"/>\n",
                    self.nrow,
                    self.ncol,
                    (HF_X.1 - HF_X.0) / 2.0,
                    (HF_Y.1 - HF_Y.0) / 2.0,
                    c.relief,
                    values.join(" ")
                );
                body += &format!(
                    r#"    <geom name="floor" type="hfield" hfield="terrain" pos="{} {} 0" material="ground" {common}/>
"#,
                    (HF_X.0 + HF_X.1) / 2.0,
                    (HF_Y.0 + HF_Y.1) / 2.0
                );
            }
        }
        (asset, body)
    }
}

/// Value noise: uniform random heights on a lattice of spacing `bump_scale`, interpolated with
/// smoothstep, faded in after the start pad, then normalised to exactly [0, 1].
fn generate_heightfield(c: &TerrainConfig) -> (Vec<f64>, usize, usize) {
    let ncol = ((HF_X.1 - HF_X.0) / HF_RES).round() as usize + 1;
    let nrow = ((HF_Y.1 - HF_Y.0) / HF_RES).round() as usize + 1;
    let mut rng = ChaCha8Rng::seed_from_u64(c.seed ^ 0x6775_726f_7465_7272);
    let lx = ((HF_X.1 - HF_X.0) / c.bump_scale).ceil() as usize + 2;
    let ly = ((HF_Y.1 - HF_Y.0) / c.bump_scale).ceil() as usize + 2;
    let lattice: Vec<f64> = (0..lx * ly).map(|_| rng.random::<f64>()).collect();
    let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
    let mut grid = vec![0.0; nrow * ncol];
    for r in 0..nrow {
        for col in 0..ncol {
            let x = HF_X.0 + col as f64 * HF_RES;
            let y = HF_Y.0 + r as f64 * HF_RES;
            let gx = (x - HF_X.0) / c.bump_scale;
            let gy = (y - HF_Y.0) / c.bump_scale;
            let (ix, iy) = (gx.floor() as usize, gy.floor() as usize);
            let (tx, ty) = (smooth(gx - ix as f64), smooth(gy - iy as f64));
            let l = |a: usize, b: usize| lattice[b * lx + a];
            let top = l(ix, iy) * (1.0 - tx) + l(ix + 1, iy) * tx;
            let bot = l(ix, iy + 1) * (1.0 - tx) + l(ix + 1, iy + 1) * tx;
            let fade = ((x - (PAD_END - PAD_RAMP)) / PAD_RAMP).clamp(0.0, 1.0);
            grid[r * ncol + col] = (top * (1.0 - ty) + bot * ty) * smooth(fade);
        }
    }
    let max = grid.iter().cloned().fold(f64::MIN, f64::max).max(1e-12);
    for v in &mut grid {
        // MuJoCo stores heightfields in f32: keep exactly the values it collides with.
        *v = f64::from((*v / max) as f32);
    }
    (grid, nrow, ncol)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heightfield_is_seeded_and_normalised() {
        let cfg = TerrainConfig { kind: TerrainKind::Heightfield, seed: 3, ..Default::default() };
        let a = Terrain::new(cfg.clone()).unwrap();
        let b = Terrain::new(cfg.clone()).unwrap();
        let c = Terrain::new(TerrainConfig { seed: 4, ..cfg }).unwrap();
        assert_eq!(a.grid, b.grid);
        assert_ne!(a.grid, c.grid);
        let max = a.grid.iter().cloned().fold(f64::MIN, f64::max);
        let min = a.grid.iter().cloned().fold(f64::MAX, f64::min);
        assert_eq!(max, 1.0);
        assert_eq!(min, 0.0);
        // flat start pad
        assert_eq!(a.height(0.0, 0.0), 0.0);
        assert!(a.height(3.0, 0.5) >= 0.0 && a.height(3.0, 0.5) <= 0.06);
    }

    #[test]
    fn invalid_values_name_the_key() {
        let err = Terrain::new(TerrainConfig { riser: f64::NAN, ..Default::default() }).unwrap_err();
        assert!(err.to_string().contains("terrain.riser"), "{err}");
    }
}
