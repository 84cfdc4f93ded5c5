//! `bench run` as one library call: the stages in order, each resumable.
use super::early_stop::{self, EarlyStopState};
use super::fingerprint;
use super::reuse;
use super::{
    beta_for, embodiments_of, eval_units, measured_scaling, now_rfc3339, prepare_corpus,
    quality_table, record_training, run_trials, strategy_config, train_all, train_jobs, write_meta,
    Context, EvalPlan, EvalUnit, MetaCheck, RunRequest,
};
use crate::errors::BenchError;
use crate::progress::{self, Event, Stage};
use crate::results::{self, RunMeta, TrialLog, TrialRecord};
use anyhow::Context as _;
use std::time::Instant;

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// Every trial in the run folder's log, this run's and earlier ones'.
    pub trials: Vec<TrialRecord>,
    /// Trials run now, of `planned`.
    pub ran: usize,
    pub planned: usize,
    /// Trials that were already logged when the run started.
    pub logged_before: usize,
    /// The sequential test's state, with `--stop-early`.
    pub early_stop: Option<EarlyStopState>,
    /// (method, seed) pairs taken from the baseline cache instead of trained and evaluated.
    pub reused: Vec<results::Reused>,
    /// The β̂ source when it was a fallback, not a measurement of this corpus.
    pub beta_fallback: Option<String>,
}

impl RunOutcome {
    /// Methods every seed of which was reused (their Table 1 row says so).
    pub fn reused_methods(&self) -> std::collections::BTreeSet<String> {
        results::reused_methods(&self.reused)
    }
}

/// Runs every stage of `req` on `plan`: corpus, quality, training, evaluation, summary.
pub fn run(cx: &Context, req: &RunRequest, plan: &EvalPlan) -> anyhow::Result<RunOutcome> {
    let preset = &req.preset;
    let info = |line: String| cx.reporter.report(Event::Info(line));
    std::fs::create_dir_all(&req.out).map_err(|e| BenchError::io(&req.out, e))?;
    // One process per run folder; held until this function returns.
    let _lock = crate::paths::DirLock::acquire(&req.out)?;
    let meta = RunMeta {
        preset: preset.name.clone(),
        methods: req.methods.clone(),
        seeds: (0..req.seeds).collect(),
        trials: req.trials,
        tasks: plan.tasks.clone(),
        embodiments: embodiments_of(plan),
        suite: plan.suite.clone(),
        started: now_rfc3339(),
        command: req.command.clone(),
        git_rev: crate::paths::git_rev(cx.root),
        controller: preset.controller,
        n_datasets: None,
        eval_seed: Some(req.eval_seed),
        baselines: req.baselines.clone(),
        beta: None,
        beta_source: None,
        corpus_fingerprint: None,
        fingerprint: None,
    };
    // A folder of another preset content is refused here, before anything is built or run.
    let mut fields = fingerprint::of_run(cx.root, req, plan);
    fields.extend(fingerprint::code_field(cx.root)?);
    if write_meta(&req.out, &meta, &fields)? == MetaCheck::Legacy {
        cx.reporter
            .report(Event::Warning(super::legacy_warning(&req.out)));
    }

    let t = Instant::now();
    let prepared = prepare_corpus(cx, preset).context("corpus")?;
    info(format!(
        "corpus: {} datasets + {} held-out ready ({:.0} s)",
        prepared.datasets.len(),
        prepared.heldout.len(),
        t.elapsed().as_secs_f64()
    ));
    // Other data than the folder's trials came from (a rebuilt or re-imported dataset) is
    // refused before quality.json or a policy is overwritten.
    let paths: Vec<String> = prepared.datasets.iter().map(|d| d.path.clone()).collect();
    let fp = reuse::corpus_fingerprint(&paths, &prepared.heldout)?;
    fingerprint::check_and_record(&req.out, &fingerprint::corpus_field(&fp))?;
    let t = Instant::now();
    let table = quality_table(cx, preset, &prepared).context("quality")?;
    results::write_json(&req.out.join(results::QUALITY_FILE), &table.rows())?;
    info(format!(
        "quality: {} datasets x {} seeds, Kendall tau {} ({:.0} s)",
        table.datasets.len(),
        preset.quality.seeds,
        table
            .kendall_tau
            .map(|t| format!("{t:.3}"))
            .unwrap_or_else(|| "n/a".into()),
        t.elapsed().as_secs_f64()
    ));

    let vocab: Vec<String> = plan.task_text.values().cloned().collect();
    let (beta, beta_src) = resolve_beta(cx, preset, &fp, &vocab)?;
    info(format!("beta-hat = {beta:.3} ({beta_src})"));
    fingerprint::check_and_record(&req.out, &fingerprint::beta_field(beta))?;
    // The fit behind a measured β̂ travels with the run, for the report's Fig. 2.
    if preset.strategy.beta.is_none() {
        if let Some(fit) = measured_scaling(cx.root, preset, Some(&fp)) {
            results::write_json(&req.out.join(results::SCALING_FILE), &fit)?;
        }
    }
    // run.json says which β̂ the strategies used and whether it was a fallback.
    let run_json = req.out.join(results::RUN_FILE);
    let mut on_disk: RunMeta = results::read_json(&run_json)?;
    on_disk.beta = Some(beta);
    on_disk.beta_source = Some(beta_src.clone());
    on_disk.corpus_fingerprint = Some(fp.clone());
    results::write_json(&run_json, &on_disk)?;
    drop(meta);
    let beta_fallback = beta_src
        .starts_with(super::FALLBACK)
        .then(|| format!("β̂ = {beta:.3}, {beta_src}"));
    let strategy = strategy_config(preset, beta);
    let jobs = train_jobs(
        preset,
        &req.methods,
        0..req.seeds,
        &strategy,
        &table.datasets,
        &prepared.heldout,
        &vocab,
        |m, s| {
            req.out
                .join(results::POLICIES_DIR)
                .join(format!("{m}-seed{s}"))
        },
    );
    let (jobs, _oracle_readers) = on_oracle_corpus(cx, preset, jobs)?;
    // Baselines already trained and evaluated on the same inputs come from the cache.
    let max_steps = (preset.max_steps > 0).then_some(preset.max_steps);
    let expected = plan.pairs.len() * req.trials as usize;
    let keyer = if req.baselines.is_empty() {
        None
    } else {
        let paths: Vec<String> = table.datasets.iter().map(|d| d.path.clone()).collect();
        Some(
            reuse::Keyer::new(
                cx.root,
                preset,
                &paths,
                &prepared.heldout,
                plan,
                req.trials,
                max_steps,
                req.eval_seed,
            )
            .context("baseline cache key")?,
        )
    };
    let mut hits: Vec<reuse::Entry> = Vec::new();
    let mut fresh: Vec<(String, u64, reuse::KeyParts)> = Vec::new();
    let mut to_train = Vec::new();
    for j in jobs {
        if let Some(k) = keyer.as_ref().filter(|_| req.baselines.contains(&j.method)) {
            let parts = k.parts(&j);
            let mut warn = |w: String| cx.reporter.report(Event::Warning(w));
            if let Some(e) = reuse::load_checked(cx.root, &parts, &j.method, j.seed, &mut warn)? {
                hits.push(e);
                continue;
            }
            fresh.push((j.method.clone(), j.seed, parts));
        }
        to_train.push(j);
    }
    let mut reused: Vec<results::Reused> = Vec::new();
    for e in &hits {
        let (m, s) = (&e.train.method, e.train.seed);
        results::write_weights(&results::weights_path(&req.out, m, s), &e.weights)?;
        let dir = req
            .out
            .join(results::POLICIES_DIR)
            .join(format!("{m}-seed{s}"));
        results::write_json(&dir.join("train.json"), &e.train)?;
        reused.push(results::Reused {
            method: m.clone(),
            seed: s,
            key: e.key.clone(),
        });
    }
    if !reused.is_empty() {
        info(format!(
            "reused from {}: {}",
            reuse::cache_root(cx.root).display(),
            reused
                .iter()
                .map(|r| format!("{} seed {}", r.method, r.seed))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let t = Instant::now();
    let outs = train_all(cx, &to_train).context("training")?;
    info(format!(
        "training: {} policies ({:.0} s)",
        outs.len(),
        t.elapsed().as_secs_f64()
    ));
    for o in &outs {
        let dst = results::weights_path(&req.out, &o.method, o.seed);
        let rows = results::read_weights(std::path::Path::new(&o.weights_csv))?;
        results::write_weights(&dst, &rows)?;
        if req.record > 0 {
            let rrd = req
                .out
                .join("recordings")
                .join(format!("train-{}-seed{}.rrd", o.method, o.seed));
            record_training(&rows, &o.method, o.seed, &preset.name, &rrd)?;
        }
    }

    let mut log = TrialLog::open(&req.out)?;
    let logged_before = log.done().len();
    for e in &hits {
        for t in &e.trials {
            if !log.done().contains(&t.key()) {
                log.append(t.clone())?;
            }
        }
    }
    if !reused.is_empty() {
        write_reused(&req.out, &reused)?;
    }
    let mut units = Vec::new();
    for o in &outs {
        units.extend(eval_units(
            plan,
            &o.method,
            o.seed,
            req.eval_seed,
            &o.policy_path,
            req.trials,
            max_steps,
            log.done(),
            req.record,
            &req.out.join("recordings"),
        ));
    }
    if req.record > 0 && !units.is_empty() {
        super::write_episode_blueprint(&req.out.join("recordings"))?;
    }
    let t = Instant::now();
    let planned = units.len();
    progress::started(cx.reporter, Stage::Trials, planned);
    let (ran, early) = match req.stop_early {
        None => (
            run_trials(cx, &units, &mut log).context("evaluation")?,
            None,
        ),
        Some(stop) => {
            let (ran, state) = stop_early_rounds(cx, req, plan, stop, units, &mut log)?;
            (ran, Some(state))
        }
    };
    progress::finished(cx.reporter, Stage::Trials, "");
    if let Some(state) = &early {
        info(state.line());
    }
    info(format!(
        "evaluation: {ran} new trials of {planned} planned ({:.0} s), {logged_before} already logged",
        t.elapsed().as_secs_f64(),
    ));
    // Baselines trained and fully evaluated here go into the cache for the next run.
    for (m, s, parts) in &fresh {
        let mine: Vec<TrialRecord> = results::dedup_trials(log.records())
            .into_iter()
            .filter(|t| &t.method == m && t.seed == *s)
            .collect();
        let Some(o) = outs.iter().find(|o| &o.method == m && o.seed == *s) else {
            continue;
        };
        if mine.len() == expected {
            let rows = results::read_weights(&results::weights_path(&req.out, m, *s))?;
            reuse::store(cx.root, parts, &mine, &rows, o).context("baseline cache")?;
        }
    }
    let all = log.into_records();
    let errored: Vec<&TrialRecord> = all.iter().filter(|t| t.error.is_some()).collect();
    if let Some(first) = errored.first() {
        cx.reporter.report(Event::Warning(format!(
            "{} of {} trials ended with an error (counted as failures); first: {}",
            errored.len(),
            all.len(),
            first.error.as_deref().unwrap_or("")
        )));
    }
    results::write_summary_of(&req.out, &all)?;
    fault_summary(&all)?;
    Ok(RunOutcome {
        trials: all,
        ran,
        planned,
        logged_before,
        early_stop: early,
        reused,
        beta_fallback,
    })
}

/// β̂ for the strategies: the preset's; else a fit cached for this corpus's fingerprint; else,
/// when the preset says `measure_beta`, the pipeline's own scaling stage measures it (and caches
/// it by fingerprint); else, or when the fit is unusable, the paper's value, said to be a
/// fallback ([`super::FALLBACK`]).
fn resolve_beta(
    cx: &Context,
    preset: &crate::presets::Preset,
    fp: &str,
    vocab: &[String],
) -> anyhow::Result<(f64, String)> {
    if let Some(known) = known_beta(cx.root, preset, fp) {
        return Ok(known);
    }
    // One process measures it; another one waiting here then finds its fit (or its verdict).
    let _lock = super::scaling::lock(cx.root, preset, |holder| {
        cx.reporter.report(Event::Info(format!(
            "scaling: waiting for another bench process measuring beta-hat on this corpus ({holder})"
        )))
    })?;
    if let Some(known) = known_beta(cx.root, preset, fp) {
        return Ok(known);
    }
    let found = beta_for(cx.root, preset, Some(fp));
    cx.reporter.report(Event::Info(format!(
        "scaling: no fit cached for this corpus (fingerprint {}), measuring beta-hat",
        &fp[..12]
    )));
    let t = Instant::now();
    let spec = super::scaling::ScalingSpec {
        sizes: None,
        points: preset.scaling_sizes,
        steps: preset.train.steps,
        seed: 0,
        seeds: preset.scaling_seeds.max(1),
        bootstrap: 1000,
    };
    let r = super::scaling::run_scaling_locked(cx, preset, &spec, vocab).context("scaling")?;
    cx.reporter.report(Event::Info(format!(
        "scaling: beta-hat = {:.3} (95% CI {:.3}-{:.3}) from {} sizes ({:.0} s){}",
        r.scaling.beta,
        r.beta_ci[0],
        r.beta_ci[1],
        r.sizes.len(),
        t.elapsed().as_secs_f64(),
        if r.usable { "" } else { ", unusable" }
    )));
    if r.usable {
        return Ok(beta_for(cx.root, preset, Some(fp)));
    }
    Ok((found.0, unusable_fallback(&r)))
}

/// β̂ as far as it is known without measuring the corpus of fingerprint `fp`: the preset's; a
/// usable fit cached for this corpus; the paper's value when the preset does not measure it or
/// this corpus and design were measured before and gave an unusable fit (the source says
/// which). `None`: nothing known, the corpus is to be measured (`bench run` does it,
/// `bench train` says the fallback).
pub fn known_beta(
    root: &std::path::Path,
    preset: &crate::presets::Preset,
    fp: &str,
) -> Option<(f64, String)> {
    let found = beta_for(root, preset, Some(fp));
    if preset.strategy.beta.is_some() || !found.1.starts_with(super::FALLBACK) {
        return Some(found);
    }
    if !preset.measure_beta {
        let why = format!(
            "{} (the preset does not measure it: measure_beta = false)",
            super::FALLBACK
        );
        return Some((found.0, why));
    }
    // Measured before on this very corpus and design, and unusable (a usable fit would have
    // been found above): its verdict stands; measuring again would give the same numbers.
    super::scaling::cached_report(root, preset, fp).map(|r| (found.0, unusable_fallback(&r)))
}

/// The β̂ source of a run whose corpus was measured and gave an unusable fit.
fn unusable_fallback(r: &super::scaling::ScalingReport) -> String {
    let mut why = r.warnings.clone();
    if crate::theory::closed_form::check_beta(r.scaling.beta).is_err()
        && !why.iter().any(|w| w.contains("Assumption 1"))
    {
        why.push("outside (0, 1), the range of Assumption 1".into());
    }
    format!(
        "{} (the measured fit was unusable: beta-hat = {:.3}; {})",
        super::FALLBACK,
        r.scaling.beta,
        why.join("; ")
    )
}

/// `reused.json`: the entries of earlier runs of this folder and these, each once.
fn write_reused(out: &std::path::Path, now: &[results::Reused]) -> anyhow::Result<()> {
    let path = out.join(results::REUSED_FILE);
    let mut all: Vec<results::Reused> = if path.is_file() {
        results::read_json(&path)?
    } else {
        Vec::new()
    };
    for r in now {
        if !all.contains(r) {
            all.push(r.clone());
        }
    }
    results::write_json(&path, &all)?;
    Ok(())
}

/// Jobs of strategies that train on the oracle corpus (the `oracle` row) get its datasets, all
/// in one tier (it is one clean profile); the corpus is built first if missing. Other jobs are
/// returned as they are, and nothing is built when no job needs it. The oracle datasets' read
/// locks come back with the jobs, to be held while they train.
#[allow(clippy::type_complexity)]
fn on_oracle_corpus(
    cx: &Context,
    preset: &crate::presets::Preset,
    mut jobs: Vec<crate::training::TrainJob>,
) -> anyhow::Result<(
    Vec<crate::training::TrainJob>,
    Option<std::sync::Arc<Vec<crate::paths::FileLock>>>,
)> {
    use crate::mixture::{registry, Corpus};
    let Some(first) = jobs
        .iter()
        .find(|j| registry::corpus_of(&j.method) == Corpus::Oracle)
    else {
        return Ok((jobs, None));
    };
    let Some(manifest) = preset.oracle.clone() else {
        return Err(BenchError::invalid(
            first.method.clone(),
            format!(
                "preset '{}' names no oracle corpus (`oracle = ...`)",
                preset.name
            ),
        )
        .into());
    };
    let oracle_preset = crate::presets::Preset {
        corpus: manifest,
        ..preset.clone()
    };
    let t = Instant::now();
    let prepared = prepare_corpus(cx, &oracle_preset).context("oracle corpus")?;
    cx.reporter.report(Event::Info(format!(
        "oracle corpus: {} datasets ready ({:.0} s)",
        prepared.datasets.len(),
        t.elapsed().as_secs_f64()
    )));
    let datasets = super::scaling::unscored_datasets(&prepared);
    for j in jobs
        .iter_mut()
        .filter(|j| registry::corpus_of(&j.method) == Corpus::Oracle)
    {
        j.datasets = datasets.clone();
    }
    Ok((jobs, Some(prepared.readers)))
}

/// `--stop-early`: rounds of paired trial indices until the sequential test decides (or the
/// design is exhausted); writes `early_stop.json`.
fn stop_early_rounds(
    cx: &Context,
    req: &RunRequest,
    plan: &EvalPlan,
    stop: super::StopEarly,
    units: Vec<EvalUnit>,
    log: &mut TrialLog,
) -> anyhow::Result<(usize, EarlyStopState)> {
    let (a, b) = (&req.methods[0], &req.methods[1]);
    let max_pairs = req.trials * req.seeds * plan.pairs.len() as u64;
    let mut rest = units;
    let mut ran = 0;
    let state = loop {
        let state = early_stop::replay(log.records(), a, b, stop.alpha, max_pairs)?;
        if state.stopped() || rest.is_empty() {
            break state;
        }
        let next = rest.iter().map(|u| u.key.trial).min().unwrap_or(0);
        let end = (next / stop.round + 1) * stop.round;
        let (now, later): (Vec<_>, Vec<_>) = rest.into_iter().partition(|u| u.key.trial < end);
        rest = later;
        ran += run_trials(cx, &now, log).context("evaluation")?;
        cx.reporter.report(Event::Progress {
            stage: Stage::Trials,
            note: format!("round up to trial {end}: {ran} trials run"),
        });
    };
    results::write_json(&req.out.join(early_stop::FILE), &state)?;
    Ok((ran, state))
}

/// Fails (after the summary is written) when trials hit infrastructure errors and still have no
/// outcome: one line with their count and the first reason; a rerun redoes them.
pub fn fault_summary(all: &[TrialRecord]) -> anyhow::Result<()> {
    let faults = results::open_faults(all);
    if let Some(first) = faults.first() {
        anyhow::bail!(format!(
                "{} trials hit infrastructure errors and were not counted (rerun the same command to redo them); first, {} seed {} {} {} trial {}: {}",
                faults.len(),
                first.method,
                first.seed,
                first.task,
                first.embodiment,
                first.trial,
                first.fault.as_deref().unwrap_or("")
        ));
    }
    Ok(())
}
