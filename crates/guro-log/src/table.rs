//! CSV tables whose columns are the fields of a serialisable record: one source of truth for
//! the columns, the record struct itself. Nested structs become `outer_inner` columns (a
//! `#[serde(flatten)]` field keeps its own names), `None` becomes empty cells, numbers are
//! written in shortest round-trip form.

use serde::Serialize;
use serde_json::Value;

use crate::error::ContextError;

/// The columns of a record type.
///
/// # Example
/// ```
/// #[derive(serde::Serialize)]
/// struct Eval { mean: f64, n: usize }
/// #[derive(serde::Serialize)]
/// struct Row { iteration: usize, loss: f64, eval: Option<Eval> }
///
/// let table = guro_log::CsvTable::new(&Row { iteration: 0, loss: 0.0, eval: Some(Eval { mean: 0.0, n: 0 }) })?;
/// assert_eq!(table.header(), "iteration,loss,eval_mean,eval_n");
/// assert_eq!(table.row(&Row { iteration: 3, loss: 0.25, eval: None })?, "3,0.25,,");
/// # Ok::<(), guro_log::ContextError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CsvTable {
    columns: Vec<String>,
}

impl CsvTable {
    /// The columns of `template`'s type, in field order; every `Option` in `template` must be
    /// `Some`, so that its fields have columns.
    ///
    /// # Errors
    /// A record that does not serialise to a JSON object.
    pub fn new<T: Serialize>(template: &T) -> Result<Self, ContextError> {
        let mut columns = Vec::new();
        for (name, _) in cells(template)? {
            columns.push(name);
        }
        Ok(Self { columns })
    }

    /// The header line (no newline).
    #[must_use]
    pub fn header(&self) -> String {
        self.columns.join(",")
    }

    /// The column names.
    #[must_use]
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// One row for `record` (no newline): its value in each column, empty where it has none.
    ///
    /// # Errors
    /// A record that does not serialise to a JSON object, or that has a field with no column.
    pub fn row<T: Serialize>(&self, record: &T) -> Result<String, ContextError> {
        let mut values = std::collections::HashMap::new();
        for (name, v) in cells(record)? {
            if !self.columns.contains(&name) {
                crate::bail!("the record has a field '{name}' that the table has no column for");
            }
            values.insert(name, v);
        }
        Ok(self.columns.iter().map(|c| values.remove(c).unwrap_or_default()).collect::<Vec<_>>().join(","))
    }
}

/// (column, text) for each leaf of `record`, nested objects joined with `_`.
fn cells<T: Serialize>(record: &T) -> Result<Vec<(String, String)>, ContextError> {
    let value = serde_json::to_value(record).map_err(|e| ContextError::new("cannot serialise a CSV record", e))?;
    let Value::Object(map) = value else {
        crate::bail!("a CSV record must serialise to an object");
    };
    let mut out = Vec::new();
    flatten("", &Value::Object(map), &mut out);
    Ok(out)
}

fn flatten(prefix: &str, value: &Value, out: &mut Vec<(String, String)>) {
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}_{k}") };
                flatten(&name, v, out);
            }
        }
        Value::Null => {}
        Value::String(s) => out.push((prefix.to_string(), s.clone())),
        other => out.push((prefix.to_string(), other.to_string())),
    }
}
