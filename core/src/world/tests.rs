use super::*;
use crate::runner::Simulation;

fn scenario(extra: &str) -> Arc<Scenario> {
    let text = format!(
        r#"
[framework]
seed = 3
control_period_ms = 100
physics_substeps = 4
[arena]
width_m = 3.0
height_m = 3.0
[workers]
count = 1
{extra}
"#
    );
    Arc::new(Scenario::from_toml(&text, "test.toml").expect("valid test scenario"))
}

fn place(world: &mut World, i: usize, x: f64, y: f64, heading: f64) {
    world.place(i, Vec2::new(x, y), heading);
}

fn drive(world: &mut World, wheels: [f64; 2], ticks: u64) {
    let mut d = Delivery::default();
    let actions = vec![Action { wheels_rad_s: wheels, ..Action::default() }; world.agents().len()];
    for _ in 0..ticks {
        world.step(&actions, &mut d);
    }
}

#[test]
fn straight_run_covers_v_times_t() {
    let sc = scenario("");
    let mut w = World::new(sc.clone(), Method::STATIC);
    place(&mut w, 0, 0.5, 1.5, 0.0);
    let wheel = 4.0;
    drive(&mut w, [wheel, wheel], 40);
    let expected = wheel * sc.robot.wheel_radius_m * 40.0 * sc.framework.control_period_s;
    let got = w.bodies()[0].pos.x - 0.5;
    assert!((got - expected).abs() / expected < 0.01, "moved {got}, expected {expected}");
    assert!((w.bodies()[0].pos.y - 1.5).abs() < 1e-9);
    assert_eq!(w.counters().collisions, 0);
}

#[test]
fn turning_on_the_spot_keeps_position() {
    let sc = scenario("");
    let mut w = World::new(sc.clone(), Method::STATIC);
    place(&mut w, 0, 1.5, 1.5, 0.0);
    let wheel = 1.0;
    drive(&mut w, [-wheel, wheel], 5);
    let b = w.bodies()[0];
    assert!((b.pos - Vec2::new(1.5, 1.5)).norm() < 1e-9);
    let expected = 2.0 * sc.robot.wheel_radius_m * wheel / sc.robot.axle_m * 5.0 * sc.framework.control_period_s;
    assert!((b.heading - expected).abs() < 1e-9, "heading {} vs {expected}", b.heading);
}

#[test]
fn wheel_speed_is_clamped_to_the_robot_limit() {
    let sc = scenario("");
    let mut w = World::new(sc.clone(), Method::STATIC);
    place(&mut w, 0, 0.5, 1.5, 0.0);
    drive(&mut w, [100.0, 100.0], 10);
    let max_d = sc.robot.max_wheel_speed_rad_s * sc.robot.wheel_radius_m * 10.0 * sc.framework.control_period_s;
    assert!((w.bodies()[0].pos.x - 0.5 - max_d).abs() < 1e-9);
}

#[test]
fn a_wall_stops_a_robot_without_overlap() {
    let sc = scenario("");
    let mut w = World::new(sc.clone(), Method::STATIC);
    place(&mut w, 0, 2.8, 1.5, 0.0);
    drive(&mut w, [6.0, 6.0], 50);
    let x = w.bodies()[0].pos.x;
    // It ends touching the wall: the last step is cut short where it would overlap (bisected
    // to a few micrometres), not dropped.
    assert!(x <= 3.0 - sc.robot.radius_m + 1e-12 && x > 3.0 - sc.robot.radius_m - 1e-5, "x = {x}");
    assert!(w.counters().collisions > 0);
}

#[test]
fn proximity_reading_matches_ray_distance_to_a_wall() {
    let sc = scenario("");
    let mut w = World::new(sc.clone(), Method::STATIC);
    let r = sc.robot.radius_m;
    // Facing the wall x = 0 from 3 cm away (edge to wall).
    place(&mut w, 0, r + 0.03, 1.5, std::f64::consts::PI);
    let mut s = Vec::new();
    w.sense_all(&mut s);
    for k in [0usize, 7] {
        let a = std::f64::consts::PI + PROXIMITY_ANGLES_RAD[k];
        let origin_x = r + 0.03 + r * a.cos();
        let expected = origin_x / a.cos().abs();
        assert!((s[0].proximity_m[k] - expected).abs() < 1e-9, "ps{k}: {} vs {expected}", s[0].proximity_m[k]);
    }
    // The sensors at the back see nothing within range.
    assert_eq!(s[0].proximity_m[3], sc.robot.proximity_range_m);
    assert_eq!(s[0].proximity_m[4], sc.robot.proximity_range_m);
}

#[test]
fn proximity_sees_obstacles_and_other_robots() {
    let sc = scenario("[[obstacles]]\ncenter_m = [2.0, 2.0]\nsize_m = [0.2, 0.2]\n[couriers]\ncount = 1\n");
    let mut w = World::new(sc.clone(), Method::DECENTRALIZED);
    let r = sc.robot.radius_m;
    place(&mut w, 0, 2.0 - 0.1 - r - 0.02, 2.0, 0.0); // 2 cm from the obstacle's face
    place(&mut w, 1, 0.5, 0.5, 0.0);
    let mut s = Vec::new();
    w.sense_all(&mut s);
    // ps0 and ps7 start on the body's edge at ±0.30 rad and travel to the face at x = 1.9.
    let c = 0.30_f64.cos();
    let expected = (r + 0.02 - r * c) / c;
    for k in [0, 7] {
        assert!((s[0].proximity_m[k] - expected).abs() < 1e-9, "ps{k} {} vs {expected}", s[0].proximity_m[k]);
    }
    // Now put the courier 3 cm in front of the worker.
    place(&mut w, 0, 1.0, 1.0, 0.0);
    place(&mut w, 1, 1.0 + 2.0 * r + 0.03, 1.0, 0.0);
    w.sense_all(&mut s);
    let front = s[0].proximity_m[0].min(s[0].proximity_m[7]);
    assert!(front > 0.03 && front < 0.045, "front {front}");
    // A robot 3 cm to the courier's left shows on ps5 (90° left) at exactly 3 cm.
    place(&mut w, 0, 2.5, 1.0 + 2.0 * r + 0.03, 0.0);
    place(&mut w, 1, 2.5, 1.0, 0.0);
    w.sense_all(&mut s);
    assert!((s[1].proximity_m[5] - 0.03).abs() < 1e-3, "ps5 {}", s[1].proximity_m[5]);
    assert_eq!(s[1].proximity_m[2], sc.robot.proximity_range_m, "nothing on the right");
}

#[test]
fn ground_sensor_sees_spot_color_only_inside() {
    let sc = scenario(
        "[[spots]]\ncenter_m = [1.0, 1.0]\nsize_m = 0.3\ncolor = \"green\"\n[[spots]]\ncenter_m = [2.0, 2.0]\nsize_m = 0.3\ncolor = \"black\"\n",
    );
    let mut w = World::new(sc, Method::STATIC);
    let mut s = Vec::new();
    for (x, y, want) in [
        (1.0, 1.0, Some(Color::Green)),
        (1.14, 0.86, Some(Color::Green)),
        (1.16, 1.0, None),
        (2.0, 2.1, Some(Color::Black)),
        (2.0, 2.16, None),
        (0.5, 2.5, None),
    ] {
        place(&mut w, 0, x, y, 0.0);
        w.sense_all(&mut s);
        assert_eq!(s[0].ground, want, "at ({x}, {y})");
    }
}

const CLUTTERED: &str = r#"
[framework]
seed = 11
[arena]
width_m = 2.0
height_m = 2.0
[[obstacles]]
center_m = [0.6, 0.6]
size_m = [0.3, 0.05]
[[obstacles]]
center_m = [1.4, 1.3]
size_m = [0.05, 0.5]
[[obstacles]]
center_m = [1.0, 1.7]
size_m = [0.4, 0.1]
[[obstacles]]
center_m = [0.4, 1.4]
size_m = [0.2, 0.2]
[workers]
count = 27
[couriers]
count = 3
"#;

#[test]
fn no_overlap_after_10000_random_ticks_of_30_robots() {
    let sc = Arc::new(Scenario::from_toml(CLUTTERED, "cluttered.toml").expect("valid"));
    let mut w = World::new(sc.clone(), Method::DECENTRALIZED);
    assert_eq!(w.agents().len(), 30);
    let mut rng = Rng::stream(5, 99, 0);
    let mut d = Delivery::default();
    let r = sc.robot.radius_m;
    let mut actions = vec![Action::default(); 30];
    for tick in 0..10_000 {
        if tick % 5 == 0 {
            for a in &mut actions {
                a.wheels_rad_s = [rng.range(-6.3, 6.3), rng.range(-6.3, 6.3)];
            }
        }
        w.step(&actions, &mut d);
        let b = w.bodies();
        for i in 0..b.len() {
            let p = b[i].pos;
            assert!(
                p.x >= r - 1e-12 && p.x <= 2.0 - r + 1e-12 && p.y >= r - 1e-12 && p.y <= 2.0 - r + 1e-12,
                "tick {tick}: robot {i} left the arena at {p:?}"
            );
            for o in &sc.obstacles {
                assert!(!o.overlaps_disc(p, r - 1e-9), "tick {tick}: robot {i} inside an obstacle at {p:?}");
            }
            for (j, other) in b.iter().enumerate().skip(i + 1) {
                let dist = (other.pos - p).norm();
                assert!(dist >= 2.0 * r - 1e-9, "tick {tick}: robots {i} and {j} overlap ({dist})");
            }
        }
    }
    assert!(w.counters().collisions > 0, "a cluttered arena must see collisions");
}

#[test]
fn arcs_are_integrated_exactly_as_the_formula_says_across_many_wraps_of_the_heading() {
    // The physics keeps the sine and cosine of the heading it turned to for the next sub-step;
    // the reference here takes them afresh every time: the same positions and headings, bit
    // for bit, through dozens of wraps past ±π, and after a robot is put somewhere else.
    let sc = scenario("");
    let mut w = World::new(sc.clone(), Method::STATIC);
    place(&mut w, 0, 1.5, 1.5, 3.0);
    let (r, axle) = (sc.robot.wheel_radius_m, sc.robot.axle_m);
    let dt = sc.framework.control_period_s / f64::from(sc.framework.physics_substeps);
    let (mut pos, mut heading, mut wraps) = (Vec2::new(1.5, 1.5), 3.0, 0);
    // (Within the battery's 1,250 ticks: a flat robot does not move.)
    for t in 0..1200u32 {
        if t == 700 {
            place(&mut w, 0, 1.2, 1.7, -3.1);
            (pos, heading) = (Vec2::new(1.2, 1.7), -3.1);
        }
        let wheels = if t % 50 < 40 { [0.5, 5.0] } else { [5.0, 4.0] };
        drive(&mut w, wheels, 1);
        for _ in 0..sc.framework.physics_substeps {
            let (v, om) = (r * (wheels[0] + wheels[1]) / 2.0, r * (wheels[1] - wheels[0]) / axle);
            let turned = heading + om * dt;
            pos += Vec2::new(v / om * (turned.sin() - heading.sin()), -v / om * (turned.cos() - heading.cos()));
            heading = wrap_angle(turned);
            wraps += usize::from(heading != turned);
        }
        let b = w.bodies()[0];
        assert_eq!((b.pos, b.heading.to_bits()), (pos, heading.to_bits()), "tick {t}");
    }
    assert_eq!(w.counters().collisions, 0, "the arcs stay clear of the walls");
    assert!(wraps > 20, "{wraps} wraps");
}

#[test]
fn the_physics_sees_a_robot_moved_after_the_sensing() {
    // The grid of the tick's sensing serves its physics too, unless a robot was put elsewhere
    // in between: then the moved robot is where the physics looks for it.
    let sc = scenario("[couriers]\ncount = 1\n");
    let mut w = World::new(sc.clone(), Method::DECENTRALIZED);
    place(&mut w, 0, 1.0, 1.5, 0.0);
    place(&mut w, 1, 2.5, 2.5, 0.0);
    let mut sensors = Vec::new();
    w.sense_all(&mut sensors);
    place(&mut w, 1, 1.0 + 2.0 * sc.robot.radius_m + 0.01, 1.5, 0.0);
    let actions = [Action { wheels_rad_s: [6.0, 6.0], ..Action::default() }, Action::default()];
    w.step(&actions, &mut Delivery::default());
    let b = w.bodies();
    assert!(
        (b[1].pos - b[0].pos).norm() >= 2.0 * sc.robot.radius_m - 1e-9,
        "no overlap: {:?} {:?}",
        b[0].pos,
        b[1].pos
    );
    assert!(w.counters().collisions > 0, "the robot in the way stopped it");
}

#[test]
fn a_failed_robot_stays_as_an_obstacle() {
    let sc = scenario("[couriers]\ncount = 1\n");
    let mut w = World::new(sc.clone(), Method::DECENTRALIZED);
    place(&mut w, 0, 1.0, 1.5, 0.0);
    place(&mut w, 1, 1.5, 1.5, 0.0);
    w.fail(1, true);
    let actions = vec![Action { wheels_rad_s: [6.0, 6.0], ..Action::default() }; 2];
    let mut d = Delivery::default();
    for _ in 0..60 {
        w.step(&actions, &mut d);
    }
    let b = w.bodies();
    assert_eq!(b[1].pos, Vec2::new(1.5, 1.5), "a failed robot never moves");
    assert!((b[1].pos - b[0].pos).norm() >= 2.0 * sc.robot.radius_m - 1e-9);
    assert!(b[0].pos.x > 1.3, "the live one drove up to it");
    assert!(matches!(
        w.drain_events().find(|e| matches!(e, Event::Failed { .. })),
        Some(Event::Failed { agent: 1, planned: true, .. })
    ));
}

#[test]
fn planned_fault_happens_at_its_tick() {
    let sc = scenario("[[faults]]\ntarget = \"worker:1\"\ntick = 7\n");
    let mut w = World::new(sc, Method::STATIC);
    drive(&mut w, [1.0, 1.0], 6);
    assert!(w.bodies()[0].alive);
    drive(&mut w, [1.0, 1.0], 2);
    assert!(!w.bodies()[0].alive);
}

#[test]
fn energy_drains_and_recharges_at_a_charger() {
    let sc = scenario("[[chargers]]\ncenter_m = [1.5, 1.5]\nradius_m = 0.2\n");
    let mut w = World::new(sc.clone(), Method::STATIC);
    let full = w.bodies()[0].energy_ticks;
    assert_eq!(full, sc.workers.battery_ticks(), "W3: foraging + working + return parts");
    drive(&mut w, [0.0, 0.0], 10);
    assert_eq!(w.bodies()[0].energy_ticks, full - 10.0);
    place(&mut w, 0, 1.5, 1.5, 0.0);
    let mut d = Delivery::default();
    w.step(&[Action { status: Status::Charging, ..Action::default() }], &mut d);
    assert_eq!(w.bodies()[0].energy_ticks, full - 10.0 + sc.workers.recharge_per_tick);
    // Announcing `Charging` away from a charger drains as usual.
    place(&mut w, 0, 0.5, 0.5, 0.0);
    w.step(&[Action { status: Status::Charging, ..Action::default() }], &mut d);
    assert_eq!(w.bodies()[0].energy_ticks, full - 11.0 + sc.workers.recharge_per_tick);
}

#[test]
fn w3_recharging_takes_time_at_a_rate_that_does_not_depend_on_the_battery() {
    // Two batteries of very different sizes gain the same per tick at a charger, and a full
    // battery is not overfilled.
    let mut gained = Vec::new();
    for work in [100, 100_000] {
        let sc = scenario(&format!(
            "work_ticks = {work}\nrecharge_per_tick = 2.5\n[[chargers]]\ncenter_m = [1.5, 1.5]\nradius_m = 0.2\n"
        ));
        let mut w = World::new(sc.clone(), Method::STATIC);
        drive(&mut w, [0.0, 0.0], 40);
        place(&mut w, 0, 1.5, 1.5, 0.0);
        let before = w.bodies()[0].energy_ticks;
        let mut d = Delivery::default();
        for _ in 0..10 {
            w.step(&[Action { status: Status::Charging, ..Action::default() }], &mut d);
        }
        gained.push(w.bodies()[0].energy_ticks - before);
        for _ in 0..100 {
            w.step(&[Action { status: Status::Charging, ..Action::default() }], &mut d);
        }
        assert_eq!(w.bodies()[0].energy_ticks, sc.workers.battery_ticks(), "full, never more");
    }
    assert_eq!(gained, vec![25.0, 25.0]);
}

#[test]
fn occlusion_set_in_the_scenario_stops_messages_at_walls() {
    // Two robots 0.3 m apart with a wall between them, and a third on the same side as the
    // sender: with `radio.occlusion = true` the wall hides the far one.
    for (occlusion, far_hears) in [(true, false), (false, true)] {
        let text = format!(
            "[framework]\nseed = 3\n[arena]\nwidth_m = 3.0\nheight_m = 3.0\n[workers]\ncount = 3\n[[obstacles]]\ncenter_m = [1.5, 1.5]\nsize_m = [0.05, 1.0]\n[radio]\nocclusion = {occlusion}\nworker_range_m = 0.5\n"
        );
        let sc = Arc::new(Scenario::from_toml(&text, "occlusion.toml").expect("valid"));
        let mut w = World::new(sc, Method::STATIC);
        place(&mut w, 0, 1.35, 1.5, 0.0);
        place(&mut w, 1, 1.65, 1.5, 0.0);
        place(&mut w, 2, 1.35, 1.8, 0.0);
        let mut d = Delivery::default();
        let mut actions = vec![Action::default(); 3];
        actions[0].message = Some(b"t".to_vec());
        w.step(&actions, &mut d);
        assert_eq!(!d.source(1).inbox().is_empty(), far_hears, "occlusion {occlusion}: behind the wall");
        assert!(!d.source(2).inbox().is_empty(), "occlusion {occlusion}: same side");
        assert_eq!(w.radio_counters().occluded, u64::from(occlusion));
    }
}

#[test]
fn radio_reaches_neighbours_in_range_only() {
    let sc = scenario("[couriers]\ncount = 2\n[radio]\nworker_range_m = 0.5\ncourier_range_m = 0.5\n");
    let mut w = World::new(sc, Method::DECENTRALIZED);
    place(&mut w, 0, 1.0, 1.0, 0.0);
    place(&mut w, 1, 1.4, 1.0, 0.0);
    place(&mut w, 2, 2.0, 1.0, 0.0);
    let mut d = Delivery::default();
    let mut actions = vec![Action::default(); 3];
    actions[0].message = Some(b"hello".to_vec());
    w.step(&actions, &mut d);
    assert_eq!(d.source(1).inbox().iter().map(|m| m.bytes).collect::<Vec<_>>(), vec![b"hello".as_slice()]);
    assert_eq!(d.source(1).inbox().iter().next().map(|m| m.from), Some(AgentRef { role: Role::Worker, id: 1 }));
    assert!(d.source(2).inbox().is_empty());
    assert!(d.source(0).inbox().is_empty(), "a sender does not hear itself");
}

/// A message's shared decoding holds the table its bytes hold this tick: the world forgets a
/// decoding whenever it reuses the message for other bytes (the next tick's), and keeps its
/// buffer.
#[test]
fn a_reused_message_forgets_the_decoding_of_its_last_bytes() {
    let sc = scenario("[couriers]\ncount = 1\n[radio]\nworker_range_m = 0.5\ncourier_range_m = 0.5\n");
    let mut w = World::new(sc, Method::DECENTRALIZED);
    place(&mut w, 0, 1.0, 1.0, 0.0);
    place(&mut w, 1, 1.4, 1.0, 0.0);
    let mut t = crate::table::Table::new();
    let mut d = Delivery::default();
    let mut actions = vec![Action::default(); 2];
    let mut buffer = None;
    for k in 0..3u64 {
        t.discover(crate::table::Row::discovered(Color::Green, [0.5 * k as f64, 1.0], 3, 10 * k));
        actions[0].message = Some(t.encode());
        w.step(&actions, &mut d);
        let m = &d.messages[0];
        assert!(!m.decoded.is_done(), "tick {k}: nothing decoded before a receiver asks");
        let got = m.decoded.get(&m.bytes, None);
        assert_eq!((got.claim, got.rows), (Some(None), t.rows()), "tick {k}: this tick's table");
        assert_eq!(*buffer.get_or_insert(got.rows.as_ptr()), got.rows.as_ptr(), "tick {k}: the same buffer");
        // A copy of the delivery is equal to it, its decodings not done, its histories empty.
        let copy = d.clone();
        assert_eq!(copy, d);
        assert_eq!(format!("{:?}", copy.messages[0].decoded), "Decoding { done: false }");
        assert_eq!(format!("{:?}", m.decoded), "Decoding { done: true }");
    }
}

fn run_hash(seed: u64) -> u64 {
    let text = CLUTTERED.replace("seed = 11", &format!("seed = {seed}"));
    let sc = Arc::new(Scenario::from_toml(&text, "cluttered.toml").expect("valid"));
    let mut sim = Simulation::new(sc, Method::DECENTRALIZED);
    sim.run(Some(500));
    sim.world().trajectory_hash()
}

#[test]
fn same_seed_same_trajectories_bit_for_bit() {
    assert_eq!(run_hash(4), run_hash(4));
    assert_ne!(run_hash(4), run_hash(5));
}

/// A one-worker world with a spot at (1.5, 1.5) and a charger at (0.4, 0.4); the worker
/// starts at (0.5, 1.5).
fn trip_world() -> World {
    let sc = scenario(
        "[[spots]]\ncenter_m = [1.5, 1.5]\nsize_m = 0.3\ncolor = \"green\"\n[[chargers]]\ncenter_m = [0.4, 0.4]\nradius_m = 0.2\n",
    );
    let mut w = World::new(sc, Method::STATIC);
    place(&mut w, 0, 0.5, 1.5, 0.0);
    w
}

fn trip_to(kind: TripKind, goal: [f64; 2]) -> Action {
    Action { trip: Some(Trip { kind, goal }), ..Action::default() }
}

fn trip_events(w: &mut World) -> Vec<Event> {
    w.drain_events().filter(|e| matches!(e, Event::TripStarted { .. } | Event::TripEnded { .. })).collect()
}

#[test]
fn a_trip_that_gets_there_is_reached_whatever_the_robot_does_next() {
    let mut w = trip_world();
    let mut d = Delivery::default();
    // The goal is the robot's estimate of the spot's centre, a few millimetres off.
    let go = trip_to(TripKind::Spot, [1.503, 1.498]);
    w.step(std::slice::from_ref(&go), &mut d);
    let started = trip_events(&mut w);
    // 1 m at 0.1 m/s, 0.1 s ticks: 100 ticks straight, x 3 = 300, + 60 s of slack = 900.
    assert_eq!(started, vec![Event::TripStarted { tick: 0, agent: 0, to: TripKind::Spot, deadline: 900 }]);
    // Still on the way: nothing ends. Then inside the spot, the robot gives up (full): reached.
    place(&mut w, 0, 1.0, 1.5, 0.0);
    w.step(std::slice::from_ref(&go), &mut d);
    place(&mut w, 0, 1.4, 1.5, 0.0);
    w.step(&[go], &mut d);
    assert!(trip_events(&mut w).is_empty());
    w.step(&[Action { abandon: Some(Abandon::Redirected), ..Action::default() }], &mut d);
    assert_eq!(
        trip_events(&mut w),
        vec![Event::TripEnded { tick: 3, agent: 0, to: TripKind::Spot, outcome: TripOutcome::Reached, ticks: 3 }]
    );
}

#[test]
fn a_trip_ended_short_of_its_goal_says_why() {
    for (abandon, outcome) in [
        (Some(Abandon::Redirected), TripOutcome::Redirected),
        (Some(Abandon::Deadline), TripOutcome::TimedOut),
        (None, TripOutcome::NotReached),
    ] {
        let mut w = trip_world();
        let mut d = Delivery::default();
        w.step(&[trip_to(TripKind::Spot, [1.5, 1.5])], &mut d);
        // Another goal of the same kind is another trip: the first ends, the second begins.
        w.step(&[Action { abandon, ..trip_to(TripKind::Spot, [2.5, 2.5]) }], &mut d);
        let ev = trip_events(&mut w);
        assert_eq!(ev[1], Event::TripEnded { tick: 1, agent: 0, to: TripKind::Spot, outcome, ticks: 1 });
        assert!(matches!(ev[2], Event::TripStarted { tick: 1, to: TripKind::Spot, .. }), "{ev:?}");
    }
}

#[test]
fn a_goal_estimate_that_moves_a_little_is_the_same_trip() {
    let mut w = trip_world();
    let mut d = Delivery::default();
    w.step(&[trip_to(TripKind::Spot, [1.5, 1.5])], &mut d);
    w.step(&[trip_to(TripKind::Spot, [1.5 + 0.9 * SAME_GOAL_M, 1.5])], &mut d);
    assert_eq!(trip_events(&mut w).len(), 1, "one start, no end");
    w.step(&[trip_to(TripKind::Spot, [1.5 + 2.0 * SAME_GOAL_M, 1.5])], &mut d);
    assert_eq!(trip_events(&mut w).len(), 2, "beyond it: an end and a start");
    // The same goal under another kind is another trip too.
    w.step(&[trip_to(TripKind::Charger, [1.8, 1.5])], &mut d);
    assert_eq!(trip_events(&mut w).len(), 2);
}

#[test]
fn a_trip_to_a_charger_is_reached_within_its_radius_and_a_failure_ends_a_trip() {
    let mut w = trip_world();
    let mut d = Delivery::default();
    let home = trip_to(TripKind::Charger, [0.4, 0.4]);
    place(&mut w, 0, 0.4, 0.65, 0.0); // 0.25 m from the centre: outside the 0.2 m radius
    w.step(std::slice::from_ref(&home), &mut d);
    w.step(std::slice::from_ref(&home), &mut d);
    w.step(&[Action::default()], &mut d);
    let ev = trip_events(&mut w);
    assert!(matches!(ev[1], Event::TripEnded { outcome: TripOutcome::NotReached, .. }), "{ev:?}");
    place(&mut w, 0, 0.4, 0.59, 0.0); // 0.19 m: inside
    w.step(std::slice::from_ref(&home), &mut d);
    w.step(std::slice::from_ref(&home), &mut d);
    w.step(&[Action::default()], &mut d);
    assert!(matches!(trip_events(&mut w)[1], Event::TripEnded { outcome: TripOutcome::Reached, .. }));
    w.step(&[home], &mut d);
    w.fail(0, true);
    let ev = trip_events(&mut w);
    assert!(matches!(ev[1], Event::TripEnded { outcome: TripOutcome::Failed, .. }), "{ev:?}");
}

#[test]
fn every_wall_is_seen_by_the_sensors_facing_it() {
    // 3 cm from each wall in turn, facing it: the front sensors read the ray distance; away
    // from the walls nothing is seen.
    let sc = scenario("");
    let (r, side) = (sc.robot.radius_m, 3.0);
    let d = r + 0.03;
    for (x, y, heading) in [
        (d, 1.5, std::f64::consts::PI),
        (side - d, 1.5, 0.0),
        (1.5, d, -std::f64::consts::FRAC_PI_2),
        (1.5, side - d, std::f64::consts::FRAC_PI_2),
    ] {
        let mut w = World::new(sc.clone(), Method::STATIC);
        place(&mut w, 0, x, y, heading);
        let mut s = Vec::new();
        w.sense_all(&mut s);
        let a = PROXIMITY_ANGLES_RAD[0];
        let expected = (0.03 + r - r * a.cos()) / a.cos();
        for k in [0usize, 7] {
            assert!((s[0].proximity_m[k] - expected).abs() < 1e-9, "({x}, {y}) ps{k}: {}", s[0].proximity_m[k]);
        }
    }
    let mut w = World::new(sc.clone(), Method::STATIC);
    place(&mut w, 0, 1.5, 1.5, 0.3);
    let mut s = Vec::new();
    w.sense_all(&mut s);
    assert_eq!(s[0].proximity_m, [sc.robot.proximity_range_m; 8]);
}

#[test]
fn codes_read_back_as_written() {
    for c in 0..=7u8 {
        assert_eq!(Status::from_code(c).map(|s| s as u8), Some(c));
    }
    assert_eq!(Status::from_code(8), None);
    for k in [TripKind::Spot, TripKind::Charger, TripKind::Station] {
        assert_eq!(TripKind::from_code(k as u8), Some(k));
    }
    assert_eq!((TripKind::from_code(0), TripKind::from_code(4)), (None, None));
    for a in [Abandon::Redirected, Abandon::Deadline] {
        assert_eq!(Abandon::from_code(a as u8), Some(a));
    }
    assert_eq!((Abandon::from_code(0), Abandon::from_code(3)), (None, None));
}

#[test]
fn an_inbox_counts_and_shows_its_messages() {
    let from = |id| AgentRef { role: Role::Worker, id };
    let d = Delivery {
        histories: Default::default(),
        messages: vec![Message::new(from(1), vec![1]), Message::new(from(2), vec![2, 3])],
        inbox: vec![vec![0, 1], vec![]],
    };
    let (two, none) = (d.source(0), d.source(1));
    assert_eq!((two.inbox().len(), two.inbox().is_empty()), (2, false));
    assert_eq!((none.inbox().len(), none.inbox().is_empty()), (0, true));
    assert_eq!((Inbox::EMPTY.len(), Inbox::EMPTY.is_empty()), (0, true));
    let shown = format!("{:?}", two.inbox());
    assert!(shown.contains("id: 2") && shown.contains("[2, 3]"), "{shown}");
    assert_eq!(format!("{:?}", none.inbox()), "[]");
}

#[test]
fn the_trajectory_mix_is_the_documented_step() {
    // Known answers from a separate implementation (Python) of the multiply-xorshift step.
    assert_eq!(mix(HASH_SEED, 1.0f64.to_bits()), 0x020b_92c9_f3d8_5846);
    assert_eq!(mix(0, 1), 0x9e37_79bd_8ef1_b1de);
    assert_eq!(mix(0x1234, 0x1234), 0);
}

#[test]
fn a_trip_to_a_goal_outside_any_spot_is_reached_near_it_and_a_charger_is_the_one_nearest_the_goal() {
    let sc = scenario(
        "[[chargers]]\ncenter_m = [0.4, 0.4]\nradius_m = 0.2\n[[chargers]]\ncenter_m = [2.5, 2.5]\nradius_m = 0.2\n",
    );
    let mut d = Delivery::default();
    // A goal on the bare floor: reached within SAME_GOAL_M of it.
    let mut w = World::new(sc.clone(), Method::STATIC);
    let go = trip_to(TripKind::Spot, [1.5, 1.5]);
    place(&mut w, 0, 1.5 + 0.9 * SAME_GOAL_M, 1.5, 0.0);
    w.step(std::slice::from_ref(&go), &mut d);
    w.step(std::slice::from_ref(&go), &mut d);
    w.step(&[Action::default()], &mut d);
    assert!(matches!(trip_events(&mut w)[1], Event::TripEnded { outcome: TripOutcome::Reached, .. }));
    let mut w = World::new(sc.clone(), Method::STATIC);
    place(&mut w, 0, 1.5 + 1.1 * SAME_GOAL_M, 1.5, 0.0);
    w.step(std::slice::from_ref(&go), &mut d);
    w.step(std::slice::from_ref(&go), &mut d);
    w.step(&[Action::default()], &mut d);
    assert!(matches!(trip_events(&mut w)[1], Event::TripEnded { outcome: TripOutcome::NotReached, .. }));
    // Home to the far charger, standing in it: reached (the near one is not the goal), whichever
    // of the two the file lists first.
    let swapped = scenario(
        "[[chargers]]\ncenter_m = [2.5, 2.5]\nradius_m = 0.2\n[[chargers]]\ncenter_m = [0.4, 0.4]\nradius_m = 0.2\n",
    );
    for sc in [sc, swapped] {
        let mut w = World::new(sc, Method::STATIC);
        let home = trip_to(TripKind::Charger, [2.5, 2.5]);
        place(&mut w, 0, 2.45, 2.5, 0.0);
        w.step(std::slice::from_ref(&home), &mut d);
        w.step(std::slice::from_ref(&home), &mut d);
        w.step(&[Action::default()], &mut d);
        assert!(matches!(trip_events(&mut w)[1], Event::TripEnded { outcome: TripOutcome::Reached, .. }));
    }
}

#[test]
fn a_trip_to_a_station_ends_near_the_station_nearest_its_goal_and_counts_its_ticks() {
    let station =
        |x: f64| format!("[[stations]]\ncenter_m = [{x}, {x}]\nrange_m = 0.3\nmethods = [\"decentralized\"]\n");
    let (near, far) = (station(0.5), station(2.5));
    let mut d = Delivery::default();
    // Standing by the far station, its trip's goal: reached, whichever of the two the file
    // lists first (the worker is agent 0, the stations after it).
    for text in [format!("{near}{far}"), format!("{far}{near}")] {
        let mut w = World::new(scenario(&text), Method::DECENTRALIZED);
        let idle = vec![Action::default(); w.agents().len()];
        let mut go = idle.clone();
        go[0] = trip_to(TripKind::Station, [2.5, 2.5]);
        place(&mut w, 0, 2.4, 2.5, 0.0);
        // The trip starts at tick 2, is reached at once, and ends at tick 5: three ticks long.
        w.step(&idle, &mut d);
        w.step(&idle, &mut d);
        for _ in 0..3 {
            w.step(&go, &mut d);
        }
        w.step(&idle, &mut d);
        let events = trip_events(&mut w);
        assert!(matches!(events[0], Event::TripStarted { tick: 2, agent: 0, .. }), "{events:?}");
        assert!(
            matches!(events[1], Event::TripEnded { tick: 5, agent: 0, outcome: TripOutcome::Reached, ticks: 3, .. }),
            "{events:?}"
        );
    }
}

#[test]
fn each_proximity_sensor_looks_along_its_own_angle() {
    // Turned so that sensor k faces the wall x = 0 square on, 3 cm from it: sensor k reads
    // 3 cm, whatever k. The angles are the e-puck's, written out here (not the constant under
    // test): ps0 front right ... ps7 front left.
    let sc = scenario("");
    let r = sc.robot.radius_m;
    let e_puck = [-0.30, -0.80, -1.57, -2.64, 2.64, 1.57, 0.80, 0.30];
    assert_eq!(PROXIMITY_ANGLES_RAD, e_puck);
    for (k, a) in e_puck.iter().enumerate() {
        let mut w = World::new(sc.clone(), Method::STATIC);
        place(&mut w, 0, r + 0.03, 1.5, std::f64::consts::PI - a);
        let mut s = Vec::new();
        w.sense_all(&mut s);
        assert!((s[0].proximity_m[k] - 0.03).abs() < 1e-9, "ps{k}: {}", s[0].proximity_m[k]);
    }
}

#[test]
fn a_station_and_a_failed_robot_feel_nothing() {
    // A station is not a body (it stands over anything); a failed robot's sensors are off.
    let sc = scenario(
        "[couriers]\ncount = 0\n[[stations]]\ncenter_m = [0.05, 1.5]\nrange_m = 0.3\nmethods = [\"decentralized\"]\n",
    );
    let mut w = World::new(sc.clone(), Method::DECENTRALIZED);
    assert_eq!(w.agents()[1].agent.role, Role::Station);
    let r = sc.robot.radius_m;
    place(&mut w, 0, r + 0.01, 2.0, std::f64::consts::PI);
    let mut s = Vec::new();
    w.sense_all(&mut s);
    assert!(s[0].proximity_m[0] < 0.02, "alive, by the wall: sees it");
    assert_eq!(s[1].proximity_m, [sc.robot.proximity_range_m; 8], "the station, by the wall");
    w.fail(0, false);
    w.sense_all(&mut s);
    assert_eq!(s[0].proximity_m, [sc.robot.proximity_range_m; 8], "the failed robot");
}

#[test]
fn a_crowd_within_sensing_reach_is_seen_as_a_brute_force_ray_cast_sees_it() {
    // Sensors reaching 1 m, 100 robots in 2 x 2 m: most robots have more than 64 others within
    // reach, the case where the world stops keeping a short list and asks the grid again.
    let text = "[framework]\nseed = 5\n[arena]\nwidth_m = 2.0\nheight_m = 2.0\n[robot]\nproximity_range_m = 1.0\n[workers]\ncount = 100\n";
    let sc = Arc::new(Scenario::from_toml(text, "crowd.toml").expect("valid"));
    let w = World::new(sc.clone(), Method::STATIC);
    let mut w = w;
    let (r, range) = (sc.robot.radius_m, sc.robot.proximity_range_m);
    let bodies = w.bodies().to_vec();
    let crowded = bodies
        .iter()
        .filter(|b| bodies.iter().filter(|o| (o.pos - b.pos).norm() < 2.0 * r + range).count() > 65)
        .count();
    assert!(crowded > 10, "{crowded} robots with more than 64 others near");
    let mut s = Vec::new();
    w.sense_all(&mut s);
    for (i, b) in bodies.iter().enumerate() {
        for (k, a) in PROXIMITY_ANGLES_RAD.iter().enumerate() {
            let dir = Vec2::new((b.heading + a).cos(), (b.heading + a).sin());
            let origin = b.pos + dir * r;
            let mut d = ray_exit(&sc.arena, origin, dir);
            for (j, o) in bodies.iter().enumerate() {
                if j != i
                    && let Some(t) = ray_circle(origin, dir, o.pos, r)
                {
                    d = d.min(t);
                }
            }
            let expected = d.min(range);
            assert!(
                (s[i].proximity_m[k] - expected).abs() < 1e-9,
                "robot {i} ps{k}: {} vs {expected}",
                s[i].proximity_m[k]
            );
        }
    }
}

#[test]
fn a_long_sensor_sees_a_robot_at_the_far_end_of_its_reach() {
    // Sensors reaching 1 m, one other robot 1.05 m away (centre to centre) on ps0's ray: its
    // near side is within range, so ps0 reads it (the short list of near bodies must reach as
    // far as the sensors do).
    let sc = scenario("[robot]\nproximity_range_m = 1.0\n[couriers]\ncount = 1\n");
    let mut w = World::new(sc.clone(), Method::DECENTRALIZED);
    let r = sc.robot.radius_m;
    let a = PROXIMITY_ANGLES_RAD[0];
    place(&mut w, 0, 0.8, 1.5, 0.0);
    place(&mut w, 1, 0.8 + 1.05 * a.cos(), 1.5 + 1.05 * a.sin(), 0.0);
    let mut s = Vec::new();
    w.sense_all(&mut s);
    let d = s[0].proximity_m[0];
    assert!((d - (1.05 - 2.0 * r)).abs() < 1e-9, "ps0: {d}");
}

#[test]
fn invalid_payloads_are_counted_as_they_are_reported() {
    let mut w = World::new(scenario(""), Method::STATIC);
    w.count_invalid(2);
    w.count_invalid(3);
    assert_eq!(w.radio_counters().dropped_invalid, 5);
    // ... and those an agent reports in its action (payloads it could not decode).
    let mut d = Delivery::default();
    w.step(&[Action { invalid_rx: 4, ..Action::default() }], &mut d);
    w.step(&[Action { invalid_rx: 1, ..Action::default() }], &mut d);
    assert_eq!(w.radio_counters().dropped_invalid, 10);
}

#[test]
fn a_trip_to_a_station_is_judged_at_the_station_nearest_its_goal() {
    let sc = scenario(
        "[couriers]\ncount = 0\n[[stations]]\ncenter_m = [0.5, 0.5]\nrange_m = 0.3\nmethods = [\"decentralized\"]\n[[stations]]\ncenter_m = [2.5, 2.5]\nrange_m = 0.3\nmethods = [\"decentralized\"]\n",
    );
    let mut d = Delivery::default();
    let to_far = trip_to(TripKind::Station, [2.5, 2.5]);
    // In the far station's range: reached. In the near one's only: not (it is not the goal).
    for (x, reached) in [(2.4, true), (0.6, false)] {
        let mut w = World::new(sc.clone(), Method::DECENTRALIZED);
        let mut go = vec![Action::default(); w.agents().len()];
        go[0] = to_far.clone();
        place(&mut w, 0, x, x, 0.0);
        w.step(&go, &mut d);
        w.step(&go, &mut d);
        w.step(&vec![Action::default(); go.len()], &mut d);
        let outcome = if reached { TripOutcome::Reached } else { TripOutcome::NotReached };
        assert!(
            matches!(trip_events(&mut w)[1], Event::TripEnded { outcome: o, .. } if o == outcome),
            "at ({x}, {x}): expected {outcome:?}"
        );
    }
}

#[test]
fn distance_and_turning_are_accounted() {
    let sc = scenario("");
    let mut w = World::new(sc.clone(), Method::STATIC);
    place(&mut w, 0, 0.5, 1.5, 0.0);
    drive(&mut w, [4.0, 4.0], 10);
    let straight = 4.0 * sc.robot.wheel_radius_m * 10.0 * sc.framework.control_period_s;
    assert!((w.bodies()[0].distance_m - straight).abs() < 1e-9, "{}", w.bodies()[0].distance_m);
    assert_eq!(w.bodies()[0].turned_rad, 0.0);
    drive(&mut w, [-2.0, 2.0], 5);
    let turned = 2.0 * 2.0 * sc.robot.wheel_radius_m / sc.robot.axle_m * 5.0 * sc.framework.control_period_s;
    assert!((w.bodies()[0].turned_rad - turned).abs() < 1e-9, "{}", w.bodies()[0].turned_rad);
    assert!((w.bodies()[0].distance_m - straight).abs() < 1e-9, "turning on the spot goes nowhere");
}

#[test]
fn robots_are_blocked_by_robots_they_touch_not_by_robots_farther_away() {
    let text = |gap: f64| {
        format!(
            "[framework]\nseed = 3\ncontrol_period_ms = 100\n[arena]\nwidth_m = 3.0\nheight_m = 3.0\n[workers]\ncount = 2\n# {gap}\n"
        )
    };
    let sc = Arc::new(Scenario::from_toml(&text(0.0), "two.toml").expect("valid"));
    let mut w = World::new(sc.clone(), Method::STATIC);
    place(&mut w, 0, 1.0, 1.5, 0.0);
    place(&mut w, 1, 1.3, 1.5, 0.0);
    let mut d = Delivery::default();
    let go = [Action { wheels_rad_s: [4.0, 4.0], ..Action::default() }, Action::default()];
    w.step(&go, &mut d);
    assert!(w.bodies()[0].pos.x > 1.005, "0.3 m from the other: free to move");
    assert_eq!(w.counters().collisions, 0);
    for _ in 0..40 {
        w.step(&go, &mut d);
    }
    let gap = w.bodies()[1].pos.x - w.bodies()[0].pos.x;
    assert!(gap >= 2.0 * sc.robot.radius_m - 1e-9 && gap < 2.0 * sc.robot.radius_m + 0.005, "stopped touching: {gap}");
    assert!(w.counters().collisions > 0);
}

#[test]
fn a_failed_robot_draws_no_energy_and_an_empty_battery_no_more() {
    let sc = scenario("foraging_threshold_ticks = 3\nwork_ticks = 2\nreturn_ticks = 2\n");
    let mut w = World::new(sc.clone(), Method::STATIC);
    assert_eq!(w.bodies()[0].energy_ticks, 7.0);
    drive(&mut w, [1.0, 1.0], 5);
    assert_eq!((w.bodies()[0].energy_ticks, w.counters().energy_spent_ticks), (2.0, 5.0));
    drive(&mut w, [1.0, 1.0], 5);
    assert_eq!(
        (w.bodies()[0].energy_ticks, w.counters().energy_spent_ticks),
        (0.0, 7.0),
        "empty: nothing more is drawn"
    );
    let before = w.bodies()[0].pos;
    drive(&mut w, [4.0, 4.0], 3);
    assert_eq!(w.bodies()[0].pos, before, "an empty battery does not drive");
    let mut w = World::new(sc, Method::STATIC);
    drive(&mut w, [1.0, 1.0], 2);
    w.fail(0, true);
    drive(&mut w, [1.0, 1.0], 3);
    assert_eq!((w.bodies()[0].energy_ticks, w.counters().energy_spent_ticks), (5.0, 2.0), "failed: its battery stays");
}

#[test]
fn a_couriers_battery_drains_and_recharges_but_the_result_counts_the_workers_energy() {
    // One worker (index 0) and one courier (index 1) of a 10-tick battery (ours); the nest is
    // the default one, radius 0.2 m at (0.2, 0.2).
    let sc = scenario(
        "foraging_threshold_ticks = 3\nwork_ticks = 2\nreturn_ticks = 2\n[couriers]\ncount = 1\nbattery_ticks = 10\nreturn_ticks = 2\n[[stations]]\ncenter_m = [1.5, 1.5]\nrange_m = 1.0\nmethods = [\"decentralized\"]",
    );
    let mut w = World::new(sc.clone(), Method::DECENTRALIZED);
    assert_eq!(w.bodies()[1].energy_ticks, 10.0);
    drive(&mut w, [1.0, 1.0], 4);
    assert_eq!((w.bodies()[0].energy_ticks, w.bodies()[1].energy_ticks), (3.0, 6.0));
    assert_eq!(w.counters().energy_spent_ticks, 4.0, "the workers' draw only");
    // At the charger, charging: the courier's battery fills at the workers' rate, to full.
    place(&mut w, 1, 0.2, 0.2, 0.0);
    let mut d = Delivery::default();
    let charge = [Action::default(), Action { status: Status::Charging, ..Action::default() }, Action::default()];
    w.step(&charge, &mut d);
    assert_eq!(w.bodies()[1].energy_ticks, 6.0 + sc.workers.recharge_per_tick);
    for _ in 0..10 {
        w.step(&charge, &mut d);
    }
    assert_eq!(w.bodies()[1].energy_ticks, 10.0);
    // Unlimited: never drawn.
    let sc = scenario(
        "[couriers]\ncount = 1\nbattery_ticks = \"unlimited\"\n[[stations]]\ncenter_m = [1.5, 1.5]\nrange_m = 1.0\nmethods = [\"decentralized\"]",
    );
    let mut w = World::new(sc, Method::DECENTRALIZED);
    drive(&mut w, [1.0, 1.0], 4);
    assert_eq!(w.bodies()[1].energy_ticks, f64::INFINITY);
}

#[test]
fn a_station_over_an_obstacle_neither_moves_nor_collides() {
    let text = "[framework]\nseed = 3\n[arena]\nwidth_m = 3.0\nheight_m = 3.0\n[[obstacles]]\ncenter_m = [1.5, 1.5]\nsize_m = [0.4, 0.4]\n[workers]\ncount = 1\n[[stations]]\ncenter_m = [1.5, 1.5]\nrange_m = 1.0\nmethods = [\"decentralized\"]\n";
    let sc = Arc::new(Scenario::from_toml(text, "st.toml").expect("valid"));
    let mut w = World::new(sc, Method::DECENTRALIZED);
    let mut d = Delivery::default();
    for _ in 0..10 {
        w.step(&[Action::default(), Action { wheels_rad_s: [3.0, 3.0], ..Action::default() }], &mut d);
    }
    assert_eq!(w.bodies()[1].pos, Vec2::new(1.5, 1.5), "a turret: no wheels");
    assert_eq!(w.counters().collisions, 0);
}

#[test]
fn planned_failures_are_listed_by_tick() {
    let sc = scenario("[[faults]]\ntarget = \"worker:1\"\ntick = 7\n");
    let w = World::new(sc, Method::STATIC);
    assert_eq!(w.planned_at(7).collect::<Vec<_>>(), vec![0]);
    assert!(w.planned_at(6).next().is_none() && w.planned_at(0).next().is_none());
}

#[test]
fn every_move_the_physics_tries_is_judged_as_a_search_of_every_body_judges_it() {
    // 100 workers and 30 fast couriers crowded into 2 x 2 m. After the lists of nearby bodies
    // are made, every body moves by up to a tick's reach (as the others may, during the
    // sub-steps); then positions around each body's start, within that reach (the list
    // answers) and beyond it (the grid answers), and on the edges of the reach's square, are
    // judged free or not as a search of every body and wall judges them. Between the rounds,
    // real ticks of the physics never judge a position beyond a list's reach.
    let text = "[framework]\nseed = 8\n[arena]\nwidth_m = 2.0\nheight_m = 2.0\n[workers]\ncount = 100\n\
                [couriers]\ncount = 30\nspeed_mps = 0.6\n";
    let sc = Arc::new(Scenario::from_toml(text, "crowd.toml").expect("valid"));
    let mut w = World::new(sc.clone(), Method::DECENTRALIZED);
    let r = sc.robot.radius_m;
    let inner = Rect { min: sc.arena.min + Vec2::repeat(r), max: sc.arena.max - Vec2::repeat(r) };
    let max_step = w.max_step();
    assert!(max_step > 4.0 * r, "couriers faster than a robot's width a tick: {max_step}");
    let mut rng = Rng::stream(8, 77, 0);
    let disc = |rng: &mut Rng, reach: f64| {
        let (a, d) = (rng.range(-std::f64::consts::PI, std::f64::consts::PI), reach * rng.range(0.0, 1.0).sqrt());
        Vec2::new(d * a.cos(), d * a.sin())
    };
    let (mut listed, mut asked, mut blocked) = (0, 0, 0);
    for round in 0..20 {
        for b in &mut w.bodies {
            b.wheels_rad_s = if round % 4 == 3 { [0.0, 0.0] } else { [1.0, 1.0] };
        }
        w.rebuild_grid();
        w.find_near(max_step);
        let starts: Vec<Vec2> = w.bodies.iter().map(|b| b.pos).collect();
        for (b, s) in w.bodies.iter_mut().zip(&starts) {
            b.pos = s + disc(&mut rng, max_step);
        }
        for (i, start) in starts.iter().enumerate() {
            if w.bodies[i].wheels_rad_s == [0.0, 0.0] {
                continue; // no list: such a body is never moved
            }
            let m = max_step;
            let edges = [[m, 0.0], [-m, 0.0], [0.0, m], [0.0, -m], [m, m], [-m, m], [m, -m], [-m, -m]];
            for k in 0..48 {
                let p = match k {
                    0..30 => start + disc(&mut rng, max_step),
                    30..40 => start + disc(&mut rng, 3.0 * max_step),
                    _ => start + Vec2::from(edges[k - 40]),
                };
                let by_search = inner.contains(p)
                    && w.bodies.iter().enumerate().all(|(j, o)| j == i || (o.pos - p).norm_squared() >= 4.0 * r * r);
                let asks = Cell::new(0);
                assert_eq!(w.is_free(i, p, r, &inner, max_step, &asks), by_search, "round {round}, body {i}, at {p:?}");
                // The list answers for every position within the reach's square (and the grid
                // beyond it, wherever the walls do not answer first).
                let off = p - start;
                if off.x.abs().max(off.y.abs()) <= max_step {
                    assert_eq!(asks.get(), 0, "round {round}, body {i}, {off:?} from its start: the list answers");
                    listed += 1
                } else if inner.contains(p) && off.x.abs().max(off.y.abs()) > max_step + NEAR_MARGIN_M {
                    assert_eq!(asks.get(), 1, "round {round}, body {i}, {off:?} from its start: the grid answers");
                    asked += 1
                }
                blocked += usize::from(!by_search);
            }
        }
        // Back where they started, then a tick of the real physics moves them on.
        for (b, s) in w.bodies.iter_mut().zip(&starts) {
            b.pos = *s;
        }
        drive(&mut w, [5.0, 4.0], 1);
        assert_eq!(w.stepper.grid_asks, 0, "round {round}: the physics judged a position beyond a list's reach");
    }
    assert!(listed > 10_000 && asked > 10_000 && blocked > 5_000, "{listed} listed, {asked} asked, {blocked} blocked");
}

#[test]
fn the_lists_of_nearby_bodies_never_outgrow_the_room_given_to_them() {
    // The densest packing of discs there is, a hexagonal lattice with the bodies touching, 600
    // of them, every one moving: the lists of nearby bodies fit in the room reserved when the
    // world was made (no tick allocates), and they are long (the test is a dense one).
    let text = "[framework]\nseed = 4\n[arena]\nwidth_m = 4.0\nheight_m = 4.0\n[workers]\ncount = 600\n";
    let sc = Arc::new(Scenario::from_toml(text, "packed.toml").expect("valid"));
    let mut w = World::new(sc.clone(), Method::STATIC);
    let r = sc.robot.radius_m;
    let (dx, dy) = (2.0 * r * (1.0 + 1e-12), 2.0 * r * (1.0 + 1e-12) * 3f64.sqrt() / 2.0);
    let per_row = 24;
    for i in 0..600 {
        let (row, col) = (i / per_row, i % per_row);
        let x = 0.3 + dx * col as f64 + if row % 2 == 1 { dx / 2.0 } else { 0.0 };
        place(&mut w, i, x, 0.3 + dy * row as f64, 0.0);
    }
    for b in &mut w.bodies {
        b.wheels_rad_s = [1.0, 1.0];
    }
    let room = w.stepper.near.capacity();
    assert!(room < 600 * 600, "the bound is below every body for each ({room})");
    w.rebuild_grid();
    w.find_near(w.max_step());
    let st = &w.stepper;
    let longest = st.near_starts.windows(2).map(|s| s[1] - s[0]).max().unwrap_or(0);
    assert_eq!(st.near.capacity(), room, "{} listed in all, {longest} the longest", st.near.len());
    assert!(longest > 60, "a dense crowd: {longest}");
}
