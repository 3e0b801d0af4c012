//! The bus between the world and its agents at the edges of its sizing: frames that outgrow
//! the samples the run started with, and an agent's first action arriving behind hellos the
//! world has not read yet; how often an agent looks for a frame. The world and the agents are
//! threads of this test, each with its own iceoryx2 node, doing what `world-server` and
//! `serve_agent` do.

use chapar_bus::frame::{BYE_TICK, FrameParts};
use chapar_bus::{AgentLink, RunEnv, WorldLink, serve_agent};
use chapar_core::scenario::{AgentRef, Role};
use chapar_core::world::{Action, Delivery, Message, Sensors};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Removes the run's iceoryx2 files when dropped, a failed assertion included.
struct Wiped(String);

impl Drop for Wiped {
    fn drop(&mut self) {
        RunEnv::wipe(&self.0);
    }
}

/// A run named `name` (and this process) with `n` workers as threads, every one joined: the
/// guard of its files, the world's link, the agents, their threads and their reports.
fn start(name: &str, n: u16) -> (Wiped, WorldLink, Vec<AgentRef>, Vec<JoinHandle<()>>, mpsc::Receiver<Report>) {
    let run = format!("{name}{:x}", std::process::id());
    RunEnv::wipe(&run);
    let wiped = Wiped(run.clone());
    let all = workers(n);
    let mut link = WorldLink::create(RunEnv::new(&run).expect("run id"), &all).expect("world link");
    let (threads, rx) = agents(&run, &all);
    assert!(link.wait_for_agents(Duration::from_secs(30), &Vec::new).expect("agents join").is_empty());
    (wiped, link, all, threads, rx)
}

fn sensors(tick: u64) -> Sensors {
    Sensors { tick, proximity_m: [0.1; 8], ground: None, gps_m: [0.0, 0.0], compass_rad: 0.0, energy_ticks: 1e6 }
}

fn workers(n: u16) -> Vec<AgentRef> {
    (1..=n).map(|id| AgentRef { role: Role::Worker, id }).collect()
}

/// What an agent read in one tick: the tick, and per message its length and first byte.
type Heard = (u64, Vec<(usize, u8)>);

/// Each agent's report at the end: who it is, and what it heard tick by tick.
type Report = (AgentRef, Vec<Heard>);

/// Start one agent thread per agent; each sends back what it heard, tick by tick.
fn agents(run: &str, all: &[AgentRef]) -> (Vec<JoinHandle<()>>, mpsc::Receiver<Report>) {
    let (tx, rx) = mpsc::channel();
    let threads = all
        .iter()
        .map(|&me| {
            let (run, all, tx) = (run.to_string(), all.to_vec(), tx.clone());
            std::thread::spawn(move || {
                let mut heard = Vec::new();
                let end = serve_agent(RunEnv::new(&run).expect("run id"), me, &all, |s, inbox, a| {
                    heard.push((s.tick, inbox.iter().map(|m| (m.bytes.len(), m.bytes[0])).collect()));
                    *a = Action::default();
                });
                end.expect("the agent runs to the end");
                let _ = tx.send((me, heard));
            })
        })
        .collect();
    (threads, rx)
}

/// Publish the last frame, collect the goodbyes, join the agents.
fn finish(link: &mut WorldLink, tick: u64, n: usize, threads: Vec<JoinHandle<()>>) {
    let all_sensors: Vec<_> = (0..n).map(|_| sensors(tick)).collect();
    let (alive, mut actions, mut got) = (vec![true; n], vec![Action::default(); n], vec![false; n]);
    link.publish(&FrameParts {
        tick,
        over: true,
        sensors: &all_sensors,
        alive: &alive,
        delivery: &Delivery::default(),
    })
    .expect("publish the end");
    let _ = link.collect(BYE_TICK, &alive, &mut actions, &mut got, None);
    for t in threads {
        t.join().expect("agent thread");
    }
}

#[test]
fn frames_that_outgrow_their_samples_reach_every_agent_whole() {
    let (_wiped, mut link, all, threads, rx) = start("tgrow", 3);
    let n = all.len();
    // The run starts with 64 KiB samples: tick 1 outgrows them, tick 3 outgrows the next ones
    // too, and the ticks between go back to small frames.
    let sizes = [100, 100_000, 10, 600_000, 1_000];
    let (alive, mut actions, mut got) = (vec![true; n], vec![Action::default(); n], vec![false; n]);
    for (tick, &size) in sizes.iter().enumerate() {
        let tick = tick as u64;
        // Agent 1 hears the message of each other agent; the others hear agent 1's.
        let messages = (0..n).map(|k| Message::new(all[k], vec![(tick as u8) * 10 + k as u8; size])).collect();
        let inbox = vec![vec![1, 2], vec![0], vec![0]];
        let delivery = Delivery { messages, inbox, histories: Default::default() };
        let all_sensors: Vec<_> = (0..n).map(|_| sensors(tick)).collect();
        link.publish(&FrameParts { tick, over: false, sensors: &all_sensors, alive: &alive, delivery: &delivery })
            .expect("publish");
        let c = link.collect(tick, &alive, &mut actions, &mut got, None).expect("collect");
        assert!(got.iter().all(|&g| g) && c.dead.is_empty() && c.hung.is_empty(), "tick {tick}: every agent answered");
    }
    finish(&mut link, sizes.len() as u64, n, threads);
    let mut reports: Vec<_> = rx.iter().collect();
    drop(link);
    reports.sort_by_key(|(a, _)| a.id);
    assert_eq!(reports.len(), n);
    for (k, (me, heard)) in reports.iter().enumerate() {
        let from: &[u8] = if k == 0 { &[1, 2] } else { &[0] };
        let want: Vec<Heard> = sizes
            .iter()
            .enumerate()
            .map(|(t, &size)| (t as u64, from.iter().map(|&s| (size, (t as u8) * 10 + s)).collect()))
            .collect();
        assert_eq!(heard, &want, "{me} read every frame whole and in order");
    }
}

#[test]
fn an_agents_first_action_is_not_lost_behind_hellos_the_world_has_not_read() {
    let (_wiped, mut link, _, threads, rx) = start("thello", 1);
    link.set_reply_deadline(Duration::from_secs(3));
    // The agent repeats its hello until the first frame comes (every 20 ms, doubling to
    // 320 ms): in 1.5 s it sends more than its buffer of four holds. Then the world publishes
    // and reads nothing for a while, as a world busy waking a thousand agents does: the action
    // lands behind the hellos.
    std::thread::sleep(Duration::from_millis(1500));
    let (alive, mut actions, mut got) = (vec![true], vec![Action::default()], vec![false]);
    let frame = [sensors(0)];
    link.publish(&FrameParts { tick: 0, over: false, sensors: &frame, alive: &alive, delivery: &Delivery::default() })
        .expect("publish");
    std::thread::sleep(Duration::from_millis(300));
    let c = link.collect(0, &alive, &mut actions, &mut got, None).expect("collect");
    assert!(got[0] && c.hung.is_empty(), "the first action arrived (hung: {:?})", c.hung);
    finish(&mut link, 1, 1, threads);
    let reports: Vec<_> = rx.iter().collect();
    drop(link);
    assert_eq!(reports.len(), 1);
}

#[test]
fn an_agent_looks_for_a_frame_once_per_hello_then_once_per_frame_never_before_it_is_announced() {
    const TICKS: u64 = 40;
    let run = format!("tlooks{:x}", std::process::id());
    RunEnv::wipe(&run);
    let _wiped = Wiped(run.clone());
    let all = workers(2);
    let mut link = WorldLink::create(RunEnv::new(&run).expect("run id"), &all).expect("world link");
    let (tx, rx) = mpsc::channel();
    let threads: Vec<_> = all
        .iter()
        .map(|&me| {
            let (run, n, tx) = (run.clone(), all.len(), tx.clone());
            std::thread::spawn(move || {
                let env = RunEnv::new(&run).expect("run id");
                let start = Instant::now();
                let mut agent = AgentLink::connect(env, me, n, Duration::from_secs(30)).expect("connect");
                let took = start.elapsed();
                let handshake = agent.looks();
                let mut frames = 0;
                while let Some(frame) = agent.next_frame().expect("next frame") {
                    let tick = frame.view().expect("a frame").tick;
                    drop(frame);
                    frames += 1;
                    agent.send(tick, &Action::default()).expect("send");
                }
                agent.send(BYE_TICK, &Action::default()).expect("bye");
                let _ = tx.send((frames, took, handshake, agent.looks() - handshake));
            })
        })
        .collect();
    drop(tx);
    assert!(link.wait_for_agents(Duration::from_secs(30), &Vec::new).expect("agents join").is_empty());
    // A slow start: frame 0 a second after the hellos. Meanwhile each agent says hello at 0,
    // 40, 120, 280, 600 and 920 ms (the gap doubling to 320 ms) and sleeps in between.
    std::thread::sleep(Duration::from_secs(1));
    let n = all.len();
    let (alive, mut actions, mut got) = (vec![true; n], vec![Action::default(); n], vec![false; n]);
    for tick in 0..TICKS {
        let all_sensors: Vec<_> = (0..n).map(|_| sensors(tick)).collect();
        let parts =
            FrameParts { tick, over: false, sensors: &all_sensors, alive: &alive, delivery: &Delivery::default() };
        link.publish(&parts).expect("publish");
        let c = link.collect(tick, &alive, &mut actions, &mut got, None).expect("collect");
        assert!(got.iter().all(|&g| g) && c.dead.is_empty() && c.hung.is_empty(), "tick {tick}: every agent answered");
    }
    finish(&mut link, TICKS, n, threads);
    let reports: Vec<_> = rx.iter().collect();
    drop(link);
    assert_eq!(reports.len(), n);
    for (frames, took, handshake, after) in reports {
        assert_eq!(frames, TICKS, "every frame read");
        // The handshake, which found frame 0: one look per hello and one for frame 0, about
        // seven in a second (a 20 ms poll made fifty). Hellos in `took`: six in the first
        // 920 ms, then one every 320 ms; two looks to spare.
        let hellos = 6 + took.as_millis() as u64 / 320;
        assert!((1..=hellos + 3).contains(&handshake), "{handshake} looks in a handshake of {took:?}");
        // Ticks 1.. and the last frame: one look each, none that found nothing.
        assert_eq!(after, TICKS, "one look per frame after the first");
    }
}
