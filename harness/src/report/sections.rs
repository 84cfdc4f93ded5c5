//! The report's tables and text sections, each as Markdown and HTML, from the run folders only.
use super::paper::PaperReference;
use super::svg::esc;
use super::table::{Cell, Table};
use crate::mixture::registry;
use crate::results::{QualityRow, RunFolder, Split, WeightKind, WeightRow};
use crate::stats::aggregate::{Analysis, SeedStats};
use crate::stats::describe::{mean, sample_std};
use crate::stats::paired::PairCounts;
use crate::stats::power::{mde_proportions, mde_seeds};
use crate::stats::verdict::SeedVerdict;
use crate::stats::welch::{welch, WelchOutcome};
use crate::theory::online::COLLAPSE;
use std::collections::BTreeMap;

/// The paper's five tasks, in its column order.
pub const TASKS: [&str; 5] = ["pick_place", "bin_sort", "drawer", "pour", "stack"];
pub const BASELINE: &str = "uniform";
pub const FULL: &str = "pyramidmix";

/// One rendered section.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Section {
    pub md: String,
    pub html: String,
}

impl Section {
    pub fn text(t: &str) -> Section {
        Section {
            md: format!("{t}\n"),
            html: format!("<p>{}</p>\n", esc(t)),
        }
    }

    pub fn push_text(&mut self, t: &str) {
        self.md.push_str(&format!("\n{t}\n"));
        self.html.push_str(&format!("<p>{}</p>\n", esc(t)));
    }

    pub fn push_table(&mut self, t: &Table) {
        self.md.push_str(&format!("\n{}", t.markdown()));
        self.html.push_str(&t.html());
    }

    pub fn push_list(&mut self, items: &[String]) {
        self.md.push('\n');
        self.html.push_str("<ul>\n");
        for i in items {
            self.md.push_str(&format!("- {i}\n"));
            self.html.push_str(&format!("<li>{}</li>\n", esc(i)));
        }
        self.html.push_str("</ul>\n");
    }
}

/// The paper's row name for a method (its registry label), else the method's own name.
pub fn label(method: &str) -> String {
    registry::label(method).to_string()
}

fn task_label(task: &str) -> String {
    match task {
        "pick_place" => "Pick&Place".into(),
        "bin_sort" => "Bin Sort".into(),
        "drawer" => "Drawer".into(),
        "pour" => "Pour".into(),
        "stack" => "Stack".into(),
        t => t.into(),
    }
}

fn pct(x: f64) -> String {
    format!("{:.1}", 100.0 * x)
}

fn mean_std(s: &SeedStats) -> String {
    match s.std {
        Some(sd) => format!("{} ± {}", pct(s.mean), pct(sd)),
        None => format!("{} (1 seed)", pct(s.mean)),
    }
}

/// Table 1's caption of the marks and the bold.
pub const MARKS_NOTE: &str = "†: p < 0.05, ‡: p < 0.01 vs Uniform, two-sided Welch t-test over the per-seed success rates (the unit is the training run; averages: tasks averaged within a seed first). Bold: the highest mean, only where the same test separates it from every other row at p < 0.05 (no bold: no row is separated).";

/// A cell's seed-level mark ("" when not significant or not tested).
fn verdict_mark(v: Option<&SeedVerdict>) -> &'static str {
    v.map_or("", SeedVerdict::mark)
}

/// The exact paired test on the trials pooled over seeds: about these trained policies.
fn paired_text(c: Option<&PairCounts>) -> String {
    match c {
        None => "no true pairs".into(),
        Some(c) => format!(
            "{}:{} discordant of {}, p = {}",
            c.a_wins,
            c.b_wins,
            c.pairs(),
            fmt_p(c.p())
        ),
    }
}

fn interval_pp(i: &crate::stats::wilson::Interval) -> String {
    format!("[{:+.1}, {:+.1}]", 100.0 * i.lo, 100.0 * i.hi)
}

/// A verdict cell: Δ with its seed-level 95% interval, Welch's p and ν, and the probability of
/// improvement with its bootstrap interval; "n/a" with the reason when Welch cannot test.
pub fn verdict_text(v: &SeedVerdict) -> String {
    let poi = match (v.poi, v.poi_ci) {
        (Some(p), Some(ci)) => format!("P(X>Y) = {p:.2} [{:.2}, {:.2}]", ci.lo, ci.hi),
        (Some(p), None) => format!("P(X>Y) = {p:.2}"),
        _ => "P(X>Y) n/a".into(),
    };
    match (&v.test, v.ci) {
        (WelchOutcome::Tested { df, p, .. }, Some(ci)) => format!(
            "Δ {:+.1} {} pp, p = {}{}, ν = {df:.1}; {poi}",
            100.0 * v.diff,
            interval_pp(&ci),
            fmt_p(*p),
            v.mark()
        ),
        _ => format!(
            "Δ {:+.1} pp, {}; {poi}",
            100.0 * v.diff,
            v.not_tested().unwrap_or("n/a")
        ),
    }
}

fn welch_text(w: &Option<WelchOutcome>) -> String {
    match w {
        None => "—".into(),
        Some(WelchOutcome::Tested { t, df, p }) => {
            format!("t = {t:.2}, df = {df:.1}, p = {}", fmt_p(*p))
        }
        Some(WelchOutcome::NotTested { reason }) => reason.describe().into(),
    }
}

fn fmt_p(p: f64) -> String {
    if p < 1e-4 {
        format!("{p:.1e}")
    } else {
        format!("{p:.4}")
    }
}

/// The task columns of Table 1: the paper's five in its order, those that ran, then any other.
pub fn table_tasks(a: &Analysis) -> Vec<String> {
    // The paper's column order, for the tasks the runs evaluated (a run of 3 tasks gets 3
    // columns, not 2 of dashes), then any other task.
    let mut t: Vec<String> = TASKS
        .iter()
        .filter(|s| a.tasks.iter().any(|x| x == *s))
        .map(|s| s.to_string())
        .collect();
    for x in &a.tasks {
        if !t.contains(x) {
            t.push(x.clone());
        }
    }
    t
}

/// Methods of Table 1: every method whose registry row says so, and any unregistered one.
pub fn table1_methods(a: &Analysis) -> Vec<String> {
    a.methods
        .iter()
        .filter(|m| registry::entry(m).is_none_or(|e| e.table1))
        .cloned()
        .collect()
}

/// Table 1 (one table per split) with the seed-level marks and bold, the seed-level verdict of
/// every method against Uniform (and, secondary, the exact paired test about these trained
/// policies), and the per-cell details.
pub fn table1(a: &Analysis) -> (Section, Section, Section) {
    let tasks = table_tasks(a);
    let methods = table1_methods(a);
    let mut main = Section::default();
    let mut tests = Section::default();
    let mut detail = Section::default();
    for split in Split::ALL {
        let mut header: Vec<String> = vec!["Method".into()];
        header.extend(tasks.iter().map(|t| task_label(t)));
        header.push("Avg".into());
        let h: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
        let mut t = Table::new(
            format!(
                "Table 1 ({split} embodiments){}: success rate (%), mean ± std over training seeds. {MARKS_NOTE}",
                a.beta_fallback
                    .as_ref()
                    .map(|b| format!(" [{b}]"))
                    .unwrap_or_default()
            ),
            &h,
        );
        let mut vt = Table::new(
            format!("Seed-level verdict vs Uniform, {split} embodiments (the method's verdict; unit: the training run): Δ = difference in mean success (pp) with its 95% Welch interval over seeds, Welch p and ν, and P(X>Y) = the probability that a training run of the method beats one of Uniform (Mann–Whitney U / mn, ties ½; Avg: mean over tasks, as rliable) with a 95% bootstrap interval over training runs."),
            &h,
        );
        let mut pt = Table::new(
            format!("These trained policies, {split} embodiments (not the method's verdict): exact paired test (McNemar) on the discordant pairs of the common evaluation episodes, trials pooled over seeds (method:Uniform wins). It asks whether these particular networks differ on these episodes; a retrained set may not."),
            &h,
        );
        let row_label = |m: &str| {
            if a.reused.contains(m) {
                format!("{} (reused)", label(m))
            } else {
                label(m)
            }
        };
        let mut rows: Vec<Vec<Cell>> = methods
            .iter()
            .map(|m| vec![Cell::new(row_label(m))])
            .collect();
        let mut vrow: Vec<Vec<Cell>> = methods.iter().map(|m| vec![Cell::new(label(m))]).collect();
        let mut prow: Vec<Vec<Cell>> = methods.iter().map(|m| vec![Cell::new(label(m))]).collect();
        let columns: Vec<Option<&str>> = tasks
            .iter()
            .map(|t| Some(t.as_str()))
            .chain(std::iter::once(None))
            .collect();
        for task in columns {
            let best = a.best(&methods, task, split);
            for (i, m) in methods.iter().enumerate() {
                let (stats, v, n_tasks) = match task {
                    Some(tk) => (
                        a.cell(m, tk, split).map(|c| &c.stats),
                        a.verdict_cell(m, tk, split),
                        None,
                    ),
                    None => (
                        a.average(m, split).map(|x| &x.stats),
                        a.verdict_avg(m, split),
                        a.average(m, split).map(|x| x.tasks.len()),
                    ),
                };
                let pc = a.paired_vs_baseline(m, task, split);
                let cell = match stats {
                    Some(st) => {
                        let mut text = format!("{} {}", mean_std(st), verdict_mark(v.as_ref()))
                            .trim()
                            .to_string();
                        if let Some(n) = n_tasks.filter(|&n| n < TASKS.len()) {
                            text.push_str(&format!(" ({n} tasks)"));
                        }
                        Cell {
                            text,
                            bold: best.as_deref() == Some(m.as_str()),
                        }
                    }
                    None => Cell::new("—"),
                };
                rows[i].push(cell);
                vrow[i].push(Cell::new(v.as_ref().map_or("—".into(), verdict_text)));
                prow[i].push(Cell::new(if m == &a.baseline {
                    "—".into()
                } else {
                    paired_text(pc.as_ref())
                }));
            }
        }
        for r in rows {
            t.push(r);
        }
        for r in vrow {
            vt.push(r);
        }
        for r in prow {
            pt.push(r);
        }
        // A run of the reference row alone has no Table 1 rows: no empty table then.
        if !methods.is_empty() {
            main.push_table(&t);
            tests.push_table(&vt);
            tests.push_table(&pt);
        }
        if let Some(c) = reference_table(a, &tasks, split, &h) {
            main.push_table(&c);
        }
        let mut d = Table::new(
            format!("Per-cell details, {split} embodiments (all methods)"),
            &[
                "Method",
                "Task",
                "Seeds",
                "Successes / trials",
                "Per-seed rates (%)",
                "Mean ± std (%)",
                "95% Wilson (%)",
            ],
        );
        for m in &a.methods {
            for task in &tasks {
                if let Some(c) = a.cell(m, task, split) {
                    d.push(detail_row(m, &task_label(task), &c.stats));
                }
            }
            if let Some(avg) = a.average(m, split) {
                let mut r = detail_row(m, "Avg", &avg.stats);
                if !avg.incomplete_seeds.is_empty() {
                    r[2].text.push_str(&format!(
                        " (left out, missing a task: {:?})",
                        avg.incomplete_seeds
                    ));
                }
                d.push(r);
            }
        }
        detail.push_table(&d);
    }
    (main, tests, detail)
}

/// The reference rows (strategies that train on the clean corpus), apart from Table 1: the same
/// columns, no marks and no "best" (they are not mixtures of the corpus).
fn reference_table(a: &Analysis, tasks: &[String], split: Split, header: &[&str]) -> Option<Table> {
    let reference: Vec<&String> = a
        .methods
        .iter()
        .filter(|m| registry::corpus_of(m) == crate::mixture::Corpus::Clean)
        .collect();
    if reference.is_empty() {
        return None;
    }
    let mut t = Table::new(
        format!(
            "Clean-data reference ({split} embodiments), not a mixture, not a ceiling and not compared: the same policy trained on the corpus's datasets recorded by the clean expert; success rate (%), mean ± std over seeds."
        ),
        header,
    );
    for m in reference {
        let mut row = vec![Cell::new(label(m))];
        for task in tasks {
            row.push(
                a.cell(m, task, split)
                    .map_or_else(|| Cell::new("—"), |c| Cell::new(mean_std(&c.stats))),
            );
        }
        row.push(
            a.average(m, split)
                .map_or_else(|| Cell::new("—"), |c| Cell::new(mean_std(&c.stats))),
        );
        t.push(row);
    }
    Some(t)
}

fn detail_row(m: &str, task: &str, s: &SeedStats) -> Vec<Cell> {
    let rates: Vec<String> = s
        .rates
        .iter()
        .map(|(k, r)| format!("s{k}: {}", pct(*r)))
        .collect();
    vec![
        Cell::new(m),
        Cell::new(task),
        Cell::new(s.rates.len().to_string()),
        Cell::new(format!("{} / {}", s.successes, s.trials)),
        Cell::new(rates.join(", ")),
        Cell::new(mean_std(s)),
        Cell::new(format!("[{}, {}]", pct(s.wilson.lo), pct(s.wilson.hi))),
    ]
}

/// Table 2: the ablations that ran, against `pyramidmix`.
pub fn table2(a: &Analysis) -> Section {
    let ran: Vec<&str> = registry::ablations()
        .into_iter()
        .filter(|m| a.methods.iter().any(|x| x == m))
        .collect();
    if ran.is_empty() {
        return Section::text("No ablation ran in these run folders.");
    }
    let mut t = Table::new(
        "Table 2: ablations, success rate (%) averaged over tasks, mean ± std over seeds; Δ vs PyramidMix (full) in percentage points, Welch p vs full.",
        &[
            "Variant",
            "Unseen avg",
            "Δ vs full (unseen)",
            "p vs full (unseen)",
            "Seen avg",
            "Δ vs full (seen)",
            "p vs full (seen)",
        ],
    );
    let full_present = a.methods.iter().any(|m| m == FULL);
    let mut names = vec![FULL];
    names.extend(ran);
    for m in names {
        if m == FULL && !full_present {
            continue;
        }
        let mut row = vec![Cell::new(label(m))];
        for split in [Split::Unseen, Split::Seen] {
            let (Some(avg), full) = (a.average(m, split), a.average(FULL, split)) else {
                row.extend([Cell::new("—"), Cell::new("—"), Cell::new("—")]);
                continue;
            };
            row.push(Cell::new(mean_std(&avg.stats)));
            match full {
                Some(f) if m != FULL => {
                    row.push(Cell::new(format!(
                        "{:+.1}",
                        100.0 * (avg.stats.mean - f.stats.mean)
                    )));
                    row.push(Cell::new(welch_text(&Some(welch(
                        &avg.stats.values(),
                        &f.stats.values(),
                    )))));
                }
                Some(_) => row.extend([Cell::new("—"), Cell::new("—")]),
                None => row.extend([Cell::new("no full run"), Cell::new("—")]),
            }
        }
        t.push(row);
    }
    let mut s = Section::default();
    s.push_table(&t);
    s
}

/// The quality table.
pub fn quality(rows: Option<(&str, &[QualityRow])>) -> Section {
    let Some((dir, rows)) = rows else {
        return Section::text("No quality.json in these run folders.");
    };
    let mut rows: Vec<&QualityRow> = rows.iter().collect();
    rows.sort_by(|a, b| a.tier.cmp(&b.tier).then(b.q.total_cmp(&a.q)));
    let downstream = rows
        .iter()
        .any(|r| r.variant.as_deref() == Some(crate::quality::DOWNSTREAM));
    let caption = if downstream {
        format!(
            "Datasets, quality q = (s + 1) / (n + 2) of each dataset's downstream successes s of n \
             trials (variant 'downstream', not a proxy) and tiers (from {dir}/quality.json)"
        )
    } else {
        format!("Datasets, proxy quality q and tiers (from {dir}/quality.json)")
    };
    let mut t = Table::new(
        caption,
        &[
            "Dataset",
            "Profile",
            "Embodiments",
            "Size",
            "q",
            "Tier",
            "Intended tier",
            "Label error",
        ],
    );
    let opt = |v: Option<String>| v.unwrap_or_else(|| "–".into());
    for r in &rows {
        t.push(vec![
            Cell::new(r.dataset.clone()),
            Cell::new(r.profile.clone()),
            Cell::new(r.embodiments.join(", ")),
            Cell::new(r.size.to_string()),
            Cell::new(format!("{:.3}", r.q)),
            Cell::new(r.tier.to_string()),
            Cell::new(opt(r.intended_tier.map(|t| t.to_string()))),
            Cell::new(opt(r.label_error.map(|e| format!("{e:.3}")))),
        ]);
    }
    let mut s = Section::default();
    s.push_table(&t);
    s
}

/// Mean over seeds of each (index, name) at the first and at the last step, for one kind.
pub fn start_end(
    files: &[&Vec<WeightRow>],
    kind: WeightKind,
) -> BTreeMap<(u64, String), (f64, f64)> {
    let mut acc: BTreeMap<(u64, String), (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for rows in files {
        let of: Vec<&WeightRow> = rows.iter().filter(|r| r.kind == kind).collect();
        let (Some(first), Some(last)) = (
            of.iter().map(|r| r.step).min(),
            of.iter().map(|r| r.step).max(),
        ) else {
            continue;
        };
        for r in &of {
            let e = acc.entry((r.index, r.name.clone())).or_default();
            if r.step == first {
                e.0.push(r.value);
            }
            if r.step == last {
                e.1.push(r.value);
            }
        }
    }
    acc.into_iter()
        .filter_map(|(k, (a, b))| Some((k, (mean(&a)?, mean(&b)?))))
        .collect()
}

/// The weights of every method, tier and dataset level, at step 0 and at the end of training.
pub fn weights(runs: &[&RunFolder], methods: &[String]) -> Section {
    let mut by_method: BTreeMap<&str, Vec<&Vec<WeightRow>>> = BTreeMap::new();
    let mut steps: BTreeMap<&str, (u64, usize)> = BTreeMap::new();
    for r in runs {
        for ((m, _seed), rows) in &r.weights {
            by_method.entry(m.as_str()).or_default().push(rows);
            let e = steps.entry(m.as_str()).or_insert((0, 0));
            e.0 = e.0.max(rows.iter().map(|x| x.step).max().unwrap_or(0));
            e.1 += 1;
        }
    }
    if by_method.is_empty() {
        return Section::text("No weights/*.csv in these run folders.");
    }
    let order: Vec<&str> = methods
        .iter()
        .map(|m| m.as_str())
        .filter(|m| by_method.contains_key(m))
        .chain(
            by_method
                .keys()
                .copied()
                .filter(|m| !methods.iter().any(|x| x == m)),
        )
        .collect();
    let mut s = Section::default();
    for (kind, what) in [
        (WeightKind::WeightTier, "tier"),
        (WeightKind::WeightDataset, "dataset"),
    ] {
        type StartEnd = BTreeMap<(u64, String), (f64, f64)>;
        let per: Vec<(&str, StartEnd)> = order
            .iter()
            .map(|m| (*m, start_end(&by_method[m], kind)))
            .collect();
        let mut keys: Vec<(u64, String)> =
            per.iter().flat_map(|(_, v)| v.keys().cloned()).collect();
        keys.sort();
        keys.dedup();
        if keys.is_empty() {
            continue;
        }
        let mut header = vec![what.to_string()];
        header.extend(per.iter().map(|(m, _)| {
            let (last, n) = steps[m];
            format!(
                "{m} (step 0 → {last}, {n} seed{})",
                if n == 1 { "" } else { "s" }
            )
        }));
        let h: Vec<&str> = header.iter().map(|x| x.as_str()).collect();
        let mut t = Table::new(
            format!(
                "Mixture weights per {what} at the first and last logged step (mean over seeds)"
            ),
            &h,
        );
        for k in keys {
            let mut row = vec![Cell::new(format!("{} ({})", k.1, k.0))];
            for (_, v) in &per {
                row.push(Cell::new(match v.get(&k) {
                    Some((a, b)) => format!("{a:.3} → {b:.3}"),
                    None => "—".into(),
                }));
            }
            t.push(row);
        }
        s.push_table(&t);
    }
    let found = collapses(runs);
    if found.is_empty() {
        s.push_text(&format!(
            "No collapse: no run ended training with a tier weight above {COLLAPSE}."
        ));
    } else {
        s.push_text(&format!(
            "**Collapse** (a tier above {COLLAPSE} at the end of training: the online update ran \
             the mixture onto one tier; docs/theory.md, Eq. 7):"
        ));
        let items: Vec<String> = found
            .iter()
            .map(|(m, seed, tier, w)| format!("{m} seed {seed}: Tier {tier} at {w:.3}"))
            .collect();
        s.push_list(&items);
    }
    if let Some(t) = gram_table(runs) {
        s.push_table(&t);
    }
    s
}

/// The first step at which a tier's weight passed [`COLLAPSE`] (the logged `collapse` row, or
/// found from the tier weights for logs written before it), as (step, tier); None if none did
/// (a tier that started above it does not count).
pub fn collapse_step(rows: &[WeightRow]) -> Option<(u64, u64)> {
    if let Some(r) = rows.iter().find(|r| r.kind == WeightKind::Collapse) {
        return Some((r.step, r.index));
    }
    let start = first_tier_weights(rows);
    let started_above = |tier: u64| start.iter().any(|&(t, w)| t == tier && w > COLLAPSE);
    rows.iter()
        .filter(|r| {
            r.kind == WeightKind::WeightTier && r.value > COLLAPSE && !started_above(r.index)
        })
        .map(|r| (r.step, r.index))
        .min()
}

/// The tier-gradient cosines cos(g_i, g_j) = M_ij / √(M_ii M_jj), i < j, and the norms √M_ii, at
/// one logged update, from its `gram` rows (tier ids 1-based).
/// Pairwise cosines (i, j, cos) and norms (k, |g_k|) of one update's Gram.
type GramSummary = (Vec<(u64, u64, f64)>, Vec<(u64, f64)>);

fn gram_at(rows: &[WeightRow], step: u64) -> GramSummary {
    let mut m: BTreeMap<(u64, u64), f64> = BTreeMap::new();
    for r in rows
        .iter()
        .filter(|r| r.kind == WeightKind::Gram && r.step == step)
    {
        if let Some((a, b)) = r.name.split_once('.') {
            let id = |x: &str| x.trim_start_matches("tier").parse::<u64>().ok();
            if let (Some(a), Some(b)) = (id(a), id(b)) {
                m.insert((a, b), r.value);
            }
        }
    }
    let diag: Vec<(u64, f64)> = m
        .iter()
        .filter(|((a, b), _)| a == b)
        .map(|((a, _), v)| (*a, *v))
        .collect();
    let norm = |t: u64| diag.iter().find(|x| x.0 == t).map(|x| x.1);
    // As the update reads it (`theory::online`): a squared norm <= 0 (a two-batch cross Gram's
    // unbiased |g_k|^2 can be, where the tier's gradient is not distinguishable from 0) gives
    // norm 0 and cosine 0; an estimated cosine is clamped to [-1, 1].
    let mut cos = Vec::new();
    for (&(a, b), &v) in &m {
        if a < b {
            if let (Some(na), Some(nb)) = (norm(a), norm(b)) {
                let c = if na > 0.0 && nb > 0.0 {
                    (v / (na.sqrt() * nb.sqrt())).clamp(-1.0, 1.0)
                } else {
                    0.0
                };
                cos.push((a, b, c));
            }
        }
    }
    let norms = diag
        .into_iter()
        .map(|(t, v)| (t, if v > 0.0 { v.sqrt() } else { 0.0 }))
        .collect();
    (cos, norms)
}

/// Per training run with online updates: the collapse step and the tier-gradient Gram matrix
/// (pairwise cosines and norms) at the first and last update; None when no log has updates.
pub fn gram_table(runs: &[&RunFolder]) -> Option<Table> {
    let mut t = Table::new(
        format!(
            "Tier gradients at the online updates (issue 29): the step at which a tier first passed {COLLAPSE}, and the Gram matrix of the per-tier gradients as pairwise cosines cos(g_i, g_j) and norms |g_k| at the first and last update (— where the log predates the Gram rows; the norms then come from its grad_norm rows; a two-batch cross Gram's |g_k|² can be ≤ 0 where a tier's gradient is not distinguishable from 0: norm and cosines 0 there, as the update reads them, estimated cosines clamped to [−1, 1])."
        ),
        &[
            "Method",
            "Seed",
            "Updates",
            "Collapse (step, tier)",
            "Cosines, first update",
            "Cosines, last update",
            "|g_k|, first → last",
        ],
    );
    let fmt_cos = |c: &[(u64, u64, f64)]| {
        if c.is_empty() {
            "—".to_string()
        } else {
            c.iter()
                .map(|(a, b, v)| format!("{a}{b}: {v:+.3}"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    let mut any = false;
    for r in runs {
        for ((m, seed), rows) in &r.weights {
            let mut ups: Vec<u64> = rows
                .iter()
                .filter(|x| x.kind == WeightKind::Alignment)
                .map(|x| x.step)
                .collect();
            ups.sort_unstable();
            ups.dedup();
            let (Some(&first), Some(&last)) = (ups.first(), ups.last()) else {
                continue;
            };
            any = true;
            let (c0, mut n0) = gram_at(rows, first);
            let (c1, mut n1) = gram_at(rows, last);
            // Logs written before the Gram rows still carry |g_k| (grad_norm).
            let logged = |at: u64| -> Vec<(u64, f64)> {
                rows.iter()
                    .filter(|x| x.kind == WeightKind::GradNorm && x.step == at)
                    .map(|x| (x.index, x.value))
                    .collect()
            };
            if n0.is_empty() {
                n0 = logged(first);
            }
            if n1.is_empty() {
                n1 = logged(last);
            }
            let norms = if n0.is_empty() {
                "—".to_string()
            } else {
                n0.iter()
                    .map(|(t, a)| {
                        let b = n1.iter().find(|x| x.0 == *t).map_or(f64::NAN, |x| x.1);
                        format!("{t}: {a:.3} → {b:.3}")
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            t.push(vec![
                Cell::new(m.clone()),
                Cell::new(seed.to_string()),
                Cell::new(ups.len().to_string()),
                Cell::new(match collapse_step(rows) {
                    Some((step, tier)) => format!("{step}, Tier {tier}"),
                    None => "none".into(),
                }),
                Cell::new(fmt_cos(&c0)),
                Cell::new(fmt_cos(&c1)),
                Cell::new(norms),
            ]);
        }
    }
    any.then_some(t)
}

/// The tier weights at the last logged step of one weights log, by tier index.
fn final_tier_weights(rows: &[WeightRow]) -> Vec<(u64, f64)> {
    tier_weights_at(rows, |steps| steps.max())
}

/// The tier weights at the first logged step of one weights log, by tier index.
fn first_tier_weights(rows: &[WeightRow]) -> Vec<(u64, f64)> {
    tier_weights_at(rows, |steps| steps.min())
}

fn tier_weights_at(
    rows: &[WeightRow],
    pick: impl Fn(&mut dyn Iterator<Item = u64>) -> Option<u64>,
) -> Vec<(u64, f64)> {
    let tiers = rows.iter().filter(|r| r.kind == WeightKind::WeightTier);
    let Some(at) = pick(&mut tiers.clone().map(|r| r.step)) else {
        return Vec::new();
    };
    let mut v: Vec<(u64, f64)> = tiers
        .filter(|r| r.step == at)
        .map(|r| (r.index, r.value))
        .collect();
    v.sort_by_key(|x| x.0);
    v
}

/// Every (method, seed, tier, weight) whose training ended with a tier above [`COLLAPSE`] that
/// started at or below it: the update ran the mixture there (Quality-filter's Tier 1 at 1.0 from
/// the first step is its design, not a collapse).
pub fn collapses(runs: &[&RunFolder]) -> Vec<(String, u64, u64, f64)> {
    let mut out = Vec::new();
    for r in runs {
        for ((m, seed), rows) in &r.weights {
            let start = first_tier_weights(rows);
            let started_above = |tier: u64| start.iter().any(|&(t, w)| t == tier && w > COLLAPSE);
            if let Some(&(tier, w)) = final_tier_weights(rows)
                .iter()
                .filter(|x| x.1 > COLLAPSE && !started_above(x.0))
                .max_by(|a, b| a.1.total_cmp(&b.1))
            {
                out.push((m.clone(), *seed, tier, w));
            }
        }
    }
    out
}

/// Issue 20's block: the static start, Eq. (7) and the alignment variants side by side (held-out
/// loss, final tier weights, collapses, success); None when no variant ran.
pub fn alignment_targets(a: &Analysis, runs: &[&RunFolder]) -> Option<Section> {
    let present = |m: &str| {
        a.methods.iter().any(|x| x == m)
            || runs.iter().any(|r| {
                r.weights.keys().any(|(x, _)| x == m) || r.meta.methods.iter().any(|x| x == m)
            })
    };
    let variants = crate::mixture::ALIGNMENT_COMPARISON[2..]
        .iter()
        .chain(crate::mixture::ISSUE29_VARIANTS);
    if !variants.clone().any(|m| present(m)) {
        return None;
    }
    const STATIC: &str = "pyramidmix-static";
    let mut t = Table::new(
        format!(
            "Alignment targets (issue 20), and issue 29's variants and controls: held-out loss of the trained policy (mean ± std over seeds), tier weights at the end of training (mean over seeds), seeds ending with a tier above {COLLAPSE}, success rate (%) averaged over tasks; Δ vs PyramidMix (static) in percentage points, its 95% Welch interval over seeds and Welch p vs static."
        ),
        &[
            "Method",
            "Held-out loss",
            "Final tier weights",
            "Collapsed",
            "Unseen avg",
            "Δ vs static (unseen)",
            "p vs static (unseen)",
            "Seen avg",
            "Δ vs static (seen)",
            "p vs static (seen)",
        ],
    );
    for &m in crate::mixture::ALIGNMENT_COMPARISON
        .iter()
        .chain(crate::mixture::ISSUE29_VARIANTS)
    {
        if !present(m) {
            continue;
        }
        let losses: Vec<f64> = runs
            .iter()
            .flat_map(|r| r.heldout_loss.iter())
            .filter(|((x, _), _)| x == m)
            .map(|(_, v)| *v)
            .collect();
        let loss = match (mean(&losses), sample_std(&losses)) {
            (Some(mu), Some(sd)) => format!("{mu:.4} ± {sd:.4}"),
            (Some(mu), None) => format!("{mu:.4} (1 seed)"),
            _ => "—".into(),
        };
        let finals: Vec<Vec<(u64, f64)>> = runs
            .iter()
            .flat_map(|r| r.weights.iter())
            .filter(|((x, _), _)| x == m)
            .map(|(_, rows)| final_tier_weights(rows))
            .filter(|v| !v.is_empty())
            .collect();
        let mut per_tier: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
        for v in &finals {
            for (k, w) in v {
                per_tier.entry(*k).or_default().push(*w);
            }
        }
        let weights = if per_tier.is_empty() {
            "—".to_string()
        } else {
            per_tier
                .values()
                .map(|v| format!("{:.3}", mean(v).unwrap_or(f64::NAN)))
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let collapsed = finals
            .iter()
            .filter(|v| v.iter().any(|x| x.1 > COLLAPSE))
            .count();
        let mut row = vec![
            Cell::new(label(m)),
            Cell::new(loss),
            Cell::new(weights),
            Cell::new(format!("{collapsed} of {}", finals.len())),
        ];
        for split in [Split::Unseen, Split::Seen] {
            let Some(avg) = a.average(m, split) else {
                row.extend([Cell::new("—"), Cell::new("—"), Cell::new("—")]);
                continue;
            };
            row.push(Cell::new(mean_std(&avg.stats)));
            match a.average(STATIC, split) {
                Some(st) if m != STATIC => {
                    row.push(Cell::new(format!(
                        "{:+.1}",
                        100.0 * (avg.stats.mean - st.stats.mean)
                    )));
                    let v = crate::stats::verdict::cell(&avg.stats.values(), &st.stats.values());
                    let ci = v.ci.map(|c| format!("{}, ", interval_pp(&c)));
                    row.push(Cell::new(format!(
                        "{}{}",
                        ci.unwrap_or_default(),
                        welch_text(&Some(welch(&avg.stats.values(), &st.stats.values())))
                    )));
                }
                Some(_) => row.extend([Cell::new("—"), Cell::new("—")]),
                None => row.extend([Cell::new("no static run"), Cell::new("—")]),
            }
        }
        t.push(row);
    }
    let mut s = Section::default();
    s.push_table(&t);
    Some(s)
}

/// The design of the run and the smallest gaps it could resolve.
pub fn design(a: &Analysis) -> Section {
    let mut items = Vec::new();
    let seeds = a.seeds_per_method.values().copied().max().unwrap_or(0);
    for split in Split::ALL {
        let cells: Vec<u64> = a
            .cells
            .values()
            .filter(|c| c.split == split)
            .flat_map(|c| c.per_seed.iter().map(|s| s.trials))
            .collect();
        if cells.is_empty() {
            continue;
        }
        let (lo, hi) = (
            cells.iter().min().copied().unwrap_or(0),
            cells.iter().max().copied().unwrap_or(0),
        );
        let per_cell = if lo == hi {
            format!("{lo}")
        } else {
            format!("{lo}–{hi}")
        };
        let p0 = a
            .average(BASELINE, split)
            .map(|x| x.stats.mean)
            .unwrap_or(0.5);
        let p0_from = if a.average(BASELINE, split).is_some() {
            "Uniform's measured rate"
        } else {
            "p = 0.5 (no Uniform run)"
        };
        let n_task = lo * seeds as u64;
        let n_avg = a
            .averages
            .values()
            .filter(|x| x.split == split)
            .map(|x| x.stats.trials)
            .min()
            .unwrap_or(0);
        let f =
            |d: Option<f64>| d.map_or("not resolvable".to_string(), |d| format!("{} pp", pct(d)));
        items.push(format!(
            "{split}: {per_cell} trials per seed and task, {seeds} seed(s). Pooling all trials (two-proportion test, α = 0.05, power 0.8, baseline {} = {p0_from}; this is about these trained policies, it ignores the spread between training runs), the smallest detectable improvement is {} on one task ({n_task} trials per arm) and {} on the average ({n_avg} trials per arm).",
            pct(p0),
            f(mde_proportions(p0, n_task, 0.05, 0.8)),
            f(mde_proportions(p0, n_avg, 0.05, 0.8)),
        ));
        // The seed-level test's detectable gap on the average, per method against Uniform, at
        // the Welch–Satterthwaite ν of the two measured between-seed SDs (the ν the test uses).
        let base = a.average(BASELINE, split);
        let mut per_method = Vec::new();
        for m in table1_methods(a).iter().filter(|m| *m != BASELINE) {
            let (Some(x), Some(b)) = (a.average(m, split), base) else {
                continue;
            };
            let (na, nb) = (x.stats.rates.len() as u64, b.stats.rates.len() as u64);
            match (x.stats.std, b.stats.std) {
                (Some(sa), Some(sb)) => match mde_seeds(sa, na, sb, nb, 0.05, 0.8) {
                    Some(d) => per_method.push(format!(
                        "{} {} pp (seeds {na} vs {nb}, between-seed SDs {} and {} pp, ν = {:.1})",
                        label(m),
                        pct(d.mde),
                        pct(sa),
                        pct(sb),
                        d.df
                    )),
                    None => per_method.push(format!(
                        "{} n/a (zero between-seed variance on both sides)",
                        label(m)
                    )),
                },
                _ => per_method.push(format!("{} n/a (fewer than 2 seeds on a side)", label(m))),
            }
        }
        if per_method.is_empty() {
            items.push(format!(
                "{split}: no method with Uniform beside it on this split, so no seed-level detectable gap is given."
            ));
        } else {
            items.push(format!(
                "{split}: the verdict's test (Welch over per-seed averages, two-sided α = 0.05, power 0.8, at the Welch–Satterthwaite ν of the measured SDs) detects, on the average, a gap over Uniform of: {}.",
                per_method.join("; ")
            ));
        }
    }
    let mut s = Section::default();
    s.push_list(&items);
    s
}

/// Our numbers beside the paper's Tables 1 and 2, with a plain verdict per row.
pub fn paper_vs_ours(a: &Analysis, paper: &PaperReference) -> Section {
    let mut t = Table::new(
        "Paper vs ours, Table 1 (success %). Agree = the paper's value lies inside our 95% Wilson interval.",
        &["Method", "Split", "Task", "Paper", "Ours (mean ± std)", "Ours 95% Wilson", "Verdict"],
    );
    let (mut agree, mut total) = (0, 0);
    let verdict = |paper_pct: f64, s: &SeedStats| -> (bool, String) {
        let p = paper_pct / 100.0;
        if s.wilson.contains(p) {
            (true, "agree".into())
        } else if s.mean < p {
            (
                false,
                format!("do not agree: ours {} pp lower", pct(p - s.mean)),
            )
        } else {
            (
                false,
                format!("do not agree: ours {} pp higher", pct(s.mean - p)),
            )
        }
    };
    for m in &a.methods {
        let Some(pm) = paper.table1.methods.get(m) else {
            continue;
        };
        for split in Split::ALL {
            let vals = match split {
                Split::Seen => &pm.seen,
                Split::Unseen => &pm.unseen,
            };
            for (i, task) in paper.table1.tasks.iter().enumerate() {
                if let Some(c) = a.cell(m, task, split) {
                    let (ok, v) = verdict(vals[i], &c.stats);
                    total += 1;
                    agree += usize::from(ok);
                    t.push(paper_row(
                        &pm.label,
                        split,
                        &task_label(task),
                        vals[i],
                        &c.stats,
                        v,
                    ));
                }
            }
            if let Some(avg) = a.average(m, split) {
                let all = paper.table1.tasks.iter().all(|x| avg.tasks.contains(x));
                if all {
                    let p = vals[paper.table1.tasks.len()];
                    let (ok, v) = verdict(p, &avg.stats);
                    total += 1;
                    agree += usize::from(ok);
                    t.push(paper_row(&pm.label, split, "Avg", p, &avg.stats, v));
                }
            }
        }
    }
    let mut s = Section::default();
    if total == 0 {
        s.push_text(
            "None of the paper's Table 1 methods ran here, so there is nothing to compare.",
        );
    } else {
        s.push_text(&format!(
            "Table 1: {agree} of {total} compared numbers agree with the paper (its value inside our 95% interval); {} do not.",
            total - agree
        ));
        s.push_table(&t);
    }
    // Gaps to Uniform on the averages: does the ordering reproduce?
    let mut g = Table::new(
        "Gain over Uniform on the average (pp): paper vs ours",
        &[
            "Method",
            "Split",
            "Paper Δ",
            "Ours Δ",
            "Ours Welch p",
            "Verdict",
        ],
    );
    let mut any_gap = false;
    if let Some(pu) = paper.table1.methods.get(BASELINE) {
        for m in &a.methods {
            let Some(pm) = paper.table1.methods.get(m) else {
                continue;
            };
            if m == BASELINE {
                continue;
            }
            for split in Split::ALL {
                let (pv, uv) = match split {
                    Split::Seen => (&pm.seen, &pu.seen),
                    Split::Unseen => (&pm.unseen, &pu.unseen),
                };
                let k = paper.table1.tasks.len();
                let (Some(ours), Some(base)) = (a.average(m, split), a.average(BASELINE, split))
                else {
                    continue;
                };
                any_gap = true;
                let pd = pv[k] - uv[k];
                let od = 100.0 * (ours.stats.mean - base.stats.mean);
                let w = a.vs_baseline_avg(m, split);
                let p = w.as_ref().and_then(|w| w.p());
                let v = match p {
                    Some(p) if p < 0.05 && od.signum() == pd.signum() => {
                        "same direction, significant".to_string()
                    }
                    Some(p) if p < 0.05 => "opposite direction, significant".to_string(),
                    Some(_) => "not significant in our run".to_string(),
                    None => welch_text(&w),
                };
                g.push(vec![
                    Cell::new(pm.label.clone()),
                    Cell::new(split.to_string()),
                    Cell::new(format!("{pd:+.1}")),
                    Cell::new(format!("{od:+.1}")),
                    Cell::new(p.map_or("—".into(), fmt_p)),
                    Cell::new(v),
                ]);
            }
        }
    }
    if any_gap {
        s.push_table(&g);
    }
    // Table 2.
    let mut t2 = Table::new(
        "Paper vs ours, Table 2 (unseen average, %). Agree = the paper's value lies inside our 95% Wilson interval.",
        &["Variant", "Paper", "Paper Δ vs full", "Ours (mean ± std)", "Ours Δ vs full", "Ours 95% Wilson", "Verdict"],
    );
    let full_paper = paper
        .table2
        .unseen_avg
        .get(&paper.table2.reference)
        .copied();
    let full_ours = a.average(&paper.table2.reference, Split::Unseen);
    let (mut agree2, mut total2) = (0, 0);
    for m in std::iter::once(FULL).chain(registry::ablations()) {
        let (Some(&pv), Some(avg)) = (paper.table2.unseen_avg.get(m), a.average(m, Split::Unseen))
        else {
            continue;
        };
        let (ok, v) = verdict(pv, &avg.stats);
        total2 += 1;
        agree2 += usize::from(ok);
        t2.push(vec![
            Cell::new(label(m)),
            Cell::new(format!("{pv:.1}")),
            Cell::new(full_paper.map_or("—".into(), |f| format!("{:+.1}", pv - f))),
            Cell::new(mean_std(&avg.stats)),
            Cell::new(full_ours.map_or("—".into(), |f| {
                format!("{:+.1}", 100.0 * (avg.stats.mean - f.stats.mean))
            })),
            Cell::new(format!(
                "[{}, {}]",
                pct(avg.stats.wilson.lo),
                pct(avg.stats.wilson.hi)
            )),
            Cell::new(v),
        ]);
    }
    if total2 > 0 {
        s.push_text(&format!(
            "Table 2: {agree2} of {total2} compared numbers agree with the paper; {} do not.",
            total2 - agree2
        ));
        s.push_table(&t2);
    }
    s.push_text("The paper's numbers are quoted from its Tables 1 and 2 (Octo backbone) as listed in reports/paper_reference.toml; every number marked ours comes from the run folders above.");
    s
}

fn paper_row(
    label: &str,
    split: Split,
    task: &str,
    paper: f64,
    s: &SeedStats,
    v: String,
) -> Vec<Cell> {
    vec![
        Cell::new(label),
        Cell::new(split.to_string()),
        Cell::new(task),
        Cell::new(format!("{paper:.1}")),
        Cell::new(mean_std(s)),
        Cell::new(format!("[{}, {}]", pct(s.wilson.lo), pct(s.wilson.hi))),
        Cell::new(v),
    ]
}

/// The runs the report was made from.
pub fn runs(all: &[RunFolder]) -> Section {
    let items: Vec<String> = all
        .iter()
        .map(|r| {
            let m = &r.meta;
            format!(
                "{}: preset {}, suite {}, methods [{}], seeds {:?}, {} trials per task × embodiment, tasks [{}], seen [{}], unseen [{}]{}; started {}, git {}, command `{}`; {} trial records",
                r.dir.display(),
                m.preset,
                m.suite,
                m.methods.join(", "),
                m.seeds,
                m.trials,
                m.tasks.join(", "),
                m.embodiments.seen.join(", "),
                m.embodiments.unseen.join(", "),
                m.n_datasets.map_or(String::new(), |n| format!(", {n} training datasets")),
                m.started,
                m.git_rev,
                m.command,
                r.trials.len()
            ) + &faults_note(&r.faults)
        })
        .collect();
    let mut s = Section::default();
    s.push_list(&items);
    s
}

/// The runs list's note of faulted trials (infrastructure errors, in no rate), listed apart.
fn faults_note(faults: &[crate::results::TrialRecord]) -> String {
    if faults.is_empty() {
        return String::new();
    }
    let list: Vec<String> = faults
        .iter()
        .map(|t| {
            format!(
                "{} seed {} {} {} trial {}: {}",
                t.method,
                t.seed,
                t.task,
                t.embodiment,
                t.trial,
                t.fault.as_deref().unwrap_or("")
            )
        })
        .collect();
    format!(
        "; {} trials with infrastructure errors, not counted in any rate (rerun the run's command to redo them): {}",
        faults.len(),
        list.join("; ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::TrialRecord;

    fn wrow(step: u64, kind: WeightKind, index: u64, name: &str, value: f64) -> WeightRow {
        WeightRow {
            step,
            kind,
            index,
            name: name.into(),
            value,
        }
    }

    #[test]
    fn collapse_step_and_gram_cosines_by_hand() {
        let t = WeightKind::WeightTier;
        let mut rows = vec![
            wrow(0, t, 1, "tier1", 0.4),
            wrow(0, t, 2, "tier2", 0.6),
            wrow(50, t, 1, "tier1", 0.9),
            wrow(50, t, 2, "tier2", 0.1),
            wrow(100, t, 1, "tier1", 0.96),
            wrow(100, t, 2, "tier2", 0.04),
            wrow(150, t, 1, "tier1", 0.99),
            wrow(150, t, 2, "tier2", 0.01),
        ];
        // Found from the tier weights: the first step above 0.95.
        assert_eq!(collapse_step(&rows), Some((100, 1)));
        // A tier that starts above it (Quality-filter) is no collapse.
        let qf = vec![wrow(0, t, 1, "tier1", 1.0), wrow(50, t, 1, "tier1", 1.0)];
        assert_eq!(collapse_step(&qf), None);
        // The logged row wins.
        rows.push(wrow(150, WeightKind::Collapse, 2, "tier2", 0.97));
        assert_eq!(collapse_step(&rows), Some((150, 2)));
        // M = [[4, 2], [2, 9]]: cos = 2 / (2 · 3) = 1/3, norms 2 and 3.
        let g = WeightKind::Gram;
        let gram = vec![
            wrow(50, g, 0, "tier1.tier1", 4.0),
            wrow(50, g, 1, "tier1.tier2", 2.0),
            wrow(50, g, 2, "tier2.tier1", 2.0),
            wrow(50, g, 3, "tier2.tier2", 9.0),
        ];
        let (cos, norms) = gram_at(&gram, 50);
        assert_eq!(cos.len(), 1);
        assert_eq!((cos[0].0, cos[0].1), (1, 2));
        assert!((cos[0].2 - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(norms, vec![(1, 2.0), (2, 3.0)]);
        // A two-batch cross Gram (not PSD): M = [[1, 3, 2], [3, 4, 1], [2, 1, -0.5]]. Tiers 1, 2:
        // 3 / (1 · 2) = 1.5, clamped to 1; tier 3's squared norm < 0: norm 0, its cosines 0.
        let cross = [
            (1, 1, 1.0),
            (1, 2, 3.0),
            (1, 3, 2.0),
            (2, 2, 4.0),
            (2, 3, 1.0),
            (3, 3, -0.5),
        ];
        let mut rows = Vec::new();
        for &(a, b, v) in &cross {
            rows.push(wrow(7, g, 0, &format!("tier{a}.tier{b}"), v));
            if a != b {
                rows.push(wrow(7, g, 0, &format!("tier{b}.tier{a}"), v));
            }
        }
        let (cos, norms) = gram_at(&rows, 7);
        assert_eq!(cos, vec![(1, 2, 1.0), (1, 3, 0.0), (2, 3, 0.0)]);
        assert_eq!(norms, vec![(1, 1.0), (2, 2.0), (3, 0.0)]);
    }

    /// `n` trials of one seed on stack/Panda, episode i = trial i, success iff `win(i)`.
    fn seed_trials(m: &str, seed: u64, n: u64, win: impl Fn(u64) -> bool) -> Vec<TrialRecord> {
        (0..n)
            .map(|i| TrialRecord {
                method: m.into(),
                seed,
                task: "stack".into(),
                embodiment: "Panda".into(),
                split: Split::Seen,
                trial: i,
                trial_seed: 1000 + i,
                success: win(i),
                steps: 1,
                ret: 0.0,
                wall_s: 0.0,
                progress: 0.0,
                error: None,
                fault: None,
            })
            .collect()
    }

    fn row<'s>(md: &'s str, label: &str) -> &'s str {
        md.lines()
            .find(|l| l.starts_with(&format!("| {label} |")))
            .unwrap_or_else(|| panic!("{label} in {md}"))
    }

    #[test]
    fn marks_come_from_the_seed_level_test_and_the_paired_test_is_secondary() {
        // 2 seeds x 40 trials: uniform wins trials < 10, pyramidmix trials < 30: 40 discordant
        // pairs, all pyramidmix's (sign test p = 2^-39), but both seeds of each side have the
        // same rate: Welch cannot test (zero variance), so no mark; the paired test is shown
        // only in the "these trained policies" table.
        let mut t = Vec::new();
        for s in 0..2 {
            t.extend(seed_trials("uniform", s, 40, |i| i < 10));
            t.extend(seed_trials("pyramidmix", s, 40, |i| i < 30));
        }
        let a = Analysis::new(&t, &[], &["stack".into()], "uniform");
        let (main, tests, _) = table1(&a);
        let r = row(&main.md, "PyramidMix (full)");
        assert!(
            r.contains("75.0 ± 0.0") && !r.contains('‡') && !r.contains('†'),
            "{r}"
        );
        // No bold either: Welch cannot separate the highest mean.
        assert!(!main.md.contains("**"), "{}", main.md);
        let (verdict, policies) = tests.md.split_once("These trained policies").unwrap();
        assert!(
            row(verdict, "PyramidMix (full)").contains("n/a: zero variance on both sides"),
            "{verdict}"
        );
        let pr = row(policies, "PyramidMix (full)");
        assert!(pr.contains("40:0 discordant of 80, p = 1.8e-12"), "{pr}");

        // 3 seeds with spread: Welch decides. Uniform 10, 12, 9 of 40; pyramidmix 30, 31, 29:
        // Δ = 0.75 − 0.2583 = +49.2 pp, and PyramidMix is the separated best (bold).
        let mut t = Vec::new();
        for (s, (u, p)) in [(10, 30), (12, 31), (9, 29)].into_iter().enumerate() {
            t.extend(seed_trials("uniform", s as u64, 40, |i| i < u));
            t.extend(seed_trials("pyramidmix", s as u64, 40, |i| i < p));
        }
        let a = Analysis::new(&t, &[], &["stack".into()], "uniform");
        let (main, tests, _) = table1(&a);
        let r = row(&main.md, "PyramidMix (full)");
        assert!(r.contains("**75.0 ± 2.5 ‡**"), "{r}");
        let v = row(&tests.md, "PyramidMix (full)");
        assert!(
            v.contains("Δ +49.2 [") && v.contains("P(X>Y) = 1.00"),
            "{v}"
        );
    }

    #[test]
    fn a_run_of_one_recipe_under_two_names_marks_nothing() {
        // The same per-seed outcomes under both names, in another seed order: identical rate
        // sets, so Δ = 0, p = 1, no mark, no bold; the paired test, pairing seed k with seed k,
        // sees 20:20 discordant pairs.
        let mut t = Vec::new();
        for (s, (u, p)) in [(10, 30), (30, 20), (20, 10)].into_iter().enumerate() {
            t.extend(seed_trials("uniform", s as u64, 40, |i| i < u));
            t.extend(seed_trials("pyramidmix", s as u64, 40, |i| i < p));
        }
        let a = Analysis::new(&t, &[], &["stack".into()], "uniform");
        let (main, tests, _) = table1(&a);
        for l in ["Uniform", "PyramidMix (full)"] {
            let r = row(&main.md, l);
            assert!(
                !r.contains('‡') && !r.contains('†') && !r.contains("**"),
                "{r}"
            );
        }
        let v = row(&tests.md, "PyramidMix (full)");
        assert!(v.contains("Δ +0.0") && v.contains("p = 1.0000"), "{v}");
    }

    #[test]
    fn the_clean_data_reference_is_a_row_apart_from_table_1() {
        let mut t = seed_trials("uniform", 0, 10, |i| i < 2);
        t.extend(seed_trials("clean-data", 0, 10, |i| i < 9));
        let a = Analysis::new(&t, &[], &["stack".into()], "uniform");
        let (main, tests, _) = table1(&a);
        let (table, reference) = main
            .md
            .split_once("Clean-data reference (seen embodiments)")
            .unwrap();
        assert!(!table.contains("Clean-data"), "{table}");
        let r = row(reference, "Clean-data reference");
        assert!(
            r.contains("90.0") && !r.contains('‡') && !r.contains("**"),
            "{r}"
        );
        // One Table 1 row: nothing to separate it from, so no bold.
        assert!(!table.contains("**"), "{table}");
        assert!(!tests.md.contains("Clean-data"));
    }
}
