//! The crawl's settings.

use serde::{Deserialize, Serialize};

use crate::MpcError;

/// Settings of [`ForceCrawl`](crate::ForceCrawl). The defaults are the values that climb the μ 0.3 incline.
///
/// # Example
/// ```
/// use guro_mpc::crawl::CrawlConfig;
/// let c = CrawlConfig::default();
/// assert_eq!((c.speed, c.period), (0.1, 2.5));
/// assert!(c.validate().is_ok());
/// assert!(CrawlConfig { friction_margin: 1.5, ..c }.validate().is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrawlConfig {
    /// Speed along the task's forward direction (m/s). Default 0.1.
    pub speed: f64,
    /// Gait period: every foot steps once per period (s). Default 2.5.
    pub period: f64,
    /// Share of the period each swing takes. The rest of the foot's quarter period sways the
    /// body. Default 0.06, at most 0.25.
    pub swing_share: f64,
    /// Swing-foot lift (m). Default 0.04.
    pub swing_height: f64,
    /// How far the centre of mass sways towards the middle of the support triangle before
    /// each lift (`sway_target`): 0 = not at all, 1 = all the way. Default 0.3. A full sway
    /// asks for more sideways acceleration than the cone leaves (see the module docs).
    pub sway: f64,
    /// Share of the friction coefficient the planned foot forces may use. Default 0.99.
    pub friction_margin: f64,
    /// Edges of the pyramid inscribed in each friction cone. Default 16.
    pub cone_edges: usize,
    /// Largest uphill acceleration asked for (m/s²). Default 0.3 (the cone's limit on the
    /// incline).
    pub max_accel_up: f64,
    /// Largest sideways acceleration asked for (m/s²). Default 0.3.
    pub max_accel_side: f64,
    /// Time standing still before the first step (s). Default 0.5.
    pub start_delay: f64,
}

impl Default for CrawlConfig {
    fn default() -> Self {
        Self {
            speed: 0.1,
            period: 2.5,
            swing_share: 0.06,
            swing_height: 0.04,
            sway: 0.3,
            friction_margin: 0.99,
            cone_edges: 16,
            max_accel_up: 0.3,
            max_accel_side: 0.3,
            start_delay: 0.5,
        }
    }
}

impl CrawlConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`MpcError::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), MpcError> {
        let check = |field: &str, ok: bool, expected: &str| {
            if ok {
                Ok(())
            } else {
                Err(MpcError::InvalidConfig { field: format!("crawl.{field}"), expected: expected.into() })
            }
        };
        let finite = |x: f64| x.is_finite();
        check("speed", finite(self.speed) && self.speed >= 0.0, "a finite speed ≥ 0")?;
        check("period", finite(self.period) && self.period > 0.0, "a finite period > 0")?;
        check(
            "swing_share",
            finite(self.swing_share) && self.swing_share > 0.0 && self.swing_share < 0.25,
            "a share in (0, 0.25)",
        )?;
        check("swing_height", finite(self.swing_height) && self.swing_height >= 0.0, "a finite height ≥ 0")?;
        check("sway", finite(self.sway) && (0.0..=1.0).contains(&self.sway), "a share in [0, 1]")?;
        check(
            "friction_margin",
            finite(self.friction_margin) && self.friction_margin > 0.0 && self.friction_margin <= 1.0,
            "a share in (0, 1]",
        )?;
        check("cone_edges", self.cone_edges >= 3, "at least 3 edges")?;
        check("max_accel_up", finite(self.max_accel_up) && self.max_accel_up >= 0.0, "a finite acceleration ≥ 0")?;
        check(
            "max_accel_side",
            finite(self.max_accel_side) && self.max_accel_side >= 0.0,
            "a finite acceleration ≥ 0",
        )?;
        check("start_delay", finite(self.start_delay) && self.start_delay >= 0.0, "a finite time ≥ 0")
    }
}
