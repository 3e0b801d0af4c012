//! How every claim of the paper is judged from our numbers — all of them the same way.
//!
//! A comparative claim ("method 2 has more", "method 3 comes above method 1") is judged on the
//! difference of the two measures with its 95 % confidence interval: it **holds** when the
//! whole interval lies on the claimed side of 0, it **does not hold** when the whole interval
//! lies on the other side (or the two are exactly equal), and otherwise it is **not shown**:
//! the runs cannot tell. "About the same" and "about X %" are judged against a tolerance
//! stated with the claim: they hold when the whole interval lies within the tolerance, do not
//! hold when it lies wholly outside, and are not shown otherwise. A claim that cannot fail
//! with our set-up (method 1 has only five green foragers) is said to hold *by construction*.
//!
//! Which interval: for a count or a slope per run, Student's t on the per-run values, paired by
//! run where both sides ran on the same seeds (run k of every configuration uses seed + k, so
//! the robots start in the same places), and Welch's with the Welch–Satterthwaite degrees of
//! freedom otherwise. For a share pooled over runs (absorption), the interval for proportions
//! of [`crate::stats`] (Wilson's over the effective number of workers, Newcombe's for a
//! difference, paired by seed): it keeps a width when every run sits at 0 % or 100 %, where the
//! per-run t interval collapses to a point, so that no claim is decided by a degenerate
//! interval.

use crate::stats::{Counts, Estimate, PerRun, Share, share_diff, t95};

/// Tolerance for "about the same number of robots" (robots).
pub const ROBOTS_TOL: f64 = 0.5;
/// Tolerance for "about the same share" and "about X %" (percentage points).
pub const POINTS_TOL: f64 = 5.0;

/// What the numbers say of a claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Holds,
    DoesNotHold,
    /// The interval straddles the line: the runs cannot tell.
    NotShown,
    /// It cannot fail with our set-up.
    ByConstruction,
}

impl Verdict {
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::DoesNotHold => "does not hold",
            Verdict::NotShown => "not shown",
            Verdict::ByConstruction => "holds by construction",
        }
    }

    /// All of several parts: does not hold if one does not, holds if all do, else not shown.
    pub fn all(parts: &[Verdict]) -> Verdict {
        if parts.is_empty() {
            Verdict::NotShown
        } else if parts.contains(&Verdict::DoesNotHold) {
            Verdict::DoesNotHold
        } else if parts.iter().all(|v| matches!(v, Verdict::Holds | Verdict::ByConstruction)) {
            Verdict::Holds
        } else {
            Verdict::NotShown
        }
    }
}

/// An estimated difference (or any estimated quantity): its estimate and the ends of its 95 %
/// interval (NaN when there are too few runs), over `n` runs or pairs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diff {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

impl Diff {
    /// Nothing measured.
    pub const NONE: Diff = Diff { mean: f64::NAN, lo: f64::NAN, hi: f64::NAN, n: 0 };

    /// An estimate with a symmetric interval of half-width `ci`.
    pub fn sym(mean: f64, ci: f64, n: usize) -> Self {
        Diff { mean, lo: mean - ci, hi: mean + ci, n }
    }
    pub fn lo(&self) -> f64 {
        self.lo
    }
    pub fn hi(&self) -> f64 {
        self.hi
    }
    fn known(&self) -> bool {
        self.n >= 2 && self.lo.is_finite() && self.hi.is_finite() && self.mean.is_finite()
    }
    /// "+1.20 (95 % CI +0.40 to +2.00, n = 10)".
    pub fn show(&self) -> String {
        if self.known() {
            format!("{:+.2} (95 % CI {:+.2} to {:+.2}, n = {})", self.mean, self.lo, self.hi, self.n)
        } else {
            format!("{:+.2} (n = {}, no interval)", self.mean, self.n)
        }
    }
    /// "84.13 (95 % CI 64.44 to 103.82, n = 10)": a level, not a difference.
    pub fn show_level(&self) -> String {
        if self.known() {
            format!("{:.2} (95 % CI {:.2} to {:.2}, n = {})", self.mean, self.lo, self.hi, self.n)
        } else {
            format!("{:.2} (n = {}, no interval)", self.mean, self.n)
        }
    }

    /// `self - other` of two independent estimates: each end from the two intervals' distances
    /// to their estimates, combined in quadrature (the rule of Newcombe's interval, which is
    /// the half-widths in quadrature for symmetric ones).
    pub fn minus(&self, other: &Diff) -> Diff {
        let mean = self.mean - other.mean;
        let lo = mean - (self.mean - self.lo).hypot(other.hi - other.mean);
        let hi = mean + (self.hi - self.mean).hypot(other.mean - other.lo);
        Diff { mean, lo, hi, n: self.n.min(other.n) }
    }

    /// The same quantity with its estimate and interval shifted by `x` (a level against a
    /// value).
    fn shifted(&self, x: f64) -> Diff {
        Diff { mean: self.mean - x, lo: self.lo - x, hi: self.hi - x, n: self.n }
    }

    /// The opposite quantity.
    fn negated(&self) -> Diff {
        Diff { mean: -self.mean, lo: -self.hi, hi: -self.lo, n: self.n }
    }
}

impl From<Estimate> for Diff {
    fn from(e: Estimate) -> Self {
        Diff::sym(e.mean, e.ci95, e.n)
    }
}

/// A pooled share (or a difference of two) in percentage points.
impl From<Share> for Diff {
    fn from(s: Share) -> Self {
        Diff { mean: 100.0 * s.p, lo: 100.0 * s.lo, hi: 100.0 * s.hi, n: s.runs }
    }
}

/// `a - b` paired by run (the runs both have); unpaired (Welch) when fewer than two pairs.
pub fn diff(a: &PerRun, b: &PerRun) -> Diff {
    let pairs: Vec<f64> = a.0.iter().filter_map(|(run, x)| b.0.get(run).map(|y| x - y)).collect();
    if pairs.len() >= 2 {
        return Estimate::of(&pairs).into();
    }
    welch(&a.values(), &b.values())
}

/// `a - b` of two pooled shares, in percentage points, paired by run where they can be.
pub fn share_diff_points(a: &Counts, b: &Counts) -> Diff {
    share_diff(a, b).into()
}

/// `a - b` of two independent samples: Welch's interval, with the Welch–Satterthwaite degrees
/// of freedom.
pub fn welch(a: &[f64], b: &[f64]) -> Diff {
    let (ea, eb) = (Estimate::of(a), Estimate::of(b));
    let mean = ea.mean - eb.mean;
    let n = ea.n.min(eb.n);
    if n < 2 {
        return Diff { mean, lo: f64::NAN, hi: f64::NAN, n };
    }
    let var = |v: &[f64], m: f64| v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
    let (qa, qb) = (var(a, ea.mean) / ea.n as f64, var(b, eb.mean) / eb.n as f64);
    let se = (qa + qb).sqrt();
    let df = (qa + qb).powi(2) / (qa * qa / (ea.n - 1) as f64 + qb * qb / (eb.n - 1) as f64);
    // Two samples without spread: nothing to estimate the variance from, no interval wider
    // than none (df is 0 / 0).
    let ci = if se == 0.0 { 0.0 } else { t95(df) * se };
    Diff::sym(mean, ci, n)
}

/// "`d` > 0".
pub fn more(d: Diff) -> Verdict {
    if !d.known() {
        Verdict::NotShown
    } else if d.lo() > 0.0 {
        Verdict::Holds
    } else if d.hi() <= 0.0 {
        Verdict::DoesNotHold
    } else {
        Verdict::NotShown
    }
}

/// "`d` < 0".
pub fn less(d: Diff) -> Verdict {
    more(d.negated())
}

/// "`d` is about 0": within ±`tol`.
pub fn same(d: Diff, tol: f64) -> Verdict {
    if !d.known() {
        Verdict::NotShown
    } else if d.lo() >= -tol && d.hi() <= tol {
        Verdict::Holds
    } else if d.lo() > tol || d.hi() < -tol {
        Verdict::DoesNotHold
    } else {
        Verdict::NotShown
    }
}

/// "`e` is about `x`": within ±`tol` of it.
pub fn about(e: Diff, x: f64, tol: f64) -> Verdict {
    same(e.shifted(x), tol)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(mean: f64, ci: f64) -> Diff {
        Diff::sym(mean, ci, 10)
    }

    #[test]
    fn a_difference_holds_fails_or_is_not_shown_by_its_interval() {
        assert_eq!(more(d(1.0, 0.5)), Verdict::Holds);
        assert_eq!(more(d(-1.0, 0.5)), Verdict::DoesNotHold);
        assert_eq!(more(d(0.3, 0.9)), Verdict::NotShown, "+0.30 with a CI of ±0.9 shows nothing");
        assert_eq!(more(d(0.0, 0.0)), Verdict::DoesNotHold, "exactly equal is not more");
        assert_eq!(more(d(1.0, f64::NAN)), Verdict::NotShown, "no interval, no verdict");
        assert_eq!(more(Diff::sym(1.0, 0.1, 1)), Verdict::NotShown);
        assert_eq!(more(Diff::sym(1.0, 0.1, 2)), Verdict::Holds, "two runs are enough for an interval");
        // (Each with its other ends such that, taken for known, it would be decided.)
        for (lo, hi, mean) in [(f64::NAN, -0.5, -1.0), (0.5, f64::NAN, 1.0), (0.5, 2.0, f64::NAN)] {
            assert_eq!(more(Diff { mean, lo, hi, n: 10 }), Verdict::NotShown, "{lo} {hi} {mean}: no interval");
        }
        // An interval need not be symmetric: what counts is where its ends lie.
        assert_eq!(more(Diff { mean: 0.5, lo: 0.1, hi: 0.6, n: 10 }), Verdict::Holds);
        assert_eq!(less(Diff { mean: 0.5, lo: 0.1, hi: 0.6, n: 10 }), Verdict::DoesNotHold);
        assert_eq!(less(Diff { mean: -0.5, lo: -0.9, hi: 0.1, n: 10 }), Verdict::NotShown);
        assert_eq!(less(d(-1.0, 0.5)), Verdict::Holds);
        assert_eq!(less(d(1.0, 0.5)), Verdict::DoesNotHold);
        assert_eq!(less(d(-0.2, 0.5)), Verdict::NotShown);
    }

    #[test]
    fn about_the_same_needs_the_whole_interval_within_the_tolerance() {
        assert_eq!(same(d(0.5, 2.0), 5.0), Verdict::Holds);
        assert_eq!(same(d(-3.5, 10.9), 5.0), Verdict::NotShown, "a wide interval is not 'the same'");
        assert_eq!(same(d(9.0, 2.0), 5.0), Verdict::DoesNotHold);
        assert_eq!(same(d(-9.0, 2.0), 5.0), Verdict::DoesNotHold);
        assert_eq!(about(d(98.0, 1.5), 100.0, 5.0), Verdict::Holds);
        assert_eq!(about(d(84.0, 2.0), 76.0, 5.0), Verdict::DoesNotHold, "84 ± 2 is not about 76");
        assert_eq!(about(d(80.0, 4.0), 76.0, 5.0), Verdict::NotShown);
        // Touching the tolerance from outside is not wholly outside it; wholly below the
        // tolerance's top but reaching past its bottom is not shown either.
        assert_eq!(same(d(6.0, 1.0), 5.0), Verdict::NotShown, "5 to 7 touches +5");
        assert_eq!(same(d(-6.0, 1.0), 5.0), Verdict::NotShown, "-7 to -5 touches -5");
        assert_eq!(same(d(-3.0, 3.0), 5.0), Verdict::NotShown, "-6 to 0");
        assert_eq!(same(d(4.0, 1.0), 5.0), Verdict::Holds, "3 to 5 is within");
    }

    #[test]
    fn verdicts_and_differences_read_as_written() {
        let words: Vec<&str> = [Verdict::Holds, Verdict::DoesNotHold, Verdict::NotShown, Verdict::ByConstruction]
            .map(Verdict::text)
            .into();
        assert_eq!(words, ["holds", "does not hold", "not shown", "holds by construction"]);
        let x = Diff::sym(84.13, 19.69, 10);
        assert_eq!(x.show_level(), "84.13 (95 % CI 64.44 to 103.82, n = 10)");
        assert_eq!(Diff::sym(1.2, 0.8, 10).show(), "+1.20 (95 % CI +0.40 to +2.00, n = 10)");
        assert_eq!(Diff { n: 1, ..x }.show_level(), "84.13 (n = 1, no interval)");
        assert_eq!(Diff { n: 1, ..x }.show(), "+84.13 (n = 1, no interval)");
    }

    #[test]
    fn welch_by_hand() {
        // 1, 3 against 2, 6: means 2 and 4, variances 2 and 8, se^2 = 2/2 + 8/2 = 5; df by
        // Welch–Satterthwaite: 25 / (1/1 + 16/1) = 25/17.
        let w = welch(&[1.0, 3.0], &[2.0, 6.0]);
        assert_eq!((w.mean, w.n), (-2.0, 2));
        let ci = t95(25.0 / 17.0) * 5f64.sqrt();
        assert!((w.hi - w.mean - ci).abs() < 1e-12 && (w.mean - w.lo - ci).abs() < 1e-12, "{w:?}");
        // 1, 2, 3 against 2, 4, 6, 8: variances 1 and 20/3, se^2 = 1/3 + 5/3 = 2; df = 4 /
        // ((1/9)/2 + (25/9)/3) = 4 / (1/18 + 25/27) = 216/53.
        let w = welch(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0, 8.0]);
        assert_eq!((w.mean, w.n), (-3.0, 3));
        let ci = t95(216.0 / 53.0) * 2f64.sqrt();
        assert!((w.hi - w.mean - ci).abs() < 1e-12, "{w:?}");
        // Not min(n) - 1 = 2 degrees of freedom, as the table of old had it.
        assert!((w.hi - w.mean - t95(2.0) * 2f64.sqrt()).abs() > 0.5);
        // One side of one run: a mean, no interval; of none, not even a mean.
        let w = welch(&[1.0], &[2.0, 6.0]);
        assert_eq!((w.mean, w.n), (-3.0, 1));
        assert!(w.lo.is_nan() && w.hi.is_nan());
        let w = welch(&[], &[2.0, 6.0]);
        assert!(w.mean.is_nan() && w.lo.is_nan() && w.n == 0);
        // No spread on either side: an interval of no width, not NaN.
        let w = welch(&[1.0, 1.0], &[2.0, 2.0]);
        assert_eq!((w.mean, w.lo, w.hi), (-1.0, -1.0, -1.0));
    }

    #[test]
    fn a_claim_on_shares_at_the_ceiling_is_not_decided_by_a_collapsed_interval() {
        // Methods "3" and "4" both place every unsuccessful worker in every one of ten runs.
        let full: Vec<(u64, f64, f64)> = (0..10).map(|r| (r, 6.0 + (r % 2) as f64, 6.0 + (r % 2) as f64)).collect();
        let (a, b) = (Counts::from_runs(&full), Counts::from_runs(&full));
        let per_run = |c: &Counts| PerRun(c.0.iter().map(|(&r, &(k, n))| (r, 100.0 * k / n)).collect());
        // Per run: +0.00 (95 % CI +0.00 to +0.00): "4 > 3" would be refuted by a point.
        let t = diff(&per_run(&a), &per_run(&b));
        assert_eq!((t.lo, t.hi), (0.0, 0.0));
        assert_eq!(more(t), Verdict::DoesNotHold);
        // Pooled: an interval of some width around 0: not shown, either way; and not "the
        // same" within ±5 points either, with ten runs of six or seven workers.
        let p = share_diff_points(&a, &b);
        assert_eq!(p.mean, 0.0);
        assert!(p.lo < -5.0 && p.hi > 5.0, "{p:?}");
        assert_eq!((more(p), less(p), same(p, POINTS_TOL)), (Verdict::NotShown, Verdict::NotShown, Verdict::NotShown));
        // "About 100 %" is not shown by ten such runs: the level's interval reaches below 95.
        let level = Diff::from(a.share());
        assert_eq!(level.hi, 100.0);
        assert!(level.lo < 95.0, "{level:?}");
        assert_eq!(about(level, 100.0, POINTS_TOL), Verdict::NotShown);
        // A hundred such runs do show it.
        let many: Vec<(u64, f64, f64)> = (0..100).map(|r| (r, 6.0, 6.0)).collect();
        let level = Diff::from(Counts::from_runs(&many).share());
        assert_eq!(about(level, 100.0, POINTS_TOL), Verdict::Holds, "{level:?}");
    }

    #[test]
    fn a_quantity_shifted_or_negated_keeps_its_interval_around_it() {
        let x = Diff { mean: 80.0, lo: 70.0, hi: 85.0, n: 10 };
        assert_eq!(x.shifted(76.0), Diff { mean: 4.0, lo: -6.0, hi: 9.0, n: 10 });
        assert_eq!(x.negated(), Diff { mean: -80.0, lo: -85.0, hi: -70.0, n: 10 });
    }

    #[test]
    fn differences_of_independent_estimates_combine_their_ends() {
        let x = d(2.0, 3.0).minus(&d(1.0, 4.0));
        assert_eq!((x.mean, x.lo, x.hi), (1.0, -4.0, 6.0));
        // Asymmetric: 80 (70 to 85) minus 50 (45 to 60): 30, from 30 - hypot(10, 10) to
        // 30 + hypot(5, 5).
        let a = Diff { mean: 80.0, lo: 70.0, hi: 85.0, n: 10 };
        let b = Diff { mean: 50.0, lo: 45.0, hi: 60.0, n: 12 };
        let x = a.minus(&b);
        assert_eq!((x.mean, x.n), (30.0, 10));
        assert!((x.lo - (30.0 - 200f64.sqrt())).abs() < 1e-12 && (x.hi - (30.0 + 50f64.sqrt())).abs() < 1e-12);
    }

    #[test]
    fn parts_combine() {
        use Verdict::*;
        assert_eq!(Verdict::all(&[Holds, Holds, ByConstruction]), Holds);
        assert_eq!(Verdict::all(&[Holds, NotShown]), NotShown);
        assert_eq!(Verdict::all(&[Holds, NotShown, DoesNotHold]), DoesNotHold);
        assert_eq!(Verdict::all(&[]), NotShown);
    }

    #[test]
    fn differences_are_paired_by_run_when_they_can_be() {
        let a = PerRun::from_pairs(&[(0, 10.0), (1, 20.0), (2, 30.0)]);
        let b = PerRun::from_pairs(&[(0, 9.0), (1, 19.0), (2, 29.0), (7, 100.0)]);
        // Paired: every difference is 1, so the interval is 0 wide; unpaired it would be huge.
        let p = diff(&a, &b);
        assert_eq!((p.mean, p.lo, p.hi, p.n), (1.0, 1.0, 1.0, 3));
        let u = welch(&a.values(), &b.values());
        assert!(u.hi - u.lo > 20.0 && u.mean < 0.0, "{u:?}");
        // Too few common runs: unpaired.
        let c = PerRun::from_pairs(&[(5, 1.0), (6, 3.0)]);
        assert_eq!(diff(&a, &c), welch(&a.values(), &c.values()));
    }
}
