//! `bench theory scaling`: the data-scaling law of a preset's corpus.
//!
//! The preset's policy is trained under the `uniform` mixture on deterministic episode subsets of
//! N trajectories (one [`TrainJob`] per N, a self-contained unit for the worker pool), with the
//! same number of steps at every N; its loss on every frame of the preset's held-out split is
//! fitted with L = A·N^(−β) + L∞ ([`crate::theory::fit_with_bootstrap`]). The subsets nest: each
//! dataset's episodes are taken in one seeded order (`policies.data.episode_subset`) and a larger
//! N never gives a dataset fewer episodes ([`allocate`]). Normalisation statistics and the task
//! vocabulary are those of the whole corpus at every N, so the losses are in the same units.
//!
//! A usable fit (β̂ inside the fit's bounds and in Assumption 1's (0, 1), A > 0) is written to
//! [`super::scaling_path`] in the [`results::Scaling`] format (plus intervals and provenance),
//! where [`super::beta_for`] reads it; the full report, usable or not, always goes to
//! `cache/scaling/<corpus>/report.json` ([`cached_report`] reads it back, so a run does not
//! measure an unusable corpus again).
use super::{
    prepare_corpus, scaling_path, strategy_config, train_all, train_dataset, trainer_config,
    Context, Prepared,
};
use crate::errors::{BenchError, Result};
use crate::mixture::StrategyConfig;
use crate::presets::Preset;
use crate::results::{self, ScalingPoint};
use crate::theory::fit::{fit_with_bootstrap, BETA_MAX, BETA_MIN};
use crate::training::{TrainDataset, TrainJob};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// What to measure.
#[derive(Debug, Clone)]
pub struct ScalingSpec {
    /// Corpus sizes N (episodes); None = `points` sizes of [`default_sizes`].
    pub sizes: Option<Vec<u64>>,
    pub points: usize,
    pub steps: u64,
    /// First training seed; also the bootstrap seed.
    pub seed: u64,
    /// Training seeds per size (seed, seed + 1, ...); each also draws its own episode subset.
    pub seeds: u64,
    pub bootstrap: usize,
}

/// One measured size.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct SizeResult {
    pub n: u64,
    pub seed: u64,
    pub episodes_per_dataset: Vec<u64>,
    pub heldout_loss: f64,
    pub final_train_loss: f64,
    pub steps_per_s: f64,
}

/// `cache/scaling/<corpus>.json`: [`results::Scaling`] plus intervals and provenance.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct ScalingReport {
    #[serde(flatten)]
    pub scaling: results::Scaling,
    #[serde(rename = "A_ci")]
    pub a_ci: [f64; 2],
    pub beta_ci: [f64; 2],
    #[serde(rename = "L_inf_ci")]
    pub l_inf_ci: [f64; 2],
    pub ci_level: f64,
    pub sse: f64,
    pub bootstrap: usize,
    pub preset: String,
    pub corpus: String,
    pub method: String,
    pub policy: serde_json::Value,
    pub steps: u64,
    pub seed: u64,
    pub seeds: u64,
    pub datasets: Vec<String>,
    pub heldout: Vec<String>,
    pub sizes: Vec<SizeResult>,
    /// [`crate::corpus::corpus_fingerprint`] of the corpus measured: a fit whose fingerprint
    /// differs from the corpus a run uses is stale and not used.
    pub corpus_fingerprint: String,
    /// Why the fit should not be trusted (empty = no reservation found).
    pub warnings: Vec<String>,
    /// Written to [`scaling_path`] (β̂ inside the fit's bounds and in (0, 1), A > 0).
    pub usable: bool,
    /// Where the usable fit was written, if it was.
    pub written: Option<String>,
    /// SHA-256 of this report written without this field ([`report_checksum`]): an entry
    /// edited or torn after it was written does not match it and is not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checksum: Option<String>,
}

/// Splits `n` episodes over datasets holding `episodes[k]` each: at least one and at most
/// `episodes[k]` per dataset, otherwise in proportion to the sizes by the Sainte-Laguë divisor
/// rule applied one episode at a time (the next episode goes to the dataset with the largest
/// `episodes[k] / (c_k + 1/2)`, ties to the first). One at a time makes the allocation
/// monotone in `n`, so the episode subsets of a larger N contain those of a smaller one.
pub fn allocate(episodes: &[u64], n: u64) -> Result<Vec<u64>> {
    let k = episodes.len() as u64;
    let total: u64 = episodes.iter().sum();
    if episodes.is_empty() || episodes.contains(&0) {
        return Err(BenchError::invalid(
            "corpus",
            "every dataset needs at least one episode",
        ));
    }
    if n < k {
        return Err(BenchError::invalid(
            "--sizes",
            format!(
                "N = {n} is below the number of datasets ({k}): each keeps at least one episode"
            ),
        ));
    }
    if n > total {
        return Err(BenchError::invalid(
            "--sizes",
            format!("N = {n} exceeds the corpus' {total} episodes"),
        ));
    }
    let mut c = vec![1u64; episodes.len()];
    for _ in k..n {
        let mut best: Option<(usize, f64)> = None;
        for (i, (&e, &ci)) in episodes.iter().zip(&c).enumerate() {
            if ci >= e {
                continue;
            }
            let p = e as f64 / (ci as f64 + 0.5);
            if best.is_none_or(|(_, b)| p > b) {
                best = Some((i, p));
            }
        }
        // n <= total guarantees a dataset with room.
        let (i, _) = best.ok_or_else(|| BenchError::invalid("--sizes", "no room left"))?;
        c[i] += 1;
    }
    Ok(c)
}

/// `points` sizes spaced geometrically from `k` (one episode per dataset) to `total`, rounded
/// and without repeats.
pub fn default_sizes(k: usize, total: u64, points: usize) -> Vec<u64> {
    let (lo, hi) = (k.max(1) as f64, total.max(1) as f64);
    let mut out: Vec<u64> = (0..points.max(2))
        .map(|i| {
            let t = i as f64 / (points.max(2) - 1) as f64;
            (lo * (hi / lo).powf(t)).round() as u64
        })
        .collect();
    out.dedup();
    out
}

/// `--sizes` as given: positive, sorted, repeats dropped, at least three distinct.
pub fn check_sizes(sizes: &[u64]) -> Result<Vec<u64>> {
    if sizes.contains(&0) {
        return Err(BenchError::invalid("--sizes", "N = 0: sizes must be >= 1"));
    }
    let mut v = sizes.to_vec();
    v.sort_unstable();
    v.dedup();
    if v.len() < 3 {
        return Err(BenchError::invalid(
            "--sizes",
            format!(
                "{} distinct size(s); fitting A, beta and L_inf needs at least 3",
                v.len()
            ),
        ));
    }
    Ok(v)
}

/// Reservations about a fit on `sizes` distinct N, in words (empty = none found).
pub fn diagnose(fit: &crate::theory::BootstrapFit, sizes: usize) -> Vec<String> {
    let f = &fit.fit;
    let mut w = crate::theory::fit::bounds_hit(f);
    if f.l_inf <= 0.0 {
        w.push("L_inf = 0 (at its bound): the floor is not identified".into());
    }
    if sizes < 5 {
        w.push(format!(
            "only {sizes} sizes for 3 parameters: the fit nearly interpolates them and the \
             residual-bootstrap intervals ({} residuals) understate the uncertainty",
            fit.n_points
        ));
    }
    if fit.beta_ci[1] > 4.0 * fit.beta_ci[0].max(1e-12) && f.beta > 0.0 {
        w.push(format!(
            "beta's 95% interval [{:.3}, {:.3}] spans more than a factor 4",
            fit.beta_ci[0], fit.beta_ci[1]
        ));
    }
    w
}

/// The preset's corpus as training datasets for strategies that ignore quality (`uniform`):
/// one quality value for all puts every dataset in Tier 1.
pub fn unscored_datasets(prepared: &Prepared) -> Vec<TrainDataset> {
    prepared
        .datasets
        .iter()
        .map(|d| train_dataset(d, 1.0))
        .collect()
}

/// A `uniform` training unit of the preset's policy on `datasets`.
pub fn uniform_job(
    preset: &Preset,
    datasets: &[TrainDataset],
    vocab: &[String],
    steps: u64,
    seed: u64,
    out_dir: &Path,
) -> TrainJob {
    TrainJob {
        method: "uniform".into(),
        seed,
        strategy: strategy_config(preset, StrategyConfig::default().beta),
        datasets: datasets.to_vec(),
        steps,
        batch: preset.train.batch,
        alignment_batch: preset.train.alignment_batch,
        trainer: trainer_config(preset, vocab),
        out_dir: out_dir.to_string_lossy().into_owned(),
        checkpoint_every: preset.train.checkpoint_every,
        log_every: preset.train.log_every,
        heldout_paths: Vec::new(),
        validation_paths: Vec::new(),
    }
}

/// The unit of one (size, seed), with its output folder keyed by everything that defines it.
#[allow(clippy::too_many_arguments)]
fn size_job(
    root: &Path,
    preset: &Preset,
    datasets: &[TrainDataset],
    caps: &[u64],
    heldout: &[String],
    vocab: &[String],
    spec: &ScalingSpec,
    seed: u64,
) -> Result<TrainJob> {
    let sub: Vec<TrainDataset> = datasets
        .iter()
        .zip(caps)
        .map(|(d, &c)| TrainDataset {
            size: c,
            // not part of a scaling unit (its key, hashed from the job, stays as before tasks)
            tasks: Vec::new(),
            ..d.clone()
        })
        .collect();
    let mut job = uniform_job(preset, &sub, vocab, spec.steps, seed, Path::new(""));
    job.trainer["max_episodes_per_dataset"] = serde_json::json!(caps);
    job.trainer["subset_seed"] = serde_json::json!(seed);
    job.trainer["heldout_fraction"] = serde_json::json!(0.0);
    job.heldout_paths = heldout.to_vec();
    let key = serde_json::to_string(&job).map_err(|e| BenchError::invalid("job", e.to_string()))?;
    let hash = crate::seed::derive(&["scaling-unit".into(), key.as_str().into()]);
    let n: u64 = caps.iter().sum();
    job.out_dir = run_dir(root, preset)
        .join(format!("n{n}-{hash:016x}"))
        .to_string_lossy()
        .into_owned();
    Ok(job)
}

fn run_dir(root: &Path, preset: &Preset) -> PathBuf {
    crate::paths::cache_dir(root)
        .join("scaling")
        .join(super::corpus_name(root, preset))
}

/// The lock of the preset's scaling entry (`cache/scaling/<corpus>.lock`): held while one
/// process trains the size policies (they share `cache/scaling/<corpus>/`) and writes the fit;
/// `on_busy` hears who holds it before this one waits.
pub fn lock(
    root: &Path,
    preset: &Preset,
    on_busy: impl FnOnce(String),
) -> Result<crate::paths::FileLock> {
    let lock = crate::paths::cache_dir(root)
        .join("scaling")
        .join(format!("{}.lock", super::corpus_name(root, preset)));
    crate::paths::FileLock::wait_noting(&lock, on_busy)
}

/// The last scaling report of the preset's corpus, if it measured this very corpus
/// (`fingerprint`) with the preset's policy design and training steps: a run that finds one
/// takes its verdict (usable or not) instead of measuring again. A bad report is named
/// (`warn`) and moved aside ([`read_checked`]).
pub fn cached_report(
    root: &Path,
    preset: &Preset,
    fingerprint: &str,
    warn: &mut dyn FnMut(String),
) -> Option<ScalingReport> {
    let path = run_dir(root, preset).join("report.json");
    read_checked(&path, root, preset, false, warn).filter(|r| same_design(r, preset, fingerprint))
}

/// Builds the corpus if needed, trains one policy per size, fits, writes the result; under the
/// scaling entry's [`lock`] (a second process waits for the first).
pub fn run_scaling(
    cx: &Context,
    preset: &Preset,
    spec: &ScalingSpec,
    vocab: &[String],
) -> Result<ScalingReport> {
    let _lock = lock(cx.root, preset, |holder| {
        cx.reporter.report(crate::progress::Event::Info(format!(
            "scaling: waiting for another bench process measuring this corpus ({holder})"
        )))
    })?;
    run_scaling_locked(cx, preset, spec, vocab)
}

/// [`run_scaling`] for a caller that holds the [`lock`].
pub fn run_scaling_locked(
    cx: &Context,
    preset: &Preset,
    spec: &ScalingSpec,
    vocab: &[String],
) -> Result<ScalingReport> {
    let root = cx.root;
    if spec.steps == 0 {
        return Err(BenchError::invalid("scaling steps", "must be at least 1"));
    }
    let prepared = prepare_corpus(cx, preset)?;
    if prepared.heldout.is_empty() {
        return Err(BenchError::invalid(
            "preset",
            format!("'{}' has no held-out split to measure on", preset.name),
        ));
    }
    let episodes: Vec<u64> = prepared.datasets.iter().map(|d| d.episodes).collect();
    let total: u64 = episodes.iter().sum();
    let sizes = match &spec.sizes {
        Some(s) => check_sizes(s)?,
        None => check_sizes(&default_sizes(episodes.len(), total, spec.points)).map_err(|_| {
            BenchError::invalid(
                "corpus",
                format!(
                    "{} datasets with {total} episodes in all leave fewer than 3 sizes \
                         between one episode per dataset and all of them",
                    episodes.len()
                ),
            )
        })?,
    };
    let allocations: Vec<Vec<u64>> = sizes
        .iter()
        .map(|&n| allocate(&episodes, n))
        .collect::<Result<_>>()?;
    let datasets = unscored_datasets(&prepared);
    let paths: Vec<String> = prepared.datasets.iter().map(|d| d.path.clone()).collect();
    let corpus_fingerprint = crate::corpus::corpus_fingerprint(&paths, &prepared.heldout)?;
    if spec.seeds == 0 {
        return Err(BenchError::invalid("scaling seeds", "must be at least 1"));
    }
    let mut keys = Vec::new();
    let mut jobs = Vec::new();
    for (n, caps) in sizes.iter().zip(&allocations) {
        for seed in spec.seed..spec.seed + spec.seeds {
            let (h, v) = (&prepared.heldout, vocab);
            jobs.push(size_job(root, preset, &datasets, caps, h, v, spec, seed)?);
            keys.push((*n, caps, seed));
        }
    }
    let outs = train_all(cx, &jobs)?;
    let mut results_ = Vec::new();
    for ((n, caps, seed), o) in keys.into_iter().zip(&outs) {
        let loss = o.heldout_loss.ok_or_else(|| BenchError::Worker {
            worker: 0,
            reason: format!("size N = {n} seed {seed}: the training gave no held-out loss"),
        })?;
        results_.push(SizeResult {
            n,
            seed,
            episodes_per_dataset: caps.clone(),
            heldout_loss: loss,
            final_train_loss: o.final_loss,
            steps_per_s: o.steps_per_s,
        });
    }
    let report = assemble(
        preset,
        spec,
        datasets.iter().map(|d| d.name.clone()).collect(),
        prepared.heldout.clone(),
        results_,
        corpus_fingerprint,
    )?;
    store_report(root, preset, report)
}

/// The fit of `sizes` and its report: A·N^(−β) + L∞ with residual-bootstrap intervals, the
/// reservations, and whether it is usable ([`is_usable`]).
pub fn assemble(
    preset: &Preset,
    spec: &ScalingSpec,
    datasets: Vec<String>,
    heldout: Vec<String>,
    sizes: Vec<SizeResult>,
    corpus_fingerprint: String,
) -> Result<ScalingReport> {
    let points: Vec<(f64, f64)> = sizes.iter().map(|r| (r.n as f64, r.heldout_loss)).collect();
    let distinct = sizes
        .iter()
        .map(|r| r.n)
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    let fit = fit_with_bootstrap(&points, spec.bootstrap, spec.seed)?;
    let mut warnings = diagnose(&fit, distinct);
    let f = fit.fit;
    if crate::theory::closed_form::check_beta(f.beta).is_err() {
        warnings.push(format!(
            "beta-hat = {:.3} is outside (0, 1), the range of Assumption 1 where Eq. (3) is defined",
            f.beta
        ));
    }
    Ok(ScalingReport {
        scaling: results::Scaling {
            points: sizes
                .iter()
                .map(|r| ScalingPoint {
                    n: r.n,
                    loss: r.heldout_loss,
                })
                .collect(),
            a: f.a,
            beta: f.beta,
            l_inf: f.l_inf,
        },
        a_ci: fit.a_ci,
        beta_ci: fit.beta_ci,
        l_inf_ci: fit.l_inf_ci,
        ci_level: fit.ci_level,
        sse: f.sse,
        bootstrap: fit.bootstrap,
        preset: preset.name.clone(),
        corpus: preset.corpus.clone(),
        method: "uniform".into(),
        policy: preset.policy_json(),
        steps: spec.steps,
        seed: spec.seed,
        seeds: spec.seeds,
        datasets,
        heldout,
        sizes,
        corpus_fingerprint,
        warnings,
        usable: is_usable(f.a, f.beta),
        written: None,
        checksum: None,
    })
}

/// A fit the strategies may use: A > 0 and β̂ clear of the fit's bounds and inside (0, 1),
/// Assumption 1's range.
pub fn is_usable(a: f64, beta: f64) -> bool {
    a > 0.0
        && beta > BETA_MIN * 10.0
        && beta < BETA_MAX * 0.999
        && crate::theory::closed_form::check_beta(beta).is_ok()
}

/// Writes `report` with its checksum: a usable fit to [`scaling_path`], and always the full
/// report to `cache/scaling/<corpus>/report.json`.
pub fn store_report(
    root: &Path,
    preset: &Preset,
    mut report: ScalingReport,
) -> Result<ScalingReport> {
    if report.usable {
        let p = scaling_path(root, preset);
        report.written = Some(p.to_string_lossy().into_owned());
        write_json(&p, &report)?;
    }
    write_json(&run_dir(root, preset).join("report.json"), &report)?;
    Ok(report)
}

/// The SHA-256 (hex) of `report` serialised without its checksum.
pub fn report_checksum(report: &ScalingReport) -> String {
    use sha2::{Digest, Sha256};
    let mut r = report.clone();
    r.checksum = None;
    let bytes = serde_json::to_vec(&r).unwrap_or_default();
    Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Why a β̂ cache file read from `path` is not a whole, plausible fit of the preset's corpus
/// (`None`: it is). `fit_file`: the usable fit ([`scaling_path`]), not the full report.
/// Checked: the checksum over its content; its key (the corpus its file is named after);
/// every number finite; sizes, losses and points the same measurements, each N the sum of
/// its per-dataset episodes and at least 3 distinct N; A, β̂ and L∞ the fit of those points
/// (refitted here); β̂ inside the fit's bounds; `usable` what those values make it, and true
/// for the fit file.
pub fn report_problem(
    r: &ScalingReport,
    root: &Path,
    preset: &Preset,
    fit_file: bool,
) -> Option<String> {
    match &r.checksum {
        None => return Some("it has no checksum (written before entries were checked)".into()),
        Some(c) if *c != report_checksum(r) => {
            return Some("its content does not match its checksum (edited or torn)".into())
        }
        Some(_) => {}
    }
    let name = |corpus: &str| {
        crate::corpus::dest_for(root, corpus)
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
    };
    if name(&r.corpus) != name(&preset.corpus) {
        return Some(format!(
            "it is the fit of corpus '{}', not '{}'",
            r.corpus, preset.corpus
        ));
    }
    let s = &r.scaling;
    let mut numbers = vec![
        ("A", s.a),
        ("beta", s.beta),
        ("L_inf", s.l_inf),
        ("sse", r.sse),
    ];
    numbers.extend(r.beta_ci.iter().map(|v| ("beta_ci", *v)));
    numbers.extend(r.a_ci.iter().map(|v| ("A_ci", *v)));
    numbers.extend(r.l_inf_ci.iter().map(|v| ("L_inf_ci", *v)));
    if let Some((k, v)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
        return Some(format!("{k} = {v} is not a finite number"));
    }
    if !(BETA_MIN..=BETA_MAX).contains(&s.beta) {
        return Some(format!(
            "beta = {} is outside the fit's range [{BETA_MIN}, {BETA_MAX}]",
            s.beta
        ));
    }
    if s.points.len() != r.sizes.len() {
        return Some(format!(
            "{} points for {} measured sizes",
            s.points.len(),
            r.sizes.len()
        ));
    }
    for (p, z) in s.points.iter().zip(&r.sizes) {
        if !(z.heldout_loss.is_finite() && z.heldout_loss > 0.0) {
            return Some(format!(
                "size N = {}: held-out loss {} is not a positive finite number",
                z.n, z.heldout_loss
            ));
        }
        if p.n != z.n || p.loss.to_bits() != z.heldout_loss.to_bits() {
            return Some(format!(
                "point (N = {}, L = {}) is not the measured size (N = {}, L = {})",
                p.n, p.loss, z.n, z.heldout_loss
            ));
        }
        if z.n == 0
            || z.episodes_per_dataset.iter().sum::<u64>() != z.n
            || z.episodes_per_dataset.len() != r.datasets.len()
        {
            return Some(format!(
                "size N = {} is not the sum of its episodes per dataset {:?} over {} datasets",
                z.n,
                z.episodes_per_dataset,
                r.datasets.len()
            ));
        }
    }
    let points: Vec<(f64, f64)> = s.points.iter().map(|p| (p.n as f64, p.loss)).collect();
    let refit = match crate::theory::fit_power_law(&points) {
        Ok(f) => f,
        Err(e) => return Some(format!("its points cannot be fitted ({e})")),
    };
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-12);
    if !(close(refit.a, s.a) && close(refit.beta, s.beta) && close(refit.l_inf, s.l_inf)) {
        return Some(format!(
            "A = {}, beta = {}, L_inf = {} are not the fit of its points (A = {}, beta = {}, L_inf = {})",
            s.a, s.beta, s.l_inf, refit.a, refit.beta, refit.l_inf
        ));
    }
    if r.usable != is_usable(s.a, s.beta) {
        return Some(format!(
            "it says usable = {} for A = {}, beta = {}",
            r.usable, s.a, s.beta
        ));
    }
    if fit_file && !r.usable {
        return Some("it is an unusable fit in the place of the usable one".into());
    }
    None
}

/// The β̂ cache file at `path`, if there is one and it is whole and its own
/// ([`report_problem`]). A bad one is named in one line (`warn`), moved aside
/// (`<file>.bad-<pid>`) and not used, so the fit is measured again.
pub fn read_checked(
    path: &Path,
    root: &Path,
    preset: &Preset,
    fit_file: bool,
    warn: &mut dyn FnMut(String),
) -> Option<ScalingReport> {
    let bytes = std::fs::read(path).ok()?;
    let why = match serde_json::from_slice::<ScalingReport>(&bytes) {
        Err(e) => format!("unreadable ({e})"),
        Ok(r) => match report_problem(&r, root, preset, fit_file) {
            None => return Some(r),
            Some(why) => why,
        },
    };
    let aside = path.with_extension(format!("json.bad-{}", std::process::id()));
    let moved = match std::fs::rename(path, &aside) {
        Ok(()) => format!("moved aside to {}", aside.display()),
        Err(e) => format!("not moved aside ({e})"),
    };
    warn(format!(
        "beta-hat fit {} is not usable: {why}; {moved}, measuring again",
        path.display()
    ));
    None
}

/// Whether a whole fit is of this very corpus (`fingerprint`) and design (policy, training
/// steps); another one is stale: not used, and replaced when this one is measured.
pub fn same_design(r: &ScalingReport, preset: &Preset, fingerprint: &str) -> bool {
    r.corpus_fingerprint == fingerprint
        && r.policy == preset.policy_json()
        && r.steps == preset.train.steps
}

fn write_json(path: &Path, report: &ScalingReport) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| BenchError::io(dir, e))?;
    }
    let mut report = report.clone();
    report.checksum = Some(report_checksum(&report));
    let bytes = serde_json::to_vec_pretty(&report)
        .map_err(|e| BenchError::invalid("scaling report", e.to_string()))?;
    crate::paths::write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn allocation_is_proportional_bounded_and_nested() {
        // Exactly proportional sizes give exactly proportional shares.
        assert_eq!(allocate(&[30, 10], 8).unwrap(), vec![6, 2]);
        assert_eq!(allocate(&[10, 10, 20], 20).unwrap(), vec![5, 5, 10]);
        assert_eq!(allocate(&[2, 2, 2], 6).unwrap(), vec![2, 2, 2]);
        assert_eq!(allocate(&[2, 2, 2], 3).unwrap(), vec![1, 1, 1]);
        // A dataset at its size gives the rest to the others.
        assert_eq!(allocate(&[1, 9], 6).unwrap(), vec![1, 5]);
        let eps = [7, 3, 12, 1, 5];
        let total: u64 = eps.iter().sum();
        let mut prev = vec![1; eps.len()];
        for n in eps.len() as u64..=total {
            let c = allocate(&eps, n).unwrap();
            assert_eq!(c.iter().sum::<u64>(), n);
            for k in 0..eps.len() {
                assert!(c[k] >= 1 && c[k] <= eps[k], "{c:?}");
                assert!(c[k] >= prev[k], "not nested at n = {n}: {prev:?} -> {c:?}");
            }
            prev = c;
        }
        assert_eq!(prev, eps.to_vec());
    }

    #[test]
    fn allocation_rejects_sizes_outside_the_corpus() {
        let e = allocate(&[2, 2, 2], 2).unwrap_err().to_string();
        assert!(
            e.contains("--sizes") && e.contains("number of datasets (3)"),
            "{e}"
        );
        let e = allocate(&[2, 2, 2], 7).unwrap_err().to_string();
        assert!(e.contains("exceeds the corpus' 6 episodes"), "{e}");
        assert!(allocate(&[2, 0], 2).is_err());
    }

    #[test]
    fn default_ladder_is_geometric_and_distinct() {
        // 3 * 2^(i/4), i = 0..4: 3, 3.57, 4.24, 5.04, 6 -> rounded, repeats dropped.
        assert_eq!(default_sizes(3, 6, 5), vec![3, 4, 5, 6]);
        // 25 * 24^(i/4): 25, 55.3, 122.5, 271.1, 600.
        assert_eq!(default_sizes(25, 600, 5), vec![25, 55, 122, 271, 600]);
        assert_eq!(default_sizes(3, 3, 5), vec![3]);
    }

    #[test]
    fn sizes_need_three_distinct_positive_values() {
        assert_eq!(check_sizes(&[8, 2, 4, 4]).unwrap(), vec![2, 4, 8]);
        assert!(check_sizes(&[4, 4, 8])
            .unwrap_err()
            .to_string()
            .contains("2 distinct"));
        assert!(check_sizes(&[0, 4, 8])
            .unwrap_err()
            .to_string()
            .contains("N = 0"));
    }

    #[test]
    fn a_flat_curve_is_reported_as_unusable() {
        let pts = [(3.0, 1.0), (4.0, 1.0), (5.0, 1.0), (6.0, 1.0)];
        let fit = fit_with_bootstrap(&pts, 50, 0).unwrap();
        let w = diagnose(&fit, 4);
        assert!(w.iter().any(|s| s.contains("A = 0")), "{w:?}");
        assert!(w.iter().any(|s| s.contains("only 4 sizes")), "{w:?}");
        // A clean power law with a floor is not flagged at the bounds.
        let pts: Vec<(f64, f64)> = [10.0, 20.0, 40.0, 80.0, 160.0, 320.0]
            .iter()
            .map(|&n: &f64| (n, 2.0 * n.powf(-0.4) + 0.1))
            .collect();
        let fit = fit_with_bootstrap(&pts, 50, 0).unwrap();
        assert!((fit.fit.beta - 0.4).abs() < 1e-3, "{:?}", fit.fit);
        assert!(diagnose(&fit, 6).iter().all(|s| !s.contains("bound")));
    }

    #[test]
    fn a_manifest_path_stays_inside_the_cache() {
        let mut p = crate::presets::load("smoke").unwrap();
        let root = Path::new("/r");
        let cache = crate::paths::cache_dir(root);
        assert_eq!(
            scaling_path(root, &p),
            cache.join("scaling").join("smoke.json")
        );
        p.corpus = "/elsewhere/corpus-big.toml".into();
        assert_eq!(
            scaling_path(root, &p),
            cache.join("scaling").join("big.json")
        );
        assert_eq!(run_dir(root, &p), cache.join("scaling").join("big"));
    }

    /// The report of sizes 10, 30, 100, 300 on L = 2·N^(−beta) + 0.1 exactly.
    fn report(beta: f64, fingerprint: &str, preset: &Preset) -> ScalingReport {
        let spec = ScalingSpec {
            sizes: None,
            points: 4,
            steps: preset.train.steps,
            seed: 0,
            seeds: 1,
            bootstrap: 10,
        };
        let sizes = [10u64, 30, 100, 300]
            .iter()
            .map(|&n| SizeResult {
                n,
                seed: 0,
                episodes_per_dataset: vec![n],
                heldout_loss: 2.0 * (n as f64).powf(-beta) + 0.1,
                final_train_loss: 0.1,
                steps_per_s: 1.0,
            })
            .collect();
        assemble(
            preset,
            &spec,
            vec!["d".into()],
            vec![],
            sizes,
            fingerprint.into(),
        )
        .unwrap()
    }

    #[test]
    fn a_cached_report_counts_only_for_the_same_corpus_and_design() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path();
        let preset = crate::presets::load("smoke").unwrap();
        let mut warn = |w: String| panic!("{w}");
        assert!(
            cached_report(root, &preset, "fp", &mut warn).is_none(),
            "nothing measured yet"
        );
        let path = run_dir(root, &preset).join("report.json");
        write_json(&path, &report(1.977, "fp", &preset)).unwrap();
        let r = cached_report(root, &preset, "fp", &mut warn).expect("same corpus and design");
        assert!((r.scaling.beta - 1.977).abs() < 1e-3, "{}", r.scaling.beta);
        assert!(!r.usable);
        assert!(
            cached_report(root, &preset, "other", &mut warn).is_none(),
            "another corpus"
        );
        let mut longer = preset.clone();
        longer.train.steps += 1;
        assert!(
            cached_report(root, &longer, "fp", &mut warn).is_none(),
            "other training steps"
        );
        let mut wider = preset.clone();
        wider
            .train
            .policy
            .insert("lr".into(), toml::Value::Float(0.5));
        assert!(
            cached_report(root, &wider, "fp", &mut warn).is_none(),
            "another policy design"
        );
    }

    #[test]
    fn the_report_reads_back_as_the_scaling_format() {
        let r = report(0.3, "f", &crate::presets::load("smoke").unwrap());
        let back: results::Scaling =
            serde_json::from_slice(&serde_json::to_vec(&r).unwrap()).unwrap();
        assert_eq!(back, r.scaling);
    }
}
