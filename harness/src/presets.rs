//! Run presets (`smoke`, `default`, `paper`), embedded in the binary from `harness/presets/`;
//! `--preset PATH.toml` loads a user's own.
use crate::errors::{BenchError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

const EMBEDDED: &[(&str, &str)] = &[
    ("smoke", include_str!("../presets/smoke.toml")),
    ("default", include_str!("../presets/default.toml")),
    ("paper", include_str!("../presets/paper.toml")),
    ("ci", include_str!("../presets/ci.toml")),
];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    pub name: String,
    /// Corpus manifest: a preset name of `envs/collect/corpus/corpus-<name>.toml` or a path.
    pub corpus: String,
    /// Held-out split manifest (path relative to the project root).
    pub heldout: String,
    /// Clean corpus manifest (path relative to the project root): what the `clean-data`
    /// reference row trains on (the corpus's datasets recorded by the clean expert); absent = no
    /// such row. `oracle = ...` (its name until 2026-12-20) is read as the same key.
    #[serde(default, alias = "oracle")]
    pub clean_data: Option<String>,
    pub suite: String,
    pub seeds: u64,
    /// First training seed of the reported run: it trains seeds `seed_base..seed_base + seeds`
    /// (absent = 0). Below the tuning seeds, so no reported training run was ever tuned on.
    #[serde(default)]
    pub seed_base: u64,
    /// Evaluation seed: every trial's episode derives from (eval_seed, task, robot, trial), the
    /// same for every method and training seed; another value gives a disjoint set of episodes
    /// (absent = 0; `--eval-seed` overrides it).
    #[serde(default)]
    pub eval_seed: u64,
    /// Strategies every `bench run` also trains and evaluates, so its Table 1 has the rows it
    /// compares against (absent = none); `--baselines none|a,b` overrides it.
    #[serde(default)]
    pub baselines: Vec<String>,
    /// With no fixed `strategy.beta` and no fit cached for the corpus's fingerprint, `bench
    /// run` measures β̂ with its own scaling stage (`engine::scaling`, the preset's policy and
    /// steps at `scaling_sizes` corpus sizes x `scaling_seeds`) instead of falling back to the
    /// paper's value.
    #[serde(default)]
    pub measure_beta: bool,
    /// Training seeds per corpus size of that stage (absent = 1).
    #[serde(default = "one")]
    pub scaling_seeds: u64,
    /// Corpus sizes of that stage, geometric from one episode per dataset to the whole corpus
    /// (absent = [`DEFAULT_POINTS`]; at least 3, the fit's parameters).
    #[serde(default = "default_scaling_sizes")]
    pub scaling_sizes: usize,
    pub trials: u64,
    /// Tasks to evaluate; empty = every task of the suite.
    pub tasks: Vec<String>,
    /// Evaluate on the first N seen and N unseen robots of the split (0 = all).
    pub robots_per_split: usize,
    /// Robots to evaluate on, by name (empty = per `robots_per_split`); `--embodiments`
    /// overrides it.
    #[serde(default)]
    pub embodiments: Vec<String>,
    /// Evaluation horizon cap (0 = the task's own step limit).
    pub max_steps: u64,
    /// Rerun recordings of the first N trials per cell.
    pub record: u64,
    /// Seconds a trial may take per control step: a trial still running after its step limit
    /// (plus the reset) times this is ended, as the outside policy's failed trial or as a fault
    /// when the simulator or the harness hung (absent = [`DEFAULT_STEP_BUDGET_S`], in
    /// [`STEP_BUDGET_RANGE_S`]); `--step-budget` of `bench run` and `bench eval` overrides it.
    #[serde(default = "default_step_budget")]
    pub step_budget_s: f64,
    /// Control path of the robosuite tasks (collection, held-out data, evaluation): `native`
    /// (default) or `robosuite`; `--controller` overrides it.
    #[serde(default)]
    pub controller: crate::sim::ControlPath,
    pub quality: QualityPreset,
    pub train: TrainPreset,
    pub strategy: StrategyPreset,
    /// Where design choices are tuned (`bench run --tuning`): training seeds and evaluation
    /// episodes the reported run never uses.
    #[serde(default)]
    pub tuning: TuningPreset,
}

/// The tuning runs' seeds, disjoint from the reported ones: training seeds `seed_base..` (the
/// reported run trains the preset's `seed_base..seed_base + seeds`, below them) and evaluation episodes of `eval_seed` (the reported run's
/// is the preset's `eval_seed`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TuningPreset {
    /// First training seed of a tuning run (absent = 100).
    #[serde(default = "tuning_seed_base")]
    pub seed_base: u64,
    /// Evaluation seed of a tuning run (absent = 1).
    #[serde(default = "one")]
    pub eval_seed: u64,
}

impl Default for TuningPreset {
    fn default() -> Self {
        TuningPreset {
            seed_base: tuning_seed_base(),
            eval_seed: 1,
        }
    }
}

fn tuning_seed_base() -> u64 {
    100
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QualityPreset {
    /// Proxy training steps per dataset.
    pub steps: u64,
    /// Proxy seeds (Kendall's τ of the rankings is reported across them).
    pub seeds: u64,
    /// Proxy model (`transformer` as in the paper, or `mlp`).
    pub model: String,
    /// How a proxy's held-out losses become q ([`QUALITY_VARIANTS`]; `paper`, the default, is
    /// §4.1 as written: 1 / mean loss over every held-out frame).
    #[serde(default = "paper_variant")]
    pub variant: String,
}

fn paper_variant() -> String {
    "paper".into()
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainPreset {
    pub steps: u64,
    pub batch: usize,
    pub alignment_batch: usize,
    pub checkpoint_every: u64,
    pub log_every: u64,
    /// `policies.config.TrainConfig` keys.
    pub policy: toml::Table,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrategyPreset {
    pub k: usize,
    pub eta: f64,
    /// D_min of Eq. (2)'s coverage floor Σ w_k D_k ≥ D_min, a number of embodiments.
    #[serde(default)]
    pub min_coverage: Option<f64>,
    /// The rule deriving D_min from the corpus instead ("equal-tiers": the coverage of
    /// equal tier weights, mean_k D_k; docs/theory.md); exclusive with `min_coverage`.
    #[serde(default)]
    pub coverage: Option<crate::mixture::CoverageRule>,
    /// Fixed β̂; absent = measured by `bench theory scaling` if cached, else the paper's
    /// ([`crate::theory::check::PAPER_BETA`]).
    #[serde(default)]
    pub beta: Option<f64>,
    /// `pyramidmix-anchored`'s factor c (w*/c <= w <= c w*); absent = 2
    /// ([`crate::mixture::ANCHOR_FACTOR_DEFAULT`]).
    #[serde(default)]
    pub anchor_factor: Option<f64>,
}

fn one() -> u64 {
    1
}

/// Sizes the default scaling ladder has (geometric from K to the whole corpus).
pub const DEFAULT_POINTS: usize = 5;

/// The per-step budget of a trial's deadline unless the preset or `--step-budget` says otherwise.
pub const DEFAULT_STEP_BUDGET_S: f64 = crate::workers::watchdog::DEFAULT_STEP_BUDGET_S;
/// The per-step budgets a preset may give: at least a millisecond (a trial must be able to
/// take a step), at most an hour per step (beyond that no deadline is left).
pub const STEP_BUDGET_RANGE_S: std::ops::RangeInclusive<f64> = 0.001..=3600.0;

fn default_step_budget() -> f64 {
    DEFAULT_STEP_BUDGET_S
}

fn default_scaling_sizes() -> usize {
    DEFAULT_POINTS
}

pub fn names() -> Vec<&'static str> {
    EMBEDDED.iter().map(|(n, _)| *n).collect()
}

/// A preset by embedded name or TOML path.
pub fn load(name_or_path: &str) -> Result<Preset> {
    let (origin, text) = match EMBEDDED.iter().find(|(n, _)| *n == name_or_path) {
        Some((n, t)) => (format!("embedded preset '{n}'"), t.to_string()),
        None => {
            let p = Path::new(name_or_path);
            if !p.is_file() {
                return Err(BenchError::unknown("preset", name_or_path, &names()));
            }
            (
                p.display().to_string(),
                std::fs::read_to_string(p).map_err(|e| BenchError::io(p, e))?,
            )
        }
    };
    let preset: Preset = toml::from_str(&text).map_err(|e| BenchError::Config {
        path: origin.clone().into(),
        reason: toml_reason(&text, &e),
    })?;
    preset.validate(&origin)?;
    Ok(preset)
}

/// The trainer config of `preset` checked by `policies.config.TrainConfig` (known keys, every
/// value in range), with the interpreter started, before any stage runs.
pub fn check_policy(preset: &Preset) -> Result<()> {
    use pyo3::prelude::*;
    Python::attach(|py| {
        crate::jobs::pycall(
            py,
            "policies.config",
            "check_config",
            &serde_json::json!({"config": preset.policy_json()}),
        )
    })
    .map(|_| ())
    .map_err(|e| BenchError::Config {
        path: format!("preset '{}'", preset.name).into(),
        reason: format!("[train] policy: {e}"),
    })
}

/// Proxy models of the quality step (`policies/quality.py`).
pub const QUALITY_MODELS: [&str; 2] = ["transformer", "mlp"];

/// Proxy variants (`crate::quality::variant_q`): `paper` (1 / held-out loss, §4.1),
/// `cell-norm` (each task x embodiment cell of the held-out split's loss divided by that cell's
/// mean over datasets, then averaged over cells), `covered` (the same, only over the held-out
/// cells the dataset itself contains), `downstream` (not a proxy: q = (s + 1) / (n + 2) of the
/// dataset's measured downstream value, read from `bench quality --validate`'s cache,
/// `crate::quality::downstream_q`; its proxies train as under `paper`).
pub const QUALITY_VARIANTS: [&str; 4] = ["paper", "cell-norm", "covered", "downstream"];

/// A TOML error on one line: its line number and the line itself (which names the key), then
/// the parser's message.
fn toml_reason(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().replace('\n', " ");
    match e.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let line = text[..start].matches('\n').count() + 1;
            let src = text.lines().nth(line - 1).unwrap_or("").trim();
            format!("line {line} (`{src}`): {msg}")
        }
        None => msg,
    }
}

impl Preset {
    fn validate(&self, origin: &str) -> Result<()> {
        if !QUALITY_MODELS.contains(&self.quality.model.as_str()) {
            return Err(BenchError::Config {
                path: origin.into(),
                reason: format!(
                    "quality.model '{}' is unknown (known: {})",
                    self.quality.model,
                    QUALITY_MODELS.join(", ")
                ),
            });
        }
        if !QUALITY_VARIANTS.contains(&self.quality.variant.as_str()) {
            return Err(BenchError::Config {
                path: origin.into(),
                reason: format!(
                    "quality.variant '{}' is unknown (known: {})",
                    self.quality.variant,
                    QUALITY_VARIANTS.join(", ")
                ),
            });
        }
        let bad = |what: &str| BenchError::Config {
            path: origin.into(),
            reason: format!("{what} must be at least 1"),
        };
        if self.seeds == 0 {
            return Err(bad("seeds"));
        }
        let reported_end =
            self.seed_base
                .checked_add(self.seeds)
                .ok_or_else(|| BenchError::Config {
                    path: origin.into(),
                    reason: format!(
                        "seed_base {} + seeds {} overflows",
                        self.seed_base, self.seeds
                    ),
                })?;
        if self.tuning.eval_seed == self.eval_seed || self.tuning.seed_base < reported_end {
            return Err(BenchError::Config {
                path: origin.into(),
                reason: format!(
                    "tuning (seed_base {}, eval_seed {}) must be disjoint from the reported run (training seeds {}..{}, eval_seed {})",
                    self.tuning.seed_base,
                    self.tuning.eval_seed,
                    self.seed_base,
                    reported_end,
                    self.eval_seed
                ),
            });
        }
        if self.trials == 0 {
            return Err(bad("trials"));
        }
        if self.train.steps == 0 || self.train.batch == 0 {
            return Err(bad("train.steps and train.batch"));
        }
        if self.quality.steps == 0 || self.quality.seeds == 0 {
            return Err(bad("quality.steps and quality.seeds"));
        }
        if self.scaling_sizes < 3 {
            return Err(BenchError::Config {
                path: origin.into(),
                reason: format!(
                    "scaling_sizes = {}; fitting A, beta and L_inf needs at least 3",
                    self.scaling_sizes
                ),
            });
        }
        let known = crate::mixture::registry::names();
        if let Some((b, new)) = self
            .baselines
            .iter()
            .find_map(|b| crate::mixture::registry::renamed(b).map(|n| (b, n)))
        {
            return Err(BenchError::Config {
                path: origin.into(),
                reason: format!("baselines: '{b}' is now called '{new}'"),
            });
        }
        if let Some(b) = self.baselines.iter().find(|b| !known.contains(&b.as_str())) {
            return Err(BenchError::Config {
                path: origin.into(),
                reason: format!(
                    "baselines: '{b}' is not a strategy (known: {})",
                    known.join(", ")
                ),
            });
        }
        if self.clean_data.is_none() {
            let wants = self
                .baselines
                .iter()
                .find(|b| crate::mixture::registry::corpus_of(b) == crate::mixture::Corpus::Clean);
            if let Some(b) = wants {
                return Err(BenchError::Config {
                    path: origin.into(),
                    reason: format!("baselines: '{b}' needs a clean corpus (`clean_data = ...`)"),
                });
            }
        }
        self.check_ranges(origin)?;
        if let Some(c) = self.strategy.anchor_factor {
            if !c.is_finite() || c < 1.0 {
                return Err(BenchError::Config {
                    path: origin.into(),
                    reason: format!("strategy.anchor_factor = {c}; must be finite and >= 1"),
                });
            }
        }
        Ok(())
    }

    /// The preset's name (it names `runs/<name>` and cache files) and every number range-checked
    /// here, when the preset loads, so a bad value is one line before any stage runs.
    fn check_ranges(&self, origin: &str) -> Result<()> {
        let bad = |reason: String| BenchError::Config {
            path: origin.into(),
            reason,
        };
        if self.name.is_empty()
            || self.name.starts_with('.')
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
        {
            return Err(bad(format!(
                "name = {:?}: letters, digits, '.', '_' or '-', not starting with '.' (it names runs/<name>)",
                self.name
            )));
        }
        if !STEP_BUDGET_RANGE_S.contains(&self.step_budget_s) {
            return Err(bad(format!(
                "step_budget_s = {}; must be in [{}, {}] seconds per step",
                self.step_budget_s,
                STEP_BUDGET_RANGE_S.start(),
                STEP_BUDGET_RANGE_S.end()
            )));
        }
        let s = &self.strategy;
        if s.k == 0 {
            return Err(bad("strategy.k = 0; must be at least 1".into()));
        }
        if !(s.eta.is_finite() && s.eta >= 0.0) {
            return Err(bad(format!(
                "strategy.eta = {}; must be finite and >= 0",
                s.eta
            )));
        }
        if let Some(m) = s.min_coverage {
            if !(m.is_finite() && m >= 0.0) {
                return Err(bad(format!(
                    "strategy.min_coverage = {m}; must be finite and >= 0 (a number of embodiments)"
                )));
            }
            if let Some(r) = s.coverage {
                return Err(bad(format!(
                    "strategy.min_coverage = {m} and strategy.coverage = \"{}\" both set; name one",
                    r.name()
                )));
            }
        }
        if let Some(b) = s.beta {
            if !(b > 0.0 && b < 1.0) {
                return Err(bad(format!("strategy.beta = {b}; must be in (0, 1)")));
            }
        }
        let t = &self.train;
        for (key, v) in [
            ("train.alignment_batch", t.alignment_batch as u64),
            ("train.checkpoint_every", t.checkpoint_every),
            ("train.log_every", t.log_every),
            ("scaling_seeds", self.scaling_seeds),
        ] {
            if v == 0 {
                return Err(bad(format!("{key} = 0; must be at least 1")));
            }
        }
        // Every number of the trainer config is finite (its ranges: `check_policy`).
        for (k, v) in &t.policy {
            if let Some(f) = v.as_float() {
                if !f.is_finite() {
                    return Err(bad(format!("train.policy.{k} = {f}; must be finite")));
                }
            }
        }
        Ok(())
    }

    /// Which robots a run evaluates: an explicit list (from `--embodiments`, else the preset's
    /// `embodiments`) and how many robots of each split to keep (0 = all of those listed).
    pub fn robot_selection(&self, cli: Option<&str>) -> (Option<String>, usize) {
        let listed = cli
            .map(str::to_string)
            .or_else(|| (!self.embodiments.is_empty()).then(|| self.embodiments.join(",")));
        let per_split = if listed.is_some() {
            0
        } else {
            self.robots_per_split
        };
        (listed, per_split)
    }

    /// The trainer config as JSON.
    pub fn policy_json(&self) -> serde_json::Value {
        serde_json::to_value(&self.train.policy).unwrap_or(serde_json::Value::Null)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unknown_baseline_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let text = EMBEDDED.iter().find(|(n, _)| *n == "smoke").unwrap().1;
        let p = dir.path().join("p.toml");
        std::fs::write(
            &p,
            text.replace(
                "trials = ",
                "baselines = [\"uniform\", \"unifrom\"]\ntrials = ",
            ),
        )
        .unwrap();
        let e = load(p.to_str().unwrap()).unwrap_err().to_string();
        assert!(e.contains("baselines: 'unifrom' is not a strategy"), "{e}");
    }

    #[test]
    fn a_clean_data_baseline_needs_a_clean_corpus_and_the_old_names_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let text = EMBEDDED.iter().find(|(n, _)| *n == "smoke").unwrap().1;
        let p = dir.path().join("p.toml");
        let no_clean: String = text
            .lines()
            .filter(|l| !l.starts_with("clean_data = "))
            .map(|l| format!("{l}\n"))
            .collect();
        let with =
            |t: &str, m: &str| t.replace("trials = ", &format!("baselines = [\"{m}\"]\ntrials = "));
        std::fs::write(&p, with(&no_clean, "clean-data")).unwrap();
        let e = load(p.to_str().unwrap()).unwrap_err().to_string();
        assert!(e.contains("'clean-data' needs a clean corpus"), "{e}");
        std::fs::write(&p, with(text, "oracle")).unwrap();
        let e = load(p.to_str().unwrap()).unwrap_err().to_string();
        assert!(e.contains("'oracle' is now called 'clean-data'"), "{e}");
        std::fs::write(&p, with(text, "clean-data")).unwrap();
        let ok = load(p.to_str().unwrap()).unwrap();
        let want = Some("envs/collect/corpus/clean-smoke.toml");
        assert_eq!(ok.clean_data.as_deref(), want);
        // A preset file of before the rename (`oracle = ...`) reads the same.
        let old = with(text, "clean-data").replace("clean_data = ", "oracle = ");
        std::fs::write(&p, old).unwrap();
        assert_eq!(
            load(p.to_str().unwrap()).unwrap().clean_data.as_deref(),
            want
        );
    }

    #[test]
    fn an_anchor_factor_below_one_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let text = EMBEDDED.iter().find(|(n, _)| *n == "smoke").unwrap().1;
        let p = dir.path().join("p.toml");
        std::fs::write(
            &p,
            text.replace("eta = 0.1", "eta = 0.1\nanchor_factor = 0.5"),
        )
        .unwrap();
        let e = load(p.to_str().unwrap()).unwrap_err().to_string();
        assert!(e.contains("strategy.anchor_factor = 0.5"), "{e}");
        std::fs::write(
            &p,
            text.replace("eta = 0.1", "eta = 0.1\nanchor_factor = 3"),
        )
        .unwrap();
        assert_eq!(
            load(p.to_str().unwrap()).unwrap().strategy.anchor_factor,
            Some(3.0)
        );
    }

    #[test]
    fn every_embedded_preset_loads() {
        for n in names() {
            let p = load(n).unwrap();
            assert_eq!(p.name, n);
        }
        let d = load("default").unwrap();
        // The verdict's unit is the training run: at least 5 seeds per method (the paper's
        // design), Uniform beside the method; the clean-data row stays reachable.
        assert!(d.seeds >= 5, "{} seeds", d.seeds);
        assert_eq!(d.baselines, ["uniform"]);
        assert!(d.clean_data.is_some());
        assert_eq!(
            d.trials * d.seeds,
            100,
            "100 trials per cell over the seeds"
        );
    }

    #[test]
    fn robot_selection_prefers_the_flag_then_the_preset_list() {
        let default = load("default").unwrap();
        assert_eq!(
            default.robot_selection(None),
            (Some("Panda,UR5e,Kinova3".to_string()), 0)
        );
        assert_eq!(
            default.robot_selection(Some("Jaco")),
            (Some("Jaco".to_string()), 0)
        );
        let smoke = load("smoke").unwrap();
        assert!(smoke.embodiments.is_empty());
        assert_eq!(smoke.robot_selection(None), (None, smoke.robots_per_split));
    }

    #[test]
    fn tuning_seeds_are_disjoint_from_the_reported_ones() {
        for n in names() {
            let p = load(n).unwrap();
            assert!(p.tuning.seed_base >= p.seed_base + p.seeds, "{n}");
            assert_ne!(p.tuning.eval_seed, p.eval_seed, "{n}");
        }
        // Reported seeds 99..101 reach the tuning seeds from 100: refused, naming both ranges.
        let d0 = tempfile::tempdir().unwrap();
        let reaching = d0.path().join("r.toml");
        let text = include_str!("../presets/smoke.toml").replacen(
            "\nseeds =",
            "\nseed_base = 99\nseeds = 2 #",
            1,
        );
        assert!(
            text.contains("seed_base = 99"),
            "smoke.toml has no `seeds =` line"
        );
        std::fs::write(&reaching, text).unwrap();
        let e = load(reaching.to_str().unwrap()).unwrap_err().to_string();
        assert!(
            e.contains("training seeds 99..101") && e.contains("disjoint"),
            "{e}"
        );
        let d = tempfile::tempdir().unwrap();
        let path = d.path().join("p.toml");
        let text = format!(
            "{}\n[tuning]\nseed_base = 0\n",
            include_str!("../presets/smoke.toml")
        );
        std::fs::write(&path, text).unwrap();
        let e = load(path.to_str().unwrap()).unwrap_err().to_string();
        assert!(
            e.contains("tuning (seed_base 0") && e.contains("disjoint"),
            "{e}"
        );
    }

    #[test]
    fn unknown_preset_is_named() {
        let e = load("huge").unwrap_err().to_string();
        assert!(
            e.contains("unknown preset 'huge'") && e.contains("smoke"),
            "{e}"
        );
    }

    #[test]
    fn bad_preset_file_names_the_field() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("p.toml");
        let text = include_str!("../presets/smoke.toml").replace("trials = 2", "trials = 0");
        std::fs::write(&p, text).unwrap();
        let e = load(p.to_str().unwrap()).unwrap_err().to_string();
        assert!(e.contains("trials"), "{e}");
        std::fs::write(&p, "name = 3").unwrap();
        assert!(load(p.to_str().unwrap()).is_err());
    }

    #[test]
    fn an_unknown_quality_model_is_refused_with_the_known_names() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("p.toml");
        let text = include_str!("../presets/smoke.toml");
        let start = text.find("[quality]").unwrap();
        let model = start + text[start..].find("model = ").unwrap();
        let end = model + text[model..].find('\n').unwrap();
        let bad = format!("{}model = \"nosuchproxy\"{}", &text[..model], &text[end..]);
        std::fs::write(&p, bad).unwrap();
        let e = load(p.to_str().unwrap()).unwrap_err().to_string();
        assert!(
            e.contains("quality.model 'nosuchproxy'") && e.contains("transformer, mlp"),
            "{e}"
        );
    }

    #[test]
    fn scaling_sizes_default_to_five_and_fewer_than_three_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("p.toml");
        let text = include_str!("../presets/smoke.toml");
        assert!(!text.contains("scaling_sizes"));
        std::fs::write(&p, text).unwrap();
        assert_eq!(load(p.to_str().unwrap()).unwrap().scaling_sizes, 5);
        let with =
            |n: usize| text.replacen("[quality]", &format!("scaling_sizes = {n}\n\n[quality]"), 1);
        std::fs::write(&p, with(4)).unwrap();
        assert_eq!(load(p.to_str().unwrap()).unwrap().scaling_sizes, 4);
        std::fs::write(&p, with(2)).unwrap();
        let e = load(p.to_str().unwrap()).unwrap_err().to_string();
        assert!(
            e.contains("scaling_sizes = 2") && e.contains("at least 3"),
            "{e}"
        );
    }

    #[test]
    fn a_toml_error_names_its_line_and_key() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("p.toml");
        let text = include_str!("../presets/smoke.toml").replace("trials = 2", "trials = \"two\"");
        let line = text
            .lines()
            .position(|l| l.starts_with("trials = "))
            .unwrap()
            + 1;
        std::fs::write(&p, &text).unwrap();
        let e = load(p.to_str().unwrap()).unwrap_err().to_string();
        assert!(
            e.contains(&format!("line {line} (`trials = \"two\"`)")),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
    }
}
