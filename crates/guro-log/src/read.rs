//! Reading a run log back, including one whose writer was killed.
//!
//! A [`RunLog`](crate::RunLog) is written in place, one compressed chunk at a time, and each
//! chunk is flushed whole (training: after every iteration; episodes: at their end). A file
//! whose writer died (SIGKILL, power cut, OOM) has no summary section and may end inside a
//! record; [`LogFile::read`] reads it front to back and keeps every record before the first
//! incomplete or damaged one, so everything up to the last complete chunk comes back, and
//! [`LogFile::damage`] says where it stopped.
//!
//! # Example
//! ```
//! use guro_log::{Level, LogFile, RunLog, RunMeta};
//!
//! let task = guro_sim::make_task("flat", 0)?;
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("run.mcap");
//! let meta = RunMeta { command: "example".into(), task: "flat".into(), seed: 0, config: serde_json::json!({}) };
//! let mut log = RunLog::create(&path, task.as_ref(), &meta)?;
//! log.log(0, Level::Info, "first")?;
//! log.flush()?; // on disk as a complete chunk
//! log.log(1, Level::Info, "second")?;
//! std::mem::forget(log); // as if the process were killed here
//!
//! let read = LogFile::read(&path)?;
//! assert_eq!(read.topic("/log").count(), 1);
//! assert!(read.damage.is_some()); // the file has no end: said, not an error
//! assert!(read.attachments.contains_key("model.mjb"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{Context, Result};
use mcap::records::Record;

/// One message of a log.
#[derive(Debug, Clone, PartialEq)]
pub struct LogMessage {
    /// Topic, e.g. `/train/scalars`.
    pub topic: String,
    /// The channel's schema: name and (JSON schema) data.
    pub schema: Option<(String, Vec<u8>)>,
    /// Log time in nanoseconds.
    pub log_time: u64,
    /// The message (JSON text for every guro topic).
    pub data: Vec<u8>,
}

impl LogMessage {
    /// The message as JSON.
    ///
    /// # Errors
    /// When the message is not JSON.
    pub fn json(&self) -> Result<serde_json::Value> {
        Ok(serde_json::from_slice(&self.data)?)
    }
}

/// What a log holds, read front to back.
#[derive(Debug, Clone, Default)]
pub struct LogFile {
    /// Messages in file order.
    pub messages: Vec<LogMessage>,
    /// Attachments by name (`model.mjb`, `scene.xml`, ...).
    pub attachments: BTreeMap<String, Vec<u8>>,
    /// Metadata records by name (`guro.run`).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// `None` for a complete file; otherwise why reading stopped early (a writer killed
    /// mid-run, a cut or damaged file) and how much was read before.
    pub damage: Option<String>,
}

impl LogFile {
    /// Reads the MCAP file at `path`, recovering what a killed writer left (see the module
    /// documentation).
    ///
    /// # Errors
    /// When the file cannot be read or does not start as an MCAP file.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read the log '{}'", path.display()))?;
        Ok(Self::from_bytes(&bytes).with_context(|| format!("cannot read the log '{}'", path.display()))?)
    }

    /// [`LogFile::read`] of a file already in memory; `damage` names no path.
    ///
    /// # Errors
    /// When `bytes` do not start as an MCAP file.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        if !bytes.starts_with(mcap::MAGIC) {
            crate::bail!("it is not an MCAP file (it does not start with the MCAP magic bytes)");
        }
        let records =
            mcap::read::ChunkFlattener::new_with_options(bytes, mcap::read::Options::ValidateChunkCrcs.into())
                .context("it is not an MCAP file")?;
        let mut out = Self::default();
        let mut schemas: BTreeMap<u16, (String, Vec<u8>)> = BTreeMap::new();
        let mut channels: BTreeMap<u16, (String, u16)> = BTreeMap::new();
        let mut complete = false;
        for record in records {
            let record = match record {
                Ok(r) => r,
                Err(e) => {
                    out.damage = Some(out.stopped_at(&e.to_string(), bytes.len()));
                    break;
                }
            };
            match record {
                Record::Schema { header, data } => {
                    schemas.insert(header.id, (header.name, data.into_owned()));
                }
                Record::Channel(c) => {
                    channels.insert(c.id, (c.topic, c.schema_id));
                }
                Record::Message { header, data } => {
                    let Some((topic, schema_id)) = channels.get(&header.channel_id) else {
                        out.damage = Some(out.stopped_at(
                            &format!("a message on channel {} that was never defined", header.channel_id),
                            bytes.len(),
                        ));
                        break;
                    };
                    out.messages.push(LogMessage {
                        topic: topic.clone(),
                        schema: schemas.get(schema_id).cloned(),
                        log_time: header.log_time,
                        data: data.into_owned(),
                    });
                }
                Record::Attachment { header, data, .. } => {
                    out.attachments.insert(header.name, data.into_owned());
                }
                Record::Metadata(m) => {
                    out.metadata.insert(m.name, m.metadata);
                }
                Record::DataEnd(_) | Record::Footer(_) => complete = true,
                _ => {}
            }
        }
        if out.damage.is_none() && !complete {
            out.damage = Some(out.stopped_at("the file ends before its data-end record", bytes.len()));
        }
        Ok(out)
    }

    fn stopped_at(&self, why: &str, len: usize) -> String {
        format!(
            "the log is incomplete ({why}; a writer killed mid-run leaves this): read {} messages \
             from its {len} bytes, up to its last complete chunk",
            self.messages.len()
        )
    }

    /// The number of messages on each topic.
    #[must_use]
    pub fn topic_counts(&self) -> BTreeMap<String, usize> {
        let mut counts = BTreeMap::new();
        for m in &self.messages {
            *counts.entry(m.topic.clone()).or_insert(0) += 1;
        }
        counts
    }

    /// The messages on `topic`, in file order.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a LogMessage> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic)
    }

    /// Replays every logged control step with nothing but the log, and checks it is exact:
    /// for each `/sim/state` message m₀ that is not an episode's final state, the next one, m₁,
    /// must be the same episode's next step, and `mj_setState(m₀.state)`, `ctrl ← m₀.ctrl`,
    /// `mj_step` × `substeps` on the attached `model.mjb` must give m₁'s `qpos` and `qvel`
    /// bit for bit. Returns the number of steps replayed.
    ///
    /// # Errors
    /// A log without `model.mjb` or `guro.run`, a step whose successor is missing or out of
    /// order, or one that replays differently (naming its episode and step).
    pub fn replay(&self) -> Result<usize> {
        use guro_sim::mujoco_rs::prelude::*;
        let mjb = self.attachments.get("model.mjb").context("the log has no model.mjb attachment")?;
        let model = MjModel::from_buffer(mjb)
            .map_err(|e| crate::ContextError::msg(format!("the log's model.mjb does not load: {e}")))?;
        let substeps: usize = self
            .metadata
            .get("guro.run")
            .and_then(|m| m.get("substeps"))
            .and_then(|s| s.parse().ok())
            .context("the log has no guro.run metadata with its substeps")?;
        let states = self.topic("/sim/state").map(LogMessage::json).collect::<Result<Vec<_>>>()?;
        let floats = |v: &serde_json::Value, key: &str| -> Result<Vec<f64>> {
            let values = v[key].as_array().with_context(|| format!("a /sim/state message has no '{key}'"))?;
            values
                .iter()
                .map(|x| x.as_f64().context("a /sim/state value is not a number"))
                .collect::<Result<_, _>>()
                .map_err(Into::into)
        };
        let bits = |x: &[f64]| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        let mut data = model.make_data();
        let mut replayed = 0;
        for pair in states.windows(2) {
            let (m0, m1) = (&pair[0], &pair[1]);
            if m0["final"] == true {
                continue;
            }
            let at = format!("step {} of episode {}", m0["step"], m0["episode"]);
            if m1["episode"] != m0["episode"] || m1["step"].as_u64() != m0["step"].as_u64().map(|s| s + 1) {
                crate::bail!("{at} is not followed by its next step (a message is missing or repeated)");
            }
            data.set_state(&floats(m0, "state")?, MjtState::mjSTATE_INTEGRATION as u32)
                .map_err(|e| crate::ContextError::msg(format!("{at}: cannot set the state: {e}")))?;
            data.ctrl_mut().copy_from_slice(&floats(m0, "ctrl")?);
            for _ in 0..substeps {
                data.step();
            }
            if bits(data.qpos()) != bits(&floats(m1, "qpos")?) || bits(data.qvel()) != bits(&floats(m1, "qvel")?) {
                crate::bail!("{at} replays to a different state");
            }
            replayed += 1;
        }
        Ok(replayed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{RunLog, RunMeta};
    use serde_json::json;

    fn meta() -> RunMeta {
        RunMeta { command: "test".into(), task: "flat".into(), seed: 0, config: json!({}) }
    }

    fn iterations(read: &LogFile) -> Vec<u64> {
        read.topic("/train/scalars").map(|m| m.json().unwrap()["iteration"].as_u64().unwrap()).collect()
    }

    /// A log of `n` iterations flushed one by one and finished; the file's length after each
    /// flush.
    fn flushed_log(path: &Path, n: u64) -> Vec<u64> {
        let task = guro_sim::make_task("flat", 0).unwrap();
        let mut log = RunLog::create(path, task.as_ref(), &meta()).unwrap();
        let mut lengths = vec![std::fs::metadata(path).unwrap().len()];
        for k in 0..n {
            let t = k * 1_000_000_000;
            log.write("/train/scalars", t, &json!({ "iteration": k, "loss": 1.0 / (k as f64 + 1.0) })).unwrap();
            log.log(t, crate::Level::Info, &format!("iteration {k} {}", "x".repeat(200))).unwrap();
            log.flush().unwrap();
            lengths.push(std::fs::metadata(path).unwrap().len());
        }
        log.finish().unwrap();
        lengths
    }

    #[test]
    fn a_log_cut_anywhere_reads_up_to_its_last_complete_chunk() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let lengths = flushed_log(&path, 6);
        let bytes = std::fs::read(&path).unwrap();
        let full = LogFile::from_bytes(&bytes).unwrap();
        assert_eq!(full.damage, None);
        assert_eq!(iterations(&full), (0..6).collect::<Vec<_>>());
        assert!(full.attachments.contains_key("model.mjb") && full.metadata.contains_key("guro.run"));
        // every byte of the chunks' region, and a spread over the header and the summary
        let tail = lengths[0] as usize..lengths[6] as usize + 64;
        let cuts = (0..bytes.len()).filter(|c| tail.contains(c) || c % 997 == 0);
        for cut in cuts {
            let part = &bytes[..cut];
            if cut < mcap::MAGIC.len() {
                assert!(LogFile::from_bytes(part).is_err());
                continue;
            }
            let read = LogFile::from_bytes(part).unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
            assert!(full.messages.starts_with(&read.messages), "cut at {cut}: not a prefix");
            let flushed = lengths.iter().filter(|&&l| l as usize <= cut).count().saturating_sub(1);
            assert!(iterations(&read).len() >= flushed, "cut at {cut}: {} of {flushed}", iterations(&read).len());
            let damage = read.damage.unwrap_or_else(|| panic!("cut at {cut}: no warning"));
            assert!(damage.contains("incomplete") && damage.contains("messages"), "{damage}");
        }
        let err = LogFile::from_bytes(b"not an mcap file at all").unwrap_err().to_string();
        assert!(err.contains("not an MCAP file"), "{err}");
    }

    #[test]
    fn resume_keeps_what_came_before_once_and_drops_what_is_run_again() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("train.mcap");
        let task = guro_sim::make_task("flat", 0).unwrap();
        let mut log = RunLog::create(&path, task.as_ref(), &meta()).unwrap();
        for k in 0..5u64 {
            log.write("/train/scalars", k, &json!({ "iteration": k })).unwrap();
            log.flush().unwrap();
        }
        log.write("/train/scalars", 5, &json!({ "iteration": 5 })).unwrap(); // never flushed
        std::mem::forget(log); // killed

        // the run restarts from its checkpoint at time 3
        let (mut log, recovery) = RunLog::resume(&path, task.as_ref(), &meta(), 3).unwrap();
        assert_eq!((recovery.kept, recovery.dropped), (3, 2));
        assert!(recovery.damage.is_some());
        for k in 3..7u64 {
            log.write("/train/scalars", k, &json!({ "iteration": k })).unwrap();
        }
        drop(log); // an error mid-run: the log is finished as it stands
        let read = LogFile::read(&path).unwrap();
        assert_eq!(read.damage, None);
        assert_eq!(iterations(&read), (0..7).collect::<Vec<_>>());
        assert_eq!(read.topic("/scene").count(), 1);
        assert!(
            !std::fs::read_dir(dir.path()).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".tmp"))
        );
    }
}
