//! `bench report RUN_DIR... [--out DIR]`: writes report.md, a self-contained report.html and
//! figures/*.svg for a set of run folders.
use crate::report;
use crate::results::RunFolder;
use anyhow::Context;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// One or more run folders (written by `bench run`).
    #[arg(required = true)]
    pub run_dirs: Vec<PathBuf>,
    /// Output folder (default: the first run folder's `report/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut runs = Vec::new();
    for d in &args.run_dirs {
        runs.push(RunFolder::load(d).with_context(|| format!("reading run {}", d.display()))?);
    }
    let out = args.out.unwrap_or_else(|| args.run_dirs[0].join("report"));
    let r = report::build(&runs)?;
    report::write(&r, &out).with_context(|| format!("writing report to {}", out.display()))?;
    println!(
        "wrote {} and {} ({} figures)",
        out.join("report.md").display(),
        out.join("report.html").display(),
        r.figures.len()
    );
    Ok(())
}
