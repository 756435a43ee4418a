//! A `guro sim` MCAP log is self-contained: it reads back with the `mcap` crate, carries the
//! compiled model, and replaying `/sim/state` through MuJoCo reproduces every state exactly.

use std::collections::{BTreeMap, BTreeSet};

use guro_cli::commands::sim::simulate;
use guro_cli::policy::PolicyKind;
use guro_log::{RunLog, RunMeta};
use guro_sim::Task;
use guro_sim::mujoco_rs::prelude::*;
use guro_train::build_task;
use serde_json::Value;

struct Log {
    topics: BTreeSet<String>,
    states: Vec<Value>,
    episodes: Vec<Value>,
    attachments: BTreeMap<String, Vec<u8>>,
    run: BTreeMap<String, String>,
}

fn read(path: &std::path::Path) -> Log {
    let bytes = std::fs::read(path).unwrap();
    let mut topics = BTreeSet::new();
    let (mut states, mut episodes) = (Vec::new(), Vec::new());
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        topics.insert(m.channel.topic.clone());
        assert_eq!(m.channel.message_encoding, "json");
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/sim/state" => states.push(v),
            "/episode" => episodes.push(v),
            _ => {}
        }
    }
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary section");
    let attachments = summary
        .attachment_indexes
        .iter()
        .map(|i| {
            let a = mcap::read::attachment(&bytes, i).unwrap();
            (a.name.clone(), a.data.to_vec())
        })
        .collect();
    let run = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&bytes, i).unwrap())
        .find(|m| m.name == "guro.run")
        .expect("guro.run metadata")
        .metadata;
    Log { topics, states, episodes, attachments, run }
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn replay(task_name: &str, policy: PolicyKind, seconds: f64) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let task = std::sync::Arc::new(build_task(task_name, 4, seconds, None, None).unwrap());
    let meta = RunMeta { command: "sim".into(), task: task_name.into(), seed: 4, config: serde_json::json!({}) };
    let mut log = RunLog::create(&path, task.as_ref(), &meta).unwrap();
    let metrics = simulate(&task, 4, policy, Some(&mut log)).unwrap();
    log.finish().unwrap();
    assert!(
        !std::fs::read_dir(dir.path()).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".tmp"))
    );

    let log = read(&path);
    for t in ["/sim/state", "/tf", "/scene", "/episode", "/log"] {
        assert!(log.topics.contains(t), "missing {t}: {:?}", log.topics);
    }
    for a in ["model.mjb", "scene.xml", "robot.xml"] {
        assert!(log.attachments.contains_key(a), "missing attachment {a}");
    }
    assert_eq!(log.run["task"], task_name);
    assert_eq!(log.run["mujoco_version"], "3.17.0");
    let substeps: usize = log.run["substeps"].parse().unwrap();
    assert_eq!(substeps, task.substeps());
    assert_eq!(log.episodes.len(), 1);
    assert_eq!(log.episodes[0]["length"], metrics.length);
    assert_eq!(log.states.len(), metrics.length + 1);

    // Replay with nothing but the log: model from model.mjb, states from /sim/state.
    let model = MjModel::from_buffer(&log.attachments["model.mjb"]).unwrap();
    let mut data = model.make_data();
    let spec = MjtState::mjSTATE_INTEGRATION as u32;
    for pair in log.states.windows(2) {
        let (m0, m1) = (&pair[0], &pair[1]);
        data.set_state(&floats(&m0["state"]), spec).unwrap();
        data.ctrl_mut().copy_from_slice(&floats(&m0["ctrl"]));
        for _ in 0..substeps {
            data.step();
        }
        let (q, v) = (floats(&m1["qpos"]), floats(&m1["qvel"]));
        let bits = |x: &[f64]| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(data.qpos()), bits(&q), "qpos differs at step {}", m0["step"]);
        assert_eq!(bits(data.qvel()), bits(&v), "qvel differs at step {}", m0["step"]);
    }
}

#[test]
fn flat_random_policy_log_replays_bit_for_bit() {
    replay("flat", PolicyKind::Random, 2.0);
}

#[test]
fn uneven_stand_log_replays_bit_for_bit() {
    replay("uneven", PolicyKind::Stand, 1.0);
}

/// The crawl reads the state (and runs `mj_forward` on it) before every action; the log must
/// still replay exactly.
#[test]
fn incline_force_crawl_log_replays_bit_for_bit() {
    replay("incline", PolicyKind::ForceCrawl, 1.0);
}
