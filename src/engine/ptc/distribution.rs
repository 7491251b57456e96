//! The distribution of stopping distances over samples (ptc.md "Confidence"): quantiles with a
//! distribution-free 95 % interval from order statistics, mean, sd, histogram, the share that
//! did not stop. A sample that did not stop counts as longer than any that did.

use super::screening::{Sampled, SamplingReport};
use super::uncertainty::Uncertainty;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Bins of the histogram.
pub const HISTOGRAM_BINS: usize = 20;

/// One quantile of the stopping distance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Quantile {
    /// Probability (-).
    pub p: f64,
    /// The sample quantile: the ⌈n·p⌉-th shortest stopping distance (m); null when it falls
    /// among samples that did not stop.
    pub stopping_distance_m: Option<f64>,
    /// 95 % interval of the true quantile from order statistics (m): `[x_(l), x_(u)]` with
    /// P(l ≤ B < u) ≥ 0.95 for B ~ Binomial(n, p), 2.5 % or less on each side. An end is null
    /// when too few samples lie beyond it (the lower end) or when it falls among samples that
    /// did not stop (the upper end).
    pub ci95_m: [Option<f64>; 2],
    /// Whether a wheel slid in the run of the draw at this quantile (its distance then rests on
    /// a slide); null when that draw's run is not known (it did not stop, or distances
    /// given without runs).
    #[serde(default)]
    pub wheel_lockup: Option<bool>,
}

/// Counts of stopping distances in equal bins.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Histogram {
    /// Bin edges (m), one more than the counts: from the shortest to the longest stop.
    pub edges_m: Vec<f64>,
    /// Samples that stopped in each bin (the last bin includes its right edge).
    pub counts: Vec<usize>,
}

/// The stopping distance under the stated uncertainty.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Distribution {
    /// Samples drawn (the nominal run is one more simulation).
    pub samples: usize,
    /// How the draws became stopping distances: the scheme, how many were simulated, and the
    /// surrogate's checked error. Every quantile and interval end is a simulated sample; with
    /// `screened`, the mean, sd and histogram use the surrogate for the samples not simulated.
    pub sampling: SamplingReport,
    /// Seed of the draws.
    pub seed: u64,
    /// The deterministic answer, every factor at its value (m); null if it did not stop.
    pub nominal_m: Option<f64>,
    /// Mean stopping distance over the samples (m); null if any sample did not stop.
    pub mean_m: Option<f64>,
    /// Sample standard deviation (m); null if any sample did not stop, or one sample.
    pub sd_m: Option<f64>,
    /// The requested quantiles, in the order asked.
    pub quantiles: Vec<Quantile>,
    /// Share of the samples that did not stop (-).
    pub not_stopped_share: f64,
    /// Histogram of the samples that stopped.
    pub histogram: Histogram,
    /// Each sample's stopping distance in sample order (m; null: did not stop), when asked for
    /// with `uncertainty.return_samples`.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub samples_m: Vec<Option<f64>>,
    /// Simulated samples in which a wheel slid (their distances rest on a slide).
    #[serde(default)]
    pub lockup_samples: usize,
    /// Vehicles (0-based, front first) that slid in any simulated sample.
    #[serde(default)]
    pub lockup_vehicles: Vec<usize>,
    /// Each sample's vehicles that slid (empty: none), in sample order, beside `samples_m`.
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub samples_lockup_vehicles: Vec<Vec<usize>>,
}

/// ln P(B = k) for k = 0..=n, B ~ Binomial(n, p), 0 < p < 1, by the ratio recurrence.
fn log_pmf(n: usize, p: f64) -> Vec<f64> {
    let (lp, lq) = (p.ln(), (-p).ln_1p());
    let mut out = Vec::with_capacity(n + 1);
    let mut l = n as f64 * lq;
    out.push(l);
    for k in 0..n {
        l += ((n - k) as f64).ln() - ((k + 1) as f64).ln() + lp - lq;
        out.push(l);
    }
    out
}

/// P(B ≤ k) for k = 0..=n.
pub fn binomial_cdf(n: usize, p: f64) -> Vec<f64> {
    let lp = log_pmf(n, p);
    let top = lp.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut acc = 0.0;
    let w: Vec<f64> = lp
        .iter()
        .map(|l| {
            acc += (l - top).exp();
            acc
        })
        .collect();
    let total = acc;
    w.into_iter().map(|a| (a / total).min(1.0)).collect()
}

/// 1-based order-statistic ranks `(l, u)` of the 95 % interval of the p-quantile of n samples:
/// P(B < l) ≤ 0.025 and P(B ≥ u) ≤ 0.025 for B ~ Binomial(n, p) (the number of samples below
/// the true quantile), so P(x_(l) ≤ q ≤ x_(u)) ≥ 0.95. `l` = 0 means no lower order statistic
/// qualifies, `u` = n + 1 no upper one.
pub fn ci95_ranks(n: usize, p: f64) -> (usize, usize) {
    let cdf = binomial_cdf(n, p);
    // P(B < l) = cdf[l − 1]; the largest l with that ≤ 0.025.
    let mut l = 0;
    for r in 1..=n {
        if cdf[r - 1] <= 0.025 {
            l = r;
        } else {
            break;
        }
    }
    // P(B ≥ u) = 1 − cdf[u − 1]; the smallest u with that ≤ 0.025.
    let u = (1..=n).find(|&r| 1.0 - cdf[r - 1] <= 0.025).unwrap_or(n + 1);
    (l, u)
}

/// One-sided 95 % upper bound of a probability from k events in n independent trials: 3/n when
/// k = 0 (the rule of three), else the Clopper–Pearson bound (P(B ≤ k) = 0.05 solved for p).
pub fn upper95(k: usize, n: usize) -> f64 {
    if n == 0 {
        return 1.0;
    }
    if k == 0 {
        return (3.0 / n as f64).min(1.0);
    }
    if k >= n {
        return 1.0;
    }
    let (mut lo, mut hi) = (k as f64 / n as f64, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if binomial_cdf(n, mid)[k] > 0.05 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// The sample quantile of `p` and its interval, from stopping distances sorted ascending with
/// the samples that did not stop at the end (`sorted.len()` = n, `None` = did not stop).
pub fn quantile(sorted: &[Option<f64>], p: f64) -> Quantile {
    let n = sorted.len();
    if n == 0 {
        return Quantile { p, stopping_distance_m: None, ci95_m: [None, None], wheel_lockup: None };
    }
    let at = |rank: usize| if (1..=n).contains(&rank) { sorted[rank - 1] } else { None };
    let rank = ((n as f64 * p).ceil() as usize).clamp(1, n);
    let (l, u) = ci95_ranks(n, p);
    Quantile { p, stopping_distance_m: at(rank), ci95_m: [at(l), at(u)], wheel_lockup: None }
}

/// Sorts stopping distances ascending, the samples that did not stop last.
pub fn sorted(samples: &[Option<f64>]) -> Vec<Option<f64>> {
    let mut s = samples.to_vec();
    s.sort_by(|a, b| match (a, b) {
        (Some(x), Some(y)) => x.total_cmp(y),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    s
}

fn histogram(stopped: &[f64]) -> Histogram {
    let Some((&lo, &hi)) = stopped.first().zip(stopped.last()) else {
        return Histogram { edges_m: Vec::new(), counts: Vec::new() };
    };
    if hi <= lo {
        return Histogram { edges_m: vec![lo, hi], counts: vec![stopped.len()] };
    }
    let w = (hi - lo) / HISTOGRAM_BINS as f64;
    let edges_m = (0..=HISTOGRAM_BINS).map(|i| if i == HISTOGRAM_BINS { hi } else { lo + w * i as f64 }).collect();
    let mut counts = vec![0; HISTOGRAM_BINS];
    for x in stopped {
        counts[(((x - lo) / w) as usize).min(HISTOGRAM_BINS - 1)] += 1;
    }
    Histogram { edges_m, counts }
}

/// The distribution of these samples' stopping distances (in sample order) at `u`'s
/// confidence levels.
pub fn summarize(nominal_m: Option<f64>, sampled: &Sampled, u: &Uncertainty) -> Distribution {
    let samples = &sampled.distances_m;
    let n = samples.len();
    let sorted = sorted(samples);
    let stopped: Vec<f64> = sorted.iter().filter_map(|x| *x).collect();
    let all_stopped = stopped.len() == n && n > 0;
    let mean = stopped.iter().sum::<f64>() / stopped.len().max(1) as f64;
    let var = stopped.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (stopped.len().max(2) - 1) as f64;
    let (lockup_samples, lockup_vehicles) = sampled.lockups();
    Distribution {
        samples: n,
        seed: u.seed,
        sampling: sampled.report.clone(),
        nominal_m,
        mean_m: all_stopped.then_some(mean),
        sd_m: (all_stopped && n > 1).then(|| var.sqrt()),
        quantiles: u
            .confidence
            .iter()
            .map(|&p| {
                let q = quantile(&sorted, p);
                let wheel_lockup = q.stopping_distance_m.and_then(|d| sampled.verdict_at(d)).map(|v| v.wheel_lockup);
                Quantile { wheel_lockup, ..q }
            })
            .collect(),
        not_stopped_share: if n == 0 { 0.0 } else { (n - stopped.len()) as f64 / n as f64 },
        histogram: histogram(&stopped),
        samples_m: if u.return_samples { samples.to_vec() } else { Vec::new() },
        lockup_samples,
        lockup_vehicles,
        samples_lockup_vehicles: if u.return_samples && sampled.verdicts.len() == n {
            sampled.verdicts.iter().map(|v| v.as_ref().map(|v| v.lockup_vehicles.clone()).unwrap_or_default()).collect()
        } else {
            Vec::new()
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::ptc::Scheme;

    #[test]
    fn order_statistic_interval_matches_the_tables() {
        // n = 100, median: ranks 40 and 61 (the classical table, e.g. Conover, Practical
        // Nonparametric Statistics, A.3: P(40 ≤ B ≤ 60) = 0.9648).
        assert_eq!(ci95_ranks(100, 0.5), (40, 61));
        // n = 20, p = 0.95: no upper order statistic qualifies.
        let (_, u) = ci95_ranks(20, 0.95);
        assert_eq!(u, 21);
        let cdf = binomial_cdf(30, 0.3);
        assert!((cdf[30] - 1.0).abs() < 1e-12);
        // P(B ≤ 9) for Bin(30, 0.3) = 0.5888.
        assert!((cdf[9] - 0.5888).abs() < 1e-3, "{}", cdf[9]);
    }

    #[test]
    fn upper_bound_rule_of_three_and_clopper_pearson() {
        assert_eq!(upper95(0, 1000), 0.003);
        // Clopper–Pearson one-sided 95 % for 1 in 100: 0.0466.
        assert!((upper95(1, 100) - 0.0466).abs() < 5e-4, "{}", upper95(1, 100));
        assert_eq!(upper95(5, 5), 1.0);
    }

    #[test]
    fn not_stopped_samples_are_longest_and_make_quantiles_null() {
        let u = Uncertainty { confidence: vec![0.5, 0.9], samples: 10, ..Default::default() };
        let mut s: Vec<Option<f64>> = (1..=8).map(|i| Some(f64::from(i))).collect();
        s.extend([None, None]);
        s.reverse();
        let d = summarize(Some(4.0), &Sampled::simulated_all(s, Scheme::Plain), &u);
        assert_eq!(d.quantiles[0].stopping_distance_m, Some(5.0));
        assert_eq!(d.quantiles[1].stopping_distance_m, None);
        assert_eq!(d.not_stopped_share, 0.2);
        assert_eq!((d.mean_m, d.sd_m), (None, None));
        assert_eq!(d.histogram.counts.iter().sum::<usize>(), 8);
        assert_eq!(d.histogram.edges_m.len(), HISTOGRAM_BINS + 1);
    }
}
