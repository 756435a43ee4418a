//! A `guro sim` MCAP log is self-contained: it reads back (with guro-log's reader and the
//! `mcap` crate's indexed one), carries the compiled model, and replaying `/sim/state` through
//! MuJoCo reproduces every state exactly.

use guro_cli::commands::sim::simulate;
use guro_cli::policy::PolicyKind;
use guro_log::{LogFile, RunLog, RunMeta};
use guro_sim::Task;
use guro_train::build_task;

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

    let log = LogFile::read(&path).unwrap();
    assert_eq!(log.damage, None, "a finished log is complete");
    let topics = log.topic_counts();
    for t in ["/sim/state", "/tf", "/scene", "/episode", "/log"] {
        assert!(topics.contains_key(t), "missing {t}: {topics:?}");
    }
    assert!(log.messages.iter().all(|m| m.json().is_ok()), "every message is JSON");
    for a in ["model.mjb", "scene.xml", "robot.xml"] {
        assert!(log.attachments.contains_key(a), "missing attachment {a}");
    }
    let run = &log.metadata["guro.run"];
    assert_eq!(run["task"], task_name);
    assert_eq!(run["mujoco_version"], "3.17.0");
    assert_eq!(run["substeps"].parse::<usize>().unwrap(), task.substeps());
    let episodes: Vec<_> = log.topic("/episode").map(|m| m.json().unwrap()).collect();
    assert_eq!(episodes.len(), 1);
    assert_eq!(episodes[0]["length"], metrics.length);
    assert_eq!(log.topic("/sim/state").count(), metrics.length + 1);
    // the indexed reader agrees: the summary section is there
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("summary section");
    assert_eq!(summary.attachment_indexes.len(), log.attachments.len());

    // Replay with nothing but the log: model from model.mjb, states from /sim/state.
    assert_eq!(log.replay().unwrap(), metrics.length);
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
