//! Where failed trials stopped: per cell (method, task, robot), how many failed trials reached
//! each task stage (the trials' `progress`: the best stage reached, 0.25 / 0.5 / 0.75 steps; see
//! the stage table in envs/README.md), so a low success rate says where the policy fails.
use super::sections::{label, Section};
use super::table::{Cell, Table};
use crate::results::TrialRecord;
use std::collections::BTreeMap;

/// The stage bins: a failed trial's `progress` p falls in the highest bin whose lower edge is
/// <= p (bin_sort's stage is the mean of two objects' stages, so it can sit between edges).
pub const EDGES: [f64; 4] = [0.0, 0.25, 0.5, 0.75];

/// The bin of a failed trial's progress (below 0 counts as 0; 1.0 cannot fail but lands in the
/// last bin if a log says so).
pub fn bin(progress: f64) -> usize {
    EDGES
        .iter()
        .rposition(|&e| progress >= e - 1e-9)
        .unwrap_or(0)
}

/// One cell's row: (method, task, embodiment), failed trials per stage bin, trials in the cell.
pub type CellRow = ((String, String, String), [u64; 4], u64);

/// Failed-trial counts per stage bin for each (method, task, embodiment), faulted trials left
/// out (they are not outcomes), in the given method and task order.
pub fn histogram(trials: &[TrialRecord], methods: &[String], tasks: &[String]) -> Vec<CellRow> {
    type Key = (usize, String, usize, String, String);
    let mut cells: BTreeMap<Key, ([u64; 4], u64)> = BTreeMap::new();
    // Methods or tasks outside the orders sort after them, by name.
    let pos = |xs: &[String], x: &str| xs.iter().position(|y| y == x).unwrap_or(xs.len());
    for t in trials.iter().filter(|t| t.fault.is_none()) {
        let key = (
            pos(methods, &t.method),
            t.method.clone(),
            pos(tasks, &t.task),
            t.task.clone(),
            t.embodiment.clone(),
        );
        let e = cells.entry(key).or_insert(([0; 4], 0));
        e.1 += 1;
        if !t.success {
            e.0[bin(t.progress)] += 1;
        }
    }
    cells
        .into_iter()
        .map(|((_, m, _, task, emb), (h, n))| ((m, task, emb), h, n))
        .collect()
}

/// The report section: one row per cell with failed trials.
pub fn section(trials: &[TrialRecord], methods: &[String], tasks: &[String]) -> Section {
    let rows = histogram(trials, methods, tasks);
    if rows.is_empty() {
        return Section::text("No trials yet.");
    }
    if trials.iter().all(|t| t.success || t.progress == 0.0) && trials.iter().any(|t| !t.success) {
        // Logs written before the stage was recorded carry progress 0 everywhere.
        let mut s = Section::text(
            "These trial logs carry no stage information (written before `progress` was \
             recorded), or every failed trial stopped before the first stage.",
        );
        s.push_table(&table(&rows));
        return s;
    }
    let mut s = Section::text(
        "Failed trials by the best task stage they reached (stage 0 = never reached the first \
         stage; the stages of each task are listed in envs/README.md). Counts, with the share of \
         the cell's failures.",
    );
    s.push_table(&table(&rows));
    s
}

fn table(rows: &[CellRow]) -> Table {
    let mut t = Table::new(
        "",
        &[
            "method", "task", "robot", "trials", "failed", "stage 0", "≥ 0.25", "≥ 0.5", "≥ 0.75",
        ],
    );
    for ((m, task, emb), h, n) in rows {
        let failed: u64 = h.iter().sum();
        if failed == 0 {
            continue;
        }
        let mut row = vec![
            Cell::new(label(m)),
            Cell::new(task.clone()),
            Cell::new(emb.clone()),
            Cell::new(n.to_string()),
            Cell::new(failed.to_string()),
        ];
        for c in h {
            row.push(Cell::new(format!(
                "{c} ({:.0}%)",
                100.0 * *c as f64 / failed as f64
            )));
        }
        t.push(row);
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::Split;

    fn rec(task: &str, success: bool, progress: f64) -> TrialRecord {
        TrialRecord {
            method: "uniform".into(),
            seed: 0,
            task: task.into(),
            embodiment: "Panda".into(),
            split: Split::Seen,
            trial: 0,
            trial_seed: 0,
            success,
            steps: 1,
            ret: 0.0,
            wall_s: 0.0,
            progress,
            error: None,
            fault: None,
        }
    }

    #[test]
    fn bins_follow_the_stage_edges() {
        assert_eq!(bin(0.0), 0);
        assert_eq!(bin(0.125), 0); // bin_sort: one object lifted halfway = 0.25 / 2
        assert_eq!(bin(0.25), 1);
        assert_eq!(bin(0.5 - 1e-12), 2); // float noise of a mean lands on the edge
        assert_eq!(bin(0.625), 2);
        assert_eq!(bin(0.75), 3);
        assert_eq!(bin(1.0), 3);
        assert_eq!(bin(-1.0), 0);
    }

    #[test]
    fn counts_failed_trials_per_stage_and_skips_faults() {
        let mut trials = vec![
            rec("stack", true, 1.0),
            rec("stack", false, 0.0),
            rec("stack", false, 0.5),
            rec("stack", false, 0.75),
            rec("stack", false, 0.75),
        ];
        let mut faulted = rec("stack", false, 0.0);
        faulted.fault = Some("worker: lost".into());
        trials.push(faulted);
        trials.push(rec("pour", false, 0.25));
        let h = histogram(
            &trials,
            &["uniform".to_string()],
            &["pour".to_string(), "stack".to_string()],
        );
        assert_eq!(h.len(), 2);
        assert_eq!(h[0].0 .1, "pour");
        assert_eq!((h[0].1, h[0].2), ([0, 1, 0, 0], 1));
        assert_eq!(h[1].0 .1, "stack");
        assert_eq!((h[1].1, h[1].2), ([1, 0, 1, 2], 5));
        let s = section(&trials, &["uniform".to_string()], &[]);
        assert!(
            s.md.contains(
                "| Uniform | stack | Panda | 5 | 4 | 1 (25%) | 0 (0%) | 1 (25%) | 2 (50%) |"
            ),
            "{}",
            s.md
        );
    }
}
