//! Stages 1-2: the corpus and its quality table.
use super::Context;
use crate::corpus::{self, BuildStatus, CollectResult, Dataset, DatasetStatus};
use crate::errors::{BenchError, Result};
use crate::presets::Preset;
use crate::progress::{self, Stage};
use crate::quality::{self, QualityTable};
use crate::sim::ControlPath;
use std::path::{Path, PathBuf};

/// The built corpus: datasets to train on (not yet scored) and the held-out split. While any
/// clone of it lives, this process holds a shared lock on each built dataset of the cache
/// ([`corpus::read_locks`]), so no other bench process rebuilds one under it.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub datasets: Vec<Dataset>,
    pub heldout: Vec<String>,
    pub readers: std::sync::Arc<Vec<crate::paths::FileLock>>,
}

/// Builds whatever of the preset's corpus and held-out split is missing or stale.
/// Imports are checked first: one whose files changed since `bench data import` fails the
/// stage in one line before anything is built. Each manifest's folder is locked while its
/// status is read and its missing datasets built ([`corpus::lock`]); before it is released the
/// datasets are locked shared for as long as the returned [`Prepared`] lives.
pub fn prepare_corpus(cx: &Context, preset: &Preset) -> Result<Prepared> {
    let imported = checked_imports(cx)?;
    let mut datasets = Vec::new();
    let mut heldout = Vec::new();
    let mut readers = Vec::new();
    for (manifest, is_heldout) in [(&preset.corpus, false), (&preset.heldout, true)] {
        let req = BuildRequest {
            manifest,
            heldout: is_heldout,
            control: preset.controller,
            only: None,
            force: false,
        };
        let m = build_corpus(cx, &req, |n, r| {
            r.as_ref().err().map(|e| format!("dataset {n} failed: {e}"))
        })?;
        let names: Vec<String> = m.status.iter().map(|s| s.name.clone()).collect();
        readers.extend(corpus::read_locks(&m.dest, &names)?);
        for s in &m.status {
            let path = m.dest.join(&s.name).to_string_lossy().into_owned();
            if is_heldout {
                heldout.push(path);
            } else {
                datasets.push(Dataset {
                    name: s.name.clone(),
                    path,
                    profile: s.profile.clone(),
                    embodiments: s.embodiments.clone(),
                    episodes: s.episodes,
                    tasks: s.tasks.clone(),
                    scores: None,
                });
            }
        }
    }
    datasets.extend(imported);
    if datasets.is_empty() {
        return Err(BenchError::invalid(
            "corpus",
            "the manifest has no datasets",
        ));
    }
    Ok(Prepared {
        datasets,
        heldout,
        readers: std::sync::Arc::new(readers),
    })
}

/// Which datasets of one manifest to build: of those `only` names (all without it), the
/// missing or stale ones, or every one with `force`.
#[derive(Debug, Clone, Copy)]
pub struct BuildRequest<'a> {
    pub manifest: &'a str,
    /// The held-out split's manifest (its own progress stage).
    pub heldout: bool,
    pub control: ControlPath,
    pub only: Option<&'a [String]>,
    pub force: bool,
}

/// One manifest after [`build_corpus`]: its folder, its datasets' status as found (before the
/// build), how many of them `only` matched, what was built. The manifest's folder stays locked
/// while this lives.
pub struct ManifestBuild {
    pub dest: PathBuf,
    pub status: Vec<DatasetStatus>,
    pub matched: usize,
    pub built: Vec<CollectResult>,
    _lock: crate::paths::FileLock,
}

/// Builds the selected datasets of one manifest in its cache folder ([`corpus::dest_for`]),
/// each a unit on the executor, reported as a progress stage (`note` says what each finished
/// unit prints). The folder is locked first ([`corpus::lock`]): another bench process building
/// it finishes, and what it built is then up to date here. `bench data build` and the corpus
/// stage ([`prepare_corpus`]) both build through this.
pub fn build_corpus(
    cx: &Context,
    req: &BuildRequest,
    note: impl Fn(&str, &std::result::Result<CollectResult, String>) -> Option<String>,
) -> Result<ManifestBuild> {
    let dest = corpus::dest_for(cx.root, req.manifest);
    let lock = corpus::lock(&dest, |holder| {
        cx.reporter.report(progress::Event::Info(format!(
            "corpus: waiting for another bench process building {} ({holder})",
            dest.display()
        )))
    })?;
    let status = cx
        .catalog
        .status(cx.root, req.manifest, &dest, req.control)?;
    let selected = |s: &&DatasetStatus| req.only.is_none_or(|o| o.contains(&s.name));
    let names: Vec<String> = status
        .iter()
        .filter(selected)
        .filter(|s| req.force || s.status != BuildStatus::Built)
        .map(|s| s.name.clone())
        .collect();
    let matched = status.iter().filter(selected).count();
    let mut built = Vec::new();
    if !names.is_empty() {
        let stage = if req.heldout {
            Stage::Heldout
        } else {
            Stage::Corpus
        };
        progress::started(cx.reporter, stage, names.len());
        built = corpus::build(
            cx.exec,
            cx.root,
            req.manifest,
            &dest,
            &names,
            req.force,
            req.control,
            |n, r| progress::unit(cx.reporter, stage, note(n, r)),
        )?;
        progress::finished(cx.reporter, stage, "");
    }
    Ok(ManifestBuild {
        dest,
        status,
        matched,
        built,
        _lock: lock,
    })
}

/// The imported datasets, each checked against what `bench data import` recorded (file sizes,
/// then content hash); an import recorded before such records is recorded now, with a warning.
fn checked_imports(cx: &Context) -> Result<Vec<Dataset>> {
    let mut out = Vec::new();
    for (name, path) in corpus::read_imports(cx.root)? {
        let rec = corpus::read_import_record(cx.root, &name)?;
        let mut seen = None;
        let checked = corpus::verify_import(rec.as_ref(), &name, &path, || {
            let v = cx.catalog.inspect(Path::new(&path))?;
            let h = content_hash(&v)?;
            seen = Some(v);
            Ok(h)
        })?;
        let info = match seen {
            Some(v) => v,
            None => cx
                .catalog
                .inspect(Path::new(&path))
                .map_err(|e| BenchError::Config {
                    path: path.clone().into(),
                    reason: format!("import '{name}': {e}"),
                })?,
        };
        if !checked {
            corpus::record_import(cx.root, &name, Path::new(&path), &content_hash(&info)?)?;
            cx.reporter.report(progress::Event::Warning(format!(
                "import '{name}' ({path}) had no record of its files (imported before records): its files as they are now are recorded and checked from now on"
            )));
        }
        out.push(Dataset {
            name,
            path,
            profile: "imported".into(),
            embodiments: info
                .get("embodiments")
                .and_then(|v| serde_json::from_value(v.clone()).ok())
                .unwrap_or_default(),
            episodes: info.get("episodes").and_then(|v| v.as_u64()).unwrap_or(0),
            tasks: info
                .get("tasks")
                .and_then(|v| serde_json::from_value(v.clone()).ok())
                .unwrap_or_default(),
            scores: None,
        });
    }
    Ok(out)
}

/// `content_hash` of a dataset summary (`envs.collect.collect.inspect_dataset`).
pub fn content_hash(info: &serde_json::Value) -> Result<String> {
    info.get("content_hash")
        .and_then(|h| h.as_str())
        .map(str::to_string)
        .ok_or_else(|| BenchError::Python {
            context: "inspect_dataset".into(),
            message: "the summary has no content_hash".into(),
        })
}

/// Quality scores of the prepared corpus (cached per dataset content and proxy config): the
/// same datasets, each with its scores.
pub fn quality_table(cx: &Context, preset: &Preset, prepared: &Prepared) -> Result<QualityTable> {
    let n = prepared.datasets.len() * preset.quality.seeds as usize;
    progress::started(cx.reporter, Stage::Quality, n);
    let table = quality::score(
        cx.exec,
        cx.root,
        &prepared.datasets,
        &prepared.heldout,
        &preset.quality,
        preset.strategy.k,
        || progress::unit(cx.reporter, Stage::Quality, None),
    )?;
    progress::finished(cx.reporter, Stage::Quality, "");
    Ok(table)
}
