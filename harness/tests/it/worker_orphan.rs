//! A worker ends when its parent dies (issue 19, case 8): a real `bench envs check` (one worker
//! running a long unit of real robosuite episodes) is killed with SIGKILL; its worker must be
//! gone within seconds instead of finishing the unit on its own.
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn children(pid: u32) -> Vec<u32> {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return vec![];
    };
    tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("children")).ok())
        .flat_map(|s| {
            s.split_whitespace()
                .filter_map(|p| p.parse().ok())
                .collect::<Vec<u32>>()
        })
        .collect()
}

/// Alive = /proc/PID exists and is not a zombie.
fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => s
            .rsplit_once(") ")
            .is_some_and(|(_, rest)| !rest.starts_with('Z')),
        Err(_) => false,
    }
}

/// Kills the child if the test fails before it does.
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn a_worker_exits_when_bench_is_killed() {
    let bench = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args([
            "envs",
            "check",
            "--tasks",
            "pick_place",
            "--robots",
            "Panda",
            "--episodes",
            "200",
            "--workers",
            "1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("bench runs");
    let mut bench = KillOnDrop(bench);
    let bench = &mut bench.0;
    let t0 = Instant::now();
    let worker = loop {
        let worker = children(bench.id()).into_iter().find(|c| {
            std::fs::read(format!("/proc/{c}/cmdline"))
                .is_ok_and(|b| String::from_utf8_lossy(&b).contains("worker"))
        });
        if let Some(w) = worker {
            break w;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no worker started");
        std::thread::sleep(Duration::from_millis(50));
    };
    // Let the worker get into its unit (Python and the simulator loaded, episodes running).
    std::thread::sleep(Duration::from_secs(8));
    assert!(
        alive(worker),
        "the worker ended before the parent was killed"
    );
    bench.kill().unwrap(); // SIGKILL
    bench.wait().unwrap();
    let t1 = Instant::now();
    while alive(worker) {
        assert!(
            t1.elapsed() < Duration::from_secs(5),
            "worker {worker} still running {:?} after its parent was killed",
            t1.elapsed()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}
