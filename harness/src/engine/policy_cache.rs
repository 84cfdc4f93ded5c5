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

/// The entry of `key` when there is a whole one holding `expected` trials.
pub fn load(root: &Path, key: &str, expected: usize) -> Result<Option<Entry>> {
    let dir = cache_root(root).join(key);
    if !dir.join(ENTRY_FILE).is_file() {
        return Ok(None);
    }
    let trials = results::read_trials(&dir)?;
    if trials.len() != expected || trials.iter().any(|t| t.fault.is_some()) {
        return Ok(None);
    }
    Ok(Some(Entry {
        key: key.to_string(),
        trials,
        weights: results::read_weights(&dir.join(WEIGHTS_FILE))?,
        train: results::read_json(&dir.join(TRAIN_FILE))?,
    }))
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
    let key = key_of(parts);
    let base = cache_root(root);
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
    // entry.json last: its presence marks a whole entry.
    results::write_json(&tmp.join(ENTRY_FILE), parts)?;
    if dest.exists() {
        // A partial leftover (no entry.json) from a crash before this format's rename.
        std::fs::remove_dir_all(&dest).map_err(|e| BenchError::io(&dest, e))?;
    }
    std::fs::rename(&tmp, &dest).map_err(|e| BenchError::io(&dest, e))?;
    Ok(key)
}
