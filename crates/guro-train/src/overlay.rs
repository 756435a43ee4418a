//! Configuration files: a TOML file overrides any field of a default configuration (a task,
//! the planner, a training run).
//!
//! The defaults are serialised to a TOML table, the file's table is merged over it key by key,
//! and the result is deserialised again, so unknown keys and wrong types are errors that name
//! the key path and the file.

use std::path::Path;

use guro_log::{Context, ContextError, bail};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Merges `over` into `base` recursively (tables merge, other values replace).
fn merge(base: &mut toml::Value, over: toml::Value, path: &str) -> Result<(), ContextError> {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v, &p)?,
                    None => bail!("unknown key '{p}'"),
                }
            }
            Ok(())
        }
        (slot, v) => {
            *slot = v;
            Ok(())
        }
    }
}

/// Returns `defaults` with the fields of the TOML text `text` (from `source`) overriding them.
///
/// # Errors
/// Malformed TOML, unknown keys, wrong types, each naming `source` and the key.
///
/// # Example
/// ```
/// let base = guro_sim::LocomotionConfig::preset("incline", 0).unwrap();
/// let c = guro_train::overlay(&base, "[cost]\ngait = 100.0", "inline").unwrap();
/// assert_eq!(c.cost.gait, 100.0);
/// assert_eq!(c.terrain.friction, 0.5); // everything else stays the preset's
/// assert!(guro_train::overlay(&base, "[cost]\ngiat = 1.0", "inline").is_err());
/// ```
pub fn overlay<T: Serialize + DeserializeOwned>(defaults: &T, text: &str, source: &str) -> Result<T, ContextError> {
    let merged = merged(defaults, parse(text, source)?, source)?;
    config_of(&merged, &format!("'{source}'"))
}

/// [`overlay`] with the TOML read from `path`.
///
/// # Errors
/// Unreadable file, or as [`overlay`].
pub fn overlay_file<T: Serialize + DeserializeOwned>(defaults: &T, path: &Path) -> Result<T, ContextError> {
    overlay(defaults, &read(path)?, &path.display().to_string())
}

/// The TOML text `text` (from `source`) as a value.
fn parse(text: &str, source: &str) -> Result<toml::Value, ContextError> {
    toml::from_str(text).with_context(|| format!("malformed TOML in '{source}'"))
}

/// The text of the file at `path`.
fn read(path: &Path) -> Result<String, ContextError> {
    std::fs::read_to_string(path).with_context(|| format!("cannot read '{}'", path.display()))
}

/// `defaults` as a TOML value with `over` (from `source`) merged over it.
fn merged<T: Serialize>(defaults: &T, over: toml::Value, source: &str) -> Result<toml::Value, ContextError> {
    let mut base = toml::Value::try_from(defaults).context("cannot serialise the defaults")?;
    merge(&mut base, over, "").with_context(|| format!("in '{source}'"))?;
    Ok(base)
}

/// The configuration a merged TOML value holds; `place` names it in the error.
fn config_of<T: DeserializeOwned>(merged: &toml::Value, place: &str) -> Result<T, ContextError> {
    let text = toml::to_string(merged).context("cannot serialise the merged config")?;
    toml::from_str(&text).with_context(|| format!("invalid configuration in {place}"))
}

/// [`overlay`] for one task: the file's `[tasks.NAME]` tables hold what differs for the task
/// `NAME` (any of [`guro_sim::TASK_NAMES`]) and are merged last, over the rest of the file, when
/// `task` is `NAME`. Every task's table is checked, not only `task`'s, so a typo in one is an
/// error whichever task runs. The result has no `tasks` key: it is the configuration of `task`.
///
/// # Errors
/// As [`overlay`]; also a `tasks` entry that is not a table or names no task.
///
/// # Example
/// ```
/// let text = "iterations = 12\n[tasks.incline]\niterations = 24\nbuffer.store_predictions = false";
/// let base = guro_train::TrainConfig::default();
/// let flat = guro_train::overlay::overlay_for_task(&base, text, "inline", "flat").unwrap();
/// let incline = guro_train::overlay::overlay_for_task(&base, text, "inline", "incline").unwrap();
/// assert_eq!((flat.iterations, flat.buffer.store_predictions), (12, true));
/// assert_eq!((incline.iterations, incline.buffer.store_predictions), (24, false));
/// let typo = "[tasks.flat]\nbuffer.store_predictons = false";
/// assert!(guro_train::overlay::overlay_for_task(&base, typo, "inline", "incline").is_err());
/// ```
pub fn overlay_for_task<T: Serialize + DeserializeOwned>(
    defaults: &T,
    text: &str,
    source: &str,
    task: &str,
) -> Result<T, ContextError> {
    let mut over = parse(text, source)?;
    let tasks = over.as_table_mut().and_then(|t| t.remove("tasks"));
    let base = merged(defaults, over, source)?;
    let mut chosen = None;
    match tasks {
        None => {}
        Some(toml::Value::Table(tables)) => {
            for (name, table) in tables {
                if !guro_sim::TASK_NAMES.contains(&name.as_str()) {
                    bail!(
                        "in '{source}': [tasks.{name}] names no task (expected one of: {})",
                        guro_sim::TASK_NAMES.join(", ")
                    );
                }
                if !table.is_table() {
                    bail!("in '{source}': tasks.{name} must be a table of the fields that differ for that task");
                }
                let mut merged = base.clone();
                merge(&mut merged, table, &format!("tasks.{name}")).with_context(|| format!("in '{source}'"))?;
                let config = config_of(&merged, &format!("'{source}' (its [tasks.{name}])"))?;
                if name == task {
                    chosen = Some(config);
                }
            }
        }
        Some(_) => bail!("in '{source}': 'tasks' must be a table of tables, [tasks.NAME], one per task"),
    }
    match chosen {
        Some(c) => Ok(c),
        None => config_of(&base, &format!("'{source}'")),
    }
}

/// [`overlay_for_task`] with the TOML read from `path`.
///
/// # Errors
/// Unreadable file, or as [`overlay_for_task`].
pub fn overlay_file_for_task<T: Serialize + DeserializeOwned>(
    defaults: &T,
    path: &Path,
    task: &str,
) -> Result<T, ContextError> {
    overlay_for_task(defaults, &read(path)?, &path.display().to_string(), task)
}

/// The first key at which two configurations differ, and its two values (see [`difference`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Difference {
    /// Key path, e.g. `optim.trust.max_kl`.
    pub key: String,
    /// The value in the first configuration (`-` where it lacks the key).
    pub left: String,
    /// The value in the second.
    pub right: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} is {} against {}", self.key, self.left, self.right)
    }
}

/// The first key (in sorted order) at which the configurations `a` and `b` differ, or `None`
/// when they are equal.
///
/// # Example
/// ```
/// let a: toml::Value = toml::from_str("x = 1\n[t]\ny = 2.0").unwrap();
/// let b: toml::Value = toml::from_str("x = 1\n[t]\ny = 3.0").unwrap();
/// let d = guro_train::overlay::difference(&a, &b).unwrap();
/// assert_eq!(d.to_string(), "t.y is 2.0 against 3.0");
/// assert!(guro_train::overlay::difference(&a, &a).is_none());
/// ```
#[must_use]
pub fn difference(a: &toml::Value, b: &toml::Value) -> Option<Difference> {
    fn walk(a: Option<&toml::Value>, b: Option<&toml::Value>, path: &str) -> Option<Difference> {
        if let (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) = (a, b) {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            return keys.into_iter().find_map(|k| {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                walk(x.get(k), y.get(k), &p)
            });
        }
        (a != b).then(|| {
            let show = |v: Option<&toml::Value>| v.map_or_else(|| "-".to_string(), toml::Value::to_string);
            Difference {
                key: if path.is_empty() { "(the whole file)".into() } else { path.into() },
                left: show(a),
                right: show(b),
            }
        })
    }
    walk(Some(a), Some(b), "")
}
