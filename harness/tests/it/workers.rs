//! Worker processes for real: the embedded interpreter is the venv's, a killed worker is
//! replaced and its unit rerun, a unit whose worker dies twice is an error with the reason.
use pyramidbench::workers::ProbeJob;
use pyramidbench::workers::{Pool, PoolOptions};
use std::path::PathBuf;
use std::time::Duration;

fn root() -> PathBuf {
    pyramidbench::paths::project_root().unwrap()
}

fn pool(workers: usize, log: &tempfile::TempDir) -> Pool {
    let mut opts = PoolOptions::new(root(), workers).expect("options");
    opts.exe = Some(PathBuf::from(env!("CARGO_BIN_EXE_bench")));
    opts.log_dir = log.path().to_path_buf();
    Pool::new(opts).expect("pool")
}

#[test]
fn workers_embed_the_venv_interpreter() {
    let log = tempfile::tempdir().unwrap();
    let p = pool(2, &log);
    let mut reports = Vec::new();
    p.run(
        vec![
            ProbeJob {
                hold_ms: 0,
                crash: false
            };
            2
        ],
        |_, r| reports.push(r.expect("probe")),
    )
    .unwrap();
    let venv = pyramidbench::paths::venv_dir(&root())
        .canonicalize()
        .unwrap();
    for r in reports {
        let prefix = PathBuf::from(&r.prefix).canonicalize().unwrap();
        assert_eq!(prefix, venv, "sys.prefix is the venv");
        assert_eq!(
            PathBuf::from(&r.executable),
            pyramidbench::paths::venv_dir(&root()).join("bin/python"),
            "sys.executable is the venv's python"
        );
        assert!(r.version.starts_with("3.11"), "{}", r.version);
        assert!(r.numpy.starts_with("1.26"), "locked numpy, got {}", r.numpy);
    }
}

#[test]
fn a_killed_worker_is_replaced_and_its_unit_rerun() {
    let log = tempfile::tempdir().unwrap();
    let p = pool(2, &log);
    let pids = p.pids();
    let killer = std::thread::spawn(move || {
        // Wait until a worker is busy with its first unit, then kill it mid-unit.
        for _ in 0..200 {
            std::thread::sleep(Duration::from_millis(100));
            let victim = pids.lock().unwrap().iter().flatten().next().copied();
            if let Some(pid) = victim {
                std::thread::sleep(Duration::from_millis(1500));
                // SAFETY: sending a signal to a child process we started.
                unsafe { libc::kill(pid as i32, libc::SIGKILL) };
                return Some(pid);
            }
        }
        None
    });
    let units = vec![
        ProbeJob {
            hold_ms: 4000,
            crash: false
        };
        4
    ];
    let mut ok = 0;
    let mut seen_pids = std::collections::HashSet::new();
    p.run(units, |_, r| {
        let r = r.expect("every unit finishes despite the kill");
        seen_pids.insert(r.pid);
        ok += 1;
    })
    .unwrap();
    let killed = killer.join().unwrap().expect("a worker was killed");
    assert_eq!(ok, 4, "nothing lost, nothing counted twice");
    assert!(
        !seen_pids.contains(&killed),
        "the killed worker reported nothing"
    );
}

#[test]
fn a_unit_that_kills_its_worker_twice_is_an_error_with_the_reason() {
    let log = tempfile::tempdir().unwrap();
    let p = pool(1, &log);
    let mut results = Vec::new();
    p.run(
        vec![
            ProbeJob {
                hold_ms: 0,
                crash: true,
            },
            ProbeJob {
                hold_ms: 0,
                crash: false,
            },
        ],
        |i, r| results.push((i, r)),
    )
    .unwrap();
    results.sort_by_key(|(i, _)| *i);
    let err = results[0].1.as_ref().expect_err("crashing unit fails");
    assert!(
        err.contains("failed 2 times") && err.contains("worker died"),
        "{err}"
    );
    assert!(results[1].1.is_ok(), "the next unit runs on a fresh worker");
}
