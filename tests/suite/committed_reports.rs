//! The study's committed JSON outputs under `reports/`, read into their types and written
//! back, give the same bytes: the types (typed map keys among them: methods, metrics,
//! digits, the solver settings) write what the files hold, key for key and in the same
//! order, so a run that computes the same numbers rewrites every report byte for byte.

use exocal::selfcheck::TwinCheck;
use exocal::stages::sensitivity::Sensitivity;
use exocal::study::protocol_design::ProtocolResults;
use exocal::study::solver_gap::SolverGapResults;
use exocal::study::solver_sweep::SweepResults;
use exocal::study::summary::Summary;
use exocal::study::variants::{CohortsFile, ErrorBudgetFile, NoSlippageFile};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::Path;

fn round_trip<T: DeserializeOwned + Serialize>(rel: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{rel}: {e}"));
    let value: T = serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{rel}: {e}"));
    let back = exocal::files::json_bytes(&path, &value).unwrap();
    if back != bytes {
        let (a, b) = (String::from_utf8_lossy(&bytes), String::from_utf8_lossy(&back));
        let line =
            a.lines().zip(b.lines()).position(|(x, y)| x != y).unwrap_or(a.lines().count().min(b.lines().count()));
        panic!(
            "{rel}: written back differs from line {}:\n  file: {:?}\n  back: {:?}",
            line + 1,
            a.lines().nth(line),
            b.lines().nth(line)
        );
    }
}

#[test]
fn study_outputs_write_back_byte_for_byte() {
    round_trip::<Summary>("reports/summary.json");
    round_trip::<Summary>("reports/paper-exact/summary.json");
    round_trip::<SolverGapResults>("reports/paper-exact/solver_gap.json");
    round_trip::<Sensitivity>("reports/sensitivity.json");
    round_trip::<TwinCheck>("reports/twin_check.json");
}

#[test]
fn beyond_the_paper_outputs_write_back_byte_for_byte() {
    round_trip::<CohortsFile>("reports/cohorts.json");
    round_trip::<ErrorBudgetFile>("reports/error_budget.json");
    round_trip::<NoSlippageFile>("reports/adaptive_no_slippage.json");
    round_trip::<SweepResults>("reports/solver_sweep.json");
    round_trip::<ProtocolResults>("reports/protocol.json");
}
