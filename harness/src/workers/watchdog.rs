//! Per-unit deadlines and what a worker was doing when it ended.
//!
//! A job arms a deadline ([`arm`]) and names its phase as it goes ([`enter`]: the simulator, an
//! outside policy's `act()`, its factory). A watch thread of the worker ends the process when
//! the deadline passes, whatever the interpreter is doing (a busy loop holds the GIL, not this
//! thread). Every phase change is written to the worker's phase file (one padded JSON line at
//! offset 0), so the pool reads, after the worker is gone, whether it died of a deadline and in
//! whose code: a policy that hangs or ends its own process is that policy's failed trial, not an
//! infrastructure fault ([`classify`]).
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::Path;
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The phase file of a worker, set by the pool in the worker's environment.
pub const PHASE_FILE_ENV: &str = "PYRAMIDBENCH_PHASE_FILE";
/// The seconds an episode may take per control step unless `--step-budget` says otherwise: the
/// trial's deadline is its step limit (plus the reset) times this.
pub const DEFAULT_STEP_BUDGET_S: f64 = 0.25;
/// What building an environment and loading a policy may take, before the episode's own deadline.
pub const SETUP_DEADLINE: Duration = Duration::from_secs(300);
/// How long after a worker's own deadline the pool kills a worker that did not end itself.
pub const POOL_GRACE: Duration = Duration::from_secs(20);
/// Exit status of a worker ended by its deadline.
pub const DEADLINE_EXIT: i32 = 124;
/// Prefix of a unit failure that is the outside policy's (a failed trial, not a fault).
pub const POLICY_TAG: &str = "[policy] ";
/// Prefix of a unit failure of the outside policy's factory (one error for the whole run).
pub const FACTORY_TAG: &str = "[policy factory] ";
const RECORD_LEN: usize = 480;

/// Whose code a phase runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Blame {
    /// The harness, the simulator, a trained policy of the harness: a fault when it fails.
    #[default]
    Infra,
    /// An outside policy's `reset()`/`act()`: its failed trial.
    Policy,
    /// An outside policy's factory: an error of the run.
    Factory,
}

/// The worker's phase as written to its phase file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Phase {
    pub what: String,
    pub blame: Blame,
    /// Control steps taken in the armed unit.
    pub step: u64,
    /// The armed deadline (None: none armed).
    pub deadline_s: Option<f64>,
    /// When it was armed (Unix milliseconds).
    pub armed_at_ms: u64,
    /// The watch thread ended the worker at the deadline.
    pub expired: bool,
}

struct State {
    file: Option<File>,
    phase: Phase,
    armed: Option<(Instant, Duration)>,
}

static STATE: Mutex<State> = Mutex::new(State {
    file: None,
    phase: Phase {
        what: String::new(),
        blame: Blame::Infra,
        step: 0,
        deadline_s: None,
        armed_at_ms: 0,
        expired: false,
    },
    armed: None,
});

fn with_state<R>(f: impl FnOnce(&mut State) -> R) -> R {
    let mut g = match STATE.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    };
    f(&mut g)
}

fn write(s: &State) {
    if let Some(f) = &s.file {
        if let Ok(mut line) = serde_json::to_string(&s.phase) {
            if line.len() < RECORD_LEN {
                line.push_str(&" ".repeat(RECORD_LEN - line.len()));
            }
            line.push('\n');
            let _ = f.write_at(line.as_bytes(), 0);
        }
    }
}

fn unix_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

/// Opens the phase file the pool named (if any) and starts the watch thread (in `bench worker`).
pub fn start(index: usize) {
    let file = std::env::var_os(PHASE_FILE_ENV).and_then(|p| {
        std::fs::OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(true)
            .open(p)
            .ok()
    });
    std::env::remove_var(PHASE_FILE_ENV);
    with_state(|s| {
        s.file = file;
        s.phase.what = "idle".into();
        write(s);
    });
    let watch = move || loop {
        std::thread::sleep(Duration::from_millis(50));
        with_state(|s| {
            if let Some((t0, d)) = s.armed {
                if t0.elapsed() > d {
                    s.phase.expired = true;
                    write(s);
                    eprintln!(
                        "worker {index}: deadline of {:.1} s passed in {} (step {}); ending the worker",
                        d.as_secs_f64(),
                        s.phase.what,
                        s.phase.step
                    );
                    // SAFETY: _exit ends the process at once; nothing of it is used after.
                    unsafe { libc::_exit(DEADLINE_EXIT) };
                }
            }
        });
    };
    if std::thread::Builder::new()
        .name("deadline-watch".into())
        .spawn(watch)
        .is_err()
    {
        eprintln!("worker {index}: cannot start the deadline watch");
    }
}

/// Arms a deadline of `d` from now, in phase `what`.
pub fn arm(d: Duration, what: &str, blame: Blame) {
    with_state(|s| {
        s.armed = Some((Instant::now(), d));
        s.phase = Phase {
            what: what.into(),
            blame,
            step: 0,
            deadline_s: Some(d.as_secs_f64()),
            armed_at_ms: unix_ms(),
            expired: false,
        };
        write(s);
    });
}

/// Names the phase the worker enters (the armed deadline runs on); `step` the steps taken.
pub fn enter(what: &str, blame: Blame, step: u64) {
    with_state(|s| {
        s.phase.what = what.into();
        s.phase.blame = blame;
        s.phase.step = step;
        write(s);
    });
}

/// Records the steps taken in the current phase without writing the phase file (the watch
/// thread writes it, step included, when the deadline passes): the hot path of a trained policy
/// or an expert, where one file write per step would cost more than the step count is worth.
pub fn at_step(step: u64) {
    with_state(|s| s.phase.step = step);
}

/// Ends the armed deadline (after every unit).
pub fn disarm() {
    with_state(|s| {
        s.armed = None;
        s.phase = Phase {
            what: "idle".into(),
            ..Phase::default()
        };
        write(s);
    });
}

/// The phase a worker last wrote to `path` (None: no file or no record).
pub fn read_phase(path: &Path) -> Option<Phase> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(text.trim()).ok()
}

/// A step-limited trial's deadline: `(steps + 1) x budget` (the reset counts as a step).
pub fn trial_deadline(steps: u64, step_budget_s: f64) -> Duration {
    Duration::from_secs_f64((steps as f64 + 1.0) * step_budget_s)
}

/// The pool's backstop: the worker's armed deadline plus [`POOL_GRACE`] has passed.
pub fn overdue(p: &Phase) -> bool {
    match p.deadline_s {
        Some(d) => {
            let until = p.armed_at_ms as f64 + (d + POOL_GRACE.as_secs_f64()) * 1e3;
            (unix_ms() as f64) > until
        }
        None => false,
    }
}

/// What a unit whose worker ended comes to: the reason, and whether to run it again.
/// `status` is the worker's exit status, `cause` what it wrote last during the unit.
pub fn classify(phase: Option<&Phase>, status: &str, cause: &str) -> (String, bool) {
    let Some(p) = phase.filter(|p| p.deadline_s.is_some()) else {
        return (format!("worker died ({status}): {cause}"), true);
    };
    let at = format!("in {} at step {}", p.what, p.step);
    let d = p.deadline_s.unwrap_or(0.0);
    match (p.expired, p.blame) {
        (true, Blame::Policy) => (
            format!("{POLICY_TAG}exceeded the trial deadline of {d:.1} s {at}"),
            false,
        ),
        (true, Blame::Factory) => (
            format!("{FACTORY_TAG}did not return within {d:.0} s"),
            false,
        ),
        (true, Blame::Infra) => (
            format!("trial exceeded its deadline of {d:.1} s {at} (worker replaced)"),
            false,
        ),
        (false, Blame::Policy) => (
            format!("{POLICY_TAG}ended its worker process ({status}) {at}: {cause}"),
            false,
        ),
        (false, Blame::Factory) => (
            format!("{FACTORY_TAG}ended its worker process ({status}): {cause}"),
            false,
        ),
        (false, Blame::Infra) => (format!("worker died ({status}) {at}: {cause}"), true),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_and_deaths_are_blamed_on_whose_code_ran() {
        let mut p = Phase {
            what: "policy act()".into(),
            blame: Blame::Policy,
            step: 7,
            deadline_s: Some(2.0),
            armed_at_ms: 0,
            expired: true,
        };
        let (r, retry) = classify(Some(&p), "exit status: 124", "x");
        assert!(r.starts_with(POLICY_TAG) && r.contains("step 7"), "{r}");
        assert!(!retry);
        p.expired = false;
        let (r, retry) = classify(Some(&p), "exit status: 3", "no output");
        assert!(
            r.contains("exit status: 3") && r.starts_with(POLICY_TAG),
            "{r}"
        );
        assert!(!retry);
        p.blame = Blame::Infra;
        let (r, retry) = classify(Some(&p), "signal: 9 (SIGKILL)", "boom");
        assert!(!r.starts_with('[') && r.contains("boom"), "{r}");
        assert!(retry, "an infrastructure death is retried");
        p.expired = true;
        assert!(
            !classify(Some(&p), "", "").1,
            "a hung simulator is not retried"
        );
        assert!(classify(None, "", "").1);
        assert_eq!(trial_deadline(199, 0.5), Duration::from_secs(100));
    }

    #[test]
    fn the_step_count_of_a_trained_policy_reaches_the_deadline_message() {
        arm(Duration::from_secs(60), "the simulator", Blame::Infra);
        at_step(37);
        let mut p = with_state(|s| s.phase.clone());
        disarm();
        assert_eq!((p.step, p.what.as_str()), (37, "the simulator"));
        p.expired = true;
        let (r, _) = classify(Some(&p), "exit status: 124", "");
        assert!(r.contains("in the simulator at step 37"), "{r}");
    }
}
