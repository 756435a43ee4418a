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
    let over: toml::Value = toml::from_str(text).with_context(|| format!("malformed TOML in '{source}'"))?;
    let mut base = toml::Value::try_from(defaults).context("cannot serialise the defaults")?;
    merge(&mut base, over, "").with_context(|| format!("in '{source}'"))?;
    let text = toml::to_string(&base).context("cannot serialise the merged config")?;
    toml::from_str(&text).with_context(|| format!("invalid configuration in '{source}'"))
}

/// [`overlay`] with the TOML read from `path`.
///
/// # Errors
/// Unreadable file, or as [`overlay`].
pub fn overlay_file<T: Serialize + DeserializeOwned>(defaults: &T, path: &Path) -> Result<T, ContextError> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read '{}'", path.display()))?;
    overlay(defaults, &text, &path.display().to_string())
}
