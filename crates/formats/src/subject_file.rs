//! The entries of a dataset's `DIR/<subject>/subject.json` that more than one part of
//! exocal writes or reads (docs/formats.md §6): a trial entry ([`TrialEntry`]) and a
//! LabRecorder session ([`SessionEntry`]). The twin writes them, `dataset init` drafts
//! them and ingest reads them: one type each, so the three cannot drift apart.
//!
//! The rest of `subject.json` (hand size, marker map, placements) is ingest's.

use crate::protocol::{Role, Task};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A trial entry of `subject.json`: its files (`exo`, `mocap`), or with a `session` its
/// two events. Absent keys are not written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialEntry {
    pub name: String,
    pub role: Role,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<Task>,
    /// Repetition number, from 1 (1 when absent).
    #[serde(default = "one")]
    pub repetition: usize,
    /// Exo CSV, relative to the subject folder (without a session).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exo: Option<PathBuf>,
    /// Mocap recording (`.c3d`, `.tsv`, `.trc` or `.csv`), relative to the subject folder
    /// (without a session).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mocap: Option<PathBuf>,
    /// The session's events the trial lies between (with a session).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_event: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_event: Option<String>,
}

fn one() -> usize {
    1
}

/// `subject.json`'s `session`: one LabRecorder XDF file holding every trial, and the names
/// (`info/name`) of its exo, mocap and event streams.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionEntry {
    /// The XDF file, relative to the subject folder.
    pub xdf: PathBuf,
    pub exo_stream: String,
    pub mocap_stream: String,
    pub events_stream: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absent_keys_are_neither_written_nor_required() {
        let t = TrialEntry {
            name: "flat_r1".into(),
            role: Role::Flat,
            task: None,
            repetition: 1,
            exo: Some("exo/flat_r1.csv".into()),
            mocap: Some("mocap/flat_r1.c3d".into()),
            start_event: None,
            end_event: None,
        };
        let text = serde_json::to_string(&t).unwrap();
        assert_eq!(
            text,
            r#"{"name":"flat_r1","role":"flat","repetition":1,"exo":"exo/flat_r1.csv","mocap":"mocap/flat_r1.c3d"}"#
        );
        assert_eq!(serde_json::from_str::<TrialEntry>(&text).unwrap(), t);
        let bare: TrialEntry = serde_json::from_str(r#"{"name":"x","role":"task","task":"index_mcp"}"#).unwrap();
        assert_eq!((bare.repetition, bare.task, bare.exo), (1, Some(Task::IndexMcp), None));
    }

    #[test]
    fn a_session_with_an_unknown_key_is_refused() {
        let e = serde_json::from_str::<SessionEntry>(
            r#"{"xdf":"s.xdf","exo_stream":"a","mocap_stream":"b","events_stream":"c","clock":"x"}"#,
        )
        .unwrap_err();
        assert!(e.to_string().contains("unknown field `clock`"), "{e}");
    }
}
