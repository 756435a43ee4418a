//! Runs the contact-force crawl ([`guro_mpc::crawl`]) on the incline and reports how far it
//! climbs, what it scores, and how much of each foot's friction cone it uses.
//!
//! usage: `crawl_incline [FRICTION] [SPEED] [PERIOD] [SECONDS] [SEED]`, defaults
//! `0.3 0.1 2.5 10 0` (the `CrawlConfig` defaults). For example
//! `cargo run --release -p guro-mpc --example crawl_incline -- 0.3 0.1 2.5 10 2`.
//!
//! By default the crawl acts as MPPI and the DT do: one action per control step through
//! `World::step_no_reset`, scored by the task. With `HOLD=n` it instead commands the servos
//! directly every n physics steps (1 = every physics step, 5 = the control step). `EVERY=s`
//! prints a trace line every s seconds of simulated time. `SWING_SHARE`, `SWING_HEIGHT`, `SWAY`,
//! `FRICTION_MARGIN`, `MAX_ACCEL_UP` and `MAX_ACCEL_SIDE` override those `CrawlConfig` fields.
//! `ROBOT=file.xml` loads that robot MJCF instead of the embedded AlienGo, for example a copy
//! of `assets/aliengo/aliengo.xml` with softer servos.
use std::sync::Arc;

use guro_mpc::crawl::{CrawlConfig, ForceCrawl};
use guro_sim::robot::LEGS;
use guro_sim::{LocomotionConfig, LocomotionTask, Task, World, scene::RobotSource};

fn arg(a: &[String], i: usize, default: f64) -> f64 {
    a.get(i).and_then(|s| s.parse().ok()).unwrap_or(default)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (friction, speed, period, seconds, seed) =
        (arg(&a, 1, 0.3), arg(&a, 2, 0.1), arg(&a, 3, 2.5), arg(&a, 4, 10.0), arg(&a, 5, 0.0) as u64);
    let mut cfg = LocomotionConfig::preset("incline-steep", 0).expect("incline-steep is a preset");
    cfg.terrain.friction = friction;
    cfg.episode_seconds = seconds;
    let robot = std::env::var_os("ROBOT")
        .filter(|p| !p.is_empty())
        .map_or(RobotSource::Embedded, |p| RobotSource::File(p.into()));
    let task = match LocomotionTask::new(cfg, &robot) {
        Ok(t) => Arc::new(t),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    // other settings from the environment, e.g. SWING_SHARE=0.08 MAX_ACCEL_SIDE=1
    let env = |name: &str, default: f64| std::env::var(name).ok().and_then(|s| s.parse().ok()).unwrap_or(default);
    let d = CrawlConfig::default();
    let config = CrawlConfig {
        speed,
        period,
        swing_share: env("SWING_SHARE", d.swing_share),
        swing_height: env("SWING_HEIGHT", d.swing_height),
        sway: env("SWAY", d.sway),
        friction_margin: env("FRICTION_MARGIN", d.friction_margin),
        max_accel_up: env("MAX_ACCEL_UP", d.max_accel_up),
        max_accel_side: env("MAX_ACCEL_SIDE", d.max_accel_side),
        ..d
    };
    let mut crawl = match ForceCrawl::new(task.clone(), config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let hold: Option<usize> = std::env::var("HOLD").ok().and_then(|s| s.parse().ok()).map(|h: usize| h.max(1));
    let every: f64 = std::env::var("EVERY").ok().and_then(|s| s.parse().ok()).unwrap_or(f64::INFINITY);
    let idx = task.robot().clone();
    let mut world = World::new(task.as_ref(), seed, 0);
    let start = task.progress(world.data());
    let mut action = vec![0.0; task.act_dim()];
    let mut max_use = [0.0f64; 4];
    let mut next_print = 0.0;
    let (mut fell, mut metrics) = (false, None);
    while world.data().time() < seconds - 1e-9 {
        match hold {
            None => {
                crawl.act(world.data_mut(), &mut action);
                let out = world.step_no_reset(task.as_ref(), &action);
                if let Some(m) = out.finished {
                    fell = m.fell;
                    metrics = Some(m);
                    break;
                }
            }
            Some(h) => {
                let targets = crawl.targets(world.data_mut());
                let d = world.data_mut();
                for (&a, &target) in idx.actuator.iter().zip(&targets) {
                    d.ctrl_mut()[a] = target;
                }
                for _ in 0..h {
                    d.step();
                }
                if task.terminated(world.data()) {
                    fell = true;
                    break;
                }
            }
        }
        // friction use |F_t| / N of each loaded foot, from MuJoCo's contact forces
        let d = world.data();
        let mut line = String::new();
        for (k, (n, t)) in task.foot_contact_forces(d).into_iter().enumerate() {
            let ratio = if n > 1.0 { t / n } else { 0.0 };
            if n > 20.0 && d.time() > 0.3 {
                max_use[k] = max_use[k].max(ratio);
            }
            line += &format!(" {}: {n:4.0} N {ratio:.2}", LEGS[k]);
        }
        if d.time() >= next_print {
            println!("t {:5.2}  progress {:6.3} m |{line}", d.time(), task.progress(d) - start);
            next_print += every;
        }
    }
    let progress = task.progress(world.data()) - start;
    let scored = metrics.map_or(String::new(), |m| {
        format!(" mean_reward {:.3} return {:.1} success {}", m.mean_reward, m.return_, m.success)
    });
    println!(
        "RESULT friction {friction} speed {speed} period {period} seed {seed} hold {} progress {progress:.3} fell {fell}{scored} \
         max_friction_use {:?}",
        hold.map_or("control step (World)".to_string(), |h| h.to_string()),
        max_use.map(|r| (r * 1000.0).round() / 1000.0)
    );
}
