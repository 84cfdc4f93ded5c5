//! `bench run` killed mid-evaluation and started again with the same command: nothing lost,
//! nothing counted twice. (The same on a Ray cluster, driver killed: `ray_cluster.rs`.)
mod common;

use common::{kill_when_logged, lines, resume_preset, resume_run, trial_keys, RESUME_TRIALS};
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
