//! The pipeline as a library: `bench run` from data to success rates, as stages that every
//! command reuses. Each stage is resumable and a set of self-contained units submitted to an
//! [`Executor`]; each reports what it does to a [`Reporter`]:
//!
//! 1. corpus ([`prepare_corpus`]): build the datasets (and the held-out split) the preset names,
//!    if missing;
//! 2. quality ([`quality_table`]): proxy quality scores, tiers (cached by content hash);
//! 3. training ([`train_all`] of [`train_job`]s): one policy per (method, seed) under the
//!    method's mixture (checkpointed);
//! 4. evaluation ([`run_trials`] of [`eval_units`]): trials on every task x (seen + unseen)
//!    embodiment, appended to `trials.jsonl` as they finish; a rerun of the same command redoes
//!    only the missing trials.
//!
//! 5. validate ([`validate::validate`], `bench quality --validate`): per dataset a policy
//!    trained on it alone (stage 3's unit) and evaluated on its own cells (stage 4's units).
//!
//! [`run`] sequences them for `bench run`; `bench train`, `bench quality`, `bench theory
//! scaling` and `bench perf` call the stages they need.
pub mod beta;
pub mod early_stop;
mod eval;
mod expert;
pub mod fingerprint;
pub mod jobs;
pub mod mix;
pub mod outside;
mod pipeline;
pub mod policy_cache;
mod prepare;
pub mod request;
pub mod scaling;
#[cfg(test)]
mod tests;
mod train;
pub mod validate;

pub use beta::{Beta, BetaSource, FALLBACK};
pub use eval::{
    eval_units, run_trials, task_texts, trial_record, write_episode_blueprint, EvalGrid, EvalUnit,
    TrialCells,
};
pub use expert::{expert_check, CheckRow};
pub use pipeline::{fault_summary, run, RunOutcome};
pub use prepare::{
    build_corpus, content_hash, prepare_corpus, quality_table, BuildRequest, ManifestBuild,
    Prepared,
};
pub use train::{train, train_all, train_dataset, train_job, train_jobs, TrainRequest, Trained};

use crate::corpus::DatasetStatus;
use crate::errors::{BenchError, Result};
use crate::executor::Executor;
use crate::mixture::StrategyConfig;
use crate::presets::Preset;
use crate::progress::Reporter;
use crate::results::{self, Embodiments, RunMeta};
use crate::sim::ControlPath;
use std::path::{Path, PathBuf};

/// Where the stages run and whom they tell.
#[derive(Clone, Copy)]
pub struct Context<'a> {
    pub root: &'a Path,
    pub exec: &'a dyn Executor,
    pub reporter: &'a dyn Reporter,
    /// Where the corpus's manifests and build status come from.
    pub catalog: &'a dyn Catalog,
}

impl<'a> Context<'a> {
    /// Stages on `exec`, reporting to `reporter`, with the manifests read by the collection code.
    pub fn new(root: &'a Path, exec: &'a dyn Executor, reporter: &'a dyn Reporter) -> Self {
        Context {
            root,
            exec,
            reporter,
            catalog: &PythonCatalog,
        }
    }
}

/// What the corpus stage asks about datasets in this process (no unit of work).
pub trait Catalog {
    /// The datasets of a manifest and whether each is built under `dest` by `control`.
    fn status(
        &self,
        root: &Path,
        manifest: &str,
        dest: &Path,
        control: ControlPath,
    ) -> Result<Vec<DatasetStatus>>;
    /// Summary of an (imported) dataset folder.
    fn inspect(&self, path: &Path) -> Result<serde_json::Value>;
}

/// The collection code's answers (`envs.collect.collect`, through the embedded interpreter).
pub struct PythonCatalog;

impl Catalog for PythonCatalog {
    fn status(
        &self,
        root: &Path,
        manifest: &str,
        dest: &Path,
        control: ControlPath,
    ) -> Result<Vec<DatasetStatus>> {
        crate::corpus::status(root, manifest, dest, control)
    }
    fn inspect(&self, path: &Path) -> Result<serde_json::Value> {
        crate::corpus::inspect(path, false)
    }
}

/// `--stop-early`: the sequential two-method comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopEarly {
    /// Level of the test.
    pub alpha: f64,
    /// Trial indices per cell in each round.
    pub round: u64,
}

/// Everything `bench run` was asked for, resolved.
#[derive(Debug, Clone)]
pub struct RunRequest {
    pub preset: Preset,
    /// Every method trained and evaluated: the baselines, then the requested ones.
    pub methods: Vec<String>,
    /// The baselines among `methods` (`--baselines`, else the preset's); a baseline may be
    /// reused from the policy cache ([`policy_cache`]).
    pub baselines: Vec<String>,
    pub seeds: u64,
    /// First training seed: the run trains seeds `seed_base..seed_base + seeds` (0 for a
    /// reported run, the preset's `tuning.seed_base` for `--tuning`).
    pub seed_base: u64,
    /// The evaluation seed (`--eval-seed`, else the preset's): the episodes every trial runs.
    pub eval_seed: u64,
    pub trials: u64,
    pub out: PathBuf,
    pub record: u64,
    pub stop_early: Option<StopEarly>,
    pub command: String,
    /// The grid `bench quality --validate`'s downstream values are looked up on
    /// ([`validate::full_grid`]); None: quality.json carries none.
    pub validation_grid: Option<EvalGrid>,
}

/// The scaling fit `bench theory scaling` measured on the preset's corpus, if there is a usable
/// one (0 < β̂ < 1) that is whole and its own ([`scaling::read_checked`]: a bad one is named
/// by `warn`, moved aside and not used) and, given a corpus `fingerprint`, one measured on that
/// very corpus.
pub fn measured_scaling(
    root: &Path,
    preset: &Preset,
    fingerprint: Option<&str>,
    warn: &mut dyn FnMut(String),
) -> Option<results::Scaling> {
    let r = scaling::read_checked(&scaling_path(root, preset), root, preset, true, warn)?;
    if fingerprint.is_some_and(|fp| r.corpus_fingerprint != fp) {
        return None;
    }
    Some(r.scaling)
}

/// Where `bench theory scaling` leaves the measured scaling law of the preset's corpus:
/// `cache/scaling/<corpus>.json`, `<corpus>` the name its datasets are cached under (the
/// preset name, or a manifest file's stem), so a manifest path never escapes the cache.
pub fn scaling_path(root: &Path, preset: &Preset) -> PathBuf {
    crate::paths::cache_dir(root)
        .join("scaling")
        .join(format!("{}.json", corpus_name(root, preset)))
}

/// The name the preset's corpus is cached under (`corpus::dest_for`'s last component).
pub fn corpus_name(root: &Path, preset: &Preset) -> String {
    crate::corpus::dest_for(root, &preset.corpus)
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "corpus".into())
}

pub fn strategy_config(preset: &Preset, beta: f64) -> StrategyConfig {
    StrategyConfig {
        beta,
        k: preset.strategy.k,
        eta: preset.strategy.eta,
        min_coverage: preset.strategy.min_coverage,
        coverage_rule: preset.strategy.coverage,
        anchor_factor: preset
            .strategy
            .anchor_factor
            .unwrap_or(crate::mixture::ANCHOR_FACTOR_DEFAULT),
        ..StrategyConfig::default()
    }
}

/// The trainer config: the preset's, with the fixed task vocabulary so every method's policy has
/// the same task conditioning whatever tasks its data covers.
pub fn trainer_config(preset: &Preset, task_vocab: &[String]) -> serde_json::Value {
    let mut cfg = preset.policy_json();
    if !task_vocab.is_empty() {
        cfg["tasks"] = serde_json::json!(task_vocab);
    }
    cfg
}

/// How [`write_meta`] found the run folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MetaCheck {
    /// No run.json yet: written.
    Fresh,
    /// The same run: resumed.
    Same,
    /// A folder made before fingerprints (no `fingerprint` in its run.json): resumed without
    /// comparing the inputs, and the current fingerprint recorded for the next resume.
    Legacy,
}

/// The warning for [`MetaCheck::Legacy`].
pub fn legacy_warning(out: &Path) -> String {
    format!(
        "{} records no fingerprint (made before fingerprints): resumed without checking that the preset's contents are the same; the current ones are recorded from now on",
        out.join(results::RUN_FILE).display()
    )
}

/// run.json of a run; an existing one must describe the same run (else a one-line error naming
/// the first field that differs). A folder made with the old method-dependent trial seeding (no
/// `eval_seed` in its run.json) is refused: its trials were drawn on other episodes and cannot
/// be continued with common ones. The fingerprint (`meta.fingerprint`, see [`fingerprint`]) is
/// compared field by field (in `fields`' order) where the folder has one, and recorded
/// (`meta.fingerprint`) where it is new.
pub fn write_meta(out: &Path, meta: &RunMeta, fields: &fingerprint::Fields) -> Result<MetaCheck> {
    let path = out.join(results::RUN_FILE);
    if !path.exists() {
        let meta = RunMeta {
            fingerprint: Some(fingerprint::to_map(fields)),
            ..meta.clone()
        };
        results::write_json(&path, &meta)?;
        return Ok(MetaCheck::Fresh);
    }
    let mut old: RunMeta = results::read_json(&path)?;
    if old.eval_seed.is_none() {
        return Err(BenchError::Config {
            path,
            reason: "this run folder was made with the old method-dependent trial seeding (no eval_seed); it cannot be resumed with common evaluation episodes: pass --out to start a new one".into(),
        });
    }
    if old.eval_seed != meta.eval_seed {
        return Err(BenchError::Config {
            path,
            reason: format!(
                "this run folder holds trials of eval seed {}, not {}; pass --out to start a new one",
                old.eval_seed.unwrap_or_default(),
                meta.eval_seed.unwrap_or_default()
            ),
        });
    }
    let settings = |m: &RunMeta| -> fingerprint::Fields {
        [
            ("preset", serde_json::json!(m.preset)),
            ("methods", serde_json::json!(m.methods)),
            ("seeds", serde_json::json!(m.seeds)),
            ("trials", serde_json::json!(m.trials)),
            ("tasks", serde_json::json!(m.tasks)),
            ("embodiments", serde_json::json!(m.embodiments)),
            ("controller", serde_json::json!(m.controller.as_str())),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    };
    let recorded = fingerprint::to_map(&settings(&old));
    let now = settings(meta);
    let first = |rec: &results::fingerprint::Fingerprint, now: &fingerprint::Fields| {
        results::fingerprint::first_difference(rec, now.iter().map(|(k, v)| (k.as_str(), v)), true)
    };
    if let Some(d) = first(&recorded, &now) {
        return Err(BenchError::Config {
            path,
            reason: format!(
                "this run folder holds a run with other settings: {d}; pass --out to start a new one"
            ),
        });
    }
    match &old.fingerprint {
        Some(rec) => {
            if let Some(d) = first(rec, fields) {
                return Err(fingerprint::mismatch(&path, &d));
            }
            Ok(MetaCheck::Same)
        }
        None => {
            old.fingerprint = Some(fingerprint::to_map(fields));
            results::write_json(&path, &old)?;
            Ok(MetaCheck::Legacy)
        }
    }
}

pub fn now_rfc3339() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    // Civil-from-days (Howard Hinnant's algorithm), UTC.
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

pub fn embodiments_of(plan: &EvalGrid) -> Embodiments {
    Embodiments {
        seen: plan.seen.clone(),
        unseen: plan.unseen.clone(),
    }
}

/// One `.rrd` per training run: w(t) per tier and per dataset, G_k(t), the loss, the Gram rows'
/// pairwise cosines and norms and the collapse step, from the run's weights log.
pub fn record_training(
    rows: &[results::WeightRow],
    method: &str,
    seed: u64,
    label: &str,
    path: &Path,
) -> Result<()> {
    use crate::recording::{TrainingMeta, TrainingPoint, TrainingRecorder};
    use results::WeightKind;
    use std::collections::BTreeMap;
    let mut tiers: BTreeMap<u64, String> = BTreeMap::new();
    let mut datasets: BTreeMap<u64, String> = BTreeMap::new();
    for r in rows {
        match r.kind {
            WeightKind::WeightTier | WeightKind::Alignment => {
                tiers
                    .entry(r.index)
                    .or_insert_with(|| format!("tier{}", r.index));
            }
            WeightKind::WeightDataset => {
                datasets.entry(r.index).or_insert_with(|| r.name.clone());
            }
            WeightKind::Loss | WeightKind::GradNorm | WeightKind::Gram | WeightKind::Collapse => {}
        }
    }
    let tier_pos: BTreeMap<u64, usize> = tiers.keys().enumerate().map(|(i, k)| (*k, i)).collect();
    let tier_of_name: BTreeMap<&str, usize> = tiers
        .values()
        .enumerate()
        .map(|(i, n)| (n.as_str(), i))
        .collect();
    let ds_pos: BTreeMap<u64, usize> = datasets.keys().enumerate().map(|(i, k)| (*k, i)).collect();
    let mut by_step: BTreeMap<u64, Vec<&results::WeightRow>> = BTreeMap::new();
    for r in rows {
        by_step.entry(r.step).or_default().push(r);
    }
    let mut rec = TrainingRecorder::new(TrainingMeta {
        method: method.into(),
        seed,
        label: label.into(),
        tiers: tiers.values().cloned().collect(),
        datasets: datasets.values().cloned().collect(),
    })?;
    for (step, rs) in by_step {
        let mut p = TrainingPoint {
            train_step: step as i64,
            ..Default::default()
        };
        let (mut wt, mut wd, mut g) = (
            vec![f64::NAN; tiers.len()],
            vec![f64::NAN; datasets.len()],
            vec![f64::NAN; tiers.len()],
        );
        let k = tiers.len();
        let mut gram = vec![f64::NAN; k * k];
        let mut any_gram = false;
        for r in rs {
            match r.kind {
                WeightKind::Loss => p.loss = Some(r.value),
                WeightKind::WeightTier => wt[tier_pos[&r.index]] = r.value,
                WeightKind::WeightDataset => wd[ds_pos[&r.index]] = r.value,
                WeightKind::Alignment => g[tier_pos[&r.index]] = r.value,
                // Gram rows are named `tier<a>.tier<b>`.
                WeightKind::Gram => {
                    let pos = |n: &str| tier_of_name.get(n).copied();
                    if let Some((a, b)) = r.name.split_once('.') {
                        if let (Some(a), Some(b)) = (pos(a), pos(b)) {
                            gram[a * k + b] = r.value;
                            any_gram = true;
                        }
                    }
                }
                WeightKind::Collapse => {
                    if let Some(&t) = tier_pos.get(&r.index) {
                        p.collapse = Some((t, r.value));
                    }
                }
                WeightKind::GradNorm => {}
            }
        }
        if any_gram {
            p.gram = gram;
        }
        if wt.iter().all(|x| x.is_finite()) {
            p.w_tier = wt;
        }
        if wd.iter().all(|x| x.is_finite()) {
            p.w_dataset = wd;
        }
        if g.iter().all(|x| x.is_finite()) {
            p.g_tier = g;
        }
        rec.push(&p)?;
    }
    rec.write(path)?;
    Ok(())
}
