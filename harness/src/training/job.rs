//! One training run in a worker: the Rust scheduler drives `policies.trainer.Trainer` step by
//! step under a mixture strategy, logs w(t), G_k(t) and the loss, checkpoints atomically and
//! resumes exactly (batches depend only on (seed, step), never on earlier steps).
use super::sampler::{
    batch_counts, check_episodes, draw_indices, step_rng, tier_batch_indices, tier_episode_indices,
};
use crate::errors::{BenchError, Result};
use crate::executor::{Job, WorkerContext};
use crate::mixture::{
    registry, AlignmentTarget, Dataset, Mixture, MixtureInput, Strategy, StrategyConfig,
    TrainingSignal,
};
use crate::python::{import, py_err};
use crate::results::{read_weights, write_weights, WeightKind, WeightRow};
use crate::theory::online::{alignments, Gram};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyList;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One source dataset as the trainer sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainDataset {
    pub name: String,
    pub path: String,
    pub quality: f64,
    /// Episodes (trajectories).
    pub size: u64,
    pub embodiments: Vec<String>,
    /// Its manifest's tasks (empty = not known; old job files lack it).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tasks: Vec<String>,
}

/// A self-contained training unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainJob {
    pub method: String,
    pub seed: u64,
    pub strategy: StrategyConfig,
    pub datasets: Vec<TrainDataset>,
    pub steps: u64,
    /// Batch size B (the paper's 256).
    pub batch: usize,
    /// Samples per tier for the gradient-alignment estimate (the paper's 128).
    pub alignment_batch: usize,
    /// `policies.config.TrainConfig` keys; `seed` and `total_steps` are set by the job.
    pub trainer: serde_json::Value,
    pub out_dir: String,
    pub checkpoint_every: u64,
    pub log_every: u64,
    /// Datasets whose every frame makes the held-out loss of the output; empty = the trainer's
    /// own split (`heldout_fraction`), if any.
    #[serde(default)]
    pub heldout_paths: Vec<String>,
    /// The clean held-out split (the datasets quality scores are measured on): the gradient of
    /// its loss is the alignment target of `pyramidmix-heldout-align`, taken at the same Δ
    /// steps from `alignment_batch` of its frames. Other strategies do not read it.
    #[serde(default)]
    pub validation_paths: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainOutput {
    pub method: String,
    pub seed: u64,
    pub policy_path: String,
    pub weights_csv: String,
    pub steps: u64,
    pub resumed_from: u64,
    pub final_loss: f64,
    pub heldout_loss: Option<f64>,
    pub steps_per_s: f64,
    pub updates: u64,
    pub alpha: Option<f64>,
    pub mu: Option<f64>,
    pub initial_tier_weights: Vec<f64>,
    pub final_tier_weights: Vec<f64>,
    pub final_dataset_weights: Vec<f64>,
}

/// What a checkpoint adds to the trainer's own state.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SchedulerState {
    step: u64,
    tier_weights: Vec<f64>,
    dataset_weights: Vec<f64>,
    updates: u64,
    last_loss: f64,
}

impl TrainJob {
    pub fn policy_path(&self) -> PathBuf {
        Path::new(&self.out_dir).join("policy.pt")
    }
    fn checkpoint_path(&self) -> PathBuf {
        Path::new(&self.out_dir).join("checkpoint.pt")
    }
    fn state_path(&self) -> PathBuf {
        Path::new(&self.out_dir).join("scheduler.json")
    }
    pub fn weights_path(&self) -> PathBuf {
        Path::new(&self.out_dir).join("weights.csv")
    }
    fn output_path(&self) -> PathBuf {
        Path::new(&self.out_dir).join("train.json")
    }

    /// The mixture input of this job's datasets (tiers assigned by the strategy).
    pub fn mixture_input(&self) -> MixtureInput {
        let mut input = MixtureInput::new(
            self.datasets
                .iter()
                .map(|d| Dataset {
                    name: d.name.clone(),
                    quality: d.quality,
                    size: d.size,
                    embodiments: d.embodiments.clone(),
                    tier: None,
                })
                .collect(),
        );
        input.draws = Some(self.steps * self.batch as u64);
        input.tasks = self.datasets.iter().map(|d| d.tasks.clone()).collect();
        input
    }

    /// The finished output if this job already ran to completion.
    pub fn finished(&self) -> Option<TrainOutput> {
        let out: TrainOutput =
            serde_json::from_slice(&std::fs::read(self.output_path()).ok()?).ok()?;
        (out.steps == self.steps && self.policy_path().is_file()).then_some(out)
    }
}

fn log_mixture(rows: &mut Vec<WeightRow>, step: u64, m: &Mixture, names: &[String]) {
    for (t, w) in m.tier_weights.iter().enumerate() {
        rows.push(WeightRow {
            step,
            kind: WeightKind::WeightTier,
            index: t as u64 + 1,
            name: format!("tier{}", t + 1),
            value: *w,
        });
    }
    for (i, w) in m.dataset_weights.iter().enumerate() {
        rows.push(WeightRow {
            step,
            kind: WeightKind::WeightDataset,
            index: i as u64,
            name: names[i].clone(),
            value: *w,
        });
    }
}

/// A [`WeightKind::Collapse`] row the first time a tier's weight passes
/// [`crate::theory::online::COLLAPSE`] (a tier that started above it, Quality-filter's Tier 1,
/// does not count).
fn mark_collapse(rows: &mut Vec<WeightRow>, step: u64, m: &Mixture) {
    use crate::theory::online::COLLAPSE;
    if rows.iter().any(|r| r.kind == WeightKind::Collapse) {
        return;
    }
    let started_above = |t: u64| {
        rows.iter().any(|r| {
            r.kind == WeightKind::WeightTier && r.step == 0 && r.index == t && r.value > COLLAPSE
        })
    };
    if let Some((t, &w)) = m
        .tier_weights
        .iter()
        .enumerate()
        .filter(|&(t, &w)| w > COLLAPSE && !started_above(t as u64 + 1))
        .max_by(|a, b| a.1.total_cmp(b.1))
    {
        rows.push(WeightRow {
            step,
            kind: WeightKind::Collapse,
            index: t as u64 + 1,
            name: format!("tier{}", t + 1),
            value: w,
        });
    }
}

fn np_indices<'py>(py: Python<'py>, v: Vec<i64>) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_vec(py, v)
}

impl Job for TrainJob {
    const KIND: &'static str = "train";
    type Output = TrainOutput;

    fn run(self, _ctx: &mut WorkerContext) -> anyhow::Result<TrainOutput> {
        if let Some(done) = self.finished() {
            return Ok(done);
        }
        Ok(Python::attach(|py| train(py, &self))?)
    }
}

fn train(py: Python<'_>, job: &TrainJob) -> Result<TrainOutput> {
    if job.datasets.is_empty() {
        return Err(BenchError::invalid("datasets", "no training datasets"));
    }
    if job.batch == 0 || job.steps == 0 {
        return Err(BenchError::invalid("steps/batch", "must be at least 1"));
    }
    std::fs::create_dir_all(&job.out_dir).map_err(|e| BenchError::io(&job.out_dir, e))?;
    let names: Vec<String> = job.datasets.iter().map(|d| d.name.clone()).collect();
    let mut strategy = registry::build(&job.method, &job.strategy)?;
    let input = job.mixture_input();
    let mut mixture = strategy.initial_weights(&input)?;
    let initial_tier_weights = mixture.tier_weights.clone();
    let interval = strategy.update_interval(job.steps);

    // The trainer, with the job's seed and schedule length.
    let mut cfg = job.trainer.clone();
    if !cfg.is_object() {
        cfg = serde_json::json!({});
    }
    cfg["seed"] = serde_json::json!(job.seed);
    cfg["total_steps"] = serde_json::json!(job.steps);
    let json = import(py, "json")?;
    let cfg_py = json
        .call_method1("loads", (cfg.to_string(),))
        .map_err(|e| py_err(py, "trainer config", e))?;
    let paths: Vec<&str> = job.datasets.iter().map(|d| d.path.as_str()).collect();
    let tiers: Vec<usize> = mixture.tiering.tier_of.clone();
    let trainer = import(py, "policies.trainer")?
        .getattr("Trainer")
        .and_then(|t| t.call1((cfg_py, paths, tiers.clone())))
        .map_err(|e| py_err(py, "policies.trainer.Trainer", e))?;
    let sizes: Vec<usize> = trainer
        .call_method0("dataset_sizes")
        .and_then(|v| {
            v.cast_into::<PyList>().map_err(Into::into).and_then(|l| {
                l.iter()
                    .map(|d| d.get_item("frames").and_then(|f| f.extract::<usize>()))
                    .collect::<PyResult<Vec<usize>>>()
            })
        })
        .map_err(|e| py_err(py, "trainer.dataset_sizes", e))?;
    let group_sizes: Vec<usize> = trainer
        .call_method0("group_sizes")
        .and_then(|v| v.extract())
        .map_err(|e| py_err(py, "trainer.group_sizes", e))?;
    let nonempty = mixture.tiering.nonempty();
    // Each dataset's episodes in its local frame space, for whole-trajectory alignment batches.
    let episodes: Option<Vec<Vec<(usize, usize)>>> = if strategy.alignment_trajectories() {
        let e: Vec<Vec<(usize, usize)>> = trainer
            .call_method0("episode_bounds")
            .and_then(|v| v.extract())
            .map_err(|e| py_err(py, "trainer.episode_bounds", e))?;
        check_episodes(&e, &sizes)?;
        Some(e)
    } else {
        None
    };

    // Resume from the last checkpoint if there is one.
    let mut start = 0u64;
    let mut updates = 0u64;
    let mut last_loss = f64::NAN;
    let mut rows: Vec<WeightRow> = Vec::new();
    if job.checkpoint_path().is_file() && job.state_path().is_file() {
        let state: SchedulerState = serde_json::from_slice(
            &std::fs::read(job.state_path()).map_err(|e| BenchError::io(job.state_path(), e))?,
        )
        .map_err(|e| BenchError::Config {
            path: job.state_path(),
            reason: e.to_string(),
        })?;
        trainer
            .call_method1(
                "load_checkpoint",
                (job.checkpoint_path().to_string_lossy().as_ref(),),
            )
            .map_err(|e| py_err(py, "trainer.load_checkpoint", e))?;
        start = state.step;
        updates = state.updates;
        last_loss = state.last_loss;
        mixture.tier_weights = state.tier_weights;
        mixture.dataset_weights = state.dataset_weights;
        if job.weights_path().is_file() {
            rows = read_weights(&job.weights_path())?
                .into_iter()
                .filter(|r| r.step <= start)
                .collect();
        }
    } else {
        log_mixture(&mut rows, 0, &mixture, &names);
    }
    let resumed_from = start;

    let t0 = Instant::now();
    for step in start..job.steps {
        let counts = batch_counts(
            &mixture.dataset_weights,
            job.batch,
            &mut step_rng(job.seed, "counts", step),
        )?;
        let mut rng = step_rng(job.seed, "indices", step);
        let idx = PyList::empty(py);
        for (k, &c) in counts.iter().enumerate() {
            let c = if sizes[k] == 0 { 0 } else { c };
            idx.append(np_indices(py, draw_indices(sizes[k], c, &mut rng)))
                .map_err(|e| py_err(py, "indices", e))?;
        }
        let loss: f64 = trainer
            .call_method1("step", (idx,))
            .and_then(|v| v.extract())
            .map_err(|e| py_err(py, &format!("trainer.step at step {step}"), e))?;
        if !loss.is_finite() {
            return Err(BenchError::Python {
                context: format!("training {} seed {}", job.method, job.seed),
                message: format!("loss became {loss} at step {step}"),
            });
        }
        last_loss = loss;
        let done = step + 1;
        if done % job.log_every.max(1) == 0 || done == job.steps {
            rows.push(WeightRow {
                step: done,
                kind: WeightKind::Loss,
                index: 0,
                name: "loss".into(),
                value: loss,
            });
        }
        if let Some(delta) = interval {
            if done % delta == 0 && done < job.steps {
                mixture = online_update(
                    py,
                    job,
                    &trainer,
                    strategy.as_mut(),
                    &mixture,
                    &nonempty,
                    &group_sizes,
                    &sizes,
                    episodes.as_deref(),
                    done,
                    &mut rows,
                )?;
                updates += 1;
                log_mixture(&mut rows, done, &mixture, &names);
                mark_collapse(&mut rows, done, &mixture);
            }
        }
        if done % job.checkpoint_every.max(1) == 0 && done < job.steps {
            checkpoint(py, job, &trainer, &mixture, done, updates, last_loss, &rows)?;
        }
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let steps_run = job.steps - start;
    trainer
        .call_method1(
            "export_policy",
            (job.policy_path().to_string_lossy().as_ref(),),
        )
        .map_err(|e| py_err(py, "trainer.export_policy", e))?;
    let heldout_loss = if job.heldout_paths.is_empty() {
        trainer
            .call_method1("heldout_loss", ("split",))
            .and_then(|v| v.extract::<f64>())
            .ok()
    } else {
        let loss = trainer
            .call_method1("heldout_loss", (job.heldout_paths.clone(),))
            .and_then(|v| v.extract::<f64>())
            .map_err(|e| py_err(py, "trainer.heldout_loss", e))?;
        Some(loss)
    };
    write_weights(&job.weights_path(), &rows)?;
    let out = TrainOutput {
        method: job.method.clone(),
        seed: job.seed,
        policy_path: job.policy_path().to_string_lossy().into_owned(),
        weights_csv: job.weights_path().to_string_lossy().into_owned(),
        steps: job.steps,
        resumed_from,
        final_loss: last_loss,
        heldout_loss,
        steps_per_s: if elapsed > 0.0 {
            steps_run as f64 / elapsed
        } else {
            0.0
        },
        updates,
        alpha: mixture.alpha,
        mu: mixture.mu,
        initial_tier_weights,
        final_tier_weights: mixture.tier_weights.clone(),
        final_dataset_weights: mixture.dataset_weights.clone(),
    };
    let bytes = serde_json::to_vec_pretty(&out)
        .map_err(|e| BenchError::invalid("train output", e.to_string()))?;
    crate::paths::write_atomic(&job.output_path(), &bytes)?;
    let _ = std::fs::remove_file(job.checkpoint_path());
    let _ = std::fs::remove_file(job.state_path());
    Ok(out)
}

#[allow(clippy::too_many_arguments)]
fn checkpoint(
    py: Python<'_>,
    job: &TrainJob,
    trainer: &Bound<'_, PyAny>,
    mixture: &Mixture,
    step: u64,
    updates: u64,
    last_loss: f64,
    rows: &[WeightRow],
) -> Result<()> {
    // Order matters for exactness: the trainer's checkpoint first, then the state that points
    // at it; a kill between the two resumes from the previous pair (state names the step).
    trainer
        .call_method1(
            "save_checkpoint",
            (job.checkpoint_path().to_string_lossy().as_ref(),),
        )
        .map_err(|e| py_err(py, "trainer.save_checkpoint", e))?;
    write_weights(&job.weights_path(), rows)?;
    let state = SchedulerState {
        step,
        tier_weights: mixture.tier_weights.clone(),
        dataset_weights: mixture.dataset_weights.clone(),
        updates,
        last_loss,
    };
    let bytes =
        serde_json::to_vec(&state).map_err(|e| BenchError::invalid("state", e.to_string()))?;
    crate::paths::write_atomic(&job.state_path(), &bytes)
}

/// Each non-empty tier's alignment indices (into its concatenated index space), one list of
/// tiers per batch: one batch, or two independent ones for a two-batch strategy, the second
/// drawn after the first from the same stream (so the first is the one-batch draw). A batch is
/// `alignment_batch × factor` frames with the training sampler's within-tier shares, or with
/// `episodes` (a whole-trajectory strategy) all frames of `alignment_batch` whole episodes.
pub(crate) fn alignment_batches(
    strategy: &dyn Strategy,
    alignment_batch: usize,
    mixture: &Mixture,
    nonempty: &[usize],
    sizes: &[usize],
    episodes: Option<&[Vec<(usize, usize)>]>,
    rng: &mut impl rand::Rng,
) -> Result<Vec<Vec<Vec<i64>>>> {
    let n_batches = if strategy.two_batch_alignment() { 2 } else { 1 };
    let mut out = Vec::with_capacity(n_batches);
    for _ in 0..n_batches {
        let mut tiers = Vec::with_capacity(nonempty.len());
        for &t in nonempty {
            let members = &mixture.tiering.members[t];
            let idx = match (strategy.alignment_trajectories(), episodes) {
                (true, Some(eps)) => tier_episode_indices(
                    members,
                    &mixture.within_tier,
                    eps,
                    sizes,
                    alignment_batch,
                    rng,
                )?,
                (true, None) => {
                    return Err(BenchError::invalid(
                        "alignment batch",
                        format!(
                            "{} draws whole episodes but no episode bounds were given",
                            strategy.name()
                        ),
                    ))
                }
                (false, _) => tier_batch_indices(
                    members,
                    &mixture.within_tier,
                    sizes,
                    alignment_batch * strategy.alignment_batch_factor(),
                    rng,
                )?,
            };
            tiers.push(idx);
        }
        out.push(tiers);
    }
    Ok(out)
}

/// Eq. (7) (or remix-dro's) update: the Gram matrix of the per-tier gradients from
/// [`alignment_batches`] per non-empty tier (plus the held-out split's gradient for the
/// held-out target; with two batches, their symmetrised cross Gram); G_k under the strategy's
/// alignment target comes from it.
#[allow(clippy::too_many_arguments)]
fn online_update(
    py: Python<'_>,
    job: &TrainJob,
    trainer: &Bound<'_, PyAny>,
    strategy: &mut dyn crate::mixture::Strategy,
    mixture: &Mixture,
    nonempty: &[usize],
    group_sizes: &[usize],
    sizes: &[usize],
    episodes: Option<&[Vec<(usize, usize)>]>,
    step: u64,
    rows: &mut Vec<WeightRow>,
) -> Result<Mixture> {
    for (j, &t) in nonempty.iter().enumerate() {
        let frames: usize = mixture.tiering.members[t].iter().map(|&i| sizes[i]).sum();
        if group_sizes.get(j) != Some(&frames) {
            return Err(BenchError::invalid(
                "alignment batch",
                format!(
                    "tier {}: the trainer's group has {:?} frames, its datasets {frames}",
                    t + 1,
                    group_sizes.get(j)
                ),
            ));
        }
    }
    // Each tier's mini-batch with the training batches' within-tier proportions (each dataset
    // its share of the tier), not frames by dataset size.
    let mut rng = step_rng(job.seed, "alignment", step);
    let batches = alignment_batches(
        &*strategy,
        job.alignment_batch,
        mixture,
        nonempty,
        sizes,
        episodes,
        &mut rng,
    )?;
    let to_py = |tiers: Vec<Vec<i64>>| -> Result<Bound<'_, PyList>> {
        let l = PyList::empty(py);
        for idx in tiers {
            l.append(np_indices(py, idx))
                .map_err(|e| py_err(py, "alignment indices", e))?;
        }
        Ok(l)
    };
    let mut batches = batches.into_iter();
    let groups = to_py(batches.next().unwrap_or_default())?;
    let second = batches.next().map(to_py).transpose()?;
    let two_batch = second.is_some();
    // The clean held-out split's gradient, for the held-out target only (one more gradient).
    let target = strategy.alignment_target();
    let validation = if target == AlignmentTarget::HeldOut {
        if job.validation_paths.is_empty() {
            return Err(BenchError::invalid(
                "validation_paths",
                format!(
                    "{} aligns with the clean held-out split's gradient, but the job names no held-out datasets",
                    job.method
                ),
            ));
        }
        let frames: usize = trainer
            .call_method1("frame_count", (job.validation_paths.clone(),))
            .and_then(|v| v.extract())
            .map_err(|e| py_err(py, "trainer.frame_count (held-out split)", e))?;
        let idx = np_indices(py, draw_indices(frames, job.alignment_batch, &mut rng));
        Some((job.validation_paths.clone(), idx))
    } else {
        None
    };
    let with_heldout = validation.is_some();
    if two_batch && with_heldout {
        return Err(BenchError::invalid(
            "alignment target",
            format!(
                "{}: two-batch G_k with the held-out target is not built",
                job.method
            ),
        ));
    }
    let flat: Vec<f64> = trainer
        .call_method1("gradient_gram", (groups, validation, second))
        .and_then(|v| {
            Ok(v.get_item(0)?
                .extract::<numpy::PyReadonlyArray1<f64>>()?
                .to_vec()?)
        })
        .map_err(|e| py_err(py, "trainer.gradient_gram", e))?;
    let gram = if two_batch {
        Gram::from_cross_flat(nonempty.len(), &flat)?
    } else {
        Gram::from_flat(nonempty.len(), &flat, with_heldout)?
    };
    // The whole K×K Gram of the tier gradients (the held-out row, if any, left out).
    let dim = nonempty.len() + usize::from(with_heldout);
    let k = mixture.tier_weights.len();
    for (a, &ta) in nonempty.iter().enumerate() {
        for (b, &tb) in nonempty.iter().enumerate() {
            rows.push(WeightRow {
                step,
                kind: WeightKind::Gram,
                index: (ta * k + tb) as u64,
                name: format!("tier{}.tier{}", ta + 1, tb + 1),
                value: flat[a * dim + b],
            });
        }
    }
    let w: Vec<f64> = nonempty.iter().map(|&t| mixture.tier_weights[t]).collect();
    let g = alignments(&gram, &w, target)?;
    let norms = gram.norms();
    let mut tier_alignment = vec![0.0; mixture.tier_weights.len()];
    for (j, &t) in nonempty.iter().enumerate() {
        tier_alignment[t] = g[j];
        rows.push(WeightRow {
            step,
            kind: WeightKind::Alignment,
            index: t as u64 + 1,
            name: format!("tier{}", t + 1),
            value: g[j],
        });
        rows.push(WeightRow {
            step,
            kind: WeightKind::GradNorm,
            index: t as u64 + 1,
            name: format!("tier{}", t + 1),
            value: norms[j],
        });
    }
    // Per-dataset losses for remix-dro (reference: the proxy policy's loss, 1/q).
    let mut prng = step_rng(job.seed, "dataset-loss", step);
    let per = PyList::empty(py);
    for &s in sizes {
        per.append(np_indices(
            py,
            draw_indices(s, job.alignment_batch, &mut prng),
        ))
        .map_err(|e| py_err(py, "loss indices", e))?;
    }
    let dataset_losses: Vec<f64> = trainer
        .call_method1("per_dataset_loss", (per,))
        .and_then(|v| Ok(v.extract::<numpy::PyReadonlyArray1<f64>>()?.to_vec()?))
        .map_err(|e| py_err(py, "trainer.per_dataset_loss", e))?;
    let reference_losses: Vec<f64> = job.datasets.iter().map(|d| 1.0 / d.quality).collect();
    let signal = TrainingSignal {
        step,
        tier_alignment: Some(tier_alignment),
        dataset_losses: Some(dataset_losses),
        reference_losses: Some(reference_losses),
    };
    strategy.update(mixture, &signal)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Six datasets of unequal qualities (two per tier under K = 3) and their frames.
    fn corpus() -> (MixtureInput, Vec<usize>) {
        let ds = (0..6)
            .map(|i| Dataset {
                name: format!("d{i}"),
                quality: 1.0 + i as f64,
                size: 4,
                embodiments: vec![format!("r{i}")],
                tier: None,
            })
            .collect();
        (MixtureInput::new(ds), vec![40, 60, 30, 50, 20, 70])
    }

    fn draw(
        method: &str,
        episodes: Option<&[Vec<(usize, usize)>]>,
    ) -> (Vec<Vec<Vec<i64>>>, Mixture) {
        let s = registry::build(method, &StrategyConfig::default()).unwrap();
        let (input, sizes) = corpus();
        let m = s.initial_weights(&input).unwrap();
        let ne = m.tiering.nonempty();
        let b = alignment_batches(
            s.as_ref(),
            16,
            &m,
            &ne,
            &sizes,
            episodes,
            &mut step_rng(5, "alignment", 10),
        )
        .unwrap();
        (b, m)
    }

    #[test]
    fn the_two_batch_strategy_draws_a_second_independent_batch() {
        let (one, _) = draw("pyramidmix", None);
        let (two, _) = draw("pyramidmix-two-batch", None);
        assert_eq!(one.len(), 1);
        assert_eq!(two.len(), 2, "two batches per tier");
        // The first batch is the one-batch draw; the second, from the stream after it, differs.
        assert_eq!(two[0], one[0]);
        assert_ne!(two[1], two[0]);
        for b in &two {
            assert_eq!(b.len(), 3);
            assert!(b.iter().all(|t| t.len() == 16));
        }
    }

    #[test]
    fn the_trajectory_strategy_draws_whole_episodes() {
        // Every dataset in episodes of 10 frames.
        let (_, sizes) = corpus();
        let eps: Vec<Vec<(usize, usize)>> = sizes
            .iter()
            .map(|&n| (0..n / 10).map(|e| (10 * e, 10)).collect())
            .collect();
        let (b, _) = draw("align-trajectories", Some(&eps));
        assert_eq!(b.len(), 1);
        for tier in &b[0] {
            // 16 whole episodes: 160 frames in runs of 10 consecutive indices from a multiple of 10.
            assert_eq!(tier.len(), 160);
            for run in tier.chunks(10) {
                assert_eq!(run[0] % 10, 0);
                assert!(run.windows(2).all(|w| w[1] == w[0] + 1));
            }
        }
        // Without episode bounds it is an error naming the strategy, not a frame batch.
        let s = registry::build("align-trajectories", &StrategyConfig::default()).unwrap();
        let (input, sizes) = corpus();
        let m = s.initial_weights(&input).unwrap();
        let e = alignment_batches(
            s.as_ref(),
            16,
            &m,
            &m.tiering.nonempty(),
            &sizes,
            None,
            &mut step_rng(5, "alignment", 10),
        )
        .unwrap_err();
        assert!(e.to_string().contains("align-trajectories"), "{e}");
    }
}
