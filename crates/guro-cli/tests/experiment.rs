//! `guro experiment` and `guro stats` end to end on the smoke configurations: a spec's runs
//! land in ordinary run folders, a killed run resumes exactly and finished runs are not
//! redone, a changed spec is refused, and `guro stats` reads the folders.

use std::path::{Path, PathBuf};

mod common;

use common::{guro, last_json, read_json, rows_without_timing, stderr_of_failure};

const CONFIGS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs");

/// A spec of two methods × two seeds on `flat`, with `budget` env steps, its runs in `out`.
fn spec(dir: &Path, name: &str, out: &str, budget: u64, extra: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(
        &p,
        format!(
            r#"out = "{out}"
tasks = ["flat"]
seeds = [0, 1]
[budget]
env_steps = {budget}
[[method]]
name = "ours"
algo = "guro"
optimizer = "adam"
config = "{CONFIGS}/smoke.toml"
[method.set]
checkpoint_every = 1
{extra}
[[method]]
name = "trpo"
algo = "trpo"
config = "{CONFIGS}/smoke-trpo.toml"
"#
        ),
    )
    .unwrap();
    p
}

#[test]
fn plan_prints_one_command_per_run() {
    let tmp = tempfile::tempdir().unwrap();
    let s = spec(tmp.path(), "e.toml", "runs", 40, "");
    let out = guro().args(["experiment", "plan"]).arg(&s).assert().success().get_output().stdout.clone();
    let lines: Vec<String> = String::from_utf8_lossy(&out).lines().map(str::to_string).collect();
    assert_eq!(lines.len(), 4, "{lines:?}");
    assert!(lines[0].starts_with("guro experiment run ") && lines[0].ends_with("--only flat/ours/seed-0"), "{lines:?}");
    assert!(lines[3].ends_with("--only flat/trpo/seed-1"), "{lines:?}");
    // the paper's design, the small one and the uneven ensemble are valid specs
    for f in ["paper.toml", "small.toml", "uneven-ensemble.toml"] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments").join(f);
        let v =
            last_json(&guro().args(["experiment", "plan", "--json"]).arg(&p).assert().success().get_output().stdout);
        assert!(!v["runs"].as_array().unwrap().is_empty());
    }
}

#[test]
fn a_killed_run_resumes_exactly_and_finished_runs_are_not_redone() {
    let tmp = tempfile::tempdir().unwrap();
    let s = spec(tmp.path(), "e.toml", "runs", 400, "");
    let out = tmp.path().join("runs/flat");

    // one run to its end
    guro().args(["experiment", "run"]).arg(&s).args(["--only", "flat/trpo/seed-0"]).assert().success();
    let done = out.join("trpo/seed-0");
    let summary = std::fs::read(done.join("summary.json")).unwrap();
    let modified = std::fs::metadata(done.join("summary.json")).unwrap().modified().unwrap();

    // another killed (SIGKILL) once it has a checkpoint: no summary, resumable
    let killed = out.join("ours/seed-0");
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("guro"))
        .args(["experiment", "run"])
        .arg(&s)
        .args(["--only", "flat/ours/seed-0", "--json"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !killed.join("checkpoints/LATEST").is_file() {
        assert!(t0.elapsed().as_secs() < 300, "no checkpoint");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!killed.join("summary.json").exists(), "the run finished before it could be killed; raise its budget");

    // the same command for all: one skipped, one resumed, two started (two at a time)
    let v = last_json(
        &guro()
            .args(["experiment", "run"])
            .arg(&s)
            .args(["--jobs", "2", "--json"])
            .assert()
            .success()
            .get_output()
            .stdout,
    );
    let states: Vec<(String, String)> = v["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["id"].as_str().unwrap().to_string(), r["state"].as_str().unwrap().to_string()))
        .collect();
    assert!(states.contains(&("flat/trpo/seed-0".into(), "skipped".into())), "{states:?}");
    assert_eq!(states.iter().filter(|s| s.1 == "finished").count(), 3, "{states:?}");
    for run in ["ours/seed-0", "ours/seed-1", "trpo/seed-0", "trpo/seed-1"] {
        let d = out.join(run);
        assert!(d.join("summary.json").is_file() && d.join("experiment.json").is_file(), "{run}");
        let s = read_json(&d.join("summary.json"));
        assert!(s["env_steps"].as_u64().unwrap() >= 400, "{run}: {s}");
    }
    assert_eq!(std::fs::read(done.join("summary.json")).unwrap(), summary, "a finished run was redone");
    assert_eq!(std::fs::metadata(done.join("summary.json")).unwrap().modified().unwrap(), modified);
    assert!(
        std::fs::read_to_string(out.join("ours/seed-1/console.log")).unwrap().contains("flat/ours/seed-1: finished")
    );

    // the killed and resumed run equals a straight one
    let straight = spec(tmp.path(), "straight.toml", "straight", 400, "");
    guro().args(["experiment", "run"]).arg(&straight).args(["--only", "flat/ours/seed-0"]).assert().success();
    assert_eq!(rows_without_timing(&killed), rows_without_timing(&tmp.path().join("straight/flat/ours/seed-0")));

    // a second pass does nothing
    let v = last_json(&guro().args(["experiment", "run"]).arg(&s).arg("--json").assert().success().get_output().stdout);
    assert!(v["runs"].as_array().unwrap().iter().all(|r| r["state"] == "skipped"), "{v}");

    // a changed spec is refused, naming the key
    let changed = spec(tmp.path(), "e.toml", "runs", 400, "batch = 4");
    let err = stderr_of_failure(guro().args(["experiment", "run"]).arg(&changed));
    assert!(err.contains("another configuration") && err.contains("batch"), "{err}");

    // guro stats reads the folders: both methods, both seeds, tests of ours against trpo
    let report = tmp.path().join("report");
    let v = last_json(
        &guro()
            .arg("stats")
            .arg(tmp.path().join("runs"))
            .arg("--out")
            .arg(&report)
            .arg("--json")
            .assert()
            .success()
            .get_output()
            .stdout,
    );
    assert_eq!(v["baseline"], "ours");
    assert_eq!(v["methods"], serde_json::json!(["ours", "trpo"]));
    let cells = v["cells"].as_array().unwrap();
    assert!(cells.iter().all(|c| c["summary"]["n"] == 2), "{v}");
    assert_eq!(v["tests"][0]["other"], "trpo");
    // the teacher and free references come from GuRO's runs
    assert_eq!(v["references"].as_array().unwrap().len(), 2, "{v}");
    for f in ["table.md", "table.csv", "tests.csv", "stats.json", "flat-eval_mean_reward.png", "flat-training-loss.png"]
    {
        assert!(report.join(f).is_file(), "{f}");
    }
    // its CSV reads back as published summaries, giving the same tests (no bootstrap)
    let again = last_json(
        &guro()
            .arg("stats")
            .arg("--summary")
            .arg(report.join("table.csv"))
            .args(["--baseline", "ours", "--json"])
            .assert()
            .success()
            .get_output()
            .stdout,
    );
    let t = |v: &serde_json::Value| v["tests"][0]["welch"]["t"].as_f64();
    assert_eq!(t(&again), t(&v));
}

#[test]
fn bad_specs_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.toml");
    for (text, expect) in [
        ("out = 'x'\ntasks = ['flat']\nseeds = [0]\n[[method]]\nname = 'a'\nalgo = 'guro'\nconfg = 'x'", "confg"),
        ("out = 'x'\ntasks = ['moon']\nseeds = [0]\n[[method]]\nname = 'a'\nalgo = 'guro'", "moon"),
        ("out = 'x'\ntasks = ['flat']\nseeds = [0]\n[[method]]\nname = 'a/b'\nalgo = 'sac'", "a/b"),
        (
            "out = 'x'\ntasks = ['flat']\nseeds = [0]\n[[method]]\nname = 'a'\nalgo = 'sac'\noptimizer = 'adam'",
            "--optimizer",
        ),
        (
            "out = 'x'\ntasks = ['flat']\nseeds = [0]\n[[method]]\nname = 'a'\nalgo = 'sac'\n[method.set]\nrun.wrld = 2",
            "run.wrld",
        ),
        (
            "out = 'x'\ntasks = ['flat']\nseeds = [0]\n[[method]]\nname = 'a'\nalgo = 'sac'\n[[method]]\nname = 'b'\nalgo = 'trpo'\n[method.set]\nrun.eval_episodes = 3",
            "evaluated differently",
        ),
    ] {
        std::fs::write(&bad, text).unwrap();
        let err = stderr_of_failure(guro().args(["experiment", "run"]).arg(&bad));
        assert!(err.contains(expect) && err.contains("bad.toml") && !err.contains("panicked"), "{expect}: {err}");
    }
    let err = stderr_of_failure(guro().args(["experiment", "run"]).arg(tmp.path().join("none.toml")));
    assert!(err.contains("none.toml"), "{err}");
    let s = spec(tmp.path(), "e.toml", "runs", 40, "");
    let err = stderr_of_failure(guro().args(["experiment", "run"]).arg(&s).args(["--only", "flat/x/seed-0"]));
    assert!(err.contains("no run 'flat/x/seed-0'"), "{err}");
}
