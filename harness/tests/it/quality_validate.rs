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
    let cache = tmp.path().join("cache");
    std::fs::create_dir_all(&cache).unwrap();
    let shared = std::env::var_os("PYRAMIDBENCH_CACHE").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../cache"),
        PathBuf::from,
    );
    std::fs::create_dir_all(shared.join("corpus")).unwrap();
    std::os::unix::fs::symlink(shared.join("corpus"), cache.join("corpus")).unwrap();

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
