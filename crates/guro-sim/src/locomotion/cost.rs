//! The terms of the stage cost ℓ and their weighted sum.

use serde::Serialize;

use super::CostWeights;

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
    /// Σ_feet (z_f − z_f*)².
    pub gait: f64,
    /// 1 if the state is a failure state.
    pub fall: f64,
}

impl CostTerms {
    /// Each term's name and weighted value w_i · term_i, in declaration order (the order of
    /// the sum ℓ).
    #[must_use]
    pub fn contributions(&self, w: &CostWeights) -> [(&'static str, f64); 12] {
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
