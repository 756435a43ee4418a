//! How much of MPPI's action is a function of the state, and how much is the draw: `N` planners
//! with seeds 0..N plan at every state of one episode driven by the seed-0 planner (each keeps
//! its own warm start along the shared trajectory). Per second it prints, over steps and joints,
//! the spread of the correction (action − feedforward) across seeds (the label noise a DT
//! imitating one seed sees) against the size of the seed-mean correction (the signal).
//!
//! With `mean` as the fifth argument the episode is driven by the seed-mean action instead: the
//! policy a DT that fitted its labels' mean exactly would be. With `seed0:H` or `mean:H` the
//! first H steps of the plan (seed 0's, or the seed mean of the N plans) are executed before the
//! next is taken: the target of a DT that predicts chunks of H actions. The sixth argument is the
//! world's seed (default 0). The last line says how far the episode got; the line before it says
//! when it ended, if it ended early (a fall).
//!
//! `cargo run --release -p guro-mpc --example label_noise -- incline 8 5 [samples] [seed0|mean[:H]] [world]`
use guro_mpc::{Mppi, MppiConfig};
use guro_sim::{Task, World, make_task};

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or("incline".into());
    let n: usize = args.next().map_or(8, |s| s.parse().expect("planners"));
    let seconds: f64 = args.next().map_or(5.0, |s| s.parse().expect("seconds"));
    let samples: usize = args.next().map_or(64, |s| s.parse().expect("samples"));
    let drive = args.next().unwrap_or("seed0".into());
    let (source, hold) = drive.split_once(':').unwrap_or((drive.as_str(), "1"));
    let drive_mean = match source {
        "seed0" => false,
        "mean" => true,
        other => {
            eprintln!("label_noise: the fifth argument is seed0 or mean[:H] (the action that drives), got {other}");
            std::process::exit(2);
        }
    };
    let hold: usize = match hold.parse() {
        Ok(h) if h >= 1 => h,
        _ => {
            eprintln!("label_noise: H in {drive} is the number of planned steps executed at a time, at least 1");
            std::process::exit(2);
        }
    };
    let world_seed: u64 = args.next().map_or(0, |s| s.parse().expect("world seed"));
    if n < 2 {
        eprintln!("label_noise: the spread across seeds needs at least 2 planners, got {n}");
        std::process::exit(2);
    }
    let horizon = MppiConfig::default().horizon;
    if hold > horizon {
        eprintln!("label_noise: H in {drive} is at most the plan's horizon, {horizon} steps");
        std::process::exit(2);
    }
    let task = make_task(&name, 0).expect("task");
    let mut planners: Vec<Mppi> = (0..n)
        .map(|s| Mppi::new(task.clone(), MppiConfig { seed: s as u64, samples, ..Default::default() }).expect("mppi"))
        .collect();
    let mut world = World::new(task.as_ref(), world_seed, 0);
    let ad = task.act_dim();
    let steps = (seconds / task.ctrl_dt()).round() as usize;
    let per_second = (1.0 / task.ctrl_dt()).round() as usize;
    let (mut noise, mut signal, mut total, mut count) = (0.0, 0.0, 0.0, 0usize);
    let mut prior = vec![0.0; ad];
    let mut chunk: Vec<f64> = Vec::new();
    println!(
        "second | across-seed std of the correction | RMS of the seed-mean correction | RMS of one seed's correction | noise share of one seed's variance"
    );
    for step in 0..steps {
        let t = world.data().time();
        task.prior_action(t, &mut prior);
        let plans: Vec<Vec<f64>> = planners
            .iter_mut()
            .map(|p| p.plan(world.data(), world.last_action()).expect("plan").actions.clone())
            .collect();
        let actions: Vec<&[f64]> = plans.iter().map(|p| &p[..ad]).collect();
        if step % hold == 0 {
            chunk = if drive_mean {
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
            } else {
                plans[0][..hold * ad].to_vec()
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
    println!("progress {:.2} m at {:.2} s", task.progress(world.data()), world.data().time());
}
