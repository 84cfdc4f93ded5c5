//! Job kinds run by worker processes (each registered in `workers::registry`).
mod episode;
mod probe;

pub use episode::{ControllerSpec, EpisodeJob};
pub use probe::{ProbeJob, ProbeReport};
