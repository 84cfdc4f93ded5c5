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

/// `bench(preset, out)` with stderr kept: (success, stderr).
fn run_kept(mut c: Command) -> (bool, String) {
    let o = c.stderr(std::process::Stdio::piped()).output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_folder_of_another_preset_content_is_refused_and_the_same_content_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let small = PRESET.replace("trials = 4", "trials = 1");
    let write = |name: &str, text: &str| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let preset = write("preset.toml", &small);
    let out = tmp.path().join("run");
    let (ok, err) = run_kept(bench(&preset, &out));
    assert!(ok, "the first run finishes: {err}");
    let files = || {
        [
            "trials.jsonl",
            "run.json",
            "policies/uniform-seed0/policy.pt",
        ]
        .map(|f| std::fs::read(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")))
    };
    let before = files();

    // The same preset name with another training length: refused at once, nothing touched.
    let changed = write(
        "changed.toml",
        &small.replace("[train]\nsteps = 20", "[train]\nsteps = 40"),
    );
    assert_ne!(std::fs::read(&changed).unwrap(), small.as_bytes());
    let (ok, err) = run_kept(bench(&changed, &out));
    assert!(!ok, "a changed preset is refused");
    let line = err.lines().last().unwrap_or("");
    assert!(
        line.starts_with("error: ")
            && line.contains(&out.display().to_string())
            && line.contains("train.steps is 20 there, 40 now")
            && line.contains("another --out or delete the folder"),
        "{err}"
    );
    assert!(files() == before, "the folder is left as it was");

    // Another file of the same content, whose run-size fields the flags pin to this run's:
    // resumed, nothing redone.
    let same = write(
        "same.toml",
        &small
            .replace("seeds = 1\ntrials = 1", "seeds = 3\ntrials = 5")
            .replace("record = 0", "record = 2"),
    );
    let mut c = bench(&same, &out);
    c.args(["--seeds", "1", "--trials", "1", "--record", "0"]);
    let (ok, err) = run_kept(c);
    assert!(ok, "{err}");
    assert!(err.contains("evaluation: 0 new trials"), "{err}");
    assert_eq!(files()[0], before[0], "no trial added");

    // A folder made before fingerprints: resumed with one warning, then fingerprinted.
    let run_json = out.join("run.json");
    let mut meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&run_json).unwrap()).unwrap();
    meta.as_object_mut().unwrap().remove("fingerprint");
    std::fs::write(&run_json, serde_json::to_vec_pretty(&meta).unwrap()).unwrap();
    let (ok, err) = run_kept(bench(&preset, &out));
    assert!(ok, "{err}");
    assert_eq!(err.matches("records no fingerprint").count(), 1, "{err}");
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&run_json).unwrap()).unwrap();
    assert_eq!(meta["fingerprint"]["train.steps"], 20, "{meta}");
    let (ok, err) = run_kept(bench(&changed, &out));
    assert!(
        !ok && err.contains("train.steps is 20 there, 40 now"),
        "{err}"
    );
}
