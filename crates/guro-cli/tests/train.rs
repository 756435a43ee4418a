//! `guro train` and `guro eval` end to end on `configs/smoke.toml`: every task trains, the run
//! folder has what it promises, resuming is exact, and bad input is named.

use std::path::Path;

mod common;

use common::{
    guro, json_of_success, last_json, metrics_column, metrics_columns, read_json, rows_without_timing,
    stderr_of_failure,
};
use guro_log::LogFile;

const SMOKE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/smoke.toml");

fn train(args: &[&str]) -> serde_json::Value {
    json_of_success(guro().arg("train").args(args).arg("--json"))
}

fn failure(args: &[&str]) -> String {
    stderr_of_failure(guro().args(args))
}

/// Writes `configs/smoke.toml` with the TOML `tables` appended to `dir/name`; returns its path.
fn smoke_with(dir: &Path, name: &str, tables: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    let smoke = std::fs::read_to_string(SMOKE).unwrap();
    std::fs::write(&path, format!("{smoke}\n{tables}")).unwrap();
    path
}

/// `configs/smoke.toml` evaluating and checkpointing every iteration, and keeping every checkpoint.
fn smoke_every_iteration() -> String {
    std::fs::read_to_string(SMOKE)
        .unwrap()
        .replace("eval_every = 2", "eval_every = 1")
        .replace("checkpoint_every = 1", "checkpoint_every = 1\nkeep_checkpoints = 10")
}

/// Count of messages per topic in a finished MCAP file.
fn topics(path: &Path) -> std::collections::BTreeMap<String, usize> {
    let log = LogFile::read(path).unwrap();
    assert_eq!(log.damage, None, "{}", path.display());
    log.topic_counts()
}

fn iterations_of(log: &LogFile) -> Vec<u64> {
    log.topic("/train/scalars").map(|m| m.json().unwrap()["iteration"].as_u64().unwrap()).collect()
}

/// The iterations of `/train/scalars` in a finished MCAP file.
fn scalars_iterations(path: &Path) -> Vec<u64> {
    let log = LogFile::read(path).unwrap();
    assert_eq!(log.damage, None, "{}", path.display());
    iterations_of(&log)
}

#[test]
fn smoke_config_trains_every_task_and_fills_the_run_folder() {
    let tmp = tempfile::tempdir().unwrap();
    for task in ["flat", "uneven", "stairs", "incline"] {
        let dir = tmp.path().join(task);
        let v = train(&["--task", task, "--config", SMOKE, "--out", dir.to_str().unwrap()]);
        for key in ["run_dir", "checkpoint", "iterations", "env_steps", "planner_steps", "wall_s", "final_eval"] {
            assert!(v.get(key).is_some(), "{task}: missing {key} in {v}");
        }
        assert_eq!(v["iterations"], 3, "{task}");
        assert!(
            v["env_steps"].as_u64().unwrap() > 0
                && v["planner_steps"].as_u64().unwrap() > v["env_steps"].as_u64().unwrap()
        );
        assert!(v["final_eval"]["mean_return"].is_number(), "{v}");
        for f in [
            "config.toml",
            "task.toml",
            "run.json",
            "metrics.csv",
            "train.mcap",
            "loss.png",
            "eval_return.png",
            "eval_reward.png",
        ] {
            assert!(dir.join(f).is_file(), "{task}: no {f}");
        }
        // every evaluation row carries the references and the learning fraction read from them
        let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
        let (dt, free, teacher, fraction) = (
            col("eval_mean_reward"),
            col("eval_free_mean_reward"),
            col("eval_teacher_mean_reward"),
            col("eval_learning_fraction"),
        );
        for row in csv.lines().skip(1) {
            let f: Vec<&str> = row.split(',').collect();
            let num = |i: usize| f[i].parse::<f64>().ok();
            match (num(dt), num(free), num(teacher)) {
                (Some(d), Some(fr), Some(t)) => {
                    let expected = (d - fr) / (t - fr);
                    assert!((num(fraction).unwrap() - expected).abs() < 1e-9 * (1.0 + expected.abs()), "{row}");
                }
                (None, None, None) => assert_eq!(f[fraction], "", "{row}"),
                other => panic!("{task}: references without an evaluation or the reverse: {other:?} in {row}"),
            }
        }
        assert!(Path::new(v["checkpoint"].as_str().unwrap()).is_file());
        // metrics.csv and the MCAP agree on the iteration count
        let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 3);
        assert_eq!(scalars_iterations(&dir.join("train.mcap")), vec![1, 2, 3]);
        let t = topics(&dir.join("train.mcap"));
        assert!(
            t.get("/sim/state").copied().unwrap_or(0) > 10 && t.contains_key("/tf") && t.contains_key("/log"),
            "{t:?}"
        );
        assert_eq!(t.get("/episode"), Some(&2), "one logged evaluation episode at iterations 2 and 3");
        // the resolved config is the run's: it parses back and carries the smoke values
        let cfg: toml::Value = toml::from_str(&std::fs::read_to_string(dir.join("config.toml")).unwrap()).unwrap();
        assert_eq!(cfg["iterations"].as_integer(), Some(3));
        assert_eq!(cfg["mppi"]["samples"].as_integer(), Some(8));
    }
}

#[test]
fn resume_continues_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    // the TRPO-style initial step makes the Riemannian steps accepted, so the metric state
    // (and not only the model) has to survive the resume
    let cfg = tmp.path().join("cfg.toml");
    let smoke = std::fs::read_to_string(SMOKE).unwrap();
    std::fs::write(&cfg, smoke.replace("[buffer]", "[optim.trust]\ntrpo_initial_step = true\n\n[buffer]")).unwrap();
    for opt in ["riemannian", "adam"] {
        let (a, b) = (tmp.path().join(format!("{opt}-straight")), tmp.path().join(format!("{opt}-resumed")));
        let c = cfg.to_str().unwrap();
        let fresh = |iterations: &str, out: &Path| {
            train(&[
                "--task",
                "flat",
                "--config",
                c,
                "--optimizer",
                opt,
                "--iterations",
                iterations,
                "--out",
                out.to_str().unwrap(),
            ])
        };
        fresh("4", &a);
        fresh("2", &b);
        let v = train(&["--resume", b.to_str().unwrap(), "--iterations", "4"]);
        assert_eq!(v["iterations"], 4);
        assert_eq!(rows_without_timing(&a), rows_without_timing(&b), "{opt}");
        assert_eq!(scalars_iterations(&b.join("train.mcap")), vec![1, 2, 3, 4], "{opt}");
        if opt == "riemannian" {
            let csv = std::fs::read_to_string(a.join("metrics.csv")).unwrap();
            let accepted: f64 =
                csv.lines().skip(1).map(|l| l.split(',').nth(14).unwrap().parse::<f64>().unwrap()).sum();
            assert!(accepted > 0.0, "no accepted step: the test would not exercise the metric\n{csv}");
        }
    }
}

#[test]
fn run_json_records_the_cpu_and_a_resume_on_another_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = out.to_str().unwrap();
    train(&["--task", "flat", "--config", SMOKE, "--iterations", "1", "--out", o]);
    let run_json = out.join("run.json");
    let mut run = read_json(&run_json);
    let here = guro_train::run::cpu_vector_isa();
    assert_eq!(run["cpu"], here, "{run}");
    let resume = |iterations: &str| {
        let output = guro().args(["train", "--resume", o, "--iterations", iterations]).assert().success();
        String::from_utf8_lossy(&output.get_output().stderr).to_string()
    };
    let e = resume("2");
    assert!(!e.contains("resumes on one with"), "a resume on the same CPU warned:\n{e}");
    let other = if here == "avx512f" { "avx2+fma" } else { "avx512f" };
    run["cpu"] = other.into();
    std::fs::write(&run_json, serde_json::to_vec_pretty(&run).unwrap()).unwrap();
    let e = resume("3");
    assert!(e.contains(&format!("started on a CPU with {other} and resumes on one with {here}")), "{e}");
    assert_eq!(read_json(&run_json)["cpu"], other, "the resume rewrote where the run started");
}

#[test]
fn dagger_rollouts_let_the_dt_act_and_stay_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = smoke_with(tmp.path(), "dagger.toml", "[extensions]\ndagger = 1.0\ndagger_start = 2\n");
    let run = |config: &str, name: &str| {
        let out = tmp.path().join(name);
        train(&["--task", "flat", "--config", config, "--out", out.to_str().unwrap()]);
        rows_without_timing(&out)
    };
    let (a, b) = (run(cfg.to_str().unwrap(), "a"), run(cfg.to_str().unwrap(), "b"));
    assert_eq!(a, b, "same seed, same DAgger run");
    let plain = run(SMOKE, "plain");
    // iteration 1 is MPPI alone in both; from iteration 2 the DT drives the rollouts, so the
    // executed episodes (their return, column mppi_return) differ
    let column = |rows: &[String], i: usize| rows[i].split(',').nth(11).unwrap().to_string();
    assert_eq!(a[0], plain[0], "same columns");
    assert_eq!(column(&a, 1), column(&plain, 1), "iteration 1");
    assert_ne!(column(&a, 2), column(&plain, 2), "iteration 2: the DT did not act");
}

#[test]
fn best_ckpt_is_the_evaluation_with_the_best_reward_per_step_or_with_choose_last_the_last() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, config: String| {
        let cfg = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&cfg, config).unwrap();
        let out = tmp.path().join(name);
        let (c, o) = (cfg.to_str().unwrap(), out.to_str().unwrap());
        train(&["--task", "flat", "--config", c, "--iterations", "5", "--out", o]);
        out
    };
    let out = run("best", smoke_every_iteration());
    let rewards = metrics_column(&out, "eval_mean_reward");
    assert_eq!(rewards.len(), 5, "{rewards:?}");
    // the last of the best (an equal evaluation later replaces it)
    let best = (0..5).rev().max_by(|&a, &b| rewards[a].total_cmp(&rewards[b])).unwrap() + 1;
    let read = |out: &Path, p: &str| std::fs::read(out.join("checkpoints").join(p)).unwrap();
    assert!(
        read(&out, "best.ckpt") == read(&out, &format!("iter-{best:06}/model.ckpt")),
        "iteration {best} of {rewards:?}"
    );

    // choose = "last" keeps the last evaluation's policy and changes nothing else (this run's
    // best evaluation comes before its last, so best.ckpt differs between the two)
    assert_ne!(best, 5, "{rewards:?}");
    let last = run("last", format!("choose = \"last\"\n{}", smoke_every_iteration()));
    assert_eq!(rows_without_timing(&out), rows_without_timing(&last), "the choice changed training or evaluation");
    assert!(read(&last, "best.ckpt") == read(&last, "iter-000005/model.ckpt"), "best.ckpt is not iteration 5's policy");
}

#[test]
fn weight_averaging_evaluates_the_mean_of_the_last_snapshots_and_leaves_training_alone() {
    use guro_optim::params::{flat_values, mean_weights};
    let tmp = tempfile::tempdir().unwrap();
    let every = smoke_every_iteration();
    let (plain, averaged) = (tmp.path().join("plain.toml"), tmp.path().join("averaged.toml"));
    std::fs::write(&plain, &every).unwrap();
    std::fs::write(&averaged, format!("{every}\n[extensions]\nweight_average = 3\n")).unwrap();
    let run = |cfg: &Path, name: &str, iterations: &str| {
        let out = tmp.path().join(name);
        let (c, o) = (cfg.to_str().unwrap(), out.to_str().unwrap());
        train(&["--task", "flat", "--config", c, "--iterations", iterations, "--out", o]);
        out
    };
    let (p, a, r) = (run(&plain, "plain", "4"), run(&averaged, "averaged", "4"), run(&averaged, "resumed", "2"));
    train(&["--resume", r.to_str().unwrap(), "--iterations", "4"]);
    assert_eq!(rows_without_timing(&a), rows_without_timing(&r), "resuming continues the averaged run exactly");

    // the updates are the plain run's; the evaluations differ from iteration 2, the first with a snapshot
    let training = ["loss", "nll", "entropy", "kl", "mppi_return"];
    assert_eq!(metrics_columns(&p, &training), metrics_columns(&a, &training));
    let (ep, ea) = (metrics_columns(&p, &["eval_mean_return"]), metrics_columns(&a, &["eval_mean_return"]));
    assert_eq!(ep[0], ea[0], "iteration 1 has no snapshot to average");
    assert_ne!(ep[1..], ea[1..], "the averaged policy was not the one evaluated");

    // iteration 4's policy is the mean of θ at iterations 4, 3 and 2, and best.ckpt is a policy file
    let device = burn::tensor::Device::flex();
    let ckpt = |it: usize, file: &str| a.join(format!("checkpoints/iter-{it:06}/{file}"));
    let load = |path: &Path| guro_dt::checkpoint::load(path, &device).unwrap().0;
    let (m2, m3, m4) = (load(&ckpt(2, "model.ckpt")), load(&ckpt(3, "model.ckpt")), load(&ckpt(4, "model.ckpt")));
    let values = |m: &guro_dt::DecisionTransformer| -> Vec<Vec<f32>> {
        flat_values(m).into_values().map(|t| t.into_data().try_to_vec::<f32>().unwrap()).collect()
    };
    assert_eq!(values(&load(&ckpt(4, "average.ckpt"))), values(&mean_weights(m4.clone(), &[&m2, &m3])));
    assert_ne!(values(&load(&ckpt(4, "average.ckpt"))), values(&m4));
    let snapshots: Vec<String> = std::fs::read_dir(ckpt(4, ""))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with("snapshot-"))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    assert_eq!(snapshots, ["snapshot-000002.ckpt", "snapshot-000003.ckpt", "snapshot-000004.ckpt"]);
    let best = std::fs::read(a.join("checkpoints/best.ckpt")).unwrap();
    assert!((1..=4).any(|it| std::fs::read(ckpt(it, "average.ckpt")).unwrap() == best));
    // guro eval on a checkpoint folder reads its averaged policy
    let eval = |path: &Path| {
        let args = ["eval", "--task", "flat", "--episodes", "1", "--seconds", "0.2", "--no-references", "--json"];
        json_of_success(guro().args(args).arg("--checkpoint").arg(path))["mean_reward"].clone()
    };
    assert_eq!(eval(&ckpt(4, "")), eval(&ckpt(4, "average.ckpt")));
}

#[test]
fn several_checkpoints_act_together_as_an_ensemble() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, seed: &str, config: &Path| {
        let dir = tmp.path().join(name);
        train(&[
            "--task",
            "incline",
            "--config",
            config.to_str().unwrap(),
            "--seed",
            seed,
            "--out",
            dir.to_str().unwrap(),
        ]);
        dir.to_str().unwrap().to_string()
    };
    let (a, b) = (run("a", "0", Path::new(SMOKE)), run("b", "1", Path::new(SMOKE)));
    let eval = |checkpoints: &[&str]| {
        let mut cmd = guro();
        cmd.args(["eval", "--task", "incline", "--episodes", "2", "--seconds", "0.3", "--no-references", "--json"]);
        for c in checkpoints {
            cmd.args(["--checkpoint", c]);
        }
        json_of_success(&mut cmd)
    };
    let (alone, twice, pair) = (eval(&[&a]), eval(&[&a, &a]), eval(&[&a, &b]));
    assert_eq!(alone["policy"], "dt");
    assert_eq!(alone["members"].as_array().unwrap().len(), 1);
    // the mean of two copies' actions is the policy's own: the same episodes to the bit
    assert_eq!(twice["per_episode"], alone["per_episode"]);
    assert_eq!(twice["policy"], "ensemble");
    assert!(twice["target_return"].is_null(), "each member has its own target: {twice}");
    let members = pair["members"].as_array().unwrap();
    assert_eq!(members.len(), 2);
    assert!(members[1]["checkpoint"].as_str().unwrap().contains("/b/"), "{pair}");
    assert!(members.iter().all(|m| m["target_return"].is_number() && m["policy"] == "dt"), "{pair}");
    assert_ne!(pair["per_episode"], alone["per_episode"]);
    assert_ne!(pair["per_episode"], eval(&[&b])["per_episode"]);
    // members that cannot share an action are refused, naming both
    let residual = smoke_with(tmp.path(), "residual.toml", "[extensions]\naction_space = \"residual\"\n");
    let c = run("c", "0", &residual);
    let err = failure(&["eval", "--checkpoint", &a, "--checkpoint", &c, "--task", "incline"]);
    assert!(err.contains("cannot act as one ensemble") && err.contains("/c/") && err.contains("Residual"), "{err}");
}

#[test]
fn a_residual_dt_is_evaluated_in_its_own_action_space() {
    let tmp = tempfile::tempdir().unwrap();
    let smoke = std::fs::read_to_string(SMOKE).unwrap();
    let cfg = tmp.path().join("residual.toml");
    let text = format!(
        "{}\n[extensions]\naction_space = \"residual\"\n",
        smoke.replace("[dt]\n", "[dt]\ncondition_on_actions = false\n")
    );
    std::fs::write(&cfg, text).unwrap();
    let dir = tmp.path().join("run");
    let v = train(&["--task", "flat", "--config", cfg.to_str().unwrap(), "--out", dir.to_str().unwrap()]);
    let saved = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(saved.contains("action_space = \"residual\"") && saved.contains("condition_on_actions = false"), "{saved}");
    // `guro eval` of the final checkpoint replays the run's last evaluation only if it adds the
    // feedforward back (flat has a trot prior, so the full-space reading would differ)
    let eval = |ckpt: &str| {
        json_of_success(guro().args([
            "eval",
            "--checkpoint",
            ckpt,
            "--task",
            "flat",
            "--episodes",
            "1",
            "--seconds",
            "0.2",
            "--json",
        ]))
    };
    let e = eval(v["checkpoint"].as_str().unwrap());
    assert_eq!(e["mean_return"], v["final_eval"]["mean_return"], "eval {e} vs train {}", v["final_eval"]);
}

#[test]
fn a_budget_ends_the_run_with_an_evaluation_and_a_summary() {
    let tmp = tempfile::tempdir().unwrap();
    // smoke: 10 env steps an iteration, evaluations every 2; 25 steps end it after iteration 3
    let dir = tmp.path().join("budget");
    let v = train(&[
        "--task",
        "flat",
        "--config",
        SMOKE,
        "--iterations",
        "100",
        "--env-steps",
        "25",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!((v["iterations"].as_u64(), v["env_steps"].as_u64()), (Some(3), Some(30)), "{v}");
    assert!(v["final_eval"].is_object(), "the last iteration evaluates: {v}");
    assert!(dir.join("checkpoints/iter-000003").is_dir());
    let summary = read_json(&dir.join("summary.json"));
    assert_eq!(summary["env_steps"], 30);
    assert!(std::fs::read_to_string(dir.join("config.toml")).unwrap().contains("env_steps = 25"));
    // resuming with a larger budget continues the run, and the summary is rewritten at its end
    let v = train(&["--resume", dir.to_str().unwrap(), "--env-steps", "45"]);
    assert_eq!(v["iterations"].as_u64(), Some(5), "{v}");
    let summary = read_json(&dir.join("summary.json"));
    assert_eq!(summary["iterations"], 5);
    // a wall-time budget shorter than one iteration stops after the first
    let v = train(&[
        "--task",
        "flat",
        "--config",
        SMOKE,
        "--iterations",
        "100",
        "--wall-seconds",
        "0.000001",
        "--out",
        tmp.path().join("w").to_str().unwrap(),
    ]);
    assert_eq!(v["iterations"].as_u64(), Some(1), "{v}");
    assert!(v["final_eval"].is_object(), "{v}");
}

#[test]
fn same_seed_same_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    train(&["--task", "stairs", "--config", SMOKE, "--seed", "7", "--out", a.to_str().unwrap()]);
    train(&["--task", "stairs", "--config", SMOKE, "--seed", "7", "--out", b.to_str().unwrap()]);
    assert_eq!(rows_without_timing(&a), rows_without_timing(&b));
}

#[test]
fn config_errors_name_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = |text: &str| {
        let p = tmp.path().join("bad.toml");
        std::fs::write(&p, text).unwrap();
        let out = tmp.path().join("never");
        let e = failure(&["train", "--task", "flat", "--config", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(!out.exists(), "a run folder was created for a bad config");
        e
    };
    let e = bad("[optim.trust]\nmax_kll = 0.1");
    assert!(e.contains("optim.trust.max_kll") && e.contains("bad.toml"), "{e}");
    let e = bad("[optim.trust]\nmax_kl = nan");
    assert!(e.contains("optim.trust.max_kl"), "{e}");
    let e = bad("batch = \"many\"");
    assert!(e.contains("batch") && e.contains("bad.toml"), "{e}");
    let e = bad("[optim.dual]\nmax_alpha = 1.0");
    assert!(e.contains("optim.dual.max_alpha") && e.contains("(0, 1)"), "{e}");
    let e = bad("[optim.dual]\nbeta = 0.0");
    assert!(e.contains("optim.dual.beta") && e.contains("max_alpha"), "{e}");
    let e = bad("[mppi]\nsamples = 0");
    assert!(e.contains("mppi.samples"), "{e}");
    let e = bad("choose = \"first\"");
    assert!(e.contains("choose") && e.contains("best") && e.contains("last"), "{e}");
    let e = bad("iterations = [");
    assert!(e.contains("malformed TOML") && e.contains("bad.toml"), "{e}");
}

#[test]
fn an_entropy_bound_out_of_reach_holds_alpha_at_its_cap_instead_of_diverging() {
    // δ_H far above any entropy the policy has and a huge η_β: Eq. (dual) alone sends α = e^β
    // to infinity on the first update; the projection keeps it at α_max and the run trains on
    let tmp = tempfile::tempdir().unwrap();
    let config =
        smoke_with(tmp.path(), "far.toml", "[optim.dual]\ntarget_entropy = 100.0\nlr = 1000.0\nmax_alpha = 0.4\n");
    let out = tmp.path().join("run");
    train(&["--task", "flat", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let alphas = metrics_column(&out, "alpha");
    assert!(!alphas.is_empty());
    assert!(alphas.iter().all(|&a| (a - 0.4).abs() < 1e-9), "{alphas:?}");
}

#[test]
fn unwritable_out_fails_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let out = file.join("run");
    let e = failure(&["train", "--task", "flat", "--config", SMOKE, "--out", out.to_str().unwrap()]);
    assert!(e.contains(out.to_str().unwrap()), "{e}");
    let e = failure(&["train", "--task", "moon", "--out", tmp.path().join("m").to_str().unwrap()]);
    assert!(e.contains("moon") && e.contains("incline"), "{e}");
    assert!(!tmp.path().join("m").exists());
}

#[test]
fn eval_reports_the_dt_alone_and_names_a_corrupt_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let v = train(&["--task", "incline", "--config", SMOKE, "--out", dir.to_str().unwrap()]);
    let ckpt = v["checkpoint"].as_str().unwrap().to_string();
    let log = tmp.path().join("eval.mcap");
    let out = guro()
        .args(["eval", "--checkpoint", &ckpt, "--task", "incline", "--episodes", "2", "--seconds", "0.2", "--json"])
        .args(["--log", log.to_str().unwrap()])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let e = last_json(&out);
    for key in ["per_episode", "episodes", "mean_return", "mean_reward", "success_rate", "fell_rate", "mean_progress_m"]
    {
        assert!(e.get(key).is_some(), "missing {key} in {e}");
    }
    assert_eq!(e["per_episode"].as_array().unwrap().len(), 2);
    assert_eq!(e["episodes"], 2);
    assert_eq!(topics(&log).get("/episode"), Some(&2));
    // the same checkpoint and seed give the same episodes
    let again = guro()
        .args(["eval", "--checkpoint", &ckpt, "--task", "incline", "--episodes", "2", "--seconds", "0.2", "--json"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    assert_eq!(last_json(&again)["per_episode"], e["per_episode"]);
    // corrupt and missing checkpoints
    let junk = tmp.path().join("junk.ckpt");
    std::fs::write(&junk, b"GURO-DT 1\nnot really").unwrap();
    let err = failure(&["eval", "--checkpoint", junk.to_str().unwrap(), "--task", "incline"]);
    assert!(err.contains("junk.ckpt") && err.contains("not a valid"), "{err}");
    let err = failure(&["eval", "--checkpoint", ckpt.as_str(), "--task", "flat"]);
    assert!(err.contains("observations"), "{err}");
    // a resume of something that is not a run
    let err = failure(&["train", "--resume", tmp.path().to_str().unwrap()]);
    assert!(err.contains("config.toml"), "{err}");
}

#[test]
fn an_uneven_policy_is_read_with_the_scan_it_was_trained_on() {
    let tmp = tempfile::tempdir().unwrap();
    let trunk = tmp.path().join("trunk.toml");
    std::fs::write(&trunk, "scan_reference = \"trunk\"\n").unwrap();
    let trunk = trunk.to_str().unwrap();
    let (straight, resumed) = (tmp.path().join("straight"), tmp.path().join("resumed"));
    let run = |iterations: &str, out: &Path| {
        let out = out.to_str().unwrap();
        train(&[
            "--task",
            "uneven",
            "--config",
            SMOKE,
            "--task-config",
            trunk,
            "--iterations",
            iterations,
            "--out",
            out,
        ])
    };
    // (the smoke config evaluates every second iteration, and at a run's last)
    let v = run("4", &straight);
    run("2", &resumed);
    // a run begun before the scan's reference existed: its task.toml does not name it, and it
    // resumes with the scan it began with, not the preset's
    let task = std::fs::read_to_string(resumed.join("task.toml")).unwrap();
    assert!(task.contains("scan_reference = \"trunk\"\n"), "{task}");
    std::fs::write(resumed.join("task.toml"), task.replace("scan_reference = \"trunk\"\n", "")).unwrap();
    train(&["--resume", resumed.to_str().unwrap(), "--iterations", "4"]);
    assert_eq!(rows_without_timing(&straight), rows_without_timing(&resumed));
    // `uneven` measures its scan from the ground: the preset refuses the policy, naming both
    // encodings, and its own file reads it
    let ckpt = v["checkpoint"].as_str().unwrap();
    let eval = ["eval", "--checkpoint", ckpt, "--task", "uneven", "--episodes", "1", "--seconds", "0.2"];
    let err = failure(&eval);
    assert!(err.contains("the original encoding") && err.contains("'scan-from-ground'"), "{err}");
    assert!(err.contains("scan_reference"), "says how to read it: {err}");
    guro().args(eval).args(["--no-references", "--task-config", trunk]).assert().success();
    // --terrains 2: episode i plays on ground i mod 2 from the start state it has on one ground,
    // and the references play the same episodes
    let on = |terrain_config: &Path, episodes: &str, extra: &[&str]| {
        json_of_success(
            guro()
                .args([
                    "eval",
                    "--checkpoint",
                    ckpt,
                    "--task",
                    "uneven",
                    "--seconds",
                    "1",
                    "--json",
                    "--episodes",
                    episodes,
                ])
                .arg("--task-config")
                .arg(terrain_config)
                .args(extra),
        )
    };
    let ground1 = tmp.path().join("ground1.toml");
    std::fs::write(&ground1, "scan_reference = \"trunk\"\n[terrain]\nseed = 1\n").unwrap();
    let spread = on(Path::new(trunk), "2", &["--terrains", "2"]);
    let (zero, one) = (on(Path::new(trunk), "1", &[]), on(&ground1, "2", &[]));
    let first_of_one = on(&ground1, "1", &[]);
    assert_eq!(spread["terrains"], 2);
    assert_eq!(spread["per_episode"][0], zero["per_episode"][0]);
    assert_eq!(spread["per_episode"][1], one["per_episode"][1]);
    assert_ne!(spread["per_episode"][0], one["per_episode"][0], "the grounds differ");
    let refs = |v: &serde_json::Value, who: &str| v["references"][who]["mean_return"].as_f64().unwrap();
    for who in ["free", "teacher"] {
        // the second episode on ground 1 alone, from the means over one and two episodes there
        let second = 2.0 * refs(&one, who) - refs(&first_of_one, who);
        let expected = (refs(&zero, who) + second) / 2.0;
        assert!((refs(&spread, who) - expected).abs() < 1e-9, "{who}: {} vs {expected}", refs(&spread, who));
    }
    // a seed whose world seeds overflow a u64
    let err = failure(&[&eval[..], &["--seed", "18446744073709"]].concat());
    assert!(err.contains("--seed 18446744073709 is too large"), "{err}");
    // refused where it would mean nothing: a ground no seed draws (flat, or one a task config
    // fixes), or one MCAP log of two worlds
    let err = failure(&["eval", "--checkpoint", ckpt, "--task", "flat", "--terrains", "3"]);
    assert!(err.contains("--terrains 3") && err.contains("task 'flat' has the same ground"), "{err}");
    let err = failure(&[
        "eval",
        "--checkpoint",
        ckpt,
        "--task",
        "uneven",
        "--task-config",
        ground1.to_str().unwrap(),
        "--terrains",
        "2",
    ]);
    assert!(err.contains("--terrains 2") && err.contains("terrain.seed"), "{err}");
    let log = tmp.path().join("two.mcap");
    let err =
        failure(&[&eval[..], &["--task-config", trunk, "--terrains", "2", "--log", log.to_str().unwrap()]].concat());
    assert!(err.contains("--log") && !log.exists(), "{err}");
}

/// Starts `guro train ARGS OUT` and sends it `signal` once `OUT/metrics.csv` has `rows` rows.
fn train_until(args: &[&str], out: &Path, rows: usize, signal: &str) -> std::process::Child {
    let child = std::process::Command::new(assert_cmd::cargo::cargo_bin("guro"))
        .arg("train")
        .args(args)
        .arg(out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let csv = out.join("metrics.csv");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count()) < rows + 1 {
        assert!(t0.elapsed().as_secs() < 120, "no progress");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    // the shell's builtin `kill` (no procps needed)
    let status =
        std::process::Command::new("sh").args(["-c", &format!("kill -{signal} {}", child.id())]).status().unwrap();
    assert!(status.success());
    child
}

#[test]
fn ctrl_c_leaves_a_resumable_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let child = train_until(
        &["--task", "flat", "--config", SMOKE, "--iterations", "100000", "--json", "--out"],
        &dir,
        2,
        "INT", // as a terminal's Ctrl-C does
    );
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = last_json(&out.stdout);
    assert_eq!(v["interrupted"], true);
    let done = v["iterations"].as_u64().unwrap();
    assert!(done >= 2 && Path::new(v["checkpoint"].as_str().unwrap()).is_file(), "{v}");
    // the log was finished and agrees with metrics.csv
    assert_eq!(scalars_iterations(&dir.join("train.mcap")), (1..=done).collect::<Vec<_>>());
    let v = train(&["--resume", dir.to_str().unwrap(), "--iterations", &(done + 1).to_string()]);
    assert_eq!(v["iterations"].as_u64(), Some(done + 1));
}

/// Power cuts, OOM kills and pre-emption are hard kills: what the log held at the kill is
/// kept, and the resumed run's log holds every iteration once.
#[test]
fn a_run_killed_with_sigkill_keeps_its_log_and_resumes_into_one() {
    let tmp = tempfile::tempdir().unwrap();
    let (straight, killed) = (tmp.path().join("straight"), tmp.path().join("killed"));
    let args = ["--task", "flat", "--config", SMOKE, "--iterations", "12", "--seed", "3", "--out"];
    train(&[&args[..], &[straight.to_str().unwrap()]].concat());
    let child = train_until(&args, &killed, 4, "KILL");
    assert!(!child.wait_with_output().unwrap().status.success());
    let csv = killed.join("metrics.csv");
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() as u64 - 1;
    assert!(rows < 12, "the run ended before the kill");

    // the killed log reads, unfinished, up to at least the last iteration in metrics.csv
    let log = LogFile::read(&killed.join("train.mcap")).unwrap();
    assert!(log.damage.as_deref().is_some_and(|d| d.contains("incomplete")), "{:?}", log.damage);
    let logged = iterations_of(&log);
    assert!(logged.len() as u64 >= rows && logged == (1..=logged.len() as u64).collect::<Vec<_>>(), "{logged:?}");
    assert!(log.replay().unwrap() > 0, "the evaluation episodes before the kill replay");

    // a temporary file of a writer killed before its rename (pid 4194304 is above Linux's
    // pid_max, so never alive) is cleaned up by the resume
    let stale = killed.join(".metrics.csv.4194304.tmp");
    std::fs::write(&stale, "half a file").unwrap();
    let v = train(&["--resume", killed.to_str().unwrap()]);
    assert_eq!(v["iterations"], 12);
    assert!(!stale.exists());
    let log = LogFile::read(&killed.join("train.mcap")).unwrap();
    assert_eq!(log.damage, None);
    assert_eq!(iterations_of(&log), (1..=12).collect::<Vec<_>>(), "every iteration once");
    let straight_log = LogFile::read(&straight.join("train.mcap")).unwrap();
    let episodes = |l: &LogFile| l.topic("/episode").map(|m| m.json().unwrap()).collect::<Vec<_>>();
    assert_eq!(episodes(&log), episodes(&straight_log), "the same evaluation episodes, once each");
    assert_eq!(log.replay().unwrap(), straight_log.replay().unwrap());
    assert_eq!(rows_without_timing(&killed), rows_without_timing(&straight));
}

#[test]
fn a_run_folder_of_another_version_names_it_when_it_cannot_be_resumed() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("old");
    train(&["--task", "flat", "--config", SMOKE, "--iterations", "1", "--out", dir.to_str().unwrap()]);
    // as guro-rs 0.1.0 wrote it: a version tag and an option this version no longer has
    let run = std::fs::read_to_string(dir.join("run.json")).unwrap();
    let ours = format!("\"version\": \"{}\"", env!("CARGO_PKG_VERSION"));
    assert!(run.contains(&ours), "{run}");
    std::fs::write(dir.join("run.json"), run.replace(&ours, "\"version\": \"0.1.0\"")).unwrap();
    let cfg = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    std::fs::write(dir.join("config.toml"), cfg.replace("[optim]\n", "[optim]\nclip = 0.0\n")).unwrap();
    let err = failure(&["train", "--resume", dir.to_str().unwrap()]);
    assert!(err.contains("written by guro-rs 0.1.0") && err.contains("optim.clip"), "{err}");
    // a folder of another version that does load is not continued either: its counters
    // (e.g. env_steps, physics steps before 0.3.0) may mean something else
    std::fs::write(dir.join("config.toml"), cfg).unwrap();
    let err = failure(&["train", "--resume", dir.to_str().unwrap()]);
    assert!(err.contains("written by guro-rs 0.1.0") && err.contains("only its own runs"), "{err}");
}

#[test]
fn training_does_not_depend_on_the_thread_count() {
    // a DT big enough for burn's parallel kernels (the smoke DT is tiny)
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("cfg.toml");
    let smoke = std::fs::read_to_string(SMOKE).unwrap();
    let dt = "[dt]\ncontext = 10\nd_model = 64\nn_layer = 2\nn_head = 2\nd_ff = 128\n";
    let a = smoke.find("[dt]").unwrap();
    let b = smoke[a..].find("\n\n").map_or(smoke.len(), |i| a + i);
    std::fs::write(&cfg, format!("{}{dt}{}", &smoke[..a], &smoke[b..]).replace("batch = 8", "batch = 32")).unwrap();
    let run = |threads: &str| {
        let out = tmp.path().join(format!("t{threads}"));
        let o = guro()
            .env("RAYON_NUM_THREADS", threads)
            .args(["train", "--task", "flat", "--config", cfg.to_str().unwrap(), "--seed", "4"])
            .args(["--out", out.to_str().unwrap(), "--json"])
            .assert()
            .success()
            .get_output()
            .stdout
            .clone();
        (rows_without_timing(&out), last_json(&o)["final_eval"].clone())
    };
    assert_eq!(run("1"), run("2"));
}

#[test]
fn the_baselines_train_resume_exactly_and_their_checkpoints_evaluate() {
    let tmp = tempfile::tempdir().unwrap();
    for (algo, task) in [("sac", "flat"), ("trpo", "incline")] {
        let config = format!("{}/../../configs/smoke-{algo}.toml", env!("CARGO_MANIFEST_DIR"));
        let straight = tmp.path().join(format!("{algo}-straight"));
        let s = train(&[
            "--algo",
            algo,
            "--task",
            task,
            "--config",
            &config,
            "--out",
            straight.to_str().unwrap(),
            "--seed",
            "2",
        ]);
        assert_eq!(
            (s["algo"].as_str(), s["iterations"].as_u64(), s["planner_steps"].as_u64()),
            (Some(algo), Some(3), Some(0))
        );
        // every control step of the training worlds, and more physics steps than that
        let header = std::fs::read_to_string(straight.join("metrics.csv")).unwrap();
        assert!(header.starts_with("iteration,env_steps,sim_steps_total,"), "{header}");
        assert!(header.lines().next().unwrap().contains(",losses/"), "namespaced loss columns: {header}");
        assert!(s["sim_steps_total"].as_u64() > s["env_steps"].as_u64());
        for f in ["config.toml", "run.json", "train.mcap", "loss.png", "eval_return.png", "checkpoints/best.ckpt"] {
            assert!(straight.join(f).is_file(), "{algo}: no {f}");
        }
        assert!(std::fs::read_to_string(straight.join("run.json")).unwrap().contains(&format!("\"algo\": \"{algo}\"")));

        // two iterations, then --resume to three: the same rows as the straight run
        let resumed = tmp.path().join(format!("{algo}-resumed"));
        train(&[
            "--algo",
            algo,
            "--task",
            task,
            "--config",
            &config,
            "--out",
            resumed.to_str().unwrap(),
            "--seed",
            "2",
            "--iterations",
            "2",
        ]);
        let r = train(&["--resume", resumed.to_str().unwrap(), "--iterations", "3"]);
        assert_eq!(r["algo"].as_str(), Some(algo));
        assert_eq!(rows_without_timing(&straight), rows_without_timing(&resumed), "{algo}");
        assert_eq!(scalars_iterations(&resumed.join("train.mcap")), vec![1, 2, 3]);

        // guro eval reads the policy file of either algorithm
        let ckpt = s["checkpoint"].as_str().unwrap();
        let out = guro()
            .args(["eval", "--checkpoint", ckpt, "--task", task, "--seconds", "0.4", "--episodes", "2", "--json"])
            .assert()
            .success();
        let e = last_json(&out.get_output().stdout);
        assert_eq!((e["policy"].as_str(), e["episodes"].as_u64()), (Some(algo), Some(2)));
        assert!(e["target_return"].is_null());
    }
    // GuRO's --optimizer does not apply to a baseline
    let err = failure(&["train", "--algo", "sac", "--task", "flat", "--optimizer", "adam"]);
    assert!(err.contains("--optimizer") && err.contains("sac"), "{err}");
    // a bad baseline value names its key and the learner
    let bad = tmp.path().join("bad.toml");
    std::fs::write(&bad, "[run]\nworlds = 0\n").unwrap();
    let err = failure(&[
        "train",
        "--algo",
        "trpo",
        "--task",
        "flat",
        "--config",
        bad.to_str().unwrap(),
        "--out",
        tmp.path().join("x").to_str().unwrap(),
    ]);
    assert!(err.contains("run.worlds") && err.contains("trpo"), "{err}");
    assert!(!tmp.path().join("x").exists(), "no run folder for a bad configuration");
}

#[test]
fn eval_reads_the_policy_against_its_references_on_exactly_its_episodes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let v = train(&["--task", "flat", "--config", SMOKE, "--out", dir.to_str().unwrap()]);
    let ckpt = v["checkpoint"].as_str().unwrap();
    let args = ["eval", "--checkpoint", ckpt, "--task", "flat", "--episodes", "2", "--seconds", "0.2", "--seed", "3"];
    let e = json_of_success(guro().args(args).arg("--json"));
    let r = &e["references"];
    assert_eq!((r["free"]["episodes"].as_u64(), r["teacher"]["episodes"].as_u64()), (Some(2), Some(2)));
    // the same world seeds as the DT's episodes: the standing pose (the full action space's
    // zero output) and MPPI's defaults, run by `guro sim` and `guro mpc` on those seeds
    let mean_of = |command: &str, extra: &[&str]| {
        let (mut ret, mut len) = (0.0, 0.0);
        for i in 0..2u64 {
            let seed = ((1u64 << 40) + 3 * 1_000_000 + i).to_string();
            let out = guro()
                .args([command, "--task", "flat", "--seconds", "0.2", "--seed", &seed, "--json"])
                .args(extra)
                .assert()
                .success();
            let m = last_json(&out.get_output().stdout);
            ret += m["return"].as_f64().unwrap();
            len += m["length"].as_f64().unwrap();
        }
        ret / len
    };
    let (free, teacher) = (mean_of("sim", &["--policy", "stand"]), mean_of("mpc", &[]));
    assert_eq!(r["free"]["mean_reward"].as_f64().unwrap(), free);
    assert_eq!(r["teacher"]["mean_reward"].as_f64().unwrap(), teacher);
    let expected = (e["mean_reward"].as_f64().unwrap() - free) / (teacher - free);
    assert!((r["learning_fraction"].as_f64().unwrap() - expected).abs() < 1e-12);
    // and they can be skipped
    let e = last_json(
        &guro().args(args).args(["--no-references", "--json"]).assert().success().get_output().stdout.clone(),
    );
    assert!(e["references"].is_null());
}

#[test]
fn online_dt_pretrains_on_a_recorded_dataset_resumes_exactly_and_evaluates() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("tiny.safetensors");
    let out = guro()
        .args(["dataset", "--task", "flat", "--episodes", "3", "--seconds", "0.4", "--samples", "8", "--horizon", "5"])
        .args(["--out", data.to_str().unwrap(), "--json"])
        .assert()
        .success();
    let d = last_json(&out.get_output().stdout);
    assert_eq!((d["episodes"].as_u64(), d["env_steps"].as_u64()), (Some(3), Some(60)));
    let config = format!("{}/../../configs/smoke-odt.toml", env!("CARGO_MANIFEST_DIR"));
    let args = |dir: &Path| {
        ["--algo", "odt", "--task", "flat", "--config", &config, "--dataset", data.to_str().unwrap(), "--seed", "3"]
            .iter()
            .map(|s| s.to_string())
            .chain(["--out".to_string(), dir.display().to_string()])
            .collect::<Vec<String>>()
    };
    let straight = tmp.path().join("straight");
    let s = train(&args(&straight).iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!((s["algo"].as_str(), s["iterations"].as_u64()), (Some("odt"), Some(5)));
    // the dataset's 60 teacher steps count, then two online rollouts of 10 steps
    assert_eq!(s["env_steps"].as_u64(), Some(80));
    assert!(s["planner_steps"].as_u64() > Some(0), "the dataset's planning is counted: {s}");
    // resumed inside pretraining (the dataset is read again) and inside the online phase, after
    // iterations that evaluate anyway
    for at in ["2", "4"] {
        let resumed = tmp.path().join(format!("resumed-{at}"));
        let mut a = args(&resumed);
        a.extend(["--iterations".to_string(), at.to_string()]);
        train(&a.iter().map(String::as_str).collect::<Vec<_>>());
        train(&["--resume", resumed.to_str().unwrap(), "--iterations", "5"]);
        assert_eq!(rows_without_timing(&straight), rows_without_timing(&resumed), "resumed after {at}");
    }
    // a budget the dataset already spends ends the run after its pretraining, not before
    let pre = tmp.path().join("pretrain-only");
    let mut a = args(&pre);
    a.extend(["--env-steps".to_string(), "60".to_string()]);
    let p = train(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!((p["iterations"].as_u64(), p["env_steps"].as_u64()), (Some(3), Some(60)));

    let ckpt = s["checkpoint"].as_str().unwrap();
    let out = guro()
        .args(["eval", "--checkpoint", ckpt, "--task", "flat", "--seconds", "0.2", "--episodes", "1"])
        .args(["--no-references", "--json"])
        .assert()
        .success();
    let e = last_json(&out.get_output().stdout);
    assert_eq!(e["policy"].as_str(), Some("odt"));
    assert!(e["target_return"].as_f64().is_some_and(|t| t < 0.0), "the dataset's best return: {e}");

    // bad input: no dataset, another task's dataset, a dataset for another learner
    let no = tmp.path().join("none");
    let err =
        failure(&["train", "--algo", "odt", "--task", "flat", "--config", &config, "--out", no.to_str().unwrap()]);
    assert!(err.contains("--dataset") && err.contains("guro dataset"), "{err}");
    let other = tmp.path().join("other");
    let err = failure(&[
        "train",
        "--algo",
        "odt",
        "--task",
        "stairs",
        "--config",
        &config,
        "--dataset",
        data.to_str().unwrap(),
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(err.contains("recorded on task 'flat'") && err.contains("'stairs'"), "{err}");
    let err = failure(&["train", "--algo", "sac", "--task", "flat", "--dataset", data.to_str().unwrap()]);
    assert!(err.contains("--dataset") && err.contains("sac"), "{err}");
}
