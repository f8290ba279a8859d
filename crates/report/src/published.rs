//! The paper's published numbers (`pipelines/paper-published.toml`): Table II and the
//! averages its text states, read at report time and shown beside exocal's own numbers.
//! External facts, never golden values.

use crate::error::{Error, Result};
use crate::study::metrics::Metrics;
use crate::study::summary::Summary;
use serde::Deserialize;
use std::path::Path;

/// One row of the published Table II.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PublishedRow {
    /// Subject id (`S1` …); absent for the Avg row.
    #[serde(default)]
    pub id: String,
    pub hand_length_cm: f64,
    pub hand_width_cm: f64,
    /// Percent change with even weights (%).
    pub even: Metrics,
    /// Percent change with optimal weights (%).
    pub optimal: Metrics,
}

/// The published Table II.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PublishedTable2 {
    pub subjects: Vec<PublishedRow>,
    pub avg: PublishedRow,
}

/// A number the paper's text states, with the summary values it compares to.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Claim {
    pub what: String,
    pub paper: f64,
    pub unit: String,
    pub quote: String,
    #[serde(default)]
    pub note: String,
    /// JSON pointers into the summary; ours is their mean.
    pub ours: Vec<String>,
}

/// The whole file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Published {
    pub source: String,
    pub table2: PublishedTable2,
    #[serde(default)]
    pub claims: Vec<Claim>,
    /// What the paper's text says its figures show, for the report's readings.
    #[serde(default)]
    pub figures: PublishedFigures,
}

impl Published {
    /// The mean hand length of the published Table II's subject rows \[cm\] (NaN without rows).
    pub fn mean_row_hand_length_cm(&self) -> f64 {
        let rows = &self.table2.subjects;
        rows.iter().map(|r| r.hand_length_cm).sum::<f64>() / rows.len() as f64
    }
}

/// What the paper's text says its figures show (quoted in `pipelines/paper-published.toml`),
/// which [`super::reading`] sets beside what ours show.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PublishedFigures {
    /// Fig. 4: the links the paper names strongest, the largest deviation it states for
    /// them [mm] at `fig4_perturbation_pct`, and the bound it states for the distal links [mm].
    #[serde(default)]
    pub fig4_strongest: Vec<String>,
    #[serde(default)]
    pub fig4_strongest_up_to_mm: f64,
    #[serde(default)]
    pub fig4_perturbation_pct: f64,
    #[serde(default)]
    pub fig4_distal: Vec<String>,
    #[serde(default)]
    pub fig4_distal_below_mm: f64,
    /// Fig. 6: the weights the paper names highest on average, per digit (w1 …).
    #[serde(default)]
    pub fig6_thumb_highest: Vec<String>,
    #[serde(default)]
    pub fig6_index_highest: Vec<String>,
}

impl Published {
    /// Read the file; errors name it and the key.
    pub fn load(path: &Path) -> Result<Published> {
        let p: Published = crate::files::load_toml(path)?;
        for c in &p.claims {
            if c.ours.is_empty() {
                return Err(Error::bad_input(
                    path,
                    format!("claim \"{}\": `ours` is empty, expected JSON pointers into the summary", c.what),
                ));
            }
        }
        Ok(p)
    }

    /// The published row of subject `id`.
    pub fn row(&self, id: &str) -> Option<&PublishedRow> {
        self.table2.subjects.iter().find(|r| r.id == id)
    }
}

impl Claim {
    /// Our value: the mean of the summary numbers its pointers name; an error names the
    /// pointer that does not lead to a number.
    pub fn ours(&self, summary: &Summary, published: &Path) -> Result<f64> {
        let value = serde_json::to_value(summary).map_err(|e| Error::internal(format!("summary to JSON: {e}")))?;
        let mut sum = 0.0;
        for p in &self.ours {
            match value.pointer(p) {
                Some(serde_json::Value::Number(n)) => sum += n.as_f64().unwrap_or(f64::NAN),
                Some(serde_json::Value::Null) => sum += f64::NAN,
                _ => {
                    return Err(Error::bad_input(
                        published,
                        format!("claim \"{}\": pointer {p} does not name a number of the summary", self.what),
                    ))
                }
            }
        }
        Ok(sum / self.ours.len() as f64)
    }
}
