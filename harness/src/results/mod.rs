//! The run folder: the one format the evaluation engine writes and the report and regression
//! commands read.
//!
//! ```text
//! RUN_DIR/run.json        RunMeta
//! RUN_DIR/trials.jsonl    one TrialRecord per line, append-only (append_trial)
//! RUN_DIR/summary.json    Summary, derived from trials.jsonl (build_summary / write_summary)
//! RUN_DIR/weights/<method>-seed<k>.csv   step,kind,index,name,value (WeightRow, write_weights)
//! RUN_DIR/quality.json    [QualityRow]
//! RUN_DIR/scaling.json    optional Scaling
//! ```
//!
//! The engine must write through these types and functions so the formats match: build a
//! [`TrialRecord`] per finished trial and call [`append_trial`]; before (re)starting, read
//! [`read_trials`] and skip every [`TrialKey`] already present (resume); at the end call
//! [`write_summary`]. Nothing counts twice: [`build_summary`] keeps the first record of each key.
pub mod admit;
pub mod fingerprint;
pub mod reference;

use crate::errors::{BenchError, Result};
use crate::paths::write_atomic;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const RUN_FILE: &str = "run.json";
pub const TRIALS_FILE: &str = "trials.jsonl";
pub const SUMMARY_FILE: &str = "summary.json";
pub const QUALITY_FILE: &str = "quality.json";
pub const SCALING_FILE: &str = "scaling.json";
pub const WEIGHTS_DIR: &str = "weights";

/// Seen or unseen embodiment (the simulator boundary's [`crate::sim::Split`], the word every
/// run-folder file uses).
pub use crate::sim::Split;

/// Which embodiments are seen in training and which are held out.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Embodiments {
    pub seen: Vec<String>,
    pub unseen: Vec<String>,
}

/// `run.json`: what the run was asked to do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMeta {
    pub preset: String,
    pub methods: Vec<String>,
    pub seeds: Vec<u64>,
    pub trials: u64,
    pub tasks: Vec<String>,
    pub embodiments: Embodiments,
    pub suite: String,
    /// When the run started (RFC 3339).
    pub started: String,
    /// The command line that made the run.
    pub command: String,
    pub git_rev: String,
    /// Control path of the robosuite tasks (`native` | `robosuite`); runs made before the
    /// native control step existed read as `robosuite`.
    #[serde(default = "legacy_control")]
    pub controller: crate::sim::ControlPath,
    /// Number of training datasets, for the dataset-count sweep (Fig. 4); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n_datasets: Option<u64>,
    /// The evaluation seed every trial's episode derives from (`seed::trial_seed`, common to
    /// all methods and training seeds). Absent in folders made before common evaluation
    /// episodes, whose trial seeds also depended on the method and training seed: such a
    /// folder is read (reports) but never resumed.
    #[serde(default)]
    pub eval_seed: Option<u64>,
    /// The baselines among `methods` (the preset's `baselines` or `--baselines`).
    #[serde(default)]
    pub baselines: Vec<String>,
    /// The β̂ the strategies used and where it came from (`measured (...)`, `preset`, or a
    /// `fallback: ...`); written once the pipeline has resolved it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beta: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beta_source: Option<String>,
    /// The corpus fingerprint (`corpus::corpus_fingerprint`) the β̂ fit and the baseline
    /// cache are keyed by.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corpus_fingerprint: Option<String>,
    /// What the results depend on beyond the fields above (`engine::fingerprint`): the
    /// resolved preset contents, manifest hashes, then the corpus fingerprint and β̂. A folder
    /// is resumed only by a run with the same; absent in folders made before fingerprints
    /// (resumed with a warning, and the current one recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<fingerprint::Fingerprint>,
}

/// `reused.json`: one (method, seed) of a run taken from the policy cache.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reused {
    pub method: String,
    pub seed: u64,
    /// The cache entry (`cache/baselines/<key>`).
    pub key: String,
}

pub const REUSED_FILE: &str = "reused.json";

/// Methods all of whose (method, seed) entries in `reused` came from the cache, given that
/// every seed listed for a method is reused (a method with a fresh seed is not listed at all
/// by the pipeline: see `engine::reuse`).
pub fn reused_methods(reused: &[Reused]) -> std::collections::BTreeSet<String> {
    reused.iter().map(|r| r.method.clone()).collect()
}

fn legacy_control() -> crate::sim::ControlPath {
    crate::sim::ControlPath::Robosuite
}

/// One finished trial: one line of `trials.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    pub method: String,
    pub seed: u64,
    pub task: String,
    pub embodiment: String,
    pub split: Split,
    pub trial: u64,
    pub trial_seed: u64,
    pub success: bool,
    pub steps: u64,
    #[serde(rename = "return")]
    pub ret: f64,
    pub wall_s: f64,
    /// The best task stage the episode reached (0..1, 1 = success: the task's `progress`, see
    /// envs/README.md); 0 in logs written before it was recorded.
    #[serde(default)]
    pub progress: f64,
    /// Why the episode failed abnormally (simulator error, NaN action...); counted as a failure.
    pub error: Option<String>,
    /// An infrastructure error (a worker lost twice, a recording or file that could not be
    /// written): the trial is not an outcome. It counts in no rate, a rerun redoes it, and the
    /// report lists it apart. Absent from the line when there is none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<String>,
}

/// The identity of a trial: a resumed run skips keys already logged; summaries count each once.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TrialKey {
    pub method: String,
    pub seed: u64,
    pub task: String,
    pub embodiment: String,
    pub trial: u64,
}

impl TrialRecord {
    pub fn key(&self) -> TrialKey {
        TrialKey {
            method: self.method.clone(),
            seed: self.seed,
            task: self.task.clone(),
            embodiment: self.embodiment.clone(),
            trial: self.trial,
        }
    }
}

/// One cell of `summary.json`: a method × seed × task × embodiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryCell {
    pub method: String,
    pub seed: u64,
    pub task: String,
    pub embodiment: String,
    pub split: Split,
    pub trials: u64,
    pub successes: u64,
    pub rate: f64,
    /// Trials whose record carried an error (they are included in `trials` as failures).
    #[serde(default)]
    pub errors: u64,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Summary {
    pub cells: Vec<SummaryCell>,
    /// The test behind `verdict` and `best` (written by `stats::summary::summary`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub verdict_test: Option<String>,
    /// The seed-level verdict of every method against Uniform, per task and split and on the
    /// split's average.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub verdict: Vec<VerdictEntry>,
    /// Per task (or average) and split, the best method by the seed-level test, if any.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub best: Vec<BestEntry>,
}

/// One seed-level verdict of `summary.json`: `method` against `baseline` on `task` (`None`: the
/// split's average over tasks). Rates are fractions (0..1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VerdictEntry {
    pub method: String,
    pub baseline: String,
    pub task: Option<String>,
    pub split: Split,
    pub seeds: u64,
    pub baseline_seeds: u64,
    pub mean: f64,
    pub baseline_mean: f64,
    /// mean − baseline_mean.
    pub diff: f64,
    /// Its 95% interval over training seeds (Welch); `None` when not tested.
    pub diff_ci95: Option<[f64; 2]>,
    pub t: Option<f64>,
    pub df: Option<f64>,
    pub p: Option<f64>,
    /// "‡", "†" or "".
    pub mark: String,
    /// Why there is no test ("n/a: ..."); `None` when there is one.
    pub not_tested: Option<String>,
    /// P(a training run of `method` beats one of `baseline`).
    pub prob_improvement: Option<f64>,
    pub prob_improvement_ci95: Option<[f64; 2]>,
    /// Secondary, about these trained policies (not the method's verdict): the exact paired
    /// test on the trials pooled over seeds.
    pub these_trained_policies: Option<PairedEntry>,
}

/// The exact paired (McNemar) test of `summary.json`'s verdict entries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairedEntry {
    /// Discordant pairs won by the method, by the baseline; all pairs.
    pub method_wins: u64,
    pub baseline_wins: u64,
    pub pairs: u64,
    pub p: f64,
}

/// A column's best row of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestEntry {
    pub task: Option<String>,
    pub split: Split,
    /// `None`: the highest mean is not separated from every other row at p < 0.05.
    pub method: Option<String>,
}

/// One row of `weights/<method>-seed<k>.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightRow {
    pub step: u64,
    pub kind: WeightKind,
    /// Tier index (1-based, as in the paper) or dataset index (0-based), per kind; 0 for loss.
    pub index: u64,
    pub name: String,
    pub value: f64,
}

/// What a weights row holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightKind {
    /// w(t) summed per tier.
    WeightTier,
    /// w(t) per dataset.
    WeightDataset,
    /// G_k(t), the gradient alignment of tier k.
    Alignment,
    /// |g_k(t)|, the norm of tier k's gradient at an online update (Eq. 7 favours the tier
    /// with the largest w_k |g_k|; docs/theory.md).
    GradNorm,
    /// The training loss.
    Loss,
    /// One entry <g_i, g_j> of the per-tier gradient Gram matrix at an online update: index
    /// (i − 1)·K + (j − 1) over tier ids i, j (1-based), name `tier{i}.tier{j}`; all K×K entries.
    Gram,
    /// The step at which a tier's weight first passed [`crate::theory::online::COLLAPSE`] (one
    /// row at most; index = name's tier, value = its weight; absent where none did, or where the
    /// tier started above it).
    Collapse,
}

impl WeightKind {
    pub fn as_str(self) -> &'static str {
        match self {
            WeightKind::WeightTier => "weight_tier",
            WeightKind::WeightDataset => "weight_dataset",
            WeightKind::Alignment => "alignment",
            WeightKind::GradNorm => "grad_norm",
            WeightKind::Loss => "loss",
            WeightKind::Gram => "gram",
            WeightKind::Collapse => "collapse",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        match s {
            "weight_tier" => Some(WeightKind::WeightTier),
            "weight_dataset" => Some(WeightKind::WeightDataset),
            "alignment" => Some(WeightKind::Alignment),
            "grad_norm" => Some(WeightKind::GradNorm),
            "loss" => Some(WeightKind::Loss),
            "gram" => Some(WeightKind::Gram),
            "collapse" => Some(WeightKind::Collapse),
            _ => None,
        }
    }
}

/// One row of `quality.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QualityRow {
    pub dataset: String,
    pub profile: String,
    pub embodiments: Vec<String>,
    pub size: u64,
    pub q: f64,
    pub tier: u64,
    /// q of each proxy seed (empty in runs written before issue 28).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub q_per_seed: Vec<f64>,
    /// Ground truth recorded at collection (`crate::corpus::GroundTruth`; None where unknown).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intended_tier: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label_error: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failed_share: Option<f64>,
    /// The proxy variant that made q (`crate::presets::QUALITY_VARIANTS`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    /// Downstream value: the success rate, on the dataset's own (task, robot) cells, of a policy
    /// trained on the dataset alone (`bench quality --validate`; None where not measured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub downstream: Option<f64>,
}

/// One point of the scaling fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScalingPoint {
    pub n: u64,
    pub loss: f64,
}

/// `scaling.json`: L(N) = A·N^(−β) + L∞ fitted to points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scaling {
    pub points: Vec<ScalingPoint>,
    #[serde(rename = "A")]
    pub a: f64,
    pub beta: f64,
    #[serde(rename = "L_inf")]
    pub l_inf: f64,
}

/// The CSV header of a weights file.
pub const WEIGHTS_HEADER: &str = "step,kind,index,name,value";

/// The weights file of one training run.
/// Where `bench run` trains each (method, seed): `policies/<method>-seed<s>/`.
pub const POLICIES_DIR: &str = "policies";

pub fn weights_path(run_dir: &Path, method: &str, seed: u64) -> PathBuf {
    run_dir
        .join(WEIGHTS_DIR)
        .join(format!("{method}-seed{seed}.csv"))
}

/// Appends one trial to `trials.jsonl` (one line, flushed and synced before returning).
pub fn append_trial(run_dir: &Path, rec: &TrialRecord) -> Result<()> {
    append_trials(run_dir, std::slice::from_ref(rec))
}

/// Appends several trials with one write and one sync (e.g. one worker message's batch).
pub fn append_trials(run_dir: &Path, recs: &[TrialRecord]) -> Result<()> {
    let path = run_dir.join(TRIALS_FILE);
    std::fs::create_dir_all(run_dir).map_err(|e| BenchError::io(run_dir, e))?;
    let mut line = String::new();
    for rec in recs {
        line.push_str(&serde_json::to_string(rec).map_err(|e| json_err(&path, e))?);
        line.push('\n');
    }
    append_lines(&path, line.as_bytes())
}

/// The file a torn tail of `path` is moved to (`trials.jsonl` → `trials.jsonl.torn`).
pub fn torn_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".torn");
    path.with_file_name(name)
}

/// Appends whole lines (`bytes` ends with a newline) to an append-only log, synced. A torn tail
/// left by a kill or a full disk (bytes after the last newline) is first moved aside to
/// [`torn_path`] and cut off, so the new lines never land on a fragment and every line stays whole.
pub fn append_lines(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::{Read, Seek, SeekFrom};
    let io = |e| BenchError::io(path, e);
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .read(true)
        .append(true)
        .open(path)
        .map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    if len > 0 {
        let mut last = [0u8; 1];
        f.seek(SeekFrom::Start(len - 1)).map_err(io)?;
        f.read_exact(&mut last).map_err(io)?;
        if last[0] != b'\n' {
            // Find the start of the torn line, reading backwards in blocks.
            let mut end = len;
            let mut cut = 0;
            let mut buf = vec![0u8; 64 * 1024];
            'outer: while end > 0 {
                let start = end.saturating_sub(buf.len() as u64);
                let n = (end - start) as usize;
                f.seek(SeekFrom::Start(start)).map_err(io)?;
                f.read_exact(&mut buf[..n]).map_err(io)?;
                if let Some(i) = buf[..n].iter().rposition(|&b| b == b'\n') {
                    cut = start + i as u64 + 1;
                    break 'outer;
                }
                end = start;
            }
            let mut tail = Vec::with_capacity((len - cut) as usize);
            f.seek(SeekFrom::Start(cut)).map_err(io)?;
            f.read_to_end(&mut tail).map_err(io)?;
            tail.push(b'\n');
            let torn = torn_path(path);
            let mut t = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&torn)
                .map_err(|e| BenchError::io(&torn, e))?;
            t.write_all(&tail).map_err(|e| BenchError::io(&torn, e))?;
            t.sync_data().map_err(|e| BenchError::io(&torn, e))?;
            f.set_len(cut).map_err(io)?;
        }
    }
    f.write_all(bytes).map_err(io)?;
    f.sync_data().map_err(io)
}

/// Reads `trials.jsonl`. A last line cut short by a kill (no trailing newline, not valid JSON) is
/// ignored; any other bad line is an error naming its line number.
pub fn read_trials(run_dir: &Path) -> Result<Vec<TrialRecord>> {
    Ok(read_trials_numbered(run_dir)?
        .into_iter()
        .map(|(_, r)| r)
        .collect())
}

/// [`read_trials`] with each record's line number (1-based).
pub fn read_trials_numbered(run_dir: &Path) -> Result<Vec<(usize, TrialRecord)>> {
    let path = run_dir.join(TRIALS_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(BenchError::io(&path, e)),
    };
    let complete_last = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<TrialRecord>(line) {
            Ok(r) => out.push((i + 1, r)),
            Err(_) if i + 1 == lines.len() && !complete_last => {}
            Err(e) => {
                return Err(BenchError::Config {
                    path: path.clone(),
                    reason: format!("line {}: {e}", i + 1),
                })
            }
        }
    }
    Ok(out)
}

/// The keys already logged with an outcome, for resuming a run (a faulted trial is not done).
pub fn done_keys(trials: &[TrialRecord]) -> HashSet<TrialKey> {
    trials
        .iter()
        .filter(|t| t.fault.is_none())
        .map(TrialRecord::key)
        .collect()
}

/// Keeps the first outcome record of every key, in order; faulted records are left out.
pub fn dedup_trials(trials: &[TrialRecord]) -> Vec<TrialRecord> {
    let mut seen = HashSet::new();
    trials
        .iter()
        .filter(|t| t.fault.is_none() && seen.insert(t.key()))
        .cloned()
        .collect()
}

/// The faulted trials still without an outcome (the first fault of each key), in order.
pub fn open_faults(trials: &[TrialRecord]) -> Vec<TrialRecord> {
    let done = done_keys(trials);
    let mut seen = HashSet::new();
    trials
        .iter()
        .filter(|t| t.fault.is_some() && !done.contains(&t.key()) && seen.insert(t.key()))
        .cloned()
        .collect()
}

/// Successes, trials and errored trials of a group of trials.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    pub successes: u64,
    pub trials: u64,
    /// Trials whose record carried an error (counted in `trials` as failures).
    pub errors: u64,
}

/// The one pass that pools trial outcomes: every trial counted once (its first outcome record;
/// faulted records are not outcomes), into each of the groups `groups(record)` names. A trial
/// is its key and its episode (the trial seed): runs of other evaluation seeds met other
/// episodes under the same keys, and pool as more episodes.
pub fn pool_trials<K: Ord>(
    trials: &[TrialRecord],
    mut groups: impl FnMut(&TrialRecord) -> Vec<K>,
) -> BTreeMap<K, Counts> {
    let mut out: BTreeMap<K, Counts> = BTreeMap::new();
    let mut seen = HashSet::new();
    for t in trials
        .iter()
        .filter(|t| t.fault.is_none() && seen.insert((t.key(), t.trial_seed)))
    {
        for k in groups(t) {
            let c = out.entry(k).or_default();
            c.successes += u64::from(t.success);
            c.trials += 1;
            c.errors += u64::from(t.error.is_some());
        }
    }
    out
}

/// Builds `summary.json` from trial records, counting each (method, seed, task, embodiment,
/// trial) once. Cells are sorted by method, seed, task, embodiment.
pub fn build_summary(trials: &[TrialRecord]) -> Summary {
    let pooled = pool_trials(trials, |t| {
        vec![(
            t.method.clone(),
            t.seed,
            t.task.clone(),
            t.embodiment.clone(),
            t.split,
        )]
    });
    let cells = pooled
        .into_iter()
        .map(|((method, seed, task, embodiment, split), c)| SummaryCell {
            method,
            seed,
            task,
            embodiment,
            split,
            trials: c.trials,
            successes: c.successes,
            rate: c.successes as f64 / c.trials as f64,
            errors: c.errors,
        })
        .collect();
    Summary {
        cells,
        ..Summary::default()
    }
}

/// Rebuilds `summary.json` from `trials.jsonl`, atomically.
pub fn write_summary(run_dir: &Path) -> Result<Summary> {
    write_summary_of(run_dir, &read_trials(run_dir)?)
}

/// Writes `summary.json` of these trial records, atomically.
pub fn write_summary_of(run_dir: &Path, trials: &[TrialRecord]) -> Result<Summary> {
    let s = build_summary(trials);
    write_json(&run_dir.join(SUMMARY_FILE), &s)?;
    Ok(s)
}

/// A run's trial log in memory: read from `trials.jsonl` once, then every finished trial is
/// appended to the file (synced) and to the records here, so a run never re-reads its log.
#[derive(Debug, Clone)]
pub struct TrialLog {
    dir: PathBuf,
    records: Vec<TrialRecord>,
    done: HashSet<TrialKey>,
}

impl TrialLog {
    /// The log of `run_dir` (empty when there is none yet).
    pub fn open(run_dir: &Path) -> Result<TrialLog> {
        let records = admit::read_admitted(run_dir)?;
        Ok(TrialLog {
            dir: run_dir.to_path_buf(),
            done: done_keys(&records),
            records,
        })
    }

    /// Every record, in the order logged (duplicates included, as in the file).
    pub fn records(&self) -> &[TrialRecord] {
        &self.records
    }

    /// The keys already logged (what a resumed run skips).
    pub fn done(&self) -> &HashSet<TrialKey> {
        &self.done
    }

    pub fn into_records(self) -> Vec<TrialRecord> {
        self.records
    }

    /// Appends one finished trial to the file and to the log (a faulted one is not done).
    pub fn append(&mut self, rec: TrialRecord) -> Result<()> {
        append_trial(&self.dir, &rec)?;
        if rec.fault.is_none() {
            self.done.insert(rec.key());
        }
        self.records.push(rec);
        Ok(())
    }
}

/// Writes any serialisable value as pretty JSON, atomically.
pub fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<()> {
    let mut s = serde_json::to_string_pretty(v).map_err(|e| json_err(path, e))?;
    s.push('\n');
    write_atomic(path, s.as_bytes())
}

/// Reads a JSON file into `T`, with the path in the error.
pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| BenchError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| json_err(path, e))
}

/// Writes a weights CSV atomically.
pub fn write_weights(path: &Path, rows: &[WeightRow]) -> Result<()> {
    let mut s = String::from(WEIGHTS_HEADER);
    s.push('\n');
    for r in rows {
        if r.name.contains([',', '\n', '"']) {
            return Err(BenchError::invalid(
                "weights name",
                format!("'{}' contains a comma, quote or newline", r.name),
            ));
        }
        s.push_str(&format!(
            "{},{},{},{},{}\n",
            r.step,
            r.kind.as_str(),
            r.index,
            r.name,
            r.value
        ));
    }
    write_atomic(path, s.as_bytes())
}

/// Reads a weights CSV.
pub fn read_weights(path: &Path) -> Result<Vec<WeightRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| BenchError::io(path, e))?;
    let bad = |line: usize, reason: String| BenchError::Config {
        path: path.to_path_buf(),
        reason: format!("line {line}: {reason}"),
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == WEIGHTS_HEADER => {}
        _ => return Err(bad(1, format!("header must be '{WEIGHTS_HEADER}'"))),
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 5 {
            return Err(bad(i + 1, format!("{} fields, want 5", f.len())));
        }
        let step = f[0]
            .parse()
            .map_err(|_| bad(i + 1, format!("step '{}' is not an integer", f[0])))?;
        let kind = WeightKind::parse(f[1]).ok_or_else(|| bad(i + 1, format!("kind '{}'", f[1])))?;
        let index = f[2]
            .parse()
            .map_err(|_| bad(i + 1, format!("index '{}' is not an integer", f[2])))?;
        let value: f64 = f[4]
            .parse()
            .map_err(|_| bad(i + 1, format!("value '{}' is not a number", f[4])))?;
        out.push(WeightRow {
            step,
            kind,
            index,
            name: f[3].to_string(),
            value,
        });
    }
    Ok(out)
}

fn json_err(path: &Path, e: serde_json::Error) -> BenchError {
    BenchError::Config {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Everything read from one run folder.
#[derive(Debug, Clone)]
pub struct RunFolder {
    pub dir: PathBuf,
    pub meta: RunMeta,
    /// De-duplicated trial records with an outcome.
    pub trials: Vec<TrialRecord>,
    /// Trials that hit an infrastructure error and have no outcome yet ([`open_faults`]).
    pub faults: Vec<TrialRecord>,
    pub quality: Option<Vec<QualityRow>>,
    pub scaling: Option<Scaling>,
    /// (method, seed) → weights rows, for every weights file present.
    pub weights: BTreeMap<(String, u64), Vec<WeightRow>>,
    /// (method, seed) → the trained policy's held-out loss, from `policies/<method>-seed<s>/
    /// train.json` where one is present and has one.
    pub heldout_loss: BTreeMap<(String, u64), f64>,
    /// (method, seed) entries taken from the policy cache (`reused.json`), if any.
    pub reused: Vec<Reused>,
}

impl RunFolder {
    /// Loads a run folder; `run.json` and `trials.jsonl` are required, the rest optional.
    pub fn load(dir: &Path) -> Result<RunFolder> {
        if !dir.is_dir() {
            return Err(BenchError::invalid(
                "RUN_DIR",
                format!("{} is not a folder", dir.display()),
            ));
        }
        let meta: RunMeta = read_json(&dir.join(RUN_FILE))?;
        if !dir.join(TRIALS_FILE).is_file() {
            return Err(BenchError::invalid(
                "RUN_DIR",
                format!("{} has no {TRIALS_FILE}", dir.display()),
            ));
        }
        let all = admit::admit(dir, &meta, read_trials_numbered(dir)?)?;
        let trials = dedup_trials(&all);
        let faults = open_faults(&all);
        let q = dir.join(QUALITY_FILE);
        let quality = if q.is_file() {
            Some(read_json(&q)?)
        } else {
            None
        };
        let s = dir.join(SCALING_FILE);
        let scaling = if s.is_file() {
            Some(read_json(&s)?)
        } else {
            None
        };
        let mut weights = BTreeMap::new();
        let wdir = dir.join(WEIGHTS_DIR);
        if wdir.is_dir() {
            let mut entries: Vec<PathBuf> = std::fs::read_dir(&wdir)
                .map_err(|e| BenchError::io(&wdir, e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .collect();
            entries.sort();
            for p in entries {
                let Some(stem) = p
                    .file_name()
                    .and_then(|n| n.to_str())
                    .and_then(|n| n.strip_suffix(".csv"))
                else {
                    continue;
                };
                let Some((method, seed)) = stem.rsplit_once("-seed") else {
                    continue;
                };
                let Ok(seed) = seed.parse::<u64>() else {
                    continue;
                };
                weights.insert((method.to_string(), seed), read_weights(&p)?);
            }
        }
        let mut heldout_loss = BTreeMap::new();
        for m in &meta.methods {
            for &seed in &meta.seeds {
                let p = dir
                    .join(POLICIES_DIR)
                    .join(format!("{m}-seed{seed}"))
                    .join("train.json");
                if !p.is_file() {
                    continue;
                }
                let v: serde_json::Value = read_json(&p)?;
                if let Some(h) = v.get("heldout_loss").and_then(serde_json::Value::as_f64) {
                    heldout_loss.insert((m.clone(), seed), h);
                }
            }
        }
        let r = dir.join(REUSED_FILE);
        let reused = if r.is_file() {
            read_json(&r)?
        } else {
            Vec::new()
        };
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            reused,
            meta,
            trials,
            faults,
            quality,
            scaling,
            weights,
            heldout_loss,
        })
    }
}

/// Trial logs for unit tests of the modules that read them.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::{Split, TrialRecord};

    /// `n` seen-split Stack trials on Panda of `method` and training `seed`, the first `succ`
    /// of them successes (trial seed = trial index).
    pub(crate) fn stack_trials(method: &str, seed: u64, succ: u64, n: u64) -> Vec<TrialRecord> {
        (0..n)
            .map(|i| TrialRecord {
                method: method.into(),
                seed,
                task: "stack".into(),
                embodiment: "Panda".into(),
                split: Split::Seen,
                trial: i,
                trial_seed: i,
                success: i < succ,
                steps: 1,
                ret: 0.0,
                wall_s: 0.0,
                progress: 0.0,
                error: None,
                fault: None,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(method: &str, seed: u64, trial: u64, success: bool) -> TrialRecord {
        TrialRecord {
            method: method.into(),
            seed,
            task: "stack".into(),
            embodiment: "Panda".into(),
            split: Split::Seen,
            trial,
            trial_seed: 7,
            success,
            steps: 10,
            ret: 1.5,
            wall_s: 0.25,
            progress: if success { 1.0 } else { 0.0 },
            error: None,
            fault: None,
        }
    }

    #[test]
    fn trial_line_has_the_contract_field_names() {
        let v: serde_json::Value = serde_json::to_value(rec("uniform", 0, 1, true)).unwrap();
        let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
        keys.sort();
        assert_eq!(
            keys,
            [
                "embodiment",
                "error",
                "method",
                "progress",
                "return",
                "seed",
                "split",
                "steps",
                "success",
                "task",
                "trial",
                "trial_seed",
                "wall_s"
            ]
        );
        assert_eq!(v["split"], "seen");
        assert!(v["error"].is_null());
    }

    #[test]
    fn summary_counts_each_trial_once_and_survives_a_torn_last_line() {
        let d = tempfile::tempdir().unwrap();
        for (t, s) in [(0, true), (1, false), (2, true), (1, true)] {
            append_trial(d.path(), &rec("uniform", 0, t, s)).unwrap();
        }
        let mut e = rec("uniform", 0, 3, false);
        e.error = Some("nan action".into());
        append_trial(d.path(), &e).unwrap();
        // A kill mid-write leaves a partial line.
        let p = d.path().join(TRIALS_FILE);
        let mut f = std::fs::OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(br#"{"method":"unif"#).unwrap();
        let s = write_summary(d.path()).unwrap();
        assert_eq!(s.cells.len(), 1);
        let c = &s.cells[0];
        // trial 1 logged twice: the first record (failure) counts.
        assert_eq!((c.trials, c.successes, c.errors), (4, 2, 1));
        assert!((c.rate - 0.5).abs() < 1e-15);
        let back: Summary = read_json(&d.path().join(SUMMARY_FILE)).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn an_append_after_a_torn_tail_moves_the_fragment_aside_and_keeps_every_line_whole() {
        let d = tempfile::tempdir().unwrap();
        let mut log = TrialLog::open(d.path()).unwrap();
        log.append(rec("uniform", 0, 0, true)).unwrap();
        log.append(rec("uniform", 0, 1, false)).unwrap();
        // A real short write: the first 20 bytes of a record, as a kill or a full disk leaves it.
        let p = d.path().join(TRIALS_FILE);
        let whole = serde_json::to_string(&rec("uniform", 0, 2, true)).unwrap();
        let mut f = std::fs::OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(&whole.as_bytes()[..20]).unwrap();
        drop(f);
        // The next run reads the log (fragment skipped) and appends through the real code.
        let mut log = TrialLog::open(d.path()).unwrap();
        assert_eq!(log.records().len(), 2);
        log.append(rec("uniform", 0, 2, true)).unwrap();
        log.append(rec("uniform", 0, 3, true)).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.ends_with('\n'));
        let trials: Vec<u64> = text
            .lines()
            .map(|l| serde_json::from_str::<TrialRecord>(l).unwrap().trial)
            .collect();
        assert_eq!(trials, [0, 1, 2, 3]);
        assert_eq!(
            std::fs::read_to_string(torn_path(&p)).unwrap(),
            format!("{}\n", &whole[..20])
        );
        // Report/regress read it without error.
        assert_eq!(read_trials(d.path()).unwrap().len(), 4);
    }

    /// Set in the child process of [`a_real_full_disk_tears_no_line_and_loses_no_record`]: the
    /// small tmpfs it runs on.
    const FULL_DISK_DIR: &str = "PYRAMIDBENCH_TEST_FULL_DISK";

    /// Fills the file system of `dir` (a filler file up to "No space left on device"), then
    /// frees `free` bytes of it.
    fn fill(dir: &Path, free: u64) -> PathBuf {
        let filler = dir.join("filler");
        let mut f = std::fs::File::create(&filler).unwrap();
        let block = vec![0u8; 4096];
        while f.write_all(&block).is_ok() {}
        let len = f.metadata().unwrap().len();
        f.set_len(len.saturating_sub(free)).unwrap();
        filler
    }

    #[test]
    fn a_real_full_disk_tears_no_line_and_loses_no_record() {
        if let Some(dir) = std::env::var_os(FULL_DISK_DIR) {
            return full_disk_child(Path::new(&dir));
        }
        // A real full disk: a 256 KiB tmpfs mounted in a private mount namespace (unshare), in
        // which this same test runs again as the child.
        let can = std::process::Command::new("unshare")
            .args(["-rm", "true"])
            .status()
            .is_ok_and(|s| s.success());
        if !can {
            eprintln!("skipped: unshare -rm is not permitted here, no tmpfs can be mounted");
            return;
        }
        let d = tempfile::tempdir().unwrap();
        let name = "results::tests::a_real_full_disk_tears_no_line_and_loses_no_record";
        let out = std::process::Command::new("unshare")
            .args([
                "-rm",
                "sh",
                "-c",
                r#"mount -t tmpfs -o size=256k tmpfs "$1" && exec "$2" --exact "$3" --nocapture --test-threads 1"#,
                "sh",
            ])
            .arg(d.path())
            .arg(std::env::current_exe().unwrap())
            .arg(name)
            .env(FULL_DISK_DIR, d.path())
            .output()
            .unwrap();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(out.status.success(), "{text}");
        assert!(text.contains("1 passed"), "the child ran the test: {text}");
        assert!(
            std::fs::read_dir(d.path()).unwrap().next().is_none(),
            "the tmpfs was private to the child"
        );
    }

    fn full_disk_child(dir: &Path) {
        let p = dir.join(TRIALS_FILE);
        let filler = fill(dir, 8192);
        // Append until the disk is full: the failing append names the log and the cause.
        let mut log = TrialLog::open(dir).unwrap();
        let mut logged = Vec::new();
        let err = (0..10_000u64)
            .find_map(|t| {
                let r = rec("uniform", 0, t, t % 3 == 0);
                match log.append(r.clone()) {
                    Ok(()) => {
                        logged.push(r);
                        None
                    }
                    Err(e) => Some(e.to_string()),
                }
            })
            .expect("the disk fills up");
        assert!(
            err.contains("No space left on device") && err.contains(&p.display().to_string()),
            "{err}"
        );
        assert!(logged.len() > 5, "some trials fit: {}", logged.len());
        let bytes = std::fs::read(&p).unwrap();
        assert_ne!(
            bytes.last(),
            Some(&b'\n'),
            "the full disk tore the last line"
        );
        // An atomic write on the full disk fails naming its file and leaves no temporary file.
        let summary = dir.join(SUMMARY_FILE);
        let e = write_json(&summary, &build_summary(&logged))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("No space left on device") && e.contains(SUMMARY_FILE),
            "{e}"
        );
        let names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(!names.iter().any(|n| n.contains(".tmp-")), "{names:?}");
        // Space freed: the next run reads every whole record and appends through the real
        // code; the fragment goes aside, every line is whole, nothing is lost or doubled.
        std::fs::remove_file(&filler).unwrap();
        let mut log = TrialLog::open(dir).unwrap();
        assert_eq!(log.records(), &logged[..]);
        let n = logged.len() as u64;
        for t in n..n + 3 {
            let r = rec("uniform", 0, t, true);
            log.append(r.clone()).unwrap();
            logged.push(r);
        }
        let text = std::fs::read_to_string(&p).unwrap();
        let back: Vec<TrialRecord> = text
            .lines()
            .map(|l| serde_json::from_str(l).expect("every line whole"))
            .collect();
        assert_eq!(back, logged);
        assert!(torn_path(&p).is_file(), "the fragment was moved aside");
        write_json(&summary, &build_summary(&logged)).unwrap();
    }

    #[test]
    fn a_faulted_trial_is_no_outcome_is_redone_and_then_counts_once() {
        let d = tempfile::tempdir().unwrap();
        let mut log = TrialLog::open(d.path()).unwrap();
        log.append(rec("uniform", 0, 0, true)).unwrap();
        let mut f = rec("uniform", 0, 1, false);
        f.fault = Some("worker: recording: No space left on device (os error 28)".into());
        log.append(f).unwrap();
        // Not done: a rerun plans it again; it is in no rate; it is listed apart.
        assert_eq!(log.done().len(), 1);
        let log = TrialLog::open(d.path()).unwrap();
        assert_eq!(log.done().len(), 1);
        let s = build_summary(log.records());
        assert_eq!((s.cells[0].trials, s.cells[0].successes), (1, 1));
        assert_eq!(open_faults(log.records()).len(), 1);
        // The rerun's outcome closes the fault and is the one counted.
        append_trial(d.path(), &rec("uniform", 0, 1, false)).unwrap();
        let all = read_trials(d.path()).unwrap();
        assert!(open_faults(&all).is_empty());
        assert_eq!(done_keys(&all).len(), 2);
        let s = build_summary(&all);
        assert_eq!((s.cells[0].trials, s.cells[0].successes), (2, 1));
        // A normal line has no `fault` key (the format is unchanged for them).
        let text = std::fs::read_to_string(d.path().join(TRIALS_FILE)).unwrap();
        assert_eq!(text.matches("\"fault\"").count(), 1);
    }

    #[test]
    fn a_torn_first_line_is_moved_aside_too() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join(TRIALS_FILE);
        std::fs::write(&p, b"{\"meth").unwrap();
        append_trial(d.path(), &rec("uniform", 0, 0, true)).unwrap();
        assert_eq!(read_trials(d.path()).unwrap().len(), 1);
        assert_eq!(std::fs::read(torn_path(&p)).unwrap(), b"{\"meth\n");
    }

    #[test]
    fn a_bad_line_in_the_middle_is_an_error_naming_it() {
        let d = tempfile::tempdir().unwrap();
        append_trial(d.path(), &rec("uniform", 0, 0, true)).unwrap();
        let p = d.path().join(TRIALS_FILE);
        let mut f = std::fs::OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(b"garbage\n").unwrap();
        drop(f);
        append_trial(d.path(), &rec("uniform", 0, 1, true)).unwrap();
        let e = read_trials(d.path()).unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
    }

    #[test]
    fn weights_csv_round_trips() {
        let d = tempfile::tempdir().unwrap();
        let p = weights_path(d.path(), "pyramidmix", 3);
        let rows = vec![
            WeightRow {
                step: 0,
                kind: WeightKind::WeightTier,
                index: 1,
                name: "tier1".into(),
                value: 0.5,
            },
            WeightRow {
                step: 100,
                kind: WeightKind::Loss,
                index: 0,
                name: "loss".into(),
                value: 0.125,
            },
        ];
        write_weights(&p, &rows).unwrap();
        assert_eq!(read_weights(&p).unwrap(), rows);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("step,kind,index,name,value\n0,weight_tier,1,tier1,0.5\n"));
    }
}
