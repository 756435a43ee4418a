//! Helpers shared by the `guro` command's integration tests.
#![allow(dead_code)] // each test file uses its own subset

use std::path::Path;

use assert_cmd::Command;

/// The `guro` binary of this build.
pub fn guro() -> Command {
    Command::cargo_bin("guro").unwrap()
}

/// The JSON object on the last line of `out`.
pub fn last_json(out: &[u8]) -> serde_json::Value {
    let text = String::from_utf8_lossy(out);
    let line = text.lines().last().expect("no output");
    serde_json::from_str(line).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {line}"))
}

/// Runs `cmd`, expects success, returns the JSON object on the last line of its stdout.
pub fn json_of_success(cmd: &mut Command) -> serde_json::Value {
    last_json(&cmd.assert().success().get_output().stdout)
}

/// Runs `cmd`, expects failure, returns stderr.
pub fn stderr_of_failure(cmd: &mut Command) -> String {
    String::from_utf8_lossy(&cmd.assert().failure().get_output().stderr).to_string()
}

/// The JSON file at `path`.
pub fn read_json(path: &Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

/// The named columns of `dir/metrics.csv`, row by row (the header left out).
pub fn metrics_columns(dir: &Path, names: &[&str]) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let at: Vec<usize> = names
        .iter()
        .map(|n| header.iter().position(|h| h == n).unwrap_or_else(|| panic!("no column {n} in {header:?}")))
        .collect();
    let rows = text.lines().skip(1).map(|l| l.split(',').collect::<Vec<_>>());
    rows.map(|f| at.iter().map(|&i| f[i].to_string()).collect()).collect()
}

/// One numeric column of `dir/metrics.csv`.
pub fn metrics_column(dir: &Path, name: &str) -> Vec<f64> {
    metrics_columns(dir, &[name]).into_iter().map(|r| r[0].parse().unwrap()).collect()
}

/// metrics.csv rows without the timing columns (wall_s, sim_s, plan_s, learn_s, eval_s).
pub fn rows_without_timing(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let timing = ["sim_s", "plan_s", "learn_s", "eval_s", "wall_s"];
    text.lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            f.iter().zip(&header).filter(|(_, h)| !timing.contains(h)).map(|(v, _)| *v).collect::<Vec<_>>().join(",")
        })
        .collect()
}
