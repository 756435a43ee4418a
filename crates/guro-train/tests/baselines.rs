//! SAC, TRPO and Online-DT on a small control problem defined here (a point mass pushed to the
//! origin from a random start): they learn, resume exactly, do not depend on the thread count,
//! TRPO's steps stay inside its trust region, and Online-DT's pretraining imitates its dataset.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use guro_sim::mujoco_rs::prelude::*;
use guro_sim::{Data, SimRng, Task};
use guro_train::baselines::RunSchedule;
use guro_train::baselines::odt::{Odt, OdtConfig};
use guro_train::baselines::sac::{Sac, SacConfig};
use guro_train::baselines::trpo::{Trpo, TrpoConfig};
use guro_train::{Algorithm, EvalSummary};
use guro_train::{Dataset, DatasetEpisode, DatasetMeta};
use rand::RngExt;

/// A 2-D point mass with force actuators, reset uniformly in [−1, 1]²; cost |p|² + 10⁻³ |a|².
struct PointMass {
    model: Arc<MjModel>,
}

impl PointMass {
    fn shared() -> Arc<dyn Task> {
        let xml = r#"<mujoco><option timestep="0.01"/>
          <worldbody><body name="mass"><joint name="x" type="slide" axis="1 0 0" damping="2"/>
            <joint name="y" type="slide" axis="0 1 0" damping="2"/><geom type="sphere" size="0.05" mass="1" contype="0" conaffinity="0"/></body></worldbody>
          <actuator><motor joint="x" gear="5" ctrlrange="-1 1"/><motor joint="y" gear="5" ctrlrange="-1 1"/></actuator></mujoco>"#;
        Arc::new(Self { model: Arc::new(MjModel::from_xml_string(xml).unwrap()) })
    }
}

impl Task for PointMass {
    fn name(&self) -> &str {
        "point-mass"
    }
    fn description(&self) -> &str {
        "test task: push a point mass to the origin"
    }
    fn model(&self) -> &Arc<MjModel> {
        &self.model
    }
    fn scene_xml(&self) -> &str {
        ""
    }
    fn act_dim(&self) -> usize {
        2
    }
    fn obs_dim(&self) -> usize {
        4
    }
    fn substeps(&self) -> usize {
        5
    }
    fn max_steps(&self) -> usize {
        40
    }
    fn reset(&self, data: &mut Data, rng: &mut SimRng) {
        data.reset();
        let (x, y) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        data.qpos_mut().copy_from_slice(&[x, y]);
        data.forward();
    }
    fn apply_action(&self, data: &mut Data, action: &[f64]) {
        for (c, a) in data.ctrl_mut().iter_mut().zip(action) {
            *c = a.clamp(-1.0, 1.0);
        }
    }
    fn observe(&self, data: &Data, _last: &[f64], out: &mut [f64]) {
        out[..2].copy_from_slice(data.qpos());
        out[2..].copy_from_slice(data.qvel());
    }
    fn stage_cost(&self, data: &Data, action: &[f64], _last: &[f64]) -> f64 {
        let q = data.qpos();
        q[0].powi(2) + q[1].powi(2) + 1e-3 * (action[0].powi(2) + action[1].powi(2))
    }
    fn terminated(&self, _data: &Data) -> bool {
        false
    }
    fn progress(&self, data: &Data) -> f64 {
        -data.qpos()[0].hypot(data.qpos()[1])
    }
    fn success(&self, _p: f64, _fell: bool) -> bool {
        true
    }
}

fn sac_config(iterations: usize) -> SacConfig {
    SacConfig {
        run: RunSchedule { iterations, worlds: 2, eval_every: iterations, eval_episodes: 8, ..RunSchedule::default() },
        steps_per_iteration: 200,
        batch: 64,
        learning_starts: 400,
        q_lr: 1e-3,
        policy_lr: 1e-3,
        hidden: vec![64, 64],
        ..SacConfig::default()
    }
}

fn trpo_config(iterations: usize) -> TrpoConfig {
    TrpoConfig {
        run: RunSchedule { iterations, worlds: 4, eval_every: iterations, eval_episodes: 8, ..RunSchedule::default() },
        n_steps: 640,
        value_batch: 64,
        hidden: vec![32, 32],
        ..TrpoConfig::default()
    }
}

/// Every record's JSON without the wall-clock timers.
fn run<A: Algorithm>(algo: &mut A, iterations: usize) -> Vec<serde_json::Value> {
    let stop = AtomicBool::new(false);
    (0..iterations)
        .map(|_| {
            let r = algo.iteration(&stop, None).unwrap().unwrap();
            let mut v = serde_json::to_value(&r).unwrap();
            for k in ["sim_s", "plan_s", "learn_s", "eval_s", "wall_s"] {
                v.as_object_mut().unwrap().remove(k);
            }
            v
        })
        .collect()
}

fn final_eval(records: &[serde_json::Value]) -> f64 {
    records.last().unwrap()["eval"]["mean_reward"].as_f64().unwrap()
}

/// The evaluation of a policy that does nothing (the mass stays where it starts).
fn zero_policy_reward(task: &Arc<dyn Task>) -> f64 {
    struct Zero;
    impl guro_sim::Controller for Zero {
        fn act(&mut self, _t: &dyn Task, _w: &mut guro_sim::World, a: &mut [f64]) -> Result<(), guro_sim::BoxError> {
            a.fill(0.0);
            Ok(())
        }
    }
    let seeds = guro_train::eval::eval_seeds(8);
    let e = guro_train::evaluate_controller(task.as_ref(), &seeds, &mut Zero, serde_json::json!({}), "", None, |_| {})
        .unwrap();
    EvalSummary::of(&e).mean_reward
}

#[test]
fn sac_learns_to_push_the_mass_to_the_origin() {
    let task = PointMass::shared();
    let mut sac = Sac::new(sac_config(15), task.clone(), 0);
    let records = run(&mut sac, 15);
    let (learnt, zero) = (final_eval(&records), zero_policy_reward(&task));
    eprintln!("SAC: {learnt:.4} per step against {zero:.4} doing nothing");
    assert!(learnt > 0.5 * zero, "SAC reached {learnt} per step; doing nothing gives {zero}");
    assert_eq!(records.last().unwrap()["env_steps"], 3000);
}

#[test]
fn trpo_learns_to_push_the_mass_to_the_origin_inside_its_trust_region() {
    let task = PointMass::shared();
    let mut trpo = Trpo::new(trpo_config(25), task.clone(), 0);
    let records = run(&mut trpo, 25);
    let (learnt, zero) = (final_eval(&records), zero_policy_reward(&task));
    eprintln!("TRPO: {learnt:.4} per step against {zero:.4} doing nothing");
    assert!(learnt > 0.5 * zero, "TRPO reached {learnt} per step; doing nothing gives {zero}");
    let accepted: Vec<f64> =
        records.iter().filter(|r| r["charts/accepted"] == 1.0).map(|r| r["charts/kl"].as_f64().unwrap()).collect();
    assert!(accepted.len() >= 20, "most steps should be accepted: {} of 25", accepted.len());
    assert!(accepted.iter().all(|&kl| kl <= 0.01 && kl > 0.0), "KL of accepted steps: {accepted:?}");
}

/// A run of `iterations` straight, against `at` iterations, a save, a fresh learner restored
/// from the save, and the rest.
fn resumed_equals_straight<A: Algorithm>(mut make: impl FnMut() -> A, iterations: usize, at: usize) {
    let straight = run(&mut make(), iterations);
    let mut first = make();
    let mut records = run(&mut first, at);
    let dir = tempfile::tempdir().unwrap();
    first.save(dir.path()).unwrap();
    drop(first);
    let mut second = make();
    second.restore(dir.path()).unwrap();
    assert_eq!(second.progress().iteration, at);
    records.extend(run(&mut second, iterations - at));
    assert_eq!(straight, records);
}

#[test]
fn sac_resumed_after_a_save_equals_a_straight_run() {
    let task = PointMass::shared();
    // the save falls after learning started, mid-episode, with a part-full buffer
    let cfg = SacConfig { steps_per_iteration: 130, ..sac_config(5) };
    resumed_equals_straight(|| Sac::new(cfg.clone(), task.clone(), 4), 5, 3);
}

#[test]
fn trpo_resumed_after_a_save_equals_a_straight_run() {
    let task = PointMass::shared();
    let cfg = TrpoConfig { n_steps: 200, ..trpo_config(4) };
    resumed_equals_straight(|| Trpo::new(cfg.clone(), task.clone(), 4), 4, 2);
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

#[test]
fn one_and_two_threads_give_identical_runs() {
    let task = PointMass::shared();
    let cfg = sac_config(3);
    let sac = |n| in_pool(n, || run(&mut Sac::new(cfg.clone(), task.clone(), 1), 3));
    assert_eq!(sac(1), sac(2));
    let cfg = trpo_config(3);
    let trpo = |n| in_pool(n, || run(&mut Trpo::new(cfg.clone(), task.clone(), 1), 3));
    assert_eq!(trpo(1), trpo(2));
    // and a different seed gives a different run
    assert_ne!(trpo(1), in_pool(1, || run(&mut Trpo::new(cfg.clone(), task.clone(), 2), 3)));
}

#[test]
fn bad_values_are_errors_that_name_the_key() {
    let sac = |c: SacConfig| c.validate().unwrap_err().to_string();
    assert!(sac(SacConfig { tau: 1.5, ..SacConfig::default() }).contains("'tau'"));
    assert!(
        sac(SacConfig {
            steps_per_iteration: 7,
            run: RunSchedule { worlds: 2, ..RunSchedule::default() },
            ..SacConfig::default()
        })
        .contains("steps_per_iteration")
    );
    assert!(sac(SacConfig { q_lr: f64::NAN, ..SacConfig::default() }).contains("q_lr"));
    let trpo = |c: TrpoConfig| c.validate().unwrap_err().to_string();
    assert!(trpo(TrpoConfig { target_kl: -0.01, ..TrpoConfig::default() }).contains("target_kl"));
    assert!(trpo(TrpoConfig { line_search_shrink: 1.0, ..TrpoConfig::default() }).contains("line_search_shrink"));
    assert!(
        trpo(TrpoConfig { run: RunSchedule { eval_episodes: 0, ..RunSchedule::default() }, ..TrpoConfig::default() })
            .contains("run.eval_episodes")
    );
    SacConfig::default().validate().unwrap();
    TrpoConfig::default().validate().unwrap();
}

#[test]
fn a_corrupt_checkpoint_file_is_an_error_naming_it() {
    let task = PointMass::shared();
    let mut trpo = Trpo::new(trpo_config(1), task.clone(), 0);
    run(&mut trpo, 1);
    let dir = tempfile::tempdir().unwrap();
    let policy = trpo.save(dir.path()).unwrap();
    std::fs::write(dir.path().join("value.mpk"), b"not weights").unwrap();
    let err = Trpo::new(trpo_config(1), task.clone(), 0).restore(dir.path()).unwrap_err();
    assert!(guro_log::error_chain(&err).contains("value.mpk"), "{}", guro_log::error_chain(&err));
    std::fs::write(&policy, b"GURO-MLP 1\n\x05").unwrap();
    let err = guro_train::baselines::policy::load_policy(&policy, &burn::tensor::Device::flex()).unwrap_err();
    assert!(err.to_string().contains("policy.ckpt") && err.to_string().contains("truncated"), "{err}");
}

/// A teacher that pushes the mass home, a = clamp(−3 p − v), recorded as a dataset.
fn scripted_dataset(task: &Arc<dyn Task>, episodes: usize) -> Dataset {
    struct Teacher(DatasetEpisode);
    impl guro_sim::Controller for Teacher {
        fn act(&mut self, t: &dyn Task, w: &mut guro_sim::World, a: &mut [f64]) -> Result<(), guro_sim::BoxError> {
            let mut o = vec![0.0; t.obs_dim()];
            w.observe(t, &mut o);
            for i in 0..2 {
                a[i] = (-3.0 * o[i] - o[2 + i]).clamp(-1.0, 1.0);
            }
            self.0.observations.extend(o.iter().map(|&v| v as f32));
            self.0.actions.extend(a.iter().map(|&v| v as f32));
            self.0.times.push(w.data().time());
            Ok(())
        }
        fn after_step(&mut self, outcome: &guro_sim::StepOutcome) {
            self.0.rewards.push(outcome.reward as f32);
        }
    }
    let episodes: Vec<DatasetEpisode> = (0..episodes as u64)
        .map(|e| {
            let mut t = Teacher(DatasetEpisode::default());
            guro_sim::run_episode(task.as_ref(), 100 + e, &mut t, &mut []).unwrap();
            t.0
        })
        .collect();
    let steps: usize = episodes.iter().map(DatasetEpisode::len).sum();
    let meta = DatasetMeta {
        task: task.name().into(),
        obs_dim: task.obs_dim(),
        act_dim: task.act_dim(),
        ctrl_dt: task.ctrl_dt(),
        gamma: 0.99,
        seed: 0,
        env_steps: steps as u64,
        planner_steps: 0,
        sim_steps_total: (steps * task.substeps()) as u64,
        task_config: serde_json::Value::Null,
        mppi: serde_json::Value::Null,
        version: "test".into(),
        obs_encoding: task.obs_encoding().map(String::from),
    };
    Dataset { meta, episodes }
}

/// burn's CPU device draws its weight initialisation and dropout masks from one process-wide
/// generator (seeded per run and per update), so two Online-DT tests running at once would
/// draw from each other's stream: they take turns.
static DEVICE_RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn odt_config(dataset: &std::path::Path, iterations: usize, pretrain_iterations: usize) -> OdtConfig {
    OdtConfig {
        run: RunSchedule { iterations, eval_every: iterations, eval_episodes: 8, ..RunSchedule::default() },
        dataset: dataset.to_path_buf(),
        dt: guro_train::DtConfig { context: 5, d_model: 32, n_layer: 1, d_ff: 64, ..guro_train::DtConfig::default() },
        batch: 32,
        lr: 1e-3,
        warmup_steps: 20,
        pretrain_iterations,
        pretrain_updates: 120,
        updates_per_iteration: 5,
        eval_context: 3,
        ..OdtConfig::default()
    }
}

#[test]
fn odt_pretraining_imitates_its_dataset() {
    let _turn = DEVICE_RNG.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let task = PointMass::shared();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("teacher.safetensors");
    scripted_dataset(&task, 10).save(&path).unwrap();
    let mut odt = Odt::new(odt_config(&path, 6, 6), task.clone(), 0);
    let records = run(&mut odt, 6);
    let nll: Vec<f64> = records.iter().map(|r| r["losses/nll"].as_f64().unwrap()).collect();
    eprintln!("Online-DT pretraining NLL per iteration: {nll:?}");
    assert!(nll[5] < nll[0] - 2.0, "the NLL of the teacher's actions should fall: {nll:?}");
    let (learnt, zero) = (final_eval(&records), zero_policy_reward(&task));
    eprintln!("Online-DT after pretraining: {learnt:.4} per step against {zero:.4} doing nothing");
    assert!(learnt > 0.5 * zero, "Online-DT reached {learnt} per step; doing nothing gives {zero}");
    // the dataset's steps are this learner's environment steps
    assert_eq!(records[0]["env_steps"], records[0]["charts/dataset_env_steps"]);
}

#[test]
fn odt_resumed_after_a_save_equals_a_straight_run() {
    let _turn = DEVICE_RNG.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let task = PointMass::shared();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("teacher.safetensors");
    scripted_dataset(&task, 3).save(&path).unwrap();
    let cfg = OdtConfig { pretrain_updates: 3, ..odt_config(&path, 4, 2) };
    // saved inside pretraining (the dataset is read again), and inside the online phase
    resumed_equals_straight(|| Odt::new(cfg.clone(), task.clone(), 5), 4, 1);
    resumed_equals_straight(|| Odt::new(cfg.clone(), task.clone(), 5), 4, 3);
    // a run resumed on another dataset is refused
    let mut first = Odt::new(cfg.clone(), task.clone(), 5);
    run(&mut first, 1);
    let ckpt = dir.path().join("ckpt");
    std::fs::create_dir_all(&ckpt).unwrap();
    first.save(&ckpt).unwrap();
    scripted_dataset(&task, 4).save(&path).unwrap();
    let mut second = Odt::new(cfg, task.clone(), 5);
    second.restore(&ckpt).unwrap();
    let err = second.iteration(&AtomicBool::new(false), None).unwrap_err();
    assert!(err.to_string().contains("not the one this run began with"), "{err}");
}
