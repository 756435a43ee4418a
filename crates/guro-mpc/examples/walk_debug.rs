//! Prints planner statistics while MPPI drives the robot (a tuning aid).
use guro_mpc::{Mppi, MppiConfig};
use guro_sim::{LocomotionConfig, LocomotionTask, World, scene::RobotSource};
// usage: walk_debug [task] [gait weight] [noise std] [process noise]
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let task_name = args.get(1).cloned().unwrap_or("flat".into());
    let mut cfg = LocomotionConfig::preset(&task_name, 0).unwrap();
    if let Some(g) = args.get(2) {
        cfg.cost.gait = g.parse().unwrap();
    }
    let task = std::sync::Arc::new(LocomotionTask::new(cfg, &RobotSource::Embedded).unwrap());
    let mut mc = MppiConfig::default();
    if let Some(n) = args.get(3) {
        mc.noise_std = n.parse().unwrap();
    }
    if let Some(n) = args.get(4) {
        mc.process_noise = n.parse().unwrap();
    }
    let mut mppi = Mppi::new(task.clone(), mc).unwrap();
    let mut w = World::new(task.as_ref(), 0, 0);
    for s in 0..150 {
        let plan = mppi.plan(w.data(), w.last_action()).unwrap();
        let it = plan.iterations[0];
        let a = plan.action.clone();
        let out = w.step_no_reset(task.as_ref(), &a);
        if s % 10 == 0 {
            let t = task.cost_terms(w.data(), &a, &a);
            println!(
                "t {:.2} x {:.3} best {:.2} nom {:.2} mean {:.2} ess {:.1} | clr {:?} tgt {:?} | vx {:.3} gait {:.4} h {:.4}",
                w.data().time(),
                w.data().qpos()[0],
                it.best_cost,
                it.nominal_cost,
                it.mean_cost,
                it.effective_samples,
                task.foot_clearance(w.data()).map(|v| (v * 1000.0).round() / 1000.0),
                task.gait_targets(w.data().time()).map(|v| (v * 1000.0).round() / 1000.0),
                t.forward_velocity.sqrt(),
                t.gait,
                t.height
            );
        }
        if out.done {
            println!("done {:?}", out.finished);
            break;
        }
    }
}
