//! Every counter of the recorder, on hand-built event sequences: no world, no controller, just
//! what the world would report.

use super::*;

/// Threshold tick of these tests.
const T: u64 = 10;

/// Workers 1-3 (indices 0-2), courier 1 (index 3); spot 0 green, spot 1 black, both of
/// capacity 3.
fn recorder() -> Recorder {
    let w = |id| AgentRef { role: Role::Worker, id };
    let agents = [w(1), w(2), w(3), AgentRef { role: Role::Courier, id: 1 }];
    Recorder::with(T, &agents, &[(3, Color::Green), (3, Color::Black)])
}

fn status(tick: u64, agent: u32, status: Status, spot: Option<u16>) -> Event {
    Event::Status { tick, agent, status, spot }
}

fn work(tick: u64, agent: u32, spot: u16) -> Event {
    status(tick, agent, Status::Working, Some(spot))
}

fn feed(r: &mut Recorder, events: &[Event]) {
    for e in events {
        r.observe(e);
    }
}

/// Feed events tick by tick, calling `end_tick` for every tick up to `last` inclusive.
fn feed_ticks(r: &mut Recorder, events: &[Event], last: u64) {
    for t in 0..=last {
        for e in events.iter().filter(|e| e.tick() == t) {
            r.observe(e);
        }
        r.end_tick(t);
    }
}

#[test]
fn x1_working_before_the_threshold_is_successful_at_it_is_not() {
    let mut r = recorder();
    feed(&mut r, &[work(T - 1, 0, 0), work(T, 1, 0)]);
    let (before, after) = r.threshold_counts();
    assert_eq!(before.successful, 1);
    assert_eq!(before.deployed_in_green, 1);
    // Worker 2 started at T: unsuccessful (as is worker 3), then placed.
    assert_eq!(after.unsuccessful, 2);
    assert_eq!(r.outcomes()[0], Some(Outcome::FoundBeforeThreshold));
}

#[test]
fn x1_deployed_in_green_counts_green_spots_only() {
    let mut r = recorder();
    feed(&mut r, &[work(1, 0, 0), work(2, 1, 1), work(3, 2, 0)]);
    let (before, _) = r.threshold_counts();
    assert_eq!((before.successful, before.deployed_in_green), (3, 2));
}

#[test]
fn x1_green_spots_found_before_the_threshold_only() {
    let mut r = recorder();
    feed(
        &mut r,
        &[
            Event::Found { tick: T - 1, agent: 0, spot: 0 },
            Event::Found { tick: 2, agent: 1, spot: 1 }, // black
        ],
    );
    assert_eq!(r.threshold_counts().0.green_spots_found, 1);
    let mut late = recorder();
    feed(&mut late, &[Event::Found { tick: T, agent: 0, spot: 0 }]);
    assert_eq!(late.threshold_counts().0.green_spots_found, 0);
    // Only the first announcement sets the tick.
    feed(&mut late, &[Event::Found { tick: T + 5, agent: 1, spot: 0 }]);
    assert_eq!(late.spot_results()[0].first_found_tick, Some(T));
}

#[test]
fn x2_placed_by_the_decision_is_absorbed() {
    let mut r = recorder();
    feed(
        &mut r,
        &[
            // Worker 1: decides at the threshold, walks there, works (PAPER W5).
            status(T - 1, 0, Status::Travelling, None),
            work(T + 20, 0, 0),
            // Worker 2: its first choice filled (PAPER W7), waits, decides again, works.
            status(T - 1, 1, Status::Travelling, None),
            status(T + 5, 1, Status::Foraging, None),
            status(T + 9, 1, Status::Travelling, None),
            work(T + 30, 1, 1),
        ],
    );
    let (_, after) = r.threshold_counts();
    assert_eq!(after.unsuccessful, 3);
    assert_eq!(after.absorbed, 2);
    assert_eq!(after.eventually_working, 2);
    assert_eq!(after.absorption_pct, Some(200.0 / 3.0));
    assert_eq!(r.outcomes()[..3], [Some(Outcome::Absorbed), Some(Outcome::Absorbed), Some(Outcome::Unabsorbed)]);
    assert_eq!(r.outcomes()[3], None, "couriers have no outcome");
}

#[test]
fn x2_working_after_a_return_is_not_absorbed_but_eventually_working() {
    let mut r = recorder();
    feed(
        &mut r,
        &[
            status(T - 1, 0, Status::Travelling, None),
            // PAPER W7: attempts spent, back to the nest, recharge, a new search finds a spot.
            status(T + 40, 0, Status::Returning, None),
            status(T + 90, 0, Status::Charging, None),
            status(T + 140, 0, Status::Foraging, None),
            work(T + 200, 0, 0),
        ],
    );
    let (_, after) = r.threshold_counts();
    assert_eq!((after.unsuccessful, after.absorbed, after.eventually_working), (3, 0, 1));
    assert_eq!(after.absorption_pct, Some(0.0));
    assert_eq!(after.eventually_working_pct, Some(100.0 / 3.0));
    assert_eq!(r.outcomes()[0], Some(Outcome::WorkingAfterReturn));
}

#[test]
fn x2_a_return_before_the_threshold_does_not_end_the_decision_phase() {
    // A worker that went home before T (a low battery) and decides after it is still placed
    // by decision making; only a return at or after T ends that phase.
    let mut r = recorder();
    feed(&mut r, &[status(3, 0, Status::Returning, None), status(T, 0, Status::Travelling, None), work(T + 4, 0, 0)]);
    assert_eq!(r.threshold_counts().1.absorbed, 1);
}

#[test]
fn x2_surveying_at_the_threshold_then_working_found_it_by_its_own_search() {
    let mut r = recorder();
    feed(
        &mut r,
        &[
            // Worker 1 entered a new spot before T and finishes measuring it after T (PAPER M2).
            status(T - 3, 0, Status::Surveying, Some(0)),
            work(T + 2, 0, 0),
            // Worker 2's survey was of the other color: it forages on, then decides.
            status(T - 2, 1, Status::Surveying, Some(1)),
            status(T + 1, 1, Status::Foraging, None),
            status(T + 2, 1, Status::Travelling, None),
            work(T + 9, 1, 0),
            // Worker 3 starts a survey after T while deciding (PAPER W6 on the way): absorbed.
            status(T - 1, 2, Status::Travelling, None),
            status(T + 3, 2, Status::Surveying, Some(1)),
            work(T + 8, 2, 1),
        ],
    );
    let (before, after) = r.threshold_counts();
    assert_eq!((before.successful, before.surveying_at_threshold, before.deployed_in_green), (1, 1, 1));
    assert_eq!((after.unsuccessful, after.absorbed), (2, 2));
    assert_eq!(r.outcomes()[0], Some(Outcome::FoundBeforeThreshold));
}

#[test]
fn x2_the_survey_rule_needs_the_next_status_to_be_working() {
    // Surveying at T, then something else, then working: a decision placed it.
    let mut r = recorder();
    feed(
        &mut r,
        &[status(T - 3, 0, Status::Surveying, Some(0)), status(T + 1, 0, Status::Travelling, None), work(T + 6, 0, 0)],
    );
    let (before, after) = r.threshold_counts();
    assert_eq!((before.successful, after.absorbed), (0, 1));
    // And the state at the threshold is taken at end_tick(T - 1) as well as at the first event
    // of T: a survey that started and stopped before T does not count.
    let mut r = recorder();
    feed_ticks(
        &mut r,
        &[status(2, 0, Status::Surveying, Some(0)), status(5, 0, Status::Foraging, None), work(T + 1, 0, 0)],
        T + 1,
    );
    assert_eq!(r.threshold_counts().0.successful, 0);
    // Tick by tick, as a run feeds it: a survey under way at the end of tick T - 1 that ends in
    // work counts as the worker's own find.
    let mut r = recorder();
    feed_ticks(&mut r, &[status(T - 3, 0, Status::Surveying, Some(0)), work(T + 2, 0, 0)], T + 3);
    let (before, after) = r.threshold_counts();
    assert_eq!((before.successful, before.surveying_at_threshold, after.unsuccessful), (1, 1, 2));
}

#[test]
fn uncovered_spots_are_those_nobody_works_in() {
    // Three spots with 2, 0 and 1 workers: one uncovered, all three starved (capacity 3).
    let w = |id| AgentRef { role: Role::Worker, id };
    let mut r = Recorder::with(T, &[w(1), w(2), w(3)], &[(3, Color::Green), (3, Color::Black), (3, Color::Green)]);
    feed(&mut r, &[work(1, 0, 0), work(1, 1, 0), work(1, 2, 2)]);
    let c = r.coverage(&r.spot_results());
    assert_eq!((c.uncovered_spots_at_end, c.starved_spots_at_end), (1, 3));
}

#[test]
fn x2_which_failures_leave_a_worker_out_of_the_unsuccessful() {
    // One at a time, so that two miscounts cannot cancel out.
    for (tick, unsuccessful) in [(T - 1, 2), (0, 2), (T, 3), (T + 7, 3)] {
        let mut r = recorder();
        feed(&mut r, &[Event::Failed { tick, agent: 0, planned: true }]);
        assert_eq!(r.threshold_counts().1.unsuccessful, unsuccessful, "failed at tick {tick}");
    }
}

#[test]
fn perf_from_the_ticks_durations() {
    let mut us = [400.0, 100.0, 300.0, 200.0, 500.0];
    let p = Perf::from_ticks(2.0, 500, &mut us);
    assert_eq!((p.wall_s, p.ticks_per_s), (2.0, 250.0));
    assert_eq!((p.tick_p50_us, p.tick_p99_us), (300.0, 500.0));
    let mut none: [f64; 0] = [];
    let p = Perf::from_ticks(0.0, 0, &mut none);
    assert_eq!((p.ticks_per_s, p.tick_p50_us), (0.0, 0.0));
    let mut many: Vec<f64> = (1..=1000).map(f64::from).collect();
    let p = Perf::from_ticks(1.0, 1000, &mut many);
    assert_eq!((p.tick_p50_us, p.tick_p99_us), (501.0, 990.0), "nearest rank of (n - 1) x p");
}

#[test]
fn x2_a_failure_before_the_threshold_is_not_unsuccessful_one_at_it_is() {
    let mut r = recorder();
    feed(
        &mut r,
        &[Event::Failed { tick: T - 1, agent: 0, planned: true }, Event::Failed { tick: T, agent: 1, planned: false }],
    );
    let (_, after) = r.threshold_counts();
    // Worker 1 is not counted; workers 2 (failed at T, alive at the threshold) and 3 are.
    assert_eq!(after.unsuccessful, 2);
    assert_eq!(after.absorbed, 0);
    assert_eq!(r.outcomes()[..2], [Some(Outcome::Failed), Some(Outcome::Failed)]);
    let f = r.faults();
    assert_eq!(f.len(), 2);
    assert_eq!((f[0].tick, f[0].target.as_str(), f[0].planned), (T - 1, "worker:1", true));
    assert_eq!((f[1].tick, f[1].target.as_str(), f[1].planned), (T, "worker:2", false));
}

#[test]
fn x2_nobody_unsuccessful_gives_no_percentage() {
    let mut r = recorder();
    feed(&mut r, &[work(1, 0, 0), work(1, 1, 0), work(1, 2, 1)]);
    let (_, after) = r.threshold_counts();
    assert_eq!(after.unsuccessful, 0);
    assert_eq!((after.absorption_pct, after.eventually_working_pct), (None, None));
}

#[test]
fn w8_saturation_is_a_start_in_a_spot_already_at_capacity() {
    let mut r = recorder();
    let courier = |t| status(t, 3, Status::Relaying, None);
    feed(&mut r, &[work(1, 0, 0), work(2, 1, 0), courier(2), work(3, 2, 0)]);
    assert_eq!(r.coverage(&r.spot_results()).saturation_events, 0, "three in a spot of three is full, not over");
    // A fourth worker would be: give the recorder one more worker to try it.
    let w = |id| AgentRef { role: Role::Worker, id };
    let mut r = Recorder::with(T, &[w(1), w(2), w(3), w(4)], &[(3, Color::Green)]);
    feed(&mut r, &[work(1, 0, 0), work(1, 1, 0), work(1, 2, 0), work(1, 3, 0)]);
    let spots = r.spot_results();
    assert_eq!(r.coverage(&spots).saturation_events, 1);
    assert_eq!((spots[0].deployed_at_end, spots[0].max_deployed), (4, 4));
    // One leaves (three remain, a full spot) and comes back: a new saturation.
    feed(&mut r, &[status(5, 0, Status::Returning, None), work(6, 0, 0)]);
    assert_eq!(r.coverage(&r.spot_results()).saturation_events, 2);
}

#[test]
fn w8_coverage_counts_starved_and_uncovered_spots_and_the_tick_all_were_found() {
    let mut r = recorder();
    feed(&mut r, &[work(1, 0, 0), work(2, 1, 0), Event::Found { tick: 4, agent: 0, spot: 0 }]);
    let spots = r.spot_results();
    let c = r.coverage(&spots);
    assert_eq!((c.starved_spots_at_end, c.uncovered_spots_at_end), (2, 1));
    assert_eq!(c.all_spots_found_tick, None, "spot 1 was never found");
    feed(&mut r, &[work(3, 2, 0), Event::Found { tick: 30, agent: 2, spot: 1 }]);
    let spots = r.spot_results();
    let c = r.coverage(&spots);
    assert_eq!((c.starved_spots_at_end, c.uncovered_spots_at_end), (1, 1));
    assert_eq!(c.all_spots_found_tick, Some(30));
    // Leaving a spot lowers its count; its maximum stays.
    feed(&mut r, &[status(40, 1, Status::Returning, None)]);
    let s = &r.spot_results()[0];
    assert_eq!((s.deployed_at_end, s.max_deployed), (2, 3));
}

#[test]
fn w8_idle_robot_ticks_count_live_workers_not_working_from_the_threshold_on() {
    let mut r = recorder();
    feed_ticks(
        &mut r,
        &[
            work(T - 2, 0, 0),
            // Worker 2 fails at T + 1: idle at T, not counted after its failure.
            Event::Failed { tick: T + 1, agent: 1, planned: true },
            // Worker 3 works from T + 2 on.
            work(T + 2, 2, 1),
        ],
        T + 4,
    );
    // Tick T: workers 2 and 3 idle (2); T + 1: worker 3 (1); T + 2 .. T + 4: nobody.
    // The courier never counts; ticks before T never count.
    let c = r.coverage(&r.spot_results());
    assert_eq!(c.idle_robot_ticks, 3);
    // Places taken of 6: T and T + 1 one, T + 2 .. T + 4 two.
    let fill = c.mean_fill_pct_after_threshold.expect("five ticks after T");
    assert!((fill - 100.0 * (2.0 * 1.0 + 3.0 * 2.0) / 6.0 / 5.0).abs() < 1e-9, "{fill}");
}

#[test]
fn w8_the_fill_counts_a_spot_at_most_at_its_capacity() {
    let w = |id| AgentRef { role: Role::Worker, id };
    let mut r = Recorder::with(T, &[w(1), w(2), w(3)], &[(2, Color::Green), (2, Color::Black)]);
    feed_ticks(&mut r, &[work(1, 0, 0), work(1, 1, 0), work(1, 2, 0)], T);
    assert_eq!(r.coverage(&r.spot_results()).mean_fill_pct_after_threshold, Some(50.0));
    assert_eq!(recorder().coverage(&[]).mean_fill_pct_after_threshold, None, "no tick after T yet");
}

#[test]
fn w8_without_spots_there_is_no_fill_to_average() {
    let w = |id| AgentRef { role: Role::Worker, id };
    let mut r = Recorder::with(T, &[w(1), w(2)], &[]);
    feed_ticks(&mut r, &[], T + 5);
    let c = r.coverage(&r.spot_results());
    assert_eq!(c.mean_fill_pct_after_threshold, None, "no places: nothing to fill");
    assert_eq!(c.idle_robot_ticks, 2 * 6, "both idle from T on");
}

#[test]
fn trips_are_counted_by_kind_and_unfinished_ones_judged_by_their_deadline() {
    use crate::world::{TripKind, TripOutcome};
    let start = |tick, agent, to, deadline| Event::TripStarted { tick, agent, to, deadline };
    let end = |tick, agent, to, outcome, ticks| Event::TripEnded { tick, agent, to, outcome, ticks };
    let mut r = recorder();
    feed(
        &mut r,
        &[
            start(0, 0, TripKind::Spot, 100),
            end(40, 0, TripKind::Spot, TripOutcome::Reached, 40),
            start(50, 0, TripKind::Spot, 150),
            end(60, 0, TripKind::Spot, TripOutcome::Redirected, 10),
            start(60, 0, TripKind::Spot, 160),
            end(90, 0, TripKind::Spot, TripOutcome::Reached, 30),
            start(1, 1, TripKind::Spot, 50),
            end(50, 1, TripKind::Spot, TripOutcome::TimedOut, 49),
            start(2, 2, TripKind::Charger, 70),
            end(20, 2, TripKind::Charger, TripOutcome::NotReached, 18),
            // Unfinished at tick 100: worker 2's is overdue (deadline 80), the courier's not.
            start(30, 2, TripKind::Charger, 80),
            start(95, 3, TripKind::Station, 300),
            start(5, 1, TripKind::Spot, 9),
            end(6, 1, TripKind::Spot, TripOutcome::Failed, 1),
        ],
    );
    let t = r.trips(100);
    let s = t.to_spot;
    assert_eq!((s.started, s.reached, s.redirected, s.timed_out, s.failed), (5, 2, 1, 1, 1));
    assert_eq!(s.reached_pct, Some(200.0 / 3.0), "reached of reached + timed out");
    assert_eq!(s.mean_ticks_reached, Some(35.0));
    let c = t.to_charger;
    assert_eq!((c.started, c.not_reached, c.overdue, c.in_progress), (2, 1, 1, 0));
    assert_eq!(c.reached_pct, Some(0.0));
    assert_eq!(c.mean_ticks_reached, None);
    let st = t.to_station;
    assert_eq!((st.started, st.in_progress, st.reached_pct), (1, 1, None), "nothing judged yet");
    let a = t.all;
    assert_eq!((a.started, a.reached, a.overdue, a.in_progress), (8, 2, 1, 1));
    assert_eq!((a.redirected, a.timed_out, a.not_reached, a.failed), (1, 1, 1, 1), "every kind summed");
    assert_eq!(a.reached_pct, Some(40.0), "2 of 2 + 1 timed out + 1 not reached + 1 overdue");
    assert_eq!(a.mean_ticks_reached, Some(35.0));
    // At tick 79 the charger trip is still within its deadline.
    assert_eq!(r.trips(79).to_charger.in_progress, 1);
}

/// Four workers, one green spot of capacity 3.
fn crowded() -> Recorder {
    let w = |id| AgentRef { role: Role::Worker, id };
    Recorder::with(T, &[w(1), w(2), w(3), w(4)], &[(3, Color::Green)])
}

#[test]
fn w7_over_capacity_is_counted_and_its_resolution_too() {
    let mut r = crowded();
    let events = [work(1, 0, 0), work(1, 1, 0), work(1, 2, 0), work(1, 3, 0)];
    r.observe_tick(&events, 1);
    r.observe_tick(&[], 2);
    // Worker 4 leaves the spot (the rule of PAPER W7): over capacity resolved.
    r.observe_tick(&[status(3, 3, Status::Foraging, None)], 3);
    r.observe_tick(&[], 4);
    let spots = r.spot_results();
    let c = r.coverage(&spots);
    assert_eq!((c.saturation_events, c.displaced, c.over_capacity_spot_ticks, c.over_capacity_at_end), (1, 1, 2, 0));
    // A worker leaving a spot at its capacity (not over it) is not displaced.
    r.observe_tick(&[status(5, 0, Status::Returning, None)], 5);
    assert_eq!(r.coverage(&r.spot_results()).displaced, 1);
    // Still four at the end: over capacity at the end.
    let mut r = crowded();
    r.observe_tick(&[work(1, 0, 0), work(1, 1, 0), work(1, 2, 0), work(1, 3, 0)], 1);
    assert_eq!(r.coverage(&r.spot_results()).over_capacity_at_end, 1);
}

#[test]
fn x2_a_start_in_a_full_spot_is_not_absorbed() {
    let mut r = crowded();
    r.observe_tick(&[work(2, 0, 0), work(2, 1, 0), work(2, 2, 0)], 2);
    r.observe_tick(&[status(T, 3, Status::Travelling, None)], T);
    r.observe_tick(&[work(T + 5, 3, 0)], T + 5);
    let (_, after) = r.threshold_counts();
    assert_eq!((after.unsuccessful, after.absorbed, after.eventually_working), (1, 0, 1));
    // Displaced, it walks between decisions and finds a place: found between decisions, not
    // absorbed (not the decision step, PAPER W6)...
    r.observe_tick(&[status(T + 8, 3, Status::Foraging, None)], T + 8);
    r.observe_tick(&[status(T + 9, 0, Status::Returning, None)], T + 9);
    let mut walked = r.clone();
    walked.observe_tick(&[work(T + 20, 3, 0)], T + 20);
    let after = walked.threshold_counts().1;
    assert_eq!((after.absorbed, after.found_between_decisions), (0, 1));
    assert_eq!(after.found_between_decisions_pct, Some(100.0));
    assert_eq!(walked.outcomes()[3], Some(Outcome::FoundBetweenDecisions));
    // ... and by a decision (a trip): absorbed then.
    r.observe_tick(&[status(T + 12, 3, Status::Travelling, None)], T + 12);
    r.observe_tick(&[work(T + 20, 3, 0)], T + 20);
    let after = r.threshold_counts().1;
    assert_eq!((after.absorbed, after.found_between_decisions), (1, 0));
    assert_eq!(r.outcomes()[3], Some(Outcome::Absorbed));
}

#[test]
fn x2_w6_only_a_start_from_a_trip_is_absorbed_a_survey_on_the_way_keeps_the_trip() {
    let mut r = recorder();
    feed(
        &mut r,
        &[
            // Worker 1: decides, meets a new spot on the way, measures it, works (PAPER W6).
            status(T, 0, Status::Travelling, None),
            status(T + 3, 0, Status::Surveying, Some(1)),
            work(T + 9, 0, 1),
            // Worker 2: its decision found nothing; the walk between decisions meets a spot,
            // which it measures and joins: a search, counted apart.
            status(T, 1, Status::Foraging, None),
            status(T + 4, 1, Status::Surveying, Some(0)),
            work(T + 10, 1, 0),
            // Worker 3: on a trip, gives it up (the walk again), then joins from the walk.
            status(T, 2, Status::Travelling, None),
            status(T + 2, 2, Status::Foraging, None),
            work(T + 6, 2, 0),
        ],
    );
    let after = r.threshold_counts().1;
    assert_eq!((after.unsuccessful, after.absorbed, after.found_between_decisions), (3, 1, 2));
    assert_eq!(after.absorption_pct, Some(100.0 / 3.0));
    assert_eq!(after.eventually_working, 3, "every start counts there, whatever its path");
    assert_eq!(
        r.outcomes()[..3],
        [Some(Outcome::Absorbed), Some(Outcome::FoundBetweenDecisions), Some(Outcome::FoundBetweenDecisions)]
    );
}

#[test]
fn within_a_tick_leaving_counts_before_joining() {
    // Worker 1 (index 0) joins in the tick worker 4 (index 3) leaves: the spot never held
    // four, whatever the order of the world's events.
    let mut r = crowded();
    r.observe_tick(&[work(1, 1, 0), work(1, 2, 0), work(1, 3, 0)], 1);
    r.observe_tick(&[status(T, 0, Status::Travelling, None)], T);
    r.observe_tick(&[work(T + 1, 0, 0), status(T + 1, 3, Status::Returning, None)], T + 1);
    let c = r.coverage(&r.spot_results());
    assert_eq!((c.saturation_events, c.over_capacity_spot_ticks), (0, 0));
    assert_eq!(r.threshold_counts().1.absorbed, 1);
}
