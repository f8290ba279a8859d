//! Honest scoring beside Table II, in `reports/summary.json`: per subject the
//! MAEs over the frames during motion only, the frames scored and during motion, the
//! frames whose linkage does not close per method, and the uncalibrated MAEs with each
//! choice of the baseline's thumb L2; per cohort their means ([`CohortScoring::of`]).

use super::metrics::{ByDigit, MaeByMethod, Method, Metrics};
use crate::settings::ThumbL2;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One subject's scoring details.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SubjectScoring {
    /// MAE per method over the frames during motion only (deg | mm).
    pub mae_motion: MaeByMethod,
    /// Tracking frames scored per digit (all its trials).
    pub frames: ByDigit<usize>,
    /// Of those, frames during motion.
    pub motion_frames: ByDigit<usize>,
    /// Frames whose linkage does not close, per method (`uncalibrated`, `even`, …) and
    /// digit; their clamped estimates are scored.
    pub frames_not_closed: BTreeMap<Method, ByDigit<usize>>,
    /// Uncalibrated MAEs with the baseline's thumb L2 `measured`, `anthropometric`,
    /// `nominal` (the index does not use L2).
    pub uncalibrated_by_thumb_l2: BTreeMap<ThumbL2, Metrics>,
}

/// Cohort means of the scoring details.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CohortScoring {
    /// Cohort-mean MAE during motion per method.
    pub mae_motion: MaeByMethod,
    /// Cohort-mean uncalibrated MAE per thumb-L2 choice.
    pub uncalibrated_by_thumb_l2: BTreeMap<ThumbL2, Metrics>,
    /// Table II Avg row of the Opt. method against each baseline choice (%).
    pub optimal_pct_change_by_thumb_l2: BTreeMap<ThumbL2, Metrics>,
    /// Table II Avg row of the Opt. method during motion only (%).
    pub optimal_pct_change_motion: Metrics,
}

impl CohortScoring {
    /// The means over `subjects` (each with its all-frames MAEs, for the Opt. MAEs).
    pub fn of(subjects: &[(&MaeByMethod, &SubjectScoring)]) -> CohortScoring {
        let mean_of =
            |f: &dyn Fn(&MaeByMethod) -> &Metrics| Metrics::mean(subjects.iter().map(|(_, s)| f(&s.mae_motion)));
        let mae_motion = MaeByMethod {
            uncalibrated: mean_of(&|m| &m.uncalibrated),
            even: mean_of(&|m| &m.even),
            optimal: mean_of(&|m| &m.optimal),
            loso: mean_of(&|m| &m.loso),
            adaptive: mean_of(&|m| &m.adaptive),
        };
        let optimal = Metrics::mean(subjects.iter().map(|(m, _)| &m.optimal));
        let keys: Vec<ThumbL2> =
            subjects.first().map(|(_, s)| s.uncalibrated_by_thumb_l2.keys().copied().collect()).unwrap_or_default();
        let mut by_l2 = BTreeMap::new();
        let mut pct = BTreeMap::new();
        for k in keys {
            let nan = Metrics::from_fn(|_| f64::NAN);
            let u = Metrics::mean(subjects.iter().map(|(_, s)| s.uncalibrated_by_thumb_l2.get(&k).unwrap_or(&nan)));
            pct.insert(k, Metrics::pct_change(&u, &optimal));
            by_l2.insert(k, u);
        }
        CohortScoring {
            optimal_pct_change_motion: Metrics::pct_change(&mae_motion.uncalibrated, &mae_motion.optimal),
            mae_motion,
            uncalibrated_by_thumb_l2: by_l2,
            optimal_pct_change_by_thumb_l2: pct,
        }
    }
}
