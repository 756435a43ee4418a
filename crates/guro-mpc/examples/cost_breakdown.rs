//! Mean weighted stage-cost terms while MPPI drives the robot (a tuning aid):
//! `cargo run --release -p guro-mpc --example cost_breakdown -- flat 200`
use guro_mpc::{Mppi, MppiConfig};
use guro_sim::{World, make_task};

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "flat".into());
    let steps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(200);
    let task = make_task(&name, 0).unwrap();
    let w = task.config().cost;
    let mut mppi = Mppi::new(task.clone(), MppiConfig::default()).unwrap();
    let mut world = World::new(task.as_ref(), 0, 0);
    let mut sum = [0.0; 12];
    let mut names = [""; 12];
    for _ in 0..steps {
        let last = world.last_action().to_vec();
        let a = mppi.plan(world.data(), &last).unwrap().action.clone();
        world.step_no_reset(task.as_ref(), &a);
        let terms = task.cost_terms(world.data(), &a, &last).contributions(&w);
        for ((s, n), (name, x)) in sum.iter_mut().zip(names.iter_mut()).zip(terms) {
            *s += x / steps as f64;
            *n = name;
        }
    }
    for (n, s) in names.iter().zip(sum) {
        println!("{n:>18} {s:.4}");
    }
    println!("progress {:.2} m", world.data().qpos()[0]);
}
