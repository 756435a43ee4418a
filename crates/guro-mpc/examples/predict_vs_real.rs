//! Compares the planner's one-step prediction with what the simulation does (a tuning aid).
use guro_mpc::{Mppi, MppiConfig};
use guro_sim::{Task, World, make_task};
fn main() {
    let name = std::env::args().nth(1).unwrap_or("incline".into());
    let task = make_task(&name, 0).unwrap();
    let mut mppi = Mppi::new(task.clone(), MppiConfig { samples: 64, noise_std: 0.3, ..Default::default() }).unwrap();
    let mut w = World::new(task.as_ref(), 0, 0);
    let od = task.obs_dim();
    for s in 0..60 {
        let plan = mppi.plan(w.data(), w.last_action()).unwrap().clone();
        let a = plan.action.clone();
        w.step_no_reset(task.as_ref(), &a);
        let mut obs = vec![0.0; od];
        w.observe(task.as_ref(), &mut obs);
        if s % 5 == 0 {
            println!(
                "t {:.2} x {:.3} | vx pred {:.3} real {:.3} | pred vx at T {:.3} | pred cost0 {:.3} real {:.3} | pred x path end {:.3}",
                w.data().time(),
                w.data().qpos()[0],
                plan.observations[od],
                obs[0],
                plan.observations[25 * od],
                plan.costs[0],
                task.stage_cost(w.data(), &a, &a),
                plan.base_path[25 * 3]
            );
        }
    }
}
