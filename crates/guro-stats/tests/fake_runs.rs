//! `guro stats` on an experiment of tiny run folders written here: the expected Table I,
//! references and tests, unfinished runs left out, and runs that differ in more than method
//! and seed refused.

use std::path::Path;

use guro_stats::{StatsOptions, StatsReport, find_runs};

/// A run folder with `finals` as its evaluations' mean reward per step (one row each).
#[allow(clippy::too_many_arguments)]
fn fake_run(
    root: &Path,
    task: &str,
    method: &str,
    algo: &str,
    seed: u64,
    finals: &[f64],
    friction: f64,
    finished: bool,
) {
    let dir = root.join(task).join(method).join(format!("seed-{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    let w = |f: &str, t: String| std::fs::write(dir.join(f), t).unwrap();
    w("run.json", format!(r#"{{"algo":"{algo}","task":"{task}","seed":{seed},"version":"0.3.0"}}"#));
    w("experiment.json", format!(r#"{{"experiment":"fake","method":"{method}"}}"#));
    let config = if algo == "guro" {
        "iterations = 10\nepisode_seconds = 10.0\neval_episodes = 5\noptimizer = \"adam\"\n[budget]\nenv_steps = 100\nwall_s = 0.0\n"
    } else {
        "[run]\niterations = 10\nepisode_seconds = 10.0\neval_episodes = 5\n[run.budget]\nenv_steps = 100\nwall_s = 0.0\n"
    };
    w("config.toml", config.into());
    w("task.toml", format!("name = \"{task}\"\n[terrain]\nfriction = {friction:?}\nseed = {seed}\n"));
    let mut csv = String::from(
        "iteration,env_steps,sim_steps_total,loss,eval_mean_reward,eval_free_mean_reward,eval_teacher_mean_reward\n",
    );
    for (i, v) in finals.iter().enumerate() {
        let refs = if algo == "guro" { format!("{},{}", -1.0 - seed as f64 * 0.1, -0.2) } else { ",".into() };
        csv += &format!("{},{},{},{},{v},{refs}\n", i + 1, (i + 1) * 50, (i + 1) * 5000, 1.0 / (i + 1) as f64);
    }
    w("metrics.csv", csv);
    if finished {
        w("summary.json", "{}".into());
    }
}

fn experiment(root: &Path) {
    for (seed, a, b) in [(0, -0.30, -1.20), (1, -0.28, -1.00), (2, -0.35, -1.40)] {
        fake_run(root, "flat", "ours-riemannian", "guro", seed, &[-0.9, a], 1.0, true);
        fake_run(root, "flat", "sac", "sac", seed, &[-1.5, b], 1.0, true);
    }
}

#[test]
fn a_fake_experiment_gives_the_expected_table_and_tests() {
    let tmp = tempfile::tempdir().unwrap();
    experiment(tmp.path());
    fake_run(tmp.path(), "flat", "trpo", "trpo", 0, &[-2.0], 1.0, false); // still running
    let runs = find_runs(&[tmp.path().to_path_buf()]).unwrap();
    assert_eq!(runs.len(), 7);
    let r = StatsReport::from_runs(&runs, &StatsOptions::default()).unwrap();
    assert_eq!(r.baseline, "ours-riemannian");
    assert_eq!(r.methods, ["ours-riemannian", "sac"]);
    let ours = r.cell("ours-riemannian", "flat").unwrap();
    assert!((ours.summary.mean - (-0.31)).abs() < 1e-12 && ours.summary.n == 3 && ours.best);
    // sample sd of [-0.30, -0.28, -0.35]
    let sd = ((0.01_f64.powi(2) + 0.03_f64.powi(2) + 0.04_f64.powi(2)) / 2.0).sqrt();
    assert!((ours.summary.sd - sd).abs() < 1e-12);
    let sac = r.cell("sac", "flat").unwrap();
    assert!((sac.summary.mean - (-1.2)).abs() < 1e-12 && !sac.best);
    assert_eq!(ours.env_steps, 100.0);
    // references: one value per seed, from GuRO's runs
    let teacher = r.cell("teacher (MPPI)", "flat").unwrap();
    assert!(teacher.reference && teacher.summary.n == 3 && (teacher.summary.mean + 0.2).abs() < 1e-12);
    let free = r.cell("free (zero output of the action space)", "flat").unwrap();
    assert!((free.summary.mean + 1.1).abs() < 1e-12);
    // the test of ours against sac, and its bootstrap interval is reproducible
    assert_eq!(r.tests.len(), 1);
    let t = &r.tests[0];
    assert!((t.mean_difference - 0.89).abs() < 1e-12);
    let w = t.welch.unwrap();
    assert!(w.t > 0.0 && w.p < 0.05, "{w:?}");
    let (lo, hi) = t.ci95.unwrap();
    assert!(lo > 0.0 && lo < 0.89 && hi > 0.89, "{lo} {hi}");
    let again = StatsReport::from_runs(&runs, &StatsOptions::default()).unwrap();
    assert_eq!(again.tests[0].ci95, t.ci95);
    // the unfinished run is left out, with a note; the Markdown shows it all
    assert!(r.notes.iter().any(|n| n.contains("flat/trpo/seed-0") && n.contains("not finished")));
    let md = r.markdown();
    assert!(md.contains("| ours-riemannian | **-0.310 ± 0.0361 (3)** |"), "{md}");
    assert!(md.contains("_teacher (MPPI)_"), "{md}");
    // figures
    let out = tmp.path().join("report");
    std::fs::create_dir_all(&out).unwrap();
    let files = guro_stats::figures::draw(&runs, "eval_mean_reward", &out).unwrap();
    assert_eq!(files.len(), 3, "{files:?}"); // reward vs env steps, vs sim steps, GuRO's loss
    assert!(files.iter().all(|f| f.is_file()));
}

#[test]
fn runs_that_differ_in_more_than_method_and_seed_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    experiment(tmp.path());
    fake_run(tmp.path(), "flat", "trpo", "trpo", 0, &[-2.0], 0.5, true);
    let runs = find_runs(&[tmp.path().to_path_buf()]).unwrap();
    let err = StatsReport::from_runs(&runs, &StatsOptions::default()).unwrap_err().to_string();
    assert!(err.contains("flat/trpo/seed-0") && err.contains("terrain.friction is 1.0 against 0.5"), "{err}");

    // another budget
    let tmp = tempfile::tempdir().unwrap();
    experiment(tmp.path());
    let cfg = tmp.path().join("flat/sac/seed-1/config.toml");
    std::fs::write(&cfg, std::fs::read_to_string(&cfg).unwrap().replace("env_steps = 100", "env_steps = 200")).unwrap();
    let runs = find_runs(&[tmp.path().to_path_buf()]).unwrap();
    let err = StatsReport::from_runs(&runs, &StatsOptions::default()).unwrap_err().to_string();
    assert!(err.contains("budget: 100 env steps") && err.contains("200"), "{err}");

    // an unknown metric and baseline are named
    let tmp = tempfile::tempdir().unwrap();
    experiment(tmp.path());
    let runs = find_runs(&[tmp.path().to_path_buf()]).unwrap();
    let err =
        StatsReport::from_runs(&runs, &StatsOptions { metric: "nope".into(), ..StatsOptions::default() }).unwrap_err();
    assert!(err.to_string().contains("'nope'"));
    let err = StatsReport::from_runs(&runs, &StatsOptions { baseline: Some("x".into()), ..StatsOptions::default() })
        .unwrap_err()
        .to_string();
    assert!(err.contains("'x'") && err.contains("ours-riemannian, sac"), "{err}");
    // a corrupt metrics.csv is named
    std::fs::write(tmp.path().join("flat/sac/seed-0/metrics.csv"), "iteration,env_steps\n1,2,3\n").unwrap();
    let err = find_runs(&[tmp.path().to_path_buf()]).unwrap_err().to_string();
    assert!(err.contains("metrics.csv") && err.contains("line 2"), "{err}");
}

#[test]
fn published_summaries_are_compared_and_bad_rows_named() {
    let tmp = tempfile::tempdir().unwrap();
    let csv = tmp.path().join("t.csv");
    std::fs::write(&csv, "task,method,mean,sd,n\nstairs,ours,10,2,5\nstairs,sac,6,3,5\n").unwrap();
    let r = StatsReport::from_summary_csv(&csv, &StatsOptions::default()).unwrap();
    assert_eq!(r.baseline, "ours");
    // t = 4 / sqrt(4/5 + 9/5) = 2.4807, df = 2.6² / (0.8²/4 + 1.8²/4) = 7.0
    let w = r.tests[0].welch.unwrap();
    assert!((w.t - 4.0 / 2.6_f64.sqrt()).abs() < 1e-12);
    assert!((w.df - 2.6 * 2.6 / (0.16 + 0.81)).abs() < 1e-12);
    assert!((r.tests[0].cohens_d - 4.0 / 6.5_f64.sqrt()).abs() < 1e-12);
    assert!(r.tests[0].ci95.is_none());
    std::fs::write(&csv, "method,task,mean,sd,n\nours,stairs,x,2,5\n").unwrap();
    let err = StatsReport::from_summary_csv(&csv, &StatsOptions::default()).unwrap_err().to_string();
    assert!(err.contains("line 2") && err.contains("'x'"), "{err}");
    std::fs::write(&csv, "method,task,mean,n\nours,stairs,1,5\n").unwrap();
    let err = StatsReport::from_summary_csv(&csv, &StatsOptions::default()).unwrap_err().to_string();
    assert!(err.contains("no column 'sd'"), "{err}");
}
