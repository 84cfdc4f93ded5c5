//! The pool: N worker processes fed from one queue, with replacement and one retry; the local
//! [`Executor`].
use super::protocol::{Reply, Request};
use super::Job;
use crate::errors::{BenchError, Result};
use crate::executor::{Executor, Unit, UnitResult};
use std::collections::VecDeque;
use std::io::{BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};

/// Worker count default: the number of cores.
pub fn default_workers() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

#[derive(Debug, Clone)]
pub struct PoolOptions {
    pub workers: usize,
    pub root: PathBuf,
    /// Worker stderr (Python's prints and warnings) is appended to `worker-<i>.log` here.
    pub log_dir: PathBuf,
    /// The binary to re-execute; defaults to the running one.
    pub exe: Option<PathBuf>,
    /// How often a unit whose worker died is tried again.
    pub retries: u32,
}

impl PoolOptions {
    /// Logs and phase files go to `cache/logs/bench-<pid>/`: two `bench` processes of one
    /// checkout (an eval beside a run, tests in parallel) never read each other's worker phase
    /// or log lines as their own. The folders of the [`KEEP_LOG_DIRS`] newest processes are kept.
    pub fn new(root: PathBuf, workers: usize) -> Result<Self> {
        let logs = crate::paths::cache_dir(&root).join("logs");
        prune_log_dirs(&logs, KEEP_LOG_DIRS);
        let log_dir = logs.join(format!("bench-{}", std::process::id()));
        Ok(PoolOptions {
            workers,
            root,
            log_dir,
            exe: None,
            retries: 1,
        })
    }
}

/// How many per-process log folders `cache/logs/` keeps (the newest; a live process's always).
pub const KEEP_LOG_DIRS: usize = 16;

/// Removes the `bench-<pid>` folders under `logs` beyond the `keep` newest whose process is gone.
fn prune_log_dirs(logs: &std::path::Path, keep: usize) {
    let Ok(rd) = std::fs::read_dir(logs) else {
        return;
    };
    let mut dirs: Vec<(std::time::SystemTime, PathBuf, Option<u32>)> = rd
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let pid = name.strip_prefix("bench-")?.parse::<u32>().ok();
            let m = e.metadata().ok().filter(|m| m.is_dir())?;
            Some((m.modified().ok()?, e.path(), pid))
        })
        .collect();
    dirs.sort_by_key(|d| std::cmp::Reverse(d.0));
    for (_, path, pid) in dirs.into_iter().skip(keep) {
        let alive = pid.is_some_and(|p| std::path::Path::new(&format!("/proc/{p}")).exists());
        if !alive {
            let _ = std::fs::remove_dir_all(path);
        }
    }
}

/// Worker processes are started on first use and kept across `run` calls until the pool is
/// dropped, so the stages of a run share warm interpreters.
pub struct Pool {
    opts: PoolOptions,
    pids: Arc<Mutex<Vec<Option<u32>>>>,
    slots: Vec<Arc<Mutex<Option<Proc>>>>,
}

struct Proc {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
}

enum Event {
    Result(usize, UnitResult<serde_json::Value>),
    Fatal(String),
}

impl Pool {
    pub fn new(opts: PoolOptions) -> Result<Self> {
        if opts.workers == 0 {
            return Err(BenchError::invalid("--workers", "must be at least 1"));
        }
        std::fs::create_dir_all(&opts.log_dir).map_err(|e| BenchError::io(&opts.log_dir, e))?;
        let n = opts.workers;
        Ok(Pool {
            opts,
            pids: Arc::new(Mutex::new(vec![None; n])),
            slots: (0..n).map(|_| Arc::new(Mutex::new(None))).collect(),
        })
    }

    pub fn workers(&self) -> usize {
        self.opts.workers
    }

    /// Live worker pids by slot (for tests that kill a worker, and for diagnostics).
    pub fn pids(&self) -> Arc<Mutex<Vec<Option<u32>>>> {
        self.pids.clone()
    }

    /// Runs typed units (see [`crate::executor::run`]); `on_result(index, outcome)` is called on
    /// this thread as each finishes (in completion order).
    pub fn run<J: Job>(
        &self,
        units: Vec<J>,
        on_result: impl FnMut(usize, UnitResult<J::Output>),
    ) -> Result<()> {
        crate::executor::run(self, &units, on_result)
    }
}

impl Executor for Pool {
    fn parallelism(&self) -> usize {
        self.opts.workers
    }

    fn execute(
        &self,
        units: Vec<Unit>,
        on_result: &mut dyn FnMut(usize, UnitResult<serde_json::Value>),
    ) -> Result<()> {
        let total = units.len();
        if total == 0 {
            return Ok(());
        }
        let payloads = Arc::new(units);
        let queue: Arc<Mutex<VecDeque<(usize, u32)>>> =
            Arc::new(Mutex::new((0..total).map(|i| (i, 0)).collect()));
        let (tx, rx) = mpsc::channel::<Event>();
        let n = self.opts.workers.min(total);
        let mut handles = Vec::new();
        for slot in 0..n {
            let (tx, queue, payloads, opts, pids, proc) = (
                tx.clone(),
                queue.clone(),
                payloads.clone(),
                self.opts.clone(),
                self.pids.clone(),
                self.slots[slot].clone(),
            );
            handles.push(std::thread::spawn(move || {
                let mut guard = match proc.lock() {
                    Ok(g) => g,
                    Err(p) => p.into_inner(),
                };
                drive(slot, &opts, &queue, &payloads, &tx, &pids, &mut guard)
            }));
        }
        drop(tx);
        let mut fatal: Option<String> = None;
        for ev in rx {
            match ev {
                Event::Result(i, r) => on_result(i, r),
                Event::Fatal(m) => {
                    fatal.get_or_insert(m);
                    // Stop handing out work; running units finish.
                    if let Ok(mut q) = queue.lock() {
                        q.clear();
                    }
                }
            }
        }
        for h in handles {
            let _ = h.join();
        }
        if let Some(m) = fatal {
            return Err(BenchError::Worker {
                worker: 0,
                reason: m,
            });
        }
        Ok(())
    }
}

fn spawn(slot: usize, opts: &PoolOptions) -> std::result::Result<Proc, String> {
    let exe = match &opts.exe {
        Some(e) => e.clone(),
        None => std::env::current_exe().map_err(|e| format!("cannot find own binary: {e}"))?,
    };
    let log = opts.log_dir.join(format!("worker-{slot}.log"));
    // No phase of a previous worker of this slot is read as this one's.
    let _ = std::fs::remove_file(phase_file(opts, slot));
    let err = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log)
        .map_err(|e| format!("cannot open {}: {e}", log.display()))?;
    let mut child = Command::new(exe)
        .arg("worker")
        .arg("--root")
        .arg(&opts.root)
        .arg("--index")
        .arg(slot.to_string())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::from(err))
        .env(
            super::worker::PARENT_PID_ENV,
            std::process::id().to_string(),
        )
        .env(super::watchdog::PHASE_FILE_ENV, phase_file(opts, slot))
        .spawn()
        .map_err(|e| format!("cannot start worker: {e}"))?;
    let stdin = child.stdin.take().ok_or("no worker stdin")?;
    let stdout = BufReader::new(child.stdout.take().ok_or("no worker stdout")?);
    let mut p = Proc {
        child,
        stdin,
        stdout,
    };
    match read_reply(&mut p.stdout) {
        Some(Reply::Ready { .. }) => Ok(p),
        _ => {
            let status = p.child.wait().ok();
            Err(format!(
                "worker {slot} failed to start ({}): {}",
                status.map(|s| s.to_string()).unwrap_or_default(),
                log_tail(&log)
            ))
        }
    }
}

fn read_reply(r: &mut BufReader<ChildStdout>) -> Option<Reply> {
    read_json_line(r)
}

/// Where worker `slot` writes its phase ([`super::watchdog`]).
fn phase_file(opts: &PoolOptions, slot: usize) -> PathBuf {
    opts.log_dir.join(format!("worker-{slot}.phase"))
}

/// The reply to a unit, waiting at most until the worker's armed deadline plus
/// [`super::watchdog::POOL_GRACE`] (the worker ends itself at its deadline; this is the backstop
/// for one that cannot). `Err(())`: overdue.
fn read_reply_watched(
    p: &mut Proc,
    phase: &std::path::Path,
) -> std::result::Result<Option<Reply>, ()> {
    use std::io::BufRead;
    use std::os::fd::AsRawFd;
    loop {
        if !p.stdout.buffer().is_empty() {
            return Ok(read_reply(&mut p.stdout));
        }
        let mut fds = libc::pollfd {
            fd: p.stdout.get_ref().as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd for the duration of the call.
        let n = unsafe { libc::poll(&mut fds, 1, 1000) };
        if n > 0 {
            // Readable or hung up: a whole reply line (the worker flushes each at once) or EOF.
            let _ = p.stdout.fill_buf();
            return Ok(read_reply(&mut p.stdout));
        }
        if n < 0 && std::io::Error::last_os_error().kind() != std::io::ErrorKind::Interrupted {
            return Ok(read_reply(&mut p.stdout));
        }
        if super::watchdog::read_phase(phase).is_some_and(|ph| super::watchdog::overdue(&ph)) {
            return Err(());
        }
    }
}

/// The last meaningful line a worker wrote to its log after byte `from` (during one unit): its
/// error, not a library's informational line.
fn log_since(path: &std::path::Path, from: u64) -> String {
    let bytes = std::fs::read(path).unwrap_or_default();
    let start = (from as usize).min(bytes.len());
    let text = String::from_utf8_lossy(&bytes[start..]);
    text.lines()
        .rev()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.contains("WARNING") && !l.contains(" INFO"))
        .unwrap_or("no output")
        .chars()
        .take(300)
        .collect()
}

/// The next non-blank line of `r` parsed as JSON; None at end of stream, on a read error or on a
/// line that does not parse (the caller treats all three as a lost peer).
pub(crate) fn read_json_line<T: serde::de::DeserializeOwned>(
    r: &mut impl std::io::BufRead,
) -> Option<T> {
    let mut line = String::new();
    loop {
        line.clear();
        match r.read_line(&mut line) {
            Ok(0) | Err(_) => return None,
            Ok(_) if line.trim().is_empty() => continue,
            Ok(_) => return serde_json::from_str(&line).ok(),
        }
    }
}

/// The last meaningful line a worker (or the Ray driver) wrote to its log (its error, usually).
pub(crate) fn log_tail(path: &std::path::Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .rev()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.contains("WARNING"))
        .unwrap_or("no output")
        .chars()
        .take(300)
        .collect()
}

fn drive(
    slot: usize,
    opts: &PoolOptions,
    queue: &Mutex<VecDeque<(usize, u32)>>,
    payloads: &[Unit],
    tx: &mpsc::Sender<Event>,
    pids: &Mutex<Vec<Option<u32>>>,
    proc: &mut Option<Proc>,
) {
    let mut start_failures = 0;
    loop {
        let next = queue.lock().ok().and_then(|mut q| q.pop_front());
        let Some((idx, attempts)) = next else { break };
        if proc.is_none() {
            match spawn(slot, opts) {
                Ok(p) => {
                    if let Ok(mut v) = pids.lock() {
                        v[slot] = Some(p.child.id());
                    }
                    start_failures = 0;
                    *proc = Some(p);
                }
                Err(m) => {
                    start_failures += 1;
                    if let Ok(mut q) = queue.lock() {
                        q.push_front((idx, attempts));
                    }
                    if start_failures >= 2 {
                        let _ = tx.send(Event::Fatal(m));
                        return;
                    }
                    continue;
                }
            }
        }
        let Some(p) = proc.as_mut() else { continue };
        let log = opts.log_dir.join(format!("worker-{slot}.log"));
        let log_from = std::fs::metadata(&log).map(|m| m.len()).unwrap_or(0);
        let phase = phase_file(opts, slot);
        let req = Request::Run {
            id: idx as u64,
            kind: payloads[idx].kind.clone(),
            payload: payloads[idx].payload.clone(),
        };
        let sent = serde_json::to_string(&req)
            .map_err(|e| e.to_string())
            .and_then(|l| {
                writeln!(p.stdin, "{l}")
                    .and_then(|_| p.stdin.flush())
                    .map_err(|e| e.to_string())
            });
        let (reply, overdue) = if sent.is_ok() {
            match read_reply_watched(p, &phase) {
                Ok(r) => (r, false),
                Err(()) => (None, true),
            }
        } else {
            (None, false)
        };
        match reply {
            Some(Reply::Done { output, .. }) => {
                let _ = tx.send(Event::Result(idx, Ok(output)));
            }
            Some(Reply::Failed { reason, .. }) => {
                let _ = tx.send(Event::Result(idx, Err(reason)));
            }
            Some(Reply::Ready { .. }) | None => {
                // The worker died, spoke nonsense or passed its deadline: replace it; retry
                // the unit once unless the death was the outside policy's or a deadline's.
                let mut dead = proc.take().expect("worker present");
                let _ = dead.child.kill();
                let status = dead.child.wait().ok();
                if let Ok(mut v) = pids.lock() {
                    v[slot] = None;
                }
                let mut ph = super::watchdog::read_phase(&phase);
                if overdue {
                    if let Some(ph) = ph.as_mut() {
                        ph.expired = true;
                    }
                }
                let (why, retry) = super::watchdog::classify(
                    ph.as_ref(),
                    &status.map(|s| s.to_string()).unwrap_or_default(),
                    &log_since(&log, log_from),
                );
                if !retry {
                    let _ = tx.send(Event::Result(idx, Err(why)));
                } else if attempts < opts.retries {
                    if let Ok(mut q) = queue.lock() {
                        q.push_front((idx, attempts + 1));
                    }
                } else {
                    let _ = tx.send(Event::Result(
                        idx,
                        Err(format!("failed {} times; last: {why}", attempts + 1)),
                    ));
                }
            }
        }
    }
}

fn shutdown(slot: usize, proc: Proc, pids: &Mutex<Vec<Option<u32>>>) {
    let Proc {
        mut child,
        mut stdin,
        ..
    } = proc;
    if let Ok(l) = serde_json::to_string(&Request::Shutdown) {
        let _ = writeln!(stdin, "{l}");
    }
    drop(stdin);
    let _ = child.wait();
    if let Ok(mut v) = pids.lock() {
        v[slot] = None;
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        for (slot, s) in self.slots.iter().enumerate() {
            let taken = match s.lock() {
                Ok(mut g) => g.take(),
                Err(p) => p.into_inner().take(),
            };
            if let Some(p) = taken {
                shutdown(slot, p, &self.pids);
            }
        }
    }
}

impl Pool {
    /// Starts every worker now (one short probe each), so later timings exclude start-up.
    pub fn warm(&self) -> Result<()> {
        let units: Vec<super::ProbeJob> = (0..self.opts.workers)
            .map(|_| super::ProbeJob {
                hold_ms: 200,
                crash: false,
            })
            .collect();
        let mut failed = None;
        self.run(units, |_, r| {
            if let Err(e) = r {
                failed.get_or_insert(e);
            }
        })?;
        match failed {
            Some(e) => Err(BenchError::Worker {
                worker: 0,
                reason: e,
            }),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, SystemTime};

    #[test]
    fn log_folders_are_per_process_and_only_the_newest_dead_ones_are_kept() {
        let tmp = tempfile::tempdir().unwrap();
        let logs = tmp.path().join("logs");
        let t0 = SystemTime::now() - Duration::from_secs(10_000);
        // 20 folders of processes that cannot exist (above Linux's pid limit), oldest first, and
        // this process's own folder, older than all of them.
        let make = |name: String, age: u64| {
            let d = logs.join(name);
            std::fs::create_dir_all(&d).unwrap();
            std::fs::File::open(&d)
                .unwrap()
                .set_modified(t0 + Duration::from_secs(age))
                .unwrap();
        };
        for i in 0..20u64 {
            make(format!("bench-{}", 4_200_000_000u64 + i), 100 + i);
        }
        make(format!("bench-{}", std::process::id()), 0);
        std::fs::create_dir_all(logs.join("not-a-bench-folder")).unwrap();
        prune_log_dirs(&logs, 16);
        let mut left: Vec<String> = std::fs::read_dir(&logs)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left.len(), 18, "{left:?}");
        assert!(left.contains(&format!("bench-{}", std::process::id())));
        assert!(left.contains(&"not-a-bench-folder".to_string()));
        for i in 0..4u64 {
            assert!(
                !left.contains(&format!("bench-{}", 4_200_000_000u64 + i)),
                "{left:?}"
            );
        }
        let o = PoolOptions::new(tmp.path().to_path_buf(), 1).unwrap();
        assert!(o
            .log_dir
            .ends_with(format!("logs/bench-{}", std::process::id())));
    }
}
