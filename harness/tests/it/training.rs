//! Training through worker processes: a training killed mid-run resumes from its last
//! checkpoint and ends exactly where an unbroken run ends (every logged loss and weight equal).
use pyramidbench::mixture::StrategyConfig;
use pyramidbench::training::{TrainDataset, TrainJob, TrainOutput};
use pyramidbench::workers::{Pool, PoolOptions};
use std::path::{Path, PathBuf};
use std::time::Duration;

fn pool(log: &Path) -> Pool {
    let mut opts = PoolOptions::new(pyramidbench::paths::project_root().unwrap(), 1).unwrap();
    opts.exe = Some(PathBuf::from(env!("CARGO_BIN_EXE_bench")));
    opts.log_dir = log.to_path_buf();
    Pool::new(opts).unwrap()
}

fn synthetic_datasets(dir: &Path) -> Vec<TrainDataset> {
    let root = pyramidbench::paths::project_root().unwrap();
    pyramidbench::python::start(&root).unwrap();
    let specs = [
        ("clean", 0.0, 0.0),
        ("noisy", 0.3, 0.0),
        ("corrupt", 0.0, 0.5),
    ];
    let mut out = Vec::new();
    let robots = ["Panda", "Sawyer", "IIWA"];
    for (i, (name, noise, corrupt)) in specs.iter().enumerate() {
        let path = dir.join(name);
        let robot = robots[i];
        pyo3::Python::attach(|py| {
            pyramidbench::jobs::pycall(
                py,
                "policies.synthetic",
                "write_synthetic",
                &serde_json::json!({
                    "root": path.to_string_lossy(), "n_episodes": 6, "length": 20, "seed": i,
                    "label_noise": noise, "corrupt_fraction": corrupt,
                    "embodiments": [robot],
                }),
            )
        })
        .map(|_| ())
        .or_else(|e| {
            // write_synthetic returns a Path, which JSON cannot hold; the folder is what counts
            if path.join("meta/info.json").is_file() {
                Ok(())
            } else {
                Err(e)
            }
        })
        .unwrap();
        out.push(TrainDataset {
            name: name.to_string(),
            path: path.to_string_lossy().into_owned(),
            quality: [3.0, 2.0, 1.0][i],
            size: 6,
            embodiments: vec![robot.to_string()],
            tasks: Vec::new(),
        });
    }
    out
}

fn job(datasets: &[TrainDataset], out: &Path) -> TrainJob {
    TrainJob {
        method: "pyramidmix".into(),
        seed: 3,
        strategy: StrategyConfig::default(),
        datasets: datasets.to_vec(),
        steps: 80,
        batch: 64,
        alignment_batch: 32,
        trainer: serde_json::json!({"model": "mlp", "lr": 1e-3}),
        out_dir: out.to_string_lossy().into_owned(),
        checkpoint_every: 10,
        log_every: 1,
        heldout_paths: Vec::new(),
        validation_paths: Vec::new(),
    }
}

fn run(pool: &Pool, j: TrainJob) -> TrainOutput {
    let mut out = None;
    pool.run(vec![j], |_, r| out = Some(r.expect("training finishes")))
        .unwrap();
    out.unwrap()
}

#[test]
fn a_killed_training_resumes_to_the_same_result() {
    let tmp = tempfile::tempdir().unwrap();
    let data = synthetic_datasets(tmp.path());
    let p = pool(tmp.path());

    let straight = run(&p, job(&data, &tmp.path().join("straight")));
    assert_eq!(straight.resumed_from, 0);
    assert!(
        straight.updates > 0,
        "pyramidmix updates its weights online"
    );

    let broken_dir = tmp.path().join("broken");
    let pids = p.pids();
    let state = broken_dir.join("scheduler.json");
    let killer = std::thread::spawn(move || {
        for _ in 0..3000 {
            std::thread::sleep(Duration::from_millis(10));
            if state.is_file() {
                if let Some(pid) = pids.lock().unwrap().iter().flatten().next().copied() {
                    // SAFETY: killing our own child worker.
                    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
                    return true;
                }
            }
        }
        false
    });
    let resumed = run(&p, job(&data, &broken_dir));
    assert!(killer.join().unwrap(), "the worker was killed mid-training");
    assert!(
        resumed.resumed_from > 0,
        "the retry resumed from a checkpoint"
    );
    assert_eq!(resumed.final_loss.to_bits(), straight.final_loss.to_bits());
    assert_eq!(
        resumed.final_dataset_weights,
        straight.final_dataset_weights
    );
    let a = std::fs::read_to_string(&straight.weights_csv).unwrap();
    let b = std::fs::read_to_string(&resumed.weights_csv).unwrap();
    assert_eq!(a, b, "every logged loss, weight and alignment is identical");
}

#[test]
fn heldout_paths_give_a_heldout_loss_or_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let datasets = synthetic_datasets(&tmp.path().join("data"));
    let pool = pool(&tmp.path().join("logs"));
    let mut j = job(&datasets[..2], &tmp.path().join("a"));
    j.method = "uniform".into();
    j.steps = 20;
    j.trainer["max_episodes_per_dataset"] = serde_json::json!([2, 1]);
    j.heldout_paths = vec![datasets[2].path.clone()];
    let out = run(&pool, j.clone());
    let loss = out.heldout_loss.expect("a held-out loss");
    assert!(loss.is_finite() && loss > 0.0, "{loss}");
    // A held-out path that is not a dataset is an error, not a silent None.
    j.out_dir = tmp.path().join("b").to_string_lossy().into_owned();
    j.heldout_paths = vec![tmp.path().join("missing").to_string_lossy().into_owned()];
    let mut err = None;
    pool.run(vec![j], |_, r| err = r.err()).unwrap();
    assert!(err.expect("an error").contains("heldout_loss"));
}

#[test]
fn alignment_variants_train_and_log_their_alignments() {
    use pyramidbench::results::{read_weights, WeightKind};
    let tmp = tempfile::tempdir().unwrap();
    let data = synthetic_datasets(&tmp.path().join("data"));
    let p = pool(&tmp.path().join("logs"));
    // The "clean" synthetic dataset stands in for the clean held-out split.
    let validation = vec![data[0].path.clone()];
    for method in [
        "pyramidmix-heldout-align",
        "pyramidmix-loo",
        "pyramidmix-anchored",
    ] {
        let mut j = job(&data, &tmp.path().join(method));
        j.method = method.into();
        j.steps = 30;
        j.validation_paths = validation.clone();
        let out = run(&p, j);
        assert!(out.updates > 0, "{method} updates online");
        let rows = read_weights(Path::new(&out.weights_csv)).unwrap();
        let at = |kind: WeightKind| rows.iter().filter(|r| r.kind == kind).count();
        // One G_k and one |g_k| per tier per update.
        assert_eq!(
            at(WeightKind::Alignment),
            3 * out.updates as usize,
            "{method}"
        );
        assert_eq!(
            at(WeightKind::GradNorm),
            3 * out.updates as usize,
            "{method}"
        );
        assert!(rows
            .iter()
            .filter(|r| r.kind == WeightKind::GradNorm)
            .all(|r| r.value.is_finite() && r.value > 0.0));
        assert!(rows
            .iter()
            .filter(|r| r.kind == WeightKind::Alignment)
            .all(|r| (-1.0..=1.0).contains(&r.value)));
        if method == "pyramidmix-anchored" {
            for (w, a) in out.final_tier_weights.iter().zip(&out.initial_tier_weights) {
                assert!(
                    *w >= a / 2.0 - 1e-12 && *w <= a * 2.0 + 1e-12,
                    "{w} vs w* {a}"
                );
            }
        }
    }
    // The held-out target without a held-out split is an error naming what is missing.
    let mut j = job(&data, &tmp.path().join("no-validation"));
    j.method = "pyramidmix-heldout-align".into();
    j.steps = 30;
    let mut err = None;
    p.run(vec![j], |_, r| err = r.err()).unwrap();
    let e = err.expect("an error");
    assert!(e.contains("validation_paths"), "{e}");
}

#[test]
fn two_batch_and_trajectory_variants_train_and_log_their_gram() {
    use pyramidbench::results::{read_weights, WeightKind};
    let tmp = tempfile::tempdir().unwrap();
    let data = synthetic_datasets(&tmp.path().join("data"));
    let p = pool(&tmp.path().join("logs"));
    let mut gram = Vec::new();
    for method in ["pyramidmix", "pyramidmix-two-batch", "align-trajectories"] {
        let mut j = job(&data, &tmp.path().join(method));
        j.method = method.into();
        j.steps = 20;
        // 4 whole episodes of 20 frames per tier for align-trajectories (80 frames).
        j.alignment_batch = 4;
        let out = run(&p, j);
        assert!(out.updates > 0, "{method} updates online");
        let rows = read_weights(Path::new(&out.weights_csv)).unwrap();
        let g: Vec<f64> = rows
            .iter()
            .filter(|r| r.kind == WeightKind::Gram)
            .map(|r| r.value)
            .collect();
        // The whole 3 x 3 Gram per update, finite, and symmetric (a cross Gram is symmetrised).
        assert_eq!(g.len(), 9 * out.updates as usize, "{method}");
        for m in g.chunks(9) {
            assert!(m.iter().all(|v| v.is_finite()), "{method}: {m:?}");
            for (a, b) in [(1, 3), (2, 6), (5, 7)] {
                assert!(
                    (m[a] - m[b]).abs() <= 1e-9 * m[a].abs().max(1e-12),
                    "{method}: {m:?}"
                );
            }
        }
        assert!(rows
            .iter()
            .filter(|r| r.kind == WeightKind::Alignment)
            .all(|r| (-1.0..=1.0).contains(&r.value)));
        gram.push(g);
    }
    // Same seed and first batch: the two-batch and trajectory Grams are not the one-batch one.
    assert_ne!(gram[0], gram[1]);
    assert_ne!(gram[0], gram[2]);
}

#[test]
fn scheduler_state_floats_round_trip_exactly() {
    // A resumed run reads its tier weights back from JSON: every f64 must parse to the very
    // value written (serde_json's float_roundtrip), or the resume drifts by an ulp.
    let w = 0.094_578_088_354_444_05_f64;
    let back: f64 = serde_json::from_str(&serde_json::to_string(&w).unwrap()).unwrap();
    assert_eq!(back.to_bits(), w.to_bits());
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    for _ in 0..200_000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let v = (x >> 11) as f64 / (1u64 << 53) as f64;
        let back: f64 = serde_json::from_str(&serde_json::to_string(&v).unwrap()).unwrap();
        assert_eq!(back.to_bits(), v.to_bits(), "{v}");
    }
}
