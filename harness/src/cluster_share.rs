//! `--shared-dir DIR`: the files units read and write go through a folder every node mounts.
//!
//! The driver's own cache and run folder stay where they are and stay the record; a node never
//! sees their paths. Before a batch of units goes out, every path a unit names under a
//! travelling prefix (the cache, the run folder) is rewritten to its mirror under
//! `DIR/mirror/<the local absolute path>` and the driver mirrors the local file or folder there
//! ([`SharedDir::stage_in`]); when a unit's outcome comes back, the paths it and its outcome name
//! are mirrored back to the local side ([`SharedDir::stage_out`]) before the outcome is handed on,
//! with its paths rewritten back to the local ones. Mirroring makes the destination equal the
//! source: files whose size or modification time differ are copied (to a temporary sibling,
//! then renamed, the time kept), files missing at the source are removed at the destination;
//! temporary files (`*.tmp-<pid>`) are neither copied nor removed. One driver uses a shared dir
//! at a time (`DIR/.lock`, held while the executor lives).
use crate::errors::{BenchError, Result};
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The flag, for errors.
pub const FLAG: &str = "--shared-dir";
/// Where local paths are mirrored inside the shared dir.
pub const MIRROR: &str = "mirror";

/// A shared folder and the local prefixes whose files travel through it.
#[derive(Debug, Clone)]
pub struct SharedDir {
    dir: PathBuf,
    travel: Vec<PathBuf>,
}

/// A path a unit names: its local form and its mirror in the shared dir.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Named {
    pub local: PathBuf,
    pub shared: PathBuf,
}

fn bad(dir: &Path, why: impl std::fmt::Display) -> BenchError {
    BenchError::invalid(FLAG, format!("{}: {why}", dir.display()))
}

impl SharedDir {
    /// Checks that `dir` exists, is a folder and is writable (a probe file is created and
    /// removed); one line naming the flag and the folder otherwise.
    pub fn open(dir: &Path) -> Result<SharedDir> {
        let meta = std::fs::metadata(dir).map_err(|e| bad(dir, e))?;
        if !meta.is_dir() {
            return Err(bad(dir, "not a directory"));
        }
        let dir = dir.canonicalize().map_err(|e| bad(dir, e))?;
        let probe = dir.join(format!(".probe.tmp-{}", std::process::id()));
        std::fs::write(&probe, b"").map_err(|e| bad(&dir, format!("not writable ({e})")))?;
        let _ = std::fs::remove_file(&probe);
        Ok(SharedDir {
            dir,
            travel: Vec::new(),
        })
    }

    /// Files under `local` (the cache, a run folder) travel through the shared dir.
    pub fn travel(&mut self, local: &Path) -> Result<()> {
        let abs = std::path::absolute(local).map_err(|e| BenchError::io(local, e))?;
        if !self.travel.contains(&abs) {
            self.travel.push(abs);
        }
        Ok(())
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where the actors' logs go (`ray-worker-<slot>.log`, `ray-pids.jsonl`): the driver reads
    /// them there.
    pub fn log_dir(&self) -> PathBuf {
        self.dir.join("logs")
    }

    fn mirror_root(&self) -> PathBuf {
        self.dir.join(MIRROR)
    }

    /// The mirror of a local absolute path, when it is under a travelling prefix (and not in
    /// the shared dir already).
    pub fn shared_path(&self, local: &Path) -> Option<PathBuf> {
        if !local.is_absolute() || local.starts_with(&self.dir) {
            return None;
        }
        if !self.travel.iter().any(|t| local.starts_with(t)) {
            return None;
        }
        let rel = local.strip_prefix("/").ok()?;
        Some(self.mirror_root().join(rel))
    }

    /// The local path a mirror stands for.
    pub fn local_path(&self, shared: &Path) -> Option<PathBuf> {
        let rel = shared.strip_prefix(self.mirror_root()).ok()?;
        Some(Path::new("/").join(rel))
    }

    /// `v` with every travelling local path replaced by its mirror; the paths found are added
    /// to `named`.
    pub fn to_shared(&self, v: &Value, named: &mut BTreeSet<Named>) -> Value {
        rewrite(v, &mut |s| {
            let local = Path::new(s);
            let shared = self.shared_path(local)?;
            named.insert(Named {
                local: local.to_path_buf(),
                shared: shared.clone(),
            });
            Some(shared)
        })
    }

    /// `v` (an outcome) with every mirror path replaced by its local path; added to `named`.
    pub fn to_local(&self, v: &Value, named: &mut BTreeSet<Named>) -> Value {
        rewrite(v, &mut |s| {
            let shared = Path::new(s);
            let local = self.local_path(shared)?;
            named.insert(Named {
                local: local.clone(),
                shared: shared.to_path_buf(),
            });
            Some(local)
        })
    }

    /// Makes each mirror equal its local path (missing locally: removed from the shared dir,
    /// its parent folder made so a unit can write there). Returns what was there locally, for
    /// [`SharedDir::stage_out`].
    pub fn stage_in<'a>(&self, named: impl IntoIterator<Item = &'a Named>) -> Result<Staged> {
        // The shared side is this driver's (it holds the lock): whatever is not local goes.
        let any = |_: &Path| true;
        let mut m = Mirror::new(&any);
        for n in outermost(named) {
            m.run(&n.local, &n.shared)?;
            if !n.local.exists() {
                if let Some(parent) = n.shared.parent() {
                    std::fs::create_dir_all(parent).map_err(|e| BenchError::io(parent, e))?;
                }
            }
        }
        Ok(Staged(m.seen))
    }

    /// Makes each local path equal its mirror (what units wrote there). A local file or folder
    /// the mirror lacks is removed only when it was staged in or copied back before (a unit
    /// removed it); one that appeared locally meanwhile stays.
    pub fn stage_out<'a>(
        &self,
        named: impl IntoIterator<Item = &'a Named>,
        staged: &mut Staged,
    ) -> Result<()> {
        let known = std::mem::take(&mut staged.0);
        let may_remove = |p: &Path| known.contains(p);
        let mut m = Mirror::new(&may_remove);
        let done = outermost(named)
            .into_iter()
            .try_for_each(|n| m.run(&n.shared, &n.local));
        let wrote = std::mem::take(&mut m.wrote);
        drop(m);
        staged.0 = known;
        staged.0.extend(wrote);
        done
    }
}

/// The local paths of a batch that the shared dir had a copy of (staged in, or copied back).
#[derive(Debug, Default)]
pub struct Staged(BTreeSet<PathBuf>);

/// Every string of `v` that `f` maps is replaced (strings only: keys and numbers stay).
fn rewrite(v: &Value, f: &mut dyn FnMut(&str) -> Option<PathBuf>) -> Value {
    match v {
        Value::String(s) => match f(s) {
            Some(p) => Value::String(p.to_string_lossy().into_owned()),
            None => v.clone(),
        },
        Value::Array(a) => Value::Array(a.iter().map(|x| rewrite(x, f)).collect()),
        Value::Object(o) => {
            Value::Object(o.iter().map(|(k, x)| (k.clone(), rewrite(x, f))).collect())
        }
        _ => v.clone(),
    }
}

/// The named paths no other named path contains (a folder's mirror covers its files).
fn outermost<'a>(named: impl IntoIterator<Item = &'a Named>) -> Vec<&'a Named> {
    let mut all: Vec<&Named> = named.into_iter().collect();
    all.sort();
    all.dedup();
    let mut out: Vec<&Named> = Vec::new();
    for n in all {
        // Sorted, so an ancestor comes before its descendants.
        if !out.iter().any(|o| n.local.starts_with(&o.local)) {
            out.push(n);
        }
    }
    out
}

/// A writer's temporary (`*.tmp-<pid>`, `*.old-<pid>`): neither copied nor removed.
fn is_temp(p: &Path) -> bool {
    let Some(name) = p.file_name().and_then(|n| n.to_str()) else {
        return false;
    };
    [".tmp-", ".old-"].iter().any(|marker| {
        name.rsplit_once(marker)
            .is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
    })
}

/// One mirroring pass: makes destinations equal their sources.
struct Mirror<'a> {
    /// Whether an entry the destination has and the source lacks may be removed.
    may_remove: &'a dyn Fn(&Path) -> bool,
    /// Source paths seen (files and folders).
    seen: BTreeSet<PathBuf>,
    /// Destination paths written (files copied, folders made).
    wrote: BTreeSet<PathBuf>,
}

impl<'a> Mirror<'a> {
    fn new(may_remove: &'a dyn Fn(&Path) -> bool) -> Self {
        Mirror {
            may_remove,
            seen: BTreeSet::new(),
            wrote: BTreeSet::new(),
        }
    }

    /// Makes `dst` equal `src` (a file, a folder, or nothing).
    fn run(&mut self, src: &Path, dst: &Path) -> Result<()> {
        let meta = match std::fs::metadata(src) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return self.remove(dst),
            Err(e) => return Err(BenchError::io(src, e)),
        };
        self.seen.insert(src.to_path_buf());
        if !meta.is_dir() {
            if copy_file(src, &meta, dst)? {
                self.wrote.insert(dst.to_path_buf());
            }
            return Ok(());
        }
        if std::fs::metadata(dst).is_ok_and(|m| !m.is_dir()) {
            remove_all(dst)?;
        }
        if !dst.is_dir() {
            std::fs::create_dir_all(dst).map_err(|e| BenchError::io(dst, e))?;
            self.wrote.insert(dst.to_path_buf());
        }
        let mut names = BTreeSet::new();
        for e in std::fs::read_dir(src).map_err(|e| BenchError::io(src, e))? {
            let e = e.map_err(|e| BenchError::io(src, e))?;
            let p = e.path();
            if is_temp(&p) {
                continue;
            }
            self.run(&p, &dst.join(e.file_name()))?;
            names.insert(e.file_name());
        }
        for e in std::fs::read_dir(dst).map_err(|e| BenchError::io(dst, e))? {
            let e = e.map_err(|e| BenchError::io(dst, e))?;
            if !names.contains(&e.file_name()) {
                self.remove(&e.path())?;
            }
        }
        Ok(())
    }

    /// Removes what `may_remove` allows of `p`: a file, or a folder's entries and then the
    /// folder once empty. Temporaries stay.
    fn remove(&self, p: &Path) -> Result<()> {
        let Ok(m) = std::fs::symlink_metadata(p) else {
            return Ok(());
        };
        if is_temp(p) {
            return Ok(());
        }
        if m.is_dir() {
            for e in std::fs::read_dir(p).map_err(|e| BenchError::io(p, e))? {
                let e = e.map_err(|e| BenchError::io(p, e))?;
                self.remove(&e.path())?;
            }
            if (self.may_remove)(p) {
                // Fails, and the folder stays, while it still holds something kept.
                let _ = std::fs::remove_dir(p);
            }
            return Ok(());
        }
        if (self.may_remove)(p) {
            match std::fs::remove_file(p) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(BenchError::io(p, e))
                }
                _ => {}
            }
        }
        Ok(())
    }
}

fn remove_all(p: &Path) -> Result<()> {
    let r = match std::fs::symlink_metadata(p) {
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(p),
        Ok(_) => std::fs::remove_file(p),
        Err(e) => Err(e),
    };
    match r {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(BenchError::io(p, e)),
        _ => Ok(()),
    }
}

/// Copies `src` to `dst` (a temporary sibling, renamed; the modification time kept) unless
/// `dst` has its size and time already; whether it copied.
fn copy_file(src: &Path, meta: &std::fs::Metadata, dst: &Path) -> Result<bool> {
    let modified = meta.modified().map_err(|e| BenchError::io(src, e))?;
    match std::fs::metadata(dst) {
        Ok(d) if d.is_file() && d.len() == meta.len() && d.modified().ok() == Some(modified) => {
            return Ok(false)
        }
        Ok(d) if d.is_dir() => remove_all(dst)?,
        _ => {}
    }
    let tmp = crate::paths::temp_sibling(dst, "file")?;
    let done = (|| -> std::io::Result<()> {
        std::fs::copy(src, &tmp)?;
        let f = std::fs::OpenOptions::new().write(true).open(&tmp)?;
        f.set_modified(modified)?;
        f.sync_all()?;
        Ok(())
    })();
    if let Err(e) = done {
        let _ = std::fs::remove_file(&tmp);
        return Err(BenchError::io(src, e));
    }
    std::fs::rename(&tmp, dst).map_err(|e| BenchError::io(dst, e))?;
    Ok(true)
}

/// An exclusive lock on `DIR/.lock`: one driver per shared dir.
pub fn lock(shared: &SharedDir) -> Result<crate::paths::DirLock> {
    crate::paths::DirLock::acquire(&shared.dir).map_err(|e| match e {
        BenchError::InvalidArgument { reason, .. } => BenchError::invalid(
            FLAG,
            reason.replace("or pass another --out", "or pass another --shared-dir"),
        ),
        other => other,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(p: &Path, s: &str) {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, s).unwrap();
    }

    #[test]
    fn a_missing_dir_a_file_or_a_read_only_dir_is_refused_naming_the_flag() {
        let t = tempfile::tempdir().unwrap();
        let gone = t.path().join("nope");
        let e = SharedDir::open(&gone).unwrap_err().to_string();
        assert!(
            e.contains(FLAG) && e.contains("nope") && !e.contains('\n'),
            "{e}"
        );
        let file = t.path().join("f");
        write(&file, "x");
        let e = SharedDir::open(&file).unwrap_err().to_string();
        assert!(e.contains("not a directory"), "{e}");
        // A folder no one may write in, root included.
        let e = SharedDir::open(Path::new("/proc")).unwrap_err().to_string();
        assert!(e.contains(FLAG) && e.contains("/proc: not writable"), "{e}");
    }

    #[test]
    fn payload_paths_under_the_travelling_prefixes_and_only_those_are_rewritten() {
        let t = tempfile::tempdir().unwrap();
        let mut s = SharedDir::open(t.path()).unwrap();
        s.travel(Path::new("/data/cache")).unwrap();
        s.travel(Path::new("/runs/r1")).unwrap();
        let v = serde_json::json!({
            "dataset": "/data/cache/corpus/smoke/a",
            "heldout": ["/data/cache/corpus/heldout-smoke/h", "/data/cachex/not-mine"],
            "out_dir": "/runs/r1/policies/uniform-seed0",
            "manifest_path": "/project/envs/collect/corpus/x.toml",
            "relative": "runs/r1/x",
            "steps": 20,
        });
        let mut named = BTreeSet::new();
        let w = s.to_shared(&v, &mut named);
        let m = s.dir().join(MIRROR);
        let at = |p: &str| m.join(p).to_string_lossy().into_owned();
        assert_eq!(w["dataset"], at("data/cache/corpus/smoke/a"));
        assert_eq!(w["heldout"][0], at("data/cache/corpus/heldout-smoke/h"));
        assert_eq!(w["out_dir"], at("runs/r1/policies/uniform-seed0"));
        assert_eq!(
            w["heldout"][1], "/data/cachex/not-mine",
            "a prefix by component"
        );
        assert_eq!(w["manifest_path"], v["manifest_path"], "the install stays");
        assert_eq!(w["relative"], "runs/r1/x");
        assert_eq!(w["steps"], 20);
        assert_eq!(named.len(), 3);
        // And back: the outcome's mirror paths are the local ones again.
        let mut back = BTreeSet::new();
        let l = s.to_local(&w, &mut back);
        assert_eq!(l, v);
        assert_eq!(back, named);
    }

    fn mirror(src: &Path, dst: &Path) {
        let any = |_: &Path| true;
        Mirror::new(&any).run(src, dst).unwrap();
    }

    #[test]
    fn mirroring_copies_changes_removes_extras_and_keeps_temporaries() {
        let t = tempfile::tempdir().unwrap();
        let (a, b) = (t.path().join("a"), t.path().join("b"));
        write(&a.join("x.parquet"), "12345");
        write(&a.join("sub/y.json"), "{}");
        write(&a.join(".w.tmp-7"), "a writer's");
        write(&b.join("stale.parquet"), "old");
        write(&b.join(".z.tmp-1"), "in flight");
        write(&b.join("ds.old-12/x"), "being replaced");
        mirror(&a, &b);
        assert_eq!(
            std::fs::read_to_string(b.join("x.parquet")).unwrap(),
            "12345"
        );
        assert_eq!(std::fs::read_to_string(b.join("sub/y.json")).unwrap(), "{}");
        assert!(
            !b.join("stale.parquet").exists(),
            "an extra file is removed"
        );
        assert!(!b.join(".w.tmp-7").exists(), "a temporary is not copied");
        assert!(b.join(".z.tmp-1").exists(), "nor removed");
        assert!(b.join("ds.old-12/x").exists());
        // Same size, other content and time: copied again (the time differs).
        std::thread::sleep(std::time::Duration::from_millis(20));
        write(&a.join("x.parquet"), "54321");
        mirror(&a, &b);
        assert_eq!(
            std::fs::read_to_string(b.join("x.parquet")).unwrap(),
            "54321"
        );
        // Gone at the source: gone at the destination (but for the temporaries).
        std::fs::remove_dir_all(&a).unwrap();
        mirror(&a, &b);
        assert!(!b.join("x.parquet").exists() && !b.join("sub").exists());
        assert!(b.join(".z.tmp-1").exists());
    }

    #[test]
    fn staging_back_removes_what_a_unit_removed_and_keeps_what_appeared_locally() {
        let t = tempfile::tempdir().unwrap();
        std::fs::create_dir(t.path().join("shared")).unwrap();
        let mut s = SharedDir::open(&t.path().join("shared")).unwrap();
        let cache = t.path().join("cache");
        s.travel(&cache).unwrap();
        write(&cache.join("corpus/d1/data.parquet"), "d1");
        write(&cache.join("corpus/d2/data.parquet"), "d2");
        let mut named = BTreeSet::new();
        let payload = serde_json::json!({
            "dest_root": cache.join("corpus").to_string_lossy(),
            "out": cache.join("new/policy.pt").to_string_lossy(),
        });
        let sent = s.to_shared(&payload, &mut named);
        let mut staged = s.stage_in(&named).unwrap();
        let remote = |k: &str| PathBuf::from(sent[k].as_str().unwrap());
        assert_eq!(
            std::fs::read_to_string(remote("dest_root").join("d1/data.parquet")).unwrap(),
            "d1",
            "staged in"
        );
        assert!(
            remote("out").parent().unwrap().is_dir(),
            "a unit can write there"
        );
        // A unit rebuilds d1 (other file), removes d2 and writes the policy; meanwhile a local
        // process adds d3.
        std::fs::remove_dir_all(remote("dest_root").join("d1")).unwrap();
        write(&remote("dest_root").join("d1/part-1.parquet"), "d1 again");
        std::fs::remove_dir_all(remote("dest_root").join("d2")).unwrap();
        write(&remote("out"), "weights");
        write(&cache.join("corpus/d3/data.parquet"), "d3");
        s.stage_out(&named, &mut staged).unwrap();
        let local = |p: &str| cache.join(p);
        assert_eq!(
            std::fs::read_to_string(local("corpus/d1/part-1.parquet")).unwrap(),
            "d1 again"
        );
        assert!(
            !local("corpus/d1/data.parquet").exists(),
            "the rebuilt dataset's old file goes"
        );
        assert!(
            !local("corpus/d2").exists(),
            "a dataset the unit removed goes"
        );
        assert!(
            local("corpus/d3/data.parquet").exists(),
            "one that appeared locally stays"
        );
        assert_eq!(
            std::fs::read_to_string(local("new/policy.pt")).unwrap(),
            "weights"
        );
        // What was copied back is known: removed by a unit later, it goes locally too.
        std::fs::remove_file(remote("out")).unwrap();
        s.stage_out(&named, &mut staged).unwrap();
        assert!(!local("new/policy.pt").exists());
    }

    #[test]
    fn a_folder_covers_the_files_it_holds() {
        let n = |p: &str| Named {
            local: PathBuf::from(p),
            shared: PathBuf::from(format!("/s{p}")),
        };
        let all = [
            n("/c/corpus/x/a"),
            n("/c/corpus/x"),
            n("/c/corpus/xy"),
            n("/c/corpus/x"),
        ];
        let o: Vec<&Path> = outermost(&all).iter().map(|n| n.local.as_path()).collect();
        assert_eq!(o, vec![Path::new("/c/corpus/x"), Path::new("/c/corpus/xy")]);
    }
}
