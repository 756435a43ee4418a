//! MPPI behaviour on a tiny task defined here (a point mass on a plane) and on the AlienGo.

use std::sync::Arc;

use guro_mpc::{Interpolation, MpcError, Mppi, MppiConfig, RealtimePlanner, spline};
use guro_sim::mujoco_rs::prelude::*;
use guro_sim::{Data, SimRng, Task, make_task, new_data};

/// A 2-D point mass pushed by two force actuators; the cost is the squared distance to a goal.
struct PointMass {
    model: Arc<MjModel>,
}

const GOAL: [f64; 2] = [0.6, -0.4];

impl PointMass {
    fn new() -> Self {
        let xml = r#"<mujoco><option timestep="0.01"/>
          <worldbody><body name="mass"><joint name="x" type="slide" axis="1 0 0" damping="0.5"/>
            <joint name="y" type="slide" axis="0 1 0" damping="0.5"/><geom type="sphere" size="0.05" mass="1" contype="0" conaffinity="0"/></body></worldbody>
          <actuator><motor joint="x" ctrlrange="-1 1"/><motor joint="y" ctrlrange="-1 1"/></actuator></mujoco>"#;
        Self { model: Arc::new(MjModel::from_xml_string(xml).unwrap()) }
    }
}

impl Task for PointMass {
    fn name(&self) -> &str {
        "point-mass"
    }
    fn description(&self) -> &str {
        "test task"
    }
    fn model(&self) -> &Arc<MjModel> {
        &self.model
    }
    fn scene_xml(&self) -> &str {
        ""
    }
    fn act_dim(&self) -> usize {
        2
    }
    fn obs_dim(&self) -> usize {
        4
    }
    fn substeps(&self) -> usize {
        2
    }
    fn max_steps(&self) -> usize {
        1000
    }
    fn reset(&self, data: &mut Data, _rng: &mut SimRng) {
        data.reset();
    }
    fn apply_action(&self, data: &mut Data, action: &[f64]) {
        data.ctrl_mut().copy_from_slice(&action[..2]);
    }
    fn observe(&self, data: &Data, _last: &[f64], out: &mut [f64]) {
        out[..2].copy_from_slice(data.qpos());
        out[2..].copy_from_slice(data.qvel());
    }
    fn stage_cost(&self, data: &Data, action: &[f64], _last: &[f64]) -> f64 {
        let q = data.qpos();
        (q[0] - GOAL[0]).powi(2) + (q[1] - GOAL[1]).powi(2) + 1e-3 * (action[0].powi(2) + action[1].powi(2))
    }
    fn terminated(&self, _data: &Data) -> bool {
        false
    }
    fn progress(&self, data: &Data) -> f64 {
        data.qpos()[0]
    }
    fn success(&self, _p: f64, _fell: bool) -> bool {
        true
    }
}

fn exact(process_noise: f64) -> MppiConfig {
    // the planner on the task's own model, so predictions can be compared with reality
    MppiConfig {
        samples: 32,
        horizon: 20,
        noise_std: 0.5,
        process_noise,
        planner_dt: None,
        planner_solver_iterations: None,
        planner_impratio: None,
        residual_cost: 0.0, // plain MPPI: these tasks have no feedforward to stay near
        ..Default::default()
    }
}

/// Closed-loop cost of `steps` control steps under `policy`.
fn closed_loop(task: &Arc<dyn Task>, steps: usize, mut policy: impl FnMut(&Data, &[f64]) -> Vec<f64>) -> f64 {
    let mut data = new_data(task.model());
    let mut last = vec![0.0; task.act_dim()];
    let mut total = 0.0;
    for _ in 0..steps {
        let a = policy(&data, &last);
        task.apply_action(&mut data, &a);
        for _ in 0..task.substeps() {
            data.step();
        }
        total += task.stage_cost(&data, &a, &last);
        last = a;
    }
    total
}

#[test]
fn mppi_drives_the_point_mass_to_its_goal_far_cheaper_than_zero_control() {
    let task: Arc<dyn Task> = Arc::new(PointMass::new());
    let zero = closed_loop(&task, 150, |_, _| vec![0.0, 0.0]);
    let mut mppi = Mppi::new(task.clone(), exact(0.01)).unwrap();
    let planned = closed_loop(&task, 150, |d, last| mppi.plan(d, last).unwrap().action.clone());
    assert!(planned < 0.35 * zero, "MPPI cost {planned} vs zero control {zero}");
    // and it ends near the goal
    let mut data = new_data(task.model());
    let mut last = vec![0.0; 2];
    let mut mppi = Mppi::new(task.clone(), exact(0.0)).unwrap();
    for _ in 0..150 {
        let a = mppi.plan(&data, &last).unwrap().action.clone();
        task.apply_action(&mut data, &a);
        for _ in 0..2 {
            data.step();
        }
        last = a;
    }
    let q = data.qpos();
    assert!((q[0] - GOAL[0]).abs() < 0.05 && (q[1] - GOAL[1]).abs() < 0.05, "ended at {q:?}");
}

#[test]
fn importance_weights_are_a_distribution() {
    let task: Arc<dyn Task> = Arc::new(PointMass::new());
    for normalize in [true, false] {
        let mut mppi = Mppi::new(task.clone(), MppiConfig { normalize_temperature: normalize, ..exact(0.01) }).unwrap();
        let data = new_data(task.model());
        for _ in 0..3 {
            mppi.plan(&data, &[0.0, 0.0]).unwrap();
            let w = mppi.weights();
            assert_eq!(w.len(), 32);
            assert!(w.iter().all(|&x| x >= 0.0 && x.is_finite()));
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            // the best sample has the largest weight
            let best = mppi.sample_costs().iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
            assert!(w.iter().all(|&x| x <= w[best]));
        }
    }
}

#[test]
fn without_process_noise_the_prediction_is_a_real_rollout_bit_for_bit() {
    for task in [Arc::new(PointMass::new()) as Arc<dyn Task>, make_task("uneven", 1).unwrap() as Arc<dyn Task>] {
        let mut mppi = Mppi::new(task.clone(), MppiConfig { samples: 8, horizon: 10, ..exact(0.0) }).unwrap();
        let mut data = new_data(task.model());
        let mut rng = <SimRng as rand::SeedableRng>::seed_from_u64(3);
        task.reset(&mut data, &mut rng);
        let last = vec![0.0; task.act_dim()];
        let plan = mppi.plan(&data, &last).unwrap().clone();
        let n = guro_sim::state::state_size(task.model());
        let a = task.act_dim();
        let mut s = Vec::new();
        for t in 0..10 {
            task.apply_action(&mut data, &plan.actions[t * a..(t + 1) * a]);
            for _ in 0..task.substeps() {
                data.step();
            }
            guro_sim::state::capture(&data, &mut s);
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&s), bits(&plan.states[(t + 1) * n..(t + 2) * n]), "{}: step {t}", task.name());
        }
    }
}

#[test]
fn warm_start_shift_is_exact() {
    let task: Arc<dyn Task> = Arc::new(PointMass::new());
    // one sample (the nominal) and no noise: the plan after the shift is the shifted plan
    let mut mppi = Mppi::new(task.clone(), MppiConfig { samples: 1, ..exact(0.0) }).unwrap();
    let data = new_data(task.model());
    // give the nominal some structure first
    let mut rich = Mppi::new(task.clone(), exact(0.0)).unwrap();
    let first = rich.plan(&data, &[0.0, 0.0]).unwrap().actions.clone();
    assert!(first.iter().any(|&x| x != 0.0));
    let mut expected = first.clone();
    spline::shift(&mut expected, 2);
    // feed the rich nominal into the single-sample planner via a plan, then compare shifts
    let p1 = mppi.plan(&data, &[0.0, 0.0]).unwrap().actions.clone();
    let p2 = mppi.plan(&data, &[0.0, 0.0]).unwrap().actions.clone();
    let mut shifted = p1.clone();
    spline::shift(&mut shifted, 2);
    assert_eq!(p2, shifted);
    // and the shift itself: step t takes step t + 1, the last repeats
    assert_eq!(&expected[..first.len() - 2], &first[2..]);
    assert_eq!(&expected[first.len() - 2..], &first[first.len() - 2..]);
}

#[test]
fn plan_after_shifts_the_warm_start_by_the_steps_that_passed() {
    let task: Arc<dyn Task> = Arc::new(PointMass::new());
    let data = new_data(task.model());
    // a structured nominal first, then the single-sample planner keeps it (see above)
    let mut mppi = Mppi::new(task.clone(), MppiConfig { samples: 1, ..exact(0.0) }).unwrap();
    let p1 = mppi.plan(&data, &[0.0, 0.0]).unwrap().actions.clone();
    let p2 = mppi.plan_after(&data, &[0.0, 0.0], 3).unwrap().actions.clone();
    let mut shifted = p1.clone();
    for _ in 0..3 {
        spline::shift(&mut shifted, 2);
    }
    assert_eq!(p2, shifted);
    // 0 steps: planned again from the same time, nothing shifted
    let p3 = mppi.plan_after(&data, &[0.0, 0.0], 0).unwrap().actions.clone();
    assert_eq!(p3, p2);
    // and 1 step is plan() exactly
    let mut a = Mppi::new(task.clone(), exact(0.0)).unwrap();
    let mut b = Mppi::new(task.clone(), exact(0.0)).unwrap();
    for _ in 0..3 {
        let x = a.plan(&data, &[0.1, -0.1]).unwrap().actions.clone();
        let y = b.plan_after(&data, &[0.1, -0.1], 1).unwrap().actions.clone();
        assert_eq!(x, y);
    }
}

#[test]
fn the_realtime_planner_applies_the_newest_plan_for_the_time_asked() {
    let task: Arc<dyn Task> = Arc::new(PointMass::new());
    let mppi = Mppi::new(task.clone(), MppiConfig { samples: 8, ..exact(0.0) }).unwrap();
    let planner = RealtimePlanner::spawn(mppi, task.as_ref(), Some(1)).unwrap();
    let wait = std::time::Duration::from_secs(60);
    let mut out = [0.0; 2];
    assert_eq!(planner.action(0.0, &mut out).unwrap(), None, "no plan before the first state");
    let mut data = new_data(task.model());
    planner.observe(&data, &[0.0, 0.0]);
    assert!(planner.wait_for_plan(0, wait).unwrap());
    let plan = planner.latest().unwrap();
    assert_eq!((plan.time, plan.count, plan.actions.len()), (0.0, 1, 20 * 2));
    let dt = task.ctrl_dt();
    // zero-order hold: step ⌊(t − t₀)/Δt⌋, the last step past the horizon
    for (t, k) in [(0.0, 0), (dt, 1), (2.5 * dt, 2), (19.0 * dt, 19), (100.0 * dt, 19)] {
        let age = planner.action(t, &mut out).unwrap().unwrap();
        assert!((age - t).abs() < 1e-12);
        assert_eq!(out, [plan.actions[2 * k], plan.actions[2 * k + 1]], "t = {t}");
    }
    assert!(matches!(planner.action(0.0, &mut [0.0; 3]), Err(MpcError::Shape { .. })));
    // a newer state: the next plan is made from it
    task.apply_action(&mut data, &out);
    for _ in 0..3 * task.substeps() {
        data.step();
    }
    planner.observe(&data, &out);
    assert!(planner.wait_for_plan(1, wait).unwrap());
    let next = planner.latest().unwrap();
    assert_eq!(next.count, 2);
    assert!((next.time - 3.0 * dt).abs() < 1e-9, "{}", next.time);
}

#[test]
fn a_realtime_planner_reports_the_error_it_stopped_on() {
    let task: Arc<dyn Task> = Arc::new(PointMass::new());
    let mppi = Mppi::new(task.clone(), MppiConfig { samples: 8, ..exact(0.0) }).unwrap();
    let planner = RealtimePlanner::spawn(mppi, task.as_ref(), Some(1)).unwrap();
    planner.observe(&new_data(task.model()), &[0.0; 3]);
    let e = planner.wait_for_plan(0, std::time::Duration::from_secs(60)).unwrap_err().to_string();
    assert!(e.contains("real-time planner") && e.contains("last_action has length 3"), "{e}");
    let e = planner.action(0.0, &mut [0.0; 2]).unwrap_err().to_string();
    assert!(e.contains("last_action"), "{e}");
}

#[test]
fn plans_are_bitwise_identical_on_one_and_two_threads() {
    let task: Arc<dyn Task> = make_task("stairs", 0).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut mppi =
                Mppi::new(task.clone(), MppiConfig { samples: 12, horizon: 8, iterations: 2, ..Default::default() })
                    .unwrap();
            let mut w = guro_sim::World::new(task.as_ref(), 0, 0);
            let mut out = Vec::new();
            for _ in 0..6 {
                let plan = mppi.plan(w.data(), w.last_action()).unwrap();
                out.extend(plan.actions.iter().chain(&plan.costs).map(|x| x.to_bits()));
                let a = plan.action.clone();
                w.step_no_reset(task.as_ref(), &a);
            }
            out
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn bad_settings_are_clear_errors() {
    let task: Arc<dyn Task> = Arc::new(PointMass::new());
    let cases: Vec<(MppiConfig, &str)> = vec![
        (MppiConfig { samples: 0, ..Default::default() }, "samples"),
        (MppiConfig { horizon: 0, ..Default::default() }, "horizon"),
        (MppiConfig { noise_std: -0.1, ..Default::default() }, "noise_std"),
        (MppiConfig { noise_std: f64::NAN, ..Default::default() }, "noise_std"),
        (MppiConfig { temperature: -1.0, ..Default::default() }, "temperature"),
        (MppiConfig { temperature: f64::NAN, ..Default::default() }, "temperature"),
        (MppiConfig { process_noise: f64::INFINITY, ..Default::default() }, "process_noise"),
        (MppiConfig { iterations: 0, ..Default::default() }, "iterations"),
        (MppiConfig { planner_dt: Some(0.003), ..Default::default() }, "planner_dt"),
        (MppiConfig { planner_impratio: Some(0.0), ..Default::default() }, "planner_impratio"),
        (MppiConfig { planner_impratio: Some(f64::NAN), ..Default::default() }, "planner_impratio"),
        (MppiConfig { residual_cost: -1.0, ..Default::default() }, "residual_cost"),
        (MppiConfig { residual_cost: f64::NAN, ..Default::default() }, "residual_cost"),
    ];
    for (cfg, field) in cases {
        let err = Mppi::new(task.clone(), cfg).unwrap_err().to_string();
        assert!(err.contains(field), "expected an error naming {field}: {err}");
    }
}

#[test]
fn every_interpolation_plans() {
    let task: Arc<dyn Task> = Arc::new(PointMass::new());
    for interpolation in [Interpolation::Zero, Interpolation::Linear, Interpolation::Cubic] {
        let mut mppi = Mppi::new(task.clone(), MppiConfig { interpolation, ..exact(0.0) }).unwrap();
        let plan = mppi.plan(&new_data(task.model()), &[0.0, 0.0]).unwrap();
        assert!(plan.action.iter().all(|a| a.abs() <= 1.0));
    }
}

/// The point mass with a feedforward that pushes along +x, fading over time.
struct Pushed(PointMass);

impl Task for Pushed {
    fn name(&self) -> &str {
        "pushed-point-mass"
    }
    fn description(&self) -> &str {
        "test task with a prior"
    }
    fn model(&self) -> &Arc<MjModel> {
        self.0.model()
    }
    fn scene_xml(&self) -> &str {
        ""
    }
    fn act_dim(&self) -> usize {
        2
    }
    fn obs_dim(&self) -> usize {
        4
    }
    fn substeps(&self) -> usize {
        2
    }
    fn max_steps(&self) -> usize {
        1000
    }
    fn reset(&self, data: &mut Data, rng: &mut SimRng) {
        self.0.reset(data, rng);
    }
    fn apply_action(&self, data: &mut Data, action: &[f64]) {
        self.0.apply_action(data, action);
    }
    fn observe(&self, data: &Data, last: &[f64], out: &mut [f64]) {
        self.0.observe(data, last, out);
    }
    fn stage_cost(&self, data: &Data, action: &[f64], last: &[f64]) -> f64 {
        self.0.stage_cost(data, action, last)
    }
    fn prior_action(&self, time: f64, out: &mut [f64]) {
        out[0] = 0.8 * (-time).exp();
        out[1] = 0.0;
    }
    fn terminated(&self, _data: &Data) -> bool {
        false
    }
    fn progress(&self, data: &Data) -> f64 {
        data.qpos()[0]
    }
    fn success(&self, _p: f64, _fell: bool) -> bool {
        true
    }
}

#[test]
fn plans_are_the_task_prior_plus_the_planned_correction() {
    let task: Arc<dyn Task> = Arc::new(Pushed(PointMass::new()));
    // the nominal alone, no noise: the plan is exactly the prior
    let mut mppi = Mppi::new(task.clone(), MppiConfig { samples: 1, noise_std: 0.0, ..exact(0.0) }).unwrap();
    let data = new_data(task.model());
    let plan = mppi.plan(&data, &[0.0, 0.0]).unwrap().clone();
    let mut p = [0.0; 2];
    for t in 0..20 {
        task.prior_action(t as f64 * task.ctrl_dt(), &mut p);
        assert_eq!(&plan.actions[2 * t..2 * t + 2], &p);
    }
    // with sampling, the prediction still replays exactly and actions stay in bounds
    let mut mppi = Mppi::new(task.clone(), exact(0.0)).unwrap();
    let mut data = new_data(task.model());
    let plan = mppi.plan(&data, &[0.0, 0.0]).unwrap().clone();
    assert!(plan.actions.iter().all(|a| a.abs() <= 1.0));
    let n = guro_sim::state::state_size(task.model());
    let mut s = Vec::new();
    for t in 0..20 {
        task.apply_action(&mut data, &plan.actions[2 * t..2 * t + 2]);
        for _ in 0..2 {
            data.step();
        }
        guro_sim::state::capture(&data, &mut s);
        assert_eq!(s, plan.states[(t + 1) * n..(t + 2) * n].to_vec());
    }
}

#[test]
fn the_residual_cost_keeps_the_plan_near_the_feedforward() {
    // the goal needs a push along −y that the feedforward does not give: without a residual
    // cost MPPI corrects freely, with a large one it stays close to the feedforward, and the
    // reported stage costs stay the task's own
    let task: Arc<dyn Task> = Arc::new(Pushed(PointMass::new()));
    let correction = |residual_cost: f64| {
        let mut mppi = Mppi::new(task.clone(), MppiConfig { residual_cost, ..exact(0.0) }).unwrap();
        let mut data = new_data(task.model());
        let (mut last, mut p, mut total) = (vec![0.0; 2], [0.0; 2], 0.0);
        for _ in 0..40 {
            let plan = mppi.plan(&data, &last).unwrap().clone();
            task.prior_action(data.time(), &mut p);
            total += (plan.action[0] - p[0]).powi(2) + (plan.action[1] - p[1]).powi(2);
            let mut check = new_data(task.model());
            check
                .set_state(&plan.states[..guro_sim::state::state_size(task.model())], guro_sim::state::STATE_SPEC)
                .unwrap();
            task.apply_action(&mut check, &plan.actions[..2]);
            check.step();
            check.step();
            assert_eq!(plan.costs[0], task.stage_cost(&check, &plan.actions[..2], &last), "stage cost without w_r");
            task.apply_action(&mut data, &plan.action);
            data.step();
            data.step();
            last = plan.action.clone();
        }
        total
    };
    let (free, held) = (correction(0.0), correction(50.0));
    assert!(held < 0.2 * free, "mean squared correction with w_r 50: {held}, without: {free}");
}

#[test]
fn the_planning_model_takes_its_contact_settings_from_the_config() {
    const ELLIPTIC: i32 = 1; // mjCONE_ELLIPTIC
    let task: Arc<dyn Task> = make_task("flat", 0).unwrap();
    let sim = task.model().opt();
    // the defaults: impratio 1 and 10 solver iterations in the planner, the simulation untouched
    let mppi = Mppi::new(task.clone(), MppiConfig::default()).unwrap();
    let opt = mppi.model().opt();
    assert_eq!((opt.cone, opt.impratio, opt.iterations, opt.timestep), (ELLIPTIC, 1.0, 10, 0.01));
    assert_eq!((sim.cone, sim.impratio, sim.timestep), (ELLIPTIC, 100.0, 0.004));
    // `None` keeps the model's own
    let own = Mppi::new(task.clone(), MppiConfig { planner_impratio: None, ..Default::default() }).unwrap();
    assert_eq!(own.model().opt().impratio, sim.impratio);
    let mppi = Mppi::new(task, MppiConfig { planner_impratio: Some(30.0), ..Default::default() }).unwrap();
    assert_eq!(mppi.model().opt().impratio, 30.0);
}
