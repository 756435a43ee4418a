//! Sagittal-plane kinematics of one AlienGo leg (thigh and calf joints, hip abduction at 0).
//!
//! In the frame of the thigh joint (x forward, z up), with thigh angle θ₁ and calf angle θ₂
//! (both about y, Unitree's signs: θ₂ < 0 bends the knee backwards), the foot centre is
//!
//! x = −l₁ sin θ₁ − l₂ sin(θ₁ + θ₂),  z = −l₁ cos θ₁ − l₂ cos(θ₁ + θ₂)
//!
//! with l₁ = l₂ = 0.25 m. [`foot_position`] is this map and [`joint_angles`] its inverse on the
//! knee-backwards branch.

/// Thigh length l₁ (thigh joint to knee) (m).
pub const THIGH_LENGTH: f64 = 0.25;
/// Calf length l₂ (knee to foot centre) (m).
pub const CALF_LENGTH: f64 = 0.25;

/// Foot centre (x, z) in the thigh-joint frame for thigh angle `thigh` and calf angle `calf`
/// (rad).
///
/// # Example
/// ```
/// // Unitree's stand (0.67, −1.3) puts the foot 0.4 m under the thigh joint.
/// let (x, z) = guro_sim::leg::foot_position(0.67, -1.3);
/// assert!(x.abs() < 0.01 && (z + 0.398).abs() < 0.001);
/// ```
#[must_use]
pub fn foot_position(thigh: f64, calf: f64) -> (f64, f64) {
    let x = -THIGH_LENGTH * thigh.sin() - CALF_LENGTH * (thigh + calf).sin();
    let z = -THIGH_LENGTH * thigh.cos() - CALF_LENGTH * (thigh + calf).cos();
    (x, z)
}

/// Thigh and calf angles (rad) that put the foot centre at (x, z) in the thigh-joint frame,
/// knee bent backwards (calf < 0). Targets out of reach are pulled onto the reachable annulus.
///
/// # Example
/// ```
/// use guro_sim::leg::{foot_position, joint_angles};
/// let (t, c) = joint_angles(0.05, -0.35);
/// let (x, z) = foot_position(t, c);
/// assert!((x - 0.05).abs() < 1e-12 && (z + 0.35).abs() < 1e-12);
/// assert!(c < 0.0);
/// ```
#[must_use]
pub fn joint_angles(x: f64, z: f64) -> (f64, f64) {
    let (l1, l2) = (THIGH_LENGTH, CALF_LENGTH);
    let reach = (x * x + z * z).sqrt().clamp((l1 - l2).abs() + 1e-6, l1 + l2 - 1e-6);
    let cos_knee = ((reach * reach - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
    let calf = -cos_knee.acos();
    // direction of the foot from straight down, then the knee's offset from that line
    let alpha = (-x).atan2(-z);
    let beta = (l2 * calf.sin()).atan2(l1 + l2 * calf.cos());
    (alpha - beta, calf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_kinematics_inverts_forward_kinematics_over_the_workspace() {
        for thigh in [-0.3, 0.2, 0.67, 1.2] {
            for calf in [-2.5, -1.8, -1.3, -0.7] {
                let (x, z) = foot_position(thigh, calf);
                let (t, c) = joint_angles(x, z);
                assert!((t - thigh).abs() < 1e-9 && (c - calf).abs() < 1e-9, "{thigh} {calf} → {t} {c}");
            }
        }
    }

    #[test]
    fn unreachable_targets_give_finite_angles() {
        let (t, c) = joint_angles(0.0, -2.0);
        assert!(t.is_finite() && c.is_finite());
        let (x, z) = foot_position(t, c);
        assert!((x * x + z * z).sqrt() <= THIGH_LENGTH + CALF_LENGTH);
    }
}
