//! `guro inspect`: what an MCAP log holds, whether it is complete, and whether it replays.

use std::collections::BTreeMap;

use anyhow::Result;
use guro_log::LogFile;
use serde::Serialize;

use crate::cli::InspectArgs;
use crate::report;

/// The report of `guro inspect`.
#[derive(Debug, Serialize)]
pub struct Inspection {
    /// The log's path.
    pub path: String,
    /// Whether the file is complete (finished by its writer).
    pub complete: bool,
    /// Why reading stopped early, for an incomplete file.
    pub damage: Option<String>,
    /// The `guro.run` metadata (command, task, seed, versions, ...).
    pub run: BTreeMap<String, String>,
    /// Messages per topic.
    pub topics: BTreeMap<String, usize>,
    /// Attachment sizes in bytes, by name.
    pub attachments: BTreeMap<String, usize>,
    /// Control steps replayed bit for bit (with `--replay`).
    pub replayed_steps: Option<usize>,
}

/// Runs `guro inspect`.
///
/// # Errors
/// An unreadable file or one that is not MCAP; with `--replay`, a step that does not replay.
pub fn run(args: &InspectArgs) -> Result<()> {
    crate::progress::init_logging();
    let log = LogFile::read(&args.log)?;
    if let Some(d) = &log.damage {
        tracing::warn!("{}: {d}", args.log.display());
    }
    let mut run = log.metadata.get("guro.run").cloned().unwrap_or_default();
    run.remove("config"); // long; `guro.run` in the file has it
    let replayed_steps = if args.replay { Some(log.replay()?) } else { None };
    let out = Inspection {
        path: args.log.display().to_string(),
        complete: log.damage.is_none(),
        damage: log.damage.clone(),
        run,
        topics: log.topic_counts(),
        attachments: log.attachments.iter().map(|(k, v)| (k.clone(), v.len())).collect(),
        replayed_steps,
    };
    let field = |k: &str| out.run.get(k).map_or("?", String::as_str);
    let mut human = format!(
        "{}: {}\n{} on task {}, seed {} (guro-rs {}, MuJoCo {})\n",
        out.path,
        if out.complete { "complete" } else { "incomplete (read up to its last complete chunk)" },
        field("command"),
        field("task"),
        field("seed"),
        field("guro_version"),
        field("mujoco_version"),
    );
    for (t, n) in &out.topics {
        human.push_str(&format!("  {t:<16} {n} messages\n"));
    }
    let names: Vec<String> = out.attachments.iter().map(|(k, v)| format!("{k} ({v} B)")).collect();
    human.push_str(&format!("attachments: {}", names.join(", ")));
    if let Some(n) = out.replayed_steps {
        human.push_str(&format!("\nreplay: {n} control steps replay bit for bit"));
    }
    report::emit(&human, &out, args.json)
}
