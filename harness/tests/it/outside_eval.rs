//! `bench eval` of an outside policy: the scripted expert wrapped as a `module:factory` plug-in
//! (`policies/examples/scripted_expert.py`, which sees only observations) scores, trial by trial,
//! what the expert controller of `bench envs check` scores on the same seeds; the folder is a
//! run folder `bench report` and `bench regress` read; a rerun adds nothing; a bad spec is one
//! line.
use pyramidbench::jobs::{ControllerSpec, EpisodeJob};
use pyramidbench::sim::{EnvSpec, EpisodeOutcome};
use pyramidbench::workers::{Pool, PoolOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

// Shared with the resume tests (`common::small_preset`): 3 Drawer trials on one seen and one
// unseen robot, with the first trial of each cell recorded.
use crate::common;

fn preset_text() -> String {
    common::small_preset("outside-test", 3, r#"["drawer"]"#, 0).replace("record = 0", "record = 1")
}

const SPEC: &str = "policies.examples.scripted_expert:make";

fn bench(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .output()
        .expect("bench runs")
}

fn trials(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("trials.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn outside_expert_reproduces_the_expert_controller_on_the_same_trials() {
    let tmp = tempfile::tempdir().unwrap();
    let preset = tmp.path().join("preset.toml");
    std::fs::write(&preset, preset_text()).unwrap();
    let out = tmp.path().join("eval");
    let (p, o) = (preset.to_str().unwrap(), out.to_str().unwrap());
    let args = [
        "eval",
        "--policy",
        SPEC,
        "--name",
        "expert-plugin",
        "--preset",
        p,
        "--embodiments",
        "Panda,UR5e",
        "--workers",
        "2",
        "--out",
        o,
    ];
    let r = bench(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let got = trials(&out);
    assert_eq!(got.len(), 2 * 3, "drawer x (Panda, UR5e) x 3 trials");

    // The same trials under the expert controller `bench envs check` uses.
    let mut opts = PoolOptions::new(pyramidbench::paths::project_root().unwrap(), 2).unwrap();
    opts.exe = Some(PathBuf::from(env!("CARGO_BIN_EXE_bench")));
    opts.log_dir = tmp.path().join("logs");
    let pool = Pool::new(opts).unwrap();
    let jobs: Vec<EpisodeJob> = got
        .iter()
        .map(|t| {
            let (task, robot) = (
                t["task"].as_str().unwrap(),
                t["embodiment"].as_str().unwrap(),
            );
            let seed = t["trial_seed"].as_u64().unwrap();
            // bench run's episodes: (eval seed, task, robot, trial), whatever the method
            assert_eq!(
                seed,
                pyramidbench::seed::trial_seed(0, task, robot, t["trial"].as_u64().unwrap())
            );
            EpisodeJob {
                env: EnvSpec::new("robosuite", task, robot),
                seed,
                controller: ControllerSpec::Expert {
                    params: serde_json::Value::Null,
                },
                max_steps: None,
                record: None,
                step_budget_s: None,
            }
        })
        .collect();
    let mut want: Vec<Option<EpisodeOutcome>> = vec![None; jobs.len()];
    pool.run(jobs, |i, r| want[i] = Some(r.expect("expert episode")))
        .unwrap();
    let mut successes = 0;
    for (t, w) in got.iter().zip(&want) {
        let w = w.as_ref().unwrap();
        assert_eq!(t["error"], serde_json::Value::Null, "{t}");
        assert_eq!(t["success"].as_bool().unwrap(), w.success, "{t}");
        assert_eq!(t["steps"].as_u64().unwrap(), w.steps, "{t}");
        assert_eq!(t["return"].as_f64().unwrap(), w.ret, "{t}");
        successes += u64::from(w.success);
    }
    assert!(
        successes >= 5,
        "the clean expert solves Drawer on Panda/UR5e (README: 100%)"
    );
    let recs: Vec<_> = std::fs::read_dir(out.join("recordings"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        recs.len(),
        3,
        "first trial of each cell + the blueprint: {recs:?}"
    );
    assert!(recs.contains(&"episode.rbl".to_string()));
    assert!(recs.contains(&"expert-plugin-seed0-drawer-Panda-trial0.rrd".to_string()));

    // Resume: the same command runs nothing new and the log stays as it was.
    let again = bench(&args);
    assert!(again.status.success());
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("0 new trials of 6 planned"),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_eq!(trials(&out).len(), 6);

    // The folder is a run folder: report and regress read it.
    let rep = tmp.path().join("report");
    let r = bench(&["report", o, "--out", rep.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let md = std::fs::read_dir(&rep)
        .unwrap()
        .filter_map(|e| e.ok())
        .find(|e| e.path().extension().is_some_and(|x| x == "md"))
        .expect("a Markdown report");
    let text = std::fs::read_to_string(md.path()).unwrap();
    assert!(text.contains("expert-plugin"), "report names the policy");
    let base = tmp.path().join("baseline.json");
    let b = base.to_str().unwrap();
    assert!(bench(&["regress", "--baseline", b, "--update", o])
        .status
        .success());
    let r = bench(&["regress", "--baseline", b, o]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stdout));
}

#[test]
fn a_bad_policy_spec_is_one_line_before_any_trial() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("eval");
    for (spec, culprit) in [
        ("no_such_module_xyz:make", "no_such_module_xyz"),
        ("policies.examples.scripted_expert:nope", "nope"),
        ("nocolon", "module:factory"),
    ] {
        let r = bench(&[
            "eval",
            "--policy",
            spec,
            "--preset",
            "smoke",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!r.status.success(), "{spec}");
        let err = String::from_utf8_lossy(&r.stderr);
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{err}");
        assert!(lines[0].contains(culprit), "{err}");
        assert!(!out.join("trials.jsonl").exists());
    }
    let r = bench(&["eval", "--policy", SPEC, "--name", "uniform"]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("is a strategy's name"));
}
