//! `bench theory scaling`: bad input is refused with one line naming the culprit, before any
//! corpus is built or policy trained.
use std::process::Command;

fn bench(args: &[&str]) -> (i32, String) {
    let cache = tempfile::tempdir().expect("temp dir");
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .env("PYRAMIDBENCH_CACHE", cache.path())
        .output()
        .expect("bench runs");
    // Nothing was built or trained.
    let left: Vec<_> = std::fs::read_dir(cache.path()).expect("cache").collect();
    assert!(left.is_empty(), "the command wrote {left:?}");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).trim().to_string(),
    )
}

fn error_line(args: &[&str]) -> String {
    let (code, err) = bench(args);
    assert_ne!(code, 0, "{args:?} succeeded");
    let last = err.lines().last().unwrap_or("").to_string();
    assert!(last.starts_with("error: "), "stderr: {err}");
    last
}

#[test]
fn sizes_must_be_numbers() {
    let e = error_line(&["theory", "scaling", "--preset", "smoke", "--sizes", "3,x,6"]);
    assert!(e.contains("--sizes") && e.contains("'x'"), "{e}");
}

#[test]
fn sizes_need_three_distinct_values() {
    let e = error_line(&["theory", "scaling", "--preset", "smoke", "--sizes", "3,6,6"]);
    assert!(e.contains("--sizes") && e.contains("2 distinct"), "{e}");
    let e = error_line(&["theory", "scaling", "--preset", "smoke", "--sizes", "0,3,6"]);
    assert!(e.contains("--sizes") && e.contains("N = 0"), "{e}");
}

#[test]
fn zero_steps_bootstrap_or_workers_are_refused() {
    let e = error_line(&["theory", "scaling", "--preset", "smoke", "--steps", "0"]);
    assert!(e.contains("--steps"), "{e}");
    let e = error_line(&["theory", "scaling", "--preset", "smoke", "--bootstrap", "0"]);
    assert!(e.contains("--bootstrap"), "{e}");
    let e = error_line(&["theory", "scaling", "--preset", "smoke", "--workers", "0"]);
    assert!(e.contains("--workers"), "{e}");
}

#[test]
fn an_unknown_preset_is_named() {
    let e = error_line(&["theory", "scaling", "--preset", "huge"]);
    assert!(e.contains("unknown preset 'huge'"), "{e}");
}
