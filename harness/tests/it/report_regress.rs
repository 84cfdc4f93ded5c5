//! End to end through the `bench` binary on synthetic run folders made here (never committed):
//! `bench report` renders every section into one self-contained HTML file, and `bench regress`
//! fails on a deliberately worse run and passes on an honest rerun.
use pyramidbench::results::{
    append_trials, weights_path, write_json, write_summary, write_weights, Embodiments, QualityRow,
    RunMeta, Scaling, ScalingPoint, Split, TrialRecord, WeightKind, WeightRow,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::process::Command;

const TASKS: [&str; 5] = ["pick_place", "bin_sort", "drawer", "pour", "stack"];

/// Writes a synthetic run: `rates` gives each method's success probability; `shift` is added.
fn make_run(
    dir: &Path,
    rates: &[(&str, f64)],
    seeds: u64,
    trials: u64,
    rng_seed: u64,
    n_datasets: Option<u64>,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(rng_seed);
    let meta = RunMeta {
        preset: "synthetic-test".into(),
        methods: rates.iter().map(|r| r.0.to_string()).collect(),
        seeds: (0..seeds).collect(),
        trials,
        tasks: TASKS.iter().map(|t| t.to_string()).collect(),
        embodiments: Embodiments {
            seen: vec!["Panda".into()],
            unseen: vec!["UR5e".into()],
        },
        suite: "robosuite".into(),
        started: "2026-12-01T00:00:00Z".into(),
        command: "synthetic fixture made by harness/tests/report_regress.rs".into(),
        git_rev: "test".into(),
        controller: pyramidbench::sim::ControlPath::Native,
        n_datasets,
        eval_seed: Some(0),
        baselines: Vec::new(),
        beta: None,
        beta_source: None,
        corpus_fingerprint: None,
        fingerprint: None,
    };
    write_json(&dir.join("run.json"), &meta).unwrap();
    let mut batch = Vec::new();
    for (m, p) in rates {
        for seed in 0..seeds {
            for (ti, task) in TASKS.iter().enumerate() {
                for (emb, split, dp) in [("Panda", Split::Seen, 0.1), ("UR5e", Split::Unseen, -0.1)]
                {
                    let prob = (p + dp - 0.03 * ti as f64).clamp(0.0, 1.0);
                    for trial in 0..trials {
                        // The episode of (eval seed 0, task, robot, trial), as a real run's
                        // (a run folder admits no other); the draw keeps the outcomes' stream.
                        let _: u64 = rng.gen();
                        let trial_seed = pyramidbench::seed::trial_seed(0, task, emb, trial);
                        batch.push(TrialRecord {
                            method: m.to_string(),
                            seed,
                            task: task.to_string(),
                            embodiment: emb.into(),
                            split,
                            trial,
                            trial_seed,
                            success: rng.gen_bool(prob),
                            steps: 100,
                            ret: 1.0,
                            wall_s: 0.01,
                            progress: 0.5,
                            error: None,
                            fault: None,
                        });
                    }
                }
            }
            let mut rows = Vec::new();
            for step in [0u64, 500, 1000] {
                let w1 = 0.5 + 0.0001 * step as f64;
                for (k, w) in [(1u64, w1), (2, 0.3), (3, 0.7 - w1)] {
                    rows.push(WeightRow {
                        step,
                        kind: WeightKind::WeightTier,
                        index: k,
                        name: format!("tier{k}"),
                        value: w,
                    });
                    rows.push(WeightRow {
                        step,
                        kind: WeightKind::Alignment,
                        index: k,
                        name: format!("tier{k}"),
                        value: 0.1 * k as f64 - 0.0001 * step as f64,
                    });
                }
                for d in 0..3u64 {
                    rows.push(WeightRow {
                        step,
                        kind: WeightKind::WeightDataset,
                        index: d,
                        name: format!("ds{d}"),
                        value: 1.0 / 3.0,
                    });
                }
                rows.push(WeightRow {
                    step,
                    kind: WeightKind::Loss,
                    index: 0,
                    name: "loss".into(),
                    value: 1.0 / (1.0 + step as f64),
                });
            }
            write_weights(&weights_path(dir, m, seed), &rows).unwrap();
        }
    }
    append_trials(dir, &batch).unwrap();
    let quality: Vec<QualityRow> = (0..3u64)
        .map(|d| QualityRow {
            dataset: format!("ds{d}"),
            profile: ["expert", "play", "sim"][d as usize].into(),
            embodiments: vec!["Panda".into()],
            size: 100,
            q: [0.9, 0.5, 0.22][d as usize],
            tier: d + 1,
            q_per_seed: vec![],
            intended_tier: None,
            label_error: None,
            failed_share: None,
            variant: None,
            downstream: None,
        })
        .collect();
    write_json(&dir.join("quality.json"), &quality).unwrap();
    let (a, beta, l_inf) = (3.0, 0.38, 0.2);
    let scaling = Scaling {
        points: [100u64, 300, 1000, 3000]
            .iter()
            .map(|&n| ScalingPoint {
                n,
                loss: a * (n as f64).powf(-beta) + l_inf,
            })
            .collect(),
        a,
        beta,
        l_inf,
    };
    write_json(&dir.join("scaling.json"), &scaling).unwrap();
    write_summary(dir).unwrap();
}

fn bench(args: &[&str]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.success(), text)
}

const METHODS: [(&str, f64); 5] = [
    ("uniform", 0.45),
    ("quality-filter", 0.5),
    ("pyramidmix-static", 0.55),
    ("pyramidmix", 0.65),
    ("alpha-0", 0.45),
];

#[test]
fn report_renders_every_section_into_one_self_contained_html() {
    let d = tempfile::tempdir().unwrap();
    let (r1, r2, out) = (
        d.path().join("full"),
        d.path().join("small"),
        d.path().join("out"),
    );
    make_run(&r1, &METHODS, 3, 20, 1, Some(25));
    make_run(&r2, &METHODS[..2], 2, 10, 2, Some(5));
    let (ok, text) = bench(&[
        "report",
        r1.to_str().unwrap(),
        r2.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{text}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    for s in [
        "Table 1",
        "Table 2",
        "Welch",
        "Wilson",
        "Data quality",
        "Mixture weights",
        "Paper vs ours",
        "detectable",
        "Δ vs full",
        "No collapse",
    ] {
        assert!(md.contains(s), "markdown lacks {s}");
        assert!(html.contains(s), "html lacks {s}");
    }
    // Our numbers are rendered: Uniform's seen Pick&Place over 3 seeds × 20 trials.
    assert!(md.contains("| Uniform |") && md.contains("PyramidMix (full)"));
    assert!(md.contains("**"), "best in bold");
    assert!(
        md.contains('‡') || md.contains('†'),
        "a 20-point gap over 3 seeds × 20 trials is marked"
    );
    for f in [
        "scaling_fit.svg",
        "alpha_star_vs_rho.svg",
        "weights_pyramidmix.svg",
        "alignment_pyramidmix.svg",
        "success_vs_datasets.svg",
    ] {
        let svg =
            std::fs::read_to_string(out.join("figures").join(f)).unwrap_or_else(|_| panic!("{f}"));
        assert!(svg.starts_with("<svg") && svg.contains("<polyline"), "{f}");
        assert!(md.contains(&format!("figures/{f}")), "md links {f}");
    }
    // Self-contained: every figure inline, nothing fetched from elsewhere.
    assert!(html.matches("<svg").count() >= 5);
    for bad in [
        "<img", "<link", "<script", "src=", "href=", "url(http", "@import",
    ] {
        assert!(
            !html.contains(bad),
            "html refers to an external asset: {bad}"
        );
    }
    assert!(
        html.contains("β̂ = 0.380"),
        "scaling fit shows the run's beta"
    );
    // Paper comparison says where it agrees and where it does not.
    assert!(md.contains("agree") && md.contains("do not agree"));
    // For looking at it by hand: PYRAMIDBENCH_KEEP_REPORT=DIR copies the synthetic report there.
    if let Some(keep) = std::env::var_os("PYRAMIDBENCH_KEEP_REPORT") {
        let keep = Path::new(&keep);
        std::fs::create_dir_all(keep.join("figures")).unwrap();
        for f in ["report.md", "report.html"] {
            std::fs::copy(out.join(f), keep.join(f)).unwrap();
        }
        for e in std::fs::read_dir(out.join("figures")).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), keep.join("figures").join(e.file_name())).unwrap();
        }
    }
    // Deterministic: same inputs, same bytes.
    let out2 = d.path().join("out2");
    let (ok, _) = bench(&[
        "report",
        r1.to_str().unwrap(),
        r2.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert!(ok);
    assert_eq!(
        html,
        std::fs::read_to_string(out2.join("report.html")).unwrap()
    );
}

#[test]
fn regress_fails_on_a_worse_run_and_passes_on_an_honest_rerun() {
    let d = tempfile::tempdir().unwrap();
    let (base_run, rerun, worse) = (
        d.path().join("base"),
        d.path().join("rerun"),
        d.path().join("worse"),
    );
    let pair = [("uniform", 0.45), ("pyramidmix", 0.65)];
    make_run(&base_run, &pair, 1, 20, 10, None);
    make_run(&rerun, &pair, 1, 20, 11, None);
    make_run(
        &worse,
        &[("uniform", 0.45), ("pyramidmix", 0.35)],
        1,
        20,
        12,
        None,
    );
    let baseline = d.path().join("baselines/smoke.json");
    let b = baseline.to_str().unwrap();
    let (ok, text) = bench(&["regress", "--baseline", b, base_run.to_str().unwrap()]);
    assert!(!ok && text.contains("--update"), "no baseline yet: {text}");
    let (ok, text) = bench(&[
        "regress",
        "--update",
        "--baseline",
        b,
        base_run.to_str().unwrap(),
    ]);
    assert!(ok, "{text}");
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&baseline).unwrap()).unwrap();
    assert!(saved["command"].as_str().unwrap().contains("--update"));
    assert!(saved["git_rev"].as_str().is_some_and(|s| !s.is_empty()));
    assert_eq!(saved["groups"].as_array().unwrap().len(), 4 + 20);

    let (ok, text) = bench(&["regress", "--baseline", b, base_run.to_str().unwrap()]);
    assert!(ok, "the baseline's own run passes: {text}");
    let (ok, text) = bench(&["regress", "--baseline", b, rerun.to_str().unwrap()]);
    assert!(ok, "an honest rerun passes: {text}");
    assert!(text.contains("no significant drop"));
    // The design's power: 4 gate rows (2 methods x 2 splits) at 0.05 / 4 each, 100 trials a row
    // (5 tasks x 20), the figure the library computes from the baseline's counts.
    assert!(
        text.contains("minimum detectable drop") && text.contains("alpha/m = 0.0125"),
        "{text}"
    );
    let base: serde_json::Value = saved["groups"]
        .as_array()
        .unwrap()
        .iter()
        .find(|g| g["method"] == "uniform" && g["split"] == "seen" && g["task"].is_null())
        .cloned()
        .unwrap();
    let (x0, n0) = (
        base["successes"].as_u64().unwrap(),
        base["trials"].as_u64().unwrap(),
    );
    let mde = pyramidbench::stats::power::mde_drop(x0, n0, n0, 0.0125, 0.8).unwrap();
    let want = format!("uniform/seen: baseline {x0}/{n0}");
    let line = text
        .lines()
        .find(|l| l.contains(&want))
        .expect("uniform/seen design line");
    assert!(
        line.ends_with(&format!("{:.1} points", 100.0 * mde)),
        "{line}"
    );
    let (ok, text) = bench(&["regress", "--baseline", b, worse.to_str().unwrap()]);
    assert!(!ok, "a worse run fails: {text}");
    assert!(
        text.contains("| pyramidmix | seen |") && text.contains("**DROP**"),
        "{text}"
    );
    assert!(
        text.contains("regressed") && text.contains("pyramidmix/unseen"),
        "{text}"
    );
    let failed = text.lines().find(|l| l.contains("regressed")).unwrap();
    assert!(!failed.contains("uniform/"), "uniform did not drop: {text}");
    // A method in the baseline but missing from the run fails too.
    let only = d.path().join("only");
    make_run(&only, &[("uniform", 0.45)], 1, 20, 13, None);
    let (ok, text) = bench(&["regress", "--baseline", b, only.to_str().unwrap()]);
    assert!(!ok && text.contains("MISSING"), "{text}");
    let (ok, text) = bench(&[
        "regress",
        "--alpha",
        "2",
        "--baseline",
        b,
        only.to_str().unwrap(),
    ]);
    assert!(!ok && text.contains("--alpha"), "{text}");
}

#[test]
fn report_flags_a_collapse_and_compares_the_alignment_targets() {
    let d = tempfile::tempdir().unwrap();
    let (run, out) = (d.path().join("run"), d.path().join("out"));
    let methods: Vec<(&str, f64)> = pyramidbench::mixture::ALIGNMENT_COMPARISON
        .iter()
        .map(|m| (*m, 0.5))
        .collect();
    make_run(&run, &methods, 2, 10, 3, None);
    // pyramidmix seed 0 runs onto Tier 3, as measured in issue 20: 0.41/0.33/0.26 → 0.005/0.027/0.968.
    let rows = tier_rows(&[(0, [0.41, 0.33, 0.26]), (1000, [0.005, 0.027, 0.968])]);
    write_weights(&weights_path(&run, "pyramidmix", 0), &rows).unwrap();
    // Held-out losses base and base + 0.02 over the two seeds: mean base + 0.01, std 0.0141.
    for (i, (m, _)) in methods.iter().enumerate() {
        for seed in 0..2u64 {
            let p = run.join("policies").join(format!("{m}-seed{seed}"));
            std::fs::create_dir_all(&p).unwrap();
            let loss = 0.4 + 0.1 * i as f64 + 0.02 * seed as f64;
            write_json(
                &p.join("train.json"),
                &serde_json::json!({"heldout_loss": loss}),
            )
            .unwrap();
        }
    }
    let md = report_md(&run, &out);
    assert!(md.contains("**Collapse**"), "{md}");
    assert!(md.contains("- pyramidmix seed 0: Tier 3 at 0.968"), "{md}");
    assert!(
        !md.contains("pyramidmix seed 1: Tier"),
        "seed 1 ends at 0.6 / 0.3 / 0.1"
    );
    assert!(md.contains("Alignment targets (issue 20)"), "{md}");
    let block = &md[md.find("Alignment targets (issue 20)").unwrap()..];
    let row = |label: &str| {
        block
            .lines()
            .find(|l| l.starts_with(&format!("| {label} |")))
            .unwrap_or_else(|| panic!("no row {label}"))
            .to_string()
    };
    // Static: 0.41 ± 0.0141, both seeds at 0.6 / 0.3 / 0.1, no collapse.
    let st = row("PyramidMix (static)");
    assert!(
        st.contains("0.4100 ± 0.0141") && st.contains("0.600 / 0.300 / 0.100"),
        "{st}"
    );
    assert!(st.contains("0 of 2"), "{st}");
    // Full: mean of (0.005, 0.6) = 0.3025 -> 0.302 or 0.303; one of two seeds collapsed.
    let full = row("PyramidMix (full)");
    assert!(
        full.contains("0.5100 ± 0.0141") && full.contains("1 of 2"),
        "{full}"
    );
    assert!(
        full.contains("/ 0.534"),
        "Tier 3: (0.968 + 0.1) / 2 = 0.534: {full}"
    );
    for l in [
        "PyramidMix (held-out align)",
        "PyramidMix (leave-one-out)",
        "PyramidMix (anchored)",
    ] {
        row(l);
    }
}

#[test]
fn report_flags_an_incomplete_run_and_refuses_an_empty_one() {
    let d = tempfile::tempdir().unwrap();
    let run = d.path().join("run");
    make_run(&run, &METHODS[..2], 1, 4, 7, None);
    let planned = 2 * 5 * 2 * 4; // methods x tasks x robots x trials, one seed
    let (ok, text) = bench(&["report", run.to_str().unwrap()]);
    assert!(ok, "{text}");
    assert!(!text.contains("incomplete"), "{text}");
    // Keep the first 30 of the 80 logged trials: a run killed part-way.
    let log = run.join("trials.jsonl");
    let lines: Vec<String> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(lines.len(), planned);
    std::fs::write(&log, lines[..30].join("\n") + "\n").unwrap();
    let (ok, text) = bench(&["report", run.to_str().unwrap()]);
    assert!(ok, "{text}");
    assert!(
        text.contains(&format!(
            "is incomplete: 30 of {planned} planned trials logged"
        )),
        "{text}"
    );
    // No trial at all: refused in one line, no report written.
    std::fs::write(&log, "").unwrap();
    let out = d.path().join("rep");
    let (ok, text) = bench(&[
        "report",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok, "{text}");
    let last = text.trim().lines().last().unwrap_or("");
    assert!(
        last.starts_with("error: ") && last.contains("is empty: no trial logged of 80 planned"),
        "{text}"
    );
    assert!(!out.exists());
}

#[test]
fn a_tier_that_starts_at_one_is_no_collapse() {
    // Quality-filter trains on Tier 1 alone from the first step: its 1.0 is its design, not a
    // mixture the online update ran onto one tier.
    let d = tempfile::tempdir().unwrap();
    let (run, out) = (d.path().join("run"), d.path().join("out"));
    make_run(
        &run,
        &[("uniform", 0.5), ("quality-filter", 0.5)],
        1,
        10,
        5,
        None,
    );
    let rows = tier_rows(&[(0, [1.0, 0.0, 0.0]), (1000, [1.0, 0.0, 0.0])]);
    write_weights(&weights_path(&run, "quality-filter", 0), &rows).unwrap();
    let md = report_md(&run, &out);
    assert!(md.contains("No collapse"), "{md}");
    assert!(!md.contains("quality-filter seed 0: Tier 1"), "{md}");
}

/// Tier-weight rows of a weights log: (step, weights of tiers 1..3).
fn tier_rows(at: &[(u64, [f64; 3])]) -> Vec<WeightRow> {
    let mut rows = Vec::new();
    for (step, w) in at {
        for (k, v) in w.iter().enumerate() {
            rows.push(WeightRow {
                step: *step,
                kind: WeightKind::WeightTier,
                index: k as u64 + 1,
                name: format!("tier{}", k + 1),
                value: *v,
            });
        }
    }
    rows
}

/// `bench report RUN --out OUT`, which must succeed, and the Markdown it wrote.
fn report_md(run: &Path, out: &Path) -> String {
    let (ok, text) = bench(&[
        "report",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{text}");
    std::fs::read_to_string(out.join("report.md")).unwrap()
}

#[test]
fn regress_tests_a_multi_seed_baseline_at_the_seed_level_and_refuses_another_preset() {
    let d = tempfile::tempdir().unwrap();
    let (base_run, rerun) = (d.path().join("base"), d.path().join("rerun"));
    let pair = [("uniform", 0.45), ("pyramidmix", 0.65)];
    make_run(&base_run, &pair, 4, 20, 20, None);
    make_run(&rerun, &pair, 1, 20, 21, None);
    let baseline = d.path().join("b.json");
    let b = baseline.to_str().unwrap();
    let (ok, text) = bench(&[
        "regress",
        "--update",
        "--baseline",
        b,
        base_run.to_str().unwrap(),
    ]);
    assert!(ok && text.contains("4 training seed(s)"), "{text}");
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&baseline).unwrap()).unwrap();
    assert_eq!(saved["format"], 2);
    assert_eq!(saved["groups"][0]["per_seed"].as_array().unwrap().len(), 4);
    let (ok, text) = bench(&["regress", "--baseline", b, rerun.to_str().unwrap()]);
    assert!(ok, "an honest retrained run passes: {text}");
    assert!(
        text.contains("seed-level t =") && text.contains("4 baseline vs 1 run seeds"),
        "{text}"
    );
    assert!(
        text.contains("(seed-level t):"),
        "the seed-level design line: {text}"
    );
    // Another preset is refused, naming both.
    let meta = rerun.join("run.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&meta).unwrap()).unwrap();
    m["preset"] = "smoke".into();
    std::fs::write(&meta, serde_json::to_string(&m).unwrap()).unwrap();
    let (ok, text) = bench(&["regress", "--baseline", b, rerun.to_str().unwrap()]);
    assert!(
        !ok && text.contains("\"smoke\"") && text.contains("\"synthetic-test\""),
        "{text}"
    );
    // The false-alarm measurement: C(4, 3) · C(1, 1) = 4 combinations, both gates.
    let (ok, text) = bench(&[
        "regress",
        "--false-alarm",
        "--baseline-seeds",
        "3",
        "--gate-seeds",
        "1",
        base_run.to_str().unwrap(),
    ]);
    assert!(ok && text.contains("all 4 combinations"), "{text}");
    assert!(text.contains("seed-level gate") && text.contains("old trial-level gate"));
}
