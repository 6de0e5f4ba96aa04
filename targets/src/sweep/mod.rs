//! `liectl sweep`: a scenario run thousands of times on a perturbed plant, every
//! controller on each, the figures of each run reduced as it ends, the results as pass
//! rates, percentiles, the worst run and a sensitivity ranking.
//!
//! - [`spec`]: the sweep file (what varies, what passes) and each run's draws.
//! - [`runs`]: the runs on every core, each reduced to its [`runs::Outcome`]s and its
//!   part of the error envelope.
//! - [`stats`]: Wilson's interval, quantiles, Spearman's rank correlation.
//! - [`report`]: the report, the table, the CSV, and shards and their merge.
//! - [`plot`]: the ECDFs, the failure map and the error envelope.

pub mod plot;
pub mod report;
pub mod runs;
pub mod spec;
pub mod stats;

pub use spec::Sweep;
