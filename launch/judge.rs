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
//! Differences are paired by run where both sides ran on the same seeds (run k of every
//! configuration uses seed + k, so the robots start in the same places), and unpaired
//! (Welch) otherwise.

use crate::stats::{Estimate, PerRun, t95};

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

/// An estimated difference (or any estimated quantity): its mean and the half-width of its
/// 95 % interval (NaN when there are too few runs), over `n` runs or pairs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diff {
    pub mean: f64,
    pub ci: f64,
    pub n: usize,
}

impl Diff {
    pub fn lo(&self) -> f64 {
        self.mean - self.ci
    }
    pub fn hi(&self) -> f64 {
        self.mean + self.ci
    }
    fn known(&self) -> bool {
        self.n >= 2 && self.ci.is_finite() && self.mean.is_finite()
    }
    /// "+1.20 (95 % CI +0.40 to +2.00, n = 10)".
    pub fn show(&self) -> String {
        if self.known() {
            format!("{:+.2} (95 % CI {:+.2} to {:+.2}, n = {})", self.mean, self.lo(), self.hi(), self.n)
        } else {
            format!("{:+.2} (n = {}, no interval)", self.mean, self.n)
        }
    }
    /// "84.13 (95 % CI 64.44 to 103.82, n = 10)": a level, not a difference.
    pub fn show_level(&self) -> String {
        if self.known() {
            format!("{:.2} (95 % CI {:.2} to {:.2}, n = {})", self.mean, self.lo(), self.hi(), self.n)
        } else {
            format!("{:.2} (n = {}, no interval)", self.mean, self.n)
        }
    }

    /// `self - other` of two independent estimates (the intervals combined in quadrature).
    pub fn minus(&self, other: &Diff) -> Diff {
        Diff { mean: self.mean - other.mean, ci: self.ci.hypot(other.ci), n: self.n.min(other.n) }
    }
}

impl From<Estimate> for Diff {
    fn from(e: Estimate) -> Self {
        Diff { mean: e.mean, ci: e.ci95, n: e.n }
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

/// `a - b` of two independent samples (Welch, conservative df = min(n) - 1).
pub fn welch(a: &[f64], b: &[f64]) -> Diff {
    let (ea, eb) = (Estimate::of(a), Estimate::of(b));
    let mean = ea.mean - eb.mean;
    if ea.n < 2 || eb.n < 2 {
        return Diff { mean, ci: f64::NAN, n: ea.n.min(eb.n) };
    }
    let var = |v: &[f64], m: f64| v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
    let se = (var(a, ea.mean) / ea.n as f64 + var(b, eb.mean) / eb.n as f64).sqrt();
    Diff { mean, ci: t95(ea.n.min(eb.n) - 1) * se, n: ea.n.min(eb.n) }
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
    more(Diff { mean: -d.mean, ..d })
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
    same(Diff { mean: e.mean - x, ..e }, tol)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(mean: f64, ci: f64) -> Diff {
        Diff { mean, ci, n: 10 }
    }

    #[test]
    fn a_difference_holds_fails_or_is_not_shown_by_its_interval() {
        assert_eq!(more(d(1.0, 0.5)), Verdict::Holds);
        assert_eq!(more(d(-1.0, 0.5)), Verdict::DoesNotHold);
        assert_eq!(more(d(0.3, 0.9)), Verdict::NotShown, "+0.30 with a CI of ±0.9 shows nothing");
        assert_eq!(more(d(0.0, 0.0)), Verdict::DoesNotHold, "exactly equal is not more");
        assert_eq!(more(d(1.0, f64::NAN)), Verdict::NotShown, "no interval, no verdict");
        assert_eq!(more(Diff { mean: 1.0, ci: 0.1, n: 1 }), Verdict::NotShown);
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
        let x = Diff { mean: 84.13, ci: 19.69, n: 10 };
        assert_eq!(x.show_level(), "84.13 (95 % CI 64.44 to 103.82, n = 10)");
        assert_eq!(Diff { mean: 1.2, ci: 0.8, n: 10 }.show(), "+1.20 (95 % CI +0.40 to +2.00, n = 10)");
        assert_eq!(Diff { n: 1, ..x }.show_level(), "84.13 (n = 1, no interval)");
        assert_eq!(Diff { n: 1, ..x }.show(), "+84.13 (n = 1, no interval)");
    }

    #[test]
    fn welch_by_hand() {
        // 1, 3 against 2, 6: means 2 and 4, variances 2 and 8, se = sqrt(2/2 + 8/2) = sqrt 5,
        // df = 1 (the smaller sample less one).
        let w = welch(&[1.0, 3.0], &[2.0, 6.0]);
        assert_eq!((w.mean, w.n), (-2.0, 2));
        assert!((w.ci - 12.706 * 5f64.sqrt()).abs() < 1e-12, "{w:?}");
        // 1, 2, 3 against 2, 4, 6, 8: variances 1 and 20/3, se = sqrt(1/3 + 5/3) = sqrt 2, df 2.
        let w = welch(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0, 8.0]);
        assert_eq!((w.mean, w.n), (-3.0, 3));
        assert!((w.ci - 4.303 * 2f64.sqrt()).abs() < 1e-12, "{w:?}");
        // One side of one run: a mean, no interval.
        let w = welch(&[1.0], &[2.0, 6.0]);
        assert_eq!((w.mean, w.n), (-3.0, 1));
        assert!(w.ci.is_nan());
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
        assert_eq!((p.mean, p.ci, p.n), (1.0, 0.0, 3));
        let u = welch(&a.values(), &b.values());
        assert!(u.ci > 10.0 && u.mean < 0.0, "{u:?}");
        // Too few common runs: unpaired.
        let c = PerRun::from_pairs(&[(5, 1.0), (6, 3.0)]);
        assert_eq!(diff(&a, &c), welch(&a.values(), &c.values()));
        let x = d(2.0, 3.0).minus(&d(1.0, 4.0));
        assert_eq!((x.mean, x.ci), (1.0, 5.0));
    }
}
