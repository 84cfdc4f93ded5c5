//! `bench quality --validate` (issue 28) on the smoke corpus with a small preset (20-step
//! proxies and policies, 2 trials per cell, 25 control steps): one downstream value per dataset,
//! a run killed mid-evaluation resumes without a trial logged twice, a rerun reads every value
//! from the cache and prints the same tables, and a tampered cache entry is named, moved aside
//! and rebuilt from the trial log with the same values.
use crate::common::{lines, small_preset};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const DATASETS: usize = 3;

/// A fresh cache under `dir` for proxies, policies and validate entries, sharing the usual
/// cache's smoke corpus (built there if missing).
fn fresh_cache(dir: &Path) -> PathBuf {
    let cache = dir.join("cache");
    std::fs::create_dir_all(&cache).unwrap();
    let shared = std::env::var_os("PYRAMIDBENCH_CACHE").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../cache"),
        PathBuf::from,
    );
    std::fs::create_dir_all(shared.join("corpus")).unwrap();
    std::os::unix::fs::symlink(shared.join("corpus"), cache.join("corpus")).unwrap();
    cache
}

fn bench(cache: &Path, preset: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bench"));
    c.args(["quality", "--validate", "--workers", "1", "--preset"])
        .arg(preset)
        .env("PYRAMIDBENCH_CACHE", cache)
        .env("RAY_USAGE_STATS_ENABLED", "0")
        .env_remove("RAY_ADDRESS");
    c
}

fn run(cache: &Path, preset: &Path) -> (String, String) {
    let o = bench(cache, preset).output().unwrap();
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    );
    assert!(o.status.success(), "bench quality --validate failed: {err}");
    (out, err)
}

/// The trial logs of the validate stage's work folders.
fn work_logs(cache: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(cache.join("validate/work")) else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = rd
        .map(|e| e.unwrap().path().join("trials.jsonl"))
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    v
}

/// The stored entries (folders with an entry.json) of `cache/validate/`, or with `aside` the
/// entries moved aside (`<key>.bad-<time>`).
fn entries_of(cache: &Path, aside: bool) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(cache.join("validate"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("entry.json").is_file())
        .filter(|p| p.to_string_lossy().contains(".bad-") == aside)
        .collect();
    v.sort();
    v
}

fn entries(cache: &Path) -> Vec<PathBuf> {
    entries_of(cache, false)
}

/// The downstream table's rows (dataset, cells, successes / trials, success), without the
/// column that says whether the row came from the cache.
fn downstream_rows(out: &str) -> Vec<String> {
    let rows: Vec<String> = out
        .lines()
        .skip_while(|l| !l.starts_with("Downstream value"))
        .skip(3)
        .take_while(|l| l.starts_with("| "))
        .map(|l| l.rsplitn(3, '|').nth(2).unwrap_or("").to_string())
        .collect();
    rows
}

/// The validity table and the confusion table (everything from the validity caption on, less
/// the last line's wall time).
fn validity(out: &str) -> Vec<String> {
    out.lines()
        .skip_while(|l| !l.starts_with("Validity of q"))
        .filter(|l| !l.contains("s wall"))
        .map(String::from)
        .collect()
}

#[test]
fn validate_measures_each_dataset_once_resumes_and_rereads_its_cache() {
    let tmp = tempfile::tempdir().unwrap();
    let preset = tmp.path().join("preset.toml");
    std::fs::write(&preset, small_preset("validate-test", 2, "[]", 25)).unwrap();
    // The smoke corpus of the usual cache (built there if missing); proxies, policies and
    // validate entries in a fresh one.
    let cache = fresh_cache(tmp.path());

    // Killed once a first trial is logged.
    let mut child = bench(&cache, &preset)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let mut killed = false;
    while t0.elapsed() < Duration::from_secs(900) {
        std::thread::sleep(Duration::from_millis(50));
        if work_logs(&cache).iter().any(|p| !lines(p).is_empty()) {
            child.kill().unwrap();
            killed = true;
            break;
        }
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
    }
    let _ = child.wait();
    assert!(killed, "the run got as far as one trial and was killed");
    assert!(entries(&cache).len() < DATASETS, "killed before the end");

    // The same command finishes what is missing.
    let (first, err) = run(&cache, &preset);
    let rows = downstream_rows(&first);
    assert_eq!(
        rows.len(),
        DATASETS,
        "one downstream value per dataset: {first}"
    );
    for r in &rows {
        assert!(r.contains(" / 2 |"), "2 trials on its one own cell: {r}");
    }
    assert!(
        first.contains("validate: 3 of 3 datasets measured"),
        "{first}"
    );
    assert!(
        first.contains("| downstream success, trained on the dataset alone | 3 |"),
        "{first}"
    );
    assert!(
        err.contains("validated smoke-kin-panda-pick_place"),
        "{err}"
    );
    assert_eq!(entries(&cache).len(), DATASETS);
    let logs = work_logs(&cache);
    assert_eq!(logs.len(), DATASETS);
    for l in &logs {
        let recs = lines(l);
        assert_eq!(recs.len(), 2, "no trial logged twice: {}", l.display());
        for r in &recs {
            assert_eq!(
                (r["seed"].as_u64(), r["method"].as_str()),
                (Some(100), Some("uniform"))
            );
        }
    }

    // Again: every value from the cache, the same tables.
    let (again, _) = run(&cache, &preset);
    assert_eq!(downstream_rows(&again), rows);
    assert_eq!(validity(&again), validity(&first));
    assert!(
        again.contains("0 policies trained, 0 trials run"),
        "{again}"
    );
    assert_eq!(again.matches("| cache |").count(), DATASETS, "{again}");

    // Another proxy (variant and seeds): q changes, the downstream values stay cached (a policy
    // trained on one dataset alone never reads q).
    let other = tmp.path().join("other-proxy.toml");
    let text = small_preset("validate-test", 2, "[]", 25).replace(
        "seeds = 1\nmodel = \"mlp\"",
        "seeds = 2\nmodel = \"mlp\"\nvariant = \"covered\"",
    );
    assert!(text.contains("variant = \"covered\""), "{text}");
    std::fs::write(&other, text).unwrap();
    let (proxied, _) = run(&cache, &other);
    assert!(proxied.contains("proxy variant 'covered'"), "{proxied}");
    assert_eq!(downstream_rows(&proxied), rows);
    assert!(
        proxied.contains("0 policies trained, 0 trials run"),
        "{proxied}"
    );

    // A tampered entry (an outcome flipped): named, moved aside, stored again from the trial log
    // with the same values, nothing trained or run.
    let entry = &entries(&cache)[0];
    let log = entry.join("trials.jsonl");
    let text = std::fs::read_to_string(&log).unwrap();
    let flipped = if text.contains("\"success\":false") {
        text.replacen("\"success\":false", "\"success\":true", 1)
    } else {
        text.replacen("\"success\":true", "\"success\":false", 1)
    };
    std::fs::write(&log, flipped).unwrap();
    let (healed, err) = run(&cache, &preset);
    assert!(
        err.contains("is not usable") && err.contains("checksum"),
        "{err}"
    );
    assert_eq!(downstream_rows(&healed), rows);
    assert_eq!(validity(&healed), validity(&first));
    assert!(
        healed.contains("0 policies trained, 0 trials run"),
        "{healed}"
    );
    assert_eq!(entries(&cache).len(), DATASETS);
}

/// `bench <args> --preset <preset>` on `cache`: (success, stdout, stderr).
fn bench_any(cache: &Path, preset: &Path, args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .arg("--preset")
        .arg(preset)
        .env("PYRAMIDBENCH_CACHE", cache)
        .env("RAY_USAGE_STATS_ENABLED", "0")
        .env_remove("RAY_ADDRESS")
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// The quality table's rows: dataset → (q, tier).
fn quality_rows(out: &str) -> Vec<(String, f64, u64)> {
    out.lines()
        .skip_while(|l| !l.starts_with("| dataset | profile"))
        .skip(2)
        .take_while(|l| l.starts_with("| "))
        .map(|l| {
            let c: Vec<&str> = l.split('|').map(str::trim).collect();
            (
                c[1].to_string(),
                c[5].parse().unwrap(),
                c[7].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn the_downstream_variant_is_refused_until_validated_then_tiers_by_it() {
    let tmp = tempfile::tempdir().unwrap();
    let preset = tmp.path().join("preset.toml");
    let text = small_preset("downstream-test", 2, "[]", 25).replace(
        "seeds = 1\nmodel = \"mlp\"",
        "seeds = 1\nmodel = \"mlp\"\nvariant = \"downstream\"",
    );
    assert!(text.contains("variant = \"downstream\""), "{text}");
    std::fs::write(&preset, text).unwrap();
    let cache = fresh_cache(tmp.path());

    // Nothing cached: `bench quality` refuses in one line naming the datasets and the command,
    // before any proxy trains (`bench run`'s refusal: `engine::tests`).
    let refusal = |err: &str| {
        let line: Vec<&str> = err
            .lines()
            .filter(|l| l.contains("quality.variant 'downstream'"))
            .collect();
        assert_eq!(line.len(), 1, "{err}");
        let l = line[0];
        assert!(
            l.contains("3 of 3 datasets have none cached at 2 trials per own cell (smoke-"),
            "{l}"
        );
        assert!(l.contains("smoke-kin-panda-pick_place"), "{l}");
        assert!(
            l.ends_with("bench quality --preset <the file of preset 'downstream-test'> --validate"),
            "{l}"
        );
    };
    let (ok, _, err) = bench_any(&cache, &preset, &["quality", "--workers", "1"]);
    assert!(!ok);
    refusal(&err);
    assert!(
        !cache.join("quality").exists()
            || std::fs::read_dir(cache.join("quality")).unwrap().all(|e| e
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "lock")),
        "no proxy score computed before the refusal"
    );

    // Measured: q is (s + 1) / (n + 2) of each dataset's downstream count, tiers follow q.
    let (ok, first, err) = bench_any(
        &cache,
        &preset,
        &["quality", "--validate", "--workers", "1"],
    );
    assert!(ok, "{err}");
    assert!(first.contains("proxy variant: downstream"), "{first}");
    assert!(
        first.contains("| q (downstream) | paper proxy's q per seed | tier |"),
        "{first}"
    );
    assert!(
        first.contains("Validity of q (variant 'downstream'"),
        "{first}"
    );
    assert!(first.contains("Validity of the proxies' own q"), "{first}");
    let counts: Vec<(String, u64, u64)> = downstream_rows(&first)
        .iter()
        .map(|r| {
            let c: Vec<&str> = r.split('|').map(str::trim).collect();
            let (s, n) = c[3].split_once(" / ").unwrap();
            (c[1].to_string(), s.parse().unwrap(), n.parse().unwrap())
        })
        .collect();
    assert_eq!(counts.len(), DATASETS, "{first}");
    let rows = quality_rows(&first);
    assert_eq!(rows.len(), DATASETS, "{first}");
    for (name, s, n) in &counts {
        let (_, q, _) = rows.iter().find(|r| &r.0 == name).unwrap();
        let want = (*s as f64 + 1.0) / (*n as f64 + 2.0);
        assert!(
            (q - want).abs() < 5e-4,
            "{name}: q {q} against ({s} + 1) / ({n} + 2)"
        );
    }
    for a in &rows {
        for b in &rows {
            if a.1 > b.1 + 1e-9 {
                assert!(a.2 <= b.2, "higher q, no worse tier: {a:?} {b:?}");
            }
        }
    }
    // Again without --validate: every value from the cache, the same q and tiers.
    let (ok, again, err) = bench_any(&cache, &preset, &["quality", "--workers", "1"]);
    assert!(ok, "{err}");
    assert_eq!(quality_rows(&again), rows);
}
