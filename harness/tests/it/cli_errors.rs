//! Bad input gets a one-line error and a non-zero exit code.
use std::process::Command;

fn bench(args: &[&str], envs: &[(&str, &str)]) -> (i32, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bench"));
    c.args(args);
    for (k, v) in envs {
        c.env(k, v);
    }
    let out = c.output().expect("bench runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).trim().to_string(),
    )
}

fn one_line_error(stderr: &str) -> &str {
    let last = stderr.lines().last().unwrap_or("");
    assert!(last.starts_with("error: "), "stderr: {stderr}");
    last
}

#[test]
fn zero_workers_is_rejected() {
    let (code, err) = bench(&["envs", "check", "--workers", "0"], &[]);
    assert_ne!(code, 0);
    assert!(one_line_error(&err).contains("--workers"), "{err}");
}

#[test]
fn a_missing_venv_names_the_fix() {
    let (code, err) = bench(
        &["envs", "list"],
        &[("PYRAMIDBENCH_VENV", "/nonexistent/venv")],
    );
    assert_ne!(code, 0);
    let line = one_line_error(&err);
    assert!(
        line.contains("/nonexistent/venv") && line.contains("scripts/setup"),
        "{line}"
    );
}

#[test]
fn an_unknown_task_is_named() {
    let (code, err) = bench(&["envs", "check", "--tasks", "juggle"], &[]);
    assert_ne!(code, 0);
    let line = one_line_error(&err);
    assert!(line.contains("unknown task 'juggle'"), "{line}");
}

#[test]
fn envs_check_runs_real_expert_episodes_in_workers() {
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args([
            "envs",
            "check",
            "--suite",
            "metaworld",
            "--tasks",
            "drawer-open-v3",
            "--episodes",
            "2",
            "--workers",
            "2",
            "--json",
        ])
        .output()
        .expect("bench runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json table");
    let row = &rows[0];
    assert_eq!(row["task"], "drawer-open-v3");
    assert_eq!(row["episodes"], 2);
    assert_eq!(
        row["successes"], 2,
        "MetaWorld's scripted policy opens the drawer: {row}"
    );
    assert!(row["steps_per_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn stop_early_needs_two_methods_and_a_valid_level() {
    let (code, err) = bench(
        &[
            "run",
            "--method",
            "uniform",
            "--preset",
            "smoke",
            "--stop-early",
        ],
        &[],
    );
    assert_ne!(code, 0);
    let line = one_line_error(&err);
    assert!(
        line.contains("--stop-early") && line.contains("got 1"),
        "{line}"
    );
    let (code, err) = bench(
        &[
            "run",
            "--method",
            "uniform,pyramidmix",
            "--preset",
            "smoke",
            "--stop-early",
            "--stop-alpha",
            "1.5",
        ],
        &[],
    );
    assert_ne!(code, 0);
    assert!(one_line_error(&err).contains("--stop-alpha"), "{err}");
}

#[test]
fn a_second_run_on_a_locked_folder_refuses_in_one_line_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    std::fs::create_dir_all(&out).unwrap();
    // Another process holds the run folder's lock (as a running `bench run` does).
    let lock = out.join(".lock");
    std::fs::write(&lock, "4242\n").unwrap();
    let mut holder = Command::new("flock")
        .arg("-o")
        .arg(&lock)
        .args(["sleep", "120"])
        .spawn()
        .expect("flock(1) available");
    std::thread::sleep(std::time::Duration::from_millis(300));
    let (code, err) = bench(
        &[
            "run",
            "--method",
            "uniform",
            "--preset",
            "smoke",
            "--workers",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    holder.kill().unwrap();
    holder.wait().unwrap();
    assert_ne!(code, 0);
    let line = one_line_error(&err);
    assert!(
        line.contains("in use by another bench process") && line.contains(out.to_str().unwrap()),
        "{line}"
    );
    assert!(!out.join("run.json").exists(), "nothing written");
}

#[test]
fn a_huge_seed_count_is_refused_at_once_with_the_plan_size_and_nothing_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let t0 = std::time::Instant::now();
    let (code, err) = bench(
        &[
            "run",
            "--method",
            "uniform",
            "--preset",
            "smoke",
            "--seeds",
            "100000000",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert_ne!(code, 0);
    let line = one_line_error(&err);
    assert!(
        line.contains("--seeds/--trials") && line.contains("200000000 trials"),
        "{line}"
    );
    assert!(t0.elapsed().as_secs() < 10, "refused at once");
    assert!(!out.exists(), "nothing written");
}
