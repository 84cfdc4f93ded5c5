//! Training under a mixture: the Rust scheduler decides each batch's composition and when the
//! weights change; the Python trainer (`policies.trainer`) does the tensor work.
pub mod job;
pub mod sampler;

pub use job::{TrainDataset, TrainJob, TrainOutput};
