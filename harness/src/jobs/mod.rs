//! Job kinds run by worker processes (each registered in `engine::jobs::registry`).
mod episode;
mod pycall;

pub use episode::{ControllerSpec, EpisodeJob, OutsidePolicy, RecordSpec};
pub use pycall::{call as pycall, PyCallJob};
