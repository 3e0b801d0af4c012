//! The paper's claims (PAPER X1, PAPER X2, PAPER F1, PAPER F2, PAPER F3, PAPER F4), each judged
//! from our numbers by the rules of [`crate::judge`]: a difference with its 95 % interval,
//! "about" against a stated tolerance. Claims on absorption are judged on the share pooled over
//! runs (PAPER X5), whose interval keeps a width at a 0 % or 100 % ceiling.

use std::collections::BTreeMap;

use chapar_core::scenario::Method;

use crate::judge::{Diff, POINTS_TOL, ROBOTS_TOL, Verdict, about, diff, less, more, same, share_diff_points};
use crate::report::{EXP1_ENVS, Measures};
use crate::stats::{Counts, PerRun, linear_fit, share_diff_independent};

/// One claim of the paper and what our numbers say of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    pub source: &'static str,
    pub text: String,
    pub verdict: Verdict,
    pub numbers: String,
}

/// The numbers the paper's claims are judged on.
#[derive(Debug, Clone, Default)]
pub struct PaperNumbers {
    /// (env, method) → measures, experiment 1.
    pub exp1: BTreeMap<(String, Method), Measures>,
    /// method → measures, experiment 2 (method 4 with its omniscient station, PAPER K1).
    pub exp2: BTreeMap<Method, Measures>,
    /// Method 4 in experiment 2 under the other reading of PAPER K1: its station hears only
    /// what reaches it, the couriers carrying the rest.
    pub exp2_heard: Option<Measures>,
}

impl PaperNumbers {
    /// These numbers for the runs before `runs` only (the paper's ten runs of a longer sweep).
    pub fn first(&self, runs: u64) -> PaperNumbers {
        PaperNumbers {
            exp1: self.exp1.iter().map(|(k, m)| (k.clone(), m.first(runs))).collect(),
            exp2: self.exp2.iter().map(|(k, m)| (*k, m.first(runs))).collect(),
            exp2_heard: self.exp2_heard.as_ref().map(|m| m.first(runs)),
        }
    }
}

/// A pooled share as a level in percent, with its interval.
fn level(c: &Counts) -> Diff {
    Diff::from(c.share())
}

/// "95.23 (95 % CI 93.10 to 96.80, n = 100) % (per-run mean 95.57 %)".
fn show_share(m: &Measures) -> String {
    format!("{} % (per-run mean {:.2} %)", level(&m.absorbed).show_level(), m.absorption.est().mean)
}

/// How the claims are judged, for the summaries.
pub fn rules() -> String {
    format!(
        "Each claim is judged on the difference of the two measures with its 95 % confidence interval, paired by seed where both ran on the same seeds: it **holds** when the whole interval lies on the claimed side of 0, **does not hold** when it lies wholly on the other side (or the two are exactly equal), and is **not shown** when the interval straddles 0. \"About the same\" and \"about X %\" hold when the whole interval lies within ±{ROBOTS_TOL} robots or ±{POINTS_TOL} percentage points, do not hold when it lies wholly outside, and are not shown otherwise. Counts and slopes per run get Student's t intervals (Welch's with the Welch–Satterthwaite degrees of freedom where runs are not paired); absorption is the share pooled over runs (absorbed over unsuccessful), with Wilson's interval over the effective number of workers and Newcombe's for a difference (`launch/stats.rs`), which keeps a width when every run sits at 0 % or 100 %."
    )
}

/// Per run, `f` of the values of every environment (in [`EXP1_ENVS`] order), for the runs that
/// every environment has.
fn across_envs(n: &PaperNumbers, m: Method, pick: fn(&Measures) -> &PerRun, f: impl Fn(&[f64]) -> f64) -> PerRun {
    let series: Vec<&PerRun> =
        EXP1_ENVS.iter().filter_map(|(e, _)| n.exp1.get(&(e.to_string(), m)).map(pick)).collect();
    let mut out = PerRun::default();
    if series.len() != EXP1_ENVS.len() {
        return out;
    }
    for &run in series[0].0.keys() {
        let ys: Option<Vec<f64>> = series.iter().map(|s| s.get(run)).collect();
        if let Some(ys) = ys {
            out.insert(run, f(&ys));
        }
    }
    out
}

/// Judge every claim of PAPER X1 and PAPER X2 that the numbers cover.
pub fn claims(n: &PaperNumbers) -> Vec<Claim> {
    let mut out = Vec::new();
    let get = |env: &str, m: Method| n.exp1.get(&(env.to_string(), m));
    let have_exp1 =
        EXP1_ENVS.iter().all(|(e, _)| get(e, Method::STATIC).is_some() && get(e, Method::DYNAMIC).is_some());
    if have_exp1 {
        let pick = |env: &str, m: Method, f: fn(&Measures) -> &PerRun| get(env, m).map(f).cloned().unwrap_or_default();
        let succ = |env: &str, m| pick(env, m, |x| &x.successful);
        // PAPER X1, Fig. 3 right.
        let d = diff(&succ("3g3b", Method::DYNAMIC), &succ("3g3b", Method::STATIC));
        out.push(Claim {
            source: "X1, Fig. 3 right",
            text: "In 3G3B both methods have the same number of successful robots before the threshold".into(),
            verdict: same(d, ROBOTS_TOL),
            numbers: format!("dynamic - static = {}", d.show()),
        });
        let gaps: Vec<_> = EXP1_ENVS[1..]
            .iter()
            .map(|(e, _)| (e.to_uppercase(), diff(&succ(e, Method::DYNAMIC), &succ(e, Method::STATIC))))
            .collect();
        out.push(Claim {
            source: "X1, Fig. 3 right",
            text: "In 4G2B, 5G1B and 6G0B method 2 (dynamic) has more successful robots than method 1".into(),
            verdict: Verdict::all(&gaps.iter().map(|(_, d)| more(*d)).collect::<Vec<_>>()),
            numbers: format!(
                "dynamic - static: {}",
                gaps.iter().map(|(e, d)| format!("{e} {}", d.show())).collect::<Vec<_>>().join("; ")
            ),
        });
        let xs: Vec<f64> = (0..EXP1_ENVS.len()).map(|i| i as f64).collect();
        let gap_slope = {
            let mut per_run = PerRun::default();
            for &run in succ("3g3b", Method::DYNAMIC).0.keys() {
                let gap: Option<Vec<f64>> = EXP1_ENVS
                    .iter()
                    .map(|(e, _)| Some(succ(e, Method::DYNAMIC).get(run)? - succ(e, Method::STATIC).get(run)?))
                    .collect();
                if let Some(g) = gap {
                    per_run.insert(run, linear_fit(&xs, &g).0);
                }
            }
            Diff::from(per_run.est())
        };
        out.push(Claim {
            source: "X1, Fig. 3 right",
            text: "The gap grows from the first environment to the fourth".into(),
            verdict: more(gap_slope),
            numbers: format!("growth of the gap per environment (slope, per seed) {}", gap_slope.show()),
        });
        // PAPER X1, Fig. 3 left: the slope of each method's curve, per seed.
        let greens: Vec<f64> = EXP1_ENVS.iter().map(|(_, g)| *g).collect();
        let slope = |m| across_envs(n, m, |x| &x.green_found, |ys| linear_fit(&greens, ys).0);
        let (s1, s2) = (slope(Method::STATIC), slope(Method::DYNAMIC));
        let d = diff(&s2, &s1);
        out.push(Claim {
            source: "X1, Fig. 3 left",
            text: "Method 2's curve of green spots found before the threshold is steeper than method 1's".into(),
            verdict: more(d),
            numbers: format!(
                "slope per extra green spot: dynamic {:.3}, static {:.3}; dynamic - static = {}",
                s2.est().mean,
                s1.est().mean,
                d.show()
            ),
        });
        // PAPER X1, Fig. 4 right.
        let max1 = EXP1_ENVS
            .iter()
            .flat_map(|(e, _)| pick(e, Method::STATIC, |x| &x.deployed_green).values())
            .fold(0.0, f64::max);
        out.push(Claim {
            source: "X1, Fig. 4 right",
            text: "Method 1 never has more than 5 robots deployed in green spots before the threshold (only 5 green foragers)".into(),
            // Five green foragers that never change their color: it cannot be otherwise.
            verdict: if max1 <= 5.0 { Verdict::ByConstruction } else { Verdict::DoesNotHold },
            numbers: format!("largest in any run: {max1}; method 1's five green foragers keep their color (W1)"),
        });
        let mean_over = |m| across_envs(n, m, |x| &x.deployed_green, |ys| ys.iter().sum::<f64>() / ys.len() as f64);
        let d = diff(&mean_over(Method::DYNAMIC), &mean_over(Method::STATIC));
        out.push(Claim {
            source: "X1, Fig. 4 right",
            text: "Method 2 has more robots deployed in green spots before the threshold than method 1".into(),
            verdict: more(d),
            numbers: format!("mean over the environments, dynamic - static = {}", d.show()),
        });
        let curve =
            |m| -> Vec<f64> { EXP1_ENVS.iter().map(|(e, _)| pick(e, m, |x| &x.deployed_green).est().mean).collect() };
        let (_, r2) = linear_fit(&xs, &curve(Method::DYNAMIC));
        let rise = Diff::from(across_envs(n, Method::DYNAMIC, |x| &x.deployed_green, |ys| linear_fit(&xs, ys).0).est());
        let bend = Diff::from(
            across_envs(n, Method::STATIC, |x| &x.deployed_green, |ys| (ys[3] - ys[2]) - (ys[1] - ys[0])).est(),
        );
        let linear = if r2 >= 0.9 { Verdict::Holds } else { Verdict::DoesNotHold };
        out.push(Claim {
            source: "X1, Fig. 4 right",
            text: "Method 2's curve rises linearly (slope > 0 and R² of the means ≥ 0.9), method 1's sub-linearly (its last step smaller than its first)".into(),
            verdict: Verdict::all(&[more(rise), linear, less(bend)]),
            numbers: format!(
                "dynamic slope {} with R² {r2:.2}; static last step - first step {}",
                rise.show(),
                bend.show()
            ),
        });
    }
    let have_exp2 = Method::paper_methods().all(|m| n.exp2.contains_key(&m));
    if have_exp2 {
        let a = |m: Method| n.exp2.get(&m).cloned().unwrap_or_default();
        let (m1, m2, m3) = (a(Method::STATIC), a(Method::DYNAMIC), a(Method::DECENTRALIZED));
        let pooled = |m: &Measures| level(&m.absorbed).mean;
        // PAPER K1: both readings of method 4's station, each with its claims.
        let readings = std::iter::once(("omniscient station", a(Method::CENTRALIZED)))
            .chain(n.exp2_heard.clone().map(|m| ("station hears what reaches it", m)));
        for (reading, m4) in readings {
            out.push(Claim {
                source: "X2, Fig. 4 left",
                text: format!("Method 4 (centralized, {reading}) absorbs 100 % of the unsuccessful robots"),
                verdict: about(level(&m4.absorbed), 100.0, POINTS_TOL),
                numbers: format!("method 4: {}, lowest run {:.1} %", show_share(&m4), m4.absorption.est().min),
            });
            let d = |x: &Measures, y: &Measures| share_diff_points(&x.absorbed, &y.absorbed);
            let (d41, d42, d43) = (d(&m4, &m1), d(&m4, &m2), d(&m4, &m3));
            out.push(Claim {
                source: "X2, Fig. 4 left",
                text: format!("Method 4 ({reading}) has the highest absorption"),
                verdict: Verdict::all(&[more(d41), more(d42), more(d43)]),
                numbers: format!(
                    "pooled: static {:.1} %, dynamic {:.1} %, decentralized {:.1} %, centralized {:.1} %; 4 - 1 = {}, 4 - 2 = {}, 4 - 3 = {} points",
                    pooled(&m1),
                    pooled(&m2),
                    pooled(&m3),
                    pooled(&m4),
                    d41.show(),
                    d42.show(),
                    d43.show()
                ),
            });
            let (d31, d32) = (d(&m3, &m1), d(&m3, &m2));
            out.push(Claim {
                source: "X2, Fig. 4 left",
                text: format!(
                    "Method 3 (decentralized) comes second: above methods 1 and 2, below method 4 ({reading})"
                ),
                verdict: Verdict::all(&[more(d31), more(d32), more(d43)]),
                numbers: format!("3 - 1 = {}, 3 - 2 = {}, 4 - 3 = {} points", d31.show(), d32.show(), d43.show()),
            });
        }
        let d21 = share_diff_points(&m2.absorbed, &m1.absorbed);
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Methods 1 and 2 absorb about the same share".into(),
            verdict: same(d21, POINTS_TOL),
            numbers: format!("dynamic - static = {} points", d21.show()),
        });
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Methods 1 and 2 absorb about 76 % each".into(),
            verdict: Verdict::all(&[
                about(level(&m1.absorbed), 76.0, POINTS_TOL),
                about(level(&m2.absorbed), 76.0, POINTS_TOL),
            ]),
            numbers: format!("static {}, dynamic {}", show_share(&m1), show_share(&m2)),
        });
    }
    out
}

/// The paper's order of the methods' absorption (PAPER X2), on pooled shares: 4 above 3, 3
/// above 1 and 2, 1 and 2 about the same.
pub fn paper_order(a1: &Counts, a2: &Counts, a3: &Counts, a4: &Counts) -> Verdict {
    let d = share_diff_points;
    Verdict::all(&[more(d(a4, a3)), more(d(a3, a1)), more(d(a3, a2)), same(d(a2, a1), POINTS_TOL)])
}

/// The robustness study's case of `set` killed at `tick` (`couriers@250`).
pub fn robustness_case(set: &str, tick: u64) -> String {
    format!("{set}@{tick}")
}

/// PAPER F1, PAPER F2, PAPER F3, judged from the robustness numbers by (case, method):
/// absorption after the threshold among the unsuccessful workers that survive (the failed ones
/// cannot be absorbed, and counting them would only measure that they failed), pooled over the
/// runs; the plain absorption is shown beside it. F2 and F3 are judged at each of `ticks`, the
/// times the Chapar agents were killed (from the start, at the threshold, during the decisions).
pub fn robustness_claims(m: &BTreeMap<(String, Method), Measures>, ticks: &[u64]) -> Vec<Claim> {
    let get = |case: &str, meth: Method| m.get(&(case.to_string(), meth));
    // (survivors, all unsuccessful) differences of `case` against no failure.
    let against_none = |case: &str, meth: Method| {
        let (x, none) = (get(case, meth)?, get("workers-0", meth)?);
        Some((
            share_diff_points(&x.absorbed_survivors, &none.absorbed_survivors),
            share_diff_points(&x.absorbed, &none.absorbed),
        ))
    };
    let show = |what: &str, (s, a): (Diff, Diff)| {
        format!("{what} - none: survivors {} points; all unsuccessful {} points", s.show(), a.show())
    };
    let mut out = Vec::new();
    for meth in [Method::STATIC, Method::DYNAMIC] {
        if let Some(x) = against_none("workers-5", meth) {
            out.push(Claim {
                source: "F1",
                text: format!(
                    "Method {}: when 5 of the 10 workers fail at the threshold, the others are absorbed about as well as before",
                    meth.number()
                ),
                verdict: same(x.0, POINTS_TOL),
                numbers: show("5 failures", x),
            });
        }
    }
    for &t in ticks {
        let when = if t <= 1 { format!("from the start (tick {t})") } else { format!("at tick {t}") };
        if let Some(x) = against_none(&robustness_case("couriers", t), Method::DECENTRALIZED) {
            out.push(Claim {
                source: "F2",
                text: format!("Method 3: losing its Chapars {when} only slows communication: absorption is about kept"),
                verdict: same(x.0, POINTS_TOL),
                numbers: show("3 couriers killed", x),
            });
        }
        let middle = against_none(&robustness_case("middle-station", t), Method::DECENTRALIZED);
        if let Some(x) = middle {
            out.push(Claim {
                source: "F2",
                text: format!("Method 3: losing the middle station {when} cuts the chain and lowers absorption"),
                verdict: less(x.0),
                numbers: show("middle station killed", x),
            });
        }
        if let (Some(x4), Some(x3)) =
            (against_none(&robustness_case("central-station", t), Method::CENTRALIZED), middle)
        {
            let more_than_3 = x4.0.minus(&x3.0);
            out.push(Claim {
                source: "F3",
                text: format!(
                    "Method 4: losing its only station {when} reduces absorption greatly, more than losing a station reduces method 3's"
                ),
                verdict: Verdict::all(&[less(x4.0), less(more_than_3)]),
                numbers: format!(
                    "{}; method 4's loss - method 3's = {} points",
                    show("method 4, station killed", x4),
                    more_than_3.show()
                ),
            });
        }
    }
    out
}

/// PAPER F4, judged on absorption pooled over runs, smallest against largest swarm (different
/// arenas, so the runs are not paired).
pub fn scale_claims(lo: u32, hi: u32, m: &BTreeMap<(u32, Method), Measures>) -> Vec<Claim> {
    if lo == hi {
        return Vec::new();
    }
    let d = |meth: Method| -> Option<Diff> {
        Some(share_diff_independent(&m.get(&(hi, meth))?.absorbed, &m.get(&(lo, meth))?.absorbed).into())
    };
    let mut out = Vec::new();
    let kept: Vec<(Method, Diff)> =
        [Method::STATIC, Method::DYNAMIC, Method::DECENTRALIZED].iter().filter_map(|&x| d(x).map(|v| (x, v))).collect();
    if kept.len() == 3 {
        out.push(Claim {
            source: "F4",
            text: "Methods 1-3 keep about their absorption from the smallest to the largest swarm".into(),
            verdict: Verdict::all(&kept.iter().map(|(_, v)| same(*v, POINTS_TOL)).collect::<Vec<_>>()),
            numbers: kept.iter().map(|(x, v)| format!("{x} {}", v.show())).collect::<Vec<_>>().join(", ")
                + &format!(" points, {hi} vs {lo} workers"),
        });
    }
    if let Some(v) = d(Method::CENTRALIZED) {
        out.push(Claim {
            source: "F4",
            text: "Method 4 does not scale: its absorption falls as the swarm grows".into(),
            verdict: less(v),
            numbers: format!("centralized {} points, {hi} vs {lo} workers", v.show()),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(values: &[f64]) -> PerRun {
        PerRun(values.iter().enumerate().map(|(i, v)| (i as u64, *v)).collect())
    }

    /// Absorption percentages as runs of 1000 unsuccessful workers each (so that a pooled share
    /// is as tight as the per-run spread of the made-up numbers allows).
    fn counts(pct: &[f64]) -> Counts {
        let mut c = Counts::default();
        for (i, p) in pct.iter().enumerate() {
            c.insert(i as u64, (p * 10.0).round(), 1000.0);
        }
        c
    }

    fn measures(successful: &[f64], green: &[f64], deployed: &[f64], absorption: &[f64]) -> Measures {
        Measures {
            successful: runs(successful),
            green_found: runs(green),
            deployed_green: runs(deployed),
            absorption: runs(absorption),
            absorbed: counts(absorption),
            ..Measures::default()
        }
    }

    /// Made-up numbers shaped exactly as the paper describes, with run-to-run noise.
    fn as_the_paper_says() -> PaperNumbers {
        let mut n = PaperNumbers::default();
        let noise = [0.0, 0.2, -0.1, 0.1, -0.2];
        let plus = |base: f64| noise.iter().map(|e| base + e).collect::<Vec<_>>();
        for (k, (env, g)) in EXP1_ENVS.iter().enumerate() {
            let k = k as f64;
            n.exp1.insert(
                (env.to_string(), Method::STATIC),
                measures(&plus(3.0 + 0.2 * k), &plus(g * 0.3), &plus(2.0 + 1.5 * k.sqrt()), &[]),
            );
            n.exp1.insert(
                (env.to_string(), Method::DYNAMIC),
                measures(&plus(3.0 + 1.1 * k), &plus(g * 0.6), &plus(2.0 + 1.5 * k), &[]),
            );
        }
        n.exp2.insert(Method::STATIC, measures(&[], &[], &[], &[75.0, 76.0, 77.0, 76.0, 76.0]));
        n.exp2.insert(Method::DYNAMIC, measures(&[], &[], &[], &[76.0, 75.5, 76.5, 77.0, 75.0]));
        n.exp2.insert(Method::DECENTRALIZED, measures(&[], &[], &[], &[87.0, 86.0, 88.0, 87.5, 86.5]));
        n.exp2.insert(Method::CENTRALIZED, measures(&[], &[], &[], &[100.0, 99.0, 100.0, 100.0, 99.5]));
        n
    }

    fn verdict(c: &[Claim], start: &str) -> Verdict {
        c.iter().find(|x| x.text.starts_with(start)).map(|x| x.verdict).unwrap_or_else(|| panic!("no claim `{start}`"))
    }

    #[test]
    fn every_claim_holds_on_numbers_shaped_like_the_papers() {
        let c = claims(&as_the_paper_says());
        assert_eq!(c.len(), 12);
        for claim in &c {
            assert!(matches!(claim.verdict, Verdict::Holds | Verdict::ByConstruction), "{claim:?}");
        }
        assert_eq!(verdict(&c, "Method 1 never has more than 5"), Verdict::ByConstruction);
    }

    #[test]
    fn experiment_1_is_judged_only_when_both_methods_ran_in_every_environment() {
        let texts = |n: &PaperNumbers| claims(n).into_iter().map(|c| c.text).collect::<Vec<_>>();
        let mut none = as_the_paper_says();
        none.exp1.clear();
        let mut static_only = as_the_paper_says();
        static_only.exp1.retain(|(_, m), _| *m == Method::STATIC);
        assert_eq!(texts(&static_only), texts(&none));
        assert!(texts(&none).len() < texts(&as_the_paper_says()).len());
    }

    #[test]
    fn the_numbers_shown_are_the_measured_ones() {
        // Worked out by hand from `as_the_paper_says`, where each run's noise is the same in
        // every environment and method, so that it cancels in every difference.
        let c = claims(&as_the_paper_says());
        let numbers = |start: &str| {
            c.iter().find(|x| x.text.starts_with(start)).map(|x| x.numbers.clone()).expect("a claim of that text")
        };
        // Successful: dynamic - static = (3 + 1.1 k) - (3 + 0.2 k) = 0.9 k in environment k.
        assert!(numbers("The gap grows").ends_with("+0.90 (95 % CI +0.90 to +0.90, n = 5)"), "{}", numbers("The gap"));
        // Green found: 0.3 g and 0.6 g for g green spots.
        assert!(
            numbers("Method 2's curve of green")
                .starts_with("slope per extra green spot: dynamic 0.600, static 0.300; dynamic - static = +0.30")
        );
        // Deployed: dynamic 2 + 1.5 k (slope 1.5, a line); static 2 + 1.5 sqrt(k), whose last
        // step minus its first is 1.5 (sqrt 3 - sqrt 2 - 1) = -1.02.
        let rise = numbers("Method 2's curve rises");
        assert!(rise.starts_with("dynamic slope +1.50 (95 % CI +1.50 to +1.50, n = 5) with R² 1.00"), "{rise}");
        assert!(rise.ends_with("static last step - first step -1.02 (95 % CI -1.02 to -1.02, n = 5)"), "{rise}");
        // Means over the environments: 2 + 1.5 x 1.5 = 4.25 and 2 + 1.5 x 1.0365 = 3.555.
        assert!(
            numbers("Method 2 has more robots").ends_with("dynamic - static = +0.70 (95 % CI +0.70 to +0.70, n = 5)")
        );
        assert!(
            numbers("Method 4 (omniscient station) has the highest")
                .starts_with("pooled: static 76.0 %, dynamic 76.0 %, decentralized 87.0 %, centralized 99.7 %")
        );
        let four = numbers("Method 4 (centralized, omniscient station) absorbs");
        assert!(four.ends_with("lowest run 99.0 %"), "{four}");
        // 4,985 of 5,000 pooled; the runs' mean the same.
        assert!(four.starts_with("method 4: 99.70 (95 % CI 98.44 to 99.94, n = 5) %"), "{four}");
        assert!(four.contains("% (per-run mean 99.70 %)"), "{four}");
        let rules = rules();
        assert!(rules.contains("±0.5 robots or ±5 percentage points"), "{rules}");
    }

    #[test]
    fn claims_fail_on_numbers_that_contradict_them() {
        let mut n = as_the_paper_says();
        // Method 3 comes first, clearly; method 4 falls to 90; method 1 absorbs 84.
        n.exp2.insert(Method::DECENTRALIZED, measures(&[], &[], &[], &[100.0, 100.0, 100.0, 100.0, 100.0]));
        n.exp2.insert(Method::CENTRALIZED, measures(&[], &[], &[], &[90.0, 91.0, 89.0, 90.0, 90.5]));
        n.exp2.insert(Method::STATIC, measures(&[], &[], &[], &[84.0, 85.0, 83.0, 84.0, 84.5]));
        // The dynamic method is clearly worse than the static one in 6G0B.
        n.exp1
            .insert(("6g0b".into(), Method::DYNAMIC), measures(&[1.0, 1.1, 0.9, 1.0, 1.2], &[1.0; 5], &[1.0; 5], &[]));
        let c = claims(&n);
        assert_eq!(verdict(&c, "Method 4 (centralized, omniscient station) absorbs 100 %"), Verdict::DoesNotHold);
        assert_eq!(verdict(&c, "Method 4 (omniscient station) has the highest"), Verdict::DoesNotHold);
        assert_eq!(verdict(&c, "Method 3 (decentralized) comes second"), Verdict::DoesNotHold, "it is first");
        assert_eq!(verdict(&c, "Methods 1 and 2 absorb about 76"), Verdict::DoesNotHold, "84 is not about 76");
        assert_eq!(verdict(&c, "Methods 1 and 2 absorb about the same"), Verdict::DoesNotHold, "8 points apart");
        assert_eq!(verdict(&c, "In 4G2B, 5G1B and 6G0B"), Verdict::DoesNotHold);
        assert_eq!(verdict(&c, "The gap grows"), Verdict::DoesNotHold);
        // Untouched claims still hold.
        assert_eq!(verdict(&c, "In 3G3B both methods"), Verdict::Holds);
    }

    #[test]
    fn a_claim_the_runs_cannot_decide_is_not_shown() {
        let mut n = as_the_paper_says();
        // Method 3 only a little above methods 1 and 2, with a lot of noise.
        n.exp2.insert(Method::DECENTRALIZED, measures(&[], &[], &[], &[60.0, 95.0, 70.0, 99.0, 81.0]));
        let c = claims(&n);
        assert_eq!(verdict(&c, "Method 3 (decentralized) comes second"), Verdict::NotShown);
        // Equal in the mean but too noisy to call "the same".
        n.exp1
            .insert(("3g3b".into(), Method::DYNAMIC), measures(&[1.0, 5.0, 2.0, 4.5, 2.5], &[0.9; 5], &[2.0; 5], &[]));
        assert_eq!(verdict(&claims(&n), "In 3G3B both methods"), Verdict::NotShown);
    }

    #[test]
    fn robustness_and_scale_claims_are_judged_the_same_way() {
        let surv = |v: &[f64]| Measures {
            absorption_survivors: runs(v),
            absorbed_survivors: counts(v),
            absorption: runs(v),
            absorbed: counts(v),
            ..Measures::default()
        };
        let mut m = BTreeMap::new();
        for meth in Method::paper_methods() {
            m.insert(("workers-0".to_string(), meth), surv(&[90.0, 91.0, 89.0, 90.0]));
        }
        m.insert(("workers-5".into(), Method::STATIC), surv(&[90.0, 92.0, 88.0, 90.5]));
        m.insert(("workers-5".into(), Method::DYNAMIC), surv(&[60.0, 62.0, 58.0, 61.0]));
        // From the start the couriers matter (a loss of 10 points), at the threshold not.
        let case = robustness_case;
        m.insert((case("couriers", 1), Method::DECENTRALIZED), surv(&[80.0, 81.0, 79.0, 80.0]));
        m.insert((case("couriers", 250), Method::DECENTRALIZED), surv(&[70.0, 95.0, 80.0, 99.0]));
        m.insert((case("middle-station", 1), Method::DECENTRALIZED), surv(&[80.0, 81.0, 79.0, 80.0]));
        m.insert((case("middle-station", 250), Method::DECENTRALIZED), surv(&[90.0, 91.0, 89.0, 90.5]));
        m.insert((case("central-station", 1), Method::CENTRALIZED), surv(&[50.0, 52.0, 49.0, 51.0]));
        m.insert((case("central-station", 250), Method::CENTRALIZED), surv(&[90.0, 91.0, 89.0, 90.0]));
        let c = robustness_claims(&m, &[1, 250]);
        assert_eq!(c.len(), 2 + 2 * 3, "F1 twice, F2 twice and F3 once a time");
        assert_eq!(verdict(&c, "Method 1: when 5"), Verdict::Holds);
        assert_eq!(verdict(&c, "Method 2: when 5"), Verdict::DoesNotHold);
        assert_eq!(verdict(&c, "Method 3: losing its Chapars from the start (tick 1)"), Verdict::DoesNotHold);
        assert_eq!(verdict(&c, "Method 3: losing its Chapars at tick 250"), Verdict::NotShown);
        assert_eq!(verdict(&c, "Method 3: losing the middle station from the start"), Verdict::Holds);
        assert_eq!(verdict(&c, "Method 3: losing the middle station at tick 250"), Verdict::NotShown);
        assert_eq!(verdict(&c, "Method 4: losing its only station from the start"), Verdict::Holds);
        // At 250 method 4 loses nothing: a difference of 0 within an interval, not shown.
        assert_eq!(verdict(&c, "Method 4: losing its only station at tick 250"), Verdict::NotShown);
        // A time without runs is not judged.
        assert_eq!(robustness_claims(&m, &[300]).len(), 2);
        let mut s = BTreeMap::new();
        for meth in Method::paper_methods() {
            s.insert((10, meth), surv(&[90.0, 91.0, 89.0]));
            s.insert((500, meth), surv(&[89.0, 91.0, 90.0]));
        }
        let c = scale_claims(10, 500, &s);
        assert_eq!(verdict(&c, "Methods 1-3 keep"), Verdict::Holds);
        assert_eq!(verdict(&c, "Method 4 does not scale"), Verdict::NotShown, "the same, so no fall shown");
        s.insert((500, Method::CENTRALIZED), surv(&[95.0, 96.0, 95.5]));
        assert_eq!(verdict(&scale_claims(10, 500, &s), "Method 4 does not scale"), Verdict::DoesNotHold, "it rose");
        s.insert((500, Method::CENTRALIZED), surv(&[70.0, 71.0, 70.5]));
        assert_eq!(verdict(&scale_claims(10, 500, &s), "Method 4 does not scale"), Verdict::Holds);
    }

    #[test]
    fn both_readings_of_method_4_are_judged_and_ten_runs_are_judged_on_their_own() {
        let mut n = as_the_paper_says();
        let c = claims(&n);
        assert!(!c.iter().any(|x| x.text.contains("hears what reaches it")), "no runs of that reading, no claim");
        // The station that hears only what reaches it absorbs 90 % (made up): above methods
        // 1-3, short of 100 %.
        n.exp2_heard = Some(measures(&[], &[], &[], &[90.0, 91.0, 89.0, 90.0, 90.0]));
        let c = claims(&n);
        assert_eq!(c.len(), 12 + 3);
        assert_eq!(verdict(&c, "Method 4 (centralized, omniscient station) absorbs 100 %"), Verdict::Holds);
        assert_eq!(
            verdict(&c, "Method 4 (centralized, station hears what reaches it) absorbs 100 %"),
            Verdict::DoesNotHold
        );
        assert_eq!(verdict(&c, "Method 4 (station hears what reaches it) has the highest"), Verdict::Holds);
        // The first runs only: here the first two, whose numbers are their own.
        let two = n.first(2);
        assert_eq!(two.exp2[&Method::STATIC].absorption.values(), vec![75.0, 76.0]);
        assert_eq!(two.exp2[&Method::STATIC].absorbed.totals(), (1510.0, 2000.0));
        assert_eq!(two.exp2_heard.as_ref().map(|m| m.absorbed.runs()), Some(2));
        assert!(two.exp1.values().all(|m| m.successful.len() == 2));
    }

    #[test]
    fn the_papers_order_is_judged_on_pooled_shares() {
        let (a1, a2, a3, a4) = (counts(&[76.0; 5]), counts(&[76.5; 5]), counts(&[87.0; 5]), counts(&[99.0; 5]));
        assert_eq!(paper_order(&a1, &a2, &a3, &a4), Verdict::Holds);
        assert_eq!(paper_order(&a1, &a2, &a4, &a3), Verdict::DoesNotHold, "3 above 4");
        // Every method at 100 % in ten runs of six workers: nothing is shown, and nothing refuted.
        let full = Counts((0..10).map(|r| (r, (6.0, 6.0))).collect());
        assert_eq!(paper_order(&full, &full, &full, &full), Verdict::NotShown);
    }
}
