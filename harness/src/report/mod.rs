//! `bench report`: the paper-style Markdown and self-contained HTML report of a set of runs.
//!
//! - [`sections`]: Table 1 (+ Welch tests and per-cell details), Table 2, quality, weights, design
//!   and detectable effects, paper vs ours.
//! - [`figures`]: scaling fit, α* vs ρ, w(t) / G_k(t) / loss over training, success vs datasets.
//! - [`verdict_chart`]: the opening chart of the verdict (rates and Δ vs Uniform, seed-level
//!   intervals).
//! - [`svg`]: the small SVG plotter; [`table`]: tables as Markdown and HTML.
//! - [`template`]: `reports/templates/*.tmpl` rendering; [`paper`]: `reports/paper_reference.toml`.
pub mod failures;
pub mod figures;
pub mod mix;
pub mod paper;
pub mod sections;
pub mod svg;
pub mod table;
pub mod template;
pub mod validity;
pub mod verdict_chart;

use crate::errors::{BenchError, Result};
use crate::paths::write_atomic;
use crate::results::{RunFolder, TrialRecord};
use crate::stats::aggregate::Analysis;
use sections::{Section, BASELINE, TASKS};
use std::collections::BTreeMap;
use std::path::Path;

/// The placeholders both templates may use.
pub const PLACEHOLDERS: [&str; 15] = [
    "title",
    "verdict",
    "runs",
    "design",
    "table1",
    "table1_tests",
    "table1_detail",
    "failures",
    "table2",
    "quality",
    "weights",
    "figures",
    "paper",
    "notes",
    "css",
];

const CSS: &str =
    "body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:13px}\
th,td{border:1px solid #bbb;padding:3px 7px;text-align:left}\
th{background:#f0f0f0}caption{caption-side:top;text-align:left;font-weight:bold;padding:4px 0}\
figure{margin:1.5em 0}figcaption{font-size:13px;color:#444}code{background:#f4f4f4}";

/// A rendered report.
#[derive(Debug, Clone)]
pub struct Report {
    pub markdown: String,
    pub html: String,
    /// (file name under figures/, SVG text).
    pub figures: Vec<(String, String)>,
}

/// The runs that make Table 1: those without `n_datasets` or with the largest `n_datasets`.
pub fn primary_runs(runs: &[RunFolder]) -> Vec<&RunFolder> {
    let max = runs.iter().filter_map(|r| r.meta.n_datasets).max();
    runs.iter()
        .filter(|r| r.meta.n_datasets.is_none() || r.meta.n_datasets == max)
        .collect()
}

/// A note when the runs combined into Table 1 were made with other inputs: the first pair
/// whose recorded fingerprints differ and the first field in which they do (runs made before
/// fingerprints are named as unchecked).
pub fn fingerprint_note(runs: &[&RunFolder]) -> Option<String> {
    use crate::results::fingerprint::between;
    let name = |r: &RunFolder| r.dir.display().to_string();
    let with: Vec<&RunFolder> = runs
        .iter()
        .copied()
        .filter(|r| r.meta.fingerprint.is_some())
        .collect();
    let unchecked: Vec<String> = runs
        .iter()
        .filter(|r| r.meta.fingerprint.is_none())
        .map(|r| name(r))
        .collect();
    let first = with.first()?;
    let differing = with.iter().skip(1).find_map(|r| {
        let (a, b) = (
            first.meta.fingerprint.as_ref()?,
            r.meta.fingerprint.as_ref()?,
        );
        between(a, b).map(|d| (r, d))
    });
    match differing {
        Some((r, d)) => Some(format!(
            "Table 1 combines runs made with other inputs ({}); their rows do not come from one experiment.",
            d.between_places(&name(first), &name(r))
        )),
        None if !unchecked.is_empty() => Some(format!(
            "Table 1 combines runs whose inputs could not be compared: {} record no fingerprint (made before fingerprints).",
            unchecked.join(", ")
        )),
        None => None,
    }
}

/// Builds the report of a set of run folders.
pub fn build(runs: &[RunFolder]) -> Result<Report> {
    if runs.is_empty() {
        return Err(BenchError::invalid("RUN_DIR", "no run folder given"));
    }
    let primary = primary_runs(runs);
    let mut method_order: Vec<String> = Vec::new();
    for r in &primary {
        for m in &r.meta.methods {
            if !method_order.contains(m) {
                method_order.push(m.clone());
            }
        }
    }
    let task_order: Vec<String> = TASKS.iter().map(|s| s.to_string()).collect();
    let trials: Vec<TrialRecord> = primary
        .iter()
        .flat_map(|r| r.trials.iter().cloned())
        .collect();
    let mut a = Analysis::new(&trials, &method_order, &task_order, BASELINE);
    a.reused = primary
        .iter()
        .flat_map(|r| crate::results::reused_methods(&r.reused))
        .collect();
    a.beta_fallback = primary.iter().find_map(|r| {
        let src = r.meta.beta_source.as_ref()?;
        src.starts_with(crate::engine::FALLBACK)
            .then(|| format!("β̂ = {:.3}, {src}", r.meta.beta.unwrap_or(f64::NAN)))
    });
    let paper = paper::PaperReference::load()?;
    let mut notes: Vec<String> = Vec::new();
    if trials.is_empty() {
        notes.push("The run folders hold no trial records yet.".into());
    }
    if let Some(n) = fingerprint_note(&primary) {
        notes.push(n);
    }
    if !a.methods.iter().any(|m| m == BASELINE) {
        notes.push(
            "Uniform did not run, so no seed-level verdict against it (no † / ‡ marks).".into(),
        );
    }

    // Figures.
    let mut figs: Vec<figures::Figure> = Vec::new();
    let scaling = primary.iter().find_map(|r| r.scaling.as_ref());
    let quality = primary
        .iter()
        .find_map(|r| r.quality.as_ref().map(|q| (r.dir.display().to_string(), q)));
    match scaling.and_then(figures::scaling) {
        Some(f) => figs.push(f),
        None => notes.push("No scaling.json: the scaling fit (Fig. 2 left) is not drawn.".into()),
    }
    match (scaling, quality.as_ref().and_then(|(_, q)| figures::quality_ratio(q))) {
        (Some(s), Some((rho, k))) => figs.push(figures::alpha_vs_rho(s.beta, k, rho)),
        _ => notes.push(
            "α* vs ρ (Fig. 2 right) needs β̂ from scaling.json and at least two tiers in quality.json; not drawn."
                .into(),
        ),
    }
    let training = figures::training(&primary, &a.methods);
    if training.is_empty() {
        notes.push(
            "No weights/*.csv with more than one step: w(t) and G_k(t) (Fig. 3) are not drawn."
                .into(),
        );
    }
    figs.extend(training);
    match figures::dataset_sweep(runs, &method_order, &task_order) {
        Some(f) => figs.push(f),
        None => notes.push(
            "No dataset-count sweep (run folders with different n_datasets): Fig. 4 is not drawn."
                .into(),
        ),
    }

    let mut fig_files = Vec::new();
    let (t1, t1_tests, t1_detail) = sections::table1(&a);
    let mut verdict_sec = Section::default();
    match verdict_chart::render(&a) {
        Some(svg) => {
            let caption = "Each method's success rate averaged over tasks (left: mean over training seeds with its 95% t interval over seeds) and its difference from Uniform (right: the verdict's 95% Welch interval over seeds, and its mark: † p < 0.05, ‡ p < 0.01, n/a not testable). An interval that crosses 0 is no verdict for either side.";
            verdict_sec.md.push_str(&format!(
                "\n![The verdict](figures/verdict.svg)\n\n*{caption}*\n"
            ));
            verdict_sec.html.push_str(&format!(
                "<figure>\n{svg}<figcaption>{}</figcaption>\n</figure>\n",
                svg::esc(caption)
            ));
            fig_files.push(("verdict.svg".to_string(), svg));
        }
        None => {
            verdict_sec = Section::text(
                "No method has a split average (no trials yet), so there is no verdict chart.",
            )
        }
    }
    let mut fig_sec = Section::default();
    for f in &figs {
        let svg = f.plot.render();
        fig_sec.md.push_str(&format!(
            "\n![{}](figures/{})\n\n*{}*\n",
            f.plot.title, f.file, f.caption
        ));
        fig_sec.html.push_str(&format!(
            "<figure>\n{}<figcaption>{}</figcaption>\n</figure>\n",
            svg,
            svg::esc(&f.caption)
        ));
        fig_files.push((f.file.clone(), svg));
    }
    if figs.is_empty() {
        fig_sec = Section::text("No figure could be drawn from these run folders (see notes).");
    }
    let mut notes_sec = Section::default();
    if notes.is_empty() {
        notes_sec.push_text("Nothing was skipped.");
    } else {
        notes_sec.push_list(&notes);
    }
    let sections: BTreeMap<&str, Section> = [
        ("verdict", verdict_sec),
        ("runs", sections::runs(runs)),
        ("design", sections::design(&a)),
        ("table1", t1),
        ("table1_tests", t1_tests),
        ("table1_detail", t1_detail),
        ("failures", failures::section(&trials, &a.methods, &a.tasks)),
        ("table2", {
            let mut t2 = sections::table2(&a);
            if let Some(b) = sections::alignment_targets(&a, &primary) {
                t2.md.push_str(&b.md);
                t2.html.push_str(&b.html);
            }
            t2
        }),
        ("quality", {
            // the quality table, then next to it the validity of q against the ground truth
            let mut s =
                sections::quality(quality.as_ref().map(|(d, q)| (d.as_str(), q.as_slice())));
            if let Some((_, q)) = quality.as_ref() {
                let v = validity::section(q);
                s.md.push_str(&v.md);
                s.html.push_str(&v.html);
            }
            s
        }),
        ("weights", sections::weights(&primary, &a.methods)),
        ("figures", fig_sec),
        ("paper", sections::paper_vs_ours(&a, &paper)),
        ("notes", notes_sec),
    ]
    .into_iter()
    .collect();
    let title = format!(
        "PyramidBench report: {}",
        runs.iter()
            .map(|r| r.dir.file_name().map_or_else(
                || r.dir.display().to_string(),
                |n| n.to_string_lossy().into_owned()
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut md_vals: BTreeMap<&str, String> =
        sections.iter().map(|(k, s)| (*k, s.md.clone())).collect();
    md_vals.insert("title", title.clone());
    md_vals.insert("css", String::new());
    let mut html_vals: BTreeMap<&str, String> =
        sections.iter().map(|(k, s)| (*k, s.html.clone())).collect();
    html_vals.insert("title", svg::esc(&title));
    html_vals.insert("css", CSS.to_string());
    Ok(Report {
        markdown: template::render(template::MD_TEMPLATE, "report.md.tmpl", &md_vals)?,
        html: template::render(template::HTML_TEMPLATE, "report.html.tmpl", &html_vals)?,
        figures: fig_files,
    })
}

/// Writes report.md, report.html and figures/*.svg under `out` (each atomically).
pub fn write(report: &Report, out: &Path) -> Result<()> {
    write_atomic(&out.join("report.md"), report.markdown.as_bytes())?;
    write_atomic(&out.join("report.html"), report.html.as_bytes())?;
    for (name, svg) in &report.figures {
        write_atomic(&out.join("figures").join(name), svg.as_bytes())?;
    }
    Ok(())
}
