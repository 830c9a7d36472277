//! Progress on the terminal: one spinner per stage as the pipeline announces it, left on its line with
//! the stage's wall time when the next one starts. Hidden with `--quiet` or when stderr is not a terminal.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The spinners of a run, and the wall time of each step as the CLI saw it.
pub(crate) struct Progress {
    visible: bool,
    current: Option<Step>,
    /// Finished steps: name and seconds, in order.
    finished: Vec<(&'static str, f64)>,
    /// Whether the current step came from the cache.
    cached: bool,
}

struct Step {
    name: &'static str,
    started: Instant,
    bar: ProgressBar,
}

impl Progress {
    /// Spinners drawn on stderr unless `quiet` or stderr is not a terminal (a log, a pipe, a test).
    pub(crate) fn new(quiet: bool) -> Self {
        Self {
            visible: !quiet && std::io::stderr().is_terminal(),
            current: None,
            finished: Vec::new(),
            cached: false,
        }
    }

    /// Ends the current step, if any, and starts `name`.
    pub(crate) fn start(&mut self, name: &'static str) {
        self.finish();
        let bar = match self.visible {
            true => ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr()),
            false => ProgressBar::hidden(),
        };
        let style = ProgressStyle::with_template("{spinner:.cyan} {msg:<14} {elapsed:>4}")
            .expect("the template is valid")
            .tick_strings(&["⠋", "⠙", "⠹", "⠸", "⠼", "⠴", "⠦", "⠧", "⠇", "⠏", "✗"]);
        bar.set_style(style);
        bar.set_message(label(name));
        bar.enable_steady_tick(Duration::from_millis(100));
        self.current = Some(Step { name, started: Instant::now(), bar });
    }

    /// Marks the current step as loaded from the cache.
    pub(crate) fn loaded(&mut self, name: &'static str) {
        if let Some(step) = &self.current {
            step.bar.set_message(format!("{} (cache)", label(name)));
            self.cached = true;
        }
    }

    /// Ends the current step, leaving its line with its time.
    pub(crate) fn finish(&mut self) {
        if let Some(step) = self.current.take() {
            let seconds = step.started.elapsed().as_secs_f64();
            step.bar.set_style(ProgressStyle::with_template("✓ {msg}").expect("the template is valid"));
            let from = if std::mem::take(&mut self.cached) { "  (from the cache)" } else { "" };
            step.bar.finish_with_message(format!("{:<14} {seconds:>8.2} s{from}", label(step.name)));
            self.finished.push((step.name, seconds));
        }
    }

    /// Ends the current step and leaves its spinner marked as failed.
    pub(crate) fn fail(&mut self) {
        if let Some(step) = self.current.take() {
            step.bar.abandon_with_message(format!("{} failed", label(step.name)));
        }
    }

    /// Wall time of a finished step, s, summed over its repeats (`write` follows every stage).
    pub(crate) fn seconds(&self, name: &str) -> Option<f64> {
        let times = self.finished.iter().filter(|(n, _)| *n == name).map(|(_, s)| *s);
        times.reduce(|a, b| a + b)
    }
}

/// What a stage is called on the terminal.
fn label(name: &'static str) -> &'static str {
    match name {
        "load" => "load input",
        "scenes" => "build BVHs",
        "write" => "write outputs",
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_step_is_timed_until_the_next_starts() {
        let mut progress = Progress::new(true);
        progress.start("load");
        std::thread::sleep(Duration::from_millis(20));
        progress.start("segment");
        progress.finish();
        progress.finish();
        let load = progress.seconds("load").expect("load finished");
        assert!(load >= 0.02, "{load}");
        assert!(progress.seconds("segment").is_some());
        assert_eq!(progress.finished.len(), 2, "finishing twice records once");
        assert_eq!(progress.seconds("mesh"), None);
    }
}
