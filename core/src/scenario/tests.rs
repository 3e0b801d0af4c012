use super::*;

const BASE: &str = r#"
[framework]
seed = 1
[arena]
width_m = 3.0
height_m = 3.0
[[obstacles]]
center_m = [1.5, 1.5]
size_m = [0.2, 0.2]
[[spots]]
center_m = [0.5, 0.5]
size_m = 0.3
color = "green"
[[spots]]
center_m = [2.5, 2.5]
size_m = 0.3
color = "black"
[workers]
count = 10
[couriers]
count = 3
[[stations]]
center_m = [1.0, 1.0]
range_m = 1.0
methods = ["decentralized"]
[radio]
worker_range_m = 0.5
"#;

fn err(text: &str) -> ScenarioError {
    match Scenario::from_toml(text, "bad.toml") {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e,
    }
}

fn replaced(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "test bug: `{from}` not in BASE");
    BASE.replacen(from, to, 1)
}

#[test]
fn base_is_valid_with_defaults_filled_in() {
    let sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    assert_eq!(sc.workers.foraging_threshold_ticks, 250);
    assert_eq!(sc.method.hop_category_width, 5);
    assert_eq!(sc.method.redraw_period_ticks, 100);
    assert_eq!(sc.spots[1].id, 1);
    assert_eq!(sc.stations[0].id, 1);
    assert_eq!(sc.chargers.len(), 1, "a default nest is added");
    assert_eq!(sc.stations_for(Method::DECENTRALIZED).count(), 1);
    assert_eq!(sc.stations_for(Method::CENTRALIZED).count(), 0);
    assert_eq!(sc.couriers_for(Method::STATIC), 0);
}

#[test]
fn e5_first_half_green() {
    let sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    let greens: Vec<u16> = (1..=10).filter(|&i| sc.initial_color(i) == Color::Green).collect();
    assert_eq!(greens, vec![1, 2, 3, 4, 5]);
}

#[test]
fn e5_random_colors_are_seeded_and_mixed() {
    let sc = Scenario::from_toml(&BASE.replace("count = 10", "count = 200\ncolor_rule = \"random\""), "r.toml")
        .expect("valid");
    let greens = (1..=200).filter(|&i| sc.initial_color(i) == Color::Green).count();
    assert!((70..=130).contains(&greens), "{greens} of 200 green");
    let again = (1..=200).filter(|&i| sc.initial_color(i) == Color::Green).count();
    assert_eq!(greens, again);
}

#[test]
fn e2_capacity_is_area_over_300_cm2() {
    assert_eq!(capacity_of_area(0.09), 3);
    assert_eq!(capacity_of_area(0.3 * 0.6), 6);
    assert_eq!(capacity_of_area(0.001), 1);
}

#[test]
fn e2_capacity_rounds_to_the_nearest_worker() {
    // Not multiples of 300 cm^2: 1.67 places make 2, 3.5 make 4 (half away from zero), 1.33 one.
    assert_eq!(capacity_of_area(0.05), 2);
    assert_eq!(capacity_of_area(0.3 * 0.35), 4);
    assert_eq!(capacity_of_area(0.2 * 0.2), 1);
    assert_eq!(capacity_of_area(0.25 * 0.25), 2, "625 cm^2: 2.08");
    assert_eq!(capacity_of_area(f64::NAN), 1);
    assert_eq!(capacity_of_area(1e9), 1000);
    // Through a scenario file: a 0.35 m spot (1225 cm^2, 4.08) holds 4.
    let sc =
        Scenario::from_toml(&replaced("size_m = 0.3\ncolor = \"black\"", "size_m = 0.35\ncolor = \"black\""), "c.toml")
            .expect("valid");
    assert_eq!(Scenario::capacity(sc.spots[1].rect.area()), 4);
}

#[test]
fn the_values_of_ours_have_their_defaults_and_are_checked() {
    let sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    assert_eq!(sc.workers.work_ticks, defaults::WORK_TICKS);
    // PAPER W3: the battery is the three parts of a trip, added.
    let w = &sc.workers;
    assert_eq!(
        Workers { foraging_threshold_ticks: 100, work_ticks: 50, return_ticks: 30, ..w.clone() }.battery_ticks(),
        180.0
    );
    assert_eq!(sc.workers.recharge_per_tick, defaults::RECHARGE_PER_TICK);
    assert_eq!(sc.workers.survey_max_ticks, defaults::SURVEY_MAX_TICKS);
    assert_eq!(sc.method.retry_wait_ticks, defaults::RETRY_WAIT_TICKS);
    assert_eq!(sc.method.trip_deadline, TripDeadline { factor: 3.0, slack_s: 60.0 });
    assert!(sc.method.courier_visit_stagger);
    assert!(!sc.stations[0].omniscient, "X4: a station hears what reaches it, unless named omniscient");
    assert_eq!(sc.stations[0].hears_from(0.5), 0.5, "X4: as far as the sender transmits");
    let omni =
        Scenario::from_toml(&replaced("range_m = 1.0", "range_m = 1.0\nomniscient = true"), "o.toml").expect("valid");
    assert!(omni.stations[0].omniscient);
    assert_eq!(omni.stations[0].hears_from(0.5), f64::INFINITY, "K1: it hears the whole arena");
    // The receive range of the release before is refused, with what to write instead.
    let e = err(&replaced("range_m = 1.0", "range_m = 1.0\nreceive_range_m = 1.0"));
    assert_eq!(e.field, "stations[0].receive_range_m", "{e}");
    assert!(e.reason.contains("omniscient = true") && e.reason.contains("X4"), "{e}");
    // Couriers' battery (ours): by default a worker's, and back with the same way home left.
    assert_eq!(sc.couriers.battery_ticks, sc.workers.battery_ticks());
    assert_eq!(sc.couriers.return_ticks, (500.0_f64 * 0.1 / 0.3).ceil());
    let courier = |extra: &str| replaced("count = 3", &format!("count = 3\n{extra}"));
    let sc2 = Scenario::from_toml(&courier("battery_ticks = \"unlimited\""), "u.toml").expect("valid");
    assert_eq!(sc2.couriers.battery_ticks, f64::INFINITY);
    let sc3 = Scenario::from_toml(&courier("battery_ticks = 400\nreturn_ticks = 50"), "b.toml").expect("valid");
    assert_eq!((sc3.couriers.battery_ticks, sc3.couriers.return_ticks), (400.0, 50.0));
    for bad in [
        "battery_ticks = 0",
        "battery_ticks = -5",
        "battery_ticks = 2.5",
        "battery_ticks = \"lots\"",
        "battery_ticks = 100\nreturn_ticks = 100",
        "return_ticks = 0",
    ] {
        let e = err(&courier(bad));
        assert!(e.field.starts_with("couriers."), "{bad}: {e}");
        assert!(!e.reason.contains("untagged"), "a reason a user can read: {e}");
    }
    assert!(err(&courier("battery_ticks = 2.5")).reason.contains("\"unlimited\""));
    // A battery of no ticks is refused for what it is, not for the return part it leaves.
    for bad in ["battery_ticks = 0", "battery_ticks = -5"] {
        assert_eq!(err(&courier(bad)).field, "couriers.battery_ticks", "{bad}");
    }
    for (from, to, field) in [
        ("count = 10", "count = 10\nrecharge_per_tick = 0.0", "workers.recharge_per_tick"),
        ("count = 10", "count = 10\nsurvey_max_ticks = 0", "workers.survey_max_ticks"),
        ("range_m = 1.0", "range_m = 1.0\nomniscient = 1", "stations[0].omniscient"),
        ("worker_range_m = 0.5", "worker_range_m = 0.5\nloss_probability = 1.5", "radio.loss_probability"),
        ("worker_range_m = 0.5", "worker_range_m = 0.5\nloss_probability = -0.1", "radio.loss_probability"),
        ("worker_range_m = 0.5", "worker_range_m = 0.5\nloss_probability = nan", "radio.loss_probability"),
    ] {
        let e = err(&replaced(from, to));
        assert_eq!(e.field, field, "{e}");
    }
    let method = |extra: &str| format!("{BASE}[method]\n{extra}\n");
    for (extra, field) in [
        ("retry_wait_ticks = 0", "method.retry_wait_ticks"),
        ("trip_deadline_factor = 0.0", "method.trip_deadline_factor"),
        ("trip_deadline_slack_s = -5.0", "method.trip_deadline_slack_s"),
    ] {
        assert_eq!(err(&method(extra)).field, field);
    }
    let ok = Scenario::from_toml(
        &method("trip_deadline_slack_s = 0.0\ncourier_visit_stagger = false\nretry_wait_ticks = 7"),
        "m.toml",
    )
    .expect("valid");
    assert_eq!(
        (ok.method.trip_deadline.slack_s, ok.method.courier_visit_stagger, ok.method.retry_wait_ticks),
        (0.0, false, 7)
    );
    let loss = Scenario::from_toml(
        &replaced("worker_range_m = 0.5", "worker_range_m = 0.5\nloss_probability = 1.0"),
        "l.toml",
    )
    .expect("1 is a probability");
    assert_eq!(loss.radio.loss_probability, 1.0);
}

#[test]
fn w7_the_trip_deadline_is_factor_times_the_straight_walk_plus_the_slack() {
    let d = TripDeadline { factor: 3.0, slack_s: 60.0 };
    // 1 m at 0.1 m/s with 0.25 s ticks: 40 ticks straight, 120 with the factor, + 240 of slack.
    assert_eq!(d.at(100, 1.0, 0.1, 0.25), 100 + 120 + 240);
    assert_eq!(TripDeadline { factor: 1.0, slack_s: 0.0 }.at(0, 1.0, 0.1, 0.25), 40);
    assert_eq!(d.at(u64::MAX - 1, 1.0, 0.1, 0.25), u64::MAX, "saturates");
    assert_eq!(d.at(5, f64::NAN, 0.1, 0.25), 5);
}

#[test]
fn methods_are_read_by_name_and_number_and_fault_specs_print_as_written() {
    for (i, m) in Method::all().enumerate() {
        assert_eq!(m.name().parse::<Method>(), Ok(m));
        assert_eq!((i + 1).to_string().parse::<Method>(), Ok(m));
        assert_eq!(m.to_string(), m.name());
    }
    assert!("6".parse::<Method>().is_err() && "Static".parse::<Method>().is_err());
    // One spelling for an agent: `worker:3`, as results, node names and logs write it; the old
    // `robot:3` is still read, and written the one way.
    let old: FaultSpec = "robot:3@400".parse().expect("the old spelling");
    assert_eq!(old.to_string(), "worker:3@400");
    assert_eq!("robot:3".parse::<AgentRef>().map(|a| a.to_string()), Ok("worker:3".to_string()));
    for spec in ["worker:3@400", "courier:1@300", "station:2@600", "random-worker:3@200..800"] {
        let f: FaultSpec = spec.parse().expect("a spec");
        assert_eq!(f.to_string(), spec);
    }
    assert_eq!("worker:3@4".parse::<FaultSpec>().map(|f| f.to_string()), Ok("worker:3@4".to_string()));
}

#[test]
fn random_failures_are_checked_and_drawn_over_their_whole_range() {
    let mut sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    assert!(sc.add_fault("random-worker:10@5").is_ok(), "all ten");
    assert!(sc.add_fault("random-worker:11@5").is_err(), "eleven of ten");
    // Two-tick ranges: both ends come up over the seeds, nothing outside them.
    let mut seen = std::collections::BTreeSet::new();
    for seed in 0..40 {
        let mut sc = Scenario::from_toml(BASE, "base.toml").expect("valid").with_overrides(Some(seed), None);
        sc.add_fault("random-worker:3@100..101").expect("spec");
        let f = sc.planned_faults(Method::STATIC);
        assert_eq!(f.len(), 3, "three distinct workers");
        seen.extend(f.iter().map(|x| x.tick));
    }
    assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![100, 101]);
    // A wide range: ten draws over 900 ticks stay inside it and reach past its middle (a draw
    // over only its first few ticks would not).
    let mut sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    sc.add_fault("random-worker:10@100..999").expect("spec");
    let ticks: Vec<u64> = sc.planned_faults(Method::STATIC).iter().map(|x| x.tick).collect();
    assert_eq!(ticks.len(), 10);
    assert!(ticks.iter().all(|t| (100..=999).contains(t)), "{ticks:?}");
    assert!(ticks.iter().any(|&t| t > 550), "{ticks:?}");
}

#[test]
fn start_cells_away_from_the_origin_and_an_arena_too_narrow_for_a_robot() {
    // The lattice follows the arena's origin: the same shapes shifted with it give the same
    // cells shifted.
    let robot = RobotBody {
        radius_m: 0.037,
        wheel_radius_m: 0.02,
        axle_m: 0.05,
        max_wheel_speed_rad_s: 6.0,
        proximity_range_m: 0.06,
    };
    let shift = Vec2::new(1.3, 0.7);
    let arena = Rect { min: Vec2::zeros(), max: Vec2::new(1.0, 0.8) };
    let obstacle = Rect::from_center(Vec2::new(0.5, 0.4), Vec2::new(0.2, 0.1));
    let spot =
        SpotDef { id: 0, rect: Rect::from_center(Vec2::new(0.2, 0.6), Vec2::new(0.15, 0.15)), color: Color::Green };
    let charger = Charger { center: Vec2::new(0.85, 0.15), radius_m: 0.1 };
    let here = start_cells(&arena, &robot, &[obstacle], std::slice::from_ref(&spot), std::slice::from_ref(&charger));
    let moved = |r: Rect| Rect { min: r.min + shift, max: r.max + shift };
    let there = start_cells(
        &moved(arena),
        &robot,
        &[moved(obstacle)],
        &[SpotDef { rect: moved(spot.rect), ..spot.clone() }],
        &[Charger { center: charger.center + shift, ..charger.clone() }],
    );
    assert!(!here.is_empty() && here.len() < 80, "{} cells", here.len());
    let back: Vec<Vec2> = there.iter().map(|p| p - shift).collect();
    assert_eq!(back.len(), here.len());
    for (a, b) in here.iter().zip(&back) {
        assert!((a - b).norm() < 1e-9, "{a} vs {b}");
    }
    // An arena narrower than a robot has no start cell, and is refused without a panic.
    let narrow = Rect { min: Vec2::zeros(), max: Vec2::new(0.05, 3.0) };
    let tiny =
        SpotDef { id: 0, rect: Rect::from_center(Vec2::new(0.025, 1.0), Vec2::new(0.04, 0.04)), color: Color::Green };
    assert!(start_cells(&narrow, &robot, &[], std::slice::from_ref(&tiny), &[]).is_empty());
    let e = err(
        "[framework]\n[arena]\nwidth_m = 0.05\nheight_m = 3.0\n[[spots]]\ncenter_m = [0.025, 1.0]\nsize_m = 0.04\ncolor = \"green\"\n[workers]\ncount = 1\n",
    );
    assert_eq!(e.field, "workers.count", "{e}");
}

#[test]
fn unknown_field_is_named() {
    let e = err(&replaced("seed = 1", "seed = 1\nsede = 2"));
    assert_eq!(e.file, "bad.toml");
    assert!(e.field.contains("framework"), "{e}");
    assert!(e.reason.contains("unknown field `sede`"), "{e}");
}

#[test]
fn wrong_type_is_named_with_its_path() {
    let e = err(&replaced("count = 10", "count = \"ten\""));
    assert_eq!(e.field, "workers.count", "{e}");
    let e = err(&replaced("size_m = 0.3\ncolor = \"black\"", "size_m = 0.3\ncolor = \"purple\""));
    assert_eq!(e.field, "spots[1].color", "{e}");
}

#[test]
fn negative_and_zero_sizes_are_refused() {
    let e = err(&replaced("width_m = 3.0", "width_m = -3.0"));
    assert_eq!(e.field, "arena.width_m");
    let e = err(&replaced("size_m = 0.3\ncolor = \"black\"", "size_m = 0.0\ncolor = \"black\""));
    assert_eq!(e.field, "spots[1].size_m");
    let e = err(&replaced("size_m = [0.2, 0.2]", "size_m = [0.2, -1.0]"));
    assert_eq!(e.field, "obstacles[0].size_m");
    let e = err(&replaced("count = 10", "count = 0"));
    assert_eq!(e.field, "workers.count");
}

#[test]
fn spot_outside_the_arena_is_refused() {
    let e = err(&replaced("center_m = [2.5, 2.5]", "center_m = [2.9, 2.5]"));
    assert_eq!(e.field, "spots[1]");
    assert!(e.reason.contains("not inside the arena"), "{e}");
}

#[test]
fn obstacle_outside_the_arena_is_refused() {
    let e = err(&replaced("center_m = [1.5, 1.5]", "center_m = [3.05, 1.5]"));
    assert_eq!(e.field, "obstacles[0]");
}

#[test]
fn overlapping_spots_are_refused() {
    let e = err(&replaced("center_m = [2.5, 2.5]", "center_m = [0.7, 0.6]"));
    assert_eq!(e.field, "spots[1]");
    assert!(e.reason.contains("overlaps spots[0]"), "{e}");
}

#[test]
fn spot_over_an_obstacle_is_refused() {
    let e = err(&replaced("center_m = [2.5, 2.5]", "center_m = [1.6, 1.6]"));
    assert_eq!(e.field, "spots[1]");
    assert!(e.reason.contains("overlaps obstacles[0]"), "{e}");
}

#[test]
fn more_robots_than_free_space_is_refused() {
    let e = err(&replaced("count = 10", "count = 2000"));
    assert_eq!(e.field, "workers.count");
    assert!(e.reason.contains("do not fit"), "{e}");
}

#[test]
fn station_out_of_the_arena_is_refused() {
    let e = err(&replaced("center_m = [1.0, 1.0]", "center_m = [1.0, 4.0]"));
    assert_eq!(e.field, "stations[0].center_m");
    assert!(e.reason.contains("outside the arena"), "{e}");
}

#[test]
fn radio_range_must_be_positive() {
    let e = err(&replaced("worker_range_m = 0.5", "worker_range_m = 0.0"));
    assert_eq!(e.field, "radio.worker_range_m");
    let e = err(&replaced("range_m = 1.0", "range_m = -2.0"));
    assert_eq!(e.field, "stations[0].range_m");
}

#[test]
fn stations_only_in_chapar_methods() {
    let e = err(&replaced("methods = [\"decentralized\"]", "methods = [\"static\"]"));
    assert_eq!(e.field, "stations[0].methods");
}

#[test]
fn an_agent_is_in_the_scenario_when_its_role_has_that_many() {
    // BASE: 10 workers, 3 couriers, station 1.
    let sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    let a = |role, id| sc.has_agent(AgentRef { role, id });
    assert!(a(Role::Worker, 1) && a(Role::Worker, 10) && a(Role::Courier, 3) && a(Role::Station, 1));
    assert!(!a(Role::Worker, 0) && !a(Role::Worker, 11) && !a(Role::Courier, 4) && !a(Role::Station, 2));
}

#[test]
fn worker_faster_than_the_motors_is_refused() {
    let e = err(&replaced("count = 10", "count = 10\nspeed_mps = 0.5"));
    assert_eq!(e.field, "workers.speed_mps");
    // Exactly the top speed (max_wheel_speed_rad_s x wheel_radius_m) is allowed.
    let top = 6.1 * 0.0205;
    let text = replaced("count = 10", &format!("count = 10\nspeed_mps = {top}"))
        .replace("[workers]", "[robot]\nmax_wheel_speed_rad_s = 6.1\nwheel_radius_m = 0.0205\n[workers]");
    assert!(Scenario::from_toml(&text, "t.toml").is_ok(), "{top} m/s");
}

#[test]
fn a_radio_payload_limit_over_a_mebibyte_is_refused() {
    let with = |n: u64| Scenario::from_toml(&format!("{BASE}max_payload_bytes = {n}\n"), "t.toml");
    assert!(with(1 << 20).is_ok());
    for n in [(1 << 20) + 1, 1 << 22] {
        assert_eq!(with(n).expect_err("too big").field, "radio.max_payload_bytes", "{n}");
    }
}

#[test]
fn fault_targets_are_checked() {
    let e = err(&format!("{BASE}\n[[faults]]\ntarget = \"worker:11\"\ntick = 5\n"));
    assert_eq!(e.field, "faults[0].target");
    let e = err(&format!("{BASE}\n[[faults]]\ntarget = \"drone:1\"\ntick = 5\n"));
    assert!(e.reason.contains("unknown role"), "{e}");
    let ok = Scenario::from_toml(&format!("{BASE}\n[[faults]]\ntarget = \"station:1\"\ntick = 5\n"), "f.toml")
        .expect("valid");
    assert_eq!(ok.faults.len(), 1);
}

#[test]
fn syntax_error_gives_line_and_column() {
    let e = err("[framework]\nseed = 1\n[arena\nwidth_m = 3.0\n");
    assert!(e.field.starts_with("line 3"), "{e}");
    // Lines and columns count from 1, a column in characters.
    assert_eq!(super::line_col("ab\ncde", 0), (1, 1));
    assert_eq!(super::line_col("ab\ncde", 4), (2, 2));
    assert_eq!(super::line_col("ab\nçde", 5), (2, 2), "a character of two bytes is one column");
}

#[test]
fn missing_section_is_named() {
    let e = err("[framework]\nseed = 1\n");
    assert!(e.reason.contains("missing field"), "{e}");
}

#[test]
fn a_swarm_that_fills_every_start_cell_fits_one_more_does_not() {
    let text = |n: usize| format!("[framework]\n[arena]\nwidth_m = 0.5\nheight_m = 0.5\n[workers]\ncount = {n}\n");
    let cells = Scenario::from_toml(&text(1), "one.toml").expect("valid").start_cells().len();
    assert!(cells > 1, "{cells} cells");
    assert_eq!(Scenario::from_toml(&text(cells), "full.toml").expect("every cell taken").workers.count as usize, cells);
    assert_eq!(err(&text(cells + 1)).field, "workers.count");
}

#[test]
fn shipped_paper_scenarios_are_valid() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("scenarios/paper exists") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let sc = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(sc.workers.count, 10, "{}", path.display());
            assert_eq!(sc.spots.len(), 6, "{}", path.display());
            assert!(!sc.obstacles.is_empty(), "PAPER E1: obstacles in {}", path.display());
            n += 1;
        }
    }
    assert_eq!(n, 5);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]
    /// Any text at all gives Ok or a ScenarioError, never a panic.
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,400}") {
        let _ = Scenario::from_toml(&text, "fuzz.toml");
    }

    /// Mutations of a valid file (a byte replaced) never panic either.
    #[test]
    fn mutated_scenario_never_panics(pos in 0usize..BASE.len(), byte in proptest::prelude::any::<u8>()) {
        let mut bytes = BASE.as_bytes().to_vec();
        bytes[pos] = byte;
        if let Ok(text) = String::from_utf8(bytes) {
            let _ = Scenario::from_toml(&text, "fuzz.toml");
        }
    }
}

/// The start lattice with every shape tested at every cell: the reference for the fast version.
fn start_cells_by_brute_force(sc: &Scenario) -> Vec<Vec2> {
    let cell = 2.0 * sc.robot.radius_m + START_GAP_M;
    let clearance = sc.robot.radius_m + START_GAP_M / 2.0;
    let size = sc.arena.size();
    let (cols, rows) = ((size.x / cell).floor() as usize, (size.y / cell).floor() as usize);
    let mut out = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            let p = sc.arena.min + Vec2::new((c as f64 + 0.5) * cell, (r as f64 + 0.5) * cell);
            let inside = p.x - clearance >= sc.arena.min.x
                && p.x + clearance <= sc.arena.max.x
                && p.y - clearance >= sc.arena.min.y
                && p.y + clearance <= sc.arena.max.y;
            if inside
                && !sc.obstacles.iter().any(|o| o.overlaps_disc(p, clearance))
                && !sc.spots.iter().any(|s| s.rect.overlaps_disc(p, clearance))
                && !sc.chargers.iter().any(|ch| (ch.center - p).norm() < ch.radius_m + clearance)
            {
                out.push(p);
            }
        }
    }
    out
}

#[test]
fn e7_start_cells_are_the_free_lattice_cells() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper");
    let mut checked = 0;
    for entry in std::fs::read_dir(dir).expect("paper scenarios").flatten() {
        let sc = Scenario::load(&entry.path()).expect("loads");
        let cells = sc.start_cells();
        assert!(!cells.is_empty());
        assert_eq!(cells, start_cells_by_brute_force(&sc), "{}", entry.path().display());
        checked += 1;
    }
    assert!(checked >= 5);
    // Shapes on the walls and in corners, a charger, an off-lattice arena origin.
    let text = replaced("[arena]\nwidth_m = 3.0\nheight_m = 3.0", "[arena]\nwidth_m = 2.93\nheight_m = 3.07")
        + "[[obstacles]]\ncenter_m = [0.05, 1.0]\nsize_m = [0.1, 0.9]\n[[obstacles]]\ncenter_m = [2.9, 3.0]\nsize_m = [0.05, 0.05]\n[[chargers]]\ncenter_m = [2.0, 0.4]\nradius_m = 0.13\n";
    let sc = Scenario::from_toml(&text, "t.toml").expect("valid");
    assert_eq!(sc.start_cells(), start_cells_by_brute_force(&sc));
    // A shape on the bottom wall and another higher up in the same columns: each blocks its
    // own cells (a cell already blocked is skipped, by its own index).
    let text = BASE.to_string()
        + "[[obstacles]]\ncenter_m = [2.0, 0.05]\nsize_m = [0.4, 0.1]\n[[spots]]\ncenter_m = [2.0, 1.2]\nsize_m = 0.3\ncolor = \"green\"\n";
    let sc = Scenario::from_toml(&text, "t.toml").expect("valid");
    assert_eq!(sc.start_cells(), start_cells_by_brute_force(&sc));
}

#[test]
fn a_failure_that_would_hit_nobody_is_an_error_naming_where_it_was_given() {
    // BASE has 10 workers, 3 couriers and station 1 (decentralized only); 1000 ticks.
    let mut sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    sc.add_fault("station:1@100").expect("station 1 exists");
    assert_eq!(sc.check_faults_for(Method::DECENTRALIZED), Ok(()));
    let e = sc.check_faults_for(Method::STATIC).expect_err("no stations in method 1");
    assert!(e.starts_with("--kill station:1@100 (station:1@100): there are no stations under static"), "{e}");
    let e = sc.check_faults_for(Method::CENTRALIZED).expect_err("station 1 is not the central one");
    assert!(e.contains("there are no stations under centralized"), "{e}");
    let mut sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    sc.add_fault("courier:2@10").expect("courier 2 exists");
    assert!(sc.check_faults_for(Method::DYNAMIC).expect_err("no couriers").contains("no couriers under dynamic"));
    let mut sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    sc.add_fault("worker:3@1000").expect("robot 3 exists");
    let e = sc.check_faults_for(Method::STATIC).expect_err("past the end");
    assert!(e.contains("tick 1000 is past the run's end (ticks 0..999"), "{e}");
    let mut sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    sc.add_fault("random-worker:3@900..1200").expect("a range");
    assert!(sc.check_faults_for(Method::STATIC).expect_err("past the end").contains("tick 1200"));
    // A range that ends on the run's last tick hits workers, and so does a kill there.
    let mut sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    sc.add_fault("random-worker:3@900..999").expect("a range");
    sc.add_fault("worker:3@999").expect("robot 3 exists");
    assert_eq!(sc.check_faults_for(Method::STATIC), Ok(()));
    // The user's own word for a worker, in every message.
    let e = Scenario::from_toml(BASE, "base.toml").expect("valid").add_fault("worker:99@100").expect_err("no robot 99");
    assert!(e.contains("there is no worker:99"), "{e}");
    // In the file: the entry's place and a tick past the file's own run length.
    let e = err(&format!("{BASE}\n[[faults]]\ntarget = \"worker:2\"\ntick = 1000\n"));
    assert_eq!(e.field, "faults[0]");
    assert!(e.reason.contains("past the run's end"), "{e}");
    let file = Scenario::from_toml(&format!("{BASE}\n[[faults]]\ntarget = \"station:1\"\ntick = 5\n"), "f.toml")
        .expect("valid: station 1 exists in some method");
    let e = file.check_faults_for(Method::STATIC).expect_err("but not in method 1");
    assert!(e.starts_with("faults[0] (station:1@5)"), "{e}");
}

#[test]
fn limits_of_the_arena_the_nest_and_the_swarm() {
    // Sides up to 200 m, each checked on its own.
    let e = err(&replaced("width_m = 3.0", "width_m = 201.0"));
    assert_eq!(e.field, "arena", "{e}");
    let e = err(&replaced("height_m = 3.0", "height_m = 201.0"));
    assert_eq!(e.field, "arena", "{e}");
    // Ten thousand couriers fit in a 200 m arena; one more is refused.
    let big = |n: u32| {
        format!(
            "[framework]\n[arena]\nwidth_m = 200.0\nheight_m = 200.0\n[workers]\ncount = 1\n[couriers]\ncount = {n}\n"
        )
    };
    let sc = Scenario::from_toml(&big(10_000), "big.toml").expect("at the limit");
    assert_eq!(sc.couriers.count, 10_000);
    assert_eq!(err(&big(10_001)).field, "couriers.count");
    // Without a [[chargers]] entry the nest is a corner disc of 0.2 m, smaller in a small arena.
    let small = "[framework]\n[arena]\nwidth_m = 0.6\nheight_m = 0.8\n[workers]\ncount = 1\n";
    let sc = Scenario::from_toml(small, "small.toml").expect("valid");
    assert_eq!(sc.chargers.len(), 1);
    assert_eq!(
        (sc.chargers[0].radius_m, sc.chargers[0].center),
        (0.15, Vec2::new(0.15, 0.15)),
        "a quarter of the width"
    );
    // ... or a quarter of the height, when that is the shorter side.
    let flat = "[framework]\n[arena]\nwidth_m = 0.8\nheight_m = 0.6\n[workers]\ncount = 1\n";
    let sc = Scenario::from_toml(flat, "flat.toml").expect("valid");
    assert_eq!(
        (sc.chargers[0].radius_m, sc.chargers[0].center),
        (0.15, Vec2::new(0.15, 0.15)),
        "a quarter of the height"
    );
    let sc = Scenario::from_toml(BASE, "base.toml").expect("valid");
    assert_eq!(sc.chargers[0].radius_m, 0.2);
    // Ten thousand workers, and a thousand physics substeps, are the most accepted.
    let workers = |n: u32| format!("[framework]\n[arena]\nwidth_m = 200.0\nheight_m = 200.0\n[workers]\ncount = {n}\n");
    assert_eq!(Scenario::from_toml(&workers(10_000), "w.toml").expect("at the limit").workers.count, 10_000);
    assert_eq!(err(&workers(10_001)).field, "workers.count");
    let substeps = |n: u32| replaced("seed = 1", &format!("seed = 1\nphysics_substeps = {n}"));
    let sc = Scenario::from_toml(&substeps(1000), "s.toml").expect("at the limit");
    assert_eq!(sc.framework.physics_substeps, 1000);
    assert_eq!(err(&substeps(1001)).field, "framework.physics_substeps");
    // A random-worker failure in the file takes a tick range.
    let sc = Scenario::from_toml(
        &format!("{BASE}\n[[faults]]\ntarget = \"random-worker:2\"\ntick_range = [10, 20]\n"),
        "f.toml",
    )
    .expect("valid");
    assert_eq!(sc.faults, vec![FaultSpec::RandomWorkers { count: 2, from_tick: 10, to_tick: 20 }]);
    let e = err(&format!("{BASE}\n[[faults]]\ntarget = \"worker:2\"\ntick_range = [10, 20]\n"));
    assert_eq!(e.field, "faults[0]", "a range is for random workers only: {e}");
}

#[test]
fn a_controller_is_resolved_beside_the_scenario_and_must_exist() {
    let dir = std::env::temp_dir().join(format!("chapar-controller-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let text = |c: &str| {
        format!(
            "[framework]\nseed = 1\n[arena]\nwidth_m = 2.0\nheight_m = 2.0\n[workers]\ncount = 2\ncontroller = {c:?}\n[couriers]\ncount = 1\n"
        )
    };
    let file = dir.join("s.toml");
    std::fs::write(dir.join("agent"), "#!/bin/sh\n").expect("agent");
    std::fs::write(&file, text("agent")).expect("write");
    // A file nobody may run is refused with its field; made executable, it loads.
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(dir.join("agent"), std::fs::Permissions::from_mode(0o644)).expect("chmod");
    let e = Scenario::load(&file).expect_err("not executable");
    assert!(e.field == "workers.controller" && e.reason.contains("not executable"), "{e}");
    std::fs::set_permissions(dir.join("agent"), std::fs::Permissions::from_mode(0o755)).expect("chmod");
    let sc = Scenario::load(&file).expect("loads");
    assert_eq!(sc.workers.controller.as_deref(), Some(dir.join("agent").as_path()), "relative to the file");
    assert_eq!(sc.couriers.controller, None, "ours by default");
    std::fs::write(&file, text("missing")).expect("write");
    let e = Scenario::load(&file).expect_err("no such program");
    assert_eq!(e.field, "workers.controller");
    assert!(e.reason.contains("no such program") && e.reason.contains("missing"), "{e}");
    let abs = dir.join("agent").display().to_string();
    std::fs::write(&file, text(&abs)).expect("write");
    assert_eq!(
        Scenario::load(&file).expect("absolute").workers.controller.as_deref(),
        Some(dir.join("agent").as_path())
    );
    // Parsed without a file, the path is kept as written; an empty one is refused.
    let sc = Scenario::from_toml(&text("agent"), "t.toml").expect("parses");
    assert_eq!(sc.workers.controller.as_deref(), Some(std::path::Path::new("agent")));
    let e = Scenario::from_toml(&text(" "), "t.toml").expect_err("empty");
    assert!(e.field == "workers.controller" && e.reason.contains("is empty"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
