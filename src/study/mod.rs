//! The study of SPEC.md §4: the weight search, averaging and validation, over the
//! per-subject data that ingest and sync prepare ([`data`]).

pub mod data;
pub mod load;
