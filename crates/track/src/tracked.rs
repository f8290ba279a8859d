//! The tracked digits of a run: each digit's model, links, recording columns, the
//! four-lane kernel's values and, with `--adapt`, its online filter built from the links
//! file ([`crate::adapt`], docs/formats.md §7).

use crate::adapt::Adapter;
use crate::calibration::Baseline;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::links::{DigitLinks, LinksFile};
use crate::formats::recording::{DigitColumns, Schema};
use crate::model::fast::Values;
use crate::model::{Digit, DigitModel};
use crate::select::{select_digits, DigitPolicy};
use crate::settings::AdaptSettings;
use crate::{Adaptation, WarningSink};
use std::path::Path;

/// One tracked digit.
pub(crate) struct Tracked<'a> {
    pub model: &'a DigitModel,
    pub links: &'a DigitLinks,
    pub cols: DigitColumns,
    pub adapter: Option<Adapter<'a>>,
    /// The links for the four-lane kernel ([`crate::row::push_rows`]).
    pub values: Values,
}

/// The adaptive filter of one digit from its links file entry: the residual baseline
/// (`adapt_baseline`, written by `calibrate`) and the calibration's standard errors of
/// the adapted links (`identifiability.standard_errors_mm`, else the settings' prior).
fn adapter_for<'a>(
    model: &'a DigitModel,
    dl: &'a DigitLinks,
    settings: &AdaptSettings,
    trials: f64,
    links_name: &Path,
) -> Result<Adapter<'a>> {
    let d = &model.digit;
    let record = dl.calibration.as_ref();
    let baseline: Baseline = record.and_then(|c| c.adapt_baseline).ok_or_else(|| {
        Error::bad_input(
            links_name,
            format!("digit '{d}': --adapt needs the key adapt_baseline, which `exocal calibrate` writes"),
        )
    })?;
    let idx = crate::adapt::adapted_indices(model, &settings.links).map_err(Error::inconsistent)?;
    let se = record.and_then(|c| c.identifiability.standard_errors_mm.as_ref());
    let prior: Vec<f64> = idx
        .iter()
        .map(|&i| se.and_then(|s| s.get(i).copied()).filter(|x| x.is_finite()).unwrap_or(settings.prior_sd_mm))
        .collect();
    Adapter::new(model, &dl.links_mm, dl.segments_mm[1], baseline, &prior, trials, settings)
        .map_err(Error::inconsistent)
}

/// The tracked digits of a recording (links file order, [`select_digits`]) and the
/// notice about ignored columns, if any; the policy's warnings go to `warnings`.
pub(crate) fn prepare<'a>(
    device: &'a Device,
    links: &'a LinksFile,
    schema: &Schema,
    input_name: &Path,
    adapt: Option<Adaptation<'a>>,
    policy: &DigitPolicy<'_>,
    warnings: WarningSink<'_>,
) -> Result<(Vec<Tracked<'a>>, Option<String>)> {
    let recorded: Vec<Digit> = schema.digits.iter().map(|d| d.digit).collect();
    let (names, policy_warnings) = select_digits(links, &recorded, input_name, "line 1: ", policy)?;
    let mut tracked = Vec::new();
    for name in names {
        let dl = &links.digits[&name];
        let model = device.digit(name)?;
        let cols = schema.digit(model.digit).cloned().ok_or_else(|| {
            Error::bad_input(
                input_name,
                format!("line 1: the links file has digit '{name}' but the recording has no '{name}_*' columns"),
            )
        })?;
        let adapter = match adapt {
            Some(a) => Some(adapter_for(model, dl, a.settings, a.trials, a.links_name)?),
            None => None,
        };
        let values = Values::new(model, &dl.links_mm, dl.segments_mm[1]);
        tracked.push(Tracked { model, links: dl, cols, adapter, values });
    }
    for w in &policy_warnings {
        warnings.warn(w);
    }
    let untracked: Vec<&str> =
        recorded.into_iter().filter(|d| !tracked.iter().any(|t| t.model.digit == *d)).map(Digit::as_str).collect();
    let untracked_notice = (!untracked.is_empty()).then(|| {
        format!(
            "notice: {}: digit(s) {} recorded but not named by --digits: not tracked",
            input_name.display(),
            untracked.join(", ")
        )
    });
    let notice = match (schema.ignored_notice(input_name), untracked_notice) {
        (Some(a), Some(b)) => Some(format!("{a}\n{b}")),
        (a, b) => a.or(b),
    };
    Ok((tracked, notice))
}
