//! The study of SPEC.md §4: the weight search ([`search`]), averaging ([`average`]) and
//! validation ([`validate`]) with the tracking errors of [`evaluate`], over the
//! per-subject data that ingest and sync prepare ([`data`]), with the settings of the
//! pipeline file ([`settings`]).

pub mod average;
pub mod data;
pub mod evaluate;
pub mod load;
pub mod search;
pub mod settings;
pub mod stages;
pub mod validate;

#[cfg(test)]
mod tests;
