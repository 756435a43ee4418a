//! Where does a trained Decision Transformer go wrong: on the teacher's states, or only once it
//! drives? MPPI drives one held-out episode; at every control step the DT sees the same history
//! (MPPI's executed actions are written into its context) and its mean action is compared with
//! MPPI's. Small errors here and falls in `guro eval` mean compounding error (covariate shift);
//! large errors here mean the DT has not learnt the teacher even on the teacher's own states.
//!
//! ```sh
//! cargo run --release -p guro-cli --example dt_tracking -- CHECKPOINT [TASK] [SECONDS] [SEED]
//! ```
//!
//! Prints, per second of the episode, the RMS of (DT − MPPI) over the 12 action dimensions, the
//! RMS of MPPI's action itself (what predicting 0, the standing pose, would score) and of
//! (a_{t−1} − a_t) (what repeating the last action would score), and of the DT's and MPPI's
//! distance to the task's feedforward stepping pattern (`Task::prior_action`, zero on tasks
//! without one).
//!
//! `RESIDUAL_COST=w` sets MPPI's `residual_cost` (default: MPPI's default). `EVERY=n` prints
//! every n control steps instead of every second. `ALONE=1` lets the DT drive (MPPI still
//! plans at every state, so the columns then measure how far the DT's states take it from what
//! the teacher would do). `HANDOVER=t` lets MPPI drive for the first t seconds and the DT
//! alone from then on (does the DT hold a gait it did not have to start?). `CONTEXT=teacher`
//! writes MPPI's action into the DT's context even where the DT drives, `CONTEXT=own` writes
//! the DT's own action even where MPPI drives (how much does the DT lean on the action tokens
//! of its history?); by default the context holds the executed action. `LAST=own` puts the DT's
//! own previous action in the observation's last-action entries even where MPPI drives (how
//! much does the DT copy the action it sees it took?).

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use burn::tensor::Device;
use guro_dt::Actor;
use guro_mpc::{Mppi, MppiConfig};
use guro_sim::{Task, World};
use guro_train::build_task;
use guro_train::{ActionSpace, EVAL_SEED_BASE};

fn rms(a: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in a {
        s += v * v;
        n += 1;
    }
    (s / n.max(1) as f64).sqrt()
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = PathBuf::from(args.first().context("usage: dt_tracking CHECKPOINT [TASK] [SECONDS] [SEED]")?);
    let task_name = args.get(1).map_or("flat", String::as_str);
    let seconds: f64 = args.get(2).map_or(Ok(10.0), |s| s.parse()).context("SECONDS")?;
    let seed: u64 = args.get(3).map_or(Ok(0), |s| s.parse()).context("SEED")?;
    let path = if path.is_dir() { path.join("model.ckpt") } else { path };
    // ALONE=1 is a handover at t = 0
    let handover: Option<f64> = if std::env::var("ALONE").is_ok() {
        Some(0.0)
    } else {
        std::env::var("HANDOVER").ok().map(|v| v.parse()).transpose().context("HANDOVER (seconds)")?
    };

    // whether MPPI's action fills the DT's context; None: the executed action's
    let teacher_context = match std::env::var("CONTEXT").ok().as_deref() {
        None => None,
        Some("teacher") => Some(true),
        Some("own") => Some(false),
        Some(other) => anyhow::bail!("CONTEXT must be `teacher` or `own`, not {other:?}"),
    };
    let own_last = match std::env::var("LAST").ok().as_deref() {
        None => false,
        Some("own") => true,
        Some(other) => anyhow::bail!("LAST must be `own`, not {other:?}"),
    };
    let device = Device::flex();
    let (model, meta) = guro_dt::checkpoint::load(&path, &device)?;
    let world_seed = EVAL_SEED_BASE + seed;
    let task = Arc::new(build_task(task_name, world_seed, seconds, None, None)?);
    let target = meta.extra.get("target_return").and_then(serde_json::Value::as_f64).unwrap_or(0.0);
    let gamma = meta.extra.get("gamma").and_then(serde_json::Value::as_f64).unwrap_or(0.99);
    let space = ActionSpace::of_checkpoint(&meta)?;
    let mut actor =
        Actor::new(model, meta.normalizer.clone(), &meta.config, target as f32, &device).with_discount(gamma as f32);
    let residual_cost =
        std::env::var("RESIDUAL_COST").ok().and_then(|v| v.parse().ok()).unwrap_or(MppiConfig::default().residual_cost);
    let mut mppi = Mppi::new(task.clone(), MppiConfig { seed: world_seed, residual_cost, ..MppiConfig::default() })?;
    let mut world = World::new(task.as_ref(), world_seed, 0);
    let mut obs = vec![0.0; task.obs_dim()];
    let mut last = vec![0.0; task.act_dim()];
    let mut last_dt = vec![0.0; task.act_dim()];
    let mut reward = 0.0;
    let steps_per_s =
        std::env::var("EVERY").ok().and_then(|v| v.parse().ok()).unwrap_or((1.0 / task.ctrl_dt()).round() as usize);
    let mut prior = vec![0.0; task.act_dim()];
    let (mut err, mut mag, mut rep, mut dtp, mut mp) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    println!("target return {target:.2}, gamma {gamma}");
    println!(
        "{:>5} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "t (s)", "DT−MPPI", "|MPPI|", "repeat", "DT−prior", "MPPI−prior"
    );
    let mut all: [Vec<f64>; 5] = Default::default();
    let metrics = loop {
        let alone = handover.is_some_and(|t| world.data().time() >= t - 1e-9);
        let plan = mppi.plan(world.data(), world.last_action())?;
        let seen_last = if own_last { &last_dt } else { world.last_action() };
        task.observe(world.data(), seen_last, &mut obs);
        let mut dt = actor.act(&obs, reward);
        space.execute(task.as_ref(), world.data().time(), &mut dt);
        if teacher_context.unwrap_or(!alone) {
            let mut label = plan.action.clone();
            space.label(task.as_ref(), world.data().time(), &mut label);
            actor.record_action(&label);
        }
        task.prior_action(world.data().time(), &mut prior);
        for (((d, m), l), p) in dt.iter().zip(&plan.action).zip(&last).zip(&prior) {
            err.push(d - m);
            mag.push(*m);
            rep.push(l - m);
            dtp.push(d - p);
            mp.push(m - p);
        }
        last_dt.copy_from_slice(&dt);
        let exec = if alone { &dt } else { &plan.action };
        last.copy_from_slice(exec);
        let out = world.step_no_reset(task.as_ref(), exec);
        reward = out.reward;
        if world.episode_step().is_multiple_of(steps_per_s) || out.finished.is_some() {
            print!("{:>5.1}", world.episode_step() as f64 * task.ctrl_dt());
            for (v, a) in [&mut err, &mut mag, &mut rep, &mut dtp, &mut mp].into_iter().zip(all.iter_mut()) {
                print!(" {:>10.3}", rms(v.iter().copied()));
                a.append(v);
            }
            println!();
        }
        if let Some(m) = out.finished {
            break m;
        }
    };
    println!(
        "episode: progress {:.2} m, mean reward {:.3}, fell {}; RMS DT−MPPI {:.3}, |MPPI| {:.3}, repeat {:.3}, DT−prior {:.3}, MPPI−prior {:.3}",
        metrics.progress_m,
        metrics.mean_reward,
        metrics.fell,
        rms(all[0].iter().copied()),
        rms(all[1].iter().copied()),
        rms(all[2].iter().copied()),
        rms(all[3].iter().copied()),
        rms(all[4].iter().copied())
    );
    Ok(())
}
