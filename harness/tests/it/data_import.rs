//! `bench data import` / `bench data remove` (issue 19, case 6): real imports through the binary,
//! datasets written by the project's own LeRobot v3.0 writer.
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Writes a one-episode dataset: `robot`, action width `adim`, `nan` poisons one action value.
fn dataset(dir: &Path, robot: &str, adim: usize, nan: bool) -> PathBuf {
    let script = format!(
        "import numpy as np\n\
         from envs.collect.lerobot_v3 import EpisodeData, write_dataset\n\
         rng = np.random.default_rng(0)\n\
         a = rng.uniform(-1, 1, size=(6, {adim})).astype(np.float32)\n\
         if {nan}: a[3, 1] = np.nan\n\
         ep = EpisodeData(task='open the drawer', embodiment='{robot}',\n\
             states=rng.normal(size=(6, 40)).astype(np.float32), actions=a,\n\
             success=np.array([0, 0, 0, 0, 0, 1], dtype=bool))\n\
         write_dataset(r'{}', [ep], fps=20, profile='teleop', robot_type='{robot}')\n",
        dir.display(),
        nan = if nan { "True" } else { "False" },
    );
    let st = Command::new(root().join(".venv/bin/python"))
        .current_dir(root())
        .args(["-W", "ignore", "-c", &script])
        .status()
        .expect("python runs");
    assert!(st.success(), "writing {}", dir.display());
    dir.to_path_buf()
}

fn bench(cache: &Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .env("PYRAMIDBENCH_CACHE", cache)
        .output()
        .expect("bench runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).trim().to_string(),
        String::from_utf8_lossy(&out.stderr).trim().to_string(),
    )
}

fn refused(cache: &Path, args: &[&str], needle: &str) {
    let before = std::fs::read(cache.join("imports.json")).ok();
    let (code, _, err) = bench(cache, args);
    assert_ne!(code, 0, "{args:?} accepted");
    let line = err.lines().last().unwrap_or("");
    assert!(
        line.starts_with("error: ") && line.contains(needle),
        "{args:?}: {err}"
    );
    assert_eq!(
        std::fs::read(cache.join("imports.json")).ok(),
        before,
        "{args:?} changed imports.json"
    );
}

#[test]
fn bad_imports_are_refused_in_one_line_and_write_nothing() {
    let t = tempfile::tempdir().unwrap();
    let cache = t.path().join("cache");
    let ur5e = dataset(&t.path().join("ur5e"), "UR5e", 7, false);
    let nan = dataset(&t.path().join("nan"), "Panda", 7, true);
    let narrow = dataset(&t.path().join("narrow"), "Panda", 3, false);
    let good = dataset(&t.path().join("good"), "Sawyer", 7, false);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    refused(
        &cache,
        &["data", "import", &s(&ur5e)],
        "embodiment 'UR5e' is in the unseen split",
    );
    refused(
        &cache,
        &["data", "import", &s(&nan)],
        "column 'action' has a NaN",
    );
    refused(
        &cache,
        &["data", "import", &s(&narrow)],
        "'action' must be float32[7]",
    );
    refused(
        &cache,
        &["data", "import", &s(&good), "--name", "a,b"],
        "not a dataset name",
    );
    // A name of the smoke corpus (read from its manifest, not from the validator).
    let manifest =
        std::fs::read_to_string(root().join("envs/collect/corpus/corpus-smoke.toml")).unwrap();
    let manifest: toml::Value = manifest.parse().unwrap();
    let taken = manifest["dataset"][0]["name"]
        .as_str()
        .expect("a dataset name in corpus-smoke.toml")
        .to_string();
    refused(
        &cache,
        &["data", "import", &s(&good), "--name", &taken],
        "is already a corpus dataset",
    );
    assert!(!cache.join("imports.json").exists());

    // A good one lands; the same name again, or the same folder under another name, is refused.
    let (code, out, err) = bench(&cache, &["data", "import", &s(&good), "--name", "mine"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("imported mine: 1 episodes, 6 frames"), "{out}");
    refused(
        &cache,
        &["data", "import", &s(&good), "--name", "mine"],
        "already imported",
    );
    refused(
        &cache,
        &["data", "import", &s(&good), "--name", "other"],
        "already imported as 'mine'",
    );

    // remove undoes it; an unknown name is refused naming the imports there are.
    refused(
        &cache,
        &["data", "remove", "nosuch"],
        "no imported dataset 'nosuch' (imported: mine)",
    );
    let (code, out, err) = bench(&cache, &["data", "remove", "mine"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("removed import mine"), "{out}");
    let left: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("imports.json")).unwrap()).unwrap();
    assert_eq!(left, serde_json::json!({}));
    assert!(
        good.join("meta/info.json").is_file(),
        "the dataset folder stays"
    );
}

#[test]
fn concurrent_imports_all_land() {
    let t = tempfile::tempdir().unwrap();
    let cache = t.path().join("cache");
    let dirs: Vec<PathBuf> = (0..3)
        .map(|i| dataset(&t.path().join(format!("d{i}")), "Panda", 7, false))
        .collect();
    // Three imports at once: each rewrites imports.json under the lock, none is lost.
    let mut procs: Vec<_> = dirs
        .iter()
        .map(|d| {
            Command::new(env!("CARGO_BIN_EXE_bench"))
                .args(["data", "import"])
                .arg(d)
                .env("PYRAMIDBENCH_CACHE", &cache)
                .stdout(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    for p in &mut procs {
        assert!(p.wait().unwrap().success());
    }
    let got: std::collections::BTreeMap<String, String> =
        serde_json::from_slice(&std::fs::read(cache.join("imports.json")).unwrap()).unwrap();
    assert_eq!(got.keys().cloned().collect::<Vec<_>>(), ["d0", "d1", "d2"]);
}

#[test]
fn a_run_refuses_an_import_whose_files_changed_or_vanished_since_import() {
    let t = tempfile::tempdir().unwrap();
    let cache = t.path().join("cache");
    let good = dataset(&t.path().join("good"), "Panda", 7, false);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let (code, _, err) = bench(&cache, &["data", "import", &s(&good), "--name", "mine"]);
    assert_eq!(code, 0, "{err}");
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join("imports/mine.json")).unwrap())
            .expect("the import is recorded");
    assert_eq!(record["content_hash"].as_str().map(str::len), Some(64));
    let parquet = walk(&good)
        .into_iter()
        .find(|p| p.extension().is_some_and(|e| e == "parquet"))
        .expect("a parquet file");
    let rel = parquet
        .strip_prefix(&good)
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let size = std::fs::metadata(&parquet).unwrap().len();
    assert_eq!(record["files"][&rel], size);

    // A run stops at the import, in one line naming it, before any dataset is built.
    let out = t.path().join("run");
    let run_refused = |needle: &str| {
        let (code, _, err) = bench(
            &cache,
            &[
                "run",
                "--preset",
                "smoke",
                "--method",
                "uniform",
                "--workers",
                "1",
                "--out",
                &s(&out),
            ],
        );
        let line = err.lines().last().unwrap_or("");
        assert!(
            code != 0
                && line.starts_with("error: ")
                && line.contains("import 'mine' changed since `bench data import`")
                && line.contains(&s(&good))
                && line.contains(needle),
            "{err}"
        );
        assert!(!cache.join("corpus").exists(), "nothing was built");
    };
    // One more byte (a torn rewrite, an append).
    let bytes = std::fs::read(&parquet).unwrap();
    let mut longer = bytes.clone();
    longer.push(0);
    std::fs::write(&parquet, &longer).unwrap();
    run_refused(&format!("{rel} is {} bytes, {size} at import", size + 1));
    let (code, out_list, err) = bench(&cache, &["data", "list", "--preset", "smoke"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out_list.contains(&format!(
            "changed since import ({rel} is {} bytes",
            size + 1
        )),
        "{out_list}"
    );
    // The same size, other bytes: the content hash tells (or the reader, if it no longer
    // parses).
    let mut other = bytes.clone();
    let mid = other.len() / 2;
    other[mid] ^= 0xff;
    std::fs::write(&parquet, &other).unwrap();
    run_refused("");
    // Gone.
    std::fs::rename(&good, t.path().join("moved")).unwrap();
    run_refused("the folder is gone");

    // remove takes its record too.
    let (code, _, err) = bench(&cache, &["data", "remove", "mine"]);
    assert_eq!(code, 0, "{err}");
    assert!(!cache.join("imports/mine.json").exists());
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// Issue 33, case 2: a byte-identical copy of a held-out dataset, or a dataset holding one of its
/// episodes, is refused by content, whatever its name.
#[test]
fn a_copy_of_a_heldout_dataset_is_refused_by_content() {
    let t = tempfile::tempdir().unwrap();
    let cache = t.path().join("cache");
    let held = dataset(
        &cache.join("corpus/heldout-smoke/heldout-smoke-panda"),
        "Panda",
        7,
        false,
    );
    let copy = t.path().join("x");
    let st = Command::new("cp")
        .args(["-a"])
        .arg(&held)
        .arg(&copy)
        .status()
        .unwrap();
    assert!(st.success());
    refused(
        &cache,
        &["data", "import", &copy.to_string_lossy(), "--name", "hx"],
        "copy of held-out dataset heldout-smoke-panda",
    );
    assert!(!cache.join("imports.json").exists());
}
