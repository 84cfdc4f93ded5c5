//! The pipeline against a fake executor and a fake catalog: no worker process, no interpreter,
//! so these run in milliseconds. The fake executes each unit the way the real job would leave
//! its traces (a dataset folder, a trained policy's files, an episode's outcome) and hands the
//! outcomes back in reverse order, so nothing may depend on completion order.
use super::*;
use crate::corpus::{BuildStatus, DatasetStatus};
use crate::executor::{Unit, UnitResult};
use crate::jobs::{EpisodeJob, PyCallJob};
use crate::progress::{Event, Recorder, Stage};
use crate::results::{Split, TrialRecord};
use crate::sim::{ControlPath, PairInfo};
use crate::training::{TrainJob, TrainOutput};
use std::sync::Mutex;

/// Which units fail, and why.
type FailRule = Box<dyn Fn(&Unit) -> Option<String>>;

/// Runs units in-process; `fail(unit)` makes a unit fail with a reason.
struct FakeExecutor {
    submitted: Mutex<Vec<String>>,
    fail: FailRule,
}

impl FakeExecutor {
    fn new() -> Self {
        Self::failing(|_| None)
    }

    fn failing(fail: impl Fn(&Unit) -> Option<String> + 'static) -> Self {
        FakeExecutor {
            submitted: Mutex::new(Vec::new()),
            fail: Box::new(fail),
        }
    }

    /// What was submitted, as `kind` or `pycall:function`, in submission order.
    fn submitted(&self) -> Vec<String> {
        self.submitted.lock().unwrap().clone()
    }

    fn count(&self, what: &str) -> usize {
        self.submitted().iter().filter(|s| *s == what).count()
    }

    fn one(&self, u: &Unit) -> UnitResult<serde_json::Value> {
        if let Some(reason) = (self.fail)(u) {
            return Err(reason);
        }
        match u.kind.as_str() {
            "pycall" => {
                let c: PyCallJob = serde_json::from_value(u.payload.clone()).unwrap();
                let k = &c.kwargs;
                match c.function.as_str() {
                    "collect_by_name" => {
                        let name = k["name"].as_str().unwrap();
                        let dir = Path::new(k["dest_root"].as_str().unwrap()).join(name);
                        std::fs::create_dir_all(&dir).unwrap();
                        Ok(serde_json::json!({
                            "name": name, "path": dir.to_string_lossy(), "skipped": false,
                            "episodes": 4, "frames": 40, "successes": 4, "attempts": 4,
                            "control_steps": 40, "seconds": 0.0,
                        }))
                    }
                    "quality_score" => {
                        // A distinct, known q per dataset: 1 + the length of its folder name.
                        let path = k["dataset"].as_str().unwrap();
                        let q = 1.0 + Path::new(path).file_name().unwrap().len() as f64;
                        Ok(serde_json::json!({
                            "q": q, "heldout_loss": 1.0 / q, "seconds": 0.0, "cached": false,
                        }))
                    }
                    f => Err(format!("fake executor: no pycall {f}")),
                }
            }
            "train" => {
                let j: TrainJob = serde_json::from_value(u.payload.clone()).unwrap();
                let dir = Path::new(&j.out_dir);
                std::fs::create_dir_all(dir).unwrap();
                std::fs::write(j.policy_path(), b"policy").unwrap();
                let rows = vec![results::WeightRow {
                    step: 0,
                    kind: results::WeightKind::Loss,
                    index: 0,
                    name: "loss".into(),
                    value: 1.0,
                }];
                results::write_weights(&j.weights_path(), &rows).unwrap();
                let out = TrainOutput {
                    method: j.method.clone(),
                    seed: j.seed,
                    policy_path: j.policy_path().to_string_lossy().into_owned(),
                    weights_csv: j.weights_path().to_string_lossy().into_owned(),
                    steps: j.steps,
                    resumed_from: 0,
                    final_loss: 0.5,
                    heldout_loss: None,
                    steps_per_s: 1.0,
                    updates: 0,
                    alpha: None,
                    mu: None,
                    initial_tier_weights: vec![],
                    final_tier_weights: vec![],
                    final_dataset_weights: j.datasets.iter().map(|d| d.quality).collect(),
                };
                std::fs::write(dir.join("train.json"), serde_json::to_vec(&out).unwrap()).unwrap();
                Ok(serde_json::to_value(out).unwrap())
            }
            "episode" => {
                let e: EpisodeJob = serde_json::from_value(u.payload.clone()).unwrap();
                Ok(serde_json::json!({
                    "success": e.seed % 2 == 0, "steps": e.seed % 97, "return": 0.0,
                    "progress": 0.0, "wall_s": 0.0, "error": null,
                }))
            }
            k => Err(format!("fake executor: no kind {k}")),
        }
    }
}

impl Executor for FakeExecutor {
    fn parallelism(&self) -> usize {
        2
    }

    fn execute(
        &self,
        units: Vec<Unit>,
        on_outcome: &mut dyn FnMut(usize, UnitResult<serde_json::Value>),
    ) -> Result<()> {
        for u in &units {
            let what = match u.kind.as_str() {
                "pycall" => format!("pycall:{}", u.payload["function"].as_str().unwrap_or("")),
                k => k.to_string(),
            };
            self.submitted.lock().unwrap().push(what);
        }
        for (i, u) in units.iter().enumerate().rev() {
            on_outcome(i, self.one(u));
        }
        Ok(())
    }
}

/// Three training datasets and one held-out one; built = its folder exists.
struct FakeCatalog {
    heldout_manifest: String,
}

impl Catalog for FakeCatalog {
    fn status(
        &self,
        _: &Path,
        manifest: &str,
        dest: &Path,
        _: ControlPath,
    ) -> Result<Vec<DatasetStatus>> {
        let names: &[&str] = if manifest == self.heldout_manifest {
            &["held"]
        } else {
            &["a", "bb", "ccc"]
        };
        Ok(names
            .iter()
            .map(|n| DatasetStatus {
                name: n.to_string(),
                profile: "teleop".into(),
                embodiments: vec!["Panda".into()],
                tasks: vec!["stack".into()],
                episodes: 4,
                seed: 0,
                suite: "robosuite".into(),
                intended_tier: None,
                status: if dest.join(n).is_dir() {
                    BuildStatus::Built
                } else {
                    BuildStatus::Missing
                },
                estimated_steps: None,
                problem: None,
            })
            .collect())
    }

    fn inspect(&self, path: &Path) -> Result<serde_json::Value> {
        Err(BenchError::invalid(
            "path",
            format!("{} not imported", path.display()),
        ))
    }
}

struct Fixture {
    _tmp: tempfile::TempDir,
    root: PathBuf,
    req: RunRequest,
    plan: EvalGrid,
    catalog: FakeCatalog,
}

fn fixture(methods: &[&str], trials: u64) -> Fixture {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().to_path_buf();
    let mut preset = crate::presets::load("smoke").unwrap();
    preset.quality.seeds = 2;
    preset.strategy.beta = Some(0.5);
    let pair = |task: &str, robot: &str, split| PairInfo {
        suite: "robosuite".into(),
        task: task.into(),
        robot: robot.into(),
        split,
    };
    let mut plan = EvalGrid::new(
        vec![
            pair("stack", "Panda", Split::Seen),
            pair("stack", "UR5e", Split::Unseen),
        ],
        0,
    );
    plan.task_text = [("stack".to_string(), "stack the cube".to_string())].into();
    let catalog = FakeCatalog {
        heldout_manifest: preset.heldout.clone(),
    };
    let req = RunRequest {
        preset,
        methods: methods.iter().map(|m| m.to_string()).collect(),
        baselines: Vec::new(),
        seeds: 1,
        seed_base: 0,
        eval_seed: 0,
        trials,
        out: root.join("run"),
        record: 0,
        stop_early: None,
        command: "test".into(),
        validation_grid: None,
    };
    Fixture {
        _tmp: tmp,
        root,
        req,
        plan,
        catalog,
    }
}

fn run_with(f: &Fixture, exec: &FakeExecutor, rec: &Recorder) -> anyhow::Result<RunOutcome> {
    run_req(f, &f.req, exec, rec)
}

/// `req` run in the fixture's checkout and cache.
fn run_req(
    f: &Fixture,
    req: &RunRequest,
    exec: &FakeExecutor,
    rec: &Recorder,
) -> anyhow::Result<RunOutcome> {
    let cx = Context {
        root: &f.root,
        exec,
        reporter: rec,
        catalog: &f.catalog,
    };
    run(&cx, req, &f.plan)
}

#[test]
fn the_stages_run_in_order_and_every_trial_is_logged_once() {
    let f = fixture(&["uniform", "pyramidmix"], 3);
    let (exec, rec) = (FakeExecutor::new(), Recorder::default());
    let out = run_with(&f, &exec, &rec).unwrap();
    assert_eq!(
        rec.stages(),
        vec![
            Stage::Corpus,
            Stage::Heldout,
            Stage::Quality,
            Stage::Training,
            Stage::Trials
        ]
    );
    // 3 + 1 datasets built, 3 x 2 proxy units, 2 policies, 2 methods x 2 pairs x 3 trials.
    assert_eq!(exec.count("pycall:collect_by_name"), 4);
    assert_eq!(exec.count("pycall:quality_score"), 6);
    assert_eq!(exec.count("train"), 2);
    assert_eq!(exec.count("episode"), 12);
    assert_eq!((out.ran, out.planned, out.logged_before), (12, 12, 0));
    let on_disk = results::read_trials(&f.req.out).unwrap();
    assert_eq!(on_disk, out.trials, "the in-memory log is the file");
    // Each trial's outcome is the one its own seed gave, whatever order units came back in.
    for t in &out.trials {
        let seed = crate::seed::trial_seed(0, &t.task, &t.embodiment, t.trial);
        assert_eq!(t.trial_seed, seed);
        assert_eq!((t.success, t.steps), (seed % 2 == 0, seed % 97));
        assert_eq!(t.split == Split::Unseen, t.embodiment == "UR5e");
    }
    // q = 1 + len(name): "ccc" is the best dataset, and quality.json says so.
    let rows: Vec<results::QualityRow> =
        results::read_json(&f.req.out.join(results::QUALITY_FILE)).unwrap();
    let q: Vec<(String, f64)> = rows.iter().map(|r| (r.dataset.clone(), r.q)).collect();
    assert_eq!(
        q,
        vec![("a".into(), 2.0), ("bb".into(), 3.0), ("ccc".into(), 4.0)]
    );
    let summary: results::Summary =
        results::read_json(&f.req.out.join(results::SUMMARY_FILE)).unwrap();
    assert_eq!(summary.cells.iter().map(|c| c.trials).sum::<u64>(), 12);
    assert!(rec.warnings().is_empty());
}

#[test]
fn a_downstream_run_with_no_cached_values_is_refused_before_any_proxy_trains() {
    let mut f = fixture(&["uniform"], 2);
    f.req.preset.quality.variant = crate::quality::DOWNSTREAM.into();
    f.req.validation_grid = Some(f.plan.clone());
    let (exec, rec) = (FakeExecutor::new(), Recorder::default());
    let e = format!("{:#}", run_with(&f, &exec, &rec).unwrap_err());
    assert!(!e.contains('\n'), "{e}");
    assert!(
        e.contains("quality.variant 'downstream'")
            && e.contains("3 of 3 datasets have none cached at 2 trials per own cell (a, bb, ccc)")
            && e.ends_with("bench quality --preset smoke --validate"),
        "{e}"
    );
    assert_eq!(exec.count("pycall:quality_score"), 0, "no proxy trained");
    assert_eq!(exec.count("train"), 0);
    assert!(!f.req.out.join(results::QUALITY_FILE).exists());
}

#[test]
fn a_rerun_resumes_without_redoing_anything() {
    let f = fixture(&["uniform"], 2);
    run_with(&f, &FakeExecutor::new(), &Recorder::default()).unwrap();
    let (exec, rec) = (FakeExecutor::new(), Recorder::default());
    let out = run_with(&f, &exec, &rec).unwrap();
    // Quality units are always submitted (their cache lives in the Python side); nothing else.
    assert_eq!(exec.count("pycall:collect_by_name"), 0);
    assert_eq!(exec.count("train"), 0);
    assert_eq!(exec.count("episode"), 0);
    assert_eq!((out.ran, out.logged_before, out.trials.len()), (0, 4, 4));
    // With one more trial per cell, only the new trial indices run.
    let mut more = f;
    more.req.trials = 3;
    std::fs::remove_file(more.req.out.join(results::RUN_FILE)).unwrap();
    let exec = FakeExecutor::new();
    let out = run_with(&more, &exec, &Recorder::default()).unwrap();
    assert_eq!(exec.count("episode"), 2);
    assert!(out.trials[4..].iter().all(|t| t.trial == 2));
}

#[test]
fn a_trial_whose_unit_failed_is_a_fault_not_a_failure_and_a_rerun_redoes_it() {
    let f = fixture(&["uniform"], 2);
    // As when a recording hits a full disk: the episode unit returns an error, no outcome.
    let exec = FakeExecutor::failing(|u| {
        (u.kind == "episode" && u.payload["env"]["robot"] == "UR5e")
            .then(|| "recording: No space left on device (os error 28)".to_string())
    });
    let e = run_with(&f, &exec, &Recorder::default()).unwrap_err();
    let line = crate::errors::one_line(&e);
    assert!(
        line.starts_with("2 trials hit infrastructure errors and were not counted")
            && line.contains("No space left on device"),
        "{line}"
    );
    let all = results::read_trials(&f.req.out).unwrap();
    let faulted: Vec<&TrialRecord> = all.iter().filter(|t| t.fault.is_some()).collect();
    assert_eq!(faulted.len(), 2);
    assert!(faulted
        .iter()
        .all(|t| t.embodiment == "UR5e" && t.error.is_none()));
    // The summary holds only the outcomes: the two seen trials.
    let summary: results::Summary =
        results::read_json(&f.req.out.join(results::SUMMARY_FILE)).unwrap();
    assert_eq!(summary.cells.iter().map(|c| c.trials).sum::<u64>(), 2);
    assert!(summary.cells.iter().all(|c| c.embodiment != "UR5e"));
    // The report's run folder lists them apart.
    let folder = results::RunFolder::load(&f.req.out).unwrap();
    assert_eq!((folder.trials.len(), folder.faults.len()), (2, 2));
    // Space freed: the same command redoes exactly the two, and the run succeeds.
    let exec = FakeExecutor::new();
    let out = run_with(&f, &exec, &Recorder::default()).unwrap();
    assert_eq!(exec.count("episode"), 2);
    assert_eq!((out.ran, out.logged_before), (2, 2));
    let folder = results::RunFolder::load(&f.req.out).unwrap();
    assert_eq!((folder.trials.len(), folder.faults.len()), (4, 0));
}

#[test]
fn a_failing_training_unit_stops_the_run_before_evaluation() {
    let f = fixture(&["uniform", "pyramidmix"], 2);
    let exec = FakeExecutor::failing(|u| {
        (u.kind == "train" && u.payload["method"] == "pyramidmix").then(|| "nan loss".to_string())
    });
    let rec = Recorder::default();
    let err = run_with(&f, &exec, &rec).unwrap_err();
    let line = crate::errors::one_line(&err);
    assert!(
        line.contains("training") && line.contains("pyramidmix seed 0: nan loss"),
        "{line}"
    );
    assert_eq!(exec.count("episode"), 0);
    assert!(!rec.stages().contains(&Stage::Trials));
    let notes: Vec<String> = rec
        .events()
        .into_iter()
        .filter_map(|e| match e {
            Event::UnitFinished {
                stage: Stage::Training,
                note,
            } => note,
            _ => None,
        })
        .collect();
    assert_eq!(notes.len(), 2);
    assert!(notes.iter().any(|n| n.contains("failed: nan loss")));
}

#[test]
fn stop_early_runs_rounds_and_records_the_test() {
    let mut f = fixture(&["uniform", "pyramidmix"], 4);
    f.req.stop_early = Some(StopEarly {
        alpha: 0.05,
        round: 2,
    });
    let (exec, rec) = (FakeExecutor::new(), Recorder::default());
    let out = run_with(&f, &exec, &rec).unwrap();
    let state = out.early_stop.expect("a test state");
    // Too few pairs to decide at 5%: both rounds run, all 16 trials.
    assert_eq!(out.ran, 16);
    assert_eq!(state.pairs_used, 8);
    assert!(f.req.out.join(early_stop::FILE).is_file());
    let rounds = rec
        .events()
        .into_iter()
        .filter(|e| matches!(e, Event::Progress { .. }))
        .count();
    assert_eq!(rounds, 2);
}

#[test]
fn every_method_is_evaluated_on_the_same_episodes_recorded_in_run_json() {
    let f = fixture(&["uniform", "pyramidmix"], 3);
    let out = run_with(&f, &FakeExecutor::new(), &Recorder::default()).unwrap();
    let episodes = |m: &str| -> Vec<((String, String, u64), u64)> {
        let mut v: Vec<_> = out
            .trials
            .iter()
            .filter(|t| t.method == m)
            .map(|t| {
                (
                    (t.task.clone(), t.embodiment.clone(), t.trial),
                    t.trial_seed,
                )
            })
            .collect();
        v.sort();
        v
    };
    assert_eq!(episodes("uniform").len(), 6);
    assert_eq!(episodes("uniform"), episodes("pyramidmix"));
    let meta: results::RunMeta = results::read_json(&f.req.out.join(results::RUN_FILE)).unwrap();
    assert_eq!(meta.eval_seed, Some(0));

    // Another evaluation seed in a new folder: the same trial indices, disjoint episodes.
    let mut g = fixture(&["uniform"], 3);
    g.req.eval_seed = 1;
    let other = run_with(&g, &FakeExecutor::new(), &Recorder::default()).unwrap();
    let s0: std::collections::HashSet<u64> = out.trials.iter().map(|t| t.trial_seed).collect();
    let s1: std::collections::HashSet<u64> = other.trials.iter().map(|t| t.trial_seed).collect();
    assert_eq!(s1.len(), 6);
    assert!(s0.is_disjoint(&s1));
    let meta: results::RunMeta = results::read_json(&g.req.out.join(results::RUN_FILE)).unwrap();
    assert_eq!(meta.eval_seed, Some(1));
}

#[test]
fn a_folder_of_the_old_seeding_or_another_eval_seed_is_refused_not_resumed() {
    let f = fixture(&["uniform"], 2);
    run_with(&f, &FakeExecutor::new(), &Recorder::default()).unwrap();
    let run_json = f.req.out.join(results::RUN_FILE);
    let before = results::read_trials(&f.req.out).unwrap();

    // Another eval seed on the same folder.
    let mut g = fixture(&["uniform"], 2);
    g.req.out = f.req.out.clone();
    g.req.eval_seed = 7;
    let exec = FakeExecutor::new();
    let e = crate::errors::one_line(&run_with(&g, &exec, &Recorder::default()).unwrap_err());
    assert!(
        e.contains(&run_json.display().to_string()) && e.contains("eval seed 0, not 7"),
        "{e}"
    );
    assert_eq!(exec.count("episode"), 0);

    // A run.json written before eval_seed existed: method-dependent trial seeds.
    let mut legacy: serde_json::Value = results::read_json(&run_json).unwrap();
    legacy.as_object_mut().unwrap().remove("eval_seed");
    std::fs::write(&run_json, serde_json::to_vec(&legacy).unwrap()).unwrap();
    let exec = FakeExecutor::new();
    let e = crate::errors::one_line(&run_with(&f, &exec, &Recorder::default()).unwrap_err());
    assert!(
        e.contains(&run_json.display().to_string()) && e.contains("old method-dependent"),
        "{e}"
    );
    assert!(!e.contains('\n'));
    assert_eq!(exec.submitted().len(), 0, "nothing ran");
    assert_eq!(results::read_trials(&f.req.out).unwrap(), before);
}

#[test]
fn a_second_run_with_another_method_reuses_the_baselines_and_evaluates_only_that_method() {
    let mut f = fixture(&["uniform", "pyramidmix"], 2);
    f.req.baselines = vec!["uniform".into()];
    let exec = FakeExecutor::new();
    let first = run_with(&f, &exec, &Recorder::default()).unwrap();
    assert_eq!((exec.count("train"), exec.count("episode")), (2, 8));
    assert!(first.reused.is_empty());
    let entries: Vec<_> = std::fs::read_dir(policy_cache::cache_root(&f.root))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("entry.json").is_file())
        .collect();
    assert_eq!(entries.len(), 1, "only the baseline is cached");

    // Another strategy, a new folder: uniform comes from the cache.
    f.req.methods = vec!["uniform".into(), "temperature".into()];
    f.req.out = f.root.join("run2");
    let (exec, rec) = (FakeExecutor::new(), Recorder::default());
    let second = run_with(&f, &exec, &rec).unwrap();
    assert_eq!(exec.count("train"), 1, "temperature only");
    assert_eq!(
        exec.count("episode"),
        4,
        "temperature's 2 cells x 2 trials only"
    );
    assert_eq!(second.reused.len(), 1);
    assert_eq!(
        (second.reused[0].method.as_str(), second.reused[0].seed),
        ("uniform", 0)
    );
    let of = |o: &RunOutcome, m: &str| -> Vec<TrialRecord> {
        o.trials.iter().filter(|t| t.method == m).cloned().collect()
    };
    assert_eq!(of(&second, "uniform"), of(&first, "uniform"));
    assert!(f.req.out.join("weights/uniform-seed0.csv").is_file());
    let folder = results::RunFolder::load(&f.req.out).unwrap();
    assert_eq!(folder.reused, second.reused);
    let mut a = crate::stats::aggregate::Analysis::new(
        &second.trials,
        &f.req.methods,
        &["stack".into()],
        "uniform",
    );
    a.reused = second.reused_methods();
    let (main, _, _) = crate::report::sections::table1(&a);
    assert!(main.md.contains("| Uniform (reused) |"), "{}", main.md);
    assert!(!main.md.contains("Temperature (reused)"));

    // Another evaluation seed is another key: uniform is trained and evaluated again.
    f.req.eval_seed = 3;
    f.req.out = f.root.join("run3");
    let exec = FakeExecutor::new();
    let third = run_with(&f, &exec, &Recorder::default()).unwrap();
    assert_eq!((exec.count("train"), exec.count("episode")), (2, 8));
    assert!(third.reused.is_empty());
}

/// A whole, usable β̂ fit of `preset`'s corpus of fingerprint `fp` in the cache's fit file
/// (sizes 10..300 on L = 2·N^(−0.42) + 0.1; no full report); its β̂.
fn cache_fit(root: &Path, preset: &crate::presets::Preset, fp: &str) -> f64 {
    let spec = super::scaling::ScalingSpec {
        sizes: None,
        points: 4,
        steps: preset.train.steps,
        seed: 0,
        seeds: 1,
        bootstrap: 20,
    };
    let sizes = [10u64, 30, 100, 300]
        .iter()
        .map(|&n| super::scaling::SizeResult {
            n,
            seed: 0,
            episodes_per_dataset: vec![n],
            heldout_loss: 2.0 * (n as f64).powf(-0.42) + 0.1,
            final_train_loss: 0.1,
            steps_per_s: 1.0,
        })
        .collect();
    let r = super::scaling::assemble(preset, &spec, vec!["d".into()], vec![], sizes, fp.into())
        .unwrap();
    assert!(r.usable, "{:?}", r.warnings);
    let r = super::scaling::store_report(root, preset, r).unwrap();
    let full = super::scaling_path(root, preset)
        .with_extension("")
        .join("report.json");
    std::fs::remove_file(full).unwrap();
    r.scaling.beta
}

#[test]
fn beta_hat_is_a_fit_of_this_corpus_or_a_fallback_said_in_run_json_and_the_table_header() {
    let mut f = fixture(&["uniform"], 1);
    f.req.preset.strategy.beta = None;
    f.req.preset.measure_beta = false;
    let out = run_with(&f, &FakeExecutor::new(), &Recorder::default()).unwrap();
    let meta: results::RunMeta = results::read_json(&f.req.out.join(results::RUN_FILE)).unwrap();
    let src = meta.beta_source.clone().unwrap();
    assert!(src.starts_with(super::FALLBACK), "{src}");
    assert_eq!(meta.beta, Some(crate::theory::check::PAPER_BETA));
    let fb = out
        .beta_fallback
        .clone()
        .expect("the outcome says it was a fallback");
    let mut a = crate::stats::aggregate::Analysis::new(&out.trials, &[], &[], "uniform");
    a.beta_fallback = Some(fb);
    let (main, _, _) = crate::report::sections::table1(&a);
    assert!(
        main.md.contains("[β̂ = 0.380, fallback: the paper's value"),
        "{}",
        main.md
    );
    let rep = crate::report::build(&[results::RunFolder::load(&f.req.out).unwrap()]).unwrap();
    assert!(rep.markdown.contains("fallback: the paper's value"));

    // A usable fit cached for this corpus's fingerprint is used ...
    let fp = meta.corpus_fingerprint.clone().unwrap();
    let beta = cache_fit(&f.root, &f.req.preset, &fp);
    assert!((beta - 0.42).abs() < 1e-3, "{beta}");
    f.req.out = f.root.join("run2");
    let out = run_with(&f, &FakeExecutor::new(), &Recorder::default()).unwrap();
    assert!(out.beta_fallback.is_none());
    let meta: results::RunMeta = results::read_json(&f.req.out.join(results::RUN_FILE)).unwrap();
    assert_eq!(meta.beta, Some(beta));
    assert!(meta.beta_source.unwrap().starts_with("measured"));
    assert!(f.req.out.join(results::SCALING_FILE).is_file());

    // ... and one of another corpus is stale.
    cache_fit(&f.root, &f.req.preset, "another corpus");
    f.req.out = f.root.join("run3");
    let out = run_with(&f, &FakeExecutor::new(), &Recorder::default()).unwrap();
    assert!(out.beta_fallback.is_some());
}

#[test]
fn a_folder_of_other_inputs_is_refused_naming_the_field_and_execution_settings_resume() {
    let f = fixture(&["uniform"], 2);
    // The smoke manifest as the fixture's checkout holds it.
    let manifest = f.root.join("envs/collect/corpus/corpus-smoke.toml");
    std::fs::create_dir_all(manifest.parent().unwrap()).unwrap();
    std::fs::write(&manifest, "[corpus]\n# one\n").unwrap();
    run_with(&f, &FakeExecutor::new(), &Recorder::default()).unwrap();
    let run_json = f.req.out.join(results::RUN_FILE);
    let before = results::read_trials(&f.req.out).unwrap();
    let meta: results::RunMeta = results::read_json(&run_json).unwrap();
    let rec = meta.fingerprint.clone().expect("a fingerprint is recorded");
    assert_eq!(
        rec["train.steps"],
        serde_json::json!(f.req.preset.train.steps)
    );
    assert_eq!(rec["eval_seed"], serde_json::json!(0));
    assert!(rec["code.sha256"].is_string(), "{rec:?}");
    assert!(rec["corpus.sha256"].is_string(), "{rec:?}");
    assert_eq!(rec["beta"], serde_json::json!(0.5));
    assert_eq!(
        rec["corpus_fingerprint"],
        serde_json::json!(meta.corpus_fingerprint)
    );

    // What does not change a trial: the preset's name-less run size fields, record, the
    // command line. The folder resumes, nothing is redone.
    let mut same = f.req.clone();
    same.preset.record = 3;
    same.preset.seeds = 5;
    same.preset.trials = 9;
    same.command = "another command line".into();
    let (exec, rec) = (FakeExecutor::new(), Recorder::default());
    let out = run_req(&f, &same, &exec, &rec).unwrap();
    assert_eq!((out.ran, out.logged_before), (0, 4));
    assert!(rec.warnings().is_empty(), "{:?}", rec.warnings());

    // Other inputs: refused before anything runs, in one line naming the folder and the field.
    let refused = |tweak: &dyn Fn(&mut RunRequest), needle: &str| {
        let mut g = f.req.clone();
        tweak(&mut g);
        let exec = FakeExecutor::new();
        let e = crate::errors::one_line(&run_req(&f, &g, &exec, &Recorder::default()).unwrap_err());
        assert!(
            e.contains(&f.req.out.display().to_string())
                && e.contains(needle)
                && e.contains("pass another --out or delete the folder"),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
        assert_eq!(exec.submitted().len(), 0, "nothing ran: {e}");
        assert_eq!(results::read_trials(&f.req.out).unwrap(), before);
    };
    let steps = f.req.preset.train.steps;
    refused(
        &|g| g.preset.train.steps = steps * 2,
        &format!("train.steps is {steps} there, {} now", steps * 2),
    );
    refused(
        &|g| {
            g.preset
                .train
                .policy
                .insert("lr".into(), toml::Value::Float(0.5));
        },
        "train.policy.lr is",
    );
    refused(&|g| g.preset.strategy.k += 1, "strategy.k is");
    refused(&|g| g.preset.max_steps += 1, "max_steps is");
    refused(
        &|g| g.preset.corpus = "envs/collect/corpus/corpus-ci.toml".into(),
        "corpus is smoke there",
    );
    // The same manifest name with other contents.
    std::fs::write(&manifest, "[corpus]\n# two\n").unwrap();
    refused(&|_| {}, "corpus.sha256 is");
    std::fs::write(&manifest, "[corpus]\n# one\n").unwrap();
    // Other code: an edited task module changes what a trial does.
    let task_src = f.root.join("envs/tasks/edited.py");
    std::fs::create_dir_all(task_src.parent().unwrap()).unwrap();
    std::fs::write(&task_src, "# a changed task\n").unwrap();
    refused(&|_| {}, "code.sha256 is");
    std::fs::remove_file(&task_src).unwrap();

    // Data that changed under the same preset: refused once the corpus is known, before the
    // quality stage rewrites quality.json.
    let ds = crate::corpus::dest_for(&f.root, &f.req.preset.corpus).join("a");
    std::fs::create_dir_all(ds.join("meta")).unwrap();
    std::fs::write(
        ds.join("meta/pyramidbench.json"),
        b"{\"fingerprint\": \"rebuilt\"}",
    )
    .unwrap();
    let exec = FakeExecutor::new();
    let e = crate::errors::one_line(&run_with(&f, &exec, &Recorder::default()).unwrap_err());
    assert!(e.contains("corpus_fingerprint is"), "{e}");
    assert_eq!(exec.count("pycall:quality_score"), 0);
    assert_eq!(exec.count("train"), 0);
    std::fs::remove_dir_all(ds.join("meta")).unwrap();

    // A folder made before fingerprints resumes with one warning; the current fingerprint is
    // recorded, so the next resume is silent and checked.
    let mut legacy: serde_json::Value = results::read_json(&run_json).unwrap();
    legacy.as_object_mut().unwrap().remove("fingerprint");
    std::fs::write(&run_json, serde_json::to_vec(&legacy).unwrap()).unwrap();
    let rec = Recorder::default();
    let out = run_with(&f, &FakeExecutor::new(), &rec).unwrap();
    assert_eq!(out.ran, 0);
    assert_eq!(rec.warnings(), vec![super::legacy_warning(&f.req.out)]);
    let meta: results::RunMeta = results::read_json(&run_json).unwrap();
    assert!(meta.fingerprint.is_some());
    let rec = Recorder::default();
    run_with(&f, &FakeExecutor::new(), &rec).unwrap();
    assert!(rec.warnings().is_empty(), "{:?}", rec.warnings());
    refused(&|g| g.preset.strategy.eta *= 2.0, "strategy.eta is");
}

#[test]
fn a_beta_hat_that_changed_since_the_folder_was_made_is_refused_and_the_report_flags_mixed_inputs()
{
    let mut f = fixture(&["uniform"], 1);
    f.req.preset.strategy.beta = None;
    f.req.preset.measure_beta = false;
    run_with(&f, &FakeExecutor::new(), &Recorder::default()).unwrap();
    let meta: results::RunMeta = results::read_json(&f.req.out.join(results::RUN_FILE)).unwrap();
    // A fit of this corpus appears in the cache after the run: a resume would train with
    // another β̂ than the folder's policies were trained with.
    let beta = cache_fit(
        &f.root,
        &f.req.preset,
        &meta.corpus_fingerprint.clone().unwrap(),
    );
    let exec = FakeExecutor::new();
    let e = crate::errors::one_line(&run_with(&f, &exec, &Recorder::default()).unwrap_err());
    assert!(
        e.contains(&format!("beta is 0.38 there, {beta} now")),
        "{e}"
    );
    assert_eq!(exec.count("train"), 0);

    // A new folder with that β̂ and another step count: the report of both says its Table 1
    // mixes inputs, naming the first field that differs.
    let run1 = f.req.out.clone();
    f.req.out = f.root.join("run2");
    f.req.preset.train.steps += 1;
    run_with(&f, &FakeExecutor::new(), &Recorder::default()).unwrap();
    let load = |d: &Path| results::RunFolder::load(d).unwrap();
    let rep = crate::report::build(&[load(&run1), load(&f.req.out)]).unwrap();
    assert!(
        rep.markdown
            .contains("Table 1 combines runs made with other inputs")
            && rep.markdown.contains(&format!(
                "beta is 0.38 in {}, {beta} in {}",
                run1.display(),
                f.req.out.display()
            )),
        "{}",
        rep.markdown
    );
    // One folder alone, or two of the same inputs: no such note.
    let rep = crate::report::build(&[load(&run1)]).unwrap();
    assert!(!rep.markdown.contains("other inputs"));
    f.req.out = f.root.join("run3");
    run_with(&f, &FakeExecutor::new(), &Recorder::default()).unwrap();
    let rep = crate::report::build(&[load(&f.root.join("run2")), load(&f.req.out)]).unwrap();
    assert!(!rep.markdown.contains("other inputs"), "{}", rep.markdown);
}

#[test]
fn two_processes_preparing_one_corpus_build_each_dataset_once() {
    // Collecting takes a while (as a real simulation does), so both start while nothing is
    // built; without the lock on the manifest's folder each would build all four datasets.
    let f = fixture(&["uniform"], 1);
    let slow = || {
        FakeExecutor::failing(|u| {
            if u.payload["function"] == "collect_by_name" {
                std::thread::sleep(std::time::Duration::from_millis(150));
            }
            None
        })
    };
    let start = std::sync::Barrier::new(2);
    let (counts, waited): (Vec<usize>, Vec<bool>) = std::thread::scope(|s| {
        let handles: Vec<_> = (0..2)
            .map(|_| {
                s.spawn(|| {
                    let (exec, rec) = (slow(), Recorder::default());
                    let catalog = FakeCatalog {
                        heldout_manifest: f.req.preset.heldout.clone(),
                    };
                    let cx = Context {
                        root: &f.root,
                        exec: &exec,
                        reporter: &rec,
                        catalog: &catalog,
                    };
                    start.wait();
                    let p = prepare_corpus(&cx, &f.req.preset).unwrap();
                    assert_eq!((p.datasets.len(), p.heldout.len()), (3, 1));
                    let waited = rec.events().iter().any(|e| {
                        matches!(e, Event::Info(l) if l.contains("waiting for another bench process"))
                    });
                    (exec.count("pycall:collect_by_name"), waited)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).unzip()
    });
    assert_eq!(counts.iter().sum::<usize>(), 4, "{counts:?}");
    assert!(
        waited.iter().any(|w| *w),
        "one of them waited for the other"
    );
}

#[test]
fn training_recordings_carry_the_gram_cosines_norms_and_collapse() {
    use crate::results::{WeightKind, WeightRow};
    let row = |step, kind, index, name: &str, value| WeightRow {
        step,
        kind,
        index,
        name: name.into(),
        value,
    };
    // Tier 3 empty (no gradient, no Gram rows); at step 10 the Gram of tiers 1 and 2 is
    // [[1, 0.6], [0.6, 4]]: cos = 0.6 / (1 x 2) = 0.3 by hand, norms 1 and 2.
    let mut rows = vec![
        row(0, WeightKind::WeightTier, 1, "tier1", 0.5),
        row(0, WeightKind::WeightTier, 2, "tier2", 0.5),
        row(0, WeightKind::WeightTier, 3, "tier3", 0.0),
        row(0, WeightKind::WeightDataset, 0, "d0", 1.0),
    ];
    for (a, b, v) in [(1, 1, 1.0), (1, 2, 0.6), (2, 1, 0.6), (2, 2, 4.0)] {
        let name = format!("tier{a}.tier{b}");
        rows.push(row(10, WeightKind::Gram, (a - 1) * 3 + b - 1, &name, v));
    }
    rows.push(row(10, WeightKind::Collapse, 2, "tier2", 0.96));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.rrd");
    record_training(&rows, "pyramidmix", 1, "smoke", &path).unwrap();
    let got = crate::recording::rrd_scalars(&std::fs::read(&path).unwrap());
    assert_eq!(got["/train/gram/cos/tier1_tier2"], vec![0.3]);
    assert_eq!(got["/train/gram/norm/tier1"], vec![1.0]);
    assert_eq!(got["/train/gram/norm/tier2"], vec![2.0]);
    assert_eq!(got["/train/collapse/tier2"], vec![0.96]);
    assert!(
        !got.contains_key("/train/gram/cos/tier1_tier3"),
        "no Gram for the empty tier"
    );
    assert!(!got.contains_key("/train/gram/norm/tier3"));
}
