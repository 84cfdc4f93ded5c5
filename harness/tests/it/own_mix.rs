//! `bench mix` (issue 31) through the binary: MetaWorld datasets (state float32[40], action
//! float32[4]: not the robosuite corpus's shapes) collected by `envs/collect/demo/metaworld.py`
//! and scored against MetaWorld held-out episodes; a robosuite-shaped dataset, a dataset of other
//! features and a missing folder are refused in one line before any proxy trains.
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn python(script_args: &[&str]) -> String {
    let out = Command::new(root().join(".venv/bin/python"))
        .current_dir(root())
        .args(["-W", "ignore"])
        .args(script_args)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{script_args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A one-episode dataset of state width `sdim` and action width `adim` (the one writer).
fn synthetic(dir: &Path, robot: &str, sdim: usize, adim: usize) -> PathBuf {
    let script = format!(
        "import numpy as np\n\
         from envs.collect.lerobot_v3 import EpisodeData, write_dataset\n\
         rng = np.random.default_rng(0)\n\
         ep = EpisodeData(task='open the drawer', embodiment='{robot}',\n\
             states=rng.normal(size=(8, {sdim})).astype(np.float32),\n\
             actions=rng.uniform(-1, 1, size=(8, {adim})).astype(np.float32),\n\
             success=np.zeros(8, dtype=bool))\n\
         write_dataset(r'{}', [ep], fps=20, profile='teleop', robot_type='{robot}')\n",
        dir.display()
    );
    python(&["-c", &script]);
    dir.to_path_buf()
}

fn bench(cache: &Path, args: &[String]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .env("PYRAMIDBENCH_CACHE", cache)
        .output()
        .expect("bench runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).trim().to_string(),
    )
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// numpy's default percentile (linear between order statistics).
fn percentile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p / 100.0;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

#[test]
fn metaworld_datasets_get_weights_and_other_shapes_are_refused_in_one_line() {
    let t = tempfile::tempdir().unwrap();
    let cache = t.path().join("cache");
    let mw = t.path().join("mw");
    let built: serde_json::Value = serde_json::from_str(
        python(&[
            "-m",
            "envs.collect.demo.metaworld",
            "--out",
            &s(&mw),
            "--episodes",
            "2",
        ])
        .trim(),
    )
    .unwrap();
    let list = |k: &str| -> Vec<String> {
        built[k]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap().to_string())
            .collect()
    };
    let (datasets, heldout) = (list("datasets"), list("heldout"));
    let out = t.path().join("out").join("mix.json");
    let call = |extra: &[String], held: &[String]| -> Vec<String> {
        let mut a = vec!["mix".to_string()];
        a.extend(extra.iter().cloned());
        a.push("--heldout".into());
        a.extend(held.iter().cloned());
        a.extend(
            [
                "--preset",
                "smoke",
                "--proxy-seeds",
                "2",
                "--proxy-steps",
                "30",
                "--workers",
                "2",
                "--out",
            ]
            .map(String::from),
        );
        a.push(s(&out));
        a
    };

    // Refusals first: one line naming the culprit, before any proxy trains or file is written.
    let robosuite = synthetic(&t.path().join("robosuite-panda"), "Panda", 40, 7);
    let joints = synthetic(&t.path().join("twelve-joints"), "so100", 12, 4);
    let missing = t.path().join("no-such-dataset");
    let mut with_robosuite = datasets.clone();
    with_robosuite.push(s(&robosuite));
    let mut with_joints = datasets.clone();
    with_joints.insert(1, s(&joints));
    let cases: Vec<(Vec<String>, Vec<String>, Vec<&str>)> = vec![
        (
            with_robosuite,
            heldout.clone(),
            vec![
                "dataset 'robosuite-panda'",
                "action is 'action' float32[7]",
                "float32[4]",
                "mw-kinesthetic",
            ],
        ),
        (
            with_joints,
            heldout.clone(),
            vec!["dataset 'twelve-joints'", "'observation.state' float32[12]"],
        ),
        (
            datasets.clone(),
            vec![s(&robosuite)],
            vec!["--heldout", "robosuite-panda", "float32[7]"],
        ),
        (
            vec![datasets[0].clone(), s(&missing)],
            heldout.clone(),
            vec!["no-such-dataset", "no such dataset folder"],
        ),
        (
            datasets.clone(),
            vec![datasets[0].clone()],
            vec!["'mw-kinesthetic' is also a dataset"],
        ),
    ];
    for (ds, held, needles) in cases {
        let (code, _, err) = bench(&cache, &call(&ds, &held));
        assert_ne!(code, 0, "{ds:?} accepted");
        assert_eq!(err.lines().count(), 1, "not one line: {err}");
        assert!(err.starts_with("error: "), "{err}");
        for n in needles {
            assert!(err.contains(n), "'{n}' not in: {err}");
        }
        assert!(!out.exists(), "a refused call wrote {}", out.display());
        assert!(
            !cache.join("quality").exists(),
            "a refused call trained proxies"
        );
    }

    // The MetaWorld datasets against MetaWorld held-out episodes.
    let (code, stdout, err) = bench(&cache, &call(&datasets, &heldout));
    assert_eq!(code, 0, "bench mix failed: {err}");
    for needle in [
        "Weights per tier",
        "| Tier | Datasets | q_k | D_k | Weight |",
        "| Dataset | Episodes | Embodiments | q (mean) |",
        "action 'action' float32[4]",
        "Kendall's τ",
        "## Caveats",
    ] {
        assert!(stdout.contains(needle), "'{needle}' not in:\n{stdout}");
    }
    for d in &datasets {
        let name = Path::new(d).file_name().unwrap().to_string_lossy();
        assert!(stdout.contains(&format!("| {name} |")), "{name}:\n{stdout}");
    }
    let md = std::fs::read_to_string(out.with_extension("md")).unwrap();
    assert!(
        stdout.starts_with(&md),
        "the printed Markdown is the file's"
    );
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(j["features"]["action"]["dim"], 4);
    assert_eq!(j["features"]["state"]["dim"], 40);
    let rows = j["datasets"].as_array().unwrap();
    assert_eq!(rows.len(), datasets.len());
    let q: Vec<f64> = rows.iter().map(|r| r["q"].as_f64().unwrap()).collect();
    for r in rows {
        let per: Vec<f64> = r["q_per_seed"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(per.len(), 2);
        assert!((r["q"].as_f64().unwrap() - (per[0] + per[1]) / 2.0).abs() < 1e-12);
    }
    // Tiers: the paper's K = 3 rule by hand (Tier 1 q >= q75, Tier 3 q < q25).
    let mut sorted = q.clone();
    sorted.sort_by(f64::total_cmp);
    let (q25, q75) = (percentile(&sorted, 25.0), percentile(&sorted, 75.0));
    for (r, &qi) in rows.iter().zip(&q) {
        let want = if qi >= q75 {
            1
        } else if qi >= q25 {
            2
        } else {
            3
        };
        assert_eq!(r["tier"].as_u64().unwrap(), want, "{r}");
    }
    // Weights: per dataset sum to 1, each = its tier's weight split uniformly; per tier, with
    // no coverage constraint (μ = 0), w_k ∝ q_k^α with q_k the members' mean q (Eq. 2).
    let w: Vec<f64> = rows.iter().map(|r| r["weight"].as_f64().unwrap()).collect();
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    let tiers = j["tiers"].as_array().unwrap();
    let alpha = j["alpha"].as_f64().unwrap();
    assert_eq!(j["mu"].as_f64(), Some(0.0));
    let pow: Vec<f64> = tiers
        .iter()
        .map(|t| {
            let members: Vec<&str> = t["datasets"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap())
                .collect();
            let qs: Vec<f64> = rows
                .iter()
                .filter(|r| members.contains(&r["name"].as_str().unwrap()))
                .map(|r| r["q"].as_f64().unwrap())
                .collect();
            if qs.is_empty() {
                return 0.0;
            }
            let qk = qs.iter().sum::<f64>() / qs.len() as f64;
            assert!((t["q"].as_f64().unwrap() - qk).abs() < 1e-9);
            for r in rows
                .iter()
                .filter(|r| members.contains(&r["name"].as_str().unwrap()))
            {
                let share = t["weight"].as_f64().unwrap() / qs.len() as f64;
                assert!((r["weight"].as_f64().unwrap() - share).abs() < 1e-12, "{r}");
            }
            qk.powf(alpha)
        })
        .collect();
    let total: f64 = pow.iter().sum();
    for (t, p) in tiers.iter().zip(&pow) {
        assert!(
            (t["weight"].as_f64().unwrap() - p / total).abs() < 1e-9,
            "{t} vs {}",
            p / total
        );
    }
    assert!(j["kendall_tau"].as_f64().is_some());
    assert!(j["beta_source"]
        .as_str()
        .unwrap()
        .starts_with("fallback: the paper's value"));

    // Determinism: the same command again gives the same numbers (now from the cache).
    let first = std::fs::read(&out).unwrap();
    let (code, _, err) = bench(&cache, &call(&datasets, &heldout));
    assert_eq!(code, 0, "{err}");
    let again: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let before: serde_json::Value = serde_json::from_slice(&first).unwrap();
    assert_eq!(again["datasets"], before["datasets"]);
    assert_eq!(again["tiers"], before["tiers"]);
    assert_eq!(again["cached_units"], 10);
}
