//! Behaviour of the built-in tasks on the real MuJoCo model.

use std::sync::Arc;

use guro_sim::{
    LocomotionConfig, LocomotionTask, PROPRIO_DIM, SCAN_SCALE, ScanReference, SimError, TASK_NAMES, Task, World,
    make_task, scene::RobotSource,
};

const STAND: [f64; 12] = [0.0; 12];

#[test]
fn aliengo_stands_still_for_ten_seconds_on_flat_ground() {
    let task = make_task("flat", 0).unwrap();
    let mut w = World::new(task.as_ref(), 0, 0);
    let mut obs = vec![0.0; task.obs_dim()];
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for _ in 0..500 {
        let out = w.step_no_reset(task.as_ref(), &STAND);
        assert!(!out.done || out.truncated, "fell at t = {}", w.data().time());
        let h = w.data().qpos()[2];
        lo = lo.min(h);
        hi = hi.max(h);
    }
    w.observe(task.as_ref(), &mut obs);
    assert!(lo >= 0.36 && hi <= 0.45, "base height left [0.36, 0.45]: {lo}..{hi}");
    // and it really stands still: no drift, no spin
    let q = w.data().qpos();
    assert!(q[0].abs() < 0.1 && q[1].abs() < 0.1, "drifted to ({}, {})", q[0], q[1]);
    assert!(obs[0..6].iter().all(|v| v.abs() < 0.05), "still moving: {:?}", &obs[0..6]);
    assert!((w.data().time() - 10.0).abs() < 1e-9);
}

#[test]
fn motors_off_robot_collapses_and_the_episode_terminates() {
    // With the servos holding nothing (targets far from the pose would be clipped, so instead
    // lower the trunk until it touches), the termination rule must fire.
    let task = make_task("flat", 0).unwrap();
    let mut w = World::new(task.as_ref(), 0, 0);
    w.data_mut().qpos_mut()[2] = 0.06; // trunk on the floor
    w.data_mut().forward();
    assert!(task.terminated(w.data()));
    let out = w.step_no_reset(task.as_ref(), &STAND);
    assert!(out.done && !out.truncated && out.finished.unwrap().fell);
}

#[test]
fn every_task_builds_and_runs_two_seconds() {
    for name in TASK_NAMES {
        let task = make_task(name, 1).unwrap();
        let mut w = World::new(task.as_ref(), 1, 0);
        let mut obs = vec![0.0; task.obs_dim()];
        // Holding the standing pose keeps the robot up for 2 s everywhere but on the grippy
        // slope of `incline`, where the feet do not slide and it tips over after about 1 s.
        let stands = name != "incline";
        for _ in 0..100 {
            let out = w.step(task.as_ref(), &STAND, &mut obs);
            assert!(out.reward.is_finite(), "{name}: reward {}", out.reward);
            assert!(!out.done || !stands, "{name}: standing robot ended its episode at {}", w.data().time());
            assert!(obs.iter().all(|v| v.is_finite()), "{name}: non-finite observation");
        }
        let expected = if name == "flat" { 50 } else { 71 };
        assert_eq!(task.obs_dim(), expected, "{name}");
        // the height scan, and only it, is normalised by a fixed scale
        let scales = task.fixed_obs_scales();
        if name == "flat" {
            assert!(scales.is_empty(), "{name}: {scales:?}");
        } else {
            assert_eq!(scales, vec![(PROPRIO_DIM..71, SCAN_SCALE)], "{name}");
        }
    }
}

#[test]
fn incline_foot_contacts_use_the_configured_low_friction() {
    for (name, friction) in [("incline", 0.5), ("incline-steep", 0.3)] {
        let task = make_task(name, 0).unwrap();
        assert_eq!(task.config().terrain.slope_deg, 15.0, "{name}");
        let mut w = World::new(task.as_ref(), 0, 0);
        let mut obs = vec![0.0; task.obs_dim()];
        // the initial settling slides the robot a little; after 0.5 s it stands on its feet
        // (standing still, it tips over on μ 0.5 after about 1 s: see `every_task_…`)
        for _ in 0..25 {
            w.step(task.as_ref(), &STAND, &mut obs);
        }
        let feet = task.robot().foot_geoms;
        let contacts: Vec<_> = w
            .data()
            .contact()
            .iter()
            .filter(|c| feet.contains(&(c.geom[0] as usize)) || feet.contains(&(c.geom[1] as usize)))
            .map(|c| c.friction[0])
            .collect();
        assert!(contacts.len() >= 2, "{name}: expected the feet on the slope, got {} contacts", contacts.len());
        for mu in contacts {
            assert_eq!(mu, friction, "{name}");
        }
        // and the robot stands on the slope, not beside it
        let h = task.height_over_terrain(w.data());
        assert!(h > 0.3 && h < 0.5, "{name}: height over the slope {h}");
    }
}

#[test]
fn the_incline_presets_differ_only_in_friction_feedforward_and_slip_cost() {
    use guro_sim::FeedforwardPattern;
    let (mild, steep) =
        (LocomotionConfig::preset("incline", 0).unwrap(), LocomotionConfig::preset("incline-steep", 0).unwrap());
    assert_eq!((mild.terrain.friction, steep.terrain.friction), (0.5, 0.3));
    assert_eq!(
        (mild.feedforward.pattern, steep.feedforward.pattern),
        (FeedforwardPattern::Trot, FeedforwardPattern::None)
    );
    assert_eq!((mild.cost.foot_slip, steep.cost.foot_slip), (0.0, 5.0));
    // the grippier slope keeps the cost of every other task: no shaping left from μ 0.3
    assert_eq!(mild.cost, LocomotionConfig::default().cost);
    let same = LocomotionConfig {
        name: mild.name.clone(),
        description: mild.description.clone(),
        terrain: mild.terrain.clone(),
        cost: mild.cost,
        feedforward: mild.feedforward,
        ..steep
    };
    assert_eq!(same, mild);
    // both validate, and a friction that cannot hold the slope still builds (it slides)
    for c in [mild, steep] {
        LocomotionTask::new(c, &RobotSource::Embedded).unwrap();
    }
}

#[test]
fn flat_foot_contacts_use_the_floor_friction() {
    let task = make_task("flat", 0).unwrap();
    let mut w = World::new(task.as_ref(), 0, 0);
    let mut obs = vec![0.0; task.obs_dim()];
    for _ in 0..10 {
        w.step(task.as_ref(), &STAND, &mut obs);
    }
    assert!(w.data().contact().iter().all(|c| c.friction[0] == 1.0));
}

#[test]
fn terrain_height_function_matches_what_mujoco_collides_with() {
    // Cast rays straight down and compare the hit height with Terrain::height.
    for name in ["uneven", "stairs", "incline"] {
        let task = make_task(name, 5).unwrap();
        let mut data = guro_sim::new_data(task.model());
        data.forward();
        let mut worst: f64 = 0.0;
        for i in 0..200 {
            let x = -0.5 + 0.0237 * i as f64;
            let y = -0.6 + 0.0061 * i as f64;
            let top = 3.0;
            // exclude the robot (body 1 = trunk subtree root) from the ray
            let (geom, dist) =
                data.ray(&[x, y, top], &[0.0, 0.0, -1.0], None, true, Some(task.robot().trunk_body), None);
            if geom.is_none() {
                continue;
            }
            let hit = top - dist;
            let err = (hit - task.terrain().height(x, y)).abs();
            // stair edges: a ray can land right on a riser
            if name == "stairs" && err > 0.05 {
                continue;
            }
            worst = worst.max(err);
        }
        assert!(worst < 1e-6, "{name}: height function off by {worst} m");
    }
}

#[test]
fn unknown_task_lists_the_valid_ones() {
    let err = make_task("mars", 0).unwrap_err();
    assert!(matches!(err, SimError::UnknownTask { .. }));
    let msg = err.to_string();
    for name in TASK_NAMES {
        assert!(msg.contains(name), "{msg}");
    }
}

#[test]
fn malformed_robot_file_names_the_file_and_mujocos_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.xml");
    std::fs::write(
        &path,
        "<mujoco><worldbody><body name='trunk'><geom type='box' size='a b c'/></body></worldbody></mujoco>",
    )
    .unwrap();
    let err = LocomotionTask::new(LocomotionConfig::default(), &RobotSource::File(path.clone())).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("broken.xml"), "{msg}");
    assert!(matches!(err, SimError::Compile { .. }), "{err:?}");
    assert!(msg.to_lowercase().contains("size") || msg.to_lowercase().contains("number"), "no MuJoCo message: {msg}");

    let missing = dir.path().join("missing.xml");
    let err = LocomotionTask::new(LocomotionConfig::default(), &RobotSource::File(missing)).unwrap_err();
    assert!(matches!(err, SimError::ReadAsset { .. }) && err.to_string().contains("missing.xml"), "{err}");

    // valid MJCF, but not an AlienGo
    let other = dir.path().join("ball.xml");
    std::fs::write(
        &other,
        "<mujoco><worldbody><body name='ball'><freejoint/><geom size='0.1'/></body></worldbody></mujoco>",
    )
    .unwrap();
    let err = LocomotionTask::new(LocomotionConfig::default(), &RobotSource::File(other)).unwrap_err();
    assert!(err.to_string().contains("trunk"), "{err}");
}

#[test]
fn invalid_task_config_names_the_key() {
    let cfg = LocomotionConfig { ctrl_dt: 0.021, ..Default::default() };
    let err = LocomotionTask::new(cfg, &RobotSource::Embedded).unwrap_err();
    assert!(err.to_string().contains("ctrl_dt"), "{err}");
    let mut cfg = LocomotionConfig::default();
    cfg.cost.height = f64::NAN;
    let err = LocomotionTask::new(cfg, &RobotSource::Embedded).unwrap_err();
    assert!(err.to_string().contains("cost.height"), "{err}");
}

#[test]
fn a_task_is_usable_through_the_trait_object() {
    let task: Arc<dyn Task> = make_task("stairs", 0).unwrap();
    assert_eq!(task.act_dim(), 12);
    assert_eq!(task.substeps(), 5);
    assert_eq!(task.max_steps(), 500);
    assert!((task.ctrl_dt() - 0.02).abs() < 1e-15);
    assert!(task.success(3.5, false) && !task.success(3.5, true) && !task.success(3.0, false));
}

#[test]
fn trot_prior_alone_walks_forward_on_flat_ground() {
    // The feedforward MPPI plans corrections to is itself a gait: applied open loop it must
    // carry the robot forward without a fall.
    let task = make_task("flat", 0).unwrap();
    let mut w = World::new(task.as_ref(), 0, 0);
    let mut a = [0.0; 12];
    for _ in 0..250 {
        task.prior_action(w.data().time(), &mut a);
        assert!(a.iter().all(|x| x.abs() <= 1.0), "prior leaves the action box: {a:?}");
        let out = w.step_no_reset(task.as_ref(), &a);
        assert!(!out.done || out.truncated, "fell at t = {}", w.data().time());
    }
    let progress = task.progress(w.data());
    assert!(progress > 1.0, "open-loop trot made {progress} m in 5 s");
}

#[test]
fn trot_prior_without_speed_or_lift_is_the_standing_pose() {
    let mut cfg = LocomotionConfig::preset("flat", 0).unwrap();
    cfg.command.vx = 0.0;
    cfg.feedforward.swing_height = 0.0;
    let task = LocomotionTask::new(cfg, &RobotSource::Embedded).unwrap();
    let mut a = [1.0; 12];
    for t in [0.0, 0.13, 0.37] {
        task.prior_action(t, &mut a);
        assert!(a.iter().all(|x| x.abs() < 1e-9), "t {t}: {a:?}");
    }
}

#[test]
fn heading_cost_is_zero_facing_the_task_direction_and_largest_turned_round() {
    let task = make_task("incline", 0).unwrap();
    let mut w = World::new(task.as_ref(), 0, 0);
    let facing = task.cost_terms(w.data(), &STAND, &STAND).heading;
    // the reset yaw noise is at most 0.05 rad: 2(1 − cos 0.05) ≈ 0.0025
    assert!(facing < 0.003, "facing up the slope: {facing}");
    // turn the trunk round the world z axis by π: q ← (0, 0, 0, 1) ⊗ q
    let q = w.data().qpos();
    let (qw, qx, qy, qz) = (q[3], q[4], q[5], q[6]);
    let turned = [-qz, -qy, qx, qw];
    w.data_mut().qpos_mut()[3..7].copy_from_slice(&turned);
    w.data_mut().forward();
    let round = task.cost_terms(w.data(), &STAND, &STAND).heading;
    assert!((round - 4.0).abs() < 0.01, "turned round: {round}");
}

#[test]
fn observation_carries_the_gait_clock() {
    let task = make_task("stairs", 0).unwrap();
    let f = task.config().gait.frequency;
    let mut w = World::new(task.as_ref(), 0, 0);
    let mut obs = vec![0.0; task.obs_dim()];
    for _ in 0..7 {
        w.step(task.as_ref(), &STAND, &mut obs);
    }
    w.observe(task.as_ref(), &mut obs);
    let phase = std::f64::consts::TAU * w.data().time() * f;
    assert!((obs[48] - phase.sin()).abs() < 1e-12 && (obs[49] - phase.cos()).abs() < 1e-12, "{:?}", &obs[48..50]);
    // the height scan follows it
    assert!(obs[50..].iter().all(|h| h.abs() <= 1.0));
}

#[test]
fn the_gait_clearance_looks_ahead_over_the_next_riser() {
    // stairs look 8 cm ahead: move the robot so its front-right foot is 4 cm before the first
    // riser; its gait clearance is then measured from the tread above, the rear feet's not
    let task = make_task("stairs", 0).unwrap();
    assert_eq!(task.config().gait.clearance_lookahead, 0.08);
    let mut w = World::new(task.as_ref(), 0, 0);
    let fr = task.robot().foot_geoms[0];
    let riser = task.config().terrain.first_step;
    let dx = riser - 0.04 - w.data().geom_xpos()[fr][0];
    w.data_mut().qpos_mut()[0] += dx;
    w.data_mut().forward();
    let (under, ahead) = (task.foot_clearance(w.data()), task.gait_clearance(w.data()));
    let step = task.config().terrain.riser;
    assert!((under[0] - ahead[0] - step).abs() < 1e-12, "FR: under {} ahead {}", under[0], ahead[0]);
    for k in [2, 3] {
        assert_eq!(under[k], ahead[k], "rear foot {k}");
    }
    // with no lookahead the gait term measures from the terrain under the foot
    let mut cfg = task.config().clone();
    cfg.gait.clearance_lookahead = 0.0;
    let blind = LocomotionTask::new(cfg, &RobotSource::Embedded).unwrap();
    assert_eq!(blind.gait_clearance(w.data()), under);
}

#[test]
fn the_ground_scan_is_the_trunk_scan_less_the_trunk_height() {
    // `uneven` measures its scan from the ground under the trunk; the same world with the
    // `trunk` reference adds the trunk's height (entry 7, under the trunk) to every entry
    let ground = make_task("uneven", 3).unwrap();
    assert_eq!(ground.config().scan_reference, ScanReference::Ground);
    let cfg = LocomotionConfig { scan_reference: ScanReference::Trunk, ..ground.config().clone() };
    let trunk = LocomotionTask::new(cfg, &RobotSource::Embedded).unwrap();
    let (mut wg, mut wt) = (World::new(ground.as_ref(), 3, 0), World::new(&trunk, 3, 0));
    let (mut og, mut ot) = (vec![0.0; ground.obs_dim()], vec![0.0; trunk.obs_dim()]);
    for _ in 0..20 {
        wg.step(ground.as_ref(), &STAND, &mut og);
        wt.step(&trunk, &STAND, &mut ot);
    }
    assert_eq!(og[..PROPRIO_DIM], ot[..PROPRIO_DIM], "the scan's reference changes nothing else");
    let (g, t) = (&og[PROPRIO_DIM..], &ot[PROPRIO_DIM..]);
    assert_eq!(g[7], t[7]);
    assert!(g[7].abs() < 0.1, "standing, the trunk is near its standing height: {}", g[7]);
    for i in 0..g.len() {
        assert!(
            (g[i] + if i == 7 { 0.0 } else { g[7] } - t[i]).abs() < 1e-12,
            "entry {i}: {} + {} vs {}",
            g[i],
            g[7],
            t[i]
        );
    }
    // the relief shows in the ground entries, and lifting the trunk moves only entry 7
    assert!(g.iter().enumerate().any(|(i, h)| i != 7 && h.abs() > 1e-3), "{g:?}");
    wg.data_mut().qpos_mut()[2] += 0.05;
    wg.data_mut().forward();
    let mut lifted = vec![0.0; ground.obs_dim()];
    wg.observe(ground.as_ref(), &mut lifted);
    let l = &lifted[PROPRIO_DIM..];
    assert!((l[7] - g[7] - 0.05).abs() < 1e-9, "{} vs {}", l[7], g[7]);
    assert!((0..g.len()).filter(|&i| i != 7).all(|i| (l[i] - g[i]).abs() < 1e-12));
}
