//! A table model rendered both as Markdown and as HTML.
use super::svg::esc;

/// One cell: text, optionally bold.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Cell {
    pub text: String,
    pub bold: bool,
}

impl Cell {
    pub fn new(text: impl Into<String>) -> Self {
        Cell {
            text: text.into(),
            bold: false,
        }
    }
}

impl From<&str> for Cell {
    fn from(s: &str) -> Self {
        Cell::new(s)
    }
}

impl From<String> for Cell {
    fn from(s: String) -> Self {
        Cell::new(s)
    }
}

/// A table with an optional caption.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    pub caption: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    pub fn new(caption: impl Into<String>, header: &[&str]) -> Self {
        Table {
            caption: caption.into(),
            header: header.iter().map(|h| h.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    pub fn push(&mut self, row: Vec<Cell>) {
        self.rows.push(row);
    }

    pub fn markdown(&self) -> String {
        let cell = |c: &Cell| {
            let t = c.text.replace('|', "\\|");
            if c.bold && !t.is_empty() {
                format!("**{t}**")
            } else {
                t
            }
        };
        let mut s = String::new();
        if !self.caption.is_empty() {
            s.push_str(&format!("{}\n\n", self.caption));
        }
        s.push_str(&format!("| {} |\n", self.header.join(" | ")));
        s.push_str(&format!("|{}\n", "---|".repeat(self.header.len())));
        for r in &self.rows {
            let cells: Vec<String> = r.iter().map(cell).collect();
            s.push_str(&format!("| {} |\n", cells.join(" | ")));
        }
        s
    }

    pub fn html(&self) -> String {
        let mut s = String::from("<table>\n");
        if !self.caption.is_empty() {
            s.push_str(&format!("<caption>{}</caption>\n", esc(&self.caption)));
        }
        s.push_str("<thead><tr>");
        for h in &self.header {
            s.push_str(&format!("<th>{}</th>", esc(h)));
        }
        s.push_str("</tr></thead>\n<tbody>\n");
        for r in &self.rows {
            s.push_str("<tr>");
            for c in r {
                if c.bold {
                    s.push_str(&format!("<td><b>{}</b></td>", esc(&c.text)));
                } else {
                    s.push_str(&format!("<td>{}</td>", esc(&c.text)));
                }
            }
            s.push_str("</tr>\n");
        }
        s.push_str("</tbody>\n</table>\n");
        s
    }
}

/// A plain Markdown table of header and rows (no caption, no trailing newline): the one renderer
/// every command prints its tables with.
pub fn markdown_table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut t = Table::new("", header);
    for r in rows {
        t.push(r.iter().cloned().map(Cell::new).collect());
    }
    let mut s = t.markdown();
    s.truncate(s.trim_end().len());
    s
}

/// `bench regress`'s verdict: the gate rows, then the task rows that dropped.
pub fn regression_markdown(r: &crate::stats::regression::RegressionReport) -> String {
    use crate::stats::regression::{GateTest, RegressionRow, RowStatus};
    let pct = |c: (u64, u64)| format!("{}/{} ({:.1}%)", c.0, c.1, 100.0 * c.0 as f64 / c.1 as f64);
    let p = |x: Option<f64>| x.map_or("—".to_string(), |p| format!("{p:.4}"));
    let row = |r: &RegressionRow, with_task: bool| -> Vec<Cell> {
        let mut cells = vec![Cell::new(&*r.method), Cell::new(r.split.to_string())];
        if with_task {
            cells.push(Cell::new(r.task.clone().unwrap_or_default()));
        }
        let status = match r.status {
            RowStatus::Pass => Cell::new("pass"),
            RowStatus::Drop => Cell {
                text: "DROP".into(),
                bold: true,
            },
            RowStatus::Missing => Cell {
                text: "MISSING".into(),
                bold: true,
            },
        };
        let test = match &r.test {
            None => "—".to_string(),
            Some(GateTest::Seeds { n, k, t, df }) => {
                format!("seed-level t = {t:.2}, ν = {df:.0} ({n} baseline vs {k} run seeds)")
            }
            Some(GateTest::Fisher { why }) => {
                format!("trial-level Fisher (ignores retraining noise: {why})")
            }
        };
        cells.extend([
            Cell::new(pct(r.base)),
            Cell::new(r.new.map_or("—".into(), pct)),
            Cell::new(test),
            Cell::new(p(r.p)),
            Cell::new(p(r.p_adj)),
            status,
        ]);
        cells
    };
    let cols = [
        "baseline",
        "run",
        "test",
        "p (one-sided)",
        "p (Holm)",
        "result",
    ];
    let mut gate = Table::new("", &[&["method", "split"][..], &cols[..]].concat());
    for g in &r.gate {
        gate.push(row(g, false));
    }
    let mut s = gate.markdown();
    let dropped: Vec<&RegressionRow> = r
        .tasks
        .iter()
        .filter(|t| t.status == RowStatus::Drop)
        .collect();
    if !dropped.is_empty() {
        let mut t = Table::new(
            "\nPer-task drops (diagnostic, not gating):",
            &[&["method", "split", "task"][..], &cols[..]].concat(),
        );
        for d in dropped {
            t.push(row(d, true));
        }
        s.push_str(&t.markdown());
    }
    for (m, sp) in &r.unbaselined {
        s.push_str(&format!(
            "\nnot in the baseline (not checked): {m} / {sp}\n"
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plain_table_has_a_header_a_rule_and_one_line_a_row() {
        let t = markdown_table(&["a", "b"], &[vec!["1".into(), "x|y".into()]]);
        assert_eq!(t, "| a | b |\n|---|---|\n| 1 | x\\|y |");
    }

    #[test]
    fn both_renderings() {
        let mut t = Table::new("Cap", &["a", "b"]);
        t.push(vec![
            Cell::new("x|y"),
            Cell {
                text: "<1>".into(),
                bold: true,
            },
        ]);
        assert_eq!(
            t.markdown(),
            "Cap\n\n| a | b |\n|---|---|\n| x\\|y | **<1>** |\n"
        );
        assert!(t.html().contains("<td><b>&lt;1&gt;</b></td>"));
    }
}
