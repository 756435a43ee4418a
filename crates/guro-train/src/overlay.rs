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
