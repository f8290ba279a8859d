//! The study's per-quantity vocabulary (docs/protocol.md §4, docs/formats.md §7): the six
//! evaluated quantities ([`Metric`]), a value per quantity ([`PerMetric`]), the compared
//! methods ([`Method`]) and their MAEs and percent changes ([`MaeByMethod`],
//! [`PctByMethod`]), one value per scored digit ([`ByDigit`]). The scoring, the statistics
//! and the summary all build on these nouns.

use crate::model::Digit;
use serde::{Deserialize, Serialize};

/// Values that may be NaN: written as `null`, `null` read as NaN (a number, or each
/// entry of an interval).
pub trait NanNull: Sized + Copy {
    fn serialize_nan_null<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error>;
    fn deserialize_nan_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
}

impl NanNull for f64 {
    fn serialize_nan_null<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.is_finite() {
            s.serialize_f64(*self)
        } else {
            s.serialize_none()
        }
    }
    fn deserialize_nan_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

impl NanNull for [f64; 2] {
    fn serialize_nan_null<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.map(|x| x.is_finite().then_some(x)).serialize(s)
    }
    fn deserialize_nan_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
        Ok(<[Option<f64>; 2]>::deserialize(d)?.map(|x| x.unwrap_or(f64::NAN)))
    }
}

/// Serde glue for [`NanNull`] fields (`#[serde(with = "nan_null")]`).
pub(crate) mod nan_null {
    use super::NanNull;
    pub fn serialize<T: NanNull, S: serde::Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
        v.serialize_nan_null(s)
    }
    pub fn deserialize<'de, T: NanNull, D: serde::Deserializer<'de>>(d: D) -> Result<T, D::Error> {
        T::deserialize_nan_null(d)
    }
}

/// One of the six evaluated quantities of docs/protocol.md §4, in Table II's column order.
/// serde writes and reads its key ([`Metric::key`]); it orders by that key (not in
/// declaration order), so a map keyed by `Metric` is written as one keyed by the name was.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Metric {
    #[serde(rename = "thumb_mcp_deg")]
    ThumbMcp,
    #[serde(rename = "thumb_ip_deg")]
    ThumbIp,
    #[serde(rename = "thumb_tip_mm")]
    ThumbTip,
    #[serde(rename = "index_mcp_deg")]
    IndexMcp,
    #[serde(rename = "index_pip_deg")]
    IndexPip,
    #[serde(rename = "index_tip_mm")]
    IndexTip,
}

impl Ord for Metric {
    fn cmp(&self, other: &Metric) -> std::cmp::Ordering {
        self.key().cmp(other.key())
    }
}

impl PartialOrd for Metric {
    fn partial_cmp(&self, other: &Metric) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

impl Metric {
    /// All six, in Table II's order.
    pub const ALL: [Metric; 6] =
        [Metric::ThumbMcp, Metric::ThumbIp, Metric::ThumbTip, Metric::IndexMcp, Metric::IndexPip, Metric::IndexTip];

    /// The JSON key (`thumb_mcp_deg` …), docs/formats.md §7.
    pub fn key(self) -> &'static str {
        match self {
            Metric::ThumbMcp => "thumb_mcp_deg",
            Metric::ThumbIp => "thumb_ip_deg",
            Metric::ThumbTip => "thumb_tip_mm",
            Metric::IndexMcp => "index_mcp_deg",
            Metric::IndexPip => "index_pip_deg",
            Metric::IndexTip => "index_tip_mm",
        }
    }
    /// The digit it is scored on: thumb or index.
    pub fn digit(self) -> Digit {
        match self {
            Metric::ThumbMcp | Metric::ThumbIp | Metric::ThumbTip => Digit::Thumb,
            _ => Digit::Index,
        }
    }
    /// The joint or tip label as the paper writes it: `MCP`, `IP`, `PIP`, `Tip`.
    pub fn part(self) -> &'static str {
        match self {
            Metric::ThumbMcp | Metric::IndexMcp => "MCP",
            Metric::ThumbIp => "IP",
            Metric::IndexPip => "PIP",
            Metric::ThumbTip | Metric::IndexTip => "Tip",
        }
    }
    /// `"Thumb MCP"` …
    pub fn label(self) -> String {
        let d = if self.digit() == Digit::Thumb { "Thumb" } else { "Index" };
        format!("{d} {}", self.part())
    }
    /// Unit of its MAE: `"deg"` for joints, `"mm"` for fingertips.
    pub fn unit(self) -> &'static str {
        if self.is_tip() {
            "mm"
        } else {
            "deg"
        }
    }
    /// Whether it is a fingertip position error.
    pub fn is_tip(self) -> bool {
        matches!(self, Metric::ThumbTip | Metric::IndexTip)
    }
}

/// The largest increase `to − from` over the six quantities (° or mm; positive = `to`
/// worse) and the quantity it is in (the first on ties).
pub fn worst_increase(from: &Metrics, to: &Metrics) -> (f64, Metric) {
    Metric::ALL.into_iter().map(|k| (to.get(k) - from.get(k), k)).fold((f64::NEG_INFINITY, Metric::ALL[0]), |w, x| {
        if x.0 > w.0 {
            x
        } else {
            w
        }
    })
}

/// A value per evaluated quantity, keyed as in docs/formats.md §7: MAEs (deg, mm) and
/// percent changes (%) as [`Metrics`] (`PerMetric<f64>`), 95 % intervals as
/// `PerMetric<[f64; 2]>`. Non-finite values are written as `null` and read back as NaN.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, bound(serialize = "T: NanNull", deserialize = "T: NanNull"))]
pub struct PerMetric<T> {
    #[serde(with = "nan_null")]
    pub thumb_mcp_deg: T,
    #[serde(with = "nan_null")]
    pub thumb_ip_deg: T,
    #[serde(with = "nan_null")]
    pub thumb_tip_mm: T,
    #[serde(with = "nan_null")]
    pub index_mcp_deg: T,
    #[serde(with = "nan_null")]
    pub index_pip_deg: T,
    #[serde(with = "nan_null")]
    pub index_tip_mm: T,
}

/// MAEs or percent changes per quantity.
pub type Metrics = PerMetric<f64>;

impl<T: Copy> PerMetric<T> {
    /// Build from a function of the metric.
    pub fn from_fn(mut f: impl FnMut(Metric) -> T) -> PerMetric<T> {
        PerMetric {
            thumb_mcp_deg: f(Metric::ThumbMcp),
            thumb_ip_deg: f(Metric::ThumbIp),
            thumb_tip_mm: f(Metric::ThumbTip),
            index_mcp_deg: f(Metric::IndexMcp),
            index_pip_deg: f(Metric::IndexPip),
            index_tip_mm: f(Metric::IndexTip),
        }
    }
    /// The value of `m`.
    pub fn get(&self, m: Metric) -> T {
        match m {
            Metric::ThumbMcp => self.thumb_mcp_deg,
            Metric::ThumbIp => self.thumb_ip_deg,
            Metric::ThumbTip => self.thumb_tip_mm,
            Metric::IndexMcp => self.index_mcp_deg,
            Metric::IndexPip => self.index_pip_deg,
            Metric::IndexTip => self.index_tip_mm,
        }
    }
    /// The six values in Table II's order.
    pub fn values(&self) -> [T; 6] {
        Metric::ALL.map(|m| self.get(m))
    }
}

impl PerMetric<f64> {
    /// Percent change relative to a baseline, per metric:
    /// `100·(MAE_uncal − MAE_method)/MAE_uncal` (%) (docs/protocol.md §4); positive = better.
    /// NaN where the baseline is zero or not finite.
    pub fn pct_change(uncalibrated: &Metrics, method: &Metrics) -> Metrics {
        Metrics::from_fn(|m| pct_change(uncalibrated.get(m), method.get(m)))
    }
    /// The arithmetic mean over `items` per metric (NaN for none).
    pub fn mean<'a>(items: impl IntoIterator<Item = &'a Metrics> + Clone) -> Metrics {
        Metrics::from_fn(|m| mean(items.clone().into_iter().map(|x| x.get(m))))
    }
}

/// `100·(uncal − method)/uncal` (%); NaN when `uncal` is zero or either is not finite.
pub fn pct_change(uncal: f64, method: f64) -> f64 {
    if uncal != 0.0 && uncal.is_finite() && method.is_finite() {
        100.0 * (uncal - method) / uncal
    } else {
        f64::NAN
    }
}

/// Arithmetic mean (NaN for no values).
pub fn mean(values: impl IntoIterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in values {
        s += v;
        n += 1;
    }
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// A calibration method compared in the study (docs/protocol.md §4). serde writes and
/// reads its key ([`Method::key`]); it orders by that key (not in declaration order), so a
/// map keyed by `Method` is written as one keyed by the name was.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The nominal virtual links, unchanged.
    Uncalibrated,
    /// Calibrated with all weights 1.
    Even,
    /// Calibrated with the cohort-mean optimal weights (in-sample).
    Optimal,
    /// Calibrated with the mean of the other subjects' optimal weights.
    Loso,
    /// Beyond the paper: the optimal-weight calibration, with v1 followed online from the
    /// redundant sensors over the donning's trials (`crate::adapt`).
    Adaptive,
}

impl Method {
    /// All five, in report order.
    pub const ALL: [Method; 5] = [Method::Uncalibrated, Method::Even, Method::Optimal, Method::Loso, Method::Adaptive];
    /// The calibrated ones (the percent-change columns).
    pub const CALIBRATED: [Method; 4] = [Method::Even, Method::Optimal, Method::Loso, Method::Adaptive];
    /// JSON key.
    pub fn key(self) -> &'static str {
        match self {
            Method::Uncalibrated => "uncalibrated",
            Method::Even => "even",
            Method::Optimal => "optimal",
            Method::Loso => "loso",
            Method::Adaptive => "adaptive",
        }
    }
    /// Label in tables and legends (the paper's "Even", "Opt.").
    pub fn label(self) -> &'static str {
        match self {
            Method::Uncalibrated => "Uncalibrated",
            Method::Even => "Even",
            Method::Optimal => "Opt.",
            Method::Loso => "LOSO",
            Method::Adaptive => "Adaptive",
        }
    }
}

impl Ord for Method {
    fn cmp(&self, other: &Method) -> std::cmp::Ordering {
        self.key().cmp(other.key())
    }
}

impl PartialOrd for Method {
    fn partial_cmp(&self, other: &Method) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

/// MAEs per method: `mae.{uncalibrated, even, optimal, loso, adaptive}`.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaeByMethod {
    pub uncalibrated: Metrics,
    pub even: Metrics,
    pub optimal: Metrics,
    pub loso: Metrics,
    pub adaptive: Metrics,
}

impl MaeByMethod {
    /// The MAEs of `m`.
    pub fn get(&self, m: Method) -> &Metrics {
        match m {
            Method::Uncalibrated => &self.uncalibrated,
            Method::Even => &self.even,
            Method::Optimal => &self.optimal,
            Method::Loso => &self.loso,
            Method::Adaptive => &self.adaptive,
        }
    }
    /// The MAEs of `m`, to fill.
    pub fn get_mut(&mut self, m: Method) -> &mut Metrics {
        match m {
            Method::Uncalibrated => &mut self.uncalibrated,
            Method::Even => &mut self.even,
            Method::Optimal => &mut self.optimal,
            Method::Loso => &mut self.loso,
            Method::Adaptive => &mut self.adaptive,
        }
    }
    /// Percent changes of the calibrated methods against the uncalibrated MAEs.
    pub fn pct_change(&self) -> PctByMethod {
        PctByMethod {
            even: Metrics::pct_change(&self.uncalibrated, &self.even),
            optimal: Metrics::pct_change(&self.uncalibrated, &self.optimal),
            loso: Metrics::pct_change(&self.uncalibrated, &self.loso),
            adaptive: Metrics::pct_change(&self.uncalibrated, &self.adaptive),
        }
    }
}

/// Percent changes per calibrated method: `pct_change.{even, optimal, loso, adaptive}` (%).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PctByMethod {
    pub even: Metrics,
    pub optimal: Metrics,
    pub loso: Metrics,
    pub adaptive: Metrics,
}

impl PctByMethod {
    /// The percent changes of `m`; `None` for [`Method::Uncalibrated`].
    pub fn get(&self, m: Method) -> Option<&Metrics> {
        match m {
            Method::Uncalibrated => None,
            Method::Even => Some(&self.even),
            Method::Optimal => Some(&self.optimal),
            Method::Loso => Some(&self.loso),
            Method::Adaptive => Some(&self.adaptive),
        }
    }
}

/// One value per scored digit: `{thumb, index}`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct ByDigit<T> {
    pub thumb: T,
    pub index: T,
}

impl<T> ByDigit<T> {
    /// The value of `digit`: the thumb's, else (a finger) the index's.
    pub fn get(&self, digit: Digit) -> &T {
        match digit {
            Digit::Thumb => &self.thumb,
            Digit::Index | Digit::Middle => &self.index,
        }
    }
    /// `(Digit::Thumb, &thumb), (Digit::Index, &index)`.
    pub fn iter(&self) -> [(Digit, &T); 2] {
        [(Digit::Thumb, &self.thumb), (Digit::Index, &self.index)]
    }
}
