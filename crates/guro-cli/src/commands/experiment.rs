//! `guro experiment run` and `guro experiment plan`: the runs of an experiment spec
//! (`guro_train::experiment`), here as child processes `--jobs` at a time, or on any cluster
//! from the one-line commands `plan` prints.

use std::collections::VecDeque;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use guro_train::experiment::{Experiment, PlannedRun, RunOutcome, RunState};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::cli::{ExperimentPlanArgs, ExperimentRunArgs};
use crate::progress::BarMonitor;
use crate::report;

/// One run in the reports of `run` and `plan`.
#[derive(Debug, Serialize)]
struct RunLine {
    id: String,
    dir: String,
    /// `new`, `stopped`, `finished`, `skipped`, `failed` or `interrupted`.
    state: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    command: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    final_eval_mean_reward: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    env_steps: Option<u64>,
}

impl RunLine {
    /// The line of `run` in `state`, with its summary's figures when it has one.
    fn of(run: &PlannedRun, state: &str, s: Option<&guro_train::TrainSummary>) -> Self {
        Self {
            id: run.id.clone(),
            dir: run.dir.display().to_string(),
            state: state.into(),
            command: None,
            final_eval_mean_reward: s.and_then(|s| s.final_eval.map(|e| e.mean_reward)),
            env_steps: s.map(|s| s.env_steps),
        }
    }
}

fn state_name(s: &RunState) -> &'static str {
    match s {
        RunState::New => "new",
        RunState::Stopped { .. } => "stopped",
        RunState::Finished(_) => "finished",
    }
}

/// A word for the shell: quoted when it holds anything but safe characters.
fn shell_word(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:+,@%".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// The command that brings one run to its end.
fn command_line(exe: &str, spec: &Path, id: &str) -> String {
    format!("{} experiment run {} --only {}", shell_word(exe), shell_word(&spec.display().to_string()), shell_word(id))
}

/// Runs `guro experiment plan`.
///
/// # Errors
/// A bad spec, or an unreadable run summary.
pub fn plan(args: &ExperimentPlanArgs) -> Result<()> {
    use std::io::Write;
    let exp = Experiment::load(&args.spec)?;
    let mut lines = Vec::new();
    let mut stdout = std::io::stdout().lock();
    for run in exp.runs() {
        let state = Experiment::state(&run)?;
        if args.pending && matches!(state, RunState::Finished(_)) {
            continue;
        }
        let command = command_line(&args.exe, &args.spec, &run.id);
        if writeln!(stdout, "{command}").is_err() {
            return Ok(()); // the reader went away (e.g. `| head`)
        }
        lines.push(RunLine { command: Some(command), ..RunLine::of(&run, state_name(&state), None) });
    }
    if args.json {
        let _ = writeln!(
            stdout,
            "{}",
            serde_json::to_string(&serde_json::json!({ "experiment": exp.spec.name, "runs": lines }))?
        );
    }
    Ok(())
}

/// Runs `guro experiment run`.
///
/// # Errors
/// A bad spec, a run folder of another configuration, a run that failed.
pub fn run(args: &ExperimentRunArgs) -> Result<()> {
    crate::progress::init_logging();
    let exp = Experiment::load(&args.spec)?;
    let stop = crate::progress::stop_on_ctrl_c(
        "Ctrl-C: the running runs save a checkpoint and stop; run the same command again to continue",
        "second Ctrl-C: exiting now",
    );
    if args.only.is_empty() { run_all(&exp, args, &stop) } else { run_here(&exp, args, &stop) }
}

/// `--only`: the named runs, one after another, in this process.
fn run_here(exp: &Experiment, args: &ExperimentRunArgs, stop: &AtomicBool) -> Result<()> {
    let runs = args.only.iter().map(|id| exp.find(id)).collect::<Result<Vec<_>, _>>()?;
    let mut lines = Vec::new();
    for run in &runs {
        let _lock = RunLock::take(run)?;
        let mut bar = BarMonitor::new(!args.json || std::io::IsTerminal::is_terminal(&std::io::stderr()));
        let outcome = exp.run(run, stop, &mut bar).with_context(|| format!("run {}", run.id))?;
        let (state, s) = match outcome {
            RunOutcome::Skipped(s) => ("skipped", s),
            RunOutcome::Finished(s) => ("finished", s),
            RunOutcome::Interrupted(s) => ("interrupted", s),
        };
        println!(
            "{}: {state} after {} env steps{}",
            run.id,
            s.env_steps,
            s.final_eval.map_or(String::new(), |e| format!(", final eval mean reward {:.4}", e.mean_reward))
        );
        lines.push(RunLine::of(run, state, Some(&s)));
        if state == "interrupted" {
            break;
        }
    }
    report::emit("", &serde_json::json!({ "experiment": exp.spec.name, "runs": lines }), args.json)
}

/// Every unfinished run, `--jobs` child processes at a time.
fn run_all(exp: &Experiment, args: &ExperimentRunArgs, stop: &AtomicBool) -> Result<()> {
    let t0 = Instant::now();
    let runs = exp.runs();
    let mut lines = Vec::new();
    let mut queue = VecDeque::new();
    let (mut finished, mut stopped) = (0, 0);
    for run in runs {
        let state = Experiment::state(&run)?;
        if !matches!(state, RunState::New) {
            exp.check_folder(&run)?;
        }
        match state {
            RunState::Finished(s) => {
                finished += 1;
                lines.push(RunLine::of(&run, "skipped", Some(&s)));
            }
            RunState::Stopped { .. } => {
                stopped += 1;
                queue.push_back(run);
            }
            RunState::New => queue.push_back(run),
        }
    }
    eprintln!(
        "experiment {}: {} runs in {} ({finished} finished, {stopped} to resume, {} to start), {} at a time",
        exp.spec.name,
        finished + queue.len(),
        exp.spec.out.display(),
        queue.len() - stopped,
        args.jobs
    );
    let exe = std::env::current_exe().context("cannot find the guro executable to start the runs with")?;
    // each child gets its share of the cores (results do not depend on the thread count)
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let threads = (cores / args.jobs as usize).max(1);
    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) || !args.json {
        ProgressBar::new(queue.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} runs  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    crate::progress::attach(&bar);
    let mut running: Vec<(PlannedRun, Child, Instant)> = Vec::new();
    let mut failed = Vec::new();
    loop {
        while running.len() < args.jobs as usize && !stop.load(Ordering::Relaxed) {
            let Some(run) = queue.pop_front() else { break };
            std::fs::create_dir_all(&run.dir).with_context(|| format!("cannot create '{}'", run.dir.display()))?;
            let console = run.dir.join("console.log");
            let out = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&console)
                .with_context(|| format!("cannot open '{}'", console.display()))?;
            let mut cmd = Command::new(&exe);
            cmd.args(["experiment", "run"]).arg(&exp.path).args(["--only", &run.id]);
            if std::env::var_os("RAYON_NUM_THREADS").is_none() {
                cmd.env("RAYON_NUM_THREADS", threads.to_string());
            }
            let child = cmd
                .stdin(Stdio::null())
                .stdout(out.try_clone().context("cannot share the console log")?)
                .stderr(out)
                .spawn()
                .with_context(|| format!("cannot start '{}'", exe.display()))?;
            tracing::info!("{}: started ({})", run.id, console.display());
            running.push((run, child, Instant::now()));
        }
        if running.is_empty() {
            break;
        }
        bar.set_message(running.iter().map(|r| r.0.id.as_str()).collect::<Vec<_>>().join(", "));
        std::thread::sleep(Duration::from_millis(200));
        let mut i = 0;
        while i < running.len() {
            let Some(status) = running[i].1.try_wait().context("cannot wait for a run")? else {
                i += 1;
                continue;
            };
            let (run, _, started) = running.swap_remove(i);
            let secs = started.elapsed().as_secs_f64();
            match Experiment::state(&run)? {
                RunState::Finished(s) => {
                    bar.inc(1);
                    tracing::info!(
                        "{}: finished in {secs:.0} s, {} env steps, final eval mean reward {}",
                        run.id,
                        s.env_steps,
                        s.final_eval.map_or("-".into(), |e| format!("{:.4}", e.mean_reward))
                    );
                    lines.push(RunLine::of(&run, "finished", Some(&s)));
                }
                _ if stop.load(Ordering::Relaxed) => lines.push(RunLine::of(&run, "interrupted", None)),
                _ => {
                    tracing::error!(
                        "{}: failed ({status}) after {secs:.0} s; see {}",
                        run.id,
                        run.dir.join("console.log").display()
                    );
                    lines.push(RunLine::of(&run, "failed", None));
                    failed.push(run.id);
                }
            }
        }
    }
    bar.finish_and_clear();
    crate::progress::detach();
    let human = format!(
        "experiment {}: {} of {} runs finished in {:.0} s{}",
        exp.spec.name,
        lines.iter().filter(|l| l.state == "finished" || l.state == "skipped").count(),
        lines.len() + queue.len(),
        t0.elapsed().as_secs_f64(),
        if stop.load(Ordering::Relaxed) { "; interrupted: run the same command again to continue" } else { "" }
    );
    report::emit(&human, &serde_json::json!({ "experiment": exp.spec.name, "runs": lines }), args.json)?;
    if !failed.is_empty() {
        bail!(
            "{} of the runs failed: {} (their console.log says why; run the same command again to retry them)",
            failed.len(),
            failed.join(", ")
        );
    }
    Ok(())
}

/// `.running` in a run folder while a process works on it, holding its pid: a second
/// `experiment run` of the same run (e.g. after its parent was killed while the child went on)
/// is refused instead of writing the same folder twice. A lock whose process is gone is taken
/// over.
struct RunLock {
    path: std::path::PathBuf,
}

impl RunLock {
    fn take(run: &PlannedRun) -> Result<Self> {
        std::fs::create_dir_all(&run.dir).with_context(|| format!("cannot create '{}'", run.dir.display()))?;
        let path = run.dir.join(".running");
        if let Ok(text) = std::fs::read_to_string(&path)
            && let Ok(pid) = text.trim().parse::<u32>()
            && pid != std::process::id()
            && Path::new(&format!("/proc/{pid}")).exists()
        {
            bail!("run {} is being run by process {pid} ('{}'); wait for it or stop it first", run.id, path.display());
        }
        guro_log::write_atomic(&path, std::process::id().to_string().as_bytes())?;
        Ok(Self { path })
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
