//! What the pipeline tells whoever watches it. The stages emit [`Event`]s to a [`Reporter`]; how
//! they are shown is the reporter's business: [`Bars`] draws indicatif progress bars on a
//! terminal (and plain progress lines in logs), [`Recorder`] keeps them for tests, [`Silent`]
//! drops them.
mod bars;

pub use bars::Bars;

use std::sync::Mutex;

/// A stage of the pipeline (or of a measurement), as it is labelled on screen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Building the training corpus.
    Corpus,
    /// Building the held-out split.
    Heldout,
    /// Proxy quality scores.
    Quality,
    /// Training policies.
    Training,
    /// Evaluation trials.
    Trials,
    /// Scripted-expert episodes (`bench envs check`).
    Episodes,
}

impl Stage {
    pub fn label(self) -> &'static str {
        match self {
            Stage::Corpus => "corpus",
            Stage::Heldout => "held-out",
            Stage::Quality => "quality",
            Stage::Training => "training",
            Stage::Trials => "trials",
            Stage::Episodes => "episodes",
        }
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// One thing that happened.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A stage starts `units` units of work (0: not known in advance).
    StageStarted { stage: Stage, units: u64 },
    /// One unit of the stage finished; `note` is a line worth showing (a failure, a result).
    UnitFinished { stage: Stage, note: Option<String> },
    /// A line about the stage's progress that is not one unit (a round of trials).
    Progress { stage: Stage, note: String },
    /// The stage is over; `summary` is its one-line account (empty: nothing to say).
    StageFinished { stage: Stage, summary: String },
    /// Something the user should know that does not stop the run.
    Warning(String),
    /// A plain line of information outside any stage.
    Info(String),
}

/// Receives the pipeline's events (on the thread that runs the pipeline).
pub trait Reporter {
    fn report(&self, event: Event);
}

/// Drops every event.
pub struct Silent;

impl Reporter for Silent {
    fn report(&self, _: Event) {}
}

/// Keeps every event, in order (for tests and for callers that render afterwards).
#[derive(Default)]
pub struct Recorder {
    events: Mutex<Vec<Event>>,
}

impl Recorder {
    pub fn events(&self) -> Vec<Event> {
        self.events.lock().map(|e| e.clone()).unwrap_or_default()
    }

    /// The stages in the order they started.
    pub fn stages(&self) -> Vec<Stage> {
        self.events()
            .into_iter()
            .filter_map(|e| match e {
                Event::StageStarted { stage, .. } => Some(stage),
                _ => None,
            })
            .collect()
    }

    /// The warnings, in order.
    pub fn warnings(&self) -> Vec<String> {
        self.events()
            .into_iter()
            .filter_map(|e| match e {
                Event::Warning(w) => Some(w),
                _ => None,
            })
            .collect()
    }
}

impl Reporter for Recorder {
    fn report(&self, event: Event) {
        if let Ok(mut e) = self.events.lock() {
            e.push(event);
        }
    }
}

/// Shorthands the stages use.
pub(crate) fn started(r: &dyn Reporter, stage: Stage, units: usize) {
    r.report(Event::StageStarted {
        stage,
        units: units as u64,
    });
}

pub(crate) fn unit(r: &dyn Reporter, stage: Stage, note: Option<String>) {
    r.report(Event::UnitFinished { stage, note });
}

pub(crate) fn finished(r: &dyn Reporter, stage: Stage, summary: impl Into<String>) {
    r.report(Event::StageFinished {
        stage,
        summary: summary.into(),
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_recorder_keeps_events_in_order() {
        let r = Recorder::default();
        started(&r, Stage::Corpus, 2);
        unit(&r, Stage::Corpus, None);
        r.report(Event::Warning("w".into()));
        finished(&r, Stage::Corpus, "done");
        started(&r, Stage::Quality, 1);
        assert_eq!(r.stages(), vec![Stage::Corpus, Stage::Quality]);
        assert_eq!(r.warnings(), vec!["w".to_string()]);
        assert_eq!(r.events().len(), 5);
    }
}
