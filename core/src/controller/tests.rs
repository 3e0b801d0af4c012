//! Controller tests, one or more per PAPER rule, driving controllers through the real world.

use std::sync::Arc;

use super::*;
use crate::geometry::Vec2;
use crate::runner::Simulation;
use crate::scenario::Color;
use crate::table::Row;
use crate::world::Status;
use crate::world::{Trip, TripKind};

fn scenario(text: &str) -> Arc<Scenario> {
    Arc::new(Scenario::from_toml(text, "test.toml").expect("valid test scenario"))
}

const ONE_SPOT: &str = r#"
[framework]
seed = 5
[arena]
width_m = 3.0
height_m = 3.0
[[spots]]
center_m = [1.5, 1.5]
size_m = 0.3
color = "green"
[workers]
count = 1
"#;

/// Put worker 0 at `pos` heading `heading` and run until `until` says stop (or `max` ticks).
fn drive_until(sim: &mut Simulation, max: u64, mut until: impl FnMut(&Simulation) -> bool) -> bool {
    for _ in 0..max {
        sim.step();
        if until(sim) {
            return true;
        }
    }
    false
}

fn place(sim: &mut Simulation, i: usize, pos: [f64; 2], heading: f64) {
    let w = sim.world_mut();
    w.place(i, Vec2::new(pos[0], pos[1]), heading);
}

/// Worker 0's announced statuses over `ticks` ticks, each change once.
fn status_changes(sim: &mut Simulation, ticks: u64) -> Vec<Status> {
    let mut seen = Vec::new();
    for _ in 0..ticks {
        sim.step();
        let s = worker(sim, 0).status();
        if seen.last() != Some(&s) {
            seen.push(s);
        }
    }
    seen
}

fn worker(sim: &Simulation, i: usize) -> &Worker {
    match &sim.agents()[i] {
        Agent::Worker(w) => w,
        _ => panic!("agent {i} is not a worker"),
    }
}

#[test]
fn m2_survey_estimates_center_within_5cm_and_capacity_exactly() {
    // Step into the paper's 30 cm spot (edges at 1.35 and 1.65) at many places and headings.
    let mut worst: f64 = 0.0;
    for (k, (x, y, heading)) in [
        (1.36, 1.5, 0.0),
        (1.64, 1.45, std::f64::consts::PI),
        (1.45, 1.36, 1.5),
        (1.6, 1.64, -1.7),
        (1.37, 1.37, 0.6),
        (1.63, 1.62, -2.4),
        (1.5, 1.5, 0.3),
    ]
    .into_iter()
    .enumerate()
    {
        let sc = scenario(&ONE_SPOT.replace("seed = 5", &format!("seed = {k}")));
        let mut sim = Simulation::new(sc, Method::STATIC);
        place(&mut sim, 0, [x, y], heading);
        let done = drive_until(&mut sim, 400, |s| !worker(s, 0).table.is_empty());
        assert!(done, "case {k}: the survey never finished");
        let row: Row = worker(&sim, 0).table.rows()[0];
        let err = row.distance_to([1.5, 1.5]);
        worst = worst.max(err);
        assert!(err < 0.05, "case {k}: centre off by {err} m");
        assert_eq!(row.capacity, 3, "case {k}: capacity");
        assert_eq!(row.color, Color::Green);
    }
    eprintln!("worst centre error {worst:.4} m");
}

#[test]
fn m2_finding_a_spot_is_announced_where_it_is() {
    let sc = scenario(ONE_SPOT);
    let mut sim = Simulation::new(sc, Method::STATIC);
    place(&mut sim, 0, [1.36, 1.5], 0.0);
    sim.run(Some(200));
    let r = sim.result();
    let found = r.spots[0].first_found_tick.expect("the spot was announced as found");
    assert!(found < 200);
    assert_eq!(r.before_threshold.green_spots_found, 1);
    // PAPER W4: a green forager joins the green spot it found.
    assert_eq!(r.spots[0].deployed_at_end, 1);
    assert_eq!(r.before_threshold.successful, 1);
    assert_eq!(r.before_threshold.deployed_in_green, 1);
}

// ---------------------------------------------------------------------------------------------
// Unit-level helpers: drive one controller with made-up sensors and inboxes.

use crate::rng::Rng;
use crate::scenario::{AgentRef, Role};
use crate::table::Table;
use crate::world::{Delivery, Inbox, Message, MsgRef, Sensors};

fn sensors(tick: u64, pos: [f64; 2]) -> Sensors {
    Sensors { tick, proximity_m: [0.06; 8], ground: None, gps_m: pos, compass_rad: 0.0, energy_ticks: 1e9 }
}

fn delivery_of(tables: &[(AgentRef, &Table)]) -> Delivery {
    Delivery {
        histories: Default::default(),
        messages: tables.iter().map(|(from, t)| Message::new(*from, t.encode())).collect(),
        inbox: vec![(0..tables.len() as u32).collect()],
    }
}

fn green(x: f64, y: f64, hops: u16, time: u64) -> Row {
    Row { hops, ..Row::discovered(Color::Green, [x, y], 3, time) }
}

fn black(x: f64, y: f64, hops: u16, time: u64) -> Row {
    Row { hops, ..Row::discovered(Color::Black, [x, y], 3, time) }
}

/// A table holding exactly these rows (hops as given).
fn table_of(rows: &[Row]) -> Table {
    let mut t = Table::new();
    for r in rows {
        t.discover(*r);
    }
    assert_eq!(t.len(), rows.len(), "test bug: two rows describe one spot");
    t
}

const TWO_SPOTS: &str = r#"
[framework]
seed = 2
[arena]
width_m = 3.0
height_m = 3.0
[[spots]]
center_m = [1.5, 1.5]
size_m = 0.3
color = "green"
[[spots]]
center_m = [2.5, 1.5]
size_m = 0.3
color = "green"
[[chargers]]
center_m = [0.3, 0.3]
radius_m = 0.2
[workers]
count = 1
foraging_threshold_ticks = 3
"#;

fn worker_params(sc: &Scenario, method: Method) -> WorkerParams {
    WorkerParams::new(sc, method, 1)
}

#[test]
fn w5_sort_color_then_hop_category_then_distance() {
    let t = table_of(&[
        black(1.0, 1.0, 0, 0),  // 0: other color, however near and fresh
        green(2.9, 2.9, 7, 0),  // 1: hop category 1
        green(2.0, 2.0, 3, 0),  // 2: category 0, far
        green(1.1, 1.1, 4, 0),  // 3: category 0, near
        green(1.6, 1.0, 12, 0), // 4: category 2
    ]);
    let order = worker::ranked(&t, Color::Green, [1.0, 1.0], 5);
    assert_eq!(order, vec![3, 2, 1, 4, 0]);
    // A black worker puts the black row first.
    assert_eq!(worker::ranked(&t, Color::Black, [1.0, 1.0], 5)[0], 0);
    // With categories 20 hops wide, hops no longer separate rows 1-4: distance decides.
    assert_eq!(worker::ranked(&t, Color::Green, [1.0, 1.0], 20), vec![3, 4, 2, 1, 0]);
    assert!(t.rows()[4].distance_to([1.0, 1.0]) < t.rows()[2].distance_to([1.0, 1.0]));
}

#[test]
fn w5_decision_walks_to_the_first_spot_that_still_needs_robots() {
    let sc = scenario(TWO_SPOTS);
    let mut sim = Simulation::new(sc, Method::STATIC);
    sim.world_mut().place(0, Vec2::new(1.5, 0.5), 0.0);
    let mut full = green(1.5, 1.5, 0, 0);
    full.deployed = 3;
    full.needed = 0;
    if let Agent::Worker(w) = &mut sim.agents_mut()[0] {
        w.table = table_of(&[full, green(2.5, 1.5, 0, 0)]);
    }
    sim.run(Some(400));
    let r = sim.result();
    assert_eq!(r.spots[1].deployed_at_end, 1, "went to the spot that needs robots: {:?}", r.spots);
    assert_eq!(r.spots[0].deployed_at_end, 0);
    assert_eq!(r.after_threshold.absorbed, 1);
    assert_eq!(r.robots[0].outcome, Some(crate::metrics::Outcome::Absorbed));
}

/// The decision follows the method's ranking ([`crate::method::Rules::rank`]): a green worker
/// that knows a near black spot and a far green one walks to the green one under method 1
/// (PAPER W5: its own colour first), to the black one under nearest-needed.
#[test]
fn w5_the_decision_takes_the_methods_order() {
    let sc = scenario(&TWO_SPOTS.replacen("color = \"green\"", "color = \"black\"", 1));
    for (method, deployed) in [("static", [0, 1]), ("nearest-needed", [1, 0])] {
        let method: Method = method.parse().expect("registered");
        let mut sim = Simulation::new(Arc::clone(&sc), method);
        sim.world_mut().place(0, Vec2::new(1.5, 0.5), 0.0);
        if let Agent::Worker(w) = &mut sim.agents_mut()[0] {
            assert_eq!(w.color, Color::Green);
            w.table = table_of(&[black(1.5, 1.5, 0, 0), green(2.5, 1.5, 0, 0)]);
        }
        sim.run(Some(400));
        let r = sim.result();
        let got = [r.spots[0].deployed_at_end, r.spots[1].deployed_at_end];
        assert_eq!(got, deployed, "{method}: {:?}", r.spots);
    }
}

#[test]
fn w6_takes_a_new_spot_of_its_color_on_the_way() {
    // The worker knows only the far spot; the near one lies on its straight path.
    let sc = scenario(&TWO_SPOTS.replace("center_m = [2.5, 1.5]", "center_m = [2.6, 1.5]"));
    let mut sim = Simulation::new(sc, Method::STATIC);
    sim.world_mut().place(0, Vec2::new(0.6, 1.5), 0.0);
    if let Agent::Worker(w) = &mut sim.agents_mut()[0] {
        w.table = table_of(&[green(2.6, 1.5, 0, 0)]);
    }
    sim.run(Some(400));
    let r = sim.result();
    assert_eq!(r.spots[0].deployed_at_end, 1, "took the spot on the way: {:?}", r.spots);
    assert_eq!(r.spots[1].deployed_at_end, 0);
    assert_eq!(worker(&sim, 0).table.len(), 2, "and recorded it");
    // The trip it had announced to the far spot ended redirected (the world heard it say so).
    let t = r.trips.to_spot;
    assert_eq!((t.started, t.redirected, t.reached), (1, 1, 0), "{t:?}");
}

#[test]
fn w7_gives_up_a_spot_that_filled_before_arrival_and_decides_again() {
    let sc = scenario(TWO_SPOTS);
    let mut w = Worker::new(worker_params(&sc, Method::STATIC), Color::Green, Rng::stream(1, 2, 3));
    w.table = table_of(&[green(1.5, 1.5, 0, 0), green(2.5, 1.5, 1, 0)]);
    let pos = [0.5, 1.5];
    let mut tick = 0;
    while w.target().is_none() {
        w.step(&sensors(tick, pos), Inbox::EMPTY);
        tick += 1;
        assert!(tick < 10, "decides at the threshold");
    }
    assert_eq!(w.target(), Some(0), "nearest first");
    // A robot deployed there says it is now full.
    let mut full = green(1.5, 1.5, 0, tick);
    full.deployed = 3;
    full.needed = 0;
    let d = delivery_of(&[(AgentRef { role: Role::Worker, id: 2 }, &table_of(&[full]))]);
    w.step(&sensors(tick, pos), d.source(0).inbox());
    assert_eq!(w.target(), None, "gave up the full spot");
    for t in tick + 1..tick + 1 + sc.method.retry_wait_ticks + 1 {
        w.step(&sensors(t, pos), Inbox::EMPTY);
    }
    assert_eq!(w.target(), Some(1), "decided again, for the other spot");
}

#[test]
fn w7_after_the_attempt_limit_returns_to_the_nest_and_recharges() {
    // Nothing in the table: every decision fails; after 3 the worker goes home.
    let sc = scenario(format!("{TWO_SPOTS}\n[method]\ndecision_attempts = 3\n").as_str());
    let mut sim = Simulation::new(sc, Method::STATIC);
    sim.world_mut().place(0, Vec2::new(0.4, 2.6), 0.0);
    let seen = status_changes(&mut sim, 600);
    let returning = seen.iter().position(|&s| s == Status::Returning).expect("returns after the attempts");
    let charging = seen.iter().position(|&s| s == Status::Charging).expect("reaches the charger");
    assert!(returning < charging);
    assert!(seen[charging + 1..].contains(&Status::Foraging), "forages again after recharging: {seen:?}");
    // On its way home it announces a trip to the charger (the world judges it).
    let sc = scenario(format!("{TWO_SPOTS}\n[method]\ndecision_attempts = 3\n").as_str());
    let mut sim = Simulation::new(sc, Method::STATIC);
    sim.world_mut().place(0, Vec2::new(0.4, 2.6), 0.0);
    while worker(&sim, 0).status() != Status::Returning {
        sim.step();
    }
    assert_eq!(worker(&sim, 0).trip(), Some(Trip { kind: TripKind::Charger, goal: [0.3, 0.3] }));
}

#[test]
fn w4_records_other_color_spots_and_keeps_searching() {
    let sc = scenario(&ONE_SPOT.replace("color = \"green\"", "color = \"black\""));
    let mut sim = Simulation::new(sc, Method::STATIC);
    sim.world_mut().place(0, Vec2::new(1.36, 1.5), 0.0);
    sim.run(Some(120));
    let w = worker(&sim, 0);
    assert_eq!(w.color, Color::Green);
    assert_eq!(w.table.len(), 1, "the black spot is recorded");
    assert_eq!(w.table.rows()[0].color, Color::Black);
    assert_ne!(w.status(), Status::Working);
    assert_eq!(sim.result().spots[0].deployed_at_end, 0);
}

#[test]
fn d1_redraw_follows_table_ratios() {
    let t = table_of(&[black(0.5, 0.5, 0, 0), green(1.5, 0.5, 0, 0), green(2.5, 0.5, 0, 0), green(1.5, 2.5, 0, 0)]);
    let mut rng = Rng::stream(42, 0, 0);
    let n = 20_000;
    let greens = (0..n).filter(|_| worker::redraw(&t, Color::Black, &mut rng) == Color::Green).count();
    let p = greens as f64 / n as f64;
    // 3 green rows of 4: 0.75; four standard deviations at n = 20000 is 0.012.
    assert!((p - 0.75).abs() < 0.012, "green with p = {p}");
    assert_eq!(worker::redraw(&Table::new(), Color::Black, &mut rng), Color::Black, "empty table keeps the color");
}

#[test]
fn d1_dynamic_workers_redraw_every_period_static_ones_never() {
    let sc = scenario(&ONE_SPOT.replace("count = 1", "count = 1\nforaging_threshold_ticks = 1000"));
    let all_black = table_of(&[black(0.5, 0.5, 0, 0), black(2.5, 0.5, 0, 0)]);
    for (method, expect) in [(Method::DYNAMIC, Color::Black), (Method::STATIC, Color::Green)] {
        let mut w = Worker::new(worker_params(&sc, method), Color::Green, Rng::stream(1, 2, 3));
        w.table = all_black.clone();
        for t in 0..99 {
            w.step(&sensors(t, [2.0, 2.5]), Inbox::EMPTY);
        }
        assert_eq!(w.color, Color::Green, "{method}: no re-draw before the period");
        w.step(&sensors(99, [2.0, 2.5]), Inbox::EMPTY);
        assert_eq!(w.color, expect, "{method}: after 100 foraging iterations");
    }
}

#[test]
fn d1_the_redraw_is_not_skipped_while_surveying() {
    // The 100th foraging iteration falls while the worker measures a spot it has just found:
    // measuring is foraging (PAPER E6), and the re-draw happens then.
    let sc = scenario(&ONE_SPOT.replace("count = 1", "count = 1\nforaging_threshold_ticks = 1000"));
    let all_black = table_of(&[black(0.5, 0.5, 0, 0), black(2.5, 0.5, 0, 0)]);
    for (method, expect) in [(Method::DYNAMIC, Color::Black), (Method::STATIC, Color::Green)] {
        let mut w = Worker::new(worker_params(&sc, method), Color::Green, Rng::stream(1, 2, 3));
        w.table = all_black.clone();
        for t in 0..95 {
            w.step(&sensors(t, [2.0, 2.5]), Inbox::EMPTY);
        }
        // A new black spot under the robot from tick 95 on: it surveys (PAPER M2).
        for t in 95..100 {
            w.step(&Sensors { ground: Some(Color::Black), ..sensors(t, [2.0, 2.5]) }, Inbox::EMPTY);
            assert_eq!(w.status(), Status::Surveying, "{method} at tick {t}");
        }
        assert_eq!(w.color, expect, "{method}: after 100 foraging iterations, one of them surveying");
    }
}

#[test]
fn m4_workers_flood_their_table_periodically() {
    let sc = scenario(ONE_SPOT);
    let mut w = Worker::new(worker_params(&sc, Method::STATIC), Color::Green, Rng::stream(1, 2, 3));
    let silent = (0..8).filter(|&t| w.step(&sensors(t, [2.5, 2.5]), Inbox::EMPTY).message.is_some()).count();
    assert_eq!(silent, 0, "nothing to flood with an empty table");
    w.table = table_of(&[green(1.5, 1.5, 0, 0)]);
    let period = sc.radio.flood_period_ticks;
    let sent: Vec<u64> =
        (8..8 + 4 * period).filter(|&t| w.step(&sensors(t, [2.5, 2.5]), Inbox::EMPTY).message.is_some()).collect();
    assert_eq!(sent.len(), 4, "{sent:?}");
    assert!(sent.windows(2).all(|p| p[1] - p[0] == period));
    let bytes = w.step(&sensors(sent[0] + period * 10, [2.5, 2.5]), Inbox::EMPTY).message.expect("floods");
    assert_eq!(crate::table::decode(&bytes).expect("decodes"), w.table.rows());
}

#[test]
fn m3_tables_spread_hop_by_hop_through_the_radio() {
    // Three workers in a line, 0.4 m apart (range 0.5): the first knows a spot.
    let sc = scenario(&ONE_SPOT.replace("count = 1", "count = 3\nforaging_threshold_ticks = 1000"));
    let mut sim = Simulation::new(sc, Method::STATIC);
    for (i, x) in [0.5, 0.9, 1.3].into_iter().enumerate() {
        sim.world_mut().place(i, Vec2::new(x, 2.6), 0.0);
    }
    if let Agent::Worker(w) = &mut sim.agents_mut()[0] {
        w.table = table_of(&[black(2.5, 0.5, 0, 0)]);
    }
    // Keep them in place: only the radio matters here.
    for _ in 0..12 {
        for i in 0..3 {
            sim.world_mut().place(i, Vec2::new([0.5, 0.9, 1.3][i], 2.6), 0.0);
        }
        sim.step();
    }
    let hops: Vec<Option<u16>> = (0..3).map(|i| worker(&sim, i).table.rows().first().map(|r| r.hops)).collect();
    assert_eq!(hops, vec![Some(0), Some(1), Some(2)]);
}

#[test]
fn c2_courier_heads_for_the_nearest_station_on_a_new_row() {
    let sc = scenario(&format!(
        "{ONE_SPOT}\n[couriers]\ncount = 1\n[[stations]]\ncenter_m = [0.5, 0.5]\nrange_m = 1.0\nmethods = [\"decentralized\", \"centralized\"]\n[[stations]]\ncenter_m = [2.5, 2.5]\nrange_m = 1.0\nmethods = [\"decentralized\"]\n"
    ));
    for method in [Method::DECENTRALIZED, Method::CENTRALIZED] {
        let mut c = Courier::new(CourierParams::new(&sc, method, 1), Rng::stream(1, 2, 3));
        c.step(&sensors(1, [2.0, 2.0]), Inbox::EMPTY);
        assert!(!c.heading_to_station());
        let d = delivery_of(&[(AgentRef { role: Role::Worker, id: 4 }, &table_of(&[green(1.5, 1.5, 0, 0)]))]);
        c.step(&sensors(2, [2.0, 2.0]), d.source(0).inbox());
        assert!(c.heading_to_station(), "{method}: a new row sends it to a station");
    }
}

#[test]
fn c2_method_3_couriers_visit_periodically_k2_method_4_ones_do_not() {
    let sc = scenario(&format!(
        "{ONE_SPOT}\n[couriers]\ncount = 1\n[[stations]]\ncenter_m = [0.5, 0.5]\nrange_m = 1.0\nmethods = [\"decentralized\", \"centralized\"]\n"
    ));
    for (method, expect) in [(Method::DECENTRALIZED, true), (Method::CENTRALIZED, false)] {
        let mut c = Courier::new(CourierParams::new(&sc, method, 1), Rng::stream(1, 2, 3));
        let period = sc.method.courier_visit_period_ticks;
        for t in 1..=period {
            c.step(&sensors(t, [2.5, 2.5]), Inbox::EMPTY);
        }
        assert_eq!(c.heading_to_station(), expect, "{method}");
    }
}

#[test]
fn c2_periodic_visits_are_spread_over_the_period_by_id() {
    let sc = |stagger: bool| {
        scenario(&format!(
            "{ONE_SPOT}\n[couriers]\ncount = 3\n[[stations]]\ncenter_m = [0.5, 0.5]\nrange_m = 1.0\nmethods = [\"decentralized\"]\n[method]\ncourier_visit_stagger = {stagger}\n"
        ))
    };
    for (stagger, phases) in [(true, [0, 33, 66]), (false, [0, 0, 0])] {
        let sc = sc(stagger);
        for (k, phase) in phases.iter().enumerate() {
            let id = k as u16 + 1;
            // The first tick after 0 at which the courier heads for a station.
            let mut c = Courier::new(CourierParams::new(&sc, Method::DECENTRALIZED, id), Rng::stream(1, 2, 3));
            let first = (1..=200).find(|&t| {
                c.step(&sensors(t, [2.5, 2.5]), Inbox::EMPTY);
                c.heading_to_station()
            });
            let expect = if *phase == 0 { 100 } else { *phase };
            assert_eq!(first, Some(expect), "courier {id}, stagger {stagger}");
        }
        // Tick 0 is not a visit, though it is a multiple of the period: nothing to hand over yet.
        let mut c = Courier::new(CourierParams::new(&sc, Method::DECENTRALIZED, 1), Rng::stream(1, 2, 3));
        c.step(&sensors(0, [2.5, 2.5]), Inbox::EMPTY);
        assert!(!c.heading_to_station(), "stagger {stagger}: no visit at tick 0");
    }
}

#[test]
fn c2_the_hand_over_distance_is_a_share_of_the_stations_range() {
    // A station of 0.5 m range: the courier hands over inside 0.8 x 0.5 m = 0.4 m.
    let sc = scenario(&format!(
        "{ONE_SPOT}\n[couriers]\ncount = 1\n[[stations]]\ncenter_m = [0.5, 0.5]\nrange_m = 0.5\nmethods = [\"decentralized\"]\n"
    ));
    let mut c = Courier::new(CourierParams::new(&sc, Method::DECENTRALIZED, 1), Rng::stream(1, 2, 3));
    let d = delivery_of(&[(AgentRef { role: Role::Worker, id: 4 }, &table_of(&[green(1.5, 1.5, 0, 0)]))]);
    c.step(&sensors(2, [2.0, 0.5]), d.source(0).inbox());
    assert!(c.heading_to_station(), "a new row: to the station");
    c.step(&sensors(3, [0.95, 0.5]), Inbox::EMPTY);
    assert!(c.heading_to_station(), "0.45 m away: still on its way");
    let a = c.step(&sensors(4, [0.85, 0.5]), Inbox::EMPTY);
    assert!(!c.heading_to_station() && a.message.is_some(), "0.35 m: hands over its table");
}

#[test]
fn c1_chained_stations_replicate_a_row_end_to_end() {
    let sc = scenario(&format!(
        "{}\n[[stations]]\ncenter_m = [0.5, 2.5]\nrange_m = 1.0\nmethods = [\"decentralized\"]\n[[stations]]\ncenter_m = [1.3, 2.5]\nrange_m = 1.0\nmethods = [\"decentralized\"]\n[[stations]]\ncenter_m = [2.1, 2.5]\nrange_m = 1.0\nmethods = [\"decentralized\"]\n",
        ONE_SPOT.replace("count = 1", "count = 1\nforaging_threshold_ticks = 1000")
    ));
    let mut sim = Simulation::new(sc, Method::DECENTRALIZED);
    assert_eq!(sim.world().agents().len(), 4, "1 worker + 3 stations, no couriers configured");
    sim.world_mut().place(0, Vec2::new(0.1, 2.2), 0.0);
    if let Agent::Worker(w) = &mut sim.agents_mut()[0] {
        w.table = table_of(&[black(2.5, 0.5, 0, 0)]);
    }
    // The worker floods at tick 3 (id 1, period 4); the first station (0.5 m away) hears it in
    // the next frame, the second (1.24 m) is beyond both its range and its receive range.
    for _ in 0..5 {
        sim.world_mut().place(0, Vec2::new(0.1, 2.2), 0.0);
        sim.step();
    }
    let station_rows = |sim: &Simulation| -> Vec<usize> { (1..4).map(|i| sim.agents()[i].table().len()).collect() };
    assert_eq!(station_rows(&sim)[0], 1, "the first station heard the worker");
    for _ in 0..4 {
        sim.step();
    }
    assert_eq!(station_rows(&sim), vec![1, 1, 1], "and the chain passed it on");
    assert_eq!(sim.agents()[3].table().rows()[0].hops, 3);
}

/// A station that sends by `sends`, flooding every `period` ticks too (0: never).
fn station(sends: crate::scenario::StationSends, period: u64) -> Station {
    use crate::scenario::StationSends;
    Station::new(StationParams {
        id: 1,
        sends,
        flood_period_ticks: period,
        listen: Listen { hops: crate::table::HopRule::Received, differences: sends == StationSends::OnDifference },
    })
}

#[test]
fn k1_station_sends_its_table_when_it_changes() {
    use crate::scenario::StationSends;
    for sends in [StationSends::OnDifference, StationSends::OnChange] {
        let mut st = station(sends, 0);
        let quiet = st.step(&sensors(1, [1.5, 1.5]), Inbox::EMPTY);
        assert!(quiet.message.is_none());
        assert_eq!(quiet.status, Status::Relaying);
        let d = delivery_of(&[(AgentRef { role: Role::Courier, id: 1 }, &table_of(&[green(1.5, 1.5, 0, 0)]))]);
        let sent = st.step(&sensors(2, [1.5, 1.5]), d.source(0).inbox()).message.expect("changed: broadcast");
        assert_eq!(crate::table::decode(&sent).expect("decodes").len(), 1);
        // The same table again: similar to the station's, so no broadcast, and no flood.
        for t in 3..40 {
            assert!(st.step(&sensors(t, [1.5, 1.5]), d.source(0).inbox()).message.is_none(), "{sends:?} tick {t}");
        }
    }
}

#[test]
fn k1_a_station_answers_a_message_that_lacks_what_it_knows_c2_so_a_visiting_courier_learns_it() {
    use crate::scenario::StationSends;
    let (courier, worker) = (AgentRef { role: Role::Courier, id: 1 }, AgentRef { role: Role::Worker, id: 2 });
    let (a, b, c) = (green(1.5, 1.5, 0, 4), black(0.5, 0.5, 0, 5), green(2.5, 2.5, 0, 6));
    for (sends, answers) in [(StationSends::OnDifference, true), (StationSends::OnChange, false)] {
        let mut st = station(sends, 0);
        let d = delivery_of(&[(worker, &table_of(&[a, b]))]);
        assert!(st.step(&sensors(1, [1.5, 1.5]), d.source(0).inbox()).message.is_some(), "new rows");
        // A courier that knows only one of the rows: nothing new for the station.
        let short = delivery_of(&[(courier, &table_of(&[a]))]);
        let reply = st.step(&sensors(2, [1.5, 1.5]), short.source(0).inbox()).message;
        assert_eq!(reply.is_some(), answers, "{sends:?}: a table that lacks a row");
        if let Some(bytes) = reply {
            assert_eq!(crate::table::decode(&bytes).expect("decodes").len(), 2, "the whole table");
        }
        // The courier again with the same table, and the station's unchanged: not answered
        // again (the answer said all the station knows; a sender that cannot take it, a full
        // table or an answer lost, would be answered at every flood, forever).
        for t in 3..6 {
            assert!(st.step(&sensors(t, [1.5, 1.5]), short.source(0).inbox()).message.is_none(), "{sends:?} {t}");
        }
        // A table with an older state of a row is not similar either.
        let old = delivery_of(&[(courier, &table_of(&[Row { time: 1, ..a }, b]))]);
        assert_eq!(st.step(&sensors(6, [1.5, 1.5]), old.source(0).inbox()).message.is_some(), answers, "older");
        // The worker's table, complete: similar; silent. Then the station learns a third row
        // from someone else, and the worker's same table, a repeat, now lacks it.
        let full = delivery_of(&[(worker, &table_of(&[a, b]))]);
        assert!(st.step(&sensors(7, [1.5, 1.5]), full.source(0).inbox()).message.is_none(), "{sends:?}: similar");
        let news = delivery_of(&[(courier, &table_of(&[a, b, c]))]);
        assert!(st.step(&sensors(8, [1.5, 1.5]), news.source(0).inbox()).message.is_some(), "a new row");
        assert_eq!(
            st.step(&sensors(9, [1.5, 1.5]), full.source(0).inbox()).message.is_some(),
            answers,
            "{sends:?}: the repeat lacks what the station learned since"
        );
        // Answered once more, then not again while the station's table stays as it is.
        assert!(st.step(&sensors(10, [1.5, 1.5]), full.source(0).inbox()).message.is_none(), "{sends:?}");
    }
}

#[test]
fn k1_a_station_floods_periodically_only_when_asked_ours() {
    use crate::scenario::StationSends;
    let courier = AgentRef { role: Role::Courier, id: 1 };
    let d = delivery_of(&[(courier, &table_of(&[green(1.5, 1.5, 0, 0)]))]);
    for (period, floods) in [(0u64, 0usize), (4, 5)] {
        let mut st = station(StationSends::OnChange, period);
        st.step(&sensors(1, [1.5, 1.5]), d.source(0).inbox());
        // Ticks 2..=21, nothing new heard: floods at the ticks where (tick + id) % 4 == 0.
        let sent = (2..22).filter(|&t| st.step(&sensors(t, [1.5, 1.5]), Inbox::EMPTY).message.is_some()).count();
        assert_eq!(sent, floods, "period {period}");
    }
    // An empty table is never flooded.
    let mut empty = station(StationSends::OnChange, 1);
    assert!((0..8).all(|t| empty.step(&sensors(t, [1.5, 1.5]), Inbox::EMPTY).message.is_none()));
}

#[test]
fn k1_the_omniscient_station_hears_the_whole_arena_and_tells_it_x4_another_hears_what_reaches_it() {
    // Two workers in opposite corners, far outside each other's range and outside each
    // other's reach of the station by their own 0.5 m; no couriers. The omniscient station
    // (PAPER K1) hears the first worker's table and sends it to the second with its 2.2 m. A
    // station that is not omniscient hears only what reaches it (PAPER X4): neither.
    let text = |rx: &str| {
        format!(
            "{}\n[[stations]]\ncenter_m = [1.5, 1.5]\nrange_m = 2.2\n{rx}methods = [\"centralized\"]\n",
            ONE_SPOT.replace("count = 1", "count = 2\nforaging_threshold_ticks = 1000")
        )
    };
    for (rx, expect) in [("omniscient = true\n", true), ("", false), ("omniscient = false\n", false)] {
        let sc = scenario(&text(rx));
        let mut sim = Simulation::new(sc, Method::CENTRALIZED);
        place(&mut sim, 0, [0.2, 0.2], 0.0);
        place(&mut sim, 1, [2.8, 2.8], 0.0);
        if let Agent::Worker(w) = &mut sim.agents_mut()[0] {
            w.table = table_of(&[black(0.5, 2.5, 0, 0)]);
        }
        sim.run(Some(12));
        let knows = |i: usize| !sim.agents()[i].table().is_empty();
        assert_eq!((knows(2), knows(1)), (expect, expect), "{rx:?}: station, far worker");
    }
}

#[test]
fn m4_an_unchanged_table_is_flooded_again_without_encoding_and_every_change_is_encoded() {
    use crate::table::Claim;
    let mut t = table_of(&[green(1.5, 1.5, 0, 0), black(0.5, 0.5, 0, 0)]);
    let mut last = LastHeard::default();
    // One flood: the bytes must be the table's encoding; the buffer comes back as it does
    // after a step. Returns how many tables were encoded so far.
    let flood = |last: &mut LastHeard, t: &Table, claim: Option<Claim>, back: bool| {
        let bytes = last.encode(t, claim);
        let mut fresh = Vec::new();
        t.encode_into(&mut fresh, claim);
        assert_eq!(bytes, fresh, "the flood of {claim:?} sends the table as it is");
        if back {
            last.recycle(bytes);
        }
        last.encoded()
    };
    assert_eq!(flood(&mut last, &t, None, true), 1);
    assert_eq!(flood(&mut last, &t, None, true), 1, "unchanged: sent again");
    let claim = Some(Claim { row: 1, since: 4 });
    assert_eq!(flood(&mut last, &t, claim, true), 2, "a claim is news");
    assert_eq!(flood(&mut last, &t, claim, true), 2);
    assert_eq!(flood(&mut last, &t, Some(Claim { row: 1, since: 5 }), true), 3, "so is its time");
    assert_eq!(flood(&mut last, &t, None, true), 4, "and its end");
    // Every change of a row, each encoded once.
    let changes: [&dyn Fn(&mut Table); 6] = [
        &|t| t.join(0, 5),
        &|t| t.leave(0, 6),
        &|t| t.count_at_least(1, 2, 7),
        &|t| assert!(t.merge(&[green(1.5, 1.5, 3, 8)]).changed()),
        &|t| assert!(t.merge(&[green(2.5, 1.5, 1, 9)]).changed()),
        &|t| assert!(t.discover(black(2.5, 2.5, 0, 10)).is_some()),
    ];
    for (k, change) in changes.iter().enumerate() {
        change(&mut t);
        assert_eq!(flood(&mut last, &t, None, true), 5 + k as u64, "change {k}");
        assert_eq!(flood(&mut last, &t, None, true), 5 + k as u64, "change {k}, again");
    }
    // A message that never came back: its buffer is gone, so the next flood encodes.
    assert_eq!(flood(&mut last, &t, None, false), 10);
    assert_eq!(flood(&mut last, &t, None, true), 11);
    assert_eq!(flood(&mut last, &t, None, true), 11);
    // Other bytes in the action where the message was (the hostile test agent's): encoded over.
    let _ = last.encode(&t, None);
    last.recycle(vec![0xAB; 4096]);
    assert_eq!(flood(&mut last, &t, None, true), 12, "a buffer that is not the message sent");
    let mut same_place = last.encode(&t, None);
    same_place.truncate(3);
    last.recycle(same_place);
    assert_eq!(flood(&mut last, &t, None, true), 13, "the message sent, cut short");
}

#[test]
fn what_was_heard_makes_two_records_differ_and_their_buffers_do_not() {
    let worker = AgentRef { role: Role::Worker, id: 4 };
    let t = table_of(&[green(1.5, 1.5, 0, 0)]);
    let hear = |last: &mut LastHeard, m: Message| {
        let d = Delivery { histories: Default::default(), messages: vec![m], inbox: vec![vec![0]] };
        merge_inbox(&mut Table::new(), d.source(0).inbox(), last, &mut 0);
    };
    let mut a = LastHeard::default();
    hear(&mut a, Message::new(worker, t.encode()));
    assert_ne!(a, LastHeard::default(), "a sender heard");
    let mut b = LastHeard::default();
    hear(&mut b, claim_from(4, &t, 0, 9));
    assert_ne!(a, b, "another table from the same sender");
    let mut quiet = a.clone();
    merge_inbox(&mut Table::new(), Inbox::EMPTY, &mut quiet, &mut 0);
    assert_ne!(a, quiet, "the same tables remembered, nobody heard in the last merge");
    // Nobody heard in the last merge by either: the senders and what they sent decide.
    let quiet_after = |m: Message| {
        let mut l = LastHeard::default();
        hear(&mut l, m);
        merge_inbox(&mut Table::new(), Inbox::EMPTY, &mut l, &mut 0);
        l
    };
    let other = AgentRef { role: Role::Worker, id: 5 };
    assert_eq!(quiet_after(Message::new(worker, t.encode())), quiet);
    assert_ne!(quiet, quiet_after(Message::new(other, t.encode())), "the same table from another sender");
    assert_ne!(quiet, quiet_after(claim_from(4, &t, 0, 9)), "another table from the same sender");
    let mut c = a.clone();
    let _ = c.encode(&t, None);
    c.recycle(vec![7; 64]);
    assert_eq!(a, c, "the buffers are not what was heard");
}

/// Would `last` take `bytes` from `from` for a repeat?
fn again(last: &LastHeard, from: AgentRef, bytes: &[u8]) -> bool {
    last.last_of(from).is_some_and(|t| (t.len, t.digest) == (bytes.len(), crate::radio::digest(bytes)))
}

#[test]
fn every_sender_of_a_crowd_heard_in_any_order_is_remembered_as_itself() {
    // Forty-two senders, fourteen ids each in every role, first heard in a scrambled order (the
    // senders are kept in order and found by halves: an entry filed out of order, or under
    // another sender's role or id, is not found, or found for the wrong sender).
    let roles = [Role::Worker, Role::Courier, Role::Station];
    let mut senders: Vec<AgentRef> =
        (0..42u16).map(|k| AgentRef { role: roles[usize::from(k % 3)], id: 1 + k * 5 % 14 }).collect();
    senders.rotate_left(13);
    senders.swap(0, 29);
    let table = |k: usize| table_of(&[green(0.1 * k as f64, 1.0, 0, k as u64)]).encode();
    let mut last = LastHeard::default();
    let (mut mine, mut invalid) = (Table::new(), 0);
    for (k, &from) in senders.iter().enumerate() {
        let d = Delivery {
            histories: Default::default(),
            messages: vec![Message::new(from, table(k))],
            inbox: vec![vec![0]],
        };
        merge_inbox(&mut mine, d.source(0).inbox(), &mut last, &mut invalid);
    }
    for (k, &from) in senders.iter().enumerate() {
        assert!(again(&last, from, &table(k)), "{from} sent table {k}");
        assert!(!again(&last, from, &table(k + 1)), "{from} did not send table {}", k + 1);
    }
    assert!(!again(&last, AgentRef { role: Role::Worker, id: 999 }, &table(0)), "never heard");
    assert_eq!(invalid, 0);
}

#[test]
fn a_repeated_table_is_skipped_but_still_tells_who_sent_it_and_its_claim() {
    let spot = table_of(&[green(1.5, 1.5, 0, 0)]);
    let two = table_of(&[green(1.5, 1.5, 0, 0), black(0.5, 0.5, 0, 0)]);
    let worker = AgentRef { role: Role::Worker, id: 4 };
    let station = AgentRef { role: Role::Station, id: 1 };
    let mut last = LastHeard::default();
    let mut mine = Table::new();
    let mut invalid = 0;
    let claimed = claim_from(4, &spot, 0, 33);
    let from_station = Message::new(station, two.encode());
    let d = Delivery {
        histories: Default::default(),
        messages: vec![claimed.clone(), from_station.clone()],
        inbox: vec![vec![0, 1]],
    };
    let h = merge_inbox(&mut mine, d.source(0).inbox(), &mut last, &mut invalid);
    assert_eq!((h.added, h.replaced, h.from_station), (2, 0, true));
    let claim = last.claims()[0].1.expect("worker 4 says where it works");
    assert_eq!((last.claims()[0].0, claim.since, claim.color), (worker, 33, Color::Green));
    // The same bytes again, each sender alone: remembered (no decode), the claim still known,
    // and only the station counts as a station.
    assert!(again(&last, worker, &claimed.bytes), "remembered");
    assert!(!again(&last, station, &claimed.bytes), "per sender");
    // Only the same bytes: one byte changed anywhere, a byte fewer or one more is news.
    for i in 0..claimed.bytes.len() {
        let mut other = claimed.bytes.clone();
        other[i] ^= 1;
        assert!(!again(&last, worker, &other), "byte {i} changed");
    }
    let n = claimed.bytes.len();
    assert!(!again(&last, worker, &claimed.bytes[..n - 1]), "a byte fewer");
    assert!(!again(&last, worker, &[claimed.bytes.as_slice(), &[0]].concat()), "a byte more");
    let d = Delivery { histories: Default::default(), messages: vec![claimed.clone()], inbox: vec![vec![0]] };
    let h = merge_inbox(&mut mine, d.source(0).inbox(), &mut last, &mut invalid);
    assert_eq!((h.added, h.replaced, h.from_station), (0, 0, false), "a repeat from a worker");
    assert_eq!(last.claims(), &[(worker, Some(claim))]);
    let d = Delivery { histories: Default::default(), messages: vec![from_station], inbox: vec![vec![0]] };
    assert!(
        merge_inbox(&mut mine, d.source(0).inbox(), &mut last, &mut invalid).from_station,
        "a repeat from a station"
    );
    // A newer state of a known row is a replacement, and counted as one (K1 rebroadcasts on it).
    let newer = table_of(&[Row { deployed: 2, needed: 1, occupied: true, ..green(1.5, 1.5, 0, 50) }]);
    let d = Delivery {
        histories: Default::default(),
        messages: vec![Message::new(worker, newer.encode())],
        inbox: vec![vec![0]],
    };
    let h = merge_inbox(&mut mine, d.source(0).inbox(), &mut last, &mut invalid);
    assert_eq!((h.added, h.replaced), (0, 1));
    assert_eq!(invalid, 0);
}

#[test]
fn k1_a_station_sends_at_once_when_a_known_row_gets_newer() {
    let mut st = station(crate::scenario::StationSends::OnChange, 0);
    let courier = AgentRef { role: Role::Courier, id: 1 };
    let d = delivery_of(&[(courier, &table_of(&[green(1.5, 1.5, 0, 0)]))]);
    assert!(st.step(&sensors(2, [1.5, 1.5]), d.source(0).inbox()).message.is_some());
    let newer = table_of(&[Row { deployed: 1, needed: 2, occupied: true, ..green(1.5, 1.5, 0, 9) }]);
    let d = delivery_of(&[(courier, &newer)]);
    let sent = st.step(&sensors(3, [1.5, 1.5]), d.source(0).inbox()).message.expect("changed: broadcast");
    assert_eq!(crate::table::decode(&sent).expect("decodes")[0].deployed, 1);
}

#[test]
fn undecodable_payloads_are_counted_not_fatal() {
    let sc = scenario(ONE_SPOT);
    let mut w = Worker::new(worker_params(&sc, Method::STATIC), Color::Green, Rng::stream(1, 2, 3));
    let d = Delivery {
        histories: Default::default(),
        messages: vec![Message::new(AgentRef { role: Role::Worker, id: 2 }, vec![1, 2, 3])],
        inbox: vec![vec![0]],
    };
    let a = w.step(&sensors(0, [2.5, 2.5]), d.source(0).inbox());
    assert_eq!(a.invalid_rx, 1);
    assert!(w.table.is_empty());
}

#[test]
fn c3_chapar_workers_follow_the_chosen_method() {
    // Whether a green worker whose table holds only black spots turns black at the D1 mark.
    let redraws = |p: &WorkerParams| {
        let mut t = Table::new();
        t.discover(Row::discovered(Color::Black, [1.0, 1.0], 2, 0));
        let (mut color, mut rng) = (Color::Green, crate::rng::Rng::stream(1, 0, 0));
        let mut f = crate::method::Forage {
            foraging_ticks: p.redraw_period_ticks,
            table: &t,
            color: &mut color,
            rng: &mut rng,
            params: p,
        };
        p.method.rules().forage_tick(&mut f);
        color == Color::Black
    };
    for (choice, dynamic) in [("static", false), ("dynamic", true)] {
        let sc = scenario(&format!("{ONE_SPOT}\n[method]\nchapar_workers = \"{choice}\"\n"));
        for method in [Method::DECENTRALIZED, Method::CENTRALIZED] {
            assert_eq!(redraws(&WorkerParams::new(&sc, method, 1)), dynamic, "{choice} / {method}");
        }
        assert!(!redraws(&WorkerParams::new(&sc, Method::STATIC, 1)));
        assert!(redraws(&WorkerParams::new(&sc, Method::DYNAMIC, 1)));
    }
}

#[test]
fn w3_working_energy_spent_means_leave_the_spot_and_recharge() {
    let sc = scenario(&format!(
        "{}\n[[chargers]]\ncenter_m = [0.4, 0.4]\nradius_m = 0.2\n",
        ONE_SPOT.replace("count = 1", "count = 1\nwork_ticks = 40")
    ));
    let mut sim = Simulation::new(sc, Method::STATIC);
    sim.world_mut().place(0, Vec2::new(1.36, 1.5), 0.0);
    let seen = status_changes(&mut sim, 500);
    let working = seen.iter().position(|&s| s == Status::Working).expect("works first");
    assert_eq!(seen.get(working + 1), Some(&Status::Returning), "{seen:?}");
    assert!(seen.contains(&Status::Charging), "{seen:?}");
    let row = worker(&sim, 0).table.rows()[0];
    assert_eq!((row.deployed, row.needed), (0, 3), "M2: leaving gives the place back");
    assert_eq!(sim.result().spots[0].deployed_at_end, 0);
}

#[test]
fn w3_when_only_the_return_part_is_left_a_working_worker_leaves_and_recharges() {
    // Working energy far larger than the battery left: the return part decides.
    let sc = scenario(&format!(
        "{}\n[[chargers]]\ncenter_m = [0.4, 0.4]\nradius_m = 0.2\n",
        ONE_SPOT.replace("count = 1", "count = 1\nwork_ticks = 100000\nreturn_ticks = 100")
    ));
    let mut w = Worker::new(worker_params(&sc, Method::STATIC), Color::Green, Rng::stream(1, 2, 3));
    w.table = table_of(&[green(1.5, 1.5, 0, 0)]);
    let on_spot =
        |tick, energy| Sensors { ground: Some(Color::Green), energy_ticks: energy, ..sensors(tick, [1.5, 1.5]) };
    w.step(&on_spot(0, 500.0), Inbox::EMPTY);
    assert_eq!(w.status(), Status::Working, "joins the known spot it stands in (W4)");
    w.step(&on_spot(1, 101.0), Inbox::EMPTY);
    assert_eq!(w.status(), Status::Working);
    w.step(&on_spot(2, 100.0), Inbox::EMPTY);
    assert_eq!(w.status(), Status::Returning, "the return part is kept for the way home");
    assert_eq!((w.table.rows()[0].deployed, w.table.rows()[0].needed), (0, 3), "M2: it gave its place back");
}

#[test]
fn w3_a_recharge_lasts_as_long_as_the_missing_energy_takes_at_the_charger_rate() {
    let sc = scenario(&format!(
        "{}\n[[chargers]]\ncenter_m = [0.4, 0.4]\nradius_m = 0.2\n",
        ONE_SPOT.replace("count = 1", "count = 1\nwork_ticks = 40\nrecharge_per_tick = 4.0")
    ));
    let mut sim = Simulation::new(sc.clone(), Method::STATIC);
    sim.world_mut().place(0, Vec2::new(1.36, 1.5), 0.0);
    // The first stay at the charger: (tick, energy) of each tick of it.
    let mut charging = Vec::new();
    for _ in 0..800 {
        sim.step();
        if worker(&sim, 0).status() == Status::Charging {
            charging.push((sim.world().tick(), sim.world().bodies()[0].energy_ticks));
        } else if !charging.is_empty() {
            break;
        }
    }
    let (first, last) = (charging[0], charging[charging.len() - 1]);
    let missing = sc.workers.battery_ticks() - first.1;
    let took = (last.0 - first.0) as f64;
    assert!(missing > 100.0, "it came home with {} of {}", first.1, sc.workers.battery_ticks());
    assert!((took - missing / 4.0).abs() <= 2.0, "charged {missing} in {took} ticks at 4 per tick");
    assert_eq!(worker(&sim, 0).status(), Status::Foraging, "then it forages again");
}

/// A message from worker `id` that says it works in the spot of `row` since `since`.
fn claim_from(id: u16, t: &Table, row: u16, since: u64) -> Message {
    let mut bytes = Vec::new();
    t.encode_into(&mut bytes, Some(crate::table::Claim { row, since }));
    Message::new(AgentRef { role: Role::Worker, id }, bytes)
}

/// Six workers, the one green spot of ONE_SPOT (3 places) at (1.5, 1.5), no threshold soon.
fn mates_scenario() -> Arc<Scenario> {
    scenario(&ONE_SPOT.replace("count = 1", "count = 6\nforaging_threshold_ticks = 1000"))
}

/// The spot at (1.5, 1.5) as a table, and a green spot elsewhere.
fn spot_and_elsewhere() -> (Table, Table) {
    (table_of(&[green(1.5, 1.5, 0, 0)]), table_of(&[green(0.5, 0.5, 0, 0)]))
}

/// A robot standing in the spot at (1.5, 1.5) at `tick`.
fn on_spot(tick: u64) -> Sensors {
    Sensors { ground: Some(Color::Green), ..sensors(tick, [1.5, 1.5]) }
}

/// A delivery of `msgs` to one receiver.
fn tell(msgs: Vec<Message>) -> Delivery {
    Delivery { inbox: vec![(0..msgs.len() as u32).collect()], messages: msgs, histories: Default::default() }
}

/// Worker `id` that knows the spot at (1.5, 1.5) and joined it at tick 100, standing in it.
fn worker_in_spot(id: u16) -> Worker {
    let mut w =
        Worker::new(WorkerParams::new(&mates_scenario(), Method::STATIC, id), Color::Green, Rng::stream(1, 2, 3));
    w.table = spot_and_elsewhere().0;
    w.step(&on_spot(100), Inbox::EMPTY);
    w
}

/// Worker `id` working in the green spot at (1.5, 1.5) since tick 100, told by `mates`
/// (id, since) that they work there too; the worker's status after hearing them.
fn worker_told_by(id: u16, mates: &[(u16, u64)]) -> Worker {
    let mut w = worker_in_spot(id);
    assert_eq!(w.status(), Status::Working, "joins the known spot it stands in");
    let spot = spot_and_elsewhere().0;
    let d = tell(mates.iter().map(|&(m, since)| claim_from(m, &spot, 0, since)).collect());
    w.step(&on_spot(101), d.source(0).inbox());
    w
}

#[test]
fn w7_a_worker_that_joined_after_the_capacity_leaves_ties_broken_by_id() {
    // Three joined before worker 5 (the third at the same tick, with a lower id): it leaves,
    // knowing the spot full, and decides again.
    let w = worker_told_by(5, &[(1, 90), (2, 95), (3, 100)]);
    assert_ne!(w.status(), Status::Working);
    let r = w.table.rows()[0];
    assert_eq!((r.deployed, r.needed, r.time), (3, 0, 101), "it learned the spot is full, and says so (M3)");
    // Worker 2, with worker 3 and 5 joining at its own tick: only worker 1 is ahead of it.
    let w = worker_told_by(2, &[(1, 90), (3, 100), (5, 100)]);
    assert_eq!(w.status(), Status::Working, "within the capacity: stays");
    let r = w.table.rows()[0];
    assert_eq!((r.deployed, r.needed), (4, 0), "M2: all four counted");
    // Two ahead of it: it stays, and counts three.
    let w = worker_told_by(5, &[(1, 90), (2, 95)]);
    assert_eq!(w.status(), Status::Working);
    assert_eq!(w.table.rows()[0].deployed, 3);
    // Claims of another spot, or from a courier, do not count, however early.
    let mut w = worker_in_spot(5);
    let (spot, elsewhere) = spot_and_elsewhere();
    let mut courier = claim_from(4, &spot, 0, 10);
    courier.from.role = Role::Courier;
    let d =
        tell(vec![claim_from(1, &spot, 0, 90), claim_from(2, &spot, 0, 95), claim_from(3, &elsewhere, 0, 20), courier]);
    w.step(&on_spot(101), d.source(0).inbox());
    assert_eq!(w.status(), Status::Working, "only workers 1 and 2 are ahead of it in this spot");
}

#[test]
fn w7_mates_are_forgotten_when_they_leave_or_fall_silent() {
    let sc = mates_scenario();
    let mut w = worker_in_spot(6);
    let (spot, elsewhere) = spot_and_elsewhere();
    // Two mates ahead of it: fine (capacity 3).
    let d = tell(vec![claim_from(1, &spot, 0, 50), claim_from(2, &spot, 0, 60)]);
    w.step(&on_spot(101), d.source(0).inbox());
    assert_eq!(w.status(), Status::Working);
    // Worker 1 now works elsewhere; worker 3 joins ahead (since 70): still two ahead.
    let d = tell(vec![claim_from(1, &elsewhere, 0, 102), claim_from(3, &spot, 0, 70)]);
    w.step(&on_spot(102), d.source(0).inbox());
    assert_eq!(w.status(), Status::Working);
    // Worker 4 ahead too, heard while the others are silent but fresh: three ahead, leave.
    let d = tell(vec![claim_from(4, &spot, 0, 80)]);
    w.step(&on_spot(103), d.source(0).inbox());
    assert_ne!(w.status(), Status::Working, "2, 3 and 4 are ahead of it");
    // The same with worker 2 silent for longer than three flood periods: it is forgotten.
    let mut w = worker_in_spot(6);
    let d = tell(vec![claim_from(2, &spot, 0, 60), claim_from(3, &spot, 0, 70)]);
    w.step(&on_spot(101), d.source(0).inbox());
    let quiet = 101 + 3 * sc.radio.flood_period_ticks + 2;
    for t in 102..quiet {
        let d = tell(vec![claim_from(3, &spot, 0, 70)]);
        w.step(&on_spot(t), d.source(0).inbox());
    }
    let d = tell(vec![claim_from(3, &spot, 0, 70), claim_from(4, &spot, 0, 80)]);
    w.step(&on_spot(quiet), d.source(0).inbox());
    assert_eq!(w.status(), Status::Working, "worker 2 fell silent: only 3 and 4 are ahead");
    // One tick less: silent for three flood periods and a tick, it is still counted.
    let mut w = worker_in_spot(6);
    let d = tell(vec![claim_from(2, &spot, 0, 60), claim_from(3, &spot, 0, 70)]);
    w.step(&on_spot(101), d.source(0).inbox());
    for t in 102..quiet - 1 {
        let d = tell(vec![claim_from(3, &spot, 0, 70)]);
        w.step(&on_spot(t), d.source(0).inbox());
    }
    let d = tell(vec![claim_from(3, &spot, 0, 70), claim_from(4, &spot, 0, 80)]);
    w.step(&on_spot(quiet - 1), d.source(0).inbox());
    assert_ne!(w.status(), Status::Working, "worker 2 is still remembered: 2, 3 and 4 are ahead");
}

#[test]
fn w7_a_join_race_in_the_world_leaves_the_spot_at_its_capacity_with_claims_ours() {
    // Four green workers that know the spot (3 places) arrive from four sides at once: all
    // four join; with claims (ours, `method.claims`), the last of them (by join tick, then id)
    // hears the others and leaves; without them (the paper's ten fields) nobody can tell.
    for claims in [true, false] {
        join_race(claims);
    }
}

fn join_race(claims: bool) {
    let sc = scenario(&format!(
        "{}\n[method]\nclaims = {claims}\n",
        ONE_SPOT.replace("count = 1", "count = 4\nforaging_threshold_ticks = 1")
    ));
    let mut sim = Simulation::new(sc, Method::STATIC);
    let starts = [
        ([1.5, 1.25], std::f64::consts::FRAC_PI_2),
        ([1.5, 1.75], -std::f64::consts::FRAC_PI_2),
        ([1.25, 1.5], 0.0),
        ([1.75, 1.5], std::f64::consts::PI),
    ];
    for (i, (pos, heading)) in starts.iter().enumerate() {
        place(&mut sim, i, *pos, *heading);
        if let Agent::Worker(w) = &mut sim.agents_mut()[i] {
            w.color = Color::Green;
            w.table = table_of(&[green(1.5, 1.5, 0, 0)]);
        }
    }
    let mut joined: Vec<(u64, u16)> = Vec::new();
    for _ in 0..120 {
        sim.step_with(|w, _| {
            for e in w.pending_events() {
                if let crate::world::Event::Status { tick, agent, status: Status::Working, .. } = *e {
                    joined.push((tick, agent as u16 + 1));
                }
            }
        });
    }
    assert_eq!(joined.len(), 4, "all four joined: {joined:?}");
    let r = sim.result();
    assert_eq!(r.coverage.saturation_events, 1, "the fourth start was into a full spot");
    if !claims {
        assert_eq!((r.coverage.displaced, r.spots[0].deployed_at_end, r.coverage.over_capacity_at_end), (0, 4, 1));
        return;
    }
    assert_eq!(r.coverage.displaced, 1, "and it was resolved");
    assert_eq!((r.spots[0].deployed_at_end, r.coverage.over_capacity_at_end), (3, 0));
    let last = *joined.iter().max().expect("joins");
    let left: Vec<u16> = r.robots.iter().filter(|x| x.spot.is_none()).map(|x| x.id).collect();
    assert_eq!(left, vec![last.1], "the last to join left: joins {joined:?}");
}

/// A worker of TWO_SPOTS' parameters (threshold 3) that knows `rows`, decided at tick 2 at
/// (0.5, 1.5) and is now travelling.
fn travelling_worker(rows: &[Row]) -> Worker {
    let sc = scenario(TWO_SPOTS);
    let mut w = Worker::new(worker_params(&sc, Method::STATIC), Color::Green, Rng::stream(1, 2, 3));
    w.table = table_of(rows);
    for t in 0..3 {
        w.step(&sensors(t, [0.5, 1.5]), Inbox::EMPTY);
    }
    assert_eq!(w.status(), Status::Travelling, "decided (W5)");
    w
}

#[test]
fn w6_a_known_spot_on_the_way_is_taken_only_if_it_still_needs_robots() {
    let far = green(2.5, 1.5, 0, 0);
    let full = Row { deployed: 3, needed: 0, occupied: true, ..green(1.5, 1.5, 0, 0) };
    let open = Row { deployed: 1, needed: 2, occupied: true, ..green(1.5, 1.5, 0, 0) };
    let on_near = |t| Sensors { ground: Some(Color::Green), ..sensors(t, [1.5, 1.5]) };
    // The near spot is full: the worker passes it by and goes on to the far one.
    let mut w = travelling_worker(&[far, full]);
    assert_eq!(w.target(), Some(0), "the full spot is not chosen");
    w.step(&on_near(3), Inbox::EMPTY);
    assert_eq!((w.status(), w.target()), (Status::Travelling, Some(0)), "a full spot is not joined on the way");
    assert_eq!(w.table.rows()[1].deployed, 3);
    // The same spot with places left is taken instead (W6).
    let mut w = travelling_worker(&[far, open]);
    w.step(&on_near(3), Inbox::EMPTY);
    assert_eq!((w.status(), w.target()), (Status::Working, Some(1)));
    assert_eq!(w.table.rows()[1].deployed, 2, "M2: it counts itself in");
}

#[test]
fn w5_arriving_at_the_chosen_spot_joins_it_unless_it_filled_that_tick() {
    let spot = green(1.5, 1.5, 0, 0);
    let at_spot = |t| Sensors { ground: Some(Color::Green), ..sensors(t, [1.5, 1.5]) };
    // Places left: it joins, and the trip simply ends there (nothing given up).
    let mut w = travelling_worker(&[spot]);
    let a = w.step(&at_spot(3), Inbox::EMPTY);
    assert_eq!((w.status(), a.abandon), (Status::Working, None));
    // The same arrival, and a neighbour's table says in that tick that the spot is full: not
    // joined, the trip given up (PAPER W7).
    let mut w = travelling_worker(&[spot]);
    let full = Row { deployed: 3, needed: 0, occupied: true, ..green(1.5, 1.5, 0, 3) };
    let d = delivery_of(&[(AgentRef { role: Role::Worker, id: 2 }, &table_of(&[full]))]);
    let a = w.step(&at_spot(3), d.source(0).inbox());
    assert_ne!(w.status(), Status::Working, "a full spot is not joined");
    assert_eq!(a.abandon, Some(crate::world::Abandon::Redirected));
}

#[test]
fn w7_while_waiting_to_decide_again_only_a_spot_of_its_color_is_looked_at() {
    // Travelling to the only spot it knows, it learns the spot is full: it gives up and waits
    // before deciding again (PAPER W7), walking.
    let waiting = || {
        let mut w = travelling_worker(&[green(2.5, 1.5, 0, 0)]);
        let full = Row { deployed: 3, needed: 0, occupied: true, ..green(2.5, 1.5, 0, 3) };
        let d = delivery_of(&[(AgentRef { role: Role::Worker, id: 2 }, &table_of(&[full]))]);
        w.step(&sensors(3, [0.6, 1.5]), d.source(0).inbox());
        assert_eq!((w.status(), w.target()), (Status::Foraging, None), "waiting");
        w
    };
    // A spot of the other color: walked over (a forager would survey it, PAPER W4).
    let mut w = waiting();
    w.step(&Sensors { ground: Some(Color::Black), ..sensors(4, [0.7, 1.5]) }, Inbox::EMPTY);
    assert_eq!(w.status(), Status::Foraging);
    // One of its color, unknown: surveyed.
    let mut w = waiting();
    w.step(&Sensors { ground: Some(Color::Green), ..sensors(4, [0.7, 1.5]) }, Inbox::EMPTY);
    assert_eq!(w.status(), Status::Surveying);
}

#[test]
fn w6_a_survey_that_ends_on_a_known_full_spot_does_not_join_it() {
    // The table knows the spot, 10 cm off its true centre and full: entering it at its edge,
    // where the known square does not reach, the worker surveys it, finds the known row, and
    // leaves it be (it needs nobody); with a place left in the row it joins.
    let known = |needed: u16| Row { deployed: 3 - needed, needed, occupied: true, ..green(1.6, 1.5, 0, 0) };
    for (needed, joins) in [(0, 0), (1, 1)] {
        let mut sim = Simulation::new(scenario(ONE_SPOT), Method::STATIC);
        place(&mut sim, 0, [1.36, 1.5], 0.0);
        if let Agent::Worker(w) = &mut sim.agents_mut()[0] {
            w.table = table_of(&[known(needed)]);
        }
        let surveyed = drive_until(&mut sim, 200, |sim| worker(sim, 0).status() == Status::Surveying);
        assert!(surveyed, "needed {needed}: surveys the spot it does not recognise");
        sim.run(Some(200));
        assert_eq!(sim.result().spots[0].deployed_at_end, joins, "needed {needed}");
    }
}

#[test]
fn m2_a_spot_found_with_a_full_table_is_not_announced() {
    // The table already holds MAX_ROWS rows (far-away black spots): the survey's spot has no
    // row to go in, so it is not announced as found, and not joined.
    let sc = scenario(ONE_SPOT);
    let mut sim = Simulation::new(sc, Method::STATIC);
    place(&mut sim, 0, [1.36, 1.5], 0.0);
    let rows: Vec<Row> = (0..crate::table::MAX_ROWS)
        .map(|k| black(0.1 + 0.16 * (k % 16) as f64, 0.1 + 0.16 * (k / 16) as f64, 0, 0))
        .collect();
    if let Agent::Worker(w) = &mut sim.agents_mut()[0] {
        w.table = table_of(&rows);
    }
    sim.run(Some(200));
    let r = sim.result();
    assert_eq!(r.spots[0].first_found_tick, None, "{:?}", r.spots[0]);
    assert_eq!((r.before_threshold.green_spots_found, r.spots[0].deployed_at_end), (0, 0));
}

#[test]
fn w7_a_trip_is_given_up_exactly_at_its_deadline() {
    // 1 m away at 0.1 m/s with 0.256 s ticks: 39.06 ticks straight; factor 2 and 5 s of slack
    // give up at tick 2 + floor(78.125 + 19.53) = 99.
    let text = format!("{TWO_SPOTS}\n[method]\ntrip_deadline_factor = 2.0\ntrip_deadline_slack_s = 5.0\n");
    let sc = scenario(&text);
    let mut w = Worker::new(worker_params(&sc, Method::STATIC), Color::Green, Rng::stream(1, 2, 3));
    w.table = table_of(&[green(1.5, 1.5, 0, 0)]);
    for t in 0..3 {
        w.step(&sensors(t, [0.5, 1.5]), Inbox::EMPTY);
    }
    assert_eq!(w.status(), Status::Travelling);
    let deadline = sc.method.trip_deadline.at(2, 1.0, 0.1, 0.256);
    assert_eq!(deadline, 99);
    // Stuck where it is (the sensors never change): still on its way one tick before...
    for t in 3..deadline {
        let a = w.step(&sensors(t, [0.5, 1.5]), Inbox::EMPTY);
        assert_eq!((w.status(), a.abandon), (Status::Travelling, None), "tick {t}");
    }
    // ... and gives up at it, saying why.
    let a = w.step(&sensors(deadline, [0.5, 1.5]), Inbox::EMPTY);
    assert_ne!(w.status(), Status::Travelling);
    assert_eq!(a.abandon, Some(crate::world::Abandon::Deadline));
}

#[test]
fn the_result_lists_workers_with_their_colour_and_outcome_and_couriers_without() {
    let sc = scenario(&format!(
        "{}\n[couriers]\ncount = 1\n[[stations]]\ncenter_m = [1.5, 1.5]\nrange_m = 2.2\nmethods = [\"centralized\"]\n",
        ONE_SPOT.replace("count = 1", "count = 2\nforaging_threshold_ticks = 20")
    ));
    let mut sim = Simulation::new(sc, Method::CENTRALIZED);
    sim.run(Some(30));
    let r = sim.result();
    let roles: Vec<(Role, u16)> = r.robots.iter().map(|x| (x.role, x.id)).collect();
    assert_eq!(roles, vec![(Role::Worker, 1), (Role::Worker, 2), (Role::Courier, 1)], "stations are not robots");
    assert_eq!(r.robots[0].initial_color, Some(Color::Green));
    assert_eq!(r.robots[1].initial_color, Some(Color::Black));
    assert!(r.robots[0].outcome.is_some() && r.robots[1].outcome.is_some());
    assert_eq!((r.robots[2].initial_color, r.robots[2].outcome), (None, None));
    assert!(r.robots.iter().all(|x| x.alive));
}

/// Courier 1 of method 3 with station 1 at (0.5, 0.5), range 1 m; and a worker's table with one
/// row it has not seen.
fn courier_by_a_station() -> (Courier, Delivery) {
    let sc = scenario(&format!(
        "{ONE_SPOT}\n[couriers]\ncount = 1\n[[stations]]\ncenter_m = [0.5, 0.5]\nrange_m = 1.0\nmethods = [\"decentralized\"]\n"
    ));
    let c = Courier::new(CourierParams::new(&sc, Method::DECENTRALIZED, 1), Rng::stream(1, 2, 3));
    (c, delivery_of(&[(AgentRef { role: Role::Worker, id: 4 }, &table_of(&[green(1.5, 1.5, 0, 0)]))]))
}

#[test]
fn c2_a_courier_hands_over_only_near_the_station_and_roams_on_once_it_heard_back() {
    let (mut c, d) = courier_by_a_station();
    c.step(&sensors(2, [2.0, 0.5]), d.source(0).inbox());
    assert!(c.heading_to_station(), "a new row: to the station");
    // Both hear each other within 0.5 m, the courier's range (the station's is 1 m, but a
    // station hears a sender only within the sender's range, PAPER X4): the courier hands over
    // inside 0.8 x 0.5 m.
    c.step(&sensors(3, [0.95, 0.5]), Inbox::EMPTY);
    assert!(c.heading_to_station(), "0.45 m away: still on its way");
    let a = c.step(&sensors(4, [0.85, 0.5]), Inbox::EMPTY);
    assert!(!c.heading_to_station() && a.message.is_some(), "0.35 m: hands over its table");
    // The station answers: it roams again at once, not at the end of its wait.
    let back = delivery_of(&[(AgentRef { role: Role::Station, id: 1 }, &table_of(&[green(1.5, 1.5, 0, 0)]))]);
    c.step(&sensors(5, [0.85, 0.5]), back.source(0).inbox());
    let w = c.step(&sensors(6, [0.85, 0.5]), Inbox::EMPTY).wheels_rad_s;
    assert_ne!(w, [0.0, 0.0], "moving again");
}

#[test]
fn m4_a_roaming_courier_floods_its_table_only_in_its_flood_ticks() {
    // Method 2 (no stations): a courier with a table and nothing new to tell floods once a
    // period, staggered by id as every agent does, and says nothing otherwise.
    let sc = scenario(&format!("{ONE_SPOT}\n[couriers]\ncount = 1\n"));
    let mut c = Courier::new(CourierParams::new(&sc, Method::DYNAMIC, 1), Rng::stream(1, 2, 3));
    let silent = (0..8).filter(|&t| c.step(&sensors(t, [2.5, 2.5]), Inbox::EMPTY).message.is_some()).count();
    assert_eq!(silent, 0, "nothing to flood with an empty table");
    c.table = table_of(&[green(1.5, 1.5, 0, 0)]);
    let period = sc.radio.flood_period_ticks;
    let sent: Vec<u64> =
        (8..8 + 4 * period).filter(|&t| c.step(&sensors(t, [2.5, 2.5]), Inbox::EMPTY).message.is_some()).collect();
    assert_eq!(sent, (8..8 + 4 * period).filter(|&t| super::flood_due(t, 1, period)).collect::<Vec<_>>());
    assert_eq!(sent.len(), 4, "{sent:?}");
}

#[test]
fn c2_a_courier_not_answered_waits_at_the_station_for_its_ticks_then_roams() {
    let (mut c, d) = courier_by_a_station();
    assert_eq!(c.step(&sensors(2, [2.0, 0.5]), d.source(0).inbox()).status, Status::Relaying);
    let a = c.step(&sensors(4, [0.85, 0.5]), Inbox::EMPTY);
    assert!(a.message.is_some(), "hands over at tick 4");
    // No answer: it stays (8 ticks), relaying, and roams on at tick 4 + 8.
    for t in 5..12 {
        let a = c.step(&sensors(t, [0.85, 0.5]), Inbox::EMPTY);
        assert_eq!((a.wheels_rad_s, a.status), ([0.0, 0.0], Status::Relaying), "tick {t}: waiting");
    }
    c.step(&sensors(12, [0.85, 0.5]), Inbox::EMPTY);
    let a = c.step(&sensors(13, [0.85, 0.5]), Inbox::EMPTY);
    assert_ne!(a.wheels_rad_s, [0.0, 0.0], "roaming again after the wait");
}

#[test]
fn w7_the_retry_wait_lasts_exactly_its_ticks_and_a_spot_given_up_is_not_chosen_again() {
    // One far spot and one near; the trip to the near one times out at once (factor and slack
    // tiny), so the near one is given up though it still needs robots.
    let text = format!(
        "{TWO_SPOTS}\n[method]\ntrip_deadline_factor = 0.01\ntrip_deadline_slack_s = 0.0\nretry_wait_ticks = 7\n"
    );
    let sc = scenario(&text);
    let mut w = Worker::new(worker_params(&sc, Method::STATIC), Color::Green, Rng::stream(1, 2, 3));
    w.table = table_of(&[green(1.5, 1.5, 0, 0), green(2.5, 1.5, 0, 0)]);
    let pos = [0.5, 1.5];
    for t in 0..3 {
        w.step(&sensors(t, pos), Inbox::EMPTY);
    }
    assert_eq!(w.target(), Some(0), "the near one first");
    let gave_up_at = (3..10)
        .find(|&t| {
            w.step(&sensors(t, pos), Inbox::EMPTY);
            w.target().is_none()
        })
        .expect("its deadline passes");
    // Waits 7 ticks walking at random, then decides again: for the other spot.
    for t in gave_up_at + 1..gave_up_at + 7 {
        w.step(&sensors(t, pos), Inbox::EMPTY);
        assert_eq!((w.status(), w.target()), (Status::Foraging, None), "tick {t}: waiting");
    }
    w.step(&sensors(gave_up_at + 7, pos), Inbox::EMPTY);
    assert_eq!(w.target(), Some(1), "the given-up spot is not chosen again");
}

#[test]
fn a_worker_that_joins_at_the_edge_of_a_spot_settles_towards_its_centre_then_stays() {
    let sc = scenario(ONE_SPOT);
    let mut w = Worker::new(worker_params(&sc, Method::STATIC), Color::Green, Rng::stream(1, 2, 3));
    w.table = table_of(&[green(1.5, 1.5, 0, 0)]);
    let drive = worker_params(&sc, Method::STATIC).drive;
    let at =
        |tick, x: f64, heading| Sensors { ground: Some(Color::Green), compass_rad: heading, ..sensors(tick, [x, 1.5]) };
    w.step(&at(0, 1.38, 0.0), Inbox::EMPTY);
    assert_eq!(w.status(), Status::Working);
    // Facing the centre, 12 cm from it: half speed ahead. Facing away: a turn on the spot.
    assert_eq!(w.step(&at(1, 1.38, 0.0), Inbox::EMPTY).wheels_rad_s, drive.forward_at(0.5));
    let turn = w.step(&at(2, 1.38, std::f64::consts::PI), Inbox::EMPTY).wheels_rad_s;
    assert!(turn[0] * turn[1] < 0.0, "turns on the spot: {turn:?}");
    // Within 4 cm of the centre it stays; and whatever its place, it stops settling after 12 ticks.
    assert_eq!(w.step(&at(3, 1.47, 0.0), Inbox::EMPTY).wheels_rad_s, [0.0; 2]);
    assert_eq!(w.step(&at(4, 1.38, 0.0), Inbox::EMPTY).wheels_rad_s, drive.forward_at(0.5));
    assert_eq!(w.step(&at(12, 1.38, 0.0), Inbox::EMPTY).wheels_rad_s, [0.0; 2], "settled for good");
    // Off the spot's colour (pushed out), it does not drive back in blind.
    let off = Sensors { ground: None, ..at(5, 1.38, 0.0) };
    let mut w2 = w.clone();
    assert_eq!(w2.step(&off, Inbox::EMPTY).wheels_rad_s, [0.0; 2]);
}

#[test]
fn m2_entering_a_new_spot_starts_measuring_it_at_once_and_a_failed_survey_on_the_way_stops_a_tick() {
    let sc = scenario(ONE_SPOT);
    let mut w = Worker::new(worker_params(&sc, Method::STATIC), Color::Green, Rng::stream(1, 2, 3));
    // Heading north onto an unknown spot: the survey turns east first, this very tick.
    let on = Sensors { ground: Some(Color::Green), compass_rad: 1.5, ..sensors(0, [1.5, 1.5]) };
    let a = w.step(&on, Inbox::EMPTY);
    assert_eq!(w.status(), Status::Surveying);
    assert!(a.wheels_rad_s[0] > 0.0 && a.wheels_rad_s[1] < 0.0, "turning right, to the east: {:?}", a.wheels_rad_s);
    // On its way to a far spot, a worker enters an unknown one (W6 would take it) whose
    // measurement fails (blocked ahead): it stops for that tick and goes on to the far one.
    let mut w = travelling_worker(&[green(2.5, 1.5, 0, 0)]);
    let mut prox = [0.06; 8];
    prox[0] = 0.01;
    let blocked = |t| Sensors { ground: Some(Color::Green), proximity_m: prox, ..sensors(t, [1.5, 1.5]) };
    w.step(&blocked(3), Inbox::EMPTY);
    assert_eq!((w.status(), w.target()), (Status::Surveying, None));
    let mut resumed = None;
    for t in 4..12 {
        let wheels = w.step(&blocked(t), Inbox::EMPTY).wheels_rad_s;
        if w.status() == Status::Travelling {
            resumed = Some(wheels);
            break;
        }
    }
    assert_eq!((resumed, w.target()), (Some([0.0; 2]), Some(0)), "stops that tick, then on to the far spot");
}

#[test]
fn m2_a_survey_blocked_ahead_gives_up_at_its_fourth_blocked_tick() {
    let sc = scenario(ONE_SPOT);
    let drive = worker_params(&sc, Method::STATIC).drive;
    let mut survey = super::survey::Survey::start(Color::Green, 0, 150);
    let mut prox = [0.06; 8];
    prox[0] = 0.01;
    let s = |tick| Sensors { ground: Some(Color::Green), proximity_m: prox, ..sensors(tick, [1.5, 1.5]) };
    for t in 0..3 {
        assert_eq!(survey.step(&s(t), &drive), super::survey::SurveyStep::Drive([0.0; 2]), "tick {t}: waits");
    }
    assert_eq!(survey.step(&s(3), &drive), super::survey::SurveyStep::Failed);
}

#[test]
fn a_digest_is_fixed_by_the_bytes_and_moves_with_any_one_of_them() {
    use crate::radio::digest;
    // The same on every machine: the value of a fixed input is part of the definition. 75
    // bytes: two blocks of four lanes, a word, and a tail of three.
    let bytes: Vec<u8> = (0u8..75).collect();
    assert_eq!(digest(&bytes), digest(&bytes.clone()));
    let golden = digest(&bytes);
    assert_eq!(golden, GOLDEN_DIGEST, "{golden:#018x}");
    // Any single byte changed, in a lane, in the word after the blocks or in the tail, changes
    // it; so does a byte moved from one word to the next.
    for i in 0..bytes.len() {
        for flip in [1u8, 0x80, 0xff] {
            let mut other = bytes.clone();
            other[i] ^= flip;
            assert_ne!(digest(&other), golden, "byte {i} ^ {flip:#x}");
        }
    }
    let mut swapped = bytes.clone();
    swapped.swap(7, 8);
    assert_ne!(digest(&swapped), golden, "bytes across a word boundary swapped");
    for (a, b) in [(0, 8), (0, 32), (56, 64)] {
        let mut words_swapped = bytes.clone();
        for k in 0..8 {
            words_swapped.swap(a + k, b + k);
        }
        assert_ne!(digest(&words_swapped), golden, "words at {a} and {b} swapped");
    }
    assert_ne!(digest(&[0; 8]), digest(&[0; 16]), "the number of zero words counts (with the length kept too)");
    assert_ne!(digest(&[0; 32]), digest(&[0; 64]), "so does the number of zero blocks");
}

const GOLDEN_DIGEST: u64 = 0xfd87_1749_19e6_2374;

#[test]
fn m4_floods_are_staggered_by_id_one_tick_apart() {
    let due = |id, period| (0..12).filter(|&t| super::flood_due(t, id, period)).collect::<Vec<u64>>();
    assert_eq!(due(1, 4), [3, 7, 11]);
    assert_eq!(due(2, 4), [2, 6, 10]);
    assert_eq!(due(4, 4), [0, 4, 8]);
    assert_eq!(due(7, 4), [1, 5, 9]);
    // A period of one (or none) is every tick.
    assert_eq!(due(3, 1), (0..12).collect::<Vec<_>>());
    assert_eq!(due(3, 0), (0..12).collect::<Vec<_>>());
}

#[test]
fn m2_a_survey_backs_slowly_onto_the_edge_it_just_crossed() {
    use super::survey::{Survey, SurveyStep};
    let sc = scenario(ONE_SPOT);
    let drive = worker_params(&sc, Method::STATIC).drive;
    let mut survey = Survey::start(Color::Green, 0, 150);
    let inside = |tick| Sensors { ground: Some(Color::Green), ..sensors(tick, [1.5, 1.5]) };
    let outside = |tick| Sensors { ground: None, ..sensors(tick, [1.6, 1.5]) };
    let SurveyStep::Drive(ahead) = survey.step(&inside(0), &drive) else { panic!("drives across the spot") };
    assert!(ahead[0] > 0.0 && ahead[1] > 0.0, "across the spot: forward, {ahead:?}");
    // Out of the spot: back, slower, from the first tick outside on.
    for t in 1..4 {
        let SurveyStep::Drive(back) = survey.step(&outside(t), &drive) else { panic!("tick {t}: drives") };
        assert!(back[0] < 0.0 && back[1] < 0.0 && -back[0] < ahead[0], "tick {t}: backing slowly, {back:?}");
    }
}

/// The messages of an agent process: the same bytes, no shared decoding.
struct OwnDecoding<'a>(Vec<MsgRef<'a>>);

impl crate::world::InboxSource for OwnDecoding<'_> {
    fn count(&self) -> usize {
        self.0.len()
    }
    fn message(&self, k: usize) -> MsgRef<'_> {
        self.0[k]
    }
}

/// PAPER M3 in process: the receivers of a message share its decoding (the first that needs
/// it decodes, the rest read the same rows), and each merges as an agent process does,
/// decoding the bytes itself: the same table, the same count of what was heard and of what
/// did not decode, the same record of the senders.
#[test]
fn m3_receivers_of_a_message_share_its_decoding_and_merge_as_if_they_decoded_it() {
    let (a, b) = (AgentRef { role: Role::Worker, id: 7 }, AgentRef { role: Role::Courier, id: 2 });
    let theirs = table_of(&[green(1.0, 1.0, 2, 40), black(2.0, 0.5, 0, 41), green(0.5, 2.5, 1, 12)]);
    let mut good = Vec::new();
    theirs.encode_into(&mut good, Some(crate::table::Claim { row: 1, since: 30 }));
    let bad = good[..good.len() - 2].to_vec();
    let d = Delivery {
        histories: Default::default(),
        messages: vec![Message::new(a, good), Message::new(b, bad)],
        inbox: vec![vec![0, 1]; 3],
    };
    // Three receivers that knew different things.
    let known = [Table::new(), table_of(&[green(1.0, 1.0, 0, 50)]), table_of(&[black(2.0, 0.5, 3, 10)])];
    for (k, start) in known.iter().enumerate() {
        let (mut shared, mut shared_last, mut shared_invalid) = (start.clone(), LastHeard::default(), 0);
        let heard = merge_inbox(&mut shared, d.source(k).inbox(), &mut shared_last, &mut shared_invalid);
        assert!(d.messages.iter().all(|m| m.decoded.is_done()), "receiver {k}: the shared decodings were read");
        let src = d.source(k);
        let own = OwnDecoding(src.inbox().iter().map(|m| MsgRef { shared: None, ..m }).collect());
        let (mut alone, mut alone_last, mut alone_invalid) = (start.clone(), LastHeard::default(), 0);
        let heard_alone = merge_inbox(&mut alone, Inbox::new(&own), &mut alone_last, &mut alone_invalid);
        assert_eq!(shared.rows(), alone.rows(), "receiver {k}");
        assert_eq!((heard, shared_invalid), (heard_alone, alone_invalid), "receiver {k}");
        assert_eq!(shared_invalid, 1, "receiver {k}: the cut message does not decode");
        assert_eq!(shared_last, alone_last, "receiver {k}");
    }
}

/// Rows of a few spots close together: centres a fraction of the match radius apart (so that
/// rows match each other, and a row replaced by a newer one of another centre moves), -0
/// beside 0, both colours, a few ticks.
fn close_row() -> impl proptest::strategy::Strategy<Value = Row> {
    use proptest::prelude::*;
    let step = crate::table::MATCH_RADIUS_M * 0.7;
    let coordinate = prop_oneof![
        6 => (0u8..4).prop_map(move |k| f64::from(k) * step),
        1 => Just(-0.0),
    ];
    (coordinate.clone(), coordinate, any::<bool>(), 0u64..12, 0u16..4).prop_map(|(x, y, green, time, hops)| {
        let color = if green { Color::Green } else { Color::Black };
        Row { hops, ..Row::discovered(color, [x, y], 3, time) }
    })
}

/// One sender's tables, each the last with some rows replaced and some appended.
fn evolve(state: &mut Vec<Row>, edits: &[(usize, Row)], appended: &[Row]) -> Vec<u8> {
    for &(i, r) in edits {
        if !state.is_empty() {
            let k = i % state.len();
            state[k] = r;
        }
    }
    state.extend_from_slice(appended);
    state.truncate(crate::table::MAX_ROWS);
    let mut bytes = Vec::new();
    crate::table::encode_rows(state, None, &mut bytes);
    bytes
}

/// A receiver merging the sender's tables through the shared decoding and the sender's
/// history, and one merging them as an agent process does: their tables, what they heard,
/// and their records must be the same after every tick.
struct Twins {
    shared: (Table, LastHeard, u16),
    alone: (Table, LastHeard, u16),
}

impl Twins {
    fn new(start: &[Row]) -> Self {
        let mut t = Table::new();
        t.merge(start);
        Twins { shared: (t.clone(), LastHeard::default(), 0), alone: (t, LastHeard::default(), 0) }
    }

    /// Receiver 0 of `d` hears its inbox both ways.
    fn hear(&mut self, d: &Delivery) -> Result<(), String> {
        let src = d.source(0);
        let (t, l, inv) = &mut self.shared;
        let heard = merge_inbox(t, src.inbox(), l, inv);
        let own = OwnDecoding(src.inbox().iter().map(|m| MsgRef { shared: None, ..m }).collect());
        let (u, k, jnv) = &mut self.alone;
        let heard_alone = merge_inbox(u, Inbox::new(&own), k, jnv);
        let same_rows = t.len() == u.len() && t.rows().iter().zip(u.rows()).all(|(a, b)| a.same_bits(b));
        if !same_rows || heard != heard_alone || inv != jnv || l != k {
            return Err(format!("shared {:?} {heard:?}, alone {:?} {heard_alone:?}", t.rows(), u.rows()));
        }
        Ok(())
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(600))]

    /// PAPER M3 in process: a receiver that passes over the rows unchanged since the sender's
    /// table it merged last (`Table::merge_changed`) ends with the table of a receiver that
    /// merges every row, whatever it heard between (other senders' tables moving its centres),
    /// whichever of the sender's tables it missed, and whichever nobody decoded.
    #[test]
    fn m3_passing_over_unchanged_rows_merges_as_merging_every_row(
        start in proptest::collection::vec(close_row(), 0..6),
        first in proptest::collection::vec(close_row(), 0..8),
        ticks in proptest::collection::vec(
            (
                proptest::collection::vec((0usize..16, close_row()), 0..3),
                proptest::collection::vec(close_row(), 0..2),
                0u8..4,
                proptest::option::of(proptest::collection::vec(close_row(), 1..4)),
            ),
            1..14,
        ),
    ) {
        let (sender, other) = (AgentRef { role: Role::Courier, id: 1 }, AgentRef { role: Role::Worker, id: 5 });
        let mut d = Delivery { messages: Vec::new(), inbox: Vec::new(), histories: crate::world::Histories::new(1) };
        let mut state = first;
        let mut twins = Twins::new(&start);
        for (tick, (edits, appended, who, elsewhere)) in ticks.iter().enumerate() {
            let bytes = evolve(&mut state, edits, appended);
            let m = Message { sent: Some((0, tick as u64)), ..Message::new(sender, bytes) };
            d.messages = vec![m];
            if let Some(rows) = elsewhere {
                d.messages.push(Message::new(other, table_of_rows(rows).encode()));
            }
            // Who hears the sender: the receiver (1, 3), a bystander that decodes it (2, 3),
            // or nobody (0).
            let them: Vec<u32> = (1..d.messages.len() as u32).collect();
            let mut mine = if who % 2 == 1 { vec![0] } else { Vec::new() };
            mine.extend(&them);
            d.inbox = vec![mine, if *who >= 2 { vec![0] } else { Vec::new() }];
            let (mut quiet, mut q, mut qi) = (Table::new(), LastHeard::default(), 0);
            merge_inbox(&mut quiet, d.source(1).inbox(), &mut q, &mut qi);
            proptest::prop_assert_eq!(twins.hear(&d), Ok(()), "tick {}", tick);
        }
    }
}

/// Rows merged into a table as they come (two rows of one spot: the first kept).
fn table_of_rows(rows: &[Row]) -> Table {
    let mut t = Table::new();
    t.merge(rows);
    t
}

/// And it does pass rows over: a sender whose table changes a row a tick, heard every tick.
#[test]
fn m3_a_receiver_passes_over_the_rows_it_merged_before() {
    let sender = AgentRef { role: Role::Station, id: 0 };
    let mut d = Delivery { messages: Vec::new(), inbox: vec![vec![0]], histories: crate::world::Histories::new(1) };
    let mut state: Vec<Row> = (0..20).map(|k| green(0.5 * f64::from(k), 1.0, 0, 1)).collect();
    let mut twins = Twins::new(&[]);
    for tick in 0..10u64 {
        let bytes = evolve(&mut state, &[(tick as usize, green(0.5 * tick as f64, 1.0, 0, 2 + tick))], &[]);
        d.messages = vec![Message { sent: Some((0, tick)), ..Message::new(sender, bytes) }];
        twins.hear(&d).expect("the same table both ways");
    }
    assert_eq!(twins.shared.0.rows(), state.iter().map(|r| Row { hops: 1, ..*r }).collect::<Vec<_>>());
    // The first table merged whole, then 19 rows of each passed over.
    assert_eq!(twins.shared.0.passed_over, 9 * 19);
    assert_eq!(twins.alone.0.passed_over, 0);
}

/// A receiver's record of what it merged belongs to one sender's history: heard again through
/// another (a new world's, whose ticks start again), every row is merged, none passed over.
#[test]
fn m3_a_record_of_one_history_is_never_read_against_another() {
    let sender = AgentRef { role: Role::Courier, id: 3 };
    let mut state: Vec<Row> = (0..5).map(|k| green(0.5 * f64::from(k), 1.0, 0, 1)).collect();
    let mut twins = Twins::new(&[]);
    let mut first = Delivery { messages: Vec::new(), inbox: vec![vec![0]], histories: crate::world::Histories::new(1) };
    first.messages = vec![Message { sent: Some((0, 500)), ..Message::new(sender, evolve(&mut state, &[], &[])) }];
    twins.hear(&first).expect("the same table both ways");
    // A newer row 2, in a message numbered below the one merged, through another history.
    let bytes = evolve(&mut state, &[(2, green(1.0, 1.0, 0, 9))], &[]);
    let mut second =
        Delivery { messages: Vec::new(), inbox: vec![vec![0]], histories: crate::world::Histories::new(1) };
    second.messages = vec![Message { sent: Some((0, 3)), ..Message::new(sender, bytes) }];
    twins.hear(&second).expect("the same table both ways");
    assert_eq!(twins.shared.0.rows()[2].time, 9, "the newer row was merged");
    assert_eq!(twins.shared.0.passed_over, 0);
}

#[test]
fn e6_a_tick_spends_one_tick_of_foraging_energy_when_a_survey_starts_in_it_too() {
    // A black worker starts in the green spot (of the other colour): a survey starts in its
    // first tick (and gives up at once), and again whenever its walk brings it back. Its
    // foraging energy, 30 ticks, runs out at the end of tick 29 all the same: it decides then,
    // for the row it was given, and not before.
    let sc = scenario(&ONE_SPOT.replace("count = 1", "count = 1\nforaging_threshold_ticks = 30\nsurvey_max_ticks = 1"));
    let mut sim = Simulation::new(sc, Method::STATIC);
    place(&mut sim, 0, [1.5, 1.5], 0.0);
    if let Agent::Worker(w) = &mut sim.agents_mut()[0] {
        w.color = Color::Black;
        w.table = table_of(&[black(0.5, 0.5, 0, 0)]);
    }
    let (mut surveys, mut decided) = (0, None);
    for _ in 0..40 {
        sim.step_with(|w, _| {
            for e in w.pending_events() {
                match *e {
                    crate::world::Event::Status { status: Status::Surveying, .. } => surveys += 1,
                    crate::world::Event::Status { tick, status: Status::Travelling, .. } => {
                        decided.get_or_insert(tick);
                    }
                    _ => {}
                }
            }
        });
    }
    assert!(surveys >= 1, "the walk entered the spot");
    assert_eq!(decided, Some(29), "{surveys} surveys started");
}

#[test]
fn a_courier_with_little_battery_left_recharges_at_the_nearest_charger_ours() {
    // Courier 1 by station 1 (ONE_SPOT's nest: the default one, radius 0.2 m at (0.2, 0.2)).
    // Its battery is a worker's, 1250 ticks; it goes back with 167 left (the workers' 500 at
    // their 0.1 m/s, covered at 0.3 m/s).
    let (mut c, d) = courier_by_a_station();
    let at = |tick: u64, pos: [f64; 2], energy: f64| Sensors { energy_ticks: energy, ..sensors(tick, pos) };
    let a = c.step(&at(2, [2.0, 0.5], 500.0), d.source(0).inbox());
    assert!(c.heading_to_station(), "a new row: to the station");
    assert_eq!(a.trip, Some(Trip { kind: TripKind::Station, goal: [0.5, 0.5] }), "a trip to it");
    let a = c.step(&at(3, [1.9, 0.5], 168.0), Inbox::EMPTY);
    assert!(c.heading_to_station() && a.status == Status::Relaying, "168 left: on its way still");
    // 167 left: the trip to the station is given up for the battery, and it goes home.
    let a = c.step(&at(4, [1.8, 0.5], 167.0), Inbox::EMPTY);
    assert!(!c.heading_to_station());
    assert_eq!((a.status, a.abandon), (Status::Returning, Some(crate::world::Abandon::Redirected)));
    assert_eq!(a.trip, Some(Trip { kind: TripKind::Charger, goal: [0.2, 0.2] }));
    // Not yet inside: 0.5 m and 0.2 m from the centre of a charger of radius 0.2 m (a
    // centimetre inside its edge counts).
    for (t, pos) in [(5, [0.7, 0.2]), (6, [0.4, 0.2])] {
        assert_eq!(c.step(&at(t, pos, 160.0), Inbox::EMPTY).status, Status::Returning, "{pos:?}");
    }
    // At the charger: it charges, standing, until the battery is full.
    let a = c.step(&at(7, [0.385, 0.2], 150.0), Inbox::EMPTY);
    assert_eq!((a.status, a.wheels_rad_s, a.trip), (Status::Charging, [0.0, 0.0], None));
    let a = c.step(&at(8, [0.25, 0.2], 1249.0), Inbox::EMPTY);
    assert_eq!(a.status, Status::Charging);
    let a = c.step(&at(9, [0.25, 0.2], 1250.0), Inbox::EMPTY);
    assert_eq!(a.status, Status::Relaying, "full: roaming again");
    let a = c.step(&at(10, [0.25, 0.2], 1249.0), Inbox::EMPTY);
    assert_ne!(a.wheels_rad_s, [0.0, 0.0]);
    // With an unlimited battery it never goes home.
    let sc = scenario(&format!(
        "{ONE_SPOT}\n[couriers]\ncount = 1\nbattery_ticks = \"unlimited\"\n[[stations]]\ncenter_m = [0.5, 0.5]\nrange_m = 1.0\nmethods = [\"decentralized\"]\n"
    ));
    let mut c = Courier::new(CourierParams::new(&sc, Method::DECENTRALIZED, 1), Rng::stream(1, 2, 3));
    assert_eq!(c.step(&at(1, [2.0, 0.5], f64::INFINITY), Inbox::EMPTY).status, Status::Relaying);
}
