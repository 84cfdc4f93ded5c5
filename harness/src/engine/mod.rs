//! `bench run`: from data to success rates. Stages, each resumable and each a set of
//! self-contained units for the worker pool:
//!
//! 1. corpus: build the datasets (and the held-out split) the preset names, if missing;
//! 2. quality: proxy quality scores, tiers (cached by content hash);
//! 3. training: one policy per (method, seed) under the method's mixture (checkpointed);
//! 4. evaluation: trials on every task x (seen + unseen) embodiment, appended to `trials.jsonl`
//!    as they finish; a rerun of the same command redoes only the missing trials.
pub mod early_stop;
mod eval;
pub mod outside;
mod prepare;
pub mod scaling;

pub use eval::{
    eval_units, run_trials, task_texts, write_episode_blueprint, EvalPlan, EvalUnit, TrialCells,
};
pub use prepare::{prepare_corpus, quality_table, Prepared};

use crate::errors::{BenchError, Result};
use crate::mixture::StrategyConfig;
use crate::presets::Preset;
use crate::results::{self, Embodiments, QualityRow, RunMeta};
use crate::training::{TrainDataset, TrainJob, TrainOutput};
use crate::workers::Pool;
use std::path::{Path, PathBuf};

/// Everything `bench run` was asked for, resolved.
#[derive(Debug, Clone)]
pub struct RunRequest {
    pub preset: Preset,
    pub methods: Vec<String>,
    pub seeds: u64,
    pub trials: u64,
    pub tasks: Option<Vec<String>>,
    pub robots: Option<Vec<String>>,
    pub out: PathBuf,
    pub record: u64,
    /// `--stop-early`: (alpha, trial indices per round) of the sequential two-method comparison.
    pub stop_early: Option<(f64, u64)>,
    pub command: String,
}

/// The β̂ the strategies use: the preset's, else a measured one, else the paper's 0.38.
pub fn beta_for(root: &Path, preset: &Preset) -> (f64, String) {
    if let Some(b) = preset.strategy.beta {
        return (b, "preset".into());
    }
    if let Some(s) = measured_scaling(root, preset) {
        return (
            s.beta,
            format!("measured ({})", scaling_path(root, preset).display()),
        );
    }
    (
        0.38,
        "paper default (run `bench theory scaling` to measure it)".into(),
    )
}

/// The scaling fit `bench theory scaling` measured on the preset's corpus, if there is a usable
/// one (0 < β̂ < 1).
pub fn measured_scaling(root: &Path, preset: &Preset) -> Option<results::Scaling> {
    let bytes = std::fs::read(scaling_path(root, preset)).ok()?;
    let s = serde_json::from_slice::<results::Scaling>(&bytes).ok()?;
    (s.beta.is_finite() && s.beta > 0.0 && s.beta < 1.0).then_some(s)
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
        ..StrategyConfig::default()
    }
}

/// The training unit of (method, seed).
#[allow(clippy::too_many_arguments)]
pub fn train_job(
    preset: &Preset,
    method: &str,
    seed: u64,
    strategy: &StrategyConfig,
    table: &[QualityRow],
    paths: &[String],
    task_vocab: &[String],
    out_dir: &Path,
) -> TrainJob {
    TrainJob {
        method: method.into(),
        seed,
        strategy: strategy.clone(),
        datasets: table
            .iter()
            .zip(paths)
            .map(|(r, p)| TrainDataset {
                name: r.dataset.clone(),
                path: p.clone(),
                quality: r.q,
                size: r.size,
                embodiments: r.embodiments.clone(),
            })
            .collect(),
        steps: preset.train.steps,
        batch: preset.train.batch,
        alignment_batch: preset.train.alignment_batch,
        trainer: trainer_config(preset, task_vocab),
        out_dir: out_dir.to_string_lossy().into_owned(),
        checkpoint_every: preset.train.checkpoint_every,
        log_every: preset.train.log_every,
        heldout_paths: Vec::new(),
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

/// Trains every (method, seed) not yet trained; returns outputs in job order.
pub fn train_all(
    pool: &Pool,
    jobs: Vec<TrainJob>,
    mut on_done: impl FnMut(&TrainJob, &std::result::Result<TrainOutput, String>),
) -> Result<Vec<TrainOutput>> {
    let mut outs: Vec<Option<TrainOutput>> = vec![None; jobs.len()];
    let mut todo = Vec::new();
    let mut todo_idx = Vec::new();
    for (i, j) in jobs.iter().enumerate() {
        match j.finished() {
            Some(o) => outs[i] = Some(o),
            None => {
                todo.push(j.clone());
                todo_idx.push(i);
            }
        }
    }
    let mut first_err = None;
    pool.run(todo, |ti, r| {
        let i = todo_idx[ti];
        on_done(&jobs[i], &r);
        match r {
            Ok(o) => outs[i] = Some(o),
            Err(e) => {
                first_err.get_or_insert(format!(
                    "training {} seed {}: {e}",
                    jobs[i].method, jobs[i].seed
                ));
            }
        }
    })?;
    if let Some(e) = first_err {
        return Err(BenchError::Worker {
            worker: 0,
            reason: e,
        });
    }
    Ok(outs.into_iter().flatten().collect())
}

/// run.json of a run; an existing one must describe the same run (else a clear error).
pub fn write_meta(out: &Path, meta: &RunMeta) -> Result<()> {
    let path = out.join(results::RUN_FILE);
    if path.exists() {
        let old: RunMeta = results::read_json(&path)?;
        let same = old.preset == meta.preset
            && old.methods == meta.methods
            && old.seeds == meta.seeds
            && old.trials == meta.trials
            && old.tasks == meta.tasks
            && old.embodiments == meta.embodiments
            && old.controller == meta.controller;
        if !same {
            return Err(BenchError::Config {
                path,
                reason:
                    "this run folder holds a run with other settings; pass --out to start a new one"
                        .into(),
            });
        }
        return Ok(());
    }
    results::write_json(&path, meta)
}

pub fn git_rev(root: &Path) -> String {
    std::process::Command::new("git")
        .arg("-C")
        .arg(root)
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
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

pub fn embodiments_of(plan: &EvalPlan) -> Embodiments {
    Embodiments {
        seen: plan.seen.clone(),
        unseen: plan.unseen.clone(),
    }
}

/// One `.rrd` per training run: w(t) per tier and per dataset, G_k(t) and the loss, from the
/// run's weights log.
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
            WeightKind::Loss => {}
        }
    }
    let tier_pos: BTreeMap<u64, usize> = tiers.keys().enumerate().map(|(i, k)| (*k, i)).collect();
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
        for r in rs {
            match r.kind {
                WeightKind::Loss => p.loss = Some(r.value),
                WeightKind::WeightTier => wt[tier_pos[&r.index]] = r.value,
                WeightKind::WeightDataset => wd[ds_pos[&r.index]] = r.value,
                WeightKind::Alignment => g[tier_pos[&r.index]] = r.value,
            }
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
