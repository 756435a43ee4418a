//! `guro tasks`: the built-in tasks.

use anyhow::Result;
use guro_sim::{LocomotionConfig, TASK_NAMES};
use serde_json::json;

use crate::cli::TasksArgs;
use crate::report;

/// Lists the tasks.
///
/// # Errors
/// Only on output errors.
pub fn run(args: &TasksArgs) -> Result<()> {
    let mut lines = Vec::new();
    let mut items = Vec::new();
    for name in TASK_NAMES {
        let c = LocomotionConfig::preset(name, 0)?;
        lines.push(format!("{name:<8} {}", c.description));
        items.push(json!({
            "name": name, "description": c.description, "command_vx": c.command.vx,
            "success_distance_m": c.success_distance, "episode_seconds": c.episode_seconds,
        }));
    }
    report::emit(&lines.join("\n"), &json!({ "tasks": items }), args.json)
}
