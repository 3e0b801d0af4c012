//! The tick loop's own rules, with a scripted agent set standing in for the processes: what a
//! silent agent does in lockstep and in real time, failures the agent set reports, planned
//! kills, and the last frame.

use super::*;
use crate::scenario::{AgentRef, Role};

/// Two workers side by side in an empty arena, 10 ms per tick (so that a real-time test takes
/// milliseconds), one planned failure of worker 2 at tick 4.
const TWO: &str = r#"
[framework]
seed = 3
control_period_ms = 10
run_ticks = 40
[arena]
width_m = 3.0
height_m = 3.0
[workers]
count = 2
[[faults]]
target = "worker:2"
tick = 4
"#;

fn world() -> World {
    let sc = Arc::new(Scenario::from_toml(TWO, "test.toml").expect("valid test scenario"));
    let mut w = World::new(sc, Method::STATIC);
    // Side by side, well in radio range, facing the same way.
    w.place(0, crate::geometry::Vec2::new(1.5, 1.2), 1.57);
    w.place(1, crate::geometry::Vec2::new(1.7, 1.2), 1.57);
    w
}

/// Every agent drives straight on (wheels 4, 4) and floods a message each tick, but worker 1
/// stops answering from `mute_from`; the set reports `dead` and `hung` agents at given ticks
/// and notes the kills it is asked for and the last frame it is shown.
#[derive(Debug, Default)]
struct Scripted {
    mute_from: u64,
    dead: Option<(u64, usize)>,
    hung: Option<(u64, usize)>,
    kills: Vec<(u64, usize)>,
    last_frame: Option<(u64, bool, Vec<bool>)>,
    tick: u64,
}

impl AgentSet for Scripted {
    type Error = Infallible;

    fn exchange(
        &mut self,
        frame: &Frame<'_>,
        actions: &mut [Action],
        got: &mut [bool],
        _until: Option<Instant>,
    ) -> Result<Answers, Infallible> {
        self.tick = frame.tick;
        for (i, (a, g)) in actions.iter_mut().zip(got.iter_mut()).enumerate() {
            *g = frame.alive[i] && !(i == 0 && frame.tick >= self.mute_from);
            if *g {
                *a = Action { wheels_rad_s: [4.0, 4.0], message: Some(vec![1, 2, 3]), ..Action::default() };
            }
        }
        let mut answers = Answers::default();
        if let Some((_, i)) = self.dead.filter(|d| d.0 == frame.tick) {
            answers.dead.push(i);
            got[i] = false;
        }
        if let Some((_, i)) = self.hung.filter(|d| d.0 == frame.tick) {
            answers.hung.push(i);
            got[i] = false;
        }
        Ok(answers)
    }

    fn kill(&mut self, i: usize) -> Result<bool, Infallible> {
        self.kills.push((self.tick, i));
        Ok(true)
    }

    fn finish(&mut self, frame: &Frame<'_>) -> Result<(), Infallible> {
        self.last_frame = Some((frame.tick, frame.over, frame.alive.to_vec()));
        Ok(())
    }
}

/// Hooks that note, per tick, where worker 1 is and who sent a message.
#[derive(Debug, Default)]
struct Watch {
    pos: Vec<[f64; 2]>,
    senders: Vec<Vec<AgentRef>>,
    order: Vec<&'static str>,
}

impl Hooks<Infallible> for Watch {
    fn before_tick(&mut self, _tick: u64) -> Result<(), Infallible> {
        self.order.push("before");
        Ok(())
    }
    fn observe(&mut self, world: &World, delivery: &Delivery) -> Result<(), Infallible> {
        let p = world.bodies()[0].pos;
        self.pos.push([p.x, p.y]);
        self.senders.push(delivery.messages.iter().map(|m| m.from).collect());
        self.order.push("observe");
        Ok(())
    }
    fn after_tick(&mut self, _tick: u64) -> Result<(), Infallible> {
        self.order.push("after");
        Ok(())
    }
}

const W1: AgentRef = AgentRef { role: Role::Worker, id: 1 };

fn moved(w: &Watch, from: usize, to: usize) -> f64 {
    let (a, b) = (w.pos[from], w.pos[to]);
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[test]
fn lockstep_a_silent_agent_does_nothing() {
    let mut r = Runner::with_agents(world(), Scripted { mute_from: 2, ..Scripted::default() });
    let mut w = Watch::default();
    r.run_until(6, &mut w).expect("runs");
    assert!(moved(&w, 0, 1) > 1e-4, "worker 1 drives while it answers (0.8 mm a tick)");
    assert!(moved(&w, 2, 5) < 1e-9, "worker 1 stands still once it is silent: {}", moved(&w, 2, 5));
    assert!(w.senders[1].contains(&W1), "its message of tick 1 is on the air");
    assert!(w.senders[2..].iter().all(|s| !s.contains(&W1)), "nothing from it afterwards");
}

#[test]
fn real_time_a_late_agent_keeps_its_command_but_says_nothing_new() {
    let mut r = Runner::with_agents(world(), Scripted { mute_from: 2, ..Scripted::default() }).realtime();
    let mut w = Watch::default();
    let start = Instant::now();
    r.run_until(6, &mut w).expect("runs");
    assert!(start.elapsed() >= Duration::from_millis(60), "six ticks of 10 ms on the wall clock");
    assert!(moved(&w, 2, 5) > 1e-3, "worker 1 keeps driving on its last wheels while late");
    assert!(w.senders[2..].iter().all(|s| !s.contains(&W1)), "but sends no new message");
    assert!(w.senders[2..4].iter().all(|s| s.len() == 1), "worker 2 talks each tick until its failure at 4");
}

#[test]
fn settle_in_lockstep_and_in_real_time() {
    let spoken = Action {
        wheels_rad_s: [1.0, -1.0],
        message: Some(vec![9]),
        found_spot: true,
        invalid_rx: 2,
        color: Some(crate::scenario::Color::Green),
        ..Action::default()
    };
    let mut a = [spoken.clone(), spoken.clone()];
    Late::Lockstep.settle(&mut a, &[true, false]);
    assert_eq!(a[0], spoken, "an answer is kept as given");
    assert_eq!(a[1], Action::default(), "lockstep: no answer, no action");
    let mut a = [spoken.clone()];
    Late::Realtime { period: Duration::from_millis(1) }.settle(&mut a, &[false]);
    assert_eq!(a[0].wheels_rad_s, spoken.wheels_rad_s);
    assert_eq!(a[0].color, spoken.color);
    assert_eq!((a[0].message.as_ref(), a[0].found_spot, a[0].invalid_rx), (None, false, 0));
}

#[test]
fn reported_deaths_fail_the_body_and_are_stamped_with_how() {
    let scripted = Scripted { mute_from: u64::MAX, dead: Some((3, 0)), hung: Some((2, 1)), ..Scripted::default() };
    let mut r = Runner::with_agents(world(), scripted);
    r.run_until(3, &mut ()).expect("runs");
    assert!(r.world().bodies()[0].alive, "alive before its death is reported");
    assert!(!r.world().bodies()[1].alive, "a hung agent is failed");
    r.run_until(8, &mut ()).expect("runs");
    assert!(!r.world().bodies()[0].alive && !r.world().bodies()[1].alive);
    let res = r.finish().expect("finishes");
    let d: Vec<(&str, u64, Detected)> =
        res.perf.detections.iter().map(|d| (d.target.as_str(), d.tick, d.how)).collect();
    assert_eq!(d, vec![("worker:2", 2, Detected::Silent), ("worker:1", 3, Detected::Dead)]);
}

#[test]
fn a_planned_failure_kills_the_process_once_at_its_tick_and_the_last_frame_says_over() {
    let mut r = Runner::with_agents(world(), Scripted { mute_from: u64::MAX, ..Scripted::default() });
    let mut w = Watch::default();
    r.run_until(10, &mut w).expect("runs");
    assert_eq!(r.agent_set().kills, vec![(4, 1)], "worker 2 (index 1) killed at tick 4, once");
    assert!(!r.world().bodies()[1].alive);
    r.finish().expect("finishes");
    assert_eq!(r.agent_set().last_frame, Some((10, true, vec![true, false])));
    assert_eq!(&w.order[..6], ["before", "observe", "after", "before", "observe", "after"]);
}

#[test]
fn an_agent_that_never_joined_fails_at_tick_zero() {
    let mut r = Runner::with_agents(world(), Scripted { mute_from: u64::MAX, ..Scripted::default() });
    r.fail_before_joining(0);
    r.run_until(2, &mut ()).expect("runs");
    let res = r.finish().expect("finishes");
    assert_eq!(res.perf.detections.len(), 1);
    assert_eq!((res.perf.detections[0].tick, res.perf.detections[0].how), (0, Detected::BeforeJoining));
    assert!(!r.world().bodies()[0].alive);
}

#[test]
fn a_detection_is_stamped_with_the_wall_clock_in_milliseconds() {
    let before = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).expect("clock").as_secs_f64();
    let mut r =
        Runner::with_agents(world(), Scripted { mute_from: u64::MAX, dead: Some((1, 0)), ..Scripted::default() });
    r.run_until(2, &mut ()).expect("runs");
    let res = r.finish().expect("finishes");
    let ms = res.perf.detections[0].unix_ms;
    assert!((ms - 1000.0 * before).abs() < 5000.0, "{ms} ms against {before} s");
}

#[test]
fn in_one_process_a_planned_kill_is_the_bodys_failure_and_always_done() {
    let mut c = Controllers::new(Vec::new());
    assert_eq!(c.kill(0), Ok(true));
    assert_eq!(
        c.finish(&Frame { tick: 0, over: true, sensors: &[], alive: &[], delivery: &Delivery::default() }),
        Ok(())
    );
}
