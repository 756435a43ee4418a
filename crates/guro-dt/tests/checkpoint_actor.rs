//! Checkpoints, safetensors export, the online actor, and a training smoke test.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor};
use guro_dt::{
    Actor, CheckpointMeta, DecisionTransformerConfig, ObsNormalizer, Trajectory, checkpoint, sample_windows, windows_at,
};
use rand::{RngExt, SeedableRng};

fn small(sd: usize, ad: usize) -> DecisionTransformerConfig {
    DecisionTransformerConfig::new(sd, ad).with_context(6).with_d_model(32).with_d_ff(64).with_n_layer(2)
}

/// Expert data: actions a Gaussian (std 0.1) around tanh of a fixed linear map of the states.
fn expert(sd: usize, ad: usize, n: usize, len: usize, seed: u64) -> Vec<Trajectory> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let w: Vec<f32> = (0..sd * ad).map(|_| rng.random_range(-1.0..1.0)).collect();
    (0..n)
        .map(|_| {
            let states: Vec<f32> = (0..len * sd).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut actions = Vec::with_capacity(len * ad);
            for s in states.chunks(sd) {
                for j in 0..ad {
                    let z: f32 = (0..sd).map(|i| s[i] * w[i * ad + j]).sum();
                    actions.push(z.tanh() + 0.1 * rng.random_range(-1.7..1.7));
                }
            }
            Trajectory { states, actions, rewards: vec![-1.0; len], start_timestep: 0 }
        })
        .collect()
}

fn masked_nll(model: &guro_dt::DecisionTransformer, w: &guro_dt::Window) -> Tensor<1> {
    let m = w.mask.clone().float();
    let lp = model.forward(w).log_prob(w.actions.clone());
    (lp * m.clone()).sum().neg() / m.sum()
}

#[test]
fn checkpoint_round_trip_gives_bitwise_identical_outputs() {
    let device = Device::flex();
    let cfg = small(5, 3);
    let model = cfg.init(&device);
    let trajs = expert(5, 3, 2, 10, 1);
    let w = windows_at(&trajs, &[(0, 9), (1, 3)], 6, 0.99, 1000, &device);
    let before = model.forward(&w).mean.into_data();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dt.ckpt");
    let meta = CheckpointMeta {
        config: cfg.clone(),
        normalizer: ObsNormalizer::fit(&trajs[0].states, 5),
        extra: serde_json::json!({"iteration": 7}),
    };
    checkpoint::save(&path, &model, &meta).unwrap();
    let (loaded, meta2) = checkpoint::load(&path, &device).unwrap();
    assert_eq!(meta2.config, cfg);
    assert_eq!(meta2.normalizer, meta.normalizer);
    assert_eq!(meta2.extra["iteration"], 7);
    assert_eq!(before, loaded.forward(&w).mean.into_data());
    assert!(!dir.path().join("dt.tmp").exists());
    // safetensors export
    let st = dir.path().join("dt.safetensors");
    checkpoint::export_safetensors(&st, &model).unwrap();
    let bytes = std::fs::read(&st).unwrap();
    let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header = String::from_utf8_lossy(&bytes[8..8 + header_len]);
    for name in ["embed_state.weight", "blocks.0.qkv.weight", "head_mean.weight", "head_log_std.bias"] {
        assert!(header.contains(name), "{name} missing from {header}");
    }
}

#[test]
fn a_checkpoint_from_before_condition_on_actions_and_squash_loads_as_it_was_trained() {
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.ckpt");
    let cfg = small(4, 2).with_condition_on_actions(false);
    let meta =
        CheckpointMeta { config: cfg.clone(), normalizer: ObsNormalizer::identity(4), extra: serde_json::Value::Null };
    checkpoint::save(&path, &cfg.init(&device), &meta).unwrap();
    // rewrite the metadata as an older version wrote it: without the keys
    let bytes = std::fs::read(&path).unwrap();
    let magic_len = b"GURO-DT 1\n".len(); // header, then the metadata length (u64 LE), then JSON
    let n = u64::from_le_bytes(bytes[magic_len..magic_len + 8].try_into().unwrap()) as usize;
    let json = std::str::from_utf8(&bytes[magic_len + 8..magic_len + 8 + n]).unwrap();
    let old = json.replace(r#","condition_on_actions":false"#, "");
    assert_ne!(old, json, "the key is in the metadata");
    let older = old.replace(r#","squash":false"#, "");
    assert_ne!(older, old, "the key is in the metadata");
    let old = older;
    let mut out = bytes[..magic_len].to_vec();
    out.extend_from_slice(&(old.len() as u64).to_le_bytes());
    out.extend_from_slice(old.as_bytes());
    out.extend_from_slice(&bytes[magic_len + 8 + n..]);
    std::fs::write(&path, out).unwrap();
    let (_, loaded) = checkpoint::load(&path, &device).unwrap();
    assert!(loaded.config.condition_on_actions);
    assert!(!loaded.config.squash, "a checkpoint from before the squashed head has the plain one");
}

#[test]
fn a_corrupt_checkpoint_is_an_error_naming_the_file() {
    let device = Device::flex();
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.ckpt");
    std::fs::write(&junk, b"hello").unwrap();
    let err = checkpoint::load(&junk, &device).unwrap_err().to_string();
    assert!(err.contains("junk.ckpt") && err.contains("not a valid"), "{err}");
    // a truncated real checkpoint
    let good = dir.path().join("good.ckpt");
    let cfg = small(4, 2);
    checkpoint::save(
        &good,
        &cfg.init(&device),
        &CheckpointMeta { config: cfg, normalizer: ObsNormalizer::identity(4), extra: serde_json::Value::Null },
    )
    .unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.ckpt");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let err = checkpoint::load(&cut, &device).unwrap_err().to_string();
    assert!(err.contains("cut.ckpt"), "{err}");
    let missing = checkpoint::load(&dir.path().join("nope.ckpt"), &device).unwrap_err().to_string();
    assert!(missing.contains("nope.ckpt"), "{missing}");
}

#[test]
fn the_actor_returns_bounded_actions_from_a_rolling_context() {
    let device = Device::flex();
    let cfg = small(5, 3);
    let mut actor = Actor::new(cfg.init(&device), ObsNormalizer::identity(5), &cfg, 10.0, &device);
    for t in 0..10 {
        let obs = vec![0.1 * t as f64; 5];
        let a = actor.act(&obs, -1.0);
        assert_eq!(a.len(), 3);
        assert!(a.iter().all(|x| x.is_finite() && x.abs() <= 1.0));
    }
}

#[test]
fn adam_reduces_the_nll_on_a_synthetic_imitation_problem() {
    let device = Device::flex().autodiff();
    let cfg = small(4, 2).with_dropout(0.0);
    let mut model = cfg.init(&device);
    let trajs = expert(4, 2, 8, 30, 2);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let eval = windows_at(&trajs, &(0..8).map(|i| (i, 29)).collect::<Vec<_>>(), 6, 0.99, 1000, &device);
    let nll0: f32 = masked_nll(&model, &eval).into_scalar();
    let mut opt = AdamConfig::new().init();
    for _ in 0..60 {
        let w = sample_windows(&trajs, 16, 6, 0.99, 1000, &mut rng, &device);
        let loss = masked_nll(&model, &w);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = opt.step(1e-3, model, grads);
    }
    let nll1: f32 = masked_nll(&model, &eval).into_scalar();
    assert!(nll1 < nll0 - 0.3, "NLL {nll0} → {nll1}");
    assert!(model.num_params() > 0);
}
