//! The terminal reporter: one indicatif bar per stage on stderr. When stderr is not a terminal
//! (CI logs, pipes) the bar is hidden; notes are then printed as plain lines and a progress line
//! (`trials 12/40 (30%) 00:03:10`) is written at least once a minute, so a log shows that a long
//! stage is alive.
use super::{Event, Reporter, Stage};
use indicatif::{ProgressBar, ProgressStyle};
use std::sync::mpsc;
use std::sync::Mutex;
use std::time::Duration;

/// How often a hidden bar prints its progress line.
const LOG_EVERY: Duration = Duration::from_secs(60);

/// Progress bars with ETA on stderr.
#[derive(Default)]
pub struct Bars {
    current: Mutex<Option<Current>>,
}

struct Current {
    bar: ProgressBar,
    /// Stops the log ticker (dropped with the stage).
    _stop: Option<mpsc::Sender<()>>,
}

impl Bars {
    pub fn new() -> Bars {
        Bars::default()
    }

    fn with_bar(&self, f: impl FnOnce(Option<&ProgressBar>)) {
        match self.current.lock() {
            Ok(g) => f(g.as_ref().map(|c| &c.bar)),
            Err(_) => f(None),
        }
    }

    fn start(&self, stage: Stage, units: u64) {
        let bar = bar(units, stage.label());
        let stop = bar
            .is_hidden()
            .then(|| ticker(bar.clone(), stage, LOG_EVERY, |l| eprintln!("{l}")));
        if let Ok(mut g) = self.current.lock() {
            if let Some(old) = g.take() {
                old.bar.finish_and_clear();
            }
            *g = Some(Current { bar, _stop: stop });
        }
    }

    fn finish(&self) {
        if let Ok(mut g) = self.current.lock() {
            if let Some(old) = g.take() {
                old.bar.finish_and_clear();
            }
        }
    }
}

impl Reporter for Bars {
    fn report(&self, event: Event) {
        match event {
            Event::StageStarted { stage, units } => self.start(stage, units),
            Event::UnitFinished { note, .. } => self.with_bar(|b| {
                if let Some(b) = b {
                    b.inc(1);
                }
                if let Some(n) = note {
                    say(b, &n);
                }
            }),
            Event::Progress { note, .. } => self.with_bar(|b| say(b, &note)),
            Event::StageFinished { summary, .. } => {
                self.finish();
                if !summary.is_empty() {
                    eprintln!("{summary}");
                }
            }
            Event::Warning(w) => self.with_bar(|b| say(b, &format!("warning: {w}"))),
            Event::Info(i) => self.with_bar(|b| say(b, &i)),
        }
    }
}

impl Drop for Bars {
    fn drop(&mut self) {
        self.finish();
    }
}

/// A progress bar with ETA, drawn on stderr (hidden when stderr is not a terminal).
fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix:>12} [{bar:30}] {pos}/{len} ({percent}%) {elapsed_precise} eta {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// Prints a line above a progress bar, or plainly on stderr when the bar is hidden (not a
/// terminal) or absent, so that no message is lost.
fn say(pb: Option<&ProgressBar>, msg: &str) {
    match pb {
        Some(pb) if !pb.is_hidden() => pb.println(msg),
        _ => eprintln!("{msg}"),
    }
}

/// The plain progress line of a hidden bar.
pub(crate) fn progress_line(stage: Stage, pos: u64, len: u64, elapsed: Duration) -> String {
    let s = elapsed.as_secs();
    let clock = format!("{:02}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60);
    if len == 0 {
        return format!("{stage} {pos} done, {clock}");
    }
    format!(
        "{stage} {pos}/{len} ({}%) {clock}",
        (pos * 100).checked_div(len).unwrap_or(0)
    )
}

/// Writes the hidden bar's progress line every `every` until the returned sender is dropped.
fn ticker(
    bar: ProgressBar,
    stage: Stage,
    every: Duration,
    write: impl Fn(String) + Send + 'static,
) -> mpsc::Sender<()> {
    let (tx, rx) = mpsc::channel::<()>();
    std::thread::spawn(move || {
        while let Err(mpsc::RecvTimeoutError::Timeout) = rx.recv_timeout(every) {
            write(progress_line(
                stage,
                bar.position(),
                bar.length().unwrap_or(0),
                bar.elapsed(),
            ));
        }
    });
    tx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hidden_bar_keeps_writing_its_line_until_the_stage_ends() {
        use std::sync::{Arc, Mutex};
        let lines = Arc::new(Mutex::new(Vec::<String>::new()));
        let sink = lines.clone();
        let bar = ProgressBar::hidden();
        bar.set_length(4);
        bar.inc(1);
        let stop = ticker(
            bar.clone(),
            Stage::Trials,
            Duration::from_millis(20),
            move |l| sink.lock().unwrap().push(l),
        );
        std::thread::sleep(Duration::from_millis(150));
        drop(stop);
        std::thread::sleep(Duration::from_millis(50));
        let n = lines.lock().unwrap().len();
        assert!(n >= 3, "a line every interval, got {n}");
        assert!(lines.lock().unwrap()[0].starts_with("trials 1/4 (25%)"));
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(
            lines.lock().unwrap().len(),
            n,
            "no line after the stage ended"
        );
    }

    #[test]
    fn the_log_line_counts_and_clocks() {
        let l = progress_line(Stage::Trials, 12, 40, Duration::from_secs(3 * 60 + 10));
        assert_eq!(l, "trials 12/40 (30%) 00:03:10");
        let l = progress_line(Stage::Training, 2, 0, Duration::from_secs(3_725));
        assert_eq!(l, "training 2 done, 01:02:05");
    }
}
