//! Stage 3: one training unit per (method, seed).
use super::{trainer_config, Context};
use crate::corpus::Dataset;
use crate::errors::{BenchError, Result};
use crate::executor;
use crate::mixture::StrategyConfig;
use crate::presets::Preset;
use crate::progress::{self, Stage};
use crate::training::{TrainDataset, TrainJob, TrainOutput};
use std::path::{Path, PathBuf};

/// A dataset as a training unit carries it, with the quality the mixture weighs it by.
pub fn train_dataset(d: &Dataset, quality: f64) -> TrainDataset {
    TrainDataset {
        name: d.name.clone(),
        path: d.path.clone(),
        quality,
        size: d.episodes,
        embodiments: d.embodiments.clone(),
        tasks: d.tasks.clone(),
    }
}

/// The training unit of (method, seed) on scored datasets (an unscored one gets q = NaN, which
/// every strategy refuses with the dataset's name). `validation` is the clean held-out split
/// (the quality scores' one), whose gradient `pyramidmix-heldout-align` aligns with.
#[allow(clippy::too_many_arguments)]
pub fn train_job(
    preset: &Preset,
    method: &str,
    seed: u64,
    strategy: &StrategyConfig,
    datasets: &[Dataset],
    validation: &[String],
    task_vocab: &[String],
    out_dir: &Path,
) -> TrainJob {
    TrainJob {
        method: method.into(),
        seed,
        strategy: strategy.clone(),
        datasets: datasets
            .iter()
            .map(|d| train_dataset(d, d.q().unwrap_or(f64::NAN)))
            .collect(),
        steps: preset.train.steps,
        batch: preset.train.batch,
        alignment_batch: preset.train.alignment_batch,
        trainer: trainer_config(preset, task_vocab),
        out_dir: out_dir.to_string_lossy().into_owned(),
        checkpoint_every: preset.train.checkpoint_every,
        log_every: preset.train.log_every,
        heldout_paths: Vec::new(),
        validation_paths: validation.to_vec(),
    }
}

/// One job per (method, seed), method-major, each in the folder `out_dir(method, seed)`.
#[allow(clippy::too_many_arguments)]
pub fn train_jobs(
    preset: &Preset,
    methods: &[String],
    seeds: impl Iterator<Item = u64> + Clone,
    strategy: &StrategyConfig,
    datasets: &[Dataset],
    validation: &[String],
    task_vocab: &[String],
    out_dir: impl Fn(&str, u64) -> PathBuf,
) -> Vec<TrainJob> {
    let mut jobs = Vec::new();
    for m in methods {
        for s in seeds.clone() {
            jobs.push(train_job(
                preset,
                m,
                s,
                strategy,
                datasets,
                validation,
                task_vocab,
                &out_dir(m, s),
            ));
        }
    }
    jobs
}

/// Trains every job not yet trained; returns outputs in job order. Each finished unit is
/// reported with its losses (or its failure); a failed one fails the stage.
pub fn train_all(cx: &Context, jobs: &[TrainJob]) -> Result<Vec<TrainOutput>> {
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
    progress::started(cx.reporter, Stage::Training, todo.len());
    let mut first_err = None;
    executor::run(cx.exec, &todo, |ti, r| {
        let i = todo_idx[ti];
        let j = &jobs[i];
        let note = match &r {
            Ok(o) => format!(
                "trained {} seed {}: loss {:.4}{}, {:.0} steps/s",
                j.method,
                j.seed,
                o.final_loss,
                o.heldout_loss
                    .map(|h| format!(", held-out {h:.4}"))
                    .unwrap_or_default(),
                o.steps_per_s
            ),
            Err(e) => format!("training {} seed {} failed: {e}", j.method, j.seed),
        };
        progress::unit(cx.reporter, Stage::Training, Some(note));
        match r {
            Ok(o) => outs[i] = Some(o),
            Err(e) => {
                first_err.get_or_insert(format!("training {} seed {}: {e}", j.method, j.seed));
            }
        }
    })?;
    progress::finished(cx.reporter, Stage::Training, "");
    if let Some(e) = first_err {
        return Err(BenchError::Worker {
            worker: 0,
            reason: e,
        });
    }
    Ok(outs.into_iter().flatten().collect())
}

/// What `bench train` asks for: policies of `methods` at one training seed, on the preset's
/// corpus.
#[derive(Debug, Clone)]
pub struct TrainRequest {
    pub preset: Preset,
    pub methods: Vec<String>,
    pub seed: u64,
    /// `--out`: one method's policy folder, or with several methods the folder of their
    /// `<method>-seed<S>` folders.
    pub out: Option<PathBuf>,
    /// Where `<method>-seed<S>` folders go without `out`.
    pub parent: PathBuf,
}

impl TrainRequest {
    /// The policy folder of `method` at `seed`.
    fn out_dir(&self, method: &str, seed: u64) -> PathBuf {
        let folder = format!("{method}-seed{seed}");
        match (&self.out, self.methods.len()) {
            (Some(o), 1) => o.clone(),
            (Some(o), _) => o.join(folder),
            (None, _) => self.parent.join(folder),
        }
    }
}

/// The policies `bench train` trained, and the β̂ their strategies used.
#[derive(Debug, Clone)]
pub struct Trained {
    pub beta: super::Beta,
    pub outs: Vec<TrainOutput>,
}

/// `bench train`: the corpus and its quality table (built or cached), β̂ as the main job would
/// take it for this very corpus (by fingerprint; this command does not run the scaling stage
/// itself), then one training unit per method.
pub fn train(cx: &Context, req: &TrainRequest) -> Result<Trained> {
    let preset = &req.preset;
    let prepared = super::prepare_corpus(cx, preset)?;
    // Under the `downstream` variant q is the cached downstream value (refused where missing,
    // before any proxy trains), as in `bench run`.
    let validation = if super::validate::is_downstream(preset) {
        let grid = super::validate::full_grid(preset)?;
        let v = super::validate::cached(cx, preset, &prepared.datasets, &prepared.heldout, &grid)?;
        super::validate::require_downstream(preset, &prepared.datasets, &v)?;
        Some(v)
    } else {
        None
    };
    let mut table = super::quality_table(cx, preset, &prepared)?;
    if let Some(v) = &validation {
        super::validate::apply_variant(preset, &mut table, v)?;
    }
    let paths: Vec<String> = prepared.datasets.iter().map(|d| d.path.clone()).collect();
    let fp = crate::corpus::corpus_fingerprint(&paths, &prepared.heldout)?;
    let mut warn = |w: String| cx.reporter.report(crate::progress::Event::Warning(w));
    let beta = super::beta::for_training(cx.root, preset, &fp, &mut warn);
    let strategy = super::strategy_config(preset, beta.value);
    let vocab: Vec<String> = super::task_texts()?.into_values().collect();
    let jobs = train_jobs(
        preset,
        &req.methods,
        std::iter::once(req.seed),
        &strategy,
        &table.datasets,
        &prepared.heldout,
        &vocab,
        |m, s| req.out_dir(m, s),
    );
    let outs = train_all(cx, &jobs)?;
    Ok(Trained { beta, outs })
}
