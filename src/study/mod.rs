//! The study of SPEC.md §4: the weight search ([`search`]), averaging ([`average`]) and
//! validation ([`validate`]) with the tracking errors of [`evaluate`], over the
//! per-subject data that ingest and sync prepare ([`crate::protocol::SubjectData`], loaded
//! by [`load`]), with the settings of the pipeline file ([`crate::settings`]). The study
//! owns its output schema, `reports/summary.json` ([`summary`]); `report` reads it. The
//! search can be split into shards for a cluster ([`shard`]) and merged back exactly
//! ([`merge`]).

pub mod average;
pub mod evaluate;
pub mod load;
pub mod merge;
pub mod search;
pub mod shard;
pub mod solver_gap;
pub mod stages;
pub mod summary;
pub mod validate;

#[cfg(test)]
mod tests;
