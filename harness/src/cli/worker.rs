//! `bench worker`: the hidden entry point of worker processes (not for people).
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long)]
    pub root: PathBuf,
    #[arg(long, default_value_t = 0)]
    pub index: usize,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    crate::workers::worker_main(args.root, args.index, crate::engine::jobs::registry())?;
    Ok(())
}
