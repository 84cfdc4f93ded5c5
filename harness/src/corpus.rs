//! The demonstration corpus: manifests (`envs/collect/corpus/`), their build status, and building
//! them in worker processes (each dataset one self-contained unit, written atomically).
use crate::errors::{BenchError, Result};
use crate::executor::{self, Executor};
use crate::jobs::{pycall, PyCallJob};
use crate::sim::ControlPath;
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Whether a manifest's dataset is on disk as the manifest and the collection code describe it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BuildStatus {
    Built,
    /// Built from another manifest entry, profile or version of the collection code.
    Stale,
    Missing,
}

impl BuildStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            BuildStatus::Built => "built",
            BuildStatus::Stale => "stale",
            BuildStatus::Missing => "missing",
        }
    }
}

impl std::fmt::Display for BuildStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One dataset of the corpus, the record carried from the build (name, folder, profile) through
/// quality scoring ([`Scores`] filled in by [`crate::quality::score`]) to training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    pub name: String,
    pub path: String,
    pub profile: String,
    pub embodiments: Vec<String>,
    /// Episodes (trajectories).
    pub episodes: u64,
    /// Its manifest's tasks (empty for an import that names none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tasks: Vec<String>,
    /// The proxy quality scores, once measured (serialised flat: `q`, `q_per_seed`, ...).
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub scores: Option<Scores>,
}

/// What the quality stage measured of a dataset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// Mean of q = 1 / held-out loss over proxy seeds.
    pub q: f64,
    pub q_per_seed: Vec<f64>,
    pub heldout_loss: f64,
    /// 1 = best.
    pub tier: usize,
}

impl Dataset {
    /// q, or `None` before the quality stage.
    pub fn q(&self) -> Option<f64> {
        self.scores.as_ref().map(|s| s.q)
    }
}

/// What the collection knows about a dataset and the proxy does not (issue 28): from its
/// `meta/pyramidbench.json` (`envs/collect/ground_truth.py`). Each field is None where the
/// metadata lacks it (an imported dataset; `label_error` on a corpus built before ground truth
/// was recorded).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    pub intended_tier: Option<u64>,
    /// Mean over frames of the mean absolute difference to the clean expert's action.
    pub label_error: Option<f64>,
    /// Share of collection attempts that failed or were truncated (kept or discarded); from
    /// `ground_truth.failed_share`, else 1 − successes / attempts of the provenance.
    pub failed_share: Option<f64>,
}

impl GroundTruth {
    /// The ground truth recorded in `<dir>/meta/pyramidbench.json`; all None when the file is
    /// absent, an error naming the file when it is unreadable or not JSON.
    pub fn read(dir: &Path) -> Result<GroundTruth> {
        let p = dir.join("meta/pyramidbench.json");
        if !p.is_file() {
            return Ok(GroundTruth::default());
        }
        let text = std::fs::read_to_string(&p).map_err(|e| BenchError::io(&p, e))?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| BenchError::invalid(p.display().to_string(), e.to_string()))?;
        let gt = &v["ground_truth"];
        let failed = gt["failed_share"].as_f64().or_else(|| {
            let (a, s) = (v["attempts"].as_f64()?, v["successes"].as_f64()?);
            (a > 0.0).then(|| 1.0 - s / a)
        });
        Ok(GroundTruth {
            intended_tier: v["intended_tier"].as_u64(),
            label_error: gt["label_error_mean"].as_f64(),
            failed_share: failed,
        })
    }
}

/// The tasks a built dataset was collected on (`entry.tasks` of `<dir>/meta/pyramidbench.json`);
/// None when the file is absent (an imported dataset), an error naming the file when it is
/// unreadable, not JSON, or lists no tasks.
pub fn recorded_tasks(dir: &Path) -> Result<Option<Vec<String>>> {
    let p = dir.join("meta/pyramidbench.json");
    if !p.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(|e| BenchError::io(&p, e))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| BenchError::invalid(p.display().to_string(), e.to_string()))?;
    let tasks: Vec<String> = v["entry"]["tasks"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|t| t.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    if tasks.is_empty() {
        return Err(BenchError::invalid(
            p.display().to_string(),
            "entry.tasks lists no task",
        ));
    }
    Ok(Some(tasks))
}

/// One dataset of a manifest with its build status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetStatus {
    pub name: String,
    pub profile: String,
    pub embodiments: Vec<String>,
    pub tasks: Vec<String>,
    pub episodes: u64,
    pub seed: u64,
    pub suite: String,
    #[serde(default)]
    pub intended_tier: Option<u64>,
    pub status: BuildStatus,
    #[serde(default)]
    pub estimated_steps: Option<f64>,
    /// Why a dataset that looks built is stale after all (its files no longer match the sizes
    /// recorded at build: [`verify_built`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub problem: Option<String>,
}

#[cfg(test)]
impl DatasetStatus {
    /// A one-robot teleop dataset of `task` for tests, nothing else known about it.
    pub(crate) fn for_test(name: &str, task: &str, episodes: u64, status: BuildStatus) -> Self {
        DatasetStatus {
            name: name.into(),
            profile: "teleop".into(),
            embodiments: vec!["Panda".into()],
            tasks: vec![task.into()],
            episodes,
            seed: 0,
            suite: "robosuite".into(),
            intended_tier: None,
            status,
            estimated_steps: None,
            problem: None,
        }
    }
}

/// What collecting one dataset did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CollectResult {
    pub name: String,
    pub path: String,
    pub skipped: bool,
    pub episodes: u64,
    pub frames: u64,
    pub successes: u64,
    pub attempts: u64,
    pub control_steps: u64,
    pub seconds: f64,
}

/// Where a manifest's datasets are built: `<cache>/corpus/<manifest stem>/`.
pub fn dest_for(root: &Path, manifest: &str) -> PathBuf {
    let stem = Path::new(manifest)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| manifest.to_string());
    let stem = stem.strip_prefix("corpus-").unwrap_or(&stem).to_string();
    crate::paths::cache_dir(root).join("corpus").join(stem)
}

/// A manifest argument as the Python side takes it: preset names stay, paths become absolute.
pub fn manifest_arg(root: &Path, manifest: &str) -> String {
    if manifest.ends_with(".toml") {
        let p = Path::new(manifest);
        if p.is_absolute() {
            manifest.to_string()
        } else {
            root.join(p).to_string_lossy().into_owned()
        }
    } else {
        manifest.to_string()
    }
}

/// The datasets of a manifest and whether each is built by `control` (checked in this process).
pub fn status(
    root: &Path,
    manifest: &str,
    dest: &Path,
    control: ControlPath,
) -> Result<Vec<DatasetStatus>> {
    let v = Python::attach(|py| {
        pycall(
            py,
            "envs.collect.collect",
            "corpus_status",
            &serde_json::json!({
                "manifest_path": manifest_arg(root, manifest),
                "dest_root": dest.to_string_lossy(),
                "controller": control.as_str(),
            }),
        )
    })?;
    let mut out: Vec<DatasetStatus> =
        serde_json::from_value(v).map_err(|e| BenchError::Python {
            context: "corpus_status".into(),
            message: e.to_string(),
        })?;
    verify_built(dest, &mut out);
    Ok(out)
}

/// A dataset the Python side calls built counts as built only if its files still match the
/// sizes recorded when it was built (`<dest>/.files/<name>.json`); a truncated, missing or
/// resized file makes it `stale` (rebuilt by the next build), with the reason in `problem`.
/// A dataset built before such records existed gets one now (its first check trusts it).
pub fn verify_built(dest: &Path, statuses: &mut [DatasetStatus]) {
    for s in statuses
        .iter_mut()
        .filter(|s| s.status == BuildStatus::Built)
    {
        match verify_files(dest, &s.name) {
            Ok(true) => {}
            Ok(false) => {
                let _ = record_files(dest, &s.name);
            }
            Err(problem) => {
                s.status = BuildStatus::Stale;
                s.problem = Some(problem);
            }
        }
    }
}

fn files_record(dest: &Path, name: &str) -> PathBuf {
    dest.join(".files").join(format!("{name}.json"))
}

/// Every file under `dir` (relative path -> size in bytes).
fn file_sizes(dir: &Path) -> std::io::Result<std::collections::BTreeMap<String, u64>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d)? {
            let e = e?;
            let t = e.file_type()?;
            if t.is_dir() {
                stack.push(e.path());
            } else if t.is_file() {
                let rel = e
                    .path()
                    .strip_prefix(dir)
                    .unwrap_or(&e.path())
                    .to_path_buf();
                out.insert(rel.to_string_lossy().into_owned(), e.metadata()?.len());
            }
        }
    }
    Ok(out)
}

/// Records the sizes of every file of the built dataset `dest/name` (atomic write).
pub fn record_files(dest: &Path, name: &str) -> Result<()> {
    let dir = dest.join(name);
    let sizes = file_sizes(&dir).map_err(|e| BenchError::io(&dir, e))?;
    let bytes = serde_json::to_vec_pretty(&sizes).map_err(|e| BenchError::Python {
        context: "files record".into(),
        message: e.to_string(),
    })?;
    crate::paths::write_atomic(&files_record(dest, name), &bytes)
}

/// `Ok(true)`: the files match their record; `Ok(false)`: no record yet; `Err(why)`: a file
/// is missing or has another size, or a parquet file is not in the record.
pub fn verify_files(dest: &Path, name: &str) -> std::result::Result<bool, String> {
    let rec = files_record(dest, name);
    let Ok(bytes) = std::fs::read(&rec) else {
        return Ok(false);
    };
    let Ok(want) = serde_json::from_slice::<std::collections::BTreeMap<String, u64>>(&bytes) else {
        return Ok(false); // an unreadable record is replaced, like a missing one
    };
    compare_sizes(&want, &dest.join(name), "when built")?;
    Ok(true)
}

/// `Err(why)` when a file of `want` (relative path -> size) is missing under `dir` or has
/// another size (`why` ends with `when`: "when built", "at import"), or a parquet file is
/// there that `want` lacks. Other extra files (a reader's own cache) are no corruption.
fn compare_sizes(
    want: &std::collections::BTreeMap<String, u64>,
    dir: &Path,
    when: &str,
) -> std::result::Result<(), String> {
    let have = file_sizes(dir).map_err(|e| format!("unreadable: {e}"))?;
    for (f, size) in want {
        match have.get(f) {
            None => return Err(format!("{f} is missing")),
            Some(h) if h != size => return Err(format!("{f} is {h} bytes, {size} {when}")),
            _ => {}
        }
    }
    if let Some(f) = have
        .keys()
        .find(|f| f.ends_with(".parquet") && !want.contains_key(*f))
    {
        return Err(format!("{f} was not there {when}"));
    }
    Ok(())
}

/// The lock of a manifest's cache folder (`<dest>/.lock`), held while its status is read and
/// its missing datasets are built, so two bench processes never build (and replace) the same
/// dataset at once; the second waits, then finds it built. `on_busy` hears who holds it.
pub fn lock(dest: &Path, on_busy: impl FnOnce(String)) -> Result<crate::paths::FileLock> {
    crate::paths::FileLock::wait_noting(&dest.join(".lock"), on_busy)
}

/// `<dest>/.<name>.lock`: the lock of one built dataset of a manifest's cache folder, beside it
/// (a rebuild replaces the folder). Every process that trains or scores on the dataset holds it
/// shared ([`read_locks`]); a rebuild needs it exclusive ([`rebuild_locks`]).
pub fn dataset_lock_path(dest: &Path, name: &str) -> PathBuf {
    dest.join(format!(".{name}.lock"))
}

/// Shared locks on datasets `names` of `dest`, held while they are read (a run's quality,
/// scaling and training stages). Taken under the folder's [`lock`], so no rebuild is under way.
pub fn read_locks(dest: &Path, names: &[String]) -> Result<Vec<crate::paths::FileLock>> {
    names
        .iter()
        .map(|n| crate::paths::FileLock::shared(&dataset_lock_path(dest, n)))
        .collect()
}

/// Exclusive locks on datasets `names` of `dest` before they are (re)built, or a one-line
/// refusal naming the first one another bench process is reading. It refuses rather than waits:
/// the builder holds the folder's [`lock`], which a reading run may want again (its clean corpus or
/// held-out corpus), and a wait would then never end.
pub fn rebuild_locks(dest: &Path, names: &[String]) -> Result<Vec<crate::paths::FileLock>> {
    let mut held = Vec::new();
    for n in names {
        match crate::paths::FileLock::try_exclusive(&dataset_lock_path(dest, n))? {
            Some(l) => held.push(l),
            None => {
                return Err(BenchError::invalid(
                    n.clone(),
                    format!(
                        "dataset '{n}' in {} is being read by another bench process (a run or training on it); rebuild it when that process has finished",
                        dest.display()
                    ),
                ))
            }
        }
    }
    Ok(held)
}

/// Builds every dataset not yet built (all with `force`) through the `control` path, in
/// parallel over the pool. `on_done` sees each result as it lands (progress bars, logs).
#[allow(clippy::too_many_arguments)]
pub fn build(
    exec: &dyn Executor,
    root: &Path,
    manifest: &str,
    dest: &Path,
    names: &[String],
    force: bool,
    control: ControlPath,
    mut on_done: impl FnMut(&str, &std::result::Result<CollectResult, String>),
) -> Result<Vec<CollectResult>> {
    let _rebuilding = rebuild_locks(dest, names)?;
    let units: Vec<PyCallJob> = names
        .iter()
        .map(|n| {
            PyCallJob::new(
                "envs.collect.collect",
                "collect_by_name",
                serde_json::json!({
                    "manifest_path": manifest_arg(root, manifest),
                    "name": n,
                    "dest_root": dest.to_string_lossy(),
                    // A dataset whose files no longer match their record is rebuilt even
                    // though the Python side would call it built.
                    "force": force || verify_files(dest, n).is_err(),
                    "controller": control.as_str(),
                }),
            )
        })
        .collect();
    let mut results: Vec<Option<std::result::Result<CollectResult, String>>> =
        vec![None; names.len()];
    executor::run(exec, &units, |i, r| {
        let r =
            r.and_then(|v| serde_json::from_value::<CollectResult>(v).map_err(|e| e.to_string()));
        on_done(&names[i], &r);
        results[i] = Some(r);
    })?;
    let mut out = Vec::new();
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Some(Ok(c)) => {
                if !c.skipped || verify_files(dest, &c.name) != Ok(true) {
                    record_files(dest, &c.name)?;
                }
                out.push(c)
            }
            Some(Err(e)) => {
                return Err(BenchError::Worker {
                    worker: 0,
                    reason: format!("dataset '{}': {e}", names[i]),
                })
            }
            None => {
                return Err(BenchError::Worker {
                    worker: 0,
                    reason: format!("dataset '{}' did not finish", names[i]),
                })
            }
        }
    }
    Ok(out)
}

/// Summary of one dataset folder (validated; one-line error when malformed).
pub fn inspect(path: &Path, bench_schema: bool) -> Result<serde_json::Value> {
    Python::attach(|py| {
        pycall(
            py,
            "envs.collect.collect",
            "inspect_dataset",
            &serde_json::json!({"path": path.to_string_lossy(), "bench_schema": bench_schema}),
        )
    })
}

/// Externally imported LeRobot v3 datasets: `<cache>/imports.json`, name -> absolute path.
pub fn imports_path(root: &Path) -> PathBuf {
    crate::paths::cache_dir(root).join("imports.json")
}

pub fn read_imports(root: &Path) -> Result<std::collections::BTreeMap<String, String>> {
    let p = imports_path(root);
    if !p.exists() {
        return Ok(Default::default());
    }
    let bytes = std::fs::read(&p).map_err(|e| BenchError::io(&p, e))?;
    serde_json::from_slice(&bytes).map_err(|e| BenchError::Config {
        path: p,
        reason: e.to_string(),
    })
}

/// The lock taken around every read-modify-write of `imports.json` (`bench data import|remove`).
pub fn imports_lock_path(root: &Path) -> PathBuf {
    crate::paths::cache_dir(root).join(".imports.lock")
}

/// Replaces `imports.json` atomically (write-then-rename); call with the imports lock held.
pub fn write_imports(
    root: &Path,
    imports: &std::collections::BTreeMap<String, String>,
) -> Result<()> {
    let bytes = serde_json::to_vec_pretty(imports).map_err(|e| BenchError::Python {
        context: "imports.json".into(),
        message: e.to_string(),
    })?;
    crate::paths::write_atomic(&imports_path(root), &bytes)
}

/// What `bench data import` recorded of an import (`<cache>/imports/<name>.json`): its folder,
/// the size of every file and the content hash (`envs.collect.lerobot_v3.content_hash`, the
/// one the quality cache keys on), so a run can tell the dataset changed since.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImportRecord {
    pub path: String,
    pub content_hash: String,
    pub files: std::collections::BTreeMap<String, u64>,
}

pub fn import_record_path(root: &Path, name: &str) -> PathBuf {
    crate::paths::cache_dir(root)
        .join("imports")
        .join(format!("{name}.json"))
}

/// Records import `name` at `path` with its content hash (atomic write).
pub fn record_import(root: &Path, name: &str, path: &Path, content_hash: &str) -> Result<()> {
    let rec = ImportRecord {
        path: path.to_string_lossy().into_owned(),
        content_hash: content_hash.to_string(),
        files: file_sizes(path).map_err(|e| BenchError::io(path, e))?,
    };
    let bytes = serde_json::to_vec_pretty(&rec).map_err(|e| BenchError::Python {
        context: "import record".into(),
        message: e.to_string(),
    })?;
    crate::paths::write_atomic(&import_record_path(root, name), &bytes)
}

/// The record of import `name`, if there is one (imports made before records: none).
pub fn read_import_record(root: &Path, name: &str) -> Result<Option<ImportRecord>> {
    let p = import_record_path(root, name);
    match std::fs::read(&p) {
        Ok(bytes) => serde_json::from_slice(&bytes)
            .map(Some)
            .map_err(|e| BenchError::Config {
                path: p,
                reason: e.to_string(),
            }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(BenchError::io(&p, e)),
    }
}

/// Removes the record of import `name` (`bench data remove`); none is fine.
pub fn remove_import_record(root: &Path, name: &str) -> Result<()> {
    let p = import_record_path(root, name);
    match std::fs::remove_file(&p) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(BenchError::io(&p, e)),
        _ => Ok(()),
    }
}

/// The one-line refusal of an import whose files are not what was imported.
fn import_changed(name: &str, path: &str, why: &str) -> BenchError {
    BenchError::Config {
        path: path.into(),
        reason: format!(
            "import '{name}' changed since `bench data import`: {why}; restore it, or `bench data remove {name}` and import it again"
        ),
    }
}

/// The folder is gone, or (given a record) a file is missing, resized or new.
fn files_problem(rec: Option<&ImportRecord>, path: &str) -> Option<String> {
    let dir = Path::new(path);
    if !dir.is_dir() {
        return Some("the folder is gone".into());
    }
    compare_sizes(&rec?.files, dir, "at import").err()
}

/// Checks import `name` at `path` against its record: first the folder and every file's size
/// (cheap, names the file), then, with the folder's `content_hash` now (`now_hash` is only
/// called once the sizes match), the hash. `Ok(false)`: no record to check against.
pub fn verify_import(
    rec: Option<&ImportRecord>,
    name: &str,
    path: &str,
    now_hash: impl FnOnce() -> Result<String>,
) -> Result<bool> {
    if let Some(why) = files_problem(rec, path) {
        return Err(import_changed(name, path, &why));
    }
    let Some(rec) = rec else {
        return Ok(false);
    };
    let now = now_hash().map_err(|e| import_changed(name, path, &e.to_string()))?;
    if now != rec.content_hash {
        let short = |h: &str| h.chars().take(12).collect::<String>();
        return Err(import_changed(
            name,
            path,
            &format!(
                "content hash {} at import, {} now (same file sizes, other bytes)",
                short(&rec.content_hash),
                short(&now)
            ),
        ));
    }
    Ok(true)
}

/// Why import `name` at `path` no longer matches its record by folder and file sizes (what
/// `bench data list` shows; a run also compares the content hash), or `None`.
pub fn import_problem(root: &Path, name: &str, path: &str) -> Option<String> {
    match read_import_record(root, name) {
        Ok(rec) => files_problem(rec.as_ref(), path),
        Err(e) => Some(e.to_string()),
    }
}

/// Validates `path` as import `name` as a manifest entry would be (name, no clash with a corpus
/// dataset, PyramidBench's state/action shapes, seen robots only, finite values; see
/// `envs/collect/importing/validate.py`); its summary, or a one-line error naming the culprit.
pub fn check_import(path: &Path, name: &str) -> Result<serde_json::Value> {
    Python::attach(|py| {
        pycall(
            py,
            "envs.collect.importing.validate",
            "check_import",
            &serde_json::json!({"path": path.to_string_lossy(), "name": name}),
        )
    })
}

/// The files a policy's normaliser reads (`policies/normalize.py`).
pub const NORMALISER_FILES: [&str; 2] = ["meta/stats.json", "meta/stats_by_embodiment.json"];

/// The corpus fingerprint: SHA-256 over each dataset folder's name,
/// `meta/pyramidbench.json` (a folder without one, e.g. an imported dataset, enters with its
/// `meta/info.json`) and the normaliser's files ([`NORMALISER_FILES`]), training datasets then
/// held-out ones.
pub fn corpus_fingerprint(datasets: &[String], heldout: &[String]) -> Result<String> {
    let mut h = Sha256::new();
    for (kind, paths) in [("train", datasets), ("heldout", heldout)] {
        h.update(kind.as_bytes());
        for p in paths {
            let dir = Path::new(p);
            let meta = [
                dir.join("meta/pyramidbench.json"),
                dir.join("meta/info.json"),
            ]
            .into_iter()
            .find(|m| m.is_file());
            h.update(
                dir.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
                    .as_bytes(),
            );
            h.update([0u8]);
            if let Some(m) = meta {
                h.update(std::fs::read(&m).map_err(|e| BenchError::io(&m, e))?);
            }
            h.update([0u8]);
            // The normaliser's statistics: training reads them, an edit changes the policy.
            for f in NORMALISER_FILES {
                let m = dir.join(f);
                if m.is_file() {
                    h.update(f.as_bytes());
                    h.update(std::fs::read(&m).map_err(|e| BenchError::io(&m, e))?);
                }
                h.update([0u8]);
            }
        }
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// Refuses an import that is a copy (same content hash) or a near-copy (any episode with the same
/// states and actions) of a dataset the benchmark holds: every held-out and corpus dataset under
/// `<cache>/corpus/` (`envs/collect/importing/leak.py`). A held-out
/// dataset imported under a new name would be scored by a proxy trained on its own episodes.
pub fn check_not_a_copy(root: &Path, path: &Path) -> Result<()> {
    let mut known = std::collections::BTreeMap::new();
    let corpus = crate::paths::cache_dir(root).join("corpus");
    for group in std::fs::read_dir(&corpus).into_iter().flatten().flatten() {
        for ds in std::fs::read_dir(group.path())
            .into_iter()
            .flatten()
            .flatten()
        {
            let p = ds.path();
            if p.join("meta/info.json").is_file() {
                let name = ds.file_name().to_string_lossy().into_owned();
                let kind = if group.file_name().to_string_lossy().starts_with("heldout") {
                    "held-out dataset"
                } else {
                    "corpus dataset"
                };
                known.insert(format!("{kind} {name}"), p.to_string_lossy().into_owned());
            }
        }
    }
    Python::attach(|py| {
        pycall(
            py,
            "envs.collect.importing.leak",
            "check_not_a_copy",
            &serde_json::json!({"path": path.to_string_lossy(), "known": known}),
        )
    })
    .map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dataset_another_process_reads_is_not_rebuilt_and_the_refusal_names_it() {
        let dest = tempfile::tempdir().unwrap();
        let names = vec!["teleop-a".to_string(), "play-b".to_string()];
        // A real second process reads `play-b` (util-linux flock holding it shared, as a
        // training run holds it); the other dataset is free.
        let lock = dataset_lock_path(dest.path(), "play-b");
        std::fs::write(&lock, "").unwrap();
        let mut reader = std::process::Command::new("flock")
            .args(["-s", "-o"])
            .arg(&lock)
            .args(["sleep", "30"])
            .spawn()
            .expect("flock(1) available");
        let t0 = std::time::Instant::now();
        let e = loop {
            match rebuild_locks(dest.path(), &names) {
                Err(e) => break e.to_string(),
                Ok(held) => {
                    drop(held);
                    assert!(
                        t0.elapsed().as_secs() < 10,
                        "the reader never took its lock"
                    );
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
            }
        };
        assert!(
            e.contains("dataset 'play-b'") && e.contains("being read"),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
        // Readers do not exclude each other: this process reads it too, beside the other.
        let mine = read_locks(dest.path(), &names).unwrap();
        reader.kill().unwrap();
        reader.wait().unwrap();
        // This process's own read lock still refuses a rebuild (another open file description).
        let e = rebuild_locks(dest.path(), &names).unwrap_err().to_string();
        assert!(e.contains("dataset 'teleop-a'"), "{e}");
        drop(mine);
        // Nobody reads any more: the rebuild may go ahead, holding both.
        assert_eq!(rebuild_locks(dest.path(), &names).unwrap().len(), 2);
    }

    fn built(name: &str) -> DatasetStatus {
        DatasetStatus {
            name: name.into(),
            profile: "teleop".into(),
            embodiments: vec!["Panda".into()],
            tasks: vec!["drawer".into()],
            episodes: 1,
            seed: 0,
            suite: "robosuite".into(),
            intended_tier: None,
            status: BuildStatus::Built,
            estimated_steps: None,
            problem: None,
        }
    }

    #[test]
    fn a_truncated_or_missing_file_makes_a_built_dataset_stale() {
        let d = tempfile::tempdir().unwrap();
        let ds = d.path().join("ds");
        std::fs::create_dir_all(ds.join("data/chunk-000")).unwrap();
        std::fs::create_dir_all(ds.join("meta")).unwrap();
        let parquet = ds.join("data/chunk-000/file-000.parquet");
        std::fs::write(&parquet, vec![7u8; 1000]).unwrap();
        std::fs::write(ds.join("meta/info.json"), b"{}").unwrap();
        // First sight: no record yet, it is recorded and stays built.
        let mut st = vec![built("ds")];
        verify_built(d.path(), &mut st);
        assert_eq!(st[0].status, BuildStatus::Built);
        assert_eq!(verify_files(d.path(), "ds"), Ok(true));
        // A torn write (disk full) leaves the parquet short: stale, naming the file.
        std::fs::write(&parquet, vec![7u8; 600]).unwrap();
        let mut st = vec![built("ds")];
        verify_built(d.path(), &mut st);
        assert_eq!(st[0].status, BuildStatus::Stale);
        let why = st[0].problem.clone().unwrap();
        assert!(
            why.contains("file-000.parquet is 600 bytes, 1000 when built"),
            "{why}"
        );
        // Missing and extra files too.
        std::fs::remove_file(&parquet).unwrap();
        assert!(verify_files(d.path(), "ds")
            .unwrap_err()
            .contains("is missing"));
        std::fs::write(&parquet, vec![7u8; 1000]).unwrap();
        std::fs::write(ds.join("meta/notes.txt"), b"x").unwrap();
        assert_eq!(verify_files(d.path(), "ds"), Ok(true));
        std::fs::write(ds.join("data/chunk-000/file-001.parquet"), b"x").unwrap();
        assert!(verify_files(d.path(), "ds")
            .unwrap_err()
            .contains("file-001.parquet was not there when built"));
        // Missing and stale statuses from Python are left as they are.
        let mut st = vec![DatasetStatus {
            status: BuildStatus::Missing,
            ..built("other")
        }];
        verify_built(d.path(), &mut st);
        assert_eq!(st[0].status, BuildStatus::Missing);
    }

    #[test]
    fn an_import_is_checked_against_its_record_sizes_first_then_the_hash() {
        let d = tempfile::tempdir().unwrap();
        let root = d.path().join("root");
        let ds = d.path().join("ds");
        std::fs::create_dir_all(ds.join("data")).unwrap();
        let parquet = ds.join("data/file-000.parquet");
        std::fs::write(&parquet, vec![1u8; 100]).unwrap();
        let p = ds.to_string_lossy().into_owned();
        let never = || -> Result<String> { panic!("the hash is not asked for") };
        // No record (an import made before records): nothing to compare against.
        assert!(!verify_import(None, "x", &p, never).unwrap());
        record_import(&root, "x", &ds, "h1").unwrap();
        let rec = read_import_record(&root, "x").unwrap().expect("recorded");
        assert_eq!(rec.files["data/file-000.parquet"], 100);
        assert!(verify_import(Some(&rec), "x", &p, || Ok("h1".into())).unwrap());
        // Same sizes, another hash.
        let e = verify_import(Some(&rec), "x", &p, || Ok("h2".into()))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(
                "import 'x' changed since `bench data import`: content hash h1 at import, h2 now"
            ) && e.contains("bench data remove x"),
            "{e}"
        );
        // Another size: named without hashing.
        std::fs::write(&parquet, vec![1u8; 90]).unwrap();
        let e = verify_import(Some(&rec), "x", &p, never)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("data/file-000.parquet is 90 bytes, 100 at import"),
            "{e}"
        );
        std::fs::remove_file(&parquet).unwrap();
        let e = verify_import(Some(&rec), "x", &p, never)
            .unwrap_err()
            .to_string();
        assert!(e.contains("data/file-000.parquet is missing"), "{e}");
        std::fs::remove_dir_all(&ds).unwrap();
        let e = verify_import(Some(&rec), "x", &p, never)
            .unwrap_err()
            .to_string();
        assert!(e.contains("the folder is gone"), "{e}");
        // Removing the import removes its record; removing again is fine.
        remove_import_record(&root, "x").unwrap();
        assert!(read_import_record(&root, "x").unwrap().is_none());
        remove_import_record(&root, "x").unwrap();
    }

    #[test]
    fn manifests_map_to_cache_folders() {
        let root = Path::new("/r");
        let c = crate::paths::cache_dir(root).join("corpus");
        assert_eq!(dest_for(root, "default"), c.join("default"));
        assert_eq!(
            dest_for(root, "envs/collect/corpus/heldout-smoke.toml"),
            c.join("heldout-smoke")
        );
        assert_eq!(dest_for(root, "x/corpus-mine.toml"), c.join("mine"));
        assert_eq!(manifest_arg(root, "smoke"), "smoke");
        assert_eq!(manifest_arg(root, "a/b.toml"), "/r/a/b.toml");
        assert_eq!(manifest_arg(root, "/abs/b.toml"), "/abs/b.toml");
    }

    #[test]
    fn the_corpus_fingerprint_follows_the_datasets_metadata() {
        let d = tempfile::tempdir().unwrap();
        let a = d.path().join("a");
        std::fs::create_dir_all(a.join("meta")).unwrap();
        std::fs::write(
            a.join("meta/pyramidbench.json"),
            b"{\"fingerprint\": \"1\"}",
        )
        .unwrap();
        let ds = vec![a.to_string_lossy().into_owned()];
        let f1 = corpus_fingerprint(&ds, &[]).unwrap();
        assert_eq!(f1, corpus_fingerprint(&ds, &[]).unwrap());
        assert_ne!(
            f1,
            corpus_fingerprint(&[], &ds).unwrap(),
            "train vs held-out"
        );
        std::fs::write(
            a.join("meta/pyramidbench.json"),
            b"{\"fingerprint\": \"2\"}",
        )
        .unwrap();
        assert_ne!(f1, corpus_fingerprint(&ds, &[]).unwrap());
    }
}
