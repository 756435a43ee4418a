//! The Decision Transformer and its Gaussian head: closed forms, masks, padding.

use burn::tensor::{Device, Tensor, TensorData};
use guro_dt::{DecisionTransformerConfig, GaussianPolicy, Trajectory, returns_to_go, windows_at};
use rand::SeedableRng;

fn device() -> Device {
    Device::flex()
}

fn t3(v: Vec<f32>, d: [usize; 3]) -> Tensor<3> {
    Tensor::from_data(TensorData::new(v, d), &device())
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

#[test]
fn closed_forms_equal_the_analytic_formulas() {
    // one step, two action dims: μ = (0.5, −1), σ = (2, 0.5)
    let p =
        GaussianPolicy { mean: t3(vec![0.5, -1.0], [1, 1, 2]), log_std: t3(vec![2f32.ln(), 0.5f32.ln()], [1, 1, 2]) };
    let a = t3(vec![1.5, -1.25], [1, 1, 2]);
    let ln2pi = (2.0 * std::f64::consts::PI).ln();
    let expected_lp =
        (-(1.0f64).powi(2) / 8.0 - 2f64.ln() - 0.5 * ln2pi) + (-(0.25f64).powi(2) / 0.5 - 0.5f64.ln() - 0.5 * ln2pi);
    assert!((values(p.log_prob(a))[0] as f64 - expected_lp).abs() < 1e-5);
    let expected_h = (0.5 + 0.5 * ln2pi + 2f64.ln()) + (0.5 + 0.5 * ln2pi + 0.5f64.ln());
    assert!((values(p.entropy())[0] as f64 - expected_h).abs() < 1e-5);
    // KL to q: μ = (0, 0), σ = (1, 1)
    let q = GaussianPolicy { mean: t3(vec![0.0, 0.0], [1, 1, 2]), log_std: t3(vec![0.0, 0.0], [1, 1, 2]) };
    let kl =
        |m1: f64, s1: f64, m2: f64, s2: f64| (s2 / s1).ln() + (s1 * s1 + (m1 - m2).powi(2)) / (2.0 * s2 * s2) - 0.5;
    let expected_kl = kl(0.5, 2.0, 0.0, 1.0) + kl(-1.0, 0.5, 0.0, 1.0);
    assert!((values(p.kl(&q))[0] as f64 - expected_kl).abs() < 1e-5);
    assert!(values(p.kl(&p)).iter().all(|&v| v.abs() < 1e-7), "KL(p‖p) must be 0");
}

#[test]
fn closed_forms_agree_with_monte_carlo() {
    let n = 40_000;
    let p = GaussianPolicy { mean: t3(vec![0.3, -0.2, 0.1], [1, 1, 3]), log_std: t3(vec![-0.5, 0.2, -1.0], [1, 1, 3]) };
    let q = GaussianPolicy { mean: t3(vec![0.0, 0.1, 0.3], [1, 1, 3]), log_std: t3(vec![-0.3, 0.0, -0.7], [1, 1, 3]) };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    // n samples as a batch: repeat the distribution n times
    let rep = |g: &GaussianPolicy| GaussianPolicy {
        mean: g.mean.clone().repeat_dim(0, n),
        log_std: g.log_std.clone().repeat_dim(0, n),
    };
    let (pn, qn) = (rep(&p), rep(&q));
    let a = pn.sample(&mut rng);
    let lp = values(pn.log_prob(a.clone()));
    let lq = values(qn.log_prob(a));
    let mc_h = -lp.iter().map(|&v| v as f64).sum::<f64>() / n as f64;
    let mc_kl = lp.iter().zip(&lq).map(|(&x, &y)| (x - y) as f64).sum::<f64>() / n as f64;
    let h = values(p.entropy())[0] as f64;
    let kl = values(p.kl(&q))[0] as f64;
    assert!((mc_h - h).abs() < 0.03, "entropy {h} vs Monte Carlo {mc_h}");
    assert!((mc_kl - kl).abs() < 0.03, "KL {kl} vs Monte Carlo {mc_kl}");
}

fn toy_trajectories(sd: usize, ad: usize) -> Vec<Trajectory> {
    (0..3)
        .map(|k| {
            let t = 5 + 7 * k;
            Trajectory {
                states: (0..t * sd).map(|i| ((i * 37 + k) % 11) as f32 / 11.0 - 0.5).collect(),
                actions: (0..t * ad).map(|i| ((i * 13 + k) % 7) as f32 / 7.0 - 0.5).collect(),
                rewards: (0..t).map(|i| -(i as f32) * 0.1).collect(),
                start_timestep: k,
            }
        })
        .collect()
}

#[test]
fn causal_mask_later_tokens_do_not_change_earlier_outputs() {
    let (sd, ad, k) = (5, 3, 8);
    let model = DecisionTransformerConfig::new(sd, ad).with_context(k).with_d_model(32).with_d_ff(64).init(&device());
    let trajs = toy_trajectories(sd, ad);
    let w = windows_at(&trajs, &[(2, 18)], k, 0.99, 1000, &device());
    let base = model.forward(&w);
    // change the last step's state and action (its R̂ too): outputs before it stay bitwise
    let mut w2 = w.clone();
    let s = w2.states.clone().narrow(1, 0, k - 1);
    let s_last = w2.states.clone().narrow(1, k - 1, 1).add_scalar(3.0);
    w2.states = Tensor::cat(vec![s, s_last], 1);
    let a = w2.actions.clone().narrow(1, 0, k - 1);
    let a_last = w2.actions.clone().narrow(1, k - 1, 1).mul_scalar(-2.0);
    w2.actions = Tensor::cat(vec![a, a_last], 1);
    let changed = model.forward(&w2);
    let first = |t: Tensor<3>| values(t.narrow(1, 0, k - 1));
    assert_eq!(first(base.mean.clone()), first(changed.mean.clone()));
    assert_eq!(first(base.log_std.clone()), first(changed.log_std.clone()));
    assert_ne!(values(base.mean.clone().narrow(1, k - 1, 1)), values(changed.mean.narrow(1, k - 1, 1)));
    // the action of step t does not influence the prediction of step t (read off the state token)
    let mut w3 = w.clone();
    let a_last = w.actions.clone().narrow(1, k - 1, 1).mul_scalar(5.0);
    w3.actions = Tensor::cat(vec![w.actions.clone().narrow(1, 0, k - 1), a_last], 1);
    assert_eq!(values(base.mean.clone()), values(model.forward(&w3).mean));
}

#[test]
fn padding_changes_neither_outputs_nor_loss() {
    let (sd, ad, k) = (4, 2, 10);
    let model = DecisionTransformerConfig::new(sd, ad).with_context(k).with_d_model(32).with_d_ff(64).init(&device());
    let trajs = toy_trajectories(sd, ad);
    // a window near the start of a trajectory: 6 real steps, 4 padded
    let w = windows_at(&trajs, &[(1, 5)], k, 0.99, 1000, &device());
    let mask = w.mask.clone().into_data().try_to_vec::<bool>().unwrap();
    assert_eq!(mask.iter().filter(|&&m| m).count(), 6);
    assert!(!mask[0] && mask[k - 1], "left padding");
    let mut w2 = w.clone();
    // garbage in the padded slots
    w2.states = w.states.clone().add(w.mask.clone().bool_not().float().unsqueeze_dim::<3>(2).mul_scalar(9.0));
    w2.actions = w.actions.clone().add(w.mask.clone().bool_not().float().unsqueeze_dim::<3>(2).mul_scalar(-7.0));
    let (p1, p2) = (model.forward(&w), model.forward(&w2));
    let real = |t: Tensor<3>| values(t.narrow(1, 4, 6));
    assert_eq!(real(p1.mean.clone()), real(p2.mean.clone()));
    assert_eq!(real(p1.log_std.clone()), real(p2.log_std.clone()));
    // masked mean NLL is the same
    let nll = |p: &guro_dt::GaussianPolicy, w: &guro_dt::Window| {
        let m = w.mask.clone().float();
        let lp = p.log_prob(w.actions.clone());
        values((lp * m.clone()).sum().neg() / m.sum())[0]
    };
    assert_eq!(nll(&p1, &w), nll(&p2, &w2));
}

#[test]
fn returns_to_go_are_discounted_suffix_sums() {
    let r = returns_to_go(&[1.0, 2.0, 3.0], 0.99);
    assert!((r[2] - 3.0).abs() < 1e-6 && (r[1] - (2.0 + 0.99 * 3.0)).abs() < 1e-6);
    assert!((r[0] - (1.0 + 0.99 * 2.0 + 0.99 * 0.99 * 3.0)).abs() < 1e-5);
}

#[test]
fn without_action_conditioning_past_actions_do_not_change_the_policy() {
    let (sd, ad, k) = (5, 3, 8);
    let trajs = toy_trajectories(sd, ad);
    let w = windows_at(&trajs, &[(2, 18)], k, 0.99, 1000, &device());
    let mut w2 = w.clone();
    w2.actions = w.actions.clone().mul_scalar(-3.0).add_scalar(0.5);
    let cfg = DecisionTransformerConfig::new(sd, ad).with_context(k).with_d_model(32).with_d_ff(64);
    let with = cfg.init(&device());
    assert_ne!(values(with.forward(&w).mean), values(with.forward(&w2).mean), "actions are inputs by default");
    let without = cfg.with_condition_on_actions(false).init(&device());
    let (p1, p2) = (without.forward(&w), without.forward(&w2));
    assert_eq!(values(p1.mean), values(p2.mean));
    assert_eq!(values(p1.log_std), values(p2.log_std));
    // states still matter
    let mut w3 = w.clone();
    w3.states = w.states.clone().add_scalar(1.0);
    assert_ne!(values(without.forward(&w).mean), values(without.forward(&w3).mean));
}

#[test]
fn forward_last_is_the_last_step_of_forward() {
    let (sd, ad, k) = (5, 3, 8);
    let trajs = toy_trajectories(sd, ad);
    // full and left-padded windows in one batch; one and two heads; one and three blocks
    let w = windows_at(&trajs, &[(2, 18), (1, 4), (0, 2)], k, 0.99, 1000, &device());
    for (heads, layers) in [(1, 3), (2, 1), (2, 3)] {
        let model = DecisionTransformerConfig::new(sd, ad)
            .with_context(k)
            .with_d_model(32)
            .with_d_ff(64)
            .with_n_head(heads)
            .with_n_layer(layers)
            .init(&device());
        let (all, last) = (model.forward(&w), model.forward_last(&w));
        assert_eq!(last.mean.dims(), [3, 1, ad]);
        for (a, b) in [(all.mean, last.mean), (all.log_std, last.log_std)] {
            let (a, b) = (values(a.narrow(1, k - 1, 1)), values(b));
            let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
            assert!(worst < 1e-5, "{heads} heads, {layers} blocks: differs by {worst}");
        }
    }
}
