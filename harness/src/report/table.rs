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

#[cfg(test)]
mod tests {
    use super::*;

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
