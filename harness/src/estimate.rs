//! `bench plan`: the size of a preset's run (units, control steps, training steps per stage)
//! and its wall time on N nodes x C cores, from per-core rates this machine measured.
//!
//! The rates come from a short calibration on one worker (one core), cached under
//! `cache/plan/` by everything they depend on, so the same command prints the same numbers:
//! a `uniform` training of the preset's policy for [`CAL_TRAIN_STEPS`] steps (seconds per
//! training step), two quality proxies of the preset's model at [`CAL_PROXY_STEPS`] steps
//! (fixed cost + seconds per step, from the two lengths), and one trial of that barely trained
//! policy per task on one seen and one unseen robot (seconds per control step, and the control
//! steps of a trial: it fails, so it runs to the step limit, an upper bound for a trained policy),
//! and the collection of the corpus manifest's first dataset into a scratch folder (seconds per
//! collected episode; the corpus stage of datasets not yet cached is their episodes at that rate).
use crate::engine::{self, Context, EvalGrid};
use crate::errors::{BenchError, Result};
use crate::executor;
use crate::jobs::{EpisodeJob, PyCallJob};
use crate::presets::Preset;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

/// Training steps of the calibration policy.
pub const CAL_TRAIN_STEPS: u64 = 60;
/// The two proxy lengths of the quality calibration.
pub const CAL_PROXY_STEPS: [u64; 2] = [20, 80];

/// Per-core rates of one preset on this machine (one worker, one core).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Rates {
    /// Seconds per training step of the preset's policy (`uniform`, the preset's batch).
    pub train_step_s: f64,
    /// Quality proxy: seconds of one unit = `proxy_fixed_s + steps x proxy_step_s`.
    pub proxy_fixed_s: f64,
    pub proxy_step_s: f64,
    /// Seconds per control step of a policy trial (policy inference and simulation).
    pub control_step_s: f64,
    /// Control steps of one calibration trial per task (the step limit when it fails).
    pub steps_per_trial: BTreeMap<String, f64>,
    /// Corpus collection: seconds per kept episode (one dataset of the manifest, collected).
    pub collect_episode_s: f64,
    /// The dataset that was collected for it.
    pub collect_dataset: String,
    /// When and under what load the rates were measured.
    pub measured_at: String,
    pub load_average: String,
    /// The key of the calibration ([`rates_key`]): a file copied over another preset's entry
    /// is not used.
    #[serde(default)]
    pub key: String,
}

/// One stage of the plan.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StageEstimate {
    pub stage: String,
    pub units: u64,
    /// Training steps (quality proxies, policies) of the whole stage.
    pub train_steps: u64,
    /// Control steps of the whole stage (an upper bound for evaluation).
    pub control_steps: u64,
    /// Core-seconds of one unit (the mean, for evaluation).
    pub unit_core_s: f64,
    /// Units already done (cached datasets); their time is not counted.
    pub cached: u64,
}

impl StageEstimate {
    /// Wall seconds on `slots` cores: whole rounds of equal units.
    pub fn wall_s(&self, slots: u64) -> f64 {
        let todo = self.units.saturating_sub(self.cached);
        if todo == 0 || slots == 0 {
            return 0.0;
        }
        todo.div_ceil(slots) as f64 * self.unit_core_s
    }
}

/// What the corpus stage has to do: datasets of the corpus and held-out manifests, those
/// already built (cached), and the episodes of the others (from their manifest entries).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CorpusWork {
    pub datasets: u64,
    pub heldout: u64,
    pub built: u64,
    pub episodes_to_build: u64,
}

impl CorpusWork {
    /// Counts a manifest's datasets (`heldout`: the held-out manifest's); a dataset not built
    /// (missing or stale) adds its episodes to the work.
    pub fn add(&mut self, status: &[crate::corpus::DatasetStatus], heldout: bool) {
        let n = status.len() as u64;
        if heldout {
            self.heldout += n;
        } else {
            self.datasets += n;
        }
        for s in status {
            if s.status == crate::corpus::BuildStatus::Built {
                self.built += 1;
            } else {
                self.episodes_to_build += s.episodes;
            }
        }
    }
}

/// The stages of `methods x seeds x trials` of `preset` on the cells of `eval`.
pub fn stages(
    preset: &Preset,
    methods: u64,
    corpus: CorpusWork,
    eval: &EvalGrid,
    rates: &Rates,
) -> Vec<StageEstimate> {
    let CorpusWork {
        datasets,
        heldout,
        built,
        episodes_to_build,
    } = corpus;
    let to_build = (datasets + heldout).saturating_sub(built);
    let q = &preset.quality;
    let trainings = methods * preset.seeds;
    let trials_per_cell = methods * preset.seeds * preset.trials;
    let mut eval_steps = 0.0;
    for p in &eval.pairs {
        let per = rates
            .steps_per_trial
            .get(&p.task)
            .copied()
            .unwrap_or_else(|| mean(rates.steps_per_trial.values().copied()));
        eval_steps += per * trials_per_cell as f64;
    }
    let trials = trials_per_cell * eval.pairs.len() as u64;
    vec![
        StageEstimate {
            stage: "corpus".into(),
            units: datasets + heldout,
            train_steps: 0,
            control_steps: 0,
            // The mean dataset still to build, at the measured collection rate.
            unit_core_s: if to_build > 0 {
                episodes_to_build as f64 * rates.collect_episode_s / to_build as f64
            } else {
                0.0
            },
            cached: built,
        },
        StageEstimate {
            stage: "quality".into(),
            units: datasets * q.seeds,
            train_steps: datasets * q.seeds * q.steps,
            control_steps: 0,
            unit_core_s: rates.proxy_fixed_s + q.steps as f64 * rates.proxy_step_s,
            cached: 0,
        },
        StageEstimate {
            stage: "training".into(),
            units: trainings,
            train_steps: trainings * preset.train.steps,
            control_steps: 0,
            unit_core_s: preset.train.steps as f64 * rates.train_step_s,
            cached: 0,
        },
        StageEstimate {
            stage: "evaluation".into(),
            units: trials,
            train_steps: 0,
            control_steps: eval_steps.round() as u64,
            unit_core_s: if trials > 0 {
                eval_steps * rates.control_step_s / trials as f64
            } else {
                0.0
            },
            cached: 0,
        },
    ]
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = xs.collect();
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Where a preset's calibration is cached: keyed by everything the rates depend on.
pub fn rates_path(root: &Path, preset: &Preset) -> PathBuf {
    crate::paths::cache_dir(root).join("plan").join(format!(
        "{}-{}.json",
        preset.name,
        rates_key(preset)
    ))
}

/// The key of a preset's calibration: a hash of everything the rates depend on.
pub fn rates_key(preset: &Preset) -> String {
    let key = serde_json::json!({
        "policy": preset.policy_json(),
        "batch": preset.train.batch,
        "quality_model": preset.quality.model,
        "corpus": preset.corpus,
        "heldout": preset.heldout,
        "suite": preset.suite,
        "tasks": preset.tasks,
        "max_steps": preset.max_steps,
        "controller": preset.controller,
        "cal": [CAL_TRAIN_STEPS, CAL_PROXY_STEPS[0], CAL_PROXY_STEPS[1]],
        "collect": 1,
    })
    .to_string();
    let hash = crate::seed::derive(&["plan-rates".into(), key.as_str().into()]);
    format!("{hash:016x}")
}

/// The cached rates of `preset`, if measured before and usable: its own key and every rate a
/// positive finite number. A bad entry is named in one line (`warn`), moved aside
/// (`<file>.bad-<pid>`) and not used, so the rates are measured again.
pub fn cached_rates(root: &Path, preset: &Preset, warn: &mut dyn FnMut(String)) -> Option<Rates> {
    let path = rates_path(root, preset);
    let bytes = std::fs::read(&path).ok()?;
    let why = match serde_json::from_slice::<Rates>(&bytes) {
        Err(e) => format!("unreadable ({e})"),
        Ok(r) => match rates_problem(&r, &rates_key(preset)) {
            None => return Some(r),
            Some(why) => why,
        },
    };
    let aside = path.with_extension(format!("json.bad-{}", std::process::id()));
    let moved = match std::fs::rename(&path, &aside) {
        Ok(()) => format!("moved aside to {}", aside.display()),
        Err(e) => format!("not moved aside ({e})"),
    };
    warn(format!(
        "plan rates {} are not usable: {why}; {moved}, measuring again",
        path.display()
    ));
    None
}

/// Why cached rates are not the calibration of `key`, or not plausible.
fn rates_problem(r: &Rates, key: &str) -> Option<String> {
    if r.key != key {
        return Some(format!("their key is '{}', not {key}", r.key));
    }
    let mut values = vec![
        ("train_step_s", r.train_step_s),
        ("proxy_step_s", r.proxy_step_s),
        ("control_step_s", r.control_step_s),
        ("collect_episode_s", r.collect_episode_s),
    ];
    values.extend(r.steps_per_trial.iter().map(|(k, v)| (k.as_str(), *v)));
    if let Some((k, v)) = values.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        return Some(format!("{k} = {v} is not a positive finite number"));
    }
    if !(r.proxy_fixed_s.is_finite() && r.proxy_fixed_s >= 0.0) {
        return Some(format!("proxy_fixed_s = {} is negative", r.proxy_fixed_s));
    }
    None
}

/// Measures the rates on `cx.exec` (give it one worker: the rates are per core) and caches them.
/// `eval` must hold one seen and one unseen robot per task.
pub fn calibrate(cx: &Context, preset: &Preset, eval: &EvalGrid) -> Result<Rates> {
    // One calibration of an entry at a time: two at once would also slow each other's rates.
    let _lock = crate::paths::FileLock::wait_noting(
        &rates_path(cx.root, preset).with_extension("lock"),
        |holder| {
            cx.reporter.report(crate::progress::Event::Info(format!(
                "plan: waiting for another bench process calibrating this preset ({holder})"
            )))
        },
    )?;
    let load_before = load_average();
    let prepared = engine::prepare_corpus(cx, preset)?;
    let first = prepared
        .datasets
        .first()
        .ok_or_else(|| BenchError::invalid("--preset", "the corpus has no dataset"))?;
    let vocab: Vec<String> = eval.task_text.values().cloned().collect();
    let dir = crate::paths::cache_dir(cx.root).join("plan");
    let scratch = dir.join(format!("calibration-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(&scratch).map_err(|e| BenchError::io(&scratch, e))?;
    let result = (|| -> Result<Rates> {
        // Training: seconds per step of the preset's policy.
        let job = engine::scaling::uniform_job(
            preset,
            &engine::scaling::unscored_datasets(&prepared),
            &vocab,
            CAL_TRAIN_STEPS,
            0,
            &scratch.join("policy"),
        );
        let trained = engine::train_all(cx, &[job])?;
        let t = trained
            .first()
            .ok_or_else(|| worker_err("the calibration training gave no output"))?;
        if !(t.steps_per_s.is_finite() && t.steps_per_s > 0.0) {
            return Err(worker_err("the calibration training reported no rate"));
        }
        // Quality: two proxy lengths, fixed cost and per-step cost.
        let mut secs = Vec::new();
        for steps in CAL_PROXY_STEPS {
            let q = crate::presets::QualityPreset {
                steps,
                ..preset.quality.clone()
            };
            let unit = PyCallJob::new(
                "policies.quality",
                "quality_score",
                serde_json::json!({
                    "dataset": first.path,
                    "heldout": prepared.heldout,
                    "config": crate::quality::proxy_overrides(&q),
                    "seed": 0,
                    "cache_dir": scratch.join(format!("quality-{steps}")).to_string_lossy(),
                }),
            );
            let mut out = None;
            executor::run(cx.exec, &[unit], |_, r| out = Some(r))?;
            let v = out
                .ok_or_else(|| worker_err("no proxy outcome"))?
                .map_err(|e| worker_err(format!("calibration proxy: {e}")))?;
            secs.push(
                v["seconds"]
                    .as_f64()
                    .ok_or_else(|| worker_err("the proxy reported no seconds"))?,
            );
        }
        let span = (CAL_PROXY_STEPS[1] - CAL_PROXY_STEPS[0]) as f64;
        let proxy_step_s = ((secs[1] - secs[0]) / span).max(0.0);
        let proxy_fixed_s = (secs[0] - CAL_PROXY_STEPS[0] as f64 * proxy_step_s).max(0.0);
        // Evaluation: one trial per cell of `eval`.
        let max_steps = (preset.max_steps > 0).then_some(preset.max_steps);
        let units: Vec<EpisodeJob> = engine::eval_units(
            eval,
            "plan-calibration",
            0,
            preset.eval_seed,
            &t.policy_path,
            1,
            max_steps,
            &HashSet::new(),
            0,
            &scratch,
        )
        .into_iter()
        .map(|u| u.job)
        .collect();
        let tasks: Vec<String> = units.iter().map(|u| u.env.task.clone()).collect();
        let mut per_task: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        let (mut steps, mut wall) = (0u64, 0.0);
        let mut failed = None;
        executor::run(cx.exec, &units, |i, r| match r {
            Ok(o) if o.error.is_none() => {
                steps += o.steps;
                wall += o.wall_s;
                per_task
                    .entry(tasks[i].clone())
                    .or_default()
                    .push(o.steps as f64);
            }
            Ok(o) => {
                failed.get_or_insert(o.error.unwrap_or_default());
            }
            Err(e) => {
                failed.get_or_insert(e);
            }
        })?;
        if let Some(e) = failed {
            return Err(worker_err(format!("calibration trial: {e}")));
        }
        if steps == 0 {
            return Err(worker_err("the calibration trials ran no step"));
        }
        // Collection: the manifest's first dataset, built again into the scratch folder.
        let built = crate::corpus::build(
            cx.exec,
            cx.root,
            &preset.corpus,
            &scratch.join("corpus"),
            std::slice::from_ref(&first.name),
            true,
            preset.controller,
            |_, _| {},
        )?;
        let c = built
            .first()
            .ok_or_else(|| worker_err("the calibration collection gave no output"))?;
        if c.skipped || c.episodes == 0 || !(c.seconds.is_finite() && c.seconds > 0.0) {
            return Err(worker_err(format!(
                "the calibration collection of '{}' measured nothing ({} episodes in {} s{})",
                c.name,
                c.episodes,
                c.seconds,
                if c.skipped { ", skipped" } else { "" }
            )));
        }
        Ok(Rates {
            train_step_s: 1.0 / t.steps_per_s,
            proxy_fixed_s,
            proxy_step_s,
            control_step_s: wall / steps as f64,
            steps_per_trial: per_task
                .into_iter()
                .map(|(k, v)| (k, mean(v.into_iter())))
                .collect(),
            collect_episode_s: c.seconds / c.episodes as f64,
            collect_dataset: c.name.clone(),
            measured_at: engine::now_rfc3339(),
            load_average: format!("{load_before} -> {}", load_average()),
            key: rates_key(preset),
        })
    })();
    let _ = std::fs::remove_dir_all(&scratch);
    let rates = result?;
    let bytes = serde_json::to_vec_pretty(&rates).map_err(|e| worker_err(e.to_string()))?;
    crate::paths::write_atomic(&rates_path(cx.root, preset), &bytes)?;
    Ok(rates)
}

fn worker_err(reason: impl Into<String>) -> BenchError {
    BenchError::Worker {
        worker: 0,
        reason: reason.into(),
    }
}

/// The 1-minute load average (`/proc/loadavg`), for the record of a measurement.
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

/// `NxC` (nodes x cores per node), both at least 1.
pub fn parse_shape(s: &str) -> std::result::Result<(u64, u64), String> {
    let (n, c) = s
        .trim()
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("'{s}' is not NODESxCORES (e.g. 4x16)"))?;
    let n: u64 = n
        .trim()
        .parse()
        .map_err(|_| format!("'{s}': bad node count"))?;
    let c: u64 = c
        .trim()
        .parse()
        .map_err(|_| format!("'{s}': bad core count"))?;
    if n == 0 || c == 0 {
        return Err(format!("'{s}': nodes and cores must be at least 1"));
    }
    Ok((n, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rates() -> Rates {
        Rates {
            train_step_s: 0.01,
            proxy_fixed_s: 5.0,
            proxy_step_s: 0.1,
            control_step_s: 0.002,
            steps_per_trial: [("drawer".to_string(), 200.0), ("stack".to_string(), 400.0)]
                .into_iter()
                .collect(),
            collect_episode_s: 0.5,
            collect_dataset: String::new(),
            measured_at: String::new(),
            load_average: String::new(),
            key: String::new(),
        }
    }

    #[test]
    fn stage_sizes_and_wall_times_follow_from_the_rates_by_hand() {
        let mut preset = crate::presets::load("smoke").unwrap();
        preset.seeds = 2;
        preset.trials = 10;
        preset.train.steps = 1000;
        preset.quality.seeds = 3;
        preset.quality.steps = 50;
        let pair = |task: &str, robot: &str, split| crate::sim::PairInfo {
            suite: "robosuite".into(),
            task: task.into(),
            robot: robot.into(),
            split,
        };
        use crate::results::Split;
        let eval = EvalGrid::new(
            vec![
                pair("drawer", "Panda", Split::Seen),
                pair("stack", "Panda", Split::Seen),
                pair("stack", "UR5e", Split::Unseen),
            ],
            0,
        );
        let work = CorpusWork {
            datasets: 4,
            heldout: 1,
            built: 4,
            episodes_to_build: 30,
        };
        let s = stages(&preset, 3, work, &eval, &rates());
        // corpus: 4 + 1 held-out units, 4 already built (the held-out one is not); it has 30
        // episodes at 0.5 s each: 15 s, one round however many cores.
        assert_eq!((s[0].units, s[0].cached), (5, 4));
        assert!((s[0].unit_core_s - 15.0).abs() < 1e-12);
        assert!((s[0].wall_s(1) - 15.0).abs() < 1e-12 && (s[0].wall_s(8) - 15.0).abs() < 1e-12);
        // Three datasets to build (90 episodes): 15 s each on average, two rounds on 2 cores.
        let three = CorpusWork {
            built: 2,
            episodes_to_build: 90,
            ..work
        };
        let c = &stages(&preset, 3, three, &eval, &rates())[0];
        assert!((c.wall_s(2) - 30.0).abs() < 1e-12 && (c.wall_s(3) - 15.0).abs() < 1e-12);
        let none = CorpusWork {
            built: 5,
            episodes_to_build: 0,
            ..work
        };
        assert_eq!(stages(&preset, 3, none, &eval, &rates())[0].wall_s(1), 0.0);
        // quality: 4 datasets x 3 seeds, 50 steps each: 5 + 50 x 0.1 = 10 s per unit.
        assert_eq!((s[1].units, s[1].train_steps), (12, 600));
        assert!((s[1].unit_core_s - 10.0).abs() < 1e-12);
        assert!((s[1].wall_s(8) - 20.0).abs() < 1e-12, "2 rounds on 8 cores");
        // training: 3 methods x 2 seeds, 1000 steps x 0.01 s = 10 s each.
        assert_eq!((s[2].units, s[2].train_steps), (6, 6000));
        assert!((s[2].wall_s(4) - 20.0).abs() < 1e-12);
        // evaluation: 3 x 2 x 10 = 60 trials per cell, 3 cells; steps 60 x (200 + 400 + 400).
        assert_eq!((s[3].units, s[3].control_steps), (180, 60_000));
        let core_s = 60_000.0 * 0.002;
        assert!((s[3].unit_core_s * 180.0 - core_s).abs() < 1e-9);
        assert!((s[3].wall_s(180) - core_s / 180.0).abs() < 1e-9);
        assert!((s[3].wall_s(1) - core_s).abs() < 1e-9);
    }

    #[test]
    fn the_corpus_work_counts_what_is_not_built_and_its_episodes() {
        use crate::corpus::{BuildStatus, DatasetStatus};
        let ds = |episodes: u64, status: BuildStatus| {
            DatasetStatus::for_test(&format!("d{episodes}"), "stack", episodes, status)
        };
        let mut w = CorpusWork::default();
        w.add(
            &[
                ds(10, BuildStatus::Built),
                ds(20, BuildStatus::Missing),
                ds(30, BuildStatus::Stale),
            ],
            false,
        );
        w.add(&[ds(5, BuildStatus::Missing)], true);
        let want = CorpusWork {
            datasets: 3,
            heldout: 1,
            built: 1,
            episodes_to_build: 55,
        };
        assert_eq!(w, want);
    }

    #[test]
    fn shapes_parse_and_bad_ones_name_the_value() {
        assert_eq!(parse_shape("4x16"), Ok((4, 16)));
        assert_eq!(parse_shape(" 1X2 "), Ok((1, 2)));
        assert!(parse_shape("0x4").unwrap_err().contains("0x4"));
        assert!(parse_shape("four").unwrap_err().contains("four"));
    }
}
