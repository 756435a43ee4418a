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
//! The physics-only figures (`guro mpc`, `guro sim`) are compared exactly: MuJoCo's results are
//! the same on every x86-64 machine. The training figures are compared to a relative
//! [`TRAINING_TOLERANCE`]: burn's SIMD kernels are picked at run time from the CPU's
//! instruction sets (AVX2, AVX-512), and machines that pick different ones differ in the last
//! bits (2.5e-7 relative in the smoke run's final evaluation between two of the project's
//! machines). Booleans, counts and strings are compared exactly everywhere.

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

/// Relative tolerance of the figures that go through the Decision Transformer.
const TRAINING_TOLERANCE: f64 = 1e-5;

/// Whether `a` and `b` are the same JSON up to a relative `tol` on non-integer numbers.
fn close(a: &Value, b: &Value, tol: f64) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) if x.is_f64() || y.is_f64() => {
            let (x, y) = (x.as_f64().unwrap_or(f64::NAN), y.as_f64().unwrap_or(f64::NAN));
            x == y || (x - y).abs() <= tol * x.abs().max(y.abs())
        }
        (Value::Array(x), Value::Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(x, y)| close(x, y, tol)),
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w, tol)))
        }
        _ => a == b,
    }
}

/// Compares `actual` with `tests/golden/NAME.json` exactly (or writes it under `GURO_BLESS=1`).
fn check(name: &str, actual: Value) {
    check_within(name, actual, 0.0);
}

/// Compares `actual` with `tests/golden/NAME.json` up to a relative `tol` on non-integer
/// numbers (or writes it under `GURO_BLESS=1`).
fn check_within(name: &str, mut actual: Value, tol: f64) {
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
        close(&expected, &actual, tol),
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
    check_within("train-smoke-summary", summary, TRAINING_TOLERANCE);
    check_within("train-smoke-metrics", csv_rows(&out.join("metrics.csv")), TRAINING_TOLERANCE);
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
    check_within("train-smoke-eval", eval, TRAINING_TOLERANCE);
}
