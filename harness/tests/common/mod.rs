//! What several integration tests share (`crate::common` of the `it` test binary): the resume test's preset, the
//! `bench run` it runs, and killing a run once it has logged some trials.
use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A small preset on the smoke corpus: `trials` per cell of `tasks` (a TOML list) on one seen
/// and one unseen robot, at most `max_steps` control steps (0: each task's own limit), no
/// recordings, a 20-step policy.
pub fn small_preset(name: &str, trials: u64, tasks: &str, max_steps: u64) -> String {
    format!(
        r#"
name = "{name}"
corpus = "smoke"
heldout = "envs/collect/corpus/heldout-smoke.toml"
suite = "robosuite"
seeds = 1
trials = {trials}
tasks = {tasks}
robots_per_split = 1
max_steps = {max_steps}
record = 0
[quality]
steps = 20
seeds = 1
model = "mlp"
[train]
steps = 20
batch = 64
alignment_batch = 32
checkpoint_every = 10
log_every = 5
policy = {{ model = "mlp", lr = 1e-3 }}
[strategy]
k = 3
eta = 0.1
"#
    )
}

/// The resume test's preset: one task, two robots, four trials each, 25 steps at most.
pub fn resume_preset() -> String {
    small_preset("resume-test", 4, r#"["stack"]"#, 25)
}

/// Trials of a [`resume_preset`] run: 1 task x 2 robots x 4.
pub const RESUME_TRIALS: usize = 8;

/// `bench run --method uniform --workers 1` of `preset` into `out`, output discarded.
pub fn resume_run(preset: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bench"));
    c.args(["run", "--method", "uniform", "--workers", "1", "--preset"])
        .arg(preset)
        .arg("--out")
        .arg(out)
        .env("RAY_USAGE_STATS_ENABLED", "0")
        .env_remove("RAY_ADDRESS")
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// The JSON lines of a file (none when it does not exist yet).
pub fn lines(p: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// Kills `child` (SIGKILL) as soon as `trials` holds at least `at` records; the number it held
/// then, or `None` when the child ended first or `limit` passed.
pub fn kill_when_logged(
    child: &mut Child,
    trials: &Path,
    at: usize,
    limit: Duration,
) -> Option<usize> {
    let t0 = Instant::now();
    let mut killed = None;
    while t0.elapsed() < limit {
        std::thread::sleep(Duration::from_millis(50));
        let n = lines(trials).len();
        if n >= at {
            child.kill().unwrap();
            killed = Some(n);
            break;
        }
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
    }
    let _ = child.wait();
    killed
}

/// The trial keys (method, task, robot, trial) of a log's records.
pub fn trial_keys(recs: &[serde_json::Value]) -> BTreeSet<String> {
    recs.iter()
        .map(|r| {
            format!(
                "{}|{}|{}|{}",
                r["method"], r["task"], r["embodiment"], r["trial"]
            )
        })
        .collect()
}
