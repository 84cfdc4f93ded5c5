//! The report's opening figure: per split, each Table 1 method's success rate with its seed-level
//! 95% interval (left) and its difference from Uniform with the verdict's 95% Welch interval
//! (right), one row per method — a dot-and-whisker chart drawn with [`super::svg`]'s helpers.
use super::sections::{label, table1_methods};
use super::svg::{esc, fmt_tick, nice_ticks, PALETTE};
use crate::results::Split;
use crate::stats::aggregate::Analysis;
use crate::stats::special::t_ppf;

/// One row of the chart: a method on a split.
#[derive(Debug, Clone, PartialEq)]
pub struct ChartRow {
    pub label: String,
    /// Mean success over seeds, and its 95% t interval over seeds (`None` with one seed).
    pub rate: f64,
    pub rate_ci: Option<(f64, f64)>,
    /// Difference from Uniform and its Welch interval (`None`: Uniform itself, or not tested).
    pub diff: Option<f64>,
    pub diff_ci: Option<(f64, f64)>,
    /// The verdict's mark, "n/a" when untested.
    pub mark: String,
}

/// The rows of one split (the averages over tasks), in Table 1's order.
pub fn rows(a: &Analysis, split: Split) -> Vec<ChartRow> {
    table1_methods(a)
        .iter()
        .filter_map(|m| {
            let avg = a.average(m, split)?;
            let n = avg.stats.rates.len();
            let rate_ci = avg.stats.std.map(|sd| {
                let h = t_ppf(0.975, (n - 1) as f64) * sd / (n as f64).sqrt();
                (avg.stats.mean - h, avg.stats.mean + h)
            });
            let v = a.verdict_avg(m, split);
            Some(ChartRow {
                label: label(m),
                rate: avg.stats.mean,
                rate_ci,
                diff: v.as_ref().map(|v| v.diff),
                diff_ci: v.as_ref().and_then(|v| v.ci.map(|i| (i.lo, i.hi))),
                mark: match &v {
                    Some(v) if v.not_tested().is_some() => "n/a".into(),
                    Some(v) => v.mark().into(),
                    None => String::new(),
                },
            })
        })
        .collect()
}

const ROW_H: f64 = 26.0;
const LABEL_W: f64 = 190.0;
const PANEL_W: f64 = 330.0;
const GAP: f64 = 40.0;
const HEAD: f64 = 50.0;
const SPLIT_HEAD: f64 = 28.0;
const FOOT: f64 = 40.0;

/// Renders the chart of both splits as one `<svg>`; `None` when no split has a row.
pub fn render(a: &Analysis) -> Option<String> {
    let splits: Vec<(Split, Vec<ChartRow>)> = Split::ALL
        .iter()
        .map(|&s| (s, rows(a, s)))
        .filter(|(_, r)| !r.is_empty())
        .collect();
    if splits.is_empty() {
        return None;
    }
    // Left axis: success (%), 0..100 clipped to the data; right axis: Δ (pp), symmetric.
    let all: Vec<&ChartRow> = splits.iter().flat_map(|(_, r)| r.iter()).collect();
    let lo_r = all
        .iter()
        .map(|r| r.rate_ci.map_or(r.rate, |c| c.0))
        .fold(f64::INFINITY, f64::min)
        .max(0.0);
    let hi_r = all
        .iter()
        .map(|r| r.rate_ci.map_or(r.rate, |c| c.1))
        .fold(f64::NEG_INFINITY, f64::max)
        .min(1.0);
    let (r0, r1) = (
        (100.0 * lo_r / 10.0).floor() * 10.0,
        ((100.0 * hi_r / 10.0).ceil() * 10.0).max(10.0),
    );
    let (r0, r1) = if r1 > r0 { (r0, r1) } else { (0.0, 100.0) };
    let dmax = all
        .iter()
        .flat_map(|r| {
            [
                r.diff.map(f64::abs),
                r.diff_ci.map(|c| c.0.abs().max(c.1.abs())),
            ]
        })
        .flatten()
        .filter(|x| x.is_finite())
        .fold(0.05, f64::max)
        .min(1.0);
    let d1 = (100.0 * dmax / 5.0).ceil() * 5.0;
    let d0 = -d1;
    let n_rows: usize = splits.iter().map(|(_, r)| r.len()).sum();
    let height = HEAD + splits.len() as f64 * SPLIT_HEAD + n_rows as f64 * ROW_H + FOOT;
    let width = LABEL_W + 2.0 * PANEL_W + GAP + 60.0;
    let left_x0 = LABEL_W;
    let right_x0 = LABEL_W + PANEL_W + GAP;
    let sx_r = |v: f64| left_x0 + (100.0 * v - r0) / (r1 - r0) * PANEL_W;
    let sx_d = |v: f64| right_x0 + (100.0 * v - d0) / (d1 - d0) * PANEL_W;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"{width}\" height=\"{height}\" fill=\"white\"/>\n"
    );
    s.push_str(&format!(
        "<text x=\"{:.1}\" y=\"18\" text-anchor=\"middle\" font-size=\"14\" font-weight=\"bold\">The verdict: average success over tasks and its difference from Uniform, 95% intervals over training seeds</text>\n",
        width / 2.0
    ));
    s.push_str(&format!(
        "<text x=\"{:.1}\" y=\"40\" text-anchor=\"middle\" font-weight=\"bold\">success rate (%)</text>\n<text x=\"{:.1}\" y=\"40\" text-anchor=\"middle\" font-weight=\"bold\">Δ vs Uniform (pp), Welch interval, mark</text>\n",
        left_x0 + PANEL_W / 2.0,
        right_x0 + PANEL_W / 2.0
    ));
    let top = HEAD;
    let bottom = height - FOOT;
    // Grid and ticks of both panels.
    for t in nice_ticks(r0, r1, 5) {
        let x = left_x0 + (t - r0) / (r1 - r0) * PANEL_W;
        s.push_str(&format!(
            "<line x1=\"{x:.1}\" y1=\"{top}\" x2=\"{x:.1}\" y2=\"{bottom}\" stroke=\"#e5e5e5\"/>\n<text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n",
            bottom + 16.0,
            fmt_tick(t)
        ));
    }
    for t in nice_ticks(d0, d1, 6) {
        let x = right_x0 + (t - d0) / (d1 - d0) * PANEL_W;
        let stroke = if t == 0.0 { "#444" } else { "#e5e5e5" };
        s.push_str(&format!(
            "<line x1=\"{x:.1}\" y1=\"{top}\" x2=\"{x:.1}\" y2=\"{bottom}\" stroke=\"{stroke}\"/>\n<text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n",
            bottom + 16.0,
            fmt_tick(t)
        ));
    }
    for x0 in [left_x0, right_x0] {
        s.push_str(&format!(
            "<rect x=\"{x0}\" y=\"{top}\" width=\"{PANEL_W}\" height=\"{:.1}\" fill=\"none\" stroke=\"black\"/>\n",
            bottom - top
        ));
    }
    let mut y = top;
    for (split, rows) in &splits {
        s.push_str(&format!(
            "<text x=\"8\" y=\"{:.1}\" font-weight=\"bold\">{} embodiments</text>\n",
            y + 19.0,
            esc(&format!(
                "{}{}",
                split.as_str()[..1].to_uppercase(),
                &split.as_str()[1..]
            ))
        ));
        y += SPLIT_HEAD;
        for (i, r) in rows.iter().enumerate() {
            let cy = y + ROW_H / 2.0;
            let color = PALETTE[i % PALETTE.len()];
            s.push_str(&format!(
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>\n",
                LABEL_W - 8.0,
                cy + 4.0,
                esc(&r.label)
            ));
            if let Some((lo, hi)) = r.rate_ci {
                s.push_str(&whisker(
                    sx_r(lo.max(r0 / 100.0)),
                    sx_r(hi.min(r1 / 100.0)),
                    cy,
                    color,
                ));
            }
            s.push_str(&format!(
                "<circle cx=\"{:.1}\" cy=\"{cy:.1}\" r=\"4\" fill=\"{color}\"><title>{}: {:.1}%</title></circle>\n",
                sx_r(r.rate),
                esc(&r.label),
                100.0 * r.rate
            ));
            if let Some(d) = r.diff {
                if let Some((lo, hi)) = r.diff_ci {
                    s.push_str(&whisker(
                        sx_d(lo.max(d0 / 100.0)),
                        sx_d(hi.min(d1 / 100.0)),
                        cy,
                        color,
                    ));
                }
                s.push_str(&format!(
                    "<circle cx=\"{:.1}\" cy=\"{cy:.1}\" r=\"4\" fill=\"{color}\"><title>{}: {:+.1} pp</title></circle>\n",
                    sx_d(d),
                    esc(&r.label),
                    100.0 * d
                ));
                s.push_str(&format!(
                    "<text x=\"{:.1}\" y=\"{:.1}\">{:+.1} {}</text>\n",
                    right_x0 + PANEL_W + 6.0,
                    cy + 4.0,
                    100.0 * d,
                    esc(&r.mark)
                ));
            } else {
                s.push_str(&format!(
                    "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#666\">reference</text>\n",
                    sx_d(0.0),
                    cy + 4.0
                ));
            }
            y += ROW_H;
        }
        s.push_str(&format!(
            "<line x1=\"0\" y1=\"{y:.1}\" x2=\"{width}\" y2=\"{y:.1}\" stroke=\"#bbb\"/>\n"
        ));
    }
    s.push_str("</svg>\n");
    Some(s)
}

fn whisker(x0: f64, x1: f64, cy: f64, color: &str) -> String {
    format!(
        "<line x1=\"{x0:.1}\" y1=\"{cy:.1}\" x2=\"{x1:.1}\" y2=\"{cy:.1}\" stroke=\"{color}\" stroke-width=\"2\"/>\n<line x1=\"{x0:.1}\" y1=\"{:.1}\" x2=\"{x0:.1}\" y2=\"{:.1}\" stroke=\"{color}\" stroke-width=\"2\"/>\n<line x1=\"{x1:.1}\" y1=\"{:.1}\" x2=\"{x1:.1}\" y2=\"{:.1}\" stroke=\"{color}\" stroke-width=\"2\"/>\n",
        cy - 5.0,
        cy + 5.0,
        cy - 5.0,
        cy + 5.0
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::TrialRecord;

    fn recs(method: &str, seed: u64, succ: u64, n: u64) -> Vec<TrialRecord> {
        crate::results::fixtures::stack_trials(method, seed, succ, n)
    }

    #[test]
    fn rows_carry_the_seed_level_intervals() {
        let mut t = Vec::new();
        for (s, (u, p)) in [(10, 30), (12, 31), (9, 29)].into_iter().enumerate() {
            t.extend(recs("uniform", s as u64, u, 40));
            t.extend(recs("pyramidmix", s as u64, p, 40));
        }
        let a = Analysis::new(&t, &[], &["stack".into()], "uniform");
        let r = rows(&a, Split::Seen);
        assert_eq!(r.len(), 2);
        let find = |l: &str| r.iter().find(|x| x.label == l).unwrap();
        let (u, p) = (find("Uniform"), find("PyramidMix (full)"));
        assert!(u.diff.is_none() && p.mark == "‡");
        // pyramidmix 0.75, 0.775, 0.725: sd 0.025, t_{0.975,2} = 4.302652729749464.
        let h = 4.302_652_729_749_464 * 0.025 / 3f64.sqrt();
        let (lo, hi) = p.rate_ci.unwrap();
        assert!((lo - (0.75 - h)).abs() < 1e-9 && (hi - (0.75 + h)).abs() < 1e-9);
        let v = a
            .verdict_avg("pyramidmix", Split::Seen)
            .unwrap()
            .ci
            .unwrap();
        assert_eq!(p.diff_ci, Some((v.lo, v.hi)));
        let svg = render(&a).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("Seen embodiments"));
        assert_eq!(svg.matches("<circle").count(), 3); // Uniform: its rate only
        assert!(rows(&a, Split::Unseen).is_empty());
    }
}
