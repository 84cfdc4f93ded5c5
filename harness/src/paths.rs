//! Where things live: the project root, its virtual environment, caches and run folders.
use crate::errors::{BenchError, Result};
use std::path::{Path, PathBuf};

/// The command that installs or repairs the project's Python environment.
pub const SETUP_COMMAND: &str = "scripts/setup";

/// The project's root: `PYRAMIDBENCH_ROOT` if set (checked to be a checkout), else the nearest
/// ancestor of the current directory that is one (`pyproject.toml` and `harness/`), else the
/// checkout the running binary sits in (`<root>/target/release/bench`: the binary itself says
/// which checkout it belongs to, whatever folder it is started from). Anything else is refused
/// with a line naming `PYRAMIDBENCH_ROOT`: never a silent fall-back to some other checkout.
pub fn project_root() -> Result<PathBuf> {
    let exe = invoked_exe().or_else(|| std::env::current_exe().ok());
    find_root(
        std::env::var_os("PYRAMIDBENCH_ROOT").map(PathBuf::from),
        std::env::current_dir().ok(),
        exe,
    )
}

/// The binary by the path it was started with (`argv[0]`, made absolute, symlinks kept), when
/// that is a path: a checkout whose `target/` is a symlink into another checkout is still the
/// checkout the user named (`current_exe` resolves symlinks, so it would be the other one).
fn invoked_exe() -> Option<PathBuf> {
    let arg0 = PathBuf::from(std::env::args_os().next()?);
    if arg0.components().count() < 2 {
        return None; // found on PATH
    }
    if arg0.is_absolute() {
        Some(arg0)
    } else {
        Some(std::env::current_dir().ok()?.join(arg0))
    }
}

fn find_root(env: Option<PathBuf>, cwd: Option<PathBuf>, exe: Option<PathBuf>) -> Result<PathBuf> {
    if let Some(r) = env {
        if is_root(&r) {
            return Ok(r);
        }
        return Err(BenchError::invalid(
            "PYRAMIDBENCH_ROOT",
            format!(
                "{} is not a PyramidBench checkout (no pyproject.toml and harness/)",
                r.display()
            ),
        ));
    }
    for start in [cwd.as_deref(), exe.as_deref().and_then(Path::parent)]
        .into_iter()
        .flatten()
    {
        if let Some(dir) = start.ancestors().find(|d| is_root(d)) {
            return Ok(dir.to_path_buf());
        }
    }
    Err(BenchError::invalid(
        "project root",
        format!(
            "neither {} nor the folder of the bench binary lies inside a PyramidBench checkout; \
             run it from one or set PYRAMIDBENCH_ROOT",
            cwd.map(|c| c.display().to_string())
                .unwrap_or_else(|| "the current directory".into())
        ),
    ))
}

fn is_root(dir: &Path) -> bool {
    dir.join("pyproject.toml").is_file() && dir.join("harness").is_dir()
}

/// The virtual environment: `PYRAMIDBENCH_VENV` if set, else `<root>/.venv`.
pub fn venv_dir(root: &Path) -> PathBuf {
    match std::env::var_os("PYRAMIDBENCH_VENV") {
        Some(v) => PathBuf::from(v),
        None => root.join(".venv"),
    }
}

/// The venv's python executable, checked to exist and to be no older than the lock file.
pub fn venv_python(root: &Path) -> Result<PathBuf> {
    let venv = venv_dir(root);
    let python = venv.join("bin").join("python");
    if !python.exists() {
        return Err(BenchError::PythonEnvMissing {
            venv,
            reason: "no bin/python".into(),
            fix: SETUP_COMMAND,
        });
    }
    let stamp = venv.join(".pyramidbench-lock");
    let lock = root.join("uv.lock");
    if let (Ok(want), Ok(have)) = (std::fs::read(&lock), std::fs::read(&stamp)) {
        if want != have {
            return Err(BenchError::PythonEnvMissing {
                venv,
                reason: "installed from an older uv.lock".into(),
                fix: SETUP_COMMAND,
            });
        }
    } else if lock.exists() {
        return Err(BenchError::PythonEnvMissing {
            venv,
            reason: "not installed by the setup script (no lock stamp)".into(),
            fix: SETUP_COMMAND,
        });
    }
    Ok(python)
}

/// Cache folder for corpora, quality scores and trained policies: `PYRAMIDBENCH_CACHE` or
/// `<root>/cache`.
pub fn cache_dir(root: &Path) -> PathBuf {
    match std::env::var_os("PYRAMIDBENCH_CACHE") {
        Some(v) => PathBuf::from(v),
        None => root.join("cache"),
    }
}

/// The temporary sibling `.NAME.tmp-PID` a write-then-rename of `path` writes first (`fallback`
/// names a path without a file name); its parent folder is created.
pub fn temp_sibling(path: &Path, fallback: &str) -> Result<PathBuf> {
    let parent = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| BenchError::io(parent, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| fallback.into());
    Ok(parent.join(format!(".{name}.tmp-{}", std::process::id())))
}

/// Writes `bytes` to `path` atomically: a temporary sibling, fsync, then rename. A write that
/// fails (a full disk) removes its temporary file and names `path`; `path` keeps its old bytes.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let tmp = temp_sibling(path, "out")?;
    let written = std::fs::File::create(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        f.sync_all()
    });
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(BenchError::io(path, e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        BenchError::io(path, e)
    })
}

/// `git rev-parse HEAD` of the project, with `-dirty` when the tree has changes; "unknown"
/// outside a git checkout.
pub fn git_rev(root: &Path) -> String {
    let out = |args: &[&str]| {
        std::process::Command::new("git")
            .arg("-C")
            .arg(root)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match out(&["rev-parse", "HEAD"]) {
        Some(rev) if !rev.is_empty() => {
            let dirty = out(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{rev}-dirty")
            } else {
                rev
            }
        }
        _ => "unknown".into(),
    }
}

/// Whether a process with this pid exists (`kill(pid, 0)`; EPERM counts as alive).
pub fn pid_alive(pid: i32) -> bool {
    if pid <= 0 {
        return false;
    }
    // SAFETY: signal 0 only checks for existence.
    let rc = unsafe { libc::kill(pid, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

/// The writer's pid of a temporary name (`*.tmp-<pid>`, `.NAME.tmp-<pid>`), if it is one.
fn temp_owner(name: &str) -> Option<i32> {
    let (_, pid) = name.rsplit_once(".tmp-")?;
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Removes the temporary files and folders (`*.tmp-<pid>`) under `dir` (to `depth` levels)
/// whose writer is dead: what a kill or a full disk left behind. A live writer's, ours
/// included, stays: it may still rename it. Returns the paths removed.
pub fn clean_dead_temps(dir: &Path, depth: usize) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return removed;
    };
    for e in entries.flatten() {
        let path = e.path();
        let Ok(kind) = e.file_type() else { continue };
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = temp_owner(&name) {
            if !pid_alive(pid) {
                let gone = if kind.is_dir() {
                    std::fs::remove_dir_all(&path)
                } else {
                    std::fs::remove_file(&path)
                };
                if gone.is_ok() {
                    removed.push(path);
                }
            }
            continue;
        }
        if kind.is_dir() && depth > 1 {
            removed.extend(clean_dead_temps(&path, depth - 1));
        }
    }
    removed
}

/// The lock file of a run folder.
pub const LOCK_FILE: &str = ".lock";

/// How long a contended [`DirLock`] is retried before it is refused (see [`DirLock::acquire`]).
pub const LOCK_GRACE: std::time::Duration = std::time::Duration::from_secs(3);

/// An exclusive `flock` on `DIR/.lock`, held while the value lives. The kernel drops it when the
/// holder exits however it dies (kill -9 included), so a lock left by a dead process is simply
/// taken over; the file only carries the holder's pid for the message.
#[derive(Debug)]
pub struct DirLock {
    _file: std::fs::File,
    path: PathBuf,
}

impl DirLock {
    /// Takes the lock of `dir` (created if missing) or, still held after [`LOCK_GRACE`],
    /// refuses with a one-line error naming the folder and the pid holding it; once taken,
    /// removes the temporary files of dead processes under `dir` ([`clean_dead_temps`]).
    pub fn acquire(dir: &Path) -> Result<DirLock> {
        use std::io::{Read, Seek, Write};
        use std::os::unix::io::AsRawFd;
        std::fs::create_dir_all(dir).map_err(|e| BenchError::io(dir, e))?;
        let path = dir.join(LOCK_FILE);
        let io = |e| BenchError::io(&path, e);
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .map_err(io)?;
        // A lock just released can still look held for an instant: a child forked by this
        // process (a worker, a test's subprocess) holds a copy of the descriptor until its exec
        // closes it (O_CLOEXEC). Contention is therefore retried for LOCK_GRACE before refusing.
        let t0 = std::time::Instant::now();
        let mut rc;
        loop {
            // SAFETY: flock on a descriptor this function owns.
            rc = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
            if rc == 0 || t0.elapsed() >= LOCK_GRACE {
                break;
            }
            let err = std::io::Error::last_os_error();
            if err.kind() != std::io::ErrorKind::WouldBlock {
                return Err(io(err));
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        if rc != 0 {
            let err = std::io::Error::last_os_error();
            if err.kind() != std::io::ErrorKind::WouldBlock {
                return Err(io(err));
            }
            let mut pid = String::new();
            let _ = f.read_to_string(&mut pid);
            let pid = pid.trim();
            let by = if pid.is_empty() {
                String::new()
            } else {
                format!(" (pid {pid})")
            };
            return Err(BenchError::invalid(
                "--out",
                format!(
                    "{} is in use by another bench process{by}; wait for it to finish or pass another --out",
                    dir.display()
                ),
            ));
        }
        f.set_len(0).map_err(io)?;
        f.rewind().map_err(io)?;
        writeln!(f, "{}", std::process::id()).map_err(io)?;
        // Holding the lock, clean what dead holders left half-written (a kill, a full disk).
        clean_dead_temps(dir, 4);
        Ok(DirLock { _file: f, path })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// An exclusive `flock` on a file, waited for (a shared file's read-modify-write such as
/// `imports.json`, or a cache entry being built). Released when the value drops or the holder
/// dies however it dies; the file carries the holder's pid for a waiter's message.
#[derive(Debug)]
pub struct FileLock {
    _file: std::fs::File,
}

impl FileLock {
    pub fn wait(path: &Path) -> Result<FileLock> {
        Self::wait_noting(path, |_| {})
    }

    /// Like [`FileLock::wait`]; when another process holds the lock, `on_busy` is told who
    /// (`pid N`, or `another process`) once before waiting.
    pub fn wait_noting(path: &Path, on_busy: impl FnOnce(String)) -> Result<FileLock> {
        use std::io::{Read, Seek, Write};
        use std::os::unix::io::AsRawFd;
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| BenchError::io(parent, e))?;
        }
        let io = |e| BenchError::io(path, e);
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(path)
            .map_err(io)?;
        let flock = |op| {
            // SAFETY: flock on a descriptor this function owns.
            let rc = unsafe { libc::flock(f.as_raw_fd(), op) };
            if rc == 0 {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        };
        match flock(libc::LOCK_EX | libc::LOCK_NB) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                let mut pid = String::new();
                let _ = (&f).read_to_string(&mut pid);
                let pid = pid.trim();
                on_busy(if pid.is_empty() {
                    "another process".into()
                } else {
                    format!("pid {pid}")
                });
                loop {
                    match flock(libc::LOCK_EX) {
                        Ok(()) => break,
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                        Err(e) => return Err(io(e)),
                    }
                }
            }
            Err(e) => return Err(io(e)),
        }
        f.set_len(0).map_err(io)?;
        f.rewind().map_err(io)?;
        writeln!(f, "{}", std::process::id()).map_err(io)?;
        Ok(FileLock { _file: f })
    }
}

impl FileLock {
    /// A shared `flock` on `path`, waited for: held by every process that reads what the lock
    /// guards (a cache entry a run trains on), so that a writer can tell it is in use
    /// ([`FileLock::try_exclusive`]). Readers write nothing into the file.
    pub fn shared(path: &Path) -> Result<FileLock> {
        let f = open_lock_file(path)?;
        loop {
            match flock_fd(&f, libc::LOCK_SH) {
                Ok(()) => return Ok(FileLock { _file: f }),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(BenchError::io(path, e)),
            }
        }
    }

    /// The exclusive `flock` on `path` if nobody holds it (shared or exclusive) within
    /// [`LOCK_GRACE`] (the grace covers a just-released lock whose descriptor a forked child
    /// still holds until its exec); `None` when it stays held.
    pub fn try_exclusive(path: &Path) -> Result<Option<FileLock>> {
        use std::io::{Seek, Write};
        let mut f = open_lock_file(path)?;
        let t0 = std::time::Instant::now();
        loop {
            match flock_fd(&f, libc::LOCK_EX | libc::LOCK_NB) {
                Ok(()) => break,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    if t0.elapsed() >= LOCK_GRACE {
                        return Ok(None);
                    }
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
                Err(e) => return Err(BenchError::io(path, e)),
            }
        }
        let io = |e| BenchError::io(path, e);
        f.set_len(0).map_err(io)?;
        f.rewind().map_err(io)?;
        writeln!(f, "{}", std::process::id()).map_err(io)?;
        Ok(Some(FileLock { _file: f }))
    }
}

fn open_lock_file(path: &Path) -> Result<std::fs::File> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| BenchError::io(parent, e))?;
    }
    std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .read(true)
        .write(true)
        .open(path)
        .map_err(|e| BenchError::io(path, e))
}

fn flock_fd(f: &std::fs::File, op: libc::c_int) -> std::io::Result<()> {
    use std::os::unix::io::AsRawFd;
    // SAFETY: flock on a descriptor the caller owns.
    if unsafe { libc::flock(f.as_raw_fd(), op) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_a_run_folder_is_refused_naming_the_holder() {
        let d = tempfile::tempdir().unwrap();
        let held = DirLock::acquire(d.path()).unwrap();
        // A second open file description contends exactly as another process would.
        let e = DirLock::acquire(d.path()).unwrap_err().to_string();
        assert!(e.contains("in use by another bench process"), "{e}");
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        assert!(!e.contains('\n'));
        drop(held);
        // Freed at once; the grace period covers the instant another test's fork holds a copy
        // of the descriptor before its exec closes it (O_CLOEXEC).
        DirLock::acquire(d.path()).unwrap();
    }

    #[test]
    fn a_lock_held_by_another_process_refuses_and_is_taken_over_once_it_dies() {
        let d = tempfile::tempdir().unwrap();
        let lock = d.path().join(LOCK_FILE);
        std::fs::write(&lock, "999999\n").unwrap();
        // A real second process holds the flock (util-linux flock), then is killed.
        let mut child = std::process::Command::new("flock")
            .arg("-o")
            .arg(&lock)
            .args(["sleep", "30"])
            .spawn()
            .expect("flock(1) available");
        let t0 = std::time::Instant::now();
        loop {
            match DirLock::acquire(d.path()) {
                Err(e) => {
                    assert!(e.to_string().contains("in use"), "{e}");
                    break;
                }
                Ok(l) => {
                    drop(l);
                    assert!(t0.elapsed().as_secs() < 10, "child never took the lock");
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
            }
        }
        child.kill().unwrap();
        child.wait().unwrap();
        // The holder died without cleaning up: its lock file stays but the lock is free.
        let l = DirLock::acquire(d.path()).unwrap();
        assert_eq!(
            std::fs::read_to_string(l.path()).unwrap().trim(),
            std::process::id().to_string()
        );
    }

    #[test]
    fn the_root_is_found_from_the_directory_or_the_binary_or_refused_naming_the_variable() {
        let d = tempfile::tempdir().unwrap();
        let ck = d.path().join("ck");
        std::fs::create_dir_all(ck.join("harness/src")).unwrap();
        std::fs::create_dir_all(ck.join("target/release")).unwrap();
        std::fs::write(ck.join("pyproject.toml"), "").unwrap();
        let outside = d.path().join("elsewhere");
        std::fs::create_dir_all(&outside).unwrap();
        let exe_in = ck.join("target/release/bench");
        let exe_out = outside.join("bench");
        // From a sub-folder of the checkout.
        let r = find_root(None, Some(ck.join("harness/src")), Some(exe_out.clone())).unwrap();
        assert_eq!(r, ck);
        // From outside, with the binary inside the checkout's target/.
        let r = find_root(None, Some(outside.clone()), Some(exe_in)).unwrap();
        assert_eq!(r, ck);
        // From outside with a binary outside too: refused, naming the variable.
        let e = find_root(None, Some(outside.clone()), Some(exe_out.clone()))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("PYRAMIDBENCH_ROOT") && e.contains("elsewhere"),
            "{e}"
        );
        // The variable wins, and is checked.
        assert_eq!(
            find_root(Some(ck.clone()), Some(outside.clone()), None).unwrap(),
            ck
        );
        let e = find_root(Some(outside.clone()), None, None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("PYRAMIDBENCH_ROOT") && e.contains("not a PyramidBench checkout"),
            "{e}"
        );
    }

    #[test]
    fn temps_of_dead_processes_go_and_live_ones_stay() {
        let d = tempfile::tempdir().unwrap();
        // A real pid that is dead: a child that has exited and been reaped.
        let mut c = std::process::Command::new("true").spawn().unwrap();
        let dead = c.id();
        c.wait().unwrap();
        assert!(!pid_alive(dead as i32));
        let me = std::process::id();
        let p = d.path();
        std::fs::create_dir_all(p.join("policies/uniform-seed0")).unwrap();
        let dead_file = p.join(format!(".summary.json.tmp-{dead}"));
        let dead_deep = p.join(format!("policies/uniform-seed0/.policy.pt.tmp-{dead}"));
        let dead_dir = p.join(format!("ds.tmp-{dead}"));
        let live = p.join(format!(".trials.jsonl.tmp-{me}"));
        let other = p.join("notes.tmp-abc");
        for f in [&dead_file, &dead_deep, &live, &other] {
            std::fs::write(f, b"partial").unwrap();
        }
        std::fs::create_dir_all(dead_dir.join("meta")).unwrap();
        let lock = DirLock::acquire(p).unwrap();
        assert!(!dead_file.exists() && !dead_deep.exists() && !dead_dir.exists());
        assert!(live.exists() && other.exists());
        assert!(p.join("policies/uniform-seed0").is_dir());
        drop(lock);
    }

    #[test]
    fn a_waiting_lock_hears_the_holder_then_gets_it_once_released() {
        let d = tempfile::tempdir().unwrap();
        let path = d.path().join("entry.lock");
        // Free: taken at once, nobody is named.
        drop(FileLock::wait_noting(&path, |h| panic!("free lock reported busy ({h})")).unwrap());
        let held = FileLock::wait(&path).unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let waiter = std::thread::spawn({
            let path = path.clone();
            move || {
                let _l = FileLock::wait_noting(&path, |h| tx.send(h).unwrap()).unwrap();
                // Taken: the file now names the new holder.
                std::fs::read_to_string(&path).unwrap().trim().to_string()
            }
        });
        let holder = rx
            .recv_timeout(std::time::Duration::from_secs(5))
            .expect("the waiter is told the lock is busy");
        assert_eq!(holder, format!("pid {}", std::process::id()));
        assert!(!waiter.is_finished(), "it waits while the lock is held");
        drop(held);
        assert_eq!(waiter.join().unwrap(), std::process::id().to_string());
    }

    #[test]
    fn write_atomic_replaces_whole_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a/b.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let left: Vec<_> = std::fs::read_dir(p.parent().unwrap()).unwrap().collect();
        assert_eq!(left.len(), 1, "no temporary file left behind");
    }
}
