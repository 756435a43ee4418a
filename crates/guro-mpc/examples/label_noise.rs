//! How much of MPPI's action is a function of the state, and how much is the draw: `N` planners
//! with seeds 0..N plan at every state of one episode (driven by the seed-0 planner unless the
//! fifth argument says otherwise; each keeps its own warm start along the shared trajectory).
//! Per second it prints, over steps and joints, the spread of the correction (action −
//! feedforward) across seeds (the label noise a DT imitating one seed sees) against the size of
//! the seed-mean correction (the signal).
//!
//! The fifth argument says which action drives the episode:
//! - `seed0` (default): the seed-0 planner's, the teacher a DT imitates;
//! - `mean`: the seed mean of the N actions, the policy a DT that fitted its labels' mean exactly
//!   would be;
//! - `mode`: the action of the planner at the densest point of the N (a Gaussian kernel density
//!   with the median pairwise distance as bandwidth), the policy a multimodal DT acting on its
//!   most likely mode would be;
//! - `near`: the action of the planner nearest the action executed last, a policy that keeps to
//!   the mode it is in;
//! - `fresh`: seed 0's, with every planner's warm start forgotten before each plan, so that each
//!   action is a function of the state alone.
//!
//! With `seed0:H`, `mean:H`, `mode:H` or `near:H` the first H steps of the chosen plan are
//! executed before the next is taken: the target of a DT that predicts chunks of H actions. The
//! sixth argument is the world's seed (default 0), the seventh MPPI's refinement iterations per
//! step (default 1, as the teacher plans). The last line says how far the episode got;
//! the line before it says when it ended, if it ended early (a fall), and for `mode` and `near`
//! how often the driving planner changed.
//!
//! `cargo run --release -p guro-mpc --example label_noise -- incline 8 5 [samples] [seed0|mean|mode|near|fresh[:H]] [world] [iterations]`
use guro_mpc::{Mppi, MppiConfig};
use guro_sim::{Task, World, make_task};

/// Which action drives the episode (the fifth argument).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Drive {
    Seed0,
    Mean,
    Mode,
    Near,
    Fresh,
}

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or("incline".into());
    let n: usize = number(&mut args, "second (planners)", 8);
    let seconds: f64 = number(&mut args, "third (seconds)", 5.0);
    let samples: usize = number(&mut args, "fourth (samples)", 64);
    let arg = args.next().unwrap_or("seed0".into());
    let (source, hold) = arg.split_once(':').unwrap_or((arg.as_str(), "1"));
    let drive = match source {
        "seed0" => Drive::Seed0,
        "mean" => Drive::Mean,
        "mode" => Drive::Mode,
        "near" => Drive::Near,
        "fresh" => Drive::Fresh,
        other => fail(&format!(
            "the fifth argument is seed0, mean, mode, near or fresh, with an optional :H (the action that drives), got {other}"
        )),
    };
    let hold: usize = match hold.parse() {
        Ok(h) if h >= 1 => h,
        _ => fail(&format!("H in {arg} is the number of planned steps executed at a time, at least 1")),
    };
    let world_seed: u64 = number(&mut args, "sixth (world seed)", 0);
    let iterations: usize = number(&mut args, "seventh (iterations)", 1);
    if n < 2 {
        fail(&format!("the spread across seeds needs at least 2 planners, got {n}"))
    }
    let horizon = MppiConfig::default().horizon;
    if hold > horizon {
        fail(&format!("H in {arg} is at most the plan's horizon, {horizon} steps"))
    }
    let task = make_task(&name, 0).unwrap_or_else(|e| fail(&format!("the first argument: {e}")));
    let mut planners: Vec<Mppi> = (0..n)
        .map(|s| {
            Mppi::new(task.clone(), MppiConfig { seed: s as u64, samples, iterations, ..Default::default() })
                .unwrap_or_else(|e| fail(&format!("the planner's settings: {e}")))
        })
        .collect();
    let mut world = World::new(task.as_ref(), world_seed, 0);
    let ad = task.act_dim();
    let steps = (seconds / task.ctrl_dt()).round() as usize;
    let per_second = (1.0 / task.ctrl_dt()).round() as usize;
    let (mut noise, mut signal, mut total, mut count) = (0.0, 0.0, 0.0, 0usize);
    let mut prior = vec![0.0; ad];
    let mut chunk: Vec<f64> = Vec::new();
    let (mut last_pick, mut switches) = (None::<usize>, 0usize);
    println!(
        "second | across-seed std of the correction | RMS of the seed-mean correction | RMS of one seed's correction | noise share of one seed's variance"
    );
    for step in 0..steps {
        let t = world.data().time();
        task.prior_action(t, &mut prior);
        let plans: Vec<Vec<f64>> = planners
            .iter_mut()
            .map(|p| {
                if drive == Drive::Fresh {
                    p.reset();
                }
                p.plan(world.data(), world.last_action())
                    .unwrap_or_else(|e| fail(&format!("planning at {t:.2} s: {e}")))
                    .actions
                    .clone()
            })
            .collect();
        let actions: Vec<&[f64]> = plans.iter().map(|p| &p[..ad]).collect();
        if step % hold == 0 {
            chunk = match drive {
                Drive::Mean => {
                    // the feedforward plus the seed-mean correction, row by row
                    let mut rows = vec![0.0; hold * ad];
                    let mut row_prior = vec![0.0; ad];
                    for k in 0..hold {
                        task.prior_action(t + k as f64 * task.ctrl_dt(), &mut row_prior);
                        for (j, &q) in row_prior.iter().enumerate() {
                            let i = k * ad + j;
                            let mean = plans.iter().map(|p| p[i] - q).sum::<f64>() / n as f64;
                            rows[i] = q + mean;
                        }
                    }
                    rows
                }
                Drive::Mode | Drive::Near => {
                    let pick =
                        if drive == Drive::Mode { densest(&actions) } else { nearest(&actions, world.last_action()) };
                    switches += usize::from(last_pick.is_some_and(|last| last != pick));
                    last_pick = Some(pick);
                    plans[pick][..hold * ad].to_vec()
                }
                Drive::Seed0 | Drive::Fresh => plans[0][..hold * ad].to_vec(),
            };
        }
        let k = step % hold;
        let action = &chunk[k * ad..(k + 1) * ad];
        for j in 0..ad {
            let c: Vec<f64> = actions.iter().map(|a| a[j] - prior[j]).collect();
            let mean = c.iter().sum::<f64>() / n as f64;
            let var = c.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            noise += var;
            signal += mean * mean;
            total += c.iter().map(|x| x * x).sum::<f64>() / n as f64;
            count += 1;
        }
        let out = world.step_no_reset(task.as_ref(), action);
        if (step + 1) % per_second == 0 || step + 1 == steps {
            let k = count as f64;
            println!(
                "{:>6.1} | {:.4} | {:.4} | {:.4} | {:.2}",
                world.data().time(),
                (noise / k).sqrt(),
                (signal / k).sqrt(),
                (total / k).sqrt(),
                noise / total
            );
            (noise, signal, total, count) = (0.0, 0.0, 0.0, 0);
        }
        if out.done {
            println!("episode ended at {:.2} s (truncated: {})", world.data().time(), out.truncated);
            break;
        }
    }
    if matches!(drive, Drive::Mode | Drive::Near) {
        println!("the driving planner changed {switches} times");
    }
    println!("progress {:.2} m at {:.2} s", task.progress(world.data()), world.data().time());
}

/// The next positional argument parsed as a number, `default` where it is absent; one that does
/// not parse stops the example with a message naming it.
fn number<T: std::str::FromStr>(args: &mut impl Iterator<Item = String>, which: &str, default: T) -> T {
    match args.next() {
        None => default,
        Some(s) => {
            s.parse().unwrap_or_else(|_| fail(&format!("the {which} argument is a non-negative number, got {s}")))
        }
    }
}

/// Prints `message` and exits with status 2.
fn fail(message: &str) -> ! {
    eprintln!("label_noise: {message}");
    std::process::exit(2)
}

/// The index of the planner whose first action lies where the N first actions are densest: a
/// Gaussian kernel density at each, with the median pairwise distance as the bandwidth.
fn densest(actions: &[&[f64]]) -> usize {
    let mut pairs: Vec<f64> = Vec::new();
    for i in 0..actions.len() {
        for j in i + 1..actions.len() {
            pairs.push(squared_distance(actions[i], actions[j]));
        }
    }
    pairs.sort_by(f64::total_cmp);
    let h2 = pairs[pairs.len() / 2].max(1e-12);
    let density: Vec<f64> = actions
        .iter()
        .map(|a| actions.iter().map(|b| (-squared_distance(a, b) / (2.0 * h2)).exp()).sum::<f64>())
        .collect();
    (0..actions.len()).max_by(|&i, &j| density[i].total_cmp(&density[j])).unwrap_or(0)
}

/// The index of the planner whose first action is nearest the action executed last.
fn nearest(actions: &[&[f64]], last: &[f64]) -> usize {
    let distance: Vec<f64> = actions.iter().map(|a| squared_distance(a, last)).collect();
    (0..actions.len()).min_by(|&i, &j| distance[i].total_cmp(&distance[j])).unwrap_or(0)
}

/// |a − b|².
fn squared_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum()
}
