//! `bench run` as one library call: the stages in order, each resumable.
use super::beta::{self, Beta};
use super::early_stop::{self, EarlyStopState};
use super::fingerprint;
use super::policy_cache;
use super::{
    embodiments_of, eval_units, measured_scaling, now_rfc3339, prepare_corpus, quality_table,
    record_training, run_trials, strategy_config, train_all, train_jobs, write_meta, Context,
    EvalGrid, EvalUnit, MetaCheck, Prepared, RunRequest,
};
use crate::errors::BenchError;
use crate::progress::{self, Event, Stage};
use crate::quality::QualityTable;
use crate::results::{self, RunMeta, TrialLog, TrialRecord};
use crate::training::{TrainJob, TrainOutput};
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

/// Runs every stage of `req` on `plan`: corpus, quality, β̂, training, evaluation, summary.
pub fn run(cx: &Context, req: &RunRequest, plan: &EvalGrid) -> anyhow::Result<RunOutcome> {
    // One process per run folder; held until this function returns.
    let _lock = open_folder(cx, req, plan)?;
    let corpus = corpus_stage(cx, req)?;
    let table = quality_stage(cx, req, &corpus.prepared)?;
    let vocab: Vec<String> = plan.task_text.values().cloned().collect();
    let beta = beta_stage(cx, req, &corpus.fingerprint, &vocab)?;
    let jobs = policy_jobs(cx, req, &corpus, &table, &beta, &vocab)?;
    let cached = from_cache(cx, req, plan, &corpus, &table, jobs.jobs)?;
    let reused = copy_reused(cx, req, &cached.hits)?;
    let outs = training_stage(cx, req, &cached.to_train)?;
    let eval = evaluation_stage(cx, req, plan, &cached.hits, &reused, &outs)?;
    store_baselines(cx, req, plan, &cached.fresh, &outs, &eval.log)?;
    let trials = summary_stage(cx, req, eval.log)?;
    drop(jobs.clean_readers);
    Ok(RunOutcome {
        trials,
        ran: eval.ran,
        planned: eval.planned,
        logged_before: eval.logged_before,
        early_stop: eval.early_stop,
        reused,
        beta_fallback: beta
            .is_fallback()
            .then(|| format!("β̂ = {:.3}, {}", beta.value, beta.source)),
    })
}

fn info(cx: &Context, line: String) {
    cx.reporter.report(Event::Info(line));
}

/// The request's control-step limit (`None`: each task's own).
fn max_steps(req: &RunRequest) -> Option<u64> {
    (req.preset.max_steps > 0).then_some(req.preset.max_steps)
}

/// The run folder, created and locked for this process, its run.json written or checked: a
/// folder of another preset content is refused here, before anything is built or run.
fn open_folder(
    cx: &Context,
    req: &RunRequest,
    plan: &EvalGrid,
) -> anyhow::Result<crate::paths::DirLock> {
    let preset = &req.preset;
    std::fs::create_dir_all(&req.out).map_err(|e| BenchError::io(&req.out, e))?;
    let lock = crate::paths::DirLock::acquire(&req.out)?;
    let meta = RunMeta {
        preset: preset.name.clone(),
        methods: req.methods.clone(),
        seeds: (req.seed_base..req.seed_base + req.seeds).collect(),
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
    let mut fields = fingerprint::of_run(cx.root, req, plan);
    fields.extend(fingerprint::code_field(cx.root)?);
    if write_meta(&req.out, &meta, &fields)? == MetaCheck::Legacy {
        cx.reporter
            .report(Event::Warning(super::legacy_warning(&req.out)));
    }
    Ok(lock)
}

/// The corpus stage's result: the datasets, and their fingerprint.
struct Corpus {
    prepared: Prepared,
    fingerprint: String,
}

/// The corpus, built where missing; other data than the folder's trials came from (a rebuilt or
/// re-imported dataset) is refused before quality.json or a policy is overwritten.
fn corpus_stage(cx: &Context, req: &RunRequest) -> anyhow::Result<Corpus> {
    let t = Instant::now();
    let prepared = prepare_corpus(cx, &req.preset).context("corpus")?;
    info(
        cx,
        format!(
            "corpus: {} datasets + {} held-out ready ({:.0} s)",
            prepared.datasets.len(),
            prepared.heldout.len(),
            t.elapsed().as_secs_f64()
        ),
    );
    let paths: Vec<String> = prepared.datasets.iter().map(|d| d.path.clone()).collect();
    let fp = crate::corpus::corpus_fingerprint(&paths, &prepared.heldout)?;
    fingerprint::check_and_record(&req.out, &fingerprint::corpus_field(&fp))?;
    Ok(Corpus {
        prepared,
        fingerprint: fp,
    })
}

/// Quality scores and tiers, written to quality.json.
fn quality_stage(
    cx: &Context,
    req: &RunRequest,
    prepared: &Prepared,
) -> anyhow::Result<QualityTable> {
    let t = Instant::now();
    // Downstream values `bench quality --validate` cached for these datasets (none is computed
    // here), for the report's validity table; under the `downstream` variant they are q, so
    // they are looked up (and a missing one refused) before any proxy trains.
    let downstream = super::validate::is_downstream(&req.preset);
    let full;
    let grid = match &req.validation_grid {
        Some(g) => Some(g),
        None if downstream => {
            full = super::validate::full_grid(&req.preset)?;
            Some(&full)
        }
        None => None,
    };
    let validation = match grid {
        Some(g) => {
            let v =
                super::validate::cached(cx, &req.preset, &prepared.datasets, &prepared.heldout, g)
                    .context("validate")?;
            if downstream {
                super::validate::require_downstream(&req.preset, &prepared.datasets, &v)?;
            }
            Some(v)
        }
        None => None,
    };
    let mut table = quality_table(cx, &req.preset, prepared).context("quality")?;
    if let Some(v) = &validation {
        super::validate::apply_variant(&req.preset, &mut table, v)?;
    }
    results::write_json(&req.out.join(results::QUALITY_FILE), &table.rows())?;
    info(
        cx,
        format!(
            "quality: {} datasets x {} seeds, Kendall tau {} ({:.0} s)",
            table.datasets.len(),
            req.preset.quality.seeds,
            table
                .kendall_tau
                .map(|t| format!("{t:.3}"))
                .unwrap_or_else(|| "n/a".into()),
            t.elapsed().as_secs_f64()
        ),
    );
    Ok(table)
}

/// β̂ ([`beta::resolve`]), recorded in the fingerprint and in run.json (which β̂ the strategies
/// used and where it came from); the fit behind a measured one travels with the run, for the
/// report's Fig. 2.
fn beta_stage(cx: &Context, req: &RunRequest, fp: &str, vocab: &[String]) -> anyhow::Result<Beta> {
    let preset = &req.preset;
    let beta = beta::resolve(cx, preset, fp, vocab)?;
    info(
        cx,
        format!("beta-hat = {:.3} ({})", beta.value, beta.source),
    );
    fingerprint::check_and_record(&req.out, &fingerprint::beta_field(beta.value))?;
    if preset.strategy.beta.is_none() {
        let mut warn = |w: String| cx.reporter.report(Event::Warning(w));
        if let Some(fit) = measured_scaling(cx.root, preset, Some(fp), &mut warn) {
            results::write_json(&req.out.join(results::SCALING_FILE), &fit)?;
        }
    }
    let run_json = req.out.join(results::RUN_FILE);
    let mut on_disk: RunMeta = results::read_json(&run_json)?;
    on_disk.beta = Some(beta.value);
    on_disk.beta_source = Some(beta.source.to_string());
    on_disk.corpus_fingerprint = Some(fp.to_string());
    results::write_json(&run_json, &on_disk)?;
    Ok(beta)
}

/// One training job per (method, seed), with the clean corpus's read locks (held until the
/// run ends) where a method trains on the clean corpus.
struct PolicyJobs {
    jobs: Vec<TrainJob>,
    clean_readers: Option<std::sync::Arc<Vec<crate::paths::FileLock>>>,
}

fn policy_jobs(
    cx: &Context,
    req: &RunRequest,
    corpus: &Corpus,
    table: &QualityTable,
    beta: &Beta,
    vocab: &[String],
) -> anyhow::Result<PolicyJobs> {
    let strategy = strategy_config(&req.preset, beta.value);
    let jobs = train_jobs(
        &req.preset,
        &req.methods,
        req.seed_base..req.seed_base + req.seeds,
        &strategy,
        &table.datasets,
        &corpus.prepared.heldout,
        vocab,
        |m, s| {
            req.out
                .join(results::POLICIES_DIR)
                .join(format!("{m}-seed{s}"))
        },
    );
    let (jobs, clean_readers) = on_clean_corpus(cx, &req.preset, jobs)?;
    Ok(PolicyJobs {
        jobs,
        clean_readers,
    })
}

/// The jobs split by the trained-baseline cache: entries found (trained and evaluated on the
/// same inputs), baselines to train and store, every job to train.
struct Cached {
    hits: Vec<policy_cache::Entry>,
    fresh: Vec<(String, u64, policy_cache::KeyParts)>,
    to_train: Vec<TrainJob>,
}

fn from_cache(
    cx: &Context,
    req: &RunRequest,
    plan: &EvalGrid,
    corpus: &Corpus,
    table: &QualityTable,
    jobs: Vec<TrainJob>,
) -> anyhow::Result<Cached> {
    let keyer = if req.baselines.is_empty() {
        None
    } else {
        let paths: Vec<String> = table.datasets.iter().map(|d| d.path.clone()).collect();
        Some(
            policy_cache::Keyer::new(
                cx.root,
                &req.preset,
                &paths,
                &corpus.prepared.heldout,
                plan,
                req.trials,
                max_steps(req),
                req.eval_seed,
            )
            .context("baseline cache key")?,
        )
    };
    let mut cached = Cached {
        hits: Vec::new(),
        fresh: Vec::new(),
        to_train: Vec::new(),
    };
    for j in jobs {
        if let Some(k) = keyer.as_ref().filter(|_| req.baselines.contains(&j.method)) {
            let parts = k.parts(&j);
            let mut warn = |w: String| cx.reporter.report(Event::Warning(w));
            if let Some(e) =
                policy_cache::load_checked(cx.root, &parts, &j.method, j.seed, &mut warn)?
            {
                cached.hits.push(e);
                continue;
            }
            cached.fresh.push((j.method.clone(), j.seed, parts));
        }
        cached.to_train.push(j);
    }
    Ok(cached)
}

/// The cached baselines' weights and train.json copied into the run folder.
fn copy_reused(
    cx: &Context,
    req: &RunRequest,
    hits: &[policy_cache::Entry],
) -> anyhow::Result<Vec<results::Reused>> {
    let mut reused: Vec<results::Reused> = Vec::new();
    for e in hits {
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
        info(
            cx,
            format!(
                "reused from {}: {}",
                policy_cache::cache_root(cx.root).display(),
                reused
                    .iter()
                    .map(|r| format!("{} seed {}", r.method, r.seed))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        );
    }
    Ok(reused)
}

/// Every policy trained (checkpointed, resumable); its weight log copied into the run folder
/// and, with recordings, recorded.
fn training_stage(
    cx: &Context,
    req: &RunRequest,
    to_train: &[TrainJob],
) -> anyhow::Result<Vec<TrainOutput>> {
    let t = Instant::now();
    let outs = train_all(cx, to_train).context("training")?;
    info(
        cx,
        format!(
            "training: {} policies ({:.0} s)",
            outs.len(),
            t.elapsed().as_secs_f64()
        ),
    );
    for o in &outs {
        let dst = results::weights_path(&req.out, &o.method, o.seed);
        let rows = results::read_weights(std::path::Path::new(&o.weights_csv))?;
        results::write_weights(&dst, &rows)?;
        if req.record > 0 {
            let rrd = req
                .out
                .join("recordings")
                .join(format!("train-{}-seed{}.rrd", o.method, o.seed));
            record_training(&rows, &o.method, o.seed, &req.preset.name, &rrd)?;
        }
    }
    Ok(outs)
}

/// The evaluation stage's result: the trial log and what ran.
struct Evaluated {
    log: TrialLog,
    ran: usize,
    planned: usize,
    logged_before: usize,
    early_stop: Option<EarlyStopState>,
}

/// The cached baselines' trials logged, then every missing trial of the trained policies run
/// (in `--stop-early` rounds when asked).
fn evaluation_stage(
    cx: &Context,
    req: &RunRequest,
    plan: &EvalGrid,
    hits: &[policy_cache::Entry],
    reused: &[results::Reused],
    outs: &[TrainOutput],
) -> anyhow::Result<Evaluated> {
    let mut log = TrialLog::open(&req.out)?;
    let logged_before = log.done().len();
    for e in hits {
        for t in &e.trials {
            if !log.done().contains(&t.key()) {
                log.append(t.clone())?;
            }
        }
    }
    if !reused.is_empty() {
        write_reused(&req.out, reused)?;
    }
    let mut units = Vec::new();
    for o in outs {
        units.extend(eval_units(
            plan,
            &o.method,
            o.seed,
            req.eval_seed,
            &o.policy_path,
            req.trials,
            max_steps(req),
            log.done(),
            req.record,
            &req.out.join("recordings"),
        ));
    }
    // Every trial's deadline: its step limit (and the reset) times the preset's per-step budget.
    for u in &mut units {
        u.job.step_budget_s = Some(req.preset.step_budget_s);
    }
    if req.record > 0 && !units.is_empty() {
        super::write_episode_blueprint(&req.out.join("recordings"))?;
    }
    let t = Instant::now();
    let planned = units.len();
    progress::started(cx.reporter, Stage::Trials, planned);
    let (ran, early_stop) = match req.stop_early {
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
    if let Some(state) = &early_stop {
        info(cx, state.line());
    }
    info(
        cx,
        format!(
            "evaluation: {ran} new trials of {planned} planned ({:.0} s), {logged_before} already logged",
            t.elapsed().as_secs_f64(),
        ),
    );
    Ok(Evaluated {
        log,
        ran,
        planned,
        logged_before,
        early_stop,
    })
}

/// Baselines trained and fully evaluated here go into the cache for the next run.
fn store_baselines(
    cx: &Context,
    req: &RunRequest,
    plan: &EvalGrid,
    fresh: &[(String, u64, policy_cache::KeyParts)],
    outs: &[TrainOutput],
    log: &TrialLog,
) -> anyhow::Result<()> {
    let expected = plan.pairs.len() * req.trials as usize;
    for (m, s, parts) in fresh {
        let mine: Vec<TrialRecord> = results::dedup_trials(log.records())
            .into_iter()
            .filter(|t| &t.method == m && t.seed == *s)
            .collect();
        let Some(o) = outs.iter().find(|o| &o.method == m && o.seed == *s) else {
            continue;
        };
        if mine.len() == expected {
            let rows = results::read_weights(&results::weights_path(&req.out, m, *s))?;
            policy_cache::store(cx.root, parts, &mine, &rows, o).context("baseline cache")?;
        }
    }
    Ok(())
}

/// summary.json of every logged trial; a warning for trials that ended with an error, a failure
/// for trials with an open infrastructure fault ([`fault_summary`]).
fn summary_stage(
    cx: &Context,
    req: &RunRequest,
    log: TrialLog,
) -> anyhow::Result<Vec<TrialRecord>> {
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
    crate::stats::summary::write_summary_of(&req.out, &all)?;
    fault_summary(&all)?;
    Ok(all)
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

/// Jobs of strategies that train on the clean corpus (the `clean-data` row) get its datasets, all
/// in one tier (it is one clean profile); the corpus is built first if missing. Other jobs are
/// returned as they are, and nothing is built when no job needs it. The clean datasets' read
/// locks come back with the jobs, to be held while they train.
#[allow(clippy::type_complexity)]
fn on_clean_corpus(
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
        .find(|j| registry::corpus_of(&j.method) == Corpus::Clean)
    else {
        return Ok((jobs, None));
    };
    let Some(manifest) = preset.clean_data.clone() else {
        return Err(BenchError::invalid(
            first.method.clone(),
            format!(
                "preset '{}' names no clean corpus (`clean_data = ...`)",
                preset.name
            ),
        )
        .into());
    };
    let clean_preset = crate::presets::Preset {
        corpus: manifest,
        ..preset.clone()
    };
    let t = Instant::now();
    let prepared = prepare_corpus(cx, &clean_preset).context("clean corpus")?;
    cx.reporter.report(Event::Info(format!(
        "clean corpus: {} datasets ready ({:.0} s)",
        prepared.datasets.len(),
        t.elapsed().as_secs_f64()
    )));
    let datasets = super::scaling::unscored_datasets(&prepared);
    for j in jobs
        .iter_mut()
        .filter(|j| registry::corpus_of(&j.method) == Corpus::Clean)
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
    plan: &EvalGrid,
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
