//! Prints, for each foot, the contact normal force N, the friction use |F_t|/N (at the cone's
//! edge it equals μ: the foot slides), its speed and clearance while MPPI drives the robot
//! (with 1 sample and noise 0, the task's prior alone). A tuning aid.
// usage: contact_debug [TASK] [SAMPLES] [NOISE] [STEPS]   (EVERY=n prints every n-th step)
use guro_mpc::{Mppi, MppiConfig};
use guro_sim::{LocomotionConfig, LocomotionTask, Task, World, scene::RobotSource};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).cloned().unwrap_or("incline".into());
    let cfg = LocomotionConfig::preset(&name, 0).unwrap();
    let samples: usize = args.get(2).map_or(64, |s| s.parse().unwrap());
    let noise: f64 = args.get(3).map_or(0.3, |s| s.parse().unwrap());
    let steps: usize = args.get(4).map_or(100, |s| s.parse().unwrap());
    let task = std::sync::Arc::new(LocomotionTask::new(cfg, &RobotSource::Embedded).unwrap());
    let mut mppi = Mppi::new(task.clone(), MppiConfig { samples, noise_std: noise, ..Default::default() }).unwrap();
    let mut w = World::new(task.as_ref(), 0, 0);
    let feet = task.robot().foot_geoms;
    let every: usize = std::env::var("EVERY").map_or(2, |v| v.parse().unwrap());
    let mut obs = vec![0.0; task.obs_dim()];
    for s in 0..steps {
        let a = mppi.plan(w.data(), w.last_action()).unwrap().action.clone();
        let out = w.step_no_reset(task.as_ref(), &a);
        if out.done {
            println!("done");
            break;
        }
        if s % every != 0 {
            continue;
        }
        let d = w.data();
        let clearance = task.foot_clearance(d);
        let mut line = String::new();
        let forces = task.foot_contact_forces(d);
        for (k, &g) in feet.iter().enumerate() {
            let (n, t) = forces[k];
            let v = d.object_velocity(guro_sim::mujoco_rs::prelude::MjtObjBase::mjOBJ_GEOM, g, false);
            let sp = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5]).sqrt();
            line += &format!(
                " {}:N{:5.1} r{:.2} v{:.2} x{:.2} c{:.3}",
                guro_sim::robot::LEGS[k],
                n,
                if n > 1.0 { t / n } else { 0.0 },
                sp,
                d.geom_xpos()[g][0],
                clearance[k]
            );
        }
        w.observe(task.as_ref(), &mut obs);
        println!("t {:.2} prog {:.3} vx {:.2} gx {:.2} |{}", d.time(), task.progress(d), obs[0], obs[6], line);
    }
}
