//! The job kinds `bench worker` runs: the registry handed to the worker loop
//! ([`crate::workers::worker_main`]). Adding a job kind = one line here.
use crate::executor::Registry;

/// Every job kind of the pipeline's stages (the workers add their own probe).
pub fn registry() -> Registry {
    Registry::new()
        .with::<crate::jobs::EpisodeJob>()
        .with::<crate::jobs::PyCallJob>()
        .with::<crate::training::TrainJob>()
}
