//! The project root (issue 19, case 8): outside any checkout, with a binary that is not inside
//! one either, `bench` refuses in one line naming PYRAMIDBENCH_ROOT instead of silently using
//! the checkout it was compiled in; the checkout's own binary works from any folder.
use std::process::Command;

fn last_line(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr)
        .lines()
        .last()
        .unwrap_or("")
        .to_string()
}

#[test]
fn outside_any_checkout_the_root_is_refused_naming_the_variable() {
    let d = tempfile::tempdir().unwrap();
    let copy = d.path().join("bench");
    std::fs::copy(env!("CARGO_BIN_EXE_bench"), &copy).unwrap();
    let out = Command::new(&copy)
        .args(["data", "remove", "x"])
        .current_dir(d.path())
        .env_remove("PYRAMIDBENCH_ROOT")
        .output()
        .unwrap();
    assert_ne!(out.status.code(), Some(0));
    let line = last_line(&out);
    assert!(
        line.starts_with("error: ") && line.contains("PYRAMIDBENCH_ROOT"),
        "{line}"
    );
    let out = Command::new(&copy)
        .args(["data", "remove", "x"])
        .env("PYRAMIDBENCH_ROOT", d.path())
        .output()
        .unwrap();
    let line = last_line(&out);
    assert!(line.contains("is not a PyramidBench checkout"), "{line}");
}

#[test]
fn the_checkouts_own_binary_finds_its_root_from_any_folder() {
    let d = tempfile::tempdir().unwrap();
    let cache = d.path().join("cache");
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["data", "remove", "x"])
        .current_dir(d.path())
        .env_remove("PYRAMIDBENCH_ROOT")
        .env("PYRAMIDBENCH_CACHE", &cache)
        .output()
        .unwrap();
    // It got past root discovery to the command's own answer.
    let line = last_line(&out);
    assert!(line.contains("no imported dataset 'x'"), "{line}");
}
