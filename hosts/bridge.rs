//! `chapar-host bridge`: the world's host's end of a multi-host run (`docs/hosts.md`), started
//! by `chapar run --hosts` beside the local agents. It asks every host to start its share of the
//! agents, then stands in for those agents on the world's iceoryx2 bus: one [`StandIn`] per
//! remote agent says its hello and passes on its answers, and the bridge passes every frame, as
//! the world wrote it, to the hosts over zenoh. The world-server does not know the difference
//! except that a bridged agent is killed by its host, not by the world.
//!
//! Deaths: a host reports the agents it saw die; the bridge then drops their stand-ins, and the
//! world, which sees their nodes leave the run, fails them as it fails a local agent. A host
//! that disappears (its process killed: its socket closes; its link cut: its lease runs out)
//! loses its serving token, and all its stand-ins are dropped at once.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use zenoh::Wait;
use zenoh::sample::SampleKind;

use chapar_bus::frame::FrameView;
use chapar_bus::hosts::Hosts;
use chapar_bus::link::WORLD_CHECK;
use chapar_bus::{Behaviour, FrameTap, RunEnv, StandIn};
use chapar_core::scenario::{AgentRef, Color, Method, Scenario};

use crate::net::{self, Links};
use chapar_bus::host_wire::{self as wire, HostAnswers, Placed, StartRun, Started};

#[derive(Debug, Clone, clap::Args)]
pub struct BridgeArgs {
    #[arg(long)]
    pub run: String,
    #[arg(long)]
    pub scenario: PathBuf,
    #[arg(long, value_parser = |s: &str| s.parse::<Method>())]
    pub method: Method,
    #[arg(long)]
    pub seed: u64,
    #[arg(long)]
    pub ticks: Option<u64>,
    #[arg(long)]
    pub hosts: PathBuf,
    /// Where each agent runs, as the launcher placed them, in the run's agent order: `-` the
    /// world's machine, else the index of its host in the hosts file (`--place=-,0,-,0`).
    #[arg(long, value_parser = parse_place)]
    pub place: Places,
    #[arg(long = "hook", value_parser = chapar_bus::behaviour::parse_hook)]
    pub hooks: Vec<(AgentRef, Behaviour)>,
    #[arg(long)]
    pub floor: bool,
    /// The world's reply deadline for a silent agent.
    #[arg(long, default_value_t = 10_000)]
    pub reply_deadline_ms: u64,
    /// How long the world waits for every agent to join.
    #[arg(long, default_value_t = 60.0)]
    pub startup_timeout_s: f64,
}

impl BridgeArgs {
    fn startup_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.startup_timeout_s.clamp(0.1, 3600.0))
    }
}

/// `--place`: one entry per agent (`None`: the world's machine).
#[derive(Debug, Clone)]
pub struct Places(pub Vec<Option<usize>>);

fn parse_place(s: &str) -> Result<Places, String> {
    let entries = s.split(',').filter(|e| !e.is_empty());
    let place = entries.map(|e| if e == "-" { Ok(None) } else { e.parse().map(Some).map_err(|_| format!("`{e}`")) });
    Ok(Places(place.collect::<Result<_, _>>()?))
}

/// What wakes the bridge's main thread.
enum Event {
    /// A host's answers to a frame (the host's name, the message).
    Answers(String, Vec<u8>),
    /// A host's serving token went away.
    HostLost(String),
    /// The first frame has been passed on: the run has started.
    FirstFrame,
    /// The last frame has been passed on.
    FramesOver,
    /// Passing frames on failed (the world is gone, or zenoh).
    FramesFailed(String),
}

pub fn bridge(args: &BridgeArgs) -> anyhow::Result<()> {
    let hosts = Hosts::load(&args.hosts).map_err(|e| anyhow!("{e}"))?;
    let sc = Scenario::load(&args.scenario).map_err(|e| anyhow!("{e}"))?.with_overrides(Some(args.seed), args.ticks);
    let scenario_toml = std::fs::read_to_string(&args.scenario).with_context(|| args.scenario.display().to_string())?;
    let scenario_toml = without_controllers(&scenario_toml)?;
    let agents = sc.agent_list(args.method);
    // The launcher's placement (it started the local agents by it), checked against the file.
    let place = args.place.0.clone();
    if place.len() != agents.len() || place.iter().flatten().any(|&k| k >= hosts.hosts.len()) {
        return Err(anyhow!("--place does not fit {} agents on {} hosts", agents.len(), hosts.hosts.len()));
    }
    let env = RunEnv::new(&args.run).map_err(|e| anyhow!("{e}"))?;

    let links = Links { listen: Vec::new(), connect: hosts.hosts.iter().map(|h| h.endpoint.clone()).collect() };
    let session = net::open(&links, Some(&hosts.credentials), net::LEASE)?;
    let z = |e: zenoh::Error| anyhow!("zenoh: {e}");
    let (tx, rx) = mpsc::channel::<Event>();

    // Every host's serving token: its loss is the loss of the host.
    let lost = tx.clone();
    let _host_watch = session
        .liveliness()
        .declare_subscriber(wire::serving_tokens(&args.run))
        .callback(move |s| {
            if s.kind() == SampleKind::Delete {
                let _ = lost.send(Event::HostLost(wire::last_chunk(s.key_expr().as_str()).to_string()));
            }
        })
        .wait()
        .map_err(z)?;
    let heard = tx.clone();
    let _answers = session
        .declare_subscriber(wire::all_answers(&args.run))
        .callback(move |s| {
            let host = wire::last_chunk(s.key_expr().as_str()).to_string();
            let _ = heard.send(Event::Answers(host, s.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(z)?;
    let _world = session.liveliness().declare_token(wire::world_token(&args.run)).wait().map_err(z)?;

    // The frames: a thread of their own, woken by the world's wake page like an agent.
    let (connected_tx, connected_rx) = mpsc::channel::<Result<(), String>>();
    let frames = {
        let (env, session, run, tx) = (env.clone(), session.clone(), args.run.clone(), tx.clone());
        let n = agents.len();
        std::thread::spawn(move || {
            let outcome = pass_frames(&env, n, &session, &run, &connected_tx, &tx);
            let _ = tx.send(match outcome {
                Ok(()) => Event::FramesOver,
                Err(e) => Event::FramesFailed(format!("{e:#}")),
            });
        })
    };
    connected_rx.recv().map_err(|_| anyhow!("the frame thread ended"))?.map_err(|e| anyhow!(e))?;

    // Every host is asked at once (once its link is up), and the first refusal ends the run.
    let (replies_tx, replies) = mpsc::channel::<(usize, Result<Started, String>)>();
    let mut asked = 0;
    for (k, h) in hosts.hosts.iter().enumerate() {
        let mine: Vec<Placed> = (0..agents.len())
            .filter(|&i| place[i] == Some(k))
            .map(|i| {
                let me = chapar_bus::agent::Me::in_run(&sc, &agents, i, &args.run);
                Placed {
                    index: i as u32,
                    agent: me.agent.to_string(),
                    color: me.color.map(|c| if c == Color::Green { "green" } else { "black" }.to_string()),
                    behaviour: Behaviour::of(me.agent, args.floor, &args.hooks).to_string(),
                }
            })
            .collect();
        if mine.is_empty() {
            continue;
        }
        if !net::wait_for_token(&session, &wire::host_token(&h.name), Duration::from_secs(10)) {
            return Err(anyhow!(
                "host {} ({}) is not there: is its chapar-host serve running, with the same credentials?",
                h.name,
                h.endpoint
            ));
        }
        let request = StartRun {
            protocol: chapar_bus::frame::PROTOCOL_VERSION,
            run: args.run.clone(),
            scenario_toml: scenario_toml.clone(),
            method: args.method.name().to_string(),
            seed: args.seed,
            agents_total: agents.len() as u32,
            agents: mine,
            reply_deadline_ms: args.reply_deadline_ms,
            startup_timeout_ms: args.startup_timeout().as_millis() as u64,
        };
        let tx = replies_tx.clone();
        session
            .get(wire::start_key(&h.name))
            .payload(wire::encode(&request))
            .timeout(args.startup_timeout())
            .callback(move |reply| {
                let started = match reply.result() {
                    Ok(sample) => wire::decode::<Started>(&sample.payload().to_bytes()),
                    Err(e) => Err(format!("{:?}", e.payload().to_bytes())),
                };
                let _ = tx.send((k, started));
            })
            .wait()
            .map_err(z)?;
        asked += 1;
    }
    drop(replies_tx);
    let mut serving = vec![false; hosts.hosts.len()];
    let mut gone = vec![false; agents.len()];
    for _ in 0..asked {
        // Each query ends by the start-up timeout at the latest (then its callback is dropped).
        let Ok((k, started)) = replies.recv() else {
            return Err(anyhow!("a host did not answer within {:?}", args.startup_timeout()));
        };
        let name = &hosts.hosts[k].name;
        match started {
            Ok(Started::Ready { never_joined }) => {
                serving[k] = true;
                // Only its own agents: a host cannot speak for another's.
                for i in never_joined.into_iter().map(|i| i as usize).filter(|&i| place.get(i) == Some(&Some(k))) {
                    gone[i] = true;
                }
            }
            Ok(Started::Refused { reason }) => return Err(anyhow!("host {name} refused the run: {reason}")),
            Err(e) => return Err(anyhow!("host {name} answered with something else: {e}")),
        }
    }
    if let Some(k) = (0..hosts.hosts.len()).find(|&k| !serving[k] && place.contains(&Some(k))) {
        return Err(anyhow!("host {} did not answer within {:?}", hosts.hosts[k].name, args.startup_timeout()));
    }

    // The stand-ins say hello: the world starts once every agent, here or there, has.
    let wake = chapar_bus::wake::Wake::open(&env.wake_path()).map_err(|e| anyhow!("{e}"))?;
    let mut stand_ins: Vec<Option<StandIn>> = Vec::with_capacity(agents.len());
    for (i, &a) in agents.iter().enumerate() {
        stand_ins.push(match place[i] {
            Some(_) => Some(StandIn::join(&env, a, gone[i]).map_err(|e| anyhow!("{a}: {e}"))?),
            None => None,
        });
    }
    // Agents that died before they joined their host: their stand-ins said so in their hello
    // (the world fails them before frame 0, as it fails a local agent that died starting), and
    // leave once the first frame is out.
    let mut never_joined = Some((0..agents.len()).filter(|&i| gone[i]).collect::<Vec<_>>());
    let host_of = |name: &str| hosts.hosts.iter().position(|h| h.name == name);
    let mut done = serving.iter().map(|s| !s).collect::<Vec<bool>>();
    let mut frames_over: Option<Instant> = None;
    loop {
        if frames_over.is_some_and(|t| done.iter().all(|&d| d) || t.elapsed() > Duration::from_secs(3)) {
            break;
        }
        let event = match rx.recv_timeout(WORLD_CHECK) {
            Ok(e) => e,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if chapar_bus::process::parent_gone() {
                    return Err(anyhow!("chapar is gone"));
                }
                continue;
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        };
        match event {
            Event::Answers(host, bytes) => {
                let Some(k) = host_of(&host) else { continue };
                let msg = match wire::decode::<HostAnswers>(&bytes) {
                    Ok(m) => m,
                    Err(e) => {
                        tracing::warn!(host, "answers that are not: {e}");
                        continue;
                    }
                };
                // Only the host's own agents: a host cannot answer for another's.
                let own = |i: u32| place.get(i as usize).copied().flatten() == Some(k);
                for &i in msg.dead.iter().filter(|&&i| own(i)) {
                    tracing::warn!(agent = %agents[i as usize], host, "died on its host");
                    stand_ins[i as usize] = None;
                }
                for (i, action) in msg.actions.iter().filter(|(i, _)| own(*i)) {
                    if let Some(s) = stand_ins[*i as usize].as_mut() {
                        s.send_bytes(action, &wake).map_err(|e| anyhow!("{e}"))?;
                    }
                }
                if msg.over && msg.last {
                    done[k] = true;
                }
            }
            Event::HostLost(host) => {
                let Some(k) = host_of(&host) else { continue };
                let n = (0..agents.len()).filter(|&i| place[i] == Some(k) && stand_ins[i].is_some()).count();
                tracing::warn!(host, agents = n, "host lost: its agents fail");
                for i in 0..agents.len() {
                    if place[i] == Some(k) {
                        stand_ins[i] = None;
                    }
                }
                done[k] = true;
            }
            Event::FirstFrame => {
                for i in never_joined.take().unwrap_or_default() {
                    if let Some(s) = stand_ins.get_mut(i) {
                        *s = None;
                    }
                }
            }
            Event::FramesOver => frames_over = Some(Instant::now()),
            Event::FramesFailed(e) => return Err(anyhow!("passing frames on: {e}")),
        }
    }
    drop(stand_ins);
    let _ = frames.join();
    Ok(())
}

/// Pass every frame of the run on to the hosts, until the last one.
fn pass_frames(
    env: &RunEnv,
    agents: usize,
    session: &zenoh::Session,
    run: &str,
    connected: &mpsc::Sender<Result<(), String>>,
    events: &mpsc::Sender<Event>,
) -> anyhow::Result<()> {
    let mut first = true;
    let opened = FrameTap::open(env, agents).and_then(|mut tap| tap.connect(Duration::from_secs(10)).map(|()| tap));
    let mut tap = match opened {
        Ok(tap) => {
            let _ = connected.send(Ok(()));
            tap
        }
        Err(e) => {
            let _ = connected.send(Err(e.to_string()));
            return Err(e.into());
        }
    };
    let publisher = session
        .declare_publisher(wire::frame_key(run))
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| anyhow!("zenoh: {e}"))?;
    loop {
        match tap.next(WORLD_CHECK)? {
            Some(frame) => {
                let over = FrameView::parse(frame.bytes()).is_ok_and(|v| v.over);
                publisher.put(frame.bytes().to_vec()).wait().map_err(|e| anyhow!("zenoh: {e}"))?;
                if std::mem::take(&mut first) {
                    let _ = events.send(Event::FirstFrame);
                }
                if over {
                    return Ok(());
                }
            }
            None => {
                let world_gone = chapar_bus::process::world_pid().is_some_and(chapar_bus::process::pid_ended);
                if world_gone || chapar_bus::process::parent_gone() {
                    return Err(anyhow!("the world is gone"));
                }
            }
        }
    }
}

/// The scenario's text for the hosts: without `[workers]`/`[couriers]` controllers from
/// outside (their programs are files of the world's machine, and never placed on a host; a
/// host's copy of the scenario would not load with them).
fn without_controllers(text: &str) -> anyhow::Result<String> {
    let mut doc: toml::Table = text.parse().map_err(|e| anyhow!("the scenario: {e}"))?;
    for role in ["workers", "couriers"] {
        if let Some(toml::Value::Table(t)) = doc.get_mut(role) {
            t.remove("controller");
        }
    }
    Ok(doc.to_string())
}
