//! Where things live: the project root, its virtual environment, caches and run folders.
use crate::errors::{BenchError, Result};
use std::path::{Path, PathBuf};

/// The command that installs or repairs the project's Python environment.
pub const SETUP_COMMAND: &str = "scripts/setup";

/// The project's root: `PYRAMIDBENCH_ROOT` if set, else the nearest ancestor of the current
/// directory holding `pyproject.toml` and `harness/`, else the folder the binary was built from.
pub fn project_root() -> PathBuf {
    if let Some(r) = std::env::var_os("PYRAMIDBENCH_ROOT") {
        return PathBuf::from(r);
    }
    if let Ok(cwd) = std::env::current_dir() {
        for dir in cwd.ancestors() {
            if is_root(dir) {
                return dir.to_path_buf();
            }
        }
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR"));
    built.parent().unwrap_or(built).to_path_buf()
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

/// Writes `bytes` to `path` atomically: a temporary sibling, fsync, then rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let parent = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(|e| BenchError::io(parent, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp).map_err(|e| BenchError::io(&tmp, e))?;
        f.write_all(bytes).map_err(|e| BenchError::io(&tmp, e))?;
        f.sync_all().map_err(|e| BenchError::io(&tmp, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| BenchError::io(path, e))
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

#[cfg(test)]
mod tests {
    use super::*;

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
