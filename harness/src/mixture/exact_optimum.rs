//! `exact-optimum`: the global minimiser of the proof's mixture loss Σ_k w_k^{1−β}/q_k over tier
//! weights on the simplex, with the coverage floor Σ w_k D_k ≥ D_min (when configured) and epoch
//! caps: no dataset is drawn more than `max_epochs` times, w_i·N_draw ≤ E·N_i. Under the split
//! rule these are per-tier caps: uniform split w_k ≤ E·m_k·min_{i∈k} N_i / N_draw;
//! size-proportional w_k ≤ E·Σ_{i∈k} N_i / N_draw. N_draw = `MixtureInput::draws`, default the
//! corpus size. Solver: vertex enumeration ([`crate::theory::exact::exact_optimum`]), exact
//! because the objective is concave.
use super::entry::{Build, Corpus, Entry};
use super::{
    expand, tiers, within_tier_shares, Mixture, MixtureInput, SplitRule, Strategy, TrainingSignal,
};
use crate::errors::Result;
use crate::theory::exact::{exact_optimum, Constraints};

pub(crate) const ENTRY: Entry = Entry {
    name: "exact-optimum",
    label: "exact-optimum",
    table1: true,
    table2: false,
    corpus: Corpus::Main,
    about: "minimise sum_k w_k^(1-beta)/q_k over the simplex with coverage and epoch caps",
    build: Build::Own(|cfg| {
        Ok(Box::new(ExactOptimum {
            k: cfg.k,
            beta: cfg.beta,
            min_coverage: cfg.min_coverage,
            coverage_rule: cfg.coverage_rule,
            max_epochs: cfg.max_epochs,
            split: cfg.split,
        }))
    }),
};

struct ExactOptimum {
    k: usize,
    beta: f64,
    min_coverage: Option<f64>,
    coverage_rule: Option<super::CoverageRule>,
    max_epochs: Option<f64>,
    split: SplitRule,
}

impl Strategy for ExactOptimum {
    fn name(&self) -> &str {
        "exact-optimum"
    }
    fn initial_weights(&self, input: &MixtureInput) -> Result<Mixture> {
        let tiering = tiers::tiering(input, self.k)?;
        let ne = tiering.nonempty();
        let q: Vec<f64> = ne.iter().map(|&t| tiering.quality[t]).collect();
        let mut cons = Constraints::default();
        let floor = self
            .min_coverage
            .or_else(|| self.coverage_rule.map(|r| r.floor(&tiering)));
        if let Some(dmin) = floor {
            cons.coverage = Some((
                ne.iter().map(|&t| tiering.diversity[t] as f64).collect(),
                dmin,
            ));
        }
        if let Some(e) = self.max_epochs {
            let sizes = input.sizes("exact-optimum with --max-epochs")?;
            let draws = input
                .draws
                .map(|d| d as f64)
                .unwrap_or_else(|| sizes.iter().sum());
            let caps = ne
                .iter()
                .map(|&t| {
                    let m = &tiering.members[t];
                    let per = match self.split {
                        SplitRule::Uniform => {
                            m.len() as f64
                                * m.iter().map(|&i| sizes[i]).fold(f64::INFINITY, f64::min)
                        }
                        SplitRule::SizeProportional => m.iter().map(|&i| sizes[i]).sum(),
                    };
                    e * per / draws
                })
                .collect();
            cons.caps = Some(caps);
        }
        let w = exact_optimum(&q, self.beta, &cons)?;
        let tw = expand(&tiering, &ne, &w);
        let within = within_tier_shares(input, &tiering, self.split, "exact-optimum")?;
        Ok(Mixture::from_tiers(
            "exact-optimum",
            tiering,
            tw,
            within,
            None,
            None,
        ))
    }
    fn update_interval(&self, _total_steps: u64) -> Option<u64> {
        None
    }
    fn update(&mut self, current: &Mixture, _signal: &TrainingSignal) -> Result<Mixture> {
        Ok(current.clone())
    }
}
