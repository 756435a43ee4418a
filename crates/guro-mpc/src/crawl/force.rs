//! Distributing a desired trunk wrench over the stance feet within their friction cones.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Projected Gauss–Seidel sweeps per force distribution (warm-started).
const SWEEPS: usize = 60;
/// Weight on the horizontal part of the foot forces in the force distribution.
const HORIZONTAL_WEIGHT: f64 = 1.0;

/// Splits a wrench on the trunk over the stance feet, keeping every foot force inside its
/// friction cone: the force distribution of a quadruped balance controller.
///
/// Each foot force is a non-negative combination of the edges of a pyramid inscribed in the
/// cone (friction coefficient `mu` around the surface normal), so every result is inside the
/// cone. Over those edge weights β ≥ 0 it minimises
///
/// |W (A G β − w)|² + h Σ |f_horizontal|² + ε |β|²
///
/// where w is the wrench (force, then moment about the centre of mass; world frame), A maps
/// foot forces to it, moments weigh 10×, and h = 1 prefers vertical foot forces. On a slope
/// those use the least of the cone, and the internal forces feet could push against each other
/// with cost nothing in the wrench. It is solved by projected Gauss–Seidel, warm-started from
/// the previous call's weights of the feet that stay down. The solver must converge: with 60
/// cold sweeps the incline crawl stalled at 0.1 m/s, with a converged solve it climbs.
///
/// # Example
/// ```
/// use guro_mpc::crawl::ForceDistribution;
/// use nalgebra::{DVector, Vector3};
/// let feet = [
///     (0, Vector3::new(0.24, -0.14, 0.0)), (1, Vector3::new(0.24, 0.14, 0.0)),
///     (2, Vector3::new(-0.24, -0.14, 0.0)), (3, Vector3::new(-0.24, 0.14, 0.0)),
/// ];
/// let com = Vector3::new(0.0, 0.0, 0.4);
/// let weight = DVector::from_vec(vec![0.0, 0.0, 230.0, 0.0, 0.0, 0.0]);
/// let mut split = ForceDistribution::new(0.3, 16);
/// let f = split.solve(&weight, &feet, &com, &Vector3::z());
/// let total: f64 = f.iter().map(|f| f.z).sum();
/// assert!((total - 230.0).abs() < 0.5);
/// // every foot pushes almost straight up: no internal forces between the feet
/// assert!(f.iter().all(|f| f.z > 0.0 && f.xy().norm() < 0.03 * f.z), "{f:?}");
/// ```
#[derive(Debug, Clone)]
pub struct ForceDistribution {
    pub(super) mu: f64,
    pub(super) edges: usize,
    /// Edge weights of each foot (by id) from the last call: the warm start.
    last: Vec<Vec<f64>>,
}

impl ForceDistribution {
    /// A distribution over pyramids of `edges` edges in cones of friction coefficient `mu`.
    #[must_use]
    pub fn new(mu: f64, edges: usize) -> Self {
        Self { mu, edges, last: Vec::new() }
    }

    /// Foot forces (one per entry of `feet`, given as (foot id, position)) that best apply
    /// `wrench` about `com` on a surface of normal `normal`. Foot ids index the warm start.
    pub fn solve(
        &mut self,
        wrench: &DVector<f64>,
        feet: &[(usize, Vector3<f64>)],
        com: &Vector3<f64>,
        normal: &Vector3<f64>,
    ) -> Vec<Vector3<f64>> {
        let (ns, edges) = (feet.len(), self.edges);
        if ns == 0 {
            return Vec::new();
        }
        // any unit tangent pair of the surface
        let t1 = if normal.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let t1 = (t1 - normal * t1.dot(normal)).normalize();
        let t2 = normal.cross(&t1);
        // a: the wrench of each foot force; g: the pyramid edges of each foot
        let mut a = DMatrix::<f64>::zeros(6, 3 * ns);
        let mut g = DMatrix::<f64>::zeros(3 * ns, edges * ns);
        let mut horizontal = DMatrix::<f64>::zeros(3 * ns, 3 * ns);
        for (j, (_, foot)) in feet.iter().enumerate() {
            a.view_mut((0, 3 * j), (3, 3)).copy_from(&Matrix3::identity());
            a.view_mut((3, 3 * j), (3, 3)).copy_from(&(foot - com).cross_matrix());
            horizontal[(3 * j, 3 * j)] = HORIZONTAL_WEIGHT;
            horizontal[(3 * j + 1, 3 * j + 1)] = HORIZONTAL_WEIGHT;
            for e in 0..edges {
                let angle = e as f64 * std::f64::consts::TAU / edges as f64;
                let dir = normal + (t1 * angle.cos() + t2 * angle.sin()) * self.mu;
                g.view_mut((3 * j, edges * j + e), (3, 1)).copy_from(&dir);
            }
        }
        let weights = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 1.0, 1.0, 10.0, 10.0, 10.0]));
        let ag = &a * &g;
        let wag = &weights * &ag;
        let mut h = ag.transpose() * &wag + g.transpose() * horizontal * &g;
        let rhs = wag.transpose() * wrench;
        let n = h.nrows();
        for i in 0..n {
            h[(i, i)] += 1e-4;
        }
        let mut beta: Vec<f64> = feet
            .iter()
            .flat_map(|&(id, _)| self.last.get(id).filter(|b| b.len() == edges).cloned().unwrap_or(vec![0.0; edges]))
            .collect();
        for _ in 0..SWEEPS {
            for i in 0..n {
                let r: f64 = (0..n).map(|k| h[(i, k)] * beta[k]).sum::<f64>() - rhs[i];
                beta[i] = (beta[i] - r / h[(i, i)]).max(0.0);
            }
        }
        let max_id = feet.iter().map(|&(id, _)| id).max().unwrap_or(0);
        if self.last.len() <= max_id {
            self.last.resize(max_id + 1, Vec::new());
        }
        self.last.iter_mut().for_each(Vec::clear);
        for (j, &(id, _)) in feet.iter().enumerate() {
            self.last[id] = beta[edges * j..edges * (j + 1)].to_vec();
        }
        let f = g * DVector::from_vec(beta);
        (0..ns).map(|j| Vector3::new(f[3 * j], f[3 * j + 1], f[3 * j + 2])).collect()
    }
}
