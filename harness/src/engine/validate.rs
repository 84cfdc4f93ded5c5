//! `bench quality --validate` (issue 28): the downstream value of each dataset, the success on
//! its own (task, robot) cells of a policy trained on it alone, to check the quality scores
//! against. Nothing new runs it: per dataset one training unit of the training stage (the
//! `uniform` strategy over that one dataset, i.e. a one-hot mixture, with the preset's
//! `[train]` config) and evaluation units through the worker pool, on episodes disjoint from the
//! reported run's: training seed `tuning.seed_base` and evaluation seed `tuning.eval_seed`
//! (`crate::seed::trial_seed`), so the reported numbers are never the ones the validity check
//! saw.
//!
//! Cached and resumable like the baselines: a dataset whose training unit, cells, trials and
//! episodes are already evaluated is read from `cache/validate/<key>/` (the policy cache's
//! entries, key and checks, [`policy_cache::load_checked_in`]); otherwise its policy trains (or
//! resumes from its checkpoint) in `cache/validate/work/<key>/`, its trials are appended to that
//! folder's `trials.jsonl` as they land (a killed run redoes only the missing ones), and once
//! every planned trial is logged the entry is stored.
use super::policy_cache::{self, Keyer};
use super::{eval_units, run_trials, strategy_config, train_all, train_job, Context, EvalGrid};
use crate::corpus::Dataset;
use crate::errors::{BenchError, Result};
use crate::presets::Preset;
use crate::progress::{self, Event, Stage};
use crate::results::{self, TrialLog, TrialRecord};
use crate::training::TrainJob;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The strategy of a validation policy: uniform over its one dataset.
pub const METHOD: &str = "uniform";

/// `cache/validate/`.
pub fn cache_root(root: &Path) -> PathBuf {
    crate::paths::cache_dir(root).join("validate")
}

/// One dataset's downstream value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Downstream {
    pub dataset: String,
    /// Its own (task, robot) cells that were evaluated.
    pub cells: Vec<(String, String)>,
    pub trials: u64,
    pub successes: u64,
    /// successes / trials.
    pub success: f64,
    /// Read from the cache (nothing trained or run for it now).
    pub cached: bool,
}

/// What the validate stage measured, datasets in the quality table's order (None: a dataset
/// with no recorded tasks, e.g. an imported one, or no evaluable cell).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    pub rows: Vec<Option<Downstream>>,
    /// The training seed of every validation policy (`tuning.seed_base`).
    pub seed: u64,
    /// The evaluation seed of its trials (`tuning.eval_seed`).
    pub eval_seed: u64,
    pub trials_per_cell: u64,
    /// Policies trained now, trials run now.
    pub trained: usize,
    pub ran: usize,
    pub train_s: f64,
    pub eval_s: f64,
}

impl Validation {
    /// Each dataset's success rate (None where not measured).
    pub fn values(&self) -> Vec<Option<f64>> {
        self.rows
            .iter()
            .map(|r| r.as_ref().map(|d| d.success))
            .collect()
    }
}

/// Every (suite, task, robot) cell of the preset's suite, with the task strings and control
/// path: the grid the datasets' own cells are taken from.
pub fn full_grid(preset: &Preset) -> Result<EvalGrid> {
    let pairs = crate::sim::filter_pairs(
        crate::sim::registry_pairs(None)?,
        Some(&preset.suite),
        None,
        None,
    )?;
    let mut grid = EvalGrid::new(pairs, 0);
    grid.task_text = super::task_texts()?;
    grid.control = preset.controller;
    Ok(grid)
}

/// The cells of `grid` whose task `d` was collected on and whose robot is one of `d`'s.
fn own_cells(grid: &EvalGrid, d: &Dataset, tasks: &[String]) -> EvalGrid {
    let pairs = grid
        .pairs
        .iter()
        .filter(|p| tasks.contains(&p.task) && d.embodiments.contains(&p.robot))
        .cloned()
        .collect();
    let mut g = EvalGrid::new(pairs, 0);
    g.task_text = grid.task_text.clone();
    g.control = grid.control;
    g
}

/// The downstream value of trials (successes over trials).
fn downstream(d: &Dataset, plan: &EvalGrid, trials: &[TrialRecord], cached: bool) -> Downstream {
    let successes = trials.iter().filter(|t| t.success).count() as u64;
    Downstream {
        dataset: d.name.clone(),
        cells: plan
            .pairs
            .iter()
            .map(|p| (p.task.clone(), p.robot.clone()))
            .collect(),
        trials: trials.len() as u64,
        successes,
        success: successes as f64 / trials.len().max(1) as f64,
        cached,
    }
}

/// `preset` with its `[quality]` section fixed: the proxy's settings decide q, which a policy
/// trained on one dataset alone never reads.
fn proxy_blind(preset: &Preset) -> Preset {
    let mut p = preset.clone();
    p.quality = crate::presets::QualityPreset {
        steps: 0,
        seeds: 0,
        model: String::new(),
        variant: String::new(),
    };
    p
}

/// One dataset to validate: its cells, training unit and cache key.
struct Unit {
    index: usize,
    plan: EvalGrid,
    job: TrainJob,
    parts: policy_cache::KeyParts,
    work: PathBuf,
}

fn info(cx: &Context, line: String) {
    cx.reporter.report(Event::Info(line));
}

/// What [`validate`] measures: trials per own cell, whether to train and run what is not
/// cached (false: only cached entries are read, a dataset without one gets None), and the
/// datasets to measure by name (None: all; a name the corpus lacks is refused).
#[derive(Debug, Clone, Copy)]
pub struct Ask<'a> {
    pub trials: u64,
    pub compute: bool,
    pub only: Option<&'a [String]>,
}

/// The downstream value of every dataset of `datasets` (the quality table's, scored) that `ask`
/// selects, `ask.trials` per cell on the episodes of `preset.tuning.eval_seed`.
pub fn validate(
    cx: &Context,
    preset: &Preset,
    datasets: &[Dataset],
    heldout: &[String],
    grid: &EvalGrid,
    ask: Ask,
) -> Result<Validation> {
    let Ask {
        trials,
        compute,
        only,
    } = ask;
    if let Some(names) = only {
        let known: Vec<&str> = datasets.iter().map(|d| d.name.as_str()).collect();
        if let Some(bad) = names.iter().find(|n| !known.contains(&n.as_str())) {
            return Err(BenchError::unknown(
                "dataset (--validate-datasets)",
                bad.clone(),
                &known,
            ));
        }
    }
    let seed = preset.tuning.seed_base;
    let eval_seed = preset.tuning.eval_seed;
    let max_steps = (preset.max_steps > 0).then_some(preset.max_steps);
    // β does not enter a uniform mixture; a fixed one keeps the key off the scaling fit.
    let strategy = strategy_config(preset, crate::theory::check::PAPER_BETA);
    let keyed = proxy_blind(preset);
    let vocab: Vec<String> = grid.task_text.values().cloned().collect();
    let base = cache_root(cx.root);
    let mut rows: Vec<Option<Downstream>> = vec![None; datasets.len()];
    let mut pending = Vec::new();
    for (i, d) in datasets.iter().enumerate() {
        if only.is_some_and(|n| !n.contains(&d.name)) {
            continue;
        }
        let Some(tasks) = crate::corpus::recorded_tasks(Path::new(&d.path))? else {
            continue;
        };
        let plan = own_cells(grid, d, &tasks);
        if plan.pairs.is_empty() {
            continue;
        }
        // A uniform mixture over one dataset never reads its q, so the job carries a fixed
        // q = 1 and the key a fixed [quality] section: the downstream value stays cached when
        // the proxy (its variant, steps or seeds) changes.
        let mut unscored = d.clone();
        unscored.scores = Some(crate::corpus::Scores {
            q: 1.0,
            q_per_seed: vec![1.0],
            heldout_loss: 1.0,
            tier: 1,
        });
        let mut job = train_job(
            &keyed,
            METHOD,
            seed,
            &strategy,
            std::slice::from_ref(&unscored),
            heldout,
            &vocab,
            Path::new(""),
        );
        let keyer = Keyer::new(
            cx.root,
            &keyed,
            std::slice::from_ref(&d.path),
            heldout,
            &plan,
            trials,
            max_steps,
            eval_seed,
        )?;
        let parts = keyer.parts(&job);
        let key = policy_cache::key_of(&parts);
        let mut warn = |w: String| cx.reporter.report(Event::Warning(w));
        if let Some(e) = policy_cache::load_checked_in(&base, &parts, METHOD, seed, &mut warn)? {
            rows[i] = Some(downstream(d, &plan, &e.trials, true));
            continue;
        }
        let work = base.join("work").join(&key[..16]);
        job.out_dir = work.join("policy").to_string_lossy().into_owned();
        pending.push(Unit {
            index: i,
            plan,
            job,
            parts,
            work,
        });
    }
    let mut v = Validation {
        rows,
        seed,
        eval_seed,
        trials_per_cell: trials,
        trained: 0,
        ran: 0,
        train_s: 0.0,
        eval_s: 0.0,
    };
    let found = v.rows.iter().flatten().count();
    if !compute && found == 0 {
        return Ok(v);
    }
    info(
        cx,
        format!(
            "validate: {} datasets, {} from cache, {} to {} (training seed {seed}, eval seed {eval_seed}, {trials} trials per own cell)",
            datasets.len(),
            found,
            pending.len(),
            if compute { "train and evaluate" } else { "leave unmeasured" }
        ),
    );
    if !compute || pending.is_empty() {
        return Ok(v);
    }
    // One process per dataset's work folder while it trains and evaluates.
    let _locks = pending
        .iter()
        .map(|u| crate::paths::DirLock::acquire(&u.work))
        .collect::<Result<Vec<_>>>()?;
    let t = Instant::now();
    let jobs: Vec<TrainJob> = pending.iter().map(|u| u.job.clone()).collect();
    v.trained = jobs.iter().filter(|j| j.finished().is_none()).count();
    let outs = train_all(cx, &jobs)?;
    for (u, o) in pending.iter().zip(&outs) {
        info(
            cx,
            format!(
                "validate: policy of {} trained alone ({} steps, final loss {:.4})",
                datasets[u.index].name, o.steps, o.final_loss
            ),
        );
    }
    v.train_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut logs = Vec::new();
    let mut units = Vec::new();
    for (u, o) in pending.iter().zip(&outs) {
        let log = TrialLog::open(&u.work)?;
        let mut mine = eval_units(
            &u.plan,
            METHOD,
            seed,
            eval_seed,
            &o.policy_path,
            trials,
            max_steps,
            log.done(),
            0,
            &u.work.join("recordings"),
        );
        for m in &mut mine {
            m.job.step_budget_s = Some(preset.step_budget_s);
        }
        units.push(mine);
        logs.push(log);
    }
    progress::started(cx.reporter, Stage::Trials, units.iter().map(Vec::len).sum());
    for ((u, o), (mine, log)) in pending.iter().zip(&outs).zip(units.iter().zip(&mut logs)) {
        v.ran += run_trials(cx, mine, log)?;
        let d = &datasets[u.index];
        let done: Vec<TrialRecord> = results::dedup_trials(log.records())
            .into_iter()
            .filter(|t| t.method == METHOD && t.seed == seed && t.fault.is_none())
            .collect();
        let planned = u.plan.pairs.len() * trials as usize;
        if done.len() != planned {
            return Err(BenchError::Worker {
                worker: 0,
                reason: format!(
                    "validate '{}': {} of {planned} trials have an outcome (infrastructure faults; rerun the same command to redo them)",
                    d.name,
                    done.len()
                ),
            });
        }
        let weights = results::read_weights(Path::new(&o.weights_csv))?;
        policy_cache::store_in(&base, &u.parts, &done, &weights, o)?;
        let r = downstream(d, &u.plan, &done, false);
        cx.reporter.report(Event::Progress {
            stage: Stage::Trials,
            note: format!(
                "validated {}: {} / {} trials succeeded ({:.3}) on {} own cells",
                d.name,
                r.successes,
                r.trials,
                r.success,
                r.cells.len()
            ),
        });
        v.rows[u.index] = Some(r);
    }
    progress::finished(cx.reporter, Stage::Trials, "");
    v.eval_s = t.elapsed().as_secs_f64();
    Ok(v)
}

/// The downstream values already cached for `datasets` at the preset's `trials` per own cell
/// (nothing trained or run): what `bench run` and plain `bench quality` show, and what the
/// `downstream` variant's q is made of.
pub fn cached(
    cx: &Context,
    preset: &Preset,
    datasets: &[Dataset],
    heldout: &[String],
    grid: &EvalGrid,
) -> Result<Validation> {
    validate(
        cx,
        preset,
        datasets,
        heldout,
        grid,
        Ask {
            trials: preset.trials,
            compute: false,
            only: None,
        },
    )
}

/// Whether the preset's q is the measured downstream value (`[quality] variant = "downstream"`).
pub fn is_downstream(preset: &Preset) -> bool {
    preset.quality.variant == crate::quality::DOWNSTREAM
}

/// How the refusal names the preset: its embedded name, or its file.
fn preset_arg(preset: &Preset) -> String {
    if crate::presets::names().contains(&preset.name.as_str()) {
        preset.name.clone()
    } else {
        format!("<the file of preset '{}'>", preset.name)
    }
}

/// The downstream (successes, trials) of every dataset of `v` (the quality table's order), or,
/// where some dataset has none, the one-line refusal of the `downstream` variant naming the
/// first missing datasets and the command that measures them.
pub fn require_downstream(
    preset: &Preset,
    datasets: &[Dataset],
    v: &Validation,
) -> Result<Vec<(u64, u64)>> {
    const NAMED: usize = 3;
    let missing: Vec<&str> = datasets
        .iter()
        .enumerate()
        .filter(|(i, _)| {
            v.rows
                .get(*i)
                .is_none_or(|r| r.as_ref().is_none_or(|d| d.trials == 0))
        })
        .map(|(_, d)| d.name.as_str())
        .collect();
    if !missing.is_empty() {
        let mut names = missing
            .iter()
            .take(NAMED)
            .copied()
            .collect::<Vec<_>>()
            .join(", ");
        if missing.len() > NAMED {
            names.push_str(", ...");
        }
        return Err(BenchError::invalid(
            "quality.variant 'downstream'",
            format!(
                "q is each dataset's downstream value, and {} of {} datasets have none cached at {} trials per own cell ({names}); measure them first: bench quality --preset {} --validate",
                missing.len(),
                datasets.len(),
                v.trials_per_cell,
                preset_arg(preset)
            ),
        ));
    }
    Ok(v.rows
        .iter()
        .take(datasets.len())
        .flatten()
        .map(|d| (d.successes, d.trials))
        .collect())
}

/// The preset's variant applied to `table` with the downstream values `v` (its `datasets`
/// order): every row's downstream success is shown, and under `downstream` q is
/// [`crate::quality::downstream_q`] of them (refused where one is missing, see
/// [`require_downstream`]) and the tiers follow from it.
pub fn apply_variant(
    preset: &Preset,
    table: &mut crate::quality::QualityTable,
    v: &Validation,
) -> Result<()> {
    table.downstream = v.values();
    if is_downstream(preset) {
        let counts = require_downstream(preset, &table.datasets, v)?;
        table.set_downstream_q(&counts)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dataset(name: &str) -> Dataset {
        Dataset {
            name: name.into(),
            path: format!("/nowhere/{name}"),
            profile: "p".into(),
            embodiments: vec!["Panda".into()],
            episodes: 10,
            tasks: Vec::new(),
            scores: None,
        }
    }

    fn measured(name: &str, successes: u64, trials: u64) -> Option<Downstream> {
        Some(Downstream {
            dataset: name.into(),
            cells: vec![("stack".into(), "Panda".into())],
            trials,
            successes,
            success: successes as f64 / trials as f64,
            cached: true,
        })
    }

    fn validation(rows: Vec<Option<Downstream>>) -> Validation {
        Validation {
            rows,
            seed: 100,
            eval_seed: 1,
            trials_per_cell: 20,
            trained: 0,
            ran: 0,
            train_s: 0.0,
            eval_s: 0.0,
        }
    }

    fn downstream_preset() -> Preset {
        let mut p = crate::presets::load("smoke").unwrap();
        p.quality.variant = crate::quality::DOWNSTREAM.into();
        p
    }

    #[test]
    fn a_missing_downstream_value_is_refused_in_one_line_naming_it() {
        let preset = downstream_preset();
        let names = ["a", "b", "c", "d", "e"];
        let datasets: Vec<Dataset> = names.iter().map(|n| dataset(n)).collect();
        let mut rows: Vec<Option<Downstream>> = names.iter().map(|n| measured(n, 1, 20)).collect();
        assert_eq!(
            require_downstream(&preset, &datasets, &validation(rows.clone())).unwrap(),
            vec![(1, 20); 5]
        );
        rows[1] = None;
        let e = require_downstream(&preset, &datasets, &validation(rows.clone()))
            .unwrap_err()
            .to_string();
        assert!(!e.contains('\n'), "{e}");
        assert!(
            e.contains("1 of 5 datasets have none cached at 20 trials per own cell (b)"),
            "{e}"
        );
        assert!(
            e.ends_with("bench quality --preset smoke --validate"),
            "{e}"
        );
        // More than three missing: the first three are named.
        for r in rows.iter_mut().skip(2) {
            *r = None;
        }
        let e = require_downstream(&preset, &datasets, &validation(rows.clone()))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("4 of 5 datasets") && e.contains("(b, c, d, ...)"),
            "{e}"
        );
        // A preset from a file is named as such.
        let mut file = preset.clone();
        file.name = "mine".into();
        let e = require_downstream(&file, &datasets, &validation(rows))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--preset <the file of preset 'mine'> --validate"),
            "{e}"
        );
    }

    #[test]
    fn apply_variant_changes_q_only_under_downstream() {
        let datasets: Vec<Dataset> = ["a", "b"]
            .iter()
            .map(|n| {
                let mut d = dataset(n);
                d.scores = Some(crate::corpus::Scores {
                    q: if *n == "a" { 2.0 } else { 1.0 },
                    q_per_seed: vec![if *n == "a" { 2.0 } else { 1.0 }],
                    heldout_loss: 1.0,
                    tier: 1,
                });
                d
            })
            .collect();
        let table = crate::quality::QualityTable {
            k: 2,
            datasets,
            kendall_tau: None,
            tier_diversity: vec![1, 1],
            proxy_seconds: 0.0,
            cached_units: 0,
            variant: "paper".into(),
            truth: Vec::new(),
            downstream: Vec::new(),
        };
        let v = validation(vec![measured("a", 0, 20), measured("b", 10, 20)]);
        let mut paper = table.clone();
        let mut p = downstream_preset();
        p.quality.variant = "paper".into();
        apply_variant(&p, &mut paper, &v).unwrap();
        assert_eq!(paper.datasets, table.datasets, "q untouched");
        assert_eq!(paper.downstream, vec![Some(0.0), Some(0.5)]);
        let mut down = table.clone();
        apply_variant(&downstream_preset(), &mut down, &v).unwrap();
        let q: Vec<f64> = down.datasets.iter().map(|d| d.q().unwrap()).collect();
        assert_eq!(q, vec![1.0 / 22.0, 11.0 / 22.0]);
        assert_eq!(down.variant, "downstream");
        let tiers: Vec<usize> = down
            .datasets
            .iter()
            .map(|d| d.scores.as_ref().unwrap().tier)
            .collect();
        assert_eq!(tiers, vec![2, 1], "the proxy's order reversed");
        let mut missing = table;
        let none = validation(vec![measured("a", 0, 20), None]);
        assert!(apply_variant(&downstream_preset(), &mut missing, &none).is_err());
    }
}
