//! Issue 33, cases 10 and 11: paths and values are checked before anything runs. A preset whose
//! name would leave `runs/`, or with a value out of range (lr = nan, eta < 0, k = 0,
//! heldout_fraction = 1.5, an unknown policy key), is one line naming the key and nothing is
//! written; `--updates` too large is refused before allocating; a negative number is a range
//! error, not clap's "unexpected argument"; the project root is the checkout the binary was
//! started from even when that checkout's `target/` is a symlink into another one. The per-step
//! budget of a trial's deadline (`step_budget_s`, `--step-budget` of `bench run` and `bench
//! eval`) out of range is one line too.
use std::path::Path;
use std::process::{Command, Output};

fn bench_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .current_dir(dir)
        .env("RAY_USAGE_STATS_ENABLED", "0")
        .output()
        .expect("bench runs")
}

fn one_error_line(o: &Output) -> String {
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{err}");
    lines[0].to_string()
}

#[test]
fn bad_preset_values_are_one_line_before_any_stage() {
    let tmp = tempfile::tempdir().unwrap();
    let base = crate::common::small_preset("guard", 1, r#"["drawer"]"#, 10);
    for (from, to, culprit) in [
        ("name = \"guard\"", "name = \"sm/../../../x\"", "name"),
        ("lr = 1e-3", "lr = nan", "lr"),
        ("eta = 0.1", "eta = -0.1", "strategy.eta"),
        ("k = 3", "k = 0", "strategy.k"),
        (
            "lr = 1e-3 }",
            "lr = 1e-3, heldout_fraction = 1.5 }",
            "heldout_fraction",
        ),
        ("lr = 1e-3 }", "lr = 1e-3, no_such_key = 1 }", "no_such_key"),
        (
            "record = 0",
            "record = 0\nstep_budget_s = 0.0",
            "step_budget_s",
        ),
        (
            "record = 0",
            "record = 0\nstep_budget_s = 1e9",
            "step_budget_s",
        ),
        (
            "record = 0",
            "record = 0\nstep_budget_s = nan",
            "step_budget_s",
        ),
    ] {
        assert!(base.contains(from), "{from}");
        let preset = tmp.path().join("p.toml");
        std::fs::write(&preset, base.replace(from, to)).unwrap();
        let out = tmp.path().join("out");
        let r = bench_in(
            tmp.path(),
            &[
                "run",
                "--method",
                "uniform",
                "--preset",
                preset.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
        );
        let line = one_error_line(&r);
        assert!(
            line.starts_with("error: ") && line.contains(culprit),
            "{to}: {line}"
        );
        assert!(!out.exists(), "{to}: nothing written");
    }
}

#[test]
fn a_step_budget_out_of_range_is_one_line_on_run_and_eval() {
    let tmp = tempfile::tempdir().unwrap();
    for args in [
        &[
            "run",
            "--method",
            "uniform",
            "--preset",
            "smoke",
            "--step-budget",
            "0",
        ][..],
        &["run", "--method", "uniform", "--step-budget", "1e9"][..],
        &["eval", "--policy", "m:f", "--step-budget", "0.0001"][..],
    ] {
        let line = one_error_line(&bench_in(tmp.path(), args));
        assert!(
            line.contains("--step-budget") && line.contains("must be"),
            "{args:?}: {line}"
        );
    }
}

#[test]
fn huge_updates_and_negative_numbers_are_range_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let t0 = std::time::Instant::now();
    let r = bench_in(
        tmp.path(),
        &["theory", "online", "--updates", "100000000000"],
    );
    let line = one_error_line(&r);
    assert!(
        line.contains("--updates") && line.contains("out of range"),
        "{line}"
    );
    assert!(t0.elapsed().as_secs() < 30, "refused before allocating");
    for args in [
        &["run", "--trials", "-3"][..],
        &["eval", "--policy", "m:f", "--seed", "-1"][..],
        &["theory", "online", "--updates", "-5"][..],
    ] {
        let line = one_error_line(&bench_in(tmp.path(), args));
        assert!(
            line.contains("out of range") && !line.contains("unexpected argument"),
            "{args:?}: {line}"
        );
    }
}

#[test]
fn the_root_is_the_checkout_the_binary_was_started_from_not_its_symlinks_target() {
    let tmp = tempfile::tempdir().unwrap();
    // A second checkout whose target/ is a symlink to this checkout's build folder.
    let other = tmp.path().join("other");
    std::fs::create_dir_all(other.join("harness")).unwrap();
    std::fs::write(other.join("pyproject.toml"), "[project]\nname = \"x\"\n").unwrap();
    let target = Path::new(env!("CARGO_BIN_EXE_bench"))
        .parent()
        .unwrap()
        .parent()
        .unwrap();
    std::os::unix::fs::symlink(target, other.join("target")).unwrap();
    std::fs::create_dir_all(other.join("cache")).unwrap();
    std::fs::write(other.join("cache/imports.json"), r#"{"mine": "/nowhere"}"#).unwrap();
    // Started from outside any checkout, by the path that goes through `other`.
    let bin = other.join("target/release/bench");
    let r = Command::new(&bin)
        .args(["data", "remove", "mine"])
        .current_dir(tmp.path())
        .env_remove("PYRAMIDBENCH_ROOT")
        .env_remove("PYRAMIDBENCH_CACHE")
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success() && out.contains("removed import mine"),
        "the root is {}'s: {out} {}",
        other.display(),
        String::from_utf8_lossy(&r.stderr)
    );
}
