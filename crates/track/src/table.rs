//! Tracking a recording held in memory into columns of values ([`track_table`], the Python
//! package's `track`), the numbers `exocal track` prints (docs/formats.md §7).

use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::links::LinksFile;
use crate::formats::recording::ExoRecording;
use crate::model::fast::{self, Block, Values, LANES};
use crate::model::Digit;
use crate::row::{digit_columns, DigitRow};
use crate::select::{select_digits, DigitPolicy};
use rayon::prelude::*;

/// Tracked columns in memory: the names of `exocal track`'s output columns (`time_s`,
/// then per digit [`digit_columns`]) and one vector of values per column, the numbers
/// `exocal track` prints (degrees, mm; `<d>_closed` as 1 or 0).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackTable {
    pub columns: Vec<String>,
    pub values: Vec<Vec<f64>>,
    /// Rows in which some digit's linkage did not close.
    pub rows_not_closed: usize,
    /// A notice about ignored input columns or untracked digits, if any.
    pub notice: Option<String>,
    /// Warnings of the digit policy (links whose checks failed, `allow_failed_checks`).
    pub warnings: Vec<String>,
}

/// Rows per parallel task of [`track_table`].
const TABLE_CHUNK_ROWS: usize = 8192;

/// [`crate::track_stream`] for a recording held in memory (the Python package's `track`): every
/// digit of the links file through the four-lane kernel, chunks of rows in parallel on
/// the rayon pool and gathered in row order, so the values are those of `exocal track`
/// without `--adapt`, bit for bit, whatever the thread count. The digits are chosen as
/// `exocal track` chooses them ([`select_digits`] under `policy`).
pub fn track_table(
    device: &Device,
    links: &LinksFile,
    rec: &ExoRecording,
    policy: &DigitPolicy<'_>,
) -> Result<TrackTable> {
    let recorded: Vec<Digit> = rec.digits.keys().copied().collect();
    let (names, warnings) = select_digits(links, &recorded, &rec.path, "", policy)?;
    let mut table =
        TrackTable { columns: vec!["time_s".into()], values: vec![rec.time_s.clone()], warnings, ..Default::default() };
    let mut open = vec![false; rec.len()];
    for name in names {
        let dl = &links.digits[&name];
        let model = device.digit(name)?;
        let sensors = rec.digits.get(&model.digit).ok_or_else(|| {
            Error::bad_input(
                &rec.path,
                format!("the links file has digit '{name}' but the recording has no '{name}_*' columns"),
            )
        })?;
        let values = Values::new(model, &dl.links_mm, dl.segments_mm[1]);
        let names = digit_columns(model);
        let chunks: Vec<Vec<Vec<f64>>> = sensors
            .par_chunks(TABLE_CHUNK_ROWS)
            .map(|chunk| {
                let mut cols: Vec<Vec<f64>> = names.iter().map(|_| Vec::with_capacity(chunk.len())).collect();
                for block in chunk.chunks(LANES) {
                    let p = fast::pose(&values, &Block::from_sensors(model, block));
                    for (l, s) in block.iter().enumerate() {
                        let row = DigitRow::of_lane(model, &dl.segments_mm, s, &p, l).values();
                        for (c, v) in cols.iter_mut().zip(row) {
                            c.push(v);
                        }
                    }
                }
                cols
            })
            .collect();
        let mut cols: Vec<Vec<f64>> = names.iter().map(|_| Vec::with_capacity(rec.len())).collect();
        for chunk in chunks {
            for (c, part) in cols.iter_mut().zip(chunk) {
                c.extend_from_slice(&part);
            }
        }
        for (o, &closed) in open.iter_mut().zip(cols.last().expect("the closure column")) {
            *o |= closed == 0.0;
        }
        table.columns.extend(names);
        table.values.extend(cols);
    }
    table.rows_not_closed = open.iter().filter(|&&o| o).count();
    let untracked: Vec<&str> = recorded
        .into_iter()
        .filter(|d| !table.columns.iter().any(|c| c == &format!("{d}_closed")))
        .map(Digit::as_str)
        .collect();
    table.notice = (!untracked.is_empty()).then(|| {
        format!(
            "notice: {}: digit(s) {} recorded but not named by digits: not tracked",
            rec.path.display(),
            untracked.join(", ")
        )
    });
    Ok(table)
}
