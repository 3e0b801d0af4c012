//! The registry and the rules that differ between methods.

use super::*;
use crate::scenario::Scenario;
use crate::table::Row;

#[test]
fn every_method_reads_back_by_name_number_and_serde() {
    let mut seen = Vec::new();
    for (k, m) in Method::all().enumerate() {
        assert_eq!(usize::from(m.number()), k + 1);
        assert_eq!(m.name().parse::<Method>(), Ok(m));
        assert_eq!(m.number().to_string().parse::<Method>(), Ok(m));
        let json = serde_json_like(m);
        assert_eq!(json, format!("\"{}\"", m.name()));
        assert!(
            m.name().chars().all(|c| c.is_ascii_lowercase() || c == '-') && !m.name().starts_with('-'),
            "{m}: a name is lowercase words joined by -"
        );
        assert!(!seen.contains(&m.name()), "{m}: names are unique");
        seen.push(m.name());
        assert!(!m.rules().summary().is_empty());
    }
    assert_eq!(seen.len(), REGISTRY.len());
}

/// A method as TOML writes it (serde's string form, without a JSON dependency in core).
fn serde_json_like(m: Method) -> String {
    #[derive(Serialize)]
    struct W {
        m: Method,
    }
    let t = toml::to_string(&W { m }).expect("serialises");
    t.trim().trim_start_matches("m = ").to_string()
}

#[test]
fn a_method_prints_its_name_in_debug_too_and_lists_read_naturally() {
    assert_eq!(format!("{:?} {}", Method::STATIC, Method::CENTRALIZED), "static centralized");
    assert_eq!(format!("{:?}", Method::all().collect::<Vec<_>>()).matches(", ").count(), REGISTRY.len() - 1);
    assert_eq!(or_list(&["a", "b", "c"]), "a, b or c");
    assert_eq!(or_list(&["a"]), "a");
    assert_eq!(or_list(&[]), "");
}

#[test]
fn unknown_methods_are_refused_with_the_list() {
    for bad in ["", "0", "6", "Static", "nearest_needed", "method-1"] {
        let e = bad.parse::<Method>().expect_err(bad);
        assert!(e.contains("nearest-needed") && e.contains("static, dynamic"), "{bad}: {e}");
    }
    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    struct W {
        m: Method,
    }
    let e = toml::from_str::<W>("m = \"3\"").expect_err("numbers are for the command line");
    assert!(e.to_string().contains("unknown method `3`"), "{e}");
}

#[test]
fn the_paper_defines_four_and_only_three_and_four_have_couriers() {
    let paper: Vec<(u8, f64)> =
        Method::paper_methods().filter_map(|m| m.paper()).map(|p| (p.number, p.absorption_pct)).collect();
    assert_eq!(paper, vec![(1, 76.0), (2, 76.0), (3, 87.09), (4, 100.0)]);
    for m in Method::paper_methods() {
        assert_eq!(m.paper().map(|p| p.number), Some(m.number()), "{m}: the paper's number is its registry number");
    }
    let chapar: Vec<(Method, bool)> =
        Method::all().filter_map(|m| m.rules().chapar().map(|c| (m, c.periodic_visits))).collect();
    assert_eq!(chapar, vec![(Method::DECENTRALIZED, true), (Method::CENTRALIZED, false)]);
    let nn: Method = "nearest-needed".parse().expect("registered");
    assert_eq!((nn.paper(), nn.uses_chapar()), (None, false));
    assert!(Method::help().lines().count() == REGISTRY.len() && Method::help().contains("5 nearest-needed: ours"));
}

const ONE: &str = r#"
[framework]
seed = 1
[arena]
width_m = 3.0
height_m = 3.0
[workers]
count = 1
"#;

fn params(m: Method) -> WorkerParams {
    let sc = Scenario::from_toml(ONE, "t.toml").expect("valid");
    WorkerParams::new(&sc, m, 1)
}

/// A black spot 0.3 m away heard over 40 hops, a green one 1 m away over 1 hop, a green one
/// 0.5 m away heard directly.
fn table() -> Table {
    let mut t = Table::new();
    for (color, x, hops) in [(Color::Black, 0.3, 40), (Color::Green, 1.0, 1), (Color::Green, 0.5, 0)] {
        let mut r = Row::discovered(color, [x, 0.0], 2, 0);
        r.hops = hops;
        t.discover(r);
    }
    t
}

fn order(m: Method, color: Color) -> Vec<usize> {
    let (t, p) = (table(), params(m));
    let mut out = Vec::with_capacity(8);
    m.rules().rank(&Decision { table: &t, color, pos: [0.0, 0.0], tick: 0, params: &p }, &mut out);
    out
}

#[test]
fn nearest_needed_ranks_by_distance_alone_and_the_paper_by_colour_then_hops() {
    let nn: Method = "nearest-needed".parse().expect("registered");
    assert_eq!(order(nn, Color::Green), vec![0, 2, 1], "nearest first, whatever colour and hops");
    assert_eq!(order(nn, Color::Black), vec![0, 2, 1]);
    // Hops 0 and 1 are one category, 40 hops a later one.
    let width = params(Method::STATIC).hop_category_width;
    assert!((2..=40).contains(&width), "{width}");
    assert_eq!(order(Method::STATIC, Color::Green), vec![2, 1, 0], "own colour, then category, then distance");
    assert_eq!(order(Method::STATIC, Color::Black), vec![0, 2, 1]);
    for m in Method::paper_methods() {
        assert_eq!(order(m, Color::Green), vec![2, 1, 0], "{m} decides by W5");
    }
}

#[test]
fn only_dynamic_workers_redraw_at_the_mark() {
    // A table of black spots only: a re-draw gives black.
    let mut t = Table::new();
    t.discover(Row::discovered(Color::Black, [1.0, 1.0], 2, 0));
    for (m, chapar_dynamic, redraws) in [
        (Method::STATIC, false, false),
        (Method::DYNAMIC, false, true),
        (Method::DECENTRALIZED, false, false),
        (Method::DECENTRALIZED, true, true),
        (Method::CENTRALIZED, true, true),
        ("nearest-needed".parse().expect("registered"), true, false),
    ] {
        let mut p = params(m);
        if chapar_dynamic {
            p.chapar_workers = crate::scenario::ChaparWorkers::Dynamic;
        }
        let period = p.redraw_period_ticks;
        let mut rng = Rng::stream(1, 0, 0);
        let mut color = Color::Green;
        for ticks in [period - 1, period + 1] {
            let mut f = Forage { foraging_ticks: ticks, table: &t, color: &mut color, rng: &mut rng, params: &p };
            m.rules().forage_tick(&mut f);
        }
        assert_eq!(color, Color::Green, "{m}: no re-draw off the mark");
        let mut f = Forage { foraging_ticks: 2 * period, table: &t, color: &mut color, rng: &mut rng, params: &p };
        m.rules().forage_tick(&mut f);
        assert_eq!(color == Color::Black, redraws, "{m} (chapar workers dynamic: {chapar_dynamic})");
    }
}

#[test]
fn docs_methods_md_lists_every_method_with_its_summary_and_paper_value() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/methods.md");
    let doc = std::fs::read_to_string(path).expect("docs/methods.md");
    for m in Method::all() {
        let paper = m.paper().map_or("—".to_string(), |p| format!("{} %", p.absorption_pct));
        let row = format!("| {} | `{}` | {} | {paper} |", m.number(), m.name(), m.rules().summary());
        assert!(doc.contains(&row), "docs/methods.md lacks the row {row}");
    }
}
