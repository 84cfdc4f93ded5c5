//! `bench data export`: built corpus datasets copied out of the cache into a folder LeRobot's own
//! loader reads with no hub access.
//!
//! Layout (`OUT` is `--out`): `OUT/pyramidbench/<name>/` is one LeRobot v3.0 dataset, exactly the
//! files the corpus stage built (`meta/info.json`, `meta/stats.json`, `meta/tasks.parquet`,
//! `meta/episodes/chunk-000/file-000.parquet`, `data/chunk-000/file-000.parquet`, plus
//! PyramidBench's provenance `meta/pyramidbench.json`), so its repo id is
//! `pyramidbench/<name>` and
//!
//! * `LeRobotDataset("pyramidbench/<name>", root=OUT/pyramidbench/<name>)` loads one dataset,
//! * `MultiLeRobotDataset(["pyramidbench/a", "pyramidbench/b"], root=OUT)` loads several (it
//!   looks for each under `root / repo_id`).
//!
//! `OUT/export.json` lists what the folder holds (name, repo id, folder, episodes, frames,
//! profile, embodiments, held-out or not, content hash). Every dataset is copied into a temporary sibling,
//! validated as LeRobot v3.0 there (`envs/collect/lerobot_v3.py`), then renamed into place, so
//! a dataset folder that exists is whole; concurrent exports into one folder take turns (a lock
//! on `OUT/.export.lock`). Nothing is written when a named dataset is not built or a destination
//! exists without `force`.
use crate::corpus::{self, BuildStatus, DatasetStatus};
use crate::errors::{BenchError, Result};
use crate::sim::ControlPath;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The namespace of exported repo ids and the sub-folder datasets are copied into.
pub const NAMESPACE: &str = "pyramidbench";
/// The index of an export folder.
pub const INDEX_FILE: &str = "export.json";
/// Held while an export writes into the folder.
pub const LOCK_FILE: &str = ".export.lock";

/// What to export.
#[derive(Debug, Clone)]
pub struct ExportRequest {
    /// The preset whose corpus (and held-out) manifests name the datasets.
    pub preset: String,
    /// Only these datasets (of either manifest); `None`: every corpus dataset.
    pub only: Option<Vec<String>>,
    /// With `only == None`: the held-out datasets too.
    pub heldout: bool,
    pub out: PathBuf,
    /// Replace datasets already exported to `out`.
    pub force: bool,
    /// The control path the datasets must be built by (default: the preset's).
    pub controller: Option<ControlPath>,
}

/// One exported dataset (a row of `export.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Exported {
    pub name: String,
    /// `pyramidbench/<name>`: the `repo_id` to give LeRobot.
    pub repo_id: String,
    /// The dataset folder, relative to the export folder (`pyramidbench/<name>`).
    pub root: String,
    pub episodes: u64,
    pub frames: u64,
    pub profile: String,
    pub embodiments: Vec<String>,
    pub heldout: bool,
    /// The dataset's content hash (as `bench data inspect` shows it and the quality cache keys).
    pub content_hash: String,
}

/// `export.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportIndex {
    pub codebase_version: String,
    pub datasets: Vec<Exported>,
}

/// The folder of dataset `name` in export folder `out`.
pub fn dataset_dir(out: &Path, name: &str) -> PathBuf {
    out.join(NAMESPACE).join(name)
}

/// Picks the datasets of `statuses` (each with whether it is held-out) that `only` names, or
/// every corpus dataset (and the held-out ones with `heldout`); refuses an unknown name and a
/// dataset that is not built, naming it and the command that builds it.
pub fn select<'a>(
    statuses: &'a [(DatasetStatus, bool)],
    only: Option<&[String]>,
    heldout: bool,
    preset: &str,
) -> Result<Vec<&'a (DatasetStatus, bool)>> {
    let chosen: Vec<&(DatasetStatus, bool)> = match only {
        Some(names) => {
            let mut out = Vec::new();
            for n in names {
                let Some(s) = statuses.iter().find(|(s, _)| &s.name == n) else {
                    let known: Vec<&str> = statuses.iter().map(|(s, _)| s.name.as_str()).collect();
                    return Err(BenchError::unknown("dataset", n.clone(), &known));
                };
                if !out.iter().any(|c: &&(DatasetStatus, bool)| c.0.name == *n) {
                    out.push(s);
                }
            }
            out
        }
        None => statuses.iter().filter(|(_, h)| heldout || !*h).collect(),
    };
    if chosen.is_empty() {
        return Err(BenchError::invalid("--only", "selects no dataset"));
    }
    if let Some((s, _)) = chosen.iter().find(|(s, _)| s.status != BuildStatus::Built) {
        let why = s
            .problem
            .as_deref()
            .map(|p| format!(" ({p})"))
            .unwrap_or_default();
        return Err(BenchError::invalid(
            "dataset",
            format!(
                "'{}' is {}{why}; build it first: bench data build --preset {preset} --only {}",
                s.name, s.status, s.name
            ),
        ));
    }
    Ok(chosen)
}

/// Exports the request's datasets from the cache of `root`; the index rows of what it copied.
pub fn export(root: &Path, req: &ExportRequest) -> Result<Vec<Exported>> {
    let preset = crate::presets::load(&req.preset)?;
    let control = req.controller.unwrap_or(preset.controller);
    let mut statuses = Vec::new();
    for (manifest, heldout) in [(&preset.corpus, false), (&preset.heldout, true)] {
        let dest = corpus::dest_for(root, manifest);
        for s in corpus::status(root, manifest, &dest, control)? {
            statuses.push((s, heldout, dest.clone()));
        }
    }
    let plain: Vec<(DatasetStatus, bool)> =
        statuses.iter().map(|(s, h, _)| (s.clone(), *h)).collect();
    let chosen = select(&plain, req.only.as_deref(), req.heldout, &req.preset)?;
    // One export into a folder at a time (the index is read, merged and rewritten).
    let _lock = crate::paths::FileLock::wait(&req.out.join(LOCK_FILE))?;
    for (s, _) in &chosen {
        let target = dataset_dir(&req.out, &s.name);
        if target.exists() && !req.force {
            return Err(BenchError::invalid(
                "--out",
                format!("{} exists (pass --force to replace it)", target.display()),
            ));
        }
    }
    let mut rows = Vec::new();
    for (s, heldout) in chosen {
        let src = statuses
            .iter()
            .find(|(t, _, _)| t.name == s.name)
            .map(|(_, _, dest)| dest.join(&s.name))
            .unwrap_or_default();
        let (episodes, frames, content_hash) =
            copy_validated(&src, &dataset_dir(&req.out, &s.name))?;
        rows.push(Exported {
            name: s.name.clone(),
            repo_id: format!("{NAMESPACE}/{}", s.name),
            root: format!("{NAMESPACE}/{}", s.name),
            episodes,
            frames,
            profile: s.profile.clone(),
            embodiments: s.embodiments.clone(),
            heldout: *heldout,
            content_hash,
        });
    }
    write_index(&req.out, &rows)?;
    Ok(rows)
}

/// Copies dataset folder `src` to `dst` through a temporary sibling, validates the copy as
/// LeRobot v3.0 and renames it into place (an old `dst` is replaced); (episodes, frames, content
/// hash).
fn copy_validated(src: &Path, dst: &Path) -> Result<(u64, u64, String)> {
    let tmp = crate::paths::temp_sibling(dst, "dataset")?;
    let _ = std::fs::remove_dir_all(&tmp);
    let done = copy_tree(src, &tmp).and_then(|()| {
        let info = corpus::inspect(&tmp, false)?;
        let count = |k: &str| info.get(k).and_then(serde_json::Value::as_u64).unwrap_or(0);
        let hash = info
            .get("content_hash")
            .and_then(serde_json::Value::as_str)
            .unwrap_or_default()
            .to_string();
        Ok((count("episodes"), count("frames"), hash))
    });
    let counts = match done {
        Ok(c) => c,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    if dst.exists() {
        let old = crate::paths::temp_sibling(Path::new(&format!("{}.old", dst.display())), "old")?;
        std::fs::rename(dst, &old).map_err(|e| BenchError::io(dst, e))?;
        std::fs::rename(&tmp, dst).map_err(|e| BenchError::io(dst, e))?;
        let _ = std::fs::remove_dir_all(&old);
    } else {
        std::fs::rename(&tmp, dst).map_err(|e| BenchError::io(dst, e))?;
    }
    Ok(counts)
}

/// Copies every regular file and folder under `src` into the new folder `dst`.
fn copy_tree(src: &Path, dst: &Path) -> Result<()> {
    std::fs::create_dir_all(dst).map_err(|e| BenchError::io(dst, e))?;
    for e in std::fs::read_dir(src).map_err(|e| BenchError::io(src, e))? {
        let e = e.map_err(|e| BenchError::io(src, e))?;
        let kind = e.file_type().map_err(|err| BenchError::io(e.path(), err))?;
        let to = dst.join(e.file_name());
        if kind.is_dir() {
            copy_tree(&e.path(), &to)?;
        } else if kind.is_file() {
            std::fs::copy(e.path(), &to).map_err(|err| BenchError::io(e.path(), err))?;
        }
    }
    Ok(())
}

/// Merges `rows` into `OUT/export.json` (rows of earlier exports to the same folder stay unless
/// replaced), written atomically, sorted by name.
fn write_index(out: &Path, rows: &[Exported]) -> Result<()> {
    let path = out.join(INDEX_FILE);
    let mut by_name: BTreeMap<String, Exported> = BTreeMap::new();
    if let Ok(bytes) = std::fs::read(&path) {
        let old: ExportIndex = serde_json::from_slice(&bytes).map_err(|e| BenchError::Config {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        for r in old.datasets {
            if dataset_dir(out, &r.name).is_dir() {
                by_name.insert(r.name.clone(), r);
            }
        }
    }
    for r in rows {
        by_name.insert(r.name.clone(), r.clone());
    }
    let index = ExportIndex {
        codebase_version: "v3.0".into(),
        datasets: by_name.into_values().collect(),
    };
    let bytes = serde_json::to_vec_pretty(&index).map_err(|e| BenchError::Config {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    crate::paths::write_atomic(&path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn st(name: &str, status: BuildStatus) -> DatasetStatus {
        DatasetStatus::for_test(name, "drawer", 2, status)
    }

    #[test]
    fn selection_names_unknown_and_unbuilt_datasets() {
        let all = vec![
            (st("a", BuildStatus::Built), false),
            (st("b", BuildStatus::Built), false),
            (st("h", BuildStatus::Built), true),
        ];
        let names = |v: Vec<&(DatasetStatus, bool)>| -> Vec<String> {
            v.iter().map(|(s, _)| s.name.clone()).collect()
        };
        assert_eq!(names(select(&all, None, false, "p").unwrap()), ["a", "b"]);
        assert_eq!(
            names(select(&all, None, true, "p").unwrap()),
            ["a", "b", "h"]
        );
        let only = vec!["h".to_string(), "a".to_string(), "h".to_string()];
        assert_eq!(
            names(select(&all, Some(&only), false, "p").unwrap()),
            ["h", "a"]
        );
        let e = select(&all, Some(&["zz".to_string()]), false, "p")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown dataset 'zz'") && e.contains("a, b, h"),
            "{e}"
        );

        let mut stale = st("b", BuildStatus::Stale);
        stale.problem = Some("data/chunk-000/file-000.parquet is missing".into());
        let some = vec![(st("a", BuildStatus::Built), false), (stale, false)];
        let e = select(&some, None, false, "smoke").unwrap_err().to_string();
        assert!(
            e.contains("'b' is stale (data/chunk-000/file-000.parquet is missing)")
                && e.contains("bench data build --preset smoke --only b"),
            "{e}"
        );
        let missing = vec![(st("m", BuildStatus::Missing), false)];
        let e = select(&missing, None, false, "p").unwrap_err().to_string();
        assert!(e.contains("'m' is missing"), "{e}");
    }

    #[test]
    fn copy_tree_copies_every_file_and_the_index_merges() {
        let t = tempfile::tempdir().unwrap();
        let src = t.path().join("src");
        std::fs::create_dir_all(src.join("data/chunk-000")).unwrap();
        std::fs::create_dir_all(src.join("meta/episodes/chunk-000")).unwrap();
        std::fs::write(src.join("data/chunk-000/file-000.parquet"), b"abc").unwrap();
        std::fs::write(src.join("meta/info.json"), b"{}").unwrap();
        let dst = t.path().join("dst");
        copy_tree(&src, &dst).unwrap();
        assert_eq!(
            std::fs::read(dst.join("data/chunk-000/file-000.parquet")).unwrap(),
            b"abc"
        );
        assert!(dst.join("meta/episodes/chunk-000").is_dir());

        let out = t.path().join("out");
        let row = |n: &str, e: u64| Exported {
            name: n.into(),
            repo_id: format!("pyramidbench/{n}"),
            root: format!("pyramidbench/{n}"),
            episodes: e,
            frames: 10 * e,
            profile: "teleop".into(),
            embodiments: vec!["Panda".into()],
            heldout: false,
            content_hash: format!("{n}{e}"),
        };
        for n in ["x", "y"] {
            std::fs::create_dir_all(dataset_dir(&out, n)).unwrap();
        }
        write_index(&out, &[row("y", 1)]).unwrap();
        write_index(&out, &[row("x", 2), row("y", 3)]).unwrap();
        let read = |out: &Path| -> ExportIndex {
            serde_json::from_slice(&std::fs::read(out.join(INDEX_FILE)).unwrap()).unwrap()
        };
        let idx = read(&out);
        assert_eq!(idx.codebase_version, "v3.0");
        assert_eq!(idx.datasets, vec![row("x", 2), row("y", 3)]);
        // a row whose folder was removed by hand leaves the index at the next export
        std::fs::remove_dir_all(dataset_dir(&out, "x")).unwrap();
        write_index(&out, &[row("y", 4)]).unwrap();
        assert_eq!(read(&out).datasets, vec![row("y", 4)]);
    }
}
