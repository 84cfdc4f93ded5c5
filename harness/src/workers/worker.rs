//! The worker side: `bench worker --root DIR --index I`.
use super::protocol::{Reply, Request};
use super::{ProbeJob, WorkerContext};
use crate::errors::{BenchError, Result};
use crate::executor::Registry;
use std::io::{BufRead, Write};
use std::os::fd::FromRawFd;
use std::path::PathBuf;

/// The pid of the process that started this worker, set by the pool in the worker's environment.
pub const PARENT_PID_ENV: &str = "PYRAMIDBENCH_PARENT_PID";

/// Ends this worker as soon as the process that started it is gone (a kill -9 of `bench` must
/// not leave a worker training and writing `policy.pt` on its own). A watch thread compares
/// `getppid()` with the pool's pid every 200 ms: an orphan is reparented, so the two differ.
/// (`PR_SET_PDEATHSIG` is no fit here: it fires when the *thread* that forked exits, and the
/// pool spawns workers from per-batch threads while the workers outlive them.)
fn exit_with_parent(index: usize) {
    // SAFETY: getppid has no preconditions.
    let now = unsafe { libc::getppid() };
    let parent = std::env::var(PARENT_PID_ENV)
        .ok()
        .and_then(|s| s.parse::<i32>().ok())
        .unwrap_or(now);
    // Not inherited by whatever this worker starts (still one thread: no concurrent getenv).
    std::env::remove_var(PARENT_PID_ENV);
    let watch = move || loop {
        // SAFETY: as above; _exit skips destructors and atexit handlers of a dying orphan.
        if unsafe { libc::getppid() } != parent {
            eprintln!("worker {index}: parent {parent} is gone; exiting");
            unsafe { libc::_exit(1) };
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    };
    if std::thread::Builder::new()
        .name("parent-watch".into())
        .spawn(watch)
        .is_err()
    {
        eprintln!("worker {index}: cannot start the parent watch");
    }
}

/// Runs the worker loop until stdin closes or a shutdown request arrives, running each unit
/// through `registry` (plus the pool's own [`ProbeJob`]).
pub fn worker_main(root: PathBuf, index: usize, registry: Registry) -> Result<()> {
    let registry = registry.with::<ProbeJob>();
    // One BLAS thread per worker, as torch gets one thread: the workers are the parallelism,
    // and numpy's OpenBLAS (the MLP policy's evaluation forward) would otherwise start a thread
    // per core that contends with the other workers. Set before Python (and numpy) start, while
    // this process has one thread.
    if std::env::var_os("OPENBLAS_NUM_THREADS").is_none() {
        std::env::set_var("OPENBLAS_NUM_THREADS", "1");
    }
    // The protocol keeps the original stdout; everything else printing to fd 1 (Python, C
    // libraries) goes to stderr from now on.
    // SAFETY: plain descriptor duplication before any other thread or Python exists.
    let proto_fd = unsafe {
        let fd = libc::dup(1);
        if fd < 0 || libc::dup2(2, 1) < 0 {
            return Err(BenchError::Worker {
                worker: index,
                reason: "cannot set up the protocol pipe".into(),
            });
        }
        fd
    };
    exit_with_parent(index);
    super::watchdog::start(index);
    // SAFETY: proto_fd is a fresh descriptor owned by this File from here on.
    let mut out = std::io::BufWriter::new(unsafe { std::fs::File::from_raw_fd(proto_fd) });
    let send = |out: &mut std::io::BufWriter<std::fs::File>, r: &Reply| -> Result<()> {
        let line = serde_json::to_string(r).map_err(|e| BenchError::Worker {
            worker: index,
            reason: e.to_string(),
        })?;
        writeln!(out, "{line}")
            .and_then(|_| out.flush())
            .map_err(|e| BenchError::Worker {
                worker: index,
                reason: format!("protocol pipe closed: {e}"),
            })
    };
    crate::python::start(&root)?;
    let mut ctx = WorkerContext::new(root, index);
    send(
        &mut out,
        &Reply::Ready {
            pid: std::process::id(),
        },
    )?;
    let stdin = std::io::stdin();
    for line in stdin.lock().lines() {
        let line = line.map_err(|e| BenchError::Worker {
            worker: index,
            reason: format!("reading stdin: {e}"),
        })?;
        if line.trim().is_empty() {
            continue;
        }
        let req: Request = serde_json::from_str(&line).map_err(|e| BenchError::Worker {
            worker: index,
            reason: format!("bad request: {e}"),
        })?;
        match req {
            Request::Shutdown => break,
            Request::Run { id, kind, payload } => {
                let reply = match registry.dispatch(&kind, payload, &mut ctx) {
                    Ok(output) => Reply::Done { id, output },
                    Err(reason) => Reply::Failed { id, reason },
                };
                super::watchdog::disarm();
                send(&mut out, &reply)?;
            }
        }
    }
    Ok(())
}
