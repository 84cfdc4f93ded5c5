//! Issue 33, cases 3 and 11 (plan cache): a baseline cache entry is used only when it is whole
//! and its own: its key parts, a checksum naming its key, method, seed and evaluation seed over
//! its content, and exactly the planned trials. A duplicated, flipped, torn or foreign entry is
//! named in one warning, moved aside and not used, and the next store replaces it. Plan rates
//! likewise: their own key and positive finite rates, else named, moved aside, measured again.
//! β̂ fits likewise: a checksum over their content, their corpus, and values that are the fit of
//! their own measured points, else named, moved aside, measured again.
use pyramidbench::engine::policy_cache::{self as reuse, KeyParts};
use pyramidbench::results::{Split, TrialRecord, TRIALS_FILE};
use pyramidbench::training::TrainOutput;
use std::path::Path;

const CELLS: [(&str, &str); 2] = [("stack", "Panda"), ("stack", "UR5e")];

fn parts(eval_seed: u64) -> KeyParts {
    KeyParts {
        format: 1,
        corpus: "c".into(),
        code: "x".into(),
        preset: serde_json::json!({"lr": 1e-3}),
        job: serde_json::json!({"method": "uniform"}),
        cells: CELLS
            .iter()
            .map(|(t, r)| ("robosuite".into(), t.to_string(), r.to_string()))
            .collect(),
        control: "Native".into(),
        trials: 2,
        max_steps: None,
        eval_seed,
    }
}

fn trials(eval_seed: u64) -> Vec<TrialRecord> {
    let mut out = Vec::new();
    for (task, robot) in CELLS {
        for t in 0..2 {
            out.push(TrialRecord {
                method: "uniform".into(),
                seed: 0,
                task: task.into(),
                embodiment: robot.into(),
                split: if robot == "Panda" {
                    Split::Seen
                } else {
                    Split::Unseen
                },
                trial: t,
                trial_seed: pyramidbench::seed::trial_seed(eval_seed, task, robot, t),
                success: false,
                steps: 25,
                ret: 0.5,
                wall_s: 1.0,
                progress: 0.25,
                error: None,
                fault: None,
            });
        }
    }
    out
}

fn train() -> TrainOutput {
    TrainOutput {
        method: "uniform".into(),
        seed: 0,
        policy_path: "/p.pt".into(),
        weights_csv: "/w.csv".into(),
        steps: 20,
        resumed_from: 0,
        final_loss: 0.5,
        heldout_loss: Some(0.6),
        steps_per_s: 10.0,
        updates: 0,
        alpha: None,
        mu: None,
        initial_tier_weights: vec![],
        final_tier_weights: vec![],
        final_dataset_weights: vec![],
    }
}

fn store(root: &Path, p: &KeyParts) -> std::path::PathBuf {
    let key = reuse::store(root, p, &trials(p.eval_seed), &[], &train()).unwrap();
    reuse::cache_root(root).join(key)
}

/// `load_checked` of `p`, with the warnings it gave.
fn load(root: &Path, p: &KeyParts) -> (Option<reuse::Entry>, Vec<String>) {
    let mut warnings = Vec::new();
    let e = reuse::load_checked(root, p, "uniform", 0, &mut |w| warnings.push(w)).unwrap();
    (e, warnings)
}

fn refused(root: &Path, p: &KeyParts, dir: &Path, needle: &str) {
    let (e, w) = load(root, p);
    assert!(e.is_none(), "a bad entry was used ({needle})");
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains(&dir.display().to_string()) && w[0].contains(needle),
        "{w:?}"
    );
    assert!(!dir.exists(), "moved aside");
    // The next store replaces it, and that entry is used.
    assert_eq!(store(root, p), dir);
    let (e, w) = load(root, p);
    assert!(e.is_some() && w.is_empty(), "{w:?}");
}

#[test]
fn a_bad_baseline_entry_is_named_moved_aside_and_rebuilt() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let p = parts(0);
    let dir = store(root, &p);
    let (e, w) = load(root, &p);
    assert_eq!(e.expect("a whole entry is used").trials, trials(0));
    assert!(w.is_empty());
    let log = dir.join(TRIALS_FILE);
    let text = std::fs::read_to_string(&log).unwrap();
    let first = text.lines().next().unwrap();

    // One line four times: the right count, not the planned trials.
    std::fs::write(&log, format!("{first}\n").repeat(4)).unwrap();
    refused(root, &p, &dir, "checksum");
    // Outcomes flipped to success.
    std::fs::write(&log, text.replace("\"success\":false", "\"success\":true")).unwrap();
    refused(root, &p, &dir, "checksum");
    // Torn: the last line cut short.
    std::fs::write(&log, &text[..text.len() - 20]).unwrap();
    refused(root, &p, &dir, "checksum");
    // Another (method, seed)'s checksum file copied in.
    let sum = dir.join("checksum.json");
    let s = std::fs::read_to_string(&sum).unwrap();
    std::fs::write(&sum, s.replace("\"uniform\"", "\"temperature\"")).unwrap();
    refused(root, &p, &dir, "temperature");
    // Trials of another evaluation seed with a consistent checksum: not this key's episodes.
    let other = parts(7);
    let dir7 = store(root, &other);
    let (e, _) = load(root, &other);
    assert!(e.is_some());
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::rename(&dir7, &dir).unwrap();
    let (e, w) = load(root, &p);
    assert!(e.is_none() && w.len() == 1, "{w:?}");
}

#[test]
fn plan_rates_with_another_key_or_a_negative_rate_are_not_used() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let preset = pyramidbench::presets::load("smoke").unwrap();
    let path = pyramidbench::estimate::rates_path(root, &preset);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let good = serde_json::json!({
        "train_step_s": 0.01, "proxy_fixed_s": 5.0, "proxy_step_s": 0.1,
        "control_step_s": 0.002, "steps_per_trial": {"drawer": 200.0},
        "collect_episode_s": 0.5, "collect_dataset": "d", "measured_at": "t",
        "load_average": "1", "key": pyramidbench::estimate::rates_key(&preset),
    });
    let load = || {
        let mut w = Vec::new();
        let r = pyramidbench::estimate::cached_rates(root, &preset, &mut |x| w.push(x));
        (r, w)
    };
    std::fs::write(&path, good.to_string()).unwrap();
    let (r, w) = load();
    assert!(r.is_some() && w.is_empty(), "{w:?}");
    for (field, value) in [
        ("control_step_s", serde_json::json!(-0.002)),
        ("key", serde_json::json!("0123456789abcdef")),
        ("steps_per_trial", serde_json::json!({"drawer": -1.0})),
    ] {
        let mut bad = good.clone();
        bad[field] = value;
        std::fs::write(&path, bad.to_string()).unwrap();
        let (r, w) = load();
        assert!(r.is_none(), "{field}: a bad entry was used");
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains(&path.display().to_string()), "{w:?}");
        assert!(!path.exists(), "moved aside");
    }
}

/// A whole, usable β̂ fit of the smoke preset's corpus: sizes 10, 30, 100, 300 on
/// L = 2·N^(−0.4) + 0.1 exactly.
fn beta_fit(preset: &pyramidbench::presets::Preset) -> scaling::ScalingReport {
    let spec = scaling::ScalingSpec {
        sizes: None,
        points: 4,
        steps: preset.train.steps,
        seed: 0,
        seeds: 1,
        bootstrap: 20,
    };
    let sizes = [10u64, 30, 100, 300]
        .iter()
        .map(|&n| scaling::SizeResult {
            n,
            seed: 0,
            episodes_per_dataset: vec![n - n / 2, n / 2],
            heldout_loss: 2.0 * (n as f64).powf(-0.4) + 0.1,
            final_train_loss: 0.1,
            steps_per_s: 1.0,
        })
        .collect();
    let r = scaling::assemble(
        preset,
        &spec,
        vec!["a".into(), "b".into()],
        vec!["h".into()],
        sizes,
        "fp".into(),
    )
    .unwrap();
    assert!(r.usable, "{:?}", r.warnings);
    r
}

use pyramidbench::engine::scaling;

#[test]
fn a_bad_beta_fit_is_named_moved_aside_and_rebuilt() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let preset = pyramidbench::presets::load("smoke").unwrap();
    let good = scaling::store_report(root, &preset, beta_fit(&preset)).unwrap();
    let path = pyramidbench::engine::scaling_path(root, &preset);
    let text = std::fs::read_to_string(&path).unwrap();
    let load = || {
        let mut w = Vec::new();
        let s =
            pyramidbench::engine::measured_scaling(root, &preset, Some("fp"), &mut |x| w.push(x));
        (s, w)
    };
    let (s, w) = load();
    let s = s.expect("a whole fit is used");
    assert!(
        (s.beta - 0.4).abs() < 1e-3 && w.is_empty(),
        "{} {w:?}",
        s.beta
    );
    // Another corpus's fingerprint: stale, not used, but no fault and left in place.
    let mut w = Vec::new();
    let other =
        pyramidbench::engine::measured_scaling(root, &preset, Some("x"), &mut |x| w.push(x));
    assert!(other.is_none() && w.is_empty() && path.exists());

    // A changed report with its checksum recomputed: only the value checks can refuse it.
    let resum = |edit: &dyn Fn(&mut scaling::ScalingReport)| {
        let mut r = good.clone();
        edit(&mut r);
        r.checksum = Some(scaling::report_checksum(&r));
        serde_json::to_string_pretty(&r).unwrap()
    };
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let beta = v["beta"].as_f64().unwrap();
    let cases: Vec<(&str, String, &str)> = vec![
        ("torn", text[..text.len() / 2].to_string(), "unreadable"),
        (
            "NaN (as Python writes it)",
            text.replacen(&format!("\"beta\": {beta}"), "\"beta\": NaN", 1),
            "unreadable",
        ),
        (
            "edited, old checksum",
            text.replacen(&format!("\"beta\": {beta}"), "\"beta\": 0.9", 1),
            "checksum",
        ),
        (
            "no checksum",
            {
                let mut r = good.clone();
                r.checksum = None;
                serde_json::to_string(&r).unwrap()
            },
            "no checksum",
        ),
        (
            "another corpus's entry copied in",
            resum(&|r| r.corpus = "default".into()),
            "corpus 'default'",
        ),
        (
            "beta not the fit of its points",
            resum(&|r| r.scaling.beta = 0.9),
            "not the fit of its points",
        ),
        (
            "beta out of range",
            resum(&|r| r.scaling.beta = 7.0),
            "outside the fit's range",
        ),
        (
            "a loss not the measured one",
            resum(&|r| r.sizes[1].heldout_loss *= 1.5),
            "not the measured size",
        ),
        (
            "a negative loss",
            resum(&|r| {
                r.sizes[2].heldout_loss = -1.0;
                r.scaling.points[2].loss = -1.0;
            }),
            "not a positive finite number",
        ),
        (
            "N not its episodes",
            resum(&|r| r.sizes[0].episodes_per_dataset = vec![3, 3]),
            "not the sum of its episodes",
        ),
        (
            "an unusable fit in the fit file",
            resum(&|r| r.usable = false),
            "says usable = false",
        ),
    ];
    for (what, bad, needle) in cases {
        std::fs::write(&path, bad).unwrap();
        let (s, w) = load();
        assert!(s.is_none(), "{what}: a bad fit was used");
        assert_eq!(w.len(), 1, "{what}: {w:?}");
        assert!(
            w[0].contains(&path.display().to_string()) && w[0].contains(needle),
            "{what}: {w:?}"
        );
        assert!(!path.exists(), "{what}: moved aside");
        // Rebuilt: the next store is used.
        scaling::store_report(root, &preset, good.clone()).unwrap();
        let (s, w) = load();
        assert!(s.is_some() && w.is_empty(), "{what}: {w:?}");
    }
    let aside = std::fs::read_dir(path.parent().unwrap())
        .unwrap()
        .filter(|e| {
            let n = e.as_ref().unwrap().file_name();
            n.to_string_lossy().contains(".json.bad-")
        })
        .count();
    assert!(aside >= 1, "the bad files are kept aside");

    // The full report too: a torn one is named, moved aside, and not taken as the verdict.
    let full = path.with_extension("").join("report.json");
    let t = std::fs::read_to_string(&full).unwrap();
    std::fs::write(&full, &t[..t.len() - 5]).unwrap();
    let mut w = Vec::new();
    let r = scaling::cached_report(root, &preset, "fp", &mut |x| w.push(x));
    assert!(r.is_none() && w.len() == 1 && !full.exists(), "{w:?}");
    assert!(w[0].contains(&full.display().to_string()), "{w:?}");
    // A usable report without its fit file is no verdict: β̂ is measured again.
    scaling::store_report(root, &preset, good.clone()).unwrap();
    std::fs::remove_file(&path).unwrap();
    let mut measuring = preset.clone();
    measuring.measure_beta = true;
    let mut w = Vec::new();
    let known = pyramidbench::engine::beta::known_beta(root, &measuring, "fp", &mut |x| w.push(x));
    assert!(known.is_none() && w.is_empty(), "{known:?} {w:?}");
}
