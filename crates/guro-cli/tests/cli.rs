//! The `guro` binary end to end: output contracts and bad input.

mod common;

use common::{guro, last_json, stderr_of_failure};

/// Runs `guro ARGS`, expects success, returns the last stdout line as JSON.
fn run_json(args: &[&str]) -> serde_json::Value {
    last_json(&guro().args(args).assert().success().get_output().stdout.clone())
}

#[test]
fn tasks_lists_all_four() {
    let v = run_json(&["tasks", "--json"]);
    let names: Vec<_> =
        v["tasks"].as_array().unwrap().iter().map(|t| t["name"].as_str().unwrap().to_string()).collect();
    assert_eq!(names, ["flat", "uneven", "stairs", "incline", "incline-steep"]);
}

#[test]
fn sim_json_has_the_episode_metrics() {
    let v = run_json(&["sim", "--task", "stairs", "--seconds", "1", "--seed", "3", "--json"]);
    for key in ["task", "seed", "return", "mean_reward", "progress_m", "success", "fell", "length"] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["length"], 50);
    assert_eq!(v["fell"], false);
}

#[test]
fn sim_is_deterministic_for_a_seed() {
    let run =
        || run_json(&["sim", "--task", "uneven", "--seconds", "2", "--seed", "5", "--policy", "random", "--json"]);
    let (a, b) = (run(), run());
    assert_eq!(a["return"], b["return"]);
    assert_eq!(a["progress_m"], b["progress_m"]);
}

#[test]
fn zero_policy_collapses() {
    let v = run_json(&["sim", "--task", "flat", "--policy", "zero", "--json"]);
    assert_eq!(v["fell"], true);
}

#[test]
fn unknown_task_lists_the_valid_tasks() {
    let out = guro().args(["sim", "--task", "moon"]).assert().failure().get_output().stderr.clone();
    let err = String::from_utf8_lossy(&out);
    assert!(err.contains("unknown task 'moon'") && err.contains("flat, uneven, stairs, incline"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_seconds_and_policy_are_clap_errors() {
    for bad in ["-1", "nan", "0", "abc", "inf"] {
        let out = guro().args(["sim", "--task", "flat", "--seconds", bad]).assert().code(2).get_output().stderr.clone();
        let err = String::from_utf8_lossy(&out);
        assert!(err.contains("--seconds"), "{bad}: {err}");
    }
    let out = guro().args(["sim", "--task", "flat", "--policy", "dance"]).assert().code(2).get_output().stderr.clone();
    let err = String::from_utf8_lossy(&out);
    assert!(err.contains("stand") && err.contains("random"), "{err}");
}

#[test]
fn unwritable_log_path_fails_before_running_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("no/such/dir/run.mcap");
    let out = guro().args(["sim", "--task", "flat", "--log"]).arg(&target).assert().failure().get_output().clone();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("run.mcap"), "{err}");
    assert!(out.stdout.is_empty(), "it simulated before failing: {}", String::from_utf8_lossy(&out.stdout));
    assert!(!target.exists());
    // a directory as the log path
    let out =
        guro().args(["sim", "--task", "flat", "--log"]).arg(dir.path()).assert().failure().get_output().stderr.clone();
    assert!(String::from_utf8_lossy(&out).contains("directory"));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "left files behind");
}

#[test]
fn malformed_robot_file_is_named_with_mujocos_message() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad_robot.xml");
    std::fs::write(&bad, "<mujoco><worldbody><geom type='sphere' size='oops'/></worldbody>").unwrap();
    let out =
        guro().args(["sim", "--task", "flat", "--robot"]).arg(&bad).assert().failure().get_output().stderr.clone();
    let err = String::from_utf8_lossy(&out);
    assert!(err.contains("bad_robot.xml") && err.contains("MuJoCo"), "{err}");
    let missing = dir.path().join("nope.xml");
    let out =
        guro().args(["sim", "--task", "flat", "--robot"]).arg(&missing).assert().failure().get_output().stderr.clone();
    assert!(String::from_utf8_lossy(&out).contains("nope.xml"));
}

#[test]
fn mpc_plans_on_the_robot_file_it_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let same = dir.path().join("aliengo.xml");
    std::fs::write(&same, guro_sim::robot::ALIENGO_XML).unwrap();
    let soft = dir.path().join("aliengo-soft.xml");
    let servo = r#"<position kp="200" kv="4"/>"#;
    assert!(guro_sim::robot::ALIENGO_XML.contains(servo), "the servo default moved");
    std::fs::write(&soft, guro_sim::robot::ALIENGO_XML.replace(servo, r#"<position kp="60" kv="2"/>"#)).unwrap();
    let args = ["mpc", "--task", "flat", "--seconds", "0.2", "--samples", "4", "--horizon", "5", "--json"];
    let with = |robot: &std::path::Path| {
        last_json(&guro().args(args).arg("--robot").arg(robot).assert().success().get_output().stdout.clone())
    };
    let embedded = run_json(&args);
    // a copy of the embedded model plans and steps exactly as the embedded one; softer servos do not
    assert_eq!(with(&same)["return"], embedded["return"]);
    assert_ne!(with(&soft)["return"], embedded["return"]);
    let missing = dir.path().join("nope.xml");
    for cmd in [&["mpc", "--task", "flat", "--seconds", "0.1"][..], &["bench", "mpc", "--steps", "1"][..]] {
        let err = stderr_of_failure(guro().args(cmd).arg("--robot").arg(&missing));
        assert!(err.contains("nope.xml"), "{err}");
    }
}

#[test]
fn bench_sim_reports_both_throughputs() {
    let v = run_json(&[
        "bench",
        "sim",
        "--task",
        "flat",
        "--worlds",
        "2",
        "--threads",
        "1",
        "--seconds",
        "0.2",
        "--repeats",
        "1",
        "--json",
    ]);
    for key in ["task", "worlds", "threads", "physics_steps_per_sec", "raw_physics_steps_per_sec"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert!(v["physics_steps_per_sec"].as_f64().unwrap() > 0.0);
    assert_eq!(v["threads"], 1);
}

#[test]
fn mpc_json_has_the_episode_metrics_and_timing() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("mpc.mcap");
    let out = guro()
        .args(["mpc", "--task", "flat", "--seconds", "0.1", "--samples", "8", "--horizon", "5", "--json", "--log"])
        .arg(&log)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let v = last_json(&out);
    for key in [
        "task",
        "seconds",
        "progress_m",
        "mean_vx",
        "fell",
        "success",
        "mean_reward",
        "plan_ms_median",
        "plan_ms_p95",
        "realtime_factor",
        "samples",
        "horizon",
        "threads",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["samples"], 8);
    assert_eq!(v["length"], 5);
    // the log has the plan topic
    let read = guro_log::LogFile::read(&log).unwrap();
    assert_eq!(read.damage, None);
    let topics = read.topic_counts();
    assert!(["/mpc/plan", "/sim/state", "/scene"].iter().all(|t| topics.contains_key(*t)), "{topics:?}");
}

#[test]
fn mpc_realtime_paces_the_world_and_reports_its_plans() {
    let start = std::time::Instant::now();
    let v = run_json(&[
        "mpc",
        "--task",
        "flat",
        "--seconds",
        "0.4",
        "--samples",
        "8",
        "--horizon",
        "5",
        "--realtime",
        "--json",
    ]);
    let wall = start.elapsed().as_secs_f64();
    assert_eq!(v["length"], 20);
    let r = &v["realtime"];
    let plans = r["plans"].as_u64().unwrap();
    assert!((1..=20).contains(&plans), "{v}");
    assert!(r["plan_age_ms_median"].as_f64().unwrap() >= 0.0, "{v}");
    // the world waits for the wall clock: 20 control steps of 20 ms take at least 0.38 s
    assert!(wall >= 0.38, "{wall} s");
    let e = stderr_of_failure(guro().args(["mpc", "--task", "flat", "--realtime", "--log", "x.mcap"]));
    assert!(e.contains("--realtime") && e.contains("--log"), "{e}");
}

/// A long `guro mpc --log` killed with SIGKILL mid-episode leaves a log that reads and
/// replays up to its last complete chunk.
#[test]
fn a_killed_mpc_log_reads_and_replays_up_to_its_last_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("mpc.mcap");
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("guro"))
        // the feedforward trot alone: it walks without falling, so the episode runs on
        .args(["mpc", "--task", "flat", "--seconds", "600", "--samples", "1", "--noise", "0", "--log"])
        .arg(&log)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // wait for a chunk past the header: at least one control step on disk
    let t0 = std::time::Instant::now();
    while guro_log::LogFile::read(&log).map_or(0, |l| l.topic("/sim/state").count()) < 2 {
        assert!(t0.elapsed().as_secs() < 300, "no chunk was written");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let status = std::process::Command::new("sh").args(["-c", &format!("kill -KILL {}", child.id())]).status().unwrap();
    assert!(status.success());
    assert!(!child.wait().unwrap().success());
    let out = guro().args(["inspect", "--replay", "--json"]).arg(&log).assert().success().get_output().clone();
    let v = last_json(&out.stdout);
    assert_eq!(v["complete"], false, "{v}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("incomplete"), "a warning says so");
    let steps = v["topics"]["/sim/state"].as_u64().unwrap();
    assert_eq!(v["replayed_steps"].as_u64(), Some(steps - 1), "{v}");
    assert_eq!(v["topics"]["/mpc/plan"].as_u64(), Some(steps));
    assert!(v["attachments"]["model.mjb"].as_u64().unwrap() > 0);
    let err = stderr_of_failure(guro().args(["inspect"]).arg(dir.path()));
    assert!(err.contains("cannot read the log") && !err.contains("panicked"), "{err}");
}

#[test]
fn mpc_rejects_bad_settings_with_the_field_name() {
    for (flag, value, field) in [
        ("--samples", "0", "samples"),
        ("--horizon", "0", "horizon"),
        ("--noise", "-1", "noise_std"),
        ("--temperature", "nan", "temperature"),
        ("--residual-cost", "-1", "residual_cost"),
        ("--planner-impratio", "0", "planner_impratio"),
    ] {
        let out = guro()
            .args(["mpc", "--task", "flat", "--seconds", "0.1", flag, value])
            .assert()
            .failure()
            .get_output()
            .stderr
            .clone();
        let err = String::from_utf8_lossy(&out);
        assert!(err.contains(field), "{flag} {value}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn task_config_overrides_and_rejects_unknown_keys() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.toml");
    std::fs::write(&good, "episode_seconds = 0.2\n[terrain]\nfriction = 0.5\n").unwrap();
    let v = last_json(
        &guro()
            .args(["sim", "--task", "incline", "--seconds", "0.2", "--json", "--task-config"])
            .arg(&good)
            .assert()
            .success()
            .get_output()
            .stdout
            .clone(),
    );
    assert_eq!(v["length"], 10);
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[terrain]\nfrictoin = 0.5\n").unwrap();
    let err = stderr_of_failure(guro().args(["sim", "--task", "flat", "--task-config"]).arg(&bad));
    assert!(err.contains("terrain.frictoin") && err.contains("bad.toml"), "{err}");
    let nan = dir.path().join("nan.toml");
    std::fs::write(&nan, "[cost]\nheight = nan\n").unwrap();
    let err = stderr_of_failure(guro().args(["sim", "--task", "flat", "--task-config"]).arg(&nan));
    assert!(err.contains("cost.height"), "{err}");
    let broken = dir.path().join("broken.toml");
    std::fs::write(&broken, "[cost\n").unwrap();
    let err = stderr_of_failure(guro().args(["sim", "--task", "flat", "--task-config"]).arg(&broken));
    assert!(err.contains("broken.toml"), "{err}");
}

#[test]
fn bench_mpc_reports_latency_and_throughput() {
    let v = run_json(&[
        "bench",
        "mpc",
        "--task",
        "flat",
        "--steps",
        "3",
        "--samples",
        "8",
        "--horizon",
        "5",
        "--threads",
        "1",
        "--json",
    ]);
    for key in ["plan_ms_median", "plan_ms_p95", "rollout_steps_per_sec", "raw_steps_per_sec", "realtime_factor"] {
        assert!(v[key].as_f64().unwrap() > 0.0, "{key} in {v}");
    }
}

#[test]
fn incline_map_reports_every_cell_and_draws_the_heat_map() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("map.png");
    let v = run_json(&[
        "bench",
        "incline-map",
        "--slopes",
        "0,15",
        "--frictions",
        "0.5",
        "--seeds",
        "0",
        "--seconds",
        "0.1",
        "--png",
        png.to_str().unwrap(),
        "--json",
    ]);
    let cells = v["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 2);
    assert_eq!((cells[1]["slope_deg"].as_f64(), cells[1]["friction"].as_f64()), (Some(15.0), Some(0.5)));
    assert!((cells[1]["friction_use"].as_f64().unwrap() - 15f64.to_radians().tan() / 0.5).abs() < 1e-12);
    assert_eq!(cells[0]["episodes"], 1);
    assert!(std::fs::metadata(&png).unwrap().len() > 0);
    // a friction the task refuses is named
    let err = stderr_of_failure(guro().args([
        "bench",
        "incline-map",
        "--frictions",
        "0",
        "--seeds",
        "0",
        "--seconds",
        "0.1",
    ]));
    assert!(err.contains("friction"), "{err}");
}
