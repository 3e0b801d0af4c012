//! What an experiment writes from its stored runs: CSV files, `summary.md` (means with 95 %
//! intervals beside the paper's values, and a verdict on each of the paper's claims computed
//! from the numbers), and the figures.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use serde_json::Value;

use chapar_core::metrics::Outcome;
use chapar_core::scenario::Method;

use crate::claims::{Claim, PaperNumbers};
use crate::experiment::{RunRecord, by_config};
use crate::judge::Diff;
use crate::plots::{self, Bar, Series};
use crate::stats::{Counts, Estimate, PerRun};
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
fn write_csvs(sweep: &Sweep, out: &Path, runs: &[RunRecord]) -> anyhow::Result<()> {
    let grouped = by_config(sweep, runs);
    let mut per_exp: BTreeMap<&str, Vec<BTreeMap<String, String>>> = BTreeMap::new();
    for (ci, rows) in &grouped {
        let mut rows: Vec<&&RunRecord> = rows.iter().collect();
        rows.sort_by_key(|r| r.run);
        for r in rows {
            let mut flat = BTreeMap::new();
            flatten("", &serde_json::to_value(r)?, &mut flat);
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

/// The paper's measures of one configuration, and ours, one value per run (keyed by the run's
/// index, so that configurations run on the same seeds can be compared run by run).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Measures {
    pub successful: PerRun,
    pub green_found: PerRun,
    pub deployed_green: PerRun,
    /// Runs where nobody was unsuccessful have no absorption percentage and are left out.
    pub absorption: PerRun,
    /// Absorbed of unsuccessful, per run: the share pooled over runs (PAPER X5).
    pub absorbed: Counts,
    /// Unsuccessful workers found working between two decisions, percent (not absorbed).
    pub found_between: PerRun,
    /// Unsuccessful workers working at any later tick, by any path, percent (not the paper's
    /// measure: see `core/src/metrics.rs`).
    pub eventually_working: PerRun,
    pub saturation: PerRun,
    pub displaced: PerRun,
    pub starved: PerRun,
    /// 1 when every spot was found in the run, else 0.
    pub all_found: PerRun,
    /// The tick every spot had been found by, in the runs where they all were.
    pub all_found_tick: PerRun,
    /// Spots with at least one working robot at the end.
    pub covered: PerRun,
    /// Mean share of the spots' places taken after the threshold, percent.
    pub fill: PerRun,
    /// Mean tick at which the spots that were found were first found.
    pub found_tick: PerRun,
    /// Absorption among the unsuccessful workers that are still alive at the end: absorbed /
    /// (absorbed + found between decisions + working after a return + unabsorbed), from
    /// `robots[].outcome`.
    pub absorption_survivors: PerRun,
    /// The same as counts per run, for the pooled share.
    pub absorbed_survivors: Counts,
    /// Trips (all kinds) that reached their goal, percent of those judged.
    pub trips_reached: PerRun,
    /// Ticks per trip that reached its goal.
    pub trip_ticks: PerRun,
}

impl Measures {
    pub fn of(runs: &[&RunRecord]) -> Self {
        let mut m = Measures::default();
        for rec in runs {
            let (run, r) = (u64::from(rec.run), &rec.result);
            let push = |dst: &mut PerRun, x: Option<f64>| {
                if let Some(x) = x {
                    dst.insert(run, x);
                }
            };
            let (b, a, c) = (&r.before_threshold, &r.after_threshold, &r.coverage);
            push(&mut m.successful, Some(f64::from(b.successful)));
            push(&mut m.green_found, Some(f64::from(b.green_spots_found)));
            push(&mut m.deployed_green, Some(f64::from(b.deployed_in_green)));
            push(&mut m.absorption, a.absorption_pct);
            m.absorbed.insert(run, f64::from(a.absorbed), f64::from(a.unsuccessful));
            push(&mut m.found_between, a.found_between_decisions_pct);
            push(&mut m.eventually_working, a.eventually_working_pct);
            push(&mut m.saturation, Some(f64::from(c.saturation_events)));
            push(&mut m.displaced, Some(f64::from(c.displaced)));
            push(&mut m.starved, Some(f64::from(c.starved_spots_at_end)));
            push(&mut m.all_found_tick, c.all_spots_found_tick.map(|t| t as f64));
            push(&mut m.fill, c.mean_fill_pct_after_threshold);
            push(&mut m.trips_reached, r.trips.all.reached_pct);
            push(&mut m.trip_ticks, r.trips.all.mean_ticks_reached);
            push(&mut m.all_found, Some(if c.all_spots_found_tick.is_some() { 1.0 } else { 0.0 }));
            let count = |o: Outcome| r.robots.iter().filter(|x| x.outcome == Some(o)).count();
            let absorbed = count(Outcome::Absorbed);
            let unabsorbed =
                count(Outcome::Unabsorbed) + count(Outcome::WorkingAfterReturn) + count(Outcome::FoundBetweenDecisions);
            if absorbed + unabsorbed > 0 {
                push(&mut m.absorption_survivors, Some(100.0 * absorbed as f64 / (absorbed + unabsorbed) as f64));
            }
            m.absorbed_survivors.insert(run, absorbed as f64, (absorbed + unabsorbed) as f64);
            push(&mut m.covered, Some(r.spots.len() as f64 - f64::from(c.uncovered_spots_at_end)));
            let found: Vec<f64> = r.spots.iter().filter_map(|s| s.first_found_tick).map(|t| t as f64).collect();
            if !found.is_empty() {
                push(&mut m.found_tick, Some(found.iter().sum::<f64>() / found.len() as f64));
            }
        }
        m
    }
}

impl Measures {
    /// These measures for the runs before `runs` only.
    pub fn first(&self, runs: u64) -> Measures {
        let keep = |r: u64| r < runs;
        let p = |x: &PerRun| x.only(keep);
        let c = |x: &Counts| x.only(keep);
        Measures {
            successful: p(&self.successful),
            green_found: p(&self.green_found),
            deployed_green: p(&self.deployed_green),
            absorption: p(&self.absorption),
            absorbed: c(&self.absorbed),
            found_between: p(&self.found_between),
            eventually_working: p(&self.eventually_working),
            saturation: p(&self.saturation),
            displaced: p(&self.displaced),
            starved: p(&self.starved),
            all_found: p(&self.all_found),
            all_found_tick: p(&self.all_found_tick),
            covered: p(&self.covered),
            fill: p(&self.fill),
            found_tick: p(&self.found_tick),
            absorption_survivors: p(&self.absorption_survivors),
            absorbed_survivors: c(&self.absorbed_survivors),
            trips_reached: p(&self.trips_reached),
            trip_ticks: p(&self.trip_ticks),
        }
    }
}

/// Experiment 1's environments, in the paper's order, with their number of green spots.
pub const EXP1_ENVS: [(&str, f64); 4] = [("3g3b", 3.0), ("4g2b", 4.0), ("5g1b", 5.0), ("6g0b", 6.0)];

/// The paper's Fig. 4 (left) absorption percentages (PAPER X2); None for a method the paper
/// did not measure.
pub fn paper_absorption(m: Method) -> Option<f64> {
    m.paper().map(|p| p.absorption_pct)
}

/// The methods a sweep ran, by number (figures and tables show those, whichever they are).
fn methods_of(sweep: &Sweep) -> Vec<Method> {
    let mut v: Vec<Method> = sweep.configs.iter().map(|c| c.method).collect();
    v.sort();
    v.dedup();
    v
}

/// What the absorption columns mean (the definitions are in `core/src/metrics.rs`).
const ABSORPTION_NOTE: &str = "*Absorption* is the paper's measure (X2): of the workers alive and unsuccessful at the threshold, the share placed by the decision step — the spot W5 chose (or a later decision, W7), or one of their colour met on the way there (W6) — before their first return to the nest; a start in a spot already full does not count. *Per run* is the mean of the runs' percentages ± its 95 % interval (Student's t); *pooled* is absorbed over unsuccessful summed over the runs (the paper's 87.09 % is 27 of 31), with its 95 % interval (Wilson's over the effective number of workers, `launch/stats.rs`), the one the claims are judged on. *Found between decisions*: unsuccessful workers that instead found a spot in the random walk between two decisions that found nothing (W7's retries): a search, not the decision step, so not absorbed. *Eventually working* is the share that worked at any later tick, by any path (a return, a recharge and a new search included). *Displaced*: workers that left a spot holding more than its capacity (W7, with the claims of ours). *Mean fill after T*: the share of all spots' places taken, averaged over the ticks after the threshold. *Trips reached*: trips to a chosen spot, a charger or a station that truly got there, of those that ended for navigation's sake.";

/// "7 of 10 (mean tick 412)": the runs in which every spot was found, and when.
fn all_found(m: &Measures) -> String {
    let k = m.all_found.values().iter().filter(|&&x| x > 0.0).count();
    let when = m.all_found_tick.est();
    if m.all_found.is_empty() {
        "–".into()
    } else if k == 0 {
        format!("0 of {}", m.all_found.len())
    } else {
        format!("{k} of {} (mean tick {:.0})", m.all_found.len(), when.mean)
    }
}

/// "82.87 (80.12 to 85.31), 532 of 642": a pooled share in percent with its interval.
fn pooled(c: &Counts) -> String {
    let (k, n) = c.totals();
    if c.runs() == 0 {
        return "–".into();
    }
    let d = Diff::from(c.share());
    if d.lo.is_finite() {
        format!("{:.2} ({:.2} to {:.2}), {k} of {n}", d.mean, d.lo, d.hi)
    } else {
        format!("{:.2}, {k} of {n}", d.mean)
    }
}

/// A pooled share as a point with its interval for the figures.
fn share_point(c: &Counts) -> Diff {
    if c.runs() == 0 { Diff::NONE } else { Diff::from(c.share()) }
}

/// A configuration's row label: `4 centralized`, and the reading of method 4's station when it
/// is not the scenario's own.
fn label(c: &crate::sweep::Config) -> String {
    if c.env == crate::sweep::HEARD_ENV {
        format!("{} {} (station hears what reaches it)", c.method.number(), c.method)
    } else {
        format!("{} {}", c.method.number(), c.method)
    }
}

fn paper_numbers(sweep: &Sweep, runs: &[RunRecord]) -> PaperNumbers {
    let mut n = PaperNumbers::default();
    for (ci, rows) in by_config(sweep, runs) {
        let c = &sweep.configs[ci];
        let m = Measures::of(&rows);
        match c.experiment.as_str() {
            "exp1" => {
                n.exp1.insert((c.env.clone(), c.method), m);
            }
            "exp2" if c.env == crate::sweep::HEARD_ENV => n.exp2_heard = Some(m),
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
    Sensitivity,
    Ablation,
    Sweep,
}

/// Measures by (environment, method), for the studies whose configurations are labelled so.
fn by_env(sweep: &Sweep, runs: &[RunRecord]) -> BTreeMap<(String, Method), Measures> {
    by_config(sweep, runs)
        .into_iter()
        .map(|(ci, rows)| ((sweep.configs[ci].env.clone(), sweep.configs[ci].method), Measures::of(&rows)))
        .collect()
}

/// The sensitivity study's section: per value, pooled absorption per method at each level and
/// whether the paper's order (4 > 3 > 1 ≈ 2) holds there.
fn sensitivity_section(s: &mut String, m: &BTreeMap<(String, Method), Measures>) {
    let _ = writeln!(
        s,
        "Each value of ours (PAPER X3), and each reading of the paper that is a value, is varied on its own, the others at the paper scenarios' defaults (marked *); experiment 2's scenario, every method. Absorption is the paper's measure (X2), pooled over the runs, with its 95 % interval. *The paper's order* is 4 > 3 > 1 ≈ 2, judged by the rules below: method 4 above 3, 3 above 1 and 2, 1 and 2 within ±{} points.\n",
        crate::judge::POINTS_TOL
    );
    let _ = writeln!(s, "{}\n", crate::claims::rules());
    for k in &crate::sweep::KNOBS {
        let _ = writeln!(s, "### {} — {}\n", k.name, k.what);
        let mut header = vec!["level"];
        header.extend(Method::paper_methods().map(Method::name));
        header.push("the paper's order");
        md_table(
            s,
            &header,
            k.levels.iter().map(|&level| {
                let env = crate::sweep::knob_env(k, level);
                let a = |meth| m.get(&(env.clone(), meth)).map(|x| x.absorbed.clone()).unwrap_or_default();
                let (a1, a2, a3, a4) =
                    (a(Method::STATIC), a(Method::DYNAMIC), a(Method::DECENTRALIZED), a(Method::CENTRALIZED));
                let mark = if level == k.default { " *" } else { "" };
                let cell = |c: &Counts| {
                    let d = share_point(c);
                    if d.lo.is_finite() {
                        format!("{:.1} ({:.1}-{:.1})", d.mean, d.lo, d.hi)
                    } else {
                        format!("{:.1}", d.mean)
                    }
                };
                vec![
                    format!("{}{mark}", crate::sweep::level_text(level)),
                    cell(&a1),
                    cell(&a2),
                    cell(&a3),
                    cell(&a4),
                    crate::claims::paper_order(&a1, &a2, &a3, &a4).text().to_string(),
                ]
            }),
        );
        let _ = writeln!(s);
    }
}

fn sensitivity_figures(sweep: &Sweep, out: &Path, runs: &[RunRecord]) -> anyhow::Result<()> {
    let m = by_env(sweep, runs);
    let panels: Vec<plots::Panel> = crate::sweep::KNOBS
        .iter()
        .map(|k| plots::Panel {
            title: k.name.to_string(),
            x: k.levels
                .iter()
                .map(|l| {
                    let t = crate::sweep::level_text(l);
                    if *l == k.default { format!("{t}*") } else { t.to_string() }
                })
                .collect(),
            series: methods_of(sweep)
                .iter()
                .enumerate()
                .map(|(i, &meth)| Series {
                    name: format!("{} {meth}", meth.number()),
                    color: plots::color(i),
                    points: k
                        .levels
                        .iter()
                        .map(|&l| {
                            m.get(&(crate::sweep::knob_env(k, l), meth))
                                .map_or(Diff::NONE, |x| share_point(&x.absorbed))
                        })
                        .collect(),
                })
                .collect(),
        })
        .collect();
    plots::panels(&out.join("sensitivity"), "absorption % (pooled)", &panels, 4, plots::YAxis::Percent)
}

fn claim_lines(s: &mut String, claims: Vec<Claim>) {
    let _ = writeln!(s, "{}\n", crate::claims::rules());
    claim_list(s, &claims);
}

fn claim_list(s: &mut String, claims: &[Claim]) {
    for c in claims {
        let _ = writeln!(s, "- **{}** — {} ({}): {}.", c.verdict.text(), c.text, c.source, c.numbers);
    }
}

/// The paper's claims judged on its ten runs and on all of ours; and which of them ten runs
/// cannot decide.
fn paper_claims(s: &mut String, n: &PaperNumbers, sweep: &Sweep) {
    let _ = writeln!(s, "{}\n", crate::claims::rules());
    let all = crate::claims::claims(n);
    let (first, last) = (sweep.seed, sweep.seed + u64::from(sweep.runs) - 1);
    if sweep.runs <= PAPER_RUNS {
        let _ = writeln!(s, "### On the {} runs (seeds {first}-{last})\n", sweep.runs);
        claim_list(s, &all);
        return;
    }
    let ten = crate::claims::claims(&n.first(u64::from(PAPER_RUNS)));
    let _ = writeln!(
        s,
        "### On the paper's ten runs (seeds {first}-{}), the paper's sample\n",
        first + u64::from(PAPER_RUNS) - 1
    );
    claim_list(s, &ten);
    let _ = writeln!(s, "\n### On all {} runs (seeds {first}-{last}), the estimate of our model\n", sweep.runs);
    claim_list(s, &all);
    let _ = writeln!(s, "\n### Where ten runs cannot decide\n");
    let mut any = false;
    for (t, a) in ten.iter().zip(&all) {
        if t.verdict != a.verdict {
            any = true;
            let _ = writeln!(
                s,
                "- {} ({}): {} with the paper's ten runs, {} with {}.",
                a.text,
                a.source,
                t.verdict.text(),
                a.verdict.text(),
                sweep.runs
            );
        }
    }
    if !any {
        let _ = writeln!(s, "Every claim gets the same verdict from ten runs as from {}.", sweep.runs);
    }
}

/// The paper's number of runs of a configuration (PAPER E7).
pub const PAPER_RUNS: u32 = 10;

/// The after-threshold table of experiment 2 (and of the ablation), one row per method.
fn after_threshold_table<'a>(
    s: &mut String,
    configs: impl Iterator<Item = (&'a crate::sweep::Config, usize, Measures)>,
) {
    let est = |v: &PerRun| v.est().show();
    md_table(
        s,
        &[
            "method",
            "runs",
            "absorption %, per run",
            "pooled (95 % CI), absorbed of unsuccessful",
            "paper",
            "found between decisions %",
            "eventually working %",
            "successful robots",
            "saturation events",
            "displaced",
            "mean fill after T %",
            "trips reached %",
            "runs that found every spot",
        ],
        configs.map(|(c, n, m)| {
            let mut row = absorption_cells(c, n, &m);
            row.extend([
                est(&m.found_between),
                est(&m.eventually_working),
                est(&m.successful),
                est(&m.saturation),
                est(&m.displaced),
                est(&m.fill),
                est(&m.trips_reached),
                all_found(&m),
            ]);
            row
        }),
    );
}

/// A configuration's first cells in the tables of absorption: the method, its runs, its
/// absorption per run and pooled, and the paper's.
fn absorption_cells(c: &crate::sweep::Config, runs: usize, m: &Measures) -> Vec<String> {
    vec![
        label(c),
        runs.to_string(),
        format!("{} (n = {})", m.absorption.est().show(), m.absorption.len()),
        pooled(&m.absorbed),
        paper_absorption(c.method).map_or("—".into(), |p| p.to_string()),
    ]
}

/// Which measure of a configuration a table or figure shows.
type Pick = fn(&Measures) -> &PerRun;

/// The ablation's paired differences, static minus nearest-needed, with a verdict each.
fn ablation_diffs(s: &mut String, m: &BTreeMap<(String, Method), Measures>) {
    let Ok(nn) = "nearest-needed".parse::<Method>() else { return };
    let (Some(a), Some(b)) = (m.get(&("3g3b".into(), Method::STATIC)), m.get(&("3g3b".into(), nn))) else {
        let _ = writeln!(s, "Not shown: a method's runs are missing.");
        return;
    };
    let verdict = |d: Diff, tol: f64| {
        if crate::judge::same(d, tol) == crate::judge::Verdict::Holds {
            "no difference"
        } else if crate::judge::more(d) == crate::judge::Verdict::Holds {
            "static higher"
        } else if crate::judge::less(d) == crate::judge::Verdict::Holds {
            "nearest-needed higher"
        } else {
            "undecided"
        }
    };
    // After-threshold measures only: the methods differ only in decisions, which begin at the
    // threshold.
    let absorbed = crate::judge::share_diff_points(&a.absorbed, &b.absorbed);
    let mut rows = vec![vec![
        "absorption %, pooled".to_string(),
        absorbed.show(),
        format!("{} (±{})", verdict(absorbed, crate::judge::POINTS_TOL), crate::judge::POINTS_TOL),
    ]];
    let per_run: [(&str, Pick, f64); 3] = [
        ("eventually working %", |x| &x.eventually_working, crate::judge::POINTS_TOL),
        ("mean fill after T %", |x| &x.fill, crate::judge::POINTS_TOL),
        ("saturation events", |x| &x.saturation, crate::judge::ROBOTS_TOL),
    ];
    rows.extend(per_run.iter().map(|&(name, pick, tol)| {
        let d = crate::judge::diff(pick(a), pick(b));
        vec![name.to_string(), d.show(), format!("{} (±{tol})", verdict(d, tol))]
    }));
    md_table(s, &["measure", "static - nearest-needed", "verdict (tolerance)"], rows);
}

/// The ablation's second table: each addition of ours turned on, against the defaults, per
/// method: the pooled absorption and its paired difference from the default.
fn additions_table(s: &mut String, m: &BTreeMap<(String, Method), Measures>) {
    let mut header = vec!["turned on", "what"];
    header.extend(Method::paper_methods().map(Method::name));
    let cell = |env: &str, meth: Method| -> String {
        let (Some(x), Some(base)) = (m.get(&(env.to_string(), meth)), m.get(&("3g3b".to_string(), meth))) else {
            return "–".into();
        };
        let d = crate::judge::share_diff_points(&x.absorbed, &base.absorbed);
        let lvl = share_point(&x.absorbed);
        if d.lo.is_finite() {
            format!("{:.2} ({:+.2}, {:+.2} to {:+.2})", lvl.mean, d.mean, d.lo, d.hi)
        } else {
            format!("{:.2} ({:+.2})", lvl.mean, d.mean)
        }
    };
    let mut rows: Vec<Vec<String>> = vec![{
        let mut r = vec!["nothing (the defaults)".to_string(), "the paper's text".to_string()];
        r.extend(Method::paper_methods().map(|meth| {
            m.get(&("3g3b".to_string(), meth)).map_or("–".into(), |x| format!("{:.2}", share_point(&x.absorbed).mean))
        }));
        r
    }];
    let all = ("ours", "all four together");
    for (label, what) in crate::sweep::ADDITIONS.iter().map(|(l, w, _, _)| (*l, *w)).chain(std::iter::once(all)) {
        let env = crate::sweep::addition_env(label);
        let mut r = vec![label.to_string(), what.to_string()];
        r.extend(Method::paper_methods().map(|meth| cell(&env, meth)));
        rows.push(r);
    }
    md_table(s, &header, rows);
}

/// Append a markdown table.
fn md_table(s: &mut String, header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) {
    let _ = writeln!(s, "| {} |", header.join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(header.len()));
    for r in rows {
        let _ = writeln!(s, "| {} |", r.join(" | "));
    }
}

/// The robustness study's compact table: per Chapar kill set, the survivors' pooled absorption
/// with no failure and killed at each tick.
fn robustness_grid(s: &mut String, m: &BTreeMap<(String, Method), Measures>, ticks: &[u64]) {
    let mut header = vec!["method".to_string(), "killed".to_string(), "none".to_string()];
    header.extend(ticks.iter().map(|t| format!("at tick {t}")));
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let mut rows = Vec::new();
    for meth in [Method::DECENTRALIZED, Method::CENTRALIZED] {
        let none = m.get(&("workers-0".to_string(), meth)).map_or("–".into(), |x| pooled(&x.absorbed_survivors));
        for set in ["couriers", "stations", "middle-station", "central-station", "all-chapar"] {
            let cells: Vec<String> = ticks
                .iter()
                .map(|&t| {
                    m.get(&(crate::claims::robustness_case(set, t), meth))
                        .map_or(String::new(), |x| pooled(&x.absorbed_survivors))
                })
                .collect();
            if cells.iter().all(String::is_empty) {
                continue;
            }
            let mut r = vec![label_of(meth), set.to_string(), none.clone()];
            r.extend(cells);
            rows.push(r);
        }
    }
    md_table(s, &header, rows);
}

fn label_of(m: Method) -> String {
    format!("{} {m}", m.number())
}

fn summary(sweep: &Sweep, runs: &[RunRecord], kind: Kind) -> String {
    let is_paper = kind == Kind::Paper;
    let mut s = String::new();
    let modes: std::collections::BTreeSet<&str> = runs.iter().map(|r| r.result.mode.as_str()).collect();
    let _ = writeln!(s, "# {} — summary\n", if is_paper { "Paper reproduction" } else { sweep.name.as_str() });
    let _ = writeln!(
        s,
        "{} runs per configuration, seeds {}..{}, run mode {}{}. Values are means ± the half-width of the 95 % confidence interval (Student's t); absorption is also pooled over the runs, with its 95 % interval.\n",
        sweep.runs,
        sweep.seed,
        sweep.seed + u64::from(sweep.runs) - 1,
        modes.into_iter().collect::<Vec<_>>().join(", "),
        sweep.ticks.map_or(String::new(), |t| format!(", {t} ticks per run"))
    );
    let grouped = by_config(sweep, runs);
    let est = |v: &PerRun| v.est().show();
    // The configurations of one experiment, with their measures.
    let configs = |exp: Option<&'static str>| {
        grouped
            .iter()
            .map(|(ci, rows)| (&sweep.configs[*ci], rows.len(), Measures::of(rows)))
            .filter(move |(c, _, _)| exp.is_none_or(|e| c.experiment == e))
    };
    match kind {
        Kind::Paper => {
            if sweep.runs > PAPER_RUNS {
                let _ = writeln!(
                    s,
                    "The paper ran every configuration {PAPER_RUNS} times (PAPER E7): its claims are judged below on the first {PAPER_RUNS} runs, the paper's sample, and on all {}, the estimate of our model (PAPER X5).\n",
                    sweep.runs
                );
            }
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
            let _ = writeln!(
                s,
                "Method 4 is run twice, once under each reading of its station (PAPER K1): *omniscient* (the paper's word in experiment 2: it hears the whole arena) and *hears what reaches it* (\"Chapars have a single task to transfer messages from robots to the Chapar station\").\n"
            );
            let _ = writeln!(s, "{}\n", ABSORPTION_NOTE);
            after_threshold_table(&mut s, configs(Some("exp2")));
            if sweep.runs > PAPER_RUNS {
                let _ = writeln!(s, "\nThe paper's ten runs alone (seeds {}..{}):\n", sweep.seed, sweep.seed + 9);
                let ten: Vec<(&crate::sweep::Config, usize, Measures)> = configs(Some("exp2"))
                    .map(|(c, _, m)| {
                        let m = m.first(u64::from(PAPER_RUNS));
                        (c, m.successful.len(), m)
                    })
                    .collect();
                md_table(
                    &mut s,
                    &["method", "runs", "absorption %, per run", "pooled (95 % CI), absorbed of unsuccessful", "paper"],
                    ten.iter().map(|(c, n, m)| absorption_cells(c, *n, m)),
                );
            }
            let _ = writeln!(s, "\n## The paper's claims, judged from these numbers\n");
            paper_claims(&mut s, &paper_numbers(sweep, runs), sweep);
        }
        Kind::Robustness => {
            let threshold = runs.first().map_or(0, |r| r.result.threshold_tick);
            let ticks = crate::sweep::robustness_ticks(threshold);
            let _ = writeln!(
                s,
                "Workers fail at the threshold (tick {threshold}), when unsuccessful workers start deciding (PAPER F1). Methods 3 and 4 lose Chapar agents at three times: from the start (tick {}), before the infrastructure has carried anything; at the threshold (tick {}); and in the middle of the decision phase (tick {}), when about half of the trips to chosen spots have ended (PAPER F2, F3). Absorption (as in every result) is over the workers alive and unsuccessful at the threshold, so a worker failed at the threshold counts as not absorbed; *of survivors* leaves the failed ones out. The claims below are judged on the survivors, pooled over the runs.\n",
                ticks[0], ticks[1], ticks[2]
            );
            let m = by_env(sweep, runs);
            let _ = writeln!(s, "## Chapar agents killed: absorption of the surviving workers, pooled (95 % CI)\n");
            robustness_grid(&mut s, &m, &ticks);
            let _ = writeln!(s, "\n## Every case\n");
            md_table(
                &mut s,
                &[
                    "case",
                    "method",
                    "runs",
                    "absorption %, per run",
                    "pooled",
                    "survivors, pooled",
                    "eventually working %",
                    "mean fill after T %",
                    "mean tick a spot was found",
                    "saturation",
                ],
                configs(None).map(|(c, n, m)| {
                    vec![
                        c.env.clone(),
                        c.method.to_string(),
                        n.to_string(),
                        est(&m.absorption),
                        pooled(&m.absorbed),
                        pooled(&m.absorbed_survivors),
                        est(&m.eventually_working),
                        est(&m.fill),
                        est(&m.found_tick),
                        est(&m.saturation),
                    ]
                }),
            );
            let _ = writeln!(s, "\n## The paper's robustness arguments (PAPER F1-F3), measured\n");
            claim_lines(&mut s, crate::claims::robustness_claims(&m, &ticks));
        }
        Kind::Scale => {
            md_table(
                &mut s,
                &[
                    "workers",
                    "method",
                    "runs",
                    "robots",
                    "absorption %, per run",
                    "pooled",
                    "eventually working %",
                    "mean fill after T %",
                    "spots",
                    "saturation",
                    "trips reached %",
                    "ticks/s",
                ],
                configs(None).map(|(c, n, m)| {
                    let group = grouped
                        .iter()
                        .find(|(ci, _)| &sweep.configs[**ci] == c)
                        .map(|(_, r)| r.as_slice())
                        .unwrap_or(&[]);
                    let spots = group.first().map_or(0, |r| r.result.spots.len());
                    let agents = group.first().map_or(0, |r| r.result.robots.len());
                    let tps: Vec<f64> = group.iter().map(|r| r.result.perf.ticks_per_s).collect();
                    vec![
                        c.env.trim_start_matches("n-").to_string(),
                        c.method.to_string(),
                        n.to_string(),
                        agents.to_string(),
                        est(&m.absorption),
                        pooled(&m.absorbed),
                        est(&m.eventually_working),
                        est(&m.fill),
                        spots.to_string(),
                        est(&m.saturation),
                        est(&m.trips_reached),
                        format!("{:.0}", Estimate::of(&tps).mean),
                    ]
                }),
            );
            let _ = writeln!(s, "\n## The paper's scalability claim (PAPER F4), measured\n");
            claim_lines(&mut s, scale_claims(sweep, runs));
        }
        Kind::Sensitivity => sensitivity_section(&mut s, &by_env(sweep, runs)),
        Kind::Ablation => {
            let _ = writeln!(
                s,
                "Every registered method on experiment 2's scenario (3G3B), the paper's four and ours; not in the paper's figures. *nearest-needed* is method 1 deciding by distance alone (no colour preference, no hop categories, `docs/methods.md`): the differences below are what PAPER W5's ordering buys. A method the paper did not measure shows — as its paper value.\n"
            );
            let _ = writeln!(s, "{}\n", ABSORPTION_NOTE);
            after_threshold_table(&mut s, configs(Some("ablation")).filter(|(c, _, _)| c.env == "3g3b"));
            let m = by_env(sweep, runs);
            let _ = writeln!(s, "\n## Static (method 1) minus nearest-needed, paired by run\n");
            ablation_diffs(&mut s, &m);
            let _ = writeln!(
                s,
                "\n## Our additions to the paper, one at a time\n\nEach is a scenario value, off by default (the defaults follow the paper's text); turned on here on its own, then all together. A cell is the pooled absorption % (its difference from the defaults, paired by seed, with its 95 % interval).\n"
            );
            additions_table(&mut s, &m);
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
                "absorption %, per run",
                "pooled",
                "eventually working %",
                "mean fill after T %",
                "saturation",
                "trips reached %",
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
                    pooled(&m.absorbed),
                    est(&m.eventually_working),
                    est(&m.fill),
                    est(&m.saturation),
                    est(&m.trips_reached),
                ]
            }),
        ),
    }
    s
}

fn paper_figures(sweep: &Sweep, out: &Path, runs: &[RunRecord]) -> anyhow::Result<()> {
    let n = paper_numbers(sweep, runs);
    let x: Vec<String> = EXP1_ENVS.iter().map(|(e, _)| e.to_uppercase()).collect();
    let series = |f: fn(&Measures) -> &PerRun| -> Vec<Series> {
        [(Method::STATIC, plots::BLUE_), (Method::DYNAMIC, plots::ORANGE_)]
            .iter()
            .map(|&(m, color)| Series {
                name: format!("method {} ({m})", m.number()),
                color,
                points: EXP1_ENVS
                    .iter()
                    .map(|(e, _)| n.exp1.get(&(e.to_string(), m)).map_or(Diff::NONE, |x| f(x).est().into()))
                    .collect(),
            })
            .collect()
    };
    if !n.exp1.is_empty() {
        let figures: [(&str, &str, &str, Pick); 3] = [
            ("fig3-left", "Green spots found before the threshold", "green spots", |m| &m.green_found),
            ("fig3-right", "Successful robots before the threshold", "robots", |m| &m.successful),
            ("fig4-right", "Robots deployed in green spots before the threshold", "robots", |m| &m.deployed_green),
        ];
        for (stem, title, y, pick) in figures {
            plots::lines(&out.join(stem), title, y, &x, &series(pick), plots::YAxis::Free)?;
        }
    }
    if !n.exp2.is_empty() {
        let mut bars: Vec<Bar> = Method::paper_methods()
            .map(|m| Bar {
                label: format!("{} {m}", m.number()),
                value: n.exp2.get(&m).map_or(Diff::NONE, |x| share_point(&x.absorbed)),
                reference: paper_absorption(m),
            })
            .collect();
        if let Some(h) = &n.exp2_heard {
            bars.push(Bar {
                label: "4, hears what reaches it".into(),
                value: share_point(&h.absorbed),
                reference: paper_absorption(Method::CENTRALIZED),
            });
        }
        plots::bars(
            &out.join("fig4-left"),
            "Absorption after the threshold, pooled (3G3B)",
            "absorption %",
            &bars,
            "paper",
            plots::YAxis::Percent,
        )?;
    }
    Ok(())
}

fn sweep_figures(sweep: &Sweep, out: &Path, runs: &[RunRecord]) -> anyhow::Result<()> {
    let grouped = by_config(sweep, runs);
    let bars = |f: &dyn Fn(&Measures) -> Diff| -> Vec<Bar> {
        grouped
            .iter()
            .map(|(ci, rows)| {
                let c = &sweep.configs[*ci];
                Bar { label: format!("{} {}", c.env, c.method), value: f(&Measures::of(rows)), reference: None }
            })
            .collect()
    };
    plots::bars(
        &out.join("absorption"),
        "Absorption after the threshold, pooled",
        "absorption %",
        &bars(&|m| share_point(&m.absorbed)),
        "",
        plots::YAxis::Percent,
    )?;
    plots::bars(
        &out.join("successful"),
        "Successful robots before the threshold",
        "robots",
        &bars(&|m| m.successful.est().into()),
        "",
        plots::YAxis::Free,
    )?;
    Ok(())
}

fn ablation_figures(sweep: &Sweep, out: &Path, runs: &[RunRecord]) -> anyhow::Result<()> {
    let m = by_env(sweep, runs);
    let bars: Vec<Bar> = methods_of(sweep)
        .into_iter()
        .map(|meth| Bar {
            label: format!("{} {meth}", meth.number()),
            value: m.get(&("3g3b".into(), meth)).map_or(Diff::NONE, |x| share_point(&x.absorbed)),
            reference: paper_absorption(meth),
        })
        .collect();
    plots::bars(
        &out.join("ablation"),
        "Absorption after the threshold, pooled, every method (3G3B)",
        "absorption %",
        &bars,
        "paper",
        plots::YAxis::Percent,
    )
}

fn robustness_figures(sweep: &Sweep, out: &Path, runs: &[RunRecord]) -> anyhow::Result<()> {
    let m = by_env(sweep, runs);
    let x: Vec<String> = crate::sweep::ROBUSTNESS_WORKER_FAILURES.iter().map(|k| k.to_string()).collect();
    let series = |f: &dyn Fn(&Measures) -> Diff| -> Vec<Series> {
        methods_of(sweep)
            .iter()
            .enumerate()
            .map(|(i, &meth)| Series {
                name: format!("method {} ({meth})", meth.number()),
                color: plots::color(i),
                points: crate::sweep::ROBUSTNESS_WORKER_FAILURES
                    .iter()
                    .map(|k| m.get(&(format!("workers-{k}"), meth)).map_or(Diff::NONE, f))
                    .collect(),
            })
            .collect()
    };
    use plots::YAxis::{Free, Percent};
    type Of = fn(&Measures) -> Diff;
    let figures: [(&str, &str, &str, plots::YAxis, Of); 5] = [
        ("robust-absorption", "Absorption vs workers failed at the threshold", "absorption % (pooled)", Percent, |x| {
            share_point(&x.absorbed)
        }),
        (
            "robust-absorption-survivors",
            "Absorption of the surviving workers vs workers failed",
            "absorption % (survivors, pooled)",
            Percent,
            |x| share_point(&x.absorbed_survivors),
        ),
        ("robust-coverage", "Spots covered at the end vs workers failed", "covered spots", Free, |x| {
            x.covered.est().into()
        }),
        ("robust-fill", "Places taken after the threshold vs workers failed", "mean fill %", Percent, |x| {
            x.fill.est().into()
        }),
        ("robust-time", "Mean tick a spot was first found vs workers failed", "tick", Free, |x| {
            x.found_tick.est().into()
        }),
    ];
    for (stem, title, y, axis, pick) in figures {
        plots::lines(&out.join(stem), title, y, &x, &series(&pick), axis)?;
    }
    // Methods 3 and 4: one panel per set of Chapar agents killed, absorption of the survivors
    // with none killed and killed at each time.
    let threshold = runs.first().map_or(0, |r| r.result.threshold_tick);
    let ticks = crate::sweep::robustness_ticks(threshold);
    let mut panels = Vec::new();
    for (meth, set) in [
        (Method::DECENTRALIZED, "couriers"),
        (Method::DECENTRALIZED, "middle-station"),
        (Method::DECENTRALIZED, "stations"),
        (Method::DECENTRALIZED, "all-chapar"),
        (Method::CENTRALIZED, "couriers"),
        (Method::CENTRALIZED, "central-station"),
        (Method::CENTRALIZED, "all-chapar"),
    ] {
        let mut points =
            vec![m.get(&("workers-0".into(), meth)).map_or(Diff::NONE, |x| share_point(&x.absorbed_survivors))];
        points.extend(ticks.iter().map(|&t| {
            m.get(&(crate::claims::robustness_case(set, t), meth))
                .map_or(Diff::NONE, |x| share_point(&x.absorbed_survivors))
        }));
        let mut x = vec!["none".to_string()];
        x.extend(ticks.iter().map(|t| format!("@{t}")));
        panels.push(plots::Panel {
            title: format!("{}: {set}", meth.number()),
            x,
            series: vec![Series { name: format!("method {}", meth.number()), color: plots::color(0), points }],
        });
    }
    plots::panels(&out.join("robust-chapar"), "absorption % (survivors, pooled)", &panels, 4, Percent)?;
    Ok(())
}

/// A scale sweep's sizes in order, the measures and the ticks/s of each (size, method).
struct ScaleData {
    sizes: Vec<u32>,
    measures: BTreeMap<(u32, Method), Measures>,
    ticks_per_s: BTreeMap<(u32, Method), Vec<f64>>,
}

fn scale_measures(sweep: &Sweep, runs: &[RunRecord]) -> ScaleData {
    let mut sizes = Vec::new();
    let mut m = BTreeMap::new();
    let mut tps = BTreeMap::new();
    for (ci, rows) in by_config(sweep, runs) {
        let c = &sweep.configs[ci];
        let Ok(n) = c.env.trim_start_matches("n-").parse::<u32>() else { continue };
        if !sizes.contains(&n) {
            sizes.push(n);
        }
        tps.insert((n, c.method), rows.iter().map(|r| r.result.perf.ticks_per_s).collect());
        m.insert((n, c.method), Measures::of(&rows));
    }
    sizes.sort_unstable();
    ScaleData { sizes, measures: m, ticks_per_s: tps }
}

/// PAPER F4 on a scale sweep's runs: smallest against largest swarm.
pub fn scale_claims(sweep: &Sweep, runs: &[RunRecord]) -> Vec<Claim> {
    let ScaleData { sizes, measures, .. } = scale_measures(sweep, runs);
    match (sizes.first(), sizes.last()) {
        (Some(&lo), Some(&hi)) => crate::claims::scale_claims(lo, hi, &measures),
        _ => Vec::new(),
    }
}

fn scale_figures(sweep: &Sweep, out: &Path, runs: &[RunRecord]) -> anyhow::Result<()> {
    let ScaleData { sizes, measures: m, ticks_per_s: tps } = scale_measures(sweep, runs);
    let x: Vec<String> = sizes.iter().map(u32::to_string).collect();
    let series = |f: &dyn Fn(u32, Method) -> Diff| -> Vec<Series> {
        methods_of(sweep)
            .iter()
            .enumerate()
            .map(|(i, &meth)| Series {
                name: format!("method {} ({meth})", meth.number()),
                color: plots::color(i),
                points: sizes.iter().map(|&n| f(n, meth)).collect(),
            })
            .collect()
    };
    let m = &m;
    plots::lines(
        &out.join("scale-absorption"),
        "Absorption vs swarm size (workers)",
        "absorption % (pooled)",
        &x,
        &series(&|n, meth| m.get(&(n, meth)).map_or(Diff::NONE, |x| share_point(&x.absorbed))),
        plots::YAxis::Percent,
    )?;
    plots::lines(
        &out.join("scale-coverage"),
        "Places taken after the threshold vs swarm size",
        "mean fill %",
        &x,
        &series(&|n, meth| m.get(&(n, meth)).map_or(Diff::NONE, |x| x.fill.est().into())),
        plots::YAxis::Percent,
    )?;
    plots::lines(
        &out.join("scale-ticks"),
        "Simulation speed vs swarm size",
        "ticks/s",
        &x,
        &series(&|n, meth| Estimate::of(tps.get(&(n, meth)).map_or(&[][..], Vec::as_slice)).into()),
        plots::YAxis::Free,
    )?;
    Ok(())
}

/// Everything an experiment writes from `runs`.
pub fn write_all(sweep: &Sweep, out: &Path, runs: &[RunRecord], kind: Kind) -> anyhow::Result<()> {
    write_csvs(sweep, out, runs)?;
    let path = out.join("summary.md");
    std::fs::write(&path, summary(sweep, runs, kind)).with_context(|| format!("write {}", path.display()))?;
    match kind {
        Kind::Paper => paper_figures(sweep, out, runs),
        Kind::Robustness => robustness_figures(sweep, out, runs),
        Kind::Scale => scale_figures(sweep, out, runs),
        Kind::Sensitivity => sensitivity_figures(sweep, out, runs),
        Kind::Ablation => ablation_figures(sweep, out, runs),
        Kind::Sweep => sweep_figures(sweep, out, runs),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn measures_are_kept_by_run_whatever_the_order_of_the_file() {
        let runs: Vec<RunRecord> = [3u32, 0, 2]
            .iter()
            .map(|&run| {
                let mut result = crate::experiment::tests::a_result();
                result.after_threshold.absorption_pct = Some(f64::from(run) * 10.0);
                RunRecord { experiment: "exp2".into(), env: "3g3b".into(), run, result }
            })
            .collect();
        let refs: Vec<&RunRecord> = runs.iter().collect();
        let m = Measures::of(&refs);
        assert_eq!(m.absorption.values(), vec![0.0, 20.0, 30.0]);
        assert_eq!(m.absorption.get(3), Some(30.0));
    }
}
