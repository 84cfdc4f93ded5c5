//! `bench run` killed mid-evaluation and started again with the same command: nothing lost,
//! nothing counted twice. (The same on a Ray cluster, driver killed: `ray_cluster.rs`.)
use crate::common::{
    kill_when_logged, lines, resume_preset, resume_run, trial_keys, RESUME_TRIALS,
};
use std::process::Command;
use std::time::Duration;

#[test]
fn a_killed_run_redoes_only_the_missing_trials() {
    let tmp = tempfile::tempdir().unwrap();
    let preset = tmp.path().join("preset.toml");
    std::fs::write(&preset, resume_preset()).unwrap();
    let out = tmp.path().join("run");
    let trials = out.join("trials.jsonl");

    let mut child = resume_run(&preset, &out).spawn().unwrap();
    let killed_at = kill_when_logged(&mut child, &trials, 2, Duration::from_secs(900))
        .expect("the run got as far as two trials and was killed");
    assert!(killed_at < RESUME_TRIALS, "killed before the end");

    let status = resume_run(&preset, &out).status().unwrap();
    assert!(status.success(), "the resumed run finishes");
    let recs = lines(&trials);
    assert_eq!(
        trial_keys(&recs).len(),
        RESUME_TRIALS,
        "1 task x 2 robots x 4 trials, all present"
    );
    assert_eq!(recs.len(), RESUME_TRIALS, "no trial logged twice");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let counted: u64 = summary["cells"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["trials"].as_u64().unwrap())
        .sum();
    assert_eq!(counted, RESUME_TRIALS as u64);
}

/// A `bench run` with its stderr kept: (success, stderr).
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
    let small = resume_preset().replace("trials = 4", "trials = 1");
    let write = |name: &str, text: &str| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let preset = write("preset.toml", &small);
    let out = tmp.path().join("run");
    let (ok, err) = run_kept(resume_run(&preset, &out));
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
    let (ok, err) = run_kept(resume_run(&changed, &out));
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
    let mut c = resume_run(&same, &out);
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
    let (ok, err) = run_kept(resume_run(&preset, &out));
    assert!(ok, "{err}");
    assert_eq!(err.matches("records no fingerprint").count(), 1, "{err}");
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&run_json).unwrap()).unwrap();
    assert_eq!(meta["fingerprint"]["train.steps"], 20, "{meta}");
    let (ok, err) = run_kept(resume_run(&changed, &out));
    assert!(
        !ok && err.contains("train.steps is 20 there, 40 now"),
        "{err}"
    );
}
