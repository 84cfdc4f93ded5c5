//! A cache dataset that another process reads is not rebuilt under it (issue 19): `bench data
//! build --force` against a real second process holding the dataset's read lock, as a run does
//! while it trains on it.
use pyramidbench::corpus::dataset_lock_path;
use pyramidbench::paths::FileLock;
use std::path::Path;
use std::process::Command;

const NAME: &str = "smoke-kin-panda-pick_place";

fn build(cache: &Path, force: bool) -> (i32, String) {
    let mut args = vec![
        "data",
        "build",
        "--preset",
        "smoke",
        "--only",
        NAME,
        "--workers",
        "1",
    ];
    if force {
        args.push("--force");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(&args)
        .env("PYRAMIDBENCH_CACHE", cache)
        .env_remove("RAY_ADDRESS")
        .output()
        .expect("bench runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).trim().to_string(),
    )
}

fn info(cache: &Path) -> (std::time::SystemTime, Vec<u8>) {
    let p = cache.join("corpus/smoke").join(NAME).join("meta/info.json");
    let m = std::fs::metadata(&p).unwrap().modified().unwrap();
    (m, std::fs::read(&p).unwrap())
}

#[test]
fn a_forced_rebuild_of_a_dataset_another_process_reads_is_refused_and_leaves_it_untouched() {
    let t = tempfile::tempdir().unwrap();
    let cache = t.path().join("cache");
    let (code, err) = build(&cache, false);
    assert_eq!(code, 0, "{err}");
    let before = info(&cache);
    // A real second process reads the dataset (util-linux flock holds its lock shared).
    let lock = dataset_lock_path(&cache.join("corpus/smoke"), NAME);
    let mut reader = Command::new("flock")
        .args(["-s", "-o"])
        .arg(&lock)
        .args(["sleep", "60"])
        .spawn()
        .expect("flock(1) available");
    let t0 = std::time::Instant::now();
    while let Some(free) = FileLock::try_exclusive(&lock).unwrap() {
        drop(free);
        assert!(
            t0.elapsed().as_secs() < 10,
            "the reader never took its lock"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let (code, err) = build(&cache, true);
    reader.kill().unwrap();
    reader.wait().unwrap();
    assert_ne!(code, 0, "a rebuild under a reader went ahead: {err}");
    let last = err.lines().last().unwrap_or("");
    assert!(
        last.starts_with("error: ")
            && last.contains(&format!("dataset '{NAME}'"))
            && last.contains("being read by another bench process"),
        "{err}"
    );
    assert_eq!(info(&cache), before, "the dataset was touched");
    // Nobody reads it any more: the forced rebuild goes ahead.
    let (code, err) = build(&cache, true);
    assert_eq!(code, 0, "{err}");
    assert_ne!(info(&cache).0, before.0, "--force rebuilt nothing");
}
