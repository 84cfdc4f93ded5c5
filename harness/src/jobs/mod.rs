//! Job kinds run by worker processes (each registered in `workers::registry`).
mod episode;
mod probe;
mod pycall;

pub use episode::{ControllerSpec, EpisodeJob, OutsidePolicy, RecordSpec};
pub use probe::{ProbeJob, ProbeReport};
pub use pycall::{call as pycall, PyCallJob};
