//! Logs that do not break the progress bar: a `tracing` writer that prints above the bar.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use indicatif::{ProgressBar, ProgressStyle};

static BAR: Mutex<Option<ProgressBar>> = Mutex::new(None);

/// Routes log lines above `bar` until [`detach`].
pub fn attach(bar: &ProgressBar) {
    if let Ok(mut b) = BAR.lock() {
        *b = Some(bar.clone());
    }
}

/// Stops routing log lines through the bar.
pub fn detach() {
    if let Ok(mut b) = BAR.lock() {
        *b = None;
    }
}

/// A stderr writer that suspends the progress bar (if any) while a line is written.
#[derive(Debug, Default, Clone, Copy)]
pub struct BarWriter;

impl Write for BarWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let bar = BAR.lock().ok().and_then(|b| b.clone());
        match bar {
            Some(bar) => bar.suspend(|| std::io::stderr().write_all(buf)).map(|()| buf.len()),
            None => std::io::stderr().write_all(buf).map(|()| buf.len()),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

/// Installs the global `tracing` subscriber (level from `RUST_LOG`, default `info`), printing
/// through [`BarWriter`]. Safe to call more than once.
pub fn init_logging() {
    let filter =
        std::env::var("RUST_LOG").ok().and_then(|s| s.parse::<tracing::Level>().ok()).unwrap_or(tracing::Level::INFO);
    let _ = tracing_subscriber::fmt()
        .with_max_level(filter)
        .with_target(false)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(|| BarWriter)
        .try_init();
}

/// The progress bar of `guro train` as a training [`Monitor`](guro_train::Monitor): iteration,
/// environment steps, loss, last evaluation return and ETA, with log lines printed above it.
#[derive(Debug)]
pub struct BarMonitor {
    bar: ProgressBar,
}

impl BarMonitor {
    /// A bar on stderr, or a hidden one when `visible` is false.
    #[must_use]
    pub fn new(visible: bool) -> Self {
        let bar = if visible { ProgressBar::new(0) } else { ProgressBar::hidden() };
        bar.set_style(
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} it  {msg}  ETA {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Self { bar }
    }
}

impl guro_train::Monitor for BarMonitor {
    fn start(&mut self, total: usize, done: usize) {
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
        attach(&self.bar);
    }

    fn iteration(&mut self, progress: &guro_train::Progress, loss: f64, last_eval: Option<&guro_train::EvalSummary>) {
        self.bar.set_position(progress.iteration as u64);
        self.bar.set_message(format!(
            "env {}  loss {:.3}  eval {}",
            progress.env_steps,
            loss,
            last_eval.map_or("-".into(), |e| format!("{:.2}", e.mean_return))
        ));
    }

    fn finish(&mut self) {
        self.bar.finish_and_clear();
        detach();
    }
}

/// A flag raised by the first Ctrl-C (after printing `first`); a second Ctrl-C prints `second`
/// and exits at once with status 130.
#[must_use]
pub fn stop_on_ctrl_c(first: &'static str, second: &'static str) -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("{second}");
            std::process::exit(130);
        }
        eprintln!("{first}");
    });
    stop
}
