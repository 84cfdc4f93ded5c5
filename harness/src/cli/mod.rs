//! The command line: one file per subcommand, each with `Args` and `run`.
//! Adding a subcommand = one file here + one variant and one match arm below.
use clap::{Parser, Subcommand};

pub mod common;
pub mod data;
pub mod envs;
pub mod eval;
pub mod mix;
pub mod perf;
pub mod plan;
pub mod quality;
pub mod regress;
pub mod report;
pub mod run;
pub mod stats;
pub mod theory;
pub mod train;
pub mod weights;
pub mod worker;

#[derive(Debug, Parser)]
#[command(
    name = "bench",
    version,
    about = "PyramidBench: how should a robot policy's training data be mixed?"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The main job: corpus, quality, mixtures, training, evaluation on seen and unseen robots.
    Run(run::Args),
    /// The demonstration corpus: build, list, inspect, import datasets.
    Data(data::Args),
    /// Proxy quality scores and tiers of the corpus (paper section 4.1).
    Quality(quality::Args),
    /// Trains one policy under one mixture strategy.
    Train(train::Args),
    /// Evaluates an outside Python policy (module:factory) on the trials a `bench run` uses.
    Eval(eval::Args),
    /// Tasks x embodiments: list them, check their scripted experts.
    Envs(envs::Args),
    /// What a preset's run costs per stage, and its wall time on N nodes x C cores.
    Plan(plan::Args),
    /// Performance measurements (medians and ratios measured side by side).
    #[command(subcommand)]
    Perf(perf::PerfCommand),
    /// Worker process entry point (internal).
    #[command(hide = true)]
    Worker(worker::Args),
    /// A mixture strategy's weights for given qualities.
    Weights(weights::Args),
    /// Quality scores, tiers and a strategy's weights for your own LeRobot v3.0 datasets.
    Mix(mix::Args),
    /// Scaling-law fit and the paper's closed forms vs the exact loss.
    Theory(theory::Args),
    /// Markdown + HTML report (tables, figures, paper comparison) of one or more runs.
    Report(report::Args),
    /// CI check: fail on a significant drop in success rate against a baseline.
    Regress(regress::Args),
    /// Calibration of the statistics (A/A false-positive rates).
    Stats(stats::Args),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run(a) => run::run(a),
        Command::Data(a) => data::run(a),
        Command::Quality(a) => quality::run(a),
        Command::Train(a) => train::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Envs(a) => envs::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Perf(c) => perf::run(perf::Args { command: c }),
        Command::Worker(a) => worker::run(a),
        Command::Weights(a) => weights::run(a),
        Command::Mix(a) => mix::run(a),
        Command::Theory(a) => theory::run(a),
        Command::Report(a) => report::run(a),
        Command::Regress(a) => regress::run(a),
        Command::Stats(a) => stats::run(a),
    }
}

pub use crate::errors::one_line;

/// A clap error on one line: its message and details, without the usage and help hints.
/// Parses the command line: negative numbers are values (so `--trials -3` is refused by the
/// flag's range, not as an "unexpected argument"), and a negative value a flag does not take is
/// a range error naming the flag.
pub fn parse_args() -> Result<Cli, clap::Error> {
    use clap::{CommandFactory, FromArgMatches};
    fn negatives(c: clap::Command) -> clap::Command {
        c.allow_negative_numbers(true).mut_subcommands(negatives)
    }
    let matches = negatives(Cli::command())
        .try_get_matches()
        .map_err(negative_value)?;
    Cli::from_arg_matches(&matches)
}

/// A refused negative value said as a range error.
fn negative_value(e: clap::Error) -> clap::Error {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    if !matches!(
        e.kind(),
        ErrorKind::ValueValidation | ErrorKind::InvalidValue
    ) {
        return e;
    }
    let value = match e.get(ContextKind::InvalidValue) {
        Some(ContextValue::String(v)) => v.clone(),
        _ => return e,
    };
    let arg = match e.get(ContextKind::InvalidArg) {
        Some(ContextValue::String(a)) => a.clone(),
        _ => return e,
    };
    if value.starts_with('-') && value.parse::<f64>().is_ok() {
        return clap::Error::raw(
            ErrorKind::ValueValidation,
            format!(
                "invalid value '{value}' for '{arg}': out of range (it must not be negative)\n"
            ),
        );
    }
    e
}

pub fn clap_one_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
        .collect();
    let joined = lines.join(" ");
    joined
        .strip_prefix("error: ")
        .unwrap_or(&joined)
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clap_errors_fit_on_one_line_and_name_the_flag() {
        let e = Cli::try_parse_from(["bench", "run", "--method", "uniform", "--workers", "0"])
            .expect_err("0 workers");
        let l = clap_one_line(&e);
        assert!(
            !l.contains('\n') && l.contains("--workers") && l.contains("at least 1"),
            "{l}"
        );
        let e = Cli::try_parse_from(["bench", "run"]).expect_err("no method");
        let l = clap_one_line(&e);
        assert!(l.contains("--method"), "{l}");
        let e = Cli::try_parse_from(["bench", "run", "--method", "a", "--stop-alpha", "1.5"])
            .expect_err("alpha out of range");
        assert!(clap_one_line(&e).contains("--stop-alpha"));
    }
}
