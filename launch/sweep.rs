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

/// The paper's two experiments (PAPER X1, PAPER X2).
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
    Ok(Sweep { name: "paper".into(), runs, seed, ticks, configs })
}

/// Worker failures the robustness study applies at the threshold.
pub const ROBUSTNESS_WORKER_FAILURES: [u16; 4] = [0, 1, 3, 5];

/// The robustness study (PAPER F1, PAPER F2, PAPER F3): every method on experiment 2's scenario with 0, 1, 3
/// and 5 random workers killed at the threshold; methods 3 and 4 also with 1 and 3 couriers
/// killed, and with their key station killed (method 3: the middle one of the chain; method 4:
/// the only one), all at the threshold.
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
    for method in Method::paper_methods().filter(|m| m.uses_chapar()) {
        push("couriers-1".into(), method, vec![format!("courier:1@{at}")]);
        push("couriers-3".into(), method, (1..=3).map(|c| format!("courier:{c}@{at}")).collect());
    }
    // The scenario's stations in file order: 1-3 the decentralized chain, 4 the central one.
    let middle = sc.stations_for(Method::DECENTRALIZED).nth(1).map(|s| s.id);
    let only = sc.stations_for(Method::CENTRALIZED).next().map(|s| s.id);
    if let (Some(m), Some(o)) = (middle, only) {
        push("station-middle".into(), Method::DECENTRALIZED, vec![format!("station:{m}@{at}")]);
        push("station-only".into(), Method::CENTRALIZED, vec![format!("station:{o}@{at}")]);
    }
    Ok(Sweep { name: "robustness".into(), runs, seed, ticks, configs })
}

/// The ablation study (ours, not in the paper): experiment 2's scenario under every registered
/// method, the paper's four and ours side by side (nearest-needed shows what PAPER W5's colour
/// and hop ordering buy).
pub fn ablation(out: &Path, runs: u32, seed: u64, ticks: Option<u64>) -> Result<Sweep, Failure> {
    let (name, text) = PAPER_SCENARIOS[4];
    let (scenario, scenario_hash) = place_scenario(out, name, text)?;
    let configs = Method::all()
        .map(|method| Config {
            experiment: "ablation".into(),
            env: "3g3b".into(),
            method,
            scenario: scenario.clone(),
            scenario_hash: scenario_hash.clone(),
            kills: Vec::new(),
        })
        .collect();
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

/// One value of ours (PAPER X3) the sensitivity study varies, with its levels; the default of
/// the paper scenarios is among them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knob {
    /// The label in tables and file names.
    pub name: &'static str,
    /// What it is, for the summary.
    pub what: &'static str,
    /// The dotted scenario path it sets (`stations[].receive_range_m`: every station's receive
    /// range, as a multiple of its own range).
    pub path: &'static str,
    pub levels: &'static [f64],
    pub default: f64,
    /// Written as a TOML integer.
    pub integer: bool,
}

/// The values of ours that the paper's conclusions might depend on, each varied one at a time
/// around the paper scenarios' defaults (`chapar experiment sensitivity`).
pub const KNOBS: [Knob; 7] = [
    Knob {
        name: "run_ticks",
        what: "run length (ticks; the threshold is at 250)",
        path: "framework.run_ticks",
        levels: &[500.0, 750.0, 1000.0, 1500.0],
        default: 1000.0,
        integer: true,
    },
    Knob {
        name: "worker_range_m",
        what: "worker radio range (m; E4 asks for more than 0.424)",
        path: "radio.worker_range_m",
        levels: &[0.45, 0.5, 0.75, 1.0],
        default: 0.5,
        integer: false,
    },
    Knob {
        name: "flood_period_ticks",
        what: "flood period (ticks between two floods of a robot's table, M4)",
        path: "radio.flood_period_ticks",
        levels: &[1.0, 4.0, 16.0, 64.0],
        default: 4.0,
        integer: true,
    },
    Knob {
        name: "courier_speed_mps",
        what: "courier speed (m/s; workers go 0.1)",
        path: "couriers.speed_mps",
        levels: &[0.15, 0.3, 0.6],
        default: 0.3,
        integer: false,
    },
    Knob {
        name: "work_ticks",
        what: "working energy (ticks of work in a spot, W3)",
        path: "workers.work_ticks",
        levels: &[100.0, 250.0, 500.0, 100000.0],
        default: 500.0,
        integer: true,
    },
    Knob {
        name: "hop_category_width",
        what: "hop-category width (hops, W5)",
        path: "method.hop_category_width",
        levels: &[1.0, 5.0, 10.0, 100.0],
        default: 5.0,
        integer: true,
    },
    Knob {
        name: "decision_attempts",
        what: "decision attempts before a return (W7)",
        path: "method.decision_attempts",
        levels: &[1.0, 3.0, 5.0, 10.0],
        default: 3.0,
        integer: true,
    },
];

/// The environment label of a knob at a level: `worker_range_m=0.75`; the defaults share
/// one configuration, `default`.
pub fn knob_env(k: &Knob, level: f64) -> String {
    if level == k.default { "default".into() } else { format!("{}={level}", k.name) }
}

/// `text` (a scenario) with `knob` at `level`.
pub fn with_knob(text: &str, knob: &Knob, level: f64) -> Result<String, String> {
    let mut table: toml::Table = text.parse().map_err(|e| format!("not TOML: {e}"))?;
    if let Some(field) = knob.path.strip_prefix("stations[].") {
        let stations = table.get_mut("stations").and_then(toml::Value::as_array_mut).ok_or("no [[stations]]")?;
        for s in stations {
            let s = s.as_table_mut().ok_or("a station is not a table")?;
            let range = s.get("range_m").and_then(toml::Value::as_float).ok_or("a station without range_m")?;
            s.insert(field.to_string(), toml::Value::Float(level * range));
        }
    } else {
        let value = if knob.integer { toml::Value::Integer(level as i64) } else { toml::Value::Float(level) };
        set_dotted(&mut table, knob.path, value)?;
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

fn default_runs() -> u32 {
    10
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
