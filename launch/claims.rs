//! The paper's claims (PAPER X1, PAPER X2, PAPER F1, PAPER F2, PAPER F3, PAPER F4), each judged
//! from our numbers by the rules of [`crate::judge`]: a difference with its 95 % interval,
//! "about" against a stated tolerance.

use std::collections::BTreeMap;

use chapar_core::scenario::Method;

use crate::judge::{Diff, POINTS_TOL, ROBOTS_TOL, Verdict, about, diff, less, more, same, welch};
use crate::report::{EXP1_ENVS, Measures};
use crate::stats::{PerRun, linear_fit};

/// One claim of the paper and what our numbers say of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    pub source: &'static str,
    pub text: &'static str,
    pub verdict: Verdict,
    pub numbers: String,
}

/// The numbers the paper's claims are judged on.
#[derive(Debug, Clone, Default)]
pub struct PaperNumbers {
    /// (env, method) → measures, experiment 1.
    pub exp1: BTreeMap<(String, Method), Measures>,
    /// method → measures, experiment 2.
    pub exp2: BTreeMap<Method, Measures>,
}

/// How the claims are judged, for the summaries.
pub fn rules() -> String {
    format!(
        "Each claim is judged on the difference of the two measures with its 95 % confidence interval, paired by seed where both ran on the same seeds: it **holds** when the whole interval lies on the claimed side of 0, **does not hold** when it lies wholly on the other side (or the two are exactly equal), and is **not shown** when the interval straddles 0. \"About the same\" and \"about X %\" hold when the whole interval lies within ±{ROBOTS_TOL} robots or ±{POINTS_TOL} percentage points, do not hold when it lies wholly outside, and are not shown otherwise."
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
            text: "In 3G3B both methods have the same number of successful robots before the threshold",
            verdict: same(d, ROBOTS_TOL),
            numbers: format!("dynamic - static = {}", d.show()),
        });
        let gaps: Vec<_> = EXP1_ENVS[1..]
            .iter()
            .map(|(e, _)| (e.to_uppercase(), diff(&succ(e, Method::DYNAMIC), &succ(e, Method::STATIC))))
            .collect();
        out.push(Claim {
            source: "X1, Fig. 3 right",
            text: "In 4G2B, 5G1B and 6G0B method 2 (dynamic) has more successful robots than method 1",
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
            text: "The gap grows from the first environment to the fourth",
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
            text: "Method 2's curve of green spots found before the threshold is steeper than method 1's",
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
            text: "Method 1 never has more than 5 robots deployed in green spots before the threshold (only 5 green foragers)",
            // Five green foragers that never change their color: it cannot be otherwise.
            verdict: if max1 <= 5.0 { Verdict::ByConstruction } else { Verdict::DoesNotHold },
            numbers: format!("largest in any run: {max1}; method 1's five green foragers keep their color (W1)"),
        });
        let mean_over = |m| across_envs(n, m, |x| &x.deployed_green, |ys| ys.iter().sum::<f64>() / ys.len() as f64);
        let d = diff(&mean_over(Method::DYNAMIC), &mean_over(Method::STATIC));
        out.push(Claim {
            source: "X1, Fig. 4 right",
            text: "Method 2 has more robots deployed in green spots before the threshold than method 1",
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
            text: "Method 2's curve rises linearly (slope > 0 and R² of the means ≥ 0.9), method 1's sub-linearly (its last step smaller than its first)",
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
        let a = |m: Method| n.exp2.get(&m).map(|x| x.absorption.clone()).unwrap_or_default();
        let (a1, a2, a3, a4) =
            (a(Method::STATIC), a(Method::DYNAMIC), a(Method::DECENTRALIZED), a(Method::CENTRALIZED));
        let show = format!(
            "static {:.1} %, dynamic {:.1} %, decentralized {:.1} %, centralized {:.1} %",
            a1.est().mean,
            a2.est().mean,
            a3.est().mean,
            a4.est().mean
        );
        let e4 = Diff::from(a4.est());
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Method 4 (centralized) absorbs 100 % of the unsuccessful robots",
            verdict: about(e4, 100.0, POINTS_TOL),
            numbers: format!("method 4: {} %, lowest run {:.1} %", e4.show_level(), a4.est().min),
        });
        let (d41, d42, d43) = (diff(&a4, &a1), diff(&a4, &a2), diff(&a4, &a3));
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Method 4 has the highest absorption",
            verdict: Verdict::all(&[more(d41), more(d42), more(d43)]),
            numbers: format!("{show}; 4 - 1 = {}, 4 - 2 = {}, 4 - 3 = {}", d41.show(), d42.show(), d43.show()),
        });
        let (d31, d32) = (diff(&a3, &a1), diff(&a3, &a2));
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Method 3 (decentralized) comes second: above methods 1 and 2, below method 4",
            verdict: Verdict::all(&[more(d31), more(d32), more(d43)]),
            numbers: format!("3 - 1 = {}, 3 - 2 = {}, 4 - 3 = {}", d31.show(), d32.show(), d43.show()),
        });
        let d21 = diff(&a2, &a1);
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Methods 1 and 2 absorb about the same share",
            verdict: same(d21, POINTS_TOL),
            numbers: format!("dynamic - static = {} points", d21.show()),
        });
        let (e1, e2) = (Diff::from(a1.est()), Diff::from(a2.est()));
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Methods 1 and 2 absorb about 76 % each",
            verdict: Verdict::all(&[about(e1, 76.0, POINTS_TOL), about(e2, 76.0, POINTS_TOL)]),
            numbers: format!("static {} %, dynamic {} %", e1.show_level(), e2.show_level()),
        });
    }
    out
}

/// The paper's order of the methods' absorption (PAPER X2): 4 above 3, 3 above 1 and 2, 1 and
/// 2 about the same.
pub fn paper_order(a1: &PerRun, a2: &PerRun, a3: &PerRun, a4: &PerRun) -> Verdict {
    Verdict::all(&[more(diff(a4, a3)), more(diff(a3, a1)), more(diff(a3, a2)), same(diff(a2, a1), POINTS_TOL)])
}

/// PAPER F1, PAPER F2, PAPER F3, judged from the robustness numbers by (case, method): absorption after the
/// threshold among the unsuccessful workers that survive (the failed ones cannot be absorbed,
/// and counting them would only measure that they failed); the plain absorption is shown
/// beside it.
pub fn robustness_claims(m: &BTreeMap<(String, Method), Measures>) -> Vec<Claim> {
    let get = |case: &str, meth: Method, f: fn(&Measures) -> &PerRun| m.get(&(case.to_string(), meth)).map(f);
    // (survivors, all unsuccessful) differences of `case` against no failure.
    let against_none = |case: &str, meth: Method| {
        let s =
            diff(get(case, meth, |x| &x.absorption_survivors)?, get("workers-0", meth, |x| &x.absorption_survivors)?);
        let a = diff(get(case, meth, |x| &x.absorption)?, get("workers-0", meth, |x| &x.absorption)?);
        Some((s, a))
    };
    let show = |what: &str, (s, a): (Diff, Diff)| {
        format!("{what} - none: survivors {} points; all unsuccessful {}", s.show(), a.show())
    };
    let mut out = Vec::new();
    for (meth, text) in [
        (
            Method::STATIC,
            "Method 1: when 5 of the 10 workers fail at the threshold, the others are absorbed about as well as before",
        ),
        (
            Method::DYNAMIC,
            "Method 2: when 5 of the 10 workers fail at the threshold, the others are absorbed about as well as before",
        ),
    ] {
        if let Some(x) = against_none("workers-5", meth) {
            out.push(Claim { source: "F1", text, verdict: same(x.0, POINTS_TOL), numbers: show("5 failures", x) });
        }
    }
    if let Some(x) = against_none("couriers-3", Method::DECENTRALIZED) {
        out.push(Claim {
            source: "F2",
            text: "Method 3: losing its Chapars only slows communication: absorption is about kept",
            verdict: same(x.0, POINTS_TOL),
            numbers: show("3 couriers killed", x),
        });
    }
    let station3 = against_none("station-middle", Method::DECENTRALIZED);
    if let Some(x) = station3 {
        out.push(Claim {
            source: "F2",
            text: "Method 3: losing the middle station of the chain lowers absorption",
            verdict: less(x.0),
            numbers: show("middle station killed", x),
        });
    }
    if let (Some(x4), Some(x3)) = (against_none("station-only", Method::CENTRALIZED), station3) {
        let more_than_3 = x4.0.minus(&x3.0);
        out.push(Claim {
            source: "F3",
            text: "Method 4: losing its only station reduces absorption greatly, more than losing a station reduces method 3's",
            verdict: Verdict::all(&[less(x4.0), less(more_than_3)]),
            numbers: format!(
                "{}; method 4's loss - method 3's = {} points",
                show("method 4, station killed", x4),
                more_than_3.show()
            ),
        });
    }
    out
}

/// PAPER F4, judged on absorption, smallest against largest swarm (different arenas, so the
/// runs are not paired).
pub fn scale_claims(lo: u32, hi: u32, m: &BTreeMap<(u32, Method), Measures>) -> Vec<Claim> {
    if lo == hi {
        return Vec::new();
    }
    let d = |meth: Method| -> Option<Diff> {
        Some(welch(&m.get(&(hi, meth))?.absorption.values(), &m.get(&(lo, meth))?.absorption.values()))
    };
    let mut out = Vec::new();
    let kept: Vec<(Method, Diff)> =
        [Method::STATIC, Method::DYNAMIC, Method::DECENTRALIZED].iter().filter_map(|&x| d(x).map(|v| (x, v))).collect();
    if kept.len() == 3 {
        out.push(Claim {
            source: "F4",
            text: "Methods 1-3 keep about their absorption from the smallest to the largest swarm",
            verdict: Verdict::all(&kept.iter().map(|(_, v)| same(*v, POINTS_TOL)).collect::<Vec<_>>()),
            numbers: kept.iter().map(|(x, v)| format!("{x} {}", v.show())).collect::<Vec<_>>().join(", ")
                + &format!(" points, {hi} vs {lo} workers"),
        });
    }
    if let Some(v) = d(Method::CENTRALIZED) {
        out.push(Claim {
            source: "F4",
            text: "Method 4 does not scale: its absorption falls as the swarm grows",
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

    fn measures(successful: &[f64], green: &[f64], deployed: &[f64], absorption: &[f64]) -> Measures {
        Measures {
            successful: runs(successful),
            green_found: runs(green),
            deployed_green: runs(deployed),
            absorption: runs(absorption),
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
            numbers("Method 4 has the highest")
                .starts_with("static 76.0 %, dynamic 76.0 %, decentralized 87.0 %, centralized 99.7 %")
        );
        assert!(numbers("Method 4 (centralized) absorbs").ends_with("lowest run 99.0 %"));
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
        assert_eq!(verdict(&c, "Method 4 (centralized) absorbs 100 %"), Verdict::DoesNotHold);
        assert_eq!(verdict(&c, "Method 4 has the highest"), Verdict::DoesNotHold);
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
        let surv = |v: &[f64]| Measures { absorption_survivors: runs(v), absorption: runs(v), ..Measures::default() };
        let mut m = BTreeMap::new();
        for meth in Method::paper_methods() {
            m.insert(("workers-0".to_string(), meth), surv(&[90.0, 91.0, 89.0, 90.0]));
        }
        m.insert(("workers-5".into(), Method::STATIC), surv(&[90.0, 92.0, 88.0, 90.5]));
        m.insert(("workers-5".into(), Method::DYNAMIC), surv(&[60.0, 62.0, 58.0, 61.0]));
        m.insert(("couriers-3".into(), Method::DECENTRALIZED), surv(&[70.0, 95.0, 80.0, 99.0]));
        m.insert(("station-middle".into(), Method::DECENTRALIZED), surv(&[80.0, 81.0, 79.0, 80.0]));
        m.insert(("station-only".into(), Method::CENTRALIZED), surv(&[50.0, 52.0, 49.0, 51.0]));
        let c = robustness_claims(&m);
        assert_eq!(verdict(&c, "Method 1: when 5"), Verdict::Holds);
        assert_eq!(verdict(&c, "Method 2: when 5"), Verdict::DoesNotHold);
        assert_eq!(verdict(&c, "Method 3: losing its Chapars"), Verdict::NotShown);
        assert_eq!(verdict(&c, "Method 3: losing the middle"), Verdict::Holds);
        assert_eq!(verdict(&c, "Method 4: losing its only station"), Verdict::Holds);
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
}
