//! Issue 33, cases 6 and 5, for real (`bench eval` of a still policy on a 10-step preset):
//! `trials.jsonl` admits only trials of its run (a line of a method the run does not have, a
//! trial seed of another evaluation seed, a duplicate with another outcome is one line naming
//! the file and line, for `bench report` and for a resume alike), and `bench report` of runs of
//! two evaluation seeds pools their trials as more episodes and says so.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn spec() -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/hostile_policy.py");
    format!("{}:make_still", p.display())
}

fn bench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .output()
        .expect("bench runs")
}

/// `bench eval` of the still policy: drawer x (Panda, UR5e) x 2 trials of 10 steps.
fn eval(preset: &Path, out: &Path, eval_seed: &str) -> Output {
    bench(&[
        "eval",
        "--policy",
        &spec(),
        "--name",
        "still",
        "--preset",
        preset.to_str().unwrap(),
        "--embodiments",
        "Panda,UR5e",
        "--eval-seed",
        eval_seed,
        "--workers",
        "2",
        "--out",
        out.to_str().unwrap(),
    ])
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `bench report` (and a resume) of `run` refuse the log, naming it and `line`.
fn refused(preset: &Path, run: &Path, line: usize, needle: &str) {
    let log = run.join("trials.jsonl");
    let rep = run.join("report");
    let r = bench(&[
        "report",
        run.to_str().unwrap(),
        "--out",
        rep.to_str().unwrap(),
    ]);
    let err = stderr(&r);
    assert!(
        !r.status.success(),
        "report accepted a foreign line ({needle}): {err}"
    );
    let last = err.lines().last().unwrap_or("");
    assert!(
        last.contains(&log.display().to_string())
            && last.contains(&format!("line {line}"))
            && last.contains(needle),
        "{err}"
    );
    let again = eval(preset, run, "0");
    assert!(!again.status.success(), "resume accepted a foreign line");
    assert!(
        stderr(&again).contains(&format!("line {line}")),
        "{}",
        stderr(&again)
    );
}

#[test]
fn the_trial_log_admits_only_its_own_trials_and_eval_seeds_pool_as_episodes() {
    let tmp = tempfile::tempdir().unwrap();
    let preset = tmp.path().join("preset.toml");
    std::fs::write(
        &preset,
        crate::common::small_preset("trust-log", 2, r#"["drawer"]"#, 10),
    )
    .unwrap();
    let a = tmp.path().join("a");
    let r = eval(&preset, &a, "0");
    assert!(r.status.success(), "{}", stderr(&r));
    let log = a.join("trials.jsonl");
    let good = std::fs::read_to_string(&log).unwrap();
    assert_eq!(good.lines().count(), 4);
    let first: serde_json::Value = serde_json::from_str(good.lines().next().unwrap()).unwrap();

    // Case 5: another evaluation seed, reported together: 8 episodes, said so.
    let b = tmp.path().join("b");
    let r = eval(&preset, &b, "1");
    assert!(r.status.success(), "{}", stderr(&r));
    let rep = tmp.path().join("report");
    let r = bench(&[
        "report",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        rep.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(
        stderr(&r).contains("evaluation seeds 0, 1")
            && stderr(&r).contains("pooled as more episodes"),
        "{}",
        stderr(&r)
    );
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    // Per split, 2 trials of each of the two runs: 0 / 4 (one run's would be 0 / 2).
    assert!(
        md.contains("| still | Drawer | 1 | 0 / 4 |") && !md.contains("| 0 / 2 |"),
        "both runs' trials counted:\n{md}"
    );

    // Case 6: a line of a method that never ran.
    let mut foreign = first.clone();
    foreign["method"] = "pyramidmix".into();
    std::fs::write(&log, format!("{good}{foreign}\n")).unwrap();
    refused(&preset, &a, 5, "method 'pyramidmix'");
    // A line of another evaluation seed (its trial seed recomputes to another episode).
    let mut other = first.clone();
    other["trial_seed"] = pyramidbench::seed::trial_seed(
        1,
        first["task"].as_str().unwrap(),
        first["embodiment"].as_str().unwrap(),
        first["trial"].as_u64().unwrap(),
    )
    .into();
    std::fs::write(&log, format!("{other}\n{good}")).unwrap();
    refused(&preset, &a, 1, "evaluation seed 0");
    // A duplicate that disagrees with the first record of its trial.
    let mut flipped = first.clone();
    flipped["success"] = true.into();
    std::fs::write(&log, format!("{good}{flipped}\n")).unwrap();
    refused(&preset, &a, 5, "line 1 with another outcome");
    // An identical duplicate (a rerun of the same episode) is fine.
    std::fs::write(&log, format!("{good}{first}\n")).unwrap();
    let r = bench(&[
        "report",
        a.to_str().unwrap(),
        "--out",
        rep.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
}
