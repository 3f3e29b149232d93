//! Statistics over seed replicates: a flowing charge is chaotic, so every figure a study reports
//! is a sample over seeds. This module owns the sample summary (mean, standard deviation, 95%
//! Student t confidence interval) and the test of a difference between two variants (Welch's
//! unequal-variance t-test, with Hedges' g as the effect size).

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Two-sided confidence level of the intervals.
pub const CONFIDENCE: f64 = 0.95;

/// Significance level below which a difference counts as real ("differs").
pub const ALPHA: f64 = 0.05;

/// One figure over the seeds of a variant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// Every seed's value, in seed order (NaN where a seed did not give the figure).
    pub values: Vec<f64>,
    /// Seeds that gave the figure.
    pub n: usize,
    /// Mean of the finite values.
    pub mean: f64,
    /// Sample standard deviation (n - 1 in the denominator); NaN below two values.
    pub sd: f64,
    /// Half-width of the 95% Student t confidence interval of the mean; NaN below two values.
    pub ci95: f64,
}

/// Mean, standard deviation and 95% confidence half-width of `values` (NaN values skipped).
pub fn sample(values: &[f64]) -> Sample {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    let mean = if n > 0 { v.iter().sum::<f64>() / n as f64 } else { f64::NAN };
    let sd = if n > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { f64::NAN };
    let ci95 = if n > 1 { t_quantile(n as f64 - 1.0) * sd / (n as f64).sqrt() } else { f64::NAN };
    Sample { values: values.to_vec(), n, mean, sd, ci95 }
}

/// The two-sided 95% quantile of Student's t with `df` degrees of freedom (12.706 for 1, 1.960
/// in the limit).
pub fn t_quantile(df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df).map_or(f64::NAN, |t| t.inverse_cdf(0.5 + CONFIDENCE / 2.0))
}

/// A variant's figure against the reference's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Difference {
    /// The test: "Welch t-test (two-sided)".
    pub test: String,
    /// Variant mean minus reference mean.
    pub difference: f64,
    /// Welch's t statistic.
    pub t: f64,
    /// Welch-Satterthwaite degrees of freedom.
    pub df: f64,
    /// Two-sided p value.
    pub p: f64,
    /// Hedges' g: the difference over the pooled standard deviation, small-sample corrected.
    pub effect_size: f64,
    /// "differs" (p < 0.05), "within scatter", or "n/a" (fewer than two seeds on a side).
    pub verdict: String,
}

/// Relative difference of two means below which they are equal (round-off), -.
pub const ROUNDOFF_REL: f64 = 1e-9;

/// Welch's two-sided t-test of `a` (variant) against `b` (reference), with Hedges' g; means
/// equal to [`ROUNDOFF_REL`] are no difference.
pub fn welch(a: &Sample, b: &Sample) -> Difference {
    let test = "Welch t-test (two-sided)".to_string();
    let difference = a.mean - b.mean;
    if a.n < 2 || b.n < 2 {
        let nan = f64::NAN;
        return Difference { test, difference, t: nan, df: nan, p: nan, effect_size: nan, verdict: "n/a".into() };
    }
    let (na, nb) = (a.n as f64, b.n as f64);
    let (va, vb) = (a.sd * a.sd / na, b.sd * b.sd / nb);
    let pooled = (((na - 1.0) * a.sd * a.sd + (nb - 1.0) * b.sd * b.sd) / (na + nb - 2.0)).sqrt();
    let correction = 1.0 - 3.0 / (4.0 * (na + nb) - 9.0);
    let scale = a.mean.abs().max(b.mean.abs());
    let (t, df, p, effect_size) = if difference.abs() <= ROUNDOFF_REL * scale {
        // Equal but for round-off (the same charge mass summed in another order): no difference,
        // however small the scatter; Welch's t would call 1e-18 kg apart at zero spread "differs".
        (0.0, na + nb - 2.0, 1.0, 0.0)
    } else if va + vb == 0.0 {
        // No scatter on either side (e.g. a deterministic figure): equal or certainly different.
        let p = if difference == 0.0 { 1.0 } else { 0.0 };
        (if difference == 0.0 { 0.0 } else { difference.signum() * f64::INFINITY }, na + nb - 2.0, p, f64::NAN)
    } else {
        let t = difference / (va + vb).sqrt();
        let df = (va + vb).powi(2) / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
        let p = StudentsT::new(0.0, 1.0, df).map_or(f64::NAN, |d| 2.0 * (1.0 - d.cdf(t.abs())));
        (t, df, p, if pooled > 0.0 { correction * difference / pooled } else { f64::NAN })
    };
    let verdict = if p < ALPHA { "differs" } else { "within scatter" }.to_string();
    Difference { test, difference, t, df, p, effect_size, verdict }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn means_equal_but_for_round_off_do_not_differ() {
        // The mean avalanche of runs without a stall is the charge, summed in different orders.
        // Apart by 1e-14 relative, spread 2e-15: Welch's t alone would say "differs" (t ~ 6).
        let x = 0.009;
        let a = sample(&[x, x * (1.0 + 2e-15), x * (1.0 + 4e-15)]);
        let b = sample(&[x * (1.0 - 8e-15), x * (1.0 - 6e-15), x * (1.0 - 10e-15)]);
        assert!(a.mean != b.mean && a.sd > 0.0 && b.sd > 0.0);
        let d = welch(&a, &b);
        assert_eq!((d.p, d.verdict.as_str()), (1.0, "within scatter"), "{d:?}");
        // A real difference at small scatter still differs.
        let c = sample(&[0.0093, 0.00931, 0.00932]);
        assert_eq!(welch(&c, &b).verdict, "differs");
    }

    #[test]
    fn t_quantiles_are_the_textbook_ones() {
        // Two-sided 95% points of Student's t (any statistics table): df 1, 2, 4, 10, 30, 1e6.
        for (df, q) in [(1.0, 12.706), (2.0, 4.303), (4.0, 2.776), (10.0, 2.228), (30.0, 2.042), (1e6, 1.960)] {
            assert!((t_quantile(df) - q).abs() < 5e-4, "df {df}: {}", t_quantile(df));
        }
    }

    #[test]
    fn the_interval_of_a_known_sample_is_the_textbook_one() {
        // 1, 2, 3, 4, 5: mean 3, sd sqrt(2.5), half-width 2.776 * sqrt(2.5) / sqrt(5) = 1.9632.
        let s = sample(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!((s.n, s.mean), (5, 3.0));
        assert!((s.sd - 2.5f64.sqrt()).abs() < 1e-15);
        assert!((s.ci95 - 1.9632).abs() < 1e-3, "{}", s.ci95);
        // A missing seed is skipped, and one value has no interval.
        let s = sample(&[2.0, f64::NAN]);
        assert_eq!((s.n, s.mean), (1, 2.0));
        assert!(s.sd.is_nan() && s.ci95.is_nan());
        assert_eq!(welch(&s, &sample(&[1.0, 2.0])).verdict, "n/a");
    }

    #[test]
    fn welch_gives_the_textbook_statistic_and_p() {
        // Example 1 of the Wikipedia article "Welch's t-test" (t = -2.46, df = 25.0, p = 0.021);
        // scipy.stats.ttest_ind(a, b, equal_var=False) gives t = -2.4554, df = 24.989,
        // p = 0.02138.
        let a = sample(&[27.5, 21.0, 19.0, 23.6, 17.0, 17.9, 16.9, 20.1, 21.9, 22.6, 23.1, 19.6, 19.0, 21.7, 21.4]);
        let b = sample(&[27.1, 22.0, 20.8, 23.4, 23.4, 23.5, 25.8, 22.0, 24.8, 20.2, 21.9, 22.1, 22.9, 20.5, 24.4]);
        let d = welch(&a, &b);
        assert!((d.t + 2.4554).abs() < 1e-4 && (d.df - 24.989).abs() < 1e-3 && (d.p - 0.02138).abs() < 1e-5, "{d:?}");
        assert_eq!(d.verdict, "differs");
        // The same sample against itself: t = 0, p = 1.
        let same = welch(&a, &a);
        assert_eq!((same.t, same.p, same.verdict.as_str()), (0.0, 1.0, "within scatter"));
        // No scatter: equal figures are within it, different ones differ.
        assert_eq!(welch(&sample(&[1.0, 1.0]), &sample(&[1.0, 1.0])).verdict, "within scatter");
        assert_eq!(welch(&sample(&[2.0, 2.0]), &sample(&[1.0, 1.0])).verdict, "differs");
    }
}
