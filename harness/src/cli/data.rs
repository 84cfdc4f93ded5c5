//! `bench data build|list|inspect|export|import|remove`: the demonstration corpus.
use super::common::{self, markdown_table};
use crate::corpus;
use crate::corpus::BuildStatus;
use crate::errors::BenchError;
use crate::progress::Bars;
use crate::sim::ControlPath;
use anyhow::Context;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: DataCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum DataCommand {
    /// Builds the preset's corpus and held-out split (missing datasets only; resumable).
    Build {
        #[arg(long, default_value = "default")]
        preset: String,
        /// Only these datasets (comma list).
        #[arg(long)]
        only: Option<String>,
        /// Rebuild even if built.
        #[arg(long)]
        force: bool,
        #[arg(long, value_parser = common::at_least_one::<usize>)]
        workers: Option<usize>,
        #[command(flatten)]
        exec: common::ExecArgs,
        /// Control path of the robosuite tasks: native | robosuite (default: the preset's).
        #[arg(long)]
        controller: Option<ControlPath>,
    },
    /// The datasets of the preset's manifest, with profile, embodiments, tasks, episodes, status.
    List {
        #[arg(long, default_value = "default")]
        preset: String,
        #[arg(long)]
        json: bool,
        /// Status as built by this control path (default: the preset's).
        #[arg(long)]
        controller: Option<ControlPath>,
    },
    /// Episodes, frames, success rate, embodiments and profile of one dataset (name or path).
    Inspect {
        name: String,
        #[arg(long, default_value = "default")]
        preset: String,
        #[arg(long)]
        json: bool,
    },
    /// Copies built datasets to OUT/pyramidbench/<name>/ for LeRobot's own loader (repo id
    /// pyramidbench/<name>), with OUT/export.json listing them.
    Export {
        /// The export folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "default")]
        preset: String,
        /// Only these datasets, of the corpus or the held-out split (comma list); default every
        /// corpus dataset.
        #[arg(long)]
        only: Option<String>,
        /// The held-out datasets too (without --only).
        #[arg(long)]
        heldout: bool,
        /// Replace datasets already in OUT.
        #[arg(long)]
        force: bool,
        /// The control path the datasets were built by (default: the preset's).
        #[arg(long)]
        controller: Option<ControlPath>,
    },
    /// Registers an external LeRobot v3.0 dataset as a source (validated first).
    Import {
        path: PathBuf,
        /// Name to register it under (default: the folder name).
        #[arg(long)]
        name: Option<String>,
    },
    /// Unregisters an imported dataset (its folder is left as it is).
    Remove { name: String },
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        DataCommand::Build {
            preset,
            only,
            force,
            workers,
            exec,
            controller,
        } => build(&preset, only.as_deref(), force, workers, &exec, controller),
        DataCommand::List {
            preset,
            json,
            controller,
        } => list(&preset, json, controller),
        DataCommand::Inspect { name, preset, json } => inspect(&name, &preset, json),
        DataCommand::Export {
            out,
            preset,
            only,
            heldout,
            force,
            controller,
        } => export(crate::lerobot_export::ExportRequest {
            preset,
            only: only.map(|s| s.split(',').map(|x| x.trim().to_string()).collect()),
            heldout,
            out,
            force,
            controller,
        }),
        DataCommand::Import { path, name } => import(&path, name),
        DataCommand::Remove { name } => remove(&name),
    }
}

/// The preset's corpus and held-out manifests, and the control path they are built with.
fn manifests(
    preset: &str,
    controller: Option<ControlPath>,
) -> anyhow::Result<(Vec<(String, bool)>, ControlPath)> {
    let p = crate::presets::load(preset)?;
    let control = controller.unwrap_or(p.controller);
    Ok((vec![(p.corpus, false), (p.heldout, true)], control))
}

fn build(
    preset: &str,
    only: Option<&str>,
    force: bool,
    workers: Option<usize>,
    exec: &common::ExecArgs,
    controller: Option<ControlPath>,
) -> anyhow::Result<()> {
    let root = common::root_with_python()?;
    let exec = exec.executor(&root, workers, &[])?;
    let t = std::time::Instant::now();
    let only: Option<Vec<String>> =
        only.map(|s| s.split(',').map(|x| x.trim().to_string()).collect());
    let bars = Bars::new();
    let cx = crate::engine::Context::new(&root, exec.as_ref(), &bars);
    let mut rows = Vec::new();
    let mut matched = 0usize;
    let (lists, control) = manifests(preset, controller)?;
    for (manifest, heldout) in lists {
        let req = crate::engine::BuildRequest {
            manifest: &manifest,
            heldout,
            control,
            only: only.as_deref(),
            force,
        };
        let m = crate::engine::build_corpus(&cx, &req, |n, r| {
            Some(match r {
                Ok(c) => format!(
                    "built {n}: {} episodes, {} frames, {} control steps, {:.0} s",
                    c.episodes, c.frames, c.control_steps, c.seconds
                ),
                Err(e) => format!("FAILED {n}: {e}"),
            })
        })
        .with_context(|| format!("building {manifest}"))?;
        matched += m.matched;
        for c in m.built {
            rows.push(vec![
                c.name,
                c.episodes.to_string(),
                c.frames.to_string(),
                format!("{}/{}", c.successes, c.attempts),
                c.control_steps.to_string(),
                format!("{:.0}", c.seconds),
            ]);
        }
    }
    if let Some(o) = &only {
        if matched < o.len() {
            anyhow::bail!(BenchError::invalid(
                "--only",
                "names a dataset not in the preset's manifests"
            ));
        }
    }
    if !rows.is_empty() {
        println!(
            "{}",
            markdown_table(
                &[
                    "dataset",
                    "episodes",
                    "frames",
                    "successes/attempts",
                    "control steps",
                    "s"
                ],
                &rows
            )
        );
    }
    println!(
        "{} datasets built ({control} control), the rest already up to date ({:.0} s wall)",
        rows.len(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

fn list(preset: &str, json: bool, controller: Option<ControlPath>) -> anyhow::Result<()> {
    let root = common::root_with_python()?;
    let mut all = Vec::new();
    let (lists, control) = manifests(preset, controller)?;
    for (manifest, heldout) in lists {
        let dest = corpus::dest_for(&root, &manifest);
        for s in corpus::status(&root, &manifest, &dest, control)? {
            all.push((s, heldout));
        }
    }
    let imports = corpus::read_imports(&root)?;
    if json {
        let v: Vec<serde_json::Value> = all
            .iter()
            .map(|(s, h)| {
                let mut v = serde_json::to_value(s).unwrap_or_default();
                v["heldout"] = serde_json::json!(h);
                v
            })
            .chain(imports.iter().map(|(n, p)| match corpus::import_problem(&root, n, p) {
                None => serde_json::json!({"name": n, "path": p, "profile": "imported", "status": "built"}),
                Some(why) => serde_json::json!({"name": n, "path": p, "profile": "imported", "status": "changed", "problem": why}),
            }))
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    let rows: Vec<Vec<String>> = all
        .iter()
        .map(|(s, h)| {
            vec![
                s.name.clone(),
                if *h {
                    format!("{} (held-out)", s.profile)
                } else {
                    s.profile.clone()
                },
                s.embodiments.join(","),
                s.tasks.join(","),
                s.episodes.to_string(),
                match &s.problem {
                    Some(p) => format!("{} ({p})", s.status),
                    None => s.status.to_string(),
                },
            ]
        })
        .chain(imports.iter().map(|(n, p)| {
            vec![
                n.clone(),
                "imported".into(),
                "-".into(),
                "-".into(),
                "-".into(),
                match corpus::import_problem(&root, n, p) {
                    None => p.clone(),
                    Some(why) => format!("changed since import ({why}): {p}"),
                },
            ]
        }))
        .collect();
    println!(
        "{}",
        markdown_table(
            &[
                "dataset",
                "profile",
                "embodiments",
                "tasks",
                "episodes",
                "status"
            ],
            &rows
        )
    );
    let built = all
        .iter()
        .filter(|(s, _)| s.status == BuildStatus::Built)
        .count();
    println!("{built}/{} built", all.len());
    Ok(())
}

fn inspect(name: &str, preset: &str, json: bool) -> anyhow::Result<()> {
    let root = common::root_with_python()?;
    let path = if Path::new(name).is_dir() {
        PathBuf::from(name)
    } else if let Some(p) = corpus::read_imports(&root)?.get(name) {
        PathBuf::from(p)
    } else {
        let mut found = None;
        for (manifest, _) in manifests(preset, None)?.0 {
            let p = corpus::dest_for(&root, &manifest).join(name);
            if p.is_dir() {
                found = Some(p);
            }
        }
        found.ok_or_else(|| {
            BenchError::invalid(
                "NAME",
                format!("no built dataset '{name}' (see bench data list)"),
            )
        })?
    };
    let info = corpus::inspect(&path, false)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        let obj = info.as_object().cloned().unwrap_or_default();
        let rows: Vec<Vec<String>> = obj
            .iter()
            .map(|(k, v)| vec![k.clone(), v.to_string().trim_matches('"').to_string()])
            .collect();
        println!("{}", markdown_table(&["field", "value"], &rows));
    }
    Ok(())
}

fn export(req: crate::lerobot_export::ExportRequest) -> anyhow::Result<()> {
    let root = common::root_with_python()?;
    let rows = crate::lerobot_export::export(&root, &req)?;
    let table: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.repo_id.clone(),
                r.episodes.to_string(),
                r.frames.to_string(),
                r.profile.clone(),
                r.embodiments.join(","),
            ]
        })
        .collect();
    println!(
        "{}",
        markdown_table(
            &["repo_id", "episodes", "frames", "profile", "embodiments"],
            &table
        )
    );
    let out = req.out.canonicalize().unwrap_or(req.out.clone());
    println!(
        "{} LeRobot v3.0 datasets in {} (index: {})",
        rows.len(),
        out.display(),
        out.join(crate::lerobot_export::INDEX_FILE).display(),
    );
    if let Some(first) = rows.first() {
        println!(
            "load one with LeRobotDataset(\"{}\", root=\"{}\")",
            first.repo_id,
            out.join(&first.root).display()
        );
    }
    Ok(())
}

/// Validates and registers an import; `imports.json` is rewritten atomically under its lock, so
/// a refused import writes nothing and two concurrent imports both land.
fn import(path: &Path, name: Option<String>) -> anyhow::Result<()> {
    let root = common::root_with_python()?;
    let abs = path.canonicalize().map_err(|e| BenchError::io(path, e))?;
    let name = name.unwrap_or_else(|| {
        abs.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "imported".into())
    });
    let info = corpus::check_import(&abs, &name)?;
    let hash = crate::engine::content_hash(&corpus::inspect(&abs, false)?)?;
    let _lock = crate::paths::FileLock::wait(&corpus::imports_lock_path(&root))?;
    corpus::check_not_a_copy(&root, &abs)?;
    let mut imports = corpus::read_imports(&root)?;
    let abs_s = abs.to_string_lossy().into_owned();
    if let Some(p) = imports.get(&name) {
        anyhow::bail!(BenchError::invalid(
            "--name",
            format!("'{name}' is already imported (from {p}); bench data remove {name} first, or pass another --name")
        ));
    }
    if let Some((other, _)) = imports.iter().find(|(_, p)| **p == abs_s) {
        anyhow::bail!(BenchError::invalid(
            "PATH",
            format!("{abs_s} is already imported as '{other}'")
        ));
    }
    // The record first: an import listed in imports.json always has one.
    corpus::record_import(&root, &name, &abs, &hash)?;
    imports.insert(name.clone(), abs_s);
    corpus::write_imports(&root, &imports)?;
    println!(
        "imported {name}: {} episodes, {} frames",
        info.get("episodes").cloned().unwrap_or_default(),
        info.get("frames").cloned().unwrap_or_default()
    );
    Ok(())
}

/// Undoes `bench data import NAME`: the entry leaves `imports.json` (atomic rewrite under the
/// imports lock); the dataset folder itself is not touched.
fn remove(name: &str) -> anyhow::Result<()> {
    let root = crate::paths::project_root()?;
    let _lock = crate::paths::FileLock::wait(&corpus::imports_lock_path(&root))?;
    let mut imports = corpus::read_imports(&root)?;
    let Some(path) = imports.remove(name) else {
        let known: Vec<&str> = imports.keys().map(String::as_str).collect();
        anyhow::bail!(BenchError::invalid(
            "NAME",
            format!(
                "no imported dataset '{name}' (imported: {})",
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            )
        ));
    };
    corpus::write_imports(&root, &imports)?;
    corpus::remove_import_record(&root, name)?;
    println!("removed import {name} ({path} left in place)");
    Ok(())
}
