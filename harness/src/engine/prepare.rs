//! Stages 1-2: the corpus and its quality table.
use crate::corpus;
use crate::errors::{BenchError, Result};
use crate::presets::Preset;
use crate::quality::{self, QualityTable, ScoredDataset};
use crate::results::QualityRow;
use crate::workers::Pool;
use std::path::Path;

/// The built corpus: datasets to train on and the held-out split.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub datasets: Vec<ScoredDataset>,
    pub heldout: Vec<String>,
}

/// Builds whatever of the preset's corpus and held-out split is missing.
pub fn prepare_corpus(pool: &Pool, root: &Path, preset: &Preset) -> Result<Prepared> {
    let mut datasets = Vec::new();
    let mut heldout = Vec::new();
    for (manifest, is_heldout) in [(&preset.corpus, false), (&preset.heldout, true)] {
        let dest = corpus::dest_for(root, manifest);
        let status = corpus::status(root, manifest, &dest, preset.controller)?;
        let missing: Vec<String> = status
            .iter()
            .filter(|s| s.status != "built")
            .map(|s| s.name.clone())
            .collect();
        if !missing.is_empty() {
            let what = if is_heldout { "held-out" } else { "corpus" };
            let pb = crate::cli::common::bar(missing.len() as u64, what);
            let control = preset.controller;
            corpus::build(
                pool,
                root,
                manifest,
                &dest,
                &missing,
                false,
                control,
                |n, r| {
                    pb.inc(1);
                    if let Err(e) = r {
                        crate::cli::common::say(&pb, format!("dataset {n} failed: {e}"));
                    }
                },
            )?;
            pb.finish_and_clear();
        }
        for s in status {
            let path = dest.join(&s.name).to_string_lossy().into_owned();
            if is_heldout {
                heldout.push(path);
            } else {
                datasets.push(ScoredDataset {
                    name: s.name,
                    path,
                    profile: s.profile,
                    embodiments: s.embodiments,
                    episodes: s.episodes,
                });
            }
        }
    }
    for (name, path) in corpus::read_imports(root)? {
        let info = corpus::inspect(Path::new(&path), false)?;
        datasets.push(ScoredDataset {
            name,
            path,
            profile: "imported".into(),
            embodiments: info
                .get("embodiments")
                .and_then(|v| serde_json::from_value(v.clone()).ok())
                .unwrap_or_default(),
            episodes: info.get("episodes").and_then(|v| v.as_u64()).unwrap_or(0),
        });
    }
    if datasets.is_empty() {
        return Err(BenchError::invalid(
            "corpus",
            "the manifest has no datasets",
        ));
    }
    Ok(Prepared { datasets, heldout })
}

/// Quality scores of the prepared corpus (cached per dataset content and proxy config).
pub fn quality_table(
    pool: &Pool,
    root: &Path,
    preset: &Preset,
    prepared: &Prepared,
) -> Result<(QualityTable, Vec<QualityRow>)> {
    let n = prepared.datasets.len() as u64 * preset.quality.seeds;
    let pb = crate::cli::common::bar(n, "quality");
    let table = quality::score(
        pool,
        root,
        &prepared.datasets,
        &prepared.heldout,
        &preset.quality,
        preset.strategy.k,
        || pb.inc(1),
    )?;
    pb.finish_and_clear();
    let rows = table
        .datasets
        .iter()
        .map(|d| QualityRow {
            dataset: d.name.clone(),
            profile: d.profile.clone(),
            embodiments: d.embodiments.clone(),
            size: d.episodes,
            q: d.q,
            tier: d.tier as u64,
        })
        .collect();
    Ok((table, rows))
}
