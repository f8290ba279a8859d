//! The study of SPEC.md §4: the weight search ([`search`]), averaging ([`average`]) and
//! validation ([`validate`]), over the per-subject data that ingest and sync prepare
//! ([`data`]), with the settings of the pipeline file ([`settings`]).

pub mod data;
pub mod settings;
