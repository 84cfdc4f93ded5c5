//! Statistics for success rates, one concern per file.
//!
//! - [`special`]: log-gamma, incomplete beta/gamma, normal and Student-t distributions.
//! - [`describe`]: mean and sample standard deviation.
//! - [`wilson`]: the Wilson score interval.
//! - [`welch`]: Welch's t-test with its degenerate cases, and the paper's † / ‡ marks.
//! - [`fisher`]: one-sided Fisher exact test (used by `bench regress`).
//! - [`paired`]: true pairs of common evaluation episodes and McNemar's exact (sign) test.
//! - [`power`]: minimum detectable effects of a design.
//! - [`sequential`]: an anytime-valid paired sequential test to stop a comparison early.
//! - [`regression`]: the CI check of a run against a committed baseline.
//! - [`verdict`]: the seed-level verdict of a method against Uniform (the unit is the training
//!   run): Welch's difference and interval, probability of improvement, the † / ‡ marks, "best".
//! - [`calibration`]: A/A false-positive rates of the seed-level marks and the pooled paired test.
//! - [`validity`]: q against the ground truth (τ, ρ with bootstrap intervals, tier confusion).
//! - [`aggregate`]: trial records to table cells, averages and tests against `uniform`.
pub mod aggregate;
pub mod calibration;
pub mod describe;
pub mod fisher;
pub mod paired;
pub mod power;
pub mod rank;
pub mod regression;
pub mod sequential;
pub mod special;
pub mod summary;
pub mod validity;
pub mod verdict;
pub mod welch;
pub mod wilson;
