//! What a command asks for, resolved against the registries and the preset: the methods
//! (`--method`, `--baselines`), the (task, robot) cells evaluated, and the size check every
//! command that trains or evaluates runs before it starts.
use super::EvalGrid;
use crate::errors::{BenchError, Result};
use crate::mixture::registry;

/// `--method`: one strategy, a comma list (each once, in order), or `all`; unknown names list
/// the registered ones.
pub fn parse_methods(arg: &str) -> anyhow::Result<Vec<String>> {
    let known = registry::names();
    if arg.trim() == "all" {
        return Ok(known.iter().map(|s| s.to_string()).collect());
    }
    let mut out = Vec::new();
    for m in arg.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if let Some(new) = registry::renamed(m) {
            anyhow::bail!(BenchError::invalid(
                "--method",
                format!("'{m}' is now called '{new}'")
            ));
        }
        if !known.contains(&m) {
            anyhow::bail!(BenchError::unknown("method", m, &known));
        }
        if !out.iter().any(|o: &String| o == m) {
            out.push(m.to_string());
        }
    }
    if out.is_empty() {
        anyhow::bail!(BenchError::invalid("--method", "no method given"));
    }
    Ok(out)
}

/// The baselines of a run: `--baselines none|a,b`, else the preset's.
pub fn parse_baselines(arg: Option<&str>, preset: &[String]) -> anyhow::Result<Vec<String>> {
    match arg.map(str::trim) {
        None => Ok(preset.to_vec()),
        Some("none") => Ok(Vec::new()),
        Some("all") => anyhow::bail!(BenchError::invalid(
            "--baselines",
            "'all' is not a baseline list; name them, or pass --method all"
        )),
        Some(list) => parse_methods(list).map_err(|e| {
            anyhow::anyhow!(crate::errors::one_line(&e).replace("--method", "--baselines"))
        }),
    }
}

/// Every method a run trains and evaluates: the baselines first (Table 1's order), then the
/// requested methods not among them.
pub fn with_baselines(requested: &[String], baselines: &[String]) -> Vec<String> {
    let mut out: Vec<String> = baselines.to_vec();
    for m in requested {
        if !out.contains(m) {
            out.push(m.clone());
        }
    }
    out
}

/// The (task, robot) cells a run of `preset` evaluates (`--tasks`, `--embodiments` override the
/// preset's), with the task strings and control path; the interpreter must be started.
pub fn eval_plan(
    preset: &crate::presets::Preset,
    tasks: Option<&str>,
    embodiments: Option<&str>,
) -> anyhow::Result<EvalGrid> {
    let tasks_arg = task_filter(&preset.tasks, tasks);
    let (robots_arg, per_split) = preset.robot_selection(embodiments);
    let pairs = crate::sim::filter_pairs(
        crate::sim::registry_pairs(None)?,
        Some(&preset.suite),
        tasks_arg.as_deref(),
        robots_arg.as_deref(),
    )?;
    let mut plan = EvalGrid::new(pairs, per_split);
    plan.task_text = super::task_texts()?;
    plan.control = preset.controller;
    if plan.pairs.is_empty() {
        anyhow::bail!(BenchError::invalid(
            "--tasks/--embodiments",
            "no (task, robot) pair left to evaluate"
        ));
    }
    Ok(plan)
}

/// The task filter of a run: `--tasks` (`all`: every task of the suite, whatever the preset
/// lists), else the preset's list, else none (all tasks).
fn task_filter(preset_tasks: &[String], arg: Option<&str>) -> Option<String> {
    match arg.map(str::trim) {
        Some("all") => None,
        Some(t) => Some(t.to_string()),
        None => (!preset_tasks.is_empty()).then(|| preset_tasks.join(",")),
    }
}

/// Runs of more trials than this need `--yes`.
pub const CONFIRM_TRIALS: u64 = 1_000_000;
/// Runs of more trials than this, or more trainings than [`MAX_TRAININGS`], are refused.
pub const MAX_TRIALS: u64 = 20_000_000;
/// Trainings (methods x seeds) above this need `--yes`; above ten times it they are refused.
pub const CONFIRM_TRAININGS: u64 = 1_000;
pub const MAX_TRAININGS: u64 = 10 * CONFIRM_TRAININGS;

/// The size of a run, `methods x seeds x trials x pairs` (`pairs` None: not known yet, counted as
/// 1), refused with its size when it is too large (or large and not confirmed with `--yes`).
pub fn check_run_size(
    methods: u64,
    seeds: u64,
    trials: u64,
    pairs: Option<u64>,
    yes: bool,
) -> Result<u64> {
    let trainings = methods.saturating_mul(seeds);
    let total = trainings
        .saturating_mul(trials)
        .saturating_mul(pairs.unwrap_or(1));
    let shape = match pairs {
        Some(p) => format!(
            "{total} trials ({methods} methods x {seeds} seeds x {trials} trials x {p} task-robot pairs)"
        ),
        None => format!(
            "at least {total} trials ({methods} methods x {seeds} seeds x {trials} trials)"
        ),
    };
    let refuse = |why: String| Err(BenchError::invalid("--seeds/--trials", why));
    if total > MAX_TRIALS || trainings > MAX_TRAININGS {
        return refuse(format!(
            "the plan is {shape}, {trainings} trainings; the limit is {MAX_TRIALS} trials and {MAX_TRAININGS} trainings"
        ));
    }
    if !yes && (total > CONFIRM_TRIALS || trainings > CONFIRM_TRAININGS) {
        return refuse(format!(
            "the plan is {shape}, {trainings} trainings; pass --yes to run more than {CONFIRM_TRIALS} trials or {CONFIRM_TRAININGS} trainings"
        ));
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(xs: &[&str]) -> Vec<String> {
        xs.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn baselines_come_first_and_the_flag_overrides_the_preset() {
        let preset = v(&[
            "uniform",
            "quality-filter",
            "temperature",
            "pyramidmix-static",
        ]);
        let b = parse_baselines(None, &preset).unwrap();
        assert_eq!(b, preset);
        assert_eq!(
            with_baselines(&v(&["pyramidmix"]), &b),
            v(&[
                "uniform",
                "quality-filter",
                "temperature",
                "pyramidmix-static",
                "pyramidmix"
            ])
        );
        // A requested baseline is not run twice.
        assert_eq!(
            with_baselines(&v(&["temperature", "uniform"]), &v(&["uniform"])),
            v(&["uniform", "temperature"])
        );
        assert!(parse_baselines(Some("none"), &preset).unwrap().is_empty());
        assert_eq!(
            parse_baselines(Some("uniform,temperature"), &preset).unwrap(),
            v(&["uniform", "temperature"])
        );
        let e = parse_baselines(Some("uniform,unifrom"), &preset)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unifrom"), "{e}");
        assert!(parse_baselines(Some("all"), &preset).is_err());
    }

    #[test]
    fn task_filter_takes_the_flag_then_the_preset_and_all_lifts_it() {
        let preset = vec!["drawer".to_string(), "stack".to_string()];
        assert_eq!(task_filter(&preset, None).as_deref(), Some("drawer,stack"));
        assert_eq!(task_filter(&preset, Some("pour")).as_deref(), Some("pour"));
        assert_eq!(task_filter(&preset, Some(" all ")), None);
        assert_eq!(task_filter(&[], None), None);
    }

    #[test]
    fn run_size_is_the_product_and_large_runs_need_yes() {
        // 7 methods x 5 seeds x 100 trials x 35 pairs: the paper preset's plan, accepted.
        assert_eq!(check_run_size(7, 5, 100, Some(35), false).unwrap(), 122_500);
        let e = check_run_size(1, 100, 100, Some(200), false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("2000000 trials") && e.contains("--yes"), "{e}");
        assert_eq!(
            check_run_size(1, 100, 100, Some(200), true).unwrap(),
            2_000_000
        );
        let e = check_run_size(1, 100_000_000, 2, None, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least 200000000 trials"), "{e}");
        assert!(check_run_size(2, u64::MAX, u64::MAX, Some(3), true).is_err());
        let e = check_run_size(2, 600, 1, Some(1), false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("1200 trainings"), "{e}");
    }
}
