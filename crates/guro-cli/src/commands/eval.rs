//! `guro eval`: a trained policy acting alone — GuRO's Decision Transformer (`model.ckpt`) or a
//! baseline's MLP (`policy.ckpt`), recognised by the file's header.

use std::sync::Arc;

use anyhow::{Context, Result, bail};
use burn::tensor::Device;
use guro_sim::{EpisodeMetrics, LocomotionTask, Task};
use serde::Serialize;
use serde_json::json;

use crate::cli::EvalArgs;
use crate::report;
use guro_log::{RunLog, RunMeta};
use guro_train::{EvalLog, EvalSummary, References, TrainedPolicy};

/// What `guro eval --json` prints.
#[derive(Debug, Serialize)]
pub struct EvalReport {
    /// Task.
    pub task: String,
    /// The model file (an ensemble's first member's).
    pub checkpoint: String,
    /// What the checkpoint holds: `dt` (GuRO), `odt`, `sac` or `trpo`; `ensemble` for several
    /// `--checkpoint`s acting together.
    pub policy: String,
    /// The policies that acted: one, or an ensemble's members in the order given.
    pub members: Vec<EvalMember>,
    /// Seed.
    pub seed: u64,
    /// Grounds the episodes were spread over: episode i played on the terrain of seed + (i mod
    /// `terrains`).
    pub terrains: u64,
    /// Return-to-go target used (Decision Transformers only).
    pub target_return: Option<f64>,
    /// Per-episode metrics.
    pub per_episode: Vec<EpisodeMetrics>,
    /// Aggregates.
    #[serde(flatten)]
    pub summary: EvalSummary,
    /// The references on the same episodes — the action space's zero output and the teacher
    /// (MPPI defaults) — and the policy's learning fraction; absent with `--no-references`.
    pub references: Option<References>,
    /// The MCAP log, if written.
    pub log: Option<String>,
}

/// One policy of `guro eval`'s report.
#[derive(Debug, Serialize)]
pub struct EvalMember {
    /// The model file.
    pub checkpoint: String,
    /// What it holds: `dt` (GuRO), `odt`, `sac` or `trpo`.
    pub policy: String,
    /// Its return-to-go target (Decision Transformers only).
    pub target_return: Option<f64>,
}

/// Runs `guro eval`.
///
/// # Errors
/// Unknown task, unreadable or corrupt checkpoint (naming the file), a checkpoint whose sizes
/// do not fit the task, unwritable log path (checked before running), `--terrains` above 1 on a
/// task whose ground the seed does not draw, or with `--log`.
pub fn run(args: &EvalArgs) -> Result<()> {
    let grounds = grounds(args)?;
    let task = grounds[0].clone();
    let device = Device::flex();
    let seeds = guro_train::eval::held_out_seeds(args.seed, args.episodes).with_context(|| {
        format!("--seed {} is too large: episode i starts from world seed 2^40 + seed·10^6 + i, a u64", args.seed)
    })?;
    let members =
        args.checkpoint.iter().map(|c| TrainedPolicy::load(c, &device)).collect::<guro_train::Result<Vec<_>>>()?;
    let trained = TrainedPolicy::ensemble(members)?.with_target_return(args.target_return);
    for ground in &grounds {
        trained.check_task(ground.as_ref())?;
    }
    let (path, target, space) = (trained.path().to_path_buf(), trained.target_return(), trained.action_space());
    let mut log = match &args.log {
        Some(p) => Some(RunLog::create(
            p,
            task.as_ref(),
            &RunMeta {
                command: "eval".into(),
                task: task.name().into(),
                seed: args.seed,
                config: json!({
                    "checkpoint": path.display().to_string(),
                    "members": trained.members().iter().map(|m| m.path().display().to_string()).collect::<Vec<_>>(),
                    "task": task.config(),
                    "target_return": target
                }),
            },
        )?),
        None => None,
    };
    let mut clock = 0;
    let episodes = per_ground(&grounds, &seeds, |ground, seeds| {
        Ok(trained.evaluate(
            ground.as_ref(),
            seeds,
            &device,
            log.as_mut().map(|l| EvalLog { log: l, episodes: usize::MAX, clock_ns: &mut clock, extra: json!({}) }),
        )?)
    })
    .with_context(|| format!("evaluating '{}'", path.display()))?;
    let log_path = match log {
        Some(l) => Some(l.finish()?.display().to_string()),
        None => None,
    };
    let summary = EvalSummary::of(&episodes);
    let references = if args.no_references {
        None
    } else {
        let runs: Vec<(EpisodeMetrics, EpisodeMetrics)> = per_ground(&grounds, &seeds, |ground, seeds| {
            let shared: Arc<dyn Task> = ground.clone();
            let runs = guro_train::eval::reference_runs(&shared, seeds, space, &guro_mpc::MppiConfig::default())?;
            Ok(runs.free.into_iter().zip(runs.teacher).collect())
        })
        .context("running the reference policies (--no-references skips them)")?;
        let (free, teacher): (Vec<_>, Vec<_>) = runs.into_iter().unzip();
        Some(References::read(&summary, EvalSummary::of(&free), EvalSummary::of(&teacher)))
    };
    let report = EvalReport {
        task: task.name().into(),
        checkpoint: path.display().to_string(),
        policy: trained.algo().to_string(),
        members: trained
            .members()
            .iter()
            .map(|m| EvalMember {
                checkpoint: m.path().display().to_string(),
                policy: m.algo().to_string(),
                target_return: m.target_return(),
            })
            .collect(),
        seed: args.seed,
        terrains: args.terrains,
        target_return: target,
        per_episode: episodes,
        summary,
        references,
        log: log_path,
    };
    let human = format!(
        "eval | {} | {} | {} episodes{}\nmean return {:.2}  mean reward {:.4}  success {:.0}%  fell {:.0}%  progress {:.2} m{}{}",
        report.task,
        match report.members.as_slice() {
            [one] => format!("{} ({})", one.checkpoint, one.policy),
            many => format!(
                "an ensemble of {}: {}",
                many.len(),
                many.iter().map(|m| format!("{} ({})", m.checkpoint, m.policy)).collect::<Vec<_>>().join(", ")
            ),
        },
        summary.episodes,
        if args.terrains > 1 {
            format!(" on {} grounds (terrain seeds {} to {})", args.terrains, args.seed, args.seed + args.terrains - 1)
        } else {
            String::new()
        },
        summary.mean_return,
        summary.mean_reward,
        100.0 * summary.success_rate,
        100.0 * summary.fell_rate,
        summary.mean_progress_m,
        report.references.map_or(String::new(), |r| format!(
            "\nreferences on the same episodes: free ({space:?} space, zero output) {:.4}, teacher (MPPI) {:.4}; learning fraction {}",
            r.free.mean_reward,
            r.teacher.mean_reward,
            r.learning_fraction.map_or("undefined (the teacher does no better than the free gait)".into(), |f| format!("{f:.2}"))
        )),
        report.log.as_ref().map(|p| format!("\nlog: {p}")).unwrap_or_default()
    );
    report::emit(&human, &report, args.json)
}

/// The task built once per ground `--terrains` asks for: ground j with seed + j.
fn grounds(args: &EvalArgs) -> Result<Vec<Arc<LocomotionTask>>> {
    let n = args.terrains;
    if n > 1 && args.log.is_some() {
        bail!("--log records one ground's world, so it needs --terrains 1 (got --terrains {n})");
    }
    let grounds = (0..n)
        .map(|j| {
            let seed = args.seed.checked_add(j).context("--seed plus --terrains is beyond u64")?;
            Ok(Arc::new(guro_train::build_task(&args.task, seed, args.seconds, None, args.task_config.as_deref())?))
        })
        .collect::<Result<Vec<_>>>()?;
    if n > 1 && grounds[0].config() == grounds[1].config() {
        bail!(
            "--terrains {n}: task '{}' has the same ground whatever the seed{}; only a seeded ground (uneven's \
             heightfield) differs between seeds, so leave --terrains at 1",
            args.task,
            if args.task_config.is_some() { " (or --task-config fixes terrain.seed)" } else { "" }
        );
    }
    Ok(grounds)
}

/// `f` run on each ground with the world seeds of its episodes (episode i plays on ground i mod
/// N), its results put back in episode order.
fn per_ground<T>(
    grounds: &[Arc<LocomotionTask>],
    seeds: &[u64],
    mut f: impl FnMut(&Arc<LocomotionTask>, &[u64]) -> Result<Vec<T>>,
) -> Result<Vec<T>> {
    let mut out: Vec<Option<T>> = seeds.iter().map(|_| None).collect();
    for (j, ground) in grounds.iter().enumerate() {
        let episodes: Vec<usize> = (j..seeds.len()).step_by(grounds.len()).collect();
        if episodes.is_empty() {
            continue;
        }
        let mine: Vec<u64> = episodes.iter().map(|&i| seeds[i]).collect();
        for (i, result) in episodes.into_iter().zip(f(ground, &mine)?) {
            out[i] = Some(result);
        }
    }
    Ok(out.into_iter().flatten().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_ground_deals_episodes_round_robin_and_keeps_their_order() {
        let grounds: Vec<Arc<LocomotionTask>> =
            (0..3).map(|j| Arc::new(guro_train::build_task("uneven", j, 0.1, None, None).unwrap())).collect();
        let seeds: Vec<u64> = (10..17).collect();
        let mut calls = Vec::new();
        let out = per_ground(&grounds, &seeds, |g, s| {
            calls.push((g.config().terrain.seed, s.to_vec()));
            Ok(s.iter().map(|&x| (g.config().terrain.seed, x)).collect())
        })
        .unwrap();
        assert_eq!(calls, vec![(0, vec![10, 13, 16]), (1, vec![11, 14]), (2, vec![12, 15])]);
        assert_eq!(out, vec![(0, 10), (1, 11), (2, 12), (0, 13), (1, 14), (2, 15), (0, 16)]);
    }
}
