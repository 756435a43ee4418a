//! Evaluates an ensemble of Decision Transformer checkpoints acting together: at every control
//! step each member sees the same observation history and the executed action is the mean of
//! the members' executed actions. The episodes are `guro eval`'s: episode i plays on the ground
//! of seed + (i mod TERRAINS), from world seed 2^40 + seed·10^6 + i, so one member alone gives
//! `guro eval --checkpoint C --task TASK --seed SEED --episodes N --terrains TERRAINS
//! --no-references` exactly.
//!
//! ```text
//! cargo run --release -p guro-train --example ensemble_eval -- uneven 100 20 20 RUN-s0/checkpoints/iter-000012 RUN-s1/checkpoints/iter-000012 ...
//! ```
//!
//! It prints one JSON line: the members, episodes, successes, falls and mean reward per step.
//! The members are checkpoints trained apart (for instance one run per seed); what it measured
//! is in BENCHMARKS.md (session 49).

use std::path::PathBuf;

use burn::tensor::Device;
use guro_sim::{BoxError, Controller, StepOutcome, Task, World, run_episode};
use guro_train::{Acting, EvalSummary, TrainedPolicy};

/// The members acting together: the mean of their executed actions.
struct Ensemble {
    members: Vec<Acting>,
    obs: Vec<f64>,
    reward: f64,
}

impl Controller for Ensemble {
    fn act(&mut self, task: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), BoxError> {
        world.observe(task, &mut self.obs);
        let (time, n) = (world.data().time(), self.members.len() as f64);
        action.fill(0.0);
        for member in &mut self.members {
            for (out, a) in action.iter_mut().zip(member.act(task, time, &self.obs, self.reward)) {
                *out += a / n;
            }
        }
        Ok(())
    }

    fn after_step(&mut self, outcome: &StepOutcome) {
        self.reward = outcome.reward;
    }
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    const USAGE: &str = "usage: ensemble_eval TASK SEED EPISODES TERRAINS CHECKPOINT [CHECKPOINT ...]";
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [task_name, seed, episodes, terrains, checkpoints @ ..] = args.as_slice() else {
        return Err(USAGE.into());
    };
    if checkpoints.is_empty() {
        return Err(USAGE.into());
    }
    let number = |what: &str, v: &str| v.parse::<u64>().map_err(|_| format!("{what} '{v}' is not a whole number"));
    let (seed, episodes, terrains) =
        (number("SEED", seed)?, number("EPISODES", episodes)?, number("TERRAINS", terrains)?);
    if terrains == 0 {
        return Err("TERRAINS must be at least 1".into());
    }
    let grounds = (0..terrains)
        .map(|j| {
            let ground = seed.checked_add(j).ok_or("SEED + TERRAINS is beyond u64")?;
            Ok(guro_train::build_task(task_name, ground, 10.0, None, None)?)
        })
        .collect::<Result<Vec<_>, Box<dyn std::error::Error>>>()?;
    let device = Device::flex();
    let policies =
        checkpoints.iter().map(|c| TrainedPolicy::load(&PathBuf::from(c), &device)).collect::<Result<Vec<_>, _>>()?;
    for policy in &policies {
        policy.check_task(&grounds[0])?;
    }
    let mut ensemble = Ensemble {
        members: policies.iter().map(|p| p.acting(&device)).collect(),
        obs: vec![0.0; grounds[0].obs_dim()],
        reward: 0.0,
    };
    let world_seeds = guro_train::eval::held_out_seeds(seed, episodes)
        .ok_or("SEED is too large: the world seeds 2^40 + SEED·10^6 + i must fit a u64")?;
    let mut metrics = Vec::with_capacity(world_seeds.len());
    for (i, &world_seed) in (0..).zip(&world_seeds) {
        ensemble.members.iter_mut().for_each(Acting::reset);
        ensemble.reward = 0.0;
        metrics.push(run_episode(&grounds[(i % terrains) as usize], world_seed, &mut ensemble, &mut [])?.metrics);
    }
    let s = EvalSummary::of(&metrics);
    let successes = metrics.iter().filter(|m| m.success).count();
    let falls = metrics.iter().filter(|m| m.fell).count();
    println!(
        "{{\"members\": {}, \"episodes\": {episodes}, \"successes\": {successes}, \"falls\": {falls}, \"mean_reward\": {:.4}}}",
        policies.len(),
        s.mean_reward
    );
    Ok(())
}
