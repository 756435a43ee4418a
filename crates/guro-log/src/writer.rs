//! Self-contained MCAP run logs that open in Foxglove.
//!
//! A log holds, beside the messages, everything needed to replay the run exactly with
//! MuJoCo 3.17: the compiled model as the attachment `model.mjb`, the scene MJCF
//! (`scene.xml` and the files it includes), and a `guro.run` metadata record (task, seed,
//! timing, versions, resolved config).
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/sim/state` | `guro.SimState` | per control step: `state` (the full `mjSTATE_INTEGRATION` vector *before* the step), `qpos`, `qvel`, `ctrl` (applied for the next `substeps` physics steps), `time` |
//! | `/tf` | `foxglove.FrameTransforms` | world → body transforms of every body |
//! | `/scene` | `foxglove.SceneUpdate` | the geoms as primitives, attached to their body frames (published once) |
//! | `/episode` | `guro.Episode` | per-episode metrics |
//! | `/log` | `foxglove.Log` | text log |
//!
//! Replay: for consecutive `/sim/state` messages m₀, m₁ of one episode, `mj_setState(m₀.state,
//! mjSTATE_INTEGRATION)`, `ctrl ← m₀.ctrl`, `mj_step` × `substeps` gives m₁.qpos / m₁.qvel bit
//! for bit (JSON numbers are written in shortest round-trip form).
//!
//! # What survives a kill
//!
//! The file is written in place, as a sequence of zstd-compressed chunks, each written whole:
//! [`RunLog::create`] prepares the header (metadata, attachments, scene) under a temporary
//! name and moves it onto the target only once it is complete, then every message goes to the
//! target. [`RunLog::flush`] ends the current chunk and syncs it to disk; an episode
//! ([`EpisodeLog`](crate::EpisodeLog)) flushes at its end, a training run after every
//! iteration, and a chunk also ends by itself at 1 MiB of messages. A writer killed at any
//! moment (SIGKILL, OOM, power cut) leaves a file that [`LogFile::read`](crate::LogFile::read)
//! and the other MCAP readers read up to its last complete chunk; [`RunLog::finish`] (or an
//! error that drops the log) writes the summary section that makes it a complete, indexed file.
//! [`RunLog::resume`] continues a killed run's log.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::atomic::{commit_atomic, open_atomic};
use crate::error::{Context, Result};
use crate::read::LogFile;
use crate::scene::scene_entities;
use crate::schemas;
use guro_sim::mujoco_rs::prelude::*;
use guro_sim::{Data, EpisodeMetrics, Task, World};
use serde::Serialize;
use serde_json::{Value, json};

/// Run metadata written as the `guro.run` record.
#[derive(Debug, Clone, Serialize)]
pub struct RunMeta {
    /// Command that produced the log (`sim`, `mpc`, `train`, ...).
    pub command: String,
    /// Task name.
    pub task: String,
    /// Seed.
    pub seed: u64,
    /// Resolved configuration (any serialisable value), stored as JSON.
    pub config: Value,
}

/// Foxglove log levels.
#[derive(Debug, Clone, Copy)]
#[allow(missing_docs)]
pub enum Level {
    Debug = 1,
    Info = 2,
    Warning = 3,
    Error = 4,
}

/// Channel ids of the standard topics.
#[derive(Debug, Clone, Copy)]
struct Channels {
    state: u16,
    tf: u16,
    scene: u16,
    episode: u16,
    log: u16,
}

/// What [`RunLog::resume`] carried over from the earlier log.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Recovery {
    /// Messages copied (those before the resume time).
    pub kept: usize,
    /// Messages left out: written at or after the resume time, by work that is run again.
    pub dropped: usize,
    /// Why the earlier log ended early ([`LogFile::damage`]), if it did.
    pub damage: Option<String>,
}

/// An MCAP log being written.
pub struct RunLog {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// A second handle on the file, to sync it to disk.
    file: File,
    /// The temporary file while the header is prepared; `None` once the log is at `path`.
    tmp: Option<PathBuf>,
    path: PathBuf,
    ch: Channels,
    extra: BTreeMap<String, u16>,
    seq: u32,
    body_names: Vec<String>,
    offset_ns: u64,
}

impl std::fmt::Debug for RunLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunLog").field("path", &self.path).finish_non_exhaustive()
    }
}

pub(crate) fn time_json(t_ns: u64) -> Value {
    json!({ "sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000 })
}

/// Simulation seconds → log nanoseconds.
#[must_use]
pub fn ns(seconds: f64) -> u64 {
    (seconds.max(0.0) * 1e9).round() as u64
}

impl RunLog {
    /// Creates a log at `path` for a run of `task` and writes the metadata, attachments and the
    /// scene; from then on the log is at `path` and grows there (see the module documentation).
    /// Fails (naming the path) before anything else when the path cannot be written; an earlier
    /// file at `path` is replaced only once the new header is complete.
    ///
    /// # Errors
    /// I/O and MCAP errors, with the path in the message.
    pub fn create(path: &Path, task: &dyn Task, meta: &RunMeta) -> Result<Self> {
        let mut log = Self::prepare(path, task, meta)?;
        log.publish()?;
        Ok(log)
    }

    /// Continues the log of a run that restarts at log time `resume_ns` (e.g. from a
    /// checkpoint): a new log at `path` holds the earlier file's messages before `resume_ns`
    /// (as much of it as [`LogFile::read`] recovers; none when there is no earlier file), and
    /// the run writes on after them. Messages at or after `resume_ns` came from work that is
    /// done again, and are left out so nothing appears twice. The earlier file is replaced only
    /// once the carried messages are on disk.
    ///
    /// # Example
    /// ```
    /// use guro_log::{Level, LogFile, RunLog, RunMeta};
    ///
    /// let task = guro_sim::make_task("flat", 0)?;
    /// let dir = tempfile::tempdir()?;
    /// let path = dir.path().join("train.mcap");
    /// let meta = RunMeta { command: "example".into(), task: "flat".into(), seed: 0, config: serde_json::json!({}) };
    /// let mut log = RunLog::create(&path, task.as_ref(), &meta)?;
    /// for t in 0..4 {
    ///     log.log(t, Level::Info, &format!("iteration {t}"))?;
    ///     log.flush()?;
    /// }
    /// std::mem::forget(log); // killed; the last checkpoint was at log time 2
    ///
    /// let (mut log, recovery) = RunLog::resume(&path, task.as_ref(), &meta, 2)?;
    /// assert_eq!((recovery.kept, recovery.dropped), (2, 2));
    /// for t in 2..4 {
    ///     log.log(t, Level::Info, &format!("iteration {t}"))?;
    /// }
    /// log.finish()?;
    /// let read = LogFile::read(&path)?;
    /// assert_eq!((read.topic("/log").count(), read.damage), (4, None));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// Those of [`RunLog::create`], and an earlier file that is not an MCAP file.
    pub fn resume(path: &Path, task: &dyn Task, meta: &RunMeta, resume_ns: u64) -> Result<(Self, Recovery)> {
        let mut log = Self::prepare(path, task, meta)?;
        let mut recovery = Recovery::default();
        if path.exists() {
            let old = LogFile::read(path)?;
            recovery.damage = old.damage;
            for m in old.messages {
                if m.log_time >= resume_ns {
                    recovery.dropped += 1;
                } else if m.topic == "/scene" && m.log_time == 0 {
                    // the header's scene, written anew
                } else {
                    log.copy_message(&m.topic, m.schema, m.log_time, &m.data)?;
                    recovery.kept += 1;
                }
            }
        }
        log.publish()?;
        Ok((log, recovery))
    }

    /// A log whose header is written to a temporary file beside `path` (see [`RunLog::publish`]).
    fn prepare(path: &Path, task: &dyn Task, meta: &RunMeta) -> Result<Self> {
        let (tmp, file) = open_atomic(path)?;
        let result = Self::start(path, tmp.clone(), file, task, meta);
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result
    }

    /// Flushes what was written so far and moves the temporary file onto the target path.
    fn publish(&mut self) -> Result<()> {
        self.flush()?;
        if let Some(tmp) = self.tmp.take()
            && let Err(e) = commit_atomic(&tmp, &self.path)
        {
            self.tmp = Some(tmp);
            return Err(e.into());
        }
        Ok(())
    }

    fn start(path: &Path, tmp: PathBuf, file: File, task: &dyn Task, meta: &RunMeta) -> Result<Self> {
        // chunks are assembled in memory and written whole (no seeking back into a chunk), so
        // a killed writer leaves complete chunks followed by at most one partial record
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .disable_seeking(true)
            .profile("")
            .library(format!("guro-rs {}", env!("CARGO_PKG_VERSION")));
        let sync = file.try_clone().with_context(|| format!("cannot write '{}'", path.display()))?;
        let mut writer = mcap::Writer::with_options(BufWriter::new(file), opts)
            .with_context(|| format!("cannot start the MCAP log '{}'", path.display()))?;
        let mut add = |topic: &str, schema: &str, schema_json: &Value| -> Result<u16> {
            let sid = writer.add_schema(schema, "jsonschema", schema_json.to_string().as_bytes())?;
            Ok(writer.add_channel(sid, topic, "json", &BTreeMap::new())?)
        };
        let ch = Channels {
            state: add("/sim/state", "guro.SimState", &schemas::sim_state())?,
            tf: add("/tf", "foxglove.FrameTransforms", &schemas::frame_transforms())?,
            scene: add("/scene", "foxglove.SceneUpdate", &schemas::scene_update())?,
            episode: add("/episode", "guro.Episode", &schemas::object("guro.Episode"))?,
            log: add("/log", "foxglove.Log", &schemas::log())?,
        };
        let model = task.model();
        let nbody = model.nbody() as usize;
        let body_names = (0..nbody)
            .map(|b| {
                if b == 0 {
                    "world".to_string()
                } else {
                    model.id_to_name(MjtObjBase::mjOBJ_BODY, b).map_or_else(|| format!("body{b}"), str::to_string)
                }
            })
            .collect();
        let mut log = Self {
            writer: Some(writer),
            file: sync,
            tmp: Some(tmp),
            path: path.to_path_buf(),
            ch,
            extra: BTreeMap::new(),
            seq: 0,
            body_names,
            offset_ns: 0,
        };
        log.write_header(task, meta)?;
        Ok(log)
    }

    fn write_header(&mut self, task: &dyn Task, meta: &RunMeta) -> Result<()> {
        let model = task.model();
        let mut md = BTreeMap::new();
        md.insert("command".to_string(), meta.command.clone());
        md.insert("task".to_string(), meta.task.clone());
        md.insert("seed".to_string(), meta.seed.to_string());
        md.insert("ctrl_dt".to_string(), format!("{}", task.ctrl_dt()));
        md.insert("sim_dt".to_string(), format!("{}", model.opt().timestep));
        md.insert("substeps".to_string(), task.substeps().to_string());
        md.insert("mujoco_version".to_string(), guro_sim::mujoco_version().to_string());
        md.insert("guro_version".to_string(), env!("CARGO_PKG_VERSION").to_string());
        md.insert("state_spec".to_string(), "mjSTATE_INTEGRATION".to_string());
        md.insert("state_size".to_string(), guro_sim::state::state_size(model).to_string());
        md.insert("config".to_string(), meta.config.to_string());
        self.w().write_metadata(&mcap::records::Metadata { name: "guro.run".into(), metadata: md })?;

        let mut mjb = vec![0u8; model.size()];
        model
            .save_to_buffer(&mut mjb)
            .map_err(|e| crate::ContextError::msg(format!("cannot serialise the model: {e}")))?;
        self.attach("model.mjb", "application/x-mujoco-mjb", &mjb)?;
        self.attach("scene.xml", "application/xml", task.scene_xml().as_bytes())?;
        for (name, contents) in task.included_files() {
            self.attach(&name, "application/xml", contents.as_bytes())?;
        }
        let scene = scene_entities(model, &self.body_names);
        self.write_raw(self.ch.scene, 0, &json!({ "deletions": [], "entities": scene }))?;
        Ok(())
    }

    fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<()> {
        self.w().attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: name.into(),
            media_type: media_type.into(),
            data: std::borrow::Cow::Borrowed(data),
        })?;
        Ok(())
    }

    /// Adds `offset_ns` to the log time of every later message, so that episodes whose
    /// simulation clocks each start at 0 (e.g. the evaluations of a training run) follow one
    /// another in Foxglove's timeline.
    pub fn set_time_offset(&mut self, offset_ns: u64) {
        self.offset_ns = offset_ns;
    }

    /// The current time offset (see [`RunLog::set_time_offset`]).
    #[must_use]
    pub fn time_offset(&self) -> u64 {
        self.offset_ns
    }

    fn write_raw(&mut self, channel_id: u16, t_ns: u64, value: &Value) -> Result<()> {
        let t_ns = t_ns + self.offset_ns;
        self.seq = self.seq.wrapping_add(1);
        let header =
            mcap::records::MessageHeader { channel_id, sequence: self.seq, log_time: t_ns, publish_time: t_ns };
        self.w().write_to_known_channel(&header, value.to_string().as_bytes())?;
        Ok(())
    }

    /// Adds a channel with a JSON schema for an extra topic (e.g. `/mpc/plan`); writing to a
    /// topic that was never added adds it with a permissive object schema.
    ///
    /// # Errors
    /// MCAP errors.
    pub fn add_topic(&mut self, topic: &str, schema_name: &str, schema: &Value) -> Result<()> {
        let w = self.w();
        let sid = w.add_schema(schema_name, "jsonschema", schema.to_string().as_bytes())?;
        let id = w.add_channel(sid, topic, "json", &BTreeMap::new())?;
        self.extra.insert(topic.to_string(), id);
        Ok(())
    }

    /// Copies a message read from another guro log (e.g. the earlier part of a resumed run):
    /// standard topics go to this log's channels; other topics are added with the given
    /// schema. `log_time` is used as is (no offset).
    ///
    /// # Errors
    /// MCAP errors.
    pub fn copy_message(
        &mut self,
        topic: &str,
        schema: Option<(String, Vec<u8>)>,
        log_time: u64,
        data: &[u8],
    ) -> Result<()> {
        let id = match topic {
            "/sim/state" => self.ch.state,
            "/tf" => self.ch.tf,
            "/scene" => self.ch.scene,
            "/episode" => self.ch.episode,
            "/log" => self.ch.log,
            _ => {
                if !self.extra.contains_key(topic) {
                    let (name, schema) =
                        schema.unwrap_or_else(|| ("guro.Object".into(), b"{\"type\":\"object\"}".to_vec()));
                    let w = self.w();
                    let sid = w.add_schema(&name, "jsonschema", &schema)?;
                    let id = w.add_channel(sid, topic, "json", &BTreeMap::new())?;
                    self.extra.insert(topic.to_string(), id);
                }
                self.extra[topic]
            }
        };
        self.seq = self.seq.wrapping_add(1);
        let header =
            mcap::records::MessageHeader { channel_id: id, sequence: self.seq, log_time, publish_time: log_time };
        self.w().write_to_known_channel(&header, data)?;
        Ok(())
    }

    /// Writes `value` on an extra topic at log time `t_ns`.
    ///
    /// # Errors
    /// MCAP errors.
    pub fn write(&mut self, topic: &str, t_ns: u64, value: &Value) -> Result<()> {
        if !self.extra.contains_key(topic) {
            let name = format!("guro{}", topic.replace('/', "."));
            self.add_topic(topic, &name, &schemas::object(&name))?;
        }
        let id = self.extra[topic];
        self.write_raw(id, t_ns, value)
    }

    /// Logs one control step: the state *before* it (`state`, `qpos`, `qvel`, `time`) and the
    /// control `ctrl` applied for the next `substeps` physics steps; plus `/tf` of that state.
    ///
    /// `data` must hold the pre-step state (its `ctrl` may already be the new one).
    ///
    /// # Errors
    /// MCAP errors.
    pub fn sim_state(&mut self, t_ns: u64, data: &Data, state: &[f64], ctrl: &[f64], extra: Value) -> Result<()> {
        let mut msg = json!({
            "time": data.time(),
            "state": state,
            "qpos": data.qpos(),
            "qvel": data.qvel(),
            "ctrl": ctrl,
        });
        if let (Value::Object(m), Value::Object(e)) = (&mut msg, extra) {
            m.extend(e);
        }
        self.write_raw(self.ch.state, t_ns, &msg)?;
        self.tf(t_ns, data)
    }

    /// Logs the control step `world` is about to take with `action` in episode number
    /// `episode`: its state before the step and the control the step will apply (applying
    /// `action` to `world`'s controls, which the step itself does again, identically).
    /// `scratch` holds the state vector.
    ///
    /// # Errors
    /// MCAP errors.
    pub fn control_step(
        &mut self,
        task: &dyn Task,
        world: &mut World,
        action: &[f64],
        scratch: &mut Vec<f64>,
        episode: u64,
    ) -> Result<()> {
        let t_ns = ns(world.data().time());
        guro_sim::state::capture(world.data(), scratch);
        task.apply_action(world.data_mut(), action);
        let ctrl = world.data().ctrl().to_vec();
        self.sim_state(t_ns, world.data(), scratch, &ctrl, json!({ "step": world.episode_step(), "episode": episode }))
    }

    /// Logs the final state of episode `episode` on `/sim/state` (marked `final`), so the last
    /// transition replays too; returns its log time (simulation time, before the offset).
    ///
    /// # Errors
    /// MCAP errors.
    pub fn final_state(&mut self, world: &World, scratch: &mut Vec<f64>, episode: u64) -> Result<u64> {
        let t_ns = ns(world.data().time());
        guro_sim::state::capture(world.data(), scratch);
        let ctrl = world.data().ctrl().to_vec();
        self.sim_state(
            t_ns,
            world.data(),
            scratch,
            &ctrl,
            json!({ "step": world.episode_step(), "episode": episode, "final": true }),
        )?;
        Ok(t_ns)
    }

    /// Writes the world → body transforms of `data` on `/tf`.
    ///
    /// # Errors
    /// MCAP errors.
    pub fn tf(&mut self, t_ns: u64, data: &Data) -> Result<()> {
        let xpos = data.xpos();
        let xquat = data.xquat();
        let transforms: Vec<Value> = (1..self.body_names.len())
            .map(|b| {
                let (p, q) = (xpos[b], xquat[b]);
                json!({
                    "timestamp": time_json(t_ns + self.offset_ns),
                    "parent_frame_id": "world",
                    "child_frame_id": self.body_names[b],
                    "translation": { "x": p[0], "y": p[1], "z": p[2] },
                    // MuJoCo quaternions are (w, x, y, z); Foxglove's are (x, y, z, w).
                    "rotation": { "x": q[1], "y": q[2], "z": q[3], "w": q[0] },
                })
            })
            .collect();
        self.write_raw(self.ch.tf, t_ns, &json!({ "transforms": transforms }))
    }

    /// Writes a `foxglove.SceneUpdate` on `/scene` (e.g. a planned path).
    ///
    /// # Errors
    /// MCAP errors.
    pub fn scene_update(&mut self, t_ns: u64, update: &Value) -> Result<()> {
        self.write_raw(self.ch.scene, t_ns, update)
    }

    /// Writes per-episode metrics on `/episode`.
    ///
    /// # Errors
    /// MCAP errors.
    pub fn episode(&mut self, t_ns: u64, episode: u64, metrics: &EpisodeMetrics, extra: Value) -> Result<()> {
        let mut msg = serde_json::to_value(metrics)?;
        if let Value::Object(m) = &mut msg {
            m.insert("episode".into(), json!(episode));
            if let Value::Object(e) = extra {
                m.extend(e);
            }
        }
        self.write_raw(self.ch.episode, t_ns, &msg)
    }

    /// Writes a text line on `/log`.
    ///
    /// # Errors
    /// MCAP errors.
    pub fn log(&mut self, t_ns: u64, level: Level, message: &str) -> Result<()> {
        let msg = json!({
            "timestamp": time_json(t_ns + self.offset_ns),
            "level": level as u8,
            "message": message,
            "name": "guro",
            "file": "",
            "line": 0,
        });
        self.write_raw(self.ch.log, t_ns, &msg)
    }

    /// Ends the current chunk and syncs the file to disk: everything written so far survives
    /// a kill of the process or a power cut.
    ///
    /// # Errors
    /// I/O and MCAP errors, naming the path.
    pub fn flush(&mut self) -> Result<()> {
        let what = || format!("cannot write the MCAP log '{}'", self.path.display());
        self.writer.as_mut().context("log already finished")?.flush().with_context(what)?;
        self.file.sync_data().with_context(what)?;
        Ok(())
    }

    /// Finishes the file (summary section and indexes) and syncs it; returns its path.
    ///
    /// # Errors
    /// I/O and MCAP errors, naming the path.
    pub fn finish(mut self) -> Result<PathBuf> {
        self.end()?;
        Ok(self.path.clone())
    }

    fn end(&mut self) -> Result<()> {
        let mut writer = self.writer.take().context("log already finished")?;
        let what = || format!("cannot finish the MCAP log '{}'", self.path.display());
        writer.finish().with_context(what)?;
        writer.into_inner().into_inner().map_err(|e| e.into_error()).with_context(what)?;
        self.file.sync_all().with_context(what)?;
        Ok(())
    }

    fn w(&mut self) -> &mut mcap::Writer<BufWriter<File>> {
        self.writer.as_mut().expect("RunLog used after finish")
    }
}

impl Drop for RunLog {
    /// A log dropped unfinished (an error or a panic mid-run) is finished as it stands, so it
    /// keeps what was logged up to the failure; one whose header never reached its target
    /// path is removed.
    fn drop(&mut self) {
        match self.tmp.take() {
            Some(tmp) => {
                self.writer = None;
                let _ = std::fs::remove_file(tmp);
            }
            None if self.writer.is_some() => {
                let _ = self.end();
            }
            None => {}
        }
    }
}
