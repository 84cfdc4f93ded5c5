//! The paper's published Table 1/2 numbers, from `reports/paper_reference.toml`.
use crate::errors::{BenchError, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The reference file, compiled in.
pub const PAPER_REFERENCE: &str = include_str!("../../../reports/paper_reference.toml");

#[derive(Debug, Clone, Deserialize)]
pub struct PaperMethod {
    pub label: String,
    /// Per task in `Table1::tasks` order, then the average (percent).
    pub seen: Vec<f64>,
    pub unseen: Vec<f64>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct Table1 {
    pub tasks: Vec<String>,
    pub methods: BTreeMap<String, PaperMethod>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct Table2 {
    pub reference: String,
    pub unseen_avg: BTreeMap<String, f64>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct PaperReference {
    pub table1: Table1,
    pub table2: Table2,
}

impl PaperReference {
    /// Parses the compiled-in reference and checks its shape.
    pub fn load() -> Result<PaperReference> {
        let path = PathBuf::from("reports/paper_reference.toml");
        let r: PaperReference =
            toml::from_str(PAPER_REFERENCE).map_err(|e| BenchError::Config {
                path: path.clone(),
                reason: e.to_string().replace('\n', " "),
            })?;
        let want = r.table1.tasks.len() + 1;
        for (m, v) in &r.table1.methods {
            if v.seen.len() != want || v.unseen.len() != want {
                return Err(BenchError::Config {
                    path,
                    reason: format!("table1 method {m}: want {want} values per split"),
                });
            }
        }
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_parses_and_its_averages_are_the_row_means() {
        let r = PaperReference::load().unwrap();
        assert_eq!(r.table1.methods.len(), 5);
        // The paper's Avg column should be the mean of its five tasks (to its rounding).
        for (m, v) in &r.table1.methods {
            for row in [&v.seen, &v.unseen] {
                let mean = row[..5].iter().sum::<f64>() / 5.0;
                assert!((mean - row[5]).abs() < 0.11, "{m}: {mean} vs {}", row[5]);
            }
        }
        assert_eq!(r.table2.unseen_avg["alpha-0"], 40.1);
    }
}
