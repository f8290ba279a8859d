//! What the study can claim about its comparisons: per metric, the per-subject
//! paired differences of two methods' MAEs with a seeded subject-bootstrap 95 % confidence
//! interval of their mean, the exact two-sided sign test and the Wilcoxon signed-rank test;
//! and a subject-bootstrap 95 % interval on every Avg-row cell of Table II (the percent
//! change of the cohort-mean MAEs).
//!
//! Conventions:
//! - A difference `a − b` is per subject `MAE_a − MAE_b` (deg or mm); negative means
//!   method `a` tracks better. Comparisons: `opt-even` (Optimal − Even), `loso-opt`
//!   (LOSO − Optimal), `loso-even` (LOSO − Even), `adaptive-opt` (Adaptive − Optimal);
//!   [`ComparisonKind::ALL`] is the list, so a new method adds a variant there.
//! - Bootstrap: `resamples` resamples of the subjects with replacement (percentile
//!   interval, linear interpolation between order statistics, the 2.5 % and 97.5 %
//!   quantiles). Each interval has its own ChaCha8 stream,
//!   `ChaCha8Rng::seed_from_u64(seed)` on stream `u64(sha256("statistics/<what>")[..8])`,
//!   so an interval depends only on the seed, its name and the data — not on which other
//!   intervals are computed or in what order.
//! - Sign test: exact two-sided binomial test of the signs, zero differences dropped:
//!   `p = min(1, 2·P(X ≤ min(k, n−k)))`, `X ~ Bin(n, ½)`.
//! - Wilcoxon signed-rank: zero differences dropped (Wilcoxon's convention), tied |d|
//!   given their mean rank; statistic `W+` = sum of the ranks of the positive
//!   differences. For n ≤ [`WILCOXON_EXACT_MAX_N`] the p-value is exact: the permutation
//!   distribution of `W+` over the 2ⁿ sign assignments of the observed ranks (with ties
//!   too), `p = min(1, 2·min(P(W+ ≤ w), P(W+ ≥ w)))`. Above, the normal approximation
//!   with the tie-corrected variance and a continuity correction of ½.
//!
//! `n` of an entry is the number of subjects; the tests use the non-zero differences only.

use super::metrics::{MaeByMethod, Method, Metric, Metrics, PerMetric};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Largest number of non-zero differences for which the Wilcoxon p-value is exact.
pub const WILCOXON_EXACT_MAX_N: usize = 50;

/// A paired comparison reported: two methods `a` and `b`, the difference `a − b`. serde
/// writes and reads its key ([`ComparisonKind::key`]: `"opt-even"` …).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ComparisonKind {
    /// Optimal − Even.
    #[serde(rename = "opt-even")]
    OptEven,
    /// LOSO − Optimal.
    #[serde(rename = "loso-opt")]
    LosoOpt,
    /// LOSO − Even.
    #[serde(rename = "loso-even")]
    LosoEven,
    /// Beyond the paper: the slippage-following tracker against the static Opt. links.
    #[serde(rename = "adaptive-opt")]
    AdaptiveOpt,
}

impl ComparisonKind {
    /// All four, in report order.
    pub const ALL: [ComparisonKind; 4] =
        [ComparisonKind::OptEven, ComparisonKind::LosoOpt, ComparisonKind::LosoEven, ComparisonKind::AdaptiveOpt];
    /// The JSON key, also the name of its random streams (`<key>/<metric key>`).
    pub fn key(self) -> &'static str {
        match self {
            ComparisonKind::OptEven => "opt-even",
            ComparisonKind::LosoOpt => "loso-opt",
            ComparisonKind::LosoEven => "loso-even",
            ComparisonKind::AdaptiveOpt => "adaptive-opt",
        }
    }
    /// The two halves of the key, `("opt", "even")` …: the short names of `a` and `b`.
    pub fn side_keys(self) -> (&'static str, &'static str) {
        match self {
            ComparisonKind::OptEven => ("opt", "even"),
            ComparisonKind::LosoOpt => ("loso", "opt"),
            ComparisonKind::LosoEven => ("loso", "even"),
            ComparisonKind::AdaptiveOpt => ("adaptive", "opt"),
        }
    }
    /// The two methods `(a, b)`: the difference is `a − b`.
    pub fn sides(self) -> (Method, Method) {
        match self {
            ComparisonKind::OptEven => (Method::Optimal, Method::Even),
            ComparisonKind::LosoOpt => (Method::Loso, Method::Optimal),
            ComparisonKind::LosoEven => (Method::Loso, Method::Even),
            ComparisonKind::AdaptiveOpt => (Method::Adaptive, Method::Optimal),
        }
    }
}

impl std::fmt::Display for ComparisonKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

/// A paired difference over the subjects: its mean, the bootstrap interval of the mean
/// and the two tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairedTest {
    /// Mean over subjects of the differences (deg | mm).
    pub mean_diff: f64,
    /// Subject-bootstrap 95 % interval of the mean difference.
    pub ci95: [f64; 2],
    /// Exact two-sided sign test.
    pub sign_test_p: f64,
    /// Wilcoxon signed-rank test, two-sided (exact for small n).
    pub wilcoxon_p: f64,
    /// Subjects.
    pub n: usize,
}

impl PairedTest {
    /// From the per-subject differences `diffs` (subject order), the interval drawn from
    /// the stream `name` of `seed`.
    pub fn of(seed: u64, resamples: usize, name: &str, diffs: &[f64]) -> PairedTest {
        let n = diffs.len();
        PairedTest {
            mean_diff: if n == 0 { f64::NAN } else { diffs.iter().sum::<f64>() / n as f64 },
            ci95: bootstrap_ci(seed, name, n, resamples, |idx| mean_at(diffs, idx)),
            sign_test_p: sign_test_p(diffs),
            wilcoxon_p: wilcoxon_p(diffs),
            n,
        }
    }
}

/// One comparison on one metric (`reports/summary.json` → `statistics[]`; the field names
/// are a contract other tools read).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Comparison {
    /// `"opt-even"`, `"loso-opt"`, `"loso-even"` or `"adaptive-opt"`.
    pub comparison: ComparisonKind,
    /// `<digit>_<joint>_deg` or `<digit>_tip_mm`.
    pub metric: Metric,
    /// Mean over subjects of `MAE_a − MAE_b` (deg | mm).
    pub mean_diff: f64,
    /// Subject-bootstrap 95 % interval of the mean difference.
    pub ci95: [f64; 2],
    /// Exact two-sided sign test.
    pub sign_test_p: f64,
    /// Wilcoxon signed-rank test, two-sided (exact for small n).
    pub wilcoxon_p: f64,
    /// Subjects.
    pub n: usize,
}

impl Comparison {
    /// Whether the difference is resolved: the 95 % interval excludes zero **and** the
    /// Wilcoxon signed-rank test agrees (p < 0.05). Otherwise the two methods tie. Both
    /// are asked because with a handful of subjects the percentile bootstrap is narrow (it
    /// has no t quantile), while the exact rank test cannot go below p = 2/2ⁿ.
    pub fn resolved(&self) -> bool {
        resolved(self.ci95, self.wilcoxon_p)
    }
}

/// The rule of [`Comparison::resolved`] on an interval and a Wilcoxon p.
pub fn resolved(ci95: [f64; 2], wilcoxon_p: f64) -> bool {
    (ci95[0] > 0.0 || ci95[1] < 0.0) && wilcoxon_p < 0.05
}

/// Subject-bootstrap 95 % intervals of the Table II Avg row (%), per calibrated method.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AvgRowCi {
    pub even: PerMetric<[f64; 2]>,
    pub optimal: PerMetric<[f64; 2]>,
    pub loso: PerMetric<[f64; 2]>,
}

impl AvgRowCi {
    /// The intervals of `m`; `None` for [`Method::Uncalibrated`].
    pub fn get(&self, m: Method) -> Option<&PerMetric<[f64; 2]>> {
        match m {
            Method::Uncalibrated | Method::Adaptive => None,
            Method::Even => Some(&self.even),
            Method::Optimal => Some(&self.optimal),
            Method::Loso => Some(&self.loso),
        }
    }
}

/// The ChaCha stream of a named interval.
fn stream(name: &str) -> u64 {
    crate::seeds::stream_of(&format!("statistics/{name}"))
}

/// The `q`-quantile (0 ≤ q ≤ 1) of sorted values, linear between order statistics
/// (Hyndman–Fan type 7, NumPy's default); NaN for none.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = q.clamp(0.0, 1.0) * (n - 1) as f64;
            let lo = h.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// Percentile 95 % interval of `stat` over `resamples` subject resamples of `n` subjects
/// (indices drawn with replacement from the stream `name` of `seed`). Resamples whose
/// statistic is not finite are left out; NaN bounds when none is finite or `n` is 0.
pub fn bootstrap_ci(
    seed: u64,
    name: &str,
    n: usize,
    resamples: usize,
    mut stat: impl FnMut(&[usize]) -> f64,
) -> [f64; 2] {
    if n == 0 || resamples == 0 {
        return [f64::NAN; 2];
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream(name));
    let mut idx = vec![0usize; n];
    let mut values = Vec::with_capacity(resamples);
    for _ in 0..resamples {
        for i in idx.iter_mut() {
            *i = rng.random_range(0..n);
        }
        let v = stat(&idx);
        if v.is_finite() {
            values.push(v);
        }
    }
    values.sort_by(f64::total_cmp);
    [quantile_sorted(&values, 0.025), quantile_sorted(&values, 0.975)]
}

/// ln C(n, k).
fn ln_choose(n: usize, k: usize) -> f64 {
    let k = k.min(n - k);
    (0..k).map(|i| ((n - i) as f64).ln() - ((i + 1) as f64).ln()).sum()
}

/// A paired difference no larger than this (deg | mm) is a zero for the sign and Wilcoxon
/// tests: two methods that give the same estimate differ only by rounding (~1e-15), and
/// counting its sign would let any change of rounding flip a p-value.
pub const ZERO_DIFF: f64 = 1e-9;

/// Exact two-sided sign test of the non-zero values of `diffs` (NaN ignored); 1 when
/// every difference is zero.
pub fn sign_test_p(diffs: &[f64]) -> f64 {
    let pos = diffs.iter().filter(|&&d| d > ZERO_DIFF).count();
    let neg = diffs.iter().filter(|&&d| d < -ZERO_DIFF).count();
    let n = pos + neg;
    if n == 0 {
        return 1.0;
    }
    let k = pos.min(neg);
    let tail: f64 = (0..=k).map(|i| (ln_choose(n, i) - n as f64 * std::f64::consts::LN_2).exp()).sum();
    (2.0 * tail).min(1.0)
}

/// Ranks 1..n of `v` (ties get their mean rank).
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        let mean_rank = 0.5 * ((i + 1) + (j + 1)) as f64;
        for &o in &order[i..=j] {
            r[o] = mean_rank;
        }
        i = j + 1;
    }
    r
}

/// Wilcoxon signed-rank test, two-sided, of the non-zero values of `diffs` (NaN
/// ignored); 1 when every difference is zero. See the module text for the method.
pub fn wilcoxon_p(diffs: &[f64]) -> f64 {
    let d: Vec<f64> = diffs.iter().copied().filter(|x| x.is_finite() && x.abs() > ZERO_DIFF).collect();
    let n = d.len();
    if n == 0 {
        return 1.0;
    }
    let abs: Vec<f64> = d.iter().map(|x| x.abs()).collect();
    let r = ranks(&abs);
    let w_plus: f64 = d.iter().zip(&r).filter(|(x, _)| **x > 0.0).map(|(_, r)| r).sum();
    if n <= WILCOXON_EXACT_MAX_N {
        // Ranks are multiples of ½: count sign assignments by doubled rank sums.
        let twice: Vec<usize> = r.iter().map(|x| (2.0 * x).round() as usize).collect();
        let total: usize = twice.iter().sum();
        let mut count = vec![0f64; total + 1];
        count[0] = 1.0;
        let mut reach = 0;
        for &t in &twice {
            for s in (0..=reach).rev() {
                if count[s] > 0.0 {
                    count[s + t] += count[s];
                }
            }
            reach += t;
        }
        let all = 2f64.powi(n as i32);
        let w = (2.0 * w_plus).round() as usize;
        let le: f64 = count[..=w].iter().sum::<f64>() / all;
        let ge: f64 = count[w..].iter().sum::<f64>() / all;
        (2.0 * le.min(ge)).min(1.0)
    } else {
        let nf = n as f64;
        let mean = nf * (nf + 1.0) / 4.0;
        // Tie correction: Σ(t³ − t)/48 over groups of tied |d|.
        let mut sorted = abs.clone();
        sorted.sort_by(f64::total_cmp);
        let mut tie = 0.0;
        let mut i = 0;
        while i < n {
            let mut j = i;
            while j + 1 < n && sorted[j + 1] == sorted[i] {
                j += 1;
            }
            let t = (j - i + 1) as f64;
            tie += t * t * t - t;
            i = j + 1;
        }
        let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - tie / 48.0;
        if var <= 0.0 {
            return 1.0;
        }
        let z = ((w_plus - mean).abs() - 0.5).max(0.0) / var.sqrt();
        (2.0 * normal_sf(z)).min(1.0)
    }
}

/// Upper tail of the standard normal, `P(Z > z)` (erfc by a Chebyshev fit, |error| < 1.2e-7).
pub fn normal_sf(z: f64) -> f64 {
    0.5 * erfc(z / std::f64::consts::SQRT_2)
}

/// Complementary error function (Numerical Recipes `erfcc`, fractional error < 1.2e-7).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.26551223
            + t * (1.00002368
                + t * (0.37409196
                    + t * (0.09678418
                        + t * (-0.18628806
                            + t * (0.27886807
                                + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// Mean of `v` at the indices `idx`.
fn mean_at(v: &[f64], idx: &[usize]) -> f64 {
    idx.iter().map(|&i| v[i]).sum::<f64>() / idx.len() as f64
}

/// One comparison of one metric from the per-subject differences `diffs` (subject order),
/// its interval from the stream `<comparison key>/<metric key>`.
pub fn compare(seed: u64, resamples: usize, comparison: ComparisonKind, metric: Metric, diffs: &[f64]) -> Comparison {
    let t = PairedTest::of(seed, resamples, &format!("{}/{}", comparison.key(), metric.key()), diffs);
    Comparison {
        comparison,
        metric,
        mean_diff: t.mean_diff,
        ci95: t.ci95,
        sign_test_p: t.sign_test_p,
        wilcoxon_p: t.wilcoxon_p,
        n: t.n,
    }
}

/// Every comparison of [`ComparisonKind::ALL`] on every metric, from the per-subject MAEs
/// (comparison-major, metrics in Table II's order).
pub fn comparisons(seed: u64, resamples: usize, maes: &[&MaeByMethod]) -> Vec<Comparison> {
    let mut out = Vec::new();
    for kind in ComparisonKind::ALL {
        let (a, b) = kind.sides();
        for m in Metric::ALL {
            let diffs: Vec<f64> = maes.iter().map(|x| x.get(a).get(m) - x.get(b).get(m)).collect();
            out.push(compare(seed, resamples, kind, m, &diffs));
        }
    }
    out
}

/// Subject-bootstrap 95 % intervals of the Avg-row cells: per resample, the percent
/// change of the resampled cohort-mean MAEs, `100·(mean uncal − mean method)/mean uncal`.
pub fn avg_row_ci(seed: u64, resamples: usize, maes: &[&MaeByMethod]) -> AvgRowCi {
    let n = maes.len();
    let cell = |method: Method| {
        PerMetric::from_fn(|m| {
            let name = format!("avg/{}/{}", method.key(), m.key());
            bootstrap_ci(seed, &name, n, resamples, |idx| {
                let u = mean_at(&maes.iter().map(|x| x.uncalibrated.get(m)).collect::<Vec<_>>(), idx);
                let v = mean_at(&maes.iter().map(|x| x.get(method).get(m)).collect::<Vec<_>>(), idx);
                super::metrics::pct_change(u, v)
            })
        })
    };
    AvgRowCi { even: cell(Method::Even), optimal: cell(Method::Optimal), loso: cell(Method::Loso) }
}

/// `Metrics` of per-subject differences `a − b` (one subject) — for tables.
pub fn diff(a: &Metrics, b: &Metrics) -> Metrics {
    Metrics::from_fn(|m| a.get(m) - b.get(m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_noise_is_a_zero_difference() {
        // Two methods with the same estimates differ by ~1e-15: every test says "no difference".
        let noise = [1.2e-15, -3.0e-16, 8.0e-16, 2.0e-15, -1.0e-15, 4.0e-16, 6.0e-16];
        assert_eq!(sign_test_p(&noise), 1.0);
        assert_eq!(wilcoxon_p(&noise), 1.0);
        // A real difference among them still counts.
        let mut d = noise;
        d[0] = 0.3;
        assert_eq!(sign_test_p(&d), 1.0, "one non-zero difference: p = 1 (two-sided, n = 1)");
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    // Sign test by hand: n non-zero differences, k of the rarer sign,
    // p = 2·Σ_{i≤k} C(n, i)/2ⁿ.
    #[test]
    fn sign_test_matches_hand_computed_binomial_tails() {
        // 7 of 7 positive: 2·1/128 = 0.015625 (the LOSO − Opt case).
        assert!(close(sign_test_p(&[1.0, 2.0, 0.5, 0.1, 3.0, 0.2, 0.9]), 0.015625, 1e-15));
        // 2 of 7 negative: 2·(1 + 7 + 21)/128 = 58/128 = 0.453125 (0.45).
        assert!(close(sign_test_p(&[1.0, -2.0, 0.5, 0.1, -3.0, 0.2, 0.9]), 0.453125, 1e-15));
        // 3 of 6, plus a zero that is dropped: 2·(1 + 6 + 15 + 20)/64 = 84/64 → 1.
        assert_eq!(sign_test_p(&[1.0, -1.0, 2.0, -2.0, 3.0, -3.0, 0.0]), 1.0);
        // 1 of 10 negative: 2·(1 + 10)/1024 = 0.021484375.
        let mut d = vec![1.0; 9];
        d.push(-1.0);
        assert!(close(sign_test_p(&d), 0.021484375, 1e-15));
        assert_eq!(sign_test_p(&[0.0, 0.0]), 1.0);
    }

    // Wilcoxon exact by hand. n = 7, no ties: 2⁷ = 128 sign assignments of ranks 1..7.
    // W+ = 0 only for all negative (1 way): p = 2/128 = 0.015625.
    // W+ = 2 (ranks {2}): P(W+ ≤ 2) = #{∅, {1}, {2}}/128 = 3/128 → p = 6/128 = 0.046875.
    // W+ = 5 with n = 5 (32 assignments): subsets of 1..5 with sum ≤ 5: ∅, 1, 2, 3, 4, 5,
    // 12, 13, 14, 23 = 10 → p = 20/32 = 0.625.
    #[test]
    fn wilcoxon_exact_matches_hand_enumeration() {
        let all_pos = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
        assert!(close(wilcoxon_p(&all_pos), 0.015625, 1e-15));
        assert!(close(wilcoxon_p(&all_pos.map(|x: f64| -x)), 0.015625, 1e-15));
        // Positive at rank 2 only.
        assert!(close(wilcoxon_p(&[-0.1, 0.2, -0.3, -0.4, -0.5, -0.6, -0.7]), 0.046875, 1e-15));
        // n = 5: positives at ranks 1 and 4 (W+ = 5).
        assert!(close(wilcoxon_p(&[0.1, -0.2, -0.3, 0.4, -0.5]), 0.625, 1e-15));
        // Zeros are dropped: the same as the n = 5 case.
        assert!(close(wilcoxon_p(&[0.1, -0.2, 0.0, -0.3, 0.4, -0.5, 0.0]), 0.625, 1e-15));
        assert_eq!(wilcoxon_p(&[]), 1.0);
    }

    // Ties: |d| = (1, 1, 2) → ranks (1.5, 1.5, 3). d = (+1, −1, +2): W+ = 4.5.
    // The 8 assignments give W+ ∈ {0, 1.5, 1.5, 3, 3, 4.5, 4.5, 6}: P(W+ ≥ 4.5) = 3/8,
    // P(W+ ≤ 4.5) = 7/8 → p = 2·3/8 = 0.75.
    #[test]
    fn wilcoxon_exact_with_tied_ranks() {
        assert!(close(wilcoxon_p(&[1.0, -1.0, 2.0]), 0.75, 1e-15));
        assert_eq!(ranks(&[3.0, 1.0, 1.0, 2.0]), vec![4.0, 1.5, 1.5, 3.0]);
    }

    #[test]
    fn wilcoxon_normal_approximation_agrees_with_the_exact_law_at_moderate_n() {
        // Same data, n = 40: the exact p and the normal approximation agree to < 0.01.
        let d: Vec<f64> =
            (1..=40).map(|i| if i % 3 == 0 || i % 7 == 0 { -(i as f64) } else { i as f64 * 1.01 }).collect();
        let exact = wilcoxon_p(&d);
        let nf = 40.0f64;
        let r = ranks(&d.iter().map(|x| x.abs()).collect::<Vec<_>>());
        let wp: f64 = d.iter().zip(&r).filter(|(x, _)| **x > 0.0).map(|(_, r)| r).sum();
        let z = ((wp - nf * (nf + 1.0) / 4.0).abs() - 0.5) / (nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0).sqrt();
        let approx = 2.0 * normal_sf(z);
        assert!((exact - approx).abs() < 1e-2, "exact {exact} approx {approx}");
        assert!(exact > 0.0 && exact < 1.0);
        // Φ̄ at a few known points.
        assert!(close(normal_sf(0.0), 0.5, 1e-7));
        assert!(close(normal_sf(1.959963985), 0.025, 1e-7));
        assert!(close(normal_sf(-1.0), 0.841344746, 1e-7));
    }

    #[test]
    fn quantiles_interpolate_like_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile_sorted(&v, 0.5), 3.0);
        // h = 0.025·4 = 0.1 → 1.1; h = 0.975·4 = 3.9 → 4.9.
        assert!(close(quantile_sorted(&v, 0.025), 1.1, 1e-12));
        assert!(close(quantile_sorted(&v, 0.975), 4.9, 1e-12));
        assert!(quantile_sorted(&[], 0.5).is_nan());
    }

    #[test]
    fn bootstrap_is_seeded_and_covers_the_mean() {
        let d = [0.3, -0.1, 0.5, 0.2, 0.4, -0.2, 0.1];
        let f = |idx: &[usize]| mean_at(&d, idx);
        let a = bootstrap_ci(7, "x", d.len(), 4000, f);
        let b = bootstrap_ci(7, "x", d.len(), 4000, f);
        assert_eq!(a, b, "same seed and name → same interval");
        // Few resamples, so the bounds depend on which resamples were drawn.
        let (a20, c20) = (bootstrap_ci(7, "x", d.len(), 20, f), bootstrap_ci(8, "x", d.len(), 20, f));
        assert_ne!(a20, c20, "another seed → another interval");
        assert_ne!(a20, bootstrap_ci(7, "y", d.len(), 20, f), "another name → another stream");
        let m = d.iter().sum::<f64>() / 7.0;
        assert!(a[0] < m && m < a[1], "{a:?} around {m}");
        // Width ≈ 2·1.96·sd/√n (sd of d with 1/n: ~0.235): about 0.35 wide, within ±30 %.
        let sd = (d.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / 7.0).sqrt();
        let want = 2.0 * 1.96 * sd / 7f64.sqrt();
        assert!(((a[1] - a[0]) / want - 1.0).abs() < 0.3, "width {} vs {want}", a[1] - a[0]);
        // Bounds are resampled means, so they lie within the data.
        assert!(a[0] >= -0.2 && a[1] <= 0.5);
        // Constant data: a zero-width interval at the value.
        assert_eq!(bootstrap_ci(1, "c", 4, 100, |idx| mean_at(&[2.0; 4], idx)), [2.0, 2.0]);
    }

    #[test]
    fn comparisons_take_a_minus_b_per_subject() {
        let mk = |even: f64, opt: f64, loso: f64| {
            let m = |v: f64| Metrics::from_fn(|_| v);
            MaeByMethod { uncalibrated: m(10.0), even: m(even), optimal: m(opt), loso: m(loso), adaptive: m(opt) }
        };
        let rows = [mk(5.0, 4.0, 4.5), mk(6.0, 5.5, 6.0), mk(7.0, 6.0, 6.2)];
        let refs: Vec<&MaeByMethod> = rows.iter().collect();
        let c = comparisons(1, 500, &refs);
        assert_eq!(c.len(), ComparisonKind::ALL.len() * 6);
        let oe = &c[0];
        assert_eq!((oe.comparison, oe.metric, oe.n), (ComparisonKind::OptEven, Metric::ThumbMcp, 3));
        // Opt − Even: −1, −0.5, −1 → mean −5/6; all negative: sign p = 2/8, Wilcoxon p = 2/8.
        assert!(close(oe.mean_diff, -5.0 / 6.0, 1e-12));
        assert!(close(oe.sign_test_p, 0.25, 1e-15) && close(oe.wilcoxon_p, 0.25, 1e-15));
        assert!(oe.ci95[0] >= -1.0 - 1e-12 && oe.ci95[1] <= -0.5 + 1e-12);
        // The interval excludes 0, but three subjects cannot resolve a rank test: a tie.
        assert!(!oe.resolved());
        let lo = c.iter().find(|x| x.comparison == ComparisonKind::LosoOpt && x.metric == Metric::IndexTip).unwrap();
        // LOSO − Opt: 0.5, 0.5, 0.2.
        assert!(close(lo.mean_diff, 0.4, 1e-12));
        let le = c.iter().find(|x| x.comparison == ComparisonKind::LosoEven).unwrap();
        // LOSO − Even: −0.5, 0, −0.8 → the zero is dropped from both tests (n = 2 left).
        assert!(close(le.sign_test_p, 0.5, 1e-15) && close(le.wilcoxon_p, 0.5, 1e-15));
        // Avg row: percent change of the means; its interval brackets the point value.
        let ci = avg_row_ci(1, 500, &refs);
        // Even: 5, 6, 7 against 10 → 50, 40, 30 %; the Avg cell is 40 %.
        let point = 100.0 * (10.0 - 6.0) / 10.0;
        let e = ci.even.get(Metric::IndexPip);
        assert!(e[0] < point && point < e[1] && e[0] >= 30.0 - 1e-9 && e[1] <= 50.0 + 1e-9, "{e:?}");
    }
    // SciPy 1.17.1 (`tests/reference/statistics_scipy.py`): `stats.wilcoxon(d,
    // method="exact")`, `stats.binomtest(#positive, n, 0.5)`, and for 58 differences with
    // ties `stats.wilcoxon(d, method="approx", correction=True)`.
    #[test]
    fn scipy_reference_values() {
        let n15: Vec<f64> = (0..15).map(|k| 0.11 * (k + 1) as f64 * if k % 4 != 0 { 1.0 } else { -1.0 }).collect();
        let n20: Vec<f64> = (0..20).map(|k| (((k * 37) % 41) as f64 - 20.25) / 7.0).collect();
        let cases: [(&str, Vec<f64>, f64, f64); 4] = [
            ("n7_mixed", vec![0.31, -0.12, 0.52, 0.07, -0.45, 0.23, 0.64], 0.296875, 0.453125),
            (
                "n10_mostly_neg",
                vec![-0.8, -0.3, 0.1, -1.2, -0.55, -0.05, -0.9, 0.25, -0.4, -0.65],
                0.01953125,
                0.109375,
            ),
            ("n15", n15, 0.072998046875, 0.11846923828125),
            ("n20", n20, 0.728506088256836, 1.0),
        ];
        for (name, d, w, sign) in cases {
            assert!(close(wilcoxon_p(&d), w, 1e-12), "{name}: wilcoxon {} vs scipy {w}", wilcoxon_p(&d));
            assert!(close(sign_test_p(&d), sign, 1e-12), "{name}: sign {} vs scipy {sign}", sign_test_p(&d));
        }
        let ties = "0.5,1.0,0.5,-1.1,1.1,0.6,-0.3,0.8,0.6,0.5,0.2,0.7,-0.5,-0.3,0.8,0.2,-0.1,-0.6,-0.1,0.2,-0.1,1.5,1.2,-2.5,-1.7,-0.2,0.4,0.4,2.3,-0.9,-0.2,2.2,0.8,0.9,-0.3,-1.4,0.4,0.3,-1.0,-0.5,0.1,-0.7,0.1,0.3,0.2,-0.3,0.8,1.1,0.5,-0.6,0.9,-0.3,1.1,-0.9,1.1,0.2,-1.0,-0.1";
        let d: Vec<f64> = ties.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(d.len(), 58);
        // Our erfc is good to ~1e-7 relative.
        assert!(close(wilcoxon_p(&d), 0.125893941864838, 1e-6), "approx {}", wilcoxon_p(&d));
    }
}
