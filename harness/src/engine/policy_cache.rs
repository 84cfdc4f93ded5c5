//! The policy cache: a baseline (method, training seed) already trained and evaluated on the
//! same inputs is taken from `cache/baselines/<key>/` instead of being trained and evaluated again,
//! so trying one more strategy costs one method, not five.
//!
//! The key is SHA-256 over everything the baseline's trials depend on:
//! - the corpus fingerprint: every training and held-out dataset's `meta/pyramidbench.json`
//!   (its content fingerprint, collection code hash, manifest entry and profile);
//! - the preset's contents (less `name`, `seeds`, `baselines` and `record`, which do not change
//!   one (method, seed)'s trials);
//! - the training unit itself (method, seed, strategy config with β̂, datasets with their q,
//!   steps, batch, the policy design / trainer config, the validation split);
//! - the evaluation plan (cells, control path, trials per cell, step cap) and evaluation seed;
//! - the code: the running `bench` executable and every `.py` / `.toml` / `.rs` file under
//!   `policies/`, `envs/` and `embodiments/`.
//!
//! An entry holds `entry.json` (what the key covered), `trials.jsonl` (every trial of the
//! (method, seed), no fault), `weights.csv` and `train.json`. It is written to a temporary
//! sibling and renamed into place under an exclusive lock on `<key>.lock`, so a reader sees a
//! whole entry or none.
use super::EvalGrid;
use crate::errors::{BenchError, Result};
use crate::presets::Preset;
use crate::results::{self, TrialRecord, WeightRow};
use crate::training::{TrainJob, TrainOutput};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Bumped when the entry format or the key's meaning changes.
const FORMAT: u64 = 1;

/// `cache/baselines/`.
pub fn cache_root(root: &Path) -> PathBuf {
    crate::paths::cache_dir(root).join("baselines")
}

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// The code fingerprint: the running executable and the Python / TOML / Rust sources under
/// `policies/`, `envs/`, `embodiments/` of `root` (build output and caches skipped).
pub fn code_fingerprint(root: &Path) -> Result<String> {
    let mut h = Sha256::new();
    let exe = std::env::current_exe().map_err(|e| BenchError::io("current executable", e))?;
    h.update(std::fs::read(&exe).map_err(|e| BenchError::io(&exe, e))?);
    let mut files = Vec::new();
    for d in ["policies", "envs", "embodiments"] {
        collect_sources(&root.join(d), &mut files)?;
    }
    files.sort();
    for f in files {
        h.update(
            f.strip_prefix(root)
                .unwrap_or(&f)
                .to_string_lossy()
                .as_bytes(),
        );
        h.update([0u8]);
        h.update(std::fs::read(&f).map_err(|e| BenchError::io(&f, e))?);
    }
    Ok(hex(&h.finalize()))
}

fn collect_sources(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for e in rd {
        let p = e.map_err(|e| BenchError::io(dir, e))?.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if p.is_dir() {
            if !matches!(name, "target" | "__pycache__") && !name.starts_with('.') {
                collect_sources(&p, out)?;
            }
        } else if name.ends_with(".py") || name.ends_with(".toml") || name.ends_with(".rs") {
            out.push(p);
        }
    }
    Ok(())
}

/// What a key covers (kept in `entry.json` for a person to read).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct KeyParts {
    pub format: u64,
    pub corpus: String,
    pub code: String,
    pub preset: serde_json::Value,
    pub job: serde_json::Value,
    pub cells: Vec<(String, String, String)>,
    pub control: String,
    pub trials: u64,
    pub max_steps: Option<u64>,
    pub eval_seed: u64,
}

/// The shared parts of every key of one run; [`Keyer::key`] adds the training unit.
pub struct Keyer {
    corpus: String,
    code: String,
    preset: serde_json::Value,
    cells: Vec<(String, String, String)>,
    control: String,
    trials: u64,
    max_steps: Option<u64>,
    eval_seed: u64,
}

impl Keyer {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        root: &Path,
        preset: &Preset,
        datasets: &[String],
        heldout: &[String],
        plan: &EvalGrid,
        trials: u64,
        max_steps: Option<u64>,
        eval_seed: u64,
    ) -> Result<Keyer> {
        let mut p = preset.clone();
        p.name = String::new();
        p.seeds = 0;
        p.baselines = Vec::new();
        p.record = 0;
        Ok(Keyer {
            corpus: crate::corpus::corpus_fingerprint(datasets, heldout)?,
            code: code_fingerprint(root)?,
            preset: serde_json::to_value(&p).unwrap_or_default(),
            cells: plan
                .pairs
                .iter()
                .map(|c| (c.suite.clone(), c.task.clone(), c.robot.clone()))
                .collect(),
            control: format!("{:?}", plan.control),
            trials,
            max_steps,
            eval_seed,
        })
    }

    /// The key parts of one training unit (its output folder is not part of it).
    pub fn parts(&self, job: &TrainJob) -> KeyParts {
        let mut j = job.clone();
        j.out_dir = String::new();
        KeyParts {
            format: FORMAT,
            corpus: self.corpus.clone(),
            code: self.code.clone(),
            preset: self.preset.clone(),
            job: serde_json::to_value(&j).unwrap_or_default(),
            cells: self.cells.clone(),
            control: self.control.clone(),
            trials: self.trials,
            max_steps: self.max_steps,
            eval_seed: self.eval_seed,
        }
    }

    pub fn key(&self, job: &TrainJob) -> String {
        key_of(&self.parts(job))
    }
}

pub fn key_of(parts: &KeyParts) -> String {
    let bytes = serde_json::to_vec(parts).unwrap_or_default();
    hex(&Sha256::digest(&bytes))
}

/// A cache entry, read back.
#[derive(Debug, Clone)]
pub struct Entry {
    pub key: String,
    pub trials: Vec<TrialRecord>,
    pub weights: Vec<WeightRow>,
    pub train: TrainOutput,
}

const ENTRY_FILE: &str = "entry.json";
const TRAIN_FILE: &str = "train.json";
const WEIGHTS_FILE: &str = "weights.csv";

const CHECKSUM_FILE: &str = "checksum.json";

/// `checksum.json`: whose entry this is and a hash of its content, written before `entry.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Checksum {
    key: String,
    method: String,
    seed: u64,
    eval_seed: u64,
    /// SHA-256 over `trials.jsonl`, `weights.csv` and `train.json`.
    content: String,
}

fn content_sha(dir: &Path) -> Result<String> {
    let mut h = Sha256::new();
    for f in [results::TRIALS_FILE, WEIGHTS_FILE, TRAIN_FILE] {
        let p = dir.join(f);
        let bytes = std::fs::read(&p).map_err(|e| BenchError::io(&p, e))?;
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(bytes);
    }
    Ok(hex(&h.finalize()))
}

/// The entry of `parts` (for `method`, `seed`) when there is one and it is whole and its own:
/// `entry.json` is these key parts, `checksum.json` names this key, method, seed and evaluation
/// seed and matches the content, and `trials.jsonl` holds exactly the planned trials (each
/// (cell, trial) once, no fault, every trial seed the episode of (eval seed, task, robot,
/// trial)). An entry that fails any of these is named in one line (`warn`), moved aside
/// (`<key>.bad-<time>`) and not used, so the baseline is trained again and stored anew.
pub fn load_checked(
    root: &Path,
    parts: &KeyParts,
    method: &str,
    seed: u64,
    warn: &mut dyn FnMut(String),
) -> Result<Option<Entry>> {
    load_checked_in(&cache_root(root), parts, method, seed, warn)
}

/// [`load_checked`] of an entry under `base` instead of `cache/baselines/` (the validate
/// stage's `cache/validate/`: the same entries, checked the same way).
pub fn load_checked_in(
    base: &Path,
    parts: &KeyParts,
    method: &str,
    seed: u64,
    warn: &mut dyn FnMut(String),
) -> Result<Option<Entry>> {
    let key = key_of(parts);
    let dir = base.join(&key);
    if !dir.exists() {
        return Ok(None);
    }
    match check_entry(&dir, &key, parts, method, seed) {
        Ok(e) => Ok(Some(e)),
        Err(why) => {
            let stamp = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0);
            let aside = base.join(format!("{key}.bad-{stamp}"));
            let moved = match std::fs::rename(&dir, &aside) {
                Ok(()) => format!("moved aside to {}", aside.display()),
                Err(e) => format!("not moved aside ({e})"),
            };
            warn(format!(
                "cache entry {} is not usable: {why}; {moved}, training {method} seed {seed} again",
                dir.display()
            ));
            Ok(None)
        }
    }
}

fn check_entry(
    dir: &Path,
    key: &str,
    parts: &KeyParts,
    method: &str,
    seed: u64,
) -> std::result::Result<Entry, String> {
    let stored: KeyParts = results::read_json(&dir.join(ENTRY_FILE)).map_err(|e| e.to_string())?;
    // (Compared by the fields without floats: a JSON round trip need not keep a float's bits.)
    if (
        stored.format,
        &stored.cells,
        stored.trials,
        stored.max_steps,
        stored.eval_seed,
    ) != (
        parts.format,
        &parts.cells,
        parts.trials,
        parts.max_steps,
        parts.eval_seed,
    ) || (&stored.corpus, &stored.code, &stored.control)
        != (&parts.corpus, &parts.code, &parts.control)
    {
        return Err(format!("{ENTRY_FILE} is another key's"));
    }
    let sum: Checksum = results::read_json(&dir.join(CHECKSUM_FILE)).map_err(|e| e.to_string())?;
    if sum.key != key
        || sum.method != method
        || sum.seed != seed
        || sum.eval_seed != parts.eval_seed
    {
        return Err(format!(
            "{CHECKSUM_FILE} is of {} seed {} (eval seed {}, key {:.12})",
            sum.method, sum.seed, sum.eval_seed, sum.key
        ));
    }
    if content_sha(dir).map_err(|e| e.to_string())? != sum.content {
        return Err("its content does not match its checksum (edited or torn)".into());
    }
    let trials = results::read_trials(dir).map_err(|e| e.to_string())?;
    let mut want: std::collections::BTreeSet<(String, String, u64)> = parts
        .cells
        .iter()
        .flat_map(|(_, task, robot)| {
            (0..parts.trials).map(move |t| (task.clone(), robot.clone(), t))
        })
        .collect();
    let planned = want.len();
    for t in &trials {
        let here = format!("{} {} trial {}", t.task, t.embodiment, t.trial);
        if t.method != method || t.seed != seed || t.fault.is_some() {
            return Err(format!(
                "trial {here} is of {} seed {} or a fault",
                t.method, t.seed
            ));
        }
        if t.trial_seed != crate::seed::trial_seed(parts.eval_seed, &t.task, &t.embodiment, t.trial)
        {
            return Err(format!(
                "trial {here} is not an episode of eval seed {}",
                parts.eval_seed
            ));
        }
        if !want.remove(&(t.task.clone(), t.embodiment.clone(), t.trial)) {
            return Err(format!("trial {here} is not planned or logged twice"));
        }
    }
    if !want.is_empty() {
        return Err(format!(
            "{} of {planned} planned trials missing",
            want.len()
        ));
    }
    let train: TrainOutput =
        results::read_json(&dir.join(TRAIN_FILE)).map_err(|e| e.to_string())?;
    if train.method != method || train.seed != seed {
        return Err(format!(
            "{TRAIN_FILE} is of {} seed {}",
            train.method, train.seed
        ));
    }
    Ok(Entry {
        key: key.to_string(),
        trials,
        weights: results::read_weights(&dir.join(WEIGHTS_FILE)).map_err(|e| e.to_string())?,
        train,
    })
}

/// Stores an entry (unless one is there already): a temporary folder, then a rename, under an
/// exclusive lock on `cache/baselines/<key>.lock`.
pub fn store(
    root: &Path,
    parts: &KeyParts,
    trials: &[TrialRecord],
    weights: &[WeightRow],
    train: &TrainOutput,
) -> Result<String> {
    store_in(&cache_root(root), parts, trials, weights, train)
}

/// [`store`] under `base` instead of `cache/baselines/`.
pub fn store_in(
    base: &Path,
    parts: &KeyParts,
    trials: &[TrialRecord],
    weights: &[WeightRow],
    train: &TrainOutput,
) -> Result<String> {
    let key = key_of(parts);
    let base = base.to_path_buf();
    std::fs::create_dir_all(&base).map_err(|e| BenchError::io(&base, e))?;
    let _lock = crate::paths::FileLock::wait(&base.join(format!("{key}.lock")))?;
    let dest = base.join(&key);
    if dest.join(ENTRY_FILE).is_file() {
        return Ok(key);
    }
    let tmp = base.join(format!(".{key}.tmp-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| BenchError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| BenchError::io(&tmp, e))?;
    results::append_trials(&tmp, trials)?;
    results::write_weights(&tmp.join(WEIGHTS_FILE), weights)?;
    results::write_json(&tmp.join(TRAIN_FILE), train)?;
    let sum = Checksum {
        key: key.clone(),
        method: train.method.clone(),
        seed: train.seed,
        eval_seed: parts.eval_seed,
        content: content_sha(&tmp)?,
    };
    results::write_json(&tmp.join(CHECKSUM_FILE), &sum)?;
    // entry.json last: its presence marks a whole entry.
    results::write_json(&tmp.join(ENTRY_FILE), parts)?;
    if dest.exists() {
        // A partial leftover (no entry.json) from a crash before this format's rename.
        std::fs::remove_dir_all(&dest).map_err(|e| BenchError::io(&dest, e))?;
    }
    std::fs::rename(&tmp, &dest).map_err(|e| BenchError::io(&dest, e))?;
    Ok(key)
}
