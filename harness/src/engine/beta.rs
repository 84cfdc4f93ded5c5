//! β̂, the scaling exponent the strategies use (Eq. 3), and where it came from: the preset's,
//! a fit measured on this very corpus, or the paper's value as a fallback (and why). The one
//! module that decides it; run.json's `beta_source` is [`BetaSource`]'s text.
use super::{measured_scaling, scaling_path, Context};
use crate::presets::Preset;
use crate::progress::Event;
use anyhow::Context as _;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The start of a β̂ source that is no measurement of the corpus.
pub const FALLBACK: &str = "fallback: the paper's value, not measured on this corpus";

/// β̂ and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Beta {
    pub value: f64,
    pub source: BetaSource,
}

/// Where a β̂ came from.
#[derive(Debug, Clone, PartialEq)]
pub enum BetaSource {
    /// The preset's `[strategy] beta`.
    Preset,
    /// A usable fit measured on the preset's corpus, cached at `path`.
    Measured { path: PathBuf },
    /// The paper's value ([`crate::theory::check::PAPER_BETA`]), for this reason.
    Fallback(Fallback),
}

/// Why β̂ is the paper's value.
#[derive(Debug, Clone, PartialEq)]
pub enum Fallback {
    /// No usable fit cached (the caller's prompt: run `bench theory scaling`).
    NotMeasured,
    /// The preset says `measure_beta = false`.
    PresetDoesNotMeasure,
    /// `bench train`: no fit for this corpus yet (only `bench run` measures it).
    NoFitYet,
    /// This corpus was measured and the fit was unusable: its β̂ and the reasons.
    Unusable { measured: f64, why: Vec<String> },
}

impl Beta {
    fn fallback(why: Fallback) -> Beta {
        Beta {
            value: crate::theory::check::PAPER_BETA,
            source: BetaSource::Fallback(why),
        }
    }

    pub fn is_fallback(&self) -> bool {
        matches!(self.source, BetaSource::Fallback(_))
    }
}

impl fmt::Display for BetaSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BetaSource::Preset => f.write_str("preset"),
            BetaSource::Measured { path } => write!(f, "measured ({})", path.display()),
            BetaSource::Fallback(Fallback::NotMeasured) => {
                write!(f, "{FALLBACK} (run `bench theory scaling` to measure it)")
            }
            BetaSource::Fallback(Fallback::PresetDoesNotMeasure) => write!(
                f,
                "{FALLBACK} (the preset does not measure it: measure_beta = false)"
            ),
            BetaSource::Fallback(Fallback::NoFitYet) => write!(
                f,
                "{FALLBACK} (no fit for this corpus yet: `bench run` or `bench theory scaling` measures it)"
            ),
            BetaSource::Fallback(Fallback::Unusable { measured, why }) => write!(
                f,
                "{FALLBACK} (the measured fit was unusable: beta-hat = {measured:.3}; {})",
                why.join("; ")
            ),
        }
    }
}

/// The β̂ the strategies use: the preset's, else a measured one, else the paper's. With
/// `fingerprint` (the corpus's [`crate::corpus::corpus_fingerprint`]) a cached fit of another
/// corpus is stale and not used; a bad cached fit is named by `warn` and not used.
pub fn beta_for(
    root: &Path,
    preset: &Preset,
    fingerprint: Option<&str>,
    warn: &mut dyn FnMut(String),
) -> Beta {
    if let Some(b) = preset.strategy.beta {
        return Beta {
            value: b,
            source: BetaSource::Preset,
        };
    }
    if let Some(s) = measured_scaling(root, preset, fingerprint, warn) {
        return Beta {
            value: s.beta,
            source: BetaSource::Measured {
                path: scaling_path(root, preset),
            },
        };
    }
    Beta::fallback(Fallback::NotMeasured)
}

/// β̂ as far as it is known without measuring the corpus of fingerprint `fp`: the preset's; a
/// usable fit cached for this corpus; the paper's value when the preset does not measure it or
/// this corpus and design were measured before and gave an unusable fit (the source says
/// which). `None`: nothing known, the corpus is to be measured (`bench run` does it,
/// `bench train` says the fallback, [`for_training`]). Bad cache files are named by `warn`.
pub fn known_beta(
    root: &Path,
    preset: &Preset,
    fp: &str,
    warn: &mut dyn FnMut(String),
) -> Option<Beta> {
    let found = beta_for(root, preset, Some(fp), warn);
    if !found.is_fallback() {
        return Some(found);
    }
    if !preset.measure_beta {
        return Some(Beta::fallback(Fallback::PresetDoesNotMeasure));
    }
    // Measured before on this very corpus and design, and unusable (a usable fit would have
    // been found above): its verdict stands; measuring again would give the same numbers. A
    // usable report whose fit file was bad or missing is measured again (the fit file rebuilt).
    super::scaling::cached_report(root, preset, fp, warn)
        .filter(|r| !r.usable)
        .map(|r| unusable(&r))
}

/// `bench train`'s β̂: what is known of the corpus of fingerprint `fp`, else the paper's value
/// (it does not run the scaling stage itself).
pub fn for_training(root: &Path, preset: &Preset, fp: &str, warn: &mut dyn FnMut(String)) -> Beta {
    known_beta(root, preset, fp, warn).unwrap_or_else(|| Beta::fallback(Fallback::NoFitYet))
}

/// `bench run`'s β̂: [`known_beta`]; else, the preset saying `measure_beta`, the scaling stage
/// measures it (and caches it by fingerprint); an unusable fit falls back to the paper's value.
pub fn resolve(cx: &Context, preset: &Preset, fp: &str, vocab: &[String]) -> anyhow::Result<Beta> {
    let mut warn = |w: String| cx.reporter.report(Event::Warning(w));
    if let Some(known) = known_beta(cx.root, preset, fp, &mut warn) {
        return Ok(known);
    }
    // One process measures it; another one waiting here then finds its fit (or its verdict).
    let _lock = super::scaling::lock(cx.root, preset, |holder| {
        cx.reporter.report(Event::Info(format!(
            "scaling: waiting for another bench process measuring beta-hat on this corpus ({holder})"
        )))
    })?;
    if let Some(known) = known_beta(cx.root, preset, fp, &mut warn) {
        return Ok(known);
    }
    cx.reporter.report(Event::Info(format!(
        "scaling: no fit cached for this corpus (fingerprint {}), measuring beta-hat",
        &fp[..12]
    )));
    let t = Instant::now();
    let spec = super::scaling::ScalingSpec {
        sizes: None,
        points: preset.scaling_sizes,
        steps: preset.train.steps,
        seed: 0,
        seeds: preset.scaling_seeds.max(1),
        bootstrap: 1000,
    };
    let r = super::scaling::run_scaling_locked(cx, preset, &spec, vocab).context("scaling")?;
    cx.reporter.report(Event::Info(format!(
        "scaling: beta-hat = {:.3} (95% CI {:.3}-{:.3}) from {} sizes ({:.0} s){}",
        r.scaling.beta,
        r.beta_ci[0],
        r.beta_ci[1],
        r.sizes.len(),
        t.elapsed().as_secs_f64(),
        if r.usable { "" } else { ", unusable" }
    )));
    if r.usable {
        return Ok(beta_for(cx.root, preset, Some(fp), &mut warn));
    }
    Ok(unusable(&r))
}

/// The fallback of a run whose corpus was measured and gave an unusable fit.
fn unusable(r: &super::scaling::ScalingReport) -> Beta {
    let mut why = r.warnings.clone();
    if crate::theory::closed_form::check_beta(r.scaling.beta).is_err()
        && !why.iter().any(|w| w.contains("Assumption 1"))
    {
        why.push("outside (0, 1), the range of Assumption 1".into());
    }
    Beta::fallback(Fallback::Unusable {
        measured: r.scaling.beta,
        why,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_source_says_what_run_json_has_always_said() {
        let fb = |w| BetaSource::Fallback(w).to_string();
        assert_eq!(BetaSource::Preset.to_string(), "preset");
        assert_eq!(
            BetaSource::Measured {
                path: "/c/scaling/smoke.json".into()
            }
            .to_string(),
            "measured (/c/scaling/smoke.json)"
        );
        assert_eq!(
            fb(Fallback::NotMeasured),
            "fallback: the paper's value, not measured on this corpus (run `bench theory scaling` to measure it)"
        );
        assert_eq!(
            fb(Fallback::PresetDoesNotMeasure),
            "fallback: the paper's value, not measured on this corpus (the preset does not measure it: measure_beta = false)"
        );
        assert_eq!(
            fb(Fallback::Unusable {
                measured: 1.23456,
                why: vec!["a".into(), "b".into()]
            }),
            "fallback: the paper's value, not measured on this corpus (the measured fit was unusable: beta-hat = 1.235; a; b)"
        );
        assert!(fb(Fallback::NoFitYet).starts_with(FALLBACK));
    }
}
