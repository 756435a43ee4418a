//! How much of MPPI's action is a function of the state, and how much is the draw: `N` planners
//! with seeds 0..N plan at every state of one episode driven by the seed-0 planner (each keeps
//! its own warm start along the shared trajectory). Per second it prints, over steps and joints,
//! the spread of the correction (action − feedforward) across seeds (the label noise a DT
//! imitating one seed sees) against the size of the seed-mean correction (the signal).
//!
//! With `mean` as the fifth argument the episode is driven by the seed-mean action instead: the
//! policy a DT that fitted its labels' mean exactly would be. The last line says how far the
//! episode got and whether it fell. The sixth argument is the world's seed (default 0).
//!
//! `cargo run --release -p guro-mpc --example label_noise -- incline 8 5 [samples] [seed0|mean] [world]`
use guro_mpc::{Mppi, MppiConfig};
use guro_sim::{Task, World, make_task};

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or("incline".into());
    let n: usize = args.next().map_or(8, |s| s.parse().expect("planners"));
    let seconds: f64 = args.next().map_or(5.0, |s| s.parse().expect("seconds"));
    let samples: usize = args.next().map_or(64, |s| s.parse().expect("samples"));
    let drive_mean = match args.next().as_deref() {
        None | Some("seed0") => false,
        Some("mean") => true,
        Some(other) => {
            eprintln!("label_noise: the fifth argument is seed0 or mean (the action that drives), got {other}");
            std::process::exit(2);
        }
    };
    let world_seed: u64 = args.next().map_or(0, |s| s.parse().expect("world seed"));
    if n < 2 {
        eprintln!("label_noise: the spread across seeds needs at least 2 planners, got {n}");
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
    println!(
        "second | across-seed std of the correction | RMS of the seed-mean correction | RMS of one seed's correction | noise share of one seed's variance"
    );
    for step in 0..steps {
        let t = world.data().time();
        task.prior_action(t, &mut prior);
        let actions: Vec<Vec<f64>> = planners
            .iter_mut()
            .map(|p| p.plan(world.data(), world.last_action()).expect("plan").action.clone())
            .collect();
        let mut drive = actions[0].clone();
        for j in 0..ad {
            let c: Vec<f64> = actions.iter().map(|a| a[j] - prior[j]).collect();
            let mean = c.iter().sum::<f64>() / n as f64;
            if drive_mean {
                drive[j] = prior[j] + mean;
            }
            let var = c.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            noise += var;
            signal += mean * mean;
            total += c.iter().map(|x| x * x).sum::<f64>() / n as f64;
            count += 1;
        }
        let out = world.step_no_reset(task.as_ref(), &drive);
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
