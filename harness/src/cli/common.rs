//! Pieces several subcommands share: the project root, the interpreter, value parsers, tables.
use crate::errors::{BenchError, Result};
use std::path::PathBuf;

/// The project root, with the embedded interpreter started.
pub fn root_with_python() -> Result<PathBuf> {
    let root = crate::paths::project_root()?;
    // Temporary files of dead processes in the caches (a kill or a full disk mid-write).
    crate::paths::clean_dead_temps(&crate::paths::cache_dir(&root), 4);
    crate::python::start(&root)?;
    Ok(root)
}

/// `--workers N` (N >= 1, checked by its value parser), default the number of cores.
pub fn workers(arg: Option<usize>) -> usize {
    arg.unwrap_or_else(crate::workers::default_workers)
}

/// Where units of work run: `--executor local|ray [--ray-address ADDR]` (flattened into the
/// commands that run stages).
#[derive(Debug, Clone, clap::Args)]
pub struct ExecArgs {
    /// Where units run: local (worker processes on this machine) | ray (a Ray cluster; one
    /// `bench worker` per Ray actor).
    #[arg(long, value_enum, default_value_t = ExecutorKind::Local)]
    pub executor: ExecutorKind,
    /// With --executor ray: the head node's host:port (default: $RAY_ADDRESS, as Ray itself).
    #[arg(long)]
    pub ray_address: Option<String>,
    /// With --executor ray: a folder every node mounts (a cluster file system); the files units
    /// read and write (corpus, quality results, policies, recordings) go through it, so no node
    /// needs this machine's cache or run folder.
    #[arg(long)]
    pub shared_dir: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExecutorKind {
    Local,
    Ray,
}

impl ExecArgs {
    /// The executor the flags ask for: the local pool of `workers` processes, or the Ray cluster
    /// (at most `workers` slots when `--workers` was given, else every CPU of the cluster).
    /// With `--shared-dir`, the files units name under the cache, the imported datasets and
    /// `travel` (the command's output folders) go through the shared folder. Nothing is written
    /// when the cluster cannot be reached or the shared folder is unusable.
    pub fn executor(
        &self,
        root: &std::path::Path,
        workers_arg: Option<usize>,
        travel: &[&std::path::Path],
    ) -> Result<Box<dyn crate::executor::Executor>> {
        match self.executor {
            ExecutorKind::Local => {
                if self.ray_address.is_some() {
                    return Err(BenchError::invalid(
                        "--ray-address",
                        "only with --executor ray",
                    ));
                }
                self.shared(root, travel)?;
                let pool = crate::workers::Pool::new(crate::workers::PoolOptions::new(
                    root.to_path_buf(),
                    workers(workers_arg),
                )?)?;
                Ok(Box::new(pool))
            }
            ExecutorKind::Ray => {
                let address = match &self.ray_address {
                    Some(a) => a.clone(),
                    None => std::env::var(crate::ray::ADDRESS_ENV).map_err(|_| {
                        BenchError::invalid(
                            "--ray-address",
                            format!(
                                "--executor ray needs --ray-address or ${}",
                                crate::ray::ADDRESS_ENV
                            ),
                        )
                    })?,
                };
                let mut opts = crate::ray::RayOptions::new(root.to_path_buf(), address);
                opts.workers = workers_arg;
                opts.shared = self.shared(root, travel)?;
                Ok(Box::new(crate::ray::RayExecutor::connect(opts)?))
            }
        }
    }
}

impl ExecArgs {
    /// `--shared-dir`, checked (it exists and is writable; refused with the local executor,
    /// whose workers share this machine's files already), with what travels through it: the
    /// cache, the imported datasets and `travel`.
    pub fn shared(
        &self,
        root: &std::path::Path,
        travel: &[&std::path::Path],
    ) -> Result<Option<crate::cluster_share::SharedDir>> {
        let Some(dir) = &self.shared_dir else {
            return Ok(None);
        };
        if self.executor == ExecutorKind::Local {
            return Err(BenchError::invalid(
                crate::cluster_share::FLAG,
                "only with --executor ray (local workers share this machine's files already)",
            ));
        }
        let mut shared = crate::cluster_share::SharedDir::open(dir)?;
        shared.travel(&crate::paths::cache_dir(root))?;
        for (_, path) in crate::corpus::read_imports(root)? {
            shared.travel(std::path::Path::new(&path))?;
        }
        for t in travel {
            shared.travel(t)?;
        }
        Ok(Some(shared))
    }

    /// An output folder as units will name it: absolute with `--executor ray` (a node does not
    /// run in this directory, and `--shared-dir` maps absolute paths only).
    pub fn place(&self, out: PathBuf) -> Result<PathBuf> {
        match self.executor {
            ExecutorKind::Local => Ok(out),
            ExecutorKind::Ray => std::path::absolute(&out).map_err(|e| BenchError::io(&out, e)),
        }
    }
}

/// clap value parser of a count that must be at least 1.
pub fn at_least_one<T>(s: &str) -> std::result::Result<T, String>
where
    T: std::str::FromStr + PartialOrd + From<u8>,
{
    let v: T = s.trim().parse().map_err(|_| {
        if s.trim().parse::<i128>().is_ok_and(|n| n < 1) {
            format!("{} is out of range (must be at least 1)", s.trim())
        } else {
            format!("'{s}' is not a whole number")
        }
    })?;
    if v < T::from(1) {
        return Err("must be at least 1".into());
    }
    Ok(v)
}

/// clap value parser of a finite number of seconds above 0.
pub fn positive_seconds(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("{v} s: must be a finite number above 0"));
    }
    Ok(v)
}

/// clap value parser of `--step-budget`: seconds per step in the range a preset's
/// `step_budget_s` may take.
pub fn step_budget(s: &str) -> std::result::Result<f64, String> {
    let v = positive_seconds(s)?;
    let r = crate::presets::STEP_BUDGET_RANGE_S;
    if !r.contains(&v) {
        return Err(format!(
            "{v} s per step: must be in [{}, {}]",
            r.start(),
            r.end()
        ));
    }
    Ok(v)
}

/// clap value parser of a level strictly between 0 and 1.
pub fn open_unit_interval(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number"))?;
    if !(v > 0.0 && v < 1.0) {
        return Err(format!("{v} not in (0, 1)"));
    }
    Ok(v)
}

pub use crate::report::table::markdown_table;

/// Table 1 (seen / unseen) for what ran; `reused` rows were taken from the baseline cache.
pub fn print_table(
    trials: &[crate::results::TrialRecord],
    methods: &[String],
    tasks: &[String],
    reused: &std::collections::BTreeSet<String>,
    beta_fallback: Option<String>,
) {
    let mut a = crate::stats::aggregate::Analysis::new(trials, methods, tasks, "uniform");
    a.reused = reused.clone();
    a.beta_fallback = beta_fallback;
    let (seen, unseen, note) = crate::report::sections::table1(&a);
    println!("{}\n{}\n{}", seen.md, unseen.md, note.md);
}
