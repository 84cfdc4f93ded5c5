//! The Ray executor on a real Ray cluster on this machine, loopback only: a head and a second
//! node (one CPU each) started by the test (`cluster/local.py`, no dashboard, no usage stats).
//!
//! - a small `bench run` (the smoke corpus, training, quality, 12 trials) gives, with
//!   `--executor ray`, the same trial outcomes, the same trained policy (bytes) and the same
//!   summary as with the local pool;
//! - a Ray worker (the actor process hosting a `bench worker`) killed by pid while trials run:
//!   the run finishes, Ray restarted the actor, every trial is there exactly once and equal to the
//!   local executor's (scripted-expert trials, real successes and step counts);
//! - a unit that kills its worker twice is recorded failed with the reason, the others finish;
//! - a bad `--ray-address`: one-line error naming it, exit 1, nothing written;
//! - `bench run --shared-dir`, the driver killed mid-evaluation and the command run again: the
//!   same trials as an uninterrupted local run (none lost or doubled), the same policy, and the
//!   files the units used (corpus, quality results, the policy, the actors' logs) in the shared
//!   dir, under its mirror of the local paths;
//! - a missing, non-folder or read-only `--shared-dir`, or one with the local executor: one line
//!   naming the flag, exit 1, nothing written;
//! - issue 33: a `bench eval` on Ray whose actor is killed and then the second node's raylet
//!   (the node lost for good): the run finishes on the head, every trial logged exactly once,
//!   none a fault, and the driver says it moved the lost node's unit to another slot.
use crate::common::{
    kill_when_logged, lines, resume_preset, resume_run, small_preset, trial_keys, RESUME_TRIALS,
};
use pyramidbench::executor::{self, Executor};
use pyramidbench::ray::{LocalCluster, RayExecutor, RayOptions};
use pyramidbench::workers::ProbeJob;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

fn root() -> PathBuf {
    pyramidbench::paths::project_root().unwrap()
}

fn bench(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bench"));
    c.args(args)
        .current_dir(root())
        .env("RAY_USAGE_STATS_ENABLED", "0")
        .env_remove("RAY_ADDRESS")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

fn ok(mut c: Command, what: &str) {
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "{what} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

type Outcomes = BTreeMap<String, (bool, u64, String, u64)>;

/// Trial key -> (success, steps, return, trial seed); each key must appear once.
fn outcomes(trials: &Path) -> Outcomes {
    let text = std::fs::read_to_string(trials).unwrap();
    let mut m = BTreeMap::new();
    for l in text.lines() {
        let r: serde_json::Value = serde_json::from_str(l).unwrap();
        let key = format!(
            "{}|{}|{}|{}|{}",
            r["method"], r["seed"], r["task"], r["embodiment"], r["trial"]
        );
        let v = (
            r["success"].as_bool().unwrap(),
            r["steps"].as_u64().unwrap(),
            r["return"].to_string(),
            r["trial_seed"].as_u64().unwrap(),
        );
        assert!(
            m.insert(key.clone(), v).is_none(),
            "trial {key} logged twice"
        );
    }
    m
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

/// (slot, actor pid) of the actors started after `since`, from the log the actors append to.
fn actors_since(log: &Path, since: f64) -> Vec<(u64, i32)> {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|r| r["time"].as_f64().unwrap_or(0.0) >= since)
        .map(|r| {
            (
                r["slot"].as_u64().unwrap(),
                r["actor_pid"].as_i64().unwrap() as i32,
            )
        })
        .collect()
}

#[test]
fn on_a_two_node_ray_cluster_outcomes_equal_the_local_executor_and_a_killed_worker_loses_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let cluster = LocalCluster::start(&root(), 2, 1).expect("a two-node loopback cluster");
    let addr = cluster.address().to_string();
    assert!(addr.starts_with("127.0.0.1:"), "loopback only: {addr}");

    // 1. bench run: every stage's units on Ray, then the same run on the local pool.
    let preset = tmp.path().join("run.toml");
    std::fs::write(
        &preset,
        small_preset("ray-run-test", 3, r#"["stack", "drawer"]"#, 40),
    )
    .unwrap();
    let run = |out: &Path, ray: bool| {
        let mut c = bench(&["run", "--method", "uniform", "--workers", "2", "--preset"]);
        c.arg(&preset).arg("--out").arg(out);
        if ray {
            c.args(["--executor", "ray", "--ray-address", &addr]);
        }
        c
    };
    let (ray_run, local_run) = (tmp.path().join("run-ray"), tmp.path().join("run-local"));
    ok(run(&ray_run, true), "bench run --executor ray");
    ok(run(&local_run, false), "bench run (local)");
    let (r, l) = (
        outcomes(&ray_run.join("trials.jsonl")),
        outcomes(&local_run.join("trials.jsonl")),
    );
    assert_eq!(r.len(), 12, "2 tasks x 2 robots x 3 trials");
    assert_eq!(r, l, "same trials, same success, steps, return, seed");
    let policy = "policies/uniform-seed0/policy.pt";
    assert_eq!(
        std::fs::read(ray_run.join(policy)).unwrap(),
        std::fs::read(local_run.join(policy)).unwrap(),
        "the policy trained on Ray is the one trained locally, byte for byte"
    );
    assert_eq!(
        std::fs::read_to_string(ray_run.join("summary.json")).unwrap(),
        std::fs::read_to_string(local_run.join("summary.json")).unwrap()
    );

    // 2. Scripted-expert trials on Ray; one Ray worker killed by pid once trials are running.
    let preset = tmp.path().join("eval.toml");
    // Scripted-expert trials on Drawer (seen + unseen robot, the task's own step limit): real
    // successes with step counts that differ from trial to trial.
    std::fs::write(
        &preset,
        small_preset("ray-eval-test", 4, r#"["drawer"]"#, 0),
    )
    .unwrap();
    let eval = |out: &Path| {
        let mut c = bench(&[
            "eval",
            "--policy",
            "policies.examples.scripted_expert:make",
            "--name",
            "expert",
            "--workers",
            "2",
            "--preset",
        ]);
        c.arg(&preset).arg("--out").arg(out);
        c
    };
    let (ray_eval, local_eval) = (tmp.path().join("eval-ray"), tmp.path().join("eval-local"));
    let pids_log = pyramidbench::paths::cache_dir(&root()).join("logs/ray-pids.jsonl");
    let since = now();
    let mut c = eval(&ray_eval);
    c.args(["--executor", "ray", "--ray-address", &addr]);
    let mut child = c.spawn().unwrap();
    let trials = ray_eval.join("trials.jsonl");
    let t0 = Instant::now();
    let mut killed = None;
    while t0.elapsed() < Duration::from_secs(300) {
        std::thread::sleep(Duration::from_millis(50));
        let done = std::fs::read_to_string(&trials)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if done >= 1 {
            let actors = actors_since(&pids_log, since);
            let &(slot, pid) = actors.first().expect("the actors logged their pids");
            assert!(done < 8, "killed while trials still run");
            // SAFETY: plain kill(2) of a process this test's run started (a Ray actor).
            assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
            killed = Some((slot, pid));
            break;
        }
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
    }
    let out = child.wait_with_output().unwrap();
    let (slot, pid) = killed.expect("a Ray worker was killed mid-run");
    assert!(
        out.status.success(),
        "the run finishes despite the kill: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let restarted: Vec<i32> = actors_since(&pids_log, since)
        .into_iter()
        .filter(|&(s, p)| s == slot && p != pid)
        .map(|(_, p)| p)
        .collect();
    assert!(
        !restarted.is_empty(),
        "Ray restarted the killed actor (slot {slot})"
    );
    ok(eval(&local_eval), "bench eval (local)");
    let (r, l) = (
        outcomes(&ray_eval.join("trials.jsonl")),
        outcomes(&local_eval.join("trials.jsonl")),
    );
    assert_eq!(r.len(), 8, "every trial exactly once (2 robots x 4 trials)");
    assert_eq!(r, l, "the same outcomes as the local executor");
    assert!(
        r.values().filter(|v| v.0).count() >= 4,
        "the expert succeeds on Drawer: {r:?}"
    );

    // 3. A unit that kills its worker on every try is failed with the reason after two tries.
    let log = tempfile::tempdir().unwrap();
    let mut opts = RayOptions::new(root(), addr.clone());
    opts.exe = Some(PathBuf::from(env!("CARGO_BIN_EXE_bench")));
    opts.log_dir = log.path().to_path_buf();
    let exec = RayExecutor::connect(opts).expect("connect");
    assert_eq!(exec.parallelism(), 2, "one slot per CPU: 2 nodes x 1");
    assert_eq!(exec.nodes(), 2);
    let jobs = vec![
        ProbeJob {
            hold_ms: 0,
            crash: false,
        },
        ProbeJob {
            hold_ms: 0,
            crash: true,
        },
        ProbeJob {
            hold_ms: 0,
            crash: false,
        },
    ];
    let mut got: HashMap<usize, Result<u32, String>> = HashMap::new();
    executor::run(&exec, &jobs, |i, r| {
        assert!(
            got.insert(i, r.map(|p| p.pid)).is_none(),
            "one outcome each"
        );
    })
    .unwrap();
    assert_eq!(got.len(), 3);
    assert!(got[&0].is_ok() && got[&2].is_ok(), "{got:?}");
    let e = got[&1].as_ref().unwrap_err();
    assert!(e.contains("failed 2 times"), "{e}");
    drop(exec);

    // 4. Through a shared dir, the driver (bench) killed mid-evaluation, the command run again.
    let preset = tmp.path().join("resume.toml");
    std::fs::write(&preset, resume_preset()).unwrap();
    let shared = tmp.path().join("shared");
    std::fs::create_dir(&shared).unwrap();
    let (ray_out, local_out) = (
        tmp.path().join("resume-ray"),
        tmp.path().join("resume-local"),
    );
    let on_ray = || {
        let mut c = resume_run(&preset, &ray_out);
        c.args(["--executor", "ray", "--ray-address", &addr, "--shared-dir"])
            .arg(&shared);
        c
    };
    let trials = ray_out.join("trials.jsonl");
    let mut child = on_ray().spawn().unwrap();
    let killed_at = kill_when_logged(&mut child, &trials, 2, Duration::from_secs(600))
        .expect("the Ray run got as far as two trials and its driver was killed");
    assert!(killed_at < RESUME_TRIALS, "killed before the end");
    let mut again = on_ray();
    again.stderr(Stdio::piped());
    ok(
        again,
        "the same bench run --executor ray --shared-dir again",
    );
    let mut local = resume_run(&preset, &local_out);
    local.stderr(Stdio::piped());
    ok(local, "bench run (local, uninterrupted)");
    let recs = lines(&trials);
    assert_eq!(recs.len(), RESUME_TRIALS, "no trial lost or logged twice");
    assert_eq!(
        trial_keys(&recs),
        trial_keys(&lines(&local_out.join("trials.jsonl")))
    );
    assert_eq!(
        outcomes(&trials),
        outcomes(&local_out.join("trials.jsonl")),
        "the same trials as the uninterrupted local run"
    );
    let mirror = |local: &Path| {
        shared
            .canonicalize()
            .unwrap()
            .join("mirror")
            .join(local.strip_prefix("/").unwrap())
    };
    let policy = "policies/uniform-seed0/policy.pt";
    let trained = std::fs::read(ray_out.join(policy)).unwrap();
    assert_eq!(
        trained,
        std::fs::read(local_out.join(policy)).unwrap(),
        "the policy trained through the shared dir is the local one, byte for byte"
    );
    assert_eq!(
        std::fs::read(mirror(&ray_out.join(policy))).unwrap(),
        trained,
        "the training unit wrote it under the shared dir"
    );
    let cache = pyramidbench::paths::cache_dir(&root());
    for (what, dir) in [
        ("the corpus", cache.join("corpus/smoke")),
        ("the held-out split", cache.join("corpus/heldout-smoke")),
        ("the quality results", cache.join("quality")),
    ] {
        let n = std::fs::read_dir(mirror(&dir))
            .map(|d| d.count())
            .unwrap_or(0);
        assert!(
            n > 0,
            "{what} travelled through the shared dir ({})",
            mirror(&dir).display()
        );
    }
    assert!(
        !lines(&shared.join("logs/ray-pids.jsonl")).is_empty(),
        "the actors log into the shared dir"
    );
    drop(cluster);
}

/// Polls `trials` until it holds at least `n` lines or `child` ends; the count seen.
fn wait_logged(child: &mut std::process::Child, trials: &Path, n: usize) -> usize {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(400) {
        let done = std::fs::read_to_string(trials)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if done >= n || matches!(child.try_wait(), Ok(Some(_))) {
            return done;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    0
}

#[test]
fn a_killed_actor_then_a_killed_raylet_lose_no_trial_and_double_none() {
    let tmp = tempfile::tempdir().unwrap();
    let cluster = LocalCluster::start(&root(), 2, 1).expect("a two-node loopback cluster");
    let addr = cluster.address().to_string();
    let raylets = cluster.raylet_pids().to_vec();
    assert_eq!(raylets.len(), 2, "the head's raylet and the second node's");
    // Scripted-expert trials on Drawer (the smoke preset's task, 2 robots x 8 trials): no
    // training, real episodes. Its own cache folder: the actors' logs are this run's alone.
    let preset = tmp.path().join("fault.toml");
    std::fs::write(
        &preset,
        small_preset("ray-fault-test", 8, r#"["drawer"]"#, 0),
    )
    .unwrap();
    let cache = tmp.path().join("cache");
    let out = tmp.path().join("eval-ray");
    let mut c = bench(&[
        "eval",
        "--policy",
        "policies.examples.scripted_expert:make",
        "--name",
        "expert",
        "--workers",
        "2",
        "--executor",
        "ray",
        "--ray-address",
        &addr,
        "--preset",
    ]);
    c.arg(&preset)
        .arg("--out")
        .arg(&out)
        .env("PYRAMIDBENCH_CACHE", &cache);
    let mut child = c.spawn().unwrap();
    let trials = out.join("trials.jsonl");
    let pids_log = cache.join("logs/ray-pids.jsonl");
    // 1. An actor killed once a trial is in.
    let done = wait_logged(&mut child, &trials, 1);
    assert!(
        (1..16).contains(&done),
        "killed while trials still run ({done})"
    );
    let &(_, actor) = actors_since(&pids_log, 0.0)
        .first()
        .expect("the actors logged their pids");
    // SAFETY: plain kill(2) of a process this test's run started (a Ray actor).
    assert_eq!(unsafe { libc::kill(actor, libc::SIGKILL) }, 0);
    // 2. The second node's raylet killed two trials later: that node is gone for good.
    let done = wait_logged(&mut child, &trials, done + 2);
    assert!(
        done < 16,
        "the raylet killed while trials still run ({done})"
    );
    // SAFETY: plain kill(2) of a raylet of the cluster this test started.
    assert_eq!(unsafe { libc::kill(raylets[1], libc::SIGKILL) }, 0);
    // Before the fix the lost node's actor stayed restarting, its unit with it, and the run
    // hung: bounded here (a healthy run ends within about a minute of the kill).
    let t = Instant::now();
    let mut err_pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut err_pipe, &mut s);
        s
    });
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break Some(st);
        }
        if t.elapsed() > Duration::from_secs(300) {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let stderr = reader.join().unwrap();
    let status = status.unwrap_or_else(|| {
        panic!(
            "the run hung after the raylet kill ({} of 16 trials logged)",
            lines(&trials).len()
        )
    });
    assert!(status.success(), "the run finishes: {stderr}");
    let recs = lines(&trials);
    let faults: Vec<_> = recs.iter().filter(|r| r.get("fault").is_some()).collect();
    assert!(faults.is_empty(), "no trial is a fault: {faults:?}");
    let got = outcomes(&trials); // asserts each key once
    assert_eq!(got.len(), 16, "every trial exactly once (2 robots x 8)");
    assert_eq!(recs.len(), 16, "no line doubled");
    let driver = std::fs::read_to_string(cache.join("logs/ray-driver.log")).unwrap_or_default();
    assert!(
        driver.contains("its node is lost"),
        "the lost node's unit went to another slot ({:.0} s after the raylet kill): {}",
        t.elapsed().as_secs_f64(),
        driver.lines().rev().take(5).collect::<Vec<_>>().join(" | ")
    );
    drop(cluster);
}

#[test]
fn a_bad_shared_dir_is_one_line_naming_the_flag_exit_1_nothing_written() {
    let tmp = tempfile::tempdir().unwrap();
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let addr = format!("127.0.0.1:{port}");
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let missing = tmp.path().join("missing");
    let here = tmp.path().to_path_buf();
    let ray: &[&str] = &["--executor", "ray", "--ray-address", addr.as_str()];
    let cases: [(&[&str], &Path, &str); 4] = [
        (ray, missing.as_path(), "missing"),
        (ray, file.as_path(), "not a directory"),
        (ray, Path::new("/proc"), "not writable"),
        (&[], here.as_path(), "only with --executor ray"),
    ];
    for (i, (flags, dir, says)) in cases.into_iter().enumerate() {
        let out_dir = tmp.path().join(format!("run-{i}"));
        let mut c = bench(&["run", "--method", "uniform", "--preset", "smoke"]);
        c.arg("--out").arg(&out_dir).args(flags);
        c.arg("--shared-dir").arg(dir);
        let out = c.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "one line: {err}");
        assert!(
            lines[0].contains("--shared-dir") && lines[0].contains(says),
            "names the flag and why: {err}"
        );
        assert!(!out_dir.exists(), "nothing written");
    }
}

#[test]
fn a_bad_ray_address_is_one_line_naming_it_exit_1_nothing_written() {
    let tmp = tempfile::tempdir().unwrap();
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let addr = format!("127.0.0.1:{port}");
    for via_env in [false, true] {
        let out_dir = tmp.path().join(format!("run-{via_env}"));
        let mut c = bench(&["run", "--method", "uniform", "--preset", "smoke"]);
        c.arg("--out").arg(&out_dir).args(["--executor", "ray"]);
        if via_env {
            c.env("RAY_ADDRESS", &addr);
        } else {
            c.args(["--ray-address", &addr]);
        }
        let out = c.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "one line: {err}");
        assert!(lines[0].contains(&addr), "names the address: {err}");
        assert!(!out_dir.exists(), "nothing written");
    }
}
