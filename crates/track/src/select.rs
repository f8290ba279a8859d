//! Which digits `exocal track` tracks (docs/formats.md §7.1): the digits of the links file
//! and of the recording, `--digits`, and links whose calibration checks failed.

use crate::error::{Error, Result};
use crate::formats::links::{DigitLinks, LinksFile};
use crate::model::Digit;
use std::path::Path;

/// Which digits `track` tracks and whether it may use links whose calibration checks
/// failed (docs/formats.md §7.1; [`select_digits`]).
#[derive(Clone, Copy, Debug)]
pub struct DigitPolicy<'a> {
    /// The links file's name in messages.
    pub links_name: &'a Path,
    /// `--digits`: the digits to track (None: every digit of the links file, and every
    /// digit of the recording must be in it).
    pub digits: Option<&'a [Digit]>,
    /// `--allow-failed-checks`: track with links whose `checks_failed` is not empty (a
    /// warning instead of an error).
    pub allow_failed_checks: bool,
}

impl Default for DigitPolicy<'_> {
    fn default() -> Self {
        DigitPolicy { links_name: Path::new("<links>"), digits: None, allow_failed_checks: false }
    }
}

/// The failed calibration checks of a links file's digit (`checks_failed`), as
/// `digit: message`.
fn failed_checks(digit: Digit, dl: &DigitLinks) -> Vec<String> {
    dl.checks_failed().iter().map(|m| format!("{digit}: {m}")).collect()
}

/// The digits to track (links file order) and the warnings to give, under `policy`
/// (docs/formats.md §7.1): with `--digits`, the named digits, each of which must be in
/// the links file and in the recording (`recorded`); without it, every digit of the
/// links file, which the recording must have, and no digit of the recording may be
/// missing from the links file. Links whose calibration checks failed are an error
/// naming the links file and the checks, unless `policy.allow_failed_checks` (then a
/// warning). `input_name` and `place` (e.g. `line 1: `) name the recording's header in
/// messages.
pub fn select_digits(
    links: &LinksFile,
    recorded: &[Digit],
    input_name: &Path,
    place: &str,
    policy: &DigitPolicy<'_>,
) -> Result<(Vec<Digit>, Vec<String>)> {
    let links_name = policy.links_name;
    let list = |v: &mut dyn Iterator<Item = &Digit>| v.map(|d| d.as_str()).collect::<Vec<_>>().join(", ");
    let in_links = list(&mut links.digits.keys());
    let in_recording = list(&mut recorded.iter());
    let names: Vec<Digit> = match policy.digits {
        Some(named) => {
            if named.is_empty() {
                return Err(Error::Usage("--digits names no digit (e.g. --digits index,middle)".into()));
            }
            for d in named {
                if !links.digits.contains_key(d) {
                    return Err(Error::bad_input(
                        links_name,
                        format!("--digits {d}: the links file has no digit '{d}' (it has {in_links})"),
                    ));
                }
                if !recorded.contains(d) {
                    return Err(Error::bad_input(
                        input_name,
                        format!("{place}--digits {d}: the recording has no '{d}_*' columns (it has {in_recording})"),
                    ));
                }
            }
            links.digits.keys().copied().filter(|k| named.contains(k)).collect()
        }
        None => {
            for r in recorded {
                if !links.digits.contains_key(r) {
                    return Err(Error::bad_input(
                        links_name,
                        format!(
                            "the links file has no digit '{r}', which the recording {} has (links: {in_links}; recording: {in_recording}): calibrate it, or name the digits to track with --digits",
                            input_name.display()
                        ),
                    ));
                }
            }
            for name in links.digits.keys() {
                if !recorded.contains(name) {
                    return Err(Error::bad_input(
                        input_name,
                        format!(
                            "{place}the links file has digit '{name}' but the recording has no '{name}_*' columns (name the digits to track with --digits)"
                        ),
                    ));
                }
            }
            links.digits.keys().copied().collect()
        }
    };
    let failed: Vec<String> = names.iter().flat_map(|d| failed_checks(*d, &links.digits[d])).collect();
    let mut warnings = Vec::new();
    if !failed.is_empty() {
        if !policy.allow_failed_checks {
            return Err(Error::bad_input(
                links_name,
                format!(
                    "the calibration's checks failed ({}): these links are not determined by the recordings; recalibrate, or pass --allow-failed-checks to track with them anyway",
                    failed.join("; ")
                ),
            ));
        }
        warnings.push(format!(
            "warning: {}: tracking with links whose calibration checks failed (--allow-failed-checks): {}",
            links_name.display(),
            failed.join("; ")
        ));
    }
    Ok((names, warnings))
}
