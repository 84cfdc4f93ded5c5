//! `bench perf env|train|eval`: parses the flags, runs the measurement ([`crate::perf`]) and
//! prints what it rendered.
use super::common;
use crate::perf;
use crate::sim::{ControlPath, EnvSpec};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: PerfCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum PerfCommand {
    /// Rust loop vs pure-Python loop (steps/s), and the speed-up of N workers over 1.
    Env {
        #[arg(long, default_value = "metaworld")]
        suite: String,
        #[arg(long, default_value = "drawer-open-v3")]
        task: String,
        #[arg(long, default_value = "Sawyer")]
        robot: String,
        /// Episodes per repetition.
        #[arg(long, default_value_t = 4, value_parser = common::at_least_one::<u64>)]
        episodes: u64,
        /// Repetitions of each loop (medians are reported).
        #[arg(long, default_value_t = 5, value_parser = common::at_least_one::<usize>)]
        repeats: usize,
        /// Workers for the scaling measurement (default: cores).
        #[arg(long, value_parser = common::at_least_one::<usize>)]
        workers: Option<usize>,
        /// Episodes per worker in the scaling measurement.
        #[arg(long, default_value_t = 8, value_parser = common::at_least_one::<u64>)]
        scaling_episodes: u64,
        /// Compare control paths instead (comma list: native,robosuite) on every robosuite task
        /// of --tasks x --robots, with the raw physics rate on the same states.
        #[arg(long, value_delimiter = ',')]
        controller: Option<Vec<ControlPath>>,
        /// With --controller: comma list of robosuite tasks (default: all).
        #[arg(long)]
        tasks: Option<String>,
        /// With --controller: comma list of robots.
        #[arg(long, default_value = "Panda,IIWA")]
        robots: String,
        #[arg(long)]
        json: bool,
    },
    /// Training steps/s: the Rust scheduler's TrainJob loop vs a bare torch loop, one process.
    Train(TrainArgs),
    /// Evaluation trials/s: the engine (policy episodes in workers) vs a bare Python loop, and
    /// the speed-up of N workers over 1.
    Eval(EvalArgs),
}

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Preset whose corpus (built if missing), policy and batch size are used.
    #[arg(long, default_value = "smoke")]
    pub preset: String,
    /// Timed steps per repetition.
    #[arg(long, default_value_t = 200, value_parser = common::at_least_one::<u64>)]
    pub steps: u64,
    /// Repetitions of each loop (medians are reported).
    #[arg(long, default_value_t = 9, value_parser = common::at_least_one::<usize>)]
    pub repeats: usize,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Preset whose corpus, policy, suite and horizon are used.
    #[arg(long, default_value = "smoke")]
    pub preset: String,
    /// Task (default: the first of the preset's pairs).
    #[arg(long)]
    pub task: Option<String>,
    /// Robot (default: the first that runs the task).
    #[arg(long)]
    pub robot: Option<String>,
    /// Trials per repetition.
    #[arg(long, default_value_t = 4, value_parser = common::at_least_one::<u64>)]
    pub episodes: u64,
    /// Repetitions of each loop (medians are reported).
    #[arg(long, default_value_t = 3, value_parser = common::at_least_one::<usize>)]
    pub repeats: usize,
    /// Training steps of the policy (default: the preset's).
    #[arg(long, value_parser = common::at_least_one::<u64>)]
    pub train_steps: Option<u64>,
    /// Workers for the scaling measurement (default: cores).
    #[arg(long, value_parser = common::at_least_one::<usize>)]
    pub workers: Option<usize>,
    /// Trials per worker in the scaling measurement.
    #[arg(long, default_value_t = 4, value_parser = common::at_least_one::<u64>)]
    pub scaling_episodes: u64,
    /// Compare control paths instead (comma list: native,robosuite): the evaluation stage of
    /// `bench run` on every (task, robot) cell of the preset, --episodes trials per cell, through
    /// a pool of --workers workers, paths alternating by repetition; prints the projected
    /// evaluation-stage wall time of the preset's trial count on each path.
    #[arg(long, value_delimiter = ',')]
    pub controller: Option<Vec<crate::sim::ControlPath>>,
    /// With `--executor ray`: trials/s of the Ray executor beside the local pool at 1 and N
    /// slots (without `--ray-address`/`$RAY_ADDRESS`: on a loopback cluster of 2 nodes x 1 CPU
    /// started for the measurement), instead of the engine vs bare-loop comparison.
    #[command(flatten)]
    pub exec: common::ExecArgs,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let out = match args.command {
        PerfCommand::Env {
            suite,
            task,
            robot,
            episodes,
            repeats,
            workers,
            scaling_episodes,
            controller,
            tasks,
            robots,
            json,
        } => {
            if let Some(paths) = controller {
                common::root_with_python()?;
                perf::env_control(&paths, tasks.as_deref(), &robots, episodes, repeats, json)?
            } else {
                let workers = common::workers(workers);
                let root = common::root_with_python()?;
                let spec = EnvSpec::new(&suite, &task, &robot);
                perf::env(
                    &root,
                    &spec,
                    episodes,
                    repeats,
                    workers,
                    scaling_episodes,
                    json,
                )?
            }
        }
        PerfCommand::Train(a) => {
            let root = common::root_with_python()?;
            let settings = perf::train::TrainSettings {
                preset: a.preset,
                steps: a.steps,
                repeats: a.repeats,
                json: a.json,
            };
            perf::train::run(&root, &settings)?
        }
        PerfCommand::Eval(a) => {
            let workers = common::workers(a.workers);
            let preset = crate::presets::load(&a.preset)?;
            let root = common::root_with_python()?;
            // Checked (and refused with the local executor) before anything runs.
            let shared = a.exec.shared(&root, &[])?;
            let ray = (a.exec.executor == common::ExecutorKind::Ray).then(|| {
                a.exec
                    .ray_address
                    .clone()
                    .or_else(|| std::env::var(crate::ray::ADDRESS_ENV).ok())
            });
            let settings = perf::eval::EvalSettings {
                preset,
                task: a.task,
                robot: a.robot,
                episodes: a.episodes,
                repeats: a.repeats,
                train_steps: a.train_steps,
                workers_arg: a.workers,
                workers,
                scaling_episodes: a.scaling_episodes,
                controller: a.controller,
                ray,
                shared,
                json: a.json,
            };
            perf::eval::run(&root, settings)?
        }
    };
    print!("{out}");
    Ok(())
}
