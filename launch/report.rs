//! What an experiment writes from its stored runs: CSV files, `summary.md` (means with 95 %
//! intervals beside the paper's values, and a verdict on each of the paper's claims computed
//! from the numbers), and the figures.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use serde_json::Value;

use chapar_core::scenario::Method;

use crate::experiment::by_config;
use crate::plots::{self, Bar, Series};
use crate::stats::{Estimate, diff_ci, linear_fit};
use crate::sweep::Sweep;

/// Flatten a JSON object into dotted columns; arrays become their length (`spots.len`).
fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, x, out);
            }
        }
        Value::Array(a) => {
            out.insert(format!("{prefix}.len"), a.len().to_string());
        }
        Value::Null => {
            out.insert(prefix.to_string(), String::new());
        }
        Value::String(s) => {
            out.insert(prefix.to_string(), s.clone());
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

/// One CSV per experiment: experiment, env, method, run, seed first, then every metric.
fn write_csvs(sweep: &Sweep, out: &Path, runs: &[Value]) -> anyhow::Result<()> {
    let grouped = by_config(sweep, runs);
    let mut per_exp: BTreeMap<&str, Vec<BTreeMap<String, String>>> = BTreeMap::new();
    for (ci, rows) in &grouped {
        let mut rows: Vec<&&Value> = rows.iter().collect();
        rows.sort_by_key(|v| v.get("run").and_then(Value::as_u64));
        for v in rows {
            let mut flat = BTreeMap::new();
            flatten("", v, &mut flat);
            per_exp.entry(sweep.configs[*ci].experiment.as_str()).or_default().push(flat);
        }
    }
    for (exp, rows) in per_exp {
        let first = ["experiment", "env", "method", "run", "seed"];
        let mut cols: Vec<String> = first.iter().map(|s| s.to_string()).collect();
        let mut rest: Vec<String> =
            rows.iter().flat_map(|r| r.keys().cloned()).filter(|k| !first.contains(&k.as_str())).collect();
        rest.sort();
        rest.dedup();
        cols.extend(rest);
        let mut text = cols.join(",");
        text.push('\n');
        for r in &rows {
            let line: Vec<String> = cols.iter().map(|c| csv_field(r.get(c).map_or("", String::as_str))).collect();
            text.push_str(&line.join(","));
            text.push('\n');
        }
        let path = out.join(format!("{exp}.csv"));
        std::fs::write(&path, text).with_context(|| format!("write {}", path.display()))?;
    }
    Ok(())
}

fn num(v: &Value, path: &[&str]) -> Option<f64> {
    let mut x = v;
    for p in path {
        x = x.get(p)?;
    }
    x.as_f64()
}

/// The paper's measures of one configuration, one value per run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Measures {
    pub successful: Vec<f64>,
    pub green_found: Vec<f64>,
    pub deployed_green: Vec<f64>,
    /// Runs where nobody was unsuccessful have no absorption percentage and are left out.
    pub absorption: Vec<f64>,
    pub saturation: Vec<f64>,
    pub starved: Vec<f64>,
    pub all_found_tick: Vec<f64>,
    /// Spots with at least one working robot at the end.
    pub covered: Vec<f64>,
    /// Mean tick at which the spots that were found were first found.
    pub found_tick: Vec<f64>,
    /// Absorption among the unsuccessful workers that are still alive at the end: absorbed /
    /// (absorbed + working after a return + unabsorbed), from `robots[].outcome`.
    pub absorption_survivors: Vec<f64>,
    /// Unsuccessful workers working at any later tick, by any path, percent (not the paper's
    /// measure: see `core/src/metrics.rs`).
    pub eventually_working: Vec<f64>,
}

impl Measures {
    pub fn of(runs: &[&Value]) -> Self {
        let mut m = Measures::default();
        for v in runs {
            let push = |dst: &mut Vec<f64>, path: &[&str]| {
                if let Some(x) = num(v, path) {
                    dst.push(x);
                }
            };
            push(&mut m.successful, &["before_threshold", "successful"]);
            push(&mut m.green_found, &["before_threshold", "green_spots_found"]);
            push(&mut m.deployed_green, &["before_threshold", "deployed_in_green"]);
            push(&mut m.absorption, &["after_threshold", "absorption_pct"]);
            push(&mut m.eventually_working, &["after_threshold", "eventually_working_pct"]);
            push(&mut m.saturation, &["coverage", "saturation_events"]);
            push(&mut m.starved, &["coverage", "starved_spots_at_end"]);
            push(&mut m.all_found_tick, &["coverage", "all_spots_found_tick"]);
            if let Some(robots) = v.get("robots").and_then(Value::as_array) {
                let count =
                    |o: &str| robots.iter().filter(|r| r.get("outcome").and_then(Value::as_str) == Some(o)).count();
                let absorbed = count("absorbed");
                let unabsorbed = count("unabsorbed") + count("working_after_return");
                if absorbed + unabsorbed > 0 {
                    m.absorption_survivors.push(100.0 * absorbed as f64 / (absorbed + unabsorbed) as f64);
                }
            }
            if let (Some(spots), Some(uncovered)) =
                (v.get("spots").and_then(Value::as_array), num(v, &["coverage", "uncovered_spots_at_end"]))
            {
                m.covered.push(spots.len() as f64 - uncovered);
                let found: Vec<f64> =
                    spots.iter().filter_map(|s| s.get("first_found_tick").and_then(Value::as_f64)).collect();
                if !found.is_empty() {
                    m.found_tick.push(found.iter().sum::<f64>() / found.len() as f64);
                }
            }
        }
        m
    }
}

/// Experiment 1's environments, in the paper's order, with their number of green spots.
pub const EXP1_ENVS: [(&str, f64); 4] = [("3g3b", 3.0), ("4g2b", 4.0), ("5g1b", 5.0), ("6g0b", 6.0)];

/// The paper's Fig. 4 (left) absorption percentages (PAPER X2).
pub fn paper_absorption(m: Method) -> f64 {
    match m {
        Method::Static | Method::Dynamic => 76.0,
        Method::Decentralized => 87.09,
        Method::Centralized => 100.0,
    }
}

/// The numbers the claims are judged on.
#[derive(Debug, Clone, Default)]
pub struct PaperNumbers {
    /// (env, method) → measures, experiment 1.
    pub exp1: BTreeMap<(String, Method), Measures>,
    /// method → measures, experiment 2.
    pub exp2: BTreeMap<Method, Measures>,
}

/// One claim of the paper and whether our numbers bear it out.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    pub source: &'static str,
    pub text: &'static str,
    /// None when there are not enough runs to judge.
    pub holds: Option<bool>,
    pub numbers: String,
}

fn mean(v: &[f64]) -> f64 {
    Estimate::of(v).mean
}

/// Judge every qualitative claim of PAPER X1 and X2 from the numbers.
pub fn claims(n: &PaperNumbers) -> Vec<Claim> {
    let mut out = Vec::new();
    let get = |env: &str, m: Method| n.exp1.get(&(env.to_string(), m));
    let have_exp1 =
        EXP1_ENVS.iter().all(|(e, _)| get(e, Method::Static).is_some() && get(e, Method::Dynamic).is_some());
    if have_exp1 {
        let m = |env: &str, meth: Method, f: fn(&Measures) -> &Vec<f64>| {
            get(env, meth).map(|x| f(x).clone()).unwrap_or_default()
        };
        let succ = |env: &str, meth| m(env, meth, |x| &x.successful);
        // X1, Fig. 3 right.
        let (d, ci) = diff_ci(&succ("3g3b", Method::Dynamic), &succ("3g3b", Method::Static));
        let equal = if ci.is_finite() { d.abs() <= ci } else { d.abs() < 0.5 };
        out.push(Claim {
            source: "X1, Fig. 3 right",
            text: "In 3G3B both methods have the same number of successful robots before the threshold",
            holds: Some(equal),
            numbers: format!("dynamic - static = {d:+.2} (95 % CI ± {ci:.2})"),
        });
        let gaps: Vec<f64> =
            EXP1_ENVS.iter().map(|(e, _)| mean(&succ(e, Method::Dynamic)) - mean(&succ(e, Method::Static))).collect();
        out.push(Claim {
            source: "X1, Fig. 3 right",
            text: "In 4G2B, 5G1B and 6G0B method 2 (dynamic) has more successful robots than method 1",
            holds: Some(gaps[1..].iter().all(|&g| g > 0.0)),
            numbers: format!(
                "gaps (dynamic - static) 4G2B {:+.2}, 5G1B {:+.2}, 6G0B {:+.2}",
                gaps[1], gaps[2], gaps[3]
            ),
        });
        out.push(Claim {
            source: "X1, Fig. 3 right",
            text: "The gap grows from the first environment to the fourth",
            holds: Some(gaps.windows(2).all(|w| w[1] >= w[0]) && gaps[3] > gaps[0]),
            numbers: format!(
                "gaps 3G3B {:+.2}, 4G2B {:+.2}, 5G1B {:+.2}, 6G0B {:+.2}",
                gaps[0], gaps[1], gaps[2], gaps[3]
            ),
        });
        // X1, Fig. 3 left.
        let xs: Vec<f64> = EXP1_ENVS.iter().map(|(_, g)| *g).collect();
        let curve = |meth, f: fn(&Measures) -> &Vec<f64>| -> Vec<f64> {
            EXP1_ENVS.iter().map(|(e, _)| mean(&m(e, meth, f))).collect()
        };
        let g1 = curve(Method::Static, |x| &x.green_found);
        let g2 = curve(Method::Dynamic, |x| &x.green_found);
        let (s1, _) = linear_fit(&xs, &g1);
        let (s2, _) = linear_fit(&xs, &g2);
        out.push(Claim {
            source: "X1, Fig. 3 left",
            text: "Method 2's curve of green spots found before the threshold is steeper than method 1's",
            holds: Some(s2 > s1),
            numbers: format!("slope per extra green spot: dynamic {s2:.3}, static {s1:.3}"),
        });
        // X1, Fig. 4 right.
        let max1 = EXP1_ENVS.iter().flat_map(|(e, _)| m(e, Method::Static, |x| &x.deployed_green)).fold(0.0, f64::max);
        out.push(Claim {
            source: "X1, Fig. 4 right",
            text: "Method 1 never has more than 5 robots deployed in green spots before the threshold (only 5 green foragers)",
            holds: Some(max1 <= 5.0),
            numbers: format!("largest in any run: {max1}"),
        });
        let d1 = curve(Method::Static, |x| &x.deployed_green);
        let d2 = curve(Method::Dynamic, |x| &x.deployed_green);
        let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        out.push(Claim {
            source: "X1, Fig. 4 right",
            text: "Method 2 has more robots deployed in green spots before the threshold than method 1",
            holds: Some(avg(&d2) > avg(&d1)),
            numbers: format!("mean over the environments: dynamic {:.2}, static {:.2}", avg(&d2), avg(&d1)),
        });
        let (slope2, r2) = linear_fit(&xs, &d2);
        let first_step = d1[1] - d1[0];
        let last_step = d1[3] - d1[2];
        out.push(Claim {
            source: "X1, Fig. 4 right",
            text: "Method 2's curve rises linearly (R² ≥ 0.9, slope > 0), method 1's sub-linearly (its last step is smaller than its first)",
            holds: Some(slope2 > 0.0 && r2 >= 0.9 && last_step < first_step),
            numbers: format!(
                "dynamic slope {slope2:.3}, R² {r2:.2}; static steps 3G3B→4G2B {first_step:+.2}, 5G1B→6G0B {last_step:+.2}"
            ),
        });
    }
    let have_exp2 = Method::ALL.iter().all(|m| n.exp2.contains_key(m));
    if have_exp2 {
        let a = |m: Method| n.exp2.get(&m).map(|x| x.absorption.clone()).unwrap_or_default();
        let means: Vec<f64> = Method::ALL.iter().map(|&m| mean(&a(m))).collect();
        let show = format!(
            "static {:.1} %, dynamic {:.1} %, decentralized {:.1} %, centralized {:.1} %",
            means[0], means[1], means[2], means[3]
        );
        let all4 = a(Method::Centralized);
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Method 4 (centralized) absorbs 100 % of the unsuccessful robots",
            holds: (!all4.is_empty()).then(|| all4.iter().all(|&x| (x - 100.0).abs() < 1e-9)),
            numbers: format!("method 4: mean {:.1} %, lowest run {:.1} %", means[3], Estimate::of(&all4).min),
        });
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Method 4 has the highest absorption",
            holds: Some(means[3] >= means[0] && means[3] >= means[1] && means[3] >= means[2]),
            numbers: show.clone(),
        });
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Method 3 (decentralized) comes second, above methods 1 and 2",
            holds: Some(means[2] > means[0] && means[2] > means[1]),
            numbers: show.clone(),
        });
        let (d, ci) = diff_ci(&a(Method::Dynamic), &a(Method::Static));
        out.push(Claim {
            source: "X2, Fig. 4 left",
            text: "Methods 1 and 2 absorb about the same share (the paper: about 76 % each)",
            holds: Some(if ci.is_finite() { d.abs() <= ci } else { d.abs() < 5.0 }),
            numbers: format!("dynamic - static = {d:+.1} points (95 % CI ± {ci:.1})"),
        });
    }
    out
}

fn paper_numbers(sweep: &Sweep, runs: &[Value]) -> PaperNumbers {
    let mut n = PaperNumbers::default();
    for (ci, rows) in by_config(sweep, runs) {
        let c = &sweep.configs[ci];
        let m = Measures::of(&rows);
        match c.experiment.as_str() {
            "exp1" => {
                n.exp1.insert((c.env.clone(), c.method), m);
            }
            "exp2" => {
                n.exp2.insert(c.method, m);
            }
            _ => {}
        }
    }
    n
}

/// Which report an experiment gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Paper,
    Robustness,
    Scale,
    Sweep,
}

/// Measures of the robustness study, by (case, method).
fn robustness_measures(sweep: &Sweep, runs: &[Value]) -> BTreeMap<(String, Method), Measures> {
    by_config(sweep, runs)
        .into_iter()
        .map(|(ci, rows)| ((sweep.configs[ci].env.clone(), sweep.configs[ci].method), Measures::of(&rows)))
        .collect()
}

/// PAPER F1-F3, judged from the robustness numbers: absorption after the threshold among the
/// unsuccessful workers that survive (the failed ones cannot be absorbed, and counting them
/// would only measure that they failed); the plain absorption is shown beside it.
pub fn robustness_claims(m: &BTreeMap<(String, Method), Measures>) -> Vec<Claim> {
    let get = |case: &str, meth: Method, f: fn(&Measures) -> &Vec<f64>| {
        m.get(&(case.to_string(), meth)).map(|x| f(x).clone())
    };
    let diff = |case: &str, meth: Method| -> Option<((f64, f64), (f64, f64))> {
        let s = diff_ci(
            &get(case, meth, |x| &x.absorption_survivors)?,
            &get("workers-0", meth, |x| &x.absorption_survivors)?,
        );
        let a = diff_ci(&get(case, meth, |x| &x.absorption)?, &get("workers-0", meth, |x| &x.absorption)?);
        Some((s, a))
    };
    let show = |what: &str, ((d, ci), (da, cia)): ((f64, f64), (f64, f64))| {
        format!("{what} - none: survivors {d:+.1} points (95 % CI ± {ci:.1}); all unsuccessful {da:+.1} (± {cia:.1})")
    };
    let mut out = Vec::new();
    for meth in [Method::Static, Method::Dynamic] {
        if let Some(x) = diff("workers-5", meth) {
            out.push(Claim {
                source: "F1",
                text: if meth == Method::Static {
                    "Method 1: when 5 of the 10 workers fail at the threshold, the others are absorbed as well as before"
                } else {
                    "Method 2: when 5 of the 10 workers fail at the threshold, the others are absorbed as well as before"
                },
                holds: x.0.1.is_finite().then_some(x.0.0.abs() <= x.0.1),
                numbers: show("5 failures", x),
            });
        }
    }
    if let Some(x) = diff("couriers-3", Method::Decentralized) {
        out.push(Claim {
            source: "F2",
            text: "Method 3: losing its Chapars only slows communication: absorption is kept",
            holds: x.0.1.is_finite().then_some(x.0.0.abs() <= x.0.1),
            numbers: show("3 couriers killed", x),
        });
    }
    let station3 = diff("station-middle", Method::Decentralized);
    if let Some(x) = station3 {
        out.push(Claim {
            source: "F2",
            text: "Method 3: losing the middle station of the chain lowers absorption",
            holds: x.0.1.is_finite().then_some(x.0.0 < -x.0.1),
            numbers: show("middle station killed", x),
        });
    }
    if let (Some(x4), Some(x3)) = (diff("station-only", Method::Centralized), station3) {
        out.push(Claim {
            source: "F3",
            text: "Method 4: losing its only station reduces absorption greatly, more than losing a station reduces method 3's",
            holds: x4.0.1.is_finite().then_some(x4.0.0 < -x4.0.1 && x4.0.0 < x3.0.0),
            numbers: format!("{}; method 3's middle station: {:+.1} points", show("method 4, station killed", x4), x3.0.0),
        });
    }
    out
}

fn claim_lines(s: &mut String, claims: Vec<Claim>) {
    for c in claims {
        let verdict = match c.holds {
            Some(true) => "**holds**",
            Some(false) => "**does not hold**",
            None => "**cannot be judged**",
        };
        let _ = writeln!(s, "- {verdict} — {} ({}): {}.", c.text, c.source, c.numbers);
    }
}

/// Append a markdown table.
fn md_table(s: &mut String, header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) {
    let _ = writeln!(s, "| {} |", header.join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(header.len()));
    for r in rows {
        let _ = writeln!(s, "| {} |", r.join(" | "));
    }
}

fn summary(sweep: &Sweep, runs: &[Value], kind: Kind) -> String {
    let is_paper = kind == Kind::Paper;
    let mut s = String::new();
    let modes: std::collections::BTreeSet<&str> =
        runs.iter().filter_map(|v| v.get("mode").and_then(Value::as_str)).collect();
    let _ = writeln!(s, "# {} — summary\n", if is_paper { "Paper reproduction" } else { sweep.name.as_str() });
    let _ = writeln!(
        s,
        "{} runs per configuration, seeds {}..{}, run mode {}{}. Values are means ± the half-width of the 95 % confidence interval (Student's t).\n",
        sweep.runs,
        sweep.seed,
        sweep.seed + u64::from(sweep.runs) - 1,
        modes.into_iter().collect::<Vec<_>>().join(", "),
        sweep.ticks.map_or(String::new(), |t| format!(", {t} ticks per run"))
    );
    let grouped = by_config(sweep, runs);
    let est = |v: &Vec<f64>| Estimate::of(v).show();
    // The configurations of one experiment, with their measures.
    let configs = |exp: Option<&'static str>| {
        grouped
            .iter()
            .map(|(ci, rows)| (&sweep.configs[*ci], rows.len(), Measures::of(rows)))
            .filter(move |(c, _, _)| exp.is_none_or(|e| c.experiment == e))
    };
    match kind {
        Kind::Paper => {
            let _ = writeln!(s, "## Experiment 1 (PAPER X1): methods 1 and 2 before the threshold\n");
            let _ = writeln!(
                s,
                "The paper gives these only as figures (Fig. 3, Fig. 4 right); its claims are judged below.\n"
            );
            md_table(
                &mut s,
                &[
                    "environment",
                    "method",
                    "runs",
                    "successful robots",
                    "green spots found",
                    "robots deployed in green",
                ],
                configs(Some("exp1")).map(|(c, n, m)| {
                    vec![
                        c.env.to_uppercase(),
                        c.method.to_string(),
                        n.to_string(),
                        est(&m.successful),
                        est(&m.green_found),
                        est(&m.deployed_green),
                    ]
                }),
            );
            let _ = writeln!(s, "\n## Experiment 2 (PAPER X2): all four methods after the threshold, 3G3B\n");
            md_table(
                &mut s,
                &[
                    "method",
                    "runs",
                    "absorption %",
                    "paper",
                    "saturation events",
                    "starved spots at end",
                    "tick all spots found",
                ],
                configs(Some("exp2")).map(|(c, n, m)| {
                    vec![
                        c.method.to_string(),
                        n.to_string(),
                        format!("{} (n = {})", est(&m.absorption), m.absorption.len()),
                        paper_absorption(c.method).to_string(),
                        est(&m.saturation),
                        est(&m.starved),
                        format!("{} (n = {})", est(&m.all_found_tick), m.all_found_tick.len()),
                    ]
                }),
            );
            let _ = writeln!(s, "\n## The paper's claims, judged from these numbers\n");
            claim_lines(&mut s, claims(&paper_numbers(sweep, runs)));
        }
        Kind::Robustness => {
            let threshold = runs.first().and_then(|v| v.get("threshold_tick")).and_then(Value::as_u64).unwrap_or(0);
            let _ = writeln!(
                s,
                "Failures happen at the threshold (tick {threshold}), when unsuccessful workers start deciding. Absorption (as in every result) is over the workers alive and unsuccessful at the threshold, so a worker failed at the threshold counts as not absorbed; *of survivors* leaves the failed ones out. The claims below are judged on the survivors.\n"
            );
            md_table(
                &mut s,
                &[
                    "case",
                    "method",
                    "runs",
                    "absorption %",
                    "absorption % of survivors",
                    "covered spots at end",
                    "starved spots at end",
                    "mean tick a spot was found",
                    "saturation",
                ],
                configs(None).map(|(c, n, m)| {
                    vec![
                        c.env.clone(),
                        c.method.to_string(),
                        n.to_string(),
                        est(&m.absorption),
                        est(&m.absorption_survivors),
                        est(&m.covered),
                        est(&m.starved),
                        est(&m.found_tick),
                        est(&m.saturation),
                    ]
                }),
            );
            let _ = writeln!(s, "\n## The paper's robustness arguments (PAPER F1-F3), measured\n");
            claim_lines(&mut s, robustness_claims(&robustness_measures(sweep, runs)));
        }
        Kind::Scale => {
            md_table(
                &mut s,
                &[
                    "workers",
                    "method",
                    "runs",
                    "robots",
                    "absorption %",
                    "covered spots at end",
                    "spots",
                    "starved at end",
                    "saturation",
                    "ticks/s",
                ],
                configs(None).map(|(c, n, m)| {
                    let group = grouped
                        .iter()
                        .find(|(ci, _)| &sweep.configs[**ci] == c)
                        .map(|(_, r)| r.as_slice())
                        .unwrap_or(&[]);
                    let spots =
                        group.first().and_then(|v| v.get("spots")).and_then(Value::as_array).map_or(0, Vec::len);
                    let agents =
                        group.first().and_then(|v| v.get("robots")).and_then(Value::as_array).map_or(0, Vec::len);
                    let tps: Vec<f64> = group.iter().filter_map(|v| num(v, &["perf", "ticks_per_s"])).collect();
                    vec![
                        c.env.trim_start_matches("n-").to_string(),
                        c.method.to_string(),
                        n.to_string(),
                        agents.to_string(),
                        est(&m.absorption),
                        est(&m.covered),
                        spots.to_string(),
                        est(&m.starved),
                        est(&m.saturation),
                        format!("{:.0}", Estimate::of(&tps).mean),
                    ]
                }),
            );
            let _ = writeln!(s, "\n## The paper's scalability claim (PAPER F4), measured\n");
            claim_lines(&mut s, scale_claims(sweep, runs));
        }
        Kind::Sweep => md_table(
            &mut s,
            &[
                "environment",
                "method",
                "runs",
                "successful",
                "green spots found",
                "deployed in green",
                "absorption %",
                "saturation",
                "starved at end",
            ],
            configs(None).map(|(c, n, m)| {
                vec![
                    c.env.clone(),
                    c.method.to_string(),
                    n.to_string(),
                    est(&m.successful),
                    est(&m.green_found),
                    est(&m.deployed_green),
                    est(&m.absorption),
                    est(&m.saturation),
                    est(&m.starved),
                ]
            }),
        ),
    }
    s
}

fn paper_figures(sweep: &Sweep, out: &Path, runs: &[Value]) -> anyhow::Result<()> {
    let n = paper_numbers(sweep, runs);
    let x: Vec<String> = EXP1_ENVS.iter().map(|(e, _)| e.to_uppercase()).collect();
    let series = |f: fn(&Measures) -> &Vec<f64>| -> Vec<Series> {
        [(Method::Static, plots::BLUE_), (Method::Dynamic, plots::ORANGE_)]
            .iter()
            .map(|&(m, color)| Series {
                name: format!("method {} ({m})", if m == Method::Static { 1 } else { 2 }),
                color,
                points: EXP1_ENVS
                    .iter()
                    .map(|(e, _)| Estimate::of(n.exp1.get(&(e.to_string(), m)).map_or(&[][..], |x| f(x).as_slice())))
                    .collect(),
            })
            .collect()
    };
    if !n.exp1.is_empty() {
        type Pick = fn(&Measures) -> &Vec<f64>;
        let figures: [(&str, &str, &str, Pick); 3] = [
            ("fig3-left", "Green spots found before the threshold", "green spots", |m| &m.green_found),
            ("fig3-right", "Successful robots before the threshold", "robots", |m| &m.successful),
            ("fig4-right", "Robots deployed in green spots before the threshold", "robots", |m| &m.deployed_green),
        ];
        for (stem, title, y, pick) in figures {
            plots::lines(&out.join(stem), title, y, &x, &series(pick))?;
        }
    }
    if !n.exp2.is_empty() {
        let bars: Vec<Bar> = Method::ALL
            .iter()
            .map(|&m| Bar {
                label: format!("{} {m}", Method::ALL.iter().position(|x| *x == m).map_or(0, |i| i + 1)),
                value: Estimate::of(n.exp2.get(&m).map_or(&[][..], |x| x.absorption.as_slice())),
                reference: Some(paper_absorption(m)),
            })
            .collect();
        plots::bars(&out.join("fig4-left"), "Absorption after the threshold (3G3B)", "absorption %", &bars, "paper")?;
    }
    Ok(())
}

fn sweep_figures(sweep: &Sweep, out: &Path, runs: &[Value]) -> anyhow::Result<()> {
    let grouped = by_config(sweep, runs);
    let bars = |f: fn(&Measures) -> &Vec<f64>| -> Vec<Bar> {
        grouped
            .iter()
            .map(|(ci, rows)| {
                let c = &sweep.configs[*ci];
                Bar {
                    label: format!("{} {}", c.env, c.method),
                    value: Estimate::of(f(&Measures::of(rows))),
                    reference: None,
                }
            })
            .collect()
    };
    plots::bars(
        &out.join("absorption"),
        "Absorption after the threshold",
        "absorption %",
        &bars(|m| &m.absorption),
        "",
    )?;
    plots::bars(
        &out.join("successful"),
        "Successful robots before the threshold",
        "robots",
        &bars(|m| &m.successful),
        "",
    )?;
    Ok(())
}

fn robustness_figures(sweep: &Sweep, out: &Path, runs: &[Value]) -> anyhow::Result<()> {
    let m = robustness_measures(sweep, runs);
    let x: Vec<String> = crate::sweep::ROBUSTNESS_WORKER_FAILURES.iter().map(|k| k.to_string()).collect();
    let series = |f: fn(&Measures) -> &Vec<f64>| -> Vec<Series> {
        Method::ALL
            .iter()
            .enumerate()
            .map(|(i, &meth)| Series {
                name: format!("method {} ({meth})", i + 1),
                color: plots::PALETTE[i],
                points: crate::sweep::ROBUSTNESS_WORKER_FAILURES
                    .iter()
                    .map(|k| Estimate::of(m.get(&(format!("workers-{k}"), meth)).map_or(&[][..], |x| f(x).as_slice())))
                    .collect(),
            })
            .collect()
    };
    type Pick = fn(&Measures) -> &Vec<f64>;
    let figures: [(&str, &str, &str, Pick); 4] = [
        ("robust-absorption", "Absorption vs workers failed at the threshold", "absorption %", |x| &x.absorption),
        (
            "robust-absorption-survivors",
            "Absorption of the surviving workers vs workers failed",
            "absorption % (survivors)",
            |x| &x.absorption_survivors,
        ),
        ("robust-coverage", "Spots covered at the end vs workers failed", "covered spots", |x| &x.covered),
        ("robust-time", "Mean tick a spot was first found vs workers failed", "tick", |x| &x.found_tick),
    ];
    for (stem, title, y, pick) in figures {
        plots::lines(&out.join(stem), title, y, &x, &series(pick))?;
    }
    let cases: Vec<Bar> = [
        ("workers-0", Method::Decentralized, "3: none"),
        ("couriers-1", Method::Decentralized, "3: 1 courier"),
        ("couriers-3", Method::Decentralized, "3: 3 couriers"),
        ("station-middle", Method::Decentralized, "3: mid station"),
        ("workers-0", Method::Centralized, "4: none"),
        ("couriers-1", Method::Centralized, "4: 1 courier"),
        ("couriers-3", Method::Centralized, "4: 3 couriers"),
        ("station-only", Method::Centralized, "4: station"),
    ]
    .iter()
    .map(|(case, meth, label)| Bar {
        label: label.to_string(),
        value: Estimate::of(m.get(&(case.to_string(), *meth)).map_or(&[][..], |x| x.absorption_survivors.as_slice())),
        reference: None,
    })
    .collect();
    plots::bars(
        &out.join("robust-chapar"),
        "Methods 3 and 4: couriers and stations killed at the threshold",
        "absorption % (survivors)",
        &cases,
        "",
    )?;
    Ok(())
}

/// A scale sweep's sizes in order, the measures and the ticks/s of each (size, method).
struct ScaleData {
    sizes: Vec<u32>,
    measures: BTreeMap<(u32, Method), Measures>,
    ticks_per_s: BTreeMap<(u32, Method), Vec<f64>>,
}

fn scale_measures(sweep: &Sweep, runs: &[Value]) -> ScaleData {
    let mut sizes = Vec::new();
    let mut m = BTreeMap::new();
    let mut tps = BTreeMap::new();
    for (ci, rows) in by_config(sweep, runs) {
        let c = &sweep.configs[ci];
        let Ok(n) = c.env.trim_start_matches("n-").parse::<u32>() else { continue };
        if !sizes.contains(&n) {
            sizes.push(n);
        }
        tps.insert((n, c.method), rows.iter().filter_map(|v| num(v, &["perf", "ticks_per_s"])).collect());
        m.insert((n, c.method), Measures::of(&rows));
    }
    sizes.sort_unstable();
    ScaleData { sizes, measures: m, ticks_per_s: tps }
}

/// PAPER F4: methods 1-3 keep their efficiency as the swarm grows, method 4 does not. Judged on
/// absorption, smallest against largest swarm.
pub fn scale_claims(sweep: &Sweep, runs: &[Value]) -> Vec<Claim> {
    let ScaleData { sizes, measures: m, .. } = scale_measures(sweep, runs);
    let (Some(&lo), Some(&hi)) = (sizes.first(), sizes.last()) else { return Vec::new() };
    if lo == hi {
        return Vec::new();
    }
    let d = |meth: Method| -> Option<(f64, f64)> {
        Some(diff_ci(&m.get(&(hi, meth))?.absorption, &m.get(&(lo, meth))?.absorption))
    };
    let mut out = Vec::new();
    let kept: Vec<(Method, f64, f64)> = [Method::Static, Method::Dynamic, Method::Decentralized]
        .iter()
        .filter_map(|&x| d(x).map(|(a, b)| (x, a, b)))
        .collect();
    if kept.len() == 3 {
        out.push(Claim {
            source: "F4",
            text: "Methods 1-3 keep their absorption from the smallest to the largest swarm",
            holds: kept
                .iter()
                .all(|(_, _, ci)| ci.is_finite())
                .then(|| kept.iter().all(|(_, diff, ci)| diff.abs() <= *ci || *diff >= 0.0)),
            numbers: kept
                .iter()
                .map(|(x, diff, ci)| format!("{x} {diff:+.1} (± {ci:.1})"))
                .collect::<Vec<_>>()
                .join(", ")
                + &format!(" points, {hi} vs {lo} workers"),
        });
    }
    if let Some((diff, ci)) = d(Method::Centralized) {
        out.push(Claim {
            source: "F4",
            text: "Method 4 does not scale: its absorption falls as the swarm grows",
            holds: ci.is_finite().then_some(diff < -ci),
            numbers: format!("centralized {diff:+.1} points (95 % CI ± {ci:.1}), {hi} vs {lo} workers"),
        });
    }
    out
}

fn scale_figures(sweep: &Sweep, out: &Path, runs: &[Value]) -> anyhow::Result<()> {
    let ScaleData { sizes, measures: m, ticks_per_s: tps } = scale_measures(sweep, runs);
    let x: Vec<String> = sizes.iter().map(u32::to_string).collect();
    let series = |f: &dyn Fn(u32, Method) -> Estimate| -> Vec<Series> {
        Method::ALL
            .iter()
            .enumerate()
            .map(|(i, &meth)| Series {
                name: format!("method {} ({meth})", i + 1),
                color: plots::PALETTE[i],
                points: sizes.iter().map(|&n| f(n, meth)).collect(),
            })
            .collect()
    };
    let m = &m;
    let pick = |f: fn(&Measures) -> &Vec<f64>| {
        move |n: u32, meth: Method| Estimate::of(m.get(&(n, meth)).map_or(&[][..], |x| f(x).as_slice()))
    };
    plots::lines(
        &out.join("scale-absorption"),
        "Absorption vs swarm size (workers)",
        "absorption %",
        &x,
        &series(&pick(|x| &x.absorption)),
    )?;
    plots::lines(
        &out.join("scale-coverage"),
        "Spots covered at the end vs swarm size",
        "covered spots",
        &x,
        &series(&pick(|x| &x.covered)),
    )?;
    plots::lines(
        &out.join("scale-ticks"),
        "Simulation speed vs swarm size",
        "ticks/s",
        &x,
        &series(&|n, meth| Estimate::of(tps.get(&(n, meth)).map_or(&[][..], Vec::as_slice))),
    )?;
    Ok(())
}

/// Everything an experiment writes from `runs`.
pub fn write_all(sweep: &Sweep, out: &Path, runs: &[Value], kind: Kind) -> anyhow::Result<()> {
    write_csvs(sweep, out, runs)?;
    let path = out.join("summary.md");
    std::fs::write(&path, summary(sweep, runs, kind)).with_context(|| format!("write {}", path.display()))?;
    match kind {
        Kind::Paper => paper_figures(sweep, out, runs),
        Kind::Robustness => robustness_figures(sweep, out, runs),
        Kind::Scale => scale_figures(sweep, out, runs),
        Kind::Sweep => sweep_figures(sweep, out, runs),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measures(successful: &[f64], green: &[f64], deployed: &[f64], absorption: &[f64]) -> Measures {
        Measures {
            successful: successful.to_vec(),
            green_found: green.to_vec(),
            deployed_green: deployed.to_vec(),
            absorption: absorption.to_vec(),
            ..Measures::default()
        }
    }

    /// Numbers shaped exactly like the paper's description.
    fn as_the_paper_says() -> PaperNumbers {
        let mut n = PaperNumbers::default();
        let static_succ = [[3.0, 3.2], [3.1, 3.3], [3.0, 3.2], [3.1, 3.1]];
        let dyn_succ = [[3.0, 3.2], [3.8, 4.0], [4.6, 4.8], [5.6, 5.8]];
        for (k, (env, g)) in EXP1_ENVS.iter().enumerate() {
            let d1 = [2.0 + (k as f64).sqrt(), 2.0 + (k as f64).sqrt()];
            let d2 = [2.0 + 1.5 * k as f64, 2.0 + 1.5 * k as f64];
            n.exp1.insert((env.to_string(), Method::Static), measures(&static_succ[k], &[g * 0.3, g * 0.3], &d1, &[]));
            n.exp1.insert((env.to_string(), Method::Dynamic), measures(&dyn_succ[k], &[g * 0.5, g * 0.5], &d2, &[]));
        }
        n.exp2.insert(Method::Static, measures(&[], &[], &[], &[70.0, 80.0, 78.0]));
        n.exp2.insert(Method::Dynamic, measures(&[], &[], &[], &[72.0, 79.0, 77.0]));
        n.exp2.insert(Method::Decentralized, measures(&[], &[], &[], &[85.0, 90.0, 86.0]));
        n.exp2.insert(Method::Centralized, measures(&[], &[], &[], &[100.0, 100.0, 100.0]));
        n
    }

    #[test]
    fn claims_hold_on_numbers_shaped_like_the_papers() {
        let c = claims(&as_the_paper_says());
        assert_eq!(c.len(), 11);
        for claim in &c {
            assert_eq!(claim.holds, Some(true), "{claim:?}");
        }
    }

    #[test]
    fn claims_fail_on_numbers_that_contradict_them() {
        let mut n = as_the_paper_says();
        // Method 4 loses a robot in one run; method 3 falls below method 1.
        n.exp2.insert(Method::Centralized, measures(&[], &[], &[], &[100.0, 90.0, 100.0]));
        n.exp2.insert(Method::Decentralized, measures(&[], &[], &[], &[60.0, 65.0, 62.0]));
        // The dynamic method is no better than the static one in 6G0B.
        n.exp1.insert(("6g0b".into(), Method::Dynamic), measures(&[3.0, 3.0], &[1.0, 1.0], &[1.0, 1.0], &[]));
        let c = claims(&n);
        let by_text = |t: &str| c.iter().find(|x| x.text.starts_with(t)).map(|x| x.holds);
        assert_eq!(by_text("Method 4 (centralized) absorbs 100 %"), Some(Some(false)));
        assert_eq!(by_text("Method 3 (decentralized) comes second"), Some(Some(false)));
        assert_eq!(by_text("In 4G2B, 5G1B and 6G0B"), Some(Some(false)));
        assert_eq!(by_text("The gap grows"), Some(Some(false)));
        assert_eq!(by_text("Method 2's curve rises linearly"), Some(Some(false)));
        // Untouched claims still hold.
        assert_eq!(by_text("Methods 1 and 2 absorb about the same"), Some(Some(true)));
    }

    #[test]
    fn flatten_makes_dotted_columns() {
        let v: Value = serde_json::json!({"a": 1, "b": {"c": null, "d": "x,y"}, "e": [1, 2]});
        let mut out = BTreeMap::new();
        flatten("", &v, &mut out);
        assert_eq!(out.get("a").map(String::as_str), Some("1"));
        assert_eq!(out.get("b.c").map(String::as_str), Some(""));
        assert_eq!(out.get("e.len").map(String::as_str), Some("2"));
        assert_eq!(csv_field("x,y"), "\"x,y\"");
    }
}
