//! `bench run` killed mid-evaluation and started again with the same command: nothing lost,
//! nothing counted twice.
use std::collections::HashSet;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const PRESET: &str = r#"
name = "resume-test"
corpus = "smoke"
heldout = "envs/collect/corpus/heldout-smoke.toml"
suite = "robosuite"
seeds = 1
trials = 4
tasks = ["stack"]
robots_per_split = 1
max_steps = 25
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
policy = { model = "mlp", lr = 1e-3 }
[strategy]
k = 3
eta = 0.1
"#;

fn bench(preset: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bench"));
    c.args(["run", "--method", "uniform", "--workers", "1", "--preset"])
        .arg(preset)
        .arg("--out")
        .arg(out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    c
}

fn lines(p: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

#[test]
fn a_killed_run_redoes_only_the_missing_trials() {
    let tmp = tempfile::tempdir().unwrap();
    let preset = tmp.path().join("preset.toml");
    std::fs::write(&preset, PRESET).unwrap();
    let out = tmp.path().join("run");
    let trials = out.join("trials.jsonl");

    let mut child = bench(&preset, &out).spawn().unwrap();
    let t0 = Instant::now();
    let mut killed_at = None;
    while t0.elapsed() < Duration::from_secs(900) {
        std::thread::sleep(Duration::from_millis(50));
        let n = lines(&trials).len();
        if n >= 2 {
            child.kill().unwrap();
            killed_at = Some(n);
            break;
        }
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
    }
    let _ = child.wait();
    let killed_at = killed_at.expect("the run got as far as two trials and was killed");
    assert!(killed_at < 8, "killed before the end (8 trials in all)");

    let status = bench(&preset, &out).status().unwrap();
    assert!(status.success(), "the resumed run finishes");
    let recs = lines(&trials);
    let keys: HashSet<String> = recs
        .iter()
        .map(|r| {
            format!(
                "{}|{}|{}|{}",
                r["method"], r["task"], r["embodiment"], r["trial"]
            )
        })
        .collect();
    assert_eq!(keys.len(), 8, "1 task x 2 robots x 4 trials, all present");
    assert_eq!(recs.len(), 8, "no trial logged twice");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let counted: u64 = summary["cells"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["trials"].as_u64().unwrap())
        .sum();
    assert_eq!(counted, 8);
}
