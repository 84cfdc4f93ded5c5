//! The report's figures, each an SVG [`Plot`] built from run-folder data only.
use super::sections::{label, BASELINE};
use super::svg::{Guide, Plot, Series};
use crate::results::{QualityRow, RunFolder, Scaling, Split, WeightKind, WeightRow};
use crate::stats::aggregate::Analysis;
use std::collections::BTreeMap;

/// A named figure: the file name under `figures/` and its plot.
#[derive(Debug, Clone)]
pub struct Figure {
    pub file: String,
    pub caption: String,
    pub plot: Plot,
}

/// Eq. (3) of the paper (`theory::alpha_star`); NaN where it is undefined (a curve gap).
pub fn alpha_star(rho: f64, beta: f64, k: usize) -> f64 {
    crate::theory::alpha_star(rho, beta, k).unwrap_or(f64::NAN)
}

/// ρ̂ = q̄₁ / q̄_K: mean quality of the first tier over that of the last; and K.
pub fn quality_ratio(q: &[QualityRow]) -> Option<(f64, usize)> {
    let mut tiers: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for r in q {
        tiers.entry(r.tier).or_default().push(r.q);
    }
    if tiers.len() < 2 {
        return None;
    }
    let m = |v: &Vec<f64>| v.iter().sum::<f64>() / v.len() as f64;
    let first = m(tiers.values().next()?);
    let last = m(tiers.values().next_back()?);
    (first > 0.0 && last > 0.0).then(|| (first / last, tiers.len()))
}

/// Fig. 2 left: the scaling fit with β̂.
pub fn scaling(s: &Scaling) -> Option<Figure> {
    let pts: Vec<(f64, f64)> = s
        .points
        .iter()
        .filter(|p| p.n > 0)
        .map(|p| (p.n as f64, p.loss))
        .collect();
    let lo = pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let hi = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let n = 100;
    let curve = (0..=n)
        .map(|i| {
            let x = (lo.ln() + (hi.ln() - lo.ln()) * i as f64 / n as f64).exp();
            (x, s.a * x.powf(-s.beta) + s.l_inf)
        })
        .collect();
    Some(Figure {
        file: "scaling_fit.svg".into(),
        caption: format!(
            "Scaling fit L(N) = A·N^(−β) + L∞ to the measured losses: A = {:.3}, β̂ = {:.3}, L∞ = {:.3}.",
            s.a, s.beta, s.l_inf
        ),
        plot: Plot {
            title: format!("Scaling fit, β̂ = {:.3}", s.beta),
            x_label: "training trajectories N".into(),
            y_label: "validation loss".into(),
            x_log: true,
            series: vec![
                Series::points("measured", pts),
                Series::line(format!("fit, β̂ = {:.3}", s.beta), curve),
            ],
            ..Plot::default()
        },
    })
}

/// Fig. 2 right: α* against ρ for the run's β̂ and K, with the run's ρ̂ marked.
pub fn alpha_vs_rho(beta: f64, k: usize, rho_hat: f64) -> Figure {
    let hi = (rho_hat * 1.5).max(10.0);
    let curve: Vec<(f64, f64)> = (0..=200)
        .map(|i| {
            let rho = 1.0 + (hi - 1.0) * i as f64 / 200.0;
            (rho, alpha_star(rho, beta, k))
        })
        .collect();
    let a_hat = alpha_star(rho_hat, beta, k);
    Figure {
        file: "alpha_star_vs_rho.svg".into(),
        caption: format!(
            "Eq. (3): α* against the quality ratio ρ for β̂ = {beta:.3} and K = {k}; this run's ρ̂ = {rho_hat:.2} gives α* = {a_hat:.3}."
        ),
        plot: Plot {
            title: format!("α* vs ρ (β̂ = {beta:.3}, K = {k})"),
            x_label: "quality ratio ρ = q1 / qK".into(),
            y_label: "α*".into(),
            series: vec![Series::line("α*(ρ)", curve)],
            guides: vec![
                Guide::X(rho_hat, format!("ρ̂ = {rho_hat:.2}")),
                Guide::Y(a_hat, format!("α* = {a_hat:.3}")),
            ],
            ..Plot::default()
        },
    }
}

/// Per (index, name): the mean over seeds at each step.
fn traces(files: &[&Vec<WeightRow>], kind: WeightKind) -> BTreeMap<(u64, String), Vec<(f64, f64)>> {
    let mut acc: BTreeMap<(u64, String), BTreeMap<u64, (f64, usize)>> = BTreeMap::new();
    for rows in files {
        for r in rows.iter().filter(|r| r.kind == kind) {
            let e = acc
                .entry((r.index, r.name.clone()))
                .or_default()
                .entry(r.step)
                .or_insert((0.0, 0));
            e.0 += r.value;
            e.1 += 1;
        }
    }
    acc.into_iter()
        .map(|(k, v)| {
            (
                k,
                v.into_iter()
                    .map(|(s, (sum, n))| (s as f64, sum / n as f64))
                    .collect(),
            )
        })
        .collect()
}

/// Fig. 3: w(t) per tier and G_k(t) over training, one figure per method and kind present.
pub fn training(runs: &[&RunFolder], methods: &[String]) -> Vec<Figure> {
    let mut by_method: BTreeMap<&str, Vec<&Vec<WeightRow>>> = BTreeMap::new();
    for r in runs {
        for ((m, _), rows) in &r.weights {
            by_method.entry(m.as_str()).or_default().push(rows);
        }
    }
    let mut out = Vec::new();
    let order = methods
        .iter()
        .map(|m| m.as_str())
        .filter(|m| by_method.contains_key(m))
        .collect::<Vec<_>>();
    for m in order {
        let files = &by_method[m];
        for (kind, stem, what, y) in [
            (
                WeightKind::WeightTier,
                "weights",
                "tier weights w(t)",
                "weight",
            ),
            (
                WeightKind::Alignment,
                "alignment",
                "gradient alignment G_k(t)",
                "G_k",
            ),
            (WeightKind::Loss, "loss", "training loss", "loss"),
        ] {
            let tr = traces(files, kind);
            if tr.values().all(|v| v.len() < 2) {
                continue;
            }
            let series = tr
                .into_iter()
                .map(|((i, name), pts)| {
                    let n = if kind == WeightKind::Loss {
                        name
                    } else {
                        format!("{name} ({i})")
                    };
                    Series::line(n, pts)
                })
                .collect();
            out.push(Figure {
                file: format!("{stem}_{m}.svg"),
                caption: format!(
                    "{} over training, {} (mean over {} seed file(s)).",
                    what,
                    label(m),
                    files.len()
                ),
                plot: Plot {
                    title: format!("{} — {}", label(m), what),
                    x_label: "training step".into(),
                    y_label: y.into(),
                    series,
                    ..Plot::default()
                },
            });
        }
    }
    out
}

/// Fig. 4: success against the number of training datasets, when runs with different
/// `n_datasets` exist (each group of runs analysed on its own).
pub fn dataset_sweep(
    runs: &[RunFolder],
    method_order: &[String],
    tasks: &[String],
) -> Option<Figure> {
    let mut groups: BTreeMap<u64, Vec<&RunFolder>> = BTreeMap::new();
    for r in runs {
        if let Some(n) = r.meta.n_datasets {
            groups.entry(n).or_default().push(r);
        }
    }
    if groups.len() < 2 {
        return None;
    }
    let mut series: BTreeMap<(String, Split), Vec<(f64, f64)>> = BTreeMap::new();
    for (n, rs) in &groups {
        let trials: Vec<_> = rs.iter().flat_map(|r| r.trials.iter().cloned()).collect();
        let a = Analysis::new(&trials, method_order, tasks, BASELINE);
        for m in &a.methods {
            for split in Split::ALL {
                if let Some(avg) = a.average(m, split) {
                    series
                        .entry((m.clone(), split))
                        .or_default()
                        .push((*n as f64, 100.0 * avg.stats.mean));
                }
            }
        }
    }
    type Keyed = ((String, Split), Vec<(f64, f64)>);
    let mut ordered: Vec<Keyed> = series.into_iter().collect();
    ordered.sort_by_key(|((m, s), _)| {
        (
            method_order
                .iter()
                .position(|x| x == m)
                .unwrap_or(usize::MAX),
            *s,
        )
    });
    let series = ordered
        .into_iter()
        .map(|((m, split), pts)| {
            let color = method_order.iter().position(|x| *x == m).unwrap_or(0);
            let s = Series::line(format!("{} ({split})", label(&m)), pts)
                .with_markers()
                .colored(color);
            if split == Split::Seen {
                s.dashed()
            } else {
                s
            }
        })
        .collect();
    Some(Figure {
        file: "success_vs_datasets.svg".into(),
        caption: format!(
            "Average success over tasks against the number of training datasets ({} run groups); solid: unseen, dashed: seen.",
            groups.len()
        ),
        plot: Plot {
            title: "Success vs number of training datasets".into(),
            x_label: "training datasets".into(),
            y_label: "success rate (%)".into(),
            series,
            ..Plot::default()
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alpha_star_reproduces_eq3_by_hand() {
        // ρ = e, β = 0.5, K = 3: 1 / (0.5 + 0.5) = 1.
        assert!((alpha_star(std::f64::consts::E, 0.5, 3) - 1.0).abs() < 1e-12);
        // ρ = 1: no spread, α* = 0.
        assert_eq!(alpha_star(1.0, crate::theory::check::PAPER_BETA, 3), 0.0);
    }
}
