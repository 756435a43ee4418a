//! Behaviour pinned bit for bit: the JSON of `guro mpc` on every task, `guro sim` with every
//! policy, a smoke `guro train` (its `metrics.csv` and final evaluation) and the `guro eval` of
//! its checkpoint are compared with the files in `tests/golden/`, timing and paths excluded.
//!
//! A refactor must leave every figure unchanged. A change that is *meant* to change behaviour
//! (a new preset, a new default) re-records the files and says so in its commit:
//!
//! ```text
//! GURO_BLESS=1 cargo test -p guro-cli --test golden
//! ```
//!
//! The figures are exact floating-point results of MuJoCo and burn on this project's CI
//! machine; a machine whose CPU picks other SIMD kernels may differ in the last bits of the
//! training figures (the physics-only ones are portable across x86-64 machines).

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use serde_json::{Map, Value};

/// Keys that hold wall-clock timings, machine facts or paths, not behaviour.
const NOT_BEHAVIOUR: &[&str] = &[
    "wall_s",
    "plan_ms_median",
    "plan_ms_p95",
    "realtime_factor",
    "threads",
    "log",
    "run_dir",
    "checkpoint",
    "best_checkpoint",
    "timers",
];

/// `metrics.csv` columns that are timings.
const TIMING_COLUMNS: &[&str] = &["wall_s", "sim_s", "plan_s", "learn_s", "eval_s"];

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn guro(args: &[&str]) -> Value {
    let out = Command::cargo_bin("guro").unwrap().args(args).assert().success().get_output().stdout.clone();
    let text = String::from_utf8_lossy(&out);
    let line = text.lines().last().expect("no output");
    serde_json::from_str(line).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {line}"))
}

fn strip(v: &mut Value) {
    match v {
        Value::Object(m) => {
            for k in NOT_BEHAVIOUR {
                m.remove(*k);
            }
            m.values_mut().for_each(strip);
        }
        Value::Array(a) => a.iter_mut().for_each(strip),
        _ => {}
    }
}

/// `metrics.csv` as one object per row, timing columns dropped, numbers parsed (so the
/// comparison is of values, not of how they were printed).
fn csv_rows(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows = lines
        .map(|l| {
            let mut row = Map::new();
            for (h, v) in header.iter().zip(l.split(',')) {
                if TIMING_COLUMNS.contains(h) {
                    continue;
                }
                let value = if v.is_empty() {
                    Value::Null
                } else {
                    v.parse::<f64>().map_or_else(|_| Value::String(v.into()), Value::from)
                };
                row.insert((*h).to_string(), value);
            }
            Value::Object(row)
        })
        .collect();
    Value::Array(rows)
}

/// Compares `actual` with `tests/golden/NAME.json` (or writes it under `GURO_BLESS=1`).
fn check(name: &str, mut actual: Value) {
    strip(&mut actual);
    let path = golden_dir().join(format!("{name}.json"));
    if std::env::var_os("GURO_BLESS").is_some() {
        std::fs::create_dir_all(golden_dir()).unwrap();
        std::fs::write(&path, serde_json::to_string_pretty(&actual).unwrap() + "\n").unwrap();
        return;
    }
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {} ({e}); record it with GURO_BLESS=1", path.display()));
    let expected: Value = serde_json::from_str(&text).unwrap();
    assert!(
        expected == actual,
        "{name}: behaviour changed\nexpected {}\nactual   {}",
        serde_json::to_string(&expected).unwrap(),
        serde_json::to_string(&actual).unwrap()
    );
}

#[test]
fn mpc_on_every_task_is_unchanged() {
    for task in ["flat", "uneven", "stairs", "incline", "incline-steep"] {
        check(&format!("mpc-{task}"), guro(&["mpc", "--task", task, "--seed", "0", "--seconds", "3", "--json"]));
    }
}

#[test]
fn sim_with_every_policy_is_unchanged() {
    for policy in ["stand", "zero", "random", "force-crawl"] {
        let v =
            guro(&["sim", "--task", "incline-steep", "--policy", policy, "--seed", "2", "--seconds", "3", "--json"]);
        check(&format!("sim-incline-steep-{policy}"), v);
    }
    for task in ["flat", "uneven", "stairs"] {
        let v = guro(&["sim", "--task", task, "--policy", "random", "--seed", "2", "--seconds", "2", "--json"]);
        check(&format!("sim-{task}-random"), v);
    }
}

#[test]
fn smoke_training_and_its_evaluation_are_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/smoke.toml");
    let summary = guro(&[
        "train",
        "--task",
        "incline-steep",
        "--config",
        config.to_str().unwrap(),
        "--seed",
        "1",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    check("train-smoke-summary", summary);
    check("train-smoke-metrics", csv_rows(&out.join("metrics.csv")));
    let ckpt = out.join("checkpoints/best.ckpt");
    let eval = guro(&[
        "eval",
        "--checkpoint",
        ckpt.to_str().unwrap(),
        "--task",
        "incline-steep",
        "--episodes",
        "2",
        "--seconds",
        "1",
        "--seed",
        "4",
        "--json",
    ]);
    check("train-smoke-eval", eval);
}
