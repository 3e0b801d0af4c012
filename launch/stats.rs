//! Means and 95 % confidence intervals for the experiment summaries: Student's t for means
//! (exact quantiles, from `statrs`), and for shares pooled over runs (absorption) an interval
//! for proportions that never collapses at a 0 % or 100 % ceiling.
//!
//! # Pooled shares
//! A share such as absorption is `k_j` of `n_j` workers in run `j`; pooled, it is
//! `p = Σk / Σn` (the paper's 87.09 % is 27 of 31). Workers of one run are not independent
//! draws (they share an arena and tables), so the interval is Wilson's score interval with the
//! number of workers replaced by an *effective* number, `N / deff`: the design effect `deff` is
//! the variance of `p` between runs (the ratio estimator's, runs as clusters) over the binomial
//! variance `p(1 - p)/N`, never taken below 1 (Korn & Graubard 1998, "Confidence intervals for
//! proportions with small expected number of positive counts estimated from survey data"); at
//! `p` = 0 or 1, where the variance between runs is 0, `deff` is 1 and the interval is
//! Wilson's, which still has a width (31 of 31 workers over 10 runs: 85.8 % to 100 %). The
//! quantile is Student's t with (runs - 1) degrees of freedom instead of the normal's, for the
//! few runs. A difference of two pooled shares takes the two intervals and combines them as
//! Newcombe's hybrid score interval does (Newcombe 1998, "Interval estimation for the difference
//! between independent proportions: comparison of eleven methods", method 10; for runs paired
//! by seed with the correlation of the two estimates between runs, as in his method for paired
//! data): it lies within [-1, 1] and has a width whenever either interval has.

use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

/// The two-sided 95 % critical value of Student's t with `df` degrees of freedom (any real
/// df > 0, as Welch's are; NaN otherwise: statrs refuses them).
pub fn t95(df: f64) -> f64 {
    // statrs's inverse of the CDF loses digits past some 10^4 degrees of freedom (1e-4 at 10^6);
    // there the first term of the Cornish–Fisher expansion of t about the normal quantile z is
    // exact to 3e-8 (the next term is (5z^5 + 16z^3 + 3z) / 96df^2).
    if df > 1e4 {
        let z = Normal::new(0.0, 1.0).map_or(f64::NAN, |n| n.inverse_cdf(0.975));
        return z + (z.powi(3) + z) / (4.0 * df);
    }
    StudentsT::new(0.0, 1.0, df).map_or(f64::NAN, |t| t.inverse_cdf(0.975))
}

/// Mean, 95 % half-width and sample size of some numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub n: usize,
    pub mean: f64,
    /// Half-width of the 95 % confidence interval of the mean (NaN for n < 2).
    pub ci95: f64,
    pub min: f64,
    pub max: f64,
}

impl Estimate {
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return Estimate { n, mean: f64::NAN, ci95: f64::NAN, min: f64::NAN, max: f64::NAN };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let ci95 = if n < 2 {
            f64::NAN
        } else {
            let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            t95((n - 1) as f64) * (var / n as f64).sqrt()
        };
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Estimate { n, mean, ci95, min, max }
    }

    /// "4.20 ± 0.53" (or "4.20" when there is no interval).
    pub fn show(&self) -> String {
        if self.n == 0 {
            "–".into()
        } else if self.ci95.is_finite() {
            format!("{:.2} ± {:.2}", self.mean, self.ci95)
        } else {
            format!("{:.2}", self.mean)
        }
    }
}

/// One value per run (the run's index in its configuration; run k has seed + k), so that two
/// configurations run on the same seeds can be compared run by run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PerRun(pub std::collections::BTreeMap<u64, f64>);

impl PerRun {
    #[cfg(test)]
    pub fn from_pairs(pairs: &[(u64, f64)]) -> Self {
        PerRun(pairs.iter().copied().collect())
    }
    pub fn insert(&mut self, run: u64, value: f64) {
        self.0.insert(run, value);
    }
    /// The values in run order.
    pub fn values(&self) -> Vec<f64> {
        self.0.values().copied().collect()
    }
    pub fn len(&self) -> usize {
        self.0.len()
    }
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    pub fn est(&self) -> Estimate {
        Estimate::of(&self.values())
    }
    pub fn get(&self, run: u64) -> Option<f64> {
        self.0.get(&run).copied()
    }
    /// These values for the runs in `keep` only.
    pub fn only(&self, keep: impl Fn(u64) -> bool) -> PerRun {
        PerRun(self.0.iter().filter(|(r, _)| keep(**r)).map(|(&r, &v)| (r, v)).collect())
    }
}

/// A share counted per run and pooled over runs: per run, `k` of `n` (see the module docs).
/// Runs with `n = 0` have no share and are not kept.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Counts(pub std::collections::BTreeMap<u64, (f64, f64)>);

/// A share (or a difference of two) with its 95 % interval, as fractions; NaN ends when there
/// are too few runs for an interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Share {
    pub p: f64,
    pub lo: f64,
    pub hi: f64,
    /// Runs it was pooled over (pairs of runs for a paired difference).
    pub runs: usize,
}

/// Wilson's score interval of a share `p` of `n` at the quantile `z`, within [0, 1].
pub fn wilson(p: f64, n: f64, z: f64) -> (f64, f64) {
    if n.is_nan() || n <= 0.0 || !z.is_finite() {
        return (f64::NAN, f64::NAN);
    }
    let z2 = z * z;
    let d = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / d;
    let half = z / d * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // At 0 and at 1 an end is exactly the share (rounding would leave it a hair inside).
    let lo = if p <= 0.0 { 0.0 } else { (centre - half).max(0.0) };
    let hi = if p >= 1.0 { 1.0 } else { (centre + half).min(1.0) };
    (lo, hi)
}

/// Newcombe's hybrid score interval of `pa - pb` from the two shares' intervals and the
/// correlation `phi` of the two estimates (0 for independent ones).
pub fn newcombe(pa: f64, (la, ua): (f64, f64), pb: f64, (lb, ub): (f64, f64), phi: f64) -> (f64, f64) {
    let d = pa - pb;
    let part = |a: f64, b: f64| (a * a - 2.0 * phi * a * b + b * b).max(0.0).sqrt();
    ((d - part(pa - la, ub - pb)).max(-1.0), (d + part(ua - pa, pb - lb)).min(1.0))
}

impl Counts {
    #[cfg(test)]
    pub fn from_runs(runs: &[(u64, f64, f64)]) -> Self {
        let mut c = Counts::default();
        for &(run, k, n) in runs {
            c.insert(run, k, n);
        }
        c
    }

    pub fn insert(&mut self, run: u64, k: f64, n: f64) {
        if n > 0.0 {
            self.0.insert(run, (k, n));
        }
    }

    pub fn runs(&self) -> usize {
        self.0.len()
    }

    /// Σk and Σn.
    pub fn totals(&self) -> (f64, f64) {
        self.0.values().fold((0.0, 0.0), |(k, n), &(a, b)| (k + a, n + b))
    }

    /// These counts for the runs in `keep` only.
    pub fn only(&self, keep: impl Fn(u64) -> bool) -> Counts {
        Counts(self.0.iter().filter(|(r, _)| keep(**r)).map(|(&r, &c)| (r, c)).collect())
    }

    /// Each run's part of the pooled share's error, `(k - p n) / N`, by run.
    fn residuals(&self, p: f64, total: f64) -> std::collections::BTreeMap<u64, f64> {
        self.0.iter().map(|(&r, &(k, n))| (r, (k - p * n) / total)).collect()
    }

    /// The pooled share, the variance of it that its interval stands for (the larger of the
    /// variance between runs and the binomial one: `p(1 - p)/N` times the design effect) and
    /// the number of workers pooled.
    fn spread(&self) -> (f64, f64, f64) {
        let (k, total) = self.totals();
        let m = self.runs();
        // No runs: 0 / 0, no share.
        let p = k / total;
        let scale = m as f64 / (m as f64 - 1.0);
        let between = scale * self.residuals(p, total).values().map(|e| e * e).sum::<f64>();
        let binomial = p * (1.0 - p) / total;
        (p, between.max(binomial), total)
    }

    /// The pooled share with its interval: Wilson's, over the effective number of workers, at
    /// Student's t of (runs - 1) degrees of freedom (see the module docs).
    pub fn share(&self) -> Share {
        let m = self.runs();
        let (p, var, total) = self.spread();
        if m < 2 {
            return Share { p, lo: f64::NAN, hi: f64::NAN, runs: m };
        }
        let binomial = p * (1.0 - p) / total;
        let deff = if binomial > 0.0 { var / binomial } else { 1.0 };
        let (lo, hi) = wilson(p, total / deff, t95(m as f64 - 1.0));
        Share { p, lo, hi, runs: m }
    }
}

/// Runs two shares must have in common to be paired: the correlation between runs that
/// pairing uses is a sample correlation of the runs, exactly ±1 with two of them (every run's
/// part sums to nought), and loose with few.
pub const MIN_PAIRED_RUNS: usize = 10;

/// `a - b` of two pooled shares with its interval: paired by run over the runs both have when
/// there are two or more of them, else unpaired over all (see the module docs).
pub fn share_diff(a: &Counts, b: &Counts) -> Share {
    share_diff_with(a, b, true)
}

/// `a - b` of two pooled shares of runs that are not paired (other arenas: the same seed
/// places robots elsewhere).
pub fn share_diff_independent(a: &Counts, b: &Counts) -> Share {
    share_diff_with(a, b, false)
}

fn share_diff_with(a: &Counts, b: &Counts, pair: bool) -> Share {
    let common = |x: &Counts, y: &Counts| x.only(|r| y.0.contains_key(&r));
    let (ca, cb) = (common(a, b), common(b, a));
    let paired = pair && ca.runs() >= MIN_PAIRED_RUNS;
    let (a, b) = if paired { (&ca, &cb) } else { (a, b) };
    let (sa, sb) = (a.share(), b.share());
    // The correlation of the two estimates: their covariance between runs over the variances
    // their intervals stand for (a covariance of runs that vary less than binomial draws would
    // is not allowed to narrow intervals of binomial width by more than it is).
    let phi = if paired {
        let ((pa, va, na), (pb, vb, nb)) = (a.spread(), b.spread());
        let (ea, eb) = (a.residuals(pa, na), b.residuals(pb, nb));
        let m = a.runs() as f64;
        let cov = m / (m - 1.0) * ea.iter().map(|(r, v)| v * eb.get(r).copied().unwrap_or(0.0)).sum::<f64>();
        if va > 0.0 && vb > 0.0 { (cov / (va * vb).sqrt()).clamp(-1.0, 1.0) } else { 0.0 }
    } else {
        0.0
    };
    let (lo, hi) = if sa.lo.is_nan() || sb.lo.is_nan() {
        (f64::NAN, f64::NAN)
    } else {
        newcombe(sa.p, (sa.lo, sa.hi), sb.p, (sb.lo, sb.hi), phi)
    };
    Share { p: sa.p - sb.p, lo, hi, runs: sa.runs.min(sb.runs) }
}

/// Least-squares slope and R^2 of y on x.
pub fn linear_fit(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len().min(y.len()) as f64;
    if n < 2.0 {
        return (f64::NAN, f64::NAN);
    }
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let syy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    let slope = sxy / sxx;
    let r2 = if syy == 0.0 { 1.0 } else { sxy * sxy / (sxx * syy) };
    (slope, r2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_interval() {
        let e = Estimate::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(e.mean, 2.5);
        // s = 1.291, se = 0.6455, t(3) = 3.182446
        assert!((e.ci95 - 3.182_446 * (1.666_666_7f64 / 4.0).sqrt()).abs() < 1e-5);
        assert!(Estimate::of(&[5.0]).ci95.is_nan());
        assert_eq!(Estimate::of(&[]).n, 0);
    }

    #[test]
    fn fit() {
        let (s, r2) = linear_fit(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]);
        assert!((s - 2.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
        // Not a line: y = 0, 2, 1 on x = 0, 1, 2: sxy = 1, sxx = 2, syy = 2.
        let (s, r2) = linear_fit(&[0.0, 1.0, 2.0], &[0.0, 2.0, 1.0]);
        assert!((s - 0.5).abs() < 1e-12 && (r2 - 0.25).abs() < 1e-12, "{s} {r2}");
        let (s, r2) = linear_fit(&[1.0], &[1.0]);
        assert!(s.is_nan() && r2.is_nan(), "one point fits no line");
        assert_eq!(linear_fit(&[1.0, 3.0], &[1.0, 2.0]), (0.5, 1.0), "two points fit one");
    }

    #[test]
    fn t_quantiles_are_exact_at_every_df() {
        assert!(t95(0.0).is_nan() && t95(-1.0).is_nan() && t95(f64::NAN).is_nan());
        // Published values (to 6 decimals): the table of old jumped to 2.000 from 31 on.
        for (df, t) in [
            (1.0, 12.706205),
            (2.0, 4.302653),
            (9.0, 2.262157),
            (30.0, 2.042272),
            (31.0, 2.039513),
            (60.0, 2.000298),
            (99.0, 1.984217),
            (1000.0, 1.962339),
            (1e4, 1.960201),
            (1e5, 1.959987),
            (1e6, 1.959966),
        ] {
            assert!((t95(df) - t).abs() < 2e-6, "t({df}) = {} not {t}", t95(df));
        }
        // Welch's degrees of freedom are not whole numbers.
        assert!(t95(9.0) > t95(9.5) && t95(9.5) > t95(10.0));
        assert!((t95(f64::INFINITY) - 1.959_964).abs() < 1e-6, "the normal's at the limit");
    }

    #[test]
    fn the_interval_of_two_values_and_its_ends() {
        // 1 and 3: mean 2, s^2 = 2, se = 1, t(1) = 12.706.
        let e = Estimate::of(&[1.0, 3.0]);
        assert_eq!((e.n, e.mean, e.min, e.max), (2, 2.0, 1.0, 3.0));
        assert!((e.ci95 - 12.706_204_7).abs() < 1e-6, "{e:?}");
        assert_eq!(e.show(), "2.00 ± 12.71");
        // One value: no interval.
        let one = Estimate::of(&[4.0]);
        assert!(one.ci95.is_nan());
        assert_eq!(one.show(), "4.00");
        assert_eq!(Estimate::of(&[]).show(), "–");
    }

    #[test]
    fn wilson_and_newcombe_give_the_published_intervals() {
        let z = 1.959_964;
        // Newcombe (1998), single proportions: 81/263, 15/148, 0/20.
        for ((k, n), (lo, hi)) in
            [((81.0, 263.0), (0.2553, 0.3662)), ((15.0, 148.0), (0.0624, 0.1605)), ((0.0, 20.0), (0.0, 0.1611))]
        {
            let (l, h) = wilson(k / n, n, z);
            assert!((l - lo).abs() < 5e-5 && (h - hi).abs() < 5e-5, "{k}/{n}: {l} {h}");
        }
        // Newcombe (1998), differences, method 10: 56/70 - 48/80 and 9/10 - 3/10.
        for ((ka, na, kb, nb), (lo, hi)) in
            [((56.0, 70.0, 48.0, 80.0), (0.0524, 0.3339)), ((9.0, 10.0, 3.0, 10.0), (0.1705, 0.8090))]
        {
            let (pa, pb) = (ka / na, kb / nb);
            let (l, h) = newcombe(pa, wilson(pa, na, z), pb, wilson(pb, nb, z), 0.0);
            assert!((l - lo).abs() < 5e-5 && (h - hi).abs() < 5e-5, "{ka}/{na} - {kb}/{nb}: {l} {h}");
        }
        // No workers, or no quantile: no interval.
        for (n, z) in [(0.0, z), (-3.0, z), (f64::NAN, z), (10.0, f64::NAN), (10.0, f64::INFINITY)] {
            let (l, h) = wilson(0.5, n, z);
            assert!(l.is_nan() && h.is_nan(), "n {n}, z {z}: {l} {h}");
        }
        // A correlation between the two estimates narrows the interval; none: as above.
        let (pa, pb) = (0.8, 0.6);
        let (a, b) = (wilson(pa, 70.0, z), wilson(pb, 80.0, z));
        let (l0, h0) = newcombe(pa, a, pb, b, 0.0);
        let (l5, h5) = newcombe(pa, a, pb, b, 0.5);
        assert!(l5 > l0 && h5 < h0, "{l0} {h0} {l5} {h5}");
        // By hand: d - sqrt(x^2 - 2 phi x y + y^2).
        let (x, y) = (pa - a.0, b.1 - pb);
        assert!((l5 - (0.2 - (x * x - x * y + y * y).sqrt())).abs() < 1e-12);
    }

    #[test]
    fn a_pooled_share_is_the_sum_over_the_sum_and_its_interval_widens_with_the_runs_spread() {
        // Three runs of 10 workers: 8, 9, 7 placed: 24 of 30.
        let even = Counts::from_runs(&[(0, 8.0, 10.0), (1, 9.0, 10.0), (2, 7.0, 10.0)]);
        let s = even.share();
        assert_eq!((s.p, s.runs), (0.8, 3));
        assert_eq!(even.totals(), (24.0, 30.0));
        // The runs vary less than binomial draws would: the design effect is 1, Wilson's
        // interval of 24 of 30 at t(2).
        let (lo, hi) = wilson(0.8, 30.0, t95(2.0));
        assert_eq!((s.lo, s.hi), (lo, hi));
        // Runs that vary much more: 10, 10, 4 of 10 (the same 24 of 30): a wider interval.
        let spread = Counts::from_runs(&[(0, 10.0, 10.0), (1, 10.0, 10.0), (2, 4.0, 10.0)]).share();
        assert_eq!(spread.p, 0.8);
        assert!(spread.lo < s.lo && spread.hi > s.hi, "{spread:?} {s:?}");
        // The design effect by hand: residuals (10 - 8)/30, (10 - 8)/30, (4 - 8)/30; between-run
        // variance 3/2 x 24/900; binomial 0.8 x 0.2 / 30.
        let deff = 1.5 * 24.0 / 900.0 / (0.16 / 30.0);
        let (lo, hi) = wilson(0.8, 30.0 / deff, t95(2.0));
        assert!((spread.lo - lo).abs() < 1e-12 && (spread.hi - hi).abs() < 1e-12);
        // A run without unsuccessful workers has no share and is not kept.
        let mut c = even.clone();
        c.insert(7, 0.0, 0.0);
        assert_eq!(c, even);
        // One run: a share, no interval; two runs: an interval.
        let one = Counts::from_runs(&[(0, 3.0, 4.0)]).share();
        assert!(one.p == 0.75 && one.lo.is_nan() && one.hi.is_nan());
        let two = Counts::from_runs(&[(0, 3.0, 4.0), (1, 2.0, 4.0)]).share();
        assert!(two.p == 0.625 && two.lo > 0.0 && two.hi < 1.0 && two.runs == 2, "{two:?}");
        assert!(Counts::default().share().p.is_nan());
    }

    #[test]
    fn at_the_ceiling_every_interval_keeps_a_width() {
        // Ten runs, every unsuccessful worker placed in every run: 100 %, and the per-run mean's
        // interval collapses to nothing, but the pooled one does not.
        let all: Vec<(u64, f64, f64)> = (0..10).map(|r| (r, 3.0 + (r % 3) as f64, 3.0 + (r % 3) as f64)).collect();
        let full = Counts::from_runs(&all);
        let per_run = Estimate::of(&[100.0; 10]);
        assert_eq!(per_run.ci95, 0.0, "the per-run interval collapses");
        let s = full.share();
        assert_eq!((s.p, s.hi), (1.0, 1.0));
        assert!(s.lo < 0.9 && s.lo > 0.7, "{s:?}");
        // And at 0 %.
        let none = Counts::from_runs(&all.iter().map(|&(r, _, n)| (r, 0.0, n)).collect::<Vec<_>>()).share();
        assert!(none.p == 0.0 && none.lo == 0.0 && none.hi > 0.1 && none.hi < 0.3, "{none:?}");
        // Two methods both at the ceiling on the same seeds: their difference is 0, and its
        // interval straddles 0 with a width, so "higher" can be neither shown nor refuted.
        let d = share_diff(&full, &full);
        assert_eq!(d.p, 0.0);
        assert!(d.lo < -0.1 && d.hi > 0.1, "{d:?}");
    }

    #[test]
    fn differences_of_shares_are_paired_by_run_when_they_can_be() {
        // Ten runs; B moves with A run by run, one worker of ten below: pairing narrows the
        // interval.
        let ks = [9.0, 5.0, 8.0, 4.0, 7.0, 6.0, 9.0, 3.0, 8.0, 5.0];
        let a = Counts::from_runs(&ks.iter().enumerate().map(|(r, &k)| (r as u64, k, 10.0)).collect::<Vec<_>>());
        let b = Counts::from_runs(&ks.iter().enumerate().map(|(r, &k)| (r as u64, k - 1.0, 10.0)).collect::<Vec<_>>());
        let paired = share_diff(&a, &b);
        assert!((paired.p - 0.1).abs() < 1e-12 && paired.runs == 10);
        // The same runs under other names: nothing to pair, independent.
        let b_elsewhere = Counts(b.0.iter().map(|(r, c)| (r + 100, *c)).collect());
        let unpaired = share_diff(&a, &b_elsewhere);
        assert!((unpaired.p - 0.1).abs() < 1e-12);
        assert!(paired.hi - paired.lo < unpaired.hi - unpaired.lo, "{paired:?} {unpaired:?}");
        // Unpaired is Newcombe's interval of the two shares.
        let (sa, sb) = (a.share(), b.share());
        assert_eq!((unpaired.lo, unpaired.hi), newcombe(sa.p, (sa.lo, sa.hi), sb.p, (sb.lo, sb.hi), 0.0));
        // Paired, by hand: the residuals move together; their covariance over the variances.
        let (pa, va, na) = a.spread();
        let (pb, vb, nb) = b.spread();
        let (ea, eb) = (a.residuals(pa, na), b.residuals(pb, nb));
        let cov = 10.0 / 9.0 * ea.values().zip(eb.values()).map(|(x, y)| x * y).sum::<f64>();
        let phi = cov / (va * vb).sqrt();
        assert!(phi > 0.5 && phi <= 1.0, "{phi}");
        assert_eq!((paired.lo, paired.hi), newcombe(sa.p, (sa.lo, sa.hi), sb.p, (sb.lo, sb.hi), phi));
        // Only the common runs are paired.
        let mut longer = a.clone();
        longer.insert(19, 0.0, 10.0);
        assert_eq!(share_diff(&longer, &b), paired);
        // Runs of other arenas are not paired, whatever their indices.
        assert_eq!(share_diff_independent(&a, &b), unpaired);
        // A share at the ceiling has no spread to correlate: paired, but as if independent,
        // whichever side it is on.
        let full = Counts::from_runs(&(0..10).map(|r| (r, 10.0, 10.0)).collect::<Vec<_>>());
        let sf = full.share();
        assert_eq!(
            (share_diff(&full, &a).lo, share_diff(&full, &a).hi),
            newcombe(sf.p, (sf.lo, sf.hi), sa.p, (sa.lo, sa.hi), 0.0)
        );
        assert_eq!(
            (share_diff(&a, &full).lo, share_diff(&a, &full).hi),
            newcombe(sa.p, (sa.lo, sa.hi), sf.p, (sf.lo, sf.hi), 0.0)
        );
        // One side without an interval (one run): the difference has none either.
        let one = Counts::from_runs(&[(0, 5.0, 10.0)]);
        for d in [share_diff(&one, &a), share_diff(&a, &one)] {
            assert!(d.lo.is_nan() && d.hi.is_nan(), "{d:?}");
        }
        assert!(Counts::default().share().p.is_nan(), "no runs, no share");
        // Fewer than ten common runs: not paired (two runs' correlation is ±1 by construction).
        let (a2, b2) = (a.only(|r| r < 2), b.only(|r| r < 2));
        let (s2a, s2b) = (a2.share(), b2.share());
        assert_eq!(
            (share_diff(&a2, &b2).lo, share_diff(&a2, &b2).hi),
            newcombe(s2a.p, (s2a.lo, s2a.hi), s2b.p, (s2b.lo, s2b.hi), 0.0)
        );
    }

    #[test]
    fn the_correlation_of_two_shares_is_their_covariance_between_runs_over_their_variances() {
        // Ten runs of ten workers each; B goes with A only loosely.
        let ka = [9.0, 5.0, 8.0, 4.0, 7.0, 6.0, 9.0, 3.0, 8.0, 5.0];
        let kb = [9.0, 3.0, 8.0, 4.0, 3.0, 8.0, 9.0, 4.0, 7.0, 5.0];
        let runs = |ks: &[f64]| {
            Counts::from_runs(&ks.iter().enumerate().map(|(r, &k)| (r as u64, k, 10.0)).collect::<Vec<_>>())
        };
        let (a, b) = (runs(&ka), runs(&kb));
        // By hand: p = 64/100 and 60/100; residuals (k - 10p)/100; between-run variances
        // 10/9 x the sums of their squares, both above the binomial ones; the covariance alike.
        let (pa, pb) = (0.64, 0.60);
        let ea: Vec<f64> = ka.iter().map(|k| (k - 10.0 * pa) / 100.0).collect();
        let eb: Vec<f64> = kb.iter().map(|k| (k - 10.0 * pb) / 100.0).collect();
        let sum = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(u, v)| u * v).sum::<f64>();
        let (va, vb, cov) = (10.0 / 9.0 * sum(&ea, &ea), 10.0 / 9.0 * sum(&eb, &eb), 10.0 / 9.0 * sum(&ea, &eb));
        assert!(va > pa * (1.0 - pa) / 100.0 && vb > pb * (1.0 - pb) / 100.0, "between-run spreads rule");
        let phi = cov / (va * vb).sqrt();
        assert!(phi > 0.2 && phi < 0.9, "loosely: {phi}");
        let (sa, sb) = (a.share(), b.share());
        let d = share_diff(&a, &b);
        let (lo, hi) = newcombe(sa.p, (sa.lo, sa.hi), sb.p, (sb.lo, sb.hi), phi);
        assert!((d.lo - lo).abs() < 1e-12 && (d.hi - hi).abs() < 1e-12, "{d:?} {lo} {hi}");
        // Against each other in reverse order, the same correlation.
        let r = share_diff(&b, &a);
        let (lo, hi) = newcombe(sb.p, (sb.lo, sb.hi), sa.p, (sa.lo, sa.hi), phi);
        assert!((r.lo - lo).abs() < 1e-12 && (r.hi - hi).abs() < 1e-12);
        // Runs that go against each other widen it: a negative correlation, kept.
        let kc: Vec<f64> = ka.iter().map(|k| 12.0 - k).collect();
        let c = runs(&kc);
        let sc = c.share();
        let w = share_diff(&a, &c);
        let plain = newcombe(sa.p, (sa.lo, sa.hi), sc.p, (sc.lo, sc.hi), 0.0);
        assert!(w.lo < plain.0 && w.hi > plain.1, "{w:?} {plain:?}");
    }

    #[test]
    fn runs_are_kept_by_their_index() {
        let mut r = PerRun::default();
        assert!(r.is_empty());
        assert_eq!(r.len(), 0);
        r.insert(3, 1.5);
        r.insert(1, 0.5);
        assert!(!r.is_empty());
        assert_eq!((r.len(), r.values(), r.get(3), r.get(2)), (2, vec![0.5, 1.5], Some(1.5), None));
    }
}
