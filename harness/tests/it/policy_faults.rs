//! Issue 33, cases 1 and 7: an outside policy that hangs, ends its own process or whose factory
//! raises, for real (`bench eval` on the smoke preset, `harness/tests/fixtures/hostile_policy.py`).
//! A hang ends at the trial's deadline (step limit + 1 times `--step-budget`) as the policy's
//! failed trial, and the worker is replaced; a policy's own exit is its failed trial with its
//! exit status, not an infrastructure fault; a raising factory is one error line for the run.
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn fixture(factory: &str) -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/hostile_policy.py");
    format!("{}:{factory}", p.display())
}

/// `bench eval ARGS`, killed after `limit` (then `None`).
fn bench_within(args: &[&str], limit: Duration) -> Option<(Output, Duration)> {
    let t0 = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("bench starts");
    while t0.elapsed() < limit {
        if let Ok(Some(_)) = child.try_wait() {
            return Some((child.wait_with_output().unwrap(), t0.elapsed()));
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

fn trials(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("trials.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn eval_args<'a>(spec: &'a str, out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "eval",
        "--policy",
        spec,
        "--preset",
        "smoke",
        "--tasks",
        "drawer",
        "--trials",
        "1",
        "--workers",
        "2",
        "--out",
        out,
    ];
    a.extend_from_slice(extra);
    a
}

#[test]
fn a_policy_whose_act_never_returns_fails_at_the_trial_deadline() {
    let tmp = tempfile::tempdir().unwrap();
    for factory in ["make_sleep", "make_spin"] {
        let out = tmp.path().join(factory);
        let (spec, o) = (fixture(factory), out.to_str().unwrap().to_string());
        // Drawer's step limit is 200 x the robot's horizon scale: at 0.02 s a step the deadline
        // is a few seconds; the run (two worker start-ups included) ends well within 150 s.
        let args = eval_args(&spec, &o, &["--step-budget", "0.02"]);
        let (r, took) =
            bench_within(&args, Duration::from_secs(150)).expect("bench eval ends (no hang)");
        let err = String::from_utf8_lossy(&r.stderr);
        let got = trials(&out);
        assert_eq!(got.len(), 2, "drawer x (seen, unseen) x 1: {err}");
        for t in &got {
            assert_eq!(
                t["fault"],
                serde_json::Value::Null,
                "the policy's, not a fault: {t}"
            );
            assert_eq!(t["success"], false);
            let e = t["error"].as_str().unwrap_or_default();
            assert!(e.contains("deadline") && e.contains("act()"), "{t}");
        }
        assert!(
            !r.status.success(),
            "every trial errored: non-zero exit ({took:?})"
        );
        assert!(err.contains("every trial"), "{err}");
    }
}

#[test]
fn a_policy_that_ends_its_process_is_its_failed_trial_not_a_fault() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("eval");
    let (spec, o) = (
        fixture("make_exit_unseen"),
        out.to_str().unwrap().to_string(),
    );
    // Panda is a seen robot of the smoke split, Kinova3 an unseen one.
    let extra = ["--embodiments", "Panda,Kinova3"];
    let (r, _) = bench_within(&eval_args(&spec, &o, &extra), Duration::from_secs(300))
        .expect("bench eval ends");
    let err = String::from_utf8_lossy(&r.stderr);
    let got = trials(&out);
    assert_eq!(got.len(), 2, "{err}");
    for t in &got {
        assert_eq!(t["fault"], serde_json::Value::Null, "not a fault: {t}");
        assert_eq!(t["success"], false, "{t}");
        let e = t["error"].as_str().unwrap_or_default();
        if t["embodiment"] == "Panda" {
            assert_eq!(t["error"], serde_json::Value::Null, "{t}");
            assert!(t["steps"].as_u64().unwrap() > 0, "{t}");
        } else {
            assert!(e.contains("exit status: 3") && e.contains("act()"), "{t}");
            assert!(
                !e.contains("INFO"),
                "the cause, not a library's log line: {t}"
            );
        }
    }
    assert!(
        r.status.success(),
        "no fault, not every trial errored: {err}"
    );
}

#[test]
fn a_factory_that_raises_is_one_error_of_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("eval");
    let (spec, o) = (fixture("make_raise"), out.to_str().unwrap().to_string());
    let (r, _) = bench_within(&eval_args(&spec, &o, &[]), Duration::from_secs(300))
        .expect("bench eval ends");
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    // (Progress lines of the hidden bar aside) one error, no trial-by-trial faults.
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("error") || l.starts_with("warning"))
        .collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("factory") && lines[0].contains("no weights at /nonexistent/policy.pt"),
        "{err}"
    );
    assert!(trials(&out).is_empty(), "no trial logged");
}
