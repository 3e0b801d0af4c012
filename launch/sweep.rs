//! Sweeps: what an experiment runs. A sweep is a list of configurations (scenario file x
//! method, with a label) times a number of runs; run `k` of every configuration uses seed
//! `seed + k`, so methods are compared on the same placements. `paper` is a built-in sweep;
//! `SWEEP.toml` files describe others (scenarios x methods x parameter variants).

use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};
use serde::{Deserialize, Serialize};

use chapar_core::Scenario;
use chapar_core::scenario::Method;

use crate::Failure;

/// The paper's scenario files, built in so that `chapar experiment paper` works from anywhere.
pub const PAPER_SCENARIOS: [(&str, &str); 5] = [
    ("exp1-3g3b", include_str!("../scenarios/paper/exp1-3g3b.toml")),
    ("exp1-4g2b", include_str!("../scenarios/paper/exp1-4g2b.toml")),
    ("exp1-5g1b", include_str!("../scenarios/paper/exp1-5g1b.toml")),
    ("exp1-6g0b", include_str!("../scenarios/paper/exp1-6g0b.toml")),
    ("exp2-3g3b", include_str!("../scenarios/paper/exp2-3g3b.toml")),
];

/// One configuration of a sweep.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Config {
    /// Which experiment (and so which CSV file) it belongs to.
    pub experiment: String,
    /// The environment label (`3g3b`, or a scenario and variant).
    pub env: String,
    pub method: Method,
    /// The scenario file, inside the output directory.
    pub scenario: String,
    /// FNV hash of the scenario text, to notice a changed file on resume.
    pub scenario_hash: String,
    /// Planned failures (`--kill` specs) of every run of this configuration.
    #[serde(default)]
    pub kills: Vec<String>,
}

/// A sweep: the configurations and the run parameters.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sweep {
    pub name: String,
    pub runs: u32,
    pub seed: u64,
    pub ticks: Option<u64>,
    pub configs: Vec<Config>,
}

fn fnv(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Write a scenario text into `out/scenarios/NAME.toml`, check it, and describe it.
fn place_scenario(out: &Path, name: &str, text: &str) -> Result<(String, String), Failure> {
    let dir = out.join("scenarios");
    std::fs::create_dir_all(&dir).with_context(|| format!("create {}", dir.display())).map_err(Failure::Runtime)?;
    let rel = format!("scenarios/{name}.toml");
    let path = out.join(&rel);
    // Rewrite only when different, so a resumed sweep sees the very same file.
    if std::fs::read_to_string(&path).ok().as_deref() != Some(text) {
        std::fs::write(&path, text).with_context(|| format!("write {}", path.display())).map_err(Failure::Runtime)?;
    }
    Scenario::load(&path)?;
    Ok((rel, fnv(text)))
}

/// The environment label of experiment 2's method 4 under the other reading of PAPER K1: its
/// station hears only what reaches it.
pub const HEARD_ENV: &str = "3g3b-heard";

/// `text` (a scenario) with `field` set to `value` in every station of `method`.
fn set_stations(text: &str, method: Method, field: &str, value: toml::Value) -> Result<String, String> {
    let mut table: toml::Table = text.parse().map_err(|e| format!("not TOML: {e}"))?;
    let stations = table.get_mut("stations").and_then(toml::Value::as_array_mut).ok_or("no [[stations]]")?;
    for st in stations {
        let st = st.as_table_mut().ok_or("a station is not a table")?;
        let of_method = st
            .get("methods")
            .and_then(toml::Value::as_array)
            .is_some_and(|ms| ms.iter().any(|m| m.as_str() == Some(method.name())));
        if of_method {
            st.insert(field.to_string(), value.clone());
        }
    }
    toml::to_string(&table).map_err(|e| e.to_string())
}

/// The paper's two experiments (PAPER X1, PAPER X2), and method 4 of experiment 2 once more
/// under the other reading of its station (PAPER K1).
pub fn paper(out: &Path, runs: u32, seed: u64, ticks: Option<u64>) -> Result<Sweep, Failure> {
    let mut configs = Vec::new();
    for (name, text) in PAPER_SCENARIOS {
        let (scenario, scenario_hash) = place_scenario(out, name, text)?;
        let (experiment, env) = name.split_once('-').unwrap_or(("exp", name));
        let methods: Vec<Method> = if experiment == "exp1" {
            vec![Method::STATIC, Method::DYNAMIC]
        } else {
            Method::paper_methods().collect()
        };
        for method in methods {
            configs.push(Config {
                experiment: experiment.into(),
                env: env.into(),
                method,
                scenario: scenario.clone(),
                scenario_hash: scenario_hash.clone(),
                kills: Vec::new(),
            });
        }
    }
    let heard = set_stations(PAPER_SCENARIOS[4].1, Method::CENTRALIZED, "omniscient", toml::Value::Boolean(false))
        .map_err(|e| Failure::Runtime(anyhow!("{HEARD_ENV}: {e}")))?;
    let (scenario, scenario_hash) = place_scenario(out, &format!("exp2-{HEARD_ENV}"), &heard)?;
    configs.push(Config {
        experiment: "exp2".into(),
        env: HEARD_ENV.into(),
        method: Method::CENTRALIZED,
        scenario,
        scenario_hash,
        kills: Vec::new(),
    });
    Ok(Sweep { name: "paper".into(), runs, seed, ticks, configs })
}

/// Worker failures the robustness study applies at the threshold.
pub const ROBUSTNESS_WORKER_FAILURES: [u16; 4] = [0, 1, 3, 5];

/// When the robustness study kills Chapar agents: from the start (tick 1), at the threshold
/// `t`, and in the middle of the decision phase, 50 ticks later, when about half of the trips
/// to chosen spots have ended (their median length is 28-46 ticks).
pub fn robustness_ticks(t: u64) -> [u64; 3] {
    [1, t, t + 50]
}

/// The sets of Chapar agents the robustness study kills, by method: (label, agents).
fn kill_sets(sc: &Scenario) -> Vec<(Method, &'static str, Vec<String>)> {
    let couriers: Vec<String> = (1..=sc.couriers.count).map(|c| format!("courier:{c}")).collect();
    let chain: Vec<String> = sc.stations_for(Method::DECENTRALIZED).map(|s| format!("station:{}", s.id)).collect();
    let middle: Vec<String> = sc
        .stations_for(Method::DECENTRALIZED)
        .nth(chain.len() / 2)
        .map(|s| format!("station:{}", s.id))
        .into_iter()
        .collect();
    let central: Vec<String> = sc.stations_for(Method::CENTRALIZED).map(|s| format!("station:{}", s.id)).collect();
    let both = |a: &[String], b: &[String]| a.iter().chain(b).cloned().collect::<Vec<_>>();
    vec![
        (Method::DECENTRALIZED, "couriers", couriers.clone()),
        (Method::DECENTRALIZED, "stations", chain.clone()),
        (Method::DECENTRALIZED, "middle-station", middle),
        (Method::DECENTRALIZED, "all-chapar", both(&couriers, &chain)),
        (Method::CENTRALIZED, "couriers", couriers.clone()),
        (Method::CENTRALIZED, "central-station", central.clone()),
        (Method::CENTRALIZED, "all-chapar", both(&couriers, &central)),
    ]
}

/// The robustness study (PAPER F1, PAPER F2, PAPER F3): every method on experiment 2's scenario
/// with 0, 1, 3 and 5 random workers killed at the threshold (F1); and methods 3 and 4 with
/// their couriers, their stations (method 3: all, or the middle one of the chain; method 4:
/// the only one) or all their Chapar agents killed, each at every tick of
/// [`robustness_ticks`] (F2, F3).
pub fn robustness(out: &Path, runs: u32, seed: u64, ticks: Option<u64>) -> Result<Sweep, Failure> {
    let (name, text) = PAPER_SCENARIOS[4];
    let (scenario, scenario_hash) = place_scenario(out, name, text)?;
    let sc = Scenario::load(&out.join(&scenario))?;
    let at = sc.workers.foraging_threshold_ticks;
    let mut configs = Vec::new();
    let mut push = |env: String, method: Method, kills: Vec<String>| {
        configs.push(Config {
            experiment: "robustness".into(),
            env,
            method,
            scenario: scenario.clone(),
            scenario_hash: scenario_hash.clone(),
            kills,
        });
    };
    for method in Method::paper_methods() {
        for k in ROBUSTNESS_WORKER_FAILURES {
            let kills = if k == 0 { Vec::new() } else { vec![format!("random-worker:{k}@{at}")] };
            push(format!("workers-{k}"), method, kills);
        }
    }
    for tick in robustness_ticks(at) {
        for (method, set, agents) in kill_sets(&sc) {
            let kills = agents.iter().map(|a| format!("{a}@{tick}")).collect();
            push(crate::claims::robustness_case(set, tick), method, kills);
        }
    }
    Ok(Sweep { name: "robustness".into(), runs, seed, ticks, configs })
}

/// Our additions to the paper, each a scenario value off by default, which the ablation study
/// turns on one at a time (and all together): (label, what it is, dotted path, TOML value).
pub const ADDITIONS: [(&str, &str, &str, &str); 4] = [
    ("claims", "the claim field: a deployed worker's flood says where it works (W7)", "method.claims", "true"),
    ("smaller-hops", "a replaced row keeps the smaller hop count (M3)", "method.merge_hops", "\"smaller\""),
    ("station-flood", "stations also flood every 4 ticks, as robots do (K1)", "method.station_flood_period_ticks", "4"),
    ("unlimited-couriers", "couriers never run out of energy", "couriers.battery_ticks", "\"unlimited\""),
];

/// The environment label of an addition of ours (`3g3b+claims`), or of all of them (`3g3b+ours`).
pub fn addition_env(label: &str) -> String {
    format!("3g3b+{label}")
}

/// A TOML value written as in a file (`0.5`, `true`, `"smaller"`).
fn toml_value(text: &str) -> Result<toml::Value, String> {
    let t: toml::Table = format!("v = {text}").parse().map_err(|e| format!("`{text}` is not a TOML value: {e}"))?;
    t.get("v").cloned().ok_or_else(|| format!("`{text}` is not a TOML value"))
}

/// The ablation study (ours, not in the paper): experiment 2's scenario under every registered
/// method, the paper's four and ours side by side (nearest-needed shows what PAPER W5's colour
/// and hop ordering buy); and the paper's four with each of our additions to the paper
/// ([`ADDITIONS`]) turned on, one at a time and all together.
pub fn ablation(out: &Path, runs: u32, seed: u64, ticks: Option<u64>) -> Result<Sweep, Failure> {
    let (name, text) = PAPER_SCENARIOS[4];
    let (scenario, scenario_hash) = place_scenario(out, name, text)?;
    let mut configs: Vec<Config> = Method::all()
        .map(|method| Config {
            experiment: "ablation".into(),
            env: "3g3b".into(),
            method,
            scenario: scenario.clone(),
            scenario_hash: scenario_hash.clone(),
            kills: Vec::new(),
        })
        .collect();
    let set = |table: &mut toml::Table, path: &str, value: &str| -> Result<(), Failure> {
        let v = toml_value(value).map_err(|e| Failure::Runtime(anyhow!(e)))?;
        set_dotted(table, path, v).map_err(|e| Failure::Runtime(anyhow!("{path}: {e}")))
    };
    let base: toml::Table = text.parse().map_err(|e| Failure::Runtime(anyhow!("{name}: {e}")))?;
    let mut all = base.clone();
    let mut variants = Vec::new();
    for (label, _, path, value) in ADDITIONS {
        let mut t = base.clone();
        set(&mut t, path, value)?;
        set(&mut all, path, value)?;
        variants.push((label, t));
    }
    variants.push(("ours", all));
    for (label, table) in variants {
        let text = toml::to_string(&table).map_err(|e| Failure::Runtime(e.into()))?;
        let (scenario, scenario_hash) = place_scenario(out, &format!("{name}_{label}"), &text)?;
        for method in Method::paper_methods() {
            configs.push(Config {
                experiment: "ablation".into(),
                env: addition_env(label),
                method,
                scenario: scenario.clone(),
                scenario_hash: scenario_hash.clone(),
                kills: Vec::new(),
            });
        }
    }
    Ok(Sweep { name: "ablation".into(), runs, seed, ticks, configs })
}

/// Swarm sizes of the scale study.
pub const SCALE_SIZES: [u32; 5] = [10, 50, 100, 250, 500];

/// The scale study (PAPER F4): every method at each size, the arena, spots, couriers and
/// stations scaled to keep the paper's density (see `chapar bench` for the scaling rule).
pub fn scale(out: &Path, sizes: &[u32], runs: u32, seed: u64, ticks: Option<u64>) -> Result<Sweep, Failure> {
    let mut configs = Vec::new();
    for &n in sizes {
        let text = crate::bench::scaled_scenario(n.max(1), ticks.unwrap_or(1000));
        let (scenario, scenario_hash) = place_scenario(out, &format!("scale-{n}"), &text)?;
        for method in Method::paper_methods() {
            configs.push(Config {
                experiment: "scale".into(),
                env: format!("n-{n}"),
                method,
                scenario: scenario.clone(),
                scenario_hash: scenario_hash.clone(),
                kills: Vec::new(),
            });
        }
    }
    Ok(Sweep { name: "scale".into(), runs, seed, ticks, configs })
}

/// One value of ours (PAPER X3), or one reading of the paper, that the sensitivity study
/// varies, with its levels; the default of the paper scenarios is among them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knob {
    /// The label in tables and file names.
    pub name: &'static str,
    /// What it is, for the summary.
    pub what: &'static str,
    /// Where it is set: a dotted scenario path (`radio.worker_range_m`), a field of every
    /// station of a method (`stations[decentralized].range_m`), or the spacing of a method's
    /// chain (`stations[decentralized].spacing_m`: the stations keep their order and their
    /// middle, each the spacing from the next).
    pub path: &'static str,
    /// The levels as TOML values (`0.5`, `true`, `"on_change"`).
    pub levels: &'static [&'static str],
    pub default: &'static str,
}

/// The values of ours and the readings that the paper's conclusions might depend on, each
/// varied one at a time around the paper scenarios' defaults (`chapar experiment sensitivity`).
pub const KNOBS: [Knob; 13] = [
    Knob {
        name: "run_ticks",
        what: "run length (ticks; the threshold is at 250)",
        path: "framework.run_ticks",
        levels: &["500", "750", "1000", "1500"],
        default: "1000",
    },
    Knob {
        name: "worker_range_m",
        what: "worker radio range (m; E4 asks for more than 0.424)",
        path: "radio.worker_range_m",
        levels: &["0.45", "0.5", "0.75", "1.0"],
        default: "0.5",
    },
    Knob {
        name: "flood_period_ticks",
        what: "flood period (ticks between two floods of a robot's table, M4)",
        path: "radio.flood_period_ticks",
        levels: &["1", "4", "16", "64"],
        default: "4",
    },
    Knob {
        name: "courier_speed_mps",
        what: "courier speed (m/s; workers go 0.1)",
        path: "couriers.speed_mps",
        levels: &["0.15", "0.3", "0.6"],
        default: "0.3",
    },
    Knob {
        name: "courier_battery_ticks",
        what: "courier battery (ticks of operation; the default is a worker's whole battery)",
        path: "couriers.battery_ticks",
        levels: &["300", "600", "1250", "\"unlimited\""],
        default: "1250",
    },
    Knob {
        name: "work_ticks",
        what: "working energy (ticks of work in a spot, W3)",
        path: "workers.work_ticks",
        levels: &["100", "250", "500", "100000"],
        default: "500",
    },
    Knob {
        name: "chain_range_m",
        what: "range of method 3's stations (m; 0.75 apart, C1: 0.6 breaks the chain, 1.5 reaches past the next)",
        path: "stations[decentralized].range_m",
        levels: &["0.6", "0.8", "1.0", "1.5"],
        default: "0.8",
    },
    Knob {
        name: "chain_spacing_m",
        what: "spacing of method 3's stations (m; range 0.8, C1: 0.9 breaks the chain)",
        path: "stations[decentralized].spacing_m",
        levels: &["0.6", "0.75", "0.9"],
        default: "0.75",
    },
    Knob {
        name: "central_omniscient",
        what: "method 4's station hears the whole arena (K1's \"omniscient\"), or only what reaches it",
        path: "stations[centralized].omniscient",
        levels: &["true", "false"],
        default: "true",
    },
    Knob {
        name: "station_sends",
        what: "when stations send (K1: a message not similar to theirs, or only a change of their table)",
        path: "method.station_sends",
        levels: &["\"on_difference\"", "\"on_change\""],
        default: "\"on_difference\"",
    },
    Knob {
        name: "station_flood_period_ticks",
        what: "stations' periodic flood (ticks; ours, 0: none)",
        path: "method.station_flood_period_ticks",
        levels: &["0", "4", "16"],
        default: "0",
    },
    Knob {
        name: "hop_category_width",
        what: "hop-category width (hops, W5)",
        path: "method.hop_category_width",
        levels: &["1", "5", "10", "100"],
        default: "5",
    },
    Knob {
        name: "decision_attempts",
        what: "decision attempts before a return (W7)",
        path: "method.decision_attempts",
        levels: &["1", "3", "5", "10"],
        default: "3",
    },
];

/// A level as tables and file names show it: `0.75`, `on_change`.
pub fn level_text(level: &str) -> &str {
    level.trim_matches('"')
}

/// The environment label of a knob at a level: `worker_range_m=0.75`; the defaults share
/// one configuration, `default`.
pub fn knob_env(k: &Knob, level: &str) -> String {
    if level == k.default { "default".into() } else { format!("{}={}", k.name, level_text(level)) }
}

/// `text` (a scenario) with `knob` at `level`.
pub fn with_knob(text: &str, knob: &Knob, level: &str) -> Result<String, String> {
    let value = toml_value(level)?;
    let Some(rest) = knob.path.strip_prefix("stations[") else {
        let mut table: toml::Table = text.parse().map_err(|e| format!("not TOML: {e}"))?;
        set_dotted(&mut table, knob.path, value)?;
        return toml::to_string(&table).map_err(|e| e.to_string());
    };
    let (method, field) = rest.split_once("].").ok_or("a station path is stations[METHOD].FIELD")?;
    let method: Method = method.parse()?;
    if field != "spacing_m" {
        return set_stations(text, method, field, value);
    }
    let spacing = value.as_float().ok_or("a spacing is a number")?;
    let mut table: toml::Table = text.parse().map_err(|e| format!("not TOML: {e}"))?;
    let stations = table.get_mut("stations").and_then(toml::Value::as_array_mut).ok_or("no [[stations]]")?;
    let mut chain: Vec<&mut toml::Table> = stations
        .iter_mut()
        .filter_map(toml::Value::as_table_mut)
        .filter(|st| {
            st.get("methods")
                .and_then(toml::Value::as_array)
                .is_some_and(|ms| ms.iter().any(|m| m.as_str() == Some(method.name())))
        })
        .collect();
    let x = |st: &toml::Table| st.get("center_m").and_then(toml::Value::as_array).and_then(|c| c.first()?.as_float());
    let xs: Option<Vec<f64>> = chain.iter().map(|st| x(st)).collect();
    let xs = xs.ok_or("a station without center_m = [x, y]")?;
    let middle = xs.iter().sum::<f64>() / xs.len().max(1) as f64;
    let n = chain.len() as f64;
    for (i, st) in chain.iter_mut().enumerate() {
        let at = middle + (i as f64 - (n - 1.0) / 2.0) * spacing;
        if let Some(c) = st.get_mut("center_m").and_then(toml::Value::as_array_mut) {
            c[0] = toml::Value::Float(at);
        }
    }
    toml::to_string(&table).map_err(|e| e.to_string())
}

/// The sensitivity study: experiment 2's scenario with each of [`KNOBS`] at each of its levels
/// (the others at their defaults), every method.
pub fn sensitivity(out: &Path, runs: u32, seed: u64, ticks: Option<u64>) -> Result<Sweep, Failure> {
    let (name, base) = PAPER_SCENARIOS[4];
    let mut configs = Vec::new();
    let mut add = |env: String, text: &str| -> Result<(), Failure> {
        let (scenario, scenario_hash) = place_scenario(out, &format!("{name}_{}", env.replace('=', "_")), text)?;
        for method in Method::paper_methods() {
            configs.push(Config {
                experiment: "sensitivity".into(),
                env: env.clone(),
                method,
                scenario: scenario.clone(),
                scenario_hash: scenario_hash.clone(),
                kills: Vec::new(),
            });
        }
        Ok(())
    };
    add("default".into(), base)?;
    for k in &KNOBS {
        for &level in k.levels.iter().filter(|&&l| l != k.default) {
            let text = with_knob(base, k, level).map_err(|e| Failure::Runtime(anyhow!("{}: {e}", k.name)))?;
            add(knob_env(k, level), &text)?;
        }
    }
    Ok(Sweep { name: "sensitivity".into(), runs, seed, ticks, configs })
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    name: String,
    #[serde(default = "default_runs")]
    runs: u32,
    #[serde(default)]
    seed: u64,
    ticks: Option<u64>,
    scenarios: Vec<PathBuf>,
    methods: Vec<Method>,
    #[serde(default)]
    variants: Vec<RawVariant>,
    /// Planned failures for every run (`--kill` specs).
    #[serde(default)]
    kills: Vec<String>,
}

/// Runs per configuration unless `--runs` or a sweep file says otherwise: enough to decide
/// what ten cannot (PAPER X5); runs are cheap.
pub const DEFAULT_RUNS: u32 = 100;

fn default_runs() -> u32 {
    DEFAULT_RUNS
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVariant {
    label: String,
    /// Dotted scenario paths and their values: `{ "radio.worker_range_m" = 0.3 }`.
    set: toml::Table,
}

fn bad(file: &Path, field: &str, reason: impl std::fmt::Display) -> Failure {
    Failure::Input(anyhow!("{}: {field}: {reason}", file.display()))
}

/// Set `path` (dotted) in a TOML table to `value`; intermediate tables must exist or are made.
fn set_dotted(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), String> {
    let mut parts = path.split('.').peekable();
    let mut t = table;
    while let Some(part) = parts.next() {
        if parts.peek().is_none() {
            t.insert(part.to_string(), value);
            return Ok(());
        }
        let entry = t.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry.as_table_mut().ok_or_else(|| format!("`{part}` is not a table"))?;
    }
    Err("empty path".into())
}

/// A sweep file: scenarios x variants x methods.
pub fn from_file(
    file: &Path,
    out: &Path,
    runs: Option<u32>,
    seed: Option<u64>,
    ticks: Option<u64>,
) -> Result<Sweep, Failure> {
    let text = std::fs::read_to_string(file).map_err(|e| bad(file, "(file)", format!("cannot read: {e}")))?;
    let raw: RawSweep = serde_path_to_error::deserialize(toml::Deserializer::new(&text))
        .map_err(|e| bad(file, &e.path().to_string(), e.inner().message().trim()))?;
    if raw.name.is_empty() || !raw.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
        return Err(bad(file, "name", "use letters, digits, - and _"));
    }
    if raw.scenarios.is_empty() || raw.methods.is_empty() {
        return Err(bad(file, "scenarios/methods", "name at least one scenario and one method"));
    }
    let base = file.parent().unwrap_or(Path::new("."));
    let mut configs = Vec::new();
    for (i, rel) in raw.scenarios.iter().enumerate() {
        let path = base.join(rel);
        let scenario_text = std::fs::read_to_string(&path)
            .map_err(|e| bad(file, &format!("scenarios[{i}]"), format!("{}: {e}", path.display())))?;
        let stem = path.file_stem().map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
        let plain = [None];
        let variants: Vec<Option<&RawVariant>> =
            if raw.variants.is_empty() { plain.to_vec() } else { raw.variants.iter().map(Some).collect() };
        for (j, v) in variants.into_iter().enumerate() {
            let (env, text) = match v {
                None => (stem.clone(), scenario_text.clone()),
                Some(v) => {
                    let mut table: toml::Table =
                        scenario_text.parse().map_err(|e| bad(&path, "(file)", format!("not TOML: {e}")))?;
                    for (k, val) in &v.set {
                        set_dotted(&mut table, k, val.clone())
                            .map_err(|e| bad(file, &format!("variants[{j}].set.{k}"), e))?;
                    }
                    (format!("{stem}+{}", v.label), toml::to_string(&table).map_err(|e| bad(file, "variants", e))?)
                }
            };
            let (scenario, scenario_hash) = place_scenario(out, &env.replace('+', "_"), &text)?;
            for &method in &raw.methods {
                configs.push(Config {
                    experiment: raw.name.clone(),
                    env: env.clone(),
                    method,
                    scenario: scenario.clone(),
                    scenario_hash: scenario_hash.clone(),
                    kills: raw.kills.clone(),
                });
            }
        }
    }
    Ok(Sweep {
        name: raw.name,
        runs: runs.unwrap_or(raw.runs).max(1),
        seed: seed.unwrap_or(raw.seed),
        ticks: ticks.or(raw.ticks),
        configs,
    })
}
